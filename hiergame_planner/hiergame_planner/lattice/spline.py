"""The samples' paths in space: lattice points joined by a clamped cubic spline (lattice step 3).

The lateral offset moves from d0 to the endpoint's d_end along a cubic (Hermite) in arc length
that leaves with the vehicle's heading and arrives parallel to the route; ``n_knots`` points on
it are joined in (x, y) by one clamped cubic spline per sample (scipy's ``CubicSpline``, built
by :func:`clamped_spline`; paper: "connected with a smooth cubic spline"), tabulated by arc
length so that the vehicle moves along it with its speed profile.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import PPoly
from scipy.linalg import solve_banded

from ..scene import geometry as geo
from .limits import LatticeConfig
from .path import RoutePath, interp, norm2
from .targets import StartState

__all__ = ["Spline"]


def _interp_rows(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``np.interp(x[i], xp[:, i], fp)`` for every row i (xp strictly increasing per column):
    one ``np.interp`` per row on the transposed table, faster than a vectorised search here."""
    xp_rows = np.ascontiguousarray(xp.T)                                 # (n, M)
    out = np.empty(x.shape)
    for i in range(x.shape[0]):
        out[i] = interp(x[i], xp_rows[i], fp)  # per sample: the wrapper-free np.interp
    return out


def _cubic_value_slope(c: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Value and first derivative of cubic pieces with coefficients ``c`` (4, ...) (highest
    power first, as scipy's ``PPoly``) at the offsets ``z`` from their breakpoints: scipy's own
    power sum (``evaluate_poly1``, term by term from the constant), the same values bit for bit
    as ``spline(x)`` and ``spline(x, 1)``, from one interval search and one coefficient gather."""
    z2 = z * z
    value = (((0.0 + c[3]) + c[2] * z) + c[1] * z2) + c[0] * (z2 * z)
    slope = ((0.0 + c[2] * 1.0) + c[1] * z * 2.0) + c[0] * (z * z) * 3.0
    return value, slope


def clamped_spline(x: np.ndarray, y: np.ndarray, d_start: np.ndarray, d_stop: np.ndarray
                   ) -> PPoly:
    """``CubicSpline(x, y, axis=0, bc_type=((1, d_start), (1, d_stop)))`` for ``y`` (K >= 2,
    ...) and end derivatives (...): scipy's own arithmetic (the tridiagonal system of the knot
    derivatives solved by ``solve_banded``, then the cubic Hermite coefficients), so the same
    piecewise polynomial bit for bit, without its input checks and conversions (finite,
    increasing ``x`` is the caller's; about a third of the time for the lattice's samples)."""
    n = len(x)
    dx = np.diff(x)
    dxr = dx.reshape((n - 1,) + (1,) * (y.ndim - 1))
    slope = np.diff(y, axis=0) / dxr
    band = np.zeros((3, n))                      # the banded matrix: upper, diagonal, lower
    band[1, 1:-1] = 2 * (dx[:-1] + dx[1:])
    band[0, 2:] = dx[:-1]
    band[-1, :-2] = dx[1:]
    band[1, 0] = band[1, -1] = 1.0                # clamped ends: the derivatives are given
    rhs = np.empty(y.shape)
    rhs[1:-1] = 3 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:])
    rhs[0], rhs[-1] = d_start, d_stop
    deriv = solve_banded((1, 1), band, rhs.reshape(n, -1), overwrite_ab=True, overwrite_b=True,
                         check_finite=False).reshape(y.shape)
    t = (deriv[:-1] + deriv[1:] - 2 * slope) / dxr
    coef = np.stack((t / dxr, (slope - deriv[:-1]) / dxr - t, deriv[:-1], y[:-1]))
    return PPoly.construct_fast(coef, np.ascontiguousarray(x, dtype=float), extrapolate=True)


def _ppoly_rows(spline: PPoly, u: np.ndarray, cols: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Value and first derivative of column ``cols[i]`` of a cubic spline (values (K, n, 2))
    at the parameters ``u[i]`` (n_rows, T): scipy's PPoly evaluation (interval search, power
    sum) vectorised, the same values bit for bit (:func:`_cubic_value_slope`)."""
    x, c = spline.x, spline.c                                            # c (4, K-1, n, 2)
    iv = np.clip(np.searchsorted(x, u, side="right") - 1, 0, len(x) - 2)
    s = (u - x[iv])[..., None]
    # c[:, iv, cols[:, None], :] by one take of the flat (interval, column) index (faster)
    flat = iv * c.shape[2] + np.asarray(cols)[:, None]
    cc = np.take(c.reshape(c.shape[0], -1, c.shape[3]), flat, axis=1)   # (4, n_rows, T, 2)
    return _cubic_value_slope(cc, s)


class Spline:
    """The (x, y) paths of all samples: lattice points on the Frenet offset cubic, joined by one
    clamped CubicSpline over a common parameter u in [0, 1] (vectorised over samples)."""

    def __init__(self, path: RoutePath, start: StartState, s0: float, d0: float,
                 s_end: np.ndarray, d_end: np.ndarray, config: LatticeConfig):
        n = len(s_end)
        self.travel = s_end - s0
        heading0 = float(path.heading_at(s0))
        dev = float(geo.wrap_angle(start.yaw - heading0))
        dev = float(np.clip(dev, -config.max_heading_deviation, config.max_heading_deviation))
        self.yaw0 = heading0 + dev
        self.start = np.array([start.x, start.y])
        self.moving = self.travel > config.min_spline_travel_m
        f = np.linspace(0.0, 1.0, config.n_knots)
        h00, h10 = 2 * f ** 3 - 3 * f ** 2 + 1, f ** 3 - 2 * f ** 2 + f
        h01 = -2 * f ** 3 + 3 * f ** 2
        length = np.maximum(self.travel, config.min_spline_travel_m)
        self.s0, self.span = s0, length       # the knots lie at route arc lengths s0 + f * span
        slope0 = math.tan(dev)
        d = (h00[None] * d0 + h10[None] * (slope0 * length)[:, None]
             + h01[None] * d_end[:, None])                       # (n, K)
        s_k = s0 + f[None] * length[:, None]
        kx, ky, knot_heading = path.pose(s_k, d)
        knots = np.stack([kx, ky], axis=-1)                      # (n, K, 2)
        knots[:, 0] = self.start
        yaw_end = knot_heading[:, -1]     # the route heading at s0 + 1.0 * length, the last knot
        d_start = length[:, None] * np.array([math.cos(self.yaw0), math.sin(self.yaw0)])
        d_stop = length[:, None] * np.column_stack([np.cos(yaw_end), np.sin(yaw_end)])
        self.spline = clamped_spline(f, np.moveaxis(knots, 0, 1), d_start, d_stop)
        u = np.linspace(0.0, 1.0, config.arc_table_points)
        pts = self.spline(u)                                     # (M, n, 2)
        seg = norm2(pts[1:] - pts[:-1])
        self.u = u
        self.cum = np.vstack([np.zeros((1, n)), np.cumsum(seg, axis=0)])   # (M, n)
        self.length = self.cum[-1]
        self.n = n

    def at(self, dist: np.ndarray, rows=None, route_s: bool = False):
        """(x, y, yaw) of samples ``rows`` (default: all) at their own travelled arc length
        ``dist`` (n_rows, T); past a sample's endpoint it goes straight on.  With ``route_s``
        also a guess of the points' route arc lengths (s0 + u * length at the spline parameter
        u, the knots' own arc lengths, plus the distance gone straight on), for
        :meth:`RoutePath.project`'s ``near``."""
        every_row = rows is None
        rows = np.arange(self.n) if rows is None else np.asarray(rows)
        moving = self.moving[rows]
        if len(moving) and moving.all():   # the usual case: no row gathers and scatters
            x, y, yaw, guess = self._moving_at(dist, rows, None if every_row else rows,
                                               route_s)
            return (x, y, yaw) if guess is None else (x, y, yaw, guess)
        x, y, yaw = (np.empty(dist.shape) for _ in range(3))
        guess = np.empty(dist.shape) if route_s else None
        still = ~moving
        if still.any():
            x[still] = self.start[0] + dist[still] * math.cos(self.yaw0)
            y[still] = self.start[1] + dist[still] * math.sin(self.yaw0)
            yaw[still] = self.yaw0
            if route_s:
                guess[still] = self.s0 + dist[still]
        if moving.any():
            cols = rows[moving]
            x[moving], y[moving], yaw[moving], moved = self._moving_at(dist[moving], cols,
                                                                       cols, route_s)
            if route_s:
                guess[moving] = moved
        return (x, y, yaw) if guess is None else (x, y, yaw, guess)

    def _moving_at(self, travelled: np.ndarray, cols: np.ndarray, table_cols, route_s: bool):
        """:meth:`at` of moving samples ``cols`` (their distances ``travelled``, one row each):
        (x, y, yaw, route arc length guess or None); ``table_cols`` None: ``cols`` are all
        samples in order (the arc-length table is used as it is)."""
        within = np.minimum(travelled, self.length[cols][:, None])
        table = self.cum if table_cols is None else self.cum[:, table_cols]
        u = _interp_rows(within, table, self.u)
        p, t = _ppoly_rows(self.spline, u, cols)
        heading = np.arctan2(t[..., 1], t[..., 0])
        extra = travelled - within
        x = p[..., 0] + extra * np.cos(heading)
        y = p[..., 1] + extra * np.sin(heading)
        guess = self.s0 + u * self.span[cols][:, None] + extra if route_s else None
        return x, y, heading, guess
