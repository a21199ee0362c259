"""Fast paths of the lattice (sixth round) that must equal their slower formulation bit for bit."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from hiergame_planner.lattice.limits import DEFAULT_LATTICE, RowLimits
from hiergame_planner.lattice.path import RoutePath
from hiergame_planner.spec import Mode


def _arc_path() -> RoutePath:
    t = np.linspace(0.0, 1.5, 40)
    return RoutePath.from_polyline(np.column_stack([30.0 * np.cos(t), 30.0 * np.sin(t)]), 1.75)


def _project_four(dense, pts: np.ndarray, idx: np.ndarray):
    """_DensePolyline.project's segment step as it was: always the four candidates
    i0 - 1, i1 - 1, i0, i1 of the two nearest vertices."""
    n = len(pts)
    cand = np.empty((n, 4), dtype=np.intp)
    np.subtract(idx, 1, out=cand[:, :2])
    cand[:, 2:] = idx
    np.minimum(np.maximum(cand, 0, out=cand), len(dense.vec) - 1, out=cand)
    qx, qy = pts[:, :1], pts[:, 1:]
    px, py = dense._px[cand], dense._py[cand]
    vx, vy = dense._vx[cand], dense._vy[cand]
    rx, ry = qx - px, qy - py
    t = np.clip((rx * vx + ry * vy) / dense._len2[cand], 0.0, 1.0)
    ex, ey = qx - (px + t * vx), qy - (py + t * vy)
    d2 = ex * ex + ey * ey
    k = np.argmin(d2, axis=1)
    rows = np.arange(n)
    seg, tt = cand[rows, k], t[rows, k]
    cross = dense._vx[seg] * ry[rows, k] - dense._vy[seg] * rx[rows, k]
    dist = np.sqrt(d2[rows, k])
    return dense.s[seg] + tt * dense.seg_len[seg], np.where(cross >= 0, dist, -dist)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 400), st.integers(0, 2 ** 31), st.floats(0.0, 3.0))
def test_dense_projection_with_three_candidates_equals_four(n, seed, spread):
    """Points near the path (and past its ends, where the candidates are clipped): the three
    candidate segments pick what the four picked, bit for bit, with and without guesses."""
    path = _arc_path()
    dense = path._dense
    rng = np.random.default_rng(seed)
    s = rng.uniform(-5.0, path.length + 5.0, n)
    x, y, _ = path.pose(s, rng.normal(size=n) * spread)
    pts = np.column_stack([x, y])
    for near in (None, s):
        idx = dense.nearest_two(pts, near)
        fast = dense.project(pts, near)
        slow = _project_four(dense, pts, idx)
        assert fast[0].tobytes() == slow[0].tobytes() and fast[1].tobytes() == slow[1].tobytes()


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(0, 2 ** 31), st.sampled_from([None, 5.0]))
def test_peak_for_distance_with_the_ends_folded_in_equals_apart(rows, seed, time_s):
    """peak_for_distance (the ends evaluated with the first grid, solve_monotone's first=)
    equals the search with the ends evaluated on their own, bit for bit."""
    from hiergame_planner.lattice.profiles import (_distance, _targets, peak_for_distance,
                                                   peak_range, solve_monotone)
    rng = np.random.default_rng(seed)
    limits = RowLimits.of([DEFAULT_LATTICE.limits(m) for m in
                           rng.choice([Mode.NORMAL, Mode.AGGRESSIVE], size=rows)])
    v0, a0 = float(rng.uniform(0, 15)), float(rng.uniform(-2, 2))
    vt = rng.uniform(0, 15, rows)
    p_lo, p_hi = peak_range(v0, a0, vt, limits, DEFAULT_LATTICE)
    target = rng.uniform(0.0, 80.0, rows)
    grid_limits = limits.expanded()
    targets = _targets(v0, a0, vt[..., None], grid_limits.jerk)

    def dist(p):
        return _distance(v0, a0, vt[..., None], p, grid_limits, time_s, targets)

    ends = dist(np.stack([p_lo, p_hi], axis=-1))
    rising = (ends[..., 1] >= ends[..., 0])[..., None]
    goal = np.clip(target, ends.min(axis=-1), ends.max(axis=-1))[..., None]
    slow = solve_monotone(lambda p: np.where(rising, dist(p) - goal, goal - dist(p)),
                          p_lo, p_hi)
    fast = peak_for_distance(v0, a0, vt, target, p_lo, p_hi, limits, time_s)
    assert fast.tobytes() == slow.tobytes()


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 12), st.integers(0, 2 ** 31))
def test_spline_at_all_rows_equals_rows_given_and_mixed(n, seed):
    """Spline.at of every (moving) sample equals the same rows asked for by index (the
    arc-length table gathered) and each row asked for alone; a batch with standing samples
    (the masked path) gives the moving rows the same values."""
    from hiergame_planner.lattice.spline import Spline
    from hiergame_planner.lattice.targets import StartState
    path = _arc_path()
    rng = np.random.default_rng(seed)
    x, y, yaw = path.pose(10.0, 0.2)
    start = StartState(float(x), float(y), float(yaw) + 0.05, 5.0)
    s0, d0 = (float(v[0]) for v in path.project([start.x], [start.y]))
    travel = rng.uniform(1.0, 40.0, n)
    d_end = rng.uniform(-1.0, 1.0, n)
    dist = np.sort(rng.uniform(0.0, 45.0, (n, 20)), axis=1)
    whole = Spline(path, start, s0, d0, s0 + travel, d_end, DEFAULT_LATTICE)
    every = whole.at(dist, route_s=True)
    by_index = whole.at(dist, np.arange(n), route_s=True)
    for a, b in zip(every, by_index):
        assert a.tobytes() == b.tobytes()
    for i in range(n):
        alone = whole.at(dist[i:i + 1], [i], route_s=True)
        for a, b in zip(every, alone):
            assert a[i:i + 1].tobytes() == b.tobytes()
    mixed = Spline(path, start, s0, d0, s0 + np.r_[travel, 0.1], np.r_[d_end, 0.0],
                   DEFAULT_LATTICE)
    assert not mixed.moving[-1]
    both = mixed.at(np.vstack([dist, dist[:1]]), route_s=True)
    for a, b in zip(every, both):
        assert a.tobytes() == b[:n].tobytes()
