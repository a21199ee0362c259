"""The colcon workspace ``ros2_ws`` and how to use it from the venv without sourcing it.

DESIGN.md 3: the interface package ``hiergame_msgs`` is built by ``colcon build`` from the PyPI
wheels (``make setup``).  Two things make the built package usable from the venv's Python:

* a ``.pth`` file in the venv's site-packages (written by ``make setup`` through
  ``python -m hiergame_msgs_py.workspace write-pth``) that puts the generated Python package
  ``install/hiergame_msgs/lib/python3.X/site-packages`` on ``sys.path`` and prepends
  ``install/hiergame_msgs/lib`` to ``LD_LIBRARY_PATH``.  The C type-support dispatch of rclpy
  ``dlopen``s ``libhiergame_msgs__rosidl_typesupport_fastrtps_c.so`` by bare name, so only
  ``LD_LIBRARY_PATH`` finds it (an RPATH on our libraries does not: the caller is
  ``librcutils``).  ``LD_LIBRARY_PATH`` is read once at process start; it works here because
  the wheels' own ``ros_wheels_bootstrapper.pth`` re-executes the interpreter with the ROS
  library directories added to whatever ``LD_LIBRARY_PATH`` holds at that moment, and ``.pth``
  files run in name order: :data:`PTH_NAME` sorts before it.
* for child processes run the way ``ros2 run`` would (``install/<pkg>/lib/<pkg>/<exe>``),
  :func:`ros_environment` gives exactly the environment of
  ``export AMENT_PREFIX_PATH=$VIRTUAL_ENV; source ros2_ws/install/setup.bash`` and
  :func:`executable` resolves an executable through the ament index like ``ros2 run``.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import sysconfig
from pathlib import Path
from typing import Mapping, Sequence

#: The repository root (this file is hiergame_msgs_py/hiergame_msgs_py/workspace.py).
REPO_ROOT = Path(__file__).resolve().parents[2]
#: The colcon workspace and its install space.
WORKSPACE = REPO_ROOT / "ros2_ws"
INSTALL = WORKSPACE / "install"
#: The rosidl interface package and the directory of its .msg files (the one source of truth).
MSGS_PACKAGE = "hiergame_msgs"
MSG_SOURCE_DIR = WORKSPACE / "src" / MSGS_PACKAGE / "msg"
#: Name of the .pth file; it must sort before ``ros_wheels_bootstrapper.pth``.
PTH_NAME = "hiergame_ros2_ws.pth"
#: The wheels' bootstrapper .pth that re-executes Python with the ROS library path.
BOOTSTRAPPER_PTH = "ros_wheels_bootstrapper.pth"


class WorkspaceError(RuntimeError):
    """The workspace is not built, or an executable or package is not installed."""


def python_dir(prefix: Path) -> Path:
    """``<prefix>/lib/python3.X/site-packages``: where colcon installs a package's Python code."""
    return Path(prefix) / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" \
        / "site-packages"


def interface_prefix(install: Path = INSTALL) -> Path:
    """The install prefix of ``hiergame_msgs``."""
    return Path(install) / MSGS_PACKAGE


def is_built(install: Path = INSTALL) -> bool:
    """True when ``colcon build`` has installed the generated Python package of hiergame_msgs."""
    return (python_dir(interface_prefix(install)) / MSGS_PACKAGE / "msg" / "__init__.py").is_file()


def pth_text(install: Path = INSTALL) -> str:
    """The .pth lines: the generated package's directory, then the ``LD_LIBRARY_PATH`` hook.

    The hook only prepends the library directory when it is not already listed, so processes
    that inherit the environment do not grow it.
    """
    prefix = interface_prefix(Path(install).resolve())
    lib = str(prefix / "lib")
    hook = ("import os; _hg_lib = %r; _hg_old = os.environ.get('LD_LIBRARY_PATH', ''); "
            "_hg_lib in _hg_old.split(os.pathsep) or os.environ.__setitem__("
            "'LD_LIBRARY_PATH', os.pathsep.join(filter(None, (_hg_lib, _hg_old))))" % lib)
    return f"{python_dir(prefix)}\n{hook}\n"


