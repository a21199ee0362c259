"""Static checks of the docker image, its compose file and the launch file.

There is no docker engine where the suite runs, so nothing here builds or starts anything:
every check reads docker/Dockerfile, docker/entrypoint.sh, docker/compose.yaml, .dockerignore,
hiergame_planner/launch/hiergame.launch.py, the packages' setup.py (with ``ast``, never
imported) and requirements.txt, and compares them with each other and with the repository:

* the image is built on ``ros:jazzy-ros-base``; every COPY/ADD source exists and is not
  excluded by .dockerignore (no tracked file is);
* every repository path the Dockerfile, the entrypoint and the compose file name exists, and
  every install-space path (``ros2_ws/install/<pkg>/lib/<pkg>/<exe>``,
  ``.../share/<pkg>/<dir>/<file>``) is one the package's setup.py installs;
* the pip requirements of the image are pinned to exactly the versions of requirements.txt,
  and every non-ROS requirement of requirements.txt is installed; the PyPI ROS wheels and the
  workspace's package.xml dependencies have apt (or pip) counterparts;
* the workspace is built with the venv's interpreter (so the executables see the venv);
* every ``ros2 run PKG EXE`` of compose is a console script of PKG's setup.py, with parameters
  of the right names and types; compose runs exactly the four nodes on one DDS domain;
* the image's CMD parses with the real ``hiergame`` CLI parser;
* the launch file parses, declares the launch arguments, starts exactly the four nodes and
  passes only known parameter names.
"""
from __future__ import annotations

import ast
import glob
import json
import os
import re
import shlex
import subprocess
from functools import lru_cache
from pathlib import Path, PurePosixPath

import yaml

ROOT = Path(__file__).resolve().parents[1]
DOCKERFILE = ROOT / "docker" / "Dockerfile"
ENTRYPOINT = ROOT / "docker" / "entrypoint.sh"
COMPOSE = ROOT / "docker" / "compose.yaml"
DOCKERIGNORE = ROOT / ".dockerignore"
LAUNCH = ROOT / "hiergame_planner" / "launch" / "hiergame.launch.py"
REQUIREMENTS = ROOT / "requirements.txt"
WORKSPACE_SRC = ROOT / "ros2_ws" / "src"

BASE_IMAGE = "ros:jazzy-ros-base"
ROS_DISTRO = "jazzy"
#: The four nodes: (package, executable).
NODES = {("replay", "replay_node"), ("hiergame_planner", "game_builder"),
         ("hiergame_planner", "solver"), ("hiergame_planner", "recorder")}
#: The parameters each node takes (game_builder also takes dotted config parameters).
NODE_PARAMETERS = {
    "replay_node": {"dataset", "rate", "start", "end", "loop", "config"},
    "game_builder": {"config", "ego", "use_sim_time"},
    "solver": {"config", "models", "ego", "use_sim_time"},
    "recorder": {"config", "out", "use_sim_time"},
}
#: The Python type each parameter has (its value on the command line must parse to it).
PARAMETER_TYPES = {"dataset": str, "rate": str, "start": float, "end": float, "loop": bool,
                   "config": str, "models": list, "ego": int, "out": str, "use_sim_time": bool}
LAUNCH_PARAMETERS = set(PARAMETER_TYPES)
LAUNCH_ARGUMENTS = {"dataset", "rate", "start", "end", "out", "config", "models", "ego",
                    "use_sim_time"}
#: requirements.txt extras of the ROS wheels -> the apt package that provides them.
ROS_EXTRAS = {"fastrtps": "rmw-fastrtps-cpp"}
#: rosdep keys of package.xml files that map to a differently named PyPI project.
ROSDEP_TO_PIP = {"python3-yaml": "pyyaml"}


# --------------------------------------------------------------------------------------------
# Parsing helpers
# --------------------------------------------------------------------------------------------

def normalize(name: str) -> str:
    """PEP 503 name normalisation."""
    return re.sub(r"[-_.]+", "-", name).lower()


def parse_requirement(text: str) -> tuple[str, frozenset, str | None]:
    """``(normalized name, extras, pinned version or None)`` of one requirement string."""
    m = re.fullmatch(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(?:\[([^\]]*)\])?\s*(.*?)\s*", text)
    assert m, f"cannot parse the requirement {text!r}"
    name, extras, spec = m.group(1), m.group(2) or "", m.group(3)
    pin = re.fullmatch(r"==\s*([A-Za-z0-9.+!_-]+)", spec)
    return (normalize(name), frozenset(e.strip() for e in extras.split(",") if e.strip()),
            pin.group(1) if pin else None)


def read_requirements(path: Path) -> dict[str, tuple[frozenset, str | None]]:
    reqs = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        assert not line.startswith("-"), f"{path.name}: options are not expected here: {line}"
        name, extras, pin = parse_requirement(line)
        assert name not in reqs, f"{path.name}: {name} listed twice"
        reqs[name] = (extras, pin)
    return reqs


