"""``ros2 run hiergame_planner game_builder``: the games of every planning step.

DESIGN.md 1, 4-6; paper, "Game Structure".  Subscribes ``/hiergame/dataset`` (the map to load
and the S(1+G) seed tag), ``/hiergame/agents`` and ``/hiergame/signals``; feeds each frame
into :class:`hiergame_planner.scene.live.LiveGameBuilder` and, at every planning step (each
1 s of sim time), publishes one ``HierGameSet`` per subject vehicle on ``/hiergame/games``:
the N-player 2-level game under every sampling scheme.  Frames are processed in stamp order
once the dataset info (and, with signals, the frame's signal states) is there.  After the
replay's end of stream and all its frames, it sends its own ``/hiergame/end``.
"""
from __future__ import annotations

import dataclasses
import sys

from .common import (TOPIC_AGENTS, TOPIC_DATASET, TOPIC_END, TOPIC_GAMES, TOPIC_SIGNALS,
                     PipelineNode, latched_qos, spin_node)


class GameBuilderNode(PipelineNode):
    """Thin adapter: messages in, :class:`LiveGameBuilder` games out."""

    SECTIONS = ("builder", "horizon", "map")

    def __init__(self, **kwargs):
        super().__init__("game_builder", **kwargs)
        from hiergame_msgs import msg as M

        self.builder = None
        self.frames: dict[float, object] = {}  # stamp -> AgentStateArray waiting
        self.signals: dict[float, object] = {}
        self.has_signals = False
        self.frames_done = 0
        self.last_time = 0.0  # stamp of the latest frame processed
        self.games_sent = 0
        self._end: int | None = None
        self._ended = False
        self.games_pub = self.gated(M.HierGameSet, TOPIC_GAMES)
        self.end_pub = self.create_publisher(M.StreamEnd, TOPIC_END, latched_qos())
        self.subscribe(M.DatasetInfo, TOPIC_DATASET, self.on_dataset, latched_qos())
        self.subscribe(M.AgentStateArray, TOPIC_AGENTS, self.on_agents)
        self.subscribe(M.TrafficSignalArray, TOPIC_SIGNALS, self.on_signals)
        self.subscribe(M.StreamEnd, TOPIC_END, self.on_end, latched_qos(16))

    def on_dataset(self, msg) -> None:
        """Load the map of the replayed dataset (once)."""
        from ..scene.lanelet_map import IntersectionMap
        from ..scene.live import LiveGameBuilder

        if self.builder is not None:
            return
        imap = IntersectionMap.load(msg.map_path, dataclasses.replace(
            self.config.map, origin=(msg.origin_lat, msg.origin_lon)))
        self.builder = LiveGameBuilder(imap, msg.tag, self.config.builder)
        self.has_signals = bool(msg.has_signals)
        self.get_logger().info(f"building games of {msg.source} (tag {msg.tag})")
        self._drain()

    def on_agents(self, msg) -> None:
        from hiergame_msgs_py.convert import from_stamp

        self.frames[from_stamp(msg.header.stamp)] = msg
        self._drain()

    def on_signals(self, msg) -> None:
        from hiergame_msgs_py.convert import from_stamp

        self.signals[from_stamp(msg.header.stamp)] = msg
        self._drain()

    def on_end(self, msg) -> None:
        if msg.node == "replay_node":
            self._end = int(msg.count)
            self._drain()

    def _drain(self) -> None:
        """Build from every waiting frame whose inputs are complete, oldest first."""
        while self.builder is not None and self.frames:
            t = min(self.frames)
            if self.has_signals and t not in self.signals:
                break
            msg, signals = self.frames.pop(t), self.signals.pop(t, None)
            self.last_time = max(self.last_time, t)
            try:
                self._build(msg, signals)
            except Exception as exc:  # noqa: BLE001 -- log, count, go on with the next frame
                self.reject(TOPIC_AGENTS, msg, exc)
            self.frames_done += 1
        if self._end is not None and self.frames_done >= self._end and not self._ended:
            from hiergame_msgs_py.convert import stream_end_to_msg

            self._ended = True
            self.games_pub.release()
            self.end_pub.publish(stream_end_to_msg("game_builder", TOPIC_GAMES,
                                                   self.games_sent, self.last_time))

    def _build(self, msg, signals_msg) -> None:
        from hiergame_msgs_py.convert import (frame_from_msg, game_set_to_msg, intents_from_msg,
                                              signals_from_msg)
        from hiergame_msgs_py.records import GameInfo

        from ..scene.live import SignalState

        frame = frame_from_msg(msg)
        intents = intents_from_msg(msg)
        signals = None
        if signals_msg is not None:
            snap = signals_from_msg(signals_msg)
            signals = SignalState(snap.t, snap.states, snap.next_changes)
        for built in self.builder.add(frame, intents, signals):
            meta = built.meta
            dropped = [f"{d.agent_id}:{d.manoeuvre}: {d.reason}" for d in meta.dropped]
            self.games_pub.publish(game_set_to_msg(built.specs, GameInfo.from_meta(meta),
                                                   meta.left_out, dropped))
            self.games_sent += 1


def main(argv=None) -> int:
    """Entry point of ``ros2 run hiergame_planner game_builder``."""
    return spin_node(GameBuilderNode, argv)


if __name__ == "__main__":
    sys.exit(main())
