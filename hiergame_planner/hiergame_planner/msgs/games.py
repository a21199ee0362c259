"""Games <-> ``HierGame`` / ``HierGameSet``: manoeuvres, trajectories, state factors, agents.

A :class:`~hiergame_planner.spec.GameSpec` (paper, "Game Structure": A_{i,1} manoeuvres with
their level-2 trajectories per agent, collision pairs) and its :class:`GameInfo` convert to one
``HierGame``; the three sampling schemes' games of one planning step to one ``HierGameSet``.
Trajectory tensors travel as float64 buffers -- one per state field and manoeuvre
(``ManoeuvreOption``: n_samples x n_steps values, sample after sample), not one ``Trajectory``
message per sample (issue 11: a game set was ~540 rosidl objects) -- and are validated as
whole arrays.
"""
from __future__ import annotations

import math
from array import array
from typing import Mapping, Sequence

import numpy as np
from hiergame_msgs import msg as M

from hiergame_planner import models as registry
from hiergame_planner.observed import LabelContext
from hiergame_planner.scene.rules import Pred
from hiergame_planner.scene.state import NextChange, RelevVehicle, Segment, SpeedLevel, StateFactors
from hiergame_planner.scene.tasks import Task
from hiergame_planner.spec import (STATE_FIELDS, AgentSpec, CollisionType, GameSpec, Manoeuvre,
                                   ManoeuvreKind, Mode)

from . import rosidl as R
from .agents import TASKS, task
from .common import MessageError, Where, header_time, make_header, msg_type
from .records import GameInfo

__all__ = ["manoeuvre_to_msg", "manoeuvre_from_msg", "trajectory_to_msg", "trajectory_from_msg",
           "option_to_msg", "option_trajectories", "factors_to_msg", "factors_from_msg",
           "game_to_msg", "game_from_msg", "game_set_to_msg", "game_set_from_msg",
           "signals_age_from_msg"]


_KINDS = {int(getattr(M.Manoeuvre, k.name)): k for k in ManoeuvreKind}


_MODES = {int(getattr(M.Manoeuvre, m.name)): m for m in Mode}


_COLLISIONS = {int(getattr(M.CollisionPair, c.name)): c for c in CollisionType}


#: The level names of each state factor, and the label predicates (listed once).
_LEVELS = {enum: tuple(e.value for e in enum)
           for enum in (Segment, NextChange, SpeedLevel, RelevVehicle)}


_PREDICATES = tuple(p.value for p in Pred)


_KIND_CODES = {k: c for c, k in _KINDS.items()}


_MODE_CODES = {m: c for c, m in _MODES.items()}


def manoeuvre_to_msg(manoeuvre: Manoeuvre) -> M.Manoeuvre:
    """A level-1 action as a ``Manoeuvre`` message (constants named like ``ManoeuvreKind``)."""
    return R.manoeuvre(_KIND_CODES[manoeuvre.kind], _MODE_CODES[manoeuvre.mode])


def manoeuvre_from_msg(msg: M.Manoeuvre, where: Where | None = None) -> Manoeuvre:
    """The core ``Manoeuvre`` of a message; unknown kind or mode codes raise."""
    w = where or Where(msg_type(msg))
    if msg.kind not in _KINDS:
        raise w.fail("kind", f"unknown manoeuvre kind {msg.kind}; expected "
                     + ", ".join(f"{k.name}={c}" for c, k in sorted(_KINDS.items())))
    if msg.mode not in _MODES:
        raise w.fail("mode", f"unknown manoeuvre mode {msg.mode}; expected NORMAL=0, "
                     "AGGRESSIVE=1")
    return Manoeuvre(_KINDS[msg.kind], _MODES[msg.mode])


def trajectory_to_msg(states: np.ndarray) -> M.Trajectory:
    """One trajectory, shape (n_steps, 5) with columns ``spec.STATE_FIELDS``."""
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 2 or states.shape[1] != len(STATE_FIELDS):
        raise ValueError(f"a trajectory has shape (n_steps, 5), got {states.shape}")
    n = states.shape[0]
    flat = array("d", np.ascontiguousarray(states.T).tobytes())  # the 5 columns back to back
    return R.trajectory(**{name: flat[k * n:(k + 1) * n] for k, name in enumerate(STATE_FIELDS)})


