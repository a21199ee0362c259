"""Strict reader of the INTERACTION dataset format (DESIGN.md 12), with a lenient mode.

Directory layout
----------------
One directory holds the files of one or more *recordings* ``REC`` (INTERACTION uses ``000``,
``001``, ...):

* ``vehicle_tracks_REC.csv`` (required) with the columns
  ``track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width``;
* ``pedestrian_tracks_REC.csv`` (optional: many INTERACTION recordings have no pedestrians)
  with the columns ``track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy``;
* ``signals_REC.csv`` (optional; the format of :mod:`hiergame_data.signals`).

A pedestrian or signals file without its vehicle file is a layout error.  If the directory holds
several recordings, one must be chosen: ``interaction:DIR#000`` (:func:`read_interaction`'s
``recording``); otherwise the error lists them.

The map (path only; parsing is the scene code's job): exactly one ``*.osm`` in the directory;
if there is none, ``maps/<DIR name>.osm`` in the directory's parent or grandparent (the
official INTERACTION release has ``recorded_trackfiles/<LOCATION>/`` next to
``maps/<LOCATION>.osm``).  Several ``.osm`` files in the directory, or none found, is an error.
Positions are in the frame of ``UtmProjector(Origin(0, 0))`` (``Recording.map_origin``).

Row rules (every violation is an :class:`~hiergame_data.errors.InteractionFormatError` naming file,
line and column; the reason code in brackets)
----------------------------------------------------------------------------------------------
* header: exactly the columns above, any order (``missing-column``, ``extra-column``,
  ``duplicate-column``); always fatal, also in lenient mode;
* one row per physical line, quotes closed on it (``csv-syntax``); as many fields as the
  header (``field-count``);
* ``track_id``: vehicles a non-negative decimal integer, pedestrians ``P`` + integer (``bad-id``);
* ``frame_id``, ``timestamp_ms``: integer literals (``non-integer``), ``frame_id >= 0``
  (``negative-frame``), and ``timestamp_ms == 100 * frame_id`` (10 Hz, ``timestamp-mismatch``);
* numbers: finite ASCII decimals (``non-numeric``, ``non-finite``); ``length, width > 0``
  (``non-positive``);
* ``agent_type``: vehicles ``car``, ``truck``, ``bus``, ``motorcycle``; pedestrian file
  ``pedestrian/bicycle``, ``pedestrian`` or ``bicycle`` (``unknown-agent-type``);
* per track: frame ids strictly increasing in file order (``duplicate-frame`` if the pair
  (track, frame) was seen before, ``frame-out-of-order`` if smaller than the last one) and
  consecutive (``frame-gap``; strict mode only, since in lenient mode skipped rows make gaps);
  ``agent_type``, ``length``, ``width`` constant (``track-attribute-changed``);
* plausibility against :class:`ReaderConfig`'s physical limits: recorded speed at most
  ``max_vehicle_speed`` / ``max_pedestrian_speed`` (``implausible-speed``); the displacement
  from the track's previous accepted row, per elapsed time, at most that speed
  (``position-jump``) and within ``max_speed_mismatch`` of the two rows' mean recorded speed
  (``position-inconsistent``).

Strict mode raises at the first violation.  Lenient mode skips the offending row, counts it in
``Recording.skipped[reason]`` and lists it in ``Recording.skipped_rows``; a track keeps its
valid rows, and its kinematics are computed per gap-free run.  Nothing is dropped silently.

Fast path (issues 11, 12): the rules above are implemented row by row (``_parse_row``,
``_track_rule``, ``_plausibility``), about 40 us a row.  Before that, ``_read_fast`` tries to
prove the whole file clean with a few vectorised passes (:mod:`hiergame_data.fastcsv`): no
quote, no ``\r``, an exact header, every line matching field patterns at least as strict as
the row parsers'; then the value rules as array operations over the rows grouped by track.
It is conservative: if any check fails, or a plausibility value lies within
:data:`~hiergame_data.fastcsv.MARGIN` of its limit (``numpy.hypot`` against ``math.hypot``),
the file is read row by row, which stays the single source of truth for every error and every
lenient skip.  So the fast path changes the time of a read (the default scenario: ~6 s -> ~1.2 s
CPU), never its result: the same tracks, bit for bit (fields parsed by the same ``int`` and
``float``).

Agent state (see :mod:`hiergame_data.kinematics` for the filters): ``v = hypot(vx, vy)``, ``a`` smoothed
dv/dt; vehicles ``yaw = psi_rad`` wrapped to ``[-pi, pi)`` and their recorded ``length/width``.
INTERACTION's ``pedestrian/bicycle`` is split by speed: a track whose median speed exceeds
``ReaderConfig.bicycle_min_median_speed`` (3 m/s; brisk walking is ~1.5–2 m/s, urban cycling
4–6 m/s) is a ``bicycle``, otherwise a ``pedestrian``; explicit ``pedestrian``/``bicycle`` types
are kept.  Pedestrians and bicycles have no recorded footprint: they get the documented defaults
of :class:`ReaderConfig` and a heading from their velocity.

Writing: generators write track files with :func:`write_tracks`, which checks its output with
this reader, and signals with :func:`hiergame_data.signals.write_signals`.
"""
from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from .csvformat import CsvTable, parse_float, parse_int, parse_token
from .dataset import FRAME_PERIOD, FRAME_RATE, VEHICLE_TYPES, Recording, Track
from .errors import DatasetLayoutError, InteractionFormatError, SkipLog, report
from .fastcsv import (DECIMAL, INTEGER, TIMESTAMP, choice, clean_lines, column_chunks, constant,
                      group_rows, increasing, plausible)
