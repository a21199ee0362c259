"""The game builder: a recording in, one hierarchical game per subject and planning step out.

DESIGN.md 1 (behaviour-model study), 4-6 and 9; paper, section "Game Structure".  Every
planning period (Delta t_p = 1 s) of the recording, for every subject vehicle (left/right turn
task in a prep/exec segment), :func:`build_games` yields a :class:`BuiltGame`: one
:class:`~hiergame_planner.spec.GameSpec` per sampling scheme (S(1), S(1+B), S(1+G); agent 0 is
the subject) and a :class:`GameMeta` (state factors of every agent, observed manoeuvres and
trajectories, dropped manoeuvres with their reasons, ...).

Per agent and planning step (cached: an agent shared by several games is built once):

1. its :class:`~.relevance.AgentView` (lead, conflicts, right of way, pedestrians, predicates);
2. A_{i,1} = f_{i,1}(X_i) from the rule table (:mod:`.rules`);
3. per manoeuvre a :class:`~hiergame_planner.lattice.ManoeuvreTarget` (speed limit, lead
   speed, stop point: stop line, junction entry, conflict point, crosswalk, lead's rear) and
   its samples from :func:`hiergame_planner.lattice.generate` under S(1+B) and S(1+G); the
   S(1) game is the prototypes (sample 0), exactly as the solver derives it.  A manoeuvre
   whose prototype is infeasible is dropped and recorded; if all are, the lattice's
   :func:`~hiergame_planner.lattice.fallback` keeps one (prototype only);
4. R_i(X_i): the first rule candidate that survived;
5. the pedestrian-conflict flag of every trajectory (:func:`~.relevance.pedestrian_conflicts`);
6. the observed action from the real track (:func:`hiergame_planner.observed.observe`), against
   the agent's own trajectories of step 3 (every scheme; ``labels.method`` nearest) -- the
   recorder's streaming labeller uses the same trajectories from the game's specs.

Map matching runs once per track (:class:`~.state.TrackScene`); route paths are cached per
remaining route.  Everything is deterministic: S(1+G) draws are seeded from (dataset tag,
time, agent, manoeuvre) with a dataset tag independent of where the data lives.
"""
from __future__ import annotations

import functools
import math
import multiprocessing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Mapping

import numpy as np

from hiergame_data.dataset import FRAME_RATE as _FRAME_RATE
from hiergame_data.dataset import Recording, agent_sort_key

from .. import lattice as lat
from ..config import HorizonConfig
from ..observed import LabelContext, LabelsConfig, ObservedAction, agent_samples, observe
from ..spec import AgentSpec, CollisionType, GameSpec, Manoeuvre, ManoeuvreKind as K
from . import geometry as geo
from .lanelet_map import ConflictKind, IntersectionMap
from .matching import MatchConfig
from .relevance import (AgentView, FrameScene, RelevanceConfig, crosswalk_geometry,
                        pedestrian_conflicts)
from .rules import Pred, available_manoeuvres, priority, rule_candidates
from .state import Situation, StateConfig, StateFactors, TrackScene, speed_limits
from .tasks import Task

__all__ = ["BuilderConfig", "DroppedManoeuvre", "GameMeta", "BuiltGame", "GameBuilder",
           "build_games", "dataset_tag", "label_context", "SCHEMES"]

SCHEMES = lat.SCHEMES
#: Two prototypes are the same trajectory when every state (t, x, y, yaw, v) agrees within this.
SAME_TRAJECTORY_TOL = 1e-6


@dataclass(frozen=True)
class BuilderConfig:
    """Everything the builder uses, one section per concern (documented defaults).

    stop_margin_m: a vehicle's front stops this far before a stop line, junction entry or
        crosswalk (the centre stops half a length further back).
    conflict_clearance_m: in the junction, the front stops this far before a conflict point.
    lead_gap_m: standstill gap between the front and the lead's rear.
    schemes: the sampling schemes to build (S(1) is always derived from the prototypes).
    start / end: optional time window [s] of planning steps (inclusive).
    """

    state: StateConfig = field(default_factory=StateConfig)
    relevance: RelevanceConfig = field(default_factory=RelevanceConfig)
    lattice: lat.LatticeConfig = field(default_factory=lat.LatticeConfig)
    horizon: HorizonConfig = field(default_factory=HorizonConfig)
    #: the labeller (a copy of the top-level ``labels`` section, which ``Config`` sets)
    labels: LabelsConfig = field(default_factory=LabelsConfig)
    match: MatchConfig = field(default_factory=MatchConfig)
    stop_margin_m: float = 0.5
    conflict_clearance_m: float = 2.0
    lead_gap_m: float = 2.0
    schemes: tuple[str, ...] = SCHEMES
    start: float | None = None
    end: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "schemes", tuple(self.schemes))
        unknown = [s for s in self.schemes if s not in SCHEMES]
        if unknown or not self.schemes:
            raise ValueError(f"BuilderConfig.schemes: unknown {unknown}; known {SCHEMES}")
        for name in ("stop_margin_m", "conflict_clearance_m", "lead_gap_m"):
            if getattr(self, name) < 0:
                raise ValueError(f"BuilderConfig.{name} must be >= 0")
        if abs(self.relevance.horizon_s - self.horizon.horizon) > 1e-9 or \
                abs(self.relevance.dt - self.horizon.dt) > 1e-9:
            raise ValueError("BuilderConfig: relevance horizon/dt must equal the game horizon")


