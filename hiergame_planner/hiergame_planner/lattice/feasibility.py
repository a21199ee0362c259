"""Feasibility of trajectory samples, stop ranges, and the result of one manoeuvre (lattice step 5).

Every sample is checked on its own arrays with the finite differences any consumer would use
(:func:`trajectory_kinematics`): acceleration, deceleration, jerk, lateral acceleration, the
lane, the stop point of stop manoeuvres and |a| >= 2 m/s^2 for aggressive ones (paper table
``tab:l1_manvs``).  :func:`stop_range` gives the stopping distances a stop manoeuvre can reach
(immediate and hold-then-brake, :mod:`.late_stops`).  :class:`LatticeResult` holds the samples
of one manoeuvre with their feasibility; :func:`fallback` picks the least-infeasible prototype.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..config import HorizonConfig
from ..scene import geometry as geo
from ..spec import Manoeuvre
from .late_stops import hold_range
from .limits import EPS, LatticeConfig, Limits
from .path import RoutePath
from .profiles import peak_range1, peak_reaching1, reach1
from .targets import ManoeuvreTarget

__all__ = ["CHECKS", "LatticeResult", "check", "fallback", "stop_range", "trajectory_kinematics"]


@dataclass(frozen=True, eq=False)
class LatticeResult:
    """The trajectory samples of one manoeuvre and their feasibility (DESIGN.md 6).

    ``trajectories`` (n, n_steps, 5) columns t, x, y, yaw, v (t from 0); sample 0 is the S(1)
    prototype.  ``feasible`` (n,) bool; ``reasons[i]`` says why sample i is infeasible ("" if
    feasible), ``codes[i]`` the violated checks (``accel``, ``decel``, ``jerk``, ``lateral``,
    ``lane``, ``stop-point``, ``not-aggressive``) and ``severity[i]`` the largest
    violation relative to its limit (0 if feasible), used by :func:`fallback`.
    ``accel`` (n, n_steps) is the profile's acceleration (not part of the game's arrays);
    ``rest_s`` (n,) for stop manoeuvres the route arc length where each sample comes to rest
    (possibly just after the horizon), None otherwise.
    """

    target: ManoeuvreTarget
    scheme: str
    trajectories: np.ndarray
    feasible: np.ndarray
    reasons: tuple[str, ...]
    codes: tuple[tuple[str, ...], ...]
    severity: np.ndarray
    accel: np.ndarray
    rest_s: np.ndarray | None = None

    @property
    def manoeuvre(self) -> Manoeuvre:
        return self.target.manoeuvre

    @property
    def dropped(self) -> bool:
        """True when the prototype is infeasible: the manoeuvre leaves A_{i,1}."""
        return not bool(self.feasible[0])

    @property
    def drop_reason(self) -> str:
        """Why the manoeuvre was dropped ("" when kept): the prototype's reason."""
        return self.reasons[0] if self.dropped else ""

    @property
    def drop_codes(self) -> tuple[str, ...]:
        return self.codes[0] if self.dropped else ()

    @property
    def kept(self) -> np.ndarray:
        """The feasible samples, prototype first; ``ValueError`` if the manoeuvre was dropped."""
        if self.dropped:
            raise ValueError(f"{self.manoeuvre} was dropped: {self.drop_reason}")
        return self.trajectories[self.feasible]

    @property
    def n_feasible(self) -> int:
        return int(self.feasible.sum())


def fallback(results: Sequence[LatticeResult]) -> int:
    """Index of the manoeuvre to keep when every one of an agent's manoeuvres was dropped: the
    one whose prototype is least infeasible (smallest ``severity[0]``, ties to the earlier one).
    The builder keeps it with its prototype only, so every agent has an action (DESIGN.md 6)."""
    if not results:
        raise ValueError("fallback needs at least one LatticeResult")
    return int(np.argmin([r.severity[0] for r in results]))


