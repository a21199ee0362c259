"""The INTERACTION reader's fast path (issues 11, 12): same outcome as the row-by-row reader.

``interaction._read_fast`` either proves a whole track file clean or returns ``None`` (the file
is then read row by row).  These tests check that it is taken on the real files (the default
scenario and EP0) with bit-identical Recordings, that it refuses what it cannot be sure of, and
(property test) that on randomly damaged small files the public reader, strict and lenient,
gives exactly what the row-by-row reader gives: the same Recording or the same error.
"""
from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hiergame_data import fastcsv, interaction
from hiergame_data.catalog import open_dataset, recording_files
from hiergame_data.errors import DatasetError
from hiergame_data.interaction import (PEDESTRIAN_COLUMNS, VEHICLE_COLUMNS, ReaderConfig,
                                       read_interaction)

OSM = "<?xml version='1.0' encoding='UTF-8'?>\n<osm version='0.6' generator='test'>\n</osm>\n"


def track_key(track) -> tuple:
    """Every field of a Track; arrays as (dtype, shape, bytes), so equal means bit for bit."""
    out = []
    for f in dataclasses.fields(track):
        value = getattr(track, f.name)
        if isinstance(value, np.ndarray):
            out.append((f.name, value.dtype.str, value.shape, value.tobytes()))
        else:
            out.append((f.name, type(value).__name__, value))
    return tuple(out)


def recording_key(rec) -> tuple:
    """Every field of a Recording (tracks in dict order; signals by their events)."""
    signals = None if rec.signals is None else (rec.signals.events, rec.signals.source,
                                                 rec.signals.skipped_rows)
    rest = tuple((f.name, getattr(rec, f.name)) for f in dataclasses.fields(rec)
                 if f.name not in ("tracks", "signals"))
    return (tuple((k, track_key(t)) for k, t in rec.tracks.items()), signals, rest)


def outcome(read) -> tuple:
    """``("ok", recording_key)`` or ``("error", type, str, file, line, column, index, reason)``."""
    try:
        return ("ok", recording_key(read()))
    except DatasetError as error:
        return ("error", type(error).__name__, str(error), error.file, error.line, error.column,
                error.column_index, error.reason)


def fast_and_slow(module, result) -> tuple:
    """``result()`` with ``module.USE_FAST_PATH`` on (its default), then off."""
    assert module.USE_FAST_PATH
    fast = result()
    module.USE_FAST_PATH = False
    try:
        slow = result()
    finally:
        module.USE_FAST_PATH = True
    return fast, slow


def both_paths(read) -> tuple[tuple, tuple]:
    """The outcome of ``read`` with the fast path enabled, then with every file row by row."""
    return fast_and_slow(interaction, lambda: outcome(read))


def fast_taken(files) -> bool:
    """Whether ``_read_fast`` accepts every track file of ``files`` (strict, default limits)."""
    config = ReaderConfig()
    kinds = [(files.vehicle_csv, interaction._VEHICLE, config.max_vehicle_speed)]
    if files.pedestrian_csv is not None:
        kinds.append((files.pedestrian_csv, interaction._PEDESTRIAN, config.max_pedestrian_speed))
    return all(interaction._read_fast(path, kind, True, limit, config.max_speed_mismatch)
               is not None for path, kind, limit in kinds)


@pytest.mark.parametrize("lenient", [False, True])
def test_default_scenario_fast_path_is_bit_identical(lenient):
    assert fast_taken(recording_files("default"))
    fast, slow = both_paths(lambda: open_dataset("default", lenient=lenient))
    assert fast[0] == "ok" and fast == slow


@pytest.mark.parametrize("lenient", [False, True])
def test_ep0_fast_path_is_bit_identical(ep0_dir, lenient):
    name = f"interaction:{ep0_dir}"
    assert fast_taken(recording_files(name))
    fast, slow = both_paths(lambda: open_dataset(name, lenient=lenient))
    assert fast[0] == "ok" and fast == slow


# --- small files -------------------------------------------------------------------------

