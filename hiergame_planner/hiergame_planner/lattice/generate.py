"""Trajectory generation: all samples of a vehicle's manoeuvres in one batch (DESIGN.md 6).

:func:`generate_many` projects the start once, plans the endpoints of every request
(:mod:`.sampling`), computes the profiles of requests with the same limits together
(:mod:`.profiles`, :mod:`.late_stops` for stops beyond the immediate-brake range), builds the
paths (:mod:`.spline`) and checks every sample (:mod:`.feasibility`); :func:`generate` is one
request of it, the same bit for bit.
"""
from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from ..config import HorizonConfig
from .feasibility import LatticeResult, check, stop_range
from .late_stops import DelayedStops
from .limits import DEFAULT_LATTICE, EPS, LatticeConfig, Limits, RowLimits, SCHEMES
from .path import RoutePath
from .profiles import peak_for_distance, peak_range, profile, profile_rows, start_accel
from .sampling import LatticeRequest, n_samples, plan_speeds, plan_stops, room_along
from .spline import Spline
from .targets import ManoeuvreTarget, StartState

__all__ = ["generate", "generate_many"]


def generate(path: RoutePath, state, target: ManoeuvreTarget, scheme: str,
             limits: Limits | None = None, rng: np.random.Generator | None = None, *,
             config: LatticeConfig = DEFAULT_LATTICE,
             horizon: HorizonConfig = HorizonConfig()) -> LatticeResult:
    """All trajectory samples of one manoeuvre under a sampling scheme (package docstring).

    ``state`` is a :class:`StartState` or anything with x, y, yaw, v, a; ``limits`` default to
    the target mode's limits of ``config``; ``rng`` is required for ``S(1+G)`` (use
    :func:`gaussian_rng`).  Returns every sample with its feasibility; nothing is filtered out
    of the arrays, :attr:`LatticeResult.kept` gives the feasible ones.  The same as one request
    of :func:`generate_many`.
    """
    return generate_many(path, state, [LatticeRequest(target, scheme, limits, rng)],
                         config=config, horizon=horizon)[0]


def generate_many(path: RoutePath, state, requests: Sequence[LatticeRequest], *,
                  config: LatticeConfig = DEFAULT_LATTICE,
                  horizon: HorizonConfig = HorizonConfig()) -> list[LatticeResult]:
    """:func:`generate` for several (target, scheme) requests of one vehicle on one route path,
    in one batch: the start is projected once, the profiles of requests with the same limits
    are computed together, and the paths, trajectories and feasibility checks of all samples
    are array operations over the whole batch.  Every sample is computed row by row exactly as
    :func:`generate` would compute it alone, so the results are the same whichever requests
    share a batch.  Returns one :class:`LatticeResult` per request, in order.

    Requests that differ only in the manoeuvre kind (same speeds or stop point, mode, limits
    and a scheme without random draws, e.g. two waits that stop at the same line) are computed
    once and share their arrays; an S(1) request next to the S(1+B) request of the same target
    is that request's sample 0 (the prototype, the same bit for bit), not computed again."""
    keys = [_request_key(r, config) for r in requests]
    bounds = {key[:-1] for key in keys if key is not None and key[-1] == "S(1+B)"}
    reqs, which, seen = [], [], {}
    for r, key in zip(requests, keys):
        if key is not None and key[-1] == "S(1)" and key[:-1] in bounds:
            key = key[:-1] + ("S(1+B)",)   # filled in from the S(1+B) request's results
            which.append((key,))
            if key in seen:
                continue
            r = dataclasses.replace(r, scheme="S(1+B)")
        elif key is not None and key in seen:
            which.append(seen[key])
            continue
        else:
            which.append(len(reqs))
        if key is not None:
            seen[key] = len(reqs)
        reqs.append((r.target, r.scheme, key[-2] if key is not None else _limits(r, config),
                     r.rng))
    if not reqs:
        return []
    results = _generate_batch(path, state, reqs, config, horizon)
    prototypes: dict[int, LatticeResult] = {}
    out = []
    for r, k in zip(requests, which):
        if isinstance(k, tuple):      # S(1): sample 0 of the S(1+B) request
            k = seen[k[0]]
            if k not in prototypes:
                prototypes[k] = _prototype(results[k])
            result = prototypes[k]
        else:
            result = results[k]
        out.append(result if result.target is r.target else
                   dataclasses.replace(result, target=r.target))
    return out