from .kinematics import KinematicsFilter, acceleration, heading_from_velocity, speed, wrap_angle
from .signals import SignalTimeline, read_signals

__all__ = [
    "VEHICLE_COLUMNS",
    "PEDESTRIAN_COLUMNS",
    "FRAME_PERIOD_MS",
    "ReaderConfig",
    "RecordingFiles",
    "locate_recording",
    "recording_ids",
    "read_interaction",
    "write_tracks",
]

VEHICLE_COLUMNS = ("track_id", "frame_id", "timestamp_ms", "agent_type", "x", "y", "vx", "vy",
                   "psi_rad", "length", "width")
PEDESTRIAN_COLUMNS = ("track_id", "frame_id", "timestamp_ms", "agent_type", "x", "y", "vx", "vy")
#: Frame period in the files' millisecond clock: 10 Hz.
FRAME_PERIOD_MS = 1000 // FRAME_RATE
#: Agent types allowed in pedestrian files; ``pedestrian/bicycle`` is classified by speed.
PEDESTRIAN_FILE_TYPES = ("pedestrian/bicycle", "pedestrian", "bicycle")

_REC = r"[A-Za-z0-9_\-]+"
_FILE_RE = re.compile(rf"^(vehicle_tracks|pedestrian_tracks|signals)_({_REC})\.csv$")
_VEHICLE_ID_RE = re.compile(r"^[0-9]+$")
_PEDESTRIAN_ID_RE = re.compile(r"^P[0-9]+$")


@dataclass(frozen=True)
class ReaderConfig:
    """Parameters of the INTERACTION reader (documented defaults, one place).

    pedestrian_length, pedestrian_width: footprint (m) given to pedestrians, which the data
        does not measure: 0.5 x 0.5 m, a walking person with some clearance.
    bicycle_length, bicycle_width: footprint (m) of bicycles: 1.8 x 0.6 m, a typical bicycle.
    bicycle_min_median_speed: m/s; a ``pedestrian/bicycle`` track with a higher median speed
        is a bicycle (module docstring).
    kinematics: the acceleration / heading filter (:class:`hiergame_data.kinematics.KinematicsFilter`).
    max_vehicle_speed: m/s; a vehicle row whose recorded speed ``hypot(vx, vy)``, or whose
        displacement from the track's previous row per elapsed time, exceeds it is implausible
        (``implausible-speed``, ``position-jump``).  60 m/s = 216 km/h: no road vehicle at an
        intersection goes faster, and a one-row 50 m jump (500 m/s) is far above it.
    max_pedestrian_speed: m/s; the same limit for rows of the pedestrian file (walkers and
        cyclists): 15 m/s = 54 km/h, above a sprinting cyclist.
    max_speed_mismatch: m/s; the largest allowed difference between the displacement-implied
        speed ``|p_i - p_prev| / dt`` and the mean recorded speed of the two rows
        (``position-inconsistent``).  5 m/s is a position 0.5 m off its velocity within one
        10 Hz frame; the real sample stays below 0.7 m/s.
    lenient: skip and count bad rows instead of raising at the first one (the CLI's
        ``--lenient``; an explicit ``lenient=`` argument of the readers overrides it).
    """

    pedestrian_length: float = 0.5
    pedestrian_width: float = 0.5
    bicycle_length: float = 1.8
    bicycle_width: float = 0.6
    bicycle_min_median_speed: float = 3.0
    kinematics: KinematicsFilter = field(default_factory=KinematicsFilter)
    max_vehicle_speed: float = 60.0
    max_pedestrian_speed: float = 15.0
    max_speed_mismatch: float = 5.0
    lenient: bool = False

    def __post_init__(self) -> None:
        for name in ("max_vehicle_speed", "max_pedestrian_speed", "max_speed_mismatch"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 < value < float("inf")):
                raise ValueError(f"reader.{name} must be a positive finite speed in m/s, "
                                 f"got {value!r}")


