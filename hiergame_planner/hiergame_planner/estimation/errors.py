"""The errors table: one row per (game, agent, model) with eps_{i,b} and everything around it.

Paper, "Estimation of game parameters": for every behaviour model b the data is
Delta U_b = {eps_{i,b}}, eps_{i,b} = min over solutions a* of [U_b(a*) - U_b(a^o)], with the state
X_i of the agent.  ``ErrorTableBuilder`` turns solved games (``GameRecord``: the game's specs,
``solve_models`` output and metadata) into that table, plus the pure-strategy predictions of
the two baselines of the paper's confusion-matrix comparison.

Columns of ``ErrorTable.errors`` (the one place they are documented):

=================  ==========================================================================
game_id            the game's id (unique per subject and planning step)
time               planning time t [s] of the game
subject_id         id of the game's subject vehicle (agent 0)
agent              index of the agent in the game (0 = subject)
agent_id           the agent's id
n_agents           players in the game
model              behaviour model name (``models.MODELS``); metamodel, g1, g2, sampling
                   are its parts ("" where the model has none)
error              eps_{i,b} (NaN: the model has no solution, e.g. no pure Nash equilibrium)
error_l0           Ql1 only: the error of the level-0 (MX/MM) part of the mixture; else NaN
SEGMENT ...        the agent's five state factors (``config.FACTORS``), the paper's level names
observed           observed manoeuvre a^o, e.g. ``proceed-turn (normal)``
predicted          the model's first solution manoeuvre ("" if none)
solution_set       every solution manoeuvre, ``|``-separated (multiple solutions are sets)
rule               R_i(X_i), the agent's rule-following manoeuvre
note               the solver's note (e.g. "no pure Nash equilibrium")
=================  ==========================================================================

Excluded (and counted in ``ErrorTable.counts``): games whose horizon runs past the end of the
data (DESIGN.md 9), agents without an observed manoeuvre, and, with ``subjects_only``, every
agent but the subject.

``ErrorTable.labels`` has one row per game (not past the horizon) and labelled agent with
columns game_id, time, agent, agent_id, label (the configured method's, the one ``observed``
holds), label_speed_rule (the speed-rule label, kept for comparison; DESIGN.md 9) and rule
(R_i(X_i)); ``hiergame evaluate`` writes it as ``labels.csv``.

``ErrorTable.baselines`` has one row per (game, agent, baseline) with columns game_id, time,
agent, agent_id, predictor, observed, predicted, solution_set, status:

* ``R(X)`` -- the rule-based model: predict the agent's rule manoeuvre R_i(X_i);
* ``BR-prev`` -- best response to the observed action of the previous step: for agent i in the
  game at time t, every other agent j is believed to repeat the manoeuvre it was observed to
  take at the previous planning step t - Delta t_p (taken from any game at that step in which
  j is a player).  That manoeuvre is mapped onto j's current A_{j,1}: the same manoeuvre if
  available, else the same kind in the other mode (normal first).  The prediction is
  ``solution_concepts.best_responses`` of i to that belief profile on the current S(1) G_1
  payoffs (ties kept as a set).  Where some j has no observation at t - Delta t_p or no
  manoeuvre of that kind now, ``status`` says so and there is no prediction (the row is
  left out of that baseline's accuracy, and counted).  Games must arrive in time order
  (``build_games`` yields them so) for the previous step's observations to be known;
* ``always-wait`` / ``always-proceed`` -- trivial baselines: one manoeuvre per *kind* of the
  agent's current A_{i,1} that waits (``WAITING``: the paper's manoeuvres with terminal
  velocity zero) / proceeds (every other kind), in its normal mode where available, else the
  aggressive one; the set is scored with ties broken uniformly, i.e. uniform over those kinds.
  An agent without such a manoeuvre gets no prediction (``status`` says so).

``ErrorTable.trajectories`` has one row per (scored game and agent with an observed track,
predictor) with the ADE / FDE of the predictor's trajectory (:mod:`.trajectory_errors`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np
import pandas as pd

from .. import solution_concepts as sc
from ..config import Config, default
from ..game import IntersectionGame
from ..solver import ModelSolution
from ..spec import GameSpec, Manoeuvre, ManoeuvreKind, Mode
from ..utilities import GameUtilities
from .config import FACTORS, EstimationConfig, EstimationError
from .trajectory_errors import TRAJECTORY_COLUMNS, trajectory_rows

ERROR_COLUMNS = ("game_id", "time", "subject_id", "agent", "agent_id", "n_agents", "model",
                 "metamodel", "g1", "g2", "sampling", "error", "error_l0") + FACTORS + (
                 "observed", "predicted", "solution_set", "rule", "note")
LABEL_COLUMNS = ("game_id", "time", "agent", "agent_id", "label", "label_speed_rule", "rule")
BASELINE_COLUMNS = ("game_id", "time", "agent", "agent_id", "predictor", "observed",
                    "predicted", "solution_set", "status")
RULE_BASELINE = "R(X)"
PREVIOUS_BASELINE = "BR-prev"
BASELINES = (RULE_BASELINE, PREVIOUS_BASELINE)
WAIT_BASELINE = "always-wait"
PROCEED_BASELINE = "always-proceed"
#: The waiting kinds (table ``tab:l1_manvs``: trajectories with terminal velocity zero).
WAITING = frozenset({ManoeuvreKind.WAIT_FOR_ONCOMING, ManoeuvreKind.DECELERATE_TO_STOP,
                     ManoeuvreKind.WAIT_FOR_LEAD_TO_CROSS, ManoeuvreKind.WAIT_ON_RED,
                     ManoeuvreKind.WAIT_FOR_PEDESTRIAN})


@dataclass(frozen=True)
class GameRecord:
    """One solved game with what estimation needs to know about it.

    ``factors[i]`` maps the five factor names to agent i's levels (None: unknown);
    ``observed[i]`` is agent i's observed manoeuvre (None: not observed);
    ``observed_trajectories[i]`` its real track over the horizon (None: past the data; empty
    tuple: not given, no trajectory errors).  ``specs`` are the
    game per sampling scheme and ``solutions`` the ``solve_models`` result (may be empty for a
    game whose horizon runs past the data: such games are excluded anyway).
    ``observed_speed_rule[i]`` is agent i's speed-rule label (empty: not known).
    """

    game_id: str
    time: float
    subject_id: str
    agent_ids: tuple[str, ...]
    factors: tuple[Mapping[str, str] | None, ...]
    observed: tuple[Manoeuvre | None, ...]
    specs: Mapping[str, GameSpec]
    solutions: Mapping[str, ModelSolution] = field(default_factory=dict)
    past_horizon: bool = False
    observed_speed_rule: tuple[Manoeuvre | None, ...] = ()
    observed_trajectories: tuple[np.ndarray | None, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.agent_ids)
        if len(self.factors) != n or len(self.observed) != n:
            raise EstimationError(f"game {self.game_id!r}: {n} agents but {len(self.factors)} "
                                  f"factor sets and {len(self.observed)} observations")
        if self.observed_trajectories and len(self.observed_trajectories) != n:
            raise EstimationError(f"game {self.game_id!r}: {n} agents but "
                                  f"{len(self.observed_trajectories)} observed trajectories")
        for spec in self.specs.values():
            if spec.n_agents != n:
                raise EstimationError(f"game {self.game_id!r}: spec {spec.sampling} has "
                                      f"{spec.n_agents} agents, metadata {n}")

    @property
    def s1_spec(self) -> GameSpec:
        """The S(1) game (sample 0 of the first scheme when no S(1) spec is given)."""
        if "S(1)" in self.specs:
            return self.specs["S(1)"]
        if not self.specs:
            raise EstimationError(f"game {self.game_id!r} has no game specs")
        return next(iter(self.specs.values())).select([0])


@dataclass(frozen=True)
class ErrorTable:
    """The errors table, the baseline predictions, the exclusion counts, the labels and the
    trajectory errors (``trajectory_errors.TRAJECTORY_COLUMNS``; empty when no track was given)."""

    errors: pd.DataFrame
    baselines: pd.DataFrame
    counts: dict[str, int]
    labels: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(
        columns=list(LABEL_COLUMNS)))
    trajectories: pd.DataFrame = field(
        default_factory=lambda: pd.DataFrame(columns=list(TRAJECTORY_COLUMNS)))

    def model_rows(self, model: str) -> pd.DataFrame:
        """Rows of one model (a view of ``errors``)."""
        return self.errors[self.errors["model"] == model]

    @property
    def models(self) -> tuple[str, ...]:
        """Models present, in table order."""
        return tuple(pd.unique(self.errors["model"]))

    def predictions(self, models: Sequence[str]) -> pd.DataFrame:
        """Pure-strategy predictions of ``models`` (from ``errors``) and the baselines."""
        rows = self.errors[self.errors["model"].isin(list(models))]
        own = rows.assign(predictor=rows["model"], status=np.where(
            rows["predicted"] == "", "no solution", ""))[list(BASELINE_COLUMNS)]
        return pd.concat([own, self.baselines], ignore_index=True)


class ErrorTableBuilder:
    """Accumulates ``GameRecord``s into an ``ErrorTable`` (streaming: games arrive one by one).

    ``core`` is the core configuration (planning period for the previous step, utilities for
    the S(1) game when no S(1) model was solved).
    """

    def __init__(self, cfg: EstimationConfig = EstimationConfig(), core: Config | None = None):
        self.cfg, self.core = cfg, core or default()
        self._rows: list[tuple] = []
        self._baselines: list[tuple] = []
        self._labels: list[tuple] = []
        self._trajectories: list[tuple] = []
        self._seen: dict[tuple[str, int], Manoeuvre] = {}
        self.counts = {"games": 0, "games_past_horizon": 0, "games_used": 0,
                       "agents_unobserved": 0, "agents_not_subject": 0, "rows": 0}

    def _step(self, t: float) -> int:
        return int(round(t / self.core.horizon.planning_period))

    def add(self, record: GameRecord) -> None:
        """Add one game (past-horizon games are only counted; their labels are remembered)."""
        self.counts["games"] += 1
        step = self._step(record.time)
        previous = {j: self._seen.get((aid, step - 1)) for j, aid in enumerate(record.agent_ids)}
        self.remember(record)
        if record.past_horizon:
            self.counts["games_past_horizon"] += 1
            return
        self._add_labels(record)
        agents = self._agents(record)
        if not agents:
            return
        if not record.solutions:
            raise EstimationError(f"game {record.game_id!r} has no model solutions")
        self.counts["games_used"] += 1
        s1 = record.s1_spec
        for i in agents:
            self._add_rows(record, i)
            self._add_baselines(record, s1, i, previous)
            self._add_kind_baselines(record, s1, i)
            self._trajectories.extend(trajectory_rows(record, i))

    def remember(self, record: GameRecord) -> None:
        """Only note the game's observed manoeuvres (BR-prev's previous step): how a batch
        task that starts mid-recording learns the step before its first (no rows, no counts)."""
        step = self._step(record.time)
        for aid, obs in zip(record.agent_ids, record.observed):
            if obs is not None:
                self._seen[(aid, step)] = obs

    def parts(self) -> tuple[list[tuple], list[tuple], list[tuple], list[tuple]]:
        """The accumulated rows (errors, baselines, labels, trajectories) as plain tuples, so a
        batch task can ship them and the driver concatenate them (:func:`table_from_parts`)."""
        return self._rows, self._baselines, self._labels, self._trajectories

    def _agents(self, record: GameRecord) -> list[int]:
        candidates = [0] if self.cfg.subjects_only else range(len(record.agent_ids))
        self.counts["agents_not_subject"] += len(record.agent_ids) - len(candidates)
        keep = [i for i in candidates if record.observed[i] is not None]
        self.counts["agents_unobserved"] += len(candidates) - len(keep)
        return keep

    def _add_labels(self, record: GameRecord) -> None:
        """One ``labels`` row per labelled agent of the game (both methods' labels)."""
        if not record.specs:
            return
        agents = next(iter(record.specs.values())).agents
        speed_rule = record.observed_speed_rule or (None,) * len(record.agent_ids)
        for i, (aid, obs) in enumerate(zip(record.agent_ids, record.observed)):
            if obs is not None:
                other = "" if speed_rule[i] is None else str(speed_rule[i])
                self._labels.append((record.game_id, float(record.time), i, aid, str(obs),
                                     other, str(agents[i].rule)))

    def _add_rows(self, record: GameRecord, i: int) -> None:
        obs = record.observed[i]
        factors = record.factors[i] or {}
        levels = tuple(factors.get(f) for f in FACTORS)
        head = (record.game_id, float(record.time), record.subject_id, i, record.agent_ids[i],
                len(record.agent_ids))
        for name, sol in record.solutions.items():
            spec = record.specs.get(sol.model.sampling, record.s1_spec)
            mans = spec.agents[i].manoeuvres
            if obs not in mans:
                raise EstimationError(f"game {record.game_id!r}, agent {record.agent_ids[i]}: "
                                      f"observed {obs} is not in A_i1 of {sol.model.sampling}")
            k = mans.index(obs)
            agent = sol.agents[i]
            error = sol.error(i, k)
            error_l0 = agent.level0.error(k) if agent.level0 is not None else math.nan
            first = str(mans[agent.profiles[0][i]]) if agent.exists else ""
            m = sol.model
            self._rows.append(head + (name, m.metamodel, m.g1 or "", m.g2 or "", m.sampling,
                                      error, error_l0) + levels + (
                str(obs), first, "|".join(str(mans[a]) for a in sol.manoeuvres(i)),
                str(spec.agents[i].rule), sol.note))
            self.counts["rows"] += 1

    def _add_baselines(self, record: GameRecord, s1: GameSpec, i: int,
                       previous: Mapping[int, Manoeuvre | None]) -> None:
        obs, aid = str(record.observed[i]), record.agent_ids[i]
        head = (record.game_id, float(record.time), i, aid)
        rule = str(s1.agents[i].rule)
        self._baselines.append(head + (RULE_BASELINE, obs, rule, rule, ""))
        belief, status = [], ""
        for j, agent in enumerate(s1.agents):
            if j == i:
                belief.append(0)
                continue
            prev = previous.get(j)
            if prev is None:
                status = f"no observation of {record.agent_ids[j]} at the previous step"
                break
            k = map_by_kind(prev, agent.manoeuvres)
            if k is None:
                status = f"{record.agent_ids[j]}: no {prev.kind.value} manoeuvre now"
                break
            belief.append(k)
        if status:
            self.counts[f"{PREVIOUS_BASELINE} missing"] = \
                self.counts.get(f"{PREVIOUS_BASELINE} missing", 0) + 1
            self._baselines.append(head + (PREVIOUS_BASELINE, obs, "", "", status))
            return
        payoffs = self._s1_payoffs(record, s1)
        br = sc.best_responses(payoffs, i, [belief], self.core.solver.tie_tolerance)
        mans = s1.agents[i].manoeuvres
        self._baselines.append(head + (PREVIOUS_BASELINE, obs, str(mans[br.profiles[0][i]]),
                                       "|".join(str(mans[a]) for a in br.manoeuvres), ""))

    def _add_kind_baselines(self, record: GameRecord, s1: GameSpec, i: int) -> None:
        """``always-wait`` and ``always-proceed`` rows of agent i (module docstring)."""
        head = (record.game_id, float(record.time), i, record.agent_ids[i])
        for name, waiting in ((WAIT_BASELINE, True), (PROCEED_BASELINE, False)):
            chosen = one_per_kind(s1.agents[i].manoeuvres, waiting)
            status = "" if chosen else \
                f"no {'waiting' if waiting else 'proceeding'} manoeuvre available"
            self._baselines.append(head + (name, str(record.observed[i]),
                                           str(chosen[0]) if chosen else "",
                                           "|".join(str(m) for m in chosen), status))

    def _s1_payoffs(self, record: GameRecord, s1: GameSpec) -> np.ndarray:
        """Current S(1) G_1 payoffs: from a solved S(1) model, else computed."""
        for sol in record.solutions.values():  # a Decision from a message has no G_1
            if sol.model.sampling == "S(1)" and getattr(sol, "level1", None) is not None:
                return sol.level1.game.payoffs
        game = IntersectionGame(s1, GameUtilities.from_spec(s1, self.core.utility))
        return game.level1("MX").game.payoffs

    def __len__(self) -> int:
        """Number of errors rows so far."""
        return len(self._rows)

    def row_tuples(self, start: int = 0, stop: int | None = None) -> list[tuple]:
        """:meth:`rows` as the plain tuples they are kept as (``ERROR_COLUMNS`` order)."""
        return self._rows[start:stop]

    def rows(self, start: int = 0, stop: int | None = None) -> pd.DataFrame:
        """The errors rows from the ``start``-th on (what the games added since then), up to
        ``stop`` (exclusive; the end by default)."""
        return pd.DataFrame(self._rows[start:stop], columns=list(ERROR_COLUMNS))

    def result(self) -> ErrorTable:
        """The accumulated table (rows in arrival order)."""
        return table_from_parts(self.parts(), self.counts)


def table_from_parts(parts, counts: Mapping[str, int]) -> ErrorTable:
    """The ``ErrorTable`` of row lists (errors, baselines, labels, trajectories) and counts."""
    rows, baselines, labels, trajectories = parts
    return ErrorTable(pd.DataFrame(rows, columns=list(ERROR_COLUMNS)),
                      pd.DataFrame(baselines, columns=list(BASELINE_COLUMNS)), dict(counts),
                      labels=pd.DataFrame(labels, columns=list(LABEL_COLUMNS)),
                      trajectories=pd.DataFrame(trajectories, columns=list(TRAJECTORY_COLUMNS)))


def one_per_kind(available: Sequence[Manoeuvre], waiting: bool) -> tuple[Manoeuvre, ...]:
    """One manoeuvre per waiting (or proceeding) kind of ``available``, in its order: the
    normal mode where available, else the aggressive one."""
    kinds = [m.kind for m in available if (m.kind in WAITING) == waiting]
    out = []
    for kind in dict.fromkeys(kinds):
        normal = Manoeuvre(kind, Mode.NORMAL)
        out.append(normal if normal in available else Manoeuvre(kind, Mode.AGGRESSIVE))
    return tuple(out)


def map_by_kind(manoeuvre: Manoeuvre, available: Sequence[Manoeuvre]) -> int | None:
    """Index of ``manoeuvre`` in ``available``; else the same kind (normal mode first)."""
    if manoeuvre in available:
        return available.index(manoeuvre)
    for mode in (Mode.NORMAL, Mode.AGGRESSIVE):
        candidate = Manoeuvre(manoeuvre.kind, mode)
        if candidate in available:
            return available.index(candidate)
    return None


def errors_table(records: Iterable[GameRecord], cfg: EstimationConfig = EstimationConfig(),
                 core: Config | None = None) -> ErrorTable:
    """The errors table of solved games (see the module docstring for the columns)."""
    builder = ErrorTableBuilder(cfg, core)
    for record in records:
        builder.add(record)
    return builder.result()


def read_errors_csv(path) -> pd.DataFrame:
    """Read an ``errors.csv`` written by ``hiergame evaluate`` back (factors stay strings)."""
    dtypes = {c: str for c in ("game_id", "subject_id", "agent_id", "model", "metamodel", "g1",
                               "g2", "sampling", "observed", "predicted", "solution_set",
                               "rule", "note") + FACTORS}
    try:
        frame = pd.read_csv(path, dtype=dtypes, keep_default_na=False,
                            na_values={c: [""] for c in ("error", "error_l0") + FACTORS})
    except (OSError, ValueError) as exc:
        raise EstimationError(f"{path}: cannot read errors table: {exc}") from exc
    missing = [c for c in ERROR_COLUMNS if c not in frame.columns]
    if missing:
        raise EstimationError(f"{path}: missing columns {missing}")
    return frame
