"""The batch study (issue 12): tasks, workers, Ray, resume cache, many recordings, progress.

The central property: the rows of (recording, chunk) tasks, concatenated in task order, are the
rows of the serial path (``errors_from_recording``) byte for byte, for any chunking and any
executor.  Real EP0 data on short windows (a few seconds of task time each).
"""
from __future__ import annotations

import dataclasses
import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from hiergame_planner import cli
from hiergame_planner.batch.cache import TaskCache, task_key
from hiergame_planner.batch.config import BatchConfig
from hiergame_planner.batch.driver import run_study
from hiergame_planner.batch.executors import _Shares
from hiergame_planner.batch.progress import Progress
from hiergame_planner.batch.tasks import chunks, make_tasks
from hiergame_planner.config import Config
from hiergame_planner.models import get
from shared_data import EP0, two_recordings

ROOT = Path(__file__).resolve().parents[1]
MODELS = ("Ql1:MX_S(1)", "QlkR:BR-R:MM_S(1+G)", "PNE-QE:MX_S(1+B)")
WINDOW = (10.0, 30.0)


def _csv(frame: pd.DataFrame) -> str:
    return frame.to_csv(index=False)


def _same_tables(a, b) -> None:
    for name in ("errors", "baselines", "labels", "trajectories"):
        assert _csv(getattr(a, name)) == _csv(getattr(b, name)), name
    assert a.counts == b.counts and list(a.counts) == list(b.counts)


def _serial_table(recording, imap, core):
    from hiergame_planner.estimation.pipeline import errors_from_recording

    builder = dataclasses.replace(core.builder, start=WINDOW[0], end=WINDOW[1])
    return errors_from_recording(recording, imap, builder, tuple(get(m) for m in MODELS),
                                 core.estimation, core)


def _study(recording, core, chunk):
    core = dataclasses.replace(core, batch=BatchConfig(chunk_steps=chunk))
    return make_tasks([recording], [f"interaction:{EP0}"], MODELS, core.estimation, core,
                      *WINDOW)


def _quiet():
    return Progress("test", stream=io.StringIO())


def test_chunks_carry_the_previous_step():
    assert chunks([10, 20, 30, 40, 50], 2) == [((10, 20), None), ((30, 40), 20), ((50,), 40)]
    assert chunks([], 3) == []


@pytest.fixture(scope="module")
def serial(ep0_scene):
    recording, imap = ep0_scene
    return _serial_table(recording, imap, Config())