@dataclass(frozen=True)
class RecordingFiles:
    """The files of one recording, as located by :func:`locate_recording`."""

    directory: Path
    recording: str
    vehicle_csv: Path
    pedestrian_csv: Path | None
    signals_csv: Path | None
    map_path: Path


def _layout_error(detail: str, directory: Path, reason: str) -> DatasetLayoutError:
    return DatasetLayoutError(detail, file=directory, reason=reason)


def _find_map(directory: Path) -> Path:
    """The recording's ``.osm`` map by the rule of the module docstring."""
    local = sorted(p for p in directory.iterdir() if p.suffix == ".osm" and p.is_file())
    if len(local) == 1:
        return local[0]
    if len(local) > 1:
        raise _layout_error("several maps: " + ", ".join(p.name for p in local)
                            + "; keep exactly one .osm in the directory", directory,
                            "ambiguous-map")
    candidates = [directory.parent / "maps" / f"{directory.name}.osm",
                  directory.parent.parent / "maps" / f"{directory.name}.osm"]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise _layout_error("no Lanelet2 map: expected one .osm file in the directory, or one of "
                        + ", ".join(str(c) for c in candidates), directory, "missing-map")


def _scan_recordings(directory: Path) -> dict[str, dict[str, Path]]:
    """The recording files of ``directory`` by kind and recording id (layout checked)."""
    if not directory.is_dir():
        raise _layout_error("not a directory", directory, "missing-directory")
    files: dict[str, dict[str, Path]] = {"vehicle_tracks": {}, "pedestrian_tracks": {},
                                         "signals": {}}
    for path in directory.iterdir():
        match = _FILE_RE.match(path.name)
        if match and path.is_file():
            files[match.group(1)][match.group(2)] = path
    vehicles = files["vehicle_tracks"]
    for kind in ("pedestrian_tracks", "signals"):
        for rec, path in sorted(files[kind].items()):
            if rec not in vehicles:
                raise _layout_error(f"{path.name} has no matching vehicle_tracks_{rec}.csv",
                                    directory, "unpaired-file")
    if not vehicles:
        raise _layout_error("no vehicle_tracks_*.csv file", directory, "no-recording")
    return files


def recording_ids(directory: str | Path) -> tuple[str, ...]:
    """Every recording id ``REC`` of ``directory`` (one per ``vehicle_tracks_REC.csv``), sorted;
    the layout errors of :func:`locate_recording` (issue 12: a dataset of many recordings)."""
    return tuple(sorted(_scan_recordings(Path(directory))["vehicle_tracks"]))


def locate_recording(directory: str | Path, recording: str | None = None) -> RecordingFiles:
    """Find the files of ``recording`` (or of the only recording) in ``directory``."""
    directory = Path(directory)
    files = _scan_recordings(directory)
    vehicles = files["vehicle_tracks"]
    if recording is None:
        if len(vehicles) > 1:
            raise _layout_error("several recordings (" + ", ".join(sorted(vehicles))
                                + f"); choose one, e.g. interaction:{directory}#"
                                + sorted(vehicles)[0], directory, "ambiguous-recording")
        recording = next(iter(vehicles))
    elif recording not in vehicles:
        raise _layout_error(f"no recording {recording!r}; available: "
                            + ", ".join(sorted(vehicles)), directory, "no-recording")
    return RecordingFiles(directory, recording, vehicles[recording],
                          files["pedestrian_tracks"].get(recording),
                          files["signals"].get(recording), _find_map(directory))


