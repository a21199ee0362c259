"""Agents, frames and traffic signals <-> ``AgentState``, ``AgentStateArray``, ``TrafficSignalArray``.

A :class:`~hiergame_data.dataset.Frame` of the data layer travels as one ``AgentStateArray``
(with the map-matched intents of the vehicles) and its signal snapshot as a
``TrafficSignalArray``; both are validated on the way in (DESIGN.md 11).
"""
from __future__ import annotations

import math
from array import array
from types import MappingProxyType
from typing import Mapping

from hiergame_msgs import msg as M

from hiergame_data.dataset import PEDESTRIAN_TYPES, VEHICLE_TYPES, AgentState, Frame, agent_sort_key
from hiergame_data.signals import SIGNAL_STATES
from hiergame_planner.scene.tasks import Task

from .common import MessageError, Where, make_header, msg_type, stamp_time, stream_time, to_stamp
from .records import AgentIntent, SignalSnapshot

__all__ = ["agent_state_to_msg", "agent_state_from_msg", "agent_intent_from_msg", "frame_to_msg",
           "frame_from_msg", "intents_from_msg", "signals_to_msg", "signals_from_msg", "task"]


_COLOURS = {int(getattr(M.TrafficSignal, s.upper())): s for s in SIGNAL_STATES}


_AGENT_TYPES = VEHICLE_TYPES + PEDESTRIAN_TYPES


#: The task names a message may carry (listed once, not per message).
TASKS = tuple(t.value for t in Task)


def agent_state_to_msg(state: AgentState, intent: AgentIntent | None = None) -> M.AgentState:
    """One ``AgentState`` (and optionally its task and route) as a message."""
    intent = intent or AgentIntent()
    return M.AgentState(
        id=state.agent_id, type=state.agent_type, stamp=to_stamp(state.t), x=float(state.x),
        y=float(state.y), yaw=float(state.yaw), v=float(state.v), a=float(state.a),
        vx=float(state.vx), vy=float(state.vy), length=float(state.length),
        width=float(state.width), task="" if intent.task is None else intent.task.value,
        route=array("q", intent.route), lanelet=-1 if intent.lanelet is None else intent.lanelet,
        lanelet_s=math.nan if intent.lanelet_s is None else float(intent.lanelet_s))


def agent_state_from_msg(msg: M.AgentState, where: Where | None = None) -> AgentState:
    """The core ``AgentState`` of a message (task and route: :func:`agent_intent_from_msg`)."""
    w = where or Where(msg_type(msg))
    if not msg.id:
        raise w.fail("id", "must not be empty")
    w.text(msg.type, "type", _AGENT_TYPES)
    v = w.finite(msg.v, "v")
    if v < 0:
        raise w.fail("v", f"speed must be >= 0, got {v}")
    return AgentState(msg.id, msg.type, stamp_time(msg.stamp, w), w.finite(msg.x, "x"),
                      w.finite(msg.y, "y"), w.finite(msg.yaw, "yaw"), v, w.finite(msg.a, "a"),
                      w.positive(msg.length, "length"), w.positive(msg.width, "width"),
                      w.finite(msg.vx, "vx"), w.finite(msg.vy, "vy"))


def agent_intent_from_msg(msg: M.AgentState, where: Where | None = None) -> AgentIntent:
    """Task and route of an ``AgentState`` message."""
    w = where or Where(msg_type(msg))
    route = tuple(int(r) for r in msg.route)
    lanelet = None if msg.lanelet < 0 else int(msg.lanelet)
    if lanelet is not None and lanelet not in route:
        raise w.fail("lanelet", f"lanelet {lanelet} is not on the route {list(route)}")
    s = None if math.isnan(msg.lanelet_s) else w.finite(msg.lanelet_s, "lanelet_s")
    if (lanelet is None) != (s is None):
        raise w.fail("lanelet_s", "lanelet and lanelet_s must be both known or both unknown "
                     f"(lanelet {msg.lanelet}, lanelet_s {msg.lanelet_s})")
    return AgentIntent(task(msg.task, w), route, lanelet, s)


def task(text: str, where: Where) -> Task | None:
    if not text:
        return None
    return Task(where.text(text, "task", TASKS))


