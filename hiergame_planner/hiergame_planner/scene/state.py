"""Per-agent situation at a planning step: segment, state factors X_i and rule predicates.

DESIGN.md 4 ("Segments", "State factors X") and 5 (the predicates of the rule table):

* :class:`TrackScene` precomputes, once per vehicle track, its map match (route, per-point
  lanelet and arc length), the position along the route, the junction passage ahead, the
  stop line of that passage's approach, and whether / when the vehicle came to a stop there
  (all-way stop: "stop at the line first, then first-come-first-served").  All per-point
  quantities are numpy arrays, so a planning step only indexes them.
* :meth:`TrackScene.situation` gives the :class:`Situation` of the vehicle at one frame:
  segment, route ahead, junction, stop line, signal, speed limit.
* :func:`state_factors` bins a situation into the five state factors SEGMENT, NEXT_CHANGE,
  SPEED, PEDESTRIAN, RELEV_VEHICLE (the regressors of the lambda GLM, DESIGN.md 10).
* :func:`agent_predicates` gives the set of true :class:`~.rules.Pred` of a situation (the
  relevance layer supplies lead, conflicting vehicles and pedestrians).
"""
from __future__ import annotations

import enum
import math
import re
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from hiergame_data.dataset import AgentState, Track
from hiergame_data.signals import SignalTimeline

from .lanelet_map import IntersectionMap
from .matching import MatchConfig, MatchResult, match_track
from .rules import Pred
from .tasks import Task, Turn

__all__ = ["Segment", "NextChange", "SpeedLevel", "RelevVehicle", "StateFactors", "StateConfig",
           "Situation", "TrackScene", "SceneError", "speed_level", "next_change_level",
           "relev_level", "state_factors", "agent_predicates", "speed_limits", "signal_stop"]


class SceneError(ValueError):
    """Bad scene input (names the track and the field)."""


class Segment(enum.Enum):
    """State factor SEGMENT (DESIGN.md 4)."""

    PREP_LEFT = "prep-left-turn"
    PREP_RIGHT = "prep-right-turn"
    EXEC_LEFT = "exec-left-turn"
    EXEC_RIGHT = "exec-right-turn"
    OTHER = "OTHER LANES"

    @property
    def turning(self) -> bool:
        """A prep or exec segment of a turn (the segments of subject vehicles)."""
        return self is not Segment.OTHER

    @property
    def executing(self) -> bool:
        return self in (Segment.EXEC_LEFT, Segment.EXEC_RIGHT)


class NextChange(enum.Enum):
    """State factor NEXT_CHANGE: time to the next signal change and the colour it changes to."""

    LT10_G = "<10-G"
    LT10_YR = "<10-Y/R"
    GE10_G = ">=10-G"
    GE10_YR = ">=10-Y/R"
    NA = "NA"


class SpeedLevel(enum.Enum):
    """State factor SPEED: LOW <= 8, MEDIUM (8, 14], HIGH > 14 m/s."""

    LOW = "LOW"
    MEDIUM = "MEDIUM"
    HIGH = "HIGH"


class RelevVehicle(enum.Enum):
    """State factor RELEV_VEHICLE: number of relevant vehicles ``=0``, ``<=2``, ``>2``."""

    NONE = "=0"
    FEW = "<=2"
    MANY = ">2"


@dataclass(frozen=True)
class StateFactors:
    """X_i, the five categorical state factors of one agent."""

    segment: Segment
    next_change: NextChange
    speed: SpeedLevel
    pedestrian: bool
    relev_vehicle: RelevVehicle

    def as_dict(self) -> dict[str, str]:
        """``{"SEGMENT": "prep-left-turn", ..., "PEDESTRIAN": "Y"}`` (the paper's level names)."""
        return {"SEGMENT": self.segment.value, "NEXT_CHANGE": self.next_change.value,
                "SPEED": self.speed.value, "PEDESTRIAN": "Y" if self.pedestrian else "N",
                "RELEV_VEHICLE": self.relev_vehicle.value}


