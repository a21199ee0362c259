"""Route path geometry and Frenet projection (lattice step 1; DESIGN.md 6).

:class:`RoutePath` is a smooth path along a vehicle's route: lanelet centerlines concatenated
(lane changes blended in), Gaussian-smoothed and interpolated by a cubic spline in arc length,
with heading, curvature and the lateral room to the lane edges.  Points project to Frenet
coordinates (s, d) through a KD-tree over the densely sampled path and two Newton steps onto
the spline.
"""
from __future__ import annotations

import dataclasses
import math
import weakref
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.interpolate import CubicSpline
from numpy.lib.stride_tricks import sliding_window_view
from scipy.spatial import cKDTree

from ..scene import geometry as geo
from .limits import DEFAULT_LATTICE, EPS, LatticeConfig

try:  # np.interp's compiled kernel without its Python wrapper (which only dispatches on complex
    # values and periods): the same function, ~3 us less per call (also spline._interp_rows)
    from numpy._core.multiarray import interp
except ImportError:  # pragma: no cover - another numpy layout
    interp = np.interp

__all__ = ["RoutePath", "RoutePathError", "norm2"]


class RoutePathError(ValueError):
    """A route path cannot be built (bad polyline, unknown lanelet, bad bounds)."""


def _gaussian_smooth(points: np.ndarray, step: float, sigma: float) -> np.ndarray:
    """Gaussian-smooth a uniformly resampled polyline; ends padded by point reflection so that
    straight ends stay exactly straight and the end points stay put."""
    if sigma <= 0 or len(points) < 3:
        return points
    half = int(math.ceil(3.0 * sigma / step))
    half = min(half, len(points) - 1)
    kernel = np.exp(-0.5 * ((np.arange(-half, half + 1) * step) / sigma) ** 2)
    kernel /= kernel.sum()
    head = 2.0 * points[0] - points[half:0:-1]
    tail = 2.0 * points[-1] - points[-2:-half - 2:-1]
    padded = np.vstack([head, points, tail])
    out = np.column_stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(2)])
    out[0], out[-1] = points[0], points[-1]
    return out