def trajectory_from_msg(msg: M.Trajectory, where: Where | None = None) -> np.ndarray:
    """The (n_steps, 5) array of a ``Trajectory``; columns must be finite and equally long."""
    w = where or Where(msg_type(msg))
    if not _states(msg, w):
        return np.zeros((0, len(STATE_FIELDS)))
    return _finite_states([msg], w, lambda j, name: name)[0]


def _states(msg: M.Trajectory, w: Where, prefix: str = "") -> int:
    """Number of states of a ``Trajectory``; every column must have as many as ``t``."""
    n = len(msg.t)
    for name in STATE_FIELDS[1:]:
        if len(getattr(msg, name)) != n:
            raise w.fail(prefix + name, f"{len(getattr(msg, name))} values, t has {n}")
    return n


def _finite_states(msgs: Sequence[M.Trajectory], w: Where, field) -> np.ndarray:
    """(n, n_steps, 5) of equally long trajectories, checked finite in one array operation;
    ``field(j, column)`` names the field of an offending value."""
    columns = [getattr(m, name) for m in msgs for name in STATE_FIELDS]
    data = np.frombuffer(b"".join(columns), dtype=np.float64).reshape(
        len(msgs), len(STATE_FIELDS), -1)  # (n, 5, steps): the columns' buffers, joined
    bad = ~np.isfinite(data)
    if bad.any():
        j, k, i = (int(v[0]) for v in np.nonzero(bad))
        raise w.fail(f"{field(j, STATE_FIELDS[k])}[{i}]", f"must be finite, got {data[j, k, i]}")
    v = STATE_FIELDS.index("v")
    backwards = data[:, v, :] < 0
    if backwards.any():
        j, i = (int(x[0]) for x in np.nonzero(backwards))
        raise w.fail(f"{field(j, 'v')}[{i}]", f"speed must be >= 0, got {data[j, v, i]}")
    return np.ascontiguousarray(data.transpose(0, 2, 1))


def option_to_msg(manoeuvre: Manoeuvre, trajectories: np.ndarray,
                  pedestrian_conflict: Sequence[bool]) -> M.ManoeuvreOption:
    """One manoeuvre with its (n_samples, n_steps, 5) trajectory samples as a
    ``ManoeuvreOption``: each state column of every sample in one float64 array, sample after
    sample (one buffer copy per manoeuvre, no per-trajectory message)."""
    states = np.asarray(trajectories, dtype=np.float64)
    if states.ndim != 3 or states.shape[2] != len(STATE_FIELDS):
        raise ValueError(f"a manoeuvre's trajectories have shape (n_samples, n_steps, 5), "
                         f"got {states.shape}")
    n, steps = states.shape[:2]
    size = n * steps
    flat = array("d", np.ascontiguousarray(states.transpose(2, 0, 1)).tobytes())
    return M.ManoeuvreOption(
        manoeuvre=manoeuvre_to_msg(manoeuvre), n_samples=n, n_steps=steps,
        pedestrian_conflict=[bool(f) for f in pedestrian_conflict],
        **{name: flat[k * size:(k + 1) * size] for k, name in enumerate(STATE_FIELDS)})