@lru_cache(maxsize=None)
def dockerfile() -> tuple[tuple[str, str], ...]:
    """The Dockerfile as ``(INSTRUCTION, arguments)``: continuations joined, comments dropped."""
    instructions, current = [], ""
    for raw in DOCKERFILE.read_text(encoding="utf-8").splitlines():
        stripped = raw.strip()
        if stripped.startswith("#") or (not stripped and not current):
            continue
        if stripped.endswith("\\"):
            current += stripped[:-1] + " "
            continue
        current += stripped
        word, _, rest = current.strip().partition(" ")
        instructions.append((word.upper(), rest.strip()))
        current = ""
    assert not current, "the Dockerfile ends inside a line continuation"
    return tuple(instructions)


def instructions(kind: str) -> list[str]:
    return [args for word, args in dockerfile() if word == kind]


def exec_form(args: str, what: str) -> list[str]:
    assert args.startswith("["), f"{what} must use the exec (JSON) form: {args}"
    value = json.loads(args)
    assert isinstance(value, list) and all(isinstance(v, str) for v in value), what
    return value


def dockerfile_env() -> dict[str, str]:
    """Variables set by ENV (``KEY=VALUE`` forms), expanded in order."""
    env: dict[str, str] = {"PATH": "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"}
    for args in instructions("ENV"):
        for token in shlex.split(args):
            assert "=" in token, f"use ENV KEY=VALUE: {args}"
            key, value = token.split("=", 1)
            env[key] = expand(value, env)
    return env


def expand(text: str, env: dict[str, str]) -> str:
    return re.sub(r"\$\{?([A-Za-z_][A-Za-z0-9_]*)\}?", lambda m: env.get(m.group(1), m.group(0)),
                  text)


def shell_commands(script: str) -> list[list[str]]:
    """The simple commands of a shell script line (split on && || ; | and newlines)."""
    commands = []
    for part in re.split(r"&&|\|\||;|\||\n", script):
        try:
            tokens = shlex.split(part, comments=True)
        except ValueError:
            continue
        if tokens:
            commands.append(tokens)
    return commands


def run_commands() -> list[list[str]]:
    env = dockerfile_env()
    return [[expand(t, env) for t in cmd] for run in instructions("RUN")
            for cmd in shell_commands(run)]


def pip_installs() -> list[str]:
    """Every requirement a ``pip install`` of the Dockerfile names (``-r`` files followed)."""
    value_options = {"-c", "--constraint", "-i", "--index-url", "--extra-index-url", "-f",
                     "--find-links", "-t", "--target", "--prefix", "--root", "--python-version",
                     "--platform"}
    found = []
    for cmd in run_commands():
        names = [PurePosixPath(t).name for t in cmd]
        if "install" not in cmd or not any(n.startswith("pip") for n in names):
            continue
        args = cmd[cmd.index("install") + 1:]
        i = 0
        while i < len(args):
            token = args[i]
            if token in ("-r", "--requirement"):
                path = container_to_repo(args[i + 1])
                assert path is not None and path.is_file(), f"pip -r {args[i + 1]}: no such file"
                found += [line.split("#", 1)[0].strip()
                          for line in path.read_text(encoding="utf-8").splitlines()
                          if line.split("#", 1)[0].strip()]
                i += 2
            elif token in value_options:
                i += 2
            elif token in ("-e", "--editable"):
                i += 2
            elif token.startswith("-") or token.startswith((".", "/")):
                i += 1
            else:
                found.append(token)
                i += 1
    return found


def apt_installs() -> set[str]:
    packages = set()
    for cmd in run_commands():
        if cmd and PurePosixPath(cmd[0]).name in ("apt-get", "apt") and "install" in cmd:
            packages |= {t.split("=", 1)[0] for t in cmd[cmd.index("install") + 1:]
                         if not t.startswith("-")}
    return packages


def app_dir() -> str:
    """Where ``COPY . DEST`` puts the repository in the image."""
    dests = [copy_args(args)[1] for args in instructions("COPY") if copy_args(args)[0] == ["."]]
    assert len(dests) == 1, "expected exactly one `COPY . DEST` of the repository"
    return str(PurePosixPath(dests[0]))


def copy_args(args: str) -> tuple[list[str], str]:
    tokens = json.loads(args) if args.startswith("[") else shlex.split(args)
    tokens = [t for t in tokens if not t.startswith("--")]
    assert len(tokens) >= 2, f"COPY/ADD needs a source and a destination: {args}"
    return tokens[:-1], tokens[-1]


def container_to_repo(path: str) -> Path | None:
    """The repository file behind an image path under the COPY destination, else None."""
    app = app_dir()
    posix = PurePosixPath(path)
    if not posix.is_absolute():
        posix = PurePosixPath(app) / posix
    try:
        rel = posix.relative_to(app)
    except ValueError:
        return None
    return ROOT.joinpath(*rel.parts)


# setup.py, read with ast ----------------------------------------------------------------------