@dataclass(frozen=True, eq=False)
class RoutePath:
    """A smooth path along a route, parametrised by arc length s in [0, length] (DESIGN.md 6).

    Sampled every ``path_step_m``: ``s``, ``xy`` (n, 2), ``heading`` [rad], ``curvature``
    [1/m, positive turning left], the distances ``lane_left`` / ``lane_right`` [m] from the path
    to the lane's edges and the lateral room ``room_left`` / ``room_right`` [m, >= 0] the
    vehicle's centre may deviate to either side with its whole footprint in the lane (half lane
    width minus half of ``vehicle_width``).  Beyond its ends the path continues straight.  ``lanelet_ids`` and
    ``lanelet_starts`` (route arc length where each lanelet begins) are set by
    :meth:`from_lanelets`.
    """

    s: np.ndarray
    xy: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    lane_left: np.ndarray
    lane_right: np.ndarray
    vehicle_width: float = 0.0
    lanelet_ids: tuple[int, ...] = ()
    lanelet_starts: tuple[float, ...] = ()
    extension: float = DEFAULT_LATTICE.path_extension_m
    _spline: CubicSpline = field(default=None, repr=False)
    _dense: "_DensePolyline" = field(default=None, repr=False)

    @property
    def length(self) -> float:
        """Arc length [m] of the path between its end points."""
        return float(self.s[-1])

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_polyline(cls, xy, half_widths, *, vehicle_width: float = 0.0,
                      config: LatticeConfig = DEFAULT_LATTICE, lanelet_ids=(),
                      lanelet_starts=()) -> "RoutePath":
        """Path through the polyline ``xy`` (n, 2) with lateral room from ``half_widths``.

        ``half_widths`` is the half lane width [m] either side: a number, an (n,) array per
        vertex, or an (n, 2) array of (left, right) per vertex; half of ``vehicle_width`` is
        subtracted (room is clipped at 0).
        """
        raw = np.asarray(xy, dtype=float)
        if raw.ndim != 2 or raw.shape[1] != 2 or len(raw) < 2:
            raise RoutePathError(f"route polyline needs shape (n >= 2, 2), got {raw.shape}")
        if not np.all(np.isfinite(raw)):
            row = int(np.argwhere(~np.isfinite(raw))[0, 0])
            raise RoutePathError(f"route polyline has a non-finite point at row {row}")
        widths = np.asarray(half_widths, dtype=float)
        if widths.ndim == 0:
            widths = np.full((len(raw), 2), float(widths))
        elif widths.shape == (len(raw),):
            widths = np.column_stack([widths, widths])
        if widths.shape != (len(raw), 2) or not np.all(np.isfinite(widths)) or widths.min() < 0:
            raise RoutePathError(f"half_widths must be a number >= 0 or one (left, right) pair "
                                 f"per vertex ({len(raw)}), got shape {widths.shape}")
        keep = np.r_[True, np.linalg.norm(np.diff(raw, axis=0), axis=1) > 1e-9]
        raw, widths = raw[keep], widths[keep]
        if len(raw) < 2:
            raise RoutePathError("route polyline has fewer than two distinct points")
        raw_s = geo.cumulative_length(raw)
        path = cls._smooth(raw, config, lanelet_ids, lanelet_starts)
        # room measured at the corresponding raw arc length (smoothing moves s very little)
        frac = path.s / path.length * raw_s[-1]
        left = np.interp(frac, raw_s, widths[:, 0])
        right = np.interp(frac, raw_s, widths[:, 1])
        return path._finish(left, right, vehicle_width)

    @classmethod
    def from_lanelets(cls, imap, lanelet_ids: Sequence[int], *, vehicle_width: float,
                      config: LatticeConfig = DEFAULT_LATTICE) -> "RoutePath":
        """Path along a lanelet route of an :class:`~hiergame_planner.scene.IntersectionMap`.

        Consecutive lanelets are joined at their shared end points (duplicates dropped); a lane
        change (a neighbour, not a successor) blends into the new lane over
        ``lane_change_length_m``.  The lateral room is the distance from the smoothed path to the
        route's outer lane bounds (lines shared by two route lanelets are interior and ignored)
        minus half of ``vehicle_width``.
        """
        ids = [int(i) for i in lanelet_ids]
        if not ids:
            raise RoutePathError("route has no lanelets")
        for i in ids:
            if i not in imap.lanelets:
                raise RoutePathError(f"{imap.path}: route lanelet {i} is not a vehicle lanelet "
                                     f"of the map")
        raw, raw_starts = _route_centerline(imap, ids, config)
        if len(raw) < 2:
            raise RoutePathError(f"route {ids} has a degenerate centerline")
        raw_s = geo.cumulative_length(raw)
        first = np.column_stack([np.interp(raw_starts, raw_s, raw[:, 0]),
                                 np.interp(raw_starts, raw_s, raw[:, 1])])
        rough = cls._smooth(raw, config, (), ())._finish(None, None, 0.0)
        starts = np.maximum.accumulate(np.clip(rough.project(first[:, 0], first[:, 1])[0],
                                               0.0, rough.length))
        starts[0] = 0.0
        path = cls._smooth(raw, config, tuple(ids), tuple(float(v) for v in starts))
        left = _outer_bounds(imap, ids, "left")
        right = _outer_bounds(imap, ids, "right")
        lane_left = geo.PolylineSet(left).project(path.xy).dist.min(axis=1)
        lane_right = geo.PolylineSet(right).project(path.xy).dist.min(axis=1)
        return path._finish(lane_left, lane_right, vehicle_width)

    @classmethod
    def _smooth(cls, raw: np.ndarray, config: LatticeConfig, ids, starts) -> "RoutePath":
        step = config.path_step_m
        pts = _gaussian_smooth(geo.resample(raw, step), step, config.path_smoothing_m)
        pts = geo.dedupe(pts, 1e-6)
        chord = geo.cumulative_length(pts)
        spline = CubicSpline(chord, pts, axis=0)
        n = max(int(math.ceil(chord[-1] / step)), 1) + 1
        s = np.linspace(0.0, chord[-1], n)
        xy = spline(s)
        d1, d2 = spline(s, 1), spline(s, 2)
        speed = np.hypot(d1[:, 0], d1[:, 1])
        heading = np.arctan2(d1[:, 1], d1[:, 0])
        curvature = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.maximum(speed, EPS) ** 3
        zeros = np.zeros(n)
        return cls(s, xy, heading, curvature, zeros, zeros, 0.0, tuple(ids),
                   tuple(float(v) for v in starts), config.path_extension_m, spline)

    def _finish(self, left, right, vehicle_width: float) -> "RoutePath":
        """The path with its lane edges (None: zero) and the projection structure."""
        if not (math.isfinite(vehicle_width) and vehicle_width >= 0):
            raise RoutePathError(f"vehicle_width must be a number >= 0, got {vehicle_width!r}")
        left = np.zeros(len(self.s)) if left is None else np.array(left, dtype=float)
        right = np.zeros(len(self.s)) if right is None else np.array(right, dtype=float)
        ext = self.extension
        h0, h1 = self.heading[0], self.heading[-1]
        before = self.xy[0] - ext * np.array([math.cos(h0), math.sin(h0)])
        after = self.xy[-1] + ext * np.array([math.cos(h1), math.sin(h1)])
        n_ext = max(int(math.ceil(ext / (self.s[1] - self.s[0]))), 1)
        ramp = np.linspace(1.0, 0.0, n_ext, endpoint=False)[:, None]
        dense = np.vstack([self.xy[0] + ramp * (before - self.xy[0]), self.xy,
                           self.xy[-1] + ramp[::-1] * (after - self.xy[-1])])
        lines = _DensePolyline(dense, -ext)
        for arr in (self.s, self.xy, self.heading, self.curvature, left, right):
            arr.flags.writeable = False
        return RoutePath(self.s, self.xy, self.heading, self.curvature, left, right,
                         float(vehicle_width), self.lanelet_ids, self.lanelet_starts, ext,
                         self._spline, lines)

    def with_vehicle_width(self, vehicle_width: float) -> "RoutePath":
        """The same path for a vehicle of another width: only the lateral room depends on it,
        so this shares every array (and the projection structure) with ``self``."""
        if not (math.isfinite(vehicle_width) and vehicle_width >= 0):
            raise RoutePathError(f"vehicle_width must be a number >= 0, got {vehicle_width!r}")
        return dataclasses.replace(self, vehicle_width=float(vehicle_width))

    @property
    def room_left(self) -> np.ndarray:
        """Room [m] to the left: lane edge distance minus half the vehicle width, >= 0."""
        return np.maximum(self.lane_left - self.vehicle_width / 2.0, 0.0)

    @property
    def room_right(self) -> np.ndarray:
        """Room [m] to the right: lane edge distance minus half the vehicle width, >= 0."""
        return np.maximum(self.lane_right - self.vehicle_width / 2.0, 0.0)

    # ------------------------------------------------------------------ queries
    def pose(self, s, d=0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, heading) at arc lengths ``s`` shifted ``d`` metres to the left (broadcast)."""
        s, d = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(d, dtype=float))
        inside = np.clip(s, 0.0, self.length)
        xy = self._spline(inside)
        tangent = self._spline(inside, 1)
        heading = np.arctan2(tangent[..., 1], tangent[..., 0])
        beyond = s - inside  # straight extension past either end
        cos, sin = np.cos(heading), np.sin(heading)
        x = xy[..., 0] + beyond * cos - d * sin
        y = xy[..., 1] + beyond * sin + d * cos
        return x, y, heading

    def heading_at(self, s) -> np.ndarray:
        """Path heading [rad] at arc lengths ``s``."""
        return self.pose(s)[2]

    def curvature_at(self, s) -> np.ndarray:
        """Path curvature [1/m] at ``s`` (0 on the straight extensions)."""
        s = np.asarray(s, dtype=float)
        k = np.interp(s, self.s, self.curvature)
        return np.where((s < 0) | (s > self.length), 0.0, k)

    def room_at(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Lateral room (left, right) [m] at ``s`` (end values on the extensions)."""
        return np.interp(s, self.s, self.room_left), np.interp(s, self.s, self.room_right)

    def lane_at(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Distance (left, right) [m] from the path to the lane edges at ``s``."""
        return np.interp(s, self.s, self.lane_left), np.interp(s, self.s, self.lane_right)

    def project(self, x, y, near=None) -> tuple[np.ndarray, np.ndarray]:
        """Frenet coordinates (s, d) of points: arc length of the nearest path point (negative
        or past ``length`` on the extensions) and signed offset, positive to the left.

        ``near`` (optional, the shape of ``x``): a guess of each point's arc length, which lets
        the projection search the path near it instead of the KD-tree; only a speed-up, the
        result is the same bit for bit (:meth:`_DensePolyline.nearest_two`)."""
        pts = np.column_stack([np.ravel(x), np.ravel(y)])
        near = None if near is None else np.ravel(near)
        shape = np.shape(x)
        if len(pts) == 1:
            key = pts.tobytes()
            hit = self._dense.single.get(key)
            if hit is None:
                s, d = self._project_points(pts)
                if len(self._dense.single) >= _SINGLE_CACHE:
                    self._dense.single.clear()
                hit = self._dense.single[key] = (s[0], d[0])
            return np.array([hit[0]]).reshape(shape), np.array([hit[1]]).reshape(shape)
        if len(pts) >= _DEDUPE_MIN:
            # every point is projected on its own: project each distinct point once (trajectory
            # points repeat: the common start, vehicles at rest, the schemes' shared prototype)
            unique, inverse, first = _unique_points(pts)
            if len(unique) < len(pts):
                s, d = self._project_points(unique, None if near is None else near[first])
                return s[inverse].reshape(shape), d[inverse].reshape(shape)
        s, d = self._project_points(pts, near)
        return s.reshape(shape), d.reshape(shape)

    def _project_points(self, pts: np.ndarray, near: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`project` of points (N, 2) (``near``: guesses of their arc lengths, or None):
        the chord projection, then two Newton steps onto the spline for the points within
        [0, length] (each point on its own)."""
        s, d = self._dense.project(pts, near)
        inner = np.flatnonzero((s > 0.0) & (s < self.length))
        if not len(inner):
            return s, d
        s_in, p_in = s[inner], np.take(pts, inner, axis=0)   # rows: np.take is ~10x faster
        for _ in range(2):  # Newton steps from the chord projection onto the spline itself
            c, tan = self._spline(s_in), self._spline(s_in, 1)
            tan /= norm2(tan)[:, None]
            rel = p_in - c
            rx, ry, tx, ty = rel[:, 0], rel[:, 1], tan[:, 0], tan[:, 1]
            # (rel * tan).sum(axis=1) as numpy reduces it (from 0.0), without the reduction
            along = (0.0 + rx * tx) + ry * ty
            across = tx * ry - ty * rx
            kappa = interp(s_in, self.s, self.curvature)
            s_in = s_in + along / np.maximum(1.0 - kappa * across, 0.1)
        s[inner], d[inner] = s_in, across
        return s, d

    def curve_speed(self, s_from: float, s_to: float, lateral_accel: float) -> float:
        """sqrt(lateral_accel / max |kappa|) over [s_from, s_to]: the speed at which the
        sharpest curve of that stretch gives ``lateral_accel`` (inf on a straight)."""
        s_to = max(s_to, s_from)
        inner = (self.s >= s_from) & (self.s <= s_to)
        ends = self.curvature_at(np.array([s_from, s_to]))
        kappa = float(np.abs(np.concatenate([self.curvature[inner], ends])).max())
        return math.inf if kappa < 1e-6 else math.sqrt(lateral_accel / kappa)


def _route_centerline(imap, ids: list[int], config: LatticeConfig):
    """The route's centerline (resampled every ``path_step_m``) and the raw arc length at which
    each lanelet begins.  Successors are appended at their shared joint; a lane change
    (neighbour) shifts the last ``lane_change_length_m`` of the line so far across to the new
    lane (by the offset between the lanes abeam its end, with a smoothstep weight), then continues
    along the new lane (the new lanelet "begins" where the shift does)."""
    step = config.path_step_m
    line = geo.resample(geo.dedupe(imap.lanelets[ids[0]].centerline), step)
    starts = [0.0]
    for prev, lid in zip(ids, ids[1:]):
        nxt = geo.resample(geo.dedupe(imap.lanelets[lid].centerline), step)
        cum = geo.cumulative_length(line)
        if lid in imap.successors(prev):
            starts.append(float(cum[-1]))
            if np.linalg.norm(nxt[0] - line[-1]) < 1e-6:
                nxt = nxt[1:]
            line = np.vstack([line, nxt])
            continue
        blend = min(config.lane_change_length_m, float(cum[-1]))
        region = cum >= cum[-1] - blend
        nxt_cum = geo.cumulative_length(nxt)
        s_on = float(geo.PolylineSet([nxt]).project(line[-1:]).s[0, 0])
        shift = geo.point_at(nxt, s_on) - line[-1]     # from the old lane to abeam on the new
        w = np.clip((cum[region] - (cum[-1] - blend)) / max(blend, EPS), 0.0, 1.0)
        line = line.copy()
        line[region] += (w * w * (3.0 - 2.0 * w))[:, None] * shift
        starts.append(float(cum[-1] - blend))
        line = np.vstack([line, nxt[nxt_cum > s_on + 1e-6]])
    return geo.dedupe(line), np.asarray(starts)


def norm2(v: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(v, axis=-1)`` of 2-vectors (..., 2), the same values bit for bit
    (sqrt of x*x + y*y, as numpy reduces it) without its generic overhead."""
    x, y = v[..., 0], v[..., 1]
    return np.sqrt(x * x + y * y)


#: Single-point projections a route path remembers (cleared when full).
_SINGLE_CACHE = 1024


#: From this many points on, :meth:`RoutePath.project` projects each distinct point once.
_DEDUPE_MIN = 64


#: Half width (vertices) of the window :meth:`_DensePolyline.nearest_two` searches around a
#: guess, and the bands of vertex offsets its bounds describe by the path's shape (beyond the
#: last: by a distance).
_WINDOW = 2
_BANDS = (_WINDOW, 5, 20)
#: The farthest [m] :meth:`_DensePolyline.bounds` looks for vertices beyond the last band.
_CLEAR_MAX = 5.0


#: Odd multiplier mixing a point's y bits into its one-number sort key (:func:`_unique_points`).
_MIX = np.int64(-7046029254386353131)


def _unique_points(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distinct rows of ``pts`` (N, 2) (equal bit for bit), per row its index there, and
    per distinct row the index in ``pts`` of one row equal to it.
    The rows are grouped by one sort of a key mixing both coordinates' bits, faster than a
    lexsort of the two (equal rows have equal keys; should two distinct rows share a key, the
    lexsort groups them instead): the key's low bits are replaced by the row's index, so that
    a sort of the values (vectorised, ~3x faster than an argsort) also gives the order.  The
    distinct rows are kept in the order of the input (a trajectory's points one after the
    other along the route): the projection's interval searches (scipy's spline evaluation,
    ``np.interp``) start from the previous point's interval, which is then nearly always the
    right one.  In the sorted order the replayed lattice calls were ~2 % slower."""
    bits = np.ascontiguousarray(pts).view(np.int64)
    bx, by = bits[:, 0], bits[:, 1]
    low = max((len(pts) - 1).bit_length(), 1)       # bits of a row index
    mask = np.int64((1 << low) - 1)
    packed = (bx ^ (by * _MIX)) & ~mask                # the key: its high bits ...
    packed |= np.arange(len(pts), dtype=np.int64)      # ... and the row's index
    packed.sort()                                      # by key, then index
    order = (packed & mask).astype(np.intp)
    new = _new_rows(bx[order], by[order])
    sk = packed >> low
    if (new[1:] & (sk[1:] == sk[:-1])).any():      # distinct rows share a key: group exactly
        order = np.lexsort((by, bx))
        new = _new_rows(bx[order], by[order])
    # one row of each group (the first in the sorted order), numbered in the input's order
    is_first = np.zeros(len(pts), dtype=bool)
    is_first[order[new]] = True
    number = np.cumsum(is_first) - 1
    group = np.empty(len(pts), dtype=np.intp)
    group[order] = np.cumsum(new) - 1
    inverse = number[order[new]][group]
    first = np.flatnonzero(is_first)
    return np.take(pts, first, axis=0), inverse, first   # rows: ~10x faster than [first]


def _new_rows(sx: np.ndarray, sy: np.ndarray) -> np.ndarray:
    """Per row of the grouped bits (sx, sy): True where it differs from the row before."""
    new = np.empty(len(sx), dtype=bool)
    new[0] = True
    np.not_equal(sx[1:], sx[:-1], out=new[1:])
    new[1:] |= sy[1:] != sy[:-1]
    return new


class _DensePolyline:
    """Fast projection onto a finely sampled polyline: a KD-tree finds the two nearest vertices
    of every point, and the point is projected onto the (up to four) segments touching them.
    Exact for points closer to the path than its radius of curvature, which holds for
    everything the lattice projects (trajectory points and endpoint draws near the route)."""

    def __init__(self, points: np.ndarray, s_start: float):
        self.points = points
        self.vec = np.diff(points, axis=0)
        self.seg_len = np.linalg.norm(self.vec, axis=1)
        self.s = s_start + np.r_[0.0, np.cumsum(self.seg_len)]
        # leafsize 4: the same (exact) neighbours as the default, found ~30% faster
        self.tree = cKDTree(points, leafsize=4)
        #: single-point projections already made, by the point's bytes (the builder asks for
        #: the same start, junction entry, lead and conflict points again and again)
        self.single: dict[bytes, tuple[float, float]] = {}
        # components, contiguous, for the candidate segments' arithmetic
        self._px, self._py = points[:, 0].copy(), points[:, 1].copy()
        self._vx, self._vy = self.vec[:, 0].copy(), self.vec[:, 1].copy()
        self._len2 = self.seg_len ** 2
        self._bounds = None          # per vertex, see bounds()
        self._windows = None         # see windows()

    def bounds(self, g: np.ndarray) -> np.ndarray:
        """Rows (len(g), 2 + 3 * bands + 1) of what proves that no vertex outside the window
        g +- _WINDOW is near a point, per vertex g (computed on first use, kept).  In the
        frame of the unit chord t_g = (tx, ty) through the neighbours of g (normal n_g), for
        each band of vertices (offsets from g between two of _BANDS): those ahead lie at least
        ``ahead`` along t_g from p_g, those behind at least ``behind`` back, all at most
        ``side`` off the line (p_g, t_g); the vertices beyond the last band are at least
        ``clear`` (at most _CLEAR_MAX) from p_g.  A point q at (u, v) in that frame is then at
        least hypot(max(ahead - u, 0), max(|v| - side, 0)) from a band's vertices ahead
        (likewise behind) and clear - |q - p_g| from the rest (triangle inequality)."""
        # getattr: a _DensePolyline pickled by older code (``--calls`` files) has no such slot
        if getattr(self, "_bounds", None) is None:
            self._bounds = np.full((len(self.points), 3 * len(_BANDS)), np.nan)
        missing = g[np.isnan(self._bounds[g, 0])]
        if len(missing):
            missing = np.unique(missing)
            self._bounds[missing] = self._window_bounds(missing)
        return np.take(self._bounds, g, axis=0)     # rows gathered: ~4x faster than [g]

    def windows(self) -> tuple[np.ndarray, np.ndarray]:
        """Per vertex g >= _WINDOW, the coordinates (x, y) of the vertices g - _WINDOW ..
        g + _WINDOW in row g - _WINDOW (computed on first use, kept): a point's window is then
        one row gather, ~3x faster than gathering its vertices one by one."""
        if getattr(self, "_windows", None) is None:
            self._windows = tuple(np.ascontiguousarray(sliding_window_view(c, 2 * _WINDOW + 1))
                                  for c in (self._px, self._py))
        return self._windows

    def _window_bounds(self, g: np.ndarray) -> np.ndarray:
        """:meth:`bounds` of the vertices ``g`` (distinct), computed."""
        n = len(self.points)
        px, py = self._px, self._py
        lo, hi = np.maximum(g - 1, 0), np.minimum(g + 1, n - 1)
        tx, ty = px[hi] - px[lo], py[hi] - py[lo]
        norm = np.sqrt(tx * tx + ty * ty)
        tx, ty = (tx / norm)[:, None], (ty / norm)[:, None]
        cols = [tx[:, 0], ty[:, 0]]
        for first, last in zip(_BANDS[:-1], _BANDS[1:]):
            offsets = np.arange(first + 1, last + 1)
            side = np.zeros(len(g))
            for sign in (1, -1):
                j = g[:, None] + sign * offsets
                ok = (j >= 0) & (j < n)
                np.clip(j, 0, n - 1, out=j)
                rx, ry = px[j] - px[g, None], py[j] - py[g, None]
                along = np.where(ok, sign * (rx * tx + ry * ty), np.inf)
                cols.append(along.min(axis=1))
                np.maximum(side, np.where(ok, np.abs(tx * ry - ty * rx), 0.0).max(axis=1),
                           out=side)
            cols.append(side)
        reach = _BANDS[-1]
        dist, idx = self.tree.query(self.points[g], k=min(2 * reach + 2, n),
                                    distance_upper_bound=_CLEAR_MAX)
        clear = np.where(np.abs(idx - g[:, None]) > reach, dist, np.inf).min(axis=1)
        cols.append(np.minimum(clear, _CLEAR_MAX))
        return np.column_stack(cols)

    def nearest_two(self, pts: np.ndarray, near: np.ndarray | None) -> np.ndarray:
        """The two nearest vertices of every point (N, 2), nearest first: ``tree.query(pts,
        k=2)[1]``.  With guesses ``near`` of the points' arc lengths, each point is compared
        with the vertices within +- _WINDOW of its guess; the answer is taken from there when it
        is provably the tree's (the second nearest is strictly nearer than any vertex outside
        the window, by :meth:`bounds`, and the three nearest in the window have distinct
        distances, so no tie can be resolved otherwise), else from the tree."""
        if near is None or len(self.points) < 2 * _WINDOW + 1:
            return self.tree.query(pts, k=2)[1]
        g = np.searchsorted(self.s, near)
        np.clip(g, _WINDOW, len(self.points) - 1 - _WINDOW, out=g)
        wx, wy = self.windows()                       # row g - W: the vertices g +- W
        dx = pts[:, :1] - np.take(wx, g - _WINDOW, axis=0)           # (N, 2 W + 1)
        dy = pts[:, 1:] - np.take(wy, g - _WINDOW, axis=0)
        d2 = dx * dx
        d2 += dy * dy
        ux, uy = -dx[:, _WINDOW], -dy[:, _WINDOW]                    # q - p_g
        centre = np.sqrt(d2[:, _WINDOW])
        # the nearest, second and third nearest in the window, by flat index into d2 (faster
        # than d2[rows, k]); the third too by its argmin (the same value as d2.min(axis=1),
        # NaN included: a reduction along rows of 5 is ~4x slower than argmin and a gather)
        flat = d2.reshape(-1)
        base = np.arange(0, flat.size, d2.shape[1])
        k0 = np.argmin(d2, axis=1)
        at = base + k0
        a = flat[at]
        flat[at] = np.inf
        k1 = np.argmin(d2, axis=1)
        at = base + k1
        b = flat[at]
        flat[at] = np.inf
        c = flat[base + np.argmin(d2, axis=1)]
        bound = self.bounds(g)
        tx, ty = bound[:, 0], bound[:, 1]
        u = ux * tx + uy * ty
        v = np.abs(tx * uy - ty * ux)
        far = np.maximum(bound[:, -1] - centre, 0.0)
        outside = far * far            # squared lower bound of the distance to outside vertices
        for k in range(2, bound.shape[1] - 1, 3):
            ahead, behind, side = bound[:, k], bound[:, k + 1], bound[:, k + 2]
            off = np.maximum(v - side, 0.0)
            off *= off
            fore = np.maximum(ahead - u, 0.0)
            back = np.maximum(behind + u, 0.0)
            near_sq = np.minimum(fore * fore, back * back)
            near_sq += off
            np.minimum(outside, near_sq, out=outside)
        sure = ((b > a * (1.0 + 1e-9)) & (c > b * (1.0 + 1e-9))
                & (outside > b * (1.0 + 1e-6) + 1e-9))
        idx = np.column_stack([g + k0 - _WINDOW, g + k1 - _WINDOW])
        unsure = np.flatnonzero(~sure)
        if len(unsure):
            idx[unsure] = self.tree.query(pts[unsure], k=2)[1]
        return idx

    def project(self, pts: np.ndarray, near: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        idx = self.nearest_two(pts, near)
        n = len(pts)
        cand = _candidates(idx)
        width = cand.shape[1]
        np.minimum(np.maximum(cand, 0, out=cand), len(self.vec) - 1, out=cand)
        qx, qy = pts[:, :1], pts[:, 1:]
        px, py = np.take(self._px, cand), np.take(self._py, cand)     # (faster than [cand])
        vx, vy = np.take(self._vx, cand), np.take(self._vy, cand)
        rx, ry = qx - px, qy - py
        t = (rx * vx + ry * vy) / np.take(self._len2, cand)
        np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)       # np.clip(t, 0, 1)
        px += t * vx                                             # nearest point of each segment
        py += t * vy
        ex, ey = np.subtract(qx, px, out=px), np.subtract(qy, py, out=py)
        d2 = ex * ex
        d2 += ey * ey
        pick = np.arange(0, width * n, width) + np.argmin(d2, axis=1)   # flat index: nearest
        seg, tt = cand.ravel()[pick], t.ravel()[pick]
        cross = self._vx[seg] * ry.ravel()[pick] - self._vy[seg] * rx.ravel()[pick]
        dist = np.sqrt(d2.ravel()[pick])
        return self.s[seg] + tt * self.seg_len[seg], np.where(cross >= 0, dist, -dist)


def _candidates(idx: np.ndarray) -> np.ndarray:
    """The segments (before clipping to the path's) that :meth:`_DensePolyline.project`
    compares per point, from its two nearest vertices (i0, i1): i0 - 1, i1 - 1, i0, i1, in
    that order (the first nearest wins a tie).  When every point's two vertices are
    neighbours (nearly always), one of the last two repeats an earlier one (i1 = i0 + 1: i0 is
    i1 - 1; i1 = i0 - 1: i1 is i0 - 1) and cannot win (its distance equals the earlier one's),
    so the three others, i0 - 1, i1 - 1, max(i0, i1), pick the same segment: a quarter less
    work."""
    i0, i1 = idx[:, 0], idx[:, 1]
    neighbours = bool(np.all(np.abs(i1 - i0) == 1))
    cand = np.empty((len(idx), 3 if neighbours else 4), dtype=np.intp)
    np.subtract(idx, 1, out=cand[:, :2])                    # the segments before each vertex
    if neighbours:
        np.maximum(i0, i1, out=cand[:, 2])
    else:
        cand[:, 2:] = idx                                   # and after each
    return cand


#: Per map: whether lanelet a's ``side`` bound lies on lanelet b's opposite bound, by
#: (a, b, side) (a pure function of the map's geometry, asked again for every route).
_SHARED_BOUNDS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _outer_bounds(imap, ids: list[int], side: str) -> list[np.ndarray]:
    """The route's ``side`` bound lines, without interior lines shared with another route
    lanelet's opposite bound (a lane change's common line)."""
    other = "right" if side == "left" else "left"
    shared = _SHARED_BOUNDS.setdefault(imap, {})
    lines = []
    for lid in ids:
        line = np.asarray(getattr(imap.lanelets[lid], side), dtype=float)
        interior = False
        for oid in ids:
            if oid == lid:
                continue
            key = (lid, oid, side)
            if key not in shared:
                opposite = geo.PolylineSet([np.asarray(getattr(imap.lanelets[oid], other))])
                shared[key] = float(opposite.project(line).dist.max()) < 0.2
            if shared[key]:
                interior = True
                break
        if not interior:
            lines.append(geo.dedupe(line))
    return [ln for ln in lines if len(ln) >= 2] or [
        geo.dedupe(np.asarray(getattr(imap.lanelets[ids[0]], side), dtype=float))]