def option_trajectories(msg: M.ManoeuvreOption, w: Where, steps: list[int]) -> np.ndarray:
    """The (n_samples, n_steps, 5) trajectories of a ``ManoeuvreOption``, validated as one
    array: at least one sample, the game's ``steps[0]`` states each (set by the first option
    read), every column n_samples * n_steps finite values, speeds >= 0.  A bad value is named
    by its field index and its (sample, step)."""
    n, s = int(msg.n_samples), int(msg.n_steps)
    if n == 0:
        raise w.fail("n_samples", "a manoeuvre needs at least one trajectory")
    if s == 0 or steps and s != steps[0]:
        raise w.fail("n_steps", f"{s} states; the game's trajectories have "
                     f"{steps[0] if steps else 'at least 1'}")
    if not steps:
        steps.append(s)
    for name in STATE_FIELDS:
        if len(getattr(msg, name)) != n * s:
            raise w.fail(name, f"{len(getattr(msg, name))} values for n_samples * n_steps = "
                         f"{n} * {s}")
    data = np.frombuffer(b"".join(getattr(msg, name) for name in STATE_FIELDS),
                         dtype=np.float64).reshape(len(STATE_FIELDS), n, s)

    def fail(k: int, j: int, i: int, detail: str) -> MessageError:
        return w.fail(f"{STATE_FIELDS[k]}[{j * s + i}]", f"(sample {j}, step {i}) {detail}")

    bad = ~np.isfinite(data)
    if bad.any():
        k, j, i = (int(v[0]) for v in np.nonzero(bad))
        raise fail(k, j, i, f"must be finite, got {data[k, j, i]}")
    v = STATE_FIELDS.index("v")
    backwards = data[v] < 0
    if backwards.any():
        j, i = (int(x[0]) for x in np.nonzero(backwards))
        raise fail(v, j, i, f"speed must be >= 0, got {data[v, j, i]}")
    return np.ascontiguousarray(data.transpose(1, 2, 0))


def factors_to_msg(factors: StateFactors) -> M.StateFactors:
    """X_i as a ``StateFactors`` message (the paper's level names)."""
    return M.StateFactors(segment=factors.segment.value, next_change=factors.next_change.value,
                          speed=factors.speed.value, pedestrian=bool(factors.pedestrian),
                          relev_vehicle=factors.relev_vehicle.value)


def factors_from_msg(msg: M.StateFactors, where: Where | None = None) -> StateFactors:
    """The core ``StateFactors``; unknown levels raise, listing the valid ones."""
    w = where or Where(msg_type(msg))

    def level(enum, name):
        return enum(w.text(getattr(msg, name), name, _LEVELS[enum]))

    return StateFactors(level(Segment, "segment"), level(NextChange, "next_change"),
                        level(SpeedLevel, "speed"), bool(msg.pedestrian),
                        level(RelevVehicle, "relev_vehicle"))


def game_to_msg(spec: GameSpec, info: GameInfo | None = None) -> M.HierGame:
    """A ``GameSpec`` and its :class:`GameInfo` (default: none known) as a ``HierGame``."""
    info = info or GameInfo(spec.game_id)
    n = spec.n_agents
    if info.tasks and len(info.tasks) != n or info.factors and len(info.factors) != n:
        raise ValueError(f"game {info.game_id!r}: GameInfo has {len(info.tasks)} tasks and "
                         f"{len(info.factors)} factor sets for {n} agents")
    if info.label_contexts and len(info.label_contexts) != n:
        raise ValueError(f"game {info.game_id!r}: GameInfo has {len(info.label_contexts)} "
                         f"label contexts for {n} agents")
    agents = []
    for i, agent in enumerate(spec.agents):
        task = info.tasks[i] if info.tasks else None
        factors = info.factors[i] if info.factors else None
        context = info.label_contexts[i] if info.label_contexts else None
        options = [option_to_msg(m, trajs, flags) for m, trajs, flags in
                   zip(agent.manoeuvres, agent.trajectories, agent.ped_conflict)]
        agents.append(M.AgentGame(
            agent_id=int(agent.agent_id), task="" if task is None else task.value,
            length=float(agent.length), width=float(agent.width), options=options,
            rule=agent.index_of(agent.rule), has_factors=factors is not None,
            factors=factors_to_msg(factors) if factors is not None else M.StateFactors(),
            **_context_fields(context, agent)))
    collisions = [M.CollisionPair(first=i, second=j, type=getattr(M.CollisionPair, kind.name))
                  for (i, j), kind in sorted(spec.collision.items())]
    return M.HierGame(header=make_header(info.time), game_id=info.game_id, spec_id=spec.game_id,
                      dataset=info.dataset, frame_number=int(info.frame_id),
                      subject_id=int(spec.agents[0].agent_id), sampling=spec.sampling,
                      agents=agents, collisions=collisions)


