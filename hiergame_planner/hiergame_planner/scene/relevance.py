"""Who plays a game: subject vehicles, relevant vehicles, collision types, relevant pedestrians.

Paper, section "Relevant agents and available actions", and DESIGN.md 4:

* subject vehicles are those with a left- or right-turn task in a prep/exec segment;
* relevant vehicles of a subject are the vehicles on lanelets in conflict with the subject's
  current or next route lanelets (:attr:`Situation.ahead`), the lead vehicles of those, and
  the subject's own lead.  A conflict counts while neither vehicle has passed its conflict
  point by more than ``passed_margin_m`` (a vehicle driving away from the conflict point no
  longer conflicts; the paper keeps "all agents on the lanes in conflict", this is the one
  refinement, and it is a parameter);
* the collision type of a pair follows the conflict class: crossing -> ANGLE, merging -> SIDE,
  same lane / lead -> REAR_END (:func:`collision_type`);
* a pedestrian is relevant when on, or within 2 m of, a crosswalk that the route ahead crosses;
  it is predicted forward at constant velocity; a trajectory has a pedestrian conflict
  (u_p_inh = -1, DESIGN.md 7) when it enters that crosswalk while the pedestrian is on it or
  about to be (:func:`pedestrian_conflicts`).

:class:`FrameScene` holds the situations of every vehicle present at one planning frame and
answers these questions with per-frame caches (leads and conflicts are computed once per
vehicle, not once per game).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Mapping, Sequence

import numpy as np
from matplotlib.path import Path as MplPath

from ..spec import CollisionType
from . import geometry as geo
from .lanelet_map import Conflict, Crosswalk, IntersectionMap
from .rules import PairPred, deciding_row, other_has_right_of_way
from .state import (Situation, StateConfig, StateFactors, agent_predicates, signal_stop,
                    state_factors)
from .tasks import Turn

__all__ = ["RelevanceConfig", "ConflictLink", "RelevantPedestrian", "AgentView", "FrameScene",
           "collision_type", "pedestrian_conflicts", "pair_predicates", "crosswalk_geometry"]


@dataclass(frozen=True)
class RelevanceConfig:
    """Parameters of relevance (documented defaults).

    passed_margin_m: a conflict point more than this far behind a vehicle's centre is passed.
    pedestrian_radius_m: a pedestrian on or within this distance of a crosswalk ahead is
        relevant (DESIGN.md 4: 2 m).
    pedestrian_on_margin_m: a predicted pedestrian position within this distance of the
        crosswalk polygon counts as on it (position noise of the tracks).
    pedestrian_soon_s: "about to be on it": the pedestrian is on the crosswalk at some time
        within this many seconds after the vehicle enters it.
    horizon_s, dt: the planning horizon of the constant-velocity pedestrian prediction.
    max_players: at most this many players per game (subject included).  The paper does not
        cap N, but the level-1 game has prod_i |A_i1| profiles and queues at a signalized
        junction make 20+ relevant vehicles; the lowest-priority relevant vehicles are left out
        and recorded (``FrameScene.players_of``).  None: no cap.  EP0 never exceeds 6.
    min_speed_mps: speed floor of the time-to-conflict priority (stopped vehicles).
    row_gap_s: critical gap of the stream rules (:class:`~.rules.RowRule` ``gap``): a vehicle
        with right of way by such a rule makes me wait only if it reaches the conflict point
        within this time (gap acceptance at unsignalized junctions: critical gaps of left
        turns are 4.5-6.5 s).  ``math.inf``: right of way regardless of distance.
    """

    passed_margin_m: float = 2.0
    pedestrian_radius_m: float = 2.0
    pedestrian_on_margin_m: float = 0.5
    pedestrian_soon_s: float = 1.0
    horizon_s: float = 5.0
    dt: float = 0.1
    max_players: int | None = 6
    min_speed_mps: float = 1.0
    row_gap_s: float = 6.0

    def __post_init__(self) -> None:
        if self.max_players is not None and self.max_players < 1:
            raise ValueError("RelevanceConfig.max_players must be >= 1 (or None: no cap)")
        if not self.min_speed_mps > 0:
            raise ValueError("RelevanceConfig.min_speed_mps must be > 0")
        if not self.row_gap_s > 0:
            raise ValueError(f"RelevanceConfig.row_gap_s must be > 0, got {self.row_gap_s}")
        for name in ("passed_margin_m", "pedestrian_radius_m", "pedestrian_on_margin_m",
                     "pedestrian_soon_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"RelevanceConfig.{name} must be >= 0")
        if not (self.horizon_s > 0 and self.dt > 0):
            raise ValueError("RelevanceConfig.horizon_s and dt must be > 0")

    @property
    def n_steps(self) -> int:
        return int(round(self.horizon_s / self.dt)) + 1


@dataclass(frozen=True)
class ConflictLink:
    """The nearest not-yet-passed conflict between two vehicles' routes ahead.

    ``distance`` / ``other_distance``: from each vehicle's centre to the conflict point along
    its route (m, negative once passed).
    """

    other_id: str
    conflict: Conflict
    lanelet: int
    other_lanelet: int
    distance: float
    other_distance: float


@dataclass(frozen=True, eq=False)
class RelevantPedestrian:
    """A relevant pedestrian: its crosswalk and constant-velocity prediction over the horizon.

    ``positions`` has shape (n_steps, 2); ``occupied`` (n_steps,) is True where the
    pedestrian is on the crosswalk or will be within ``pedestrian_soon_s``.
    """

    pedestrian_id: str
    crosswalk_id: int
    positions: np.ndarray
    occupied: np.ndarray


@dataclass(frozen=True)
class AgentView:
    """Everything the rule table needs about one vehicle at one frame."""

    situation: Situation
    lead: str | None
    conflicts: Mapping[str, ConflictLink]
    right_of_way: tuple[str, ...]
    pedestrians: tuple[RelevantPedestrian, ...]
    predicates: frozenset
    #: relevant vehicles of this agent (conflicting, their leads, own lead), sorted
    relevant: tuple[str, ...]
    factors: StateFactors


def _id_key(agent_id: str) -> tuple[int, str]:
    try:
        return int(agent_id), agent_id
    except ValueError:
        return 1 << 62, agent_id


class _CrosswalkGeometry:
    """Polygon containment and distance for one crosswalk (vectorised over points)."""

    def __init__(self, cw: Crosswalk):
        ring = np.asarray(cw.polygon, dtype=float)
        self.path = MplPath(ring)
        self.edges = geo.PolylineSet([np.vstack([ring, ring[:1]])])

    def distance(self, pts: np.ndarray) -> np.ndarray:
        """Distance of points (N, 2) from the polygon, 0 inside."""
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        d = self.edges.project(pts).dist[:, 0]
        return np.where(self.path.contains_points(pts), 0.0, d)


class FrameScene:
    """The vehicles (situations) and pedestrians at one planning frame, with cached queries."""

    def __init__(self, imap: IntersectionMap, situations: Mapping[str, Situation],
                 pedestrians: Sequence = (), cfg: RelevanceConfig = RelevanceConfig(),
                 state_cfg: StateConfig = StateConfig(), crosswalks: Mapping | None = None):
        self.imap, self.cfg, self.state_cfg = imap, cfg, state_cfg
        self.situations = dict(sorted(situations.items(), key=lambda kv: _id_key(kv[0])))
        self.pedestrians = tuple(pedestrians)
        self._crosswalks = crosswalks if crosswalks is not None else crosswalk_geometry(imap)
        self._leads: dict[str, str | None] = {}
        self._lead_gaps: dict[str, float] = {}  # centre-to-centre route distance to the lead
        self._links: dict[str, dict[str, ConflictLink]] = {}
        self._views: dict[str, AgentView] = {}
        self._crosswalk_peds: dict[int, tuple[RelevantPedestrian, ...]] = {}
        # lanelet -> [(vehicle id, index in its ahead)] for vehicles whose route ahead has it
        self._on_ahead: dict[int, list[tuple[str, int]]] = {}
        for vid, sit in self.situations.items():
            for k, lid in enumerate(sit.ahead):
                self._on_ahead.setdefault(lid, []).append((vid, k))
        self._on_lanelet: dict[int, list[str]] = {}
        for vid, sit in self.situations.items():
            self._on_lanelet.setdefault(sit.lanelet, []).append(vid)

    # ------------------------------------------------------------------ subjects
    @cached_property
    def subjects(self) -> tuple[str, ...]:
        """Vehicles with a left/right-turn task in a prep/exec segment, by id."""
        return tuple(v for v, s in self.situations.items() if s.segment.turning)

    # ------------------------------------------------------------------ leads
    def lead_of(self, vid: str) -> str | None:
        """The nearest vehicle ahead on ``vid``'s route (its centre ahead of ``vid``'s)."""
        if vid not in self._leads:
            sit = self.situations[vid]
            best, best_d = None, math.inf
            for k, lid in enumerate(sit.ahead):
                for other in self._on_lanelet.get(lid, ()):
                    if other == vid:
                        continue
                    d = sit.ahead_offset[k] + self.situations[other].s
                    if 0.0 < d < best_d:
                        best, best_d = other, d
            self._leads[vid] = best
            self._lead_gaps[vid] = best_d
        return self._leads[vid]

    def lead_first(self, vid: str, row: Sequence[str],
                   pedestrians: Sequence[RelevantPedestrian]) -> bool:
        """Whether ``vid``'s lead would come to rest (braking comfortably from now) with its
        rear before the nearest point ``vid`` yields at: the conflict point of a vehicle with
        right of way in ``row``, or the entry of a relevant pedestrian's crosswalk (predicate
        ``lead_first``).  Then the lead is the first thing ``vid`` can wait for: the queue
        behind it, not ``vid``, faces the conflict (issue 10).  False without a lead or a
        yield point."""
        lead = self.lead_of(vid)
        if lead is None:
            return False
        links = self.conflicts_of(vid)
        points = [links[o].distance for o in row if links[o].distance > 0]
        points += self._crosswalk_entries(self.situations[vid],
                                          {p.crosswalk_id for p in pedestrians})
        if not points:
            return False
        other = self.situations[lead]
        rest = (self._lead_gaps[vid] - other.length / 2.0
                + max(other.v, 0.0) ** 2 / (2.0 * self.state_cfg.comfortable_decel))
        return rest < min(points)

    def _crosswalk_entries(self, sit: Situation, ids: set) -> list[float]:
        """Route distances from the centre of ``sit`` to where its route enters the crosswalks
        ``ids`` ahead (not yet entered)."""
        out = []
        for k, lid in enumerate(sit.ahead):
            for cw in self.imap.crosswalks_of(lid):
                if cw.id in ids and sit.ahead_offset[k] + cw.crossings[lid][0] > 0:
                    out.append(sit.ahead_offset[k] + cw.crossings[lid][0])
        return out

    # ------------------------------------------------------------------ conflicts
    def conflicts_of(self, vid: str) -> dict[str, ConflictLink]:
        """Per other vehicle, the nearest not-passed conflict between the routes ahead."""
        if vid in self._links:
            return self._links[vid]
        sit, margin = self.situations[vid], self.cfg.passed_margin_m
        links: dict[str, ConflictLink] = {}
        for k, lid in enumerate(sit.ahead):
            for c in self.imap.conflicts_of(lid):
                other_lid = c.other(lid)
                d_me = sit.ahead_offset[k] + c.s_of(lid)
                if d_me < -margin:
                    continue
                for other, ko in self._on_ahead.get(other_lid, ()):
                    if other == vid:
                        continue
                    osit = self.situations[other]
                    d_other = osit.ahead_offset[ko] + c.s_of(other_lid)
                    if d_other < -margin:
                        continue
                    old = links.get(other)
                    if old is None or (d_me, d_other) < (old.distance, old.other_distance):
                        links[other] = ConflictLink(other, c, lid, other_lid, d_me, d_other)
        self._links[vid] = dict(sorted(links.items(), key=lambda kv: _id_key(kv[0])))
        return self._links[vid]

    def relevant_to(self, vid: str) -> tuple[str, ...]:
        """Relevant vehicles of ``vid``: conflicting ones, their leads, its own lead (sorted)."""
        return tuple(sorted(self._ranked(vid), key=_id_key))

    def players_of(self, vid: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """(the other players of ``vid``'s game, the relevant vehicles left out of it).

        At most ``max_players - 1`` relevant vehicles play, by priority (:meth:`_ranked`);
        both tuples are sorted by id.
        """
        ranked = self._ranked(vid)
        cap = self.cfg.max_players
        keep = ranked if cap is None else ranked[:max(cap - 1, 0)]
        rest = [v for v in ranked if v not in keep]
        return tuple(sorted(keep, key=_id_key)), tuple(sorted(rest, key=_id_key))

    def _ranked(self, vid: str) -> list[str]:
        """Relevant vehicles by priority: own lead first, then each conflicting vehicle by its
        time to the conflict point (distance / speed; a vehicle held at a stop signal no
        earlier than its next green) directly followed by its lead, ties by id."""
        links = self.conflicts_of(vid)
        order: list[tuple[float, int, tuple, str]] = []
        own = self.lead_of(vid)
        if own is not None:
            order.append((-1.0, 0, _id_key(own), own))
        for other, link in links.items():
            eta = self._time_to_conflict(other, link.other_distance)
            order.append((eta, 0, _id_key(other), other))
            lead = self.lead_of(other)
            if lead is not None:
                order.append((eta, 1, _id_key(lead), lead))
        out: list[str] = []
        for *_, v in sorted(order):
            if v != vid and v not in out:
                out.append(v)
        return out

    def _time_to_conflict(self, vid: str, distance: float) -> float:
        """Rough time [s] for a vehicle to reach a point ``distance`` ahead on its route."""
        sit = self.situations[vid]
        eta = max(distance, 0.0) / max(sit.v, self.cfg.min_speed_mps)
        if signal_stop(sit, self.state_cfg):
            change = sit.signal_change
            wait = math.inf if change is None or change[1] != "green" else change[0]
            eta = max(eta, wait)
        return eta

    # ------------------------------------------------------------------ right of way
    def has_right_of_way(self, me: str, other: str) -> tuple[bool, str]:
        """Whether ``other`` has right of way over ``me`` (:data:`~.rules.RIGHT_OF_WAY`)."""
        a, b = self.situations[me], self.situations[other]
        link = self.conflicts_of(me).get(other)
        return other_has_right_of_way(pair_predicates(self.imap, a, b, self.state_cfg, link))

    def must_yield(self, me: str, other: str) -> bool:
        """``other`` has right of way over ``me`` and, by a stream rule, arrives within the
        critical gap (``row_gap_s``): ``me`` must let it pass."""
        a, b = self.situations[me], self.situations[other]
        link = self.conflicts_of(me).get(other)
        row = deciding_row(pair_predicates(self.imap, a, b, self.state_cfg, link))
        if row is None or not row.other_has_row:
            return False
        if not row.gap or link is None:
            return True
        return self._time_to_conflict(other, link.other_distance) <= self.cfg.row_gap_s

    # ------------------------------------------------------------------ pedestrians
    def pedestrians_for(self, vid: str) -> tuple[RelevantPedestrian, ...]:
        """Pedestrians on / near a crosswalk of ``vid``'s route ahead, predicted forward."""
        if not self.pedestrians:
            return ()
        ahead = self._crosswalks_ahead(self.situations[vid])
        return tuple(p for cw_id in ahead for p in self._near_crosswalk(cw_id))

    def _near_crosswalk(self, cw_id: int) -> tuple[RelevantPedestrian, ...]:
        """The pedestrians near crosswalk ``cw_id``, predicted forward: the same for every
        vehicle whose route crosses it, so found once per frame."""
        found = self._crosswalk_peds.get(cw_id)
        if found is not None:
            return found
        cfg = self.cfg
        pts = np.array([[p.x, p.y] for p in self.pedestrians])
        vel = np.array([[p.vx, p.vy] for p in self.pedestrians])
        t = np.arange(cfg.n_steps) * cfg.dt
        geom = self._crosswalks[cw_id]
        near = geom.distance(pts) <= cfg.pedestrian_radius_m
        out = []
        for j in np.nonzero(near)[0].tolist():
            pred = pts[j][None, :] + t[:, None] * vel[j][None, :]
            on = geom.distance(pred) <= cfg.pedestrian_on_margin_m
            out.append(RelevantPedestrian(self.pedestrians[j].agent_id, cw_id, pred,
                                          _soon(on, cfg)))
        found = self._crosswalk_peds[cw_id] = tuple(out)
        return found

    def _crosswalks_ahead(self, sit: Situation) -> list[int]:
        """Crosswalks crossed by the route ahead and not yet passed (ids, sorted)."""
        found = set()
        for k, lid in enumerate(sit.ahead):
            for cw in self.imap.crosswalks_of(lid):
                s0, s1 = cw.crossings[lid]
                if sit.ahead_offset[k] + s1 >= -sit.length / 2 and \
                        sit.ahead_offset[k] + s0 <= self.state_cfg.lookahead_m:
                    found.add(cw.id)
        return sorted(found)

    # ------------------------------------------------------------------ views
    def view(self, vid: str) -> AgentView:
        """Lead, conflicts, right of way, pedestrians, predicates and state factors of ``vid``."""
        if vid in self._views:
            return self._views[vid]
        sit = self.situations[vid]
        lead = self.lead_of(vid)
        links = self.conflicts_of(vid)
        row = tuple(o for o in links if self.must_yield(vid, o))
        peds = self.pedestrians_for(vid)
        preds = agent_predicates(sit, self.situations[lead] if lead else None, tuple(links),
                                 row, bool(peds), self.state_cfg,
                                 lead_first=self.lead_first(vid, row, peds))
        relevant = self.relevant_to(vid)
        view = AgentView(sit, lead, links, row, peds, preds, relevant,
                         state_factors(sit, len(relevant), bool(peds), self.state_cfg))
        self._views[vid] = view
        return view

    def collision(self, a: str, b: str) -> CollisionType:
        """Collision type of two vehicles of this frame (:func:`collision_type`)."""
        return collision_type(self.imap, self.situations[a], self.situations[b],
                              self.lead_of(a) == b or self.lead_of(b) == a,
                              self.conflicts_of(a).get(b))


def crosswalk_geometry(imap: IntersectionMap) -> dict[int, _CrosswalkGeometry]:
    """Per crosswalk id, its vectorised polygon geometry (build once per map)."""
    return {cw.id: _CrosswalkGeometry(cw) for cw in imap.crosswalks}


def _soon(on: np.ndarray, cfg: RelevanceConfig) -> np.ndarray:
    """occupied[k] = on[k] or on at any of the next ``pedestrian_soon_s`` seconds."""
    n_soon = int(round(cfg.pedestrian_soon_s / cfg.dt))
    padded = np.concatenate([on, np.zeros(n_soon, dtype=bool)])
    windows = np.lib.stride_tricks.sliding_window_view(padded, n_soon + 1)
    return windows.any(axis=1)


def collision_type(imap: IntersectionMap, a: Situation, b: Situation, lead_pair: bool,
                   link: ConflictLink | None) -> CollisionType:
    """Collision type of a pair: lead / same lane -> REAR_END, conflict class, else by lanes.

    Order: a lead relation or a shared lanelet is rear-end; a conflict between the routes ahead
    takes its class (crossing -> ANGLE, merging -> SIDE); lane-change neighbours are SIDE; one
    on the other's route ahead is REAR_END; anything else ANGLE (GameSpec's default).
    """
    if lead_pair or a.lanelet == b.lanelet:
        return CollisionType.REAR_END
    if link is not None:
        return link.conflict.collision_type
    if b.lanelet in imap.neighbours(a.lanelet):
        return CollisionType.SIDE
    if b.lanelet in a.ahead or a.lanelet in b.ahead:
        return CollisionType.REAR_END
    return CollisionType.ANGLE


def committed(sit: Situation, distance: float, cfg: StateConfig = StateConfig()) -> bool:
    """Whether a vehicle ``distance`` (centre, along its route) before a conflict point can no
    longer stop its front before it braking comfortably: it has, in effect, taken the point."""
    stop = max(sit.v, 0.0) ** 2 / (2.0 * cfg.comfortable_decel)
    return distance - sit.length / 2.0 <= stop + cfg.commit_margin_m


def pair_predicates(imap: IntersectionMap, me: Situation, other: Situation,
                    cfg: StateConfig = StateConfig(), link: ConflictLink | None = None
                    ) -> frozenset:
    """The true :class:`~.rules.PairPred` of (me, other) for the right-of-way table.

    With the pair's ``link``, "in the junction" means inside the junction of the conflict
    point (a vehicle still inside another junction upstream does not count) and committed to
    the conflict point (:func:`committed`); "turning" is the turn at that junction.
    """
    where = None if link is None else imap.junction_of(link.lanelet)
    me_in = me.in_junction and (where is None or me.junction == where
                                and committed(me, link.distance, cfg))
    other_in = other.in_junction and (where is None or other.junction == where
                                      and committed(other, link.other_distance, cfg))
    # the turn each makes *at the conflict's junction* (one still in an upstream junction
    # turns there as its conflict lanelet does, not as its current passage)
    my_turn = me.passage_turn if where is None or me.junction == where \
        else imap.turn(link.lanelet)
    other_turn = other.passage_turn if where is None or other.junction == where \
        else imap.turn(link.other_lanelet)
    other_lanes = set(other.ahead)
    my_lanes = set(me.ahead)
    same_aws = (me.all_way_stop and other.all_way_stop and me.approach is not None
                and other.approach is not None
                and imap.all_way_stop_of(me.approach) == imap.all_way_stop_of(other.approach))
    other_first = other.has_stopped and (not me.has_stopped
                                         or other.arrival_time < me.arrival_time)
    true = {
        PairPred.ME_IN_JUNCTION: me_in,
        PairPred.OTHER_IN_JUNCTION: other_in,
        PairPred.ME_SIGNAL_STOP: signal_stop(me, cfg),
        PairPred.OTHER_SIGNAL_STOP: signal_stop(other, cfg),
        PairPred.ME_YIELDS: bool(me.yields_to & other_lanes),
        PairPred.OTHER_YIELDS: bool(other.yields_to & my_lanes),
        PairPred.BOTH_ALL_WAY_STOP: bool(same_aws),
        PairPred.OTHER_ARRIVED_FIRST: bool(same_aws and other_first),
        PairPred.ME_TURNING: my_turn in (Turn.LEFT, Turn.RIGHT),
        PairPred.OTHER_TURNING: other_turn in (Turn.LEFT, Turn.RIGHT),
        PairPred.ME_LEFT: my_turn is Turn.LEFT,
        PairPred.OTHER_RIGHT: other_turn is Turn.RIGHT,
    }
    return frozenset(p for p, v in true.items() if v)


def pedestrian_conflicts(trajectories: np.ndarray, pedestrians: Sequence[RelevantPedestrian],
                         crosswalks: Mapping[int, _CrosswalkGeometry], reach_m: float
                         ) -> np.ndarray:
    """Per trajectory (n, T, 5): does it enter a relevant pedestrian's crosswalk while occupied?

    The vehicle enters the crosswalk at step k when its centre is within ``reach_m`` (half its
    length: the front bumper) of the polygon; the flag is set when that happens at a step where
    the pedestrian is on the crosswalk or about to be (``RelevantPedestrian.occupied``).
    """
    traj = np.asarray(trajectories, dtype=float)
    n, steps = traj.shape[0], traj.shape[1]
    flags = np.zeros(n, dtype=bool)
    if not len(pedestrians):
        return flags
    pts = traj[:, :, 1:3].reshape(-1, 2)
    by_cw: dict[int, np.ndarray] = {}
    for ped in pedestrians:
        if ped.crosswalk_id not in by_cw:
            by_cw[ped.crosswalk_id] = (crosswalks[ped.crosswalk_id].distance(pts)
                                       <= reach_m).reshape(n, steps)
        occ = ped.occupied[:steps]
        if len(occ) < steps:
            occ = np.concatenate([occ, np.zeros(steps - len(occ), dtype=bool)])
        flags |= (by_cw[ped.crosswalk_id] & occ[None, :]).any(axis=1)
    return flags
