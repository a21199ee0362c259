"""``ros2 run hiergame_planner game_builder``: the games of every planning step.

DESIGN.md 1, 4-6; paper, "Game Structure".  Subscribes ``/hiergame/dataset`` (the map to load
and the S(1+G) seed tag), ``/hiergame/agents`` and ``/hiergame/signals``; feeds each frame
into :class:`hiergame_planner.scene.live.LiveGameBuilder` and, at every planning step (each
1 s of sim time), publishes one ``HierGameSet`` per subject vehicle on ``/hiergame/games``:
the N-player 2-level game under every sampling scheme.  Frames are processed in stamp order
once the dataset info (and, with signals, the frame's signal states) is there; the node
subscribes to the frames and signals only once the dataset info has come and the map is
loaded, so a replay that waits for its subscribers (``wait_for_subscribers``) starts when the
builder can build (the ego planner's first plan waited behind the map load, 0.18 s on the
default scenario).  After the replay's end of stream and all its frames, it sends its own
``/hiergame/end``.  With ``ego`` set to a vehicle id (the ego planner, issue 11), the ego's own
game (it is the subject; the solver's plan is its decision there) is built and published
first, as soon as it is built, so that the plan waits only for it; the other games follow,
reusing its agents.

``workers`` = 1 (issue 11: the second core) keeps the :class:`LiveGameBuilder` in one worker
process (:class:`.workers.OrderedPool`; the builder's state is sequential, so one process):
the node pairs frames and signals as inline, hands each frame to the worker and publishes the
``HierGameSet`` messages it gets back as CDR bytes (:func:`.common.serialized`), as they are
and in frame order, so the stream is the same as inline while the node goes on receiving.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time

from hiergame_msgs import msg as M

from hiergame_planner.msgs.convert import (MessageError, frame_from_msg, game_set_to_msg,
                                           intents_from_msg, signals_from_msg, stream_end_to_msg)
from hiergame_planner.msgs.records import GameInfo

from ..scene.lanelet_map import IntersectionMap
from ..scene.live import LiveGameBuilder, SignalState, StreamError
from .common import (TOPIC_AGENTS, TOPIC_DATASET, TOPIC_END, TOPIC_GAMES, TOPIC_SIGNALS,
                     PipelineNode, latched_qos, serialized, spin_node, warm_up_game_set)
from .workers import OrderedPool


class GameBuilderNode(PipelineNode):
    """Thin adapter: messages in, :class:`LiveGameBuilder` games out.

    Pairing a frame with its signals (issue 13 D2; rules in
    :class:`hiergame_planner.config.NodesConfig`): a frame waits for the ``TrafficSignalArray``
    of its stamp until the signals of a later stamp arrive (then they are missing for sure:
    the topic is reliable and in order) or until nothing has reached the node for
    ``nodes.signals_timeout_s`` -- seen on two timer ticks in a row, so that a message that
    was already queued when the first tick ran is taken first.  A missing signals message is
    logged (one line: topic, stamp, why, what was done) and handled by
    ``nodes.signals_policy``; the counts are in :attr:`stats` and in the end-of-stream log.
    """

    SECTIONS = ("builder", "horizon", "map", "nodes")

    def __init__(self, **kwargs):
        super().__init__("game_builder", **kwargs)

        self.ego = self.declare_int(
            "ego", -1, "ego vehicle id: its own game (it is the subject) is built and published "
            "before the other games of each planning step (-1: none, the builder's order)",
            -1, 2 ** 62)
        self.workers = self.declare_int(
            "workers", 0, "1 = build the games in a worker process (0 = inline); the published "
            "games do not depend on it", 0, 1)
        self.builder = None  # the LiveGameBuilder (inline; with workers it is in ``pool``)
        self.frames: dict[float, tuple] = {}  # stamp -> (message, Frame, intents) waiting
        self.signals: dict[float, object] = {}  # stamp -> SignalState waiting
        self.has_signals = False
        self.frames_done = 0
        self.last_time = 0.0  # stamp of the latest frame processed
        self.games_sent = 0
        #: games_sent after each frame handled, in order (the harness's test that a frame's
        #: games are all out)
        self.games_by_frame: list[int] = []
        #: missing: frames without their signals; last_known / skipped: how they were handled;
        #: late: signals that came after their frame was handled; unpaired: signals of a frame
        #: that never came
        self.stats = {"missing": 0, "last_known": 0, "skipped": 0, "late": 0, "unpaired": 0}
        self._known = None  # (stamp, SignalState) of the latest signals used
        self._newest_signals = -math.inf  # latest signals stamp received
        self._quiet_since = time.monotonic()  # when the node last received or built something
        self._armed = False  # the quiet timeout was seen once; a second tick confirms it
        self._end: int | None = None
        self._ended = False
        self.games_pub = self.gated(M.HierGameSet, TOPIC_GAMES)
        serialized(warm_up_game_set())  # the first planning step's message costs no more
        self.end_pub = self.create_publisher(M.StreamEnd, TOPIC_END, latched_qos())
        self.subscribe(M.DatasetInfo, TOPIC_DATASET, self.on_dataset, latched_qos())
        self.subscribe(M.StreamEnd, TOPIC_END, self.on_end, latched_qos(16))
        timeout = self.config.nodes.signals_timeout_s
        self._pairing_timer = self.create_timer(min(0.1, timeout / 4), self._on_quiet)

    def on_dataset(self, msg) -> None:
        """Load the map of the replayed dataset (once)."""

        self._heard()
        if self.ready:
            return
        origin = (msg.origin_lat, msg.origin_lon)
        if self.workers:  # the builder lives in the worker
            self.pool = OrderedPool(
                self, 1, _init_worker, (msg.map_path, origin, msg.tag, self.config),
                self._on_built)
        else:
            self.builder = _live_builder(msg.map_path, origin, msg.tag, self.config)
        self.has_signals = bool(msg.has_signals)
        self.get_logger().info(f"building games of {msg.source} (tag {msg.tag})")
        # only now: a replay waiting for its subscribers starts when the map is loaded
        self.subscribe(M.AgentStateArray, TOPIC_AGENTS, self.on_agents)
        self.subscribe(M.TrafficSignalArray, TOPIC_SIGNALS, self.on_signals)
        self._drain()

    @property
    def ready(self) -> bool:
        """The dataset info is in: the builder (inline, or its worker process) is started."""
        return self.builder is not None or self.pool is not None

    def on_agents(self, msg) -> None:
        """Check the frame (a malformed one is rejected now, never waits) and queue it."""
        self._heard()
        try:
            frame = frame_from_msg(msg)
            if frame.t in self.frames:
                raise StreamError(f"frame {frame.frame_id} (t={frame.t} s) repeats a waiting "
                                  f"frame", reason="time-order")
            if self.frames_done and frame.t <= self.last_time:
                raise StreamError(f"frame {frame.frame_id} (t={frame.t} s) is not after the "
                                  f"last frame handled (t={self.last_time} s): time went "
                                  f"backwards or the frame repeats", reason="time-order")
            self.frames[frame.t] = (msg, frame, intents_from_msg(msg))
        except ValueError:
            self.frames_done += 1  # handled: rejected (the guard logs and counts it)
            self._count_frame()
            self._check_end()
            raise
        self._drain()

    def on_signals(self, msg) -> None:
        """Check the signals and queue them for their frame (late ones are dropped)."""


        self._heard()
        snap = signals_from_msg(msg)
        t = snap.t
        if self.frames_done and t <= self.last_time:
            self.stats["late"] += 1
            self.get_logger().warning(
                f"late signals on {TOPIC_SIGNALS} at t={t:.3f} s: the frames up to "
                f"t={self.last_time:.3f} s are done, not used [late-signals]")
            return
        self.signals[t] = SignalState(t, snap.states, snap.next_changes)
        self._newest_signals = max(self._newest_signals, t)
        self._drain()

    def on_end(self, msg) -> None:
        self._heard()
        if msg.node == "replay_node":
            self._end = int(msg.count)
            self._drain()

    def _heard(self) -> None:
        """Something arrived: the quiet-time clock of the signals timeout restarts."""
        self._quiet_since, self._armed = time.monotonic(), False

    def _on_quiet(self) -> None:
        """Timer: a frame still waiting for signals after the quiet timeout has none."""
        if not (self.ready and self.has_signals and self.frames
                and min(self.frames) not in self.signals):
            self._armed = False
            return
        if time.monotonic() - self._quiet_since < self.config.nodes.signals_timeout_s:
            return
        if not self._armed:
            self._armed = True  # confirm on the next tick, after what is already queued
            return
        self._drain(timed_out=True)

    def _drain(self, timed_out: bool = False) -> None:
        """Build from every waiting frame whose inputs are complete, oldest first."""
        while self.ready and self.frames:
            t = min(self.frames)
            signals, age = self.signals.pop(t, None), None
            if self.has_signals and signals is None:
                why = self._missing(t, timed_out)
                if why is None:
                    break
                timed_out = False  # the timeout is for the oldest frame only
                signals, age = self._last_known(t, why)
                if signals is None:
                    self.frames.pop(t)
                    self._done(t)
                    continue
            msg, frame, intents = self.frames.pop(t)
            if signals is not None and age is None:
                self._known = (t, signals)  # the frame's own: the last known from now on
            queued = False
            try:
                queued = self._build(msg, frame, intents, signals, age)
            except Exception as exc:  # noqa: BLE001 -- log, count, go on with the next frame
                self.reject(TOPIC_AGENTS, msg, exc)
            self._done(t, counted=queued)
        self._check_end()

    def _missing(self, t: float, timed_out: bool) -> str | None:
        """Why the signals of the frame at ``t`` will not come (None: they may still come)."""
        if self._newest_signals > t:
            return f"the signals of t={self._newest_signals:.3f} s came first"
        if timed_out:
            return f"nothing arrived for {self.config.nodes.signals_timeout_s:g} s"
        return None

    def _last_known(self, t: float, why: str):
        """Apply ``signals_policy`` to the frame at ``t`` whose signals are missing: the
        (last known ``SignalState``, its age [s]) to build it with, or (None, None) to skip
        it (policy ``skip``, or no signals known yet)."""
        policy = self.config.nodes.signals_policy
        self.stats["missing"] += 1
        if policy == "last_known" and self._known is not None:
            self.stats["last_known"] += 1
            known_t = self._known[0]
            action = f"built with the last known signals of t={known_t:.3f} s"
            result = self._known[1], t - known_t
        else:
            self.stats["skipped"] += 1
            action = "frame skipped" + ("" if policy == "skip" else " (no signals known yet)")
            result = None, None
        self.get_logger().warning(
            f"missing signals on {TOPIC_SIGNALS} for the frame at t={t:.3f} s ({why}): "
            f"{action} [missing-signals, policy {policy}]")
        return result

    def _done(self, t: float, counted: bool = False) -> None:
        """The frame at ``t`` is handled: count it, drop signals of frames that never came
        (``counted``: a worker builds it; its games are counted when they come back)."""
        self.last_time = max(self.last_time, t)
        self.frames_done += 1
        if not counted:
            self._count_frame()
        for stamp in [s for s in self.signals if s <= t]:
            del self.signals[stamp]
            self.stats["unpaired"] += 1
            self.get_logger().warning(f"signals on {TOPIC_SIGNALS} at t={stamp:.3f} s have no "
                                      f"frame (frames went on to t={t:.3f} s) [unpaired-signals]")
        self._heard()

    def _count_frame(self) -> None:
        """A frame handled without building: its ``games_by_frame`` entry (with workers, in
        order behind the frames still being built)."""
        if self.pool is None:
            self.games_by_frame.append(self.games_sent)
        else:
            self.pool.done()

    def _on_built(self, future, msg) -> None:
        """With workers, in frame order: publish a frame's games, CDR bytes as they came
        (or reject the frame, ``msg``)."""
        try:
            result = future.result()
            if result is not None:  # (None: a frame handled without building)
                games, error = result
                for game in games:
                    self._publish(game)
                if error is not None:
                    self.reject(TOPIC_AGENTS, msg, _worker_error(error, msg))
        except Exception as exc:  # noqa: BLE001 -- the worker died: log, count, go on
            self.reject(TOPIC_AGENTS, msg, exc)
        finally:
            self.games_by_frame.append(self.games_sent)
            self._check_end()

    def _publish(self, game) -> None:
        """Publish one ``HierGameSet`` (a message, or with workers its CDR bytes)."""
        self.games_pub.publish(game)
        self.games_sent += 1

    def _check_end(self) -> None:
        """After the replay's end and all its frames: the end of the games stream."""

        if self._end is not None and self.frames_done >= self._end and not self._ended \
                and (self.pool is None or not self.pool.pending):
            self._ended = True
            self.games_pub.release()
            self.end_pub.publish(stream_end_to_msg("game_builder", TOPIC_GAMES,
                                                   self.games_sent, self.last_time))
            counts = ", ".join(f"{k} {v}" for k, v in self.stats.items())
            self.get_logger().info(f"end of stream: {self.frames_done} frames, "
                                   f"{self.games_sent} games; signals: {counts}")

    def _build(self, msg, frame, intents, signals, age: float | None) -> bool:
        """Games of one frame with its ``SignalState`` (or the last known one, ``age`` s old);
        True if a worker builds them (they are published when they come back)."""
        used = signals.aged(frame.t) if age is not None else signals
        if self.pool is not None:
            self.pool.submit(_build_frame, frame, intents, used, age, self.ego, tag=msg)
            return True
        games, error = build_frame(self.builder, frame, intents, used, age, self.ego,
                                   self._publish, catch_all=False)
        for game in games:
            self._publish(game)
        if error is not None:
            raise _worker_error(error, msg)
        return False


