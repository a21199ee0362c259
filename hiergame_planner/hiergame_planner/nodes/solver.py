"""``ros2 run hiergame_planner solver``: every game solved with the behaviour models.

DESIGN.md 1 and 8; paper, "Solution concepts" and the 30 models.  Subscribes
``/hiergame/games``; each ``HierGameSet`` is solved by
:func:`hiergame_planner.solver.solve_models` -- the same call as the batch path -- with the
models of parameter ``models`` (empty: all 30), and ``/hiergame/decisions`` gets one
``DecisionArray`` per game: per model and player the solution manoeuvre set, the quantal
(mixed) response at ``precision`` and the chosen trajectory.  With ``ego`` set to a vehicle id
(the ego planner, issue 11), the planner's output on ``/hiergame/plan`` (``AgentDecision``) is
the decision of ``ego_model`` for that vehicle in the game whose *subject* it is -- its own
game, one per planning step; in the other vehicles' games it is only a predicted player, and
those decisions are not plans (they stay on ``/hiergame/decisions``).  ``/hiergame/plan_markers``
shows every player's chosen trajectory under ``ego_model`` (:mod:`.markers`).

``workers`` > 0 (issue 11: the second core) solves the games in that many worker processes
(:class:`.workers.OrderedPool`): each ``HierGameSet`` goes to a worker as its CDR bytes, the
worker does what the inline path does (check, convert, :func:`solve_models`, the decisions,
plan and markers messages) and hands the messages back as CDR bytes cut to their length
(:func:`.common.serialized`), and the node publishes those bytes as they are, strictly in the
order the games arrived.  So the messages are the same, byte for byte and in order, for any
number of workers; only while a game is being solved the node goes on receiving.  Inline and
in a worker, a game set is decoded from its CDR bytes into a light message
(:mod:`hiergame_planner.msgs.wire`, not rclpy's deserialiser and rosidl objects).

The mixed responses use ``precision`` for every model; Ql1's mixture (eq. ``eqn:ql1_g1``)
uses ``solver.ql1_alpha`` and ``solver.ql1_precision_l0`` / ``_l1`` (default: ``precision``),
unless ``study`` names a study (its directory or its ``lambda.csv``): then every model takes
its estimated lambda, and each Ql1 model its estimated alpha and level-0 lambda
(:func:`hiergame_planner.solver.study_precisions`).
"""
from __future__ import annotations

import sys

from dataclasses import dataclass, field
from typing import Any, Callable

from hiergame_msgs import msg as M
from visualization_msgs.msg import MarkerArray

from hiergame_planner.msgs.convert import (MessageError, decisions_to_msg, game_set_from_msg,
                                           stream_end_to_msg)
from hiergame_planner.msgs.records import Decision
from hiergame_planner.msgs.wire import cdr_decoder, from_cdr

from .. import models as registry
from ..solver import Precisions, solve_models, study_precisions
from ..utilities import UtilityCache
from .common import (TOPIC_DECISIONS, TOPIC_END, TOPIC_GAMES, TOPIC_PLAN, TOPIC_PLAN_MARKERS,
                     PipelineNode, latched_qos, serialized, spin_node, stream_qos,
                     warm_up_game_set)
from .markers import plan_markers
from .workers import OrderedPool

DEFAULT_EGO_MODEL = "QlkR:BR-R:MM_S(1+B)"