def stop_range(v0: float, a0: float, limits: Limits, config: LatticeConfig,
                horizon_s: float) -> tuple[float, float, float, float]:
    """(D_min, D_max, D_near, D_far) of a stop [m]: the hardest stop the mode allows (largest
    plateau), the latest immediate one that ends within the stop time budget, and the range
    [D_near, D_far] of the hold-then-brake stops that rest within the horizon
    (:func:`~hiergame_planner.lattice.late_stops.hold_range`; D_far never below D_max).  A stop
    point in (D_max, D_far] is reached by holding the speed and braking later, or, in a gap
    (D_max, D_near) (a vehicle already braking loses distance by easing off first), not
    reached: the stop rests at D_max, short of it.

    The budget is the horizon, or the time-optimal stop's duration when even that cannot end
    within the horizon (under the normal jerk limit 0.9 m/s^3 a stop from above ~5.5 m/s takes
    more than 5 s): such stops are planned to standstill and the trajectory shows their first
    ``horizon_s`` seconds.
    """
    jerk = limits.jerk      # one target (rest) and one Limits: in floats, the same bits
    p_min, p_max = peak_range1(v0, a0, 0.0, limits, config)
    hardest_time, d_min = reach1(v0, a0, 0.0, p_max, jerk)
    budget = max(horizon_s, hardest_time)
    p_late = peak_reaching1(v0, a0, 0.0, p_min, p_max, jerk, budget)
    d_max = max(reach1(v0, a0, 0.0, p_late, jerk)[1], d_min)
    d_near, d_far = hold_range(v0, a0, limits, config, horizon_s)
    return d_min, d_max, d_near, max(d_far, d_max)


def trajectory_kinematics(traj: np.ndarray, dt: float) -> dict[str, np.ndarray]:
    """Finite-difference kinematics of trajectories (..., T, 5): acceleration diff(v)/dt,
    jerk diff(v, 2)/dt^2 and lateral acceleration v * dyaw/dt (= v^2 kappa) at the midpoints.
    The feasibility check uses exactly these, so anyone can re-check a game's arrays."""
    v, yaw = traj[..., 4], traj[..., 3]
    accel = np.diff(v, axis=-1) / dt
    jerk = np.diff(v, n=2, axis=-1) / dt ** 2
    v_mid = 0.5 * (v[..., 1:] + v[..., :-1])
    lateral = v_mid * geo.wrap_angle(np.diff(yaw, axis=-1)) / dt
    return {"accel": accel, "jerk": jerk, "lateral": lateral}


#: The feasibility checks, in the order their codes are reported.
CHECKS = ("accel", "decel", "jerk", "lateral", "lane", "stop-point", "not-aggressive")