@dataclass(frozen=True)
class DroppedManoeuvre:
    """A manoeuvre of f_{i,1} that left A_{i,1}: no feasible prototype trajectory."""

    agent_id: int
    manoeuvre: Manoeuvre
    reason: str
    codes: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class GameMeta:
    """What the estimation and the reports need besides the GameSpecs.

    Per-agent tuples follow the GameSpec's agent order (index 0 = the subject).
    ``observed[i]`` is the index of the observed manoeuvre in agent i's A_{i,1} (None when the
    planning period runs past its data); ``observed_trajectories[i]`` the real 5 s track (None
    past the data) and ``past_data[i]`` whether agent i's horizon runs past its data.
    ``horizon_past_data`` is the subject's flag: the game's horizon, from the subject's
    perspective, runs past the data, and the game is excluded from estimation (DESIGN.md 9).
    Other agents whose data ends early keep their observed manoeuvre when the 1 s planning
    period is covered (their ``observed`` is None otherwise).
    """

    game_id: str
    dataset: str
    time: float
    frame_id: int
    subject_id: int
    agent_ids: tuple[int, ...]
    tasks: tuple[Task, ...]
    factors: tuple[StateFactors, ...]
    predicates: tuple[frozenset, ...]
    available: tuple[tuple[Manoeuvre, ...], ...]
    rules: tuple[Manoeuvre, ...]
    observed: tuple[int | None, ...]
    observed_manoeuvres: tuple[Manoeuvre | None, ...]
    observed_remapped: tuple[bool, ...]
    observed_trajectories: tuple[np.ndarray | None, ...]
    horizon_past_data: bool
    past_data: tuple[bool, ...]
    dropped: tuple[DroppedManoeuvre, ...]
    collision: Mapping[tuple[int, int], CollisionType]
    #: agents whose every manoeuvre was infeasible: the one kept anyway (prototype only)
    fallbacks: tuple[DroppedManoeuvre, ...] = ()
    #: relevant vehicles beyond ``RelevanceConfig.max_players``, not in the game
    left_out: tuple[int, ...] = ()
    #: per agent, the ids of its relevant pedestrians (u_p_inh, DESIGN.md 7)
    pedestrians: tuple[tuple[str, ...], ...] = ()
    #: per agent, the scene facts its observed action is labelled with (DESIGN.md 9)
    label_contexts: tuple[LabelContext, ...] = ()
    #: per agent, the speed-rule label (kept for comparison; ``observed_manoeuvres`` holds the
    #: configured method's label, ``labels.method``)
    observed_speed_rule: tuple[Manoeuvre | None, ...] = ()

    @property
    def subject_factors(self) -> StateFactors:
        """X of the subject, the regressors of the lambda GLM."""
        return self.factors[0]

    def summary(self) -> dict:
        """A JSON-friendly digest (ids, factors, rule and observed manoeuvres, drops)."""
        return {
            "game_id": self.game_id, "time": self.time, "subject": self.subject_id,
            "agents": list(self.agent_ids), "tasks": [t.value for t in self.tasks],
            "factors": [f.as_dict() for f in self.factors],
            "rules": [str(m) for m in self.rules],
            "observed": [None if m is None else str(m) for m in self.observed_manoeuvres],
            "horizon_past_data": self.horizon_past_data, "left_out": list(self.left_out),
            "pedestrians": [list(p) for p in self.pedestrians],
            "dropped": [{"agent": d.agent_id, "manoeuvre": str(d.manoeuvre),
                         "reason": d.reason} for d in self.dropped],
        }


@dataclass(frozen=True, eq=False)
class BuiltGame:
    """One game: a GameSpec per sampling scheme (keys of ``specs``) and its :class:`GameMeta`."""

    meta: GameMeta
    specs: Mapping[str, GameSpec]