def workspace_packages() -> dict[str, Path]:
    """Package name (package.xml) -> source directory, for every package of ros2_ws/src."""
    packages = {}
    for entry in sorted(WORKSPACE_SRC.iterdir()):
        assert entry.exists(), f"{entry}: a broken symlink"
        # like colcon: a folder without package.xml holds packages (replay/: data/ and node/)
        manifests = [entry / "package.xml"] if (entry / "package.xml").is_file() else sorted(
            entry.glob("*/package.xml"))
        assert manifests, f"{entry}: no package.xml, nor packages inside"
        for manifest in manifests:
            name = re.search(r"<name>\s*([^<\s]+)\s*</name>",
                             manifest.read_text(encoding="utf-8"))
            assert name, f"{manifest}: no <name>"
            packages[name.group(1)] = manifest.parent.resolve()
    return packages


def _setup_call(path: Path) -> tuple[ast.Call, dict]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    constants = {}
    for node in tree.body:
        if (isinstance(node, ast.Assign) and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Name) and isinstance(node.value, ast.Constant)):
            constants[node.targets[0].id] = node.value.value
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and "setup" in (getattr(n.func, "id", None), getattr(n.func, "attr", None))]
    assert len(calls) == 1, f"{path}: expected one setup(...) call"
    return calls[0], constants


def _evaluate(node: ast.AST, constants: dict, base: Path):
    """Literal values, module constants, ``+`` and ``glob(...)`` / ``os.path.join(...)``."""
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name) and node.id in constants:
        return constants[node.id]
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_evaluate(e, constants, base) for e in node.elts]
    if isinstance(node, ast.Dict):
        return {_evaluate(k, constants, base): _evaluate(v, constants, base)
                for k, v in zip(node.keys, node.values)}
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return _evaluate(node.left, constants, base) + _evaluate(node.right, constants, base)
    if isinstance(node, ast.Call):
        func = ast.unparse(node.func)
        args = [_evaluate(a, constants, base) for a in node.args]
        if func in ("glob", "glob.glob"):
            return sorted(glob.glob(args[0], root_dir=base))
        if func == "os.path.join":
            return os.path.join(*args)
    raise AssertionError(f"cannot evaluate {ast.unparse(node)!r} statically")


def setup_keyword(package_dir: Path, keyword: str):
    call, constants = _setup_call(package_dir / "setup.py")
    for kw in call.keywords:
        if kw.arg == keyword:
            return _evaluate(kw.value, constants, package_dir)
    return None


def console_scripts(package_dir: Path) -> dict[str, str]:
    """``{executable: "module:function"}`` of a setup.py's console_scripts."""
    entry_points = setup_keyword(package_dir, "entry_points") or {}
    scripts = {}
    for spec in entry_points.get("console_scripts", []):
        name, _, target = spec.partition("=")
        scripts[name.strip()] = target.strip()
    return scripts


def installed_data_files(package_dir: Path) -> dict[str, set[str]]:
    """``{install directory: {file names}}`` of a setup.py's data_files (globs expanded)."""
    installed: dict[str, set[str]] = {}
    for dest, sources in setup_keyword(package_dir, "data_files") or []:
        for source in sources:
            assert (package_dir / source).is_file(), \
                f"{package_dir.name}: data file {source} missing"
            installed.setdefault(str(PurePosixPath(dest)), set()).add(PurePosixPath(source).name)
    return installed


def check_image_path(path: str) -> None:
    """An image path under the repository copy: a source file, or what colcon installs."""
    repo = container_to_repo(path)
    assert repo is not None, f"{path} is outside the copied repository"
    rel = PurePosixPath(path).relative_to(app_dir())
    install = PurePosixPath("ros2_ws", "install")
    if rel.parts[:2] != install.parts:
        assert repo.exists(), f"{path}: {repo.relative_to(ROOT)} does not exist in the repository"
        return
    parts = rel.parts[2:]
    packages = workspace_packages()
    if len(parts) == 1:
        assert parts[0] in {"setup.bash", "setup.sh", "local_setup.bash", "local_setup.sh"}, path
        assert packages, "ros2_ws/src holds no package"
        return
    pkg = parts[0]
    assert pkg in packages, f"{path}: {pkg} is not a package of ros2_ws/src"
    if len(parts) == 4 and parts[1] == "lib" and parts[2] == pkg:
        assert parts[3] in console_scripts(packages[pkg]), \
            f"{path}: {parts[3]} is not a console script of {pkg}/setup.py"
        return
    if len(parts) >= 4 and parts[1] == "share" and parts[2] == pkg:
        directory = str(PurePosixPath(*parts[1:-1]))
        installed = installed_data_files(packages[pkg])
        assert parts[-1] in installed.get(directory, set()), \
            f"{path}: {pkg}/setup.py installs no {parts[-1]} into {directory} ({installed})"
        return
    raise AssertionError(f"{path}: not a path colcon installs for {pkg}")


