"""Utilities of the paper's section "Game Structure: Utilities" (DESIGN.md 7).

u_i(a_{i,2}, a_{-i,2}) = W . [u_v_inh(a_{i,2}, a_{-i,2}), u_p_inh(a_{i,2}), u_v_exc(a_{i,2})]

* excitatory      u_v_exc(a) = min(||a|| / d_g, 1), ||a|| the path length over the horizon;
* vehicle inhib.  u_v_inh(a_i, a_j) = erf((d(a_i, a_j) - d*) / (2 sigma)), the closed form of
                  the paper's integral  int erf[(d - theta) / (sigma sqrt 2)] N(theta; d*, sigma)
                  d theta; with several others the minimum over j, with none 1;
* pedestrian      u_p_inh(a) = -1 if a enters a relevant pedestrian's crosswalk while the
                  pedestrian has the right of way, else 1.

d(a_i, a_j) is the minimum over the horizon of the gap between the two footprints.  Footprints
are covered by discs (``footprint_discs``): a car of 4.5 x 1.8 m by 3 discs of radius 1.17 m,
which over-estimates the side extent by ~0.27 m and never under-estimates any extent, so the
gap is conservative.  All pairwise gaps of a game are computed once, vectorised over every
trajectory pair and time step (``GameUtilities.from_spec``); solvers only index into them.
The games of one planning step share most of their players, so a ``UtilityCache`` kept
across them computes each agent's terms and each agent pair's block once, with the same bits.
"""
from __future__ import annotations

import functools
import itertools
import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.special import erf

from .config import UtilityConfig
from .spec import GameSpec, X, Y, YAW

#: erf(x) == 1.0 exactly in float64 for x >= this; gaps beyond it need no exact distance.
_ERF_SATURATION = 6.0


def aggregate(inh, ped, exc, weights: Sequence[float]):
    """The weighted sum W . [u_v_inh, u_p_inh, u_v_exc] of the utility equation.

    Every solver evaluates utilities through this one function, in this one order, so the
    vectorised and the brute-force paths produce bit-identical numbers.
    """
    return weights[0] * inh + weights[1] * ped + weights[2] * exc


def footprint_discs(length: float, width: float, min_discs: int = 1) -> tuple[np.ndarray, float]:
    """Offsets along the heading [m] and common radius [m] of discs covering a rectangle.

    n = max(min_discs, ceil(length / width)) discs centred on the long axis; radius
    sqrt((length / 2n)^2 + (width / 2)^2) makes every disc cover its slice of the rectangle.
    """
    n = max(int(min_discs), int(math.ceil(length / width - 1e-9)))
    half_slice = length / (2 * n)
    offsets = -length / 2 + half_slice * (1 + 2 * np.arange(n))
    return offsets, float(math.hypot(half_slice, width / 2))