def _live_builder(map_path: str, origin, tag: str, config) -> LiveGameBuilder:
    imap = IntersectionMap.load(map_path, dataclasses.replace(config.map, origin=origin))
    return LiveGameBuilder(imap, tag, config.builder)


def build_frame(builder: LiveGameBuilder, frame, intents, signals, age, ego: int,
                emit=None, catch_all: bool = True) -> tuple[list, tuple | None]:
    """Add one frame to ``builder``: (its ``HierGameSet`` messages, the error or None).  With
    ``ego`` >= 0 its own game goes to ``emit`` (or first into the list) as soon as it is
    built.  The error is picklable: ("stream", detail, agent_id, field, reason) for a
    :class:`StreamError`, ("value" | "other", text) for another exception (``catch_all``;
    else it is raised)."""
    early: list = []

    def publish(built) -> None:
        (emit or early.append)(_game_msg(built, age))

    try:
        rest = builder.add(frame, intents, signals, *((ego, publish, True) if ego >= 0 else ()))
    except StreamError as exc:
        return early, ("stream", exc.detail, exc.agent_id, exc.field, exc.reason)
    except Exception as exc:  # noqa: BLE001 -- the node rejects the frame
        if not catch_all:
            raise
        return early, ("value" if isinstance(exc, ValueError) else "other", str(exc))
    return early + [_game_msg(built, age) for built in rest], None


