"""The intersection map: Lanelet2 lanelets, routing, conflicts, crosswalks and traffic rules.

:class:`IntersectionMap` wraps a Lanelet2 map (``lanelet2`` 1.2.3 wheel) and precomputes what
the game builder needs (DESIGN.md 4; paper, section "Relevant agents and available actions":
"we identify the conflict points on the map with respect to all the lanes in the intersection
that cross each other"):

* lanelets as numpy arrays (centerline, bounds, polygon, length) with a vectorised
  point -> lanelet lookup and centerline projection;
* the routing graph (successors, predecessors, lane-change neighbours).  The wheel ships only
  the German (``de``) traffic-rule location, so the graph is built with
  ``traffic_rules.create(Locations.Germany, Participants.Vehicle)`` whatever the map's
  ``region`` tag says; only which lanelets are passable and where lane changes are allowed
  matter here, and those come from the map's own line types;
* conflict pairs from ``RoutingGraph.conflicting`` classified as crossing / merging / rear-end
  (:func:`classify_conflict`) with their conflict points;
* junction vs approach lanelets and the turn direction of every lanelet;
* crosswalks (INTERACTION ``pedestrian_marking`` line pairs, or standard ``crosswalk`` lanelets)
  and the lanelets crossing them;
* stop lines and regulatory elements: all-way stops, right of way (who yields to whom), traffic
  lights (relation ``type=regulatory_element, subtype=traffic_light, refers=<light line>,
  ref_line=<stop line>``).

INTERACTION maps are in lat/lon; projecting with ``UtmProjector(Origin(0, 0))`` (the default
``MapConfig.origin``) gives the same x, y as the tracks.

The map layer is split by concern: ``map_types`` (:class:`MapConfig` and the frozen records),
``map_loading`` (checks, repairs, lanelet2 errors as :class:`MapError`), ``conflicts``
(:func:`classify_conflict`), ``crosswalks`` (:func:`pair_markings`); this module builds the
:class:`IntersectionMap` from them.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import numpy as np
from matplotlib.path import Path as MplPath

from lanelet2 import core as llcore
from lanelet2 import geometry as llgeo
from lanelet2 import routing as llrouting
from lanelet2 import traffic_rules as llrules

from . import geometry as geo
from .conflicts import PairTopology, classify_conflict, heading_at, reach
from .crosswalks import pair_markings
from .map_loading import line_of_id, load_lanelet_map
from .map_types import (AllWayStopInfo, Conflict, ConflictKind, Crosswalk, LaneletInfo,
                        MapConfig, RightOfWayInfo, StopLine, TrafficLightInfo, angle_between)
from .osm_check import MapError
from .osm_repair import AreaRepair, BorderRepair
from .tasks import Turn

#: The names callers import from here; they are defined in the sibling modules (map_types,
#: conflicts, crosswalks) and re-exported in this one place.
__all__ = [
    "MapConfig", "MapError", "ConflictKind", "Conflict", "LaneletInfo", "Crosswalk", "StopLine",
    "AllWayStopInfo", "RightOfWayInfo", "TrafficLightInfo", "IntersectionMap",
    "classify_conflict", "pair_markings", "TRAFFIC_RULES_LOCATION",
]

#: The only traffic-rule location compiled into the lanelet2 wheel (see module docstring).
TRAFFIC_RULES_LOCATION = "de"


def _attr(obj, key: str, default: str = "") -> str:
    attrs = obj.attributes
    return str(attrs[key]) if key in attrs else default


def _xy(line) -> np.ndarray:
    return np.array([[p.x, p.y] for p in line], dtype=float).reshape(-1, 2)


def _members(obj, name: str) -> list:
    """A list-valued member that the wheel exposes as a method on some types, a property on
    others (``TrafficLight.trafficLights`` is a property although the stub says method)."""
    value = getattr(obj, name)
    return list(value() if callable(value) else value)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


class IntersectionMap:
    """A loaded Lanelet2 intersection map with everything precomputed (see module docstring).

    Build it with :meth:`load`.  Lanelet ids are the map's ids; ``ids`` is their sorted array
    and the column order of every vectorised lookup (:meth:`contains`, :meth:`project`).
    """

    def __init__(self, path: Path, lanelet_map, projector, config: MapConfig,
                 repairs: tuple[BorderRepair | AreaRepair, ...] = ()):
        self.path = Path(path)
        #: repairs made on load (osm_repair: borders joined, areas dropped); map-info --repairs
        self.repairs = tuple(repairs)
        self.config = config
        self.lanelet_map = lanelet_map
        self.projector = projector
        self.traffic_rules = llrules.create(llrules.Locations.Germany,
                                            llrules.Participants.Vehicle)
        self.graph = llrouting.RoutingGraph(lanelet_map, self.traffic_rules)
        self._build_lanelets()
        self._build_topology()
        self._build_conflicts()
        self._build_junctions()
        self._build_rules()
        self._build_crosswalks()

    @classmethod
    def load(cls, path: str | Path, config: MapConfig | None = None) -> "IntersectionMap":
        """Load an OSM Lanelet2 map; a :class:`MapError` names the file on any problem."""
        config = config or MapConfig()
        path = Path(path)
        lanelet_map, projector, repairs = load_lanelet_map(path, config)
        return cls(path, lanelet_map, projector, config, repairs)

    # ---------------------------------------------------------------------------- lanelets
    def _build_lanelets(self) -> None:
        infos: dict[int, LaneletInfo] = {}
        self._ll: dict[int, object] = {}
        cfg = self.config
        for ll in self.lanelet_map.laneletLayer:
            if not self.traffic_rules.canPass(ll):
                continue
            centerline = geo.dedupe(_xy(ll.centerline))
            if len(centerline) < 2:
                raise MapError(self.path, "lanelet has a degenerate centerline",
                               line=line_of_id(self.path, str(ll.id)), field=f"lanelet {ll.id}")
            polygon = geo.dedupe(_xy(ll.polygon2d()))
            h0, h1 = geo.end_headings(centerline, cfg.heading_window_m)
            infos[ll.id] = LaneletInfo(
                id=ll.id, centerline=_readonly(centerline), left=_readonly(_xy(ll.leftBound)),
                right=_readonly(_xy(ll.rightBound)), polygon=_readonly(polygon),
                length=float(geo.cumulative_length(centerline)[-1]), start_heading=h0,
                end_heading=h1)
            self._ll[ll.id] = ll
        if not infos:
            raise MapError(self.path, "the map has no lanelet passable by vehicles",
                           field="laneletLayer")
        self.ids = np.array(sorted(infos), dtype=np.int64)
        self.ids.flags.writeable = False
        self.lanelets: Mapping[int, LaneletInfo] = MappingProxyType(
            {i: infos[i] for i in self.ids.tolist()})
        self.column = MappingProxyType({i: k for k, i in enumerate(self.ids.tolist())})
        self._polygons = geo.PolygonSet([infos[i].polygon for i in self.ids.tolist()])
        self._centerlines = geo.PolylineSet([infos[i].centerline for i in self.ids.tolist()])

    def _ids_of(self, lanelets) -> tuple[int, ...]:
        return tuple(sorted({x.id for x in lanelets if x is not None and x.id in self._ll}))

    def _build_topology(self) -> None:
        g = self.graph
        succ, pred, left, right = {}, {}, {}, {}
        for i, ll in self._ll.items():
            succ[i] = self._ids_of(g.following(ll))
            pred[i] = self._ids_of(g.previous(ll))
            left[i] = self._ids_of([g.left(ll), g.adjacentLeft(ll)])
            right[i] = self._ids_of([g.right(ll), g.adjacentRight(ll)])
        self._succ, self._pred = succ, pred
        self._left, self._right = left, right

    def successors(self, lanelet_id: int) -> tuple[int, ...]:
        """Lanelets directly following ``lanelet_id`` (routing graph)."""
        return self._succ[self._check(lanelet_id)]

    def predecessors(self, lanelet_id: int) -> tuple[int, ...]:
        """Lanelets directly preceding ``lanelet_id``."""
        return self._pred[self._check(lanelet_id)]

    def left_neighbours(self, lanelet_id: int) -> tuple[int, ...]:
        """The lanelet directly left, routable (lane change allowed) or only adjacent."""
        return self._left[self._check(lanelet_id)]

    def right_neighbours(self, lanelet_id: int) -> tuple[int, ...]:
        """The lanelet directly right, routable or only adjacent."""
        return self._right[self._check(lanelet_id)]

    def neighbours(self, lanelet_id: int) -> tuple[int, ...]:
        """Left and right lane-change neighbours."""
        return tuple(sorted(set(self.left_neighbours(lanelet_id))
                            | set(self.right_neighbours(lanelet_id))))

    def relation(self, from_id: int, to_id: int) -> str | None:
        """Lanelet2's routing relation from one lanelet to another, straight from the graph.

        One of ``"successor"``, ``"left"``, ``"right"``, ``"adjacent_left"``,
        ``"adjacent_right"``, ``"conflicting"`` or None (independent of this class' caches;
        map matching uses it to audit routes).
        """
        rel = self.graph.routingRelation(self._ll[self._check(from_id)],
                                         self._ll[self._check(to_id)], True)
        if rel is None:
            return None
        return re.sub(r"(?<!^)(?=[A-Z])", "_", str(rel.name)).lower()

    def _check(self, lanelet_id: int) -> int:
        lanelet_id = int(lanelet_id)
        if lanelet_id not in self._ll:
            raise KeyError(f"{self.path}: no vehicle lanelet with id {lanelet_id}")
        return lanelet_id

    # ---------------------------------------------------------------------------- lookups
    def contains(self, x, y, columns=None) -> np.ndarray:
        """Boolean matrix (N points, M lanelets in ``ids`` order): point inside the polygon;
        with ``columns``, only the lanelets at those column indices (in that order)."""
        return self._polygons.contains(np.column_stack([np.ravel(x), np.ravel(y)]), columns)

    def lanelets_at(self, x: float, y: float) -> tuple[int, ...]:
        """Ids of the lanelets whose polygon contains the point (x, y)."""
        return tuple(self.ids[self.contains([x], [y])[0]].tolist())

    def project(self, x, y, columns=None) -> geo.Projection:
        """Project points onto centerlines: every lanelet (columns in ``ids`` order), or only
        the lanelets at the given column indices (columns in that order)."""
        pts = np.column_stack([np.ravel(x), np.ravel(y)])
        if columns is None:
            return self._centerlines.project(pts)
        return self._centerlines.subset(columns).project(pts)

    def near(self, x, y, radius: float) -> np.ndarray:
        """Column indices of lanelets whose bounding box comes within ``radius`` of a point."""
        pts = np.column_stack([np.ravel(x), np.ravel(y)])
        return np.nonzero(self._polygons.near_any(pts, radius))[0]

    # -------------------------------------------------------------------------- conflicts
    def _topology_of(self, a: int, b: int) -> PairTopology:
        hops, cfg = self.config.topology_hops, self.config
        down_a = reach(a, self._succ.__getitem__, hops)
        down_b = reach(b, self._succ.__getitem__, hops)
        up_a = reach(a, self._pred.__getitem__, hops)
        up_b = reach(b, self._pred.__getitem__, hops)
        ca, cb = self.lanelets[a].centerline, self.lanelets[b].centerline
        merge = None
        if np.linalg.norm(ca[-1] - cb[-1]) <= cfg.endpoint_tol_m:
            merge = tuple(((ca[-1] + cb[-1]) / 2).tolist())
        else:
            common = sorted((down_a[k] + down_b[k], k) for k in set(down_a) & set(down_b))
            if common:
                merge = tuple(self.lanelets[common[0][1]].centerline[0].tolist())
        diverge = (np.linalg.norm(ca[0] - cb[0]) <= cfg.endpoint_tol_m
                   or bool(set(up_a) & set(up_b)))
        return PairTopology(successor=b in down_a or a in down_b,
                            neighbours=b in self._left[a] + self._right[a],
                            merge_point=merge, diverge=diverge)

    def _build_conflicts(self) -> None:
        cfg = self.config
        pairs = sorted({(min(i, c.id), max(i, c.id)) for i, ll in self._ll.items()
                        for c in self.graph.conflicting(ll)
                        if isinstance(c, llcore.ConstLanelet) and c.id in self._ll and c.id != i})
        kept, dropped = [], {"diverging": 0, "sliver": 0}
        for a, b in pairs:
            la, lb = self.lanelets[a], self.lanelets[b]
            area, centroid = geo.overlap_area(la.polygon, lb.polygon, cfg.overlap_cell_m)
            if area < cfg.min_overlap_area_m2:
                dropped["sliver"] += 1
                continue
            hits = llgeo.intersectCenterlines2d(self._ll[a], self._ll[b])
            points = np.array([[p.x, p.y] for p in hits]).reshape(-1, 2)
            kind, point = classify_conflict(la.centerline, lb.centerline, points,
                                            self._topology_of(a, b), centroid, cfg)
            if kind is None:
                dropped["diverging"] += 1
                continue
            kept.append(self._make_conflict(a, b, kind, np.asarray(point, float), area))
        self.conflicts: tuple[Conflict, ...] = tuple(kept)
        self.dropped_conflicts = MappingProxyType(dropped)
        by_lanelet: dict[int, list[Conflict]] = {i: [] for i in self._ll}
        for c in kept:
            by_lanelet[c.a].append(c)
            by_lanelet[c.b].append(c)
        self._conflicts_of = {i: tuple(v) for i, v in by_lanelet.items()}

    def _make_conflict(self, a: int, b: int, kind: ConflictKind, point: np.ndarray,
                       area: float) -> Conflict:
        ha, _, sa = heading_at(self.lanelets[a].centerline, point)
        hb, _, sb = heading_at(self.lanelets[b].centerline, point)
        return Conflict(a=a, b=b, kind=kind, point=(float(point[0]), float(point[1])),
                        s_a=sa, s_b=sb, angle_deg=angle_between(ha, hb),
                        overlap_area_m2=round(area, 6))

    def conflicts_of(self, lanelet_id: int) -> tuple[Conflict, ...]:
        """Kept conflicts involving ``lanelet_id``."""
        return self._conflicts_of[self._check(lanelet_id)]

    def conflicting(self, lanelet_id: int) -> tuple[int, ...]:
        """Ids of the lanelets in a kept conflict with ``lanelet_id``."""
        return tuple(sorted(c.other(lanelet_id) for c in self.conflicts_of(lanelet_id)))

    # -------------------------------------------------------------------------- junctions
    def _build_junctions(self) -> None:
        """Junction lanelets, their clusters (one per intersection) and approach lanelets.

        A lanelet is inside a junction when it is in a kept crossing or merging conflict, or
        starts at a fork (its predecessor has several successors), or ends at a merge (its
        successor has several predecessors).  Rear-end pairs (the same lane drawn twice) do not
        make a junction.  Clusters are the connected components of junction lanelets linked by
        conflicts, forks, merges or succession.  Approach lanelets are the non-junction
        lanelets leading into a junction lanelet.
        """
        junction = {i for c in self.conflicts if c.kind is not ConflictKind.REAR_END
                    for i in (c.a, c.b)}
        for i in self._ll:
            if len(self._succ[i]) > 1:
                junction |= set(self._succ[i])
            if len(self._pred[i]) > 1:
                junction |= set(self._pred[i])
        parent = {i: i for i in junction}

        def find(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        def union(i: int, j: int) -> None:
            if i in parent and j in parent:
                ri, rj = find(i), find(j)
                parent[max(ri, rj)] = min(ri, rj)

        for c in self.conflicts:
            if c.kind is not ConflictKind.REAR_END:
                union(c.a, c.b)
        for i in self._ll:
            for group in (self._succ[i], self._pred[i]):
                for j in group:
                    union(group[0], j)
                    union(i, j)
        clusters: dict[int, set[int]] = {}
        for i in sorted(junction):
            clusters.setdefault(find(i), set()).add(i)
        self.junctions: tuple[frozenset[int], ...] = tuple(
            frozenset(v) for _, v in sorted(clusters.items()))
        self._junction_of = {i: k for k, members in enumerate(self.junctions) for i in members}
        self.junction_lanelets = frozenset(junction)
        self.approach_lanelets = frozenset(
            i for i in self._ll if i not in junction and any(s in junction for s in self._succ[i]))

    def junction_of(self, lanelet_id: int) -> int | None:
        """Index into ``junctions`` of the junction containing the lanelet, or None."""
        return self._junction_of.get(self._check(lanelet_id))

    def turn(self, lanelet_id: int) -> Turn:
        """Left / right / straight from the heading change (``turn_threshold_deg``)."""
        return self.turn_of_heading_change(self.lanelets[self._check(lanelet_id)].heading_change)

    def turn_of_heading_change(self, change_rad: float) -> Turn:
        """Classify a signed heading change [rad] (positive = left) into a :class:`Turn`."""
        thr = math.radians(self.config.turn_threshold_deg)
        return Turn.LEFT if change_rad > thr else Turn.RIGHT if change_rad < -thr else Turn.STRAIGHT

    # --------------------------------------------------------------------- rules and signs
    def _build_rules(self) -> None:
        kinds: dict[str, int] = {}
        aws, row, lights = [], [], []
        stop_refs: dict[int, set[int]] = {}
        for reg in self.lanelet_map.regulatoryElementLayer:
            kind = _attr(reg, "subtype", "unknown")
            kinds[kind] = kinds.get(kind, 0) + 1
            if isinstance(reg, llcore.AllWayStop):
                lls, lines = _members(reg, "lanelets"), _members(reg, "stopLines")
                stops = [lines[k].id if k < len(lines) and lines[k] is not None else None
                         for k in range(len(lls))]
                aws.append(AllWayStopInfo(reg.id, tuple(l.id for l in lls), tuple(stops)))
                for l, s in zip(lls, stops):
                    if s is not None:
                        stop_refs.setdefault(s, set()).add(l.id)
            elif isinstance(reg, llcore.RightOfWay):
                stop = reg.stopLine.id if reg.stopLine is not None else None
                info = RightOfWayInfo(reg.id, self._ids_of(_members(reg, "rightOfWayLanelets")),
                                      self._ids_of(_members(reg, "yieldLanelets")), stop)
                row.append(info)
                if stop is not None:
                    stop_refs.setdefault(stop, set()).update(info.yielding)
            elif isinstance(reg, llcore.TrafficLight):
                lights.append(self._traffic_light(reg, stop_refs))
        self.regulatory_element_counts = MappingProxyType(dict(sorted(kinds.items())))
        self.all_way_stops = tuple(sorted(aws, key=lambda r: r.id))
        self.right_of_way = tuple(sorted(row, key=lambda r: r.id))
        self.traffic_lights = tuple(sorted(lights, key=lambda r: r.id))
        yields: dict[int, set[int]] = {}
        for r in self.right_of_way:
            for y in r.yielding:
                yields.setdefault(y, set()).update(r.right_of_way)
        self._yield_to = {k: tuple(sorted(v)) for k, v in yields.items()}
        self._build_stop_lines(stop_refs)

    def _traffic_light(self, reg, stop_refs: dict[int, set[int]]) -> TrafficLightInfo:
        stop = reg.stopLine.id if reg.stopLine is not None else None
        controlled = tuple(sorted(i for i, ll in self._ll.items()
                                  if any(r.id == reg.id for r in ll.regulatoryElements)))
        if stop is not None:
            stop_refs.setdefault(stop, set()).update(controlled)
        return TrafficLightInfo(reg.id, tuple(sorted(l.id for l in _members(reg, "trafficLights"))),
                                stop, controlled)

    def _build_stop_lines(self, stop_refs: dict[int, set[int]]) -> None:
        cfg = self.config
        lines = [ls for ls in self.lanelet_map.lineStringLayer if _attr(ls, "type") == "stop_line"]
        ends = np.array([self.lanelets[i].centerline[-1] for i in self.ids.tolist()])
        result = []
        for ls in sorted(lines, key=lambda l: l.id):
            pts = geo.dedupe(_xy(ls))
            ended = set(stop_refs.get(ls.id, set())) & set(self._ll)
            if len(pts) >= 2:
                proj = geo.PolylineSet([pts]).project(ends)
                length = geo.cumulative_length(pts)[-1]
                interior = (proj.s[:, 0] > 1e-6) & (proj.s[:, 0] < length - 1e-6)
                for k in np.nonzero((proj.dist[:, 0] <= cfg.stop_line_tol_m) & interior)[0]:
                    lid = int(self.ids[k])
                    angle = angle_between(self.lanelets[lid].end_heading,
                                           float(proj.heading[k, 0]))
                    if min(angle, 180.0 - angle) >= 45.0:
                        ended.add(lid)
            result.append(StopLine(ls.id, _readonly(pts), tuple(sorted(ended))))
        self.stop_lines: tuple[StopLine, ...] = tuple(result)
        self._stop_line_of = {l: s for s in result for l in s.lanelets}

    def stop_line_of(self, lanelet_id: int) -> StopLine | None:
        """The stop line at the end of ``lanelet_id``, if any."""
        return self._stop_line_of.get(self._check(lanelet_id))

    def yields_to(self, lanelet_id: int) -> tuple[int, ...]:
        """Lanelets that have right of way over ``lanelet_id`` (RightOfWay elements)."""
        return self._yield_to.get(self._check(lanelet_id), ())

    def all_way_stop_of(self, lanelet_id: int) -> AllWayStopInfo | None:
        """The all-way stop ``lanelet_id`` takes part in, if any."""
        lanelet_id = self._check(lanelet_id)
        return next((a for a in self.all_way_stops if lanelet_id in a.lanelets), None)

    def traffic_light_of(self, lanelet_id: int) -> TrafficLightInfo | None:
        """The traffic light controlling ``lanelet_id``, if any."""
        lanelet_id = self._check(lanelet_id)
        return next((t for t in self.traffic_lights if lanelet_id in t.lanelets), None)

    # ------------------------------------------------------------------------- crosswalks
    def _build_crosswalks(self) -> None:
        cfg = self.config
        markings = [(ls.id, geo.dedupe(_xy(ls))) for ls in self.lanelet_map.lineStringLayer
                    if _attr(ls, "type") == "pedestrian_marking"]
        markings = [(i, p) for i, p in markings if len(p) >= 2]
        polygons, self.unpaired_markings = pair_markings(markings, cfg)
        entries = [(min(ids), ids, poly) for ids, poly in polygons]
        for ll in self.lanelet_map.laneletLayer:
            if _attr(ll, "subtype") == "crosswalk":
                ring = geo.dedupe(_xy(ll.polygon2d()))
                ring = ring if geo.signed_area(ring) > 0 else ring[::-1]
                entries.append((ll.id, (ll.leftBound.id, ll.rightBound.id), ring))
        samples = [(i, geo.resample(self.lanelets[i].centerline, cfg.crosswalk_sample_m))
                   for i in self.ids.tolist()]
        crosswalks = []
        for cid, ids, ring in sorted(entries, key=lambda e: e[0]):
            path = MplPath(ring)
            spans = {}
            for lid, pts in samples:
                inside = path.contains_points(pts)
                if inside.any():
                    s = geo.cumulative_length(pts)[inside]
                    spans[lid] = (float(s.min()), float(s.max()))
            crosswalks.append(Crosswalk(cid, tuple(ids), _readonly(ring),
                                        MappingProxyType(spans)))
        self.crosswalks: tuple[Crosswalk, ...] = tuple(crosswalks)

    def crosswalks_of(self, lanelet_id: int) -> tuple[Crosswalk, ...]:
        """Crosswalks that ``lanelet_id`` crosses."""
        lanelet_id = self._check(lanelet_id)
        return tuple(c for c in self.crosswalks if lanelet_id in c.crossings)

    # ---------------------------------------------------------------------------- summary
    def summary(self) -> dict:
        """Counts for ``hiergame map-info``: lanelets, junctions, conflicts, crosswalks, rules."""
        turns = {t.value: 0 for t in Turn}
        for i in self.junction_lanelets:
            turns[self.turn(i).value] += 1
        kinds = {k.value: 0 for k in ConflictKind}
        for c in self.conflicts:
            kinds[c.kind.value] += 1
        return {
            "map": str(self.path),
            "traffic_rules": f"{TRAFFIC_RULES_LOCATION} (vehicle); the only location in the "
                             "lanelet2 wheel",
            "lanelets": len(self.ids),
            "total_length_m": round(sum(l.length for l in self.lanelets.values()), 1),
            "junctions": len(self.junctions),
            "junction_lanelets": {"total": len(self.junction_lanelets), **turns},
            "approach_lanelets": len(self.approach_lanelets),
            "conflicts": {"total": len(self.conflicts), **kinds},
            "conflicts_dropped": dict(self.dropped_conflicts),
            "crosswalks": len(self.crosswalks),
            "unpaired_pedestrian_markings": len(self.unpaired_markings),
            "stop_lines": len(self.stop_lines),
            "regulatory_elements": dict(self.regulatory_element_counts),
            "repairs": len(self.repairs),
        }
