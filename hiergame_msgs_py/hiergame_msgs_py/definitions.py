"""Message definitions as ``ros2msg`` schema text, for writing MCAP without rclpy (DESIGN.md 11).

An MCAP channel of the ``ros2`` profile carries its message type's full definition: the type's
``.msg`` text, then every type it depends on, each after a separator line of 80 ``=`` and a line
``MSG: pkg/Name``.  :func:`full_text` builds that text the way rosbag2's
``LocalMessageDefinitionSource`` does: depth first, each dependency once, the dependencies of a
type in sorted order, each ``.msg`` text verbatim.

One source of truth: the ``.msg`` files of ``ros2_ws/src/hiergame_msgs/msg`` for our package
and the installed definitions (``<prefix>/share/<pkg>/msg/<Name>.msg``) of every other package,
searched in ``AMENT_PREFIX_PATH`` and the venv (``sys.prefix``, where the ROS wheels install
std_msgs and builtin_interfaces).  Nothing here imports rclpy or the generated package.
"""
from __future__ import annotations

import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

from .workspace import INSTALL, MSG_SOURCE_DIR, MSGS_PACKAGE

__all__ = ["DefinitionError", "SEPARATOR", "PRIMITIVE_TYPES", "split_type", "type_name",
           "search_prefixes", "msg_path", "message_text", "dependencies", "full_text",
           "type_hash", "package_types"]

#: The line between definitions in a full text (80 ``=``).
SEPARATOR = "=" * 80
#: Field types of the ROS 2 interface language that are not messages.
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring"})
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


class DefinitionError(ValueError):
    """A message type whose definition cannot be found or parsed (names the type and file)."""


def split_type(name: str, package: str | None = None) -> tuple[str, str]:
    """``(package, Name)`` of ``pkg/msg/Name``, ``pkg/Name`` or, inside ``package``, ``Name``."""
    parts = name.strip().split("/")
    if len(parts) == 3 and parts[1] == "msg":
        parts = [parts[0], parts[2]]
    if len(parts) == 1 and package:
        parts = [package, parts[0]]
    if len(parts) != 2 or not all(_NAME_RE.match(p) for p in parts):
        raise DefinitionError(f"not a message type name: {name!r} (expected pkg/msg/Name)")
    return parts[0], parts[1]


def type_name(name: str) -> str:
    """The canonical ``pkg/msg/Name`` form of a message type name."""
    package, base = split_type(name)
    return f"{package}/msg/{base}"


def search_prefixes() -> tuple[Path, ...]:
    """Install prefixes searched for ``share/<pkg>/msg``: AMENT_PREFIX_PATH, then the venv."""
    entries = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    entries.append(sys.prefix)
    seen: dict[str, Path] = {}
    for entry in entries:
        seen.setdefault(str(Path(entry)), Path(entry))
    return tuple(seen.values())


def msg_path(package: str, name: str) -> Path:
    """The ``.msg`` file of ``package/Name`` (our package: the source tree first)."""
    candidates = []
    if package == MSGS_PACKAGE:
        candidates.append(MSG_SOURCE_DIR / f"{name}.msg")
    candidates += [prefix / "share" / package / "msg" / f"{name}.msg"
                   for prefix in search_prefixes()]
    for path in candidates:
        if path.is_file():
            return path
    raise DefinitionError(f"no definition of {package}/msg/{name}: looked in "
                          + ", ".join(str(p) for p in candidates))


@lru_cache(maxsize=None)
def _text(package: str, name: str) -> str:
    path = msg_path(package, name)
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DefinitionError(f"{path}: cannot read the definition of {package}/msg/{name}: "
                              f"{exc}") from exc


def message_text(name: str) -> str:
    """The ``.msg`` text of one type, verbatim."""
    return _text(*split_type(name))


def _field_type(line: str) -> str | None:
    """The base type of a field or constant line (``pkg/Type[3]`` -> ``pkg/Type``), or None."""
    body = line.split("#", 1)[0].strip()
    if not body:
        return None
    token = body.split()[0]
    return token.split("[", 1)[0].split("<=", 1)[0]


@lru_cache(maxsize=None)
def _dependencies(package: str, name: str) -> tuple[str, ...]:
    path = msg_path(package, name)
    found = set()
    for number, line in enumerate(_text(package, name).splitlines(), start=1):
        base = _field_type(line)
        if base is None or base in PRIMITIVE_TYPES:
            continue
        try:
            dep_package, dep_name = split_type(base, package)
        except DefinitionError:
            raise DefinitionError(f"{path}, line {number}: unknown field type {base!r}") from None
        found.add(f"{dep_package}/{dep_name}")
    return tuple(sorted(found))


def dependencies(name: str) -> tuple[str, ...]:
    """The message types one type uses directly, as sorted ``pkg/Name``."""
    return _dependencies(*split_type(name))


@lru_cache(maxsize=None)
def _full_text(package: str, name: str) -> str:
    seen: set[str] = set()

    def expand(pkg: str, base: str, depth: int) -> str:
        if depth > 32:
            raise DefinitionError(f"{pkg}/msg/{base}: definitions nest deeper than 32 levels")
        text = _text(pkg, base)
        for dep in _dependencies(pkg, base):
            if dep not in seen:
                seen.add(dep)
                text += f"\n{SEPARATOR}\nMSG: {dep}\n" + expand(*dep.split("/"), depth + 1)
        return text

    return expand(package, name, 0)


def full_text(name: str) -> str:
    """The ``ros2msg`` schema text of one type: its definition followed by its dependencies."""
    return _full_text(*split_type(name))


def type_hash(name: str) -> str:
    """The type's RIHS01 hash from the generated ``share/<pkg>/msg/<Name>.json``, or ``""``.

    rosidl writes that file at build time; rosbag2 stores the hash with every topic.  An
    unbuilt package has none, and the hash is optional in a bag, so this is not an error.
    """
    package, base = split_type(name)
    prefixes = [INSTALL / package] + list(search_prefixes())
    for prefix in prefixes:
        path = prefix / "share" / package / "msg" / f"{base}.json"
        if path.is_file():
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise DefinitionError(f"{path}: unreadable type description: {exc}") from exc
            for entry in data.get("type_hashes", ()):
                if entry.get("type_name") == f"{package}/msg/{base}":
                    return str(entry.get("hash_string", ""))
    return ""


def package_types(package: str = MSGS_PACKAGE) -> tuple[str, ...]:
    """Every ``pkg/msg/Name`` defined by ``package`` (ours: from the source tree)."""
    directory = MSG_SOURCE_DIR if package == MSGS_PACKAGE else None
    if directory is None or not directory.is_dir():
        directory = next((p / "share" / package / "msg" for p in search_prefixes()
                          if (p / "share" / package / "msg").is_dir()), None)
    if directory is None:
        raise DefinitionError(f"no msg directory for package {package!r}")
    return tuple(f"{package}/msg/{p.stem}" for p in sorted(directory.glob("*.msg")))
