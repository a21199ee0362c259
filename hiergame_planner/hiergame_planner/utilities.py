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
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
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


def min_gaps(fp_i: Footprints, fp_j: Footprints, prune_beyond: float = math.inf,
             blocks: tuple[int | None, int | None] = (None, None)) -> np.ndarray:
    """Minimum footprint gap over the horizon for every trajectory pair: ``(n_i, n_j)``.

    Negative gaps mean overlap.  Pairs that provably stay further apart than ``prune_beyond``
    get a lower bound (>= ``prune_beyond``) instead of the exact disc gap (callers pass a bound
    beyond which the utility saturates: erf(...) == 1.0 in float64, so utilities are unchanged).
    The sweeps run in float32 on coordinates relative to one footprint centre (~1e-5 m
    resolution at scene scale), which halves memory traffic; results are deterministic.

    ``blocks`` = (rows per block of i, of j) groups consecutive trajectories (a manoeuvre's
    samples; None: all rows one block).  Every block pair is bounded first by the bounding
    circles of its centres per step (``_BlockBounds``): block pairs that stay beyond
    ``prune_beyond`` are skipped whole, and the others sweep only the steps that can hold one
    of their pairs' minima (``_candidate_steps``).  Both skips are exact: near pairs' gaps
    equal the full sweep over every step and disc pair bit for bit.
    """
    origin = (fp_i.cx[0, 0], fp_i.cy[0, 0])
    ci = _local(fp_i.cx, fp_i.cy, origin)
    cj = _local(fp_j.cx, fp_j.cy, origin)
    ki, kj = (n if k is None else int(k) for k, n in zip(blocks, (len(ci[0]), len(cj[0]))))
    bounds = _BlockBounds.of(ci, ki, cj, kj)
    outer = fp_i.bound + fp_j.bound
    block_gap = bounds.lower - outer - _BOUND_SLACK              # (G_i, G_j) lower bounds
    gaps = np.repeat(np.repeat(block_gap, ki, axis=0), kj, axis=1)
    near_blocks = np.argwhere(block_gap < prune_beyond)
    if not len(near_blocks):
        return gaps
    gi, gj = near_blocks[:, 0], near_blocks[:, 1]
    widen = _offset_span(fp_i) + _offset_span(fp_j) + _WINDOW_SLACK
    start, width = bounds.window(gi, gj, widen + _BOUND_SLACK)
    rows_i = gi[:, None] * ki + np.arange(ki)                     # (nb, K_i)
    rows_j = gj[:, None] * kj + np.arange(kj)
    centre2 = _squared_distances(_gather(ci, rows_i, start, width),
                                 _gather(cj, rows_j, start, width))
    closest = centre2.min(axis=-1).astype(np.float64)            # (nb, K_i, K_j)
    centre_gap = np.sqrt(closest) - outer
    near = centre_gap < prune_beyond
    out = centre_gap
    if near.any():
        b, p, q = np.nonzero(near)                               # near pairs, in order
        exact = _exact_gaps(fp_i, fp_j, origin, centre2[b, p, q], start[b],
                            rows_i[b, p], rows_j[b, q])
        out[b, p, q] = exact
    view = gaps.reshape(len(gaps) // ki, ki, -1, kj)
    view[gi, :, gj, :] = out
    return gaps


def _exact_gaps(fp_i: Footprints, fp_j: Footprints, origin, centre2: np.ndarray,
                start: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The exact disc gap of near pairs, evaluated only at the steps that can hold it.

    ``centre2`` (n, W) are the pairs' squared centre distances over steps [start, start + W)
    (a window holding every step that can hold their minimum, see ``_BlockBounds.window``).
    The disc gap at a pair's closest centre step gives an upper bound U on its minimum (in
    disc-centre distance); a step can only hold a smaller disc distance where
    c_t - max|o_i| - max|o_j| <= U (triangle inequality), so only those (pair, step) entries
    are evaluated, with the same float32 arithmetic as the full sweep: the minimum is the
    same bit for bit.  Returns (n,) gaps.
    """
    discs_i = [_local(x, y, origin) for x, y in zip(fp_i.x, fp_i.y)]
    discs_j = [_local(x, y, origin) for x, y in zip(fp_j.x, fp_j.y)]
    n_steps = fp_i.cx.shape[1]
    closest_step = start + centre2.argmin(axis=1)
    upper = _disc_min(discs_i, discs_j, rows * n_steps + closest_step,
                      cols * n_steps + closest_step)
    reach = np.abs(fp_i.offsets).max() + np.abs(fp_j.offsets).max() + _WINDOW_SLACK
    limit = np.square(np.sqrt(upper.astype(np.float64)) + reach).astype(np.float32)
    pair, step = np.nonzero(centre2 <= limit[:, None])          # sorted by pair
    step = step + start[pair]
    best = _disc_min(discs_i, discs_j, rows[pair] * n_steps + step, cols[pair] * n_steps + step)
    first = np.flatnonzero(np.r_[True, pair[1:] != pair[:-1]])  # every pair has its step
    best = np.minimum.reduceat(best, first)
    return np.sqrt(best.astype(np.float64)) - fp_i.radius - fp_j.radius


def _disc_min(discs_i, discs_j, flat_i: np.ndarray, flat_j: np.ndarray) -> np.ndarray:
    """min over disc pairs of the float32 squared distance at flat (row * T + step) indices."""
    best = None
    points_j = [(x.ravel().take(flat_j), y.ravel().take(flat_j)) for x, y in discs_j]
    for x, y in discs_i:
        xi, yi = x.ravel().take(flat_i), y.ravel().take(flat_i)
        for xj, yj in points_j:
            dx = xi - xj
            dy = yi - yj
            dx *= dx
            dy *= dy
            dx += dy
            best = dx if best is None else np.minimum(best, dx, out=best)
    return best


#: Slack [m] on the block bounds of ``_BlockBounds`` (float64 circles around float32
#: coordinates at scene scale, rounding ~1e-5 m), so that both block skips stay provably exact.
_BOUND_SLACK = 0.01


@dataclass(frozen=True)
class _BlockBounds:
    """Per step, bounds on the centre distance of every trajectory pair of a block pair.

    A block's centres at step t lie in a circle (centre m(t), radius r(t)); for two blocks,
    every pair's centre distance c(t) lies in [|m_i - m_j| - r_i - r_j, |m_i - m_j| + r_i + r_j]
    (triangle inequality).  ``near``/``far`` are those (G_i, G_j, T) bounds.
    """

    near: np.ndarray
    far: np.ndarray

    @classmethod
    def of(cls, ci, ki: int, cj, kj: int) -> "_BlockBounds":
        (mxi, myi, ri), (mxj, myj, rj) = _circles(ci, ki), _circles(cj, kj)
        centre = np.hypot(mxi[:, None] - mxj[None], myi[:, None] - myj[None])
        spread = ri[:, None] + rj[None]
        return cls(centre - spread, centre + spread)

    @property
    def lower(self) -> np.ndarray:
        """(G_i, G_j): a lower bound on every pair's closest centre distance."""
        return np.maximum(self.near.min(axis=-1), 0.0)

    def window(self, gi: np.ndarray, gj: np.ndarray, widen: float) -> tuple[np.ndarray, int]:
        """(first step per block pair, common width): steps that can hold a pair's candidate
        step.  Every pair's closest distance is <= U = min_t far(t), so a candidate step (c(t)
        <= closest + widen, ``_candidate_steps``) has near(t) <= U + widen."""
        near = self.near[gi, gj]                                  # (nb, T)
        limit = self.far[gi, gj].min(axis=-1) + widen
        inside = near <= limit[:, None]
        first = inside.argmax(axis=1)
        last = near.shape[1] - 1 - inside[:, ::-1].argmax(axis=1)
        width = int((last - first).max()) + 1
        return np.minimum(first, near.shape[1] - width), width


def _circles(c, k: int):
    """Per block of ``k`` consecutive rows and step: bounding circle (x, y, radius) of the
    float32 tracks ``c`` = (x, y), each (n, T), in float64."""
    x = c[0].astype(np.float64).reshape(-1, k, c[0].shape[1])
    y = c[1].astype(np.float64).reshape(-1, k, c[1].shape[1])
    mx, my = x.mean(axis=1), y.mean(axis=1)
    r = np.hypot(x - mx[:, None], y - my[:, None]).max(axis=1) + _BOUND_SLACK
    return mx, my, r


def _gather(c, rows: np.ndarray, start: np.ndarray, width: int):
    """Tracks ``c`` = (x, y), each (n, T), at rows ``rows`` (nb, k) over steps
    [start[b], start[b] + width): (x, y), each (nb, k, width)."""
    return tuple(sliding_window_view(a, width, axis=-1)[rows, start[:, None]] for a in c)


def _sweep_min(points_i, points_j) -> np.ndarray:
    """min over time and point pairs of squared distances, (..., n_i, T) x (..., n_j, T) ->
    (..., n_i, n_j)."""
    best = None
    for a in points_i:
        for b in points_j:
            d2 = _squared_distances(a, b)
            best = d2 if best is None else np.minimum(best, d2, out=best)
    return best.min(axis=-1).astype(np.float64)


#: Slack [m] added to the candidate window of ``_candidate_steps``; float32 rounding of the
#: squared distances at scene scale is ~1e-5 m, so this keeps the skip provably exact.
_WINDOW_SLACK = 0.01


def _candidate_steps(centre2: np.ndarray, closest: np.ndarray, near: np.ndarray,
                     fp_i: Footprints, fp_j: Footprints) -> np.ndarray:
    """Every (pair row, pair column, time step) that may hold a near pair's minimum gap.

    With disc offsets o along the heading, the gap of any disc pair at step t lies within
    [c_t - max|o_i| - max|o_j|, c_t + min|o_i| + min|o_j|] of the centre distance c_t
    (triangle inequality).  So a step with c_t > min_t c_t + (max + min offsets of both)
    cannot hold the minimum; the window is widened by ``_WINDOW_SLACK``.  Returns the mask
    (n_i, n_j, T); the arg-min step of c_t of every near pair is always in it.
    """
    widen = _offset_span(fp_i) + _offset_span(fp_j) + _WINDOW_SLACK
    limit = np.square(np.sqrt(closest) + widen)                # (n_i, n_j) float64
    limit = np.where(near, limit, -1.0).astype(np.float32)
    return centre2 <= limit[..., None]


def _offset_span(fp: Footprints) -> float:
    """max |disc offset| + min |disc offset| of a footprint (see ``_candidate_steps``)."""
    offsets = np.abs(fp.offsets)
    return float(offsets.max() + offsets.min())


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

    @property
    def n_samples(self) -> int:
        """K, the padded number of trajectory samples per manoeuvre."""
        return self.valid[0].shape[1]

    @classmethod
    def from_spec(cls, spec: GameSpec, cfg: UtilityConfig = UtilityConfig()) -> "GameUtilities":
        """Compute every utility term of ``spec`` once (all trajectory pairs, vectorised)."""
        k_max = max(len(t) for a in spec.agents for t in a.trajectories)
        flat, valid, exc, ped = [], [], [], []
        for agent in spec.agents:
            traj, mask = _pad(agent.trajectories, k_max)
            flat.append(Footprints.of(traj.reshape((-1,) + traj.shape[2:]), agent.length,
                                      agent.width, cfg.min_discs))
            valid.append(mask)
            exc.append(np.where(mask, excitatory(traj, cfg.goal_distance), np.nan))
            flags, _ = _pad(tuple(f.astype(float) for f in agent.ped_conflict), k_max)
            ped.append(np.where(mask, pedestrian_inhibitory(flags > 0), np.nan))
        inh = {}
        for i in range(spec.n_agents):
            for j in range(i + 1, spec.n_agents):
                inh[(i, j)] = _pair_inhibitory(spec, cfg, i, j, flat, valid, k_max)
                inh[(j, i)] = inh[(i, j)].transpose(2, 3, 0, 1)
        return cls(spec.shape, tuple(valid), tuple(exc), tuple(ped), inh, cfg.weights)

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


def _pair_inhibitory(spec: GameSpec, cfg: UtilityConfig, i: int, j: int,
                     flat: list[Footprints], valid: list[np.ndarray], k_max: int) -> np.ndarray:
    """u_v_inh for every trajectory pair of agents i and j: (M_i, K, M_j, K)."""
    ai, aj = spec.agents[i], spec.agents[j]
    safe_gap = cfg.safe_gap(spec.collision_type(i, j))
    gaps = min_gaps(flat[i], flat[j], prune_beyond=safe_gap + 2.0 * cfg.sigma * _ERF_SATURATION,
                    blocks=(k_max, k_max))
    block = vehicle_inhibitory(gaps, safe_gap, cfg.sigma)
    block = block.reshape(len(ai.manoeuvres), k_max, len(aj.manoeuvres), k_max)
    pad = ~(valid[i][:, :, None, None] & valid[j][None, None, :, :])
    block[pad] = np.nan
    return block
