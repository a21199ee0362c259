"""Batch tasks: one recording and a chunk of its planning steps -> its rows (issue 12).

A chunk never changes a game: every task opens the whole recording (the builder reads the
past for the state factors and the future for the labels, DESIGN.md 9) and builds exactly the
planning steps of its chunk.  The one thing the errors table carries from step to step is the
BR-prev baseline's belief (the observed manoeuvres of the previous step, :mod:`..estimation.
errors`), so a task that starts mid-window first builds the step before its first, without
solving it, and only remembers its observations.  Concatenating the tasks' rows in task order
therefore gives the rows of the serial run, in the same order (tests/test_batch.py checks it
byte for byte).

A task names its recording by a single-recording dataset name with an absolute path
(:func:`absolute_name`) so that any process (a worker, a Ray node with the same files) can
open it; lanelet2 objects are not picklable, so each process rebuilds the map and the builder
from that name and keeps the last one (:func:`_context`).
"""
from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import pandas as pd

from ..config import Config
from ..estimation.config import EstimationConfig
from ..estimation.errors import (BASELINE_COLUMNS, ERROR_COLUMNS, LABEL_COLUMNS, ErrorTable,
                                 ErrorTableBuilder)
from ..estimation.trajectory_errors import TRAJECTORY_COLUMNS
from ..estimation.pipeline import RunStats, record_from_built, solve_into
from ..models import get
from ..scene.builder import GameBuilder, planning_frames
from ..scene.lanelet_map import IntersectionMap
from hiergame_data.catalog import open_dataset
from hiergame_data.catalog import split_recording as _split_recording


@dataclass(frozen=True)
class Task:
    """One unit of work: ``frames`` (planning-step frame ids) of recording ``recording``.

    ``seed_frame`` is the planning step before ``frames[0]`` inside the study's window (None
    for the first chunk): built, not solved, for BR-prev.  ``position`` is the recording's
    index in the dataset; ``index`` the task's index in the study (the order of the rows).
    """

    index: int
    position: int
    recording: str
    frames: tuple[int, ...]
    seed_frame: int | None
    models: tuple[str, ...]
    cfg: EstimationConfig
    core: Config

    @property
    def label(self) -> str:
        """``RECORDING frames A..B`` for messages."""
        return f"{self.recording} frames {self.frames[0]}..{self.frames[-1]}"


@dataclass(frozen=True)
class TaskResult:
    """What a task returns: its rows as plain tuples (errors, baselines, labels, trajectories,
    in :mod:`..estimation.errors` column order), the table's counts and the run statistics."""

    index: int
    parts: tuple[list, list, list, list]
    counts: dict
    games: int
    solved: int
    players: int
    subjects: tuple[str, ...]
    seconds: float
    #: of ``seconds``, the time spent opening the recording, loading the map and matching the
    #: task's vehicles not matched yet in this process
    setup_seconds: float = 0.0

    @property
    def rows(self) -> int:
        """Errors rows of the task."""
        return len(self.parts[0])


@dataclass(frozen=True)
class TaskFailure:
    """A task whose recording could not be processed (bad data found while building)."""

    index: int
    message: str


@dataclass(frozen=True)
class Study:
    """The tasks of a study and, per recording, its name and its source (for reports)."""

    tasks: tuple[Task, ...]
    names: tuple[str, ...]
    sources: tuple[str, ...] = field(default=())


def absolute_name(name: str) -> str:
    """``name`` with an ``interaction:`` directory made absolute (tasks run anywhere)."""
    if not name.startswith("interaction:"):
        return name
    directory, recording = _split_recording(name[len("interaction:"):])
    path = str(Path(directory).expanduser().resolve())
    return f"interaction:{path}" + (f"#{recording}" if recording is not None else "")


def chunks(frames: Sequence[int], size: int) -> list[tuple[tuple[int, ...], int | None]]:
    """``frames`` cut into runs of ``size``, each with the frame before it (None first)."""
    out = []
    for k in range(0, len(frames), size):
        out.append((tuple(frames[k:k + size]), frames[k - 1] if k else None))
    return out


def make_tasks(recordings: Sequence, names: Sequence[str], models: Sequence[str],
               cfg: EstimationConfig, core: Config, start: float | None = None,
               end: float | None = None) -> Study:
    """The tasks of the study over ``recordings`` (opened; ``names`` their dataset names), in
    recording then time order, ``core.batch.chunk_steps`` planning steps each."""
    window = dataclasses.replace(core.builder, start=start, end=end)
    tasks: list[Task] = []
    for position, (recording, name) in enumerate(zip(recordings, names)):
        frames = planning_frames(recording.frame_ids, window)
        for frame_ids, seed in chunks(frames, core.batch.chunk_steps):
            tasks.append(Task(len(tasks), position, absolute_name(name), frame_ids, seed,
                              tuple(models), cfg, core))
    return Study(tuple(tasks), tuple(names), tuple(r.source for r in recordings))


#: The recording, map and builder of the last task's recording in this process.
_CONTEXT: dict = {}


def _context(name: str, core: Config):
    """``(recording, builder)`` of ``name`` under ``core``, rebuilt only when they change."""
    key = (name, repr(core))
    if _CONTEXT.get("key") != key:
        install_context(name, core, open_dataset(name, config=core.reader))
    return _CONTEXT["recording"], _CONTEXT["builder"]


