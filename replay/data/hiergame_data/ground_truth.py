"""The simulator's ground truth of the default scenario: the file format, its writer and reader.

The generated scenario (:mod:`hiergame_data.scenario`) knows, for every vehicle and frame, what its
driver model was doing; it writes that next to the tracks as ``ground_truth_<REC>.csv`` (one
row per vehicle track and frame, the same ``track_id`` and ``frame`` as the vehicle track file,
sorted by track then frame).  Recorded data (INTERACTION) has no such file; consumers then get
``None`` from :func:`ground_truth_of`.  This module is planner-free and ROS-free; the mapping of
the truth to the paper's manoeuvres is ``hiergame_planner.ground_truth``.

Columns (:data:`GROUND_TRUTH_COLUMNS`; flags are 0/1, ids -1 when there is none):

============================  ====================================================================
``track_id``, ``frame``       the vehicle's track id and frame (frame 1 = 0.1 s) in the tracks
``movement``                  its route's movement: ``left``, ``through``, ``right``
``reason``                    what limits its acceleration (IDM binding constraint): ``free``,
                              ``leader``, ``signal`` (stop line: signal or sneaker hold),
                              ``conflict`` (yield point of a conflict zone), ``pedestrian``
``signal``                    colour of its approach's vehicle signal: ``green``/``amber``/``red``
``amber_decision``            dilemma-zone decision held: ``none`` (green, or not yet decided),
                              ``stop``, ``go`` (taken at the first amber / red step before the line)
``gap_accepted``              1 when no conflict zone ahead blocks it (gap acceptance / yielding
                              decision: 0 = it yields)
``yield_cause``               why it yields at its nearest blocking zone: ``none``, ``occupied``
                              (a conflicting vehicle is in the zone), ``gap`` (a conflicting
                              vehicle with priority arrives within the accepted gap), ``room``
                              (it could not leave the zone behind a slow leader)
``yield_to``                  track id of the vehicle it yields to at that zone
``held``                      1 when held at the stop line because enough left turners already
                              wait in the junction (the sneaker limit)
``leader_id``                 track id of its leader (car following), -1 without
``leader_movement``           the leader's movement (``none`` without leader)
``leader_in_junction``        1 when the leader is past its stop line and not past its exit
``passed_line``               1 once its front is past its stop line
``in_junction``               1 while past the stop line and its rear not past the junction exit
``v``, ``a``                  the simulator's exact speed [m/s] and acceleration [m/s^2], 3 dp
``stopped``                   1 when ``v`` is below the stop speed (``TruthParams.stop_speed``)
``stops_within``              1 when it is or comes to a stop within ``TruthParams.horizon`` s
                              (this frame included), 0 when not, -1 when the recording ends
                              before that horizon while the vehicle is still on the map
============================  ====================================================================
"""
from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from .csvformat import CsvTable, parse_float, parse_int
from .errors import DatasetError
from .fastcsv import DECIMAL, choice, clean_lines, column_chunks

__all__ = ["GROUND_TRUTH_COLUMNS", "GroundTruthFormatError", "TruthTrack", "GroundTruth",
           "ground_truth_filename", "write_ground_truth", "read_ground_truth",
           "ground_truth_of", "MOVEMENTS", "REASONS", "SIGNAL_STATES", "DECISIONS",
           "YIELD_CAUSES"]

MOVEMENTS = ("left", "through", "right")
REASONS = ("free", "leader", "signal", "conflict", "pedestrian")
SIGNAL_STATES = ("green", "amber", "red")
DECISIONS = ("none", "stop", "go")
YIELD_CAUSES = ("none", "occupied", "gap", "room")
#: Categorical column -> its allowed values (stored as codes = index in the tuple).
_CATEGORIES: dict[str, tuple[str, ...]] = {
    "movement": MOVEMENTS, "reason": REASONS, "signal": SIGNAL_STATES,
    "amber_decision": DECISIONS, "yield_cause": YIELD_CAUSES,
    "leader_movement": ("none",) + MOVEMENTS}
_INTS = ("track_id", "frame", "yield_to", "leader_id", "stops_within")
_FLAGS = ("gap_accepted", "held", "leader_in_junction", "passed_line", "in_junction", "stopped")
_FLOATS = ("v", "a")
GROUND_TRUTH_COLUMNS = ("track_id", "frame", "movement", "reason", "signal", "amber_decision",
                        "gap_accepted", "yield_cause", "yield_to", "held", "leader_id",
                        "leader_movement", "leader_in_junction", "passed_line", "in_junction",
                        "v", "a", "stopped", "stops_within")
_FILE_RE = re.compile(r"^ground_truth_([A-Za-z0-9_\-]+)\.csv$")


class GroundTruthFormatError(DatasetError):
    """A ground-truth file that does not follow :data:`GROUND_TRUTH_COLUMNS`."""


def ground_truth_filename(recording: str) -> str:
    """``ground_truth_<recording>.csv``, next to ``vehicle_tracks_<recording>.csv``."""
    return f"ground_truth_{recording}.csv"


