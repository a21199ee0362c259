"""The game builder on a stream of frames (the ROS pipeline) instead of a whole recording.

DESIGN.md 1 and 4: the replay publishes every 10 Hz frame with each vehicle's dataset-derived
intent (route, matched lanelet and arc length per state); the game builder node feeds them
here, one frame at a time, and builds the games of every planning step as soon as its frame
arrives.  Nothing of the future is used: each vehicle's :class:`~.state.TrackScene` is the
scene of its track so far, matched by its intent (:func:`~.matching.intent_match`), and every
per-point quantity of a ``TrackScene`` depends only on the points up to it and the route.  So
for the same frames the games equal those :func:`~.builder.build_games` builds from the whole
recording (a test checks it to the bit) -- except the observed actions, which need the next
5 s and are labelled later by :class:`~hiergame_planner.evaluation_stream.EvaluationStream`.

A vehicle without intent (a live source) is matched on its track so far.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

from hiergame_data.dataset import Frame, Track

from ..observed import LabelContext, ObservedAction
from .builder import BuilderConfig, BuiltGame, GameBuilder
from .lanelet_map import IntersectionMap
from .matching import intent_match, match_track
from .relevance import FrameScene
from .state import Situation, TrackScene
from .tasks import Task

__all__ = ["StreamError", "Intent", "SignalState", "LiveTracks", "LiveGameBuilder",
           "track_matches", "intent_at"]

#: Frames per second of the stream (the replay's 10 Hz, DESIGN.md 4).
FRAME_RATE = 10
#: [s] times closer than this are the same instant (frame times are decimal, not binary).
_TIME_TOLERANCE = 1e-6


class StreamError(ValueError):
    """A frame that cannot extend the stream (time going backwards, a repeated frame, an
    intent the map or the agent's track so far contradicts).

    ``agent_id`` and ``field`` (an ``AgentState`` field such as ``route[2]``) say where, when the
    problem is one agent's; ``reason`` is a short code (``time-order``, ``unknown-lanelet``, ...);
    the message reads ``agent '7' lanelet: detail [reason]``.
    """

    def __init__(self, detail: str, *, agent_id: str | None = None, field: str | None = None,
                 reason: str = "invalid"):
        self.detail, self.agent_id, self.field, self.reason = detail, agent_id, field, reason
        where = "" if agent_id is None else f"agent {agent_id!r} "
        where += "" if field is None else f"{field}: "
        super().__init__(f"{where}{detail} [{reason}]")


@dataclass(frozen=True)
class Intent:
    """One state's dataset-derived intent (DESIGN.md 4): the task and whole route from matching
    the whole track, this state's matched lanelet and its arc length along it (any part
    empty/None when the source does not know it).  ``AgentState.task/route/lanelet/lanelet_s``
    of the messages carry exactly this."""

    task: Task | None = None
    route: tuple[int, ...] = ()
    lanelet: int | None = None
    lanelet_s: float | None = None

    @property
    def known(self) -> bool:
        return bool(self.route) and self.lanelet is not None and self.lanelet_s is not None


class SignalState:
    """The traffic signals at one instant, with the interface of ``SignalTimeline`` the scene
    uses (``signal_ids``, ``state_at``, ``next_change``), valid only at that instant."""

    def __init__(self, t: float, states: Mapping[str, str],
                 next_changes: Mapping[str, tuple[float, str]]):
        self.t, self._states, self._changes = float(t), dict(states), dict(next_changes)
        self.signal_ids = tuple(self._states)

    def _check(self, t: float) -> None:
        if abs(t - self.t) > _TIME_TOLERANCE:
            raise StreamError(f"signal states are for t={self.t} s, asked at t={t} s")

    def state_at(self, t: float) -> dict[str, str]:
        self._check(t)
        return dict(self._states)

    def next_change(self, signal_id: str, t: float) -> tuple[float, str] | None:
        self._check(t)
        return self._changes.get(signal_id)

    def aged(self, t: float) -> "SignalState":
        """These (last known) signals carried forward to a later time ``t``: every known next
        change comes ``t - self.t`` s closer; one that has happened by ``t`` shows its new
        colour, with its own next change unknown (the stream did not say it)."""
        age = float(t) - self.t
        if age < 0:
            raise StreamError(f"signal states of t={self.t} s cannot be carried back to t={t} s",
                              reason="time-order")
        states, changes = dict(self._states), {}
        for sid, (dt, colour) in self._changes.items():
            if dt - age > _TIME_TOLERANCE:
                changes[sid] = (dt - age, colour)
            else:
                states[sid] = colour
        return SignalState(t, states, changes)


_COLUMNS = ("frame_id", "t", "x", "y", "yaw", "v", "a", "vx", "vy")


class LiveTracks:
    """Every agent's track so far, grown one frame at a time (and its intents).

    ``add`` checks the whole frame first (:meth:`check`) and only then appends it, so a
    rejected frame leaves nothing behind; :meth:`rollback` takes the last added frame back
    (the game builder does when building its games fails).
    """

    def __init__(self) -> None:
        #: per agent: (rows buffer (capacity, 9) of frame_id, t, x, y, yaw, v, a, vx, vy;
        #: rows filled) -- grown by doubling, so a frame appends in O(1) and a track is made
        #: from the filled rows without converting a list of tuples every planning step
        self._rows: dict[str, list] = {}
        self._intents: dict[str, list[Intent]] = {}
        self._info: dict[str, tuple[str, float, float]] = {}
        self._cache: dict[str, "Track"] = {}
        #: per agent with every intent known: (route, index in it of the latest lanelet)
        self._route_pos: dict[str, tuple[tuple[int, ...], int]] = {}
        self.last_frame: int | None = None
        self._undo: tuple | None = None

    def check(self, frame: "Frame", intents: Mapping[str, Intent] | None = None
              ) -> dict[str, tuple[tuple[int, ...], int] | None]:
        """Raise :class:`StreamError` if the frame cannot extend the stream; else the new route
        positions of its agents (None: matched on the track instead, an intent is unknown).

        The frame must be later than the last one, name each agent once with finite states,
        and each agent's lanelets so far must lie on its (latest) route in route order --
        what :class:`~.state.TrackScene` needs of an intent (``_route_index``).
        """
        if self.last_frame is not None and frame.frame_id <= self.last_frame:
            raise StreamError(f"frame {frame.frame_id} (t={frame.t} s) is not after frame "
                              f"{self.last_frame}: time went backwards or the frame repeats",
                              reason="time-order")
        intents = intents or {}
        seen: set[str] = set()
        positions = {}
        for st in frame.agents:
            if st.agent_id in seen:
                raise StreamError("appears more than once in the frame", agent_id=st.agent_id,
                                  field="id", reason="duplicate-agent")
            seen.add(st.agent_id)
            _check_state(st)
            positions[st.agent_id] = self._route_position(
                st.agent_id, intents.get(st.agent_id, Intent()))
        return positions

    def _route_position(self, aid: str, intent: Intent) -> tuple[tuple[int, ...], int] | None:
        """Where the agent's latest lanelet lies on its route, checking the route order."""
        if not intent.known or (aid in self._rows and aid not in self._route_pos):
            return None  # matched on its track (some intent is unknown)
        if intent.lanelet not in intent.route:
            raise StreamError(f"lanelet {intent.lanelet} is not on the route "
                              f"{list(intent.route)}", agent_id=aid, field="lanelet",
                              reason="lanelet-off-route")
        if not math.isfinite(intent.lanelet_s):
            raise StreamError(f"must be finite, got {intent.lanelet_s}", agent_id=aid,
                              field="lanelet_s", reason="non-finite")
        route, k = self._route_pos.get(aid, (intent.route, 0))
        history = () if route == intent.route else [i.lanelet for i in self._intents[aid]]
        k = 0 if history else k
        for lid in (*history, intent.lanelet):
            try:
                k = intent.route.index(lid, k)
            except ValueError:
                raise StreamError(
                    f"the track's lanelets so far ({_lanelets(self._intents.get(aid, ()))}, "
                    f"now {intent.lanelet}) do not lie in order on the route "
                    f"{list(intent.route)}", agent_id=aid, field="route",
                    reason="route-order") from None
        return intent.route, k

    def add(self, frame: "Frame", intents: Mapping[str, Intent] | None = None) -> None:
        """Append a frame (checked first: nothing changes if it is rejected)."""
        positions = self.check(frame, intents)
        intents = intents or {}
        self._undo = (frame, self.last_frame, {aid: self._route_pos.get(aid)
                                               for aid in positions})
        for st in frame.agents:
            _append(self._rows, st.agent_id,
                    (frame.frame_id, st.t, st.x, st.y, st.yaw, st.v, st.a, st.vx, st.vy))
            self._intents.setdefault(st.agent_id, []).append(intents.get(st.agent_id, Intent()))
            self._info.setdefault(st.agent_id, (st.agent_type, st.length, st.width))
            self._cache.pop(st.agent_id, None)
            _put(self._route_pos, st.agent_id, positions[st.agent_id])
        self.last_frame = frame.frame_id

    def rollback(self) -> None:
        """Take back the frame of the last ``add`` (once): the store is as before it."""
        if self._undo is None:
            raise StreamError("no frame to take back", reason="no-frame")
        frame, last_frame, positions = self._undo
        for st in frame.agents:
            aid = st.agent_id
            self._rows[aid][1] -= 1
            self._intents[aid].pop()
            self._cache.pop(aid, None)
            if not self._rows[aid][1]:
                del self._rows[aid], self._intents[aid], self._info[aid]
            _put(self._route_pos, aid, positions[aid])
        self.last_frame, self._undo = last_frame, None

    def __contains__(self, agent_id: str) -> bool:
        return agent_id in self._rows

    def track(self, agent_id: str) -> "Track":
        """The agent's track so far (a ``hiergame_data.dataset.Track``)."""
        if agent_id not in self._cache:
            buffer, n = self._rows[agent_id]
            cols = buffer[:n].T
            kind, length, width = self._info[agent_id]
            self._cache[agent_id] = Track(agent_id, kind, length, width,
                                          cols[0].astype(np.int64), *cols[1:])
        return self._cache[agent_id]

    def intents(self, agent_id: str) -> Sequence[Intent]:
        return self._intents[agent_id]

    def all_known(self, agent_id: str) -> bool:
        """Every intent of the agent so far is known (so its route position is kept)."""
        return agent_id in self._route_pos

    def tracks(self) -> dict[str, "Track"]:
        """Every agent's track so far, by id."""
        return {aid: self.track(aid) for aid in self._rows}


