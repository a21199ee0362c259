"""Viterbi map matching: the shared EP0 sample (real tracks) and hand-built maps."""
from __future__ import annotations

import math

import numpy as np
import pytest

from lanelet2 import core as llc
from lanelet2 import io as llio
from lanelet2 import projection as llproj

from hiergame_planner.scene import IntersectionMap, Task, Turn
from hiergame_planner.scene.builder import GameBuilder
from hiergame_planner.scene import geometry as geo
from hiergame_planner.scene.matching import (LEGAL_RELATIONS, MatchConfig, MatchError,
                                             audit_route, map_fit_report, match_track)
from test_lanelet_map import EP0, _Builder, build_cross_map


@pytest.fixture(scope="module")
def ep0_recording(ep0_scene):
    return ep0_scene


@pytest.fixture(scope="module")
def cross(tmp_path_factory):
    path = tmp_path_factory.mktemp("cross") / "cross.osm"
    ids = build_cross_map(path)
    return IntersectionMap.load(path), ids


def _along(imap: IntersectionMap, lanelets, step: float, rng=None, noise: float = 0.0):
    """Samples every ``step`` m along the concatenated centerlines (end points, which lie on
    the polygon boundary, left out), yaw from the path."""
    line = np.vstack([imap.lanelets[i].centerline for i in lanelets])
    pts = geo.resample(geo.dedupe(line), step)
    d = np.diff(pts, axis=0)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    pts, yaw = pts[1:-1], yaw[1:]
    if rng is not None:
        pts = pts + rng.normal(0.0, noise, pts.shape)
    return pts[:, 0], pts[:, 1], yaw


# ------------------------------------------------------------------------------ hand-built

def test_right_turn_route_and_task(cross):
    imap, ids = cross
    x, y, yaw = _along(imap, [ids["b_in"], ids["right"], ids["a_out"]], 0.8,
                       np.random.default_rng(7), 0.3)
    result = match_track(imap, x, y, yaw)
    assert result.route == (ids["b_in"], ids["right"], ids["a_out"])
    assert result.task is Task.RIGHT_TURN
    assert result.fraction_inside == 1.0 and result.fraction_within(0.0) == 1.0
    assert np.all(result.outside_distance == 0.0) and audit_route(imap, result.route) == []
    (passage,) = result.passages
    assert passage.lanelets == (ids["right"],) and passage.turn is Turn.RIGHT
    assert result.task_at(0) is Task.RIGHT_TURN
    assert result.task_at(len(x) - 1) is Task.STRAIGHT  # past the junction, nothing ahead
    assert np.all(np.diff(result.lanelet_ids[result.lanelet_ids == ids["b_in"]]) == 0)
    assert math.degrees(result.mean_heading_error) < 10


def test_straight_route_and_task(cross):
    imap, ids = cross
    x, y, yaw = _along(imap, [ids["a_in"], ids["a_j"], ids["a_out"]], 1.0)
    result = match_track(imap, x, y, yaw)
    assert result.route == (ids["a_in"], ids["a_j"], ids["a_out"])
    assert result.task is Task.STRAIGHT and result.fraction_inside == 1.0
    assert np.allclose(result.offset, 0.0, atol=1e-6)
    assert result.s[0] == pytest.approx(1.0, abs=0.05)  # first sample one step in


def test_impossible_jump_still_gives_a_legal_route(cross):
    """A track that teleports from A's approach onto B's exit: no legal move explains it, so the
    route stays legal and the fit statistics show the misfit instead."""
    imap, ids = cross
    xa, ya, ta = _along(imap, [ids["a_in"]], 1.0)
    xb, yb, tb = _along(imap, [ids["b_out"]], 1.0)
    result = match_track(imap, np.r_[xa, xb], np.r_[ya, yb], np.r_[ta, tb])
    assert audit_route(imap, result.route) == []
    assert not {ids["a_in"], ids["b_out"]} <= set(result.route)
    assert result.fraction_inside < 0.7


