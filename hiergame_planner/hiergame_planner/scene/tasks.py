"""Small enums of the scene layer: a lanelet's turn direction and a vehicle's task.

Kept in their own module so that ``lanelet_map`` and ``matching`` can share them without an
import cycle through the package ``__init__``.
"""
from __future__ import annotations

import enum


class Turn(enum.Enum):
    """Direction a lanelet turns, from the signed heading change along its centerline.

    Positive heading change is counter-clockwise in the map's east-north frame, i.e. a left turn
    (see ``MapConfig.turn_threshold_deg`` for the threshold).
    """

    LEFT = "left"
    RIGHT = "right"
    STRAIGHT = "straight"


class Task(enum.Enum):
    """A vehicle's task through the intersection (DESIGN.md 4, "Route and task per vehicle").

    Subject vehicles of the games are the ones with a LEFT_TURN or RIGHT_TURN task (paper,
    section "Relevant agents and available actions").
    """

    LEFT_TURN = "left-turn"
    RIGHT_TURN = "right-turn"
    STRAIGHT = "straight"

    @classmethod
    def from_turn(cls, turn: Turn) -> "Task":
        """The task of a vehicle that takes a junction lanelet turning ``turn``."""
        return {Turn.LEFT: cls.LEFT_TURN, Turn.RIGHT: cls.RIGHT_TURN,
                Turn.STRAIGHT: cls.STRAIGHT}[turn]
