"""Each waiting manoeuvre stops where it means (issue 10, deliverable 3; paper table
``tab:l1_manvs``, DESIGN.md 5-6): hold-then-brake stops on a hand-built road, the stop points
of the builder on pinned EP0 scenes, and the ``identical_prototype_fraction`` of the games
summary (EP0 skips without the shared data)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from hiergame_planner import lattice as lat
from hiergame_planner.commands.games import GameSummary, identical_prototypes
from hiergame_planner.config import HorizonConfig
from hiergame_planner.lattice import DEFAULT_LATTICE, ManoeuvreTarget, RoutePath, StartState
from hiergame_planner.lattice.feasibility import stop_range
from hiergame_planner.lattice.late_stops import DelayedStops
from hiergame_planner.lattice.limits import RowLimits
from hiergame_planner.lattice.profiles import start_accel
from hiergame_planner.scene.builder import GameBuilder
from hiergame_planner.scene.rules import available_manoeuvres
from hiergame_planner.spec import AgentSpec, Manoeuvre, ManoeuvreKind as K, Mode

DT, STEPS = HorizonConfig().dt, HorizonConfig().n_steps
TOL = DEFAULT_LATTICE.stop_tolerance_m


@pytest.fixture(scope="module")
def straight() -> RoutePath:
    xy = np.column_stack([np.linspace(0.0, 200.0, 81), np.zeros(81)])
    return RoutePath.from_polyline(xy, 1.75, vehicle_width=1.8)


def test_far_stop_by_hand():
    """From 3 m/s at a0 = 0 under the normal limits (decel 2, jerk 0.9) the hardest brake is
    triangular with peak sqrt(J v) = 1.643 m/s^2 < 2: it lasts 2 sqrt(v / J) = 3.651 s and
    covers v t / 2 = 5.477 m; holding 3 m/s for the remaining 1.349 s first gives 9.523 m."""
    limits = DEFAULT_LATTICE.limits(Mode.NORMAL)
    d_min, d_max, d_near, d_far = stop_range(3.0, 0.0, limits, DEFAULT_LATTICE, 5.0)
    t_b = 2.0 * math.sqrt(3.0 / 0.9)
    assert d_min == pytest.approx(3.0 * t_b / 2.0, abs=1e-6)
    assert d_far == pytest.approx(3.0 * (5.0 - t_b) + 3.0 * t_b / 2.0, abs=1e-3)
    assert d_far == pytest.approx(9.523, abs=1e-3)
    # from rest there is nothing to hold: the vehicle stays where it is
    assert stop_range(0.0, 0.0, limits, DEFAULT_LATTICE, 5.0)[3] == pytest.approx(0.0)


@pytest.mark.parametrize("mode", list(Mode))
def test_a_stop_point_beyond_the_latest_immediate_stop_is_reached(straight, mode):
    """Two waits 7 m and 9 m ahead used to share the gentlest immediate stop (~7.5 m / less);
    now each prototype rests at its own point, at the horizon, within the mode's limits."""
    state = StartState(0.0, 0.0, 0.0, 3.0, 0.0)
    limits = DEFAULT_LATTICE.limits(mode)
    rests = []
    for at in (8.0, 9.0):
        r = lat.generate(straight, state, ManoeuvreTarget.stop(K.WAIT_FOR_ONCOMING, mode, at),
                         "S(1+B)")
        assert not r.dropped, r.drop_reason
        assert r.rest_s[0] == pytest.approx(at, abs=TOL)
        proto = r.trajectories[0]
        assert proto[-1, 4] == pytest.approx(0.0, abs=1e-9)          # terminal velocity zero
        assert proto[-1, 1] == pytest.approx(at, abs=TOL)
        accel = np.diff(proto[:, 4]) / DT
        assert -accel.min() <= limits.decel + 1e-6 and accel.max() <= 1e-9
        assert np.abs(np.diff(accel) / DT).max() <= limits.jerk + 1e-6
        if mode is Mode.AGGRESSIVE:
            assert -accel.min() >= 2.0 - 1e-6
        rests.append(proto)
    assert np.abs(rests[0] - rests[1]).max() > 0.5


@given(v0=st.floats(0.5, 8.0), a0=st.floats(-1.0, 1.0), frac=st.floats(0.0, 1.0),
       mode=st.sampled_from(list(Mode)))
