#!/usr/bin/env python3
"""Benchmark: the driver's fit stage of ``hiergame evaluate`` on a replicated errors table.

The driver's fit (lambda GLMs per model, held-out splits, accuracy, confusions, RQ3:
:func:`hiergame_planner.estimation.results.evaluate_table`) and the report
(:func:`hiergame_planner.report.write_report`) do not shrink with workers, so a large study
spends minutes in them after the tasks (issue 12: 391 s of 1548 s for ``default:10``).  To
measure them without building and solving tens of thousands of games, this builds the EP0
study's errors table once (the same functions ``hiergame evaluate`` calls; kept as a pickle
with ``--table``), replicates it ``--replicate K`` times with distinct game ids
(``r<k>/<game id>``: every copy is a game of its own for the splits and the baselines), and
times the fit stage serially or with ``--workers`` fit processes (``fit_mapper``), then the
report.  Prints one JSON object: games, error rows, ``fit_seconds``, ``report_seconds``.
``--out DIR`` keeps the report files (to compare two versions of the code byte for byte).
Timings must run under ``flock /work/bench.lock`` on a shared machine.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import pickle
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from hiergame_planner.batch.executors import fit_mapper
from hiergame_planner.config import Config
from hiergame_planner.estimation.errors import ErrorTable
from hiergame_planner.estimation.pipeline import errors_from_recording
from hiergame_planner.estimation.results import evaluate_table
from hiergame_planner.models import MODELS
from hiergame_planner.report import write_report
from hiergame_planner.scene.builder import BuilderConfig
from hiergame_planner.scene.lanelet_map import IntersectionMap, MapConfig

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "interaction" / \
    "DR_USA_Intersection_EP0"


def ep0_table(table_path: Path | None) -> ErrorTable:
    """The EP0 study's errors table (read from ``table_path`` when it exists, else built and,
    with a path, stored there)."""
    if table_path is not None and table_path.exists():
        with open(table_path, "rb") as fh:
            return pickle.load(fh)
    from hiergame_data.catalog import open_dataset

    recording = open_dataset(f"interaction:{DEFAULT_DATA}")
    imap = IntersectionMap.load(recording.map_path, MapConfig(origin=tuple(recording.map_origin)))
    core = Config()
    table = errors_from_recording(recording, imap, BuilderConfig(), MODELS, core.estimation,
                                  core)
    if table_path is not None:
        with open(table_path, "wb") as fh:
            pickle.dump(table, fh)
    return table


def replicate(table: ErrorTable, k: int) -> ErrorTable:
    """``k`` copies of ``table`` with game ids ``r<copy>/<game id>`` (counts multiplied)."""
    if k <= 1:
        return table

    def copies(frame: pd.DataFrame) -> pd.DataFrame:
        if frame.empty:
            return frame
        parts = [frame.assign(game_id=f"r{c:03d}/" + frame["game_id"].astype(str))
                 for c in range(k)]
        return pd.concat(parts, ignore_index=True)

    return dataclasses.replace(
        table, errors=copies(table.errors), baselines=copies(table.baselines),
        labels=copies(table.labels), trajectories=copies(table.trajectories),
        counts={key: value * k for key, value in table.counts.items()})


def measure(table: ErrorTable, workers: int, out: Path, report: bool) -> dict:
    """Seconds of ``evaluate_table`` (through ``fit_mapper(workers)``) and ``write_report``."""
    cfg = Config().estimation
    t0 = time.perf_counter()
    with fit_mapper(workers) as mapper:
        result = evaluate_table(table, cfg, mapper=mapper)
    t1 = time.perf_counter()
    files = write_report(result, out, {"dataset": "EP0 replicated"}) if report else []
    t2 = time.perf_counter()
    return {"fit_seconds": round(t1 - t0, 2), "report_seconds": round(t2 - t1, 2),
            "report_files": len(files)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replicate", type=int, default=1, metavar="K",
                        help="copies of the EP0 table (90: about 40k games)")
    parser.add_argument("--workers", type=int, default=1, help="fit processes (fit_mapper)")
    parser.add_argument("--table", type=Path, help="pickle of the EP0 table (made if absent)")
    parser.add_argument("--no-report", action="store_true", help="time the fit stage only")
    parser.add_argument("--out", type=Path, help="keep the report files in this directory")
    args = parser.parse_args(argv)
    base = ep0_table(args.table)
    table = replicate(base, args.replicate)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / "report"
        out.mkdir(parents=True, exist_ok=True)
        row = measure(table, args.workers, out, not args.no_report)
    games = int(table.errors["game_id"].nunique())
    print(json.dumps({"replicate": args.replicate, "workers": args.workers, "games": games,
                      "error_rows": len(table.errors), "models": int(table.errors["model"]
                                                                     .nunique()), **row},
                     indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