def check(path: RoutePath, traj: np.ndarray, accel_profile: np.ndarray, d0: float, s0: float,
           row_limits: Sequence[Limits], stop_at: np.ndarray, rest, config: LatticeConfig,
           horizon: HorizonConfig, near: np.ndarray | None = None):
    """Feasibility of every sample on its own arrays (package docstring, item 5); per sample its
    mode's ``row_limits`` and its manoeuvre's ``stop_at`` (NaN: no stop point).  ``rest``
    (rows, x, y, s guess): where the stop samples come to rest; their route arc lengths
    ``stop_s`` (NaN for the other rows) are projected with the trajectories' points, in one
    projection (each point on its own: the same values as apart); ``near`` (with the rest
    points' guesses) guesses the points' arc lengths, to speed the projection up
    (:meth:`RoutePath.project`).  Returns (feasible, reasons, codes, severity,
    stop_s)."""
    kin = trajectory_kinematics(traj, horizon.dt)
    tol = config.limit_tolerance
    n = traj.shape[0]
    lim = {name: np.array([getattr(l, name) for l in row_limits], dtype=float)
           for name in ("accel", "decel", "jerk", "lateral_accel", "min_peak")}
    aggressive = np.array([l.aggressive for l in row_limits], dtype=bool)
    acc_max = kin["accel"].max(axis=1, initial=0.0)
    dec_max = -kin["accel"].min(axis=1, initial=0.0)
    jerk_max = np.abs(kin["jerk"]).max(axis=1, initial=0.0)
    lat_max = np.abs(kin["lateral"]).max(axis=1, initial=0.0)
    excess = {
        "accel": (acc_max - lim["accel"]) / lim["accel"],
        "decel": (dec_max - lim["decel"]) / lim["decel"],
        "jerk": (jerk_max - lim["jerk"]) / lim["jerk"],
        "lateral": (lat_max - lim["lateral_accel"]) / lim["lateral_accel"],
    }
    rest_rows, rest_x, rest_y, rest_s = rest
    size = traj[..., 1].size
    guess = None if near is None else np.concatenate([near.ravel(), rest_s])
    s_all, d_all = path.project(np.concatenate([traj[..., 1].ravel(), rest_x]),
                                np.concatenate([traj[..., 2].ravel(), rest_y]), guess)
    s, d = s_all[:size].reshape(traj.shape[:2]), d_all[:size].reshape(traj.shape[:2])
    stop_s = np.full(n, np.nan)
    stop_s[rest_rows] = s_all[size:]
    # the centre must stay inside the lane, or no further out than it already is at the start
    edge_l, edge_r = path.lane_at(s)
    l0, r0 = path.lane_at(s0)
    allow_l = edge_l + max(0.0, d0 - float(l0)) + config.lane_tolerance_m
    allow_r = edge_r + max(0.0, -d0 - float(r0)) + config.lane_tolerance_m
    out = np.maximum(d - allow_l, -d - allow_r).max(axis=1)
    excess["lane"] = out
    has_stop = ~np.isnan(stop_at)
    over = np.where(has_stop, np.maximum(np.where(has_stop, stop_s, 0.0), s[:, -1])
                    - np.where(has_stop, stop_at, 0.0), 0.0)
    excess["stop-point"] = np.where(has_stop, over - config.stop_tolerance_m, -np.inf)
    peak = np.abs(accel_profile).max(axis=1)
    need = lim["min_peak"] - 1e-6
    excess["not-aggressive"] = np.where(
        aggressive, (need - peak) / np.maximum(lim["min_peak"], EPS), -np.inf)
    detail = {
        "accel": lambda i: f"accel {acc_max[i]:.2f} > {row_limits[i].accel:g} m/s^2",
        "decel": lambda i: f"decel {dec_max[i]:.2f} > {row_limits[i].decel:g} m/s^2",
        "jerk": lambda i: f"jerk {jerk_max[i]:.2f} > {row_limits[i].jerk:g} m/s^3",
        "lateral": lambda i: (f"lateral accel {lat_max[i]:.2f} > "
                              f"{row_limits[i].lateral_accel:g} m/s^2"),
        "lane": lambda i: f"leaves the lane by {out[i]:.2f} m",
        "stop-point": lambda i: f"stops {over[i]:.2f} m past the stop point",
        "not-aggressive": lambda i: (f"peak |a| {peak[i]:.2f} < {row_limits[i].min_peak:g} "
                                     f"m/s^2 (aggressive)"),
    }
    table = np.stack([excess[k] for k in CHECKS], axis=1)     # (n, checks)
    bad = table > tol
    feasible = ~bad.any(axis=1)
    codes, reasons = [()] * n, [""] * n
    flags = bad.tolist()
    for i in np.flatnonzero(~feasible).tolist():       # feasible samples: no codes, no reason
        codes[i] = tuple(c for c, b in zip(CHECKS, flags[i]) if b)
        reasons[i] = "; ".join(detail[c](i) for c in codes[i])
    codes, reasons = tuple(codes), tuple(reasons)
    severity = np.where(feasible, 0.0, np.where(bad, table, 0.0).max(axis=1))
    return feasible, reasons, codes, severity, stop_s
