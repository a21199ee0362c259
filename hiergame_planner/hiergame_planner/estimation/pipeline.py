"""Dataset -> games -> solutions -> errors table: the batch path of ``hiergame evaluate``.

The builder (:func:`hiergame_planner.scene.builder.build_games`) yields one ``BuiltGame`` per
subject and planning step, in time order; each is solved with the requested models
(:func:`hiergame_planner.solver.solve_models`) and turned into a :class:`~.errors.GameRecord`.
Games whose horizon runs past the data are not solved: they only count (DESIGN.md 9).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence

from hiergame_data.dataset import Recording

from ..config import Config
from ..models import MODELS, BehaviourModel
from ..scene.builder import BuilderConfig, BuiltGame, build_games
from ..scene.lanelet_map import IntersectionMap
from ..solver import solve_models
from ..utilities import UtilityCache
from .config import EstimationConfig
from .errors import ErrorTable, ErrorTableBuilder, GameRecord


def record_from_built(built: "BuiltGame", solutions) -> GameRecord:
    """The ``GameRecord`` of a built game and its ``solve_models`` result."""
    meta = built.meta
    return GameRecord(
        game_id=meta.game_id, time=float(meta.time), subject_id=str(meta.subject_id),
        agent_ids=tuple(str(a) for a in meta.agent_ids),
        factors=tuple(f.as_dict() if f is not None else None for f in meta.factors),
        observed=tuple(meta.observed_manoeuvres), specs=built.specs, solutions=solutions,
        observed_speed_rule=tuple(meta.observed_speed_rule),
        past_horizon=bool(meta.horizon_past_data),
        observed_trajectories=tuple(meta.observed_trajectories))


@dataclass
class RunStats:
    """Counts and timings of a batch run (filled by ``errors_from_games``)."""

    games: int = 0
    solved: int = 0
    players: int = 0
    seconds_build: float = 0.0
    seconds_solve: float = 0.0
    seconds_errors: float = 0.0
    subjects: set = field(default_factory=set)


def errors_from_games(games: Iterable["BuiltGame"], models: Sequence[BehaviourModel] = MODELS,
                      cfg: EstimationConfig = EstimationConfig(), core: Config | None = None,
                      progress: Callable[[RunStats], None] | None = None,
                      stats: RunStats | None = None) -> ErrorTable:
    """Solve every built game with ``models`` and accumulate the errors table."""
    builder = ErrorTableBuilder(cfg, core)
    solve_into(builder, games, models, core, progress, stats)
    return builder.result()


def solve_into(builder: ErrorTableBuilder, games: Iterable["BuiltGame"],
               models: Sequence[BehaviourModel] = MODELS, core: Config | None = None,
               progress: Callable[[RunStats], None] | None = None,
               stats: RunStats | None = None) -> RunStats:
    """Solve every built game with ``models`` into ``builder`` (a batch task passes one that
    already knows the previous step's observations); the stats filled."""
    stats = stats if stats is not None else RunStats()
    cache = UtilityCache()  # the games of a step share most players
    iterator = iter(games)
    while True:
        t0 = time.perf_counter()
        built = next(iterator, None)
        t1 = time.perf_counter()
        stats.seconds_build += t1 - t0
        if built is None:
            break
        stats.games += 1
        solutions = {}
        if not built.meta.horizon_past_data:
            solutions = solve_models(built.specs, models, core, cache=cache)
            stats.solved += 1
            stats.players += len(built.meta.agent_ids)
            stats.subjects.add(built.meta.subject_id)
        t2 = time.perf_counter()
        builder.add(record_from_built(built, solutions))
        stats.seconds_solve += t2 - t1
        stats.seconds_errors += time.perf_counter() - t2
        if progress is not None:
            progress(stats)
    return stats


def errors_from_recording(recording: "Recording", imap: "IntersectionMap",
                          builder_cfg: "BuilderConfig | None" = None,
                          models: Sequence[BehaviourModel] = MODELS,
                          cfg: EstimationConfig = EstimationConfig(), core: Config | None = None,
                          progress: Callable[[RunStats], None] | None = None,
                          stats: RunStats | None = None) -> ErrorTable:
    """Build every game of a recording (``build_games``), solve, tabulate the errors."""

    builder_cfg = builder_cfg if builder_cfg is not None else BuilderConfig()
    return errors_from_games(build_games(recording, imap, builder_cfg), models, cfg, core,
                             progress, stats)
