"""The nearest labeller (DESIGN.md 9): properties on synthetic tracks and trajectories, the one
shared priority order, and hand-checked waiting labels on EP0 and on the default scenario.

The speed-rule method (kept for comparison) is tested in test_observed.py.
"""
from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, strategies as st

from hiergame_planner.config import Config, HorizonConfig
from hiergame_planner.observed import (WAITING, LabelContext, LabelsConfig, ObservedError,
                                       agent_samples, compare_labels, nearest, observe,
                                       trajectory_distances)
from hiergame_planner.scene import Task
from hiergame_planner.scene.rules import ALL_MANOEUVRES, Pred, priority, rule_candidates, \
    rule_manoeuvre, available_manoeuvres
from hiergame_planner.spec import Manoeuvre, ManoeuvreKind as K, Mode

N, A = Mode.NORMAL, Mode.AGGRESSIVE
H = HorizonConfig()
REL = np.arange(H.n_steps) * H.dt


def _track(speed_fn, duration=12.0, dt=0.1, yaw=0.3, agent_id="7"):
    """A straight track at heading ``yaw`` with the speed profile v(t)."""
    t = np.round(np.arange(0.0, duration + 1e-9, dt), 10)
    v = np.asarray([max(speed_fn(x), 0.0) for x in t], dtype=float)
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    return SimpleNamespace(agent_id=agent_id, t=t, x=10 + dist * math.cos(yaw),
                           y=-5 + dist * math.sin(yaw), yaw=np.full(len(t), yaw), v=v)


def _trajectory(speeds, x0=0.0, yaw=0.3) -> np.ndarray:
    """One (n_steps, 5) trajectory along heading ``yaw`` with the given speed per step."""
    v = np.asarray(speeds, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * H.dt)])
    return np.column_stack([REL, x0 + s * math.cos(yaw), s * math.sin(yaw), np.full_like(v, yaw),
                            v])


def _stop(v0, t_stop):
    """Speeds of a linear stop from v0 reaching 0 at t_stop [s], then standing."""
    return np.maximum(v0 * (1 - REL / t_stop), 0.0)


def _observed(track, t0=2.0):
    return observe(track, t0, LabelContext(Task.STRAIGHT), config=LabelsConfig(
        method="speed-rule")).trajectory


# ---------------------------------------------------------------------------- properties

@st.composite
def _fast_profile(draw):
    """A speed profile that never drops below 2 m/s (piecewise linear over 12 s)."""
    knots = draw(st.lists(st.floats(2.0, 15.0), min_size=2, max_size=6))
    times = np.linspace(0.0, 12.0, len(knots))
    return lambda t: float(np.interp(t, times, knots))


@given(profile=_fast_profile(), kinds=st.sets(st.sampled_from(sorted(WAITING, key=str)),
                                               min_size=1),
       moving=st.sampled_from([K.PROCEED_TURN, K.TRACK_SPEED, K.FOLLOW_LEAD,
                               K.FOLLOW_LEAD_INTO_INTERSECTION]),
       offset=st.floats(-3.0, 3.0), preds=st.sets(st.sampled_from(list(Pred))))
def test_a_track_that_never_slows_below_2_mps_is_never_waiting(profile, kinds, moving, offset,
                                                                preds):
    """Even when a waiting manoeuvre's sample IS the observed track (distance 0) and the
    priority prefers it, a track that does not slow towards a stop is not labelled waiting."""
    track = _track(profile)
    obs = _observed(track)
    assert obs[:, 4].min() >= 2.0 - 1e-9
    available = tuple(Manoeuvre(k, N) for k in sorted(kinds, key=str)) + (Manoeuvre(moving, N),)
    samples = [np.stack([obs, _trajectory(_stop(obs[0, 4], 3.0))]) for _ in kinds]
    samples.append(np.stack([_trajectory(np.clip(obs[:, 4] + offset, 0, None))]))
    ctx = LabelContext(Task.LEFT_TURN, available=available, predicates=preds)
    action = observe(track, 2.0, ctx, samples=samples)
    assert action.manoeuvre is not None and action.manoeuvre.kind not in WAITING
    assert action.manoeuvre.kind is moving and action.nearest == action.manoeuvre


