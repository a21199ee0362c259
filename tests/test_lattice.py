"""The trajectory lattice (level-2 actions): route paths, jerk-limited profiles, the three
sampling schemes, feasibility filtering, seeding; hand-built paths and the real EP0 sample."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from hiergame_planner import lattice as lat
from hiergame_planner.config import HorizonConfig
from hiergame_planner.examples import turn_polyline
from hiergame_planner.lattice import (DEFAULT_LATTICE, LatticeConfig, ManoeuvreTarget, RoutePath,
                                      RoutePathError, StartState, TargetContext, fallback,
                                      gaussian_rng, generate, profile, seed_for, targets_for)
from hiergame_planner.lattice.profiles import start_accel
from hiergame_planner.spec import Manoeuvre, ManoeuvreKind as K, Mode

DT = HorizonConfig().dt
STEPS = HorizonConfig().n_steps
LANE_HALF = 1.75     # a 3.5 m lane
WIDTH = 1.8


@pytest.fixture(scope="module")
def straight() -> RoutePath:
    xy = np.column_stack([np.linspace(0.0, 200.0, 81), np.zeros(81)])
    return RoutePath.from_polyline(xy, LANE_HALF, vehicle_width=WIDTH)


@pytest.fixture(scope="module")
def curve() -> RoutePath:
    """20 m straight, a 90 degree left turn of radius 12 m, 30 m straight."""
    arc = turn_polyline((0.0, 0.0), 0.0, 20.0, 12.0, math.pi / 2, 30.0)
    return RoutePath.from_polyline(arc, LANE_HALF, vehicle_width=WIDTH)


def _speed(kind=K.PROCEED_TURN, mode=Mode.NORMAL, lo=4.0, nom=6.0, hi=8.0):
    return ManoeuvreTarget(kind, mode, lo, nom, hi)


def _all(path, state, target, seed=("test", 1.0, 7)):
    """S(1), S(1+B), S(1+G) results of one manoeuvre."""
    rng = gaussian_rng(*seed, target.manoeuvre)
    return {s: generate(path, state, target, s, rng=rng if s == "S(1+G)" else None)
            for s in lat.SCHEMES}


def _assert_within_limits(path: RoutePath, result, limits):
    """Independent re-check of every feasible sample from its arrays."""
    traj = result.trajectories[result.feasible]
    assert traj.shape[1:] == (STEPS, 5)
    t, x, y, yaw, v = (traj[..., k] for k in range(5))
    assert np.allclose(t, np.arange(STEPS) * DT)
    accel = np.diff(v, axis=1) / DT
    jerk = np.diff(accel, axis=1) / DT
    assert accel.max(initial=0) <= limits.accel + 1e-6
    assert -accel.min(initial=0) <= limits.decel + 1e-6
    assert np.abs(jerk).max(initial=0) <= limits.jerk + 1e-6
    dyaw = np.angle(np.exp(1j * np.diff(yaw, axis=1)))
    lateral = 0.5 * (v[:, 1:] + v[:, :-1]) * dyaw / DT
    assert np.abs(lateral).max(initial=0) <= limits.lateral_accel + 1e-6
    # v^2 * curvature from the positions alone (Menger curvature of consecutive states)
    p0, p1, p2 = (np.stack([x, y], -1)[:, k:STEPS - 2 + k] for k in range(3))
    a, b, c = (np.linalg.norm(q, axis=-1) for q in (p1 - p0, p2 - p1, p2 - p0))
    u, w = p1 - p0, p2 - p0
    cross = np.abs(u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0])
    moving = (a > 0.05) & (b > 0.05)
    kappa = np.where(moving, 2 * cross / np.maximum(a * b * c, 1e-12), 0.0)
    assert (v[:, 1:-1] ** 2 * kappa).max(initial=0) <= 1.05 * limits.lateral_accel + 0.05
    # speeds match the distance actually travelled
    step = np.hypot(np.diff(x, axis=1), np.diff(y, axis=1))
    assert np.allclose(step, 0.5 * (v[:, 1:] + v[:, :-1]) * DT, atol=2e-3)
    # the centre stays inside the lane (no further out than where it starts)
    s, d = path.project(x, y)
    left, right = path.lane_at(s)
    out_l, out_r = np.maximum(d[:, :1] - left[:, :1], 0), np.maximum(-d[:, :1] - right[:, :1], 0)
    assert np.all(d <= left + out_l + 0.03) and np.all(-d <= right + out_r + 0.03)
    if limits.aggressive:
        assert np.all(np.abs(result.accel[result.feasible]).max(axis=1) >= 2.0 - 1e-6)


# ------------------------------------------------------------------------------ route path

def test_route_path_straight_projection_and_room(straight):
    assert straight.length == pytest.approx(200.0)
    s, d = straight.project([10.0, 50.0, -5.0, 230.0], [0.5, -1.0, 0.2, -0.3])
    assert np.allclose(s, [10.0, 50.0, -5.0, 230.0], atol=1e-9)     # extensions past the ends
    assert np.allclose(d, [0.5, -1.0, 0.2, -0.3], atol=1e-9)
    assert np.allclose(straight.room_left, LANE_HALF - WIDTH / 2)
    assert np.allclose(straight.curvature, 0.0, atol=1e-9)
    x, y, h = straight.pose([30.0, 250.0], [1.0, -0.5])
    assert np.allclose(x, [30.0, 250.0]) and np.allclose(y, [1.0, -0.5]) and np.allclose(h, 0)


def _bits_rows(pts: np.ndarray) -> set[bytes]:
    return {row.tobytes() for row in np.ascontiguousarray(pts)}


def test_unique_points_maps_every_row_to_an_equal_one():
    """_unique_points: each row's index names a row equal to it bit for bit, each distinct row
    names a row of the input equal to it, and each distinct row is kept once (0.0 and -0.0 are distinct: the projection dedupes by bits)."""
    from hiergame_planner.lattice.path import _unique_points
    rng = np.random.default_rng(3)
    base = np.vstack([rng.normal(size=(40, 2)) * 50.0,
                      [[0.0, 0.0], [-0.0, 0.0], [0.0, -0.0], [0.0, 1.0]]])
    pts = base[rng.integers(0, len(base), size=500)]
    unique, inverse, first = _unique_points(pts)
    assert unique[inverse].tobytes() == pts.tobytes()
    assert pts[first].tobytes() == unique.tobytes()
    assert len(unique) == len(_bits_rows(unique)) == len(_bits_rows(pts)) == len(base)


@pytest.mark.parametrize("path_name", ["straight", "curve"])
def test_window_search_finds_the_trees_two_nearest_vertices(path_name, request):
    """_DensePolyline.nearest_two with arc-length guesses gives exactly the KD-tree's two
    nearest vertices: for points near the path with good guesses (found in the window), with
    wrong guesses (the tree's answer), and for points equidistant from two vertices (a tie the
    window must not resolve on its own)."""
    path = request.getfixturevalue(path_name)
    dense = path._dense
    rng = np.random.default_rng(11)
    s = rng.uniform(-20.0, path.length + 20.0, 3000)
    d = rng.uniform(-4.0, 4.0, s.shape)
    x, y, _ = path.pose(s, d)
    pts = np.column_stack([x, y])
    guesses = [s, s + rng.normal(0.0, 0.3, s.shape), s + rng.choice([-30.0, 30.0], s.shape)]
    mid = 0.5 * (dense.points[100:110] + dense.points[101:111])      # ties: between two vertices
    for near in guesses:
        assert np.array_equal(dense.nearest_two(pts, near), dense.tree.query(pts, k=2)[1])
    assert np.array_equal(dense.nearest_two(mid, dense.s[100:110]),
                          dense.tree.query(mid, k=2)[1])
    # the guesses only speed the projection up
    plain, guessed = path.project(x, y), path.project(x, y, s)
    assert all(np.array_equal(a, b) for a, b in zip(plain, guessed))


def test_route_path_curve_geometry(curve):
    # the arc's centre of curvature is (20, 12); mid-turn curvature ~ 1/12 (smoothing widens
    # the entry and exit, so the middle keeps most of it)
    mid = 20.0 + 12.0 * math.pi / 4
    assert float(curve.curvature_at(mid)) == pytest.approx(1 / 12, rel=0.1)
    assert np.all(curve.curvature > -1e-3)       # a left turn bends only left
    x, y, h = curve.pose(mid, 0.0)
    assert math.hypot(float(x) - 20.0, float(y) - 12.0) == pytest.approx(12.0, abs=0.2)
    # Frenet round trip
    s = np.linspace(5, curve.length - 5, 40)
    d = np.linspace(-1.2, 1.2, 40)
    px, py, _ = curve.pose(s, d)
    s2, d2 = curve.project(px, py)
    assert np.allclose(s2, s, atol=1e-3) and np.allclose(d2, d, atol=1e-3)
    assert curve.curve_speed(0.0, curve.length, 3.0) == pytest.approx(
        math.sqrt(3.0 / np.abs(curve.curvature).max()))


@pytest.mark.parametrize("xy, widths, match", [
    (np.zeros((1, 2)), 1.0, "shape"),
    (np.array([[0, 0], [0, 0], [0, 0]], float), 1.0, "distinct"),
    (np.array([[0, 0], [np.nan, 1]]), 1.0, "non-finite point at row 1"),
    (np.array([[0, 0], [1, 0]], float), -1.0, "half_widths"),
    (np.array([[0, 0], [1, 0]], float), np.ones(5), "half_widths"),
])
def test_route_path_bad_input(xy, widths, match):
    with pytest.raises(RoutePathError, match=match):
        RoutePath.from_polyline(xy, widths)


# ------------------------------------------------------------------------------ profiles

def test_profile_reaches_target_within_limits():
    limits = DEFAULT_LATTICE.limits(Mode.NORMAL)
    times = np.arange(0, 12.0, 0.01)
    prof = profile(0.0, 0.0, np.array([10.0]), np.array([limits.accel]), limits)
    # ramp 2/0.9 s to the plateau, hold, ramp down: reach time A/J + dv/A
    assert prof.reach_time[0] == pytest.approx(2.0 / 0.9 + 10.0 / 2.0)
    s, v, a = lat.profile_rows(prof).at(times[None, :])
    assert v[0, -1] == pytest.approx(10.0) and a[0, -1] == pytest.approx(0.0)
    assert a.max() == pytest.approx(2.0) and np.all(np.diff(v[0]) >= -1e-12)
    assert np.abs(np.diff(a[0]) / 0.01).max() <= 0.9 + 1e-9
    # distance is the integral of the speed
    assert s[0, -1] == pytest.approx(np.trapezoid(v[0], times), rel=1e-4)
    # a small change gets the triangular profile (peak sqrt(J dv)) and a0 is honoured
    small = profile(5.0, 0.5, np.array([5.5]), np.array([2.0]), limits)
    _, _, a_small = lat.profile_rows(small).at(np.linspace(0, 5, 501)[None, :])
    assert a_small[0, 0] == pytest.approx(0.5)
    assert a_small.max() <= math.sqrt(0.9 * 0.5 + 0.5 ** 2 / 2) + 1e-9


def test_start_acceleration_is_clipped_so_speed_stays_positive():
    limits = DEFAULT_LATTICE.limits(Mode.NORMAL)
    assert start_accel(0.2, -1.5, limits) == pytest.approx(-math.sqrt(2 * 0.9 * 0.2))
    assert start_accel(10.0, 3.0, limits) == 2.0
    assert start_accel(10.0, -3.0, limits) == -2.0


# ------------------------------------------------------------------------------ schemes

@pytest.mark.parametrize("path_name", ["straight", "curve"])
@pytest.mark.parametrize("mode", list(Mode))
def test_scheme_counts_prototype_and_limits(path_name, mode, request):
    path = request.getfixturevalue(path_name)
    state = StartState(5.0, 0.3, 0.02, 3.0, 0.2)
    targets = [_speed(mode=mode, lo=2.0, nom=5.0, hi=7.0),
               ManoeuvreTarget.stop(K.WAIT_FOR_ONCOMING, mode, stop_at=25.0)]
    for target in targets:
        results = _all(path, state, target)
        assert [len(r.feasible) for r in results.values()] == [1, 9, 1 + DEFAULT_LATTICE.n_gaussian]
        proto = results["S(1)"].trajectories[0]
        for r in results.values():
            assert np.array_equal(r.trajectories[0], proto)          # sample 0 is S(1)
            assert np.allclose(r.trajectories[:, 0, 1:3], [5.0, 0.3])  # all start at the vehicle
            _assert_within_limits(path, r, DEFAULT_LATTICE.limits(mode))
            assert r.feasible.any()
        assert not results["S(1)"].dropped
        assert len(results["S(1+B)"].kept) == results["S(1+B)"].n_feasible


def test_bounds_scheme_spans_lane_and_speeds(straight):
    state = StartState(10.0, 0.0, 0.0, 8.0, 0.0)
    res = generate(straight, state, _speed(K.TRACK_SPEED, lo=6.0, nom=8.0, hi=10.0), "S(1+B)")
    assert res.feasible.all()
    end_d = straight.project(res.trajectories[:, -1, 1], res.trajectories[:, -1, 2])[1]
    room = LANE_HALF - WIDTH / 2
    assert np.allclose(end_d.reshape(3, 3), [[0] * 3, [room] * 3, [-room] * 3], atol=0.02)
    end_v = res.trajectories[:, -1, 4].reshape(3, 3)
    assert np.all(end_v[:, 0] == pytest.approx(8.0))          # nominal held
    assert np.all(end_v[:, 1] < 8.0) and np.all(end_v[:, 2] > 8.0)   # lower / upper
    # path lengths order with the speeds
    travel = np.hypot(*np.diff(res.trajectories[:, :, 1:3], axis=1).transpose(2, 0, 1)).sum(1)
    assert np.all(travel.reshape(3, 3)[:, 1] < travel.reshape(3, 3)[:, 0])


def test_gaussian_scheme_is_seeded_and_truncated(curve):
    state = StartState(5.0, 0.0, 0.0, 5.0, 0.0)
    target = _speed(lo=4.0, nom=5.0, hi=6.0)
    a = generate(curve, state, target, "S(1+G)", rng=gaussian_rng("ds", 12.3, "7", target.manoeuvre))
    b = generate(curve, state, target, "S(1+G)", rng=gaussian_rng("ds", 12.3, "7", target.manoeuvre))
    c = generate(curve, state, target, "S(1+G)", rng=gaussian_rng("ds", 12.4, "7", target.manoeuvre))
    d = generate(curve, state, target, "S(1+G)", rng=gaussian_rng("ds", 12.3, "8", target.manoeuvre))
    assert a.trajectories.tobytes() == b.trajectories.tobytes()
    for other in (c, d):
        assert np.array_equal(other.trajectories[0], a.trajectories[0])
        assert not np.allclose(other.trajectories[1:], a.trajectories[1:])
    # truncation: speeds inside the manoeuvre's range, endpoints inside the room
    assert np.all((a.trajectories[:, -1, 4] >= 4.0 - 1e-9) & (a.trajectories[:, -1, 4] <= 6.0 + 1e-9))
    s, dd = curve.project(a.trajectories[:, -1, 1], a.trajectories[:, -1, 2])
    assert np.all(np.abs(dd) <= LANE_HALF - WIDTH / 2 + 0.05)
    with pytest.raises(ValueError, match="seeded generator"):
        generate(curve, state, target, "S(1+G)")
    with pytest.raises(ValueError, match="unknown sampling scheme"):
        generate(curve, state, target, "S(2)")


def test_seed_for_is_stable_and_normalises_floats():
    assert seed_for("interaction:EP0", 90.1, "12", "proceed-turn (normal)") == seed_for(
        "interaction:EP0", 90.10000000000001, "12", Manoeuvre(K.PROCEED_TURN))
    assert seed_for("a", 1.0) != seed_for("a", 2.0)
    assert 0 <= seed_for("x") < 2 ** 63
    # a golden value: the seed is part of the published game, it must never change
    assert seed_for("default", 0.0, 1, "wait-for-oncoming (normal)") == 741715507108862238


def test_stop_manoeuvres_end_at_rest_before_the_stop_point(curve):
    state = StartState(2.0, 0.0, 0.0, 4.0, 0.0)
    for mode in Mode:
        target = ManoeuvreTarget.stop(K.DECELERATE_TO_STOP, mode, stop_at=11.5)
        for r in _all(curve, state, target).values():
            assert r.feasible.all(), r.reasons
            assert np.allclose(r.trajectories[:, -1, 4], 0.0, atol=1e-9)
            s_end = curve.project(r.trajectories[:, -1, 1], r.trajectories[:, -1, 2])[0]
            assert np.all(s_end <= 11.5 + DEFAULT_LATTICE.stop_tolerance_m)
            assert np.all(r.rest_s <= 11.5 + DEFAULT_LATTICE.stop_tolerance_m)
            assert np.all(np.diff(r.trajectories[:, :, 4], axis=1) <= 1e-9)   # only slowing
    # normal stops from 4 m/s take 8.4 (hardest, plateau sqrt(J v0)) to 10 m (gentlest that ends
    # within 5 s): the nominal stop is at the stop point, the hardest one earlier ...
    bounds = generate(curve, state, ManoeuvreTarget.stop(K.WAIT_ON_RED, Mode.NORMAL, 11.5), "S(1+B)")
    assert bounds.rest_s[0] == pytest.approx(11.5, abs=DEFAULT_LATTICE.stop_tolerance_m)
    assert bounds.rest_s[1] == pytest.approx(2.0 + 2 * math.sqrt(4.0 ** 3 / (4 * 0.9)), abs=0.01)
    assert bounds.rest_s[1] < bounds.rest_s[2] < bounds.rest_s[0]
    # ... and without a stop point the nominal stop is the gentlest one ending within 5 s
    free = generate(curve, state, ManoeuvreTarget.stop(K.WAIT_ON_RED, Mode.NORMAL), "S(1)")
    assert free.rest_s[0] == pytest.approx(12.0, abs=0.01)
    assert free.trajectories[0, -1, 4] == pytest.approx(0.0, abs=1e-9)


def test_slow_normal_stop_is_planned_past_the_horizon(straight):
    """Under the normal jerk limit a stop from 9 m/s takes longer than 5 s: the trajectory shows
    the first 5 s of a planned stop that still ends before the stop point."""
    state = StartState(0.0, 0.0, 0.0, 9.0, 0.0)
    r = generate(straight, state, ManoeuvreTarget.stop(K.WAIT_FOR_ONCOMING, Mode.NORMAL, 60.0),
                 "S(1)")
    assert r.feasible[0], r.reasons
    v = r.trajectories[0, :, 4]
    assert 0 < v[-1] < 2.0 and np.all(np.diff(v) <= 1e-12)
    assert straight.project(r.trajectories[0, -1, 1], 0.0)[0] < r.rest_s[0] <= 60.0 + 0.05


def test_infeasible_manoeuvres_are_dropped_with_reasons(curve, straight):
    fast = StartState(0.0, 0.0, 0.0, 10.0, 0.0)
    too_close = generate(straight, fast, ManoeuvreTarget.stop(K.WAIT_ON_RED, Mode.NORMAL, 8.0),
                         "S(1+B)")
    assert too_close.dropped and "stop-point" in too_close.drop_codes
    assert not too_close.feasible.any() and "past the stop point" in too_close.drop_reason
    with pytest.raises(ValueError, match="dropped"):
        too_close.kept
    lazy = generate(straight, fast, _speed(K.TRACK_SPEED, Mode.AGGRESSIVE, 9.0, 10.0, 11.0), "S(1)")
    assert lazy.dropped and lazy.drop_codes == ("not-aggressive",)
    sharp = generate(curve, StartState(15.0, 0.0, 0.0, 12.0, 0.0),
                     _speed(lo=10.0, nom=12.0, hi=14.0), "S(1)")
    assert sharp.dropped and "lateral" in sharp.drop_codes and "lateral accel" in sharp.drop_reason
    feasible = generate(straight, fast, _speed(K.TRACK_SPEED, lo=8.0, nom=10.0, hi=12.0), "S(1)")
    assert feasible.severity[0] == 0.0 and feasible.drop_reason == ""
    results = [too_close, lazy, sharp]
    assert fallback(results) == int(np.argmin([r.severity[0] for r in results]))
    assert all(r.severity[0] > 0 for r in results)
    with pytest.raises(ValueError):
        fallback([])


def test_off_centre_start_and_heading(straight):
    """A vehicle 1.2 m off the centre heading 10 degrees across returns smoothly to the
    centerline: it leaves with its own heading and never crosses the lane edge."""
    state = StartState(20.0, -1.2, math.radians(10), 6.0, 0.0)
    r = generate(straight, state, _speed(K.TRACK_SPEED, lo=5.0, nom=6.0, hi=7.0), "S(1+B)")
    assert r.feasible[0]
    proto = r.trajectories[0]
    assert proto[0, 3] == pytest.approx(math.radians(10))
    assert abs(proto[-1, 2]) < 0.05
    _assert_within_limits(straight, r, DEFAULT_LATTICE.limits(Mode.NORMAL))


# ------------------------------------------------------------------------------ targets

def test_targets_for_rules():
    ctx = TargetContext(speed_limit=12.0, lead_speed=7.0, stop_at=30.0, curve_speed=5.0)
    assert targets_for(K.TRACK_SPEED, Mode.NORMAL, ctx).v_nominal == 12.0
    follow = targets_for(K.FOLLOW_LEAD, Mode.AGGRESSIVE, ctx)
    assert (follow.v_lower, follow.v_nominal, follow.v_upper) == pytest.approx((5.6, 7.0, 8.4))
    assert targets_for(K.PROCEED_TURN, Mode.NORMAL, ctx).v_nominal == 5.0
    wait = targets_for(K.WAIT_FOR_PEDESTRIAN, Mode.NORMAL, ctx)
    assert wait.is_stop and wait.stop_at == 30.0 and wait.v_upper == 0.0
    slow = targets_for(K.FOLLOW_LEAD_INTO_INTERSECTION, Mode.NORMAL,
                       TargetContext(10.0, lead_speed=0.5))
    assert slow.v_lower == 0.0 and slow.v_upper == pytest.approx(1.5)   # band minimum 1 m/s
    with pytest.raises(ValueError, match="lead"):
        targets_for(K.FOLLOW_LEAD, Mode.NORMAL, TargetContext(10.0))


def test_aggressive_bands_need_two_metres_per_second_squared(straight):
    """DESIGN.md 5: an aggressive trajectory reaches |a| >= 2 m/s^2.  A nominal speed close to
    the current one would need less, so the aggressive band is moved away from v0 (in the
    nominal's direction) until its near end needs a triangular peak of 2 + margin m/s^2; a band
    already far enough keeps the normal speeds."""
    cfg = DEFAULT_LATTICE
    peak = cfg.aggressive_min_accel + cfg.aggressive_peak_margin
    jerk = cfg.jerk_aggressive
    close = TargetContext(speed_limit=8.0, speed=7.5, accel=0.0)
    normal = targets_for(K.TRACK_SPEED, Mode.NORMAL, close)
    aggressive = targets_for(K.TRACK_SPEED, Mode.AGGRESSIVE, close)
    dv = peak ** 2 / jerk                                   # a0 = 0
    band = 0.2 * 8.0
    assert (normal.v_lower, normal.v_nominal, normal.v_upper) == pytest.approx((6.4, 8.0, 9.6))
    assert (aggressive.v_lower, aggressive.v_nominal, aggressive.v_upper) == pytest.approx(
        (7.5 + dv, 7.5 + dv + band / 2, 7.5 + dv + band))
    # the measured acceleration counts: braking now needs less extra speed change to peak
    braking = targets_for(K.TRACK_SPEED, Mode.AGGRESSIVE,
                          TargetContext(speed_limit=8.0, speed=7.5, accel=-1.0))
    assert braking.v_lower == pytest.approx(7.5 + (peak ** 2 - 0.5) / jerk)
    # far below the target: the normal band already needs a hard acceleration
    far = TargetContext(speed_limit=12.0, speed=2.0)
    assert targets_for(K.TRACK_SPEED, Mode.AGGRESSIVE, far) == dataclasses.replace(
        targets_for(K.TRACK_SPEED, Mode.NORMAL, far), mode=Mode.AGGRESSIVE)
    # above the target: braking at it; the other direction is the alternative
    fast = TargetContext(speed_limit=8.0, speed=9.0)
    down = targets_for(K.TRACK_SPEED, Mode.AGGRESSIVE, fast)
    assert down.v_upper == pytest.approx(9.0 - dv)
    assert down.v_lower == pytest.approx(9.0 - dv - band)
    (up,) = lat.alternative_targets(down, fast)
    assert up.v_lower == pytest.approx(9.0 + dv)
    # too slow to brake that hard: track-speed speeds up instead; no alternative below
    slow = TargetContext(speed_limit=10.0, lead_speed=1.0, speed=2.0)
    crawl = dataclasses.replace(slow, lead_speed=None, speed_limit=1.0)
    track = targets_for(K.TRACK_SPEED, Mode.AGGRESSIVE, crawl)
    assert track.v_lower == pytest.approx(2.0 + dv)
    assert lat.alternative_targets(track, crawl) == []
    # ... but follow-lead keeps the lead's speed band (0, 1, 2): not aggressive, so dropped
    follow = targets_for(K.FOLLOW_LEAD, Mode.AGGRESSIVE, slow)
    assert (follow.v_lower, follow.v_nominal, follow.v_upper) == pytest.approx((0.0, 1.0, 2.0))
    assert lat.alternative_targets(follow, slow) == []
    state = StartState(10.0, 0.0, 0.0, 2.0, 0.0)
    assert "not-aggressive" in generate(straight, state, follow, "S(1)").drop_codes
    slow = TargetContext(speed_limit=10.0, lead_speed=1.0, speed=6.0)   # room to brake at 2
    # without the current speed, or for stops and normal mode, nothing changes
    assert targets_for(K.TRACK_SPEED, Mode.AGGRESSIVE, TargetContext(8.0)).v_nominal == 8.0
    assert lat.alternative_targets(normal, close) == []
    assert lat.alternative_targets(targets_for(K.WAIT_FOR_ONCOMING, Mode.AGGRESSIVE, close),
                                   close) == []
    # and the lattice finds the aggressive prototypes feasible, with |a| >= 2 in every sample
    for ctx in (close, fast, slow):
        state = StartState(10.0, 0.0, 0.0, ctx.speed, ctx.accel)
        kind = K.FOLLOW_LEAD if ctx.lead_speed is not None else K.TRACK_SPEED
        target = targets_for(kind, Mode.AGGRESSIVE, ctx)
        for scheme, r in _all(straight, state, target).items():
            assert not r.dropped, (ctx, scheme, r.drop_reason)
            assert r.n_feasible == len(r.feasible), (ctx, scheme, r.reasons)
            _assert_within_limits(straight, r, DEFAULT_LATTICE.limits(Mode.AGGRESSIVE))


def test_generate_many_equals_one_call_per_request(curve):
    """The batch is an optimisation only: every sample equals the one generate() makes alone,
    bit for bit, whatever shares its batch (modes, stops, schemes)."""
    state = StartState(5.0, 0.2, 0.03, 4.0, 0.4)
    targets = [_speed(), _speed(mode=Mode.AGGRESSIVE, lo=6.5, nom=7.0, hi=8.0),
               ManoeuvreTarget.stop(K.WAIT_FOR_ONCOMING, Mode.NORMAL, stop_at=20.0),
               ManoeuvreTarget.stop(K.DECELERATE_TO_STOP, Mode.AGGRESSIVE),
               ManoeuvreTarget.stop(K.WAIT_FOR_LEAD_TO_CROSS, Mode.NORMAL, stop_at=20.0)]
    requests = [lat.LatticeRequest(t, s, rng=gaussian_rng("b", 1.0, 3, t.manoeuvre)
                                   if s == "S(1+G)" else None)
                for t in targets for s in lat.SCHEMES]
    batch = lat.generate_many(curve, state, requests)
    for req, got in zip(requests, batch):
        rng = gaussian_rng("b", 1.0, 3, req.target.manoeuvre) if req.scheme == "S(1+G)" else None
        alone = generate(curve, state, req.target, req.scheme, rng=rng)
        assert got.target == req.target and got.scheme == req.scheme
        assert got.trajectories.tobytes() == alone.trajectories.tobytes()
        assert np.array_equal(got.feasible, alone.feasible) and got.reasons == alone.reasons
        assert got.codes == alone.codes and np.array_equal(got.severity, alone.severity)
        assert (got.rest_s is None) == (alone.rest_s is None)
        if got.rest_s is not None:
            assert np.array_equal(got.rest_s, alone.rest_s)
    # the two waits with one stop point share their deterministic samples
    assert batch[12].trajectories is batch[6].trajectories
    assert batch[13].trajectories is batch[7].trajectories
    assert batch[14].trajectories is not batch[8].trajectories    # S(1+G): own draws
    assert lat.generate_many(curve, state, []) == []


@pytest.mark.parametrize("knots", [2, 3, 4, 11])
def test_clamped_spline_is_scipys_cubic_spline(knots):
    """spline.clamped_spline is CubicSpline with clamped ends, coefficients bit for bit."""
    from scipy.interpolate import CubicSpline
    from hiergame_planner.lattice.spline import clamped_spline
    rng = np.random.default_rng(knots)
    x = np.linspace(0.0, 1.0, knots)
    y = np.moveaxis(rng.normal(size=(7, knots, 2)) * 30.0, 0, 1)    # a (K, n, 2) view
    d_start, d_stop = rng.normal(size=(7, 2)) * 20.0, rng.normal(size=(7, 2)) * 20.0
    ours = clamped_spline(x, y, d_start, d_stop)
    ref = CubicSpline(x, y, axis=0, bc_type=((1, d_start), (1, d_stop)))
    assert ours.c.tobytes() == ref.c.tobytes() and ours.x.tobytes() == ref.x.tobytes()
    u = np.linspace(-0.1, 1.1, 57)
    assert ours(u).tobytes() == ref(u).tobytes() and ours(u, 1).tobytes() == ref(u, 1).tobytes()


def test_target_context_along_uses_curve(curve):
    ctx = TargetContext.along(curve, 0.0, 15.0)
    assert ctx.curve_speed == pytest.approx(
        curve.curve_speed(0.0, 75.0, DEFAULT_LATTICE.turn_lateral_accel))
    assert ctx.curve_speed < 15.0


@pytest.mark.parametrize("kwargs, match", [
    (dict(kind=K.TRACK_SPEED, mode=Mode.NORMAL, v_lower=5, v_nominal=4, v_upper=6), "0 <= v_lower"),
    (dict(kind=K.TRACK_SPEED, mode=Mode.NORMAL, v_lower=-1, v_nominal=4, v_upper=6), "0 <= v_lower"),
    (dict(kind=K.WAIT_ON_RED, mode=Mode.NORMAL, v_lower=0, v_nominal=1, v_upper=1), "speeds 0"),
    (dict(kind=K.TRACK_SPEED, mode=Mode.NORMAL, v_lower=1, v_nominal=2, v_upper=3, stop_at=5.0),
     "only for stop"),
    (dict(kind=K.WAIT_ON_RED, mode=Mode.NORMAL, v_lower=0, v_nominal=0, v_upper=0,
          stop_at=math.inf), "finite"),
])
def test_target_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ManoeuvreTarget(**kwargs)


def test_config_limits_and_validation():
    normal, aggressive = DEFAULT_LATTICE.limits(Mode.NORMAL), DEFAULT_LATTICE.limits(Mode.AGGRESSIVE)
    assert (normal.accel, normal.decel, normal.jerk, normal.lateral_accel) == (2, 2, 0.9, 4)
    assert (aggressive.accel, aggressive.decel, aggressive.jerk,
            aggressive.lateral_accel, aggressive.min_peak) == (3.6, 3.5, 2, 5.6, 2)
    with pytest.raises(ValueError, match="jerk"):
        LatticeConfig(jerk_normal=0.0)
    with pytest.raises(ValueError, match="gaussian_std"):
        LatticeConfig(gaussian_std=(1.0, 1.0))
    with pytest.raises(ValueError, match="StartState.v"):
        StartState(0, 0, 0, -1.0)
    assert LatticeConfig(n_gaussian=3).n_gaussian == 3
    r = generate(RoutePath.from_polyline([[0, 0], [100, 0]], 2.0), StartState(1, 0, 0, 5),
                 _speed(K.TRACK_SPEED), "S(1+G)", rng=np.random.default_rng(1),
                 config=LatticeConfig(n_gaussian=3))
    assert r.trajectories.shape == (4, STEPS, 5)


def test_stationary_vehicle_waits_in_place(curve):
    state = StartState(3.0, 0.1, 0.0, 0.0, 0.0)
    for r in _all(curve, state, ManoeuvreTarget.stop(K.WAIT_FOR_ONCOMING, Mode.NORMAL)).values():
        assert r.feasible.all()
        assert np.allclose(r.trajectories[..., 1:3], [3.0, 0.1]) and np.all(r.trajectories[..., 4] == 0)
    aggressive = generate(curve, state, ManoeuvreTarget.stop(K.WAIT_FOR_ONCOMING, Mode.AGGRESSIVE),
                          "S(1)")
    assert aggressive.dropped and aggressive.drop_codes == ("not-aggressive",)


# ------------------------------------------------------------------------------ real data

@pytest.fixture(scope="module")
def ep0(ep0_scene):
    return ep0_scene


def test_real_routes_and_turning_vehicle(ep0):
    from hiergame_planner.scene import Task, match_track
    recording, imap = ep0
    turning = []
    for track in recording.vehicles()[:12]:
        match = match_track(imap, track.x, track.y, track.yaw, track_id=track.agent_id)
        path = RoutePath.from_lanelets(imap, match.route, vehicle_width=track.width)
        assert path.lanelet_ids == tuple(match.route)
        assert list(path.lanelet_starts) == sorted(path.lanelet_starts)
        assert np.all(path.room_left >= 0) and np.all(path.lane_left > 0.5)
        # the real track runs along the path: most points within the lane
        s, d = path.project(track.x, track.y)
        assert np.all(np.diff(s) > -0.5)
        left, right = path.lane_at(s)
        assert np.mean((d <= left) & (-d <= right)) > 0.8
        if match.task in (Task.LEFT_TURN, Task.RIGHT_TURN):
            turning.append((track, match, path))
    assert turning
    track, match, path = turning[0]
    passage = next(p for p in match.passages if p.turn.value != "straight")
    kept = 0
    for index in (max(passage.first_index - 20, 0), passage.first_index,
                  (passage.first_index + passage.last_index) // 2):
        state = track.state(index)
        s0 = float(path.project(state.x, state.y)[0])
        ctx = TargetContext.along(path, s0, 10.0, stop_at=s0 + 8.0)
        for kind in (K.PROCEED_TURN, K.WAIT_FOR_ONCOMING):
            for mode in Mode:
                target = targets_for(kind, mode, ctx)
                for r in _all(path, state, target, ("ep0", state.t, track.agent_id)).values():
                    limits = DEFAULT_LATTICE.limits(mode)
                    if r.dropped:
                        assert r.drop_reason
                        continue
                    kept += 1
                    _assert_within_limits(path, r, limits)   # incl. the prototype in its lane
    assert kept >= 12


def test_aggressive_lead_band_keeps_the_lead_speed():
    """Table ``tab:l1_manvs``: the lead kinds target the lead's velocity.  Hand-checked (EP0,
    t=159 s, subject 41: v0 = 1.24 m/s, a0 = 0, lead 2.77 m/s, curve speed 3.73 m/s): the
    aggressive threshold is v0 + dv = 1.24 + 2.2^2 / 2 = 3.66 m/s.  proceed-turn's band
    (2.73, 3.73, 4.73) is moved to (3.66, 4.16, 4.66); follow-lead-into-intersection's
    (1.77, 2.77, 3.77) has an aggressive part [3.66, 3.77] with the nominal clipped to 3.66
    -- both used to be (3.66, 4.16, 4.66), so their prototypes were identical (issue 10)."""
    ctx = TargetContext(speed_limit=6.71, lead_speed=2.77, curve_speed=3.73, speed=1.24)
    turn = targets_for(K.PROCEED_TURN, Mode.AGGRESSIVE, ctx)
    follow = targets_for(K.FOLLOW_LEAD_INTO_INTERSECTION, Mode.AGGRESSIVE, ctx)
    assert (turn.v_lower, turn.v_nominal, turn.v_upper) == pytest.approx((3.66, 4.16, 4.66))
    assert (follow.v_lower, follow.v_nominal, follow.v_upper) == pytest.approx((3.66, 3.66, 3.77))
    # a lead 0.5 m/s faster: the whole normal band is short of the threshold -> normal band
    ctx = dataclasses.replace(ctx, lead_speed=1.5)
    follow = targets_for(K.FOLLOW_LEAD_INTO_INTERSECTION, Mode.AGGRESSIVE, ctx)
    assert (follow.v_lower, follow.v_nominal, follow.v_upper) == pytest.approx((0.5, 1.5, 2.5))


@given(v0=st.floats(0.0, 15.0), a0=st.floats(-3.0, 3.0), lead=st.floats(0.0, 15.0))
def test_aggressive_lead_band_is_part_of_the_normal_band(v0, a0, lead):
    """Property: an aggressive lead band lies inside the normal band (it contains a speed
    within the band of the lead's), and is either the normal band or wholly at least dv away
    from v0 (brute force over both directions)."""
    ctx = TargetContext(speed_limit=20.0, lead_speed=lead, speed=v0, accel=a0)
    normal = targets_for(K.FOLLOW_LEAD, Mode.NORMAL, ctx)
    agg = targets_for(K.FOLLOW_LEAD, Mode.AGGRESSIVE, ctx)
    assert normal.v_lower - 1e-9 <= agg.v_lower <= agg.v_nominal <= agg.v_upper \
        <= normal.v_upper + 1e-9
    for alt in [agg] + lat.alternative_targets(agg, ctx):
        assert normal.v_lower - 1e-9 <= alt.v_lower and alt.v_upper <= normal.v_upper + 1e-9


def _bits(*values) -> bytes:
    return np.array(values, dtype=float).tobytes()


def test_float_profiles_are_the_array_ones_bit_for_bit():
    """reach1, peak_range1, peak_reaching1 and hold_range (Python floats, for single stop
    ranges) give the same bits as reach, peak_range, peak_reaching and hold_range's array
    formulas (_ramp, _brake_window, _covered), over speeds and accelerations with zeros of
    both signs, both modes and targets up, down and at the start speed."""
    from hiergame_planner.lattice import late_stops as ls, profiles as pr
    config = DEFAULT_LATTICE
    T = HorizonConfig().horizon
    for mode in (Mode.NORMAL, Mode.AGGRESSIVE):
        limits = config.limits(mode)
        for v0 in (0.0, 0.3, 3.0, 7.5, 14.0):
            for a0 in (-0.0, 0.0, -3.0, -1.2, 0.4, 1.9):
                for vt in (0.0, v0, v0 + 2.5):
                    arr = np.array([vt])
                    lo, hi = pr.peak_range(v0, a0, arr, limits, config)
                    assert _bits(*pr.peak_range1(v0, a0, vt, limits, config)) == _bits(lo[0], hi[0])
                    for p in (0.0, float(lo[0]), float(hi[0]), 0.5 * float(hi[0])):
                        t, d = pr.reach(v0, a0, arr, p, limits)
                        assert _bits(*pr.reach1(v0, a0, vt, p, limits.jerk)) == _bits(t[0], d[0])
                    for time_s in (0.5, T, 12.0):
                        p = pr.peak_reaching(v0, a0, arr, lo, hi, limits, time_s)
                        assert _bits(pr.peak_reaching1(v0, a0, vt, float(lo[0]), float(hi[0]),
                                                       limits.jerk, time_s)) == _bits(p[0])
                t_a, _, v_c, s_a = ls._ramp(v0, a0, limits.jerk)
                v_c = np.atleast_1d(v_c)
                _, p_max, ok = ls._brake_window(v_c, t_a, limits, config, T)
                near, far = ls.hold_range(v0, a0, limits, config, T)
                if ok[0]:
                    hardest = pr.reach(v_c, 0.0, np.zeros(1), p_max, limits)[1]
                    covered = ls._covered(v_c, s_a, t_a, p_max, limits, T)
                    assert _bits(near, far) == _bits(s_a + hardest[0], covered[0])
                else:
                    assert (near, far) == (math.inf, -math.inf)
