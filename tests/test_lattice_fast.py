"""Fast paths of the lattice that must equal a slower formulation bit for bit."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from hiergame_planner.lattice.path import _MIX, _unique_points


def _check_unique(pts: np.ndarray) -> None:
    """Every row maps to an equal distinct row, each distinct row is kept once, and the
    distinct rows keep the input's order."""
    unique, inverse, first = _unique_points(pts)
    assert unique[inverse].tobytes() == pts.tobytes()
    assert pts[first].tobytes() == unique.tobytes()
    assert len({row.tobytes() for row in unique}) == len(unique)
    assert len(unique) == len({row.tobytes() for row in pts})
    assert np.all(np.diff(first) > 0)


def test_unique_points_groups_rows_whose_keys_collide():
    """Two distinct rows with the same sort key (x bits ^ y bits * _MIX), interleaved with
    copies of each other: the exact lexsort groups them, each is kept once."""
    by = np.array([3, 5], dtype=np.int64)
    bx1 = np.int64(1234567)
    with np.errstate(over="ignore"):
        bx2 = bx1 ^ (by[0] * _MIX) ^ (by[1] * _MIX)
        assert (bx1 ^ (by[0] * _MIX)) == (bx2 ^ (by[1] * _MIX))
    a = np.array([[bx1, by[0]]], dtype=np.int64).view(float)
    b = np.array([[bx2, by[1]]], dtype=np.int64).view(float)
    pts = np.vstack([a, b, a, b, b, a, [[1.0, 2.0]]] * 30)
    _check_unique(pts)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 12), min_size=1, max_size=300), st.integers(0, 2 ** 31))
def test_unique_points_on_repeated_rows(picks, seed):
    """Random rows drawn with repetition (incl. 0.0 / -0.0, which stay distinct)."""
    rng = np.random.default_rng(seed)
    base = np.vstack([rng.normal(size=(9, 2)) * 50.0,
                      [[0.0, 0.0], [-0.0, 0.0], [0.0, -0.0], [0.0, 1.0]]])
    _check_unique(base[np.array(picks)])


def _at_nested(prof, t):
    """Profiles.at as it was: the phase of each time picked by three nested np.where."""
    t = np.asarray(t, dtype=float)
    pt = prof.phase_t
    k = (t >= pt[..., 1]).astype(np.intp) + (t >= pt[..., 2]) + (t >= pt[..., 3])
    in1, in2, in3 = k == 1, k == 2, k == 3

    def take(arr):
        return np.where(in3, arr[..., 3], np.where(in2, arr[..., 2],
                                                   np.where(in1, arr[..., 1], arr[..., 0])))

    return prof.states(t, take)


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 40), st.integers(0, 2 ** 31))
def test_profile_at_gathers_the_phases_of_the_nested_where(rows, seed):
    """Profiles.at (one gather per phase table) equals the nested np.where bit for bit: a time
    grid per row (profile_rows), one time for all, and times on the profiles' own shape."""
    from hiergame_planner.lattice.limits import DEFAULT_LATTICE, RowLimits
    from hiergame_planner.lattice.profiles import peak_range, profile, profile_rows
    from hiergame_planner.spec import Mode
    rng = np.random.default_rng(seed)
    lims = [DEFAULT_LATTICE.limits(m) for m in rng.choice([Mode.NORMAL, Mode.AGGRESSIVE],
                                                         size=rows)]
    limits = RowLimits.of(lims)
    v0, a0 = float(rng.uniform(0, 15)), float(rng.uniform(-2, 2))
    vt = rng.uniform(0, 15, rows)
    p_min, p_max = peak_range(v0, a0, vt, limits, DEFAULT_LATTICE)
    prof = profile(v0, a0, vt, rng.uniform(p_min, p_max), limits)
    grid = (np.arange(51) * 0.1)[None, :]
    for p, t in ((profile_rows(prof), grid), (prof, 2.5), (prof, rng.uniform(0, 8, rows))):
        for fast, slow in zip(p.at(t), _at_nested(p, t)):
            assert fast.shape == slow.shape and fast.tobytes() == slow.tobytes()


def test_dense_windows_are_the_vertices_around_each_one():
    """_DensePolyline.windows: row g - W holds the vertices g - W .. g + W, the same values
    as gathering them one by one (nearest_two's window)."""
    from hiergame_planner.lattice.path import _WINDOW, RoutePath
    t = np.linspace(0.0, 1.5, 40)
    path = RoutePath.from_polyline(np.column_stack([30.0 * np.cos(t), 30.0 * np.sin(t)]), 1.75)
    dense = path._dense
    wx, wy = dense.windows()
    g = np.arange(_WINDOW, len(dense.points) - _WINDOW)
    win = g[:, None] + np.arange(-_WINDOW, _WINDOW + 1)
    assert wx[g - _WINDOW].tobytes() == dense._px[win].tobytes()
    assert wy[g - _WINDOW].tobytes() == dense._py[win].tobytes()


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 30), st.integers(0, 2 ** 31), st.sampled_from([None, 5.0]))
def test_distance_with_shared_targets_equals_its_own(rows, seed, time_s):
    """_distance on a plateau grid with the targets' terms computed once (as
    peak_for_distance's passes share them) equals computing them per call, bit for bit."""
    from hiergame_planner.lattice.limits import DEFAULT_LATTICE, RowLimits
    from hiergame_planner.lattice.profiles import _distance, _targets
    from hiergame_planner.spec import Mode
    rng = np.random.default_rng(seed)
    limits = RowLimits.of([DEFAULT_LATTICE.limits(m) for m in
                           rng.choice([Mode.NORMAL, Mode.AGGRESSIVE], size=rows)]).expanded()
    v0, a0 = float(rng.uniform(0, 15)), float(rng.uniform(-2, 2))
    vt = rng.uniform(0, 15, (rows, 1))
    targets = _targets(v0, a0, vt, limits.jerk)
    for _ in range(3):
        p = rng.uniform(0.0, 4.0, (rows, 16))
        fast = _distance(v0, a0, vt, p, limits, time_s, targets)
        assert fast.tobytes() == _distance(v0, a0, vt, p, limits, time_s).tobytes()


_EDGES = [0.0, -0.0, 1.0, -1.0, 1e-310, -1e-310, 1e300, -1e300, 0.1, -0.3]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(*[st.one_of(st.sampled_from(_EDGES),
                                      st.floats(-1e6, 1e6, allow_nan=False))] * 4),
                min_size=1, max_size=50))
def test_newton_dot_product_equals_numpy_sum(rows):
    """The Newton steps' (0.0 + rx * tx) + ry * ty is (rel * tan).sum(axis=1) bit for bit,
    signed zeros included (numpy's reduction starts from 0.0)."""
    arr = np.array(rows, dtype=float)
    rel, tan = arr[:, :2], arr[:, 2:]
    with np.errstate(over="ignore", invalid="ignore"):
        fast = (0.0 + rel[:, 0] * tan[:, 0]) + rel[:, 1] * tan[:, 1]
        slow = (rel * tan).sum(axis=1)
    assert fast.tobytes() == slow.tobytes()
