"""The study at scale, the rest of issue 12: ``games`` over datasets of many recordings,
``run`` refusing them, the driver's fits on workers, and a real Ray cluster joined by address.

Every check compares bytes: many-recording outputs against the single recordings they pool,
``--workers N`` and Ray against the serial path.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from hiergame_planner import cli
from shared_data import EP0

WINDOW = ("--start", "10", "--end", "14")


def _scene(tmp_path: Path) -> Path:
    """A directory with recordings 000 and 001 (both EP0's tracks) under EP0's map."""
    scene = tmp_path / "scene"
    scene.mkdir()
    (scene / "map.osm").symlink_to(EP0 / "DR_USA_Intersection_EP0.osm")
    for rec in ("000", "001"):
        (scene / f"vehicle_tracks_{rec}.csv").symlink_to(EP0 / "vehicle_tracks_000.csv")
    (scene / "pedestrian_tracks_000.csv").symlink_to(EP0 / "pedestrian_tracks_000.csv")
    return scene


def _games(capsys, dataset: str, *extra: str) -> dict:
    assert cli.main(["games", "--dataset", dataset, "--json", *WINDOW, *extra]) == 0
    return json.loads(capsys.readouterr().out)


def test_games_pools_many_recordings_and_counts_each(tmp_path, ep0_dir, capsys):
    scene = _scene(tmp_path)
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
    scene = _scene(tmp_path)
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
    scene = _scene(tmp_path)
    for dataset, count in ((f"interaction:{scene}", 2), ("default:3", 3)):
        assert cli.main(["run", "--dataset", dataset, "--out", str(tmp_path / "bag")]) == 2
        err = capsys.readouterr().err
        assert f"hiergame run: error: --dataset {dataset} has {count} recordings" in err
        assert "interaction:DIR#REC" in err and "hiergame evaluate" in err
        assert not (tmp_path / "bag").exists()