class SolverNode(PipelineNode):
    """Thin adapter: ``HierGameSet`` in, ``solve_models`` decisions out."""

    SECTIONS = ("utility", "solver", "horizon", "nodes")

    def __init__(self, **kwargs):
        super().__init__("solver", **kwargs)


        names = list(self.declare_value("models", [""], "behaviour model names ([''] = all 30)"))
        names = [n for n in names if n]
        self.models = tuple(registry.get(n) for n in names) if names else registry.MODELS
        self.precision = self.declare_float("precision", 1.0,
                                            "lambda of the published mixed responses",
                                            1e-6, 1e6)
        study = str(self.declare_value("study", "", "a study's lambda.csv (or its directory): "
                                       "lambda, Ql1 alpha and lambda_l0 per model ('' = none)"))
        self.precisions = study_precisions(study, [m.name for m in self.models]) if study \
            else {m.name: Precisions.from_config(m, self.config.solver, self.precision)
                  for m in self.models}
        self.ego = self.declare_int("ego", -1, "vehicle id whose decision is the plan (-1: none)",
                                    -1, 2 ** 62)
        self.ego_model = registry.get(str(self.declare_value(
            "ego_model", DEFAULT_EGO_MODEL, "model whose decision for ego is the plan"))).name
        self.workers = self.declare_int(
            "workers", 0, "worker processes solving the games (0 = inline, in this node's "
            "thread); the published messages do not depend on it", 0, 64)
        self.games_done = 0
        self.last_time = 0.0  # planning time of the latest game solved
        self.decisions_sent = 0
        self.plans_sent = 0
        #: (decisions_sent, plans_sent) after each game handled, in arrival order (the
        #: harness's test that everything a frame caused has been published)
        self.counts: list[tuple[int, int]] = []
        self._end: int | None = None
        self._ended = False
        self.decisions_pub = self.gated(M.DecisionArray, TOPIC_DECISIONS)
        self.plan_pub = self.create_publisher(M.AgentDecision, TOPIC_PLAN, 10)
        self.markers_pub = self.create_publisher(MarkerArray, TOPIC_PLAN_MARKERS,
                                                 stream_qos(self.qos_depth))
        self.end_pub = self.create_publisher(M.StreamEnd, TOPIC_END, latched_qos())
        self.task = SolveTask(tuple(m.name for m in self.models), self.config, self.precisions,
                              self.ego, self.ego_model)
        self.pool = None
        if self.workers:
            self.pool = OrderedPool(self, self.workers, _init_worker, (self.task,),
                                    self._on_solved)
            self.subscribe(M.HierGameSet, TOPIC_GAMES, self.on_game_bytes, raw=True,
                           decode=False)
        else:
            self._decode = cdr_decoder(M.HierGameSet)
            warm_up(self.task, self.models, self._decode)
            self.subscribe(M.HierGameSet, TOPIC_GAMES, self.on_game_msg, raw=True,
                           decode=self.decode_game)
        self.subscribe(M.StreamEnd, TOPIC_END, self.on_end, latched_qos(16))

    def decode_game(self, data: bytes):
        """Inline: a game set's CDR bytes as a light message (:mod:`hiergame_planner.msgs.wire`);
        bytes that do not decode are a game handled (and rejected), as with workers."""
        try:
            return self._decode(data)
        except Exception:
            self._handled()
            raise

    def on_game_msg(self, msg, _data: bytes) -> None:
        """Inline: the decoded game set, solved now."""
        self.on_games(msg)

    def on_games(self, msg) -> None:
        """Inline: solve and publish now."""
        try:
            self._publish(*self.task.solve(msg, self.models))
        finally:
            self._handled()

    def on_game_bytes(self, _msg, data: bytes) -> None:
        """With workers: queue the game's CDR bytes for a worker."""
        self.pool.submit(_solve_bytes, data)

    def _on_solved(self, future, _tag) -> None:
        """A worker's result, in arrival order: publish its messages (CDR bytes)."""
        try:
            kind, *result = future.result()
            if kind == "error":
                value_error, text = result
                raise (ValueError if value_error else RuntimeError)(text)
            self._publish(*result)
        except Exception as exc:  # noqa: BLE001 -- log, count, go on with the next game
            self.reject(TOPIC_GAMES, None, exc)
        finally:
            self._handled()

    def _publish(self, out, plan, markers, time: float) -> None:
        """Publish one game's decisions, the ego plan (before the markers: the ego path is
        latency-bound) and the plan markers (messages, or with workers their CDR bytes)."""
        self.last_time = max(self.last_time, time)
        self.decisions_pub.publish(out)
        self.decisions_sent += 1
        if plan is not None:
            self.plan_pub.publish(plan)
            self.plans_sent += 1
        self.markers_pub.publish(markers)

    def _handled(self) -> None:
        self.games_done += 1
        self.counts.append((self.decisions_sent, self.plans_sent))
        self._check_end()

    def on_end(self, msg) -> None:
        if msg.node == "game_builder":
            self._end = int(msg.count)
            self._check_end()

    def _check_end(self) -> None:
        if self._end is not None and self.games_done >= self._end and not self._ended:
            self._ended = True
            self.decisions_pub.release()
            self.end_pub.publish(stream_end_to_msg("solver", TOPIC_DECISIONS,
                                                   self.decisions_sent, self.last_time))


