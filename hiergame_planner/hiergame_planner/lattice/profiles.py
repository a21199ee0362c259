"""Jerk-limited velocity profiles in time (lattice step 2; DESIGN.md 6).

From the current (v0, a0) the acceleration ramps at the jerk limit to a plateau, holds it and
ramps back to zero when the target speed is reached (the paper's piecewise-constant
acceleration with jerk-limited switches).  :func:`profile` tabulates the phases for arrays of
targets and plateaus; :func:`peak_reaching` (closed form) and :func:`peak_for_distance`
(vectorised monotone root search, :func:`solve_monotone`) find the plateau that reaches a
target in a given time or ends at a given distance.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from .limits import EPS, LatticeConfig, Limits, RowLimits

__all__ = ["Profiles", "peak_for_distance", "peak_range", "peak_reaching", "profile",
           "profile_rows", "reach", "solve_monotone", "start_accel"]


@dataclass(frozen=True)
class Profiles:
    """Vectorised trapezoidal-acceleration profiles of any array shape (see :func:`profile`).

    Phase arrays have the profiles' shape plus a last axis of the 4 phases (jerk towards the
    plateau, plateau, jerk back to zero, hold); states are in the *signed* frame (multiplied
    by ``sign``) in which every profile speeds up.
    """

    sign: np.ndarray
    phase_t: np.ndarray   # phase start times
    phase_s: np.ndarray   # distance, speed, acceleration at the phase starts
    phase_v: np.ndarray
    phase_a: np.ndarray
    phase_j: np.ndarray   # jerk in each phase

    @property
    def reach_time(self) -> np.ndarray:
        """Time at which the target speed is reached (acceleration back at 0)."""
        return self.phase_t[..., 3]

    @property
    def reach_distance(self) -> np.ndarray:
        """Distance covered until the target speed is reached (a stop's stopping distance)."""
        return self.sign * self.phase_s[..., 3]

    def at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, v, a) at times ``t`` (broadcast against the profiles' shape), real frame."""
        t = np.asarray(t, dtype=float)
        pt = self.phase_t
        k = (t >= pt[..., 1]).astype(np.intp) + (t >= pt[..., 2]) + (t >= pt[..., 3])
        # the flat index of each time's phase in the tables (..., 4): one gather per table
        # instead of three nested np.where (the same values, ~2x faster)
        k += 4 * np.arange(pt.size // 4).reshape(pt.shape[:-1])
        return self.states(t, lambda arr: np.take(arr, k))

    def states(self, t: np.ndarray, take) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, v, a) at times ``t`` of the jerk-limited phases, ``take(table)`` giving the value
        of the phase each time falls in (the phase's start time, distance, speed, acceleration,
        jerk): the polynomial of the phase, in the real frame (``sign``)."""
        tau = t - take(self.phase_t)
        v_k, a_k, j_k = take(self.phase_v), take(self.phase_a), take(self.phase_j)
        s = take(self.phase_s) + tau * (v_k + tau * (0.5 * a_k + tau * j_k / 6.0))
        v = v_k + tau * (a_k + 0.5 * j_k * tau)
        a = a_k + j_k * tau
        return self.sign * s, np.maximum(self.sign * v, 0.0), self.sign * a


def start_accel(v0: float, a0: float, limits: Limits) -> float:
    """The acceleration a profile starts from: the measured one, clipped to the mode's limits
    and to what can be brought back to zero before standstill (-sqrt(2 J v0)), so that no
    profile needs negative speeds."""
    a = min(max(a0, -limits.decel), limits.accel)
    return max(a, -math.sqrt(2.0 * limits.jerk * max(v0, 0.0)))


def _direction(v0: float, a0: float, vt: np.ndarray, jerk: float):
    """Sign of the main speed change (+1 up, -1 down) and the triangular profile's peak
    sqrt(J |dv| + a0^2 / 2): the largest plateau that does not overshoot the target.  The
    direction is judged against the speed reached by ramping a0 straight back to zero."""
    v_coast = v0 + a0 * abs(a0) / (2.0 * jerk)
    sign = np.where(vt >= v_coast, 1.0, -1.0)
    p_tri = np.sqrt(np.maximum(jerk * sign * (vt - v0) + 0.5 * a0 ** 2, 0.0))
    return sign, p_tri


class _Phases(NamedTuple):
    """Phase durations and the states at the phase starts of jerk-limited profiles, in the
    direction-normalised frame (``sign``): what :func:`profile` tabulates and
    :func:`_distance` integrates."""

    sign: np.ndarray
    sv0: np.ndarray
    sa0: np.ndarray
    p: np.ndarray
    jerk: float
    zero: np.ndarray
    j0: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    t3: np.ndarray
    s1: np.ndarray
    v1: np.ndarray
    s2: np.ndarray
    v2: np.ndarray
    s3: np.ndarray
    v3: np.ndarray


class _Targets(NamedTuple):
    """What the phases of every plateau towards the targets ``vt`` share (:func:`_targets`)."""

    vt: np.ndarray
    sign: np.ndarray
    p_tri: np.ndarray
    sv0: np.ndarray
    sa0: np.ndarray
    dv: np.ndarray


def _targets(v0: float, a0: float, v_target, jerk) -> _Targets:
    """The direction and triangular peak per target (:func:`_direction`) and the start state
    and speed change in the signed frame, on the targets' own shape: computed once for all
    passes of a root search, which only changes the plateaus."""
    vt = np.asarray(v_target, dtype=float)
    sign, p_tri = _direction(v0, a0, vt, jerk)
    return _Targets(vt, sign, p_tri, sign * v0, sign * a0, sign * (vt - v0))


def _phases(v0: float, a0: float, v_target, peak, jerk: float,
            targets: _Targets | None = None) -> _Phases:
    """Ramp to the plateau, hold, ramp back to 0 at the target speed (see :func:`profile`);
    each phase integrated exactly.  ``targets``: :func:`_targets` of (v0, a0, v_target,
    jerk), when already known."""
    if targets is None:
        targets = _targets(v0, a0, v_target, jerk)
    vt, sign, p_tri, sv0, sa0, dv = targets
    p = np.asarray(peak, dtype=float)
    shape = np.broadcast_shapes(vt.shape, p.shape)
    if p.shape != shape:
        p = np.broadcast_to(p, shape)
    # the targets' terms have the targets' own shape (a root search's grid repeats them);
    # everything from the plateau on has the full shape
    p = np.minimum(np.maximum(p, 0.0), p_tri)   # np.clip(p, 0, p_tri), without its overhead
    t1 = np.abs(p - sa0) / jerk
    dv1 = 0.5 * (sa0 + p) * t1
    t2 = np.where(p > EPS, np.maximum(dv - dv1 - p * p / (2.0 * jerk), 0.0)
                  / np.maximum(p, EPS), 0.0)
    t3 = p / jerk
    zero = np.zeros_like(p)
    j0 = np.where(p >= sa0, jerk, -jerk)
    s1 = t1 * (sv0 + t1 * (0.5 * sa0 + t1 * j0 / 6.0))
    v1 = sv0 + dv1
    s2 = s1 + t2 * (v1 + 0.5 * p * t2)
    v2 = v1 + p * t2
    s3 = s2 + t3 * (v2 + t3 * (0.5 * p - t3 * jerk / 6.0))
    v3 = v2 + p * t3 - 0.5 * jerk * t3 * t3
    return _Phases(sign, sv0, sa0, p, jerk, zero, j0, t1, t2, t3, s1, v1, s2, v2, s3, v3)


def profile(v0: float, a0: float, v_target, peak, limits: Limits) -> Profiles:
    """Jerk-limited profiles from (v0, a0) to ``v_target`` with plateau |a| = ``peak``
    (arrays, broadcast together).

    The acceleration ramps at the jerk limit J from a0 to the plateau p (towards the target),
    holds it, and ramps back to 0 exactly when the target speed is reached; the speed is then
    held.  A plateau larger than the change needs is lowered to the triangular profile's peak
    sqrt(J dv + a0^2 / 2).  ``a0`` is used as given (see :func:`start_accel`).
    """
    ph = _phases(v0, a0, v_target, peak, limits.jerk)
    sign, sv0, sa0, p, jerk, zero = ph.sign, ph.sv0, ph.sa0, ph.p, ph.jerk, ph.zero
    t1, t2, t3 = ph.t1, ph.t2, ph.t3
    sign = sign + zero                          # the full shape (sign is +-1: exact)
    pt = _columns(zero, t1, t1 + t2, t1 + t2 + t3)
    pj = _columns(ph.j0, zero, zero - jerk, zero)
    ps = _columns(zero, ph.s1, ph.s2, ph.s3)
    pv = _columns(sv0 + zero, ph.v1, ph.v2, ph.v3)
    pa = _columns(sa0 + zero, p, p, zero)
    return Profiles(sign, pt, ps, pv, pa, pj)


def _columns(c0, c1, c2, c3) -> np.ndarray:
    """``np.stack([c0, c1, c2, c3], axis=-1)`` of arrays of one shape, without its generic
    overhead (the phase tables of :func:`profile`)."""
    out = np.empty(np.shape(c0) + (4,))
    out[..., 0], out[..., 1], out[..., 2], out[..., 3] = c0, c1, c2, c3
    return out


def reach(v0: float, a0: float, v_target, peak, limits: Limits) -> tuple[np.ndarray, np.ndarray]:
    """``(reach_time, reach_distance)`` of ``profile(v0, a0, v_target, peak, limits)``: the same
    arithmetic, bit for bit, without tabulating the phases (stop ranges and the late stops'
    root searches ask for nothing else)."""
    ph = _phases(v0, a0, v_target, peak, limits.jerk)
    return ph.t1 + ph.t2 + ph.t3, ph.sign * ph.s3


# -- one profile in Python floats: the stop ranges ask about single (v0, a0, target) triples, for
# which numpy's per-call overhead is most of the cost.  The same IEEE operations in the same
# order give the same bits (sqrt is correctly rounded in both); np.maximum / np.minimum return
# their second argument on a tie (0.0 and -0.0), np.clip its first, and _max / _min / _clip
# below do the same.

def _max(x: float, y: float) -> float:
    """``np.maximum(x, y)`` of two floats (not NaN)."""
    return x if x > y else y


def _min(x: float, y: float) -> float:
    """``np.minimum(x, y)`` of two floats (not NaN)."""
    return x if x < y else y


def _clip(x: float, lo: float, hi: float) -> float:
    """``np.clip(x, lo, hi)`` of floats (not NaN)."""
    x = lo if x < lo else x
    return hi if x > hi else x


def direction1(v0: float, a0: float, vt: float, jerk: float) -> tuple[float, float]:
    """:func:`_direction` of one target, in floats (the same bits)."""
    v_coast = v0 + a0 * abs(a0) / (2.0 * jerk)
    sign = 1.0 if vt >= v_coast else -1.0
    return sign, math.sqrt(_max(jerk * sign * (vt - v0) + 0.5 * a0 ** 2, 0.0))


def reach1(v0: float, a0: float, vt: float, peak: float, jerk: float) -> tuple[float, float]:
    """:func:`reach` of one profile, in floats (the same bits as its :func:`_phases`)."""
    sign, p_tri = direction1(v0, a0, vt, jerk)
    sv0, sa0, dv = sign * v0, sign * a0, sign * (vt - v0)
    p = _min(_max(peak, 0.0), p_tri)
    t1 = abs(p - sa0) / jerk
    dv1 = 0.5 * (sa0 + p) * t1
    t2 = _max(dv - dv1 - p * p / (2.0 * jerk), 0.0) / p if p > EPS else 0.0
    t3 = p / jerk
    j0 = jerk if p >= sa0 else -jerk
    s1 = t1 * (sv0 + t1 * (0.5 * sa0 + t1 * j0 / 6.0))
    v1 = sv0 + dv1
    s2 = s1 + t2 * (v1 + 0.5 * p * t2)
    v2 = v1 + p * t2
    s3 = s2 + t3 * (v2 + t3 * (0.5 * p - t3 * jerk / 6.0))
    return t1 + t2 + t3, sign * s3


def peak_range1(v0: float, a0: float, vt: float, limits: Limits,
                config: LatticeConfig) -> tuple[float, float]:
    """:func:`peak_range` of one target under one :class:`Limits`, in floats (the same bits)."""
    sign, p_tri = direction1(v0, a0, vt, limits.jerk)
    p_max = _min(limits.accel if sign > 0 else limits.decel, p_tri)
    return _min(_max(limits.min_peak, config.min_peak_accel), p_max), p_max


def peak_reaching1(v0: float, a0: float, vt: float, p_min: float, p_max: float, jerk: float,
                   time_s: float) -> float:
    """:func:`peak_reaching` of one target, in floats (the same bits)."""
    sign, _ = direction1(v0, a0, vt, jerk)
    sa0, dv = sign * a0, sign * (vt - v0)
    b = time_s + sa0 / jerk
    k = dv + sa0 * sa0 / (2.0 * jerk)
    disc = b * b - 4.0 * k / jerk
    p_up = 0.5 * jerk * (b - math.sqrt(_max(disc, 0.0)))
    denom = time_s - sa0 / jerk
    p_down = (dv - sa0 * sa0 / (2.0 * jerk)) / denom if denom > 0 else math.inf
    p = p_down if sa0 > 0 and p_down < sa0 else (p_up if disc >= 0 else math.inf)
    return _clip(p, p_min, p_max)


def solve_monotone(f: Callable[[np.ndarray], np.ndarray], lo: np.ndarray, hi: np.ndarray,
                    passes: int = 3, points: int = 16,
                    first: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
    """Vectorised root of f(x) = 0 for f increasing in x on [lo, hi] per row (clipped to the
    ends when there is no sign change).  Each pass evaluates f on a grid of ``points`` per row
    in one call and keeps the bracketing cell; the last pass interpolates linearly, so
    ``passes`` grid calls replace tens of bisection steps (cell width (hi - lo) / 15^passes).
    ``first`` (optional) gives f on the first pass's grid instead of ``f`` (the same values;
    a caller that needs another evaluation before it can define f folds it into that call)."""
    lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
    frac = np.linspace(0.0, 1.0, points)
    # flat index of each row's first grid point, to pick the bracketing cell per row
    base = np.arange(lo.size).reshape(lo.shape) * points
    for k in range(passes):
        grid = lo[..., None] + (hi - lo)[..., None] * frac
        vals = first(grid) if k == 0 and first is not None else f(grid)
        cell = base + np.minimum(np.maximum((vals <= 0).sum(axis=-1) - 1, 0), points - 2)
        flat_grid = grid.reshape(-1)
        x0, x1 = flat_grid[cell], flat_grid[cell + 1]
        if k == passes - 1:
            flat_vals = vals.reshape(-1)
            f0, f1 = flat_vals[cell], flat_vals[cell + 1]
            w = np.where(f1 > f0, np.clip(-f0 / np.where(f1 > f0, f1 - f0, 1.0), 0.0, 1.0),
                         np.where(f0 > 0, 0.0, 1.0))
            return x0 + w * (x1 - x0)
        lo, hi = x0, x1
    return lo  # pragma: no cover - passes >= 1


def peak_range(v0: float, a0: float, vt: np.ndarray, limits: Limits,
                config: LatticeConfig) -> tuple[np.ndarray, np.ndarray]:
    """Plateau range [p_min, p_max] per target: the mode's limit (or the triangular peak) at
    the top, the mode's minimum plateau at the bottom."""
    sign, p_tri = _direction(v0, a0, vt, limits.jerk)
    p_max = np.minimum(np.where(sign > 0, limits.accel, limits.decel), p_tri)
    p_min = np.minimum(np.maximum(limits.min_peak, config.min_peak_accel), p_max)
    return p_min, p_max