def base_rows() -> tuple[list[list[str]], list[list[str]]]:
    """Vehicles 1 (car, 12 m/s along x), 2 (truck, parked), 10 (car, 3 m/s along -y) and
    pedestrians P1 (walking +y), P2 (5 m/s along x): rows interleaved by frame, like a file
    written per frame, so grouping by track is exercised."""
    vehicles, pedestrians = [], []
    for f in range(1, 9):
        t = f / 10
        vehicles.append(["1", str(f), str(100 * f), "car", f"{5 + 12 * t:.3f}", "3.000",
                         "12.000", "0.000", "0.000", "4.500", "1.800"])
        if f >= 3:
            vehicles.append(["2", str(f), str(100 * f), "truck", "10.000", "-4.000", "0.000",
                             "0.000", "1.571", "8.000", "2.500"])
        if f <= 5:
            vehicles.append(["10", str(f), str(100 * f), "car", "-2.000", f"{20 - 3 * t:.3f}",
                             "0.000", "-3.000", "-1.571", "4.000", "1.700"])
            pedestrians.append(["P1", str(f), str(100 * f), "pedestrian/bicycle", "1.000",
                                f"{1.2 * t:.3f}", "0.000", "1.200"])
        pedestrians.append(["P2", str(f), str(100 * f), "pedestrian/bicycle", f"{5 * t:.3f}",
                            "8.000", "5.000", "0.000"])
    return vehicles, pedestrians


JUNK = ["", "abc", "nan", "NaN", "inf", "-inf", "Infinity", "-1", "-0", "+1", "+1.5", "1e3",
        "1E-2", "1e400", "9" * 25, "9" * 19 + ".5", "0." + "1" * 25, '"1.0"', '"1,0"', ' 1.0',
        "1.0 ", "１", "1_0", "0x10", "1.5.", ".", "-.5", "1.", "0", "-0.0", "0.000", "99999",
        "car", "truck", "bus", "P1", "P01", "01", "pedestrian", "bicycle", '"open', "1\t",
        "7", "-12.000", "999999999999999", "1000000000000000"]


def _text(header: list[str], rows: list[list[str] | str], ends: list[str]) -> str:
    lines = [",".join(header)] + [r if isinstance(r, str) else ",".join(r) for r in rows]
    return "".join(line + end for line, end in zip(lines, ends + ["\n"] * len(lines)))


#: The mutations of :func:`mutated`; "limit" and "jump" need track columns (vx, x).
MUTATIONS = ("junk", "swap", "dup", "drop", "blank", "crlf", "limit", "jump", "header")


@st.composite
def mutated(draw, rows: list[list[str]], columns: tuple[str, ...],
            whats: tuple[str, ...] = MUTATIONS, junk: list[str] = JUNK):
    """(header, rows, line ends) of ``rows`` after a few random mutations of kinds ``whats``,
    fields replaced by values of ``junk``."""
    header = list(columns)
    rows = [list(r) for r in rows]
    ends: list[str] = []
    for _ in range(draw(st.integers(0, 3))):
        i = draw(st.integers(0, len(rows) - 1))
        what = draw(st.sampled_from(whats))
        if isinstance(rows[i], str):
            continue
        if what == "junk":
            rows[i][draw(st.integers(0, len(header) - 1))] = draw(st.sampled_from(junk))
        elif what == "swap":
            j = draw(st.integers(0, len(rows) - 1))
            rows[i], rows[j] = rows[j], rows[i]
        elif what == "dup":
            rows.insert(i, list(rows[i]))
        elif what == "drop" and len(rows) > 1:
            rows.pop(i)
        elif what == "blank":
            rows.insert(i, draw(st.sampled_from(["", " ", ",,", "\t"])))
        elif what == "crlf":
            ends = ["\n"] * (i + 1) + [draw(st.sampled_from(["\r\n", "\r"]))]
        elif what == "limit":  # a speed just below/above a limit (default or drawn config)
            speed = draw(st.sampled_from([60.0, 15.0, 12.0, 5.0]))
            factor = 1.0 + draw(st.sampled_from([-1e-6, -1e-10, -1e-13, 0.0, 1e-13, 1e-10,
                                                 1e-6]))
            rows[i][header.index("vx")] = repr(speed * factor)
            rows[i][header.index("vy")] = "0"
        elif what == "jump":  # x moved so the implied speed is near the mismatch limit
            delta = draw(st.sampled_from([0.5, 0.5000001, 0.4999999, 0.50000000000001, 6.0]))
            try:
                rows[i][header.index("x")] = repr(float(rows[i][header.index("x")]) + delta)
            except ValueError:  # x is junk already
                pass
        elif what == "header":
            order = draw(st.permutations(header))
            index = [header.index(c) for c in order]
            header = list(order)
            rows = [r if isinstance(r, str) else [r[k] for k in index] for r in rows]
    return header, rows, ends