def game_from_msg(msg: M.HierGame) -> tuple[GameSpec, GameInfo]:
    """The ``GameSpec`` and :class:`GameInfo` of a ``HierGame``, fully validated."""
    w = Where(msg_type(msg))
    t = header_time(msg.header, w)
    w.text(msg.sampling, "sampling", registry.SAMPLINGS)
    if not msg.agents:
        raise w.fail("agents", "a game needs at least one player")
    if msg.subject_id != msg.agents[0].agent_id:
        raise w.fail("subject_id", f"{msg.subject_id} is not agents[0].agent_id "
                     f"{msg.agents[0].agent_id}")
    steps: list[int] = []
    parsed = [_agent_from_msg(a, w.at(f"agents[{k}]"), steps) for k, a in enumerate(msg.agents)]
    ids = [a.agent_id for a, _, _ in parsed]
    if len(set(ids)) != len(ids):
        raise w.fail("agents", f"duplicate agent ids {ids}")
    collision = {}
    for k, pair in enumerate(msg.collisions):
        wp = w.at(f"collisions[{k}]")
        first = wp.index(pair.first, len(ids), "first")
        second = wp.index(pair.second, len(ids), "second")
        if first >= second or (first, second) in collision:
            raise wp.fail("second", f"pair ({first}, {second}) must have first < second and "
                          "appear once")
        if pair.type not in _COLLISIONS:
            raise wp.fail("type", f"unknown collision type {pair.type}; expected REAR_END=1, "
                          "SIDE=2, ANGLE=3")
        collision[(first, second)] = _COLLISIONS[pair.type]
    try:
        spec = GameSpec(tuple(a for a, _, _ in parsed), collision, msg.sampling, msg.spec_id)
    except ValueError as exc:  # cross-agent rules the checks above do not cover
        raise w.fail("agents", str(exc)) from None
    tasks = tuple(task for _, task, _ in parsed)
    factors = tuple(f for _, _, f in parsed)
    contexts = tuple(_context_from_msg(a, spec.agents[k], w.at(f"agents[{k}]"))
                     for k, a in enumerate(msg.agents))
    info = GameInfo(msg.game_id, msg.dataset, t, int(msg.frame_number),
                    tasks if any(x is not None for x in tasks) else (),
                    factors if any(x is not None for x in factors) else (),
                    contexts if any(x is not None for x in contexts) else ())
    return spec, info


def _context_fields(context: LabelContext | None, agent: AgentSpec) -> dict:
    """The ``AgentGame`` label-context fields (its ``available`` must be the agent's A_i1)."""
    if context is None:
        return {"has_label_context": False}
    if tuple(context.available) != tuple(agent.manoeuvres):
        raise ValueError(f"agent {agent.agent_id}: label context manoeuvres differ from A_i1")
    return {"has_label_context": True, "label_task": context.task.value,
            "has_lead": bool(context.has_lead),
            "pedestrian_relevant": bool(context.pedestrian_relevant),
            "at_red": bool(context.at_red), "on_entry_lane": bool(context.on_entry_lane),
            "label_predicates": list(context.predicates),
            "label_lead_id": context.lead_id or ""}


def _context_from_msg(msg: M.AgentGame, agent: AgentSpec, w: Where) -> LabelContext | None:
    if not msg.has_label_context:
        return None
    task = w.text(msg.label_task, "label_task", TASKS)
    for k, name in enumerate(msg.label_predicates):
        w.text(name, f"label_predicates[{k}]", _PREDICATES)
    return LabelContext(Task(task), bool(msg.has_lead), bool(msg.pedestrian_relevant),
                        bool(msg.at_red), bool(msg.on_entry_lane), agent.manoeuvres,
                        tuple(msg.label_predicates), msg.label_lead_id or None)


