"""Hold-then-brake stops: a stop manoeuvre that comes to rest at a stop point beyond the
latest immediate stop, within the horizon.

The lattice's stop profiles (:func:`.profiles.profile` towards speed 0) start
braking at once; the latest of them that ends within the horizon (``D_max`` of
``feasibility.stop_range``) stops a vehicle at 3 m/s about 5 m ahead under the normal limits.  A
stop line, a conflict point or a lead 12 m ahead is then out of reach, and every waiting
manoeuvre whose point lies beyond ``D_max`` used to get the same trajectory (the gentlest
immediate stop): their utilities tied (issue 10).  Paper table ``tab:l1_manvs``: the waits
"generate a trajectory with terminal velocity of zero" at the place the manoeuvre waits at, so a
driver who has room keeps rolling and brakes later.

Profile (per sample, from the start state (v0, a0) and the mode's limits):

1. ramp the acceleration from a0 to 0 at the jerk limit J (t_a = |a0| / J), reaching
   v_c = v0 + a0 t_a / 2 after s_a = v0 t_a + a0 t_a^2 / 2 - sign(a0) J t_a^3 / 6;
2. hold v_c for tau;
3. the lattice's jerk-limited stop from (v_c, 0) with plateau p, duration t_b(p), distance
   D_b(p), at rest by the horizon: 0 <= tau <= T - t_a - t_b(p).

The stop resting at D is s_a + v_c tau + D_b(p) = D with the gentlest plateau p in the mode's
range [p_min, p_max] that allows it: the hold must fit, f(p) = s_a + v_c (T - t_a - t_b(p))
+ D_b(p) >= D (f grows with p: a harder brake leaves more time to roll), and must not be
negative, s_a + D_b(p) <= D (D_b shrinks with p).  So every sample respects the mode's jerk
and deceleration limits, and an aggressive one brakes at >= 2 m/s^2.  :func:`hold_range` is
[s_a + D_b(p_max), f(p_max)], the rest positions these stops reach within the horizon.  A
stationary vehicle (v_c = 0) cannot roll: its farthest stop is where it stands.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .profiles import (_max, peak_range, peak_range1, peak_reaching, profile, profile_rows,
                       reach, reach1, solve_monotone)

__all__ = ["hold_range", "DelayedStops"]


def _ramp(v0: float, a0: float, jerk):
    """Phase 1 (a0 ramped to 0 at the jerk limit): duration, jerk, speed and distance at its
    end (arrays over ``jerk``)."""
    jerk = np.asarray(jerk, dtype=float)
    t_a = abs(a0) / jerk
    j_a = -np.sign(a0) * jerk
    v_c = np.maximum(v0 + 0.5 * a0 * t_a, 0.0)
    s_a = t_a * (v0 + t_a * (0.5 * a0 + t_a * j_a / 6.0))
    return t_a, j_a, v_c, s_a


def _brake_window(v_c, t_a, limits, config, horizon_s: float):
    """(p_lo, p_max, feasible): plateau range of phase 3 that ends within the horizon.  Not
    feasible either when the brake from v_c cannot reach the mode's smallest plateau (an
    aggressive stop must peak at >= 2 m/s^2, with ``aggressive_peak_margin`` for a
    triangular peak sampled every dt): the immediate stop is kept then."""
    zero = np.zeros_like(v_c)
    p_min, p_max = peak_range(v_c, 0.0, zero, limits, config)
    p_lo = peak_reaching(v_c, 0.0, zero, p_min, p_max, limits, horizon_s - t_a)
    t_fast = reach(v_c, 0.0, zero, p_max, limits)[0]
    need = np.where(np.asarray(limits.min_peak) > 0,
                    np.asarray(limits.min_peak) + config.aggressive_peak_margin, 0.0)
    feasible = (v_c > 0) & (t_a + t_fast <= horizon_s) & (p_max >= need)
    return p_lo, p_max, feasible


def _covered(v_c, s_a, t_a, p, limits, horizon_s: float):
    """f(p): distance covered by the hold-then-brake stop that rests at the horizon."""
    brake_time, brake_distance = reach(v_c, 0.0, np.zeros_like(p), p, limits)
    tau = np.maximum(horizon_s - t_a - brake_time, 0.0)
    return s_a + v_c * tau + brake_distance


def hold_range(v0: float, a0: float, limits, config, horizon_s: float) -> tuple[float, float]:
    """(near, far) [m]: the rest positions hold-then-brake stops reach within ``horizon_s``,
    from s_a + D_b(p_max) (no hold, the hardest brake) to f(p_max) (hold as long as the
    hardest brake allows).  (inf, -inf) when there is none: a stationary vehicle, or one
    whose hardest stop from v_c cannot end within the horizon.  One (v0, a0) under one
    :class:`~.limits.Limits`: :func:`_ramp`, :func:`_brake_window` and :func:`_covered` in
    Python floats (``profiles.reach1`` and friends; the same bits)."""
    jerk = limits.jerk
    t_a = abs(a0) / jerk
    j_a = -(1.0 if a0 > 0 else -1.0 if a0 < 0 else 0.0) * jerk         # -np.sign(a0) * J
    v_c = _max(v0 + 0.5 * a0 * t_a, 0.0)
    s_a = t_a * (v0 + t_a * (0.5 * a0 + t_a * j_a / 6.0))
    p_min, p_max = peak_range1(v_c, 0.0, 0.0, limits, config)
    t_fast, hardest = reach1(v_c, 0.0, 0.0, p_max, jerk)
    need = limits.min_peak + config.aggressive_peak_margin if limits.min_peak > 0 else 0.0
    if not (v_c > 0 and t_a + t_fast <= horizon_s and p_max >= need):
        return math.inf, -math.inf
    tau = _max(horizon_s - t_a - t_fast, 0.0)           # _covered at p_max
    return float(s_a + hardest), float(s_a + v_c * tau + hardest)


@dataclass(frozen=True, eq=False)
class DelayedStops:
    """Hold-then-brake stop profiles of many samples (one row each; see the module docstring):
    per row the ramp (t_a, j_a), the hold (v_c from s_a, for tau) and the brake profile."""

    v0: float
    a0: float
    t_a: np.ndarray
    j_a: np.ndarray
    v_c: np.ndarray
    s_a: np.ndarray
    tau: np.ndarray
    brake: object  # profiles.Profiles, one per row

    @classmethod
    def plan(cls, v0: float, a0: float, distance, limits, config,
             horizon_s: float) -> "DelayedStops":
        """The stops resting at ``distance`` [m] (per row; clipped to :func:`hold_range`)
        with the gentlest plateau that fits (module docstring).  ``limits``: a
        ``limits.RowLimits`` with one entry per row."""
        distance = np.asarray(distance, dtype=float)
        t_a, j_a, v_c, s_a = _ramp(v0, a0, limits.jerk)
        t_a, j_a, v_c, s_a = (np.broadcast_to(x, distance.shape).astype(float)
                              for x in (t_a, j_a, v_c, s_a))
        p_lo, p_max, _ = _brake_window(v_c, t_a, limits, config, horizon_s)
        grid_limits = limits.expanded()
        v_g, s_g, t_g, d_g = (x[..., None] for x in (v_c, s_a, t_a, distance))

        def both(p):
            """On a grid per row, for the plateaus p[0]: f(p) - D (the hold must fit), and for
            p[1]: D - s_a - D_b(p) (the hold must not be negative); both increasing in p.  One
            profile computation for both (elementwise, the same values as apart)."""
            brake_time, brake_distance = reach(v_g, 0.0, np.zeros_like(p), p, grid_limits)
            tau = np.maximum(horizon_s - t_g - brake_time[0], 0.0)      # _covered
            return np.stack([s_g + v_g * tau + brake_distance[0] - d_g,
                             d_g - s_g - brake_distance[1]])

        p_min = peak_range(v_c, 0.0, np.zeros_like(v_c), limits, config)[0]
        hold_fits, not_negative = solve_monotone(both, np.stack([p_lo, p_min]),
                                                 np.stack([p_max, p_max]))
        p = np.maximum(hold_fits, not_negative)
        brake = profile(v_c, 0.0, np.zeros_like(p), p, limits)
        room = np.maximum(horizon_s - t_a - brake.reach_time, 0.0)
        hold = (distance - s_a - brake.reach_distance) / np.where(v_c > 0, v_c, 1.0)
        tau = np.clip(np.where(v_c > 0, hold, 0.0), 0.0, room)
        return cls(v0, a0, t_a, j_a, v_c, s_a, tau, brake)

    @property
    def reach_distance(self) -> np.ndarray:
        """Where each row comes to rest [m from the start]."""
        return self.s_a + self.v_c * self.tau + self.brake.reach_distance

    def at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, v, a) of every row at the times ``t`` (shape (rows, n_times))."""
        t = np.asarray(t, dtype=float)
        t_a, j_a, v_c, s_a, tau = (x[:, None] for x in (self.t_a, self.j_a, self.v_c,
                                                         self.s_a, self.tau))
        tr = np.minimum(t, t_a)
        s1 = tr * (self.v0 + tr * (0.5 * self.a0 + tr * j_a / 6.0))
        v1 = self.v0 + tr * (self.a0 + 0.5 * j_a * tr)
        a1 = self.a0 + j_a * tr
        hold = np.clip(t - t_a, 0.0, tau)
        sb, vb, ab = profile_rows(self.brake).at(np.maximum(t - t_a - tau, 0.0))
        ramping, holding = t < t_a, t < t_a + tau
        s = np.where(ramping, s1, s_a + v_c * hold + np.where(holding, 0.0, sb))
        v = np.where(ramping, v1, np.where(holding, v_c, vb))
        a = np.where(ramping, a1, np.where(holding, 0.0, ab))
        return s, np.maximum(v, 0.0), a
