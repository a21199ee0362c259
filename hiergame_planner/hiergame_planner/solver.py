"""Solve one intersection game with the behaviour models: the function every front end calls.

The batch CLI, the demo and the ROS solver node all go through ``solve_models``: it builds each
sampling scheme's ``IntersectionGame`` once (utilities and distance tensors computed once per
game), solves G_2 once per (sampling, G_2 response), finds pure Nash equilibria once per G_1,
and then applies each model's G_1 concept.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import numpy as np

from . import solution_concepts as sc
from .config import Config, default
from .game import IntersectionGame, Level1Game
from .models import MODELS, BehaviourModel
from .spec import GameSpec
from .utilities import GameUtilities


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

    def mixed(self, i: int, precision: float) -> np.ndarray:
        """Agent i's quantal response over its manoeuvres with precision lambda."""
        return self.agents[i].mixed(precision)


def sampling_games(specs: Mapping[str, GameSpec], cfg: Config | None = None) -> dict[str, IntersectionGame]:
    """One ``IntersectionGame`` per sampling scheme; S(1) is derived from sample 0 if absent."""
    cfg = cfg or default()
    games = {}
    for sampling, spec in specs.items():
        games[sampling] = IntersectionGame(spec, GameUtilities.from_spec(spec, cfg.utility))
    if "S(1)" not in games and games:
        parent = next(iter(games.values()))
        s1 = parent.spec.select([0])
        games["S(1)"] = IntersectionGame(s1, parent.utilities.restrict([0]))
    return games


def solve_models(specs: Mapping[str, GameSpec], models: Iterable[BehaviourModel] = MODELS,
                 cfg: Config | None = None) -> dict[str, ModelSolution]:
    """Solve the game (given per sampling scheme) with every requested model, by name."""
    games = sampling_games(specs, cfg)
    return solve_prepared(games, models, cfg)


def solve_prepared(games: Mapping[str, IntersectionGame], models: Iterable[BehaviourModel] = MODELS,
                   cfg: Config | None = None) -> dict[str, ModelSolution]:
    """``solve_models`` on games whose utilities are already computed."""
    cfg = cfg or default()
    cache: dict[tuple, object] = {}
    out = {}
    for model in models:
        if model.sampling not in games:
            raise ValueError(f"model {model.name} needs a {model.sampling} game; "
                             f"have {sorted(games)}")
        game = games[model.sampling]
        level1 = game.level1(model.g2_for_solving)
        shared = _Shared(cache, (model.sampling, model.g2_for_solving), level1, cfg)
        agents = tuple(_agent_solution(model, shared, game.spec.rule_profile(), i)
                       for i in range(game.spec.n_agents))
        note = ("no pure Nash equilibrium" if model.metamodel == "PNE-QE"
                and not shared.equilibria() else "")
        out[model.name] = ModelSolution(model, agents, level1, note)
    return out


class _Shared:
    """Per-G_1 results several models reuse: level-0 choices and pure Nash equilibria."""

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

    def equilibria(self) -> list[tuple[int, ...]]:
        key = self.key + ("pne",)
        if key not in self.cache:
            self.cache[key] = sc.pure_nash(self.payoffs, self.tol)
        return self.cache[key]


def _agent_solution(model: BehaviourModel, shared: _Shared, rules: Sequence[int],
                    i: int) -> sc.AgentSolution:
    if model.metamodel == "Ql0":
        return shared.level0(model.g1)[i]
    if model.metamodel == "Ql1":
        return sc.ql1(shared.payoffs, i, shared.level0(model.g1), shared.alpha, shared.tol)
    if model.metamodel == "QlkR":
        return sc.qlkr(shared.payoffs, i, rules, shared.tol)
    return sc.pne_qe(shared.payoffs, i, shared.equilibria())
