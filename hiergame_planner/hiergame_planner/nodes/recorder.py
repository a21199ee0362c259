"""``ros2 run hiergame_planner recorder``: labels, errors, estimation, and the MCAP log.

DESIGN.md 1, 9-11.  Records every pipeline topic, as received (CDR bytes), into a
rosbag2-compatible MCAP directory (parameter ``out``) with
:class:`hiergame_msgs_py.mcap_io.BagWriter` (chunks flushed every second of data and of wall
time, so a SIGKILL loses about a second).  It also feeds frames, games and decisions into
:class:`hiergame_planner.estimation.stream.EvaluationStream`: once a game's horizon has passed
it labels every player's observed manoeuvre from its real track and publishes (and records) a
``GameEvaluation`` per labelled player on ``/hiergame/evaluation`` with every model's error
Delta-u.  When all streams have ended (the replay's, the builder's and the solver's
``/hiergame/end`` counts are all received) -- or on shutdown -- it fits lambda per model and
state, AIC, the held-out log-likelihood and the confusion matrices
(:func:`~hiergame_planner.estimation.results.evaluate_table`, as ``hiergame evaluate`` does),
publishes and records the ``EvaluationSummary`` (``final`` true), writes the report files into
``out/report``, closes the bag and logs a summary.  While the pipeline runs it also publishes
(and records) a running ``EvaluationSummary`` (``final`` false) on the same topic every
``summary_every_games`` labelled games (default ``nodes.summary_every_games``; 0 = none): per
model the headline lambda over the rows so far with its SE, n and zeros
(:func:`~hiergame_planner.estimation.evaluation.running_lambdas`, the ``fit_rate`` the final
headline uses, kept up to date by
:class:`~hiergame_planner.estimation.evaluation.RunningLambdas` from the rows labelled since
the last summary), everything else NaN or empty -- what the Foxglove layout plots over time.

It also publishes (and records) ``/hiergame/game_markers``: for the subject of each game its
options coloured by the models' choices when the decisions arrive, and again with the observed
track once the game is labelled (:mod:`hiergame_planner.foxglove.game_view`).  With
``foxglove_port`` > 0 (``hiergame run --foxglove``) it serves every topic it records, as the
same CDR bytes with the MCAP's schemas and log times, on a Foxglove WebSocket server
(:class:`hiergame_planner.foxglove.bridge.FoxgloveBridge`; never blocking, drops counted in
the end-of-run log).

Parameter ``hold`` (the harness, issue 11): the messages a handler uses (frames, games,
decisions, ends) and the stampless stream messages (agent and plan markers, the plan) are held
on arrival and handled -- and the stampless ones written, at the frame's time -- only when
:meth:`RecorderNode.release` is called for a frame, in a canonical order (stamp, then
frames, games, decisions, then arrival order within a topic; the ends last).  So when the
nodes upstream run ahead (worker processes), the evaluations, summaries and game markers the
recorder makes, and every log time, are those of the lock-step run: the bag does not depend
on timing.  (The bag itself is rewritten in canonical order on close, so arrival order
between topics never mattered for it.)
"""
from __future__ import annotations

import dataclasses
import itertools
import math
import sys
from collections import deque
from pathlib import Path
from typing import Mapping

from hiergame_msgs import msg as M
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from hiergame_msgs_py.mcap_io import BagWriter, WriterConfig, type_name_of
from hiergame_planner.msgs.convert import (decisions_from_msg, evaluation_to_msg, frame_from_msg,
                                           game_set_from_msg, make_header, summary_to_msg)
from hiergame_planner.msgs.records import EvaluationRecord, EvaluationSummaryRecord
from hiergame_planner.msgs.wire import cdr_decoder

from ..estimation.config import EstimationError
from ..estimation.errors import ERROR_COLUMNS
from ..estimation.evaluation import RunningLambdas
from ..estimation.results import evaluate_table
from ..estimation.stream import EvaluationStream, PendingGame
from ..foxglove.game_view import game_view
from ..report import write_report
from ..report_worker import FigureWorker
from .common import (TOPIC_AGENTS, TOPIC_AGENT_MARKERS, TOPIC_CLOCK, TOPIC_DATASET,
                     TOPIC_DECISIONS, TOPIC_END, TOPIC_EVALUATION, TOPIC_GAME_MARKERS,
                     TOPIC_GAMES, TOPIC_MARKERS, TOPIC_PLAN, TOPIC_PLAN_MARKERS, TOPIC_SIGNALS,
                     TOPIC_SUMMARY, PipelineNode, latched_qos, serialized, spin_node, stamp_of,
                     stamp_reader, stream_qos)