def image_paths(text: str) -> set[str]:
    app = re.escape(app_dir())
    return {m.group(0).rstrip(".,;:'\")") for m in re.finditer(app + r"(?:/[\w.+-]+)+", text)}


# .dockerignore ------------------------------------------------------------------------------

def dockerignore_rules() -> list[tuple[bool, re.Pattern]]:
    rules = []
    if not DOCKERIGNORE.is_file():
        return rules
    for line in DOCKERIGNORE.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        negate = line.startswith("!")
        pattern = line[1:] if negate else line
        pattern = str(PurePosixPath(pattern.strip("/")))
        regex = ""
        for part in pattern.split("/"):
            if part == "**":
                regex += "(?:[^/]+/)*"
                continue
            piece = "".join("[^/]*" if c == "*" else "[^/]" if c == "?" else re.escape(c)
                            for c in part)
            regex += piece + "/"
        rules.append((negate, re.compile(regex[:-1] if regex.endswith("/") else regex)))
    return rules


def dockerignored(rel: str) -> bool:
    """Whether Docker leaves ``rel`` (a repository path) out of the build context."""
    parts = rel.split("/")
    ignored = False
    for negate, regex in dockerignore_rules():
        if any(regex.fullmatch("/".join(parts[:k])) for k in range(1, len(parts) + 1)):
            ignored = not negate
    return ignored


# compose --------------------------------------------------------------------------------------

def interpolate(text: str) -> str:
    """Compose variable interpolation with every variable unset (``${VAR:-default}`` -> default)."""
    text = re.sub(r"\$\{([A-Za-z_][A-Za-z0-9_]*)(?::?([-?]))?([^}]*)\}",
                  lambda m: m.group(3) if m.group(2) == "-" else "", text)
    return text.replace("$$", "$")


@lru_cache(maxsize=None)
def compose() -> dict:
    return yaml.safe_load(COMPOSE.read_text(encoding="utf-8"))


def command_tokens(command) -> list[str]:
    tokens = shlex.split(command) if isinstance(command, str) else list(command)
    return [interpolate(str(t)) for t in tokens]


def ros_parameters(tokens: list[str]) -> dict[str, str]:
    """``-p name:=value`` pairs after ``--ros-args``."""
    assert "--ros-args" in tokens, f"no --ros-args in {tokens}"
    args = tokens[tokens.index("--ros-args") + 1:]
    params = {}
    for flag, value in zip(args, args[1:]):
        if flag in ("-p", "--param"):
            name, sep, text = value.partition(":=")
            assert sep, f"malformed parameter {value!r}"
            assert name not in params, f"parameter {name} given twice"
            params[name] = text
    return params


def inside(path: str, mount: str) -> bool:
    """``path`` is strictly below ``mount``: a bag directory must not exist yet (never
    overwritten), and a mount point always exists."""
    return PurePosixPath(mount) in PurePosixPath(path).parents


# nodes: the parameters they declare, read with ast -------------------------------------------

DECLARE_TYPES = {"declare_int": int, "declare_float": float}


def declared_parameters(pkg: str, exe: str) -> dict[str, type | None]:
    """``{name: type}`` a node declares: its module and the modules it imports from the same
    repository (``hiergame_planner.nodes.common``), via ``declare_value/int/float/parameter``.
    The type is that of the literal default (None when not literal)."""
    packages = workspace_packages()
    module = console_scripts(packages[pkg])[exe].partition(":")[0]
    pending, seen, declared = [module], set(), {"use_sim_time": bool}
    while pending:
        name = pending.pop()
        if name in seen:
            continue
        seen.add(name)
        top = name.split(".")[0]
        if top not in packages:
            continue
        path = packages[top].joinpath(*name.split(".")).with_suffix(".py")
        if not path.is_file():
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                base = name.split(".")[:len(name.split(".")) - node.level]
                pending.append(".".join(base + [node.module]) if node.level else node.module)
            if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr in ("declare_value", "declare_int", "declare_float",
                                           "declare_parameter")
                    and node.args and isinstance(node.args[0], ast.Constant)):
                continue
            kind = DECLARE_TYPES.get(node.func.attr)
            if kind is None and len(node.args) > 1:
                try:
                    kind = type(ast.literal_eval(node.args[1]))
                except ValueError:
                    kind = None
            declared[node.args[0].value] = kind
    return declared


def check_declared(pkg: str, exe: str, params: set[str], where: str) -> None:
    declared = declared_parameters(pkg, exe)
    for param in params:
        if exe == "game_builder" and "." in param:
            continue  # dotted config parameters, declared from the config's sections
        assert param in declared, f"{where}: {exe} declares no parameter {param}"
        kind = declared[param]
        assert kind is None or kind is PARAMETER_TYPES[param], \
            f"{where}: {exe} declares {param} as {kind.__name__}, not {PARAMETER_TYPES[param]}"


# --------------------------------------------------------------------------------------------
# Dockerfile
# --------------------------------------------------------------------------------------------

