"""Observed actions: what a driver really did next, from the real track (DESIGN.md 9).

For a game at time t0 and one of its vehicles:

* the **observed trajectory** is the real track over the horizon resampled to the game's
  ``n_steps`` states (t relative to t0, x, y, yaw, v), so it is evaluated with the same
  utilities as the lattice's samples; ``None`` with ``past_data`` set when the horizon runs past
  the end of the track (such games are excluded from estimation);
* the **observed manoeuvre** follows DESIGN.md 9 over the next planning period (1 s):
  - *stationary*: speed below ``stationary_speed`` (0.1 m/s) at both ends;
  - *proceed* if the speed rises by more than ``proceed_rise`` (0.5 m/s) and ends above
    ``proceed_min_speed`` (0.5 m/s), otherwise *wait*;
  - waiting, by context: relevant pedestrian -> wait-for-pedestrian; stationary at red ->
    wait-on-red; lead present -> wait-for-lead-to-cross; on an entry lane and moving ->
    decelerate-to-stop; else wait-for-oncoming;
  - proceeding, by task and lead: turning -> follow-lead-into-intersection with a lead, else
    proceed-turn; straight -> follow-lead with a lead, else track-speed;
  - *aggressive* if |dv| over the period >= ``aggressive_dv`` (2 m/s), else normal.

  If that manoeuvre is not among the agent's available ones it is mapped to the closest
  available one (:data:`NEIGHBOURS`: the same kind in the other mode first, then the kinds
  listed for it, nearest first, each in the observed mode before the other) and flagged
  ``remapped``.

Note on the proceed rule: read literally, DESIGN.md 9 labels a vehicle cruising at constant
speed through the junction as "waiting" (its speed does not rise), which remapped most
straight-through labels on EP0 to manoeuvres they do not have.  So by default the cruise clause
is on: a vehicle that stays at or above ``ObservedConfig.cruise_speed`` (3 m/s, a brisk walk
is ~1.4 m/s) at both ends of the period without slowing by more than ``proceed_rise`` is
proceeding.  ``cruise_speed=inf`` restores DESIGN.md's literal rule.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import HorizonConfig
from .scene.tasks import Task
from .spec import Manoeuvre, ManoeuvreKind, Mode

__all__ = ["ObservedConfig", "ObservedError", "LabelContext", "ObservedAction", "NEIGHBOURS",
           "observed_trajectory", "classify", "observe", "closest_available"]

K = ManoeuvreKind


class ObservedError(ValueError):
    """A label cannot be computed (bad track arrays, game time outside the track)."""


@dataclass(frozen=True)
class ObservedConfig:
    """Thresholds of the labelling rules (DESIGN.md 9), SI units."""

    #: Below this speed [m/s] at both ends of the period a vehicle is stationary.
    stationary_speed: float = 0.1
    #: Proceeding needs a speed rise of more than this [m/s] over the period ...
    proceed_rise: float = 0.5
    #: ... and a final speed above this [m/s].
    proceed_min_speed: float = 0.5
    #: |dv| over the period [m/s] from which the manoeuvre is aggressive.
    aggressive_dv: float = 2.0
    #: Cruise clause [m/s] (see module docstring); inf disables it (DESIGN.md's literal rule).
    cruise_speed: float = 3.0
    #: Largest gap [s] between two track samples that is interpolated over; a longer gap
    #: inside the window makes the observation incomplete.
    max_gap_s: float = 0.5
    #: Slack [s] on the window ends (frame times are multiples of 0.1 s in float).
    time_tolerance_s: float = 1e-6

    def __post_init__(self) -> None:
        for name in ("stationary_speed", "proceed_rise", "proceed_min_speed", "aggressive_dv",
                     "max_gap_s", "time_tolerance_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"observed.{name} must be a number >= 0, got {value!r}")
        if not self.cruise_speed > 0:
            raise ValueError(f"observed.cruise_speed must be positive, got {self.cruise_speed}")


@dataclass(frozen=True)
class LabelContext:
    """The scene facts the rules need, filled by the game builder at game time.

    ``task``: the vehicle's task; ``has_lead``: a lead vehicle is present;
    ``pedestrian_relevant``: a relevant pedestrian (DESIGN.md 4); ``at_red``: its signal is
    red (or amber) for it; ``on_entry_lane``: on the approach lanelet before the junction;
    ``available``: the agent's manoeuvres A_{i,1} (empty: no remapping).
    """

    task: Task
    has_lead: bool = False
    pedestrian_relevant: bool = False
    at_red: bool = False
    on_entry_lane: bool = False
    available: tuple[Manoeuvre, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "task", Task(self.task))
        object.__setattr__(self, "available", tuple(self.available))


#: Closeness of manoeuvre kinds for remapping, nearest first (every other kind is listed, so a
#: remap always succeeds when anything is available): waits map to waits, proceeding kinds to
#: proceeding kinds, before crossing over.
NEIGHBOURS: dict[ManoeuvreKind, tuple[ManoeuvreKind, ...]] = {
    K.WAIT_FOR_ONCOMING: (K.WAIT_FOR_LEAD_TO_CROSS, K.WAIT_FOR_PEDESTRIAN, K.DECELERATE_TO_STOP,
                          K.WAIT_ON_RED, K.PROCEED_TURN, K.FOLLOW_LEAD_INTO_INTERSECTION,
                          K.FOLLOW_LEAD, K.TRACK_SPEED),
    K.WAIT_FOR_LEAD_TO_CROSS: (K.WAIT_FOR_ONCOMING, K.DECELERATE_TO_STOP, K.WAIT_FOR_PEDESTRIAN,
                               K.WAIT_ON_RED, K.FOLLOW_LEAD_INTO_INTERSECTION, K.FOLLOW_LEAD,
                               K.PROCEED_TURN, K.TRACK_SPEED),
    K.WAIT_FOR_PEDESTRIAN: (K.WAIT_FOR_ONCOMING, K.WAIT_FOR_LEAD_TO_CROSS, K.DECELERATE_TO_STOP,
                            K.WAIT_ON_RED, K.PROCEED_TURN, K.FOLLOW_LEAD_INTO_INTERSECTION,
                            K.FOLLOW_LEAD, K.TRACK_SPEED),
    K.WAIT_ON_RED: (K.DECELERATE_TO_STOP, K.WAIT_FOR_ONCOMING, K.WAIT_FOR_LEAD_TO_CROSS,
                    K.WAIT_FOR_PEDESTRIAN, K.FOLLOW_LEAD, K.TRACK_SPEED,
                    K.FOLLOW_LEAD_INTO_INTERSECTION, K.PROCEED_TURN),
    K.DECELERATE_TO_STOP: (K.WAIT_ON_RED, K.WAIT_FOR_ONCOMING, K.WAIT_FOR_LEAD_TO_CROSS,
                           K.WAIT_FOR_PEDESTRIAN, K.FOLLOW_LEAD, K.TRACK_SPEED,
                           K.FOLLOW_LEAD_INTO_INTERSECTION, K.PROCEED_TURN),
    K.PROCEED_TURN: (K.FOLLOW_LEAD_INTO_INTERSECTION, K.TRACK_SPEED, K.FOLLOW_LEAD,
                     K.WAIT_FOR_ONCOMING, K.WAIT_FOR_LEAD_TO_CROSS, K.WAIT_FOR_PEDESTRIAN,
                     K.DECELERATE_TO_STOP, K.WAIT_ON_RED),
    K.FOLLOW_LEAD_INTO_INTERSECTION: (K.PROCEED_TURN, K.FOLLOW_LEAD, K.TRACK_SPEED,
                                      K.WAIT_FOR_LEAD_TO_CROSS, K.WAIT_FOR_ONCOMING,
                                      K.WAIT_FOR_PEDESTRIAN, K.DECELERATE_TO_STOP,
                                      K.WAIT_ON_RED),
    K.TRACK_SPEED: (K.FOLLOW_LEAD, K.PROCEED_TURN, K.FOLLOW_LEAD_INTO_INTERSECTION,
                    K.DECELERATE_TO_STOP, K.WAIT_ON_RED, K.WAIT_FOR_ONCOMING,
                    K.WAIT_FOR_LEAD_TO_CROSS, K.WAIT_FOR_PEDESTRIAN),
    K.FOLLOW_LEAD: (K.TRACK_SPEED, K.FOLLOW_LEAD_INTO_INTERSECTION, K.PROCEED_TURN,
                    K.WAIT_FOR_LEAD_TO_CROSS, K.DECELERATE_TO_STOP, K.WAIT_ON_RED,
                    K.WAIT_FOR_ONCOMING, K.WAIT_FOR_PEDESTRIAN),
}


@dataclass(frozen=True)
class ObservedAction:
    """The observed action of one agent in one game.

    ``manoeuvre`` is the label among the available manoeuvres (``raw`` before remapping;
    both None when the period runs past the data); ``trajectory`` (n_steps, 5) or None;
    ``past_data`` is set when the horizon (or the period) runs past the end of the track;
    ``reason`` says why the observation is incomplete ("" when complete; a long gap in the
    track also makes it incomplete without ``past_data``).  ``v_start``/``v_end`` are the
    speeds at t0 and t0 + planning period.
    """

    manoeuvre: Manoeuvre | None
    raw: Manoeuvre | None
    remapped: bool
    trajectory: np.ndarray | None
    past_data: bool
    reason: str
    proceeding: bool
    stationary: bool
    v_start: float
    v_end: float

    @property
    def complete(self) -> bool:
        """True when both the label and the 5 s trajectory exist (usable for estimation)."""
        return self.manoeuvre is not None and self.trajectory is not None


def _arrays(track) -> tuple[np.ndarray, ...]:
    who = f"track {getattr(track, 'agent_id', '?')}"
    try:
        arrays = [np.asarray(getattr(track, k), dtype=float) for k in ("t", "x", "y", "yaw", "v")]
    except (AttributeError, TypeError, ValueError) as exc:
        raise ObservedError(f"{who}: needs numeric arrays t, x, y, yaw, v ({exc})") from exc
    n = len(arrays[0])
    for name, arr in zip(("t", "x", "y", "yaw", "v"), arrays):
        if arr.shape != (n,):
            raise ObservedError(f"{who}: field {name} has shape {arr.shape}, expected ({n},)")
        if not np.all(np.isfinite(arr)):
            raise ObservedError(f"{who}: field {name} has a non-finite value at index "
                                f"{int(np.argmax(~np.isfinite(arr)))}")
    if n == 0:
        raise ObservedError(f"{who}: empty track")
    if n > 1 and np.any(np.diff(arrays[0]) <= 0):
        raise ObservedError(f"{who}: field t is not strictly increasing (index "
                            f"{int(np.argmax(np.diff(arrays[0]) <= 0)) + 1})")
    return tuple(arrays)


def _window(t: np.ndarray, t0: float, span: float, config: ObservedConfig,
            who: str) -> tuple[str, bool]:
    """("", False) if [t0, t0 + span] is covered by the track without long gaps, else (why
    not, whether it runs past the end of the track)."""
    tol = config.time_tolerance_s
    if t0 < t[0] - tol or t0 > t[-1] + tol:
        raise ObservedError(f"{who}: game time {t0:.3f} s is outside the track "
                            f"[{t[0]:.3f}, {t[-1]:.3f}] s")
    if t0 + span > t[-1] + tol:
        return f"window ends at {t0 + span:.3f} s, track ends at {t[-1]:.3f} s", True
    inside = (t >= t0 - tol) & (t <= t0 + span + tol)
    idx = np.flatnonzero(inside)
    lo = max(int(idx[0]) - 1, 0) if len(idx) else int(np.searchsorted(t, t0)) - 1
    hi = min(int(idx[-1]) + 1, len(t) - 1) if len(idx) else lo + 1
    gaps = np.diff(t[max(lo, 0):hi + 1])
    if len(gaps) and gaps.max() > config.max_gap_s + tol:
        return f"gap of {gaps.max():.2f} s in the track inside the window", False
    return "", False


def observed_trajectory(track, t0: float, horizon: HorizonConfig = HorizonConfig(),
                        config: ObservedConfig = ObservedConfig()) -> tuple[np.ndarray | None, str]:
    """The real track over [t0, t0 + horizon] as an (n_steps, 5) trajectory (t relative to
    t0; x, y, v interpolated linearly, yaw on the unwrapped angle), or (None, reason) when the
    horizon runs past the data or crosses a long gap."""
    t, x, y, yaw, v = _arrays(track)
    who = f"track {getattr(track, 'agent_id', '?')}"
    reason, _ = _window(t, t0, horizon.horizon, config, who)
    if reason:
        return None, reason
    rel = np.arange(horizon.n_steps) * horizon.dt
    times = t0 + rel
    cols = [np.interp(times, t, c) for c in (x, y, np.unwrap(yaw), v)]
    cols[2] = (cols[2] + np.pi) % (2 * np.pi) - np.pi
    return np.column_stack([rel] + cols), ""


def classify(v_start: float, v_end: float, context: LabelContext,
             config: ObservedConfig = ObservedConfig()) -> tuple[Manoeuvre, bool, bool]:
    """(manoeuvre, proceeding, stationary) by DESIGN.md 9's rules, before remapping."""
    stationary = v_start < config.stationary_speed and v_end < config.stationary_speed
    rise = v_end - v_start
    proceeding = rise > config.proceed_rise and v_end > config.proceed_min_speed
    if (not proceeding and v_start >= config.cruise_speed and v_end >= config.cruise_speed
            and rise >= -config.proceed_rise):
        proceeding = True
    turning = context.task in (Task.LEFT_TURN, Task.RIGHT_TURN)
    if proceeding:
        if turning:
            kind = K.FOLLOW_LEAD_INTO_INTERSECTION if context.has_lead else K.PROCEED_TURN
        else:
            kind = K.FOLLOW_LEAD if context.has_lead else K.TRACK_SPEED
    elif context.pedestrian_relevant:
        kind = K.WAIT_FOR_PEDESTRIAN
    elif stationary and context.at_red:
        kind = K.WAIT_ON_RED
    elif context.has_lead:
        kind = K.WAIT_FOR_LEAD_TO_CROSS
    elif context.on_entry_lane and not stationary:
        kind = K.DECELERATE_TO_STOP
    else:
        kind = K.WAIT_FOR_ONCOMING
    mode = Mode.AGGRESSIVE if abs(rise) >= config.aggressive_dv else Mode.NORMAL
    return Manoeuvre(kind, mode), proceeding, stationary


