"""Solve one intersection game with the behaviour models: the function every front end calls.

The batch CLI, the demo and the ROS solver node all go through ``solve_models``: it builds each
sampling scheme's ``IntersectionGame`` once (utilities and distance tensors computed once per
game), solves G_2 once per (sampling, G_2 response), finds pure Nash equilibria once per G_1,
and then applies each model's G_1 concept.

``Precisions`` are the lambdas of a model's mixed (quantal) response and, for Ql1, the mixture
of eq. ``eqn:ql1_g1``: pi^QL1 = alpha pi^QL0(lambda_0) + (1 - alpha) pi^QBR(lambda_1).  They
come from the configuration (``Precisions.from_config``: ``solver.precision``,
``solver.ql1_alpha``, ``solver.ql1_precision_l0`` / ``_l1``) or from a study's ``lambda.csv``
(``Precisions.from_study``: its columns ``lambda`` (level-1 for Ql1), ``lambda_l0``, ``alpha``);
``solve_models(..., precisions=...)`` then gives each Ql1 model its own alpha.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from . import solution_concepts as sc
from .config import Config, SolverConfig, default
from .game import IntersectionGame, Level1Game
from .models import MODELS, BehaviourModel
from .spec import GameSpec
from .utilities import GameUtilities, UtilityCache
import csv


@dataclass(frozen=True)
class ModelSolution:
    """The solution of one game under one behaviour model, for every agent."""

    model: BehaviourModel
    agents: tuple[sc.AgentSolution, ...]
    level1: Level1Game
    note: str = ""

    def manoeuvres(self, i: int) -> tuple[int, ...]:
        """Agent i's solution manoeuvre set (indices into A_{i,1})."""
        return self.agents[i].manoeuvres

    def chosen(self, i: int) -> tuple[int, int] | None:
        """(manoeuvre, trajectory sample) agent i plays under its first solution profile."""
        sol = self.agents[i]
        if not sol.exists:
            return None
        profile = sol.profiles[0]
        return profile[i], int(self.level1.sample[(i,) + profile])

    def error(self, i: int, observed: int | None) -> float:
        """eps_{i,b} for agent i's observed manoeuvre (NaN if unobserved or no solution)."""
        return float("nan") if observed is None else self.agents[i].error(observed)

    def mixed(self, i: int, precision: float, precision_l0: float | None = None) -> np.ndarray:
        """Agent i's quantal response over its manoeuvres with precision lambda (Ql1: level-1
        lambda, and ``precision_l0`` that of level-0; None: the same)."""
        return self.agents[i].mixed(precision, precision_l0)


#: Columns of a study's ``lambda.csv`` that ``Precisions.from_study`` reads.
STUDY_COLUMNS = ("model", "lambda", "alpha", "lambda_l0")


