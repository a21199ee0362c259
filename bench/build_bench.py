#!/usr/bin/env python3
"""Benchmark: building the hierarchical games of the shared INTERACTION sample (EP0).

For each sampling scheme alone (S(1) prototypes only, S(1+B), S(1+G)) and for all three
together (what ``hiergame games`` and ``hiergame evaluate`` build), it times
``scene.builder.build_games`` over the whole 200 s recording: the median of ``--runs`` runs,
with ``--workers`` processes.  Prints one JSON object (``--json``) or a short table.
Wall-clock seconds; the target is all three schemes in under 20 s.

``--lattice-only`` times the lattice alone: the ``generate_many`` calls of the whole build
(all schemes; recorded once by ``tests/lattice_replay.py``, or loaded from ``--calls FILE``,
written there when absent) replayed ``--runs`` times; CPU seconds (median), per call, and a
digest of every result (equal digests: the same lattice output bit for bit).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time
from pathlib import Path

from hiergame_planner.config import Config
from hiergame_planner.scene.builder import GameBuilder, build_games
from hiergame_planner.scene.lanelet_map import IntersectionMap
from hiergame_data.catalog import open_dataset

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import lattice_replay  # noqa: E402  (the test helper that records and replays the calls)

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "interaction" / \
    "DR_USA_Intersection_EP0"
TARGET_SECONDS = 20.0
CASES = {"S(1)": ("S(1)",), "S(1+B)": ("S(1+B)",), "S(1+G)": ("S(1+G)",),
         "all": ("S(1)", "S(1+B)", "S(1+G)")}


def time_build(recording, imap, builder_cfg, workers: int) -> tuple[float, int]:
    """(seconds, games) for one full build."""
    started = time.perf_counter()
    games = sum(1 for _ in build_games(recording, imap, builder_cfg, workers))
    return time.perf_counter() - started, games


def run(data: Path, runs: int, workers: int, cases=tuple(CASES)) -> dict:
    core = Config()
    recording = open_dataset(f"interaction:{data}")
    imap = IntersectionMap.load(recording.map_path, dataclasses.replace(
        core.map, origin=tuple(recording.map_origin)))
    out = {"dataset": str(data), "runs": runs, "workers": workers, "cpus": os.cpu_count(),
           "target_seconds_all": TARGET_SECONDS, "cases": {}}
    for name in cases:
        schemes = CASES[name]
        cfg = dataclasses.replace(core.builder, schemes=schemes)
        results = [time_build(recording, imap, cfg, workers) for _ in range(runs)]
        seconds = statistics.median(r[0] for r in results)
        games = results[0][1]
        out["cases"][name] = {"schemes": list(schemes), "games": games,
                              "seconds_median": seconds, "games_per_second": games / seconds}
    if "all" in out["cases"]:
        out["meets_target"] = out["cases"]["all"]["seconds_median"] < TARGET_SECONDS
    return out


def lattice_calls(data: Path, calls: Path | None) -> list:
    """The lattice calls of the whole build (all schemes): from ``calls`` when it exists, else
    recorded (and saved to ``calls`` when given)."""
    if calls is not None and calls.exists():
        return lattice_replay.load(calls)
    core = Config()
    recording = open_dataset(f"interaction:{data}")
    imap = IntersectionMap.load(recording.map_path, dataclasses.replace(
        core.map, origin=tuple(recording.map_origin)))
    recorded = lattice_replay.record(GameBuilder(recording, imap, core.builder))
    if calls is not None:
        lattice_replay.save(recorded, calls)
    return recorded


def run_lattice(data: Path, runs: int, calls_file: Path | None) -> dict:
    """CPU seconds of replaying the build's lattice calls (median of ``runs``) and a digest."""
    calls = lattice_calls(data, calls_file)
    seconds, digests = [], None
    for _ in range(runs):
        fresh = [call.fresh() for call in calls]        # generator copies: not timed
        started = time.process_time()
        results = [call.run(requests) for call, requests in zip(calls, fresh)]
        seconds.append(time.process_time() - started)
        digests = [[lattice_replay.result_digest(r) for r in rs] for rs in results]
    cpu = statistics.median(seconds)
    return {"dataset": str(data), "runs": runs, "calls": len(calls),
            "requests": sum(len(c.requests) for c in calls), "cpu_seconds_median": cpu,
            "cpu_seconds": seconds, "ms_per_call": 1000.0 * cpu / len(calls),
            "recorded_equal": digests == [list(c.digests) for c in calls],
            "digest": lattice_replay.combined(digests)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="INTERACTION directory")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--case", action="append", choices=tuple(CASES),
                        help="time only this case (repeatable; default: all four)")
    parser.add_argument("--lattice-only", action="store_true",
                        help="time only the lattice calls of the build (CPU seconds)")
    parser.add_argument("--calls", type=Path, help="--lattice-only: recorded calls (pickle)")
    args = parser.parse_args()
    if not args.data.is_dir():
        raise SystemExit(f"build_bench: no INTERACTION data at {args.data}")
    if args.lattice_only:
        result = run_lattice(args.data, args.runs, args.calls)
        print(json.dumps(result, indent=1) if args.json else
              f"{result['calls']} lattice calls: {result['cpu_seconds_median']:.2f} s CPU "
              f"({result['ms_per_call']:.2f} ms per call), digest {result['digest'][:16]}")
        return
    result = run(args.data, args.runs, args.workers, tuple(args.case or CASES))
    if args.json:
        print(json.dumps(result, indent=1))
        return
    for name, case in result["cases"].items():
        print(f"{name:7s} {case['games']} games in {case['seconds_median']:.1f} s "
              f"({case['games_per_second']:.1f} games/s)")


if __name__ == "__main__":
    main()
