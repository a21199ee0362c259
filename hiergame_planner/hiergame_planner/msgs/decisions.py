"""Model decisions <-> ``ModelDecision`` / ``DecisionArray`` (DESIGN.md 11).

A :class:`Decision` is one behaviour model's solution of one game: per agent the solution set
and profiles of its solution concept with the model's evaluations (paper, "Solution
concepts"), the mixed response, the chosen (manoeuvre, trajectory sample) and, for Ql1, the
level-0 part; solution sets are checked against the profiles on the way in.
"""
from __future__ import annotations

import math
from array import array
from typing import Mapping, Sequence

import numpy as np
from hiergame_msgs import msg as M

from hiergame_planner import models as registry
from hiergame_planner import solution_concepts as sc
from hiergame_planner.spec import STATE_FIELDS, GameSpec

from . import rosidl as R
from .common import Where, doubles, header_time, make_header, msg_type, numbers
from .games import manoeuvre_to_msg, trajectory_from_msg, trajectory_to_msg
from .records import Decision

__all__ = ["decision_to_msg", "decision_from_msg", "decisions_to_msg", "decisions_from_msg"]


def _profiles_to_msg(solution: sc.AgentSolution, shared: dict) -> list[M.SolutionProfile]:
    """The ``SolutionProfile`` messages of a solution; one message per distinct (profile,
    values) in ``shared`` (the models of a game repeat most of them)."""
    out = []
    for p, v in zip(solution.profiles, solution.evaluations):
        key = ("profile", p, v.tobytes())
        msg = shared.get(key)
        if msg is None:
            msg = shared[key] = R.solution_profile(array("I", p), doubles(v))
        out.append(msg)
    return out


def decision_to_msg(decision: Decision, spec: GameSpec,
                    shared: dict | None = None) -> M.ModelDecision:
    """A :class:`Decision` as a ``ModelDecision``; ``spec`` (the model's sampling scheme's
    game) supplies the chosen trajectories and the manoeuvres of the solution sets.
    ``shared``: a dict kept across the models of one game, so that a trajectory several
    models choose, a solution profile and a logit response several models share are
    converted or computed once (the messages are only read, then published).
    The messages are built slot by slot (:mod:`.rosidl`)."""
    if spec.n_agents != len(decision.agents):
        raise ValueError(f"decision of {decision.model.name} has {len(decision.agents)} agents, "
                         f"the game {spec.n_agents}")
    shared = {} if shared is None else shared

    def once(key, make):
        value = shared.get(key)
        if value is None:
            value = shared[key] = make()
        return value

    agents = []
    for i, (sol, agent) in enumerate(zip(decision.agents, spec.agents)):
        chosen = decision.chosen[i]
        agents.append(R.agent_decision(
            agent_id=int(decision.agent_ids[i]), n_options=len(agent.manoeuvres),
            solution=array("I", sol.manoeuvres),
            solution_manoeuvres=once(("manoeuvres", spec.sampling, i, sol.manoeuvres),
                                     lambda: [manoeuvre_to_msg(agent.manoeuvres[k])
                                              for k in sol.manoeuvres]),
            profiles=_profiles_to_msg(sol, shared),
            mixed=doubles(sol.mixed(decision.precision, decision.precision_l0, shared))
            if sol.exists else array("d"),
            has_chosen=chosen is not None, chosen_manoeuvre=chosen[0] if chosen else 0,
            chosen_sample=chosen[1] if chosen else 0,
            chosen_trajectory=once((spec.sampling, i) + tuple(chosen), lambda: trajectory_to_msg(
                agent.trajectories[chosen[0]][chosen[1]])) if chosen else _no_trajectory(),
            has_level0=sol.level0 is not None,
            alpha=float(sol.alpha) if sol.alpha is not None else math.nan,
            level0_profiles=_profiles_to_msg(sol.level0, shared) if sol.level0 is not None
            else []))
    return R.model_decision(
        model=decision.model.name, game_id=decision.game_id,
        precision=float(decision.precision),
        precision_l0=math.nan if decision.precision_l0 is None else float(decision.precision_l0),
        note=decision.note, agents=agents)