def peak_reaching(v0, a0, vt, p_min, p_max, limits, time_s) -> np.ndarray:
    """Smallest plateau in [p_min, p_max] that reaches the target within ``time_s`` (p_max
    where even that is too slow), in closed form.  In the signed frame the reach time is
    (p - a0)/J + (dv + a0^2/2J)/p for p >= a0 and a0/J + (dv - a0^2/2J)/p for p < a0, both
    decreasing in p on (0, p_tri]."""
    jerk = limits.jerk
    sign, _ = _direction(v0, a0, vt, jerk)
    sa0, dv = sign * a0, sign * (vt - v0)
    # branch p >= a0: p^2/J - (T + a0/J) p + K = 0, smaller root
    b = time_s + sa0 / jerk
    k = dv + sa0 * sa0 / (2.0 * jerk)
    disc = b * b - 4.0 * k / jerk
    p_up = 0.5 * jerk * (b - np.sqrt(np.maximum(disc, 0.0)))
    # branch p < a0 (a0 > 0 towards the target): p = (dv - a0^2/2J) / (T - a0/J)
    denom = time_s - sa0 / jerk
    p_down = np.where(denom > 0, (dv - sa0 * sa0 / (2.0 * jerk)) / np.where(denom > 0, denom, 1.0),
                      np.inf)
    p = np.where((sa0 > 0) & (p_down < sa0), p_down, np.where(disc >= 0, p_up, np.inf))
    return np.clip(p, p_min, p_max)