class _RawTrack:
    """Rows of one track while reading: columns as lists, constant attributes from row one."""

    __slots__ = ("agent_id", "source_type", "length", "width", "line", "frames", "last_line",
                 "seen", "x", "y", "vx", "vy", "psi", "file")

    def __init__(self, agent_id: str, source_type: str, length: float, width: float,
                 line: int) -> None:
        self.agent_id, self.source_type = agent_id, source_type
        self.length, self.width, self.line = length, width, line
        self.file = ""
        self.frames: list[int] = []
        self.last_line = line  # line of the last accepted row
        self.seen: set[int] = set()
        self.x: list[float] = []
        self.y: list[float] = []
        self.vx: list[float] = []
        self.vy: list[float] = []
        self.psi: list[float] = []


@dataclass(frozen=True)
class _Kind:
    """What differs between the vehicle and the pedestrian file."""

    columns: tuple[str, ...]
    id_re: re.Pattern[str]
    id_what: str
    types: tuple[str, ...]
    has_pose: bool
    #: the fast path's id pattern (:mod:`hiergame_data.fastcsv`): ``id_re`` without anchors
    id_fast: str

    def fast_patterns(self) -> dict[str, str]:
        """Column -> field regex of the fast path, each a subset of what the row parsers accept."""
        fixed = {"track_id": self.id_fast, "frame_id": INTEGER, "timestamp_ms": TIMESTAMP,
                 "agent_type": choice(self.types)}
        return {c: fixed.get(c, DECIMAL) for c in self.columns}


_VEHICLE = _Kind(VEHICLE_COLUMNS, _VEHICLE_ID_RE, "a vehicle id (decimal integer)",
                 VEHICLE_TYPES, True, "[0-9]+")
_PEDESTRIAN = _Kind(PEDESTRIAN_COLUMNS, _PEDESTRIAN_ID_RE, "a pedestrian id ('P' + integer)",
                    PEDESTRIAN_FILE_TYPES, False, "P[0-9]+")


def _parse_row(table: CsvTable, line: int, row: dict[str, str], kind: _Kind) -> dict:
    """Parse and check one row in isolation (everything except the per-track rules)."""
    out: dict = {"track_id": parse_token(table, line, row, "track_id", kind.id_re, kind.id_what)}
    frame = out["frame_id"] = parse_int(table, line, row, "frame_id")
    if frame < 0:
        raise table.field_error(line, "frame_id", f"negative frame id {frame}", "negative-frame")
    stamp = parse_int(table, line, row, "timestamp_ms")
    if stamp != FRAME_PERIOD_MS * frame:
        raise table.field_error(line, "timestamp_ms", f"timestamp {stamp} ms does not match "
                                f"frame {frame} at 10 Hz (expected {FRAME_PERIOD_MS * frame})",
                                "timestamp-mismatch")
    if row["agent_type"] not in kind.types:
        raise table.field_error(line, "agent_type", f"unknown agent type {row['agent_type']!r}; "
                                "expected one of " + ", ".join(kind.types), "unknown-agent-type")
    out["agent_type"] = row["agent_type"]
    numeric = [c for c in kind.columns if c not in ("track_id", "frame_id", "timestamp_ms",
                                                      "agent_type")]
    for column in numeric:
        out[column] = parse_float(table, line, row, column)
    for column in ("length", "width"):
        if kind.has_pose and out[column] <= 0.0:
            raise table.field_error(line, column, f"{column} must be > 0, found "
                                    f"{row[column]!r}", "non-positive")
    return out


def _track_rule(table: CsvTable, line: int, track: _RawTrack, values: dict,
                strict: bool) -> InteractionFormatError | None:
    """The per-track rule ``values`` breaks (duplicate, order, gap, attributes), or ``None``."""
    frame = values["frame_id"]
    where = f"track {track.agent_id}"
    if frame in track.seen:
        return table.field_error(line, "frame_id", f"{where}: frame {frame} appears twice",
                                 "duplicate-frame")
    if track.frames and frame < track.frames[-1]:
        return table.field_error(line, "frame_id", f"{where}: frame {frame} after frame "
                                 f"{track.frames[-1]}", "frame-out-of-order")
    if strict and track.frames and frame != track.frames[-1] + 1:
        return table.field_error(line, "frame_id", f"{where}: frame {frame} follows frame "
                                 f"{track.frames[-1]}; frames must be consecutive", "frame-gap")
    for column, expected in (("agent_type", track.source_type), ("length", track.length),
                             ("width", track.width)):
        if column in values and values[column] != expected:
            return table.field_error(line, column, f"{where}: {column} {values[column]!r} "
                                     f"differs from {expected!r} (line {track.line})",
                                     "track-attribute-changed")
    return None