@dataclass(frozen=True)
class StateConfig:
    """Parameters of segments, state-factor bins and rule predicates (documented defaults).

    speed_low_max / speed_medium_max [m/s]: SPEED bins LOW <= 8 < MEDIUM <= 14 < HIGH.
    next_change_threshold_s: NEXT_CHANGE splits at 10 s.
    relev_few_max: RELEV_VEHICLE ``<=2`` up to this many relevant vehicles, ``>2`` above.
    prep_distance_m: a turning vehicle is in its prep segment when the junction entry is at
        most this far ahead along its route (the approach lanes of both data sets are shorter).
    lookahead_m: route lanelets starting within this distance ahead are the "current or next
        route lanelets" (conflicts, leads, crosswalks): 5 s at 10 m/s.
    stopped_speed_mps: below this speed an agent is stationary (STOPPED, wait-on-red).
    stop_speed_mps: a vehicle "has stopped" at its line when its speed fell below this within
        ``stop_zone_m`` of the line (rolling stops at all-way stops rarely reach 0).
    stop_zone_m: distance of the vehicle centre from the stop line that counts as at the line.
    comfortable_decel: deceleration [m/s^2] for CAN_STOP (the amber dilemma): the normal-mode
        limit of DESIGN.md 5.
    default_speed_limit_mps: speed limit where the map has none (50 km/h).
    commit_margin_m: a vehicle inside the junction takes precedence at a conflict point only
        once committed to it: its front cannot stop before the point braking at
        ``comfortable_decel`` (plus this margin).  A left turner that has entered a large
        junction but is still far from the oncoming lane yields like one outside it.
    """

    speed_low_max: float = 8.0
    speed_medium_max: float = 14.0
    next_change_threshold_s: float = 10.0
    relev_few_max: int = 2
    prep_distance_m: float = 50.0
    lookahead_m: float = 50.0
    stopped_speed_mps: float = 0.5
    stop_speed_mps: float = 1.5
    stop_zone_m: float = 6.0
    comfortable_decel: float = 2.0
    default_speed_limit_mps: float = 50.0 / 3.6
    commit_margin_m: float = 1.0

    def __post_init__(self) -> None:
        if not 0 < self.speed_low_max < self.speed_medium_max:
            raise ValueError("StateConfig: need 0 < speed_low_max < speed_medium_max")
        for name in ("next_change_threshold_s", "prep_distance_m", "lookahead_m",
                     "stop_zone_m", "comfortable_decel", "default_speed_limit_mps"):
            if not getattr(self, name) > 0:
                raise ValueError(f"StateConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.relev_few_max < 1:
            raise ValueError("StateConfig.relev_few_max must be >= 1")
        if not self.commit_margin_m >= 0:
            raise ValueError(f"StateConfig.commit_margin_m must be >= 0, got "
                             f"{self.commit_margin_m}")


# ----------------------------------------------------------------------------- bins

def speed_level(v: float, cfg: StateConfig = StateConfig()) -> SpeedLevel:
    """SPEED bin of a speed [m/s]; bin edges belong to the lower bin (8 is LOW, 14 MEDIUM)."""
    if v <= cfg.speed_low_max:
        return SpeedLevel.LOW
    return SpeedLevel.MEDIUM if v <= cfg.speed_medium_max else SpeedLevel.HIGH


def next_change_level(colour: str | None, change: tuple[float, str] | None,
                      cfg: StateConfig = StateConfig()) -> NextChange:
    """NEXT_CHANGE from the current colour and ``(seconds until, next colour)``.

    ``colour`` None means no signal governs the lane (NA).  When the signal never changes
    again the time is infinite and the next colour is the one it would change to (green
    after red, amber/red after green).  10 s exactly counts as ``>=10``.
    """
    if colour is None:
        return NextChange.NA
    if change is None:
        dt, nxt = math.inf, ("amber" if colour == "green" else "green")
    else:
        dt, nxt = change
    soon = dt < cfg.next_change_threshold_s
    if nxt == "green":
        return NextChange.LT10_G if soon else NextChange.GE10_G
    return NextChange.LT10_YR if soon else NextChange.GE10_YR


def relev_level(n: int, cfg: StateConfig = StateConfig()) -> RelevVehicle:
    """RELEV_VEHICLE bin of a count of relevant vehicles."""
    if n < 0:
        raise ValueError(f"relevant vehicle count must be >= 0, got {n}")
    if n == 0:
        return RelevVehicle.NONE
    return RelevVehicle.FEW if n <= cfg.relev_few_max else RelevVehicle.MANY


# ------------------------------------------------------------------------- situation

@dataclass(frozen=True)
class Situation:
    """One vehicle at one frame, in map terms (everything the rules and the builder need).

    ``ahead`` are the route lanelets from the current one on whose start lies within
    ``lookahead_m``; ``ahead_offset[k]`` is the distance from the vehicle centre to the start of
    ``ahead[k]`` along the route (<= 0 for the current lanelet).  ``route`` is the whole
    remaining route (for trajectory paths).  Distances are along the route, NaN when absent.
    ``agent`` is the vehicle's recorded state (pose, speed, acceleration, footprint) at array
    index ``index`` of its track; ``agent_id``, ``t``, ``x``, ... read through to it.
    """

    agent: AgentState
    index: int
    task: Task
    segment: Segment
    lanelet: int
    s: float
    route: tuple[int, ...]
    route_offset: tuple[float, ...]
    ahead: tuple[int, ...]
    ahead_offset: tuple[float, ...]
    junction: int | None
    passage: tuple[int, ...]
    passage_turn: Turn | None
    in_junction: bool
    entry_distance: float
    exit_distance: float
    approach: int | None
    stop_line: int | None
    stop_distance: float
    all_way_stop: bool
    has_stopped: bool
    arrival_time: float
    signal_id: str | None
    signal_colour: str | None
    signal_change: tuple[float, str] | None
    yields_to: frozenset
    speed_limit: float

    agent_id = property(lambda self: self.agent.agent_id, doc="The agent's dataset id.")
    t = property(lambda self: self.agent.t, doc="Time [s].")
    x = property(lambda self: self.agent.x, doc="Position x [m], map frame.")
    y = property(lambda self: self.agent.y, doc="Position y [m], map frame.")
    yaw = property(lambda self: self.agent.yaw, doc="Heading [rad].")
    v = property(lambda self: self.agent.v, doc="Speed [m/s].")
    a = property(lambda self: self.agent.a, doc="Smoothed longitudinal acceleration [m/s^2].")
    length = property(lambda self: float(self.agent.length), doc="Footprint length [m].")
    width = property(lambda self: float(self.agent.width), doc="Footprint width [m].")

    @property
    def vehicle_id(self) -> int:
        """The integer id used as ``AgentSpec.agent_id``."""
        return int(self.agent_id)

    def offset_of(self, lanelet_id: int) -> float | None:
        """Distance to the start of a lanelet of the route ahead (None if not ahead)."""
        try:
            return self.route_offset[self.route.index(lanelet_id)]
        except ValueError:
            return None


def signal_stop(sit: Situation, cfg: StateConfig = StateConfig()) -> bool:
    """The signal demands a stop: red, or amber while the line can still be reached stopped."""
    if sit.signal_colour is None or not math.isfinite(sit.stop_distance) or sit.in_junction:
        return False
    if sit.signal_colour == "red":
        return True
    return sit.signal_colour == "amber" and _can_stop(sit, cfg)


def _can_stop(sit: Situation, cfg: StateConfig) -> bool:
    return sit.stop_distance >= sit.v ** 2 / (2.0 * cfg.comfortable_decel)


def speed_limits(imap: IntersectionMap, default: float) -> dict[int, float]:
    """Speed limit [m/s] per lanelet from the map's ``speed_limit`` elements (``15mph``...).

    A lanelet referring to a speed-limit element takes its ``sign_type``; without one it takes
    the single map-wide value if the map has exactly one, else ``default``.
    """
    values: dict[int, float] = {}
    for reg in imap.lanelet_map.regulatoryElementLayer:
        attrs = reg.attributes
        if "subtype" in attrs and attrs["subtype"] == "speed_limit":
            value = _parse_speed("sign_type" in attrs and attrs["sign_type"] or "")
            if value is not None:
                values[reg.id] = value
    fallback = next(iter(values.values())) if len(set(values.values())) == 1 else default
    out = {}
    for lid in imap.ids.tolist():
        ll = imap.lanelet_map.laneletLayer[lid]
        own = [values[r.id] for r in ll.regulatoryElements if r.id in values]
        out[lid] = min(own) if own else fallback
    return out


_SPEED_RE = re.compile(r"^\s*([0-9]+(?:\.[0-9]+)?)\s*(mph|kmh|km/h|kph|mps|m/s)?\s*$", re.I)


def _parse_speed(text: str) -> float | None:
    """``"15mph"`` -> 6.7056 m/s; km/h when no unit; None when unreadable."""
    m = _SPEED_RE.match(text)
    if not m:
        return None
    unit = (m.group(2) or "kmh").lower()
    factor = {"mph": 0.44704, "mps": 1.0, "m/s": 1.0}.get(unit, 1.0 / 3.6)
    return float(m.group(1)) * factor


class TrackScene:
    """A vehicle track matched to the map once, with per-point route quantities (arrays)."""

    def __init__(self, imap: IntersectionMap, track: "Track", limits: Mapping[int, float],
                 cfg: StateConfig = StateConfig(), match_cfg: MatchConfig | None = None,
                 match: MatchResult | None = None):
        """Matches ``track`` unless its ``match`` is given (a live track with its intent:
        :func:`~.matching.intent_match`); every per-point quantity depends only on the points
        up to it and the route, so a prefix of a track gives the prefix of its arrays."""
        self.imap, self.track, self.cfg, self._limits = imap, track, cfg, limits
        if len(track) == 0:
            raise SceneError(f"track {track.agent_id}: no points")
        try:
            int(track.agent_id)
        except ValueError:
            raise SceneError(f"track {track.agent_id!r}: field track_id of a vehicle must be "
                             f"an integer (it becomes the game's agent id)") from None
        if match is not None and len(match.lanelet_ids) != len(track):
            raise SceneError(f"track {track.agent_id}: {len(track)} points but a match of "
                             f"{len(match.lanelet_ids)}")
        self.match: MatchResult = match if match is not None else match_track(
            imap, track.x, track.y, track.yaw, match_cfg, track_id=track.agent_id,
            source=getattr(track, "source_file", ""))
        self.route = self.match.route
        self.route_offset = self._route_offsets()
        self.route_index = self._route_index()
        self.pos = self.route_offset[self.route_index] + self.match.s
        self._build_passages()
        self._build_stops()

    # ---------------------------------------------------------------- route geometry
    def _route_offsets(self) -> np.ndarray:
        """Start of every route lanelet along the route; a lane change starts in parallel."""
        out = np.zeros(len(self.route))
        for k in range(1, len(self.route)):
            prev = self.route[k - 1]
            parallel = self.route[k] in self.imap.neighbours(prev)
            out[k] = out[k - 1] + (0.0 if parallel else self.imap.lanelets[prev].length)
        return out

    def _route_index(self) -> np.ndarray:
        """Position of every point's lanelet in the route (ids appear in route order)."""
        out = np.zeros(len(self.track), dtype=np.int64)
        k = 0
        for i, lid in enumerate(self.match.lanelet_ids.tolist()):
            while self.route[k] != lid:
                k += 1
            out[i] = k
        return out

    def _build_passages(self) -> None:
        """Per point: index of the junction passage in or ahead of it, in-junction flag."""
        n, passages = len(self.track), self.match.passages
        self.passage_index = np.full(n, -1, dtype=np.int64)
        self.in_junction = np.zeros(n, dtype=bool)
        for k in range(len(passages) - 1, -1, -1):
            p = passages[k]
            self.passage_index[: p.last_index + 1] = k
            self.in_junction[p.first_index: p.last_index + 1] = True
        # route indices of each passage's first / last lanelet and of its approach lanelet
        self._entry_k = [p.route_first for p in passages]
        self._exit_k = [p.route_last for p in passages]
        self._approach = [self.route[k - 1] if k > 0 and self.route[k - 1]
                          not in self.imap.junction_lanelets else None for k in self._entry_k]

    def _build_stops(self) -> None:
        """Stop line of each passage's approach; distance to it; stopped-at-line history."""
        n, cfg = len(self.track), self.cfg
        self._stop = []
        self.stop_distance = np.full(n, np.nan)
        for k, approach in enumerate(self._approach):
            line = self.imap.stop_line_of(approach) if approach is not None else None
            self._stop.append(line)
            if line is None:
                continue
            at = self.route_offset[self._entry_k[k] - 1] + self.imap.lanelets[approach].length
            sel = (self.passage_index == k) & ~self.in_junction
            self.stop_distance[sel] = at - self.pos[sel]
        stopped = (np.nan_to_num(self.stop_distance, nan=np.inf) <= cfg.stop_zone_m) & \
                  (self.track.v <= cfg.stop_speed_mps)
        self.has_stopped = np.zeros(n, dtype=bool)
        self.arrival_time = np.full(n, np.nan)
        for k in range(len(self._approach)):
            sel = np.nonzero(self.passage_index == k)[0]
            hits = sel[stopped[sel]]
            if len(hits):
                first = hits[0]
                self.has_stopped[sel[sel >= first]] = True
                self.arrival_time[sel[sel >= first]] = self.track.t[first]

    # ---------------------------------------------------------------- one frame
    def index_at(self, frame_id: int) -> int | None:
        """Array index of the frame, None where the vehicle is absent."""
        return self.track.index_of(frame_id)

    def situation(self, i: int, signals: "SignalTimeline | None") -> Situation:
        """The :class:`Situation` of the vehicle at array index ``i``."""
        tr, cfg, imap = self.track, self.cfg, self.imap
        k_cur = int(self.route_index[i])
        rel = self.route_offset - self.pos[i]
        ahead_k = [k for k in range(k_cur, len(self.route))
                   if k == k_cur or rel[k] <= cfg.lookahead_m]
        p_k = int(self.passage_index[i])
        passage = self.match.passages[p_k] if p_k >= 0 else None
        entry = exit_ = math.nan
        approach = stop_line = None
        if passage is not None:
            entry = float(rel[self._entry_k[p_k]])
            last = self.route[self._exit_k[p_k]]
            exit_ = float(rel[self._exit_k[p_k]] + imap.lanelets[last].length)
            approach = self._approach[p_k]
            stop_line = self._stop[p_k].id if self._stop[p_k] is not None else None
        in_j = bool(self.in_junction[i])
        task = self.match.task_at(i)
        segment = _segment(passage.turn if passage else None, in_j, entry, cfg)
        sid = self._signal_id(passage, approach)
        colour = change = None
        if sid is not None and signals is not None and sid in signals.signal_ids:
            colour = signals.state_at(float(tr.t[i])).get(sid)
            change = signals.next_change(sid, float(tr.t[i])) if colour is not None else None
        yields = frozenset(imap.yields_to(approach)) if approach is not None else frozenset()
        lid = self.route[k_cur]
        return Situation(
            agent=tr.state(i), index=i, task=task, segment=segment,
            lanelet=lid, s=float(self.match.s[i]), route=self.route[k_cur:],
            route_offset=tuple(float(v) for v in rel[k_cur:]),
            ahead=tuple(self.route[k] for k in ahead_k),
            ahead_offset=tuple(float(rel[k]) for k in ahead_k),
            junction=passage.junction if passage else None,
            passage=passage.lanelets if passage else (),
            passage_turn=passage.turn if passage else None, in_junction=in_j,
            entry_distance=entry, exit_distance=exit_, approach=approach, stop_line=stop_line,
            stop_distance=float(self.stop_distance[i]),
            all_way_stop=approach is not None and imap.all_way_stop_of(approach) is not None
            and stop_line is not None,
            has_stopped=bool(self.has_stopped[i]), arrival_time=float(self.arrival_time[i]),
            signal_id=sid, signal_colour=colour, signal_change=change, yields_to=yields,
            speed_limit=float(self._limits.get(lid, cfg.default_speed_limit_mps)))

    def _signal_id(self, passage, approach: int | None) -> str | None:
        """The traffic light of the passage's approach (or of its first junction lanelet)."""
        for lid in ([approach] if approach is not None else []) + \
                   ([passage.lanelets[0]] if passage else []):
            light = self.imap.traffic_light_of(lid)
            if light is not None:
                return str(light.id)
        return None


def _segment(turn: Turn | None, in_junction: bool, entry: float, cfg: StateConfig) -> Segment:
    """SEGMENT: exec inside a turning passage, prep within ``prep_distance_m`` before it."""
    if turn is None or turn is Turn.STRAIGHT:
        return Segment.OTHER
    if in_junction:
        return Segment.EXEC_LEFT if turn is Turn.LEFT else Segment.EXEC_RIGHT
    if entry <= cfg.prep_distance_m:
        return Segment.PREP_LEFT if turn is Turn.LEFT else Segment.PREP_RIGHT
    return Segment.OTHER


# ------------------------------------------------------------------- factors, predicates

def state_factors(sit: Situation, n_relevant: int, pedestrian: bool,
                  cfg: StateConfig = StateConfig()) -> StateFactors:
    """X_i of a situation given its relevant-vehicle count and pedestrian flag."""
    return StateFactors(sit.segment, next_change_level(sit.signal_colour, sit.signal_change, cfg),
                        speed_level(sit.v, cfg), bool(pedestrian), relev_level(n_relevant, cfg))


def agent_predicates(sit: Situation, lead: Situation | None, conflict_ids: Sequence[str],
                     row_ids: Sequence[str], pedestrian: bool,
                     cfg: StateConfig = StateConfig(), lead_first: bool = False) -> frozenset:
    """The true :class:`~.rules.Pred` of an agent (DESIGN.md 5 predicates).

    ``lead`` is its lead vehicle's situation, ``conflict_ids`` the relevant conflicting
    vehicles, ``row_ids`` those of them with right of way over it; ``lead_first`` the
    relevance layer's verdict that the lead stops before the agent's yield point
    (:meth:`~.relevance.FrameScene.lead_first`).
    """
    line_ahead = sit.stop_line is not None and not sit.in_junction and \
        math.isfinite(sit.stop_distance) and sit.stop_distance >= -cfg.stop_zone_m
    true = {
        Pred.TURNING: sit.segment.turning,
        Pred.IN_JUNCTION: sit.in_junction,
        Pred.BEFORE_JUNCTION: not sit.in_junction and math.isfinite(sit.entry_distance)
        and sit.entry_distance <= cfg.prep_distance_m,
        Pred.HAS_LEAD: lead is not None,
        Pred.LEAD_IN_JUNCTION: lead is not None and lead.in_junction,
        Pred.LEAD_NOT_CLEAR: lead is not None and _lead_not_clear(sit, lead),
        Pred.STOP_LINE_AHEAD: line_ahead,
        Pred.ALL_WAY_STOP: sit.all_way_stop and line_ahead,
        Pred.HAS_STOPPED: sit.has_stopped,
        Pred.STOPPED: sit.v <= cfg.stopped_speed_mps,
        Pred.SIGNAL_RED: sit.signal_colour == "red",
        Pred.SIGNAL_AMBER: sit.signal_colour == "amber",
        Pred.SIGNAL_GREEN: sit.signal_colour == "green",
        Pred.CAN_STOP: line_ahead and _can_stop(sit, cfg),
        Pred.PEDESTRIAN: bool(pedestrian),
        Pred.CONFLICT_VEHICLE: bool(conflict_ids),
        Pred.CONFLICT_WITH_ROW: bool(row_ids),
        Pred.LEAD_FIRST: lead is not None and lead_first,
    }
    return frozenset(p for p, v in true.items() if v)


def _lead_not_clear(sit: Situation, lead: Situation) -> bool:
    """The lead has not yet left the junction passage this vehicle is about to traverse."""
    return sit.junction is not None and lead.junction == sit.junction
