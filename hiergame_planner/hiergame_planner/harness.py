"""The launch-free harness: the four nodes in one process, stepped deterministically.

``run_pipeline(dataset, out, ...)`` (and ``hiergame run``) creates the replay, game-builder,
solver and recorder nodes in one rclpy context with a single-threaded executor, waits for DDS
discovery between them (matched subscriptions, never a fixed sleep), and then steps sim time
itself: it publishes one frame, spins until every node has processed everything that frame
caused (the downstream counters catch up and nothing waits in a publisher queue), and goes on.
So the run is deterministic -- the same input gives the same messages in the same order -- and
as fast as the machine allows.  Messages still travel over DDS between the nodes, exactly as
between processes.  ``ROS_DOMAIN_ID`` (argument ``domain_id``) isolates concurrent runs.

``workers`` > 0 (issue 11: a way to use more cores; default 0, lock-step) builds the games in
a worker process (the builder node's ``workers`` = 1), solves them in ``workers`` worker
processes (the solver node's ``workers``) and lets the replay run up to :data:`WINDOW` frames
ahead of the last frame whose decisions are all recorded, so that solving overlaps building
and recording.  The recorder runs with ``hold``: it handles each frame's messages only when
the harness releases the frame, once everything the frame caused has arrived, in a canonical
order (the lock-step run releases every frame the same way).  So the bag, the evaluations and
the results are byte for byte the same for any ``workers``; only the wall time changes.  The
workers hand back CDR bytes, published as they are (:func:`.nodes.common.serialized`).  It
is not the default: on 2 cores it is usually faster (session 13, EP0 with ``workers`` = 1:
29.5-31.6 s in 3 of 4 runs, one 37.9 s, against 29.9-37.4 s lock-step in 8; the default
scenario 120-180 s: 29.2 / 30.1 s against 31.8 / 38.0 s), but it takes about 1.4x the CPU
time and 2.7x the memory (EP0, ``workers`` = 1: 1.03 GB summed RSS, 0.71 GB summed PSS,
against 0.38 GB), and the frame-to-decisions latency becomes a queue's (p99 0.8 s on EP0,
4.7-4.9 s on the default scenario: the replay runs ahead).  The workers are forked from a
server that imported the stack once (README, Performance).
The Foxglove live view (``foxglove_port``) works with either mode: the recorder hands the
bridge the bytes it records, and a client that stops reading only loses its own oldest
queued messages (tests/test_foxglove_live.py runs that case lock-step,
tests/test_harness_workers.py pipelined).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from hiergame_planner.nodes.replay import FRAME_PERIOD, ReplayNode

from .nodes.common import (TOPIC_AGENT_MARKERS, TOPIC_DECISIONS, TOPIC_END, TOPIC_GAMES,
                           TOPIC_PLAN, TOPIC_PLAN_MARKERS, overrides)
from .nodes.game_builder import GameBuilderNode
from .nodes.recorder import RecorderNode
from .nodes.solver import SolverNode

__all__ = ["PipelineRun", "run_pipeline", "HarnessError", "WINDOW"]

#: With workers: frames the replay may be ahead of the last fully recorded frame (3 planning
#: steps: a step's games are solved while the next ones are built).
WINDOW = 30
#: Seconds ``_step`` waits for a callback at most: each wake-up rebuilds the executor's wait
#: set over every entity of the four nodes (~4 ms of CPU when measured, before ``_LEAN``); a
#: 10 ms timeout, waiting on the workers, was 40 % of the wake-ups (idle executor: 35 % of a
#: core vs 28 % with 1 s).
_IDLE_WAKE = 1.0
#: Leaner nodes for the in-process run (with ``qos_events=False`` and no parameter services):
#: nobody outside the process asks them for their type descriptions or parameters, and
#: every service and event handler is an entity each executor spin collects again
#: (``spin_once`` 2.0 -> 0.4 ms CPU over the four nodes; ``nodes.common.PipelineNode``).
_LEAN = {"start_type_description_service": False}


class HarnessError(RuntimeError):
    """The pipeline stalled (no progress within the timeout) or could not start."""


@dataclass
class PipelineRun:
    """What a harness run produced: the bag, the recorder's result and the counts."""

    bag: Path
    frames: int
    games: int
    decisions: int
    evaluations: int
    seconds: float
    data_seconds: float
    summary: Any = None
    result: Any = None
    rejected: dict = field(default_factory=dict)
    published: dict = field(default_factory=dict)
    recorded: dict = field(default_factory=dict)
    text: str = ""
    #: wall seconds from publishing a planning frame to the recorder having its decisions
    latencies: list = field(default_factory=list)

    @property
    def real_time_factor(self) -> float:
        return self.data_seconds / self.seconds if self.seconds > 0 else float("nan")