def test_base_image_is_ros_jazzy_ros_base():
    froms = instructions("FROM")
    assert len(froms) == 1, f"expected one stage, got FROM {froms}"
    image = froms[0].split()[0]
    assert image.split("@", 1)[0] == BASE_IMAGE, f"base image {image}, expected {BASE_IMAGE}"


def test_copy_sources_exist_and_are_in_the_build_context():
    copies = [(kind, args) for kind, args in dockerfile() if kind in ("COPY", "ADD")]
    assert copies, "the Dockerfile copies nothing"
    for kind, args in copies:
        assert "--from" not in args, f"{kind} {args}: multi-stage copies are not expected"
        sources, _ = copy_args(args)
        for source in sources:
            assert not re.match(r"^[a-z]+://", source), f"{kind} {source}: remote sources"
            matches = glob.glob(source, root_dir=ROOT)
            assert matches, f"{kind} {source}: nothing in the repository matches"
            for match in matches:
                rel = os.path.normpath(match)
                if rel != ".":
                    assert not dockerignored(rel), f"{kind} {source}: excluded by .dockerignore"


def test_dockerignore_keeps_every_tracked_file_and_the_workspace():
    needed = ["docker/entrypoint.sh", "hiergame_planner/launch/hiergame.launch.py",
              "hiergame_planner/setup.py", "replay/data/setup.py", "replay/node/setup.py",
              "hiergame_msgs_py/setup.py"]
    needed += [str(p.relative_to(ROOT)) for p in WORKSPACE_SRC.iterdir()]
    needed += [str(p.resolve().relative_to(ROOT)) for p in WORKSPACE_SRC.iterdir()
               if p.is_symlink()]
    try:
        tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                                 check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        tracked = []  # not a git checkout: the explicit list above still applies
    excluded = [rel for rel in needed + tracked if dockerignored(rel)]
    assert not excluded, f".dockerignore excludes files the image needs: {excluded[:10]}"
    for artefact in (".venv", ".git", "ros2_ws/build", "ros2_ws/install",
                     "hiergame_planner/hiergame_planner.egg-info"):
        assert dockerignored(artefact), f".dockerignore should exclude {artefact}"


def test_repository_paths_named_by_the_image_exist():
    texts = [DOCKERFILE.read_text(encoding="utf-8"), ENTRYPOINT.read_text(encoding="utf-8"),
             COMPOSE.read_text(encoding="utf-8")]
    paths = set().union(*(image_paths(interpolate(t)) for t in texts))
    assert paths, "no image path found (is the COPY destination right?)"
    for path in sorted(paths):
        check_image_path(path)


def test_entrypoint_sources_ros_and_the_workspace_then_runs_the_command():
    entrypoint = exec_form(instructions("ENTRYPOINT")[-1], "ENTRYPOINT")
    repo = container_to_repo(entrypoint[0])
    assert repo == ENTRYPOINT, f"ENTRYPOINT {entrypoint[0]} is not docker/entrypoint.sh"
    text = ENTRYPOINT.read_text(encoding="utf-8")
    assert text.startswith("#!/usr/bin/env bash") or text.startswith("#!/bin/bash")
    assert os.access(ENTRYPOINT, os.X_OK) or any(
        "chmod" in cmd and entrypoint[0] in cmd for cmd in run_commands()), \
        "the entrypoint is not executable"
    ros_setup = f"/opt/ros/{ROS_DISTRO}/setup.bash"
    ws_setup = f"{app_dir()}/ros2_ws/install/setup.bash"
    assert ros_setup in text and ws_setup in text
    assert text.index(ros_setup) < text.index(ws_setup), "the overlay must come after ROS"
    assert re.search(r'exec "\$\{?@', text), "the entrypoint must exec its arguments"
    distros = set(re.findall(r"/opt/ros/([a-z]+)", DOCKERFILE.read_text() + text))
    assert distros == {ROS_DISTRO}, f"ROS distributions named: {distros}"


def test_pip_requirements_match_requirements_txt():
    native = read_requirements(REQUIREMENTS)
    image = {}
    for text in pip_installs():
        name, extras, pin = parse_requirement(text)
        assert pin is not None, f"the image installs {text} unpinned"
        assert name not in image, f"the image installs {name} twice"
        image[name] = (extras, pin)
    assert image, "the image pip-installs nothing"
    for name, (extras, pin) in image.items():
        assert not name.startswith("ros-"), f"{name}: ROS comes from apt in the image"
        assert name in native, f"the image installs {name}, which requirements.txt does not pin"
        assert pin == native[name][1], \
            f"{name}: image pins {pin}, requirements.txt pins {native[name][1]}"
        assert extras == native[name][0], f"{name}: extras differ"
    missing = sorted(n for n in native if not n.startswith("ros-") and n not in image)
    assert not missing, f"requirements.txt pins {missing}, which the image does not install"