@dataclass(frozen=True)
class Precisions:
    """A model's mixed-response parameters (eq. ``eqn:ql1_g1`` for Ql1).

    ``precision`` is lambda (for Ql1 lambda_1, of the level-1 part); ``precision_l0`` lambda_0
    of Ql1's level-0 part (None: the same as ``precision``); ``alpha`` Ql1's level-0 share
    (None: ``solver.ql1_alpha``).  Other metamodels use ``precision`` only.
    """

    precision: float
    precision_l0: float | None = None
    alpha: float | None = None

    def __post_init__(self) -> None:
        for name in ("precision", "precision_l0"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if self.alpha is not None and not 0.0 <= self.alpha <= 1.0:
            raise ValueError(f"alpha must lie in [0, 1], got {self.alpha}")

    @classmethod
    def from_config(cls, model: BehaviourModel, solver: SolverConfig,
                    precision: float | None = None) -> "Precisions":
        """From the configuration; ``precision`` (default ``solver.precision``) is the lambda
        of every model and the default of Ql1's two components."""
        lam = solver.precision if precision is None else float(precision)
        if model.metamodel != "Ql1":
            return cls(lam)
        l1 = lam if solver.ql1_precision_l1 is None else solver.ql1_precision_l1
        l0 = solver.ql1_precision_l0
        if l0 is None and solver.ql1_precision_l1 is not None:
            l0 = lam
        return cls(l1, l0, solver.ql1_alpha)

    @classmethod
    def from_study(cls, path: str | Path, model: str) -> "Precisions":
        """The estimates of ``model`` in a study's ``lambda.csv`` (``path``: the file or the
        study's directory); Ql1 needs finite ``lambda_l0`` and ``alpha`` too."""
        return study_precisions(path, [model])[model]


def study_precisions(path: str | Path, models: Iterable[str]) -> dict[str, Precisions]:
    """``Precisions.from_study`` of several models, reading the file once."""

    path = Path(path)
    path = path / "lambda.csv" if path.is_dir() else path
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            header = reader.fieldnames or []
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the study's lambda table: {exc}") from exc
    missing = [c for c in STUDY_COLUMNS if c not in header]
    if missing:
        raise ValueError(f"{path}: missing columns {missing} (need {list(STUDY_COLUMNS)})")
    by_model = {r["model"]: (line, r) for line, r in enumerate(rows, start=2)}
    out = {}
    for name in models:
        if name not in by_model:
            raise ValueError(f"{path}: no row for model {name!r}")
        line, row = by_model[name]
        ql1 = name.startswith("Ql1")
        values = {}
        for column in ("lambda",) + (("lambda_l0", "alpha") if ql1 else ()):
            try:
                values[column] = float(row[column])
            except ValueError:
                values[column] = math.nan
            if not math.isfinite(values[column]):
                raise ValueError(f"{path}:{line}: model {name!r}, column {column!r}: no "
                                 f"finite estimate ({row[column]!r})")
        try:
            out[name] = Precisions(values["lambda"], values.get("lambda_l0"), values.get("alpha"))
        except ValueError as exc:
            raise ValueError(f"{path}:{line}: model {name!r}: {exc}") from None
    return out


def sampling_games(specs: Mapping[str, GameSpec], cfg: Config | None = None,
                   cache: UtilityCache | None = None) -> dict[str, IntersectionGame]:
    """One ``IntersectionGame`` per sampling scheme; S(1) is derived from sample 0 if absent.
    ``cache`` (:class:`~.utilities.UtilityCache`) shares utility terms with earlier games.

    A given S(1) game whose players are another scheme's sample 0 (``_prototypes_of``, as the
    game builder sends them) takes that scheme's utilities restricted to sample 0 instead of
    computing them again: the same numbers (every term is per trajectory or per trajectory
    pair, and the pairs that game would prune are pruned at a gap whose u_v_inh is 1.0 either
    way), one utility computation fewer per game.
    """
    cfg = cfg or default()
    utilities = {}
    for sampling, spec in specs.items():
        if sampling != "S(1)":
            utilities[sampling] = GameUtilities.from_spec(spec, cfg.utility, cache)
    games = {}
    for sampling, spec in specs.items():
        if sampling == "S(1)":
            parent = next((s for s in utilities if _prototypes_of(spec, specs[s])), None)
            util = (GameUtilities.from_spec(spec, cfg.utility, cache) if parent is None
                    else utilities[parent].restrict([0]))
        else:
            util = utilities[sampling]
        games[sampling] = IntersectionGame(spec, util)
    if "S(1)" not in games and games:
        parent = next(iter(games.values()))
        s1 = parent.spec.select([0])
        games["S(1)"] = IntersectionGame(s1, parent.utilities.restrict([0]))
    return games


def _prototypes_of(spec: GameSpec, parent: GameSpec) -> bool:
    """Whether ``spec`` is ``parent``'s sample 0 in everything the utilities depend on: one
    trajectory per manoeuvre, bit for bit ``parent``'s first one with its pedestrian flag,
    the same vehicle sizes and collision types."""
    if spec.collision != parent.collision or len(spec.agents) != len(parent.agents):
        return False
    for a, p in zip(spec.agents, parent.agents):
        if (a.length, a.width, len(a.trajectories)) != (p.length, p.width, len(p.trajectories)):
            return False
        for t, pt, f, pf in zip(a.trajectories, p.trajectories, a.ped_conflict, p.ped_conflict):
            if len(t) != 1 or t[0].tobytes() != pt[0].tobytes() or bool(f[0]) != bool(pf[0]):
                return False
    return True


def solve_models(specs: Mapping[str, GameSpec], models: Iterable[BehaviourModel] = MODELS,
                 cfg: Config | None = None,
                 precisions: Mapping[str, Precisions] | None = None,
                 cache: UtilityCache | None = None) -> dict[str, ModelSolution]:
    """Solve the game (given per sampling scheme) with every requested model, by name.

    ``precisions`` (by model name) may give a Ql1 model its own alpha (else
    ``solver.ql1_alpha``); the lambdas only matter for mixed responses (``ModelSolution.mixed``).
    ``cache``: a :class:`~.utilities.UtilityCache` the caller keeps across the games of a
    step (the batch path and the solver node do); the results are the same without it.
    """
    games = sampling_games(specs, cfg, cache)
    return solve_prepared(games, models, cfg, precisions)


def solve_prepared(games: Mapping[str, IntersectionGame], models: Iterable[BehaviourModel] = MODELS,
                   cfg: Config | None = None,
                   precisions: Mapping[str, Precisions] | None = None) -> dict[str, ModelSolution]:
    """``solve_models`` on games whose utilities are already computed."""
    cfg = cfg or default()
    cache: dict[tuple, object] = {}
    rules = {sampling: game.spec.rule_profile() for sampling, game in games.items()}
    out = {}
    for model in models:
        if model.sampling not in games:
            raise ValueError(f"model {model.name} needs a {model.sampling} game; "
                             f"have {sorted(games)}")
        game = games[model.sampling]
        level1 = game.level1(model.g2_for_solving)
        shared = _Shared(cache, (model.sampling, model.g2_for_solving), level1, cfg)
        given = (precisions or {}).get(model.name)
        alpha = given.alpha if given is not None and given.alpha is not None else shared.alpha
        agents = tuple(_agent_solution(model, shared, rules[model.sampling], i, alpha)
                       for i in range(game.spec.n_agents))
        note = ("no pure Nash equilibrium" if model.metamodel == "PNE-QE"
                and not shared.equilibria() else "")
        out[model.name] = ModelSolution(model, agents, level1, note)
    return out


class _Shared:
    """Per-G_1 results several models reuse: level-0 choices, level-1 best responses and pure
    Nash equilibria."""

    def __init__(self, cache: dict, key: tuple, level1: Level1Game, cfg: Config):
        self.cache, self.key, self.payoffs = cache, key, level1.game.payoffs
        self.tol = cfg.solver.tie_tolerance
        self.alpha = cfg.solver.ql1_alpha

    def level0(self, response: str) -> list[sc.AgentSolution]:
        key = self.key + ("level0", response)
        if key not in self.cache:
            self.cache[key] = [sc.ql0(self.payoffs, i, response, self.tol)
                               for i in range(self.payoffs.shape[0])]
        return self.cache[key]

    def responses(self) -> dict:
        """The best-response memo of this G_1 (``solution_concepts.best_responses``)."""
        return self.cache.setdefault(self.key + ("responses",), {})

    def equilibria(self) -> list[tuple[int, ...]]:
        key = self.key + ("pne",)
        if key not in self.cache:
            self.cache[key] = sc.pure_nash(self.payoffs, self.tol)
        return self.cache[key]


def _agent_solution(model: BehaviourModel, shared: _Shared, rules: Sequence[int],
                    i: int, alpha: float) -> sc.AgentSolution:
    if model.metamodel == "Ql0":
        return shared.level0(model.g1)[i]
    if model.metamodel == "Ql1":  # eq. eqn:ql1_g1: level-0 share alpha
        return sc.ql1(shared.payoffs, i, shared.level0(model.g1), alpha, shared.tol,
                      shared.responses())
    if model.metamodel == "QlkR":
        return sc.qlkr(shared.payoffs, i, rules, shared.tol, shared.responses())
    return sc.pne_qe(shared.payoffs, i, shared.equilibria())