from .markers import game_markers

#: The node whose end of stream says how many messages of a topic to expect.
_ENDS = {"replay_node": TOPIC_AGENTS, "game_builder": TOPIC_GAMES, "solver": TOPIC_DECISIONS}
#: Topics published once (transient local); the live view re-sends them to late subscribers.
_LATCHED = (TOPIC_DATASET, TOPIC_MARKERS, TOPIC_SUMMARY)
#: ``hold``: the topics whose handling waits for ``release``, in their canonical order at one
#: stamp (the ends are handled after everything else).
_HELD = {TOPIC_AGENTS: 0, TOPIC_GAMES: 1, TOPIC_DECISIONS: 2, TOPIC_END: 3}
#: The inputs decoded from their CDR bytes into light messages (issue 11), not by rclpy.
_LIGHT = (TOPIC_AGENTS, TOPIC_GAMES, TOPIC_DECISIONS)



class RecorderNode(PipelineNode):
    """Thin adapter: messages in, ``EvaluationStream`` and ``BagWriter`` do the work."""

    SECTIONS = ("estimation", "builder", "horizon", "utility", "solver", "labels")

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        self.out = Path(str(self.declare_value("out", "out/bag", "output bag directory")))
        self.exit_when_done = bool(self.declare_value(
            "exit_when_done", True, "shut down once every stream has ended and is recorded"))
        self.write_report = bool(self.declare_value(
            "report", True, "write the study's report files into <out>/report at the end"))
        self.summary_every = self.declare_int(
            "summary_every_games", self.config.nodes.summary_every_games,
            "publish a running evaluation summary (headline lambda so far, final false) every "
            "this many labelled games (0 = only the final summary)", 0, 10 ** 9)
        wall = bool(self.declare_value("wall_clock_flush", True,
                                       "flush chunks on a wall-clock timer too (crash safety)"))
        self.hold = bool(self.declare_value(
            "hold", False, "handle inputs only when released frame by frame (the harness's "
            "deterministic pipelined run; module docstring)"))
        self.bag = BagWriter(self.out, WriterConfig(wall_clock_flush=wall))
        #: renders most report figures while close sorts the bag (started now: its imports)
        self.figures = FigureWorker() if self.write_report else None
        self.stream = EvaluationStream(self.config.estimation, self.config)
        self.rates = RunningLambdas(self.config.estimation)  # the running summaries' fits
        self.dataset = ""
        self.finished = False
        self.closed = False
        self.seen = {TOPIC_AGENTS: 0, TOPIC_GAMES: 0, TOPIC_DECISIONS: 0}
        self.ends: dict[str, int] = {}
        self.evaluations = 0
        self.labelled = 0  # games that added errors rows (``games_used``)
        self.rows = 0  # errors rows of those games
        self.running = 0  # running summaries published
        self.summary = None
        self.result = None
        self._now = 0.0  # data time of what has been handled (with hold: released)
        self._latest = 0.0  # latest stamp received
        self._earliest = math.inf  # earliest stamp received
        #: hold: (key, stamp, topic, handler, msg) waiting; stampless messages per topic
        self._held: list = []
        self._seq = itertools.count()
        self._stampless: dict[str, deque] = {}
        self._taken: dict[str, int] = {}
        #: stamps of the frames (``/hiergame/agents``) in arrival order
        self.frame_stamps: list[float] = []
        #: stampless messages (a latched map) that came before any data time: written at the
        #: first data time, so that a bag's log times do not depend on which came first
        self._early: list[tuple[str, str, bytes]] = []
        self.eval_pub = self.create_publisher(M.GameEvaluation, TOPIC_EVALUATION,
                                              stream_qos(self.qos_depth))
        self.summary_pub = self.create_publisher(M.EvaluationSummary, TOPIC_SUMMARY,
                                                 latched_qos())
        self.game_markers_pub = self.create_publisher(MarkerArray, TOPIC_GAME_MARKERS,
                                                      stream_qos(self.qos_depth))
        self._views: dict[str, object] = {}  # game_id -> S(1) spec and time, until decided
        self.live = None
        self.live_stats = None
        handlers = {TOPIC_AGENTS: self.on_agents, TOPIC_GAMES: self.on_games,
                    TOPIC_DECISIONS: self.on_decisions, TOPIC_END: self.on_end,
                    TOPIC_DATASET: self.on_dataset}
        latched = {TOPIC_DATASET, TOPIC_MARKERS}
        inputs = ((TOPIC_CLOCK, Clock), (TOPIC_DATASET, M.DatasetInfo),
                  (TOPIC_MARKERS, MarkerArray), (TOPIC_AGENTS, M.AgentStateArray),
                  (TOPIC_SIGNALS, M.TrafficSignalArray), (TOPIC_GAMES, M.HierGameSet),
                  (TOPIC_DECISIONS, M.DecisionArray), (TOPIC_PLAN, M.AgentDecision),
                  (TOPIC_END, M.StreamEnd), (TOPIC_AGENT_MARKERS, MarkerArray),
                  (TOPIC_PLAN_MARKERS, MarkerArray))
        self._start_live(dict(inputs) | {TOPIC_EVALUATION: M.GameEvaluation,
                                         TOPIC_SUMMARY: M.EvaluationSummary,
                                         TOPIC_GAME_MARKERS: MarkerArray})
        for topic, msg_type in inputs:
            self._record(topic, msg_type, handlers.get(topic),
                         latched_qos() if topic in latched else latched_qos(16)
                         if topic == TOPIC_END else stream_qos(self.qos_depth))

    def _start_live(self, topics: dict) -> None:
        """``foxglove_port`` > 0: serve every recorded topic live (an error if the port is
        taken, before anything is recorded)."""
        cfg = self.config.foxglove
        port = self.declare_int("foxglove_port", cfg.port,
                                "Foxglove WebSocket port serving every recorded topic live "
                                "(0 = off; hiergame run --foxglove)", 0, 65535)
        host = str(self.declare_value("foxglove_host", cfg.host,
                                      "interface the Foxglove server binds"))
        if port:
            from ..foxglove.bridge import FoxgloveBridge  # lazy: start-up (foxglove-sdk, only with the live view on)

            self.live = FoxgloveBridge(dataclasses.replace(cfg, port=port, host=host),
                                       {t: type_name_of(k) for t, k in topics.items()}, _LATCHED)
            self.get_logger().info(f"Foxglove live view on ws://{self.live.address}")

    # ------------------------------------------------------------------ recording
    def _record(self, topic: str, msg_type: type, handler, qos) -> None:
        """Subscribe raw: write the CDR bytes as they came, then hand the message on.  A
        topic without a handler is not decoded at all when its stamp can be read from the
        bytes (:func:`~.common.stamp_reader`); the big inputs (``_LIGHT``) are decoded into
        light messages (:mod:`hiergame_planner.msgs.wire`), not by rclpy."""
        name = type_name_of(msg_type)
        read_stamp = stamp_reader(msg_type) if handler is None else None

        def callback(msg, data: bytes) -> None:
            t = stamp_of(msg) if msg is not None else read_stamp(data)
            if t is not None:
                self._earliest = min(self._earliest, t)
                self._latest = max(self._latest, t)
                self._now = self._now if self.hold else self._latest
                if topic == TOPIC_AGENTS:
                    self.frame_stamps.append(t)
            if self.hold and t is None and topic not in _LATCHED:
                self._stampless.setdefault(topic, deque()).append((name, data))
                return
            if not self.closed:
                if t is None and not self._timed:
                    self._early.append((topic, name, data))
                else:
                    self._flush_early()
                    self._write_bytes(topic, name, data, t if t is not None else
                                      self._stampless_time())
            if self.hold and topic in _HELD:
                key = (math.inf if topic == TOPIC_END else t, _HELD[topic], next(self._seq))
                self._held.append((key, t, topic, handler, msg))
                return
            try:
                if handler is not None:
                    handler(msg)
            finally:
                self._check_done()

        decode = cdr_decoder(msg_type) if topic in _LIGHT else read_stamp is None
        self.subscribe(msg_type, topic, callback, qos, raw=True, decode=decode)

    def release(self, until: float, at: float | None = None,
                counts: Mapping[str, int] | None = None) -> int:
        """``hold``: write the first ``counts[topic]`` stampless messages of each topic (in
        total, over all calls) at data time ``at``, then handle every held message stamped
        up to ``until`` in canonical order (module docstring); how many were handled.
        ``until`` = inf: everything, the ends too."""
        for topic, n in (counts or {}).items():
            queue, name = self._stampless.get(topic, deque()), None
            while self._taken.get(topic, 0) < n and queue:
                name, data = queue.popleft()
                self._taken[topic] = self._taken.get(topic, 0) + 1
                if not self.closed:
                    self._flush_early()
                    self._write_bytes(topic, name, data, self._latest if at is None else at)
        ready = sorted((h for h in self._held if h[0][0] <= until), key=lambda h: h[0])
        self._held = [h for h in self._held if h[0][0] > until]
        for _, t, topic, handler, msg in ready:
            self._now = max(self._now, t)
            try:
                handler(msg)
            except Exception as exc:  # noqa: BLE001 -- as the subscription guard does
                self.reject(topic, msg, exc)
            finally:
                self._check_done()
        return len(ready)

    def _write_bytes(self, topic: str, name: str, data: bytes, t: float) -> None:
        """Write received CDR bytes at data time ``t`` and serve them live."""
        self.bag.add_topic(topic, name)
        t_ns = int(round(t * 1e9))
        self.bag.write(topic, data, t_ns)
        if self.live is not None:
            self.live.publish(topic, data, t_ns)
            if topic == TOPIC_CLOCK:
                self.live.clock(t_ns)

    def _flush_early(self) -> None:
        """Write the stampless messages held back until the first data time (a fixed
        topic order: which latched message came first does not matter)."""
        early, self._early = sorted(self._early, key=lambda e: e[0]), []
        for topic, name, data in early:
            self._write_bytes(topic, name, data, self._stampless_time())

    def _stampless_time(self) -> float:
        """The data time at which a stampless message written on arrival is logged (with
        ``hold`` only the latched ones are: the map's markers): the latest data time, or with
        ``hold`` the earliest, so that it does not depend on how many frames came first
        (pipelined, the replay runs ahead: the markers were once logged at the second frame's
        time)."""
        return self._earliest if self.hold and self._timed else self._latest

    @property
    def _timed(self) -> bool:
        """A stamped message has been received (there is a data time)."""
        return self._earliest < math.inf

    def _emit(self, publisher, topic: str, msg, time: float | None = None) -> None:
        """Publish a message of this node and record (and serve live) it, at its stamp or
        ``time``: serialised once, the same CDR bytes published and written (a MarkerArray's
        conversion to C costs milliseconds), cut to the message's own length
        (:func:`.common.serialized`, which also zeroes the padding the bag would zero)."""
        data = serialized(msg)
        publisher.publish(data)
        if not self.closed:
            t = time if time is not None else stamp_of(msg) or 0.0
            t_ns = int(round(t * 1e9))
            self.bag.add_topic(topic, type_name_of(msg))
            self.bag.write(topic, data, t_ns, already_canonical=True)
            if self.live is not None:
                self.live.publish(topic, data, t_ns)

    # ------------------------------------------------------------------ inputs
    def on_dataset(self, msg) -> None:
        self.dataset = msg.source

    def on_agents(self, msg) -> None:
        self.seen[TOPIC_AGENTS] += 1
        self.stream.add_frame(frame_from_msg(msg))
        self._advance()

    def on_games(self, msg) -> None:


        self.seen[TOPIC_GAMES] += 1
        specs, info = game_set_from_msg(msg)
        n = next(iter(specs.values())).n_agents
        self._views[info.game_id] = (next(iter(specs.values())), info.time)
        self.stream.add_game(PendingGame(info.game_id, info.time, specs,
                                         info.factors or (None,) * n,
                                         info.label_contexts or (None,) * n))
        self._advance()

    def on_decisions(self, msg) -> None:
        self.seen[TOPIC_DECISIONS] += 1
        decisions = decisions_from_msg(msg)
        self.stream.add_solutions(msg.game_id, {d.model.name: d for d in decisions})
        game = self._views.pop(msg.game_id, None)
        if game is not None:  # (decisions before their game: only the labelled view is drawn)
            self._publish_view(game[0], decisions, game[1], msg.game_id)
        self._advance()

    def on_end(self, msg) -> None:
        if msg.node in _ENDS:
            self.ends[_ENDS[msg.node]] = int(msg.count)

    # ------------------------------------------------------------------ outputs
    def _advance(self, final: bool = False) -> None:
        """Publish the evaluations of every game that can be labelled now."""

        for game, rows in self.stream.ready(final):
            self._views.pop(game.game_id, None)  # (a game the solver rejected: never decided)
            if game.solutions and game.observed_trajectories[0] is not None:
                self._publish_view(next(iter(game.specs.values())), game.solutions, game.time,
                                   game.game_id, game.observed_trajectories[0],
                                   game.observed[0])
            for record in EvaluationRecord.from_error_rows(rows, ERROR_COLUMNS):
                self._emit(self.eval_pub, TOPIC_EVALUATION, evaluation_to_msg(record))
                self.evaluations += 1
            if len(rows):
                self.labelled, self.rows = self.labelled + 1, self.rows + len(rows)
                if self.summary_every and self.labelled % self.summary_every == 0:
                    self._publish_running()

    def _publish_running(self) -> None:
        """Publish and record a running summary over the errors rows so far (module
        docstring), stamped with the latest data time.  The rows labelled since the last
        summary extend :class:`~..estimation.evaluation.RunningLambdas`, which equals
        ``running_lambdas`` of every row so far."""
        self.rates.extend(self.stream.table.rows(self.rates.rows, self.rows))
        record = EvaluationSummaryRecord.from_rows(
            self.dataset, self._now, self.labelled, 0, self.config.estimation.seed,
            self.rates.table().to_dict("records"), final=False)
        self._emit(self.summary_pub, TOPIC_SUMMARY, summary_to_msg(record))
        self.running += 1

    def _publish_view(self, spec, decisions, time: float, game_id: str, observed=None,
                      observed_manoeuvre=None) -> None:
        """Publish and record ``/hiergame/game_markers`` for one game, stamped with the data
        time it is drawn at (the game's time, or later once labelled) so that the markers'
        lifetime runs from then."""
        view = game_view(spec, decisions, time, game_id, observed, observed_manoeuvre)
        now = max(float(time), self._now)
        self._emit(self.game_markers_pub, TOPIC_GAME_MARKERS,
                   game_markers(view, make_header(now)), now)

    def complete(self) -> bool:
        """Every stream has ended and every message it announced has been seen."""
        return len(self.ends) == len(_ENDS) and all(
            self.seen[topic] >= count for topic, count in self.ends.items())

    def _check_done(self) -> None:
        if not self.closed and self.complete():
            self.close()
            self.finished = self.exit_when_done

    def close(self) -> None:
        """Label what is left, estimate, publish the summary, write the report, close the bag."""
        if self.closed:
            return
        self._advance(final=True)
        table = self.stream.result()
        log = self.get_logger()
        try:
            self.result = evaluate_table(table, self.config.estimation)
            self.summary = EvaluationSummaryRecord.from_result(self.result, self.dataset,
                                                               self._now)
            self._emit(self.summary_pub, TOPIC_SUMMARY, summary_to_msg(self.summary))
        except EstimationError as exc:
            log.warning(f"no estimation: {exc}")
        report = self.out / "report" if self.result is not None and self.write_report else None
        job = self.figures.start(self.result, report) if report else None
        self._flush_early()
        self.closed = True
        self.bag.close()
        if self.live is not None:
            self.live_stats = self.live.close()
        if report:
            write_report(self.result, report, {"dataset": self.dataset}, job)
            if job.error:
                log.warning(f"report figures rendered here, the figure worker failed: "
                            f"{job.error}")
        self._stop_figures()
        log.info(self.describe())

    def _stop_figures(self) -> None:
        if self.figures is not None:
            self.figures.close()
            self.figures = None

    def destroy_node(self):
        self._stop_figures()
        return super().destroy_node()

    def describe(self) -> str:
        """One paragraph: counts per topic, evaluations, the best models by lambda."""
        lines = [f"recorded {self.out}: " + ", ".join(
            f"{t} {n}" for t, n in sorted(self.received.items()))]
        lines.append(f"{self.evaluations} evaluations, {self.running} running summaries; "
                     f"counts {self.stream.table.counts}")
        if self.rejected:
            lines.append(f"rejected messages: {self.rejected}")
        if self.live is not None:
            lines.append((self.live_stats or self.live.stats()).describe())
        if self.summary is not None:
            best = sorted((m for m in self.summary.models if not math.isnan(m.precision)),
                          key=lambda m: -m.precision)[:3]
            lines.append("highest lambda: " + ", ".join(f"{m.model} {m.precision:.2f}"
                                                        for m in best))
        return "\n".join(lines)


def main(argv=None) -> int:
    """Entry point of ``ros2 run hiergame_planner recorder``."""
    return spin_node(RecorderNode, argv)


if __name__ == "__main__":
    sys.exit(main())