def test_ros_wheels_and_package_dependencies_have_image_counterparts():
    apt = apt_installs()
    pip = {parse_requirement(t)[0] for t in pip_installs()}
    for name, (extras, _) in read_requirements(REQUIREMENTS).items():
        if name.startswith(f"ros-{ROS_DISTRO}-"):
            assert name in apt, f"requirements.txt's {name} wheel has no apt package in the image"
            for extra in extras:
                assert extra in ROS_EXTRAS, f"{name}[{extra}]: unknown extra"
                assert f"ros-{ROS_DISTRO}-{ROS_EXTRAS[extra]}" in apt
        elif name.startswith("ros-"):
            raise AssertionError(f"{name}: a ROS wheel of another distribution")
    assert {p for p in apt if p.startswith("ros-")} <= {p for p in apt
                                                         if p.startswith(f"ros-{ROS_DISTRO}-")}
    packages = workspace_packages()
    tags = r"(?:build_|buildtool_|exec_|test_|build_export_)?depend"
    for pkg, directory in packages.items():
        text = (directory / "package.xml").read_text(encoding="utf-8")
        for dep in re.findall(rf"<{tags}>\s*([^<\s]+)\s*</{tags}>", text):
            if dep in packages:
                continue
            if dep.startswith("python3-"):
                pip_name = ROSDEP_TO_PIP.get(dep, normalize(dep.removeprefix("python3-")))
                assert pip_name in pip, f"{pkg}: {dep} is not pip-installed in the image"
            else:
                apt_name = f"ros-{ROS_DISTRO}-{dep.replace('_', '-')}"
                assert apt_name in apt, f"{pkg}: {dep} needs {apt_name} in the image"


def test_the_workspace_is_built_with_the_venv_interpreter():
    env = dockerfile_env()
    venvs = [cmd for cmd in run_commands() if "venv" in cmd and "-m" in cmd]
    assert venvs, "no venv is created"
    venv_cmd = venvs[0]
    assert "--system-site-packages" in venv_cmd, "the venv must see the system rclpy"
    venv = venv_cmd[-1]
    assert env["PATH"].split(":")[0] == f"{venv}/bin", "the venv must be first on PATH"
    text = DOCKERFILE.read_text(encoding="utf-8")
    assert f"#!{venv}/bin/python" in text and f"{venv}/bin/colcon" in expand(text, env), \
        "colcon must run under the venv's python (the executables' shebang)"
    builds = [run for run in instructions("RUN") if "colcon build" in run]
    assert len(builds) == 1, "expected one RUN with colcon build"
    build = expand(builds[0], env)
    assert build.index(f"/opt/ros/{ROS_DISTRO}/setup.bash") < build.index("colcon build")
    assert re.search(r"cd\s+(\S*/)?ros2_ws\b", build), "colcon build must run in ros2_ws"
    assert f"-DPython3_EXECUTABLE={venv}/bin/python" in build


def test_hiergame_on_path_is_the_installed_console_script():
    links = [cmd for cmd in run_commands() if cmd[:2] == ["ln", "-s"] or cmd[:2] == ["ln", "-sf"]]
    targets = {PurePosixPath(cmd[-1]).name: cmd[-2] for cmd in links}
    assert "hiergame" in targets, "nothing puts `hiergame` on PATH"
    link = next(cmd[-1] for cmd in links if PurePosixPath(cmd[-1]).name == "hiergame")
    assert str(PurePosixPath(link).parent) in dockerfile_env()["PATH"].split(":")
    check_image_path(targets["hiergame"])


def test_cmd_runs_the_harness_with_flags_the_cli_has():
    cmd = exec_form(instructions("CMD")[-1], "CMD")
    assert cmd[:2] == ["hiergame", "run"], f"CMD {cmd} is not `hiergame run ...`"
    volumes = set()
    for args in instructions("VOLUME"):
        volumes |= set(json.loads(args) if args.startswith("[") else args.split())
    out = cmd[cmd.index("--out") + 1] if "--out" in cmd else None
    assert out and any(inside(out, v) for v in volumes), \
        f"CMD writes to {out}, which is not a new directory inside a VOLUME ({volumes})"
    from hiergame_planner.cli import build_parser
    try:
        args = build_parser().parse_args(cmd[1:])
    except SystemExit as exc:
        raise AssertionError(f"`{' '.join(cmd)}` does not parse with the hiergame CLI") from exc
    assert args.command == "run" and args.dataset == "default" and args.out == out


# --------------------------------------------------------------------------------------------
# Entry points, compose
# --------------------------------------------------------------------------------------------

def test_entry_point_modules_exist():
    for pkg, directory in workspace_packages().items():
        if not (directory / "setup.py").is_file():
            continue
        for exe, target in console_scripts(directory).items():
            module, _, function = target.partition(":")
            path = directory.joinpath(*module.split(".")).with_suffix(".py")
            assert path.is_file(), f"{pkg}: console script {exe} -> {module}: no {path}"
            tree = ast.parse(path.read_text(encoding="utf-8"))
            names = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
            assert function in names, f"{pkg}: {module} defines no {function}()"


