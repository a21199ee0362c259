"""The game builder on the shared INTERACTION sample (skipped where it is absent).

Games are built for a few planning steps only (the lattice dominates the build time); the
steps are chosen to contain a left turner and a right turner in prep and exec segments, lead
vehicles, an all-way stop queue and crossing conflicts.  Everything runs through the real map,
matcher, lattice, labeller and solver.
"""
from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from hiergame_planner.cli import main as cli_main
from hiergame_planner.models import MODELS
from hiergame_planner.scene import IntersectionMap, MapConfig, Task
from hiergame_planner.scene.builder import BuilderConfig, GameBuilder, dataset_tag
from hiergame_planner.scene.rules import available_manoeuvres
from hiergame_planner.solver import solve_models
from hiergame_planner.spec import CollisionType
from shared_data import EP0

#: Planning steps built once for the module (frame ids, 10 Hz): 60 s has four subjects at the
#: all-way stop, 29 s two right turners with pedestrians on their crosswalk.
FRAMES = (600, 290)
JSON_KEYS = {"games", "subjects", "players_hist", "observed_manoeuvres", "available_manoeuvres",
             "dropped", "map_fit_inside_fraction", "illegal_route_transitions", "seconds"}


@pytest.fixture(scope="module")
def ep0(ep0_scene):
    return ep0_scene


@pytest.fixture(scope="module")
def built(ep0):
    recording, imap = ep0
    builder = GameBuilder(recording, imap)
    return builder, {f: builder.games_at(f) for f in FRAMES}


def test_games_are_valid_and_complete(built):
    builder, by_frame = built
    games = [g for gs in by_frame.values() for g in gs]
    assert len(games) >= 4
    assert builder.tag == "DR_USA_Intersection_EP0#000"
    for g in games:
        m = g.meta
        assert set(g.specs) == {"S(1)", "S(1+B)", "S(1+G)"}
        assert m.time == m.frame_id / 10 and m.game_id.startswith(builder.tag)
        # agent 0 is a turning subject
        assert m.agent_ids[0] == m.subject_id
        assert m.tasks[0] in (Task.LEFT_TURN, Task.RIGHT_TURN)
        assert m.factors[0].segment.turning
        n = len(m.agent_ids)
        assert len(set(m.agent_ids)) == n and n == g.specs["S(1)"].n_agents
        assert set(m.collision) == {(i, j) for i in range(n) for j in range(i + 1, n)}
        s1, sb, sg = g.specs["S(1)"], g.specs["S(1+B)"], g.specs["S(1+G)"]
        for k in range(n):
            a1, ab, ag = s1.agents[k], sb.agents[k], sg.agents[k]
            assert len(ab.manoeuvres) >= 1  # every agent keeps an action
            assert a1.manoeuvres == ab.manoeuvres == ag.manoeuvres == m.available[k]
            assert a1.rule == ab.rule == m.rules[k] and m.rules[k] in ab.manoeuvres
            # available = f_{i,1}(X_i) minus the dropped manoeuvres
            dropped = {d.manoeuvre for d in m.dropped if d.agent_id == m.agent_ids[k]}
            wanted = set(available_manoeuvres(m.predicates[k]))
            if not m.fallbacks:
                assert set(ab.manoeuvres) == wanted - dropped
            for t1, tb, tg, fb in zip(a1.trajectories, ab.trajectories, ag.trajectories,
                                      ab.ped_conflict):
                assert t1.shape == (1, 51, 5) and 1 <= len(tb) <= 9 and 1 <= len(tg) <= 9
                # sample 0 is the S(1) prototype in every scheme
                assert np.allclose(tb[0], t1[0]) and np.allclose(tg[0], t1[0])
                assert fb.shape == (len(tb),)
            start = a1.trajectories[0][0, 0]
            track = builder.recording.track(str(m.agent_ids[k]))
            i = track.index_of(m.frame_id)
            assert np.allclose(start[1:3], [track.x[i], track.y[i]], atol=1e-6)
            obs = m.observed[k]
            if obs is not None:
                assert ab.manoeuvres[obs] == m.observed_manoeuvres[k]
            traj = m.observed_trajectories[k]
            assert (traj is None) == (track.t[-1] < m.time + 5.0 - 1e-6)
            if traj is not None:
                assert traj.shape == (51, 5) and np.allclose(traj[0, 1:3], start[1:3])
        assert m.horizon_past_data == (m.observed_trajectories[0] is None) == m.past_data[0]
        assert m.past_data == tuple(t is None for t in m.observed_trajectories)
        for d in m.dropped:
            assert d.reason and d.codes and d.manoeuvre not in g.specs["S(1)"].agents[
                m.agent_ids.index(d.agent_id)].manoeuvres