def _no_trajectory() -> M.Trajectory:
    """The empty ``Trajectory`` of a player without a choice (a new one each time)."""
    return R.trajectory(array("d"), array("d"), array("d"), array("d"), array("d"))


def decision_from_msg(msg: M.ModelDecision, where: Where | None = None) -> Decision:
    """The :class:`Decision` of a ``ModelDecision`` (solution sets checked against profiles)."""
    return _decision_from_msg(msg, where or Where(msg_type(msg)), True)


def _decision_from_msg(msg: M.ModelDecision, w: Where, check_trajectories: bool) -> Decision:
    """:func:`decision_from_msg`; ``check_trajectories`` False when the chosen trajectories
    are known to be valid (:func:`_valid_trajectories`)."""
    try:
        model = registry.get(msg.model)
    except KeyError as exc:
        raise w.fail("model", str(exc.args[0])) from None
    w.positive(msg.precision, "precision")
    precision_l0 = None if math.isnan(msg.precision_l0) else \
        w.positive(msg.precision_l0, "precision_l0")
    sizes = [int(a.n_options) for a in msg.agents]
    if not sizes or min(sizes) == 0:
        raise w.fail("agents", "every player needs n_options >= 1")
    solutions, chosen = [], []
    for i, agent in enumerate(msg.agents):
        wa = w.at(f"agents[{i}]")
        sol = _solution_from_msg(i, agent.profiles, sizes, wa, "profiles")
        if agent.has_level0:
            alpha = wa.finite(agent.alpha, "alpha")
            if not 0.0 <= alpha <= 1.0:
                raise wa.fail("alpha", f"a mixture weight is in [0, 1], got {alpha}")
            level0 = _solution_from_msg(i, agent.level0_profiles, sizes, wa, "level0_profiles")
            sol = sc.AgentSolution(i, sol.profiles, sol.evaluations, level0, alpha)
        if tuple(agent.solution) != sol.manoeuvres:
            raise wa.fail("solution", f"{list(agent.solution)} is not the set of the profiles' "
                          f"own choices {list(sol.manoeuvres)}")
        if len(agent.mixed) not in (0, sizes[i]):
            raise wa.fail("mixed", f"{len(agent.mixed)} probabilities for {sizes[i]} options")
        if not all(map(math.isfinite, agent.mixed)):  # (a few values: faster than numpy)
            numbers(agent.mixed, wa, "mixed")  # raises, naming the value
        if agent.has_chosen != sol.exists:
            raise wa.fail("has_chosen", f"is {agent.has_chosen} but the agent has "
                          f"{len(sol.profiles)} solution profiles")
        if agent.has_chosen and agent.chosen_manoeuvre != sol.profiles[0][i]:
            raise wa.fail("chosen_manoeuvre", f"{agent.chosen_manoeuvre} is not the first "
                          f"profile's choice {sol.profiles[0][i]}")
        if agent.has_chosen and check_trajectories:
            trajectory_from_msg(agent.chosen_trajectory, wa.at("chosen_trajectory"))
        solutions.append(sol)
        chosen.append((int(agent.chosen_manoeuvre), int(agent.chosen_sample))
                      if agent.has_chosen else None)
    return Decision(model, msg.game_id, tuple(int(a.agent_id) for a in msg.agents),
                    tuple(solutions), tuple(chosen), float(msg.precision), msg.note,
                    precision_l0)


def _solution_from_msg(i: int, profiles: Sequence[M.SolutionProfile], sizes: Sequence[int],
                       w: Where, name: str) -> sc.AgentSolution:
    """Agent i's solution of its ``SolutionProfile`` messages, checked in bulk (one buffer
    of every profile's values); when a check fails, :func:`_checked_solution` goes profile
    by profile and names the field."""
    rows = [tuple(p.profile) for p in profiles]
    size = sizes[i]
    values = np.frombuffer(b"".join(p.values for p in profiles), dtype=np.float64)
    if any(len(p.values) != size for p in profiles) or any(
            len(r) != len(sizes) or any(a >= n for a, n in zip(r, sizes)) for r in rows) \
            or not all(map(math.isfinite, values.tolist())):
        return _checked_solution(i, profiles, sizes, w, name)
    return sc.AgentSolution(i, tuple(rows), values.reshape(len(rows), size).copy())


