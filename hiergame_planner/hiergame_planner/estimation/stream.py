"""The evaluation of a running pipeline: label each game once its horizon has passed.

DESIGN.md 1 (recorder) and 9.  The recorder node feeds the frames it sees, the games of the
game builder and the decisions of the solver into an :class:`EvaluationStream`; a game is
labelled -- every player's observed action from its real track, with
:func:`hiergame_planner.observed.observe`, the label context the builder computed at game
time and the player's own trajectories in the game (``specs``, every scheme: what the batch
builder labels against) -- as soon as the data reaches ``planning period + horizon`` past its time (or the stream
ends), and then goes into the same :class:`~.errors.ErrorTableBuilder` as the batch path, in
the order the games were built.  For the same frames the errors table equals the batch one
(:func:`~.pipeline.errors_from_recording`); a test checks it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from hiergame_data.dataset import Frame

from ..config import Config, default
from ..observed import agent_samples, observe
from ..scene.live import FRAME_RATE, LiveTracks
from ..spec import GameSpec
from .config import EstimationConfig, EstimationError
from .errors import ErrorTable, ErrorTableBuilder, GameRecord

__all__ = ["PendingGame", "EvaluationStream"]


@dataclass
class PendingGame:
    """A built game waiting for its decisions and for the data past its horizon.

    ``factors`` and ``contexts`` follow the agents (``StateFactors`` and ``LabelContext``).
    """

    game_id: str
    time: float
    specs: Mapping[str, "GameSpec"]
    factors: tuple
    contexts: tuple
    solutions: Mapping | None = None

    @property
    def agent_ids(self) -> tuple[str, ...]:
        return tuple(str(a.agent_id) for a in next(iter(self.specs.values())).agents)


class EvaluationStream:
    """Frames, games and decisions in; labelled :class:`GameRecord` rows out, in game order."""

    def __init__(self, cfg: EstimationConfig | None = None, core: Config | None = None):
        self.core = core or default()
        self.cfg = cfg or self.core.estimation
        self.tracks = LiveTracks()
        self.pending: list[PendingGame] = []
        self._by_id: dict[str, PendingGame] = {}
        self._early: dict[str, dict] = {}  # decisions of games not seen yet
        self.table = ErrorTableBuilder(self.cfg, self.core)
        self._wait = self.core.horizon.planning_period + self.core.horizon.horizon

    def add_frame(self, frame: "Frame") -> None:
        """The agents of one frame (their real tracks are what is observed)."""
        self.tracks.add(frame)

    def add_game(self, game: PendingGame) -> None:
        """A game as built; its contexts are needed to label it."""
        if game.game_id in self._by_id:
            raise EstimationError(f"game {game.game_id!r} arrived twice")
        if any(c is None for c in game.contexts) or len(game.contexts) != len(game.agent_ids):
            raise EstimationError(f"game {game.game_id!r} has no label context for every agent")
        self.pending.append(game)
        self._by_id[game.game_id] = game
        if game.game_id in self._early:  # the decisions came first (different topics)
            game.solutions = self._early.pop(game.game_id)

    def add_solutions(self, game_id: str, solutions: Mapping) -> None:
        """The model solutions of a game ({model name: ModelSolution or Decision})."""
        game = self._by_id.get(game_id)
        if game is None:
            if game_id in self._early:
                raise EstimationError(f"decisions for game {game_id!r} arrived twice")
            self._early[game_id] = dict(solutions)
            return
        if game.solutions is not None:
            raise EstimationError(f"decisions for game {game_id!r} arrived twice")
        game.solutions = dict(solutions)

    def ready(self, final: bool = False) -> list[tuple[GameRecord, list[tuple]]]:
        """Label and tabulate every game at the head of the queue that can be: each with the
        errors rows it added (plain tuples, ``errors.ERROR_COLUMNS``: a data frame per game
        costs milliseconds).  ``final``: the stream has ended, the data is all there is."""
        out = []
        now = -float("inf") if self.tracks.last_frame is None \
            else self.tracks.last_frame / FRAME_RATE
        while self.pending:
            game = self.pending[0]
            if game.solutions is None or not (final or now >= game.time + self._wait - 1e-6):
                break
            self.pending.pop(0)
            del self._by_id[game.game_id]
            before = len(self.table)
            record = self._record(game)
            self.table.add(record)
            out.append((record, self.table.row_tuples(before)))
        return out

    def _record(self, game: PendingGame) -> GameRecord:
        horizon, labels = self.core.builder.horizon, self.core.labels
        actions = [observe(self.tracks.track(aid), game.time, ctx, horizon, labels,
                           agent_samples(spec.agents[i].trajectories
                                         for spec in game.specs.values()),
                           self.tracks.track(ctx.lead_id) if ctx.lead_id in self.tracks
                           else None)
                   for i, (aid, ctx) in enumerate(zip(game.agent_ids, game.contexts))]
        ids = game.agent_ids
        past = bool(actions[0].past_data)
        return GameRecord(
            game_id=game.game_id, time=float(game.time), subject_id=ids[0], agent_ids=ids,
            factors=tuple(f.as_dict() if f is not None else None for f in game.factors),
            observed=tuple(a.manoeuvre for a in actions), specs=game.specs,
            observed_speed_rule=tuple(a.speed_rule for a in actions),
            solutions={} if past else game.solutions, past_horizon=past,
            observed_trajectories=tuple(a.trajectory for a in actions))

    def result(self) -> ErrorTable:
        """The errors table so far (call after ``ready(final=True)`` for the whole run)."""
        return self.table.result()