def test_every_reachable_stop_point_is_reached_within_the_limits(straight, v0, a0, frac, mode):
    """Any stop point between the latest immediate stop and the farthest rest within the
    horizon: the prototype rests there by the horizon, and its own arrays (finite differences,
    as any consumer computes them) keep the mode's deceleration and jerk limits."""
    limits = DEFAULT_LATTICE.limits(mode)
    a_start = start_accel(v0, a0, limits)
    d_min, d_max, d_near, d_far = stop_range(v0, a_start, limits, DEFAULT_LATTICE, 5.0)
    lo = max(d_max, d_near)
    if not d_far > lo + 0.1:
        return  # nothing to hold for (fast vehicles under the normal jerk limit)
    at = lo + 0.05 + frac * (d_far - lo - 0.1)
    r = lat.generate(straight, StartState(0.0, 0.0, 0.0, v0, a0),
                     ManoeuvreTarget.stop(K.DECELERATE_TO_STOP, mode, at), "S(1)")
    proto = r.trajectories[0]
    assert r.rest_s[0] == pytest.approx(at, abs=TOL)
    assert proto[-1, 4] == pytest.approx(0.0, abs=1e-9) and proto[:, 4].min() >= 0.0
    accel = np.diff(proto[:, 4]) / DT
    assert -accel.min() <= limits.decel + 1e-6
    assert np.abs(np.diff(accel) / DT).max() <= limits.jerk + 1e-6
    assert not r.dropped or r.drop_codes == ("not-aggressive",), r.drop_reason


def test_hold_then_brake_profile_is_continuous():
    """The three phases join without jumps in s, v or a (a0 > 0 ramps down first)."""
    limits = RowLimits.of([DEFAULT_LATTICE.limits(Mode.NORMAL)])
    stops = DelayedStops.plan(3.0, 0.6, np.array([9.5]), limits, DEFAULT_LATTICE, 5.0)
    t = np.linspace(0.0, 5.0, 5001)[None, :]
    s, v, a = stops.at(t)
    assert stops.reach_distance[0] == pytest.approx(9.5, abs=1e-3)
    assert s[0, -1] == pytest.approx(9.5, abs=1e-3) and v[0, -1] == pytest.approx(0.0, abs=1e-6)
    step = 5.0 / 5000
    assert np.abs(np.diff(s[0]) - v[0, :-1] * step).max() < 1e-3
    assert np.abs(np.diff(v[0])).max() < 2.0 * step + 1e-9
    assert np.abs(np.diff(a[0])).max() <= 0.9 * step + 1e-9


def test_identical_prototypes_finds_exactly_the_equal_pairs():
    """Two manoeuvres whose prototypes agree within 1e-6 tie; 1e-3 apart they do not."""
    base = np.zeros((1, STEPS, 5))
    base[0, :, 0] = np.arange(STEPS) * DT
    other = base.copy()
    other[0, -1, 1] += 1e-3
    mans = (Manoeuvre(K.WAIT_FOR_ONCOMING, Mode.NORMAL), Manoeuvre(K.DECELERATE_TO_STOP,
                                                                   Mode.NORMAL),
            Manoeuvre(K.PROCEED_TURN, Mode.NORMAL))
    agent = AgentSpec(1, mans, (base, base + 5e-7, other), 4.5, 1.8, mans[0])
    assert identical_prototypes(agent) == [(mans[0], mans[1])]


# ----------------------------------------------------------------------------- EP0 scenes

def _stops(builder: GameBuilder, frame: int, sid: str):
    """(view, s0, path, {kind: (stop_at, rest)}) of the normal-mode stop manoeuvres."""
    scene = builder.frame_scene(frame)
    view = scene.view(sid)
    wanted = available_manoeuvres(view.predicates)
    res = builder._lattice(scene, view, wanted, ["S(1+B)"])
    path = builder._path(view.situation)
    s0 = float(path.project([view.situation.x], [view.situation.y])[0][0])
    out = {m.kind: (res[m]["S(1+B)"].target.stop_at, float(res[m]["S(1+B)"].rest_s[0]))
           for m in wanted if m.mode is Mode.NORMAL and m.kind in lat.STOP_KINDS
           and not res[m]["S(1+B)"].dropped}
    return scene, view, s0, path, out


@pytest.fixture(scope="module")
def ep0_builder(ep0_scene):
    recording, imap = ep0_scene
    return GameBuilder(recording, imap)