@given(data=st.data(), m=st.integers(11, 51))
def test_distance_equals_brute_force(data, m):
    """D_k of the module docstring, computed with explicit loops."""
    cfg = LabelsConfig(position_scale_m=data.draw(st.floats(0.5, 5.0)),
                       speed_scale_mps=data.draw(st.floats(0.2, 3.0)))
    draws = st.lists(st.floats(0.0, 12.0), min_size=H.n_steps, max_size=H.n_steps)
    obs = _trajectory(data.draw(draws))[:m]
    trajs = np.stack([_trajectory(data.draw(draws), yaw=data.draw(st.floats(-3, 3)))
                      for _ in range(data.draw(st.integers(1, 4)))])
    got = trajectory_distances(obs, trajs, cfg)
    for k, traj in enumerate(trajs):
        s_o = s_t = 0.0
        total = 0.0
        for j in range(m):
            if j:
                s_o += math.dist(obs[j, 1:3], obs[j - 1, 1:3])
                s_t += math.dist(traj[j, 1:3], traj[j - 1, 1:3])
            total += ((s_t - s_o) / cfg.position_scale_m) ** 2 + \
                ((traj[j, 4] - obs[j, 4]) / cfg.speed_scale_mps) ** 2
        assert got[k] == pytest.approx(math.sqrt(total / m), rel=1e-9, abs=1e-9)


def test_a_stopping_track_takes_the_nearest_kind_and_its_mode():
    """A car stopping from 8 m/s within 3 s: the stop sample is nearest (decelerate-to-stop),
    and its peak |a| of 8/3 = 2.67 m/s^2 >= 2 makes it aggressive; with only the normal mode
    available it keeps the kind in the other mode."""
    track = _track(lambda t: 8.0 * min(max(1 - (t - 2.0) / 3.0, 0.0), 1.0))
    stop, keep = _trajectory(_stop(8.0, 3.0)), _trajectory(np.full(H.n_steps, 8.0))
    both = (Manoeuvre(K.DECELERATE_TO_STOP, A), Manoeuvre(K.DECELERATE_TO_STOP, N),
            Manoeuvre(K.TRACK_SPEED, N))
    samples = [stop[None], _trajectory(_stop(8.0, 4.5))[None], keep[None]]
    action = observe(track, 2.0, LabelContext(Task.STRAIGHT, available=both), samples=samples)
    assert action.manoeuvre == Manoeuvre(K.DECELERATE_TO_STOP, A) and not action.remapped
    assert action.peak_accel == pytest.approx(8 / 3, rel=1e-6)
    assert action.min_speed == 0.0 and action.distance == pytest.approx(0.0, abs=0.02)
    normal_only = both[1:]
    action = observe(track, 2.0, LabelContext(Task.STRAIGHT, available=normal_only),
                     samples=samples[1:])
    assert action.manoeuvre == Manoeuvre(K.DECELERATE_TO_STOP, N) and action.remapped
    assert action.raw == Manoeuvre(K.DECELERATE_TO_STOP, A)
    # both labels are kept: the speed rule sees 8 -> 5.33 m/s in the first second (a wait,
    # on an approach: decelerate-to-stop, aggressive by |dv| >= 2)
    assert action.speed_rule == Manoeuvre(K.DECELERATE_TO_STOP, N) or action.speed_rule.kind \
        is K.DECELERATE_TO_STOP
    assert action.method == "nearest"


def test_only_waiting_kinds_left_for_a_moving_track_is_no_label():
    track = _track(lambda t: 5.0)
    avail = (Manoeuvre(K.WAIT_FOR_ONCOMING, N),)
    action = observe(track, 2.0, LabelContext(Task.LEFT_TURN, available=avail),
                     samples=[_trajectory(_stop(5.0, 3.0))[None]])
    assert action.manoeuvre is None and not action.complete
    assert "only waiting manoeuvres" in action.reason and action.speed_rule is not None


def test_nearest_needs_one_sample_set_per_manoeuvre():
    track = _track(lambda t: 5.0)
    ctx = LabelContext(Task.LEFT_TURN, available=(Manoeuvre(K.PROCEED_TURN, N),))
    with pytest.raises(ObservedError, match="needs the agent's lattice trajectories"):
        observe(track, 2.0, ctx)
    with pytest.raises(ObservedError, match="2 trajectory sets for 1 available"):
        observe(track, 2.0, ctx, samples=[np.zeros((1, 51, 5))] * 2)
    with pytest.raises(ObservedError, match="same"):
        agent_samples([(np.zeros((1, 51, 5)),), ()])
    both = agent_samples([(np.zeros((1, 51, 5)),), (np.ones((3, 51, 5)),)])
    assert both[0].shape == (4, 51, 5)