@pytest.mark.parametrize("chunk,workers", [(1, 1), (7, 1), (3, 2)])
def test_tasks_give_the_serial_rows_for_any_chunking_and_workers(ep0_scene, serial, chunk,
                                                                   workers):
    recording, _ = ep0_scene
    study = _study(recording, Config(), chunk)
    assert len(study.tasks) == -(-21 // chunk)  # planning steps 10 .. 30 s
    done = run_study(study, TaskCache(None), _quiet(), workers=workers)
    assert done.computed == len(study.tasks) and done.cached == 0
    assert len(serial.errors) > 0 and serial.counts.get("BR-prev missing", 0) > 0
    _same_tables(done.table, serial)


def test_a_real_local_ray_gives_the_serial_rows(ep0_scene, serial):
    pytest.importorskip("ray")
    recording, _ = ep0_scene
    study = _study(recording, Config(), 5)
    done = run_study(study, TaskCache(None), _quiet(), workers=2, use_ray=True)
    _same_tables(done.table, serial)


def test_cache_hits_give_the_same_rows_and_keys_follow_the_inputs(ep0_scene, serial,
                                                                  tmp_path):
    recording, _ = ep0_scene
    study = _study(recording, Config(), 10)
    cache = TaskCache(tmp_path / "cache")
    first = run_study(study, cache, _quiet())
    assert first.computed == 3 and cache.stored == 3
    again = run_study(study, TaskCache(tmp_path / "cache"), _quiet())
    assert again.computed == 0 and again.cached == 3
    _same_tables(again.table, serial)
    task = study.tasks[1]
    other = dataclasses.replace(task, core=dataclasses.replace(
        task.core, utility=dataclasses.replace(task.core.utility, sigma=1.5)))
    assert len({task_key(task), task_key(other), task_key(dataclasses.replace(
        task, models=MODELS[:1])), task_key(dataclasses.replace(task, frames=task.frames[1:]))
                }) == 4
    # the key is location-independent: the same files elsewhere give the same key
    copy = tmp_path / "copy"
    copy.mkdir()
    for path in EP0.iterdir():
        (copy / path.name).symlink_to(path)
    moved = dataclasses.replace(task, recording=f"interaction:{copy}")
    assert task_key(moved) == task_key(task)


def test_recording_names_expand_datasets_of_many_recordings(tmp_path, ep0_dir):
    from hiergame_data.catalog import open_dataset, recording_names
    from hiergame_data.errors import DatasetNameError

    scene = two_recordings(tmp_path)
    assert recording_names(f"interaction:{scene}") == (f"interaction:{scene}#000",
                                                       f"interaction:{scene}#001")
    assert recording_names(f"interaction:{EP0}") == (f"interaction:{EP0}",)
    assert recording_names("default:3") == ("default", "default#1", "default#2")
    assert recording_names("default:1") == ("default",) == recording_names("default")
    for bad in ("default:0", "default:x"):
        with pytest.raises(DatasetNameError, match="default:K"):
            recording_names(bad)
    with pytest.raises(DatasetNameError, match="3 recordings"):
        open_dataset("default:3")


def _evaluate(out: Path, dataset: str, *extra: str) -> int:
    return cli.main(["evaluate", "--dataset", dataset, "--out", str(out), "--models", *MODELS,
                     "--splits", "2", "--start", "10", "--end", "20", "--no-cache", *extra])


def test_evaluate_pools_recordings_and_reports_each(tmp_path, ep0_dir, capsys):
    scene = two_recordings(tmp_path)
    assert _evaluate(tmp_path / "one", f"interaction:{EP0}") == 0
    assert _evaluate(tmp_path / "two", f"interaction:{scene}", "--workers", "2") == 0
    one = pd.read_csv(tmp_path / "one" / "errors.csv")
    two = pd.read_csv(tmp_path / "two" / "errors.csv")
    assert len(two) == 2 * len(one) and two["game_id"].nunique() == 2 * one["game_id"].nunique()
    assert set(two["game_id"].str.split("/").str[0]) == {"map#000", "map#001"}
    report = (tmp_path / "two" / "report.md").read_text()
    assert "## Recordings" in report and "The fits above pool 2 recordings." in report
    games = one["game_id"].nunique()
    assert f"| interaction:{scene}#001 |" in report
    assert "## Recordings" not in (tmp_path / "one" / "report.md").read_text()
    assert games > 0
    capsys.readouterr()


def test_a_bad_recording_stops_before_computing_unless_keep_going(tmp_path, ep0_dir, capsys):
    scene = two_recordings(tmp_path, bad=True)
    assert _evaluate(tmp_path / "stop", f"interaction:{scene}") == 2
    err = capsys.readouterr().err
    assert "1 of 3 recording(s) cannot be used" in err and "vehicle_tracks_002.csv" in err
    assert "games built" not in err and not (tmp_path / "stop").exists()
    assert _evaluate(tmp_path / "go", f"interaction:{scene}", "--keep-going") == 0
    err = capsys.readouterr().err
    assert f"left out interaction:{scene}#002" in err
    report = (tmp_path / "go" / "report.md").read_text()
    assert "Left out (`--keep-going`)" in report and "vehicle_tracks_002.csv" in report
    assert "The fits above pool 2 recordings." in report


def test_progress_is_a_bar_on_a_terminal_and_periodic_lines_otherwise():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    now = [0.0]
    plain = io.StringIO()
    progress = Progress("evaluate", total=4, models=30, stream=plain, interval_s=10,
                        clock=lambda: now[0])
    for step in range(4):
        now[0] += 4.0
        progress.task(games=5, solved=4)
    lines = plain.getvalue().splitlines()
    assert lines == ["evaluate: tasks 3/4: 15 games built, 360 model solves, 1.25 games/s, "
                     "4 s left",
                     "evaluate: tasks 4/4: 20 games built, 480 model solves, 1.25 games/s"]
    tty = Tty()
    bar = Progress("evaluate", total=2, models=1, stream=tty, clock=lambda: 1.0)
    bar.task(games=3, solved=3, cached=True)
    bar.done("finished")
    text = tty.getvalue()
    assert text.startswith("\r\033[Kevaluate: [############............] tasks 1/2 "
                           "(1 from cache): 3 games built")
    assert text.endswith("\nevaluate: finished\n")


def test_a_study_killed_with_sigkill_resumes_computing_only_what_is_missing(tmp_path, ep0_dir):
    """SIGKILL mid-study, then rerun: the cached tasks are loaded, at most the one in flight
    (serial run) is lost, and the outputs equal an uninterrupted run's."""
    config = tmp_path / "c.yaml"
    config.write_text("batch: {chunk_steps: 2}\n")
    cache = tmp_path / "cache"
    base = [sys.executable, "-m", "hiergame_planner.cli", "evaluate", "--dataset",
            f"interaction:{EP0}", "--models", *MODELS, "--splits", "2", "--start", "10",
            "--end", "35", "--config", str(config)]
    entries = lambda: sorted(cache.rglob("*.pkl"))  # noqa: E731
    proc = subprocess.Popen(base + ["--out", str(tmp_path / "killed"), "--cache", str(cache)],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while len(entries()) < 3 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = len(entries())
    assert 3 <= kept < 13, "the study finished before it could be killed"
    done = subprocess.run(base + ["--out", str(tmp_path / "resumed"), "--cache", str(cache)],
                          cwd=ROOT, capture_output=True, text=True, check=True)
    assert f"13 tasks ({13 - kept} computed, {kept} from cache" in done.stderr
    subprocess.run(base + ["--out", str(tmp_path / "fresh"), "--no-cache"], cwd=ROOT,
                   capture_output=True, check=True)
    for name in ("errors.csv", "labels.csv", "baselines.csv", "lambda.csv", "report.md"):
        assert (tmp_path / "resumed" / name).read_bytes() == \
            (tmp_path / "fresh" / name).read_bytes(), name


@pytest.mark.parametrize("n_tasks,workers,order", [
    (10, 2, [0, 1, 0, 1, 0, 0, 0, 0, 0, 0, 1, 1]), (7, 3, [2, 2, 2, 2, 0, 1, 1, 0, 0, 0]),
    (1, 2, [1, 0, 1]), (5, 1, [0] * 6)])
def test_processes_work_through_contiguous_shares(n_tasks, workers, order):
    """Each process gets a contiguous run of the tasks (so it opens a recording and matches
    its vehicles once); one whose run is done takes the others' last tasks, last first; every
    task is handed out exactly once, whoever asks when."""
    shares = _Shares(list(range(n_tasks)), workers)
    got: dict[int, list] = {w: [] for w in range(workers)}
    for w in order:
        task = shares.next(w)
        if task is not None:
            got[w].append(task)
    handed = sorted(t for tasks in got.values() for t in tasks)
    assert handed == list(range(n_tasks)) and all(shares.next(w) is None for w in range(workers))
    size = -(-n_tasks // workers)
    for w, tasks in got.items():
        own = [t for t in tasks if t // size == w]
        assert tasks[:len(own)] == list(range(w * size, w * size + len(own)))  # its run first
        for victim in set(range(workers)) - {w}:
            taken = [t for t in tasks if t // size == victim]
            assert taken == sorted(taken, reverse=True)               # from the back


_PRELOAD_SCRIPT = """
import sys
from concurrent.futures import ProcessPoolExecutor


def imported(name):
    return name in sys.modules


if __name__ == "__main__":
    from hiergame_planner.batch.executors import forkserver_context

    with ProcessPoolExecutor(1, mp_context=forkserver_context(sys.argv[1])) as pool:
        print(sys.argv[1] in sys.modules, pool.submit(imported, sys.argv[1]).result())
"""


@pytest.mark.parametrize("module", ["hiergame_planner.examples", "no_such_module_anywhere"])
def test_the_fork_server_imports_what_workers_need_before_forking_them(tmp_path, module):
    """``forkserver_context``: in a fresh interpreter, the worker process has the module
    imported though neither it nor the parent imported it (a name that does not import is
    skipped, as multiprocessing skips it: the workers still start)."""
    script = tmp_path / "preload.py"
    script.write_text(_PRELOAD_SCRIPT)
    out = subprocess.run([sys.executable, str(script), module], capture_output=True, text=True,
                         timeout=120, check=True).stdout.split()
    assert out == ["False", str(module == "hiergame_planner.examples")], out
