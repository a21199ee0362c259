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