def test_relevance_at_the_all_way_stop(built):
    """60 s: a queue at the all-way stop behind a left turner in the junction."""
    _, by_frame = built
    games = {g.meta.subject_id: g for g in by_frame[600]}
    assert set(games) == {15, 16, 19, 20}
    g = games[20]
    assert g.meta.agent_ids == (20, 16, 18, 21)
    k = {a: i for i, a in enumerate(g.meta.agent_ids)}
    # 16 is the lead of 20 (rear-end), 21 crosses the subject's left turn (angle), 18 is the
    # lead of 21 (rear-end with it; no lane relation with the subject: the default, angle)
    assert g.meta.collision[(k[20], k[16])] is CollisionType.REAR_END
    assert g.meta.collision[(k[20], k[21])] is CollisionType.ANGLE
    assert g.meta.collision[(k[20], k[18])] is CollisionType.ANGLE
    assert g.meta.collision[(k[18], k[21])] is CollisionType.REAR_END
    rules = dict(zip(g.meta.agent_ids, (str(r) for r in g.meta.rules)))
    # the subject has not stopped at its all-way stop line yet: stop first
    assert rules[20] == "decelerate-to-stop (normal)"
    assert rules[21] == "decelerate-to-stop (normal)"
    assert g.meta.factors[0].as_dict() == {"SEGMENT": "prep-left-turn", "NEXT_CHANGE": "NA",
                                           "SPEED": "LOW", "PEDESTRIAN": "N",
                                           "RELEV_VEHICLE": ">2"}


def test_player_cap_keeps_the_highest_priority_vehicles(ep0, built):
    """At 60 s subject 20 has its lead 16, the crossing vehicle 21 (19 m before the conflict
    point, at the all-way stop) and 21's lead 18 (past the conflict point): a cap keeps the own
    lead first, then the crossing vehicle, then its lead."""
    recording, imap = ep0
    builder, _ = built
    from hiergame_planner.scene.relevance import FrameScene, RelevanceConfig
    base = builder.frame_scene(600)
    assert base.players_of("20") == (("16", "18", "21"), ())
    assert base.conflicts_of("20").keys() == {"21"} and base.lead_of("21") == "18"
    for cap, keep in ((1, ()), (2, ("16",)), (3, ("16", "21")), (4, ("16", "18", "21"))):
        capped = FrameScene(imap, base.situations, base.pedestrians,
                            RelevanceConfig(max_players=cap))
        players, left = capped.players_of("20")
        assert players == keep and set(players) | set(left) == {"16", "18", "21"}
        assert capped.relevant_to("20") == ("16", "18", "21")  # the factor counts them all
    with pytest.raises(ValueError, match="max_players"):
        RelevanceConfig(max_players=0)


def test_building_is_deterministic(ep0, built):
    recording, imap = ep0
    _, by_frame = built
    again = GameBuilder(recording, imap).games_at(FRAMES[1])
    first = by_frame[FRAMES[1]]
    assert [g.meta.summary() for g in again] == [g.meta.summary() for g in first]
    for a, b in zip(first, again):
        for scheme in a.specs:
            for x, y in zip(a.specs[scheme].agents, b.specs[scheme].agents):
                assert x.manoeuvres == y.manoeuvres
                assert all(np.array_equal(p, q) for p, q in zip(x.trajectories, y.trajectories))
                assert all(np.array_equal(p, q) for p, q in zip(x.ped_conflict, y.ped_conflict))