def frame_to_msg(frame: Frame, intents: Mapping[str, AgentIntent] | None = None
                 ) -> M.AgentStateArray:
    """A 10 Hz ``Frame`` as one ``AgentStateArray`` (signals: :func:`signals_to_msg`)."""
    intents = intents or {}
    return M.AgentStateArray(header=make_header(frame.t), frame_number=int(frame.frame_id),
                             agents=[agent_state_to_msg(s, intents.get(s.agent_id))
                                     for s in frame.agents])


def frame_from_msg(msg: M.AgentStateArray, signals: M.TrafficSignalArray | None = None) -> Frame:
    """The ``Frame`` of an ``AgentStateArray`` (agents sorted by id) and optional signals.

    The whole message is validated, task and route included (:func:`intents_from_msg`).
    """
    w = Where(msg_type(msg))
    t = stream_time(msg.header, w)
    agents = []
    for k, agent in enumerate(msg.agents):
        agents.append(agent_state_from_msg(agent, w.at(f"agents[{k}]")))
        agent_intent_from_msg(agent, w.at(f"agents[{k}]"))  # validated here too
    ids = [a.agent_id for a in agents]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise w.fail("agents", f"agent id {dup!r} appears more than once")
    states: Mapping[str, str] = {}
    if signals is not None:
        snapshot = signals_from_msg(signals)
        if snapshot.t != t:
            raise MessageError(msg_type(signals), "header.stamp",
                               f"signals at {snapshot.t} s do not belong to the frame at {t} s")
        states = snapshot.states
    return Frame(t, int(msg.frame_number), tuple(sorted(agents, key=lambda a: agent_sort_key(
        a.agent_id))), MappingProxyType(dict(states)))


def intents_from_msg(msg: M.AgentStateArray) -> dict[str, AgentIntent]:
    """``{agent id: AgentIntent}`` of every agent with a task or route."""
    w = Where(msg_type(msg))
    out = {}
    for k, agent in enumerate(msg.agents):
        intent = agent_intent_from_msg(agent, w.at(f"agents[{k}]"))
        if intent != AgentIntent():
            out[agent.id] = intent
    return out


def _signal_key(sid: str) -> tuple[int, str]:
    return (int(sid), sid) if sid.lstrip("-").isdigit() else (0, sid)


def signals_to_msg(snapshot: SignalSnapshot) -> M.TrafficSignalArray:
    """A :class:`SignalSnapshot` as a ``TrafficSignalArray`` (signals sorted by numeric id)."""
    codes = {name: code for code, name in _COLOURS.items()}
    out = []
    for sid in sorted(snapshot.states, key=_signal_key):
        change = snapshot.next_changes.get(sid)
        out.append(M.TrafficSignal(
            id=sid, state=codes[snapshot.states[sid]], has_next_change=change is not None,
            time_to_change=float(change[0]) if change else 0.0,
            next_state=codes[change[1]] if change else 0))
    return M.TrafficSignalArray(header=make_header(snapshot.t), signals=out)


def signals_from_msg(msg: M.TrafficSignalArray) -> SignalSnapshot:
    """The :class:`SignalSnapshot` of a ``TrafficSignalArray``."""
    w = Where(msg_type(msg))
    t = stream_time(msg.header, w)
    states, changes = {}, {}
    for k, sig in enumerate(msg.signals):
        ws = w.at(f"signals[{k}]")
        if not sig.id or sig.id in states:
            raise ws.fail("id", f"signal id {sig.id!r} is empty or repeated")
        states[sig.id] = _colour(sig.state, ws, "state")
        if sig.has_next_change:
            dt = ws.finite(sig.time_to_change, "time_to_change")
            if dt < 0:
                raise ws.fail("time_to_change", f"must be >= 0, got {dt}")
            changes[sig.id] = (dt, _colour(sig.next_state, ws, "next_state"))
    return SignalSnapshot(t, states, changes)


def _colour(code: int, where: Where, name: str) -> str:
    if code not in _COLOURS:
        raise where.fail(name, f"unknown signal state {code}; expected GREEN=1, AMBER=2, RED=3")
    return _COLOURS[code]
