"""Conversions between hiergame core dataclasses and ROS messages; MCAP recordings.

Modules (DESIGN.md 11):

- ``convert``      core <-> ``hiergame_msgs`` messages, validated (``MessageError``);
- ``records``      the records messages carry beyond the core types (no ROS imports);
- ``definitions``  ros2msg schema texts with dependencies, from the .msg files (no ROS imports);
- ``mcap_io``      rosbag2-compatible MCAP bags: writing, reading, recovering torn files;
- ``workspace``    the colcon workspace ``ros2_ws`` and its use from the venv.

Importing this package imports nothing from ROS; ``convert`` needs the built ``hiergame_msgs``.
"""
