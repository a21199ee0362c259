"""Conversions between the core dataclasses and the hiergame_msgs messages (DESIGN.md 11).

Every ``*_to_msg`` has a ``*_from_msg`` inverse with ``from_msg(to_msg(x)) == x`` (times at
nanosecond resolution: a time that is the nearest double of a nanosecond value, such as every
frame time ``frame_id / 10``, comes back bit-identical).  Messages are validated on the way in:
a NaN where a number is required, arrays of different lengths, an unknown manoeuvre kind or
level, a negative or zero size, an index out of range, raise :class:`MessageError` (a
``ValueError``) naming the message type and the field path, e.g.
``hiergame_msgs/msg/HierGame.agents[1].options[0].x: 458 values for n_samples * n_steps = 9 * 51`` --
so a node can log it and go on with the next message.

Units SI, angles in radians, positions in frame ``map`` (every header's ``frame_id``).
Float arrays travel as ``array('d')`` buffers, so trajectory tensors convert without per-element
Python work.

The conversions live in one module per seam -- ``common`` (:class:`MessageError`, times,
headers), ``agents`` (agents, frames, signals), ``games``, ``decisions``, ``evaluation`` --
and this module re-exports them, so ``hiergame_planner.msgs.convert`` is the one import path.
"""
from __future__ import annotations

from .common import (FRAME_ID, MessageError, to_stamp, from_stamp, make_header, stream_end_to_msg,
                     dataset_info_to_msg)
from .agents import (agent_state_to_msg, agent_state_from_msg, agent_intent_from_msg, frame_to_msg,
                     frame_from_msg, intents_from_msg, signals_to_msg, signals_from_msg)
from .games import (manoeuvre_to_msg, manoeuvre_from_msg, trajectory_to_msg, trajectory_from_msg,
                    option_to_msg, option_trajectories, factors_to_msg, factors_from_msg, game_to_msg, game_from_msg, game_set_to_msg,
                    game_set_from_msg, signals_age_from_msg)
from .decisions import decision_to_msg, decision_from_msg, decisions_to_msg, decisions_from_msg
from .evaluation import evaluation_to_msg, evaluation_from_msg, summary_to_msg, summary_from_msg

__all__ = ["FRAME_ID", "MessageError", "to_stamp", "from_stamp", "make_header",
           "agent_state_to_msg", "agent_state_from_msg", "agent_intent_from_msg", "frame_to_msg",
           "frame_from_msg", "intents_from_msg", "signals_to_msg", "signals_from_msg",
           "manoeuvre_to_msg", "manoeuvre_from_msg", "trajectory_to_msg", "trajectory_from_msg",
           "option_to_msg", "option_trajectories", "factors_to_msg", "factors_from_msg", "game_to_msg", "game_from_msg", "game_set_to_msg",
           "game_set_from_msg", "signals_age_from_msg", "stream_end_to_msg", "dataset_info_to_msg",
           "decision_to_msg", "decision_from_msg", "decisions_to_msg", "decisions_from_msg",
           "evaluation_to_msg", "evaluation_from_msg", "summary_to_msg", "summary_from_msg"]