def test_ep0_stop_line_and_lead(ep0_builder):
    """t = 57 s, subject 19 (2.7 m/s) behind lead 15: wait-for-lead-to-cross rests behind the
    lead (its rear's comfortable rest minus ``lead_gap_m``), 4.4 m before the stop line (front
    ``stop_margin_m`` before the junction entry).  No wait stops inside its lead, so
    decelerate-to-stop, whose line lies past the lead, is capped at the same point."""
    b, cfg = ep0_builder, ep0_builder.cfg
    scene, view, s0, path, stops = _stops(b, 570, "19")
    sit, half = view.situation, view.situation.length / 2.0
    entry = b._entry_point(path, sit)
    line = entry - half - cfg.stop_margin_m
    lead = scene.situations[view.lead]
    assert view.lead == "15"
    lead_s = float(path.project([lead.x], [lead.y])[0][0])
    behind = lead_s - lead.length / 2.0 + lead.v ** 2 / (2 * cfg.state.comfortable_decel) \
        - cfg.lead_gap_m - half
    wflc_at, wflc_rest = stops[K.WAIT_FOR_LEAD_TO_CROSS]
    assert wflc_at == pytest.approx(behind, abs=1e-9)
    assert wflc_rest == pytest.approx(wflc_at, abs=TOL)
    assert wflc_at < line - 4.0
    dts_at, dts_rest = stops[K.DECELERATE_TO_STOP]
    assert dts_at == pytest.approx(behind, abs=1e-9)
    assert dts_rest == pytest.approx(dts_at, abs=TOL)


def test_ep0_conflict_point_inside_the_junction(ep0_builder):
    """t = 196 s, subject 49 (4.0 m/s, no lead): wait-for-oncoming pulls past the stop line
    into the junction and rests ``conflict_clearance_m`` (front) before the conflict point;
    decelerate-to-stop rests at the line, 3 m earlier."""
    b, cfg = ep0_builder, ep0_builder.cfg
    scene, view, s0, path, stops = _stops(b, 1960, "49")
    half = view.situation.length / 2.0
    # the builder's conflict target: the point less the clearance, plus the margin it takes off
    point = b._conflict_point(path, view) + cfg.conflict_clearance_m - cfg.stop_margin_m
    wfo_at, wfo_rest = stops[K.WAIT_FOR_ONCOMING]
    assert wfo_at == pytest.approx(point - cfg.conflict_clearance_m - half, abs=1e-9)
    assert wfo_rest == pytest.approx(wfo_at, abs=TOL)
    dts_at, dts_rest = stops[K.DECELERATE_TO_STOP]
    assert dts_rest == pytest.approx(dts_at, abs=TOL)
    assert wfo_rest > dts_rest + 3.0 and wfo_rest + half > b._entry_point(path, view.situation)


def test_ep0_crosswalk(ep0_builder):
    """t = 184 s, subject 49 (3.4 m/s): wait-for-pedestrian rests with its front
    ``stop_margin_m`` before the relevant pedestrian's crosswalk."""
    b, cfg = ep0_builder, ep0_builder.cfg
    scene, view, s0, path, stops = _stops(b, 1840, "49")
    half = view.situation.length / 2.0
    cross = b._crosswalk_point(path, view)
    wfp_at, wfp_rest = stops[K.WAIT_FOR_PEDESTRIAN]
    assert wfp_at == pytest.approx(cross - half - cfg.stop_margin_m, abs=1e-9)
    assert wfp_rest == pytest.approx(wfp_at, abs=TOL)


def _fraction(builder: GameBuilder, frames) -> tuple[dict, int, int]:
    acc, n, hits, twins = GameSummary(), 0, 0, 0  # the builder runs the default configuration
    for f in frames:
        for g in builder.games_at(f):
            acc.add(g)
            n += 1
            hits += bool(identical_prototypes(g.specs["S(1)"].agents[0]))
            twins += any(d.agent_id == g.meta.subject_id and "coincides" in d.codes
                         for d in g.meta.dropped)
    out = acc.result({"fraction_inside": 1.0, "fraction_footprint_overlap": 0.0,
                      "illegal_route_transitions": 0}, 0.0)
    assert out["coinciding_fraction"] == pytest.approx(twins / max(n, 1), abs=1e-6)
    return out, n, hits


def test_ep0_identical_prototype_fraction(ep0_builder):
    """The summary key counts the games with a tie, recomputed from the games of a stretch of
    EP0 with queues and moving waits."""
    out, n, hits = _fraction(ep0_builder, range(500, 700, 10))
    assert n > 20 and out["identical_prototype_games"] == hits
    assert hits <= 0.05 * n                         # issue 10's target (EP0 whole: 0 of 447)
    assert out["identical_prototype_fraction"] == pytest.approx(hits / n, abs=1e-6)
    assert sum(out["identical_prototype_pairs"].values()) >= hits