CONFIGS = [ReaderConfig(),
           ReaderConfig(max_vehicle_speed=12.0, max_pedestrian_speed=5.0, max_speed_mismatch=0.5)]


@settings(max_examples=150)
@given(data=st.data())
def test_random_damage_gives_the_slow_paths_outcome(data):
    vehicles, pedestrians = base_rows()
    vehicle = data.draw(mutated(vehicles, VEHICLE_COLUMNS), label="vehicles")
    pedestrian = data.draw(mutated(pedestrians, PEDESTRIAN_COLUMNS), label="pedestrians")
    config = data.draw(st.sampled_from(CONFIGS), label="config")
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp) / "loc"
        directory.mkdir()
        (directory / "loc.osm").write_text(OSM)
        (directory / "vehicle_tracks_000.csv").write_text(_text(*vehicle), newline="")
        (directory / "pedestrian_tracks_000.csv").write_text(_text(*pedestrian), newline="")
        for lenient in (False, True):
            fast, slow = both_paths(lambda: read_interaction(directory, lenient=lenient,
                                                             config=config))
            assert fast == slow


@pytest.fixture
def small_dir(tmp_path) -> Path:
    """The undamaged small files of the property test, in a dataset directory."""
    vehicles, pedestrians = base_rows()
    directory = tmp_path / "loc"
    directory.mkdir()
    (directory / "loc.osm").write_text(OSM)
    (directory / "vehicle_tracks_000.csv").write_text(
        _text(list(VEHICLE_COLUMNS), vehicles, []))
    (directory / "pedestrian_tracks_000.csv").write_text(
        _text(list(PEDESTRIAN_COLUMNS), pedestrians, []))
    return directory


def test_small_clean_files_take_the_fast_path(small_dir):
    assert fast_taken(interaction.locate_recording(small_dir))
    fast, slow = both_paths(lambda: read_interaction(small_dir))
    assert fast[0] == "ok" and fast == slow


@pytest.mark.parametrize("old,new,refused", [
    ("1,2,200,car,", '"1",2,200,car,', True),    # quoting: csv rules apply
    ("1,2,200,car,", "1,2,200, car,", True),     # whitespace the slow path strips
    ("1,2,200,car,", "1,2,200,car,+", True),     # a sign the fast patterns exclude
    ("12.000,0.000", "1.2e1,0.000", True),       # an exponent
    ("1,2,200,car,", "1,2,0200,car,", False),    # a leading zero: int() reads it the same
])
def test_fast_path_refuses_what_it_cannot_be_sure_of(small_dir, old, new, refused):
    path = small_dir / "vehicle_tracks_000.csv"
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    fast_result = interaction._read_fast(path, interaction._VEHICLE, True, 60.0, 5.0)
    assert (fast_result is None) == refused
    fast, slow = both_paths(lambda: read_interaction(small_dir))
    assert fast[0] == "ok" and fast == slow


def test_fast_path_refuses_a_speed_within_its_margin(small_dir):
    path = small_dir / "vehicle_tracks_000.csv"
    limit = 12.0 * (1.0 + 0.5 * fastcsv.MARGIN)  # track 1 drives at 12 m/s
    read = interaction._read_fast
    assert read(path, interaction._VEHICLE, True, limit, 5.0) is None
    assert read(path, interaction._VEHICLE, True, 12.0 * (1 + 2 * fastcsv.MARGIN),
                5.0) is not None


def test_crlf_file_reads_the_same_by_either_path(small_dir):
    path = small_dir / "vehicle_tracks_000.csv"
    path.write_bytes(path.read_bytes().replace(b"\n", b"\r\n"))
    assert interaction._read_fast(path, interaction._VEHICLE, True, 60.0, 5.0) is None
    fast, slow = both_paths(lambda: read_interaction(small_dir))
    assert fast[0] == "ok" and fast == slow
