"""The ground-truth reader's fast path (issue 12): same outcome as the row-by-row reader.

``ground_truth._read_fast`` either proves a whole truth file clean and in order, or returns
``None`` (the file is then read row by row, the single source of every error).  These tests
check that it is taken on the default scenario's truth with a bit-identical result, and
(property test) that on randomly damaged small files :func:`read_ground_truth` gives exactly
what the row-by-row reader gives: the same tracks or the same error.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from hiergame_data import ground_truth
from hiergame_data.catalog import recording_files
from hiergame_data.errors import DatasetError
from hiergame_data.ground_truth import (GROUND_TRUTH_COLUMNS, ground_truth_filename,
                                        read_ground_truth, write_ground_truth)
from test_dataset_fastpath import JUNK, _text, fast_and_slow, mutated

#: Junk that is valid in some truth column but maybe not in the one it lands in.
TRUTH_JUNK = JUNK + ["left", "through", "free", "green", "amber", "none", "stop", "occupied",
                     "2", "-2", "1.0", "10.000", "-1"]


def truth_key(truth) -> tuple:
    """Every track's columns as (name, dtype, shape, bytes, writeable): equal = bit for bit."""
    return tuple((tid, tuple((name, a.dtype.str, a.shape, a.tobytes(), a.flags.writeable)
                             for name, a in track.columns.items()))
                 for tid, track in truth.tracks.items()) + (truth.source,)


def outcome(path: Path) -> tuple:
    """``("ok", truth_key)`` or ``("error", type, str, file, line, column, index, reason)``."""
    try:
        return ("ok", truth_key(read_ground_truth(path)))
    except DatasetError as error:
        return ("error", type(error).__name__, str(error), error.file, error.line, error.column,
                error.column_index, error.reason)


def both_paths(path: Path) -> tuple[tuple, tuple]:
    """The outcome with the fast path enabled, then row by row."""
    return fast_and_slow(ground_truth, lambda: outcome(path))


def test_default_truth_fast_path_is_bit_identical():
    files = recording_files("default")
    path = files.directory / ground_truth_filename(files.recording)
    assert ground_truth._read_fast(path) is not None
    fast, slow = both_paths(path)
    assert fast[0] == "ok" and fast == slow


def base_rows() -> list[list[str]]:
    """Vehicles 3 (5 frames) and 8 (4 frames) as written by :func:`write_ground_truth`: every
    categorical column, a flag of each value, ids -1, a yield and ``stops_within`` -1."""
    n3, n8 = 5, 4
    rows = {"track_id": [3] * n3 + [8] * n8, "frame": list(range(7, 7 + n3)) + list(range(1, 5)),
            "movement": ["left"] * n3 + ["right"] * n8,
            "reason": ["free", "leader", "signal", "conflict", "pedestrian", "free", "free",
                       "leader", "leader"],
            "signal": ["green", "amber", "red", "red", "green"] + ["green"] * n8,
            "amber_decision": ["none", "stop", "stop", "stop", "none"] + ["none"] * n8,
            "gap_accepted": [1, 1, 1, 0, 0] + [1] * n8,
            "yield_cause": ["none", "none", "none", "gap", "occupied"] + ["room"] * n8,
            "yield_to": [-1, -1, -1, 8, 8] + [3] * n8, "held": [0, 0, 1, 1, 0] + [0] * n8,
            "leader_id": [-1] * n3 + [3] * n8,
            "leader_movement": ["none"] * n3 + ["left"] * n8,
            "leader_in_junction": [0] * n3 + [1, 1, 0, 0], "passed_line": [0, 0, 0, 1, 1] + [1] * n8,
            "in_junction": [0, 0, 0, 1, 1] + [1, 1, 1, 0],
            "v": [10.0, 8.25, 4.5, 0.0, 0.05] + [12.5, 12.25, 12.0, 11.875],
            "a": [-1.5, -2.25, -3.0, 0.0, 0.5] + [-0.25] * n8,
            "stopped": [0, 0, 0, 1, 1] + [0] * n8, "stops_within": [1, 1, 1, 1, 1, 0, 0, -1, -1]}
    with tempfile.TemporaryDirectory() as tmp:
        text = write_ground_truth(Path(tmp) / "ground_truth_000.csv", rows).read_text()
    return [line.split(",") for line in text.splitlines()[1:]]


@settings(max_examples=200)
@given(data=st.data())
def test_random_damage_gives_the_slow_paths_outcome(data):
    header, rows, ends = data.draw(mutated(base_rows(), GROUND_TRUTH_COLUMNS,
                                           ("junk", "swap", "dup", "drop", "blank", "crlf",
                                            "header"), TRUTH_JUNK))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ground_truth_000.csv"
        path.write_text(_text(header, rows, ends), newline="")
        fast, slow = both_paths(path)
    assert fast == slow


def test_the_undamaged_small_file_takes_the_fast_path(tmp_path):
    path = tmp_path / "ground_truth_000.csv"
    path.write_text(_text(list(GROUND_TRUTH_COLUMNS), base_rows(), []), newline="")
    assert ground_truth._read_fast(path) is not None
    fast, slow = both_paths(path)
    assert fast[0] == "ok" and fast == slow