def _limits(request: LatticeRequest, config: LatticeConfig) -> Limits:
    return config.limits(request.target.mode) if request.limits is None else request.limits


def _request_key(request: LatticeRequest, config: LatticeConfig):
    """What a request's samples depend on besides the start (None for S(1+G): its draws)."""
    if request.scheme not in SCHEMES:
        raise ValueError(f"unknown sampling scheme {request.scheme!r}; known: "
                         f"{', '.join(SCHEMES)}")
    if request.scheme == "S(1+G)":
        return None
    t = request.target
    return (t.is_stop, t.mode, t.v_lower, t.v_nominal, t.v_upper, t.stop_at,
            _limits(request, config), request.scheme)


def _prototype(bounds: LatticeResult) -> LatticeResult:
    """The S(1) result of a manoeuvre from its S(1+B) result: sample 0, the prototype."""
    arrays = [bounds.trajectories[:1].copy(), bounds.feasible[:1].copy(),
              bounds.severity[:1].copy(), bounds.accel[:1].copy()]
    rest = None if bounds.rest_s is None else bounds.rest_s[:1].copy()
    for arr in arrays + ([] if rest is None else [rest]):
        arr.flags.writeable = False
    traj, feasible, severity, accel = arrays
    return LatticeResult(bounds.target, "S(1)", traj, feasible, bounds.reasons[:1],
                         bounds.codes[:1], severity, accel, rest)


