"""Map matching of whole vehicle tracks to lanelet routes (DESIGN.md 4, "Route and task").

A hidden Markov model over lanelets, solved exactly with the Viterbi algorithm:

* states: the *candidate* lanelets of the track, those whose centerline comes within
  ``MatchConfig.candidate_radius_m`` of some point of it (or whose polygon contains one);
* emission log-score of point t on lanelet j (vectorised over all points x candidates):
  ``-0.5 (d / sigma_offset)^2 + kappa (cos(yaw - heading) - 1) - outside_penalty [outside]``
  with d the distance to the centerline, heading the centerline direction at the projection
  (a von Mises term, so wrap-around is harmless) and a penalty when the point is outside the
  lanelet polygon;
* transitions: stay (0), successor (``-successor_cost``), lane change to a left / right
  neighbour (``-lane_change_cost``), and the successor of a successor shorter than
  ``max_skip_length_m`` (a vehicle can cross a sub-metre lanelet between two 10 Hz samples;
  the skipped lanelet is put back into the route); every other move is impossible (-inf).
  Routes are therefore legal by construction; :func:`audit_route` re-checks them
  independently against Lanelet2's ``routingRelation``.

"Inside" is strict (the track point, the vehicle's centre, lies in the matched lanelet's
polygon).  Real drivers cut corners, swing wide and straddle centre lines, so
:func:`map_fit_report` also gives the fraction of points whose centre is within half the
vehicle's width of the matched polygon, i.e. whose footprint still overlaps the lanelet.

The vehicle's task is derived from the junction passages of the route: consecutive lanelets of
one junction, whose heading change from entry to exit is classified with the map's turn
threshold.  The first turning passage gives ``MatchResult.task`` (the paper's subject vehicles
turn left or right at the intersection); :meth:`MatchResult.task_at` gives the task of the
junction ahead of any point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import numpy as np

from . import geometry as geo
from .lanelet_map import IntersectionMap
from .tasks import Task, Turn

__all__ = ["MatchConfig", "MatchError", "MatchResult", "Passage", "match_track", "audit_route",
           "map_fit_report", "LEGAL_RELATIONS"]

#: Lanelet2 routing relations a vehicle may move along between two consecutive points.
LEGAL_RELATIONS = frozenset({"successor", "left", "right", "adjacent_left", "adjacent_right"})


class MatchError(ValueError):
    """Bad input to map matching (names the track, the field and the first bad index)."""


@dataclass(frozen=True)
class MatchConfig:
    """Parameters of the map-matching HMM, with documented defaults.

    candidate_radius_m: lanelets farther than this from every point are not states.
    sigma_offset_m: standard deviation of the lateral offset from the centerline (about half a
        lane width).
    heading_kappa: von Mises concentration of the heading difference (4 ~ 30 degrees).
    outside_penalty: log-score subtracted when the point lies outside the lanelet polygon; it
        makes "inside the matched lanelet" dominate where lanelets overlap.
    successor_cost: log-cost of moving on to a successor (small: only breaks ties).
    lane_change_cost: log-cost of a lane change (discourages flicker between parallel lanes).
    max_skip_length_m: a successor this short may be skipped between two samples (20 m/s at
        10 Hz covers 2 m).
    default_half_width_m: half vehicle width used by :func:`map_fit_report` when a track has no
        ``width``.
    heading_agreement_deg: heading error up to which a point counts as agreeing with the map
        in :func:`map_fit_report`.
    """

    candidate_radius_m: float = 6.0
    sigma_offset_m: float = 1.5
    heading_kappa: float = 4.0
    outside_penalty: float = 6.0
    successor_cost: float = 0.5
    lane_change_cost: float = 4.0
    max_skip_length_m: float = 2.0
    default_half_width_m: float = 0.9
    heading_agreement_deg: float = 30.0

    def __post_init__(self) -> None:
        for name in ("candidate_radius_m", "sigma_offset_m", "heading_agreement_deg"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MatchConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("heading_kappa", "outside_penalty", "successor_cost", "lane_change_cost",
                     "max_skip_length_m", "default_half_width_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"MatchConfig.{name} must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class Passage:
    """One pass through a junction: its lanelets on the route, turn, and point index range.

    ``route_first``/``route_last`` are the positions of its first and last lanelet in the
    route.  ``first_index``/``last_index`` are the first and last track points on it; both are
    the track length when no point has reached it yet (a passage ahead of a partial track).
    """

    junction: int
    lanelets: tuple[int, ...]
    turn: Turn
    heading_change_deg: float
    first_index: int
    last_index: int
    route_first: int
    route_last: int


@dataclass(frozen=True, eq=False)
class MatchResult:
    """Matched lanelet per point, the route and the derived task (arrays of length N).

    ``route`` is the deduplicated lanelet sequence with skipped short lanelets restored;
    ``outside_distance`` is the distance of each point from its matched polygon (0 inside).
    """

    lanelet_ids: np.ndarray
    route: tuple[int, ...]
    inside: np.ndarray
    outside_distance: np.ndarray
    offset: np.ndarray
    s: np.ndarray
    heading_error: np.ndarray
    passages: tuple[Passage, ...]
    task: Task
    log_score: float

    @property
    def fraction_inside(self) -> float:
        """Fraction of points inside the polygon of their matched lanelet."""
        return float(np.mean(self.inside))

    def fraction_within(self, tolerance_m: float) -> float:
        """Fraction of points at most ``tolerance_m`` outside their matched lanelet."""
        return float(np.mean(self.outside_distance <= tolerance_m))

    @property
    def mean_heading_error(self) -> float:
        """Mean absolute heading error [rad] against the matched centerline."""
        return float(np.mean(self.heading_error))

    def task_at(self, index: int) -> Task:
        """Task at the junction the vehicle is in, or enters next, at point ``index``."""
        for p in self.passages:
            if p.last_index >= index:
                return Task.from_turn(p.turn)
        return Task.STRAIGHT


def _validate(x, y, yaw, track_id: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    who = f"track {track_id}" if track_id else "track"
    arrays = []
    for name, values in (("x", x), ("y", y), ("yaw", yaw)):
        try:
            a = np.asarray(values, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise MatchError(f"{who}: field {name} is not numeric ({exc})") from exc
        bad = np.nonzero(~np.isfinite(a))[0]
        if len(bad):
            raise MatchError(f"{who}: field {name} is not finite at index {bad[0]} ({a[bad[0]]})")
        arrays.append(a)
    if not len(arrays[0]):
        raise MatchError(f"{who}: no points to match")
    if not len(arrays[0]) == len(arrays[1]) == len(arrays[2]):
        raise MatchError(f"{who}: x, y, yaw lengths differ "
                         f"({len(arrays[0])}, {len(arrays[1])}, {len(arrays[2])})")
    return arrays[0], arrays[1], arrays[2]


def _transition_matrix(imap: IntersectionMap, states: list[int], cfg: MatchConfig) -> np.ndarray:
    """log P(state j at t+1 | state i at t): stay, successor, lane change, else -inf."""
    index = {s: k for k, s in enumerate(states)}
    logt = np.full((len(states), len(states)), -np.inf)
    np.fill_diagonal(logt, 0.0)
    for i, s in enumerate(states):
        moves = [(nxt, -2.0 * cfg.successor_cost) for mid in _skippable(imap, s, cfg)
                 for nxt in imap.successors(mid)]
        moves += [(nxt, -cfg.lane_change_cost) for nxt in imap.neighbours(s)]
        moves += [(nxt, -cfg.successor_cost) for nxt in imap.successors(s)]
        for nxt, cost in moves:
            if nxt in index and nxt != s:
                logt[i, index[nxt]] = max(logt[i, index[nxt]], cost)
    return logt


def _skippable(imap: IntersectionMap, lanelet_id: int, cfg: MatchConfig) -> list[int]:
    """Successors of ``lanelet_id`` short enough to be crossed between two samples."""
    return [m for m in imap.successors(lanelet_id)
            if imap.lanelets[m].length <= cfg.max_skip_length_m]


def _route(imap: IntersectionMap, ids: np.ndarray, cfg: MatchConfig) -> tuple[int, ...]:
    """Deduplicated lanelet sequence, with the short lanelets skipped between samples."""
    route: list[int] = []
    for lid in ids.tolist():
        if route and lid == route[-1]:
            continue
        if route and lid not in imap.successors(route[-1]) + imap.neighbours(route[-1]):
            mids = [m for m in _skippable(imap, route[-1], cfg) if lid in imap.successors(m)]
            if mids:
                route.append(min(mids, key=lambda m: (imap.lanelets[m].length, m)))
        route.append(int(lid))
    return tuple(route)


def _outside_distance(imap: IntersectionMap, x: np.ndarray, y: np.ndarray, ids: np.ndarray,
                      inside: np.ndarray) -> np.ndarray:
    """Distance of each point from the polygon of its matched lanelet (0 when inside)."""
    out = np.zeros(len(ids))
    for lid in np.unique(ids[~inside]).tolist():
        sel = (ids == lid) & ~inside
        ring = imap.lanelets[lid].polygon
        ring = np.vstack([ring, ring[:1]])
        out[sel] = geo.PolylineSet([ring]).project(np.column_stack([x[sel], y[sel]])).dist[:, 0]
    return out


def _viterbi(emission: np.ndarray, logt: np.ndarray) -> tuple[np.ndarray, float]:
    """Most likely state sequence (indices) and its log-score; uniform initial distribution.

    delta_t(j) = max_i (delta_{t-1}(i) + logt(i, j)) + emission(t, j), the first maximising i
    kept as back-pointer.  The recursion over t is inherently sequential, so each step is a
    few whole-array operations written into preallocated arrays, with the transition matrix
    transposed so that the maximum over i runs along contiguous rows.
    """
    n, m = emission.shape
    back = np.zeros((n, m), dtype=np.intp)
    into = np.ascontiguousarray(logt.T)  # into[j, i] = logt[i, j]
    scores, best = np.empty((m, m)), np.empty(m)
    delta = emission[0].copy()
    add, maximum = np.add, np.maximum.reduce
    for t in range(1, n):
        add(into, delta, out=scores)
        scores.argmax(axis=1, out=back[t])
        maximum(scores, axis=1, out=best)
        add(best, emission[t], out=delta)
    path = np.empty(n, dtype=np.int64)
    path[-1] = int(np.argmax(delta))
    back_rows = back.tolist()
    for t in range(n - 1, 0, -1):
        path[t - 1] = back_rows[t][path[t]]
    return path, float(delta[path[-1]])


def route_passages(imap: IntersectionMap, route: Sequence[int],
                   lanelet_ids: np.ndarray) -> tuple[Passage, ...]:
    """Junction passages of a route: runs of consecutive route lanelets of the same junction.

    They come from the route, not from the points, so that a partial track (a live stream, or
    a prefix of a recorded one) with the whole route gives the same passages as the whole
    track: only the point indices of passages not reached yet differ (the track length).
    """
    ids = np.asarray(lanelet_ids, dtype=np.int64)
    runs: list[list] = []
    for k, lid in enumerate(route):
        junction = imap.junction_of(lid)
        if junction is None:
            continue
        if runs and runs[-1][0] == junction and runs[-1][3] == k - 1:
            runs[-1][1].append(int(lid))
            runs[-1][3] = k
        else:
            runs.append([junction, [int(lid)], k, k])
    out = []
    for junction, lids, k_first, k_last in runs:
        hits = np.nonzero(np.isin(ids, lids))[0]
        first, last = (int(hits[0]), int(hits[-1])) if len(hits) else (len(ids), len(ids))
        change = geo.wrap_angle(imap.lanelets[lids[-1]].end_heading
                                - imap.lanelets[lids[0]].start_heading)
        out.append(Passage(junction, tuple(lids), imap.turn_of_heading_change(float(change)),
                           round(math.degrees(float(change)), 6), first, last, k_first,
                           k_last))
    return tuple(out)


def task_of(passages: Sequence[Passage]) -> Task:
    """The task of a route: the turn of its first turning passage (else straight)."""
    turning = [p for p in passages if p.turn is not Turn.STRAIGHT]
    return Task.from_turn(turning[0].turn) if turning else Task.STRAIGHT


def intent_match(imap: IntersectionMap, route: Sequence[int], lanelet_ids, s) -> MatchResult:
    """The ``MatchResult`` of a (partial) track whose matching is known (dataset-derived intent
    published with the states, DESIGN.md 4): per-point lanelets and arc lengths, whole route.

    The fit figures (inside, offsets, heading errors, score) are not part of an intent and are
    NaN/False; the scene needs only the route, lanelets, arc lengths and passages.
    """
    ids = np.asarray(lanelet_ids, dtype=np.int64)
    route = tuple(int(r) for r in route)
    passages = route_passages(imap, route, ids)
    nan = np.full(len(ids), np.nan)
    return MatchResult(lanelet_ids=ids, route=route, inside=np.zeros(len(ids), dtype=bool),
                       outside_distance=nan, offset=nan, s=np.asarray(s, dtype=float),
                       heading_error=nan, passages=passages, task=task_of(passages),
                       log_score=math.nan)


def match_track(imap: IntersectionMap, x, y, yaw, config: MatchConfig | None = None,
                track_id: str = "", source: str = "") -> MatchResult:
    """Match a whole track (arrays x, y, yaw in the map frame) to a lanelet route.

    ``source`` (the track's file, if known) only makes errors name where the track came from.
    """
    cfg = config or MatchConfig()
    x, y, yaw = _validate(x, y, yaw, track_id)
    boxed = imap.near(x, y, cfg.candidate_radius_m)  # cheap bounding-box prefilter
    if len(boxed):
        proj = imap.project(x, y, boxed)
        inside_boxed = imap.contains(x, y, boxed)
        keep = ((proj.dist <= cfg.candidate_radius_m) | inside_boxed).any(axis=0)
    if not len(boxed) or not keep.any():
        raise MatchError(_far_from_map(imap, x, y, cfg, track_id, source))
    states = imap.ids[boxed[keep]].tolist()
    dist, heading, inside = proj.dist[:, keep], proj.heading[:, keep], inside_boxed[:, keep]
    emission = (-0.5 * (dist / cfg.sigma_offset_m) ** 2
                + cfg.heading_kappa * (np.cos(yaw[:, None] - heading) - 1.0)
                - cfg.outside_penalty * ~inside)
    path, score = _viterbi(emission, _transition_matrix(imap, states, cfg))
    rows = np.arange(len(x))
    ids = np.asarray(states, dtype=np.int64)[path]
    route = _route(imap, ids, cfg)
    passages = route_passages(imap, route, ids)
    col = np.nonzero(keep)[0][path]
    matched_inside = inside[rows, path]
    return MatchResult(
        lanelet_ids=ids, route=route, inside=matched_inside,
        outside_distance=_outside_distance(imap, x, y, ids, matched_inside),
        offset=proj.offset[rows, col], s=proj.s[rows, col],
        heading_error=np.abs(geo.wrap_angle(yaw - heading[rows, path])),
        passages=passages, task=task_of(passages), log_score=score)


def audit_route(imap: IntersectionMap, lanelet_ids) -> list[tuple[int, int, int]]:
    """Illegal moves ``(index, from, to)`` in a lanelet sequence (a route or per-point ids).

    Independent of the matcher's transition matrix: each change of lanelet is checked with
    Lanelet2's own ``RoutingGraph.routingRelation`` (:meth:`IntersectionMap.relation`) against
    :data:`LEGAL_RELATIONS`.  Audit ``MatchResult.route`` (per-point ids may jump over a
    skipped short lanelet, which the route restores).
    """
    ids = [int(v) for v in np.ravel(lanelet_ids)]
    bad = []
    for k in range(1, len(ids)):
        if ids[k] != ids[k - 1] and imap.relation(ids[k - 1], ids[k]) not in LEGAL_RELATIONS:
            bad.append((k, ids[k - 1], ids[k]))
    return bad


def _far_from_map(imap: IntersectionMap, x, y, cfg: MatchConfig, track_id: str,
                  source: str) -> str:
    """The message for a track nowhere near the map: both files and the first position, since
    the usual cause is a wrong map or tracks in another frame (issue 13)."""
    origin = getattr(getattr(imap, "config", None), "origin", None)
    frame = f" (projection origin {tuple(origin)})" if origin is not None else ""
    return (f"track {track_id or '?'}{f' of {source}' if source else ''}: no lanelet within "
            f"{cfg.candidate_radius_m} m of any of its {len(x)} points (first at x={x[0]:.2f}, "
            f"y={y[0]:.2f}) in map {imap.path}{frame}; is this the recording's map, and are "
            f"the tracks in its frame? [no-lanelet-near]")


def _as_items(tracks) -> list[tuple[str, object]]:
    if isinstance(tracks, Mapping):
        return [(str(k), v) for k, v in tracks.items()]
    return [(str(getattr(t, "agent_id", k)), t) for k, t in enumerate(tracks)]


def map_fit_report(imap: IntersectionMap, tracks: Mapping[str, object] | Iterable[object],
                   config: MatchConfig | None = None,
                   matches: Mapping[str, MatchResult] | None = None) -> dict:
    """How well vehicle tracks fit the map: inside fractions, heading agreement, legality, tasks.

    ``tracks`` maps ids to objects with ``x``, ``y``, ``yaw`` arrays and optionally ``width``
    (e.g. ``replay`` vehicle Tracks), or is an iterable of such objects (ids from
    ``agent_id``).  ``fraction_inside`` is strict (centre in the matched polygon);
    ``fraction_footprint_overlap`` counts a point when the centre is within half the vehicle
    width of it.  ``illegal_route_transitions`` audits every route with :func:`audit_route`.
    ``matches``: the tracks' :func:`match_track` results under ``config`` where the caller
    already has them (a game builder matched every track), so they are not matched twice.
    """
    cfg = config or MatchConfig()
    items = _as_items(tracks)
    if not items:
        raise MatchError("map_fit_report: no tracks given")
    inside, overlap, errors, illegal = [], [], [], 0
    tasks = {t.value: 0 for t in Task}
    per_track = []
    for track_id, track in items:
        result = (matches or {}).get(track_id)
        if result is None:
            result = match_track(imap, track.x, track.y, track.yaw, cfg, track_id=track_id,
                                 source=getattr(track, "source_file", ""))
        half_width = float(getattr(track, "width", 2 * cfg.default_half_width_m)) / 2
        inside.append(result.inside)
        overlap.append(result.outside_distance <= half_width)
        errors.append(result.heading_error)
        illegal += len(audit_route(imap, result.route))
        tasks[result.task.value] += 1
        per_track.append((round(result.fraction_inside, 6), track_id))
    inside_all, err_all = np.concatenate(inside), np.concatenate(errors)
    return {
        "map": str(imap.path),
        "tracks": len(items),
        "points": int(len(inside_all)),
        "fraction_inside": round(float(np.mean(inside_all)), 6),
        "fraction_footprint_overlap": round(float(np.mean(np.concatenate(overlap))), 6),
        "mean_heading_error_deg": round(math.degrees(float(np.mean(err_all))), 4),
        "heading_agreement": round(float(np.mean(
            err_all <= math.radians(cfg.heading_agreement_deg))), 6),
        "heading_agreement_deg": cfg.heading_agreement_deg,
        "illegal_route_transitions": illegal,
        "tasks": tasks,
        "worst_tracks": [{"track": t, "fraction_inside": f} for f, t in sorted(per_track)[:5]],
    }
