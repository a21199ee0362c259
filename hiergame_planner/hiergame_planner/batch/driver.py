"""The driver of a batch study: cached tasks first, the rest on an executor, rows in order.

:func:`run_study` is what ``hiergame evaluate`` calls between opening the recordings and the
estimation: it loads every task the resume cache holds, runs the others
(:func:`~.executors.run_tasks`), stores each result as it arrives, reports progress, and
returns the assembled errors table with per-recording counts.  A task that fails on bad data
stops the study (:class:`BatchError`, naming recording and frames) unless ``keep_going``: then
that whole recording is left out (a recording is in the study completely or not at all) and
named in :attr:`StudyResult.failed`.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..estimation.errors import ErrorTable
from .cache import TaskCache
from .executors import run_tasks
from .progress import Progress
from .tasks import Study, TaskFailure, TaskResult, assemble, framed


class BatchError(ValueError):
    """A task failed on bad data and ``--keep-going`` was not given."""


@dataclass(frozen=True)
class RecordingCounts:
    """What one recording contributed: games built and solved, errors rows, tasks."""

    name: str
    source: str
    games: int
    solved: int
    rows: int
    tasks: int


@dataclass(frozen=True)
class StudyResult:
    """The assembled table, per-recording counts, failures, and what ran where."""

    table: ErrorTable
    recordings: tuple[RecordingCounts, ...]
    failed: tuple[str, ...]
    games: int
    solved: int
    players: int
    computed: int
    cached: int
    seconds_tasks: float
    seconds_setup: float


def run_study(study: Study, cache: TaskCache, progress: Progress, workers: int = 1,
              use_ray: bool = False, ray_address: str | None = None,
              keep_going: bool = False) -> StudyResult:
    """Run ``study`` (module docstring)."""
    results: dict[int, TaskResult] = {}
    todo = []
    for task in study.tasks:
        hit = cache.load(task)
        if hit is None:
            todo.append(task)
        else:
            results[task.index] = framed(hit)
            progress.task(hit.games, hit.solved, cached=True)
    failed: dict[int, str] = {}
    for task, result in run_tasks(todo, workers, ray_address, use_ray):
        if isinstance(result, TaskFailure):
            if not keep_going:
                raise BatchError(result.message + " (--keep-going leaves the recording out "
                                 "and goes on)")
            failed.setdefault(task.position, result.message)
            progress.task(0, 0)
            continue
        cache.store(task, result)
        results[task.index] = framed(result)  # rows as frames: a tenth of the memory
        progress.task(result.games, result.solved)
    return _result(study, results, failed, len(todo), cache.hits)


def _result(study: Study, results: dict[int, TaskResult], failed: dict[int, str],
            computed: int, cached: int) -> StudyResult:
    """Assemble the kept results and count them per recording."""
    keep = [r for r in results.values()
            if study.tasks[r.index].position not in failed]
    per = []
    for position, name in enumerate(study.names):
        if position in failed:
            continue
        mine = [r for r in keep if study.tasks[r.index].position == position]
        source = study.sources[position] if position < len(study.sources) else name
        per.append(RecordingCounts(name, source, sum(r.games for r in mine),
                                   sum(r.solved for r in mine), sum(r.rows for r in mine),
                                   len(mine)))
    return StudyResult(assemble(keep), tuple(per),
                       tuple(failed[p] for p in sorted(failed)),
                       sum(r.games for r in keep), sum(r.solved for r in keep),
                       sum(r.players for r in keep), computed, cached,
                       sum(r.seconds for r in keep), sum(r.setup_seconds for r in keep))


def recordings_section(result: StudyResult, skipped: tuple[str, ...] = ()) -> list[str]:
    """Markdown lines of the report's "Recordings" section (per-recording counts, the fits
    above pool them), or none for a study of one recording without failures."""
    failed = tuple(skipped) + result.failed
    if len(result.recordings) <= 1 and not failed:
        return []
    lines = ["", "## Recordings", "",
             f"The fits above pool {len(result.recordings)} recordings.", "",
             "| recording | games | solved | error rows | tasks |", "|---|---|---|---|---|"]
    lines += [f"| {r.name} | {r.games} | {r.solved} | {r.rows} | {r.tasks} |"
              for r in result.recordings]
    if failed:
        lines += ["", "Left out (`--keep-going`):", ""] + [f"- {m}" for m in failed]
    return lines