def test_default_identical_prototype_fraction(tmp_path_factory):
    """The key on the default scenario, recomputed from the games."""
    from hiergame_planner.scene import IntersectionMap, MapConfig
    from hiergame_data.catalog import open_dataset
    recording = open_dataset("default")
    imap = IntersectionMap.load(recording.map_path, MapConfig(origin=tuple(recording.map_origin)))
    builder = GameBuilder(recording, imap)
    out, n, hits = _fraction(builder, range(1500, 1560, 10))
    assert n > 0 and out["identical_prototype_games"] == hits
    assert hits <= 0.05 * n                         # issue 10's target (default whole: 0)
    assert out["identical_prototype_fraction"] == pytest.approx(hits / n, abs=1e-6)
    assert out["identical_prototype_stationary"] <= hits


# ----------------------------------------------------------------------------- twins

def _proto(v: float) -> np.ndarray:
    """A one-line prototype (t, x, y, yaw, v) at constant speed v."""
    out = np.zeros((STEPS, 5))
    out[:, 0] = np.arange(STEPS) * DT
    out[:, 1] = v * out[:, 0]
    out[:, 4] = v
    return out


def test_distinct_manoeuvres_keeps_the_first_by_priority():
    """Hand-checked: a left turner with a conflicting vehicle with right of way; decelerate-
    to-stop and wait-for-oncoming stop at the same place (both points out of reach), the turn
    differs.  R(X) is wait-for-oncoming ("turning, conflicting vehicle with right of way"), so
    it stays and decelerate-to-stop leaves A_{i,1} as its twin; 1e-3 apart nothing is dropped."""
    from hiergame_planner.scene.builder import distinct_manoeuvres
    from hiergame_planner.scene.rules import Pred, rule_manoeuvre
    mans = [Manoeuvre(K.DECELERATE_TO_STOP), Manoeuvre(K.WAIT_FOR_ONCOMING),
            Manoeuvre(K.PROCEED_TURN)]
    preds = {Pred.TURNING, Pred.CONFLICT_WITH_ROW, Pred.BEFORE_JUNCTION}
    assert rule_manoeuvre(preds) == mans[1]
    kept, same = distinct_manoeuvres(mans, [_proto(0.0), _proto(0.0), _proto(3.0)], preds)
    assert kept == mans[1:] and same == [(mans[0], mans[1])]
    near = _proto(0.0)
    near[-1, 1] += 1e-3
    assert distinct_manoeuvres(mans, [_proto(0.0), near, _proto(3.0)], preds) == (mans, [])


@given(speeds=st.lists(st.sampled_from([0.0, 1.0, 2.0]), min_size=1, max_size=6),
       preds=st.sets(st.sampled_from(["turning", "has_lead", "lead_in_junction", "stopped",
                                      "conflict_with_row", "pedestrian", "signal_red",
                                      "stop_line_ahead", "before_junction"])))
def test_distinct_manoeuvres_against_brute_force(speeds, preds):
    """Property: the kept prototypes are pairwise different, one per distinct prototype, and
    each dropped manoeuvre equals a kept one that comes earlier in the shared priority."""
    from hiergame_planner.scene.builder import distinct_manoeuvres
    from hiergame_planner.scene.rules import priority
    kinds = list(K)[:len(speeds)]
    mans = [Manoeuvre(k) for k in kinds]
    protos = [_proto(v) for v in speeds]
    kept, same = distinct_manoeuvres(mans, protos, preds)
    speed_of = dict(zip(mans, speeds))
    assert len(kept) == len(set(speeds)) and len({speed_of[m] for m in kept}) == len(kept)
    order = priority(preds)
    for gone, twin in same:
        assert twin in kept and speed_of[gone] == speed_of[twin]
        assert order.index(twin.kind) < order.index(gone.kind)
    assert sorted(map(str, kept + [g for g, _ in same])) == sorted(map(str, mans))


def test_ep0_waits_beyond_reach_coincide_and_one_stays(ep0_builder):
    """t = 3 s, subject 4 at 0.89 m/s: the stop line is 11 m and the conflict point 21 m ahead,
    but from 0.89 m/s it can roll at most 3.6 m and rest within 5 s (normal limits), so both
    waits stop there.  Only R(X)'s kind stays; the other is dropped as its twin."""
    game = next(g for g in ep0_builder.games_at(30) if g.meta.subject_id == 4)
    meta = game.meta
    twins = [d for d in meta.dropped if d.agent_id == 4 and d.codes == ("coincides",)]
    kinds = {m.kind for m in meta.available[0]}
    assert meta.rules[0].kind in kinds
    assert {d.manoeuvre.kind for d in twins} & {K.DECELERATE_TO_STOP, K.WAIT_FOR_ONCOMING}
    assert len(kinds & {K.DECELERATE_TO_STOP, K.WAIT_FOR_ONCOMING}) == 1
    assert all(d.reason.startswith("same trajectory as ") for d in twins)
    assert not identical_prototypes(game.specs["S(1)"].agents[0])
