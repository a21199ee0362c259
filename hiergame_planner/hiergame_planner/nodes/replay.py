"""``ros2 run replay replay_node``: publishes a dataset's agent states, frame by frame.

DESIGN.md 1: the source of the pipeline.  Parameters: ``dataset`` (``default`` or
``interaction:DIR[#REC]``), ``rate`` (real-time factor, e.g. ``"1.0"``, or ``"max"``: as fast
as the consumers keep up -- the streams are reliable with deep histories, so nothing is lost),
``start``/``end`` (window [s], -1 = whole recording), ``loop`` (replay the window again and
again, each pass shifted in time and agent ids so the stream stays monotonic), ``config``.

Publishes ``/clock`` (sim time), ``/hiergame/dataset`` (what is replayed; transient local),
``/hiergame/map_markers`` (lanelets and crosswalks for RViz/Foxglove; transient local),
``/hiergame/agent_markers`` (a box per agent and frame),
``/hiergame/agents`` (one ``AgentStateArray`` per 10 Hz frame, each vehicle state with its
dataset-derived intent: route, matched lanelet, arc length -- the same matching the batch
builder does), ``/hiergame/signals`` (one ``TrafficSignalArray`` per frame, when the dataset
has signals) and ``/hiergame/end`` after the last frame.

The harness (:mod:`hiergame_planner.harness`) calls :meth:`ReplayNode.publish_next` itself
(``rate = "step"``); otherwise a timer does.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time

from hiergame_msgs import msg as M
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from hiergame_data.catalog import open_dataset
from hiergame_data.dataset import FRAME_PERIOD, FRAME_RATE
from hiergame_planner.msgs.convert import (dataset_info_to_msg, frame_to_msg, signals_to_msg,
                                           stream_end_to_msg)
from hiergame_planner.msgs.records import SignalSnapshot
from hiergame_planner.nodes.common import (TOPIC_AGENTS, TOPIC_AGENT_MARKERS, TOPIC_CLOCK,
                                           TOPIC_DATASET, TOPIC_END, TOPIC_MARKERS, TOPIC_SIGNALS,
                                           PipelineNode, latched_qos, spin_node, stream_qos)
from hiergame_planner.nodes.markers import agent_markers, map_markers
from hiergame_planner.scene.builder import dataset_tag
from hiergame_planner.scene.lanelet_map import IntersectionMap
from hiergame_planner.scene.live import intent_at, track_matches

_LOOP_ID_OFFSET = 100000


class ReplayNode(PipelineNode):
    """Replays one recording window (see the module docstring)."""

    SECTIONS = ("reader", "map", "builder", "horizon")

    def __init__(self, **kwargs):
        super().__init__("replay_node", **kwargs)

        self.M = M
        self.dataset = self.declare_value("dataset", "default",
                                          "default, interaction:DIR or interaction:DIR#REC")
        self.rate = str(self.declare_value(
            "rate", "max", "real-time factor (e.g. 1.0), 'max', or 'step' (harness)",
            any_type=True))
        start = self.declare_float("start", -1.0, "window start [s] (-1: beginning)", -1.0, 1e7)
        end = self.declare_float("end", -1.0, "window end [s] (-1: end)", -1.0, 1e7)
        self.loop = bool(self.declare_value("loop", False, "replay the window again and again"))
        self.wait_for = self.declare_int("wait_for_subscribers", 1,
                                         "subscribers of /hiergame/agents to wait for", 0, 100)
        self._load(None if start < 0 else start, None if end < 0 else end)
        # as deep as the other streams: a recorder that falls behind at rate max loses none
        self.clock_pub = self.create_publisher(Clock, TOPIC_CLOCK, stream_qos(self.qos_depth))
        self.agents_pub = self.create_publisher(M.AgentStateArray, TOPIC_AGENTS,
                                                stream_qos(self.qos_depth))
        self.signals_pub = self.create_publisher(M.TrafficSignalArray, TOPIC_SIGNALS,
                                                 stream_qos(self.qos_depth))
        self.end_pub = self.create_publisher(M.StreamEnd, TOPIC_END, latched_qos())
        self.info_pub = self.create_publisher(M.DatasetInfo, TOPIC_DATASET, latched_qos())
        self.markers_pub = self.create_publisher(MarkerArray, TOPIC_MARKERS, latched_qos())
        self.agent_markers_pub = self.create_publisher(MarkerArray, TOPIC_AGENT_MARKERS,
                                                       stream_qos(self.qos_depth))
        self.info_pub.publish(self._info())
        self.markers_pub.publish(map_markers(self.imap))
        self.sent = 0
        self._k, self._pass, self._ended = 0, 0, False
        self._t0_wall: float | None = None
        if self.rate != "step":
            period = 0.001 if self.rate == "max" else FRAME_PERIOD / self._factor()
            self.timer = self.create_timer(period, self._tick)

    def _factor(self) -> float:
        try:
            factor = float(self.rate)
        except ValueError:
            factor = math.nan
        if not factor > 0:
            raise ValueError(f"parameter rate: {self.rate!r} is not a positive real-time "
                             "factor, 'max' or 'step'")
        return factor

    # ------------------------------------------------------------------ data
    def _load(self, start: float | None, end: float | None) -> None:
        """Open the dataset, cut the window, match every vehicle track (intent)."""



        cfg = self.config
        full = open_dataset(self.dataset, config=cfg.reader)
        self.recording = full.window(start, end)
        self.frames = list(self.recording.frames())
        if not self.frames:
            raise ValueError(f"dataset {self.dataset}: no frame in the window {start}..{end} s")
        self.imap = IntersectionMap.load(self.recording.map_path, dataclasses.replace(
            cfg.map, origin=tuple(self.recording.map_origin)))
        self.tag = dataset_tag(self.recording)
        self.matches = track_matches(self.imap, self.recording.vehicles(), cfg.builder.match)
        self.duration = self.frames[-1].t - self.frames[0].t + FRAME_PERIOD
        self.get_logger().info(f"replaying {self.recording}: {len(self.frames)} frames, "
                               f"{self.frames[0].t:.1f}..{self.frames[-1].t:.1f} s")

    def _info(self):
        msg = dataset_info_to_msg(self.dataset, self.tag, str(self.recording.map_path),
                                  self.recording.map_origin, self.frames[0].t,
                                  self.frames[-1].t, len(self.frames))
        msg.has_signals = self.recording.signals is not None
        return msg

    def frame_messages(self, k: int, shift: int = 0):
        """The ``AgentStateArray`` (with intents) and ``TrafficSignalArray`` of frame k."""


        frame = self.frames[k]
        intents = {st.agent_id: intent_at(self.matches[st.agent_id], self.recording.track(
            st.agent_id).index_of(frame.frame_id)) for st in frame.agents
            if st.agent_id in self.matches}
        if shift:
            span = self.frames[-1].frame_id - self.frames[0].frame_id + 1
            frame, intents = _shifted(frame, intents, shift, span)
        agents = frame_to_msg(frame, intents)
        signals = None
        if self.recording.signals is not None:
            snap = SignalSnapshot.from_timeline(self.recording.signals, self.frames[k].t)
            signals = signals_to_msg(SignalSnapshot(frame.t, snap.states, snap.next_changes))
        return agents, signals

    # ------------------------------------------------------------------ publishing
    def ready(self) -> bool:
        """The consumers are matched (discovery done) or none are awaited."""
        return self.agents_pub.get_subscription_count() >= self.wait_for

    def publish_next(self) -> bool:
        """Publish the next frame (signals first, then /clock, then agents); False at the end."""

        if self._k >= len(self.frames):
            if not self.loop:
                self.publish_end()
                return False
            self._k, self._pass = 0, self._pass + 1
        shift = self._pass
        agents, signals = self.frame_messages(self._k, shift)
        if signals is not None:
            self.signals_pub.publish(signals)
        self.clock_pub.publish(Clock(clock=agents.header.stamp))
        self.agents_pub.publish(agents)
        self.agent_markers_pub.publish(agent_markers(agents))
        self._k += 1
        self.sent += 1
        return True

    def publish_end(self) -> None:
        """The end of the stream (once): how many frames were published."""

        if not self._ended:
            self._ended = True
            self.end_pub.publish(stream_end_to_msg("replay_node", TOPIC_AGENTS, self.sent,
                                                   self.frames[-1].t))
            self.get_logger().info(f"replay finished: {self.sent} frames published")

    def _tick(self) -> None:
        if self._ended or not self.ready():
            return
        if self.rate == "max":
            self.publish_next()
            return
        now = time.monotonic()
        self._t0_wall = self._t0_wall if self._t0_wall is not None else now
        due = int((now - self._t0_wall) * self._factor() / FRAME_PERIOD) + 1
        while self.sent < due and self.publish_next():
            pass


def _shifted(frame, intents, k: int, span: int):
    """Frame and intents of loop pass ``k``: ``k * span`` frames later, vehicle ids offset."""


    def new_id(aid: str) -> str:
        return str(int(aid) + k * _LOOP_ID_OFFSET) if aid.isdigit() else f"{aid}~{k}"

    frame_id = frame.frame_id + k * span
    t = frame_id / FRAME_RATE
    agents = tuple(dataclasses.replace(a, agent_id=new_id(a.agent_id), t=t) for a in frame.agents)
    return (dataclasses.replace(frame, frame_id=frame_id, t=t, agents=agents),
            {new_id(aid): i for aid, i in intents.items()})


def main(argv=None) -> int:
    """Entry point of ``ros2 run replay replay_node``."""

    return spin_node(ReplayNode, argv)


if __name__ == "__main__":
    sys.exit(main())
