"""Vectorised 2-D polyline and polygon geometry used by the map layer and map matching.

Everything works on plain ``(n, 2)`` float arrays in the map frame (metres).  The heavy
operations (projecting many points onto many centerlines, point-in-polygon for many lanelets)
are vectorised over points; loops run only over lanelets.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from matplotlib.path import Path as MplPath

#: (segment, point) pairs per block when projecting onto a polyline set: each temporary of a
#: block (16k doubles, 128 KB) stays in the L2 cache; the 1M of before cost 1.6x the CPU time
#: on a matching track of 380 points x 140 segments (the results do not depend on it).
_BLOCK_ELEMENTS = 1 << 14


def wrap_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def dedupe(points: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Drop consecutive duplicate vertices (zero-length segments have no direction)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        return pts
    keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > tol]
    return pts[keep]


def cumulative_length(points: np.ndarray) -> np.ndarray:
    """Arc length at every vertex of a polyline, starting at 0."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.r_[0.0, np.cumsum(seg)]


def resample(points: np.ndarray, step: float) -> np.ndarray:
    """Points every ``step`` metres along a polyline (both end points kept)."""
    s = cumulative_length(points)
    n = max(int(np.ceil(s[-1] / step)), 1) + 1
    grid = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(grid, s, points[:, 0]), np.interp(grid, s, points[:, 1])])


def point_at(points: np.ndarray, s: float) -> np.ndarray:
    """The point at arc length ``s`` (clipped to the polyline)."""
    cum = cumulative_length(points)
    s = float(np.clip(s, 0.0, cum[-1]))
    return np.array([np.interp(s, cum, points[:, 0]), np.interp(s, cum, points[:, 1])])


def end_headings(points: np.ndarray, window: float) -> tuple[float, float]:
    """Heading [rad] of the chord over the first and over the last ``window`` metres.

    A chord over a couple of metres is insensitive to digitisation jitter of single vertices.
    """
    cum = cumulative_length(points)
    w = min(window, cum[-1])
    a0, a1 = points[0], point_at(points, w)
    b0, b1 = point_at(points, cum[-1] - w), points[-1]
    return (float(np.arctan2(a1[1] - a0[1], a1[0] - a0[0])),
            float(np.arctan2(b1[1] - b0[1], b1[0] - b0[0])))


def signed_area(polygon: np.ndarray) -> float:
    """Shoelace area, positive for a counter-clockwise ring."""
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def overlap_area(poly_a: np.ndarray, poly_b: np.ndarray, cell: float) -> tuple[float, np.ndarray]:
    """Area of the intersection of two simple polygons and its centroid, by rasterisation.

    The common bounding box is sampled at cell centres spaced ``cell`` metres; the area is the
    number of centres inside both polygons times ``cell**2``.  With ``cell = 0.1`` m the error is
    a few hundredths of a square metre, far below the 1 m^2 sliver threshold it serves.  The
    centroid is NaN when the polygons do not overlap.
    """
    lo = np.maximum(poly_a.min(axis=0), poly_b.min(axis=0))
    hi = np.minimum(poly_a.max(axis=0), poly_b.max(axis=0))
    if np.any(hi <= lo):
        return 0.0, np.full(2, np.nan)
    xs = np.arange(lo[0] + cell / 2, hi[0], cell)
    ys = np.arange(lo[1] + cell / 2, hi[1], cell)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    inside = MplPath(poly_a).contains_points(pts) & MplPath(poly_b).contains_points(pts)
    if not inside.any():
        return 0.0, np.full(2, np.nan)
    return float(inside.sum() * cell * cell), pts[inside].mean(axis=0)


@dataclass(frozen=True)
class Projection:
    """Projection of N points onto M polylines; every array has shape ``(N, M)``.

    ``dist`` is the distance to the nearest point of the polyline, ``offset`` the same signed
    (positive left of the direction of travel), ``s`` the arc length of the nearest point and
    ``heading`` the direction [rad] of the segment it lies on.
    """

    dist: np.ndarray
    offset: np.ndarray
    s: np.ndarray
    heading: np.ndarray


