"""The core imports no ROS: only ``hiergame_planner.nodes`` (with the replay node),
``hiergame_planner.harness`` and the message conversions (``hiergame_planner.msgs.convert`` and the
modules it re-exports, and ``msgs.rosidl``, their message builders; the thin adapters) may
import rclpy or generated messages; the data layer ``hiergame_data``, ``msgs.records`` and the
CLI's modules may not.
(``tests/test_layers.py`` checks the whole package graph statically.)"""
from __future__ import annotations

import subprocess
import sys

SCRIPT = r"""
import importlib, pkgutil, sys
import hiergame_data, hiergame_planner
conversions = ("convert", "common", "agents", "games", "decisions", "evaluation", "rosidl")
adapters = ("hiergame_planner.nodes", "hiergame_planner.harness") + tuple(
    f"hiergame_planner.msgs.{m}" for m in conversions)
names = []
for pkg in (hiergame_data, hiergame_planner):
    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        if not info.name.startswith(adapters):
            names.append(info.name)
            importlib.import_module(info.name)
ros = sorted(m for m in sys.modules if m.split(".")[0] in (
    "rclpy", "hiergame_msgs", "std_msgs", "builtin_interfaces", "visualization_msgs"))
print(len(names), ",".join(ros))
"""


def test_no_core_module_imports_ros(tmp_path):
    # a fresh interpreter, outside the repository (its package folders would shadow the code)
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         check=True, timeout=300, cwd=tmp_path).stdout.split()
    assert int(out[0]) > 60  # every core module was imported
    assert out[1:] == [], f"ROS modules imported by the core: {out[1:]}"