def test_an_agent_whose_data_ends_is_labelled_over_the_covered_part():
    """Past the data (not the subject: its game is excluded) the label uses what is there."""
    track = _track(lambda t: 6.0 - 1.5 * max(t - 2.0, 0.0), duration=5.0)   # stops at 6 s
    avail = (Manoeuvre(K.DECELERATE_TO_STOP, N), Manoeuvre(K.TRACK_SPEED, N))
    samples = [_trajectory(_stop(6.0, 4.0))[None], _trajectory(np.full(H.n_steps, 6.0))[None]]
    action = observe(track, 2.0, LabelContext(Task.STRAIGHT, available=avail), samples=samples)
    assert action.past_data and action.trajectory is None
    assert action.manoeuvre == Manoeuvre(K.TRACK_SPEED, N)   # 6 -> 1.5 m/s: not yet stopping
    assert action.min_speed == pytest.approx(1.5)


# ---------------------------------------------------------------------------- priority

def test_priority_is_a_total_order_whose_firing_part_is_rx():
    for preds in ([], [Pred.TURNING], [Pred.TURNING, Pred.HAS_LEAD, Pred.LEAD_IN_JUNCTION],
                  [Pred.SIGNAL_RED, Pred.STOP_LINE_AHEAD, Pred.STOPPED, Pred.TURNING]):
        order = priority(preds)
        assert sorted(k.value for k in order) == sorted(k.value for k in K)
        firing = priority(preds, firing_only=True)
        assert order[:len(firing)] == firing
        # the fallbacks are the firing kinds still in A_{i,1} (at rest: one wait, COINCIDING)
        avail = available_manoeuvres(preds)
        assert rule_candidates(preds) == tuple(Manoeuvre(k, N) for k in firing
                                               if Manoeuvre(k, N) in avail)
        assert rule_candidates(preds)[0].kind is firing[0]
        assert rule_manoeuvre(preds).kind is order[0]


ALL_WAY_WITH_LEAD = {Pred.TURNING, Pred.HAS_LEAD, Pred.LEAD_IN_JUNCTION, Pred.LEAD_NOT_CLEAR,
                     Pred.ALL_WAY_STOP, Pred.STOP_LINE_AHEAD, Pred.BEFORE_JUNCTION}


@pytest.mark.parametrize("stopped_before, expected", [
    (False, K.DECELERATE_TO_STOP),        # all-way stop: stop at the line first
    (True, K.WAIT_FOR_LEAD_TO_CROSS),     # has stopped there: now the lead decides
])
def test_tie_break_and_rx_agree_at_an_all_way_stop_with_a_lead(stopped_before, expected):
    """The old labeller put the lead first (wait-for-lead-to-cross) while R(X) stops at the
    all-way stop line first; the stop trajectories of the two kinds are the same here, so the
    shared priority decides, and it gives R(X)'s kind."""
    preds = ALL_WAY_WITH_LEAD | ({Pred.HAS_STOPPED} if stopped_before else set())
    kinds = (K.WAIT_FOR_ONCOMING, K.PROCEED_TURN, K.DECELERATE_TO_STOP,
             K.WAIT_FOR_LEAD_TO_CROSS, K.FOLLOW_LEAD_INTO_INTERSECTION)
    avail = tuple(Manoeuvre(k, N) for k in kinds)
    stop = _trajectory(_stop(3.0, 2.5))
    go = _trajectory(np.full(H.n_steps, 3.0))
    samples = [stop[None], go[None], stop[None], stop[None], go[None]]
    track = _track(lambda t: 3.0 * min(max(1 - (t - 2.0) / 2.5, 0.0), 1.0))
    ctx = LabelContext(Task.RIGHT_TURN, has_lead=True, on_entry_lane=True, available=avail,
                       predicates=preds)
    action = observe(track, 2.0, ctx, samples=samples)
    assert action.manoeuvre == Manoeuvre(expected, N) == rule_manoeuvre(preds)
    assert action.speed_rule == Manoeuvre(K.WAIT_FOR_LEAD_TO_CROSS, N)   # the old order


