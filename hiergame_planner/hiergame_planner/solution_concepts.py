"""Solution concepts of section "Solution concepts in hierarchical games".

All functions act on an action-level game's payoff tensor ``payoffs`` of shape
(N, n_1, ..., n_N) (a ``NormalFormGame``) and are vectorised over the whole profile tensor.

* maxmax (MX), eq. ``ns_br``: a*_i = argmax_{a_i} max_{a_-i} u_i(a_i, a_-i)
* maxmin (MM), eq. ``ns_mm``: a*_i = argmax_{a_i} min_{a_-i} u_i(a_i, a_-i)
* Ql0: level-0 agents playing MX or MM; Ql1 (eq. ``eqn:ql1_g1``): a mixture with weight alpha
  of level-0 and level-1, level-1 best responding to the others' pure level-0 choices;
* QlkR (eq. ``qlkr_model_eqn_br``): best response to everyone else following the rules R_-i;
* PNE-QE (eqs. ``ns_ne``, ``ns_mne``): pure Nash equilibria with quantal errors.

Each metamodel returns an ``AgentSolution``: agent i's solution set together with the model's
own evaluation U_b of each of i's actions, from which follow the model error
eps_{i,b} = min over solutions a* of [U_b(a*_i) - U_b(a^o_i)] (section "Estimation of game
parameters") and the quantal (logit) mixed response with precision lambda.  Ties within
``tol`` keep every tied action: multiple solutions are sets.
"""
from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np


def argmax_set(values: np.ndarray, tol: float) -> tuple[int, ...]:
    """Every index whose value is within ``tol`` of the maximum (ascending)."""
    flat = np.asarray(values, dtype=float).ravel().tolist()
    top = max(flat)
    if top != top or any(v != v for v in flat):  # NaN: np.max is NaN, nothing qualifies
        return ()
    top -= tol
    return tuple(k for k, v in enumerate(flat) if v >= top)


def others_axes(n: int, i: int) -> tuple[int, ...]:
    """Axes of a single agent's payoff tensor that belong to agents other than i."""
    return tuple(a for a in range(n) if a != i)


def maxmax_values(payoffs: np.ndarray, i: int) -> np.ndarray:
    """max_{a_-i} u_i(a_i, a_-i) for every a_i: the MX evaluation of eq. ``ns_mbr``."""
    return np.max(payoffs[i], axis=others_axes(payoffs.shape[0], i)) if payoffs.shape[0] > 1 \
        else payoffs[i].copy()


def maxmin_values(payoffs: np.ndarray, i: int) -> np.ndarray:
    """min_{a_-i} u_i(a_i, a_-i) for every a_i: the MM evaluation of eq. ``ns_mmm``."""
    return np.min(payoffs[i], axis=others_axes(payoffs.shape[0], i)) if payoffs.shape[0] > 1 \
        else payoffs[i].copy()


def response_values(payoffs: np.ndarray, i: int, profile: Sequence[int]) -> np.ndarray:
    """u_i(a_i, a_-i) for every a_i with the others fixed at ``profile`` (its i-th entry unused)."""
    index = tuple(slice(None) if j == i else int(a) for j, a in enumerate(profile))
    return payoffs[i][index]


def pure_nash(payoffs: np.ndarray, tol: float = 1e-9) -> list[tuple[int, ...]]:
    """All pure-strategy Nash equilibria (eq. ``ns_ne``), in lexicographic order.

    A profile is an equilibrium when every agent's payoff is within ``tol`` of its best
    response; tested at once over the whole profile tensor.
    """
    stable = np.ones(payoffs.shape[1:], dtype=bool)
    for i in range(payoffs.shape[0]):
        stable &= payoffs[i] >= payoffs[i].max(axis=i, keepdims=True) - tol
    return [tuple(int(a) for a in p) for p in np.argwhere(stable)]