@dataclass(frozen=True, eq=False)
class _AgentBuild:
    """One agent at one planning step: A_{i,1}, trajectories per scheme, rule, drops, label."""

    view: AgentView
    manoeuvres: tuple[Manoeuvre, ...]
    trajectories: Mapping[str, tuple[np.ndarray, ...]]
    ped_flags: Mapping[str, tuple[np.ndarray, ...]]
    rule: Manoeuvre
    dropped: tuple[DroppedManoeuvre, ...]
    fallback: tuple[DroppedManoeuvre, ...]
    context: LabelContext
    observed: ObservedAction

    @functools.cached_property
    def specs(self) -> dict[str, AgentSpec]:
        """The agent's ``AgentSpec`` per scheme, made (and checked) once for every game of
        its step that it plays in."""
        sit = self.view.situation
        return {s: AgentSpec(int(sit.vehicle_id), self.manoeuvres, t, sit.length, sit.width,
                             self.rule, self.ped_flags[s]) for s, t in self.trajectories.items()}


def dataset_tag(recording: "Recording") -> str:
    """A location-independent name of a recording (map file stem and recording id), used to
    seed S(1+G) so that the same data gives the same games wherever it is stored."""
    rec = getattr(recording, "recording_id", "") or ""
    return f"{Path(recording.map_path).stem}#{rec}" if rec else Path(recording.map_path).stem