def run_pipeline(dataset: str, out: Path | str, start: float | None = None,
                 end: float | None = None, config: str = "", models: Sequence[str] = (),
                 params: Mapping[str, Any] | None = None, domain_id: int | None = None,
                 timeout: float = 120.0, workers: int = 0) -> PipelineRun:
    """Run replay -> game builder -> solver -> recorder on one window; see the module doc."""
    workers = int(workers)
    context = Context()
    init_args = {"domain_id": int(domain_id)} if domain_id is not None else {}
    rclpy.init(context=context, **init_args)
    shared = {"config": config, **(params or {})}
    started = time.perf_counter()
    nodes = []
    try:
        def make(cls, extra):
            node = cls(context=context, qos_events=False, start_parameter_services=False,
                       parameter_overrides=overrides({**shared, **extra, **_LEAN}))
            nodes.append(node)
            return node

        replay = make(ReplayNode, {"dataset": dataset, "rate": "step",
                                   "start": -1.0 if start is None else float(start),
                                   "end": -1.0 if end is None else float(end),
                                   "wait_for_subscribers": 2})
        builder = make(GameBuilderNode, {"min_subscribers": 2, "workers": min(workers, 1)})
        solver = make(SolverNode, {"models": list(models) or [""], "min_subscribers": 1,
                                   "workers": workers})
        recorder = make(RecorderNode, {"out": str(out), "exit_when_done": True,
                                       "wall_clock_flush": False, "hold": True})
        executor = SingleThreadedExecutor(context=context)
        for node in nodes:
            executor.add_node(node)
        _wait(executor, lambda: replay.ready() and builder.games_pub.matched
              and solver.decisions_pub.matched and builder.ready, timeout,
              "discovery between the nodes")

        latencies = _step(executor, replay, builder, solver, recorder,
                          WINDOW if workers else 1, timeout)
        _wait(executor, lambda: recorder.received.get(TOPIC_END, 0) >= 3, timeout,
              "the end of the streams")
        recorder.release(math.inf)
        _wait(executor, lambda: recorder.closed, timeout, "the recorder to close")
        seconds = time.perf_counter() - started
        return PipelineRun(
            bag=Path(out), frames=replay.sent, games=builder.games_sent,
            decisions=solver.decisions_sent, evaluations=recorder.evaluations,
            seconds=seconds, data_seconds=replay.sent * FRAME_PERIOD, summary=recorder.summary,
            result=recorder.result,
            rejected={n.get_name(): dict(n.rejected) for n in nodes if n.rejected},
            published={"/hiergame/agents": replay.sent, "/hiergame/games": builder.games_sent,
                       "/hiergame/decisions": solver.decisions_sent,
                       "/hiergame/evaluation": recorder.evaluations},
            recorded=dict(recorder.received), text=recorder.describe(), latencies=latencies)
    finally:
        for node in nodes:
            if isinstance(node, RecorderNode):
                node.close()
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _step(executor, replay, builder, solver, recorder, window: int, timeout: float) -> list:
    """Publish the frames, at most ``window`` ahead of the last released one (1: lock-step),
    and release each frame to the recorder once everything it caused has been recorded;
    the latencies (wall seconds from publishing a planning frame to its release)."""
    latencies, sent_at, done, more = [], [], 0, True
    deadline = time.monotonic() + timeout
    while more or done < replay.sent:
        if more and replay.sent - done < window:
            sent_at.append(time.perf_counter())
            more = replay.publish_next()
        elif done < replay.sent and _frame_recorded(done, builder, solver, recorder):
            before = builder.games_by_frame[done - 1] if done else 0
            _release(done, builder, solver, recorder)
            if builder.games_by_frame[done] > before:
                latencies.append(time.perf_counter() - sent_at[done])
            done += 1
        elif time.monotonic() > deadline:
            raise HarnessError(f"no progress for {timeout:.0f} s waiting for frame {done + 1}")
        else:  # what the loop waits for changes in a callback, which ends spin_once
            executor.spin_once(timeout_sec=_IDLE_WAKE)
            continue
        deadline = time.monotonic() + timeout
    return latencies


def _counts(k: int, builder, solver) -> tuple[int, int, int]:
    """(games, decisions, plans) published up to frame ``k`` (its games solved)."""
    games = builder.games_by_frame[k]
    return (games, *solver.counts[games - 1]) if games else (0, 0, 0)


def _frame_recorded(k: int, builder, solver, recorder) -> bool:
    """Everything frame ``k`` (0-based) caused has reached the recorder: the frame and its
    markers, its games, and their decisions, plans and plan markers."""
    if len(builder.games_by_frame) <= k or len(recorder.frame_stamps) <= k:
        return False
    games = builder.games_by_frame[k]
    if solver.games_done < games:
        return False
    _, decisions, plans = _counts(k, builder, solver)
    got = recorder.received
    return (got.get(TOPIC_AGENT_MARKERS, 0) > k and got.get(TOPIC_GAMES, 0) >= games
            and got.get(TOPIC_DECISIONS, 0) >= decisions
            and got.get(TOPIC_PLAN_MARKERS, 0) >= decisions and got.get(TOPIC_PLAN, 0) >= plans)


def _release(k: int, builder, solver, recorder) -> None:
    """Let the recorder handle frame ``k`` (its stampless messages at the frame's time)."""
    _, decisions, plans = _counts(k, builder, solver)
    stamp = recorder.frame_stamps[k]
    recorder.release(stamp + FRAME_PERIOD / 2, stamp, {
        TOPIC_AGENT_MARKERS: k + 1, TOPIC_PLAN_MARKERS: decisions, TOPIC_PLAN: plans})


def _wait(executor, condition, timeout: float, what: str) -> None:
    """Spin until ``condition()``; ``HarnessError`` after ``timeout`` s without it."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise HarnessError(f"no progress for {timeout:.0f} s waiting for {what}")
        executor.spin_once(timeout_sec=0.01)