def install_context(name: str, core: Config, recording, imap=None) -> None:
    """Make ``recording`` (already opened, e.g. by the driver) this process's context.

    The builder starts without vehicles; :func:`_match_for` matches each vehicle track to the
    map (whole track, as ``GameBuilder`` does) the first time a task needs it, so a process
    pays only for the vehicles of its own tasks, not for the whole recording up front.
    """
    if imap is None:
        imap = IntersectionMap.load(recording.map_path, dataclasses.replace(
            core.map, origin=tuple(recording.map_origin)))
    _CONTEXT.clear()
    builder = GameBuilder(recording, imap, core.builder, vehicles=())
    _CONTEXT.update(key=(absolute_name(name), repr(core)), recording=recording,
                    builder=builder, vehicles={t.agent_id: t for t in recording.vehicles()})


def _match_for(frames: Sequence[int]) -> None:
    """Give the context's builder the scene of every vehicle present at one of ``frames``
    (the only ones ``GameBuilder.games_at`` reads there), kept in the builder's agent order."""
    builder, vehicles = _CONTEXT["builder"], _CONTEXT["vehicles"]
    lo, hi = min(frames), max(frames)
    new = [t for vid, t in vehicles.items() if vid not in builder.scenes
           and t.first_frame <= hi and t.last_frame >= lo
           and any(t.index_of(f) is not None for f in frames)]
    builder.add_vehicles(new)


def _games_at(builder: GameBuilder, frame: int) -> list:
    """``builder.games_at(frame)``, keeping the last frame's games: a process that runs the
    next task of its share (``executors.run_processes``) finds that task's seed frame built
    (a frame's games depend only on the vehicles present at it, matched by then)."""
    last = _CONTEXT.get("last")
    if last is not None and last[0] == frame:
        return last[1]
    games = builder.games_at(frame)
    _CONTEXT["last"] = (frame, games)
    return games


def run_task(task: Task) -> TaskResult | TaskFailure:
    """Build, solve and label the task's planning steps; its rows (module docstring).

    Bad data met on the way (a ``ValueError``/``KeyError``/``OSError`` such as a
    ``DatasetError`` or ``MapError``) is returned as a :class:`TaskFailure` naming the task.
    """
    started = time.perf_counter()
    try:
        _, builder = _context(task.recording, task.core)
        _match_for(task.frames + (() if task.seed_frame is None else (task.seed_frame,)))
        setup = time.perf_counter() - started
        table = ErrorTableBuilder(task.cfg, task.core)
        if task.seed_frame is not None:
            for built in _games_at(builder, task.seed_frame):
                table.remember(record_from_built(built, {}))
        stats = RunStats()
        games = (g for frame in task.frames for g in _games_at(builder, frame))
        solve_into(table, games, tuple(get(n) for n in task.models), task.core, None, stats)
    except (ValueError, KeyError, OSError) as exc:
        return TaskFailure(task.index, f"{task.label}: {exc}")
    return TaskResult(task.index, _interned(table.parts()), dict(table.counts), stats.games,
                      stats.solved, stats.players, tuple(sorted(map(str, stats.subjects))),
                      time.perf_counter() - started, setup)


def _interned(parts: tuple[list, ...]) -> tuple[list, ...]:
    """The rows with every string interned: the manoeuvre, model and factor names repeat on
    every row, and shared string objects are pickled once per task and kept once in memory
    (a 47k-game study has about 1.4 million errors rows).  Values are unchanged."""
    intern = sys.intern
    return tuple([tuple(intern(v) if type(v) is str else v for v in row) for row in rows]
                 for rows in parts)


#: The columns of the four tables of ``TaskResult.parts``, in order.
PART_COLUMNS = (ERROR_COLUMNS, BASELINE_COLUMNS, LABEL_COLUMNS, TRAJECTORY_COLUMNS)


def framed(result: TaskResult) -> TaskResult:
    """``result`` with its row lists made DataFrames (the driver keeps these, issue 12).

    The row tuples (boxed floats and all) cost about twice their frames, so the driver of a
    47k-game study (1.4 million errors rows) converts each result as it arrives instead of
    holding every tuple until the end.  Each frame is built exactly as
    :func:`~..estimation.errors.table_from_parts` builds the whole table (``pd.DataFrame(rows,
    columns=...)``), then copied: pandas' string columns are views of the rows' object matrix,
    which would keep every boxed float of the rows alive (measured: 19.2 KB held per game as
    tuples, 19.9 as uncopied frames, 9.7 as copies).  :func:`assemble` concatenates them.
    """
    if not isinstance(result.parts[0], list):
        return result
    frames = tuple(pd.DataFrame(rows, columns=list(columns)).copy()
                   for rows, columns in zip(result.parts, PART_COLUMNS))
    return dataclasses.replace(result, parts=frames)


def assemble(results: Iterable[TaskResult]) -> ErrorTable:
    """The errors table of task results taken in task order (the serial run's table): each
    result :func:`framed` (if not yet) and the frames concatenated, the empty ones left out (an
    empty frame has object columns, which would change the dtypes the concatenation infers).
    tests/test_batch.py checks it equals the table of all rows at once, byte for byte."""
    ordered = [framed(r) for r in sorted(results, key=lambda r: r.index)]
    counts = dict.fromkeys(ErrorTableBuilder().counts, 0)
    for result in ordered:
        for key, value in result.counts.items():
            counts[key] = counts.get(key, 0) + value
    tables = []
    for k, columns in enumerate(PART_COLUMNS):
        frames = [r.parts[k] for r in ordered if len(r.parts[k])]
        tables.append(pd.concat(frames, ignore_index=True) if frames
                      else pd.DataFrame([], columns=list(columns)))
    return ErrorTable(tables[0], tables[1], counts, labels=tables[2], trajectories=tables[3])
