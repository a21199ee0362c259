"""The sampling schemes S(1), S(1+B), S(1+G): lattice endpoints per request (lattice step 4).

S(1) is the prototype (centerline, nominal target); S(1+B) adds the bounds (3 lateral
endpoints x 3 velocity profiles, or three stopping distances for stops); S(1+G) adds
``n_gaussian`` endpoints drawn from N([x, y, v]_S(1), diag(gaussian_std^2)), truncated to what
the mode and the lane allow, from a generator seeded by :func:`seed_for` (dataset, time, agent,
manoeuvre; DESIGN.md 6).  :func:`plan_speeds` and :func:`plan_stops` compute the endpoints of
many requests at once.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..spec import Manoeuvre
from .limits import LatticeConfig, Limits, RowLimits
from .path import RoutePath
from .profiles import peak_for_distance, peak_range, peak_reaching, profile
from .targets import ManoeuvreTarget

__all__ = ["LatticeRequest", "gaussian_rng", "n_samples", "plan_speeds", "plan_stops", "room_along",
           "seed_for"]


def seed_for(*parts) -> int:
    """A stable 63-bit seed from the parts (dataset name, time, agent id, manoeuvre, ...).

    SHA-256 of the parts' text, joined by a unit separator; floats are written with 6 decimals
    (so 90.1 and 90.10000000000001 agree), enums by value, anything else by ``str``.  Unlike
    ``hash`` this does not change between Python processes.
    """
    def text(p) -> str:
        if isinstance(p, float):
            return f"{p:.6f}"
        if hasattr(p, "value") and not isinstance(p, (int, str)):
            return str(p.value)
        return str(p)

    digest = hashlib.sha256("\x1f".join(text(p) for p in parts).encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def gaussian_rng(dataset: str, time: float, agent_id, manoeuvre: Manoeuvre) -> np.random.Generator:
    """The S(1+G) generator of one (dataset, game time, agent, manoeuvre) (DESIGN.md 6)."""
    return np.random.default_rng(seed_for(dataset, float(time), agent_id, str(manoeuvre)))


@dataclass(frozen=True)
class LatticeRequest:
    """One (manoeuvre target, sampling scheme) of :func:`generate_many`: ``limits`` default to
    the target mode's limits of the config; ``rng`` is required for ``S(1+G)`` (use
    :func:`gaussian_rng`)."""

    target: ManoeuvreTarget
    scheme: str
    limits: Limits | None = None
    rng: np.random.Generator | None = None


@dataclass
class _GroupPlan:
    """The lattice endpoints of the requests of one group (same limits, stop or not), their
    samples concatenated in request order: lateral side (0 centerline, +1 left room, -1 right
    room) or, where ``has_lateral``, an absolute lateral endpoint offset; target speed; plateau
    (speed targets) or route stopping distance (stop targets)."""

    side: np.ndarray
    lateral: np.ndarray
    has_lateral: np.ndarray
    speed: np.ndarray
    peak: np.ndarray | None
    distance: np.ndarray | None


def n_samples(scheme: str, config: LatticeConfig) -> int:
    return {"S(1)": 1, "S(1+B)": 9}.get(scheme, 1 + config.n_gaussian)


def _draws(path: RoutePath, rngs, x_end, y_end, v_end, config: LatticeConfig):
    """S(1+G) endpoint draws [x, y, v] of every request around its prototype's endpoint, each
    from its own generator, and their Frenet coordinates (one projection for all)."""
    std = np.asarray(config.gaussian_std)
    draws = []
    for k, rng in enumerate(rngs):
        d = rng.normal(size=(config.n_gaussian, 3)) * std
        d += np.array([float(x_end[k]), float(y_end[k]), float(v_end[k])])
        draws.append(d)
    draws = np.concatenate(draws) if draws else np.zeros((0, 3))
    s_e, d_e = path.project(draws[:, 0], draws[:, 1])
    return draws, s_e, d_e


def plan_speeds(path: RoutePath, s0: float, v0: float, a0: float, members,
                 config: LatticeConfig, T: float) -> _GroupPlan:
    """Endpoints of speed targets (package docstring, item 4), vectorised over the requests
    (``members``: (target, scheme, limits, rng); one start acceleration ``a0``, any limits)."""
    sides, speeds, lims = [], [], []
    for target, scheme, limits, _ in members:
        if scheme == "S(1+B)":
            sides.append(np.repeat([0.0, 1.0, -1.0], 3))
            speeds.append(np.tile([target.v_nominal, target.v_lower, target.v_upper], 3))
        else:
            sides.append(np.zeros(1))
            speeds.append(np.array([target.v_nominal]))
        lims += [limits] * len(speeds[-1])
    fixed = np.concatenate(speeds)
    fixed_limits = RowLimits.of(lims)
    peak_fixed = peak_range(v0, a0, fixed, fixed_limits, config)[1]
    starts = np.cumsum([0] + [len(v) for v in speeds])
    gauss = _gaussian_members(members)
    if gauss:
        proto = starts[gauss]
        s_T, v_T, _ = profile(v0, a0, fixed[proto], peak_fixed[proto],
                              fixed_limits.take(proto)).at(T)
        x_end, y_end, _ = path.pose(s0 + s_T, 0.0)
        draws, s_e, d_e = _draws(path, [members[k][3] for k in gauss], x_end, y_end, v_T, config)
        n_g = config.n_gaussian
        lower = np.repeat([members[k][0].v_lower for k in gauss], n_g)
        upper = np.repeat([members[k][0].v_upper for k in gauss], n_g)
        draw_limits = fixed_limits.take(np.repeat(proto, n_g))
        v_e = np.clip(draws[:, 2], lower, upper)
        p_min, p_max = peak_range(v0, a0, v_e, draw_limits, config)
        p_lo = peak_reaching(v0, a0, v_e, p_min, p_max, draw_limits, T)
        p_e = peak_for_distance(v0, a0, v_e, s_e - s0, p_lo, p_max, draw_limits, T)
    side, lateral, has_lat, speed, peak = [], [], [], [], []
    for k, (target, scheme, _, _) in enumerate(members):
        rows = slice(starts[k], starts[k + 1])
        if scheme == "S(1+G)":
            g = slice(gauss.index(k) * n_g, (gauss.index(k) + 1) * n_g)
            side.append(np.zeros(1 + n_g))
            lateral.append(np.concatenate([[0.0], d_e[g]]))
            has_lat.append(np.ones(1 + n_g, dtype=bool))
            speed.append(np.concatenate([fixed[rows], v_e[g]]))
            peak.append(np.concatenate([peak_fixed[rows], p_e[g]]))
        else:
            side.append(sides[k])
            lateral.append(np.zeros(len(sides[k])))
            has_lat.append(np.zeros(len(sides[k]), dtype=bool))
            speed.append(fixed[rows])
            peak.append(peak_fixed[rows])
    return _GroupPlan(np.concatenate(side), np.concatenate(lateral), np.concatenate(has_lat),
                      np.concatenate(speed), np.concatenate(peak), None)


def _gaussian_members(members) -> list[int]:
    """Indices of the S(1+G) requests among ``members``; each needs its seeded generator."""
    gauss = [k for k, m in enumerate(members) if m[1] == "S(1+G)"]
    bad = next((members[k][0] for k in gauss if members[k][3] is None), None)
    if bad is not None:
        raise ValueError(f"{bad.manoeuvre}: S(1+G) needs a seeded generator "
                         f"(lattice.gaussian_rng(dataset, time, agent, manoeuvre))")
    return gauss


def plan_stops(path: RoutePath, s0: float, members, config: LatticeConfig,
                stop_ranges: Sequence[tuple[float, float, float, float]]) -> _GroupPlan:
    """Endpoints of stop targets (package docstring, item 4), each request with the stop
    range (D_min, D_max, D_near, D_far) of its mode (:func:`stop_range`).  A stop without a stop point stops at D_max (the
    gentlest stop ending within the horizon); one with a stop point rests at it, within
    [D_min, D_far] (beyond D_max by holding the speed and braking later; a stop point closer
    than D_min is caught by the feasibility check)."""
    latest = []
    for (target, _, _, _), (d_min, d_max, d_near, d_far) in zip(members, stop_ranges):
        d = d_max
        if target.stop_at is not None:
            d = max(min(d_far, target.stop_at - s0), d_min)
            d = d_max if d_max < d < d_near else d
        latest.append(d)
    gauss = _gaussian_members(members)
    if gauss:
        s_end = s0 + np.array([latest[k] for k in gauss])
        x_end, y_end, _ = path.pose(s_end, 0.0)
        _, s_e, d_e = _draws(path, [members[k][3] for k in gauss], x_end, y_end,
                             np.zeros(len(gauss)), config)
        n_g = config.n_gaussian
        lo = np.repeat([stop_ranges[k][0] for k in gauss], n_g)
        hi = np.repeat([latest[k] for k in gauss], n_g)
        d_e_dist = np.clip(s_e - s0, lo, hi)
    side, lateral, has_lat, distance = [], [], [], []
    for k, (target, scheme, _, _) in enumerate(members):
        dm, d_min = latest[k], stop_ranges[k][0]
        if scheme == "S(1+B)":
            side.append(np.repeat([0.0, 1.0, -1.0], 3))
            distance.append(np.tile([dm, d_min, 0.5 * (d_min + dm)], 3))
            lateral.append(np.zeros(9))
            has_lat.append(np.zeros(9, dtype=bool))
        elif scheme == "S(1+G)":
            g = slice(gauss.index(k) * n_g, (gauss.index(k) + 1) * n_g)
            side.append(np.zeros(1 + n_g))
            distance.append(np.concatenate([[dm], d_e_dist[g]]))
            lateral.append(np.concatenate([[0.0], d_e[g]]))
            has_lat.append(np.ones(1 + n_g, dtype=bool))
        else:
            side.append(np.zeros(1))
            distance.append(np.array([dm]))
            lateral.append(np.zeros(1))
            has_lat.append(np.zeros(1, dtype=bool))
    distance = np.concatenate(distance)
    return _GroupPlan(np.concatenate(side), np.concatenate(lateral), np.concatenate(has_lat),
                      np.zeros(len(distance)), None, distance)


def room_along(path: RoutePath, s0: float, s_end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Narrowest room (left, right) between s0 and each s_end: an endpoint offset by it keeps
    the monotone lateral cubic inside the lane all the way."""
    grid = s0 + np.linspace(0.0, 1.0, 32)[None, :] * (s_end[:, None] - s0)
    left, right = path.room_at(grid)
    return left.min(axis=1), right.min(axis=1)