@dataclass(frozen=True)
class Footprints:
    """Disc-covered footprints of n trajectories, laid out for pairwise distance sweeps.

    ``x``/``y`` are (n_discs, n, T) disc-centre coordinates, ``cx``/``cy`` (n, T) the
    footprint centres, ``radius`` the disc radius, ``bound`` the radius of a circle around
    the centre enclosing every disc, ``offsets`` the discs' offsets along the heading.
    """

    x: np.ndarray
    y: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    radius: float
    bound: float
    offsets: np.ndarray

    @classmethod
    def of(cls, traj: np.ndarray, length: float, width: float, min_discs: int = 1) -> "Footprints":
        """Footprints of trajectories ``(n, T, 5)`` of a vehicle of the given size."""
        offsets, radius = footprint_discs(length, width, min_discs)
        cos, sin = np.cos(traj[..., YAW]), np.sin(traj[..., YAW])
        x = traj[None, ..., X] + offsets[:, None, None] * cos[None]
        y = traj[None, ..., Y] + offsets[:, None, None] * sin[None]
        return cls(x, y, np.ascontiguousarray(traj[..., X]), np.ascontiguousarray(traj[..., Y]),
                   radius, float(np.abs(offsets).max() + radius), offsets)

    @property
    def origin(self) -> tuple[float, float]:
        """The first footprint centre: the origin of the float32 sweeps of pairs (self, j)."""
        return self.cx[0, 0], self.cy[0, 0]

    @functools.cached_property
    def local(self) -> tuple[np.ndarray, np.ndarray]:
        """Footprint centres relative to ``origin`` in float32, computed once per agent."""
        return _local(self.cx, self.cy, self.origin)

    @functools.cached_property
    def packed(self) -> np.ndarray:
        """``_packed`` disc centres relative to ``origin``, computed once per agent."""
        return _packed(self, self.origin)

    @functools.cached_property
    def spread(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per step, a circle (x, y, radius), each (T,), around every footprint centre (the
        radius widened by ``_BOUND_SLACK``): computed once per agent, bounds every pair."""
        mx, my = self.cx.mean(axis=0), self.cy.mean(axis=0)
        return mx, my, np.hypot(self.cx - mx, self.cy - my).max(axis=0) + _BOUND_SLACK


def min_gaps(fp_i: Footprints, fp_j: Footprints, prune_beyond: float = math.inf) -> np.ndarray:
    """Minimum footprint gap over the horizon for every trajectory pair: ``(n_i, n_j)``.

    Negative gaps mean overlap.  Pairs whose enclosing circles stay further apart than
    ``prune_beyond`` get that lower bound instead of the exact disc gap (callers pass a bound
    beyond which the utility saturates: erf(...) == 1.0 in float64, so utilities are
    unchanged); when every trajectory of i stays that far from every one of j
    (``_spread_bound``), nothing else is computed.  The sweeps run in float32 on coordinates
    relative to i's first footprint centre (~1e-5 m resolution at scene scale), which halves
    memory traffic; results are deterministic.

    Near pairs' disc gaps are evaluated only at the steps that can hold their minimum
    (``_exact_gaps``), which is exact: they equal the sweep over every step and disc pair bit
    for bit.
    """
    origin = fp_i.origin
    ci = fp_i.local
    cj = _local(fp_j.cx, fp_j.cy, origin)
    outer = fp_i.bound + fp_j.bound
    if math.isfinite(prune_beyond):
        spread = _spread_bound(fp_i, fp_j) - outer
        if spread >= prune_beyond:
            return np.full((len(ci[0]), len(cj[0])), spread)
    centre2 = _squared_distances(ci, cj)                       # (n_i, n_j, T) float32
    step = centre2.argmin(axis=-1)
    closest = np.take_along_axis(centre2, step[..., None], axis=-1)[..., 0].astype(np.float64)
    gaps = np.sqrt(closest) - outer
    near = gaps < prune_beyond
    if near.any():
        gaps[near] = _exact_gaps(fp_i, fp_j, centre2, step, near)
    return gaps


def _spread_bound(fp_i: Footprints, fp_j: Footprints) -> float:
    """A lower bound [m] on every pair's closest centre distance: per step, all of i's centres
    lie in one circle and all of j's in another (``Footprints.spread``, widened by
    ``_BOUND_SLACK`` for the float32 sweeps), so no pair comes closer than the circles' gap."""
    (xi, yi, ri), (xj, yj, rj) = fp_i.spread, fp_j.spread
    gap = np.hypot(xi - xj, yi - yj) - ri - rj
    return max(float(gap.min()), 0.0) - _BOUND_SLACK


#: Slack [m] on the float64 bounds around float32 coordinates (rounding ~1e-5 m at scene
#: scale), so that the skips they prove stay exact.
_BOUND_SLACK = 0.01