def test_near_ties_within_the_tolerance_follow_the_priority():
    preds = {Pred.SIGNAL_RED, Pred.STOP_LINE_AHEAD, Pred.BEFORE_JUNCTION}   # red ahead: DTS
    avail = (Manoeuvre(K.DECELERATE_TO_STOP, N), Manoeuvre(K.WAIT_ON_RED, N),
             Manoeuvre(K.TRACK_SPEED, N))
    track = _track(lambda t: 5.0 * min(max(1 - (t - 2.0) / 3.0, 0.0), 1.0))
    samples = [_trajectory(_stop(5.0, 3.04))[None], _trajectory(_stop(5.0, 3.0))[None],
               _trajectory(np.full(H.n_steps, 5.0))[None]]
    ctx = LabelContext(Task.STRAIGHT, at_red=True, available=avail, predicates=preds)
    near = observe(track, 2.0, ctx, samples=samples)
    assert near.manoeuvre.kind is K.DECELERATE_TO_STOP            # wait-on-red is nearer ...
    strict = observe(track, 2.0, ctx, config=LabelsConfig(tie_tolerance=0.0), samples=samples)
    assert strict.manoeuvre.kind is K.WAIT_ON_RED                 # ... by 0.04 < 0.05


def test_compare_labels_counts_by_kind():
    a, b = Manoeuvre(K.PROCEED_TURN, N), Manoeuvre(K.WAIT_FOR_ONCOMING, N)
    out = compare_labels([(a, a), (a, b), (b, b), (Manoeuvre(K.PROCEED_TURN, A), str(a)),
                          (a, None)])
    assert out["n"] == 4 and out["label"] == {"proceed-turn": 3, "wait-for-oncoming": 1}
    assert out["speed_rule"] == {"proceed-turn": 2, "wait-for-oncoming": 2}
    assert out["fraction_equal"] == 0.5 and out["fraction_equal_kind"] == 0.75
    assert out["by_kind"] == {"proceed-turn": round(2 / 3, 4), "wait-for-oncoming": 1.0}
    # counted pairs (``hiergame games`` keeps a Counter, not one pair per agent): the same
    from collections import Counter
    pairs = [(a, a), (a, b), (b, b), (Manoeuvre(K.PROCEED_TURN, A), str(a)), (a, None)]
    assert compare_labels(Counter(pairs * 3)) == {**out, "n": 12, "label": {
        "proceed-turn": 9, "wait-for-oncoming": 3}, "speed_rule": {
        "proceed-turn": 6, "wait-for-oncoming": 6}}


def test_labels_config_is_checked():
    assert LabelsConfig().method == "nearest" == Config().labels.method  # the default
    with pytest.raises(ValueError, match="labels.method"):
        LabelsConfig(method="closest")
    with pytest.raises(ValueError, match="labels.position_scale_m"):
        LabelsConfig(position_scale_m=0.0)
    with pytest.raises(ValueError, match="labels.wait_max_speed"):
        LabelsConfig(wait_max_speed=-1.0)
    assert len(ALL_MANOEUVRES) == 18


# ---------------------------------------------------------------------------- real data

def _label(builder, t: float, agent: str):
    """(label, speed-rule label, rule, context, observed 5 s track) of agent at time t."""
    for game in builder.games_at(int(round(t * 10))):
        ids = [str(a) for a in game.meta.agent_ids]
        if agent in ids:
            k = ids.index(agent)
            m = game.meta
            return (m.observed_manoeuvres[k], m.observed_speed_rule[k], m.rules[k],
                    m.label_contexts[k], m.observed_trajectories[k])
    raise AssertionError(f"agent {agent} is in no game at t={t}")


@pytest.fixture(scope="module")
def ep0_builder(ep0_scene):
    from hiergame_planner.scene.builder import GameBuilder
    recording, imap = ep0_scene
    return GameBuilder(recording, imap, Config().builder)


