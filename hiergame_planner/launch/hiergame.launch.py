"""The four hiergame nodes of DESIGN.md 1 on one ROS graph.

    ros2 launch hiergame_planner hiergame.launch.py [dataset:=default|interaction:DIR]
        [rate:=1.0|max] [start:=-1] [end:=-1] [loop:=false] [out:=DIR] [config:=FILE.yaml]
        [models:=NAME,NAME,...] [ego:=-1] [use_sim_time:=true]

replay_node publishes /clock, the agents and the signals of the dataset; game_builder builds the
games, solver solves them with the behaviour models, recorder writes everything to the MCAP
bag ``out``.  The nodes that consume the replayed time run on it (``use_sim_time``); the replay
node is the clock source and never does.  ``config`` is the one hiergame YAML config, by default
the installed ``share/hiergame_planner/config/hiergame.yaml`` (``config:=''``: built-in
defaults).  ``models`` is a comma- or space-separated list of behaviour-model names (see
``hiergame models``); empty means all 30.

Every value is converted here to the parameter type the node declares (rate, dataset, config and
out stay strings even when they look like numbers), so a wrong value fails at launch with the
argument's name rather than as a parameter-type error inside a node.
"""
import os
import re
from typing import List

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = "hiergame_planner"

_TRUE = {"true", "1", "yes", "on"}
_FALSE = {"false", "0", "no", "off"}


def default_config() -> str:
    """The installed config: ``<share>/hiergame_planner/config/hiergame.yaml``."""
    return os.path.join(get_package_share_directory(PACKAGE), "config", "hiergame.yaml")


def _value(context, name: str) -> str:
    return LaunchConfiguration(name).perform(context).strip()


def _string(context, name: str) -> ParameterValue:
    """A string parameter that launch_ros must not re-read as YAML (``1.0`` stays ``"1.0"``)."""
    return ParameterValue(_value(context, name), value_type=str)


def _number(context, name: str, kind):
    """``kind(value)`` (int or float) of a launch argument, or an error naming it."""
    text = _value(context, name)
    try:
        return kind(text)
    except ValueError:
        what = "an integer" if kind is int else "a number"
        raise ValueError(f"launch argument {name}:={text!r} is not {what}") from None


def _flag(context, name: str) -> bool:
    """A true/false launch argument as a bool, or an error naming it."""
    text = _value(context, name).lower()
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise ValueError(f"launch argument {name}:={text!r} is not true or false")


def _models(context) -> list:
    """The ``models`` argument as a list of names (brackets and quotes tolerated)."""
    text = _value(context, "models").strip("[]")
    return [m.strip("'\"") for m in re.split(r"[,\s]+", text) if m.strip("'\"")]


def _nodes(context, *args, **kwargs):
    """The four nodes with typed parameters (an OpaqueFunction: ``models`` is optional)."""
    sim_time = _flag(context, "use_sim_time")
    solver_parameters = {
        "config": _string(context, "config"),
        "ego": _number(context, "ego", int),
        "use_sim_time": sim_time,
    }
    models = _models(context)
    if models:  # an empty string array has no type on the command line: leave the default
        solver_parameters["models"] = ParameterValue(models, value_type=List[str])
    return [
        Node(
            package="replay",
            executable="replay_node",
            output="screen",
            parameters=[{
                "dataset": _string(context, "dataset"),
                "rate": _string(context, "rate"),
                "start": _number(context, "start", float),
                "end": _number(context, "end", float),
                "loop": _flag(context, "loop"),
                "config": _string(context, "config"),
            }],
        ),
        Node(
            package="hiergame_planner",
            executable="game_builder",
            output="screen",
            parameters=[{
                "config": _string(context, "config"),
                "ego": _number(context, "ego", int),  # its games first: the plan's latency
                "use_sim_time": sim_time,
            }],
        ),
        Node(
            package="hiergame_planner",
            executable="solver",
            output="screen",
            parameters=[solver_parameters],
        ),
        Node(
            package="hiergame_planner",
            executable="recorder",
            output="screen",
            parameters=[{
                "config": _string(context, "config"),
                "out": _string(context, "out"),
                "use_sim_time": sim_time,
            }],
        ),
    ]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument(
            "dataset", default_value="default",
            description="dataset: default (the embedded generated scenario) or interaction:DIR"),
        DeclareLaunchArgument(
            "rate", default_value="1.0",
            description="replay speed: a real-time factor such as 1.0, or max"),
        DeclareLaunchArgument(
            "start", default_value="-1.0",
            description="first replayed time in seconds (-1: from the beginning)"),
        DeclareLaunchArgument(
            "end", default_value="-1.0",
            description="last replayed time in seconds (-1: to the end)"),
        DeclareLaunchArgument(
            "loop", default_value="false", description="replay the window again and again"),
        DeclareLaunchArgument(
            "out", default_value="out/bag", description="directory of the recorded MCAP bag"),
        DeclareLaunchArgument(
            "config", default_value=default_config(),
            description="hiergame YAML config ('' for the built-in defaults)"),
        DeclareLaunchArgument(
            "models", default_value="",
            description="behaviour models, comma- or space-separated ('' = all 30)"),
        DeclareLaunchArgument(
            "ego", default_value="-1", description="agent id of the ego vehicle (-1: none)"),
        DeclareLaunchArgument(
            "use_sim_time", default_value="true",
            description="run game_builder, solver and recorder on the replayed /clock"),
        OpaqueFunction(function=_nodes),
    ])
