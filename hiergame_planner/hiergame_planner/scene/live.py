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
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from ..observed import LabelContext, ObservedAction
from .builder import BuilderConfig, BuiltGame, GameBuilder
from .lanelet_map import IntersectionMap
from .matching import intent_match
from .relevance import FrameScene
from .state import Situation, TrackScene
from .tasks import Task

if TYPE_CHECKING:
    from replay.dataset import Frame, Track

__all__ = ["StreamError", "Intent", "SignalState", "LiveTracks", "LiveGameBuilder",
           "track_matches", "intent_at"]

#: Frames per second of the stream (the replay's 10 Hz, DESIGN.md 4).
FRAME_RATE = 10


class StreamError(ValueError):
    """A frame that cannot extend the stream (time going backwards, a repeated frame)."""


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
        if abs(t - self.t) > 1e-6:
            raise StreamError(f"signal states are for t={self.t} s, asked at t={t} s")

    def state_at(self, t: float) -> dict[str, str]:
        self._check(t)
        return dict(self._states)

    def next_change(self, signal_id: str, t: float) -> tuple[float, str] | None:
        self._check(t)
        return self._changes.get(signal_id)


_COLUMNS = ("frame_id", "t", "x", "y", "yaw", "v", "a", "vx", "vy")


class LiveTracks:
    """Every agent's track so far, grown one frame at a time (and its intents)."""

    def __init__(self) -> None:
        self._rows: dict[str, list[tuple]] = {}
        self._intents: dict[str, list[Intent]] = {}
        self._info: dict[str, tuple[str, float, float]] = {}
        self._cache: dict[str, "Track"] = {}
        self.last_frame: int | None = None

    def add(self, frame: "Frame", intents: Mapping[str, Intent] | None = None) -> None:
        """Append a frame; its id must be later than every frame added before."""
        if self.last_frame is not None and frame.frame_id <= self.last_frame:
            raise StreamError(f"frame {frame.frame_id} (t={frame.t} s) is not after frame "
                              f"{self.last_frame}: time went backwards or the frame repeats")
        intents = intents or {}
        for st in frame.agents:
            self._rows.setdefault(st.agent_id, []).append(
                (frame.frame_id, st.t, st.x, st.y, st.yaw, st.v, st.a, st.vx, st.vy))
            self._intents.setdefault(st.agent_id, []).append(intents.get(st.agent_id, Intent()))
            self._info.setdefault(st.agent_id, (st.agent_type, st.length, st.width))
            self._cache.pop(st.agent_id, None)
        self.last_frame = frame.frame_id

    def __contains__(self, agent_id: str) -> bool:
        return agent_id in self._rows

    def track(self, agent_id: str) -> "Track":
        """The agent's track so far (a ``replay.dataset.Track``)."""
        if agent_id not in self._cache:
            from replay.dataset import Track

            cols = np.asarray(self._rows[agent_id], dtype=float).T
            kind, length, width = self._info[agent_id]
            self._cache[agent_id] = Track(agent_id, kind, length, width,
                                          cols[0].astype(np.int64), *cols[1:])
        return self._cache[agent_id]

    def intents(self, agent_id: str) -> Sequence[Intent]:
        return self._intents[agent_id]

    def tracks(self) -> dict[str, "Track"]:
        """Every agent's track so far, by id."""
        return {aid: self.track(aid) for aid in self._rows}


class LiveGameBuilder(GameBuilder):
    """:class:`~.builder.GameBuilder` over a stream: ``add`` a frame, get its games."""

    def __init__(self, imap: IntersectionMap, tag: str, config: BuilderConfig = BuilderConfig()):
        self._setup(imap, config, tag)
        self.live = LiveTracks()
        self._frame: "Frame | None" = None
        self._signals: SignalState | None = None
        self._step = int(round(config.horizon.planning_period * FRAME_RATE))

    def is_planning_frame(self, frame_id: int) -> bool:
        """A multiple of the planning period inside the configured [start, end] window."""
        t = frame_id / FRAME_RATE
        return (frame_id % self._step == 0
                and (self.cfg.start is None or t >= self.cfg.start - 1e-6)
                and (self.cfg.end is None or t <= self.cfg.end + 1e-6))

    def add(self, frame: "Frame", intents: Mapping[str, Intent] | None = None,
            signals: SignalState | None = None) -> list[BuiltGame]:
        """Append a frame (and the signals then); the games of it if it is a planning step."""
        self.live.add(frame, intents)
        self._frame, self._signals = frame, signals
        if not self.is_planning_frame(frame.frame_id):
            return []
        return self.games_at(frame.frame_id)

    def frame_scene(self, frame_id: int) -> FrameScene:
        """The situations of the vehicles in the current frame, from their tracks so far."""
        frame = self._frame
        if frame is None or frame.frame_id != frame_id:
            raise StreamError(f"frame {frame_id} is not the current frame")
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
        if all(i.known for i in intents):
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
    from .matching import match_track

    return {t.agent_id: match_track(imap, t.x, t.y, t.yaw, config, track_id=t.agent_id)
            for t in tracks if t.is_vehicle}


def intent_at(match, index: int) -> Intent:
    """The intent of point ``index`` of a matched track."""
    return Intent(match.task_at(index), tuple(int(r) for r in match.route),
                  int(match.lanelet_ids[index]), float(match.s[index]))