def game_set_to_msg(specs: Mapping[str, GameSpec], info: GameInfo,
                    left_out: Sequence[int] = (), dropped: Sequence[str] = (),
                    signals_age: float | None = None) -> M.HierGameSet:
    """One game under every sampling scheme (``BuiltGame.specs``) as a ``HierGameSet``.

    ``signals_age``: None when the game used its frame's own signals (or there are none), else
    how much older [s] the last known signals it used instead are (the frame's were missing).
    """
    if not specs:
        raise ValueError(f"game {info.game_id!r}: no sampling scheme")
    if signals_age is not None and not (math.isfinite(signals_age) and signals_age >= 0):
        raise ValueError(f"game {info.game_id!r}: signals_age must be finite and >= 0, "
                         f"got {signals_age}")
    return M.HierGameSet(header=make_header(info.time), game_id=info.game_id,
                         games=[game_to_msg(spec, info) for spec in specs.values()],
                         left_out=array("q", [int(v) for v in left_out]),
                         dropped=[str(d) for d in dropped],
                         signals_last_known=signals_age is not None,
                         signals_age=0.0 if signals_age is None else float(signals_age))


def signals_age_from_msg(msg: M.HierGameSet) -> float | None:
    """How old the last known signals a ``HierGameSet`` was built with are [s] (None: its
    frame's own); the inverse of ``game_set_to_msg(..., signals_age=)``."""
    w = Where(msg_type(msg))
    if not msg.signals_last_known:
        if msg.signals_age != 0.0:
            raise w.fail("signals_age", f"must be 0 unless signals_last_known, got "
                         f"{msg.signals_age}")
        return None
    age = w.finite(msg.signals_age, "signals_age")
    if age < 0:
        raise w.fail("signals_age", f"must be >= 0, got {age}")
    return age


def game_set_from_msg(msg: M.HierGameSet) -> tuple[dict[str, GameSpec], GameInfo]:
    """The specs by sampling scheme and the shared :class:`GameInfo` of a ``HierGameSet``."""
    w = Where(msg_type(msg))
    t = header_time(msg.header, w)
    if not msg.games:
        raise w.fail("games", "a game set needs at least one sampling scheme")
    signals_age_from_msg(msg)  # validated here too
    specs: dict[str, GameSpec] = {}
    info = None
    for k, game in enumerate(msg.games):
        try:
            spec, this = game_from_msg(game)
        except MessageError as exc:
            raise MessageError(w.msg_type, f"games[{k}].{exc.field}", exc.detail) from None
        if spec.sampling in specs:
            raise w.fail(f"games[{k}].sampling", f"{spec.sampling} appears twice")
        if this.game_id != msg.game_id or this.time != t:
            raise w.fail(f"games[{k}].game_id", f"{this.game_id!r} at {this.time} s is not "
                         f"the set's game {msg.game_id!r} at {t} s")
        if info is not None and [a.agent_id for a in spec.agents] != [
                a.agent_id for a in next(iter(specs.values())).agents]:
            raise w.fail(f"games[{k}].agents", "the schemes have different players")
        info = info or this
        specs[spec.sampling] = spec
    return specs, info


def _agent_from_msg(msg: M.AgentGame, w: Where, steps: list[int]
                    ) -> tuple[AgentSpec, Task | None, StateFactors | None]:
    if not msg.options:
        raise w.fail("options", "empty manoeuvre set A_i1 (every player needs an action)")
    manoeuvres, trajectories, flags = [], [], []
    for k, option in enumerate(msg.options):
        wo = w.at(f"options[{k}]")
        manoeuvres.append(manoeuvre_from_msg(option.manoeuvre, wo.at("manoeuvre")))
        trajs = option_trajectories(option, wo, steps)
        if len(option.pedestrian_conflict) != len(trajs):
            raise wo.fail("pedestrian_conflict", f"{len(option.pedestrian_conflict)} flags for "
                          f"{len(trajs)} trajectories")
        trajectories.append(trajs)
        flags.append(np.array(option.pedestrian_conflict, dtype=bool))
    if len(set(manoeuvres)) != len(manoeuvres):
        raise w.fail("options", f"duplicate manoeuvres {[str(m) for m in manoeuvres]}")
    rule = w.index(msg.rule, len(manoeuvres), "rule")
    agent = AgentSpec(int(msg.agent_id), tuple(manoeuvres), tuple(trajectories),
                      w.positive(msg.length, "length"), w.positive(msg.width, "width"),
                      manoeuvres[rule], tuple(flags))
    factors = factors_from_msg(msg.factors, w.at("factors")) if msg.has_factors else None
    return agent, task(msg.task, w), factors