class PolylineSet:
    """Many polylines flattened into one segment array for vectorised point projection.

    The segment arrays are column vectors: :meth:`_project_block` works on (segment, point)
    matrices, so that the per-polyline reductions run along contiguous rows.  :meth:`subset`
    takes some of the polylines without recomputing their geometry (map matching projects each
    track onto its candidate lanelets, a different subset of the map's centerlines each time).
    """

    def __init__(self, polylines: Sequence[np.ndarray]):
        lines = [dedupe(p) for p in polylines]
        if any(len(p) < 2 for p in lines):
            raise ValueError("every polyline needs two distinct points")
        vec = np.concatenate([np.diff(p, axis=0) for p in lines])
        self._set_segments(np.concatenate([p[:-1] for p in lines]), vec,
                           np.array([len(p) - 1 for p in lines]),
                           np.concatenate([cumulative_length(p)[:-1] for p in lines]),
                           np.linalg.norm(vec, axis=1))

    def _set_segments(self, start: np.ndarray, vec: np.ndarray, counts: np.ndarray,
                      s0: np.ndarray, length: np.ndarray) -> None:
        """Segment starts, vectors and lengths, arc length at each start, and the number of
        segments of every polyline (in order)."""
        self.n = len(counts)
        self._start, self._vec, self._counts, self._s0, self._len = start, vec, counts, s0, length
        self._heading = np.arctan2(vec[:, 1], vec[:, 0])
        self._bounds = np.r_[0, np.cumsum(counts)[:-1]]
        # (segment, 1) components for the arithmetic of :meth:`_project_block`
        self._sx, self._sy = start[:, :1].copy(), start[:, 1:].copy()
        self._vx, self._vy = vec[:, :1].copy(), vec[:, 1:].copy()
        self._len2 = (length ** 2)[:, None]
        #: the descending rank of each segment, to find the first nearest one of a polyline
        self._rank = (len(length) - np.arange(len(length)))[:, None]
        #: the polyline of each segment
        self._owner = np.repeat(np.arange(self.n), counts)

    def subset(self, indices) -> "PolylineSet":
        """The set of the polylines at ``indices`` (in that order): equal, array for array, to
        a new set built from them, without redoing their geometry."""
        idx = np.asarray(indices, dtype=np.intp).reshape(-1)
        if not len(idx):
            raise ValueError("a polyline set needs at least one polyline")
        counts = self._counts[idx]
        first = np.cumsum(counts) - counts
        segs = np.repeat(self._bounds[idx] - first, counts) + np.arange(int(counts.sum()))
        out = PolylineSet.__new__(PolylineSet)
        out._set_segments(self._start[segs], self._vec[segs], counts, self._s0[segs],
                          self._len[segs])
        return out

    def project(self, points: np.ndarray) -> Projection:
        """Project ``points`` (N, 2) onto every polyline (see :class:`Projection`)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        n_seg = len(self._len)
        block = max(1, _BLOCK_ELEMENTS // max(n_seg, 1))
        parts = [self._project_block(pts[i:i + block]) for i in range(0, len(pts), block)]
        if not parts:
            empty = np.zeros((0, self.n))
            return Projection(empty, empty, empty, empty)
        return Projection(*(np.concatenate([p[k].T for p in parts]) for k in range(4)))

    def _project_block(self, pts: np.ndarray) -> tuple[np.ndarray, ...]:
        """dist, offset, s, heading (each polyline x point) of a block of points."""
        # per (segment, point), in components: the foot of the perpendicular clipped to the
        # segment and the squared distance to it
        qx, qy = pts[:, 0], pts[:, 1]
        rx, ry = qx - self._sx, qy - self._sy
        t = rx * self._vx
        t += ry * self._vy
        t /= self._len2
        np.clip(t, 0.0, 1.0, out=t)
        ex, ey = t * self._vx, t * self._vy
        ex += self._sx
        ey += self._sy
        np.subtract(qx, ex, out=ex)
        np.subtract(qy, ey, out=ey)
        d2 = np.multiply(ex, ex, out=ex)
        d2 += ey * ey
        n_seg = len(d2)
        if self.n == 1:  # one polyline: the first nearest segment
            best = d2.min(axis=0, keepdims=True)
            seg = np.argmin(d2, axis=0)[None]
            if np.isnan(best).any():  # pragma: no cover - as the general case (it fails)
                seg = np.full_like(seg, n_seg)
        else:
            best = np.minimum.reduceat(d2, self._bounds, axis=0)
            rank = np.multiply(d2 <= best[self._owner], self._rank)
            seg = n_seg - np.maximum.reduceat(rank, self._bounds, axis=0)
        cols = np.arange(len(pts))[None]
        tt = t[seg, cols]
        cross = (self._vx[seg, 0] * ry[seg, cols] - self._vy[seg, 0] * rx[seg, cols])
        sign = np.where(cross >= 0, 1.0, -1.0)
        dist = np.sqrt(best)
        return dist, sign * dist, self._s0[seg] + tt * self._len[seg], self._heading[seg]


class PolygonSet:
    """Many polygons with bounding boxes, for vectorised point-in-polygon over all of them."""

    def __init__(self, polygons: Sequence[np.ndarray]):
        self._paths = [MplPath(np.asarray(p, dtype=float)) for p in polygons]
        self.lo = np.array([np.asarray(p).min(axis=0) for p in polygons]).reshape(-1, 2)
        self.hi = np.array([np.asarray(p).max(axis=0) for p in polygons]).reshape(-1, 2)

    def near(self, points: np.ndarray, margin: float) -> np.ndarray:
        """Boolean matrix (N, M): point within ``margin`` of the polygon's bounding box."""
        pts = np.asarray(points, dtype=float).reshape(-1, 1, 2)
        return np.all((pts >= self.lo[None] - margin) & (pts <= self.hi[None] + margin), axis=2)

    def near_any(self, points: np.ndarray, margin: float) -> np.ndarray:
        """Boolean vector (M,): some point within ``margin`` of the polygon's bounding box;
        ``near(points, margin).any(axis=0)``, with the test made only for the boxes that
        overlap the points' own bounding box (the others cannot hold a point)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        out = np.zeros(len(self.lo), dtype=bool)
        if not len(pts):
            return out
        lo, hi = self.lo - margin, self.hi + margin
        cand = np.nonzero(np.all((lo <= pts.max(axis=0)) & (hi >= pts.min(axis=0)), axis=1))[0]
        x, y = pts[:, :1], pts[:, 1:]
        inside = ((x >= lo[cand, 0]) & (x <= hi[cand, 0]) & (y >= lo[cand, 1])
                  & (y <= hi[cand, 1]))
        out[cand] = inside.any(axis=0)
        return out

    def contains(self, points: np.ndarray, columns=None) -> np.ndarray:
        """Boolean matrix (N points, M polygons): point strictly inside the polygon; with
        ``columns``, only for the polygons at those indices (columns in that order)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        cols = range(len(self._paths)) if columns is None else np.ravel(columns).tolist()
        out = np.zeros((len(pts), len(cols)), dtype=bool)
        for k, j in enumerate(cols):
            near = np.all((pts >= self.lo[j]) & (pts <= self.hi[j]), axis=1)
            if near.any():
                out[near, k] = self._paths[j].contains_points(pts[near])
        return out