def _append(rows: dict, aid: str, row: tuple) -> None:
    """Append one track row to the agent's buffer in ``rows`` (``LiveTracks._rows``)."""
    entry = rows.get(aid)
    if entry is None:
        entry = rows[aid] = [np.empty((16, len(row))), 0]
    elif entry[1] == len(entry[0]):
        entry[0] = np.concatenate([entry[0], np.empty_like(entry[0])])
    entry[0][entry[1]] = row
    entry[1] += 1


def _put(store: dict, key: str, value) -> None:
    """``store[key] = value``, or remove ``key`` when value is None."""
    if value is None:
        store.pop(key, None)
    else:
        store[key] = value


def _lanelets(intents: Sequence[Intent]) -> str:
    """The distinct consecutive lanelets of a track's intents, for a message."""
    out: list = []
    for i in intents:
        if not out or out[-1] != i.lanelet:
            out.append(i.lanelet)
    return str(out)


def _check_state(st) -> None:
    """A state's kinematics must be finite (and its speed >= 0, its size > 0)."""
    for name in ("t", "x", "y", "yaw", "v", "a", "vx", "vy"):
        value = float(getattr(st, name))
        if not math.isfinite(value):
            raise StreamError(f"must be finite, got {value}", agent_id=st.agent_id, field=name,
                              reason="non-finite")
    if st.v < 0:
        raise StreamError(f"speed must be >= 0, got {st.v}", agent_id=st.agent_id, field="v",
                          reason="negative-speed")
    for name in ("length", "width"):
        if not float(getattr(st, name)) > 0:
            raise StreamError(f"must be > 0, got {getattr(st, name)}", agent_id=st.agent_id,
                              field=name, reason="non-positive")