def peak_for_distance(v0, a0, vt, target, p_lo, p_hi, limits, time_s: float | None):
    """Plateau in [p_lo, p_hi] whose profile covers ``target`` metres (by ``time_s``, or until
    the target speed is reached when None), clipped to the reachable range.  The distance is
    monotone in p: increasing when speeding up, decreasing when slowing down."""
    vt = np.asarray(vt, dtype=float)
    grid_limits = limits.expanded() if isinstance(limits, RowLimits) else limits
    targets = _targets(v0, a0, vt[..., None], grid_limits.jerk)    # the same in every pass

    rising = goal = None    # per row: distance increasing in p; the goal clipped to the ends

    def dist(p):
        return _distance(v0, a0, vt[..., None], p, grid_limits, time_s, targets)

    def excess(p, d=None):  # once per grid: the same distances either way round
        d = dist(p) if d is None else d
        return np.where(rising, d - goal, goal - d)

    def first(grid):
        """The first grid's excess, its distances computed in one call with those of the ends
        (p_lo, p_hi), which set ``rising`` and ``goal`` (elementwise: the same values as two
        calls, one ~90-operation profile evaluation of small arrays less)."""
        nonlocal rising, goal
        d = dist(np.concatenate([np.stack([p_lo, p_hi], axis=-1), grid], axis=-1))
        ends = d[..., :2]
        rising = (ends[..., 1] >= ends[..., 0])[..., None]
        goal = np.clip(target, ends.min(axis=-1), ends.max(axis=-1))[..., None]
        return excess(grid, d[..., 2:])

    return solve_monotone(excess, p_lo, p_hi, first=first)


