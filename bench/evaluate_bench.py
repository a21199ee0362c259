#!/usr/bin/env python3
"""Benchmark: the ``hiergame evaluate`` pipeline on the shared INTERACTION sample (EP0).

One pass through exactly the functions ``hiergame evaluate`` calls, timed per stage:

* ``build``: :func:`hiergame_planner.scene.builder.build_games` (all three schemes);
* ``solve`` + ``errors``: :func:`hiergame_planner.solver.solve_models` with all 30 models and
  the errors table with its baselines -- ``games_per_s_through_errors`` is solved games per
  second of these two stages;
* ``estimation``: lambda GLMs, held-out splits (30 by default), accuracy, RQ3;
* ``report``: CSVs, PNGs and ``report.md``.

``evaluate_seconds`` is their sum plus opening the recording and map.  With ``--cli`` the real
command also runs in a subprocess (``cli_seconds``, including interpreter start-up).  Prints
one JSON object (``--json``) or a short table.  Wall-clock seconds; the target is under 60 s.

``--scale`` (issue 12) instead runs the real command (``--no-cache``) once per executor --
``--workers 1``, ``--workers 2`` and ``--ray`` with 2 CPUs -- and prints for each the wall time,
games built per second, the tasks and their summed task time, the driver's estimation and
report time, and the peak resident memory of the whole process tree (sampled from ``/proc``
every 0.1 s: driver, worker processes, Ray daemons); then the 1 -> 2 worker scaling efficiency
``wall_1 / (2 wall_2)`` and a projection for a cluster of ``--project-workers`` workers:
``mean task time x tasks / workers + driver time`` for the measured window and scaled to
``--project-games`` games.  Timings must run under ``flock /work/bench.lock`` on a shared machine.

A dataset of several recordings (``--dataset default:10``, ``interaction:DIR`` of many) always
runs ``--scale`` (the staged pass reads one recording); ``--modes`` picks the executors (e.g.
``--modes 2 ray`` leaves out the serial run of a long study).  ``peak_rss_mb`` is the whole
process tree's; ``driver_rss_mb`` the driver's own peak (``ru_maxrss`` of the command, from
``/proc`` at exit, without the workers).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from hiergame_planner.config import Config
from hiergame_planner.estimation import EstimationConfig
from hiergame_planner.estimation.pipeline import RunStats, errors_from_recording
from hiergame_planner.estimation.results import evaluate_table
from hiergame_planner.models import MODELS
from hiergame_planner.report import write_report
from hiergame_planner.scene.builder import BuilderConfig
from hiergame_planner.scene.lanelet_map import IntersectionMap, MapConfig

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "interaction" / \
    "DR_USA_Intersection_EP0"
TARGET_SECONDS = 60.0


def staged(dataset: str, splits: int, start: float | None, end: float | None,
           out: Path) -> dict:
    """Time every stage of one evaluate run; returns the JSON fields."""
    from hiergame_data.catalog import open_dataset

    t0 = time.perf_counter()
    recording = open_dataset(dataset)
    imap = IntersectionMap.load(recording.map_path, MapConfig(origin=tuple(recording.map_origin)))
    t1 = time.perf_counter()
    cfg, core, stats = EstimationConfig(splits=splits), Config(), RunStats()
    table = errors_from_recording(recording, imap, BuilderConfig(start=start, end=end), MODELS,
                                  cfg, core, stats=stats)
    t2 = time.perf_counter()
    result = evaluate_table(table, cfg)
    t3 = time.perf_counter()
    files = write_report(result, out, {"dataset": recording.source})
    t4 = time.perf_counter()
    through = stats.seconds_solve + stats.seconds_errors
    return {
        "dataset": recording.source, "window": [start, end], "models": len(MODELS),
        "splits": splits, "games_built": stats.games, "games_solved": stats.solved,
        "players_solved": stats.players, "error_rows": len(table.errors),
        "open_seconds": round(t1 - t0, 3), "build_seconds": round(stats.seconds_build, 3),
        "build_games_per_s": round(stats.games / max(stats.seconds_build, 1e-9), 2),
        "solve_seconds": round(stats.seconds_solve, 3),
        "errors_seconds": round(stats.seconds_errors, 3),
        "games_per_s_through_errors": round(stats.solved / max(through, 1e-9), 2),
        "pipeline_seconds": round(t2 - t1, 3), "estimation_seconds": round(t3 - t2, 3),
        "report_seconds": round(t4 - t3, 3), "report_files": len(files),
        "evaluate_seconds": round(t4 - t0, 3), "target_seconds": TARGET_SECONDS,
        "under_target": (t4 - t0) < TARGET_SECONDS,
    }


def cli_seconds(dataset: str, splits: int, out: Path) -> float:
    """Wall-clock seconds of ``hiergame evaluate`` in a fresh interpreter."""
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "hiergame_planner.cli", "evaluate", "--dataset",
                    dataset, "--splits", str(splits), "--out", str(out)], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return round(time.perf_counter() - started, 3)


def _tree_rss(root: int) -> int:
    """Resident bytes of process ``root`` and all its descendants (from ``/proc``)."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    page = os.sysconf("SC_PAGE_SIZE")
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        pid = int(entry)
        children.setdefault(int(fields[1]), []).append(pid)
        rss[pid] = int(fields[21]) * page
    total, stack = 0, [root]
    while stack:
        pid = stack.pop()
        total += rss.get(pid, 0)
        stack += children.get(pid, [])
    return total