#: EP0 (all-way stop), checked on the track numbers (speed every 0.5 s over the horizon).
EP0_CASES = [
    # left turner 16 at t=50: 1.90 1.32 0.86 0.46 0.00 ... m/s, a conflicting vehicle has right
    # of way; wait-for-oncoming (0.22) is far nearer than proceed-turn (2.36)
    (50, "16", K.WAIT_FOR_ONCOMING, K.WAIT_FOR_ONCOMING, {Pred.CONFLICT_WITH_ROW}, 0.0),
    # right turner 12 at t=39 behind a lead still in the junction: 0.61 0.24 0.00 (2.5 s
    # standing) 0.24 0.75 1.51; its stop samples tie (wait-for-oncoming = wait-for-lead-to-
    # cross = 0.43), the priority ("lead still turning") picks wait-for-lead-to-cross
    (39, "12", K.WAIT_FOR_LEAD_TO_CROSS, K.WAIT_FOR_LEAD_TO_CROSS,
     {Pred.HAS_LEAD, Pred.LEAD_IN_JUNCTION}, 0.0),
    # straight-through 5 at t=9 (a player of 4's game): 6.42 5.78 4.94 3.93 2.81 1.72 0.81
    # 0.27 0.00 at the all-way stop line; decelerate-to-stop 0.16 vs track-speed 4.66
    (9, "5", K.DECELERATE_TO_STOP, K.DECELERATE_TO_STOP, {Pred.ALL_WAY_STOP}, 0.0),
    # right turner 14 at t=46 approaching the all-way stop behind a lead: 1.53 1.52 1.69 1.90
    # 1.91 1.57 0.99 0.44 0.00; its stop prototypes coincide (both points beyond its reach), so
    # only R(X)'s decelerate-to-stop stays in A_{i,1} (builder.distinct_manoeuvres) and the
    # old speed rule's wait-for-lead-to-cross (lead first) is remapped onto it
    (46, "14", K.DECELERATE_TO_STOP, K.DECELERATE_TO_STOP,
     {Pred.ALL_WAY_STOP, Pred.HAS_LEAD}, 0.0),
    # left turner 22 at t=71 standing (0.00 for 1.5 s, then 0.14 ... 1.30) with a relevant
    # pedestrian: wait-for-pedestrian (ties broken by "relevant pedestrian")
    (71, "22", K.WAIT_FOR_PEDESTRIAN, K.WAIT_FOR_PEDESTRIAN, {Pred.PEDESTRIAN}, 0.0),
]


@pytest.mark.parametrize("t, agent, kind, old, why, vmin", EP0_CASES)
def test_ep0_waiting_labels_are_hand_checked(ep0_builder, t, agent, kind, old, why, vmin):
    label, speed_rule, rule, ctx, traj = _label(ep0_builder, t, agent)
    assert label.kind is kind and speed_rule.kind is old
    assert why <= {Pred(p) for p in ctx.predicates}
    assert traj[:, 4].min() == pytest.approx(vmin, abs=0.01)
    assert rule.kind is kind                      # R(X) agrees in every one of these cases


def test_ep0_waiting_labels_really_slow_to_a_stop(ep0_builder):
    """At the two planning steps of test_builder, every waiting label stops (<= 0.5 m/s)."""
    for frame in (600, 290):
        for game in ep0_builder.games_at(frame):
            for man, traj in zip(game.meta.observed_manoeuvres, game.meta.observed_trajectories):
                if man is not None and traj is not None and man.kind in WAITING:
                    assert traj[:, 4].min() <= 0.5


@pytest.fixture(scope="module")
def default_scene():
    from hiergame_planner.scene.lanelet_map import IntersectionMap
    from hiergame_data.catalog import open_dataset
    recording = open_dataset("default")
    core = Config()
    imap = IntersectionMap.load(recording.map_path, dataclasses.replace(
        core.map, origin=tuple(recording.map_origin)))
    return recording, imap


def _default_builder(default_scene, start, end):
    from hiergame_planner.scene.builder import GameBuilder
    recording, imap = default_scene
    return GameBuilder(recording.window(start, end), imap, Config().builder)


