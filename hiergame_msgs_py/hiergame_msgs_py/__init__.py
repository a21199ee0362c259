"""Conversions between hiergame core dataclasses and ROS messages."""
