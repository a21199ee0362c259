"""Level-2 actions: trajectory samples along a path (section "Game Structure", DESIGN.md 6).

A trajectory is an array (n_steps, 5) of [t, x, y, yaw, v] states.  ``along_path`` places a
speed profile on a path with an optional lateral offset that ramps in smoothly; the three
sampling schemes of the paper differ in which (offset, target speed) endpoints they use:

* S(1):   the prototype, centerline and nominal target speed, piecewise-constant acceleration;
* S(1+B): S(1) plus the bounds, 3 offsets (centerline, +/- bound) x 3 target speeds (nominal,
          lower, upper) = 9 samples, sample 0 the prototype;
* S(1+G): S(1) plus endpoints drawn from N([d, v]_S(1), I) (unit covariance in lateral offset
          [m] and target speed [m/s]) truncated to the bounds, from a seeded generator.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import HorizonConfig


@dataclass(frozen=True)
class Path:
    """A planar polyline parametrised by arc length; extended straight beyond its ends."""

    xy: np.ndarray

    def __post_init__(self) -> None:
        xy = np.asarray(self.xy, dtype=float)
        if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 2 or not np.all(np.isfinite(xy)):
            raise ValueError(f"path needs >= 2 finite (x, y) points, got shape {xy.shape}")
        seg = np.hypot(*np.diff(xy, axis=0).T)
        if np.any(seg <= 0):
            raise ValueError("path has repeated consecutive points")
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "_s", np.concatenate([[0.0], np.cumsum(seg)]))

    @property
    def length(self) -> float:
        return float(self._s[-1])

    @classmethod
    def arc(cls, start, heading: float, straight_in: float, radius: float, angle: float,
            straight_out: float, step: float = 0.5) -> "Path":
        """Straight, circular arc (angle > 0 turns left), straight: a junction movement."""
        pieces, pos, h = [np.asarray(start, float)[None]], np.asarray(start, float), heading
        for length, turn in ((straight_in, 0.0), (abs(angle) * radius, angle), (straight_out, 0.0)):
            n = max(1, int(np.ceil(length / step)))
            if length <= 0:
                continue
            dh = turn / n
            for _ in range(n):
                chord = 2 * radius * np.sin(abs(dh) / 2) if turn else length / n
                pos = pos + chord * np.array([np.cos(h + dh / 2), np.sin(h + dh / 2)])
                h += dh
                pieces.append(pos[None])
        return cls(np.concatenate(pieces))

    def pose(self, s: np.ndarray, lateral: np.ndarray | float = 0.0):
        """(x, y, yaw) at arc lengths ``s`` shifted ``lateral`` metres to the left."""
        s = np.asarray(s, dtype=float)
        idx = np.clip(np.searchsorted(self._s, s, side="right") - 1, 0, len(self._s) - 2)
        seg = self.xy[idx + 1] - self.xy[idx]
        seg_len = self._s[idx + 1] - self._s[idx]
        yaw = np.arctan2(seg[..., 1], seg[..., 0])
        frac = ((s - self._s[idx]) / seg_len)[..., None]
        pos = self.xy[idx] + frac * seg
        normal = np.stack([-np.sin(yaw), np.cos(yaw)], axis=-1)
        shifted = pos + np.asarray(lateral, dtype=float)[..., None] * normal
        return shifted[..., 0], shifted[..., 1], yaw


def speed_profile(v0: float, v_target: float, accel: float, decel: float,
                  horizon: HorizonConfig = HorizonConfig()) -> np.ndarray:
    """Piecewise-constant acceleration from v0 to v_target, then hold (the S(1) model).

    ``accel`` > 0 and ``decel`` > 0 are the magnitudes allowed (DESIGN.md 5 limits).
    """
    t = np.arange(horizon.n_steps) * horizon.dt
    rate = accel if v_target >= v0 else -decel
    v = v0 + rate * t
    return np.maximum(np.minimum(v, v_target) if rate > 0 else np.maximum(v, v_target), 0.0)


def along_path(path: Path, s0: float, speeds: np.ndarray, lateral: float = 0.0,
               horizon: HorizonConfig = HorizonConfig()) -> np.ndarray:
    """A trajectory (n_steps, 5) following ``path`` from arc length s0 with the given speeds.

    The lateral offset ramps in with a smoothstep over the horizon so the start state is
    the vehicle's current pose.
    """
    t = np.arange(len(speeds)) * horizon.dt
    s = s0 + np.concatenate([[0.0], np.cumsum(0.5 * (speeds[1:] + speeds[:-1]) * horizon.dt)])
    tau = t / t[-1]
    x, y, yaw = path.pose(s, lateral * tau * tau * (3 - 2 * tau))
    if len(x) > 1:  # heading of the offset path, kept where the vehicle stands still
        dx, dy = np.gradient(x), np.gradient(y)
        moving = np.hypot(dx, dy) > 1e-6
        yaw = np.where(moving, np.arctan2(dy, dx), yaw)
    return np.stack([t, x, y, yaw, speeds], axis=-1)


@dataclass(frozen=True)
class ManoeuvreEnvelope:
    """What a manoeuvre fixes for the trajectory sampler: target speeds and lateral bound."""

    v_nominal: float
    v_lower: float
    v_upper: float
    lateral_bound: float
    accel: float
    decel: float


def sample_trajectories(path: Path, s0: float, v0: float, env: ManoeuvreEnvelope,
                        scheme: str, rng: np.random.Generator | None = None,
                        n_gaussian: int = 8,
                        horizon: HorizonConfig = HorizonConfig()) -> np.ndarray:
    """The trajectory samples (n, n_steps, 5) of one manoeuvre under a sampling scheme."""
    ends = [(0.0, env.v_nominal)]
    if scheme == "S(1+B)":
        ends = [(d, v) for d in (0.0, env.lateral_bound, -env.lateral_bound)
                for v in (env.v_nominal, env.v_lower, env.v_upper)]
    elif scheme == "S(1+G)":
        if rng is None:
            raise ValueError("S(1+G) needs a seeded random generator")
        draws = rng.normal(size=(n_gaussian, 2)) + np.array([0.0, env.v_nominal])
        ends += [(float(np.clip(d, -env.lateral_bound, env.lateral_bound)),
                  float(np.clip(v, env.v_lower, env.v_upper))) for d, v in draws]
    elif scheme != "S(1)":
        raise ValueError(f"unknown sampling scheme {scheme!r}")
    return np.stack([along_path(path, s0, speed_profile(v0, v, env.accel, env.decel, horizon),
                                d, horizon) for d, v in ends])