class LiveGameBuilder(GameBuilder):
    """:class:`~.builder.GameBuilder` over a stream: ``add`` a frame, get its games."""

    def __init__(self, imap: IntersectionMap, tag: str, config: BuilderConfig = BuilderConfig()):
        self._setup(imap, config, tag)
        self.live = LiveTracks()
        self._frame: "Frame | None" = None
        self._signals: SignalState | None = None
        self._scene: tuple | None = None  # (frame, signals, FrameScene) of the last scene
        self._step = int(round(config.horizon.planning_period * FRAME_RATE))

    def is_planning_frame(self, frame_id: int) -> bool:
        """A multiple of the planning period inside the configured [start, end] window."""
        t = frame_id / FRAME_RATE
        return (frame_id % self._step == 0
                and (self.cfg.start is None or t >= self.cfg.start - 1e-6)
                and (self.cfg.end is None or t <= self.cfg.end + 1e-6))

    def add(self, frame: "Frame", intents: Mapping[str, Intent] | None = None,
            signals: SignalState | None = None, first: int | None = None,
            emit: Callable[[BuiltGame], None] | None = None, own: bool = False
            ) -> list[BuiltGame]:
        """Append a frame (and the signals then); the games of it if it is a planning step.

        All or nothing: a frame that fails a check (:meth:`check_intents`,
        :meth:`LiveTracks.check`) or whose games cannot be built raises and leaves the builder
        exactly as before it, so the next good frame goes on as if it had never come (issue 13
        D1: one bad intent used to poison every later step).

        ``first`` (the ego planner, issue 11): the games in which vehicle ``first`` plays are
        built before the others and handed to ``emit`` as soon as they are, so that the ego
        plan waits only for its own games; the other games are returned.  All or nothing then
        holds up to the emitted games; a failure after them is raised with the frame kept.
        ``own``: only the game whose subject is ``first`` is emitted early (the ego plan is
        its decision there).
        """
        self.check_intents(intents or {})
        self.live.add(frame, intents)
        before = self._frame, self._signals
        self._frame, self._signals = frame, signals
        if not self.is_planning_frame(frame.frame_id):
            return []
        try:
            if first is None:
                return self.games_at(frame.frame_id)
            mine, others = self.subjects_with(frame.frame_id, first, own)
            cache: dict = {}  # the agents of the early games are not built twice
            early = self.games_at(frame.frame_id, mine, cache) if mine else []
        except Exception:
            self.live.rollback()
            self._frame, self._signals = before
            raise
        for game in early:
            emit(game)
        return self.games_at(frame.frame_id, others, cache) if others else []

    def subjects_with(self, frame_id: int, agent: int, own: bool = False
                      ) -> tuple[list[str], list[str]]:
        """The subjects of the current frame split into (those whose game ``agent`` plays
        in -- with ``own``, only ``agent`` itself if it is a subject --, the others), each in
        the builder's order."""
        scene = self.frame_scene(frame_id)
        mine, others = [], []
        for sid in scene.subjects:
            players = (sid,) if own else (sid,) + scene.players_of(sid)[0]
            (mine if str(agent) in players else others).append(sid)
        return mine, others

    def check_intents(self, intents: Mapping[str, Intent]) -> None:
        """Every route and lanelet of the intents must be a vehicle lanelet of the map."""
        for aid, intent in intents.items():
            for k, lid in enumerate(intent.route):
                if lid not in self.imap.lanelets:
                    raise StreamError(f"{lid} is not a vehicle lanelet of {self.imap.path}",
                                      agent_id=aid, field=f"route[{k}]",
                                      reason="unknown-lanelet")
            if intent.lanelet is not None and intent.lanelet not in self.imap.lanelets:
                raise StreamError(f"{intent.lanelet} is not a vehicle lanelet of "
                                  f"{self.imap.path}", agent_id=aid, field="lanelet",
                                  reason="unknown-lanelet")

    def frame_scene(self, frame_id: int) -> FrameScene:
        """The situations of the vehicles in the current frame, from their tracks so far
        (computed once per frame: the ego path asks for it up to three times)."""
        frame = self._frame
        if frame is None or frame.frame_id != frame_id:
            raise StreamError(f"frame {frame_id} is not the current frame")
        cached = self._scene
        if cached is not None and cached[0] is frame and cached[1] is self._signals:
            return cached[2]
        scene = self._frame_scene(frame)
        self._scene = (frame, self._signals, scene)
        return scene

    def _frame_scene(self, frame: "Frame") -> FrameScene:
        """:meth:`frame_scene`, computed."""
        sits: dict[str, Situation] = {}
        for st in frame.agents:
            if st.is_vehicle:
                sits[st.agent_id] = self._situation(st.agent_id)
        peds = [st for st in frame.agents if not st.is_vehicle]
        return FrameScene(self.imap, sits, peds, self.cfg.relevance, self.cfg.state,
                          self.crosswalks)

    def _situation(self, vid: str) -> Situation:
        track = self.live.track(vid)
        intents = self.live.intents(vid)
        match = None
        if self.live.all_known(vid):
            match = intent_match(self.imap, intents[-1].route, [i.lanelet for i in intents],
                                 [i.lanelet_s for i in intents])
        scene = TrackScene(self.imap, track, self.limits, self.cfg.state, self.cfg.match, match)
        return scene.situation(len(track) - 1, self._signals)

    def _observe(self, vid: str, t: float, context: LabelContext,
                 samples: tuple[np.ndarray, ...]) -> ObservedAction:
        """Not yet observable: the recorder labels it once the horizon has passed."""
        return ObservedAction(None, None, False, None, True, "labelled after the horizon",
                              False, False, math.nan, math.nan)


def track_matches(imap: IntersectionMap, tracks: Sequence["Track"], config=None) -> dict:
    """``{vehicle id: MatchResult}`` of whole tracks: the dataset-derived intent a replay
    publishes with each state (the same matching the recorded builder does)."""

    return {t.agent_id: match_track(imap, t.x, t.y, t.yaw, config, track_id=t.agent_id,
                                    source=getattr(t, "source_file", ""))
            for t in tracks if t.is_vehicle}


def intent_at(match, index: int) -> Intent:
    """The intent of point ``index`` of a matched track."""
    return Intent(match.task_at(index), tuple(int(r) for r in match.route),
                  int(match.lanelet_ids[index]), float(match.s[index]))