def test_games_solve_with_all_30_models(built):
    _, by_frame = built
    games = sorted((g for gs in by_frame.values() for g in gs),
                   key=lambda g: (-len(g.meta.agent_ids), g.meta.game_id))[:3]
    for g in games:
        solutions = solve_models(g.specs)
        assert set(solutions) == {m.name for m in MODELS} and len(solutions) == 30
        for name, sol in solutions.items():
            for i in range(len(g.meta.agent_ids)):
                agent = sol.agents[i]
                if not agent.exists:
                    assert sol.model.metamodel == "PNE-QE", name
                    continue
                assert agent.manoeuvres and max(agent.manoeuvres) < g.specs["S(1)"].shape[i]
                err = sol.error(i, g.meta.observed[i])
                if g.meta.observed[i] is not None:
                    assert math.isfinite(err) and err >= -1e-12, (name, i, err)


def test_oncoming_straight_vehicle_joins_the_west_north_left_turn(ep0):
    """Vehicle 27 (east to west, straight on the lanelet crossing the west-to-north left turn)
    time-shifted to meet left turner 13: it must be in 13's game, as an angle conflict."""
    recording, imap = ep0
    from hiergame_data.dataset import Recording, Track
    builder = GameBuilder(recording, imap)
    wn = [lid for lid in imap.junction_lanelets if imap.turn(lid).value == "left"
          and abs(imap.lanelets[lid].start_heading) < math.radians(30)
          and abs(imap.lanelets[lid].end_heading - math.pi / 2) < math.radians(30)]
    assert len(wn) == 1
    oncoming = [c.other(wn[0]) for c in imap.conflicts_of(wn[0])
                if c.kind.value == "crossing" and imap.turn(c.other(wn[0])).value == "straight"
                and abs(math.cos(imap.lanelets[c.other(wn[0])].start_heading) + 1) < 0.2]
    assert len(oncoming) == 1
    s13, s27 = builder.scenes["13"], builder.scenes["27"]
    assert wn[0] in s13.route and oncoming[0] in s27.route
    enter13 = s13.track.frame_id[list(s13.match.lanelet_ids).index(wn[0])]
    enter27 = s27.track.frame_id[list(s27.match.lanelet_ids).index(oncoming[0])]
    t27 = s27.track
    shifted = Track("900", t27.agent_type, t27.length, t27.width,
                    t27.frame_id + (enter13 - enter27), (t27.frame_id + enter13 - enter27) / 10,
                    t27.x, t27.y, t27.yaw, t27.v, t27.a, t27.vx, t27.vy)
    tracks = dict(recording.tracks)
    tracks["900"] = shifted
    injected = replace(recording, tracks=tracks)
    assert isinstance(injected, Recording)
    b2 = GameBuilder(injected, imap, BuilderConfig())
    frame = int(enter13 // 10 * 10) - 20  # two seconds before 13 enters the junction
    (game,) = b2.games_at(frame, subjects=["13"])
    assert game.meta.subject_id == 13 and 900 in game.meta.agent_ids
    k = game.meta.agent_ids.index(900)
    assert game.meta.collision[(0, k)] is CollisionType.ANGLE
    assert game.meta.factors[0].segment.value == "prep-left-turn"
    # without the injected vehicle it is not there (the sample has no such encounter)
    assert "900" not in builder.frame_scene(frame).relevant_to("13")


def test_games_cli_json_and_out_file(tmp_path, capsys, ep0):
    out1, out2 = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    name = "interaction:" + str(EP0)
    summaries = []
    for out, workers in ((out1, "1"), (out2, "2")):
        assert cli_main(["games", "--dataset", name, "--json", "--start", "3", "--end", "8",
                         "--out", str(out), "--workers", workers]) == 0
        summaries.append(json.loads(capsys.readouterr().out))
    summary = summaries[0]
    assert JSON_KEYS <= set(summary)
    assert out1.read_bytes() == out2.read_bytes()  # byte-identical, for any --workers
    # so is the summary, work counters included (route paths count distinct routes)
    assert summary["work"]["route_paths"] > 0
    assert [{k: v for k, v in s.items() if k != "seconds"} for s in summaries[1:]] == \
        [{k: v for k, v in summary.items() if k != "seconds"}]
    rows = [json.loads(line) for line in out1.read_text().splitlines()]
    assert rows and all(3.0 <= r["time"] <= 8.0 for r in rows)
    assert summary["games"] == len(rows) and summary["subjects"] == len({r["subject"]
                                                                          for r in rows})
    assert summary["illegal_route_transitions"] == 0
    assert summary["map_fit_inside_fraction"] >= 0.97
    assert sum(summary["players_hist"].values()) == summary["games"]
    assert summary["seconds"] > 0
    assert cli_main(["games", "--dataset", "interaction:/nonexistent/dir"]) == 2
    assert "/nonexistent/dir" in capsys.readouterr().err


def test_dataset_tag_does_not_depend_on_the_location(ep0):
    recording, _ = ep0
    assert dataset_tag(recording) == "DR_USA_Intersection_EP0#000"
    assert dataset_tag(replace(recording, source="elsewhere")) == dataset_tag(recording)


def test_plot_game_cli_writes_a_png(tmp_path, capsys, ep0):
    name = "interaction:" + str(EP0)
    out = tmp_path / "game.png"
    assert cli_main(["plot-game", "--dataset", name, "--time", "29", "--subject", "9",
                     "--out", str(out)]) == 0
    assert "subject=9" in capsys.readouterr().out
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    assert cli_main(["plot-game", "--dataset", name, "--time", "29", "--subject", "1",
                     "--out", str(out), "--force"]) == 2
    assert "not a subject vehicle" in capsys.readouterr().err
    assert cli_main(["plot-game", "--dataset", name, "--time", "29.5", "--subject", "9",
                     "--out", str(out), "--force"]) == 2
    assert "not a planning step" in capsys.readouterr().err


def test_signalized_scenario_games_follow_the_signals(tmp_path_factory):
    """A short generated signalized scenario (hiergame_data.scenario, 30 s): signal states, NEXT_CHANGE
    and the red-light rules of every agent agree with the recording's signal timeline."""
    from hiergame_data.catalog import open_dataset
    from hiergame_data.scenario import ScenarioParams, generate_scenario
    from hiergame_planner.scene.rules import Pred
    from hiergame_planner.scene.state import next_change_level
    from hiergame_planner.spec import Manoeuvre, ManoeuvreKind, Mode
    directory = generate_scenario(tmp_path_factory.mktemp("signalized"),
                                  ScenarioParams(seed=3, duration=30.0, warmup=20.0))
    recording = open_dataset("interaction:" + str(directory))
    imap = IntersectionMap.load(recording.map_path, MapConfig(origin=tuple(recording.map_origin)))
    builder = GameBuilder(recording, imap, BuilderConfig(start=10.0, end=14.0))
    colours, waits = set(), 0
    wait_on_red = Manoeuvre(ManoeuvreKind.WAIT_ON_RED, Mode.NORMAL)
    for frame in builder.planning_frames():
        scene = builder.frame_scene(frame)
        for game in builder.games_at(frame):
            m = game.meta
            assert m.tasks[0] in (Task.LEFT_TURN, Task.RIGHT_TURN)
            for k, agent_id in enumerate(m.agent_ids):
                sit = scene.situations[str(agent_id)]
                preds, level = m.predicates[k], m.factors[k].next_change
                if sit.signal_id is None:
                    assert level.value == "NA" and not preds & {
                        Pred.SIGNAL_RED, Pred.SIGNAL_AMBER, Pred.SIGNAL_GREEN}
                    continue
                colour = recording.signals.state_at(m.time)[sit.signal_id]
                colours.add(colour)
                assert sit.signal_colour == colour
                signal_preds = {Pred.SIGNAL_RED, Pred.SIGNAL_AMBER, Pred.SIGNAL_GREEN}
                assert preds & signal_preds == {Pred("signal_" + colour)}
                assert level == next_change_level(
                    colour, recording.signals.next_change(sit.signal_id, m.time))
                if {Pred.SIGNAL_RED, Pred.STOP_LINE_AHEAD, Pred.STOPPED} <= preds:
                    assert wait_on_red in m.available[k]  # standing still is always feasible
                    assert m.rules[k] == wait_on_red
                    waits += 1
    assert {"red", "green"} <= colours and waits > 0