def test_audit_flags_illegal_moves(cross):
    imap, ids = cross
    assert audit_route(imap, [ids["a_in"], ids["a_in"], ids["a_j"]]) == []
    bad = audit_route(imap, [ids["a_in"], ids["b_out"], ids["b_out"], ids["a_in"]])
    assert bad == [(1, ids["a_in"], ids["b_out"]), (3, ids["b_out"], ids["a_in"])]
    assert imap.relation(ids["a_j"], ids["b_j"]) == "conflicting"
    assert "conflicting" not in LEGAL_RELATIONS


def test_short_lanelet_skipped_between_samples_is_restored(tmp_path):
    b = _Builder()
    cuts = [0.0, 20.0, 20.6, 40.0]
    top, bot = [b.pt(x, 2) for x in cuts], [b.pt(x, -2) for x in cuts]
    lanes = [b.lanelet(b.line([top[k], top[k + 1]]), b.line([bot[k], bot[k + 1]]))
             for k in range(3)]
    path = tmp_path / "short.osm"
    llio.write(str(path), llc.createMapFromLanelets(lanes), llproj.UtmProjector(llio.Origin(0, 0)))
    imap = IntersectionMap.load(path)
    x = np.arange(0.25, 40.0, 1.5)  # 19.75 then 21.25: no sample in [20, 20.6]
    result = match_track(imap, x, np.zeros_like(x), np.zeros_like(x))
    assert lanes[1].id not in result.lanelet_ids
    assert result.route == tuple(l.id for l in lanes)
    assert audit_route(imap, result.route) == []
    assert audit_route(imap, result.lanelet_ids) != []  # the raw samples do jump
    assert result.fraction_inside == 1.0


def test_bad_input_names_track_field_and_index(cross):
    imap, _ = cross
    x = np.linspace(-30, -10, 6)
    y, yaw = np.zeros(6), np.zeros(6)
    with pytest.raises(MatchError, match=r"track 12: field y is not finite at index 3"):
        match_track(imap, x, np.where(np.arange(6) == 3, np.nan, y), yaw, track_id="12")
    with pytest.raises(MatchError, match="lengths differ"):
        match_track(imap, x, y[:5], yaw)
    with pytest.raises(MatchError, match="no points"):
        match_track(imap, [], [], [])
    with pytest.raises(MatchError, match="no lanelet within 6.0 m"):
        match_track(imap, x + 500.0, y, yaw, track_id="far")
    with pytest.raises(MatchError, match="field yaw is not numeric"):
        match_track(imap, x, y, ["a"] * 6)
    with pytest.raises(ValueError, match="sigma_offset_m"):
        MatchConfig(sigma_offset_m=0.0)


# ------------------------------------------------------------------------- EP0 real tracks

def test_ep0_tracks_fit_the_map(ep0_recording):
    recording, imap = ep0_recording
    vehicles = {t.agent_id: t for t in recording.vehicles()}
    report = map_fit_report(imap, vehicles)
    assert report["tracks"] == 49 and report["points"] == sum(len(t) for t in vehicles.values())
    assert report["illegal_route_transitions"] == 0
    # the vehicle's footprint overlaps its matched lanelet for >= 99 % of the points; the
    # centre itself is inside for >= 97 % (drivers cut corners, swing wide, straddle lines)
    assert report["fraction_footprint_overlap"] >= 0.99
    assert report["fraction_inside"] >= 0.97
    assert report["heading_agreement"] >= 0.95
    assert report["tasks"] == {"left-turn": 16, "right-turn": 18, "straight": 15}
    assert report == map_fit_report(imap, vehicles)  # deterministic
    # a game builder's matches (same config) give the same report without matching again
    builder = GameBuilder(recording, imap)
    matches = {vid: scene.match for vid, scene in builder.scenes.items()}
    assert set(matches) == set(vehicles)
    assert map_fit_report(imap, vehicles, builder.cfg.match, matches) == report
    first = matches[next(iter(matches))]  # and they are what it reads
    same = map_fit_report(imap, vehicles, builder.cfg.match, dict.fromkeys(matches, first))
    assert same["tasks"][first.task.value] == 49