#: The default scenario (signalized), windows long enough for every track's matching.
DEFAULT_CASES = [
    # left turner 13 standing at its red stop line (0.02, then 0.01 m/s for 5 s): the stop
    # samples tie, "stopped at red" gives wait-on-red
    ((0, 60), 1, "13", K.WAIT_ON_RED, K.WAIT_ON_RED, {Pred.SIGNAL_RED, Pred.STOPPED}),
    # straight-through 18 braking for red: 5.58 4.65 3.74 2.89 2.13 1.48 0.96 0.58 0.32 0.16
    # 0.07; wait-on-red (0.198) and decelerate-to-stop (0.216) are a near-tie and "red ahead"
    # (not yet stopped) gives decelerate-to-stop
    ((0, 60), 2, "18", K.DECELERATE_TO_STOP, K.DECELERATE_TO_STOP, {Pred.SIGNAL_RED}),
    # left turner 53 in the junction on green yielding to oncoming traffic with right of way:
    # 3.69 3.09 2.46 1.85 1.31 0.88 0.55 0.33 0.19 0.11 0.06; wait-for-oncoming 0.17 vs
    # proceed-turn 4.20
    ((75, 115), 94, "53", K.WAIT_FOR_ONCOMING, K.WAIT_FOR_ONCOMING,
     {Pred.SIGNAL_GREEN, Pred.IN_JUNCTION, Pred.CONFLICT_WITH_ROW}),
]


@pytest.mark.parametrize("window, t, agent, kind, old, why", DEFAULT_CASES)
def test_default_scenario_waiting_labels_are_hand_checked(default_scene, window, t, agent, kind,
                                                          old, why):
    label, speed_rule, rule, ctx, traj = _label(_default_builder(default_scene, *window), t,
                                                agent)
    assert label.kind is kind and speed_rule.kind is old and rule.kind is kind
    assert why <= {Pred(p) for p in ctx.predicates}
    assert traj[:, 4].min() <= 0.1


def test_games_cli_prints_both_label_distributions(ep0_dir, capsys):
    import json

    from hiergame_planner.cli import main as cli_main
    name = f"interaction:{ep0_dir}"
    assert cli_main(["games", "--dataset", name, "--json", "--start", "46", "--end", "50",
                     "--workers", "1"]) == 0
    out = json.loads(capsys.readouterr().out)["label_method_agreement"]
    assert out["n"] == sum(out["label"].values()) == sum(out["speed_rule"].values()) > 0
    assert 0.0 <= out["fraction_equal"] <= out["fraction_equal_kind"] <= 1.0
    assert out["label"].get("decelerate-to-stop", 0) >= 1          # 14 at t=46, above
    assert cli_main(["games", "--dataset", name, "--start", "46", "--end", "46",
                     "--workers", "1"]) == 0
    assert "label method agreement" in capsys.readouterr().out


def test_report_labels_section_is_hand_checkable():
    import pandas as pd

    from hiergame_planner.estimation.errors import LABEL_COLUMNS
    from hiergame_planner.report import labels_section
    rows = [("g1", 1.0, 0, "4", "proceed-turn (normal)", "proceed-turn (normal)",
             "proceed-turn (normal)"),
            ("g2", 2.0, 0, "4", "proceed-turn (normal)", "wait-for-oncoming (normal)",
             "proceed-turn (normal)"),
            ("g3", 3.0, 0, "4", "wait-for-oncoming (normal)", "wait-for-oncoming (aggressive)",
             "wait-for-oncoming (normal)")]
    text = "\n".join(labels_section(pd.DataFrame(rows, columns=list(LABEL_COLUMNS))))
    assert "## Labels" in text and "of 3 labelled agents" in text
    assert "Equal labels: 33% (same kind: 67%)" in text
    assert "| proceed-turn | 2 | 1 | 50% |" in text
    assert "| wait-for-oncoming | 1 | 2 | 100% |" in text


# ------------------------------------------------------------ waiting over the planning period

@pytest.mark.parametrize("speeds, expected", [
    ([0.0] * 11 + [3.0] * 40, True),          # at rest through the period, off at 1.1 s
    ([0.0] * 5 + [1.0] * 46, False),          # at rest at t0, on its way at 0.5 s
    ([4.0] * 20 + [0.0] * 31, None),          # moving, at rest from 2 s: either
    ([4.0] * 51, False),                      # never at rest
])
def test_executes_wait_reads_the_planning_period_of_a_vehicle_at_rest(speeds, expected):
    """Hand-checked verdicts of the one wait definition (planning period 1 s, rest 0.5 m/s)."""
    from hiergame_planner.observed import executes_wait
    assert executes_wait(REL, speeds, 1.0) is expected


