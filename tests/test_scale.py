"""The study at scale, the rest of issue 12: ``games`` over datasets of many recordings,
``run`` refusing them, the driver's fits on workers, and a real Ray cluster joined by address.

Every check compares bytes: many-recording outputs against the single recordings they pool,
``--workers N`` and Ray against the serial path.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from hiergame_planner import cli
from shared_data import EP0, require_ep0, two_recordings

WINDOW = ("--start", "10", "--end", "14")


def _games(capsys, dataset: str, *extra: str) -> dict:
    assert cli.main(["games", "--dataset", dataset, "--json", *WINDOW, *extra]) == 0
    return json.loads(capsys.readouterr().out)


def test_games_pools_many_recordings_and_counts_each(tmp_path, ep0_dir, capsys):
    scene = two_recordings(tmp_path)
    one = _games(capsys, f"interaction:{EP0}", "--workers", "1", "--out",
                 str(tmp_path / "one.jsonl"))
    two = _games(capsys, f"interaction:{scene}", "--workers", "1", "--out",
                 str(tmp_path / "w1.jsonl"))
    again = _games(capsys, f"interaction:{scene}", "--workers", "2", "--out",
                   str(tmp_path / "w2.jsonl"))
    assert one["games"] > 0 and "recordings" not in one
    # both recordings are EP0: every count doubles, every fraction stays
    assert [r["dataset"] for r in two["recordings"]] == [f"interaction:{scene}#000",
                                                         f"interaction:{scene}#001"]
    assert [r["games"] for r in two["recordings"]] == [one["games"]] * 2
    assert two["games"] == 2 * one["games"] and two["subjects"] == 2 * one["subjects"]
    for key in ("players_hist", "tasks", "observed_kinds", "dropped_reasons"):
        assert two[key] == {k: 2 * v for k, v in one[key].items()}, key
    assert two["subject_factors"] == {f: {k: 2 * v for k, v in levels.items()}
                                      for f, levels in one["subject_factors"].items()}
    for key in ("map_fit_inside_fraction", "map_fit_footprint_overlap", "coinciding_fraction",
                "identical_prototype_fraction"):
        assert two[key] == one[key], key
    assert two["label_method_agreement"]["n"] == 2 * one["label_method_agreement"]["n"]
    assert two["label_method_agreement"]["fraction_equal"] == \
        one["label_method_agreement"]["fraction_equal"]
    assert two["label_agreement"] is None  # recorded data: no ground truth anywhere
    # the per-game lines: recording 000's, then 001's, byte-identical for any --workers
    lines = (tmp_path / "w1.jsonl").read_bytes()
    assert lines == (tmp_path / "w2.jsonl").read_bytes()
    ids = [json.loads(line)["game_id"] for line in lines.splitlines()]
    single = [json.loads(line)["game_id"] for line in
              (tmp_path / "one.jsonl").read_bytes().splitlines()]
    tail = [i.split("/", 1)[1] for i in single]
    assert [i.split("/", 1)[1] for i in ids] == tail + tail
    assert [i.split("/")[0] for i in ids] == ["map#000"] * len(tail) + ["map#001"] * len(tail)
    for key in ("recordings", "seconds", "work"):  # work: caches are per worker process
        again.pop(key), two.pop(key)
    assert again == two


def test_games_text_lists_the_recordings_and_a_bad_one_stops_everything(tmp_path, ep0_dir,
                                                                        capsys):
    scene = two_recordings(tmp_path)
    assert cli.main(["games", "--dataset", f"interaction:{scene}", *WINDOW,
                     "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert f"\nrecordings\n  interaction:{scene}#000" in text
    (scene / "vehicle_tracks_002.csv").write_text("track_id,frame_id\n1;2\n")
    assert cli.main(["games", "--dataset", f"interaction:{scene}", *WINDOW, "--workers",
                     "1", "--out", str(tmp_path / "g.jsonl")]) == 2
    err = capsys.readouterr().err
    assert "1 of 3 recording(s) cannot be used" in err and "vehicle_tracks_002.csv" in err
    assert "games built" not in err and not (tmp_path / "g.jsonl").exists()


def test_run_refuses_a_dataset_of_several_recordings_naming_the_option(tmp_path, ep0_dir,
                                                                       capsys):
    scene = two_recordings(tmp_path)
    for dataset, count in ((f"interaction:{scene}", 2), ("default:3", 3)):
        assert cli.main(["run", "--dataset", dataset, "--out", str(tmp_path / "bag")]) == 2
        err = capsys.readouterr().err
        assert f"hiergame run: error: --dataset {dataset} has {count} recordings" in err
        assert "interaction:DIR#REC" in err and "hiergame evaluate" in err
        assert not (tmp_path / "bag").exists()


MODELS = ("Ql1:MX_S(1)", "QlkR:BR-R:MM_S(1+G)", "PNE-QE:MX_S(1+B)")


def _evaluate(out: Path, *extra: str) -> int:
    return cli.main(["evaluate", "--dataset", f"interaction:{EP0}", "--out", str(out),
                     "--models", *MODELS, "--splits", "3", "--start", "10", "--end", "20",
                     "--no-cache", *extra])


def _same_files(a: Path, b: Path) -> None:
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir()) and "lambda.csv" in names
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


@pytest.fixture(scope="module")
def serial_out(tmp_path_factory):
    require_ep0()
    out = tmp_path_factory.mktemp("serial") / "out"
    assert _evaluate(out) == 0
    return out


def test_the_driver_fits_on_workers_give_the_serial_outputs(tmp_path, serial_out, capsys):
    assert _evaluate(tmp_path / "w2", "--workers", "2") == 0
    assert "evaluate: heldout: 3/3" in capsys.readouterr().err  # one job per model
    _same_files(serial_out, tmp_path / "w2")


def _free_ports(count: int) -> list[int]:
    """``count`` distinct TCP ports free right now on 127.0.0.1."""
    socks = [socket.socket() for _ in range(count)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def _ray_env() -> dict:
    """The environment of the cluster and of the driver joining it: no usage reports, and no
    token authentication (Ray 2.60 enables it by default with a token file in the home
    directory; a cluster that uses it needs ``RAY_AUTH_MODE=token`` and the token in the
    driver's environment, Ray's own mechanism, which ``--ray ADDRESS`` leaves to Ray)."""
    return {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "disabled"}


@pytest.fixture
def ray_cluster():
    """A real Ray cluster of one head node with 2 CPUs, started with ``ray start --head
    --block`` in its own process group and temporary directory (every port chosen free, so
    other Rays on the machine are not touched); its address.  Teardown ends exactly that
    process group (SIGTERM, which ``ray start --block`` answers by stopping its daemons):
    ``ray stop`` would stop every Ray of the machine."""
    pytest.importorskip("ray")
    ray_bin = Path(sys.executable).with_name("ray")
    temp = Path(tempfile.mkdtemp(prefix="hgray", dir="/tmp"))  # short: Ray's socket paths
    gcs, agent, metrics, grpc, manager, node = _free_ports(6)
    workers = _free_ports(1)[0]
    command = [str(ray_bin), "start", "--head", "--block", "--num-cpus", "2",
               "--port", str(gcs),
               "--dashboard-agent-listen-port", str(agent), "--metrics-export-port",
               str(metrics), "--dashboard-agent-grpc-port", str(grpc),
               "--object-manager-port", str(manager), "--node-manager-port", str(node),
               "--min-worker-port", str(workers), "--max-worker-port", str(workers + 50),
               "--include-dashboard", "false", "--disable-usage-stats",
               "--temp-dir", str(temp)]
    env = _ray_env()
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True, env=env)
    log = []
    try:
        deadline = time.monotonic() + 120
        for line in proc.stdout:
            log.append(line)
            if "Ray runtime started" in line or time.monotonic() > deadline:
                break
        assert any("Ray runtime started" in line for line in log), "".join(log)
        yield f"127.0.0.1:{gcs}"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        shutil.rmtree(temp, ignore_errors=True)


def test_joining_a_running_ray_cluster_gives_the_serial_outputs(tmp_path, serial_out,
                                                                 ray_cluster):
    """``hiergame evaluate --ray HOST:PORT`` in a fresh process: tasks and fits run on the
    cluster, the outputs are the serial run's byte for byte, and the cluster outlives the
    driver (a second driver joins it again)."""
    command = [sys.executable, "-m", "hiergame_planner.cli", "evaluate", "--dataset",
               f"interaction:{EP0}", "--models", *MODELS, "--splits", "3", "--start", "10",
               "--end", "20", "--no-cache", "--ray", ray_cluster]
    for run in ("ray", "again"):
        done = subprocess.run(command + ["--out", str(tmp_path / run)], capture_output=True,
                              text=True, env=_ray_env(), timeout=300)
        assert done.returncode == 0, done.stderr[-3000:]
        assert "evaluate: heldout: 3/3" in done.stderr
        _same_files(serial_out, tmp_path / run)


_FLOATS = {"time", "error", "error_l0"}
_INTS = {"agent", "n_agents"}


def _value(column: str, draw):
    """A random value of the type ``column`` holds in a task's rows (NaN among the floats)."""
    from hiergame_planner.estimation.trajectory_errors import METRICS

    if column in _FLOATS or column in METRICS:
        return draw(st.one_of(st.floats(-1e3, 1e3), st.just(float("nan"))))
    if column in _INTS:
        return draw(st.integers(0, 9))
    return draw(st.sampled_from(["", "a", "proceed-turn (normal)", "NA"]))


