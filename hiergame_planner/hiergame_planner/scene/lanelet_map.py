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
"""
from __future__ import annotations

import enum
import math
import re
import tempfile
import warnings
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Callable, Iterable, Mapping

import numpy as np
from matplotlib.path import Path as MplPath

from lanelet2 import core as llcore
from lanelet2 import geometry as llgeo
from lanelet2 import io as llio
from lanelet2 import projection as llproj
from lanelet2 import routing as llrouting
from lanelet2 import traffic_rules as llrules

from ..spec import CollisionType
from . import geometry as geo
from .osm_check import MapError, read_osm
from .osm_repair import AreaRepair, BorderRepair, MapRepairWarning, apply_repairs, plan_repairs
from .tasks import Turn

__all__ = [
    "MapConfig", "MapError", "ConflictKind", "Conflict", "LaneletInfo", "Crosswalk", "StopLine",
    "AllWayStopInfo", "RightOfWayInfo", "TrafficLightInfo", "IntersectionMap",
    "classify_conflict", "pair_markings", "TRAFFIC_RULES_LOCATION",
]

#: The only traffic-rule location compiled into the lanelet2 wheel (see module docstring).
TRAFFIC_RULES_LOCATION = "de"


@dataclass(frozen=True)
class MapConfig:
    """Every threshold of the map layer, with its documented default.

    origin: (lat, lon) of the ``UtmProjector`` origin; INTERACTION uses (0, 0).
    endpoint_tol_m: two centerline end points closer than this are "shared" (a shared start
        or a shared end of a conflict pair).
    min_overlap_area_m2: conflicting pairs whose polygons overlap less than this are slivers
        of digitisation and are dropped (DESIGN.md 4: 1 m^2).
    overlap_cell_m: raster cell for the overlap area (geometry.overlap_area).
    min_crossing_angle_deg: a centerline intersection is a crossing only if the centerlines meet
        at least at this angle; shallower intersections are weaving of lanes that run side by
        side (diverging / merging), not an angle conflict.
    endpoint_zone_m: centerline intersections within this distance of a shared start, shared
        end or merge point belong to that shared point and are not crossings.
    topology_hops: how many successor (predecessor) steps are searched when deciding whether a
        pair converges into (diverges from) a common lanelet or is in the same lane.
    same_lane_offset_m: a pair without topological relation whose centerlines run parallel and
        this close at the overlap is the same lane drawn twice: rear-end.
    turn_threshold_deg: a lanelet turns left (right) when its heading changes by more than this
        counter-clockwise (clockwise) between its first and last ``heading_window_m``.  Straight
        lanelets bend by a few degrees; turning lanelets of INTERACTION maps may cover only part
        of the turn (46 degrees for one right turn on EP0), so the default sits between.
    heading_window_m: chord length for the start / end heading of a centerline.
    marking_join_tol_m, marking_join_max_angle_deg: pedestrian_marking pieces whose end points
        are this close and whose chords differ by at most this angle are joined into one line
        before pairing (INTERACTION splits some markings, with short hooks at the kerb).
    crosswalk_max_angle_deg, crosswalk_min_gap_m, crosswalk_max_gap_m, crosswalk_min_overlap:
        the pairing rule of :func:`pair_markings`.
    stop_line_tol_m: a stop line ends a lanelet when the lanelet's centerline end point is at
        most this far from the line, projects onto the line's interior (not past its ends) and
        the lane meets the line at 45 degrees or more.
    crosswalk_sample_m: centerline sampling step to find where a lanelet crosses a crosswalk.
    """

    origin: tuple[float, float] = (0.0, 0.0)
    endpoint_tol_m: float = 0.5
    min_overlap_area_m2: float = 1.0
    overlap_cell_m: float = 0.1
    min_crossing_angle_deg: float = 20.0
    endpoint_zone_m: float = 4.0
    topology_hops: int = 3
    same_lane_offset_m: float = 1.0
    turn_threshold_deg: float = 30.0
    heading_window_m: float = 2.0
    marking_join_tol_m: float = 0.5
    marking_join_max_angle_deg: float = 60.0
    crosswalk_max_angle_deg: float = 20.0
    crosswalk_min_gap_m: float = 1.5
    crosswalk_max_gap_m: float = 10.0
    crosswalk_min_overlap: float = 0.5
    stop_line_tol_m: float = 2.0
    crosswalk_sample_m: float = 0.25

    def __post_init__(self) -> None:
        positive = ("endpoint_tol_m", "overlap_cell_m", "endpoint_zone_m", "same_lane_offset_m",
                    "heading_window_m", "marking_join_tol_m", "crosswalk_max_gap_m",
                    "stop_line_tol_m", "crosswalk_sample_m")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"MapConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.min_overlap_area_m2 < 0 or self.topology_hops < 1:
            raise ValueError("MapConfig: min_overlap_area_m2 >= 0 and topology_hops >= 1 required")
        if not 0 < self.crosswalk_min_overlap <= 1:
            raise ValueError("MapConfig.crosswalk_min_overlap must be in (0, 1]")
        if not 0 < self.min_crossing_angle_deg < 90 or not 0 < self.turn_threshold_deg < 180:
            raise ValueError("MapConfig: angle thresholds out of range")


class ConflictKind(enum.Enum):
    """Class of a conflicting lanelet pair (DESIGN.md 4)."""

    CROSSING = "crossing"
    MERGING = "merging"
    REAR_END = "rear-end"

    @property
    def collision_type(self) -> CollisionType:
        """The collision type fixing the safe gap of u_v_inh: angle / side / rear-end."""
        return {ConflictKind.CROSSING: CollisionType.ANGLE,
                ConflictKind.MERGING: CollisionType.SIDE,
                ConflictKind.REAR_END: CollisionType.REAR_END}[self]


@dataclass(frozen=True)
class Conflict:
    """A kept conflicting pair ``a < b`` with its conflict point.

    ``s_a`` / ``s_b`` are the arc lengths of the conflict point projected on each centerline;
    ``angle_deg`` is the angle between the two centerlines there (0 = same direction).
    """

    a: int
    b: int
    kind: ConflictKind
    point: tuple[float, float]
    s_a: float
    s_b: float
    angle_deg: float
    overlap_area_m2: float

    @property
    def collision_type(self) -> CollisionType:
        return self.kind.collision_type

    def other(self, lanelet_id: int) -> int:
        """The partner of ``lanelet_id`` in this pair."""
        if lanelet_id not in (self.a, self.b):
            raise KeyError(f"lanelet {lanelet_id} is not part of conflict {self.a}-{self.b}")
        return self.b if lanelet_id == self.a else self.a

    def s_of(self, lanelet_id: int) -> float:
        """Arc length of the conflict point along ``lanelet_id``."""
        if lanelet_id not in (self.a, self.b):
            raise KeyError(f"lanelet {lanelet_id} is not part of conflict {self.a}-{self.b}")
        return self.s_a if lanelet_id == self.a else self.s_b


@dataclass(frozen=True, eq=False)
class LaneletInfo:
    """One vehicle lanelet as numpy arrays (map frame, metres)."""

    id: int
    centerline: np.ndarray
    left: np.ndarray
    right: np.ndarray
    polygon: np.ndarray
    length: float
    start_heading: float
    end_heading: float

    @property
    def heading_change(self) -> float:
        """Signed heading change [rad] from start to end, positive = counter-clockwise (left)."""
        return float(geo.wrap_angle(self.end_heading - self.start_heading))


@dataclass(frozen=True, eq=False)
class Crosswalk:
    """A crosswalk polygon and, per vehicle lanelet crossing it, the arc-length span inside."""

    id: int
    line_ids: tuple[int, ...]
    polygon: np.ndarray
    crossings: Mapping[int, tuple[float, float]]

    @property
    def lanelets(self) -> tuple[int, ...]:
        return tuple(sorted(self.crossings))


@dataclass(frozen=True, eq=False)
class StopLine:
    """A ``stop_line`` line string and the lanelets it ends (geometry or regulatory element)."""

    id: int
    points: np.ndarray
    lanelets: tuple[int, ...]


@dataclass(frozen=True)
class AllWayStopInfo:
    """An all-way stop: every listed lanelet stops at its line, then first-come-first-served."""

    id: int
    lanelets: tuple[int, ...]
    stop_lines: tuple[int | None, ...]


@dataclass(frozen=True)
class RightOfWayInfo:
    """A right-of-way rule: ``yielding`` lanelets yield to ``right_of_way`` lanelets."""

    id: int
    right_of_way: tuple[int, ...]
    yielding: tuple[int, ...]
    stop_line: int | None


@dataclass(frozen=True)
class TrafficLightInfo:
    """A traffic-light rule: light line strings, the stop line, the lanelets it controls."""

    id: int
    lights: tuple[int, ...]
    stop_line: int | None
    lanelets: tuple[int, ...]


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


def _angle_between(h1: float, h2: float) -> float:
    """Unsigned angle [deg] between two headings, in [0, 180]."""
    return abs(math.degrees(float(geo.wrap_angle(h1 - h2))))


# ----------------------------------------------------------------------------------- loading

_ID_IN_MESSAGE = re.compile(r"(?:id|primitive)\s+(-?\d+)")


def _line_of_id(path: Path, primitive_id: str) -> int | None:
    """1-based line of the first OSM element with this id, to point an error at the file line
    (lanelet2's messages do not say whether the id is a node, way or relation)."""
    pattern = re.compile(rf"""\bid\s*=\s*["']{re.escape(primitive_id)}["']""")
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            for number, text in enumerate(fh, start=1):
                if pattern.search(text):
                    return number
    except OSError:
        return None
    return None


def _load_lanelet_map(path: Path, config: MapConfig):
    """``lanelet2.io.loadRobust`` with every failure turned into a :class:`MapError`."""
    if not path.is_file():
        raise MapError(path, "map file not found" if not path.exists() else "not a regular file")
    try:
        with open(path, "rb") as fh:
            fh.read(1)
    except OSError as exc:
        raise MapError(path, f"cannot read the map file: {exc.strerror or exc}") from exc
    doc = read_osm(path)  # DTDs, bad coordinates, dangling references: refused before lanelet2
    repairs = plan_repairs(doc)  # chained borders joined, unused open areas dropped
    for repair in repairs:
        warnings.warn(f"{path}: {repair.describe()}", MapRepairWarning, stacklevel=3)
    projector = llproj.UtmProjector(llio.Origin(*config.origin))
    try:
        lmap, errors = _lanelet2_load(path, doc, repairs, projector)
    except RuntimeError as exc:
        raise MapError(path, f"lanelet2 could not parse the map: {exc}") from exc
    messages = [str(e).strip() for e in errors if str(e).strip()]
    details = [m for m in messages if not m.lower().startswith("errors ocurred")]
    if details:
        match = _ID_IN_MESSAGE.search(details[0])
        line = _line_of_id(path, match.group(1)) if match else None
        raise MapError(path, f"{len(details)} load error(s), first: {details[0]}",
                       line=line, field=f"id {match.group(1)}" if match else None)
    return lmap, projector, repairs


def _lanelet2_load(path: Path, doc, repairs, projector):
    """``loadRobust`` on the file itself, or on a repaired copy in a temporary directory."""
    if not repairs:
        return llio.loadRobust(str(path), projector)
    with tempfile.TemporaryDirectory(prefix="hiergame-map-") as tmp:
        fixed = Path(tmp) / path.name
        fixed.write_bytes(apply_repairs(doc, path.read_bytes(), repairs))
        return llio.loadRobust(str(fixed), projector)


# ------------------------------------------------------------------------ conflict classes

@dataclass(frozen=True)
class PairTopology:
    """Routing relations of a conflicting pair used by :func:`classify_conflict`.

    successor: one lanelet is reachable from the other within ``topology_hops`` successors.
    neighbours: the two are lane-change neighbours.
    merge_point: where they converge (shared end, or start of the first common successor
        within the hop limit), or None.
    diverge: they share a start or a common predecessor within the hop limit.
    """

    successor: bool
    neighbours: bool
    merge_point: tuple[float, float] | None
    diverge: bool


def _heading_at(centerline: np.ndarray, point: np.ndarray) -> tuple[float, float, float]:
    """(heading, distance, arc length) of the centerline at the projection of ``point``."""
    proj = geo.PolylineSet([centerline]).project(point.reshape(1, 2))
    return float(proj.heading[0, 0]), float(proj.dist[0, 0]), float(proj.s[0, 0])


def classify_conflict(ca: np.ndarray, cb: np.ndarray, intersections: np.ndarray,
                      topo: PairTopology, overlap_centroid: np.ndarray,
                      config: MapConfig) -> tuple[ConflictKind | None, np.ndarray]:
    """Class and conflict point of a conflicting pair with centerlines ``ca``, ``cb``.

    Rules, in order (DESIGN.md 4, with the thresholds of :class:`MapConfig`):

    1. *crossing* (angle collision): the centerlines intersect at an angle of at least
       ``min_crossing_angle_deg`` somewhere farther than ``endpoint_zone_m`` from a shared
       end point or the merge point; the conflict point is the first such intersection
       along ``ca``.
    2. *rear-end*: one lanelet follows the other (same lane / successor); point = overlap
       centroid.
    3. *merging* (side collision): the pair converges (shared end or common successor) or the
       two are lane-change neighbours; point = the merge point (overlap centroid for
       neighbours).
    4. the pair only diverges (shared start or common predecessor): dropped, returns ``None``.
    5. otherwise (overlap without centerline crossing or routing relation), decided by the
       centerlines at the overlap centroid: parallel and within ``same_lane_offset_m`` ->
       rear-end, parallel -> merging, else crossing; point = the overlap centroid.
    """
    shared = [p for p in (ca[0], ca[-1]) for q in (cb[0], cb[-1])
              if np.linalg.norm(p - q) <= config.endpoint_tol_m]
    if topo.merge_point is not None:
        shared.append(np.asarray(topo.merge_point))
    crossings = []
    for x in np.asarray(intersections, dtype=float).reshape(-1, 2):
        if any(np.linalg.norm(x - p) <= config.endpoint_zone_m for p in shared):
            continue
        ha, _, sa = _heading_at(ca, x)
        hb, _, _ = _heading_at(cb, x)
        if _angle_between(ha, hb) >= config.min_crossing_angle_deg:
            crossings.append((sa, x))
    if crossings:
        return ConflictKind.CROSSING, min(crossings, key=lambda c: c[0])[1]
    if topo.successor:
        return ConflictKind.REAR_END, overlap_centroid
    if topo.merge_point is not None:
        return ConflictKind.MERGING, np.asarray(topo.merge_point, dtype=float)
    if topo.neighbours:
        return ConflictKind.MERGING, overlap_centroid
    if topo.diverge:
        return None, overlap_centroid
    ha, da, _ = _heading_at(ca, overlap_centroid)
    hb, db, _ = _heading_at(cb, overlap_centroid)
    if _angle_between(ha, hb) >= config.min_crossing_angle_deg:
        return ConflictKind.CROSSING, overlap_centroid
    if da + db <= config.same_lane_offset_m:
        return ConflictKind.REAR_END, overlap_centroid
    return ConflictKind.MERGING, overlap_centroid


# -------------------------------------------------------------------------------- crosswalks

def _join_markings(lines: list[tuple[int, np.ndarray]], tol: float,
                   max_angle: float) -> list[tuple[tuple[int, ...], np.ndarray]]:
    """Chain marking pieces whose end points touch and that continue in the same direction."""
    chains = [((i,), p) for i, p in lines]
    merged = True
    while merged:
        merged = False
        for i in range(len(chains)):
            for j in range(i + 1, len(chains)):
                joined = _try_join(chains[i][1], chains[j][1], tol, max_angle)
                if joined is not None:
                    ids = tuple(sorted(chains[i][0] + chains[j][0]))
                    chains[i] = (ids, joined)
                    del chains[j]
                    merged = True
                    break
            if merged:
                break
    return chains


def _try_join(a: np.ndarray, b: np.ndarray, tol: float, max_angle: float) -> np.ndarray | None:
    for pa in (a, a[::-1]):
        for pb in (b, b[::-1]):
            if np.linalg.norm(pa[-1] - pb[0]) <= tol:
                da, db = pa[-1] - pa[0], pb[-1] - pb[0]
                angle = _angle_between(math.atan2(da[1], da[0]), math.atan2(db[1], db[0]))
                if angle <= max_angle:
                    return np.vstack([pa, pb[1:]])
    return None


def pair_markings(lines: list[tuple[int, np.ndarray]],
                  config: MapConfig) -> tuple[list[tuple[tuple[int, ...], np.ndarray]], list[int]]:
    """Pair ``pedestrian_marking`` lines into crosswalk polygons.

    Pairing rule: pieces touching end to end (``marking_join_tol_m``) and continuing in roughly
    the same direction (``marking_join_max_angle_deg``) are first joined into one line.  Two
    lines form a crosswalk when their chords are nearly parallel (``crosswalk_max_angle_deg``),
    the perpendicular distance of one's midpoint from the other's chord is within
    [``crosswalk_min_gap_m``, ``crosswalk_max_gap_m``], and their extents along the chord
    overlap by at least ``crosswalk_min_overlap`` of the shorter line.  Candidates are taken
    greedily by increasing gap, each line used once.  Returns the polygons
    (member line ids, counter-clockwise ring) and the ids of unpaired lines.
    """
    chains = _join_markings(sorted(lines, key=lambda t: t[0]), config.marking_join_tol_m,
                            config.marking_join_max_angle_deg)
    candidates = []
    for i in range(len(chains)):
        for j in range(i + 1, len(chains)):
            gap = _marking_gap(chains[i][1], chains[j][1], config)
            if gap is not None:
                candidates.append((gap, chains[i][0], chains[j][0], i, j))
    used: set[int] = set()
    polygons = []
    for _, _, _, i, j in sorted(candidates):
        if i in used or j in used:
            continue
        used |= {i, j}
        polygons.append((tuple(sorted(chains[i][0] + chains[j][0])),
                         _marking_polygon(chains[i][1], chains[j][1])))
    unpaired = sorted(k for n, (ids, _) in enumerate(chains) if n not in used for k in ids)
    return sorted(polygons, key=lambda p: p[0]), unpaired


def _marking_gap(a: np.ndarray, b: np.ndarray, config: MapConfig) -> float | None:
    """Perpendicular gap of two marking lines if they satisfy the pairing rule, else None."""
    da, db = a[-1] - a[0], b[-1] - b[0]
    la, lb = np.linalg.norm(da), np.linalg.norm(db)
    if la < 1e-6 or lb < 1e-6:
        return None
    angle = _angle_between(math.atan2(da[1], da[0]), math.atan2(db[1], db[0]))
    if min(angle, 180.0 - angle) > config.crosswalk_max_angle_deg:
        return None
    u = da / la
    normal = np.array([-u[1], u[0]])
    gap = abs(float(np.dot(b.mean(axis=0) - a[0], normal)))
    if not config.crosswalk_min_gap_m <= gap <= config.crosswalk_max_gap_m:
        return None
    pa, pb = (a - a[0]) @ u, (b - a[0]) @ u
    overlap = min(pa.max(), pb.max()) - max(pa.min(), pb.min())
    shorter = min(pa.max() - pa.min(), pb.max() - pb.min())
    if overlap < config.crosswalk_min_overlap * shorter:
        return None
    return gap


def _marking_polygon(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Ring of line ``a`` then line ``b`` backwards (``b`` oriented like ``a``), made ccw."""
    if np.dot(a[-1] - a[0], b[-1] - b[0]) < 0:
        b = b[::-1]
    ring = np.vstack([a, b[::-1]])
    return ring if geo.signed_area(ring) > 0 else ring[::-1]


# --------------------------------------------------------------------------------- the map

def _reach(start: int, step: Callable[[int], Iterable[int]], hops: int) -> dict[int, int]:
    """Lanelets reachable from ``start`` in at most ``hops`` steps, with their hop count."""
    seen = {start: 0}
    queue = deque([start])
    while queue:
        node = queue.popleft()
        if seen[node] == hops:
            continue
        for nxt in step(node):
            if nxt not in seen:
                seen[nxt] = seen[node] + 1
                queue.append(nxt)
    return seen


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
        lanelet_map, projector, repairs = _load_lanelet_map(path, config)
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
                               line=_line_of_id(self.path, str(ll.id)), field=f"lanelet {ll.id}")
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
    def contains(self, x, y) -> np.ndarray:
        """Boolean matrix (N points, M lanelets in ``ids`` order): point inside the polygon."""
        return self._polygons.contains(np.column_stack([np.ravel(x), np.ravel(y)]))

    def lanelets_at(self, x: float, y: float) -> tuple[int, ...]:
        """Ids of the lanelets whose polygon contains the point (x, y)."""
        return tuple(self.ids[self.contains([x], [y])[0]].tolist())

    def project(self, x, y, columns=None) -> geo.Projection:
        """Project points onto centerlines: every lanelet (columns in ``ids`` order), or only
        the lanelets at the given column indices (columns in that order)."""
        pts = np.column_stack([np.ravel(x), np.ravel(y)])
        if columns is None:
            return self._centerlines.project(pts)
        lines = [self.lanelets[int(self.ids[c])].centerline for c in np.ravel(columns)]
        return geo.PolylineSet(lines).project(pts)

    def near(self, x, y, radius: float) -> np.ndarray:
        """Column indices of lanelets whose bounding box comes within ``radius`` of a point."""
        pts = np.column_stack([np.ravel(x), np.ravel(y)])
        return np.nonzero(self._polygons.near(pts, radius).any(axis=0))[0]

    # -------------------------------------------------------------------------- conflicts
    def _topology_of(self, a: int, b: int) -> PairTopology:
        hops, cfg = self.config.topology_hops, self.config
        down_a = _reach(a, self._succ.__getitem__, hops)
        down_b = _reach(b, self._succ.__getitem__, hops)
        up_a = _reach(a, self._pred.__getitem__, hops)
        up_b = _reach(b, self._pred.__getitem__, hops)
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
        ha, _, sa = _heading_at(self.lanelets[a].centerline, point)
        hb, _, sb = _heading_at(self.lanelets[b].centerline, point)
        return Conflict(a=a, b=b, kind=kind, point=(float(point[0]), float(point[1])),
                        s_a=sa, s_b=sb, angle_deg=_angle_between(ha, hb),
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
                    angle = _angle_between(self.lanelets[lid].end_heading,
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
