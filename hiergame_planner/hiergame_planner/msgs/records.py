"""The records the messages carry that have no single dataclass in the core yet.

The core's own types travel unchanged (``AgentState``, ``Frame``, ``GameSpec``, ``Manoeuvre``,
``StateFactors``, ``AgentSolution``); these records gather what a message holds besides them:

* :class:`AgentIntent` -- task and route of an ``AgentState`` (dataset-derived intent, DESIGN.md 4);
* :class:`SignalSnapshot` -- a ``TrafficSignalArray``: states and next changes at one instant;
* :class:`GameInfo` -- the part of the game builder's ``GameMeta`` a ``HierGame`` carries;
* :class:`Decision` -- a ``ModelDecision``: a ``ModelSolution`` without its payoff tensor;
* :class:`EvaluationRecord` -- a ``GameEvaluation``: one agent's observed manoeuvre and errors;
* :class:`ModelSummary` / :class:`EvaluationSummaryRecord` -- an ``EvaluationSummary``.

No ROS imports here: the conversions live in :mod:`hiergame_planner.msgs.convert`.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from hiergame_planner import solution_concepts as sc
from hiergame_planner.estimation.config import FACTORS
from hiergame_planner.models import BehaviourModel
from hiergame_planner.observed import LabelContext
from hiergame_planner.scene.builder import GameMeta
from hiergame_planner.scene.live import Intent
from hiergame_planner.scene.state import (NextChange, RelevVehicle, Segment, SpeedLevel,
                                          StateFactors)
from hiergame_planner.scene.tasks import Task
from hiergame_planner.solver import ModelSolution
from hiergame_planner.spec import Manoeuvre

__all__ = ["AgentIntent", "SignalSnapshot", "GameInfo", "Decision", "ModelErrorRecord",
           "EvaluationRecord", "ModelSummary", "StatePrecision", "Confusion",
           "EvaluationSummaryRecord", "factors_from_levels",
           "same_solution"]


#: Dataset-derived intent of an agent state (the core's record, under the message's name).
AgentIntent = Intent


@dataclass(frozen=True)
class SignalSnapshot:
    """Every signal at time ``t``: ``states[id]`` colour, ``next_changes[id]`` = (s until, colour).

    ``next_changes`` has the form of ``SignalTimeline.next_change`` (seconds from ``t``) and
    lists only signals whose next change is known.
    """

    t: float
    states: Mapping[str, str]
    next_changes: Mapping[str, tuple[float, str]] = field(default_factory=dict)

    @classmethod
    def from_timeline(cls, timeline, t: float) -> "SignalSnapshot":
        """The snapshot of a ``hiergame_data.signals.SignalTimeline`` at ``t``."""
        states = timeline.state_at(t)
        changes = {sid: change for sid in states
                   if (change := timeline.next_change(sid, t)) is not None}
        return cls(t, states, changes)


@dataclass(frozen=True)
class GameInfo:
    """What a ``HierGame`` says about a game besides its ``GameSpec``.

    ``game_id`` is shared by the game's sampling schemes (``GameMeta.game_id``); ``tasks`` and
    ``factors`` follow the spec's agent order and are empty tuples when unknown (else one entry
    per agent, ``None`` for an unknown one).  ``frame_id`` is -1 for a live source.
    """

    game_id: str
    dataset: str = ""
    time: float = 0.0
    frame_id: int = -1
    tasks: tuple[Task | None, ...] = ()
    factors: tuple[StateFactors | None, ...] = ()
    #: per agent, what the recorder needs to label its observed action (empty: unknown)
    label_contexts: tuple[LabelContext | None, ...] = ()

    @classmethod
    def from_meta(cls, meta: "GameMeta") -> "GameInfo":
        """The message part of the game builder's ``GameMeta``."""
        return cls(meta.game_id, meta.dataset, float(meta.time), int(meta.frame_id),
                   tuple(meta.tasks), tuple(meta.factors), tuple(meta.label_contexts))