@dataclass(frozen=True)
class SolveTask:
    """What solving one ``HierGameSet`` needs, picklable (a worker process gets it once)."""

    models: tuple[str, ...]
    config: Any
    precisions: dict
    ego: int
    ego_model: str
    #: utility terms shared by the games of a step (each process keeps its own)
    cache: UtilityCache = field(default_factory=UtilityCache, compare=False, repr=False)

    def solve(self, msg, models) -> tuple:
        """(``DecisionArray``, the ego's plan ``AgentDecision`` or None, the plan markers,
        the game's time) of one ``HierGameSet`` (module docstring)."""
        check_size(msg, self.config.nodes)
        specs, info = game_set_from_msg(msg)
        ids = [a.agent_id for a in next(iter(specs.values())).agents]
        solutions = solve_models(specs, models, self.config, self.precisions, self.cache)
        given = self.precisions
        decisions = [Decision.from_solution(sol, ids, info.game_id, given[name].precision,
                                            given[name].precision_l0)
                     for name, sol in solutions.items()]
        out = decisions_to_msg(decisions, specs, info.time)
        return out, self.plan(out, ids), plan_markers(out, self.ego_model), info.time

    def plan(self, decisions_msg, ids):
        """The ego's decision under ``ego_model`` in its own game (subject ``ids[0]``)."""
        if self.ego < 0 or not ids or ids[0] != self.ego:
            return None
        return next((d.agents[0] for d in decisions_msg.decisions if d.model == self.ego_model),
                    None)


def warm_up(task: SolveTask, models, decode: Callable[[bytes], Any]) -> None:
    """Solve :func:`.common.warm_up_game_set` once from its bytes (``decode``) and serialise
    the results (an ``AgentDecision`` standing for the plan), publishing nothing: the first
    real game then costs what the others do."""
    out, _, markers, _ = task.solve(decode(serialized(warm_up_game_set())), models)
    plans = [d.agents[0] for d in out.decisions[:1] if d.agents]
    for msg in [out, markers] + plans:
        serialized(msg)


_WORKER: dict = {}


def _init_worker(task: SolveTask) -> None:
    """Worker process set-up: the task and its models, once (warmed up)."""
    _WORKER["task"] = task
    _WORKER["models"] = tuple(registry.get(n) for n in task.models)
    warm_up(task, _WORKER["models"], lambda data: from_cdr(data, M.HierGameSet))


def _solve_bytes(data: bytes) -> tuple:
    """In a worker: solve a ``HierGameSet`` given as CDR bytes; ("ok", decisions, plan or
    None, markers, time), the messages as CDR bytes, or ("error", is a ValueError, text) (the
    node logs and counts it as it does inline)."""
    task = _WORKER["task"]
    try:
        out, plan, markers, time = task.solve(from_cdr(data, M.HierGameSet),
                                              _WORKER["models"])
    except Exception as exc:  # noqa: BLE001 -- handed to the node, which rejects the game
        return "error", isinstance(exc, ValueError), str(exc)
    return ("ok", serialized(out), None if plan is None else serialized(plan),
            serialized(markers), time)


def check_size(msg, limits) -> None:
    """Reject a ``HierGameSet`` larger than the ``nodes.max_*`` limits (issue 13 D10), before
    converting it: ``MessageError`` naming the field, the size, the limit and its parameter."""

    def over(field: str, size: int, name: str) -> None:
        limit = getattr(limits, name)
        if size > limit:
            raise MessageError("hiergame_msgs/msg/HierGameSet", field,
                               f"{size} entries, more than nodes.{name} = {limit} "
                               f"[game-too-large]")

    for k, game in enumerate(msg.games):
        over(f"games[{k}].agents", len(game.agents), "max_players")
        for i, agent in enumerate(game.agents):
            where = f"games[{k}].agents[{i}]"
            over(f"{where}.options", len(agent.options), "max_manoeuvres")
            for j, option in enumerate(agent.options):
                over(f"{where}.options[{j}].n_samples", option.n_samples, "max_trajectories")
                over(f"{where}.options[{j}].n_steps", option.n_steps, "max_steps")


def main(argv=None) -> int:
    """Entry point of ``ros2 run hiergame_planner solver``."""
    return spin_node(SolverNode, argv)


if __name__ == "__main__":
    sys.exit(main())
