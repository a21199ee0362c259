"""Outputs never clobber (issue 13, D7): ``commands.outputs`` and every command that writes.

Each test builds a dataset directory in tmp (a copy of real files where content matters; the
check itself runs before the dataset is read, so for the refusals the files' names are what
counts) and asserts the one-line error: exit status 2, the path, the reason code, no traceback,
and the input file unchanged.
"""
from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

from hiergame_planner import cli
from hiergame_planner.commands.outputs import OutputError, check_output, dataset_inputs

from shared_data import require_ep0


def dataset(root: Path, truth: bool = True) -> Path:
    """A recording directory by the INTERACTION layout: tracks, pedestrians, signals, map."""
    root.mkdir(parents=True)
    names = ["vehicle_tracks_000.csv", "pedestrian_tracks_000.csv", "signals_000.csv",
             "map.osm"] + (["ground_truth_000.csv"] if truth else [])
    for name in names:
        (root / name).write_text(f"{name}: input data\n", encoding="utf-8")
    return root


def digest(directory: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(directory.iterdir())}


def hiergame(capsys, *argv) -> tuple[int, str, str]:
    capsys.readouterr()
    status = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def refused(capsys, reason: str, path: Path, *argv) -> str:
    """``hiergame ARGV`` exits 2 with one stderr line naming ``path`` and ``[reason]``."""
    status, out, err = hiergame(capsys, *argv)
    assert status == 2 and out == "", (status, out, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert f"{path}: [{reason}]" in err, err
    return err


# ------------------------------------------------------------------ the helper

def test_dataset_inputs_are_every_file_of_the_recording(tmp_path):
    d = dataset(tmp_path / "rec")
    (d / "notes.txt").write_text("not an input")
    assert sorted(p.name for p in dataset_inputs(f"interaction:{d}")) == [
        "ground_truth_000.csv", "map.osm", "pedestrian_tracks_000.csv", "signals_000.csv",
        "vehicle_tracks_000.csv"]
    assert {p.name for p in dataset_inputs(f"interaction:{d}#000")} == \
        {p.name for p in dataset_inputs(f"interaction:{d}")}


def test_check_output_reasons(tmp_path):
    d = dataset(tmp_path / "rec")
    inputs = dataset_inputs(f"interaction:{d}")
    cases = [(d / "vehicle_tracks_000.csv", "file", "output-is-input"),
             (d / "map.osm", "file", "output-is-input"),
             (d, "dir", "output-is-input"),          # the dataset directory itself
             (tmp_path, "dir", "output-is-input"),   # a directory holding the inputs
             (d, "bag", "output-is-input"),
             (d, "file", "is-a-directory"),
             (d / "map.osm", "dir", "output-is-input")]
    for path, kind, reason in cases:
        for force in (False, True):  # --force never allows writing over an input
            with pytest.raises(OutputError, match=rf"\[{reason}\]") as err:
                check_output(path, kind, inputs, force)
            assert err.value.reason == reason and err.value.path == path
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "old.csv").write_text("x")
    (tmp_path / "empty").mkdir()
    (tmp_path / "file.png").write_text("x")
    with pytest.raises(OutputError, match=r"\[not-empty\]"):
        check_output(tmp_path / "full", "dir", inputs)
    assert check_output(tmp_path / "full", "dir", inputs, force=True) == tmp_path / "full"
    assert check_output(tmp_path / "empty", "dir", inputs) == tmp_path / "empty"
    assert check_output(tmp_path / "new" / "dir", "dir", inputs) == tmp_path / "new" / "dir"
    with pytest.raises(OutputError, match=r"\[exists\]"):
        check_output(tmp_path / "file.png", "file", inputs)
    assert check_output(tmp_path / "file.png", "file", inputs, force=True)
    with pytest.raises(OutputError, match=r"\[not-a-directory\]"):
        check_output(tmp_path / "file.png", "dir", inputs, force=True)
    with pytest.raises(OutputError, match=r"\[exists\].*never overwritten"):
        check_output(tmp_path / "empty", "bag", inputs, force=True)
    with pytest.raises(ValueError, match="output kind"):
        check_output(tmp_path / "x", "pipe")


def test_a_symbolic_link_to_an_input_is_the_input(tmp_path):
    d = dataset(tmp_path / "rec")
    link = tmp_path / "games.jsonl"
    link.symlink_to(d / "vehicle_tracks_000.csv")
    with pytest.raises(OutputError, match=r"\[output-is-input\]"):
        check_output(link, "file", dataset_inputs(f"interaction:{d}"), force=True)
    relative = d / "sub" / ".." / "signals_000.csv"
    with pytest.raises(OutputError, match=r"\[output-is-input\]"):
        check_output(relative, "file", dataset_inputs(f"interaction:{d}"), force=True)