def run_measured(command: list[str]) -> tuple[float, int, str, int]:
    """Run ``command``; (wall seconds, peak tree RSS bytes, stderr, the command's own peak
    RSS bytes: its ``VmHWM``, sampled while it runs)."""
    peak, own = [0], [0]
    started = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)

    def sample() -> None:
        while proc.poll() is None:
            peak[0] = max(peak[0], _tree_rss(proc.pid))
            own[0] = max(own[0], _high_water(proc.pid))
            time.sleep(0.1)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    _, err = proc.communicate()
    wall = time.perf_counter() - started
    sampler.join()
    if proc.returncode:
        raise RuntimeError(f"{' '.join(command)} failed ({proc.returncode}):\n{err[-2000:]}")
    return wall, peak[0], err, own[0]


def _high_water(pid: int) -> int:
    """Peak resident bytes of process ``pid`` so far (``VmHWM``), 0 when it is gone."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


#: ``--modes`` values -> (row name, extra arguments of the command).
MODES = {"1": ("workers=1", ["--workers", "1"]), "2": ("workers=2", ["--workers", "2"]),
         "ray": ("ray (local, 2 CPUs)", ["--workers", "2", "--ray"])}


_DONE = re.compile(r"(\d+) games built, (\d+) solved in (\d+) tasks .*?; ([0-9.]+) s of "
                   r"task time, ([0-9.]+) s of it opening recordings\)")
_FIT = re.compile(r"estimation and report ([0-9.]+) s")


def scale(dataset: str, splits: int, start: float | None, end: float | None,
          config: str | None, out: Path, modes: list[str]) -> list[dict]:
    """One measured ``hiergame evaluate`` per executor (module docstring)."""
    base = [sys.executable, "-m", "hiergame_planner.cli", "evaluate", "--dataset", dataset,
            "--splits", str(splits), "--no-cache", "--force"]
    base += ["--start", str(start)] if start is not None else []
    base += ["--end", str(end)] if end is not None else []
    base += ["--config", config] if config else []
    rows = []
    for name, extra in (MODES[m] for m in modes):
        wall, peak, err, own = run_measured(base + extra + ["--out", str(out / name[:9])])
        done, fit = _DONE.search(err), _FIT.search(err)
        games, solved, tasks, task_s, setup_s = (int(done[1]), int(done[2]), int(done[3]),
                                                 float(done[4]), float(done[5]))
        rows.append({"mode": name, "wall_seconds": round(wall, 2), "games_built": games,
                     "games_solved": solved, "games_per_s": round(games / wall, 2),
                     "tasks": tasks, "task_seconds": round(task_s, 2),
                     "setup_seconds": round(setup_s, 2),
                     "mean_task_seconds": round((task_s - setup_s) / max(tasks, 1), 3),
                     "driver_fit_seconds": float(fit[1]),
                     "peak_rss_mb": round(peak / 2 ** 20, 1),
                     "driver_rss_mb": round(own / 2 ** 20, 1)})
    return rows


def projection(rows: list[dict], workers: list[int], sizes: list[int]) -> list[dict]:
    """Cluster wall time: mean task time x tasks / workers + one recording set-up per worker +
    driver fit time, for the measured window and scaled to ``games`` games (task time and fit
    time in proportion to games: the fit of a window this short is mostly fixed cost, so the
    scaled fit time is an upper bound; measure a long window for a close one)."""
    serial = rows[0]
    compute = serial["task_seconds"] - serial["setup_seconds"]
    out = []
    for n in workers:
        entry = {"workers": n, "window_seconds": round(
            compute / n + serial["setup_seconds"] + serial["driver_fit_seconds"], 1)}
        for games in sizes:
            factor = games / max(serial["games_built"], 1)
            entry[f"seconds_for_{games}_games"] = round(
                compute * factor / n + serial["setup_seconds"]
                + serial["driver_fit_seconds"] * factor, 1)
        out.append(entry)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default=f"interaction:{DEFAULT_DATA}")
    parser.add_argument("--splits", type=int, default=30)
    parser.add_argument("--start", type=float, help="first planning time [s]")
    parser.add_argument("--end", type=float, help="last planning time [s]")
    parser.add_argument("--cli", action="store_true", help="also time the real command")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--scale", action="store_true",
                        help="time the command with workers 1, 2 and Ray (module docstring)")
    parser.add_argument("--config", help="YAML configuration for --scale (e.g. batch.*)")
    parser.add_argument("--no-ray", action="store_true", help="--scale without the Ray run")
    parser.add_argument("--modes", nargs="+", choices=sorted(MODES),
                        help="executors of --scale (default: 1 2 ray; 1 2 with --no-ray)")
    parser.add_argument("--project-workers", type=int, nargs="+", default=[2, 8, 32, 128],
                        help="cluster sizes of the --scale projection")
    parser.add_argument("--project-games", type=int, nargs="+", default=[],
                        help="study sizes to project to (e.g. 4700 47000: default, default:10)")
    args = parser.parse_args(argv)
    from hiergame_data.catalog import recording_names

    if args.scale or len(recording_names(args.dataset)) > 1:
        modes = args.modes or (["1", "2"] if args.no_ray else ["1", "2", "ray"])
        with tempfile.TemporaryDirectory() as tmp:
            rows = scale(args.dataset, args.splits, args.start, args.end, args.config,
                         Path(tmp), modes)
        out = {"dataset": args.dataset, "window": [args.start, args.end],
               "splits": args.splits, "runs": rows,
               "projection": projection(rows, args.project_workers, args.project_games)}
        walls = {r["mode"]: r["wall_seconds"] for r in rows}
        if "workers=1" in walls and "workers=2" in walls:
            out["efficiency_1_to_2"] = round(walls["workers=1"] / (2 * walls["workers=2"]), 3)
        if "workers=2" in walls and MODES["ray"][0] in walls:
            out["ray_overhead_seconds"] = round(walls[MODES["ray"][0]] - walls["workers=2"], 2)
        print(json.dumps(out, indent=1))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        out = staged(args.dataset, args.splits, args.start, args.end, Path(tmp) / "staged")
        if args.cli:
            out["cli_seconds"] = cli_seconds(args.dataset, args.splits, Path(tmp) / "cli")
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        for key, value in out.items():
            print(f"{key:<28} {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