def _plausibility(table: CsvTable, line: int, track: _RawTrack, values: dict,
                  max_speed: float, max_mismatch: float) -> InteractionFormatError | None:
    """The physical limit ``values`` breaks (speed, jump, position vs velocity), or ``None``.

    The previous row is the track's last *accepted* row, so in lenient mode a one-row outlier
    costs exactly that row and the next row is checked against the one before the outlier.
    """
    where = f"track {track.agent_id}"
    v = math.hypot(values["vx"], values["vy"])
    if v > max_speed:
        return table.field_error(line, "vx", f"{where}: speed {v:.2f} m/s exceeds the limit "
                                 f"{max_speed:g} m/s", "implausible-speed")
    if not track.frames:
        return None
    dt = (values["frame_id"] - track.frames[-1]) * FRAME_PERIOD
    moved = math.hypot(values["x"] - track.x[-1], values["y"] - track.y[-1])
    implied = moved / dt
    if implied > max_speed:
        return table.field_error(line, "x", f"{where}: moved {moved:.2f} m in {dt:.1f} s "
                                 f"since line {track.last_line} ({implied:.1f} m/s, limit "
                                 f"{max_speed:g} m/s)", "position-jump")
    recorded = 0.5 * (v + math.hypot(track.vx[-1], track.vy[-1]))
    if abs(implied - recorded) > max_mismatch:
        return table.field_error(line, "x", f"{where}: moved {moved:.2f} m in {dt:.1f} s "
                                 f"since line {track.last_line} ({implied:.2f} m/s) but the "
                                 f"recorded speed is {recorded:.2f} m/s (limit "
                                 f"{max_mismatch:g} m/s)", "position-inconsistent")
    return None


#: Switch for tests and benchmarks: ``False`` reads every file row by row.
USE_FAST_PATH = True


def _fast_parse(name: str, texts: list[str], kind: _Kind) -> list[str] | np.ndarray:
    """One column's clean fields as the row parsers read them (``int``/``float``); ids stay
    text, ``agent_type`` becomes the index into ``kind.types``."""
    if name == "track_id":
        return texts
    if name == "agent_type":
        index = {t: i for i, t in enumerate(kind.types)}
        return np.fromiter(map(index.__getitem__, texts), np.int64, len(texts))
    if name in ("frame_id", "timestamp_ms"):
        return np.fromiter(map(int, texts), np.int64, len(texts))
    return np.fromiter(map(float, texts), np.float64, len(texts))


def _fast_columns(header: list[str], lines: list[str],
                  kind: _Kind) -> tuple[list[str], dict[str, np.ndarray]]:
    """(the track ids, the other columns parsed), in file order, chunk by chunk."""
    parts: dict[str, list] = {name: [] for name in header}
    for chunk in column_chunks(header, lines):
        for name, texts in chunk.items():
            parts[name].append(_fast_parse(name, texts, kind))
    ids = [agent_id for part in parts.pop("track_id") for agent_id in part]
    return ids, {name: np.concatenate(part) for name, part in parts.items()}


def _fast_raw_tracks(path: Path, kind: _Kind, ids: list[str], c: dict[str, np.ndarray],
                     same: np.ndarray) -> dict[str, _RawTrack]:
    """The tracks ``_read_rows`` builds from a clean file (first-appearance order, arrays in
    file order; line numbers are not kept: only errors use them and a clean file has none)."""
    starts = np.flatnonzero(np.concatenate(([True], ~same)))
    ends = np.append(starts[1:], len(same) + 1)
    zeros = np.zeros(len(same) + 1)
    tracks: dict[str, _RawTrack] = {}
    pose = kind.has_pose
    for agent_id, s, e in zip(ids, starts.tolist(), ends.tolist()):
        track = _RawTrack(agent_id, kind.types[c["agent_type"][s]],
                          float(c["length"][s]) if pose else 0.0,
                          float(c["width"][s]) if pose else 0.0, 0)
        track.file = str(path)
        track.frames = c["frame_id"][s:e]
        track.x, track.y = c["x"][s:e], c["y"][s:e]
        track.vx, track.vy = c["vx"][s:e], c["vy"][s:e]
        track.psi = (c["psi_rad"] if pose else zeros)[s:e]
        tracks[agent_id] = track
    return tracks


