"""Cost of the recorder node alone (issue 11): a harness bag's inputs replayed into it; JSON.

``python bench/recorder_bench.py BAG_DIR [--out DIR] [--profile FILE.prof] [--json]``

``BAG_DIR`` is a bag the harness recorded (``run_pipeline``: every pipeline topic, e.g. the
``run`` directory of ``/work/tools/bagprint.sh``).  A :class:`RecorderNode` with ``hold`` (as
the harness runs it) gets the CDR bytes of every topic it subscribes to, in the bag's order,
through its own subscription callbacks (deserialisation included, no DDS): before the first
frame what is logged before it (the dataset, the map), then per frame every message logged at
its stamp (the frame, its markers, games, decisions, plans), then ``release`` of the frame as
the harness's ``_release`` does it (the stampless topics counted up to the frame), and at the
end the stream ends and ``release(inf)``, which labels the rest, estimates, writes the report
and closes the bag.  Prints ``seconds`` (wall) and ``cpu_seconds`` of that whole run (node
creation to close), ``close_seconds`` (the final release), and ``identical``: whether the bag
it wrote holds, per topic, the same messages at the same log times as ``BAG_DIR`` (the
recorder's own topics included: evaluations, summaries, game markers).  Timings must run under
``flock /work/bench.lock`` on a shared machine.

Session 8, the whole EP0 (2000 frames, 447 games; shared machine, two runs each): main at
568fa1a 40.3 / 39.2 CPU s, branch i-recorder2 36.5 / 32.1 CPU s (identical true).
"""
from __future__ import annotations

import argparse
import cProfile
import glob
import json
import math
import os
import tempfile
import time
from pathlib import Path

import rclpy
from mcap.reader import make_reader
from rclpy.context import Context

from hiergame_planner.nodes.common import (TOPIC_AGENT_MARKERS, TOPIC_AGENTS, TOPIC_END,
                                           TOPIC_PLAN, TOPIC_PLAN_MARKERS, overrides)
from hiergame_planner.nodes.recorder import RecorderNode
from hiergame_planner.nodes.replay import FRAME_PERIOD


def read_bag(directory: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time [ns], CDR bytes) of every message of the bag, in file order."""
    out = []
    for path in sorted(glob.glob(str(directory / "*.mcap"))):
        with open(path, "rb") as fh:
            for _, channel, message in make_reader(fh).iter_messages(log_time_order=False):
                out.append((channel.topic, message.log_time, message.data))
    return out


def by_topic(messages) -> dict[str, list[tuple[int, bytes]]]:
    topics: dict[str, list] = {}
    for topic, t, data in messages:
        topics.setdefault(topic, []).append((t, data))
    return topics


def replay(messages, out: Path, domain_id: int) -> dict:
    """Feed the recorder (module docstring); wall and CPU seconds."""
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        node = RecorderNode(context=context, parameter_overrides=overrides(
            {"out": str(out), "exit_when_done": True, "wall_clock_flush": False,
             "hold": True}))
        feed = {s.topic_name: s.callback for s in node.subscriptions}
        inputs = [(topic, t, data) for topic, t, data in messages if topic in feed]
        frames = sorted({t for topic, t, _ in inputs if topic == TOPIC_AGENTS})
        counted = (TOPIC_AGENT_MARKERS, TOPIC_PLAN_MARKERS, TOPIC_PLAN)
        ends = [(topic, data) for topic, _, data in inputs if topic == TOPIC_END]
        rest = sorted((m for m in inputs if m[0] != TOPIC_END), key=lambda m: m[1])
        at, seen = 0, {topic: 0 for topic in counted}
        for k, stamp in enumerate(frames + [math.inf]):
            while at < len(rest) and rest[at][1] <= stamp:
                topic, _, data = rest[at]
                feed[topic](data)
                seen[topic] = seen.get(topic, 0) + 1
                at += 1
            if stamp != math.inf:
                node.release(stamp * 1e-9 + FRAME_PERIOD / 2, stamp * 1e-9,
                             {topic: seen[topic] for topic in counted})
        for topic, data in ends:
            feed[topic](data)
        close = time.perf_counter()
        node.release(math.inf)
        done = time.perf_counter()
        result = {"seconds": done - wall, "cpu_seconds": time.process_time() - cpu,
                  "close_seconds": done - close, "frames": len(frames),
                  "closed": node.closed}
        node.destroy_node()
        return result
    finally:
        rclpy.try_shutdown(context=context)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path)
    parser.add_argument("--out", type=Path, default=None, help="bag directory to write")
    parser.add_argument("--profile", default="", help="write a cProfile of the run here")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    messages = read_bag(args.bag)
    out = args.out or Path(tempfile.mkdtemp()) / "run"
    profile = cProfile.Profile() if args.profile else None
    if profile is not None:
        profile.enable()
    result = replay(messages, out, 100 + os.getpid() % 100)
    if profile is not None:
        profile.disable()
        profile.dump_stats(args.profile)
    result["identical"] = by_topic(read_bag(out)) == by_topic(messages)
    print(json.dumps(result) if args.json else
          "\n".join(f"{k}: {v}" for k, v in result.items()))


if __name__ == "__main__":
    main()
