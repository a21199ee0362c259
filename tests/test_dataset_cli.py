"""Issue 13 on the command line: ``--lenient`` on every dataset command, empty windows.

Uses the shared EP0 sample (skipped when absent) and copy-modified EP0 files in ``tmp_path``.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from hiergame_planner import cli

from shared_data import EP0, require_ep0

DATASET_COMMANDS = (["games"], ["evaluate"], ["run"], ["map-info"], ["plot-game"],
                    ["plot-scenario"])


@pytest.mark.parametrize("command", DATASET_COMMANDS, ids=lambda c: c[0])
def test_every_dataset_command_has_lenient(command, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main([*command, "--help"])
    assert info.value.code == 0 and "--lenient" in capsys.readouterr().out


@pytest.mark.parametrize("window,says", [
    (["--start", "500"], "--start 500 s is after the data"),
    (["--start", "20", "--end", "10"], "--start 20 is after --end 10"),
    (["--end", "0.05"], "--end 0.05 s is before the data"),
])
@pytest.mark.parametrize("command", ["games", "evaluate", "run"])
def test_empty_window_is_an_error_naming_the_time_range(tmp_path, capsys, command, window,
                                                        says):
    require_ep0()
    code = cli.main([command, "--dataset", f"interaction:{EP0}", *window,
                     "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith(f"hiergame {command}: error: ")
    assert says in err and "covers 0.1 .. 200.0 s [empty-window]" in err
    assert not (tmp_path / "out").exists()


def _bad_copy(root: Path) -> Path:
    """EP0 in ``root`` with one 50 m jump (vehicle file line 4, track 1 frame 3)."""
    directory = root / "ep0_bad"
    directory.mkdir()
    for name in ("DR_USA_Intersection_EP0.osm", "pedestrian_tracks_000.csv"):
        shutil.copy(EP0 / name, directory / name)
    lines = (EP0 / "vehicle_tracks_000.csv").read_text().splitlines()
    fields = lines[3].split(",")
    assert fields[:2] == ["1", "3"]
    fields[4] = f"{float(fields[4]) + 50.0:.3f}"
    lines[3] = ",".join(fields)
    (directory / "vehicle_tracks_000.csv").write_text("\n".join(lines) + "\n")
    return directory


def test_lenient_games_prints_the_skip_summary(tmp_path, capsys):
    require_ep0()
    directory = _bad_copy(tmp_path)
    base = ["games", "--dataset", f"interaction:{directory}", "--start", "10", "--end", "10",
            "--workers", "1", "--json"]
    assert cli.main(base) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "vehicle_tracks_000.csv:4: column 5 'x'" in err
    assert "[position-jump]" in err
    assert cli.main([*base, "--lenient"]) == 0
    captured = capsys.readouterr()
    assert "hiergame games: lenient: 1 row skipped (position-jump 1)" in captured.err
    assert "vehicle_tracks_000.csv:4:" in captured.err
    # track 1's outlier is gone; the 10 s step is untouched: the same game as on clean EP0
    assert json.loads(captured.out)["games"] == 1


def test_lenient_run_reports_before_the_window_check(tmp_path, capsys):
    """``run`` reads the data once up front: the summary, then the empty-window error (no
    node is started)."""
    require_ep0()
    directory = _bad_copy(tmp_path)
    code = cli.main(["run", "--dataset", f"interaction:{directory}", "--start", "300",
                     "--lenient", "--out", str(tmp_path / "bag")])
    err = capsys.readouterr().err
    assert code == 2
    assert "hiergame run: lenient: 1 row skipped (position-jump 1)" in err
    assert "hiergame run: error: --start 300 s is after the data" in err


def test_lenient_map_info_counts_nothing_on_clean_data(capsys):
    require_ep0()
    assert cli.main(["map-info", "--dataset", f"interaction:{EP0}", "--lenient"]) == 0
    assert "hiergame map-info: lenient: 0 rows skipped" in capsys.readouterr().err


def test_shifted_track_error_names_both_files_and_the_first_position(tmp_path, capsys):
    require_ep0()
    directory = tmp_path / "ep0_shifted"
    directory.mkdir()
    shutil.copy(EP0 / "DR_USA_Intersection_EP0.osm", directory)
    lines = (EP0 / "vehicle_tracks_000.csv").read_text().splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        fields = line.split(",")
        if fields[0] == "1":  # the whole of track 1, 2 km east: consistent, but off the map
            fields[4] = f"{float(fields[4]) + 2000.0:.3f}"
        out.append(",".join(fields))
    (directory / "vehicle_tracks_000.csv").write_text("\n".join(out) + "\n")
    first_x = float(lines[1].split(",")[4]) + 2000.0
    first_y = float(lines[1].split(",")[5])
    code = cli.main(["games", "--dataset", f"interaction:{directory}", "--start", "10",
                     "--end", "10", "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert f"track 1 of {directory / 'vehicle_tracks_000.csv'}: no lanelet within 6.0 m" in err
    assert f"(first at x={first_x:.2f}, y={first_y:.2f})" in err
    assert f"in map {directory / 'DR_USA_Intersection_EP0.osm'}" in err
    assert "[no-lanelet-near]" in err