def test_compose_runs_exactly_the_four_nodes():
    services = compose()["services"]
    assert set(services) == {"replay", "game_builder", "solver", "recorder"}, set(services)
    packages = workspace_packages()
    run = set()
    for name, service in services.items():
        tokens = command_tokens(service["command"])
        assert tokens[:2] == ["ros2", "run"], f"{name}: command is not `ros2 run ...`"
        pkg, exe = tokens[2], tokens[3]
        assert pkg in packages, f"{name}: {pkg} is not a package of ros2_ws/src"
        assert exe in console_scripts(packages[pkg]), \
            f"{name}: {exe} is not a console script of {pkg}/setup.py"
        run.add((pkg, exe))
    assert run == NODES, run


def test_compose_parameters_have_known_names_and_types():
    for name, service in compose()["services"].items():
        tokens = command_tokens(service["command"])
        exe = tokens[3]
        for param, text in ros_parameters(tokens).items():
            dotted = exe == "game_builder" and "." in param
            assert param in NODE_PARAMETERS[exe] or dotted, f"{name}: unknown parameter {param}"
            if dotted:
                continue
            value = yaml.safe_load(text)
            expected = PARAMETER_TYPES[param]
            assert type(value) is expected, (f"{name}: {param}:={text} is a "
                                             f"{type(value).__name__}, the node takes "
                                             f"{expected.__name__} (quote strings: '...')")
        params = ros_parameters(tokens)
        check_declared(tokens[2], exe, set(params), f"compose service {name}")
        if exe == "replay_node":
            assert "use_sim_time" not in params, "the replay node is the clock source"
        else:
            assert yaml.safe_load(params.get("use_sim_time", "false")) is True, \
                f"{name} must run on the replayed /clock"


def test_compose_services_share_image_domain_network_and_out_volume():
    services = compose()["services"]
    images = {s.get("image") for s in services.values()}
    assert len(images) == 1 and None not in images, f"one image for all nodes: {images}"
    builds = [s["build"] for s in services.values() if "build" in s]
    assert builds, "no service builds the image"
    for build in builds:
        context = (COMPOSE.parent / build["context"]).resolve()
        assert context == ROOT, f"build context {context} is not the repository root"
        assert (context / build.get("dockerfile", "Dockerfile")).resolve() == DOCKERFILE
    domains = {str((s.get("environment") or {}).get("ROS_DOMAIN_ID")) for s in services.values()}
    assert len(domains) == 1 and "None" not in domains, f"ROS_DOMAIN_ID differs: {domains}"
    networks = {json.dumps(s.get("network_mode") or sorted(s.get("networks") or []))
                for s in services.values()}
    assert len(networks) == 1, f"the nodes are on different networks: {networks}"
    recorder = services["recorder"]
    out = yaml.safe_load(ros_parameters(command_tokens(recorder["command"]))["out"])
    mounts = [interpolate(str(v)).split(":")[1] for v in recorder.get("volumes", [])]
    assert any(inside(out, m) for m in mounts), \
        f"the recorder writes {out}, which is not a new directory inside a volume ({mounts})"


# --------------------------------------------------------------------------------------------
# The launch file
# --------------------------------------------------------------------------------------------

@lru_cache(maxsize=None)
def launch_tree() -> ast.Module:
    return ast.parse(LAUNCH.read_text(encoding="utf-8"), filename=str(LAUNCH))


def _calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and (getattr(n.func, "id", None) == name or getattr(n.func, "attr", None) == name)]


def _first_string(call: ast.Call, keyword: str) -> str | None:
    for kw in call.keywords:
        if kw.arg == keyword and isinstance(kw.value, ast.Constant):
            return kw.value.value
    if call.args and isinstance(call.args[0], ast.Constant):
        return call.args[0].value
    return None


def _dict_keys(node: ast.AST, function: ast.AST) -> set[str]:
    """The constant keys of a dict literal or of a dict variable built in ``function``."""
    if isinstance(node, ast.Dict):
        keys = set()
        for key in node.keys:
            assert isinstance(key, ast.Constant), f"non-constant parameter name {ast.unparse(node)}"
            keys.add(key.value)
        return keys
    assert isinstance(node, ast.Name), f"parameters entry {ast.unparse(node)} is not analysable"
    keys: set[str] = set()
    for stmt in ast.walk(function):
        if isinstance(stmt, ast.Assign):
            for target in stmt.targets:
                if isinstance(target, ast.Name) and target.id == node.id:
                    keys |= _dict_keys(stmt.value, function)
                elif (isinstance(target, ast.Subscript) and isinstance(target.value, ast.Name)
                      and target.value.id == node.id):
                    assert isinstance(target.slice, ast.Constant), ast.unparse(target)
                    keys.add(target.slice.value)
    assert keys, f"no dict assigned to {node.id}"
    return keys