# ------------------------------------------------------------------ the commands

def test_games_out_never_replaces_an_input(tmp_path, capsys):
    d = dataset(tmp_path / "rec")
    before = digest(d)
    for name in ("vehicle_tracks_000.csv", "pedestrian_tracks_000.csv", "signals_000.csv",
                 "map.osm", "ground_truth_000.csv"):
        for force in ((), ("--force",)):
            refused(capsys, "output-is-input", d / name, "games", "--dataset",
                    f"interaction:{d}", "--out", d / name, *force)
    assert digest(d) == before


def test_games_out_over_an_existing_file_needs_force(tmp_path, capsys):
    d = dataset(tmp_path / "rec")
    old = tmp_path / "games.jsonl"
    old.write_text("previous run\n")
    refused(capsys, "exists", old, "games", "--dataset", f"interaction:{d}", "--out", old)
    assert old.read_text() == "previous run\n"
    # with --force the check passes and the (fake) dataset is what fails
    status, _, err = hiergame(capsys, "games", "--dataset", f"interaction:{d}", "--out", old,
                              "--force")
    assert status == 2 and "[exists]" not in err and "vehicle_tracks_000.csv" in err


def test_evaluate_refuses_a_non_empty_directory_and_the_dataset(tmp_path, capsys):
    d = dataset(tmp_path / "rec")
    before = digest(d)
    report = tmp_path / "report"
    report.mkdir()
    (report / "lambda.csv").write_text("an earlier run\n")
    refused(capsys, "not-empty", report, "evaluate", "--dataset", f"interaction:{d}",
            "--out", report)
    for force in ((), ("--force",)):
        refused(capsys, "output-is-input", d, "evaluate", "--dataset", f"interaction:{d}",
                "--out", d, *force)
        refused(capsys, "output-is-input", tmp_path, "evaluate", "--dataset",
                f"interaction:{d}", "--out", tmp_path, *force)
    status, _, err = hiergame(capsys, "evaluate", "--dataset", f"interaction:{d}", "--out",
                              report, "--force")
    assert status == 2 and "[not-empty]" not in err  # past the check: the fake data fails
    assert digest(d) == before and (report / "lambda.csv").read_text() == "an earlier run\n"


def test_plots_refuse_inputs_and_existing_files(tmp_path, capsys):
    d = dataset(tmp_path / "rec")
    before = digest(d)
    png = tmp_path / "scene.png"
    png.write_bytes(b"old figure")
    for command, extra in (("plot-scenario", ()), ("plot-game", ("--subject", "1"))):
        base = (command, "--dataset", f"interaction:{d}", "--time", "1", *extra)
        refused(capsys, "exists", png, *base, "--out", png)
        refused(capsys, "output-is-input", d / "map.osm", *base, "--out", d / "map.osm",
                "--force")
    assert digest(d) == before and png.read_bytes() == b"old figure"


def test_generate_scenario_refuses_a_non_empty_directory(tmp_path, capsys):
    d = dataset(tmp_path / "rec")
    before = digest(d)
    refused(capsys, "not-empty", d, "generate-scenario", "--out", d, "--duration", "1")
    assert digest(d) == before


def test_generate_scenario_never_writes_into_the_default_cache(tmp_path, capsys, monkeypatch):
    cache = tmp_path / "cache"
    entry = dataset(cache / "default-abc")
    monkeypatch.setenv("HIERGAME_CACHE", str(cache))
    refused(capsys, "output-is-input", entry, "generate-scenario", "--out", entry,
            "--duration", "1", "--force")


def test_run_refuses_an_existing_bag_and_the_dataset(tmp_path, capsys):
    pytest.importorskip("rclpy")
    d = dataset(tmp_path / "rec")
    (tmp_path / "bag").mkdir()
    refused(capsys, "exists", tmp_path / "bag", "run", "--dataset", f"interaction:{d}",
            "--out", tmp_path / "bag")
    refused(capsys, "output-is-input", d, "run", "--dataset", f"interaction:{d}", "--out", d)


def test_the_real_sample_is_protected(tmp_path, capsys):
    ep0 = require_ep0()
    copy = tmp_path / "EP0"
    copy.mkdir()
    for file in ep0.iterdir():  # copyfile: the shared sample is read-only, the copy is not
        shutil.copyfile(file, copy / file.name)
    before = digest(copy)
    tracks = sorted(copy.glob("vehicle_tracks_*.csv"))[0]
    refused(capsys, "output-is-input", tracks, "games", "--dataset", f"interaction:{copy}",
            "--out", tracks, "--force")
    assert digest(copy) == before