def _read_fast(path: Path, kind: _Kind, strict: bool, max_speed: float,
               max_mismatch: float) -> dict[str, _RawTrack] | None:
    """What ``_read_rows`` returns for ``path`` if the file is certainly clean (no row would be
    reported), else ``None`` (module docstring, "Fast path").  The array rules, each row
    against its predecessor in the track: those of ``_parse_row`` beyond the field syntax
    (10 Hz stamps, footprint > 0), of ``_track_rule`` (frames increasing, so no duplicate,
    consecutive in strict mode; attributes constant) and of ``_plausibility``."""
    clean = clean_lines(path, kind.fast_patterns())
    if clean is None or not clean[1]:
        return None
    ids, columns = _fast_columns(*clean, kind)
    ids, order, same = group_rows(ids)
    c = {name: values[order] for name, values in columns.items()}
    frames = c["frame_id"]
    if not (np.array_equal(c["timestamp_ms"], FRAME_PERIOD_MS * frames)
            and all(bool((c[n] > 0.0).all()) for n in ("length", "width") if kind.has_pose)
            and increasing(frames, same, consecutive=strict)
            and all(constant(c[n], same) for n in ("agent_type", "length", "width") if n in c)
            and plausible(c["x"], c["y"], c["vx"], c["vy"], frames, FRAME_PERIOD, same,
                          float(max_speed), float(max_mismatch))):
        return None
    return _fast_raw_tracks(path, kind, ids, c, same)


def _read_rows(path: Path, kind: _Kind, log: SkipLog | None,
               config: ReaderConfig | None = None) -> dict[str, _RawTrack]:
    """All valid rows of one track file, grouped by track (file order within each track):
    by :func:`_read_fast` if the file is certainly clean, else row by row."""
    config = ReaderConfig() if config is None else config
    max_speed = config.max_vehicle_speed if kind.has_pose else config.max_pedestrian_speed
    if USE_FAST_PATH:
        fast = _read_fast(path, kind, log is None, max_speed, config.max_speed_mismatch)
        if fast is not None:
            return fast
    tracks: dict[str, _RawTrack] = {}
    with CsvTable(path, kind.columns, InteractionFormatError, log) as table:
        for line, row in table.rows():
            try:
                values = _parse_row(table, line, row, kind)
            except InteractionFormatError as error:
                report(error, log)
                continue
            agent_id = values["track_id"]
            track = tracks.get(agent_id)
            if track is None:
                track = tracks[agent_id] = _RawTrack(agent_id, values["agent_type"],
                                                     values.get("length", 0.0),
                                                     values.get("width", 0.0), line)
                track.file = str(path)
            error = _track_rule(table, line, track, values, strict=log is None) or \
                _plausibility(table, line, track, values, max_speed, config.max_speed_mismatch)
            if error is not None:
                report(error, log)
                continue
            track.frames.append(values["frame_id"])
            track.last_line = line
            track.seen.add(values["frame_id"])
            for name in ("x", "y", "vx", "vy"):
                getattr(track, name).append(values[name])
            track.psi.append(values.get("psi_rad", 0.0))
    return {agent_id: raw for agent_id, raw in tracks.items() if raw.frames}


def _build_track(raw: _RawTrack, config: ReaderConfig) -> Track:
    """Arrays and derived kinematics (v, a, yaw, footprint) of one raw track."""
    frames = np.array(raw.frames, dtype=np.int64)
    x, y = np.array(raw.x), np.array(raw.y)
    vx, vy = np.array(raw.vx), np.array(raw.vy)
    v = speed(vx, vy)
    a = acceleration(v, frames, FRAME_PERIOD, config.kinematics)
    if raw.source_type in VEHICLE_TYPES:
        agent_type, length, width = raw.source_type, raw.length, raw.width
        yaw = wrap_angle(np.array(raw.psi))
    else:
        agent_type = raw.source_type
        if agent_type == "pedestrian/bicycle":
            fast = float(np.median(v)) > config.bicycle_min_median_speed
            agent_type = "bicycle" if fast else "pedestrian"
        length, width = ((config.bicycle_length, config.bicycle_width) if agent_type == "bicycle"
                         else (config.pedestrian_length, config.pedestrian_width))
        yaw = heading_from_velocity(x, y, vx, vy, config.kinematics)
    return Track(raw.agent_id, agent_type, float(length), float(width), frames,
                 frames / FRAME_RATE, x, y, yaw, v, a, vx, vy, source_type=raw.source_type,
                 source_file=raw.file)


