"""Observed actions: what a driver really did next, from the real track (DESIGN.md 9).

For a game at time t0 and one of its vehicles the labeller reads only what a recording has
(the track, and the scene facts of :class:`LabelContext` computed from map, tracks and signals
at game time) -- never simulator internals:

* the **observed trajectory** is the real track over the horizon resampled to the game's
  ``n_steps`` states (t relative to t0, x, y, yaw, v), so it is evaluated with the same
  utilities as the lattice's samples; ``None`` with ``past_data`` set when the horizon runs past
  the end of the track (such games are excluded from estimation);
* the **observed manoeuvre**, by ``LabelsConfig.method``:

  ``nearest`` (default, DESIGN.md 9).  The paper's table ``tab:l1_manvs`` defines every
  manoeuvre by the trajectories it generates (every waiting kind "generates a trajectory with
  terminal velocity of zero"), so the label is the available manoeuvre kind whose own lattice
  trajectories in the game (every sample the builder made for the agent, all schemes: the
  S(1) prototypes and the S(1+B)/S(1+G) samples) come closest to the real track:

  - distance of one trajectory k: D_k = sqrt(mean over the horizon's steps of
    ((s_k - s_o) / position_scale_m)^2 + ((v_k - v_o) / speed_scale_mps)^2), where s is the
    along-path position (distance travelled from t0: cumulative length of the x, y polyline)
    and v the speed, o the observed track.  Normalisation: ``speed_scale_mps`` = 1 m/s and
    ``position_scale_m`` = 2.5 m, the mean position gap that a constant 1 m/s speed offset
    builds up over the 5 s horizon, so such an offset weighs the same in both terms; D is
    dimensionless.  A kind's distance is the smallest D_k over its trajectories (both modes);
  - a waiting kind (:data:`WAITING`, terminal velocity 0) is a candidate only if the track
    may execute a wait (:func:`executes_wait`: it comes to rest within the horizon, speed at
    most ``wait_max_speed`` = 0.5 m/s, and is not at rest at t0 only to move off within the
    planning period).  A track at rest through the whole planning period waits: only the
    waiting kinds are candidates when there are any (the part of a plan executed before
    re-planning; the game has no "wait, then go" trajectory).  A moving track whose agent has
    only waiting kinds left is not labelled (``reason`` says so);
  - following or free: when both the lead kinds (follow-lead, follow-lead-into-intersection:
    the lead's speed) and the free kinds (track-speed, proceed-turn) are candidates, the gap
    to the lead at game time decides between them (:func:`follows_lead`: median time gap over
    the horizon at most ``follow_time_gap_s`` = 3 s, the HCM follower headway), since the two
    target speeds can be close enough for the trajectories not to tell;
  - kinds within ``tie_tolerance`` of the best are ties, broken first by terminal velocity
    (a waiting kind before a proceeding one: the track rests) and then by
    :func:`~hiergame_planner.scene.rules.priority` of the agent's predicates -- the same order
    that gives R_i(X_i);
  - mode: aggressive if the peak |a| over the planning period (differences of consecutive
    track samples) is at least ``aggressive_accel`` (2 m/s^2, the table's aggressive
    threshold), else normal; when that mode of the kind is not available, the other one.

  Over an agent whose track ends inside the horizon (not the subject: its game is excluded)
  the distance and the stop test use the covered part of the horizon.

  ``speed-rule`` (the old 1 s rule, kept only for comparison; :func:`classify`):
  - *stationary*: speed below ``stationary_speed`` (0.1 m/s) at both ends of the period;
  - *proceed* if the speed rises by more than ``proceed_rise`` (0.5 m/s) and ends above
    ``proceed_min_speed`` (0.5 m/s), or the cruise clause holds, otherwise *wait*;
  - waiting, by context: relevant pedestrian -> wait-for-pedestrian; stationary at red ->
    wait-on-red; lead present -> wait-for-lead-to-cross; on an entry lane and moving ->
    decelerate-to-stop; else wait-for-oncoming;
  - proceeding, by task and lead: turning -> follow-lead-into-intersection with a lead, else
    proceed-turn; straight -> follow-lead with a lead, else track-speed;
  - *aggressive* if |dv| over the period >= ``aggressive_dv`` (2 m/s), else normal;
  - a manoeuvre that is not among the agent's available ones is mapped to the closest
    available one (:data:`NEIGHBOURS`) and flagged ``remapped``.

  Cruise clause: read literally, the 1 s rule labels a vehicle cruising at constant speed as
  "waiting" (its speed does not rise); a vehicle at or above ``cruise_speed`` (3 m/s) at both
  ends of the period that does not slow by more than ``proceed_rise`` is proceeding
  (``cruise_speed=inf`` restores the literal rule).

Both labels are kept (``ObservedAction.nearest`` and ``.speed_rule``); ``manoeuvre`` is the one
of the configured method, the one estimation uses.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from collections import Counter
from typing import Iterable, Mapping, Sequence

import numpy as np

from .config import HorizonConfig
from .scene.rules import priority
from .scene.tasks import Task
from .spec import T, V, X, Y, Manoeuvre, ManoeuvreKind, Mode

__all__ = ["LabelsConfig", "LABEL_METHODS", "WAITING", "ObservedError", "LabelContext",
           "ObservedAction", "NEIGHBOURS", "observed_trajectory", "classify", "observe",
           "closest_available", "nearest", "trajectory_distances", "agent_samples",
           "compare_labels", "rest_index", "executes_wait", "follows_lead", "LEAD_KINDS",
           "FREE_KINDS"]

K = ManoeuvreKind


class ObservedError(ValueError):
    """A label cannot be computed (bad track arrays, game time outside the track)."""


#: The labelling methods (``LabelsConfig.method``).
LABEL_METHODS = ("nearest", "speed-rule")

#: The waiting kinds: terminal velocity zero in the paper's table ``tab:l1_manvs``.
WAITING = frozenset({K.WAIT_FOR_ONCOMING, K.DECELERATE_TO_STOP, K.WAIT_FOR_LEAD_TO_CROSS,
                     K.WAIT_ON_RED, K.WAIT_FOR_PEDESTRIAN})


@dataclass(frozen=True)
class LabelsConfig:
    """The observed-action labeller (DESIGN.md 9; module docstring), SI units.

    Config section ``labels``.  ``method`` picks the label estimation uses; the other one is
    computed too (speed-rule always, nearest when the agent's trajectories are given).
    """

    #: "nearest" (default: the available manoeuvre with the closest lattice trajectories) or
    #: "speed-rule" (the old 1 s speed-change rule, for comparison).
    method: str = "nearest"
    #: nearest: position gap [m] that counts as one unit of distance (see module docstring).
    position_scale_m: float = 2.5
    #: nearest: speed gap [m/s] that counts as one unit of distance.
    speed_scale_mps: float = 1.0
    #: The one speed [m/s] at or below which a vehicle is at rest for "executes a waiting
    #: manoeuvre over the horizon" (:func:`rest_index`; the labeller and the simulator ground
    #: truth both use it): the table's terminal velocity zero, with room for track noise.
    wait_max_speed: float = 0.5
    #: nearest: kinds whose distance is within this of the best are ties (broken by priority).
    tie_tolerance: float = 0.05
    #: nearest: peak |a| [m/s^2] over the planning period from which the mode is aggressive.
    aggressive_accel: float = 2.0
    #: nearest: a vehicle follows its lead (the lead kinds, not the free ones, see
    #: :func:`follows_lead`) when its median time gap to the lead over the horizon is at most
    #: this [s]: the follower headway of the Highway Capacity Manual (HCM 2010, two-lane
    #: highways, 3 s; HCM 6 uses 2.5 s).
    follow_time_gap_s: float = 3.0
    #: speed-rule: below this speed [m/s] at both ends of the period a vehicle is stationary.
    stationary_speed: float = 0.1
    #: speed-rule: proceeding needs a speed rise of more than this [m/s] over the period ...
    proceed_rise: float = 0.5
    #: speed-rule: ... and a final speed above this [m/s].
    proceed_min_speed: float = 0.5
    #: speed-rule: |dv| over the period [m/s] from which the manoeuvre is aggressive.
    aggressive_dv: float = 2.0
    #: speed-rule: cruise clause [m/s] (module docstring); inf disables it.
    cruise_speed: float = 3.0
    #: Largest gap [s] between two track samples that is interpolated over; a longer gap
    #: inside the window makes the observation incomplete.
    max_gap_s: float = 0.5
    #: Slack [s] on the window ends (frame times are multiples of 0.1 s in float).
    time_tolerance_s: float = 1e-6

    def __post_init__(self) -> None:
        if self.method not in LABEL_METHODS:
            raise ValueError(f"labels.method must be one of {LABEL_METHODS}, got "
                             f"{self.method!r}")
        for name in ("stationary_speed", "proceed_rise", "proceed_min_speed", "aggressive_dv",
                     "max_gap_s", "time_tolerance_s", "wait_max_speed", "tie_tolerance",
                     "aggressive_accel", "follow_time_gap_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"labels.{name} must be a number >= 0, got {value!r}")
        for name in ("cruise_speed", "position_scale_m", "speed_scale_mps"):
            if not getattr(self, name) > 0:
                raise ValueError(f"labels.{name} must be positive, got {getattr(self, name)}")


def rest_index(speeds: Sequence[float] | np.ndarray,
               config: LabelsConfig = LabelsConfig()) -> int | None:
    """The one definition of "executes a waiting manoeuvre over [t0, t0 + horizon]" (issue 10).

    Every waiting manoeuvre of the paper's table ``tab:l1_manvs`` "generates a trajectory with
    terminal velocity of zero" within the horizon, so a vehicle executes one exactly when its
    speed over the horizon (``speeds``, t0 first) comes to rest: at most
    ``config.wait_max_speed``.  Returns the index of the first such speed, None when the
    vehicle does not come to rest in the horizon (it proceeds, however hard it brakes: its
    rest, if any, falls past the horizon).  The labeller applies it to the observed track, the
    simulator's truth mapping (which this module never reads) to the simulator's exact speed.
    """
    v = np.asarray(speeds, dtype=float)
    if v.ndim != 1 or not len(v):
        raise ObservedError(f"rest_index needs a non-empty 1-d speed sequence, got shape "
                            f"{v.shape}")
    hits = np.flatnonzero(v <= config.wait_max_speed)
    return int(hits[0]) if len(hits) else None


def executes_wait(times: Sequence[float] | np.ndarray, speeds: Sequence[float] | np.ndarray,
                  period: float, config: LabelsConfig = LabelsConfig()) -> bool | None:
    """Whether a vehicle executes a waiting manoeuvre at t0, from its speeds over the horizon
    (``times`` relative to t0, t0 first): the one verdict of the labeller and the simulator's
    truth mapping (issue 10).

    * False -- it proceeds: it never comes to rest within the horizon (:func:`rest_index`), or
      it is at rest at t0 but on its way within the planning period [t0, t0 + ``period``];
    * True -- it waits: at rest at t0 and through the whole planning period;
    * None -- either: it is moving at t0 and comes to rest later within the horizon.

    The planning period decides for a vehicle at rest at t0 because it is the part of the plan
    a driver executes before planning again (paper, related work: in a moving horizon "only a
    part of the planned action is executed before re-planning"): one that waits through it
    chose to wait at t0 even if it moves off later in the horizon (the game has no "wait, then
    go" trajectory), and one that moves off within it chose to go.
    """
    t, v = np.asarray(times, dtype=float), np.asarray(speeds, dtype=float)
    if t.shape != v.shape:
        raise ObservedError(f"executes_wait needs one time per speed, got {t.shape} and "
                            f"{v.shape}")
    rest = rest_index(v, config)
    if rest is None:
        return False
    if rest > 0:
        return None
    return bool(np.all(v[t <= period + 1e-9] <= config.wait_max_speed))


#: The kinds that follow a lead and those that drive free, told apart by :func:`follows_lead`.
LEAD_KINDS = frozenset({K.FOLLOW_LEAD, K.FOLLOW_LEAD_INTO_INTERSECTION})
FREE_KINDS = frozenset({K.TRACK_SPEED, K.PROCEED_TURN})


def follows_lead(observed: np.ndarray, own_length: float, lead_track, t0: float,
                 config: LabelsConfig = LabelsConfig()) -> bool | None:
    """Whether the vehicle whose states over the horizon are ``observed`` follows its lead
    (``lead_track``, the lead at game time t0): the median time gap -- bumper gap (centre
    distance less the two half lengths) over the own speed, at least ``wait_max_speed`` --
    over the observed steps that the lead's track covers is at most ``follow_time_gap_s``.

    The table's follow-lead kinds are the lead's speed and the free kinds the speed limit or
    curve speed; when the two are close their trajectories cannot tell a follower from a free
    driver, the gap to the lead can (issue 10).  None when there is no lead or its track covers
    none of the steps.
    """
    if lead_track is None:
        return None
    t, x, y, _, _ = _arrays(lead_track)
    times = t0 + observed[:, T]
    tol = config.time_tolerance_s
    inside = (times >= t[0] - tol) & (times <= t[-1] + tol)
    if not inside.any():
        return None
    lx, ly = np.interp(times[inside], t, x), np.interp(times[inside], t, y)
    gap = np.hypot(observed[inside, X] - lx, observed[inside, Y] - ly) \
        - (own_length + float(lead_track.length)) / 2.0
    gaps = np.maximum(gap, 0.0) / np.maximum(observed[inside, V], config.wait_max_speed)
    return bool(np.median(gaps) <= config.follow_time_gap_s)


@dataclass(frozen=True)
class LabelContext:
    """The scene facts the rules need, filled by the game builder at game time.

    ``task``: the vehicle's task; ``has_lead``: a lead vehicle is present;
    ``pedestrian_relevant``: a relevant pedestrian (DESIGN.md 4); ``at_red``: its signal is
    red (or amber) for it; ``on_entry_lane``: on the approach lanelet before the junction;
    ``available``: the agent's manoeuvres A_{i,1} (empty: no remapping); ``predicates``: the
    agent's true predicates X_i (:class:`~hiergame_planner.scene.rules.Pred` values, sorted),
    whose :func:`~hiergame_planner.scene.rules.priority` breaks the nearest method's ties;
    ``lead_id``: the lead vehicle at game time (None without one).
    """

    task: Task
    has_lead: bool = False
    pedestrian_relevant: bool = False
    at_red: bool = False
    on_entry_lane: bool = False
    available: tuple[Manoeuvre, ...] = ()
    predicates: tuple[str, ...] = ()
    #: the lead vehicle's id at game time (None: no lead), whose track tells following from
    #: free driving (:func:`follows_lead`)
    lead_id: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "task", Task(self.task))
        object.__setattr__(self, "available", tuple(self.available))
        names = sorted({str(getattr(p, "value", p)) for p in self.predicates})
        object.__setattr__(self, "predicates", tuple(names))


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

    ``manoeuvre`` is the label of the configured ``method`` among the available manoeuvres
    (``raw`` before remapping; both None when the period runs past the data or no manoeuvre
    fits); ``trajectory`` (n_steps, 5) or None; ``past_data`` is set when the horizon (or the
    period) runs past the end of the track; ``reason`` says why the observation is incomplete
    ("" when complete; a long gap in the track also makes it incomplete without
    ``past_data``).  ``v_start``/``v_end`` are the speeds at t0 and t0 + planning period.
    Both methods' labels are kept: ``nearest`` (None without the agent's trajectories) and
    ``speed_rule``; ``distance`` is the nearest label's distance, ``min_speed`` the minimum
    speed over the (covered) horizon and ``peak_accel`` the peak |a| over the period.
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
    method: str = "speed-rule"
    nearest: Manoeuvre | None = None
    speed_rule: Manoeuvre | None = None
    distance: float = math.nan
    min_speed: float = math.nan
    peak_accel: float = math.nan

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


def _window(t: np.ndarray, t0: float, span: float, config: LabelsConfig,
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


def _resample(track, times: np.ndarray, t0: float) -> np.ndarray:
    """The track at ``times`` as (len(times), 5) states (t relative to t0; x, y, v linear,
    yaw on the unwrapped angle)."""
    t, x, y, yaw, v = _arrays(track)
    cols = [np.interp(times, t, c) for c in (x, y, np.unwrap(yaw), v)]
    cols[2] = (cols[2] + np.pi) % (2 * np.pi) - np.pi
    return np.column_stack([times - t0] + cols)


def observed_trajectory(track, t0: float, horizon: HorizonConfig = HorizonConfig(),
                        config: LabelsConfig = LabelsConfig()) -> tuple[np.ndarray | None, str]:
    """The real track over [t0, t0 + horizon] as an (n_steps, 5) trajectory (t relative to
    t0; x, y, v interpolated linearly, yaw on the unwrapped angle), or (None, reason) when the
    horizon runs past the data or crosses a long gap."""
    t = _arrays(track)[0]
    who = f"track {getattr(track, 'agent_id', '?')}"
    reason, _ = _window(t, t0, horizon.horizon, config, who)
    if reason:
        return None, reason
    rel = np.arange(horizon.n_steps) * horizon.dt
    out = _resample(track, t0 + rel, t0)
    out[:, 0] = rel
    return out, ""


def _covered(track, t0: float, horizon: HorizonConfig, config: LabelsConfig) -> np.ndarray:
    """The horizon's states up to where the track ends or first has a long gap (the whole
    horizon for a complete observation; at least the planning period, checked before)."""
    t = _arrays(track)[0]
    tol = config.time_tolerance_s
    after = np.flatnonzero(t >= t0 - tol)
    gaps = np.flatnonzero(np.diff(t[after[0]:]) > config.max_gap_s + tol) if len(after) else []
    end = t[after[0] + gaps[0]] if len(gaps) else t[-1]
    rel = np.arange(horizon.n_steps) * horizon.dt
    rel = rel[t0 + rel <= max(end, t0) + tol]
    out = _resample(track, t0 + rel, t0)
    out[:, 0] = rel
    return out


def _peak_accel(t: np.ndarray, v: np.ndarray, t0: float, period: float,
                config: LabelsConfig) -> float:
    """Peak |a| [m/s^2] over [t0, t0 + period]: differences of consecutive track samples in
    the window (the mean over the period when fewer than two samples lie in it)."""
    tol = config.time_tolerance_s
    idx = np.flatnonzero((t >= t0 - tol) & (t <= t0 + period + tol))
    if len(idx) < 2:
        ends = np.interp([t0, t0 + period], t, v)
        return float(abs(ends[1] - ends[0]) / period)
    return float(np.max(np.abs(np.diff(v[idx]) / np.diff(t[idx]))))


def classify(v_start: float, v_end: float, context: LabelContext,
             config: LabelsConfig = LabelsConfig()) -> tuple[Manoeuvre, bool, bool]:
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
            config: LabelsConfig = LabelsConfig(),
            samples: Sequence[np.ndarray] | None = None, lead=None) -> ObservedAction:
    """The observed action of ``track`` (arrays t, x, y, yaw, v) in the game at ``t0``.

    ``samples[k]`` are the agent's own lattice trajectories of ``context.available[k]``
    (shape (n, n_steps, 5), every scheme: :func:`agent_samples`); the nearest method needs
    them, the speed-rule method does not.  ``lead`` is the track of ``context.lead_id`` (with
    a ``length``; None: no lead), which :func:`follows_lead` reads.
    """
    t, _, _, _, v = _arrays(track)
    who = f"track {getattr(track, 'agent_id', '?')}"
    period_reason, period_past = _window(t, t0, horizon.planning_period, config, who)
    v_start = float(np.interp(t0, t, v))
    if period_reason:
        return ObservedAction(None, None, False, None, period_past, period_reason, False, False,
                              v_start, math.nan, config.method)
    horizon_reason, horizon_past = _window(t, t0, horizon.horizon, config, who)
    v_end = float(np.interp(t0 + horizon.planning_period, t, v))
    raw, proceeding, stationary = classify(v_start, v_end, context, config)
    rule_label = closest_available(raw, context.available) if context.available else raw
    observed = _covered(track, t0, horizon, config)
    # a complete window is covered whole: the covered states are the observed trajectory
    trajectory = None if horizon_reason else observed
    peak = _peak_accel(t, v, t0, horizon.planning_period, config)
    following = None if lead is None else follows_lead(
        observed, float(track.length), lead, t0, config)
    near = nearest(observed, context, samples, peak, config, horizon.planning_period,
                   following) if samples is not None else None
    extra = dict(method=config.method, speed_rule=rule_label,
                 min_speed=float(observed[:, V].min()), peak_accel=peak)
    if near is not None:
        extra.update(nearest=near.manoeuvre, distance=near.distance)
    if config.method == "speed-rule":
        return ObservedAction(rule_label, raw, rule_label != raw, trajectory, horizon_past,
                              horizon_reason, proceeding, stationary, v_start, v_end, **extra)
    if near is None:
        raise ObservedError(f"{who}: the nearest labeller needs the agent's lattice "
                            f"trajectories (samples)")
    reason = horizon_reason or near.reason
    return ObservedAction(near.manoeuvre, near.raw, near.manoeuvre != near.raw, trajectory,
                          horizon_past, reason, proceeding, stationary, v_start, v_end, **extra)


@dataclass(frozen=True)
class NearestLabel:
    """The nearest method's verdict: ``manoeuvre`` (available; None when nothing fits, with
    ``reason``), ``raw`` (the kind in the mode the peak |a| gives), its ``distance`` and every
    available kind's distance (``distances``, value order of ``context.available``)."""

    manoeuvre: Manoeuvre | None
    raw: Manoeuvre | None
    distance: float
    distances: dict
    may_wait: bool
    reason: str = ""


def agent_samples(per_scheme: Iterable[Sequence[np.ndarray]]) -> tuple[np.ndarray, ...]:
    """Per manoeuvre, the agent's trajectories of every scheme stacked ((n, n_steps, 5) each):
    ``per_scheme`` yields one tuple per scheme, one array per manoeuvre (``AgentSpec``'s
    ``trajectories``; the builder's own per-scheme tuples are the same arrays)."""
    schemes = [tuple(np.asarray(a, dtype=float) for a in trajs) for trajs in per_scheme]
    if not schemes:
        raise ObservedError("no trajectories to label with")
    if len({len(s) for s in schemes}) != 1:
        raise ObservedError(f"schemes have {[len(s) for s in schemes]} manoeuvres: they must "
                            "have the same")
    return tuple(np.concatenate(arrays, axis=0) for arrays in zip(*schemes))


def _along(states: np.ndarray) -> np.ndarray:
    """Distance travelled from the first state (cumulative x, y polyline length), per step."""
    steps = np.hypot(np.diff(states[..., X], axis=-1), np.diff(states[..., Y], axis=-1))
    zero = np.zeros(states.shape[:-2] + (1,))
    return np.concatenate([zero, np.cumsum(steps, axis=-1)], axis=-1)


def trajectory_distances(observed: np.ndarray, trajectories: np.ndarray,
                         config: LabelsConfig = LabelsConfig()) -> np.ndarray:
    """D_k of every trajectory (module docstring) against the observed states, over the
    observed steps (the first ``len(observed)`` states of each trajectory)."""
    trajs = np.asarray(trajectories, dtype=float)
    m = len(observed)
    if trajs.ndim != 3 or trajs.shape[1] < m or trajs.shape[2] != 5:
        raise ObservedError(f"trajectories of shape {trajs.shape} cannot be compared with "
                            f"{m} observed states")
    trajs = trajs[:, :m]
    ds = (_along(trajs) - _along(observed)[None]) / config.position_scale_m
    dv = (trajs[..., V] - observed[None, :, V]) / config.speed_scale_mps
    return np.sqrt(np.mean(ds ** 2 + dv ** 2, axis=1))


def nearest(observed: np.ndarray, context: LabelContext, samples: Sequence[np.ndarray],
            peak_accel: float, config: LabelsConfig = LabelsConfig(),
            period: float = 1.0, following: bool | None = None) -> NearestLabel:
    """The nearest method (module docstring) on the observed states and the agent's samples
    (``samples[k]``: the trajectories of ``context.available[k]``); ``period`` is the planning
    period [s] of :func:`executes_wait`, ``following`` the verdict of :func:`follows_lead`
    (None: no lead to tell)."""
    available = context.available
    if len(samples) != len(available) or not available:
        raise ObservedError(f"{len(samples)} trajectory sets for {len(available)} available "
                            "manoeuvres (need one per manoeuvre, at least one)")
    distances: dict[ManoeuvreKind, float] = {}
    every = trajectory_distances(observed, np.concatenate(samples), config)  # row by row
    for man, d in zip(available, np.split(every, np.cumsum([len(t) for t in samples])[:-1])):
        distances[man.kind] = min(float(d.min()), distances.get(man.kind, math.inf))
    min_speed = float(observed[:, V].min())
    waits = executes_wait(observed[:, 0], observed[:, V], period, config)
    may_wait = waits is not False
    candidates = {k: d for k, d in distances.items() if may_wait or k not in WAITING}
    if waits and any(k in WAITING for k in candidates):
        candidates = {k: d for k, d in candidates.items() if k in WAITING}
    if following is not None:
        other = FREE_KINDS if following else LEAD_KINDS
        if candidates.keys() & (LEAD_KINDS | FREE_KINDS) - other and candidates.keys() & other:
            candidates = {k: d for k, d in candidates.items() if k not in other}
    if not candidates:
        what = "moving track" if rest_index(observed[:, V], config) is None else \
            "track moving off within the planning period"
        return NearestLabel(None, None, math.nan, distances, may_wait,
                            f"{what} (minimum speed {min_speed:.2f} m/s) but only waiting "
                            f"manoeuvres available")
    best = min(candidates.values())
    order = priority(context.predicates)
    kind = min((k for k, d in candidates.items() if d <= best + config.tie_tolerance),
               key=lambda k: (k not in WAITING, order.index(k)))
    mode = Mode.AGGRESSIVE if peak_accel >= config.aggressive_accel else Mode.NORMAL
    raw = Manoeuvre(kind, mode)
    other = Manoeuvre(kind, Mode.NORMAL if mode is Mode.AGGRESSIVE else Mode.AGGRESSIVE)
    label = raw if raw in available else other
    return NearestLabel(label, raw, candidates[kind], distances, may_wait)


def _kind(label) -> str:
    return (label if isinstance(label, Manoeuvre) else Manoeuvre.parse(str(label))).kind.value


def compare_labels(pairs: Iterable[tuple] | Mapping[tuple, int]) -> dict:
    """Both methods' labels side by side: ``pairs`` of (configured method's label, speed-rule label)
    (Manoeuvre or its string; pairs with a missing label are skipped), or a mapping (e.g. a
    ``Counter``) from such a pair to how often it occurs.  Returns the two distributions by
    kind, the fraction of equal labels (manoeuvre, and kind only) and, per kind of the method's
    label, the fraction whose speed-rule label has the same kind."""
    counted = pairs.items() if isinstance(pairs, Mapping) else ((p, 1) for p in pairs)
    label, rule, same = Counter(), Counter(), Counter()
    n = equal = 0
    for (a, b), w in counted:
        if a in (None, "") or b in (None, ""):
            continue
        ka, kb = _kind(a), _kind(b)
        label[ka] += w
        rule[kb] += w
        same[ka] += w * int(ka == kb)
        n += w
        equal += w * int(str(a) == str(b))
    return {"n": n, "label": dict(sorted(label.items())),
            "speed_rule": dict(sorted(rule.items())),
            "fraction_equal": round(equal / n, 4) if n else None,
            "fraction_equal_kind": round(sum(same.values()) / n, 4) if n else None,
            "by_kind": {k: round(same[k] / label[k], 4) for k in sorted(label)}}