def factors_from_levels(levels: Mapping[str, str] | None) -> StateFactors | None:
    """``StateFactors`` from the paper's level names (inverse of ``StateFactors.as_dict``)."""
    if levels is None:
        return None
    pedestrian = levels["PEDESTRIAN"]
    if pedestrian not in ("Y", "N"):
        raise ValueError(f"PEDESTRIAN level must be 'Y' or 'N', got {pedestrian!r}")
    return StateFactors(Segment(levels["SEGMENT"]), NextChange(levels["NEXT_CHANGE"]),
                        SpeedLevel(levels["SPEED"]), pedestrian == "Y",
                        RelevVehicle(levels["RELEV_VEHICLE"]))


def same_float(x: float | None, y: float | None) -> bool:
    """Equal, or both NaN (records carry NaN for "no solution"; NaN != NaN otherwise)."""
    return x == y or (x is not None and y is not None and math.isnan(x) and math.isnan(y))


def same_solution(a: sc.AgentSolution | None, b: sc.AgentSolution | None) -> bool:
    """Equality of two ``AgentSolution`` (their dataclass ``==`` cannot compare arrays)."""
    if a is None or b is None:
        return a is b
    return (a.agent == b.agent and a.profiles == b.profiles
            and a.evaluations.shape == b.evaluations.shape
            and np.array_equal(a.evaluations, b.evaluations)
            and same_solution(a.level0, b.level0)
            and same_float(a.alpha, b.alpha))


@dataclass(frozen=True, eq=False)
class Decision:
    """One model's solution of one game (``ModelDecision``), for every agent.

    ``agents[i]`` is agent i's ``AgentSolution`` (profiles and the model's evaluations U_b, so
    ``error`` and ``mixed`` work exactly as on the ``ModelSolution``); ``chosen[i]`` the
    (manoeuvre, trajectory sample) it plays under its first solution profile, ``None`` without
    a solution.  ``precision`` is the lambda of the mixed responses the message publishes (Ql1:
    of the level-1 part); ``precision_l0`` Ql1's level-0 lambda (None: the same), eq.
    ``eqn:ql1_g1``.
    """

    model: BehaviourModel
    game_id: str
    agent_ids: tuple[int, ...]
    agents: tuple[sc.AgentSolution, ...]
    chosen: tuple[tuple[int, int] | None, ...]
    precision: float = 1.0
    note: str = ""
    precision_l0: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.precision) and self.precision > 0):
            raise ValueError(f"decision of {self.model.name} for game {self.game_id!r}: "
                             f"precision must be finite and > 0, got {self.precision}")

    @classmethod
    def from_solution(cls, solution: "ModelSolution", agent_ids: Sequence[int], game_id: str,
                      precision: float = 1.0, precision_l0: float | None = None) -> "Decision":
        """The decision of a ``solver.ModelSolution`` (drops the payoff tensor)."""
        n = len(solution.agents)
        return cls(solution.model, game_id, tuple(int(a) for a in agent_ids), solution.agents,
                   tuple(solution.chosen(i) for i in range(n)), float(precision), solution.note,
                   None if precision_l0 is None else float(precision_l0))

    def manoeuvres(self, i: int) -> tuple[int, ...]:
        """Agent i's solution manoeuvre set (indices into A_{i,1})."""
        return self.agents[i].manoeuvres

    def error(self, i: int, observed: int) -> float:
        """eps_{i,b} of agent i's observed manoeuvre index (NaN without a solution)."""
        return self.agents[i].error(observed)

    def mixed(self, i: int, precision: float | None = None) -> np.ndarray:
        """Agent i's quantal response at ``precision`` (default: the decision's, and then Ql1's
        level-0 part at ``precision_l0``)."""
        if precision is not None:
            return self.agents[i].mixed(precision)
        return self.agents[i].mixed(self.precision, self.precision_l0)

    def __eq__(self, other: Any) -> bool:
        if not isinstance(other, Decision):
            return NotImplemented
        return (self.model == other.model and self.game_id == other.game_id
                and self.agent_ids == other.agent_ids and self.chosen == other.chosen
                and self.precision == other.precision and self.note == other.note
                and same_float(self.precision_l0, other.precision_l0)
                and len(self.agents) == len(other.agents)
                and all(same_solution(a, b) for a, b in zip(self.agents, other.agents)))

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True)
class ModelErrorRecord:
    """One model's error for one observed manoeuvre; NaN errors mean no solution."""

    model: str
    delta_u: float
    level0_delta_u: float = math.nan

    @property
    def solved(self) -> bool:
        return not math.isnan(self.delta_u)

    def __eq__(self, other: Any) -> bool:
        if not isinstance(other, ModelErrorRecord):
            return NotImplemented
        return (self.model == other.model and same_float(self.delta_u, other.delta_u)
                and same_float(self.level0_delta_u, other.level0_delta_u))

    def __hash__(self) -> int:
        return hash(self.model)