@settings(max_examples=40, deadline=None)
@given(data=st.data(), sizes=st.lists(st.tuples(*[st.integers(0, 3)] * 4), min_size=1,
                                      max_size=5))
def test_assembled_frames_equal_the_table_of_all_rows(data, sizes):
    """Tasks' rows framed one by one and concatenated (empty tasks included) give the table
    ``table_from_parts`` builds from all rows at once: the same dtypes and the same CSV."""
    from hiergame_planner.batch.tasks import PART_COLUMNS, TaskResult, assemble, framed
    from hiergame_planner.estimation.errors import table_from_parts

    results, everything = [], ([], [], [], [])
    for index, counts in enumerate(sizes):
        parts = tuple([tuple(_value(c, data.draw) for c in columns) for _ in range(n)]
                      for n, columns in zip(counts, PART_COLUMNS))
        for into, rows in zip(everything, parts):
            into.extend(rows)
        results.append(TaskResult(index, parts, {"games": 1}, 1, 1, 1, (), 0.0))
    mixed = [framed(r) if k % 2 else r for k, r in enumerate(results)]
    got, want = assemble(reversed(mixed)), table_from_parts(everything, {"games": len(sizes)})
    for name in ("errors", "baselines", "labels", "trajectories"):
        a, b = getattr(got, name), getattr(want, name)
        assert list(a.dtypes.astype(str)) == list(b.dtypes.astype(str)), name
        assert a.to_csv(index=False) == b.to_csv(index=False), name
    assert got.counts["games"] == len(sizes)