def _check_signals_cover(signals: SignalTimeline | None, tracks: dict[str, Track],
                         path: Path | None) -> None:
    """Signals must be defined from the first frame on (else early frames lack a state)."""
    if signals is None or signals.start is None or not tracks:
        return
    first = min(t.first_frame for t in tracks.values()) / FRAME_RATE
    if signals.start > first + 1e-9:
        raise DatasetLayoutError(f"signal states start at {signals.start:.3f} s, after the first "
                                 f"frame at {first:.3f} s", file=path, reason="signals-late")


def read_interaction(directory: str | Path, recording: str | None = None, *,
                     lenient: bool | None = None, config: ReaderConfig | None = None,
                     source: str | None = None) -> Recording:
    """Read one recording of an INTERACTION-format directory (module docstring).

    ``lenient=True`` skips bad rows (counted in ``Recording.skipped``) instead of raising;
    ``None`` takes ``config.lenient``.
    """
    config = ReaderConfig() if config is None else config
    files = locate_recording(directory, recording)
    log = SkipLog() if (config.lenient if lenient is None else lenient) else None
    raw = _read_rows(files.vehicle_csv, _VEHICLE, log, config)
    if files.pedestrian_csv is not None:
        raw.update(_read_rows(files.pedestrian_csv, _PEDESTRIAN, log, config))
    vehicles = sum(1 for r in raw.values() if r.source_type in VEHICLE_TYPES)
    if vehicles == 0:
        raise InteractionFormatError("no valid vehicle rows", file=files.vehicle_csv,
                                     reason="no-data")
    tracks = {agent_id: _build_track(r, config) for agent_id, r in raw.items()}
    signals = read_signals(files.signals_csv, log=log) if files.signals_csv else None
    _check_signals_cover(signals, tracks, files.signals_csv)
    described = source or f"interaction:{files.directory}#{files.recording}"
    return Recording(
        source=described,
        map_path=files.map_path,
        tracks=tracks,
        signals=signals,
        skipped=log.counts() if log else {},
        skipped_rows=tuple(log.rows) if log else (),
        recording_id=files.recording,
    )


def _format_cell(value: object, decimals: int) -> str:
    """Integers and strings as they are; floats with ``decimals`` places and no ``-0``."""
    if isinstance(value, str):
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    text = f"{float(value):.{decimals}f}"
    return text[1:] if text.startswith("-") and not text.strip("-0.") else text


def write_tracks(path: str | Path, rows: Iterable[Sequence[object] | Mapping[str, object]], *,
                 pedestrians: bool = False, decimals: int = 3) -> int:
    """Write a ``vehicle_tracks_*.csv`` (or, with ``pedestrians``, a ``pedestrian_tracks_*.csv``).

    ``rows`` are sequences in :data:`VEHICLE_COLUMNS` / :data:`PEDESTRIAN_COLUMNS` order or
    mappings with those keys; they are written in the given order (the reader needs each track's
    frames consecutive and increasing).  Floats get ``decimals`` places (INTERACTION uses 3).
    The written file is then read back with the strict reader: if any row breaks a rule of the
    module docstring the file is removed and the located error raised, so every file this
    function leaves behind is readable.  Returns the number of rows.  Deterministic: the same
    rows give byte-identical files.
    """
    path = Path(path)
    kind = _PEDESTRIAN if pedestrians else _VEHICLE
    count = 0
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(kind.columns)
        for row in rows:
            values = [row[c] for c in kind.columns] if isinstance(row, Mapping) else list(row)
            if len(values) != len(kind.columns):
                handle.close()
                path.unlink()
                raise InteractionFormatError(f"row {count}: expected {len(kind.columns)} values "
                                             f"({','.join(kind.columns)}), got {len(values)}",
                                             file=path, line=count + 2, reason="field-count")
            writer.writerow([_format_cell(v, decimals) for v in values])
            count += 1
    try:
        _read_rows(path, kind, None)
    except InteractionFormatError:
        path.unlink()
        raise
    return count