def test_ep0_strict_inside_fraction_is_the_best_any_legal_route_gives(ep0_recording):
    """Why the issue's 99 % (centre points inside the matched lanelet) is out of reach on EP0.

    An oracle matcher runs the same Viterbi over *every* lanelet of the map with the same
    legal moves (stay, successor, lane change, skipped short successor), scoring only whether
    each point is inside its lanelet: no legal route can put more points inside.  On EP0 it
    puts exactly as many inside as the matcher, 97.5 %.  The 228 points left out (2.5 %),
    by where they are (matched lanelet -> lanelet containing the point):

    * 106 in the north arm's opposite lane: vehicles 25, 34 and 42 enter from an unmapped
      access east of it, across the northbound exit 30047, before their southbound approach
      30048 (87); vehicle 8 runs over the centre line into 30048 after turning onto 30047
      (19);
    * 63 cutting the north arm's left turn 30004 (southbound to eastbound) through the
      westbound 30037 and the west-to-north turn 30005 (vehicles 4, 26, 32, 33);
    * 24 of vehicle 7, which ends its track in the side street's approach lane 30056 (and
      the junction lanelets beside it) instead of its exit 30058;
    * 34 of wide or cut turns: 16 (30011 through 30000 / 30003 / 30008-30010, 30057), 34
      (30007 through 30005 / 30037), 48 (30005 through 30036);
    * 1 in no lanelet at all.

    Matching them would need moves between lanelets with no routing relation, which the
    routes may not contain; the footprint criterion (>= 99 %, above) is what holds.
    """
    from hiergame_planner.scene import matching
    recording, imap = ep0_recording
    cfg = MatchConfig()
    states = imap.ids.tolist()
    logt = matching._transition_matrix(imap, states, cfg)
    points = achieved = best = 0
    for track in recording.vehicles():
        result = match_track(imap, track.x, track.y, track.yaw, cfg, track_id=track.agent_id)
        inside = imap.contains(track.x, track.y)                     # (N, all lanelets)
        dist = imap.project(track.x, track.y, np.arange(len(states))).dist
        path, _ = matching._viterbi(-1000.0 * ~inside - 1e-3 * dist, logt)
        route = matching._route(imap, np.asarray(states)[path], cfg)
        assert audit_route(imap, route) == [], track.agent_id       # the oracle is legal too
        oracle = inside[np.arange(len(path)), path]
        points += len(path)
        achieved += int(result.inside.sum())
        best += int(oracle.sum())
        assert result.inside.sum() >= oracle.sum(), track.agent_id   # the matcher is optimal
    assert (points, achieved, best) == (9121, 8893, 8893)
    assert best / points < 0.99


def test_ep0_routes_are_legal_and_tasks_follow_geometry(ep0_recording):
    recording, imap = ep0_recording
    west_north = [i for i in imap.junction_lanelets if imap.turn(i) is Turn.LEFT
                  and abs(imap.lanelets[i].start_heading) < math.radians(30)
                  and abs(imap.lanelets[i].end_heading - math.pi / 2) < math.radians(30)]
    assert len(west_north) == 1
    takers = 0
    for track in recording.vehicles():
        result = match_track(imap, track.x, track.y, track.yaw, track_id=track.agent_id)
        # independent audit: every route step is a Lanelet2 successor or lane change
        for a, b in zip(result.route, result.route[1:]):
            assert imap.relation(a, b) in LEGAL_RELATIONS, (track.agent_id, a, b)
        # per-point ids appear in route order
        positions = [result.route.index(i) for i in result.lanelet_ids.tolist()]
        assert positions == sorted(positions)
        if west_north[0] in result.route:
            takers += 1
            assert result.task is Task.LEFT_TURN
    assert takers >= 3