@dataclass(frozen=True)
class AgentSolution:
    """Agent i's solutions under one behaviour model.

    ``profiles`` are the solution manoeuvre profiles as agent i reasons about them (entry i is
    its own choice a*_i, the rest its belief a*_-i); ``evaluations[r]`` is U_b(a_i; profile r)
    for every a_i.  ``level0``/``alpha`` are set for Ql1, whose response mixes in level-0.
    An empty ``profiles`` means the concept has no solution (e.g. no pure Nash equilibrium).
    """

    agent: int
    profiles: tuple[tuple[int, ...], ...]
    evaluations: np.ndarray
    level0: "AgentSolution | None" = None
    alpha: float | None = None

    @property
    def exists(self) -> bool:
        """False when the concept has no solution for this game."""
        return bool(self.profiles)

    @functools.cached_property
    def manoeuvres(self) -> tuple[int, ...]:
        """The solution set {a*_i} (sorted indices of A_{i,1}; computed once)."""
        return tuple(sorted({p[self.agent] for p in self.profiles}))

    def regrets(self) -> np.ndarray:
        """min over solutions r of U_b(a*_i; r) - U_b(a_i; r), for every a_i (read-only).

        Computed once per solution (the decisions' mixed responses, Ql1's level-0 part shared
        by several models and the errors all read it); with a single solution profile the
        minimum is that profile's row, the same numbers without the reduction.
        """
        return self._regret_row

    @functools.cached_property
    def _regret_row(self) -> np.ndarray:
        row = self._compute_regrets()
        row.flags.writeable = False
        return row

    def _compute_regrets(self) -> np.ndarray:
        if not self.exists:
            return np.full(self.evaluations.shape[-1], math.nan)
        if len(self.profiles) == 1:
            row = self.evaluations[0]
            return row[self.profiles[0][self.agent]] - row
        own = [p[self.agent] for p in self.profiles]
        best = self.evaluations[np.arange(len(own)), own]
        return np.min(best[:, None] - self.evaluations, axis=0)

    def error(self, observed: int) -> float:
        """eps_{i,b} for the observed manoeuvre index (NaN when there is no solution)."""
        return float(self.regrets()[observed])

    def mixed(self, precision: float, precision_l0: float | None = None,
              memo: dict | None = None) -> np.ndarray:
        """The quantal response over A_{i,1} with precision lambda.

        pi(a_i) proportional to exp(-lambda * min_r [U_b(a*_i; r) - U_b(a_i; r)]): with a single
        belief this is exactly the logit responses of eqs. ``ns_mbr``, ``ns_mmm`` and
        ``qlkr_model_eqn``; with several it is eq. ``ns_mne`` of PNE-QE.  Ql1 mixes in level-0
        with weight alpha (eq. ``eqn:ql1_g1``): pi = alpha pi^QL0(lambda_0) + (1 - alpha)
        pi^QBR(lambda), lambda_0 = ``precision_l0`` (None: the same ``precision``).

        ``memo``: a dict kept across the solutions of one game; the logit response of each
        distinct (regrets, lambda) is then computed once (the 30 models of a game share most
        of them) and the result may be a shared read-only array.
        """
        regret = self.regrets()
        if not self.exists:
            return regret.copy()
        pi = _logit(regret, precision) if memo is None else _memo_logit(regret, precision, memo)
        if self.level0 is not None:
            lam0 = precision if precision_l0 is None else precision_l0
            pi = self.alpha * self.level0.mixed(lam0, memo=memo) + (1.0 - self.alpha) * pi
        return pi


def _logit(regret: np.ndarray, precision: float) -> np.ndarray:
    """pi proportional to exp(-lambda * (regret - min regret)), normalised."""
    logits = -precision * (regret - regret.min())
    pi = np.exp(logits)
    pi /= pi.sum()
    return pi


def _memo_logit(regret: np.ndarray, precision: float, memo: dict) -> np.ndarray:
    """``_logit`` looked up by the regrets' bytes and lambda in ``memo`` (read-only result)."""
    key = ("logit", regret.tobytes(), precision)
    pi = memo.get(key)
    if pi is None:
        pi = memo[key] = _logit(regret, precision)
        pi.flags.writeable = False
    return pi


