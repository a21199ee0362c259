"""Test helper: the built ROS 2 workspace (hiergame_msgs) or a clear skip.

``make setup`` builds ``ros2_ws`` with colcon and writes the venv's .pth that makes
``hiergame_msgs`` importable (see ``hiergame_msgs_py.workspace``).  Tests that need the
generated messages call :func:`require_interfaces` first: it skips, naming the command, only
when the workspace has never been built; a built workspace that does not import is a failure.
"""
from __future__ import annotations

import importlib

import pytest

from hiergame_msgs_py import workspace


def require_interfaces() -> None:
    """Skip unless ``ros2_ws`` is built; then ``hiergame_msgs.msg`` must import."""
    if not workspace.is_built():
        pytest.skip(f"the ROS 2 interface package is not built ({workspace.interface_prefix()} "
                    f"is missing): run `make setup`", allow_module_level=True)
    importlib.import_module("hiergame_msgs.msg")