def site_packages() -> Path:
    """The running interpreter's (the venv's) site-packages directory."""
    return Path(sysconfig.get_paths()["purelib"])


def write_pth(site: Path | None = None, install: Path = INSTALL) -> Path:
    """Write :data:`PTH_NAME` into ``site`` (default: this venv); returns its path."""
    site = site_packages() if site is None else Path(site)
    if PTH_NAME >= BOOTSTRAPPER_PTH:  # pragma: no cover - guards a rename of PTH_NAME
        raise WorkspaceError(f"{PTH_NAME} must sort before {BOOTSTRAPPER_PTH}")
    if not is_built(install):
        raise WorkspaceError(f"{interface_prefix(install)} has no generated Python package; "
                             f"run `colcon build` in {WORKSPACE} first (make setup)")
    path = site / PTH_NAME
    path.write_text(pth_text(install))
    return path


def ros_environment(base: Mapping[str, str] | None = None, install: Path = INSTALL,
                    venv: Path | None = None) -> dict[str, str]:
    """The environment after ``export AMENT_PREFIX_PATH=<venv>; source install/setup.bash``.

    ``base`` is the starting environment (default ``os.environ``), ``venv`` the prefix of the
    ROS wheels (default ``sys.prefix``).  Computed by running bash, so it is exactly what a
    shell user gets (AMENT_PREFIX_PATH, PYTHONPATH, LD_LIBRARY_PATH of every package).
    """
    setup = Path(install) / "setup.bash"
    if not setup.is_file():
        raise WorkspaceError(f"{setup} does not exist; build the workspace first (make setup)")
    env = dict(os.environ if base is None else base)
    env["AMENT_PREFIX_PATH"] = str(Path(sys.prefix if venv is None else venv))
    script = f'source "{setup}" && env -0'
    out = subprocess.run(["bash", "-c", script], env=env, check=True,
                         capture_output=True).stdout
    pairs = (item.split("=", 1) for item in out.decode().split("\0") if "=" in item)
    return {key: value for key, value in pairs}


def package_prefix(package: str, env: Mapping[str, str]) -> Path:
    """The prefix of ``package`` in the ament index of ``env`` (``get_package_prefix``)."""
    for prefix in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        marker = Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / package
        if prefix and marker.is_file():
            return Path(prefix)
    raise WorkspaceError(f"package {package!r} is not in the ament index of AMENT_PREFIX_PATH="
                         f"{env.get('AMENT_PREFIX_PATH', '')!r}")


def executable(package: str, name: str, env: Mapping[str, str] | None = None) -> Path:
    """``get_package_prefix(package)/lib/package/name``, the file ``ros2 run`` executes."""
    env = ros_environment() if env is None else env
    path = package_prefix(package, env) / "lib" / package / name
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise WorkspaceError(f"no executable {name!r} in package {package!r} (looked for {path})")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m hiergame_msgs_py.workspace write-pth|env`` (used by ``make setup``)."""
    parser = argparse.ArgumentParser(prog="python -m hiergame_msgs_py.workspace",
                                     description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    pth = sub.add_parser("write-pth", help="write the .pth that makes hiergame_msgs importable")
    pth.add_argument("--site", type=Path, default=None, help="site-packages (default: this venv)")
    pth.add_argument("--install", type=Path, default=INSTALL, help="colcon install space")
    sub.add_parser("env", help="print the sourced workspace environment (KEY=VALUE lines)")
    args = parser.parse_args(argv)
    try:
        if args.command == "write-pth":
            print(f"wrote {write_pth(args.site, args.install)}")
        else:
            for key, value in sorted(ros_environment().items()):
                print(f"{key}={value}")
    except WorkspaceError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