def closest_available(manoeuvre: Manoeuvre, available) -> Manoeuvre:
    """The available manoeuvre closest to ``manoeuvre`` (:data:`NEIGHBOURS` order: the kind
    itself, then its neighbours; each in the same mode first, then the other)."""
    available = tuple(available)
    if not available:
        raise ValueError("no available manoeuvres to map the observed one onto")
    other = Mode.NORMAL if manoeuvre.mode is Mode.AGGRESSIVE else Mode.AGGRESSIVE
    for kind in (manoeuvre.kind,) + NEIGHBOURS[manoeuvre.kind]:
        for mode in (manoeuvre.mode, other):
            if Manoeuvre(kind, mode) in available:
                return Manoeuvre(kind, mode)
    raise ValueError(f"none of {[str(m) for m in available]} is a known manoeuvre")


def observe(track, t0: float, context: LabelContext,
            horizon: HorizonConfig = HorizonConfig(),
            config: ObservedConfig = ObservedConfig()) -> ObservedAction:
    """The observed action of ``track`` (arrays t, x, y, yaw, v) in the game at ``t0``."""
    t, _, _, _, v = _arrays(track)
    who = f"track {getattr(track, 'agent_id', '?')}"
    period_reason, period_past = _window(t, t0, horizon.planning_period, config, who)
    v_start = float(np.interp(t0, t, v))
    if period_reason:
        return ObservedAction(None, None, False, None, period_past, period_reason, False, False,
                              v_start, math.nan)
    horizon_reason, horizon_past = _window(t, t0, horizon.horizon, config, who)
    trajectory, _ = observed_trajectory(track, t0, horizon, config)
    v_end = float(np.interp(t0 + horizon.planning_period, t, v))
    raw, proceeding, stationary = classify(v_start, v_end, context, config)
    label = closest_available(raw, context.available) if context.available else raw
    return ObservedAction(label, raw, label != raw, trajectory, horizon_past, horizon_reason,
                          proceeding, stationary, v_start, v_end)