class GameBuilder:
    """The planning loop over one recording (see the module docstring)."""

    def __init__(self, recording: "Recording", imap: IntersectionMap,
                 config: BuilderConfig = BuilderConfig(), vehicles=None):
        """``vehicles``: the vehicle tracks to match to the map now (default: all of the
        recording's); a batch task passes none and adds those it needs (:meth:`add_vehicles`)."""
        self._setup(imap, config, dataset_tag(recording))
        self.recording = recording
        self.scenes: dict[str, TrackScene] = {
            t.agent_id: self._scene(t)
            for t in (recording.vehicles() if vehicles is None else vehicles)}
        self.pedestrian_tracks = recording.pedestrians()

    def _scene(self, track) -> TrackScene:
        """A vehicle track matched to the map (its per-point scene quantities)."""
        return TrackScene(self.imap, track, self.limits, self.cfg.state, self.cfg.match)

    def add_vehicles(self, tracks) -> None:
        """Match the vehicle ``tracks`` not yet in :attr:`scenes` and add them, keeping the
        scenes in agent-id order (:func:`~hiergame_data.dataset.agent_sort_key`)."""
        new = {t.agent_id: self._scene(t) for t in tracks if t.agent_id not in self.scenes}
        if new:
            self.scenes = dict(sorted((self.scenes | new).items(),
                                      key=lambda kv: agent_sort_key(kv[0])))

    def _setup(self, imap: IntersectionMap, config: BuilderConfig, tag: str) -> None:
        """What every builder has, recorded or live: map, configuration, S(1+G) seed tag."""
        self.imap, self.cfg, self.tag = imap, config, tag
        self.limits = speed_limits(imap, config.state.default_speed_limit_mps)
        self.crosswalks = crosswalk_geometry(imap)
        self._paths: dict[tuple, lat.RoutePath] = {}
        #: the routes whose path was built (``stats["route_paths"]`` is how many: distinct
        #: routes, so the count does not depend on how worker processes shared the steps)
        self.routes_built: set[tuple] = set()
        #: work counters (agent builds, lattice calls, distinct route paths) for reports
        self.stats = {"agent_builds": 0, "lattice_calls": 0, "route_paths": 0}

    # ------------------------------------------------------------------ planning steps
    def planning_frames(self) -> list[int]:
        """Frame ids of the planning steps: multiples of the planning period in the window."""
        return planning_frames(self.recording.frame_ids, self.cfg)

    def frame_scene(self, frame_id: int) -> FrameScene:
        """Situations of every vehicle present at the frame, and the pedestrians there."""
        sits: dict[str, Situation] = {}
        for vid, scene in self.scenes.items():
            i = scene.index_at(frame_id)
            if i is not None:
                sits[vid] = scene.situation(i, self.recording.signals)
        peds = [p.state(j) for p in self.pedestrian_tracks
                if (j := p.index_of(frame_id)) is not None]
        return FrameScene(self.imap, sits, peds, self.cfg.relevance, self.cfg.state,
                          self.crosswalks)

    def games(self, workers: int = 1) -> Iterator[BuiltGame]:
        """Every game of the recording, in time then subject-id order.

        ``workers > 1`` builds the planning steps in forked worker processes (each inherits
        this builder, matching included) and yields the same games in the same order.
        """
        frames = self.planning_frames()
        if workers <= 1 or len(frames) < 2:
            for frame_id in frames:
                yield from self.games_at(frame_id)
            return
        yield from self._games_parallel(frames, workers)

    def _games_parallel(self, frames: list[int], workers: int) -> Iterator[BuiltGame]:
        """Planning steps in contiguous chunks (route-path cache locality), results in order."""
        global _WORKER_BUILDER
        _WORKER_BUILDER = self
        chunk = max(1, min(_PARALLEL_CHUNK, len(frames) // (2 * workers) or 1))
        context = multiprocessing.get_context("fork")
        try:
            with context.Pool(workers) as pool:
                for games, stats, routes in pool.imap(_build_frame, frames, chunksize=chunk):
                    for key, value in stats.items():
                        self.stats[key] += value
                    self._count_route(*routes)
                    yield from games
        finally:
            _WORKER_BUILDER = None

    def games_at(self, frame_id: int, subjects=None, cache: dict | None = None
                 ) -> list[BuiltGame]:
        """The games of one planning step (optionally only for the given subject ids;
        ``cache``: the agents built so far at this step, shared by calls for its subjects)."""
        scene = self.frame_scene(frame_id)
        cache = {} if cache is None else cache
        out = []
        for sid in scene.subjects:
            if subjects is not None and sid not in {str(s) for s in subjects}:
                continue
            others, left_out = scene.players_of(sid)
            ids = (sid,) + others
            for vid in ids:
                if vid not in cache:
                    cache[vid] = self._agent(scene, vid)
            out.append(self._game(scene, frame_id, ids, cache, left_out))
        return out

    # ------------------------------------------------------------------ one game
    def _game(self, scene: FrameScene, frame_id: int, ids: tuple[str, ...],
              cache: Mapping[str, _AgentBuild], left_out: tuple[str, ...] = ()) -> BuiltGame:
        t = frame_id / _FRAME_RATE
        builds = [cache[v] for v in ids]
        game_id = f"{self.tag}/t={t:.1f}/subject={ids[0]}"
        collision = {(i, j): scene.collision(ids[i], ids[j])
                     for i in range(len(ids)) for j in range(i + 1, len(ids))}
        specs = {}
        for scheme in self.cfg.schemes:
            agents = tuple(b.specs[scheme] for b in builds)
            specs[scheme] = GameSpec(agents, collision, scheme, f"{game_id}/{scheme}")
        specs = {s: specs[s] for s in SCHEMES if s in specs}
        observed = [b.observed for b in builds]
        meta = GameMeta(
            game_id=game_id, dataset=self.tag, time=t, frame_id=frame_id,
            subject_id=int(ids[0]), agent_ids=tuple(int(v) for v in ids),
            tasks=tuple(b.view.situation.task for b in builds),
            factors=tuple(b.view.factors for b in builds),
            predicates=tuple(b.view.predicates for b in builds),
            available=tuple(b.manoeuvres for b in builds),
            rules=tuple(b.rule for b in builds),
            observed=tuple(None if o.manoeuvre is None else b.manoeuvres.index(o.manoeuvre)
                           for o, b in zip(observed, builds)),
            observed_manoeuvres=tuple(o.manoeuvre for o in observed),
            observed_remapped=tuple(o.remapped for o in observed),
            observed_trajectories=tuple(o.trajectory for o in observed),
            horizon_past_data=observed[0].past_data,
            past_data=tuple(o.past_data for o in observed),
            dropped=tuple(d for b in builds for d in b.dropped),
            collision=collision, fallbacks=tuple(d for b in builds for d in b.fallback),
            left_out=tuple(int(v) for v in left_out),
            pedestrians=tuple(tuple(dict.fromkeys(p.pedestrian_id for p in b.view.pedestrians))
                              for b in builds),
            label_contexts=tuple(b.context for b in builds),
            observed_speed_rule=tuple(o.speed_rule for o in observed))
        return BuiltGame(meta, specs)

    # ------------------------------------------------------------------ one agent
    def _agent(self, scene: FrameScene, vid: str) -> _AgentBuild:
        """A_{i,1}, trajectories, pedestrian flags, R_i and the observed action of one agent."""
        view = scene.view(vid)
        sit = view.situation
        wanted = available_manoeuvres(view.predicates)
        self.stats["agent_builds"] += 1
        generated = [s for s in self.cfg.schemes if s != "S(1)"] or ["S(1)"]
        results = self._lattice(scene, view, wanted, generated)
        kept = [m for m in wanted if not any(r.dropped for r in results[m].values())]
        dropped = tuple(DroppedManoeuvre(sit.vehicle_id, m, _reason(results[m]),
                                         _codes(results[m])) for m in wanted if m not in kept)
        kept, same = distinct_manoeuvres(
            kept, [results[m][generated[0]].trajectories[0] for m in kept], view.predicates)
        dropped += tuple(DroppedManoeuvre(sit.vehicle_id, m, f"same trajectory as {keep}",
                                          ("coincides",)) for m, keep in same)
        prototype_only, fallback = False, ()
        if not kept:  # every manoeuvre infeasible: keep the least infeasible, prototype only
            keep = wanted[lat.fallback([results[m][generated[0]] for m in wanted])]
            kept, prototype_only = [keep], True
            fallback = tuple(d for d in dropped if d.manoeuvre == keep)
            dropped = tuple(d for d in dropped if d.manoeuvre != keep)
        trajs = {}
        for scheme in self.cfg.schemes:  # S(1): the prototypes of the generated scheme
            source = scheme if scheme in generated else generated[0]
            trajs[scheme] = tuple(
                results[m][source].trajectories[:1] if prototype_only or scheme == "S(1)"
                else results[m][source].kept for m in kept)
        flags = self._pedestrian_flags(trajs, view)
        rule = next((m for m in rule_candidates(view.predicates) if m in kept), kept[0])
        manoeuvres = tuple(kept)
        context = label_context(view, manoeuvres)
        samples = agent_samples(trajs[s] for s in self.cfg.schemes)
        observed = self._observe(vid, sit.t, context, samples)
        return _AgentBuild(view, manoeuvres, trajs, flags, rule, dropped, fallback, context,
                           observed)

    def _pedestrian_flags(self, trajs: Mapping[str, tuple[np.ndarray, ...]],
                          view: AgentView) -> dict[str, tuple[np.ndarray, ...]]:
        """u_p_inh's conflict flags of every trajectory, per scheme and manoeuvre, from one
        :func:`pedestrian_conflicts` sweep over all of them (each point is tested on its own,
        so the flags are those of one sweep per manoeuvre)."""
        groups = [t for s in self.cfg.schemes for t in trajs[s]]
        flags = pedestrian_conflicts(np.concatenate(groups), view.pedestrians,
                                     self.crosswalks, view.situation.length / 2.0)
        parts = iter(np.split(flags, np.cumsum([len(t) for t in groups])[:-1]))
        return {s: tuple(next(parts) for _ in trajs[s]) for s in self.cfg.schemes}

    def _lattice(self, scene: FrameScene, view: AgentView, wanted: tuple[Manoeuvre, ...],
                 schemes: list[str]) -> dict[Manoeuvre, dict[str, lat.LatticeResult]]:
        """Lattice samples of every wanted manoeuvre under every generated scheme; S(1+G)
        draws are seeded from (dataset tag, time, agent, manoeuvre).  All of them are one batch
        (:func:`~hiergame_planner.lattice.generate_many`): the same samples as one
        :func:`~hiergame_planner.lattice.generate` call each.  A manoeuvre whose prototype is
        infeasible is tried again with its :func:`~hiergame_planner.lattice.alternative_targets`
        (aggressive speed kinds: the band on the other side of the current speed)."""
        sit = view.situation
        path = self._path(sit)
        s0 = float(path.project([sit.x], [sit.y])[0][0])
        lead = scene.situations[view.lead] if view.lead else None
        memo: dict = {}  # what the targets of this agent-step share

        def batch(targets: dict[Manoeuvre, lat.ManoeuvreTarget]):
            """{manoeuvre: {scheme: result}} of the targets, in one lattice batch."""
            requests = [lat.LatticeRequest(
                target, scheme, rng=lat.gaussian_rng(self.tag, sit.t, sit.vehicle_id, man)
                if scheme == "S(1+G)" else None)
                for man, target in targets.items() for scheme in schemes]
            self.stats["lattice_calls"] += len(requests)
            out = iter(lat.generate_many(path, sit, requests, config=self.cfg.lattice,
                                         horizon=self.cfg.horizon))
            return {man: {scheme: next(out) for scheme in schemes} for man in targets}

        results = batch({man: self._target(view, path, s0, lead, man, memo) for man in wanted})
        # a dropped manoeuvre takes the first alternative target feasible in every scheme
        retry = {man: lat.alternative_targets(results[man][schemes[0]].target, memo["context"],
                                              self.cfg.lattice)
                 for man in wanted if any(r.dropped for r in results[man].values())}
        for depth in range(max((len(alts) for alts in retry.values()), default=0)):
            todo = {man: alts[depth] for man, alts in retry.items() if len(alts) > depth and
                    any(r.dropped for r in results[man].values())}
            if not todo:
                break
            for man, alt in batch(todo).items():
                if not any(r.dropped for r in alt.values()):
                    results[man] = alt
        return results

    def _path(self, sit: Situation) -> lat.RoutePath:
        """Route path along the remaining route (cached: it changes only lanelet by lanelet;
        built once per route, and shared by vehicles of other widths)."""
        key = (sit.route, round(sit.width, 6))
        if key not in self._paths:
            base = self._paths.get((sit.route, None))
            if base is None:
                self._count_route(sit.route)
                base = self._paths[(sit.route, None)] = lat.RoutePath.from_lanelets(
                    self.imap, sit.route, vehicle_width=sit.width, config=self.cfg.lattice)
            self._paths[key] = base.with_vehicle_width(sit.width)
        return self._paths[key]

    def _count_route(self, *routes: tuple) -> None:
        """Note routes whose path was built (here or in a worker) in ``stats``."""
        self.routes_built.update(routes)
        self.stats["route_paths"] = len(self.routes_built)

    def _observe(self, vid: str, t: float, context: LabelContext,
                 samples: tuple[np.ndarray, ...]) -> ObservedAction:
        """The observed action from the agent's real track, against its own trajectories in
        the game (``samples``, every scheme; a live builder defers it)."""
        lead = self.scenes.get(context.lead_id) if context.lead_id else None
        return observe(self.scenes[vid].track, t, context, self.cfg.horizon, self.cfg.labels,
                       samples, None if lead is None else lead.track)

    # ------------------------------------------------------------------ targets
    def _target(self, view: AgentView, path: lat.RoutePath, s0: float,
                lead: Situation | None, man: Manoeuvre,
                memo: dict | None = None) -> lat.ManoeuvreTarget:
        """The lattice target of a manoeuvre: speed limit, lead speed and stop point.
        ``memo`` keeps what the manoeuvres of one agent-step share (context, stop points)."""
        sit = view.situation
        memo = {} if memo is None else memo
        stop_at = self._stop_point(view, path, s0, lead, man, memo) \
            if man.kind in lat.STOP_KINDS else None
        if "context" not in memo:
            memo["context"] = lat.TargetContext.along(
                path, s0, sit.speed_limit, lead_speed=None if lead is None else max(lead.v, 0.0),
                speed=max(sit.v, 0.0), accel=sit.a, config=self.cfg.lattice,
                horizon=self.cfg.horizon)
        base = memo["context"]
        ctx = lat.TargetContext(base.speed_limit, base.lead_speed, stop_at, base.curve_speed,
                                base.speed, base.accel)
        return lat.targets_for(man.kind, man.mode, ctx, self.cfg.lattice)

    def _stop_point(self, view: AgentView, path: lat.RoutePath, s0: float,
                    lead: Situation | None, man: Manoeuvre,
                    memo: dict | None = None) -> float | None:
        """Route arc length where the centre must stop for a stop manoeuvre (None: anywhere).

        Each waiting kind stops where it means (paper table ``tab:l1_manvs``, DESIGN.md 5-6);
        the front stops ``stop_margin_m`` before the point:

        * decelerate-to-stop, wait-on-red: the junction entry = the stop line;
        * wait-for-pedestrian: the relevant pedestrian's crosswalk (anywhere once the front is
          on it);
        * wait-for-oncoming: the conflict point's stopping position, the front
          ``conflict_clearance_m`` before the nearest conflict point of a vehicle with right of
          way (of any conflicting vehicle without one; without any, the nearest crossing or
          merging conflict of the map on the remaining passage) -- a left turner pulls into
          the junction to wait there;
        * wait-for-lead-to-cross: behind the lead, where the lead's rear would come to rest
          braking comfortably from now, minus ``lead_gap_m``.

        No wait stops inside its lead: with a lead, every point is capped at
        wait-for-lead-to-cross's (a stop line behind a queue cannot be reached).  A capped
        wait then generates that wait's trajectory and :func:`distinct_manoeuvres` keeps one
        of them by the rules' priority: the red-light waits at a red light, else
        wait-for-lead-to-cross when the lead stops before the yield point (predicate
        ``lead_first``; issue 10).

        A point the mode cannot stop before any more (closer than its hardest stop) drops the
        manoeuvre (the lattice reports "stop-point"; DESIGN.md 6): a wait that would stop
        inside the conflict, on the crosswalk or in the lead is not that wait -- it is never
        turned into a stop "anywhere" past the point (issue 10).  A point farther than the
        vehicle can roll and still rest within the horizon is stopped short of, as far as it
        can; waits whose points all lie that far coincide and
        :func:`distinct_manoeuvres` keeps one.  A stationary vehicle waits where it stands
        (None: the gentlest stop); which wait it has at rest is the rule table's decision
        (:data:`.rules.COINCIDING`).
        """
        sit, cfg, kind = view.situation, self.cfg, man.kind
        memo = {} if memo is None else memo

        def once(key, compute):  # shared by the manoeuvres of this agent-step
            if key not in memo:
                memo[key] = compute()
            return memo[key]

        half = sit.length / 2.0
        if sit.v <= cfg.state.stopped_speed_mps:
            return None
        if kind in (K.DECELERATE_TO_STOP, K.WAIT_ON_RED):
            candidates = [once("entry", lambda: self._entry_point(path, sit))]
        elif kind is K.WAIT_FOR_ONCOMING:
            candidates = [once("conflict", lambda: self._conflict_point(path, view))]
        elif kind is K.WAIT_FOR_LEAD_TO_CROSS:
            candidates = []  # the lead's rest position below
        else:  # wait-for-pedestrian
            candidates = [once("crosswalk", lambda: self._crosswalk_point(path, view))]
            if candidates[0] is not None and candidates[0] - half - cfg.stop_margin_m <= s0:
                candidates = []  # the front is on the crosswalk already: stop anywhere
        points = [p - half - cfg.stop_margin_m for p in candidates if p is not None]
        if lead is not None:
            # where the lead's rear would stop braking comfortably now, minus the gap: no wait
            # stops inside its lead, so every point is capped there
            lead_s = once("lead", lambda: float(path.project([lead.x], [lead.y])[0][0]))
            behind = (lead_s - lead.length / 2.0 - cfg.lead_gap_m - half
                      + lead.v ** 2 / (2.0 * cfg.state.comfortable_decel))
            if kind is K.WAIT_FOR_LEAD_TO_CROSS:
                points = [behind]
            elif points:
                points = [min(points[0], behind)]
        return points[0] if points else None

    def _entry_point(self, path: lat.RoutePath, sit: Situation) -> float | None:
        """Path arc length of the junction entry (= end of the approach / its stop line)."""
        if sit.in_junction or not sit.passage or not math.isfinite(sit.entry_distance):
            return None
        start = self.imap.lanelets[sit.passage[0]].centerline[0]
        return float(path.project([start[0]], [start[1]])[0][0])

    def _conflict_point(self, path: lat.RoutePath, view: AgentView) -> float | None:
        """Path arc length of the point a wait-for-oncoming stops its front before: the
        nearest conflict point ahead of a vehicle with right of way (of any conflicting
        vehicle without one), ``conflict_clearance_m`` back and ``stop_margin_m`` forward (the
        caller takes the margin off again).  Without a conflicting vehicle, the nearest
        crossing or merging conflict point of the map on the passage ahead: where the route
        meets other traffic, the place a turner waits for it (None if there is none)."""
        links = [view.conflicts[o] for o in view.right_of_way] or list(view.conflicts.values())
        links = [l for l in links if l.distance > 0]
        if links:
            x, y = min(links, key=lambda l: l.distance).conflict.point
            s = float(path.project([x], [y])[0][0])
        else:
            s = self._map_conflict(path, view.situation)
            if s is None:
                return None
        return s - self.cfg.conflict_clearance_m + self.cfg.stop_margin_m

    def _map_conflict(self, path: lat.RoutePath, sit: Situation) -> float | None:
        """Path arc length of the nearest crossing / merging conflict point of the map on the
        remaining passage lanelets, ahead of the vehicle's front (None: no such point)."""
        kinds = (ConflictKind.CROSSING, ConflictKind.MERGING)
        points = [c.point for lid in sit.passage for c in self.imap.conflicts_of(lid)
                  if c.kind in kinds]
        if not points:
            return None
        xy = np.asarray(points, dtype=float)
        s = path.project(xy[:, 0], xy[:, 1])[0]
        s0 = float(path.project([sit.x], [sit.y])[0][0])
        ahead = s[s > s0 + sit.length / 2.0]
        return float(ahead.min()) if len(ahead) else None

    def _crosswalk_point(self, path: lat.RoutePath, view: AgentView) -> float | None:
        """Path arc length where the nearest relevant pedestrian's crosswalk begins."""
        sit = view.situation
        best = None
        wanted = {p.crosswalk_id for p in view.pedestrians}
        for k, lid in enumerate(sit.ahead):
            for cw in self.imap.crosswalks_of(lid):
                if cw.id not in wanted:
                    continue
                s_in = cw.crossings[lid][0]
                if sit.ahead_offset[k] + cw.crossings[lid][1] < -sit.length / 2.0:
                    continue  # already passed
                xy = geo.point_at(self.imap.lanelets[lid].centerline, s_in)
                s = float(path.project([xy[0]], [xy[1]])[0][0])
                best = s if best is None else min(best, s)
        return best


#: Planning steps per task sent to a worker process at most.
_PARALLEL_CHUNK = 8
#: The builder a forked worker inherits (set only while a pool runs).
_WORKER_BUILDER: GameBuilder | None = None


def _build_frame(frame_id: int) -> tuple[list[BuiltGame], dict[str, int], set]:
    """Worker task: the games of one planning step, the work counters it added and the
    routes this worker has built paths for (the parent counts distinct routes)."""
    builder = _WORKER_BUILDER
    before = dict(builder.stats)
    games = builder.games_at(frame_id)
    added = {k: builder.stats[k] - before[k] for k in before if k != "route_paths"}
    return games, added, set(builder.routes_built)


def same_trajectory(a: np.ndarray, b: np.ndarray) -> bool:
    """Two trajectories (state arrays) are the same one: equal shape and every value within
    :data:`SAME_TRAJECTORY_TOL`."""
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= SAME_TRAJECTORY_TOL))