def _exact_gaps(fp_i: Footprints, fp_j: Footprints, centre2: np.ndarray, step: np.ndarray,
                near: np.ndarray) -> np.ndarray:
    """The exact disc gaps of the ``near`` pairs (in their order), evaluated only at the steps
    that can hold them.

    ``centre2`` (n_i, n_j, T) are the squared centre distances, ``step`` each pair's closest
    one.  The disc distance there is an upper bound U on the pair's minimum (in disc-centre
    distance); a step can only hold a smaller one where c_t - max|o_i| - max|o_j| <= U
    (triangle inequality, widened by ``_WINDOW_SLACK``), so only those (pair, step) entries
    are evaluated, with the float32 arithmetic of the full sweep: the minimum is the same bit
    for bit.
    """
    discs_i, discs_j = fp_i.packed, _packed(fp_j, fp_i.origin)
    n_i, n_j, n_steps = centre2.shape
    rows_i, rows_j, pair_of = _entry_tables(n_i, n_j, n_steps)
    pairs = np.flatnonzero(near)                                 # row * n_j + col
    at = pairs * n_steps + step.ravel()[pairs]                   # entry pair * T + step
    upper = _disc_min(discs_i, discs_j, rows_i.take(at), rows_j.take(at))
    reach = np.abs(fp_i.offsets).max() + np.abs(fp_j.offsets).max() + _WINDOW_SLACK
    limit = np.full(near.size, -1.0, dtype=np.float32)
    limit[pairs] = np.square(np.sqrt(upper.astype(np.float64)) + reach)
    entry = np.flatnonzero(centre2.reshape(-1, n_steps) <= limit[:, None])  # pair * T + step
    best = _disc_min(discs_i, discs_j, rows_i.take(entry), rows_j.take(entry))
    pair = pair_of.take(entry)                                   # sorted by pair
    starts = np.empty(len(pair), dtype=bool)                    # each pair has its step
    starts[0] = True
    np.not_equal(pair[1:], pair[:-1], out=starts[1:])
    best = np.minimum.reduceat(best, np.flatnonzero(starts))
    return np.sqrt(best.astype(np.float64)) - fp_i.radius - fp_j.radius