def ql0(payoffs: np.ndarray, i: int, response: str, tol: float = 1e-9) -> AgentSolution:
    """Level-0 (non-strategic) MX or MM choice of agent i (eqs. ``ns_br`` / ``ns_mm``).

    The belief part of each solution profile is the opponents' profile that attains the max
    (MX) or min (MM) for i's choice, first in lexicographic order.
    """
    if response not in ("MX", "MM"):
        raise ValueError(f"level-0 response must be 'MX' or 'MM', got {response!r}")
    own = payoffs[i]
    rows = own.transpose((i,) + others_axes(own.ndim, i)).reshape(own.shape[i], -1)
    if response == "MX":
        values, belief = rows.max(axis=1), rows.argmax(axis=1)
    else:
        values, belief = rows.min(axis=1), rows.argmin(axis=1)
    others = own.shape[:i] + own.shape[i + 1:]            # rows: a_i; columns: a_-i in order
    profiles = []
    belief = belief.tolist()
    for a in argmax_set(values, tol):
        flat, rest = belief[a], []
        for size in reversed(others):                     # np.unravel_index, C order
            flat, r = divmod(flat, size)
            rest.append(r)
        rest.reverse()
        profiles.append(tuple(rest[:i] + [a] + rest[i:]))
    return AgentSolution(i, tuple(profiles), np.repeat(values[None], len(profiles), axis=0))


def best_responses(payoffs: np.ndarray, i: int, beliefs: Sequence[Sequence[int]],
                   tol: float = 1e-9, memo: dict | None = None) -> AgentSolution:
    """Agent i's best responses to each belief profile a_-i (its entry i is ignored).

    ``memo``, a dict kept across the models of one ``payoffs`` (and ``tol``), holds each
    belief's response values and best set, so that Ql1 (MX and MM) and QlkR, which often hold
    the same beliefs, compute each level-1 best response once.
    """
    memo = {} if memo is None else memo
    profiles, rows = [], []
    for belief in beliefs:
        key = (i,) + tuple(-1 if j == i else int(b) for j, b in enumerate(belief))
        found = memo.get(key)
        if found is None:
            values = response_values(payoffs, i, belief)
            found = memo[key] = (values, argmax_set(values, tol))
        values, best = found
        for a in best:
            profiles.append(tuple(a if j == i else int(b) for j, b in enumerate(belief)))
            rows.append(values)
    return AgentSolution(i, tuple(profiles), np.array(rows).reshape(len(rows), payoffs.shape[1 + i]))


def ql1(payoffs: np.ndarray, i: int, level0: Sequence[AgentSolution], alpha: float,
        tol: float = 1e-9, memo: dict | None = None) -> AgentSolution:
    """Ql1 (eq. ``eqn:ql1_g1``): level-1 best response to the others' level-0 MX/MM choices.

    ``level0[j]`` is ``ql0(payoffs, j, response)`` for every agent (computed once per game).
    Level-1 agents believe the others are pure level-0 responders (eqs. ``ns_br``/``ns_mm``);
    with tied level-0 choices every combination is a belief.  Level-0 is kept for the mixture.
    ``memo``: as for :func:`best_responses`.
    """
    sets = [s.manoeuvres if j != i else (0,) for j, s in enumerate(level0)]
    level1 = best_responses(payoffs, i, list(itertools.product(*sets)), tol, memo)
    return AgentSolution(i, level1.profiles, level1.evaluations, level0=level0[i],
                         alpha=float(alpha))


def qlkr(payoffs: np.ndarray, i: int, rule_profile: Sequence[int],
         tol: float = 1e-9, memo: dict | None = None) -> AgentSolution:
    """QlkR (eq. ``qlkr_model_eqn_br``): best response to R_-i(X_-i), the others' rule actions
    (``memo``: as for :func:`best_responses`)."""
    return best_responses(payoffs, i, [tuple(rule_profile)], tol, memo)


def pne_qe(payoffs: np.ndarray, i: int, equilibria: Sequence[tuple[int, ...]]) -> AgentSolution:
    """PNE-QE (eqs. ``ns_ne``/``ns_mne``): i's part of every pure Nash equilibrium.

    ``equilibria`` is ``pure_nash(payoffs)`` (computed once per game for all agents); when it
    is empty the solution does not exist and errors are NaN.
    """
    rows = [response_values(payoffs, i, eq) for eq in equilibria]
    evaluations = np.array(rows).reshape(len(rows), payoffs.shape[1 + i])
    return AgentSolution(i, tuple(tuple(e) for e in equilibria), evaluations)