def distinct_manoeuvres(manoeuvres, prototypes, predicates) -> tuple[list, list]:
    """(kept, [(dropped, the kept one it equals)]): of manoeuvres whose prototypes are the same
    trajectory (within :data:`SAME_TRAJECTORY_TOL`) only the first by the shared priority of
    R_i(X_i) (:func:`~.rules.priority`; then the given order) stays in A_{i,1}.

    The table ``tab:l1_manvs`` defines a manoeuvre by the trajectories it generates; two that
    generate the same one in a state are one level-2 action whose utilities tie in every game
    (issue 10).  Besides a vehicle at rest (the rule table's ``COINCIDING``) this happens where
    several waits' stop points lie beyond what the vehicle can reach and still rest within the
    horizon -- each then stops as far as it can, short of all of them -- and at a red light,
    where decelerate-to-stop and wait-on-red both stop at the line.  The kept kind is the one
    the rules name first (R_i's own kind whenever it is among them), so R_i and the labeller's
    tie-break see the same A_{i,1}.
    """
    order = priority(predicates)
    ranked = sorted(range(len(manoeuvres)),
                    key=lambda k: (order.index(manoeuvres[k].kind), k))
    keep, same = [], []
    for k in ranked:
        twin = next((j for j in keep if same_trajectory(prototypes[j], prototypes[k])), None)
        if twin is None:
            keep.append(k)
        else:
            same.append((manoeuvres[k], manoeuvres[twin]))
    return [m for k, m in enumerate(manoeuvres) if k in keep], same