def _distance(v0: float, a0: float, v_target, peak, limits, time_s: float | None,
              targets: _Targets | None = None):
    """``profile(v0, a0, v_target, peak, limits)``'s ``reach_distance`` (``time_s`` None) or
    distance ``at(time_s)``: the same arithmetic, bit for bit, without assembling the phase
    tables (the root search of :func:`peak_for_distance` asks for nothing else)."""
    ph = _phases(v0, a0, v_target, peak, limits.jerk, targets)
    sign, sv0, sa0, p, jerk, zero = ph.sign, ph.sv0, ph.sa0, ph.p, ph.jerk, ph.zero
    t1, t2, t3, j0 = ph.t1, ph.t2, ph.t3, ph.j0
    s1, v1, s2, v2, s3 = ph.s1, ph.v1, ph.s2, ph.v2, ph.s3
    if time_s is None:
        return sign * s3
    # Profiles.at(time_s)[0]
    t = np.asarray(time_s, dtype=float)
    pt1 = t1
    pt2 = t1 + t2
    pt3 = pt2 + t3
    k = (t >= pt1).astype(np.intp) + (t >= pt2) + (t >= pt3)
    in1, in2, in3 = k == 1, k == 2, k == 3

    def take(a_0, a_1, a_2, a_3):
        return np.where(in3, a_3, np.where(in2, a_2, np.where(in1, a_1, a_0)))

    tau = t - take(zero, pt1, pt2, pt3)
    v_k = take(sv0 + zero, v1, v2, ph.v3)
    a_k = take(sa0 + zero, p, p, zero)
    j_k = take(j0, zero, zero - jerk, zero)
    s = take(zero, s1, s2, s3) + tau * (v_k + tau * (0.5 * a_k + tau * j_k / 6.0))
    return sign * s


def profile_rows(prof: Profiles) -> Profiles:
    """The same profiles with a trailing unit axis, to evaluate every row at a time grid."""
    return Profiles(prof.sign[..., None], prof.phase_t[..., None, :], prof.phase_s[..., None, :],
                     prof.phase_v[..., None, :], prof.phase_a[..., None, :],
                     prof.phase_j[..., None, :])