@dataclass(frozen=True, eq=False)
class TruthTrack:
    """The truth of one vehicle: one array per column (codes for the categorical ones), by frame.

    Categorical columns hold codes into their tuple (:data:`REASONS`, ...); use :meth:`name`.
    """

    track_id: int
    columns: Mapping[str, np.ndarray]

    @property
    def frames(self) -> np.ndarray:
        return self.columns["frame"]

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, column: str) -> np.ndarray:
        return self.columns[column]

    def index(self, frame: int) -> int:
        """Row of ``frame``; KeyError naming the track when the vehicle is absent then."""
        k = int(frame) - int(self.frames[0])
        if not 0 <= k < len(self) or int(self.frames[k]) != int(frame):
            raise KeyError(f"ground truth: vehicle {self.track_id} has no row at frame {frame}")
        return k

    def name(self, column: str, row: int) -> str:
        """The value of a categorical column at ``row`` as its name (``"signal"`` ...)."""
        return _CATEGORIES[column][int(self.columns[column][row])]


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """All truth tracks of one recording, by track id, and where they were read from."""

    source: str
    tracks: Mapping[int, TruthTrack]

    def track(self, track_id: int | str) -> TruthTrack:
        """The truth of one vehicle (track ids as int or the dataset's string form)."""
        key = int(track_id)
        if key not in self.tracks:
            raise KeyError(f"{self.source}: no ground truth for vehicle {track_id}")
        return self.tracks[key]

    def __contains__(self, track_id: object) -> bool:
        try:
            return int(track_id) in self.tracks  # type: ignore[arg-type]
        except (TypeError, ValueError):
            return False


def _cell(column: str, value: object) -> str:
    """Text of one cell: categorical names as is, flags 0/1, floats with 3 decimals."""
    if column in _FLOATS:
        text = f"{float(value):.3f}"
        return "0.000" if text == "-0.000" else text
    if column in _FLAGS:
        return "1" if value else "0"
    return str(value)


def write_ground_truth(path: str | Path, rows: Mapping[str, Sequence]) -> Path:
    """Write the column arrays ``rows`` (names for categorical columns) as a truth file.

    Every column of :data:`GROUND_TRUTH_COLUMNS` must be present with the same length;
    categorical values must be known names.  Output is byte-deterministic.
    """
    path = Path(path)
    missing = [c for c in GROUND_TRUTH_COLUMNS if c not in rows]
    if missing:
        raise GroundTruthFormatError(f"missing column(s) {missing}", file=path,
                                     reason="missing-column")
    n = len(rows["track_id"])
    for column in GROUND_TRUTH_COLUMNS:
        if len(rows[column]) != n:
            raise GroundTruthFormatError(f"column has {len(rows[column])} values, expected {n}",
                                         file=path, column=column, reason="field-count")
        bad = set(map(str, rows[column])) - set(_CATEGORIES.get(column, ())) \
            if column in _CATEGORIES else set()
        if bad:
            raise GroundTruthFormatError(f"unknown value(s) {sorted(bad)}; allowed "
                                         f"{_CATEGORIES[column]}", file=path, column=column,
                                         reason="bad-value")
    cols = [[_cell(c, value) for value in _plain(rows[c])] for c in GROUND_TRUTH_COLUMNS]
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(GROUND_TRUTH_COLUMNS)
        writer.writerows(zip(*cols))
    return path


def _plain(values: Sequence) -> Iterable:
    return values.tolist() if isinstance(values, np.ndarray) else values


#: Whether :func:`read_ground_truth` first tries :func:`_read_fast` (tests compare both paths).
USE_FAST_PATH = True
#: The fast path's field patterns (:mod:`hiergame_data.fastcsv`), each a subset of what
#: :func:`_parse` accepts for its column: integers of at most 15 digits, flags ``0``/``1``,
#: ``stops_within`` ``-1``/``0``/``1``, categories by their exact names, plain decimals.
_FAST_PATTERNS = {column: choice(_CATEGORIES[column]) if column in _CATEGORIES
                  else DECIMAL if column in _FLOATS
                  else "[01]" if column in _FLAGS
                  else choice(("-1", "0", "1")) if column == "stops_within"
                  else "-?[0-9]{1,15}"
                  for column in GROUND_TRUTH_COLUMNS}


def read_ground_truth(path: str | Path) -> GroundTruth:
    """Read a truth file strictly; a bad field raises an error naming file, line and column.

    A file that is certainly clean is read by :func:`_read_fast` (the default scenario's truth,
    ~160k rows: ~9 s -> well under 1 s); anything else row by row, which stays the single
    source of every rule and error message, so the fast path changes the time of a read, never
    its result.
    """
    path = Path(path)
    if USE_FAST_PATH:
        tracks = _read_fast(path)
        if tracks is not None:
            return GroundTruth(str(path), tracks)
    table = CsvTable(path, GROUND_TRUTH_COLUMNS, GroundTruthFormatError)
    codes = {c: {name: i for i, name in enumerate(v)} for c, v in _CATEGORIES.items()}
    data: dict[str, list] = {c: [] for c in GROUND_TRUTH_COLUMNS}
    lines: list[int] = []
    for line, row in table.rows():
        for column in GROUND_TRUTH_COLUMNS:
            data[column].append(_parse(table, line, row, column, codes))
        lines.append(line)
    return GroundTruth(str(path), _split(table, data, lines))


