"""The map layer on real lanelet2: the shared EP0 map and small maps written to tmp_path."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lanelet2 import core as llc
from lanelet2 import io as llio
from lanelet2 import projection as llproj

from hiergame_planner.cli import main as cli_main
from hiergame_planner.scene import (ConflictKind, IntersectionMap, MapConfig, MapError, Turn)
from hiergame_planner.scene import geometry as geo
from hiergame_planner.spec import CollisionType

from shared_data import EP0, EP0_MAP  # noqa: E402  (re-exported for the matching tests)


@pytest.fixture(scope="module")
def ep0() -> IntersectionMap:
    if not EP0_MAP.is_file():
        pytest.skip(f"shared INTERACTION sample not found at {EP0} (read-only test data that "
                    f"lives outside the repository)")
    return IntersectionMap.load(EP0_MAP)


# ------------------------------------------------------------------------- hand-built maps

_ROAD = {"type": "lanelet", "subtype": "road", "location": "urban", "one_way": "yes"}


class _Builder:
    """Primitives with fresh ids for maps written with lanelet2.io.write."""

    def __init__(self) -> None:
        self._ids = iter(range(1000, 1_000_000))

    def pt(self, x: float, y: float) -> llc.Point3d:
        return llc.Point3d(next(self._ids), float(x), float(y), 0.0)

    def line(self, points, **attrs) -> llc.LineString3d:
        pts = [p if isinstance(p, llc.Point3d) else self.pt(*p) for p in points]
        return llc.LineString3d(next(self._ids), pts, llc.AttributeMap(
            attrs or {"type": "line_thin", "subtype": "solid"}))

    def lanelet(self, left, right) -> llc.Lanelet:
        return llc.Lanelet(next(self._ids), left, right, llc.AttributeMap(_ROAD))

    def new_id(self) -> int:
        return next(self._ids)


def build_cross_map(path: Path) -> dict[str, int]:
    """A toy junction: eastbound road A (y = 0) crossing northbound road B (x = 0) at the origin.

    Lanes are 4 m wide; each road is split at +-8 m into approach, junction and exit lanelets.
    ``right`` turns right from B's approach (0, -8) into A's exit (8, 0) on a quarter circle
    around (8, -8).  A's approach ends at a stop line with a traffic light; a crosswalk (one
    marking split in two pieces) crosses B's exit between y = 11 and y = 14.
    """
    b = _Builder()
    cuts = [-40, -8, 8, 40]
    top, bot = [b.pt(x, 2) for x in cuts], [b.pt(x, -2) for x in cuts]
    west, east = [b.pt(-2, y) for y in cuts], [b.pt(2, y) for y in cuts]

    def bound(p, q, inner):
        return b.line([p, *inner, q])

    lanes = {}
    for k, name in enumerate(("in", "j", "out")):
        mid = (cuts[k] + cuts[k + 1]) / 2
        lanes["a_" + name] = b.lanelet(bound(top[k], top[k + 1], [(mid, 2)]),
                                       bound(bot[k], bot[k + 1], [(mid, -2)]))
        lanes["b_" + name] = b.lanelet(bound(west[k], west[k + 1], [(-2, mid)]),
                                       bound(east[k], east[k + 1], [(2, mid)]))
    arc = np.linspace(math.pi, math.pi / 2, 9)[1:-1]
    outer = [(8 + 10 * math.cos(t), -8 + 10 * math.sin(t)) for t in arc]
    inner = [(8 + 6 * math.cos(t), -8 + 6 * math.sin(t)) for t in arc]
    lanes["right"] = b.lanelet(bound(west[1], top[2], outer), bound(east[1], bot[2], inner))
    stop = b.line([(-8, -2), (-8, 2)], type="stop_line")
    light = b.line([(-7, 3), (-7, 3.4)], type="traffic_light", subtype="red_yellow_green")
    signal = llc.TrafficLight(b.new_id(), llc.AttributeMap({}), [light], stop)
    lanes["a_in"].addRegulatoryElement(signal)
    lmap = llc.createMapFromLanelets(list(lanes.values()))
    markings = [b.line(p, type="pedestrian_marking") for p in
                ([(-3, 11), (0, 11.05)], [(0, 11.05), (3, 11)], [(-3, 14), (3, 14)])]
    for m in markings:
        lmap.add(m)
    llio.write(str(path), lmap, llproj.UtmProjector(llio.Origin(0, 0)))
    ids = {k: v.id for k, v in lanes.items()}
    ids.update(stop=stop.id, light=light.id, signal=signal.id,
               markings=tuple(m.id for m in markings))
    return ids


def build_overlap_map(path: Path) -> dict[str, int]:
    """Lane P (x 0..20) drawn again as Q (x 15..35) without sharing points, and S beside P
    overlapping it by 0.1 m x 5 m = 0.5 m^2 (a digitisation sliver)."""
    b = _Builder()

    def lane(x0, x1, y0):
        return b.lanelet(b.line([(x0, y0 + 4), (x1, y0 + 4)]), b.line([(x0, y0), (x1, y0)]))

    p, q, s = lane(0, 20, -2), lane(15, 35, -2), lane(0, 5, 1.9)
    llio.write(str(path), llc.createMapFromLanelets([p, q, s]),
               llproj.UtmProjector(llio.Origin(0, 0)))
    return {"p": p.id, "q": q.id, "s": s.id}


@pytest.fixture(scope="module")
def cross(tmp_path_factory) -> tuple[IntersectionMap, dict]:
    path = tmp_path_factory.mktemp("cross") / "cross.osm"
    ids = build_cross_map(path)
    return IntersectionMap.load(path), ids


# ----------------------------------------------------------------------------- hand-built

def test_cross_map_crossing_point_and_class(cross):
    imap, ids = cross
    pair = [c for c in imap.conflicts if {c.a, c.b} == {ids["a_j"], ids["b_j"]}]
    assert len(pair) == 1
    c = pair[0]
    assert c.kind is ConflictKind.CROSSING and c.collision_type is CollisionType.ANGLE
    assert np.allclose(c.point, (0.0, 0.0), atol=1e-3)
    assert c.angle_deg == pytest.approx(90.0, abs=0.1)
    assert c.s_of(ids["a_j"]) == pytest.approx(8.0, abs=1e-3)
    assert c.s_of(ids["b_j"]) == pytest.approx(8.0, abs=1e-3)
    assert c.overlap_area_m2 == pytest.approx(16.0, abs=0.2)


def test_cross_map_merge_and_diverge(cross):
    imap, ids = cross
    merge = [c for c in imap.conflicts if {c.a, c.b} == {ids["a_j"], ids["right"]}]
    assert len(merge) == 1 and merge[0].kind is ConflictKind.MERGING
    assert merge[0].collision_type is CollisionType.SIDE
    assert np.allclose(merge[0].point, (8.0, 0.0), atol=1e-3)  # the shared end
    # the right turn and B's straight share a start and only diverge: dropped
    assert not any({c.a, c.b} == {ids["b_j"], ids["right"]} for c in imap.conflicts)
    assert imap.dropped_conflicts["diverging"] == 1
    assert len(imap.conflicts) == 2


def test_cross_map_topology_turns_and_junction(cross):
    imap, ids = cross
    assert set(imap.successors(ids["b_in"])) == {ids["b_j"], ids["right"]}
    assert imap.predecessors(ids["a_out"]) == tuple(sorted((ids["a_j"], ids["right"])))
    assert imap.relation(ids["b_in"], ids["right"]) == "successor"
    assert imap.relation(ids["right"], ids["b_in"]) is None
    assert imap.junction_lanelets == {ids["a_j"], ids["b_j"], ids["right"]}
    assert imap.approach_lanelets == {ids["a_in"], ids["b_in"]}
    assert len(imap.junctions) == 1
    assert imap.turn(ids["right"]) is Turn.RIGHT
    # 2 m end chords on a radius-8 quarter circle see about 90 - 2 * 7 degrees of the turn
    assert math.degrees(imap.lanelets[ids["right"]].heading_change) == pytest.approx(-75.0, abs=3)
    assert imap.turn(ids["a_j"]) is Turn.STRAIGHT and imap.turn(ids["b_j"]) is Turn.STRAIGHT


def test_cross_map_lanelet_arrays_and_lookup(cross):
    imap, ids = cross
    a_in = imap.lanelets[ids["a_in"]]
    assert a_in.length == pytest.approx(32.0, abs=1e-4)
    assert np.allclose(a_in.centerline[[0, -1]], [[-40, 0], [-8, 0]], atol=1e-4)
    assert np.allclose(a_in.left[:, 1], 2.0, atol=1e-4) and np.allclose(a_in.right[:, 1], -2.0,
                                                                          atol=1e-4)
    assert imap.lanelets_at(-20.0, 1.0) == (ids["a_in"],)
    assert set(imap.lanelets_at(0.5, 0.5)) == {ids["a_j"], ids["b_j"]}
    assert imap.lanelets_at(-20.0, 10.0) == ()
    proj = imap.project([-20.0, 0.0], [1.5, -30.0])
    col = imap.column[ids["a_in"]]
    assert proj.dist[0, col] == pytest.approx(1.5, abs=1e-4)
    assert proj.offset[0, col] == pytest.approx(1.5, abs=1e-4)  # left of travel is positive
    assert proj.s[0, col] == pytest.approx(20.0, abs=1e-4)
    assert proj.heading[0, col] == pytest.approx(0.0, abs=1e-4)
    assert proj.heading[1, imap.column[ids["b_in"]]] == pytest.approx(math.pi / 2, abs=1e-4)


def test_cross_map_traffic_light_stop_line_and_crosswalk(cross):
    imap, ids = cross
    (light,) = imap.traffic_lights
    assert light.id == ids["signal"] and light.lights == (ids["light"],)
    assert light.stop_line == ids["stop"] and light.lanelets == (ids["a_in"],)
    assert imap.traffic_light_of(ids["a_in"]) == light
    assert imap.traffic_light_of(ids["b_in"]) is None
    assert imap.stop_line_of(ids["a_in"]).id == ids["stop"]
    assert imap.stop_line_of(ids["b_in"]) is None
    (walk,) = imap.crosswalks
    assert set(walk.line_ids) == set(ids["markings"])  # the split piece was joined
    assert walk.lanelets == (ids["b_out"],)
    s_in, s_out = walk.crossings[ids["b_out"]]  # b_out starts at y = 8
    assert s_in == pytest.approx(3.0, abs=0.3) and s_out == pytest.approx(6.0, abs=0.3)
    assert geo.signed_area(walk.polygon) == pytest.approx(18.0, abs=0.3)
    summary = imap.summary()
    assert summary["regulatory_elements"] == {"traffic_light": 1}
    assert summary["conflicts"] == {"total": 2, "crossing": 1, "merging": 1, "rear-end": 0}


def test_same_lane_overlap_is_rear_end_and_sliver_dropped(tmp_path):
    ids = build_overlap_map(tmp_path / "overlap.osm")
    imap = IntersectionMap.load(tmp_path / "overlap.osm")
    (c,) = imap.conflicts
    assert {c.a, c.b} == {ids["p"], ids["q"]}
    assert c.kind is ConflictKind.REAR_END and c.collision_type is CollisionType.REAR_END
    assert c.overlap_area_m2 == pytest.approx(20.0, abs=0.2)
    assert imap.dropped_conflicts["sliver"] == 1
    assert not imap.junction_lanelets  # a lane drawn twice is no junction
    # a lower sliver threshold keeps the 0.5 m^2 neighbour, classified as a side conflict
    loose = IntersectionMap.load(tmp_path / "overlap.osm", MapConfig(min_overlap_area_m2=0.1))
    kinds = {frozenset((k.a, k.b)): k.kind for k in loose.conflicts}
    assert kinds[frozenset((ids["p"], ids["s"]))] is ConflictKind.MERGING


def test_standard_crosswalk_lanelet_is_a_crosswalk_not_a_lane(tmp_path):
    """Standard Lanelet2 maps tag crosswalks as lanelets (subtype=crosswalk)."""
    b = _Builder()
    road = b.lanelet(b.line([(0, 2), (20, 2)]), b.line([(0, -2), (20, -2)]))
    walk = llc.Lanelet(b.new_id(), b.line([(8, -3), (8, 3)]), b.line([(11, -3), (11, 3)]),
                       llc.AttributeMap({"type": "lanelet", "subtype": "crosswalk"}))
    path = tmp_path / "walk.osm"
    llio.write(str(path), llc.createMapFromLanelets([road, walk]),
               llproj.UtmProjector(llio.Origin(0, 0)))
    imap = IntersectionMap.load(path)
    assert imap.ids.tolist() == [road.id]
    (cw,) = imap.crosswalks
    assert cw.id == walk.id and cw.lanelets == (road.id,)
    s_in, s_out = cw.crossings[road.id]
    assert s_in == pytest.approx(8.0, abs=0.3) and s_out == pytest.approx(11.0, abs=0.3)
    assert imap.near([5.0], [10.0], 9.0).tolist() == [0] and imap.near([5.0], [10.0], 7.0).size == 0


# --------------------------------------------------------------------------------- errors

def test_missing_and_garbage_files_name_the_file(tmp_path):
    with pytest.raises(MapError, match="nowhere.osm: map file not found"):
        IntersectionMap.load(tmp_path / "nowhere.osm")
    garbage = tmp_path / "garbage.osm"
    garbage.write_text("this is not xml")
    with pytest.raises(MapError, match=r"garbage.osm:1: not well-formed XML: syntax error"):
        IntersectionMap.load(garbage)
    with pytest.raises(MapError, match="not a regular file"):
        IntersectionMap.load(tmp_path)


def test_load_error_points_at_the_line(tmp_path):
    bad = tmp_path / "dangling.osm"
    bad.write_text('<?xml version="1.0"?>\n<osm version="0.6">\n'
                   '  <node id="1" lat="0.0" lon="0.0"/>\n'
                   '  <way id="7">\n    <nd ref="99"/>\n    <tag k="type" v="line_thin"/>\n'
                   '  </way>\n</osm>\n')
    with pytest.raises(MapError) as info:
        IntersectionMap.load(bad)
    assert info.value.line == 5 and info.value.field == "way 7"
    assert str(bad) + ":5" in str(info.value) and "nonexisting points" in str(info.value)
    assert isinstance(info.value, ValueError)


def test_map_without_vehicle_lanelets_is_rejected(tmp_path):
    empty = tmp_path / "points.osm"
    empty.write_text('<?xml version="1.0"?>\n<osm version="0.6">\n'
                     '  <node id="1" lat="0.0" lon="0.0"/>\n</osm>\n')
    with pytest.raises(MapError, match="no lanelet passable by vehicles"):
        IntersectionMap.load(empty)


def test_config_validation():
    with pytest.raises(ValueError, match="overlap_cell_m"):
        MapConfig(overlap_cell_m=0)
    with pytest.raises(ValueError, match="crosswalk_min_overlap"):
        MapConfig(crosswalk_min_overlap=1.5)


# ------------------------------------------------------------------------------ EP0 map

def _conflict_set(imap):
    return {(c.a, c.b, c.kind, round(c.point[0], 6), round(c.point[1], 6)) for c in imap.conflicts}


def test_ep0_conflicts_are_stable_with_known_counts(ep0):
    again = IntersectionMap.load(EP0_MAP)
    assert _conflict_set(again) == _conflict_set(ep0)
    counts = {k: sum(c.kind is k for c in ep0.conflicts) for k in ConflictKind}
    assert counts == {ConflictKind.CROSSING: 27, ConflictKind.MERGING: 22,
                      ConflictKind.REAR_END: 0}
    assert dict(ep0.dropped_conflicts) == {"diverging": 21, "sliver": 14}
    for c in ep0.conflicts:
        assert c.a < c.b and c.overlap_area_m2 >= 1.0
        assert c.collision_type is {ConflictKind.CROSSING: CollisionType.ANGLE,
                                    ConflictKind.MERGING: CollisionType.SIDE}[c.kind]
        assert 0.0 <= c.s_a <= ep0.lanelets[c.a].length + 1e-9
        assert 0.0 <= c.s_b <= ep0.lanelets[c.b].length + 1e-9


def _heading_is(h: float, target: float, tol_deg: float = 30.0) -> bool:
    return abs(math.degrees(float(geo.wrap_angle(h - target)))) <= tol_deg


def test_ep0_west_to_north_left_turn_crosses_oncoming_straight(ep0):
    """Found from geometry: enters heading east (from the west), leaves heading north."""
    lefts = [i for i in ep0.junction_lanelets if ep0.turn(i) is Turn.LEFT
             and _heading_is(ep0.lanelets[i].start_heading, 0.0)
             and _heading_is(ep0.lanelets[i].end_heading, math.pi / 2)]
    assert len(lefts) == 1
    left = lefts[0]
    oncoming = [c for c in ep0.conflicts_of(left) if c.kind is ConflictKind.CROSSING
                and ep0.turn(c.other(left)) is Turn.STRAIGHT
                and _heading_is(ep0.lanelets[c.other(left)].start_heading, math.pi)]
    assert len(oncoming) == 1
    c = oncoming[0]
    assert c.collision_type is CollisionType.ANGLE and c.angle_deg > 90
    # the conflict point lies on both lanelets, and west of the left turn's end point
    assert set(ep0.lanelets_at(*c.point)) >= {left, c.other(left)}
    assert c.point[0] < ep0.lanelets[left].centerline[-1][0]
    assert ep0.junction_of(left) == ep0.junction_of(c.other(left))


def test_ep0_junctions_turns_and_approaches(ep0):
    assert len(ep0.junctions) == 2
    turns = {t: sum(ep0.turn(i) is t for i in ep0.junction_lanelets) for t in Turn}
    assert turns == {Turn.LEFT: 8, Turn.RIGHT: 8, Turn.STRAIGHT: 18}
    for i in ep0.junction_lanelets:
        change = math.degrees(ep0.lanelets[i].heading_change)
        assert (change > 30) == (ep0.turn(i) is Turn.LEFT)
        assert (change < -30) == (ep0.turn(i) is Turn.RIGHT)
    assert not ep0.approach_lanelets & ep0.junction_lanelets
    for i in ep0.approach_lanelets:
        assert any(s in ep0.junction_lanelets for s in ep0.successors(i))


def test_ep0_crosswalks(ep0):
    assert len(ep0.crosswalks) == 4 and ep0.unpaired_markings == []
    marking_ids = sorted(ls.id for ls in ep0.lanelet_map.lineStringLayer
                         if "type" in ls.attributes
                         and str(ls.attributes["type"]) == "pedestrian_marking")
    assert sorted(i for c in ep0.crosswalks for i in c.line_ids) == marking_ids
    for walk in ep0.crosswalks:
        assert 15.0 < geo.signed_area(walk.polygon) < 120.0
        assert len(walk.lanelets) >= 4
        for lid, (s_in, s_out) in walk.crossings.items():
            assert 0.0 <= s_in <= s_out <= ep0.lanelets[lid].length + 1e-9
            assert walk in ep0.crosswalks_of(lid)


def test_ep0_all_way_stop_and_stop_lines(ep0):
    (aws,) = ep0.all_way_stops
    assert len(aws.lanelets) == 4 and all(s is not None for s in aws.stop_lines)
    stop_ids = {s.id for s in ep0.stop_lines}
    assert len(stop_ids) == 5
    for lid, sid in zip(aws.lanelets, aws.stop_lines):
        line = ep0.stop_line_of(lid)
        assert line is not None and line.id == sid and sid in stop_ids
        end = ep0.lanelets[lid].centerline[-1:]
        assert geo.PolylineSet([line.points]).project(end).dist[0, 0] < 1.0
        assert ep0.all_way_stop_of(lid) == aws
        assert lid in ep0.approach_lanelets  # all-way-stop lanes lead into the junction
    assert len(ep0.right_of_way) == 2
    for rule in ep0.right_of_way:
        assert rule.yielding and rule.right_of_way and rule.stop_line in stop_ids
        for y in rule.yielding:
            assert set(rule.right_of_way) <= set(ep0.yields_to(y))
            assert ep0.stop_line_of(y).id == rule.stop_line
    assert ep0.traffic_lights == ()


def test_ep0_summary_and_cli(ep0, capsys):
    summary = ep0.summary()
    assert summary["lanelets"] == len(ep0.ids) == 59
    assert summary["conflicts"] == {"total": 49, "crossing": 27, "merging": 22, "rear-end": 0}
    assert summary["junction_lanelets"] == {"total": 34, "left": 8, "right": 8, "straight": 18}
    assert summary["crosswalks"] == 4 and summary["stop_lines"] == 5
    assert summary["regulatory_elements"] == {"all_way_stop": 1, "right_of_way": 2,
                                              "speed_limit": 1}
    assert cli_main(["map-info", "--map", str(EP0_MAP), "--json"]) == 0
    import json
    printed = json.loads(capsys.readouterr().out)
    assert printed["summary"] == json.loads(json.dumps(summary))
    assert cli_main(["map-info", "--map", str(EP0_MAP.with_name("missing.osm"))]) == 2
    assert "missing.osm: map file not found" in capsys.readouterr().err


# --------------------------------------------------------- vectorised geometry == reference

def _reference_projection(polylines, points):
    """Point by point and polyline by polyline: the first nearest segment, its foot, arc
    length and direction (the reference for ``PolylineSet.project``)."""
    n, m = len(points), len(polylines)
    out = [np.zeros((n, m)) for _ in range(4)]
    for j, line in enumerate(polylines):
        line = geo.dedupe(line)
        s0 = geo.cumulative_length(line)
        for i, (qx, qy) in enumerate(points):
            best = None
            for k in range(len(line) - 1):
                sx, sy = line[k]
                vx, vy = line[k + 1] - line[k]
                rx, ry = qx - sx, qy - sy
                length = math.sqrt(vx * vx + vy * vy)
                t = min(max((rx * vx + ry * vy) / length ** 2, 0.0), 1.0)
                ex, ey = qx - (sx + t * vx), qy - (sy + t * vy)
                d2 = ex * ex + ey * ey
                if best is None or d2 < best[0]:
                    best = (d2, k, t, vx * ry - vy * rx, length, math.atan2(vy, vx))
            d2, k, t, cross, length, heading = best
            out[0][i, j] = math.sqrt(d2)
            out[1][i, j] = math.sqrt(d2) * (1.0 if cross >= 0 else -1.0)
            out[2][i, j] = s0[k] + t * length
            out[3][i, j] = heading
    return out


def test_polyline_projection_equals_the_reference_with_ties(monkeypatch):
    """Every field equal to the point-by-point reference (to the last bit), including points
    equidistant from two segments (the first one wins: a vertex, the bisector of a corner),
    in any block size, and for a subset of a set as for a new set of those polylines."""
    rng = np.random.default_rng(3)
    lines = [np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]]),             # a right angle
             np.array([[-3.0, 1.0], [-3.0, 1.0], [2.0, 2.5]]),           # a duplicate vertex
             np.cumsum(rng.normal(0.0, 1.0, (12, 2)), axis=0)]
    points = np.vstack([[[4.0, 0.0], [6.0, -2.0], [2.0, 2.0], [-3.0, 1.0]],
                        rng.uniform(-6.0, 8.0, (40, 2))])
    full = geo.PolylineSet(lines)
    for block in (1_000_000, 7, 1):
        monkeypatch.setattr(geo, "_BLOCK_ELEMENTS", block)
        got = full.project(points)
        for field, ref in zip(("dist", "offset", "s", "heading"),
                              _reference_projection(lines, points)):
            assert np.array_equal(getattr(got, field), ref), (block, field)
    assert full.project(points).s[1, 0] == 4.0  # bisector of the corner: first segment's end
    for idx in ([2, 0], [1], [0, 2, 1]):
        sub, new = full.subset(idx).project(points), geo.PolylineSet([lines[i] for i in idx])
        for field in ("dist", "offset", "s", "heading"):
            assert np.array_equal(getattr(sub, field), getattr(new.project(points), field))
    with pytest.raises(ValueError):
        full.subset([])


def test_near_and_contains_of_chosen_columns_equal_the_full_lookups(ep0):
    """``near`` (bounding-box prefilter) and ``contains`` of some columns give what the full
    point x lanelet matrices give."""
    rng = np.random.default_rng(5)
    lo, hi = ep0._polygons.lo.min(axis=0), ep0._polygons.hi.max(axis=0)
    for n, spread in ((1, 1.0), (50, 0.05), (300, 1.0)):
        centre = rng.uniform(lo, hi)
        pts = centre + rng.normal(0.0, spread * np.linalg.norm(hi - lo) / 4, (n, 2))
        for margin in (0.0, 6.0):
            full = ep0._polygons.near(pts, margin).any(axis=0)
            assert np.array_equal(ep0.near(pts[:, 0], pts[:, 1], margin), np.nonzero(full)[0])
        columns = rng.permutation(len(ep0.ids))[:17]
        assert np.array_equal(ep0.contains(pts[:, 0], pts[:, 1], columns),
                              ep0.contains(pts[:, 0], pts[:, 1])[:, columns])
    assert ep0.near([], [], 6.0).tolist() == []