def _checked_solution(i: int, profiles: Sequence[M.SolutionProfile], sizes: Sequence[int],
                      w: Where, name: str) -> sc.AgentSolution:
    """:func:`_solution_from_msg` one profile and value at a time (the first malformed one
    raises)."""
    rows, values = [], []
    for r, prof in enumerate(profiles):
        wp = w.at(f"{name}[{r}]")
        if len(prof.profile) != len(sizes):
            raise wp.fail("profile", f"{len(prof.profile)} entries for {len(sizes)} players")
        rows.append(tuple(wp.index(a, n, f"profile[{j}]")
                          for j, (a, n) in enumerate(zip(prof.profile, sizes))))
        vals = numbers(prof.values, wp, "values")
        if len(vals) != sizes[i]:
            raise wp.fail("values", f"{len(vals)} values for {sizes[i]} options")
        values.append(vals)
    evaluations = np.array(values).reshape(len(values), sizes[i])
    return sc.AgentSolution(i, tuple(rows), evaluations)


def decisions_to_msg(decisions: Sequence[Decision], specs: Mapping[str, GameSpec],
                     time: float) -> M.DecisionArray:
    """Every model's :class:`Decision` of one game; ``specs`` by sampling scheme (the S(1) game
    is derived from sample 0 when absent, as the solver does)."""
    if not decisions:
        raise ValueError("decisions_to_msg needs at least one decision")
    game_ids = {d.game_id for d in decisions}
    if len(game_ids) != 1:
        raise ValueError(f"decisions of different games {sorted(game_ids)}")
    out, derived, shared = [], {}, {}
    for d in decisions:
        spec = specs.get(d.model.sampling)
        if spec is None and d.model.sampling == "S(1)" and specs:
            if "S(1)" not in derived:
                derived["S(1)"] = next(iter(specs.values())).select([0])
            spec = derived["S(1)"]
        if spec is None:
            raise ValueError(f"no {d.model.sampling} game for model {d.model.name}")
        out.append(decision_to_msg(d, spec, shared))
    return M.DecisionArray(header=make_header(time), game_id=game_ids.pop(), decisions=out)


def decisions_from_msg(msg: M.DecisionArray) -> list[Decision]:
    """The :class:`Decision` list of a ``DecisionArray`` (each must be of its game)."""
    w = Where(msg_type(msg))
    header_time(msg.header, w)
    check = not _valid_trajectories(msg)
    out = []
    for k, d in enumerate(msg.decisions):
        wd = w.at(f"decisions[{k}]")
        if d.game_id != msg.game_id:
            raise wd.fail("game_id", f"{d.game_id!r} is not the array's game {msg.game_id!r}")
        out.append(_decision_from_msg(d, wd, check))
    return out


def _valid_trajectories(msg: M.DecisionArray) -> bool:
    """Whether every chosen trajectory of a ``DecisionArray`` is valid (equally long finite
    columns, speeds >= 0; as :func:`~.games.trajectory_from_msg` checks), in one array
    operation over all of them.  When not, each decision checks its own and names the
    field."""
    trajectories = [a.chosen_trajectory for d in msg.decisions for a in d.agents
                    if a.has_chosen]
    columns = [[getattr(t, name) for name in STATE_FIELDS] for t in trajectories]
    if any(len(c) != len(cols[0]) for cols in columns for c in cols):
        return False
    data = np.frombuffer(b"".join(c for cols in columns for c in cols), dtype=np.float64)
    v = STATE_FIELDS.index("v")
    speeds = np.frombuffer(b"".join(cols[v] for cols in columns), dtype=np.float64)
    return bool(np.isfinite(data).all() and (speeds >= 0).all())