def launch_nodes() -> list[tuple[str, str, set[str]]]:
    """``(package, executable, parameter names)`` of every Node(...) of the launch file."""
    tree = launch_tree()
    enclosing: dict[ast.AST, ast.AST] = {}
    for function in [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]:
        for node in ast.walk(function):
            enclosing[node] = function  # inner functions are walked later and win
    nodes = []
    for call in _calls(tree, "Node"):
        function = enclosing.get(call, tree)
        kwargs = {kw.arg: kw.value for kw in call.keywords}
        pkg, exe = kwargs.get("package"), kwargs.get("executable")
        assert isinstance(pkg, ast.Constant) and isinstance(exe, ast.Constant), \
            f"Node(...) at line {call.lineno}: package and executable must be literals"
        params: set[str] = set()
        parameters = kwargs.get("parameters")
        if parameters is not None:
            assert isinstance(parameters, ast.List), f"line {call.lineno}: parameters=[...]"
            for entry in parameters.elts:
                params |= _dict_keys(entry, function)
        nodes.append((pkg.value, exe.value, params))
    return nodes


def test_launch_file_parses_and_declares_its_arguments():
    tree = launch_tree()
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in functions
    declared = {}
    for call in _calls(tree, "DeclareLaunchArgument"):
        name = _first_string(call, "name")
        assert name, f"DeclareLaunchArgument at line {call.lineno}: the name must be a literal"
        declared[name] = call
    assert LAUNCH_ARGUMENTS <= set(declared), f"undeclared: {LAUNCH_ARGUMENTS - set(declared)}"
    default = {kw.arg: kw.value for kw in declared["use_sim_time"].keywords}.get("default_value")
    assert isinstance(default, ast.Constant) and default.value == "true"
    used = {_first_string(c, "variable_name") for c in _calls(tree, "LaunchConfiguration")}
    used |= {c.args[1].value for c in _calls(tree, "_value") + _calls(tree, "_string")
             + _calls(tree, "_number") + _calls(tree, "_flag")
             if len(c.args) > 1 and isinstance(c.args[1], ast.Constant)}
    used.discard(None)
    assert used <= set(declared), f"launch configurations never declared: {used - set(declared)}"
    text = LAUNCH.read_text(encoding="utf-8")
    constants = {n.targets[0].id: n.value.value for n in tree.body
                 if isinstance(n, ast.Assign) and len(n.targets) == 1
                 and isinstance(n.targets[0], ast.Name) and isinstance(n.value, ast.Constant)}
    share = _calls(tree, "get_package_share_directory")
    assert share, "the config default must come from get_package_share_directory"
    for call in share:
        arg = call.args[0] if call.args else None
        value = constants.get(arg.id) if isinstance(arg, ast.Name) else getattr(arg, "value", None)
        assert value == "hiergame_planner", f"line {call.lineno}: share directory of {value}"
    assert '"config", "hiergame.yaml"' in text or "config/hiergame.yaml" in text
    imports = {alias.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
               for alias in n.names}
    imports |= {n.module.split(".")[0] for n in ast.walk(tree)
                if isinstance(n, ast.ImportFrom) and n.module}
    allowed = {"launch", "launch_ros", "ament_index_python", "os", "re", "typing", "__future__"}
    assert imports <= allowed, \
        f"`ros2 launch` runs the file under the system python (no venv): {imports - allowed}"


def test_launch_file_starts_the_four_nodes_with_known_parameters():
    nodes = launch_nodes()
    started = [(pkg, exe) for pkg, exe, _ in nodes]
    assert len(started) == len(NODES) and set(started) == NODES, started
    packages = workspace_packages()
    for pkg, exe, params in nodes:
        assert exe in console_scripts(packages[pkg]), f"{pkg}/setup.py declares no {exe}"
        assert params <= LAUNCH_PARAMETERS, f"{exe}: unknown {params - LAUNCH_PARAMETERS}"
        assert params <= NODE_PARAMETERS[exe], f"{exe} takes no {params - NODE_PARAMETERS[exe]}"
        assert "config" in params, f"{exe} gets no config"
        check_declared(pkg, exe, params, "the launch file")


def test_launch_file_and_config_are_installed():
    installed = installed_data_files(workspace_packages()["hiergame_planner"])
    assert "hiergame.launch.py" in installed.get("share/hiergame_planner/launch", set()), installed
    assert "hiergame.yaml" in installed.get("share/hiergame_planner/config", set()), \
        "no hiergame.yaml is installed into share/hiergame_planner/config"


def test_packages_support_the_image_python():
    for pkg, directory in workspace_packages().items():
        if not (directory / "setup.py").is_file():
            continue
        spec = setup_keyword(directory, "python_requires") or ""
        m = re.fullmatch(r">=\s*3\.(\d+)", spec.strip())
        assert m is None or int(m.group(1)) <= 12, f"{pkg}: python_requires {spec} excludes 3.12"