def _generate_batch(path: RoutePath, state, reqs, config: LatticeConfig,
                    horizon: HorizonConfig) -> list[LatticeResult]:
    """The body of :func:`generate_many` for distinct (target, scheme, limits, rng)."""
    start = StartState.of(state)
    s0_arr, d0_arr = path.project([start.x], [start.y])
    s0, d0 = float(s0_arr[0]), float(d0_arr[0])
    v0, T = start.v, horizon.horizon
    counts = [n_samples(scheme, config) for _, scheme, _, _ in reqs]
    offsets = np.cumsum([0] + counts)
    n = int(offsets[-1])
    # requests with the same start acceleration (the measured one clipped to the mode's
    # limits: the same for both modes unless a limit clips it) share one profile computation,
    # with per-sample limits; a0 stays one number so that every formula is the scalar one
    a0_of = {limits: start_accel(v0, start.a, limits) for _, _, limits, _ in reqs}
    stop_range_of = {limits: stop_range(v0, a0_of[limits], limits, config, T)
                     for limits in dict.fromkeys(l for t, _, l, _ in reqs if t.is_stop)}
    groups: dict[tuple[float, bool], list[int]] = {}
    for k, (target, _, limits, _) in enumerate(reqs):
        groups.setdefault((a0_of[limits], target.is_stop), []).append(k)
    side, lateral = np.zeros(n), np.zeros(n)
    has_lat, travel = np.zeros(n, dtype=bool), np.zeros(n)
    speed_target = np.zeros(n)
    d_lo, d_late, d_near, d_hi = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    row_limits: list[Limits] = [None] * n
    for k, (_, _, limits, _) in enumerate(reqs):
        row_limits[offsets[k]:offsets[k + 1]] = [limits] * counts[k]
        if limits in stop_range_of:
            rows = slice(offsets[k], offsets[k + 1])
            d_lo[rows], d_late[rows], d_near[rows], d_hi[rows] = stop_range_of[limits]
    times = np.arange(horizon.n_steps) * horizon.dt
    staged = []   # (is_stop, a0, rows, profiles of speed targets and their (s, v, a) on times)
    for (a0, is_stop), members in groups.items():
        rows = np.concatenate([np.arange(offsets[k], offsets[k + 1]) for k in members])
        chosen = [reqs[k] for k in members]
        if is_stop:
            plan = plan_stops(path, s0, chosen, config, [stop_range_of[m[2]] for m in chosen])
            travel[rows] = plan.distance
            prof = states = None
        else:
            plan = plan_speeds(path, s0, v0, a0, chosen, config, T)
            prof = profile(v0, a0, plan.speed, plan.peak,
                           RowLimits.of([row_limits[r] for r in rows]))
            states = profile_rows(prof).at(times[None, :])
            # the distance at the horizon: the last time step when that is T (elementwise, the
            # same value as prof.at(T))
            travel[rows] = states[0][:, -1] if times[-1] == T else prof.at(T)[0]
        side[rows], lateral[rows], has_lat[rows] = plan.side, plan.lateral, plan.has_lateral
        speed_target[rows] = plan.speed
        staged.append((is_stop, a0, rows, prof, states))
    s_end = s0 + travel
    room_l, room_r = room_along(path, s0, s_end)
    d_end = np.where(has_lat, np.clip(lateral, -room_r, room_l),
                     np.where(side > 0, room_l, np.where(side < 0, -room_r, 0.0)))
    geometry = Spline(path, start, s0, d0, s_end, d_end, config)
    dist, speed, accel = (np.empty((n, horizon.n_steps)) for _ in range(3))
    reach = np.full(n, np.nan)
    stop_rows = []
    for is_stop, a0, rows, prof, states in staged:
        if is_stop:
            # come to rest where the sample's own path reaches its endpoint (on an offset path
            # through a curve that is not the route's travel), within the mode's stop range
            limits = RowLimits.of([row_limits[r] for r in rows])
            own = np.where(geometry.moving[rows],
                           np.clip(geometry.length[rows], d_lo[rows], d_hi[rows]), travel[rows])
            vt = speed_target[rows]
            # beyond the latest immediate stop: brake later (in the gap: stop short, at D_max)
            late = (own > d_late[rows] + EPS) & (own >= d_near[rows])
            p_min, p_max = peak_range(v0, a0, vt, limits, config)
            peaks = peak_for_distance(v0, a0, vt, np.minimum(own, d_late[rows]), p_min,
                                       p_max, limits, None)
            prof = profile(v0, a0, vt, peaks, limits)
            reach[rows] = prof.reach_distance
            stop_rows.append(rows)
            states = profile_rows(prof).at(times[None, :])
        dist[rows], speed[rows], accel[rows] = states
        if is_stop and late.any():
            held = DelayedStops.plan(v0, a0, own[late], limits.take(late), config, T)
            reach[rows[late]] = held.reach_distance
            dist[rows[late]], speed[rows[late]], accel[rows[late]] = held.at(times[None, :])
    x, y, yaw, near = geometry.at(dist, route_s=True)
    traj = np.stack([np.broadcast_to(times, x.shape), x, y, yaw, speed], axis=-1)
    rest = np.zeros(0, dtype=np.intp), np.zeros(0), np.zeros(0), np.zeros(0)
    if stop_rows:  # where each stop sample comes to rest (may be just past the horizon)
        rows = np.sort(np.concatenate(stop_rows))
        sx, sy, _, s_guess = geometry.at(reach[rows, None], rows, route_s=True)
        rest = rows, sx[:, 0], sy[:, 0], s_guess[:, 0]
    stop_at = np.full(n, np.nan)
    for k, (target, _, _, _) in enumerate(reqs):
        if target.stop_at is not None:
            stop_at[offsets[k]:offsets[k + 1]] = target.stop_at
    feasible, reasons, codes, severity, stop_s = check(path, traj, accel, d0, s0, row_limits,
                                                        stop_at, rest, config, horizon, near)
    out = []
    for k, (target, scheme, _, _) in enumerate(reqs):
        rows = slice(offsets[k], offsets[k + 1])
        arrays = [traj[rows].copy(), feasible[rows].copy(), severity[rows].copy(),
                  accel[rows].copy()]
        rest = stop_s[rows].copy() if target.is_stop else None
        for arr in arrays + ([] if rest is None else [rest]):
            arr.flags.writeable = False
        t_k, f_k, sev_k, acc_k = arrays
        out.append(LatticeResult(target, scheme, t_k, f_k, reasons[rows], codes[rows], sev_k,
                                 acc_k, rest))
    return out
