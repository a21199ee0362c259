"""Throughput and latency of the ROS 2 pipeline (harness and separate processes); prints JSON.

``python bench/pipeline_bench.py [--dataset D] [--start T --end T] [--processes] --json``

* harness: ``hiergame_planner.harness.run_pipeline`` (four nodes, one process, DDS), all 30
  models: seconds of data per wall second, messages published vs recorded per topic, and the
  p50/p99 latency from publishing a planning frame to the recorder holding its decisions.
* ``--foxglove``: the harness with the recorder's Foxglove live view on and one connected
  client process reading every channel (``tests/foxglove_client.py``); issue 15: RTF at most 10 % lower.
* ``--processes``: the four colcon-installed executables with ``rate=max``; data seconds per
  wall second (process start-up and discovery included) and the recorded counts.
* ``--ego`` (with ``--processes``; issue 11 target 2): the ego planner -- one model
  (``--ego-model``, default the solver node's; the builder builds only its sampling scheme,
  ``builder.schemes``; the ego vehicle's own game first, parameter ``ego`` of the builder
  too), replay at rate 1.0, four processes; the bench
  listens on ``/hiergame/agents``, ``/hiergame/decisions`` and ``/hiergame/plan`` and prints
  ``ego_latency_p50_s`` / ``_p99_s``: wall seconds from a frame's arrival to the plan made from
  it (the plan -- the ego's decision in its own game, one per planning step -- follows its
  game's ``DecisionArray``, whose stamp is the frame's), split into ``ego_build_*`` (frame ->
  the ego's own ``HierGameSet`` on ``/hiergame/games``, read as raw CDR) and ``ego_solve_*``
  (that game -> the plan), with the three slowest plans in ``ego_slowest``.  The ego
  vehicle (``--ego-id``, default: the vehicle playing in most games of the window, found by
  building the window's games once in this process).

The harness case (``--workers N``, default 0, the harness's lock-step) also reports
``peak_rss_mb``: the peak of the summed resident memory of this process, which runs the four
nodes, and of every process below it (the solver's worker processes and their forkserver),
sampled every 0.1 s (issue 11 target 5: < 1 GB on EP0; ``peak_rss_self_mb`` is this process
alone), ``peak_pss_mb``: the same tree's peak summed PSS, sampled every second (forked workers
share pages with their server, which the summed RSS counts in each; :class:`TreeMonitor`), and
``cpu_seconds``: the CPU time of the run of that whole process tree (all threads), steadier
than the wall time on a shared machine.
Targets (issues 5, 11): >= 10x real time through the harness with zero lost messages.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import resource

ROOT = Path(__file__).resolve().parents[1]
EP0 = ROOT.parent / "shared" / "data" / "interaction" / "DR_USA_Intersection_EP0"


#: The ``--foxglove`` client: tests/foxglove_client.LiveClient subscribed to every channel,
#: printing how many messages it received when terminated.
_CLIENT = """
import signal, sys, threading
sys.path.insert(0, sys.argv[1])
from foxglove_client import LiveClient
client = LiveClient(int(sys.argv[2])).start()
done = threading.Event()
signal.signal(signal.SIGTERM, lambda *_: done.set())
done.wait()
client.stop()
print(len(client.messages))
"""


class TreeMonitor:
    """Samples (from /proc) the resident memory and CPU time of this process and of every
    process below it, every ``period`` s in a thread: the peak summed RSS and each process's
    last CPU time (so workers that have exited still count); every ``pss_every``-th sample
    also the summed PSS (proportional set size: a page shared by k processes counts 1/k in
    each -- worker processes forked from one server share the stack's pages, which the summed
    RSS counts once per process).  PSS is sampled less often because the kernel walks every
    page to compute it (about 6 ms for a 500 MB process)."""

    def __init__(self, period: float = 0.1, pss_every: int = 10):
        self.period, self.peak_rss, self.peak_pss = period, 0, 0
        self.pss_every, self._samples = pss_every, 0
        self._cpu: dict[int, float] = {}
        self._stop = threading.Event()
        self._tick = os.sysconf("SC_CLK_TCK")
        self._page = os.sysconf("SC_PAGE_SIZE")
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> "TreeMonitor":
        self._base = self._sample()
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self._sample()

    @property
    def cpu_seconds(self) -> float:
        return sum(self._cpu.values()) - self._base

    def _tree(self) -> list[int]:
        pids, todo = [], [os.getpid()]
        while todo:
            pid = todo.pop()
            pids.append(pid)
            try:
                for task in os.listdir(f"/proc/{pid}/task"):
                    with open(f"/proc/{pid}/task/{task}/children") as f:
                        todo += [int(c) for c in f.read().split()]
            except OSError:
                continue
        return pids

    def _sample(self) -> float:
        rss, pss, with_pss = 0, 0, self._samples % self.pss_every == 0
        self._samples += 1
        for pid in self._tree():
            try:
                with open(f"/proc/{pid}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
                with open(f"/proc/{pid}/statm") as f:
                    rss += int(f.read().split()[1]) * self._page
                pss += _pss(pid) if with_pss else 0
            except OSError:
                continue
            self._cpu[pid] = (int(fields[11]) + int(fields[12])) / self._tick
        self.peak_rss, self.peak_pss = max(self.peak_rss, rss), max(self.peak_pss, pss)
        return sum(self._cpu.values())

    def _run(self) -> None:
        while not self._stop.wait(self.period):
            self._sample()


def _pss(pid: int) -> int:
    """Proportional set size [bytes] of process ``pid`` (``/proc/PID/smaps_rollup``)."""
    with open(f"/proc/{pid}/smaps_rollup") as f:
        return next(int(line.split()[1]) * 1024 for line in f if line.startswith("Pss:"))


def harness(dataset: str, start, end, out: Path, foxglove: bool = False,
            workers: int = 0) -> dict:
    from hiergame_planner.harness import run_pipeline


    params, client = {"report": False}, None
    if foxglove:  # the live view on, with one client subscribed to everything
        import socket

        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            params["foxglove_port"] = s.getsockname()[1]
        # a separate process, as the Foxglove app is: it reads and counts until terminated
        client = subprocess.Popen([sys.executable, "-c", _CLIENT, str(ROOT / "tests"),
                                   str(params["foxglove_port"])], stdout=subprocess.PIPE,
                                  text=True)
    try:
        with TreeMonitor() as tree:
            run = run_pipeline(dataset, out, start, end, params=params,
                               domain_id=90 + os.getpid() % 50, timeout=600, workers=workers)
    finally:
        if client is not None:
            client.terminate()
            received = int(client.communicate(timeout=30)[0].split()[-1])
    usage = resource.getrusage(resource.RUSAGE_SELF)
    lat = np.asarray(run.latencies) if run.latencies else np.asarray([np.nan])
    recorded = {t: run.recorded.get(t, 0) for t in run.published if t != "/hiergame/evaluation"}
    return {"data_seconds": run.data_seconds, "wall_seconds": round(run.seconds, 2),
            "real_time_factor": round(run.real_time_factor, 2), "games": run.games,
            "published": run.published, "recorded": recorded,
            "lost": {t: run.published[t] - recorded[t] for t in recorded},
            "latency_p50_s": round(float(np.nanpercentile(lat, 50)), 4),
            "latency_p99_s": round(float(np.nanpercentile(lat, 99)), 4),
            "rejected": run.rejected, "workers": workers,
            "cpu_seconds": round(tree.cpu_seconds, 2),
            "peak_rss_mb": round(tree.peak_rss / 2 ** 20, 1),
            "peak_pss_mb": round(tree.peak_pss / 2 ** 20, 1),
            "peak_rss_self_mb": round(usage.ru_maxrss / 1024, 1),
            **({"foxglove_client_messages": received} if client else {})}


def start_node(env: dict, pkg: str, exe: str, params: dict) -> subprocess.Popen:
    """Start a colcon-installed executable with ``-p name:=value`` parameters, output dropped."""
    from hiergame_msgs_py import workspace

    args = [str(workspace.executable(pkg, exe, env)), "--ros-args"]
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    return subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def processes(dataset: str, start, end, out: Path) -> dict:
    from hiergame_msgs_py import workspace
    from hiergame_msgs_py.mcap_io import bag_info

    env = workspace.ros_environment()
    env["ROS_DOMAIN_ID"] = str(150 + os.getpid() % 50)

    t0 = time.perf_counter()
    procs = [start_node(env, "hiergame_planner", "recorder", {"out": str(out), "report": "false"}),
             start_node(env, "hiergame_planner", "solver", {}),
             start_node(env, "hiergame_planner", "game_builder", {"min_subscribers": 2}),
             start_node(env, "replay", "replay_node", {
                 "dataset": dataset, "rate": "max", "wait_for_subscribers": 2,
                 "start": float(-1 if start is None else start),
                 "end": float(-1 if end is None else end)})]
    procs[0].wait(timeout=3600)
    wall = time.perf_counter() - t0
    for p in procs[1:]:
        p.terminate()
        p.wait(timeout=30)
    counts = {name: t.count for name, t in bag_info(out).topics.items()}
    frames = counts.get("/hiergame/agents", 0)
    return {"data_seconds": frames / 10, "wall_seconds": round(wall, 2),
            "real_time_factor": round(frames / 10 / wall, 2), "recorded": counts}


def busiest_player(dataset: str, start, end) -> int:
    """The vehicle id that plays in most games whose time lies in the window (ties: lowest)."""
    import collections
    import dataclasses

    from hiergame_planner.config import Config
    from hiergame_planner.scene.builder import build_games
    from hiergame_planner.scene.lanelet_map import IntersectionMap
    from hiergame_data.catalog import open_dataset

    core = Config()
    recording = open_dataset(dataset).window(start, end)
    imap = IntersectionMap.load(recording.map_path, dataclasses.replace(
        core.map, origin=tuple(recording.map_origin)))
    counts = collections.Counter()
    for game in build_games(recording, imap, dataclasses.replace(core.builder,
                                                                 schemes=("S(1)",))):
        counts.update(game.meta.agent_ids)
    if not counts:
        raise SystemExit(f"pipeline_bench: no game in the window {start}..{end} of {dataset}")
    return min(counts, key=lambda a: (-counts[a], a))


def ego(dataset: str, start, end, out: Path, ego_id: int, ego_model: str) -> dict:
    """Four processes at rate 1.0, one model; latency frame -> plan measured by a listener."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from hiergame_msgs import msg as M
    from hiergame_msgs_py import workspace
    from hiergame_planner.nodes.common import (TOPIC_AGENTS, TOPIC_DECISIONS, TOPIC_GAMES,
                                               TOPIC_PLAN, stamp_of, stamp_reader,
                                               stream_qos)

    domain = 200 + os.getpid() % 30
    env = workspace.ros_environment()
    env["ROS_DOMAIN_ID"] = str(domain)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("ego_latency_bench", context=context)
    frames, plans, last = {}, [], {"stamp": None}
    node.create_subscription(M.AgentStateArray, TOPIC_AGENTS, lambda m: frames.setdefault(
        round(stamp_of(m), 3), time.perf_counter()), stream_qos())
    node.create_subscription(M.DecisionArray, TOPIC_DECISIONS,
                             lambda m: last.update(stamp=round(stamp_of(m), 3)), stream_qos())
    node.create_subscription(M.AgentDecision, TOPIC_PLAN, lambda m: plans.append(
        (last["stamp"], time.perf_counter())), 10)
    # stamp -> arrival of the ego's own game (raw CDR: not decoded here); with this listener
    # the games have three subscribers, so the builder waits for the solver's and recorder's
    own = {}
    game_stamp = stamp_reader(M.HierGameSet)
    node.create_subscription(M.HierGameSet, TOPIC_GAMES, lambda data: _own_game(
        data, game_stamp(data), ego_id, own), stream_qos(), raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    from hiergame_planner import models as registry

    schemes = {"builder.schemes": f"['{registry.get(ego_model).sampling}']"}  # only its game
    # the decisions have two subscribers (the recorder and this listener): the solver waits
    # for both, or a recorder that matches late misses the first ones and never finishes
    procs = [start_node(env, "hiergame_planner", "recorder", {"out": str(out), "report": "false",
                                                         **schemes}),
             start_node(env, "hiergame_planner", "solver", {"models": f"['{ego_model}']",
                                                       "ego": ego_id, "ego_model": ego_model,
                                                       "min_subscribers": 2}),
             start_node(env, "hiergame_planner", "game_builder", {"min_subscribers": 3,
                                                                 "ego": ego_id, **schemes}),
             start_node(env, "replay", "replay_node", {
                 "dataset": dataset, "rate": 1.0, "wait_for_subscribers": 3,
                 "start": float(-1 if start is None else start),
                 "end": float(-1 if end is None else end)})]
    try:
        deadline = time.monotonic() + 3600
        while procs[0].poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
            p.wait(timeout=30)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    timed = [(s, frames[s], own.get(s, np.nan), t) for s, t in plans if s in frames]
    lat = np.asarray([t - f for _, f, _, t in timed]) if timed else np.asarray([np.nan])
    build = np.asarray([g - f for _, f, g, _ in timed] or [np.nan])
    solve = np.asarray([t - g for _, _, g, t in timed] or [np.nan])
    slowest = sorted(timed, key=lambda r: r[1] - r[3])[:3]
    return {"ego_id": ego_id, "ego_model": ego_model, "rate": 1.0, "frames": len(frames),
            "plans": len(plans),
            "ego_latency_p50_s": round(float(np.nanpercentile(lat, 50)), 4),
            "ego_latency_p99_s": round(float(np.nanpercentile(lat, 99)), 4),
            "ego_latency_max_s": round(float(np.nanmax(lat)), 4),
            **_split("ego_build", build), **_split("ego_solve", solve),
            "ego_slowest": [{"stamp": s, "latency_s": round(t - f, 4),
                             "build_s": round(g - f, 4), "solve_s": round(t - g, 4)}
                            for s, f, g, t in slowest]}


def _split(name: str, seconds: np.ndarray) -> dict:
    """p50 / p99 of one part of the ego latency (NaN-safe: a plan whose game was not seen)."""
    return {f"{name}_p50_s": round(float(np.nanpercentile(seconds, 50)), 4),
            f"{name}_p99_s": round(float(np.nanpercentile(seconds, 99)), 4)}


def _own_game(data: bytes, stamp: float, ego_id: int, own: dict) -> None:
    """Note when the ego's own game arrives, keyed by its ``stamp``, without decoding the
    message: in its CDR the header (stamp, frame_id) is followed by game_id ".../subject=ID"."""
    import struct

    n, = struct.unpack_from("<I", data, 12)                  # frame_id's length
    at = 16 + n + (-n % 4)
    m, = struct.unpack_from("<I", data, at)
    game_id = data[at + 4:at + 3 + m].decode()
    if game_id.rsplit("subject=", 1)[-1] == str(ego_id):
        own.setdefault(round(stamp, 3), time.perf_counter())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default=f"interaction:{EP0}")
    parser.add_argument("--start", type=float)
    parser.add_argument("--end", type=float)
    parser.add_argument("--processes", action="store_true")
    parser.add_argument("--ego", action="store_true",
                        help="with --processes: the ego planner latency (one model, rate 1.0)")
    parser.add_argument("--ego-id", type=int, help="ego vehicle (default: busiest player)")
    parser.add_argument("--ego-model", default="", help="default: the solver node's")
    parser.add_argument("--foxglove", action="store_true",
                        help="harness with the Foxglove live view and one connected client")
    parser.add_argument("--workers", type=int, default=0,
                        help="harness solver worker processes (default 0: lock-step)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.ego:
        if not args.processes:
            parser.error("--ego runs the four processes: give --processes too")
        from hiergame_planner.nodes.solver import DEFAULT_EGO_MODEL

        ego_id = args.ego_id if args.ego_id is not None else \
            busiest_player(args.dataset, args.start, args.end)
        with tempfile.TemporaryDirectory() as tmp:
            result = {"dataset": args.dataset, "window": [args.start, args.end],
                      "ego": ego(args.dataset, args.start, args.end, Path(tmp) / "e", ego_id,
                                 args.ego_model or DEFAULT_EGO_MODEL)}
        print(json.dumps(result, indent=None if args.json else 2))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        result = {"dataset": args.dataset, "window": [args.start, args.end],
                  "harness": harness(args.dataset, args.start, args.end, Path(tmp) / "h",
                                     args.foxglove, args.workers)}
        if args.processes:
            result["processes"] = processes(args.dataset, args.start, args.end,
                                            Path(tmp) / "p")
    print(json.dumps(result, indent=None if args.json else 2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