def test_a_car_at_rest_through_the_period_waits_even_when_it_goes_later():
    """At rest at t0 until t0 + 1.5 s, then off at 2 m/s^2: the proceed sample is nearer over
    5 s (D 0.78 against 2.10 for standing still), but the car waited through the part of its
    plan it executed before re-planning, so it is labelled waiting; moving off at 0.5 s it
    proceeds."""
    go = Manoeuvre(K.PROCEED_TURN, N)
    wait = Manoeuvre(K.WAIT_FOR_ONCOMING, N)
    context = LabelContext(Task.LEFT_TURN, available=(wait, go))
    samples = [_trajectory(np.zeros(H.n_steps))[None],
               _trajectory(np.minimum(2.0 * REL, 6.0))[None]]
    late = _track(lambda t: 2.0 * max(t - 3.5, 0.0))
    action = observe(late, 2.0, context, samples=samples)
    assert action.manoeuvre == wait
    early = _track(lambda t: 2.0 * max(t - 2.5, 0.0))
    assert observe(early, 2.0, context, samples=samples).manoeuvre == go


def test_lead_first_puts_the_lead_before_the_yield_point_but_after_red():
    """A turner behind a lead that stops before the conflict point / crosswalk waits for the
    lead (the queue ahead faces the conflict); at red the red-light rows still come first."""
    base = {Pred.TURNING, Pred.HAS_LEAD, Pred.CONFLICT_WITH_ROW, Pred.PEDESTRIAN}
    assert rule_manoeuvre(base).kind is K.WAIT_FOR_PEDESTRIAN
    assert rule_manoeuvre(base | {Pred.LEAD_FIRST}).kind is K.WAIT_FOR_LEAD_TO_CROSS
    red = base | {Pred.LEAD_FIRST, Pred.SIGNAL_RED, Pred.STOP_LINE_AHEAD}
    assert rule_manoeuvre(red).kind is K.DECELERATE_TO_STOP
    assert rule_manoeuvre(red | {Pred.STOPPED}).kind is K.WAIT_ON_RED
    at_rest = base | {Pred.LEAD_FIRST, Pred.STOPPED}
    waits = {m.kind for m in available_manoeuvres(at_rest)} & WAITING
    assert waits == {K.WAIT_FOR_LEAD_TO_CROSS}


def _lead(gap_m, speed=8.0, yaw=0.3, length=4.0):
    """A lead ``gap_m`` (bumper to bumper, 4 m cars) ahead of :func:`_track`'s car, at ``speed``."""
    track = _track(lambda t: speed, yaw=yaw, agent_id="8")
    shift = gap_m + length
    return SimpleNamespace(agent_id="8", t=track.t, x=track.x + shift * math.cos(yaw),
                           y=track.y + shift * math.sin(yaw), yaw=track.yaw, v=track.v,
                           length=length)


def test_the_gap_to_the_lead_tells_following_from_free_driving():
    """A car at 8 m/s whose lead drives 8 m/s 16 m ahead (time gap 2 s) follows it; at 48 m
    (6 s) it drives free.  With follow-lead at 8 m/s (the lead's speed) and track-speed at
    8.6 m/s both fitting the 8 m/s track closely, the gap picks the kind: follow-lead at 2 s,
    track-speed at 6 s, whichever trajectory is nearer (here follow-lead, D = 0)."""
    from hiergame_planner.observed import follows_lead
    car = _track(lambda t: 8.0)
    car.length = 4.0
    obs = observe(car, 2.0, LabelContext(Task.STRAIGHT), config=LabelsConfig(
        method="speed-rule")).trajectory
    assert follows_lead(obs, 4.0, _lead(16.0), 2.0) is True
    assert follows_lead(obs, 4.0, _lead(48.0), 2.0) is False
    assert follows_lead(obs, 4.0, None, 2.0) is None
    follow, free = Manoeuvre(K.FOLLOW_LEAD, N), Manoeuvre(K.TRACK_SPEED, N)
    context = LabelContext(Task.STRAIGHT, has_lead=True, available=(follow, free), lead_id="8")
    samples = [_trajectory(np.full(H.n_steps, 8.0))[None],
               _trajectory(np.full(H.n_steps, 8.6))[None]]
    assert observe(car, 2.0, context, samples=samples, lead=_lead(16.0)).manoeuvre == follow
    assert observe(car, 2.0, context, samples=samples, lead=_lead(48.0)).manoeuvre == free
    assert observe(car, 2.0, context, samples=samples).manoeuvre == follow  # no lead track
