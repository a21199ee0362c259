"""Conversions between the core's dataclasses and ``hiergame_msgs`` messages (DESIGN.md 11).

- ``convert``  core <-> ``hiergame_msgs`` messages, validated (``MessageError``): the one
               import path, re-exporting the conversions of ``common`` (errors, times, headers,
               stream ends, dataset info), ``agents`` (agents, frames, signals), ``games``,
               ``decisions`` and ``evaluation``;
- ``rosidl``   the hot path's messages built slot by slot, bypassing rosidl's generated
               constructors (issue 11), for those modules and ``nodes.markers``;
- ``records``  the records messages carry beyond the core types (no ROS imports).

This layer sits above the core (it imports the core and ``hiergame_data``) and below the nodes,
the harness and the CLI; the core never imports it.  Importing this package imports nothing from
ROS; ``convert`` (and its modules) and ``rosidl`` need the built ``hiergame_msgs``.
"""