#: The errors-table columns an ``EvaluationRecord`` is made of (``from_error_rows``).
_RECORD_COLUMNS = ("game_id", "agent_id", "time", "observed", "model", "error",
                   "error_l0") + FACTORS


@dataclass(frozen=True)
class EvaluationRecord:
    """One labelled (game, agent): observed manoeuvre a^o, X_i and every model's delta-u."""

    game_id: str
    time: float
    agent_id: int
    observed: Manoeuvre
    factors: StateFactors | None
    errors: tuple[ModelErrorRecord, ...]

    @staticmethod
    def from_errors_table(table) -> list["EvaluationRecord"]:
        """One record per (game, agent) of an ``estimation.errors`` table (a DataFrame).

        Uses its columns game_id, time, agent_id, observed, model, error, error_l0 and the five
        factor columns; rows keep their order within each record.
        """
        return EvaluationRecord.from_error_rows(
            table[list(_RECORD_COLUMNS)].itertuples(index=False, name=None), _RECORD_COLUMNS)

    @staticmethod
    def from_error_rows(rows: Iterable[tuple], columns: Sequence[str]
                        ) -> list["EvaluationRecord"]:
        """:meth:`from_errors_table` of rows given as plain tuples with the named ``columns``
        (e.g. ``estimation.errors.ERROR_COLUMNS``, as ``ErrorTableBuilder`` keeps them): the
        same records without a DataFrame (the recorder, once per labelled game)."""
        at = [list(columns).index(c) for c in _RECORD_COLUMNS]
        fixed = len(_RECORD_COLUMNS) - len(FACTORS)
        groups: dict[tuple, list] = {}  # (game, agent) in order of first appearance
        for row in rows:
            row = tuple(row[k] for k in at)
            groups.setdefault((row[0], row[1]), []).append(row)
        records = []
        for (game_id, agent_id), rows in groups.items():
            first = rows[0]
            levels = {k: str(v) for k, v in zip(FACTORS, first[fixed:])}
            errors = tuple(ModelErrorRecord(str(r[4]), float(r[5]), float(r[6])) for r in rows)
            records.append(EvaluationRecord(str(game_id), float(first[2]), int(agent_id),
                                            Manoeuvre.parse(str(first[3])),
                                            factors_from_levels(levels), errors))
        return records


@dataclass(frozen=True)
class ModelSummary:
    """Fit and evaluation of one model (a row of the study's ``lambda.csv`` plus accuracy).

    NaN marks what was not computed (held-out log-likelihood, accuracy, alpha for non-Ql1).
    """

    model: str
    precision: float
    precision_se: float
    loglik: float
    aic: float
    n: int
    zeros: int
    heldout_loglik_mean: float = math.nan
    heldout_loglik_std: float = math.nan
    accuracy: float = math.nan
    alpha: float = math.nan

    _FLOATS = ("precision", "precision_se", "loglik", "aic", "heldout_loglik_mean",
               "heldout_loglik_std", "accuracy", "alpha")

    @classmethod
    def from_row(cls, row: Mapping[str, Any], accuracy: float = math.nan) -> "ModelSummary":
        """From a row of ``estimation.evaluation.lambda_table`` (keys model, lambda, se, ...)."""
        get = (lambda key: float(row[key]) if key in row and row[key] is not None
               else math.nan)
        return cls(str(row["model"]), get("lambda"), get("se"), get("loglik"), get("aic"),
                   int(row["n"]), int(row["zeros"]), get("heldout_mean"), get("heldout_sd"),
                   float(accuracy), get("alpha"))

    def __eq__(self, other: Any) -> bool:
        if not isinstance(other, ModelSummary):
            return NotImplemented
        return (self.model, self.n, self.zeros) == (other.model, other.n, other.zeros) \
            and all(same_float(getattr(self, k), getattr(other, k)) for k in self._FLOATS)

    def __hash__(self) -> int:
        return hash(self.model)