def _game_msg(built, age):
    meta = built.meta
    dropped = [f"{d.agent_id}:{d.manoeuvre}: {d.reason}" for d in meta.dropped]
    return game_set_to_msg(built.specs, GameInfo.from_meta(meta), meta.left_out, dropped, age)


def _worker_error(error: tuple, msg) -> Exception:
    """The exception of a :func:`build_frame` error, located in ``msg`` (:func:`_located`)."""
    if error[0] == "stream":
        detail, agent_id, field, reason = error[1:]
        return _located(StreamError(detail, agent_id=agent_id, field=field, reason=reason), msg)
    return (ValueError if error[0] == "value" else RuntimeError)(error[1])


_WORKER: dict = {}


def _init_worker(map_path: str, origin, tag: str, config) -> None:
    """Worker process set-up: load the map, start the builder (once), warm up
    (:func:`.common.warm_up_game_set`)."""
    _WORKER["builder"] = _live_builder(map_path, origin, tag, config)
    serialized(warm_up_game_set())


def _build_frame(frame, intents, signals, age, ego: int):
    """In the worker: :func:`build_frame` on its builder, the games as CDR bytes."""
    games, error = build_frame(_WORKER["builder"], frame, intents, signals, age, ego)
    return [serialized(game) for game in games], error


def _located(exc, msg) -> ValueError:
    """A :class:`StreamError` about one agent as a ``MessageError`` naming its field in the
    message (``agents[3].route[1]``), so the log line says topic, stamp, field and reason."""

    if exc.agent_id is None:
        return exc
    index = next((k for k, a in enumerate(msg.agents) if a.id == exc.agent_id), None)
    if index is None:
        return exc
    field = f"agents[{index}]" + (f".{exc.field}" if exc.field else "")
    return MessageError("hiergame_msgs/msg/AgentStateArray", field,
                        f"{exc.detail} [{exc.reason}]")


def main(argv=None) -> int:
    """Entry point of ``ros2 run hiergame_planner game_builder``."""
    return spin_node(GameBuilderNode, argv)


if __name__ == "__main__":
    sys.exit(main())
