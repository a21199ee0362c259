"""Game structure: the general hierarchical game and its 2-level intersection instance.

The paper (section "Formalization") defines a hierarchical game by N agents, K action levels,
action sets A_{i,k}, mapping functions f_{i,1}: X_i -> P(A_{i,1}) and
f_{i,k}: A_{i,1} x ... x A_{i,k-1} -> P(A_{i,k}), strategies s_i = (a_{i,1}, ..., a_{i,K}) and
utilities U = {u_i(s_i, s_-i)}.  ``HierarchicalGame`` is that definition and
``backward_induction`` is the paper's Algorithm "Backward induction for a hierarchical game":
solve the action-level game G_k at every level root (nodes whose parent lies on the level
above), bottom up, each level's utilities being the game values V*_{k+1} of the level below,
tracking every solution when an action-level game has several.

``IntersectionGame`` is the K = 2 instance of section "Game Structure" (manoeuvres over
trajectory samples) solved the same way but on arrays: G_2 under *every* manoeuvre profile at
once, exploiting that u_v_inh is a minimum of pairwise terms.  ``reference`` checks it against
``backward_induction`` on enumerated profiles.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Callable, Hashable, Sequence

import numpy as np

from .spec import GameSpec
from .utilities import GameUtilities, aggregate

#: A solution concept of an action-level game: payoffs (N, n_1, ..., n_N) -> solution profiles.
Concept = Callable[[np.ndarray], Sequence[tuple[int, ...]]]


@dataclass(frozen=True)
class NormalFormGame:
    """An N-player normal-form game: ``payoffs[i][a_1, ..., a_N]`` = u_i(a) (cf. nashpy.Game)."""

    payoffs: np.ndarray

    def __post_init__(self) -> None:
        payoffs = np.asarray(self.payoffs, dtype=float)
        if payoffs.ndim < 2 or payoffs.shape[0] != payoffs.ndim - 1:
            raise ValueError(f"payoffs must have shape (N, n_1, ..., n_N), got {payoffs.shape}")
        if 0 in payoffs.shape or not np.all(np.isfinite(payoffs)):
            raise ValueError("payoffs must be finite with non-empty action sets")
        object.__setattr__(self, "payoffs", payoffs)

    @property
    def n_agents(self) -> int:
        return self.payoffs.shape[0]

    @property
    def shape(self) -> tuple[int, ...]:
        return self.payoffs.shape[1:]

    def __getitem__(self, profile: tuple[int, ...]) -> np.ndarray:
        """The utility vector (u_1, ..., u_N) of a pure profile."""
        return self.payoffs[(slice(None),) + tuple(profile)]


@dataclass(frozen=True)
class HierarchicalGame:
    """The paper's hierarchical game for N agents and K levels.

    ``actions(i, partial)`` is f_{i,k}: agent i's available actions at level
    k = len(partial) + 1 after its own partial strategy ``partial`` (for k = 1, ``partial`` is
    empty and the result is f_{i,1}(X_i)).  ``utility(profile)`` maps a profile of complete
    strategies (one K-tuple per agent) to the N utilities u_i.
    """

    n_agents: int
    n_levels: int
    actions: Callable[[int, tuple], Sequence[Hashable]]
    utility: Callable[[tuple[tuple, ...]], Sequence[float]]


@dataclass(frozen=True)
class Solution:
    """One solution of a hierarchical game: a strategy profile and its value V*_1."""

    strategies: tuple[tuple, ...]
    values: tuple[float, ...]


def backward_induction(game: HierarchicalGame, concepts: Sequence[Concept],
                       ties: str = "all", max_branches: int = 4096) -> list[Solution]:
    """Algorithm "Backward induction for a hierarchical game", tracking multiple solutions.

    ``concepts[k-1]`` solves the action-level game G_k.  With ``ties="all"`` every solution of
    every G_k is propagated (the algorithm "repeated for each solution"): a level game is
    instantiated once per combination of its children's solutions, at most ``max_branches``
    times.  ``ties="first"`` keeps only the first solution of each G_k.
    """
    if len(concepts) != game.n_levels:
        raise ValueError(f"need one solution concept per level ({game.n_levels}), "
                         f"got {len(concepts)}")
    if ties not in ("all", "first"):
        raise ValueError(f"ties must be 'all' or 'first', got {ties!r}")
    root = tuple(() for _ in range(game.n_agents))
    return [Solution(s, tuple(float(v) for v in vals))
            for s, vals in _solve_level(game, concepts, 1, root, ties, max_branches)]


def _solve_level(game, concepts, level, partial, ties, max_branches):
    """Alternatives (continuation strategies, values) of the level root reached by ``partial``."""
    sets = [list(game.actions(i, partial[i])) for i in range(game.n_agents)]
    if any(not s for s in sets):
        empty = [i for i, s in enumerate(sets) if not s]
        raise ValueError(f"level {level}: agents {empty} have no available action")
    shape = tuple(len(s) for s in sets)
    profiles = list(itertools.product(*(range(n) for n in shape)))
    children = {}
    for prof in profiles:
        step = tuple(p + (sets[i][a],) for i, (p, a) in enumerate(zip(partial, prof)))
        if level == game.n_levels:
            children[prof] = [(tuple(() for _ in prof), np.asarray(game.utility(step), float))]
        else:
            children[prof] = _solve_level(game, concepts, level + 1, step, ties, max_branches)
    n_games = int(np.prod([len(children[p]) for p in profiles], dtype=float))
    if n_games > max_branches:
        raise ValueError(f"level {level}: {n_games} combinations of lower-level solutions "
                         f"exceed max_branches={max_branches}")
    out = []
    for choice in itertools.product(*(range(len(children[p])) for p in profiles)):
        payoffs = np.empty((game.n_agents,) + shape)
        for prof, c in zip(profiles, choice):
            payoffs[(slice(None),) + prof] = children[prof][c][1]
        solutions = list(concepts[level - 1](payoffs))
        for sol in solutions[:1] if ties == "first" else solutions:
            cont, value = children[sol][choice[profiles.index(sol)]]
            strategies = tuple((sets[i][a],) + cont[i] for i, a in enumerate(sol))
            out.append((strategies, value))
        if ties == "first":
            break
    return out


@dataclass(frozen=True)
class Level1Game:
    """G_1 of an intersection game after solving every G_2 with one response (MX or MM).

    ``game.payoffs[i][m]`` = V*_2(i) = u_i at the G_2 solution under manoeuvre profile m
    (section "Utilities": u_i(a_{i,1}, a_{-i,1}) = V*_{2,eta}(i)); ``sample[i][m]`` is the
    trajectory sample agent i plays there.
    """

    game: NormalFormGame
    sample: np.ndarray
    response: str


class IntersectionGame:
    """The N-player 2-level hierarchical game of one ``GameSpec`` (section "Game Structure").

    Level 1: manoeuvres; level 2: trajectory samples, f_{i,2}(a_{i,1}) = the samples of that
    manoeuvre.  Utilities are computed once on construction.
    """

    def __init__(self, spec: GameSpec, utilities: GameUtilities):
        if utilities.shape != spec.shape:
            raise ValueError(f"utilities of shape {utilities.shape} do not match the game "
                             f"{spec.shape}")
        self.spec = spec
        self.utilities = utilities
        self._level1: dict[str, Level1Game] = {}

    def level1(self, response: str) -> Level1Game:
        """G_1 with every G_2 solved by maxmax ("MX") or maxmin ("MM"); cached."""
        if response not in self._level1:
            self._level1[response] = solve_level2(self.utilities, response)
        return self._level1[response]


def solve_level2(util: GameUtilities, response: str) -> Level1Game:
    """Solve G_2 under every manoeuvre profile with a non-strategic response, vectorised.

    Agent i's maxmax (eq. ``ns_br``) value of sample k under profile m is
    W . [min_j max_{k_j} u_v_inh(k, k_j), u_p_inh(k), u_v_exc(k)] because u_v_inh is a minimum
    of terms that each depend on one other agent; maxmin (eq. ``ns_mm``) takes min_{k_j}.
    Ties between samples go to the lowest index (sample 0 is the S(1) prototype).  With a
    single sample per manoeuvre (S(1)) both responses coincide.
    """
    if response not in ("MX", "MM"):
        raise ValueError(f"G2 response must be 'MX' or 'MM', got {response!r}")
    shape, n = util.shape, util.n_agents
    choice = np.empty((n,) + shape, dtype=np.intp)
    for i in range(n):
        choice[i] = _best_samples(util, i, response)
    # flat index (m_i, k_i) of every agent's chosen sample under every profile
    own = [_along(np.arange(0, m * util.n_samples, util.n_samples)[:, None], i, n)[..., 0]
           + choice[i] for i, m in enumerate(shape)]
    inh: list = [None] * n
    for i, j in itertools.combinations(range(n), 2):
        # u_v_inh(a_i, a_j) is symmetric: one gather serves both agents of the pair
        block = util.inh[(i, j)]                                # (M_i, K, M_j, K)
        pair = block.take(own[i] * (block.shape[2] * block.shape[3]) + own[j])
        inh[i] = pair if inh[i] is None else np.minimum(inh[i], pair, out=inh[i])
        inh[j] = pair.copy() if inh[j] is None else np.minimum(inh[j], pair, out=inh[j])
    payoffs = np.empty((n,) + shape)
    for i in range(n):
        term = np.ones(shape) if inh[i] is None else inh[i]    # u_v_inh = 1 with no other agent
        payoffs[i] = aggregate(term, util.ped[i].take(own[i]), util.exc[i].take(own[i]),
                               util.weights)
    return Level1Game(NormalFormGame(payoffs), choice, response)


def _best_samples(util: GameUtilities, i: int, response: str) -> np.ndarray:
    """Agent i's G_2 choice (first best sample) under every manoeuvre profile: (M_1, ..., M_N).

    The values W . [u_v_inh, u_p_inh, u_v_exc] are laid out (m_-i..., m_i, k): i's own terms
    (M_i, K) then broadcast over the leading axes, and every operand keeps the trailing
    (M_i, K) block unit-stride.

    With w_inh > 0 the weighted sum is taken before the minimum over the other agents, on
    each agent's (M_j, M_i, K) extremes: for fixed i's terms, x -> W . [x, u_p_inh, u_v_exc]
    is a composition of correctly rounded multiplications by a positive constant and
    additions, each monotone non-decreasing, so min_j W . [e_j, ...] = W . [min_j e_j, ...]
    bit for bit (NaN stays NaN), and the profile-sized tensor is only ever a minimum.
    """
    n = util.n_agents
    others = [j for j in range(n) if j != i]
    early = util.weights[0] > 0
    inh = None
    for pos, j in enumerate(others):
        agg = np.ascontiguousarray(_sample_extreme(util, i, j, response).transpose(2, 0, 1))
        if early:
            agg = aggregate(agg, util.ped[i], util.exc[i], util.weights)
        target = [1] * (n - 1) + list(agg.shape[1:])      # (M_j, M_i, K) on axes (pos, -2, -1)
        target[pos] = agg.shape[0]
        agg = agg.reshape(target)
        inh = agg if inh is None else np.minimum(inh, agg)
    if inh is None:                                       # no other agent: u_v_inh = 1
        inh, early = np.ones(util.exc[i].shape), False
    value = inh if early else aggregate(inh, util.ped[i], util.exc[i], util.weights)
    if not util.complete[i]:
        value = np.where(util.valid[i], value, -np.inf)
    full = tuple(util.shape[j] for j in others) + util.exc[i].shape
    if value.shape != full:
        value = np.broadcast_to(value, full)
    best = value.argmax(axis=-1)                                      # (m_-i..., m_i)
    return best.transpose(tuple(range(i)) + (n - 1,) + tuple(range(i, n - 1)))


def _sample_extreme(util: GameUtilities, i: int, j: int, response: str) -> np.ndarray:
    """max (MX) / min (MM) over j's valid samples of u_v_inh(a_i, a_j): (M_i, K, M_j)."""
    block = util.inh[(i, j)]                           # (M_i, K, M_j, K_j)
    if not util.complete[j]:
        block = np.where(util.valid[j][None, None], block, -np.inf if response == "MX" else np.inf)
    return block.max(axis=3) if response == "MX" else block.min(axis=3)


def _along(arr: np.ndarray, i: int, n: int) -> np.ndarray:
    """Put an (M_i, K) array on profile axis i of an (M_1, ..., M_N, K) broadcast shape."""
    return _place(arr, (i,), n)


def _place(arr: np.ndarray, axes: tuple[int, ...], n: int) -> np.ndarray:
    """Broadcast an array whose leading dims are profile axes ``axes`` (in that order)."""
    order = sorted(range(len(axes)), key=axes.__getitem__)
    if order != list(range(len(axes))):
        arr = arr.transpose(order + list(range(len(axes), arr.ndim)))
    target = [1] * n + [arr.shape[-1]]
    for r, ax in enumerate(sorted(axes)):
        target[ax] = arr.shape[r]
    return arr.reshape(target)