@dataclass(frozen=True)
class StatePrecision:
    """Mean fitted lambda of one model at one state-factor level (``lambda_by_factor``)."""

    model: str
    factor: str
    level: str
    precision: float
    n: int

    def __eq__(self, other: Any) -> bool:
        if not isinstance(other, StatePrecision):
            return NotImplemented
        return (self.model, self.factor, self.level, self.n) == (
            other.model, other.factor, other.level, other.n) and same_float(
            self.precision, other.precision)

    def __hash__(self) -> int:
        return hash((self.model, self.factor, self.level))


@dataclass(frozen=True)
class Confusion:
    """A predictor's confusion matrix: ``counts[r][c]`` rows observed, columns predicted
    (tie-broken counts: a game with several solutions spreads 1 over them)."""

    predictor: str
    labels: tuple[str, ...]
    counts: tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class EvaluationSummaryRecord:
    """The study's summary: dataset, game count, held-out splits and seed, one row per model,
    lambda per model and state-factor level, and the confusion matrices.

    ``final`` is False for a running summary (the recorder's, while the pipeline runs): its
    models carry only the headline lambda, SE, n and zeros (the rest NaN), ``by_state`` and
    ``confusions`` are empty and ``splits`` is 0.
    """

    dataset: str
    time: float
    games: int
    splits: int
    seed: int
    models: tuple[ModelSummary, ...]
    by_state: tuple[StatePrecision, ...] = ()
    confusions: tuple[Confusion, ...] = ()
    final: bool = True

    @classmethod
    def from_result(cls, result, dataset: str, time: float) -> "EvaluationSummaryRecord":
        """The summary of an ``estimation.results.EvaluationResult``."""
        accuracy = dict(zip(result.accuracy["predictor"],
                            result.accuracy["expected_accuracy"]))
        base = cls.from_rows(dataset, time, result.table.counts.get("games_used", 0),
                             result.cfg.splits, result.cfg.seed,
                             result.lambdas.to_dict("records"), accuracy)
        models = [c for c in result.by_factor.columns if c not in ("factor", "level", "n")]
        by_state = tuple(
            StatePrecision(m, str(row["factor"]), str(row["level"]), float(row[m]),
                           int(row["n"]))
            for row in result.by_factor.to_dict("records") for m in models)
        confusions = tuple(
            Confusion(name, tuple(str(c) for c in table.columns),
                      tuple(tuple(float(v) for v in r) for r in table.to_numpy()))
            for name, table in result.confusions.items())
        return dataclasses.replace(base, by_state=by_state, confusions=confusions)

    @classmethod
    def from_rows(cls, dataset: str, time: float, games: int, splits: int, seed: int,
                  rows: Iterable[Mapping[str, Any]],
                  accuracy: Mapping[str, float] | None = None,
                  final: bool = True) -> "EvaluationSummaryRecord":
        """From the rows of ``lambda_table`` (or ``running_lambdas``, with ``final`` False)
        and an optional {model: accuracy}."""
        accuracy = accuracy or {}
        return cls(dataset, float(time), int(games), int(splits), int(seed), tuple(
            ModelSummary.from_row(r, accuracy.get(str(r["model"]), math.nan)) for r in rows),
            final=bool(final))