def _parse(table: CsvTable, line: int, row: dict[str, str], column: str,
           codes: Mapping[str, Mapping[str, int]]) -> int | float:
    """One field: a category code, a 0/1 flag, an integer or a finite float."""
    if column in codes:
        text = row[column]
        if text not in codes[column]:
            raise table.field_error(line, column, f"expected one of {_CATEGORIES[column]}, "
                                    f"found {text!r}", "bad-value")
        return codes[column][text]
    if column in _FLOATS:
        return parse_float(table, line, row, column)
    value = parse_int(table, line, row, column)
    if column in _FLAGS and value not in (0, 1):
        raise table.field_error(line, column, f"expected 0 or 1, found {value}", "bad-flag")
    if column == "stops_within" and value not in (-1, 0, 1):
        raise table.field_error(line, column, f"expected -1, 0 or 1, found {value}", "bad-flag")
    return value


def _read_fast(path: Path) -> dict[int, TruthTrack] | None:
    """The tracks of ``path`` if every line is certainly well-formed (:func:`fastcsv.clean_lines`
    with :data:`_FAST_PATTERNS`) and the rows are grouped by track with consecutive frames,
    else ``None`` (the caller then reads row by row and reports what is wrong).  Fields are
    converted by the same ``int`` and ``float`` as :func:`_parse`, categories by their codes."""
    clean = clean_lines(path, _FAST_PATTERNS)
    if clean is None or not clean[1]:
        return None
    header, lines = clean
    codes = {c: {name: i for i, name in enumerate(v)}.__getitem__ for c, v in _CATEGORIES.items()}
    parts: dict[str, list[np.ndarray]] = {c: [] for c in header}
    for chunk in column_chunks(header, lines):
        for column, texts in chunk.items():
            dtype, convert = (float, float) if column in _FLOATS else (np.int64, codes.get(column, int))
            parts[column].append(np.fromiter(map(convert, texts), dtype, len(texts)))
    arrays = {c: np.concatenate(parts[c]) for c in GROUND_TRUTH_COLUMNS}
    if _disorder(arrays["track_id"], arrays["frame"]) is not None:
        return None
    return _tracks(arrays)


def _split(table: CsvTable, data: dict[str, list], lines: list[int]) -> dict[int, TruthTrack]:
    """Per-track arrays; rows must be sorted by track, then consecutive frames."""
    arrays = {c: np.asarray(v, dtype=float if c in _FLOATS else np.int64)
              for c, v in data.items()}
    bad = _disorder(arrays["track_id"], arrays["frame"])
    if bad is not None:
        k, column = bad
        raise table.field_error(lines[k], column, f"vehicle {int(arrays['track_id'][k])}: rows "
                                "must be grouped by track with consecutive frames", "order")
    return _tracks(arrays)


def _runs(track: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) of each run of equal track ids."""
    starts = np.flatnonzero(np.r_[True, track[1:] != track[:-1]]).tolist() if len(track) else []
    return list(zip(starts, starts[1:] + [len(track)]))


def _disorder(track: np.ndarray, frame: np.ndarray) -> tuple[int, str] | None:
    """(row, column) of the first row that breaks "grouped by track, consecutive frames": the
    first row of a track's second run (``track_id``) or a frame that is not its predecessor's
    plus one (``frame``); ``None`` when the rows are in order."""
    seen: set[int] = set()
    for a, b in _runs(track):
        tid = int(track[a])
        if tid in seen:
            return a, "track_id"
        gaps = np.flatnonzero(np.diff(frame[a:b]) != 1)
        if len(gaps):
            return a + int(gaps[0]) + 1, "frame"
        seen.add(tid)
    return None


def _tracks(arrays: dict[str, np.ndarray]) -> dict[int, TruthTrack]:
    """One read-only :class:`TruthTrack` per run of rows (rows already in order)."""
    out: dict[int, TruthTrack] = {}
    for a, b in _runs(arrays["track_id"]):
        cols = {c: arr[a:b] for c, arr in arrays.items()}
        for arr in cols.values():
            arr.flags.writeable = False
        out[int(arrays["track_id"][a])] = TruthTrack(int(arrays["track_id"][a]), cols)
    return out


def ground_truth_of(recording) -> GroundTruth | None:
    """The truth written next to a recording's tracks, or None (recorded data has none).

    ``recording`` is a :class:`hiergame_data.dataset.Recording`; the file is looked up in the
    directory of its map, for its ``recording_id`` (or the only truth file there).
    """
    directory = Path(recording.map_path).parent
    rec = getattr(recording, "recording_id", "") or ""
    path = directory / ground_truth_filename(rec) if rec else None
    if path is None or not path.is_file():
        found = sorted(p for p in directory.glob("ground_truth_*.csv") if _FILE_RE.match(p.name))
        if len(found) != 1:
            return None
        path = found[0]
    return read_ground_truth(path)