@functools.lru_cache(maxsize=32)
def _entry_tables(n_i: int, n_j: int, n_steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For every entry pair * T + step of an (n_i, n_j, T) sweep: the column of i's and of
    j's ``_packed`` discs (trajectory * T + step) and the pair; built once per game shape
    (integer division has no SIMD path, a table lookup is one gather)."""
    t = np.arange(n_steps)
    rows_i = (np.repeat(np.arange(n_i) * n_steps, n_j)[:, None] + t).ravel()
    rows_j = (np.tile(np.arange(n_j) * n_steps, n_i)[:, None] + t).ravel()
    pair = np.repeat(np.arange(n_i * n_j), n_steps)
    for table in (rows_i, rows_j, pair):
        table.flags.writeable = False
    return rows_i, rows_j, pair


def _packed(fp: Footprints, origin) -> np.ndarray:
    """Disc centres relative to ``origin`` in float32 (the sweeps' coordinates): rows x of
    every disc, then y of every disc; columns trajectory * T + step: (2 * n_discs, n * T)."""
    n_discs = len(fp.offsets)
    return np.concatenate([(fp.x - origin[0]).astype(np.float32).reshape(n_discs, -1),
                           (fp.y - origin[1]).astype(np.float32).reshape(n_discs, -1)])


def _disc_min(discs_i: np.ndarray, discs_j: np.ndarray, flat_i: np.ndarray,
              flat_j: np.ndarray) -> np.ndarray:
    """min over disc pairs of the float32 squared distance at flat (row * T + step) indices
    of ``_packed`` discs (the arithmetic of ``_squared_distances``)."""
    a, b = discs_i.take(flat_i, axis=1), discs_j.take(flat_j, axis=1)   # (2 * D, E)
    di, dj = len(a) // 2, len(b) // 2
    best = None
    for p in range(di):
        for q in range(dj):
            dx = a[p] - b[q]
            dy = a[di + p] - b[dj + q]
            dx *= dx
            dy *= dy
            dx += dy
            best = dx if best is None else np.minimum(best, dx, out=best)
    return best


#: Slack [m] added to the candidate steps of ``_exact_gaps``; float32 rounding of the
#: squared distances at scene scale is ~1e-5 m, so this keeps the skip provably exact.
_WINDOW_SLACK = 0.01


def _local(x: np.ndarray, y: np.ndarray, origin) -> tuple[np.ndarray, np.ndarray]:
    return (x - origin[0]).astype(np.float32), (y - origin[1]).astype(np.float32)


def _squared_distances(a, b) -> np.ndarray:
    """Squared distances (..., n_i, n_j, T) between point tracks (..., n_i, T) and
    (..., n_j, T), float32."""
    dx = a[0][..., :, None, :] - b[0][..., None, :, :]
    dy = a[1][..., :, None, :] - b[1][..., None, :, :]
    dx *= dx
    dy *= dy
    dx += dy
    return dx


def vehicle_inhibitory(gap: np.ndarray, safe_gap: float, sigma: float) -> np.ndarray:
    """u_v_inh = erf((d - d*) / (2 sigma)), the paper's Gaussian integral in closed form."""
    return erf((gap - safe_gap) / (2.0 * sigma))


def excitatory(traj: np.ndarray, goal_distance: float) -> np.ndarray:
    """u_v_exc = min(||a|| / d_g, 1) with ||a|| the path length of each trajectory."""
    steps = np.diff(traj[..., [X, Y]], axis=-2)
    length = np.sum(np.sqrt(np.sum(steps * steps, axis=-1)), axis=-1)
    return np.minimum(length / goal_distance, 1.0)


def pedestrian_inhibitory(conflict: np.ndarray) -> np.ndarray:
    """u_p_inh = -1 for trajectories that violate a pedestrian's right of way, else 1."""
    return np.where(np.asarray(conflict, dtype=bool), -1.0, 1.0)


@dataclass(frozen=True)
class GameUtilities:
    """The level-2 utility structure of one game, on padded arrays.

    Agent i has ``shape[i]`` manoeuvres with up to ``K`` samples each; ``valid[i]`` (M_i, K)
    marks real samples.  ``exc[i]``, ``ped[i]`` are (M_i, K); ``inh[(i, j)]`` is
    (M_i, K, M_j, K) for every ordered pair i != j (u_v_inh(a_i, a_j), symmetric in the pair).
    Padded entries hold NaN and are never selected.
    """

    shape: tuple[int, ...]
    valid: tuple[np.ndarray, ...]
    exc: tuple[np.ndarray, ...]
    ped: tuple[np.ndarray, ...]
    inh: dict
    weights: tuple[float, float, float]

    @property
    def n_agents(self) -> int:
        return len(self.shape)

    @functools.cached_property
    def complete(self) -> tuple[bool, ...]:
        """Per agent, whether every (manoeuvre, sample) entry is a real sample (no padding);
        the solvers ask it for every agent pair and response."""
        return tuple(bool(v.all()) for v in self.valid)

    @property
    def n_samples(self) -> int:
        """K, the padded number of trajectory samples per manoeuvre."""
        return self.valid[0].shape[1]

    @classmethod
    def from_spec(cls, spec: GameSpec, cfg: UtilityConfig = UtilityConfig(),
                  cache: "UtilityCache | None" = None) -> "GameUtilities":
        """Compute every utility term of ``spec`` once (all trajectory pairs, vectorised);
        ``cache`` shares the agents' and pairs' terms with other games of the same step."""
        cache = UtilityCache() if cache is None else cache
        k_max = max(len(t) for a in spec.agents for t in a.trajectories)
        terms = [cache.agent(spec.sampling, agent, k_max, cfg) for agent in spec.agents]
        inh = {}
        for i in range(spec.n_agents):
            for j in range(i + 1, spec.n_agents):
                safe_gap = cfg.safe_gap(spec.collision_type(i, j))
                inh[(i, j)] = cache.pair(terms[i], terms[j], safe_gap, cfg)
                inh[(j, i)] = inh[(i, j)].transpose(2, 3, 0, 1)
        return cls(spec.shape, tuple(t.valid for t in terms), tuple(t.exc for t in terms),
                   tuple(t.ped for t in terms), inh, cfg.weights)

    @classmethod
    def from_arrays(cls, exc: Sequence[np.ndarray], ped: Sequence[np.ndarray], inh: dict,
                    weights: Sequence[float] = UtilityConfig().weights,
                    valid: Sequence[np.ndarray] | None = None) -> "GameUtilities":
        """Build directly from utility terms (hand-built golden games, property tests).

        ``inh`` needs the pairs (i, j) with i < j; the transposed (j, i) entries are added.
        """
        exc = tuple(np.asarray(e, dtype=float) for e in exc)
        ped = tuple(np.asarray(p, dtype=float) for p in ped)
        valid = tuple(np.ones(e.shape, bool) if valid is None else np.asarray(v, bool)
                      for e, v in zip(exc, valid or [None] * len(exc)))
        full = {}
        for (i, j), block in inh.items():
            if i < j:
                full[(i, j)] = np.asarray(block, dtype=float)
                full[(j, i)] = full[(i, j)].transpose(2, 3, 0, 1)
        shape = tuple(e.shape[0] for e in exc)
        return cls(shape, valid, exc, ped, full, tuple(float(w) for w in weights))

    def restrict(self, samples: Sequence[int]) -> "GameUtilities":
        """The utilities of the sub-game with only the given sample columns (e.g. [0] = S(1))."""
        k = np.asarray(samples)
        return GameUtilities(
            self.shape, tuple(v[:, k] for v in self.valid), tuple(e[:, k] for e in self.exc),
            tuple(p[:, k] for p in self.ped),
            {key: b[:, k][:, :, :, k] for key, b in self.inh.items()}, self.weights)

    def utility(self, i: int, profile: Sequence[tuple[int, int]]) -> float:
        """u_i of one joint trajectory profile ((manoeuvre, sample) per agent), unvectorised."""
        mi, ki = profile[i]
        inh = min((self.inh[(i, j)][mi, ki, mj, kj] for j, (mj, kj) in enumerate(profile)
                   if j != i), default=1.0)
        return float(aggregate(inh, self.ped[i][mi, ki], self.exc[i][mi, ki], self.weights))


def _pad(arrays: tuple[np.ndarray, ...], k_max: int) -> tuple[np.ndarray, np.ndarray]:
    """Stack per-manoeuvre arrays (n_k, ...) into (M, k_max, ...) plus a validity mask."""
    out = np.zeros((len(arrays), k_max) + arrays[0].shape[1:])
    mask = np.zeros((len(arrays), k_max), dtype=bool)
    for m, arr in enumerate(arrays):
        out[m, :len(arr)] = arr
        out[m, len(arr):] = arr[0]  # padding repeats sample 0 so geometry stays finite
        mask[m, :len(arr)] = True
    return out, mask


@dataclass(frozen=True, eq=False)
class AgentTerms:
    """One agent's own utility terms in a game with ``K`` = ``k_max`` samples per manoeuvre:
    its disc footprints (every padded sample), ``valid`` (M, K), u_v_exc and u_p_inh (M, K),
    and the arrays they were computed from (``source``: trajectories and pedestrian flags),
    against which :class:`UtilityCache` checks a later game's agent.  ``token`` names these
    terms in the cache's pair keys."""

    token: int
    source: tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]
    footprints: Footprints
    valid: np.ndarray
    exc: np.ndarray
    ped: np.ndarray

    @classmethod
    def of(cls, token: int, agent, k_max: int, cfg: UtilityConfig) -> "AgentTerms":
        """Compute the terms of ``agent`` (an ``AgentSpec``)."""
        traj, mask = _pad(agent.trajectories, k_max)
        footprints = Footprints.of(traj.reshape((-1,) + traj.shape[2:]), agent.length,
                                   agent.width, cfg.min_discs)
        exc = np.where(mask, excitatory(traj, cfg.goal_distance), np.nan)
        flags, _ = _pad(tuple(f.astype(float) for f in agent.ped_conflict), k_max)
        ped = np.where(mask, pedestrian_inhibitory(flags > 0), np.nan)
        return cls(token, (agent.trajectories, agent.ped_conflict), footprints,
                   _frozen(mask), _frozen(exc), _frozen(ped))

    def computed_from(self, agent) -> bool:
        """Whether ``agent``'s trajectories and pedestrian flags are bit for bit the ones
        these terms were computed from."""
        trajectories, flags = self.source
        return (len(trajectories) == len(agent.trajectories)
                and all(map(_same, trajectories, agent.trajectories))
                and len(flags) == len(agent.ped_conflict)
                and all(map(_same, flags, agent.ped_conflict)))


class UtilityCache:
    """The utility terms of recent agents and agent pairs, shared by the games of a step.

    The games of one planning step have most players in common (default scenario: 1.9 games
    per agent and 1.4 per ordered agent pair): an agent's :class:`AgentTerms` depend only on
    its own arrays and size, and a pair's u_v_inh block only on the two agents' terms and
    the pair's safe gap d*, so each is computed once.  An agent is found by (sampling, id,
    K, size, configuration) and its entry is used only if it was computed from bit for bit
    the same arrays (the solver node decodes every game anew), so a game's utilities are
    exactly those computed without the cache, whatever came before.  Beyond the capacities
    the least recently used entries go.  Cached arrays are read-only; a pickled cache
    arrives empty (each worker process keeps its own).
    """

    def __init__(self, agents: int = 64, pairs: int = 512):
        self.capacity = (agents, pairs)
        self._agents: OrderedDict = OrderedDict()
        self._pairs: OrderedDict = OrderedDict()
        self._tokens = itertools.count()

    def __reduce__(self):
        return UtilityCache, self.capacity

    def agent(self, sampling: str, agent, k_max: int, cfg: UtilityConfig) -> AgentTerms:
        """``agent``'s terms in a ``sampling`` game of ``k_max`` samples per manoeuvre."""
        key = (sampling, agent.agent_id, k_max, agent.length, agent.width, cfg)
        terms = self._agents.get(key)
        if terms is None or not terms.computed_from(agent):
            terms = AgentTerms.of(next(self._tokens), agent, k_max, cfg)
        return _remember(self._agents, key, terms, self.capacity[0])

    def pair(self, a: AgentTerms, b: AgentTerms, safe_gap: float,
             cfg: UtilityConfig) -> np.ndarray:
        """u_v_inh of every trajectory pair of ``a`` and ``b``: (M_a, K, M_b, K), read-only."""
        key = (a.token, b.token, safe_gap)
        block = self._pairs.get(key)
        if block is None:
            block = _frozen(_pair_inhibitory(a, b, safe_gap, cfg))
        return _remember(self._pairs, key, block, self.capacity[1])


def _remember(entries: OrderedDict, key, value, capacity: int):
    """Store ``value`` as the most recently used entry, dropping the oldest beyond
    ``capacity``; returns ``value``."""
    entries[key] = value
    entries.move_to_end(key)
    while len(entries) > capacity:
        entries.popitem(last=False)
    return value


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit-for-bit equality (so -0.0 differs from 0.0, as it may in the results)."""
    return a is b or (a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes())


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def _pair_inhibitory(a: AgentTerms, b: AgentTerms, safe_gap: float,
                     cfg: UtilityConfig) -> np.ndarray:
    """u_v_inh for every trajectory pair of agents a and b: (M_a, K, M_b, K)."""
    gaps = min_gaps(a.footprints, b.footprints,
                    prune_beyond=safe_gap + 2.0 * cfg.sigma * _ERF_SATURATION)
    block = vehicle_inhibitory(gaps, safe_gap, cfg.sigma)
    block = block.reshape(a.valid.shape + b.valid.shape)
    if not (a.valid.all() and b.valid.all()):
        block[~(a.valid[:, :, None, None] & b.valid[None, None, :, :])] = np.nan
    return block