def test_map_info_cli_reports_track_fit(ep0_recording, capsys):
    import json

    from hiergame_planner.cli import main as cli_main
    outputs = []
    for _ in range(2):
        assert cli_main(["map-info", "--dataset", "interaction:" + str(EP0), "--json"]) == 0
        outputs.append(capsys.readouterr().out)
    assert outputs[0] == outputs[1]  # byte-identical
    fit = json.loads(outputs[0])["track_fit"]
    assert fit["tracks"] == 49 and fit["illegal_route_transitions"] == 0
    assert cli_main(["map-info", "--dataset", "interaction:" + str(EP0), "--details"]) == 0
    text = capsys.readouterr().out
    assert "== track fit" in text and "-- conflicts (49)" in text
    assert cli_main(["map-info", "--dataset", "interaction:/nonexistent/dir"]) == 2
    assert "/nonexistent/dir" in capsys.readouterr().err


# ------------------------------------------------------------------- vectorised == textbook

def _textbook_viterbi(emission: np.ndarray, logt: np.ndarray) -> tuple[np.ndarray, float]:
    """The Viterbi recursion written out state by state (the first maximising predecessor
    kept), as the reference for the vectorised ``matching._viterbi``."""
    n, m = emission.shape
    delta = [float(v) for v in emission[0]]
    back = [[0] * m]
    for t in range(1, n):
        row, new = [], []
        for j in range(m):
            best_i = max(range(m), key=lambda i: (delta[i] + logt[i, j], -i))
            row.append(best_i)
            new.append(float(delta[best_i] + logt[best_i, j] + emission[t, j]))
        back.append(row)
        delta = new
    path = [max(range(m), key=lambda j: (delta[j], -j))]
    for t in range(n - 1, 0, -1):
        path.append(back[t][path[-1]])
    return np.array(path[::-1]), delta[path[0]]


def test_viterbi_equals_the_textbook_recursion_on_ep0_tracks(ep0_recording):
    """Path and log-score bit for bit, on the emissions and transitions of real tracks."""
    from hiergame_planner.scene import matching
    recording, imap = ep0_recording
    cfg = MatchConfig()
    for track in recording.vehicles()[:8]:
        x, y, yaw = track.x, track.y, track.yaw
        boxed = imap.near(x, y, cfg.candidate_radius_m)
        proj, inside = imap.project(x, y, boxed), imap.contains(x, y, boxed)
        emission = (-0.5 * (proj.dist / cfg.sigma_offset_m) ** 2
                    + cfg.heading_kappa * (np.cos(yaw[:, None] - proj.heading) - 1.0)
                    - cfg.outside_penalty * ~inside)
        logt = matching._transition_matrix(imap, imap.ids[boxed].tolist(), cfg)
        path, score = matching._viterbi(emission, logt)
        ref_path, ref_score = _textbook_viterbi(emission, logt)
        assert np.array_equal(path, ref_path) and score == ref_score, track.agent_id


def test_viterbi_breaks_ties_towards_the_first_state():
    """Equal scores everywhere: the first state wins at every step (as np.argmax)."""
    from hiergame_planner.scene import matching
    emission = np.zeros((5, 3))
    logt = np.zeros((3, 3))
    logt[2, 0] = -np.inf
    path, score = matching._viterbi(emission, logt)
    assert path.tolist() == [0, 0, 0, 0, 0] and score == 0.0
    assert np.array_equal(path, _textbook_viterbi(emission, logt)[0])
    emission[:, 2] = [0.0, 1.0, 1.0, 1.0, 1.0]
    path, score = matching._viterbi(emission, logt)
    assert path.tolist() == [0, 2, 2, 2, 2] and score == 4.0