def label_context(view: AgentView, manoeuvres: tuple[Manoeuvre, ...]) -> LabelContext:
    """The scene facts an agent's observed action is labelled with (DESIGN.md 9), at game
    time: its task while turning, lead, relevant pedestrian, red light ahead, entry lane, and
    its predicates (the tie-break priority of the nearest labeller)."""
    sit, preds = view.situation, view.predicates
    return LabelContext(
        task=sit.task if sit.segment.turning else Task.STRAIGHT,
        has_lead=Pred.HAS_LEAD in preds, pedestrian_relevant=Pred.PEDESTRIAN in preds,
        at_red=sit.signal_colour in ("red", "amber") and Pred.STOP_LINE_AHEAD in preds,
        on_entry_lane=Pred.BEFORE_JUNCTION in preds, available=manoeuvres, predicates=preds,
        lead_id=view.lead)


def _reason(results: Mapping[str, lat.LatticeResult]) -> str:
    return "; ".join(dict.fromkeys(r.drop_reason for r in results.values() if r.dropped))


def _codes(results: Mapping[str, lat.LatticeResult]) -> tuple[str, ...]:
    return tuple(dict.fromkeys(c for r in results.values() for c in r.drop_codes))


def planning_frames(frame_ids, config: BuilderConfig) -> list[int]:
    """Frame ids of the planning steps of a recording with ``frame_ids``: multiples of the
    planning period in the window ``config.start .. config.end`` (also for batch tasks,
    which split them into chunks without building a ``GameBuilder``)."""
    step = int(round(config.horizon.planning_period * _FRAME_RATE))
    frames = np.asarray(frame_ids)
    if not len(frames):
        return []
    lo = frames[0] if config.start is None else int(math.ceil(config.start * _FRAME_RATE
                                                              - 1e-6))
    hi = frames[-1] if config.end is None else int(math.floor(config.end * _FRAME_RATE
                                                              + 1e-6))
    first = -(-max(lo, frames[0]) // step) * step
    return list(range(int(first), int(min(hi, frames[-1])) + 1, step))


def build_games(recording: "Recording", imap: IntersectionMap,
                config: BuilderConfig = BuilderConfig(), workers: int = 1
                ) -> Iterator[BuiltGame]:
    """All games of a recording (see the module docstring); deterministic, and the same for
    any number of ``workers``."""
    yield from GameBuilder(recording, imap, config).games(workers)
