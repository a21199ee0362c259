"""Brute-force reference: the solution concepts by plain enumeration of joint profiles.

This is the executable specification the vectorised solvers are tested against (property
tests) and measured against (``bench/solve_bench.py``).  Nothing here is clever: every G_2 is
solved by enumerating all joint trajectory profiles of its manoeuvre profile, every G_1
concept by looping over all joint manoeuvre profiles.  Its cost grows with
prod_i |A_{i,1}| x prod_i |A_{i,2}|, so use it on small games only.
"""
from __future__ import annotations

import itertools
from typing import Sequence

import numpy as np

from .game import HierarchicalGame
from .utilities import GameUtilities


def samples_of(util: GameUtilities, i: int, m: int) -> list[int]:
    """Valid trajectory samples of agent i's manoeuvre m: f_{i,2}(m)."""
    return [int(k) for k in np.flatnonzero(util.valid[i][m])]


def as_hierarchical_game(util: GameUtilities) -> HierarchicalGame:
    """The 2-level game of ``util`` in the paper's general form (actions are indices)."""
    def actions(i: int, partial: tuple) -> list[int]:
        return list(range(util.shape[i])) if not partial else samples_of(util, i, partial[0])

    def utility(profile: tuple[tuple, ...]) -> list[float]:
        return [util.utility(i, profile) for i in range(util.n_agents)]

    return HierarchicalGame(util.n_agents, 2, actions, utility)


def level2_by_enumeration(util: GameUtilities, response: str,
                          profiles=None) -> tuple[np.ndarray, np.ndarray]:
    """(G_1 payoffs, G_2 sample choices) by enumerating every G_2 subgame's joint profiles.

    Agent i's MX (MM) value of a sample is the max (min) of u_i over all joint profiles of
    the others' samples; its choice is the first sample of highest value.  ``profiles``
    restricts the work to some manoeuvre profiles (the other entries stay unset).
    """
    n, shape = util.n_agents, util.shape
    pick = max if response == "MX" else min
    payoffs, choice = np.empty((n,) + shape), np.empty((n,) + shape, dtype=np.intp)
    for m in profiles if profiles is not None else itertools.product(*(range(s) for s in shape)):
        options = [samples_of(util, i, m[i]) for i in range(n)]
        value: list[dict[int, float]] = [{} for _ in range(n)]
        for joint in itertools.product(*options):
            played = [(m[j], joint[j]) for j in range(n)]
            for i in range(n):
                u = util.utility(i, played)
                k = joint[i]
                value[i][k] = u if k not in value[i] else pick(value[i][k], u)
        for i in range(n):
            best = max(value[i].values())
            choice[(i,) + m] = min(k for k, v in value[i].items() if v == best)
        played = [(m[j], int(choice[(j,) + m])) for j in range(n)]
        for i in range(n):
            payoffs[(i,) + m] = util.utility(i, played)
    return payoffs, choice


def _profiles(shape: Sequence[int]):
    return itertools.product(*(range(s) for s in shape))


def level0_set(payoffs: np.ndarray, i: int, response: str, tol: float) -> set[int]:
    """Ql0 solution set of agent i by looping over all profiles (eqs. ``ns_br``/``ns_mm``)."""
    pick = max if response == "MX" else min
    values = {}
    for p in _profiles(payoffs.shape[1:]):
        v = payoffs[(i,) + p]
        values[p[i]] = v if p[i] not in values else pick(values[p[i]], v)
    top = max(values.values())
    return {a for a, v in values.items() if v >= top - tol}


def best_response_profiles(payoffs: np.ndarray, i: int, beliefs, tol: float) -> set[tuple]:
    """(a*_i, belief_-i) profiles of agent i's best responses to each belief."""
    out = set()
    for belief in beliefs:
        row = {a: payoffs[(i,) + tuple(a if j == i else b for j, b in enumerate(belief))]
               for a in range(payoffs.shape[1 + i])}
        top = max(row.values())
        out |= {tuple(a if j == i else b for j, b in enumerate(belief))
                for a, v in row.items() if v >= top - tol}
    return out


def level1_profiles(payoffs: np.ndarray, i: int, response: str, tol: float) -> set[tuple]:
    """Ql1 level-1 solution profiles: best responses to all combinations of level-0 choices."""
    sets = [sorted(level0_set(payoffs, j, response, tol)) if j != i else [0]
            for j in range(payoffs.shape[0])]
    return best_response_profiles(payoffs, i, itertools.product(*sets), tol)


def pure_nash_profiles(payoffs: np.ndarray, tol: float) -> set[tuple]:
    """Pure Nash equilibria by checking every unilateral deviation of every profile."""
    out = set()
    for p in _profiles(payoffs.shape[1:]):
        if all(payoffs[(i,) + p] >= payoffs[(i,) + p[:i] + (d,) + p[i + 1:]] - tol
               for i in range(payoffs.shape[0]) for d in range(payoffs.shape[1 + i])):
            out.add(p)
    return out


def solve_model_sets(payoffs: np.ndarray, metamodel: str, g1: str | None,
                     rules: Sequence[int], tol: float) -> list[set]:
    """Per agent: the manoeuvre set (Ql0) or solution-profile set (others) of a metamodel."""
    n = payoffs.shape[0]
    if metamodel == "Ql0":
        return [level0_set(payoffs, i, g1, tol) for i in range(n)]
    if metamodel == "Ql1":
        return [level1_profiles(payoffs, i, g1, tol) for i in range(n)]
    if metamodel == "QlkR":
        return [best_response_profiles(payoffs, i, [tuple(rules)], tol) for i in range(n)]
    equilibria = pure_nash_profiles(payoffs, tol)
    return [set(equilibria) for _ in range(n)]
