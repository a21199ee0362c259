#!/usr/bin/env python3
"""Benchmark: building the hierarchical games of the shared INTERACTION sample (EP0).

For each sampling scheme alone (S(1) prototypes only, S(1+B), S(1+G)) and for all three
together (what ``hiergame games`` and ``hiergame evaluate`` build), it times
``scene.builder.build_games`` over the whole 200 s recording: the median of ``--runs`` runs,
with ``--workers`` processes.  Prints one JSON object (``--json``) or a short table.
Wall-clock seconds; the target is all three schemes in under 20 s.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import time
from pathlib import Path

from hiergame_planner.config import Config
from hiergame_planner.scene.builder import build_games
from hiergame_planner.scene.lanelet_map import IntersectionMap
from hiergame_data.catalog import open_dataset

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="INTERACTION directory")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--case", action="append", choices=tuple(CASES),
                        help="time only this case (repeatable; default: all four)")
    args = parser.parse_args()
    if not args.data.is_dir():
        raise SystemExit(f"build_bench: no INTERACTION data at {args.data}")
    result = run(args.data, args.runs, args.workers, tuple(args.case or CASES))
    if args.json:
        print(json.dumps(result, indent=1))
        return
    for name, case in result["cases"].items():
        print(f"{name:7s} {case['games']} games in {case['seconds_median']:.1f} s "
              f"({case['games_per_second']:.1f} games/s)")


if __name__ == "__main__":
    main()
