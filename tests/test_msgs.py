"""hiergame_msgs: the .msg files, the ros2msg definitions and every core <-> message conversion.

Round trips go through real CDR bytes (``rclpy.serialization``): core -> msg -> bytes -> msg ->
core must give back an equal object.  Malformed messages must raise ``MessageError`` (a
``ValueError``) naming the message type and the field.
"""
from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, strategies as st

from ros_env import require_interfaces

require_interfaces()

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from hiergame_msgs import msg as M  # noqa: E402
from hiergame_planner.msgs import convert as cv  # noqa: E402
from hiergame_planner.msgs.common import msg_type  # noqa: E402
from hiergame_msgs_py import definitions as defs, workspace  # noqa: E402
from hiergame_planner.msgs.records import (AgentIntent, Decision, EvaluationRecord,  # noqa: E402
                                      EvaluationSummaryRecord, GameInfo, ModelErrorRecord,
                                      ModelSummary, SignalSnapshot, factors_from_levels)
from hiergame_planner.examples import illustrative_games  # noqa: E402
from hiergame_planner.models import BY_NAME, MODELS  # noqa: E402
from hiergame_planner.scene.state import (NextChange, RelevVehicle, Segment,  # noqa: E402
                                          SpeedLevel, StateFactors)
from hiergame_planner.scene.tasks import Task  # noqa: E402
from hiergame_planner.solver import solve_models  # noqa: E402
from hiergame_planner.spec import (AgentSpec, CollisionType, GameSpec, Manoeuvre,  # noqa: E402
                                   ManoeuvreKind, Mode)
from hiergame_data.dataset import AgentState, Frame  # noqa: E402
from hiergame_data.catalog import open_dataset  # noqa: E402
from hiergame_data.signals import SignalEvent, SignalTimeline  # noqa: E402


def wire(msg):
    """The message after a trip through CDR bytes."""
    return deserialize_message(serialize_message(msg), type(msg))


def same_spec(a: GameSpec, b: GameSpec) -> bool:
    if (a.sampling, a.game_id, a.collision) != (b.sampling, b.game_id, b.collision):
        return False
    return all(
        (x.agent_id, x.manoeuvres, x.length, x.width, x.rule)
        == (y.agent_id, y.manoeuvres, y.length, y.width, y.rule)
        and all(np.array_equal(s, t) for s, t in zip(x.trajectories, y.trajectories))
        and all(np.array_equal(s, t) for s, t in zip(x.ped_conflict, y.ped_conflict))
        for x, y in zip(a.agents, b.agents)) and a.n_agents == b.n_agents


FACTORS = StateFactors(Segment.PREP_LEFT, NextChange.LT10_YR, SpeedLevel.MEDIUM, True,
                       RelevVehicle.FEW)


# ----------------------------------------------------------------------------- .msg files

def msg_files() -> list[Path]:
    return sorted(workspace.MSG_SOURCE_DIR.glob("*.msg"))


def test_every_msg_field_is_commented():
    """DESIGN.md 11: every field and constant is directly under a comment or under another
    field of its commented group (e.g. ``# Position [m].`` over ``float64 x`` and ``y``)."""
    assert len(msg_files()) >= 19
    for path in msg_files():
        lines = path.read_text().splitlines()
        for number, line in enumerate(lines, 1):
            previous = lines[number - 2].strip() if number > 1 else ""
            if line.strip() and not line.strip().startswith("#"):
                assert previous, f"{path.name}:{number}: field without a comment: {line!r}"


def msg_constants(name: str) -> dict[str, int]:
    text = (workspace.MSG_SOURCE_DIR / f"{name}.msg").read_text()
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^uint8 ([A-Z_]+)=(\d+)", text, re.M)}


def test_manoeuvre_constants_match_the_core_enums():
    constants = msg_constants("Manoeuvre")
    kinds = {k: v for k, v in constants.items() if k not in ("NORMAL", "AGGRESSIVE")}
    assert set(kinds) == {k.name for k in ManoeuvreKind}
    assert len(set(kinds.values())) == len(kinds) and 0 not in kinds.values()
    assert {"NORMAL", "AGGRESSIVE"} == {m.name for m in Mode}
    assert set(msg_constants("CollisionPair")) == {c.name for c in CollisionType}
    for m in (Manoeuvre(k, mode) for k in ManoeuvreKind for mode in Mode):
        assert cv.manoeuvre_from_msg(wire(cv.manoeuvre_to_msg(m))) == m


# ----------------------------------------------------------------------------- definitions

def split_full_text(text: str) -> list[tuple[str, str]]:
    """[(type, text)] of a ros2msg full text: first the root (type ''), then each MSG block."""
    blocks = text.split("\n" + defs.SEPARATOR + "\n")
    out = [("", blocks[0])]
    for block in blocks[1:]:
        head, _, body = block.partition("\n")
        assert head.startswith("MSG: "), head
        out.append((head[5:], body))
    return out


@pytest.mark.parametrize("name", defs.package_types())
def test_full_text_has_every_dependency_once(name):
    blocks = split_full_text(defs.full_text(name))
    assert blocks[0][1] == (workspace.MSG_SOURCE_DIR / f"{name.split('/')[-1]}.msg").read_text()
    names = [n for n, _ in blocks[1:]]
    assert len(names) == len(set(names))
    defined = {name.replace("/msg/", "/")} | set(names)
    for dep_name, body in blocks[1:]:
        pkg, base = dep_name.split("/")
        assert body == defs.msg_path(pkg, base).read_text()
    for type_ in [name] + [n for n in names]:
        assert set(defs.dependencies(type_)) <= defined


def test_full_text_of_a_nested_type_matches_the_rosbag2_layout():
    text = defs.full_text("hiergame_msgs/msg/HierGame")
    names = [n for n, _ in split_full_text(text)[1:]]
    # depth first, each type's dependencies sorted: AgentGame's subtree before CollisionPair
    assert names == ["hiergame_msgs/AgentGame", "hiergame_msgs/ManoeuvreOption",
                     "hiergame_msgs/Manoeuvre", "hiergame_msgs/StateFactors",
                     "hiergame_msgs/CollisionPair", "std_msgs/Header", "builtin_interfaces/Time"]
    assert text.count("=" * 80) == 7 and "=" * 81 not in text
    assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", defs.type_hash("hiergame_msgs/msg/HierGame"))
    assert defs.type_hash("std_msgs/msg/Header").startswith("RIHS01_")


def test_definition_errors_name_the_type():
    with pytest.raises(defs.DefinitionError, match="nope/msg/Missing"):
        defs.full_text("nope/msg/Missing")
    with pytest.raises(defs.DefinitionError, match="not a message type"):
        defs.split_type("a/b/c/d")


# ----------------------------------------------------------------------------- time, agents

@given(st.integers(min_value=-10 ** 18, max_value=2 * 10 ** 18))
def test_stamps_round_trip_at_nanosecond_resolution(ns):
    t = ns / 1e9
    assert cv.from_stamp(wire(cv.to_stamp(t))) == t


def test_every_frame_time_round_trips_exactly():
    times = np.arange(0, 200_000) / 10
    assert all(cv.from_stamp(cv.to_stamp(float(t))) == t for t in times[::7])


finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
positive = st.floats(0.01, 30, allow_nan=False)
agent_states = st.builds(
    AgentState, st.from_regex(r"P?[0-9]{1,4}", fullmatch=True),
    st.sampled_from(["car", "truck", "bus", "motorcycle", "pedestrian", "bicycle"]),
    st.integers(0, 10 ** 6).map(lambda k: k / 10), finite, finite,
    st.floats(-math.pi, math.pi), st.floats(0, 40), finite, positive, positive, finite, finite)
intents = st.builds(AgentIntent, st.none() | st.sampled_from(list(Task)),
                    st.lists(st.integers(-2 ** 63, 2 ** 63 - 1), max_size=6).map(tuple))


@given(agent_states, intents)
def test_agent_state_round_trip(state, intent):
    msg = wire(cv.agent_state_to_msg(state, intent))
    assert cv.agent_state_from_msg(msg) == state
    assert cv.agent_intent_from_msg(msg) == intent


def test_real_frames_and_signals_round_trip(ep0_dir):
    rec = open_dataset(f"interaction:{ep0_dir}")
    frames = list(rec.frames(start=100.0, end=103.0))
    assert len(frames) == 31 and all(f.agents for f in frames)
    intents = {frames[0].agents[0].agent_id: AgentIntent(Task.LEFT_TURN, (1, 2, 3))}
    for frame in frames:
        msg = wire(cv.frame_to_msg(frame, intents))
        assert msg.header.frame_id == "map" and msg.frame_number == frame.frame_id
        back = cv.frame_from_msg(msg)
        assert back == frame
    assert cv.intents_from_msg(wire(cv.frame_to_msg(frames[0], intents))) == intents


def test_frame_with_signals_round_trip():
    timeline = SignalTimeline([SignalEvent(0, "2001", "green"), SignalEvent(0, "17", "red"),
                               SignalEvent(30000, "2001", "amber"),
                               SignalEvent(33000, "2001", "red")])
    agents = (AgentState("3", "car", 31.2, 1.0, 2.0, 0.5, 4.0, -0.3, 4.5, 1.8, 3.5, 2.0),
              AgentState("P1", "pedestrian", 31.2, 5.0, 6.0, 1.0, 1.2, 0.0, 0.5, 0.5))
    frame = Frame(31.2, 312, agents, timeline.state_at(31.2))
    snapshot = SignalSnapshot.from_timeline(timeline, 31.2)
    assert snapshot.next_changes["2001"] == pytest.approx((1.8, "red"))
    assert "17" not in snapshot.next_changes          # red for ever: no next change
    sig_msg = wire(cv.signals_to_msg(snapshot))
    assert [s.id for s in sig_msg.signals] == ["17", "2001"]
    assert cv.signals_from_msg(sig_msg) == snapshot
    assert cv.frame_from_msg(wire(cv.frame_to_msg(frame)), sig_msg) == frame


# ----------------------------------------------------------------------------- games

def game_info(spec: GameSpec) -> GameInfo:
    tasks = tuple([Task.RIGHT_TURN] + [None] * (spec.n_agents - 1))
    factors = tuple([FACTORS] + [StateFactors(Segment.OTHER, NextChange.NA, SpeedLevel.HIGH,
                                              False, RelevVehicle.NONE)] * (spec.n_agents - 1))
    return GameInfo("demo/t=12.0/subject=1", "demo", 12.0, 120, tasks, factors)


@pytest.mark.parametrize("sampling", ["S(1)", "S(1+B)", "S(1+G)"])
def test_illustrative_games_round_trip(sampling):
    spec = illustrative_games()[sampling]
    info = game_info(spec)
    msg = wire(cv.game_to_msg(spec, info))
    assert msg.spec_id == spec.game_id and msg.sampling == sampling
    back, back_info = cv.game_from_msg(msg)
    assert same_spec(back, spec) and back_info == info
    bare, bare_info = cv.game_from_msg(wire(cv.game_to_msg(spec)))
    assert same_spec(bare, spec) and bare_info == GameInfo(spec.game_id)


@st.composite
def game_specs(draw):
    n = draw(st.integers(1, 4))
    steps = draw(st.integers(1, 8))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    kinds = list(Manoeuvre(k, m) for k in ManoeuvreKind for m in Mode)
    agents = []
    for i in range(n):
        mans = draw(st.lists(st.sampled_from(kinds), min_size=1, max_size=4, unique=True))
        trajs = tuple(rng.normal(size=(draw(st.integers(1, 3)), steps, 5)) for _ in mans)
        for t in trajs:
            t[..., 4] = np.abs(t[..., 4])  # speeds are >= 0 (messages reject v < 0)
        flags = tuple(rng.random(len(t)) < 0.3 for t in trajs)
        agents.append(AgentSpec(10 + i, tuple(mans), trajs, float(rng.uniform(1, 6)),
                                float(rng.uniform(0.5, 2.5)), draw(st.sampled_from(mans)), flags))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    chosen = draw(st.lists(st.sampled_from(pairs), unique=True)) if pairs else []
    collision = {p: draw(st.sampled_from(list(CollisionType))) for p in chosen}
    return GameSpec(tuple(agents), collision, draw(st.sampled_from(["S(1)", "S(1+B)"])), "g")


@given(game_specs())
def test_random_games_round_trip(spec):
    back, info = cv.game_from_msg(wire(cv.game_to_msg(spec)))
    assert same_spec(back, spec)


@pytest.fixture(scope="module")
def real_games():
    """Games the builder makes on the shared sample at 60 s and 29 s (skip if absent)."""
    from shared_data import EP0
    if not EP0.is_dir():
        pytest.skip(f"shared INTERACTION sample not found at {EP0}")
    from hiergame_planner.scene import IntersectionMap, MapConfig
    from hiergame_planner.scene.builder import GameBuilder
    rec = open_dataset(f"interaction:{EP0}")
    builder = GameBuilder(rec, IntersectionMap.load(rec.map_path,
                                                    MapConfig(origin=tuple(rec.map_origin))))
    games = builder.games_at(600) + builder.games_at(290)
    assert len(games) >= 4
    return games


def test_real_built_games_round_trip(real_games):
    for game in real_games:
        info = GameInfo.from_meta(game.meta)
        assert info.factors and info.tasks[0] in (Task.LEFT_TURN, Task.RIGHT_TURN)
        for sampling, spec in game.specs.items():
            msg = wire(cv.game_to_msg(spec, info))
            assert msg.subject_id == game.meta.subject_id and msg.game_id == game.meta.game_id
            back, back_info = cv.game_from_msg(msg)
            assert same_spec(back, spec) and back_info == info, (game.meta.game_id, sampling)


def test_real_game_decisions_round_trip(real_games):
    game = max(real_games, key=lambda g: g.specs["S(1)"].n_agents)
    solutions = solve_models(game.specs)
    decisions = [Decision.from_solution(solutions[m.name], game.meta.agent_ids,
                                        game.meta.game_id, 4.0) for m in MODELS]
    back = cv.decisions_from_msg(wire(cv.decisions_to_msg(decisions, game.specs,
                                                          game.meta.time)))
    assert back == decisions
    observed = game.meta.observed[0]
    if observed is not None:
        for d in back:
            expected = solutions[d.model.name].error(0, observed)
            assert d.error(0, observed) == expected or math.isnan(expected)


# ----------------------------------------------------------------------------- decisions

@pytest.fixture(scope="module")
def solved():
    specs = illustrative_games()
    return specs, solve_models(specs)


def test_decisions_of_all_30_models_round_trip(solved):
    specs, solutions = solved
    ids = [a.agent_id for a in specs["S(1)"].agents]
    decisions = [Decision.from_solution(solutions[m.name], ids, "illustrative", 2.5)
                 for m in MODELS]
    msg = wire(cv.decisions_to_msg(decisions, specs, 12.0))
    assert len(msg.decisions) == 30 and msg.header.frame_id == "map"
    back = cv.decisions_from_msg(msg)
    assert back == decisions
    for d, m, sol in zip(back, msg.decisions, (solutions[x.name] for x in MODELS)):
        spec = specs[d.model.sampling]
        for i, agent in enumerate(m.agents):
            assert d.manoeuvres(i) == sol.manoeuvres(i)
            for k in range(len(spec.agents[i].manoeuvres)):
                assert d.error(i, k) == sol.error(i, k) or math.isnan(sol.error(i, k))
            if d.chosen[i] is not None:
                mm, kk = d.chosen[i]
                assert np.array_equal(cv.trajectory_from_msg(agent.chosen_trajectory),
                                      spec.agents[i].trajectories[mm][kk])
                assert np.allclose(np.frombuffer(agent.mixed), sol.mixed(i, 2.5))
                assert [cv.manoeuvre_from_msg(x) for x in agent.solution_manoeuvres] == \
                    [spec.agents[i].manoeuvres[x] for x in sol.manoeuvres(i)]
    ql1 = next(d for d in back if d.model.metamodel == "Ql1")
    assert ql1.agents[0].level0 is not None and ql1.agents[0].alpha is not None


def test_decision_without_solution_round_trips(solved):
    specs, solutions = solved
    sol = solutions["PNE-QE_S(1)"]
    d = Decision.from_solution(sol, [1, 2], "g", 1.0)
    # a PNE-QE decision with no equilibrium, built by hand (the illustrative game has one)
    empty = Decision(d.model, "g", (1, 2), tuple(type(a)(a.agent, (), np.zeros((0, 2)))
                                                for a in d.agents), (None, None), 1.0,
                     "no pure Nash equilibrium")
    msg = wire(cv.decision_to_msg(empty, specs["S(1)"]))
    assert not msg.agents[0].has_chosen and len(msg.agents[0].mixed) == 0
    assert cv.decision_from_msg(msg) == empty


# ----------------------------------------------------------------------------- evaluation

def test_evaluations_from_an_errors_table_round_trip():
    rows = []
    for model, err, l0 in (("QlkR:MX_S(1)", 0.0, math.nan), ("Ql1:MX_S(1)", 0.12, 0.3),
                           ("PNE-QE_S(1)", math.nan, math.nan)):
        rows.append({"game_id": "g1", "time": 12.0, "agent_id": "7", "model": model,
                     "error": err, "error_l0": l0, "observed": "proceed-turn (aggressive)",
                     **FACTORS.as_dict()})
    table = pd.DataFrame(rows)
    (record,) = EvaluationRecord.from_errors_table(table)
    assert record.factors == FACTORS and record.agent_id == 7
    assert record.observed == Manoeuvre(ManoeuvreKind.PROCEED_TURN, Mode.AGGRESSIVE)
    msg = wire(cv.evaluation_to_msg(record))
    assert [e.solved for e in msg.errors] == [True, True, False]
    assert cv.evaluation_from_msg(msg) == record
    assert factors_from_levels(FACTORS.as_dict()) == FACTORS


def test_evaluations_from_plain_rows_equal_those_of_the_table():
    """The recorder's path (``ErrorTableBuilder`` rows as tuples) makes the same records as
    the data frame path, rows in any column order, two agents of one game kept apart."""
    columns = ("model", "error_l0", "observed", "agent_id", "error", "time", "game_id") + \
        tuple(FACTORS.as_dict())
    rows = [(model, l0, "proceed-turn (aggressive)", agent, err, 12.0, "g1",
             *FACTORS.as_dict().values())
            for agent in ("7", "9") for model, err, l0 in (
                ("QlkR:MX_S(1)", 0.0, math.nan), ("Ql1:MX_S(1)", 0.12, 0.3),
                ("PNE-QE_S(1)", math.nan, math.nan))]
    records = EvaluationRecord.from_error_rows(rows, columns)
    assert [r.agent_id for r in records] == [7, 9] and len(records[1].errors) == 3
    assert records == EvaluationRecord.from_errors_table(pd.DataFrame(rows, columns=columns))


def test_summary_round_trip():
    rows = [{"model": m.name, "lambda": 3.0 + k, "se": 0.1, "loglik": -10.0 - k,
             "aic": 30.0 + k, "n": 100, "zeros": 12, "heldout_mean": -2.5, "heldout_sd": 0.25,
             "alpha": 0.4 if m.metamodel == "Ql1" else math.nan} for k, m in enumerate(MODELS)]
    accuracy = {m.name: 0.75 for m in MODELS if m.sampling == "S(1)"}
    record = EvaluationSummaryRecord.from_rows("default", 200.0, 100, 30, 7, rows, accuracy)
    back = cv.summary_from_msg(wire(cv.summary_to_msg(record)))
    assert back == record and len(back.models) == 30
    assert back.models[0].accuracy == 0.75 or math.isnan(back.models[0].accuracy)
    assert back.final and cv.summary_to_msg(record).final


def test_running_summary_round_trip():
    """A running summary (recorder, issue 15): final false, only lambda, se, n and zeros."""
    rows = [{"model": m.name, "lambda": 2.0 + k, "se": 0.5, "n": 10 + k, "zeros": k}
            for k, m in enumerate(MODELS[:3])]
    record = EvaluationSummaryRecord.from_rows("default", 31.5, 50, 0, 7, rows, final=False)
    msg = wire(cv.summary_to_msg(record))
    assert not msg.final and msg.splits == 0 and not msg.by_state and not msg.confusions
    back = cv.summary_from_msg(msg)
    assert back == record and not back.final
    assert [(m.precision, m.n, m.zeros) for m in back.models] == [(2.0, 10, 0), (3.0, 11, 1),
                                                                  (4.0, 12, 2)]
    assert all(math.isnan(m.aic) and math.isnan(m.alpha) and math.isnan(m.accuracy)
               for m in back.models)


# ----------------------------------------------------------------------------- malformed

def agent_array_msg():
    state = AgentState("3", "car", 1.0, 1.0, 2.0, 0.5, 4.0, -0.3, 4.5, 1.8)
    return cv.frame_to_msg(Frame(1.0, 10, (state,)))


def game_msg():
    return cv.game_to_msg(illustrative_games()["S(1+B)"], game_info(
        illustrative_games()["S(1+B)"]))


def set_path(msg, path, value):
    *parents, last = re.findall(r"\w+(?:\[\d+\])?", path)
    for part in parents:
        name, _, index = part.partition("[")
        msg = getattr(msg, name)
        if index:
            msg = msg[int(index[:-1])]
    name, _, index = last.partition("[")
    if index:
        getattr(msg, name)[int(index[:-1])] = value
    else:
        setattr(msg, name, value)


MALFORMED = [
    (agent_array_msg, cv.frame_from_msg, "agents[0].x", math.nan, "must be finite"),
    (agent_array_msg, cv.frame_from_msg, "agents[0].length", -4.5, "must be > 0"),
    (agent_array_msg, cv.frame_from_msg, "agents[0].v", -1.0, "speed must be >= 0"),
    (agent_array_msg, cv.frame_from_msg, "agents[0].type", "tram", "unknown value 'tram'"),
    (agent_array_msg, cv.frame_from_msg, "agents[0].task", "u-turn", "unknown value"),
    (agent_array_msg, cv.frame_from_msg, "header.frame_id", "odom", "must be 'map'"),
    (game_msg, cv.game_from_msg, "agents[0].options[1].manoeuvre.kind", 42,
     "unknown manoeuvre kind 42"),
    (game_msg, cv.game_from_msg, "agents[1].options[0].manoeuvre.mode", 7,
     "unknown manoeuvre mode"),
    (game_msg, cv.game_from_msg, "agents[1].width", 0.0, "must be > 0"),
    (game_msg, cv.game_from_msg, "agents[0].rule", 9, "index 9 out of range"),
    (game_msg, cv.game_from_msg, "agents[0].options[0].yaw[105]", math.inf,
     "(sample 2, step 3) must be finite"),
    (game_msg, cv.game_from_msg, "agents[0].factors.speed", "FAST", "unknown value 'FAST'"),
    (game_msg, cv.game_from_msg, "sampling", "S(2)", "unknown value 'S(2)'"),
    (game_msg, cv.game_from_msg, "subject_id", 99, "is not agents[0].agent_id"),
]


@pytest.mark.parametrize("make, convert, path, value, words", MALFORMED,
                         ids=[m[2] for m in MALFORMED])
def test_malformed_messages_name_type_and_field(make, convert, path, value, words):
    msg = make()
    set_path(msg, path, value)
    with pytest.raises(cv.MessageError, match=re.escape(words)) as info:
        convert(wire(msg))
    assert (info.value.msg_type, info.value.field) == (msg_type(msg), path)
    assert isinstance(info.value, ValueError)
    assert str(info.value).startswith(f"{msg_type(msg)}.{path}: ")


def test_malformed_array_lengths_and_indices():
    msg = game_msg()
    option = msg.agents[0].options[0]
    option.x = option.x[:-1]
    with pytest.raises(cv.MessageError, match=r"options\[0\]\.x: (\d+) values for "
                                              r"n_samples \* n_steps = \d+ \* 51"):
        cv.game_from_msg(msg)
    msg = game_msg()
    msg.agents[1].options[0].n_steps = 50
    with pytest.raises(cv.MessageError, match=r"agents\[1\]\.options\[0\]\.n_steps: 50 "
                                              r"states; the game's trajectories have 51"):
        cv.game_from_msg(msg)
    msg = game_msg()
    msg.agents[1].options[0].pedestrian_conflict = [True]
    with pytest.raises(cv.MessageError, match="pedestrian_conflict: 1 flags for"):
        cv.game_from_msg(msg)
    msg = game_msg()
    msg.collisions = [M.CollisionPair(first=1, second=0, type=1)]
    with pytest.raises(cv.MessageError, match="first < second"):
        cv.game_from_msg(msg)
    msg = game_msg()
    msg.agents[1].options[0].n_samples = 0
    with pytest.raises(cv.MessageError, match="n_samples: a manoeuvre needs at least one "
                                              "trajectory"):
        cv.game_from_msg(msg)


def test_malformed_decisions_and_evaluations(solved):
    specs, solutions = solved
    d = Decision.from_solution(solutions["QlkR:BR-R:MX_S(1+B)"], [1, 2], "g", 1.0)
    good = cv.decision_to_msg(d, specs["S(1+B)"])
    for mutate, words in (
            (lambda m: setattr(m, "model", "QlkR:XX_S(9)"), "unknown behaviour model"),
            (lambda m: setattr(m, "precision", -1.0), "precision: must be > 0"),
            (lambda m: setattr(m.agents[0].profiles[0], "values", [1.0]), "1 values for"),
            (lambda m: m.agents[0].profiles[0].profile.__setitem__(1, 77), "index 77"),
            (lambda m: setattr(m.agents[1], "mixed", [0.5]), "1 probabilities"),
            (lambda m: setattr(m.agents[0], "solution", [1, 0]), "is not the set"),
            (lambda m: setattr(m.agents[0], "has_chosen", False), "has_chosen")):
        msg = wire(good)
        mutate(msg)
        with pytest.raises(cv.MessageError, match=re.escape(words)):
            cv.decision_from_msg(msg)
    rec = EvaluationRecord("g", 1.0, 7, Manoeuvre(ManoeuvreKind.TRACK_SPEED), None,
                           (ModelErrorRecord("QlkR:MX_S(1)", 0.5),))
    for mutate, words in ((lambda m: setattr(m.errors[0], "model", "bogus"), "unknown value"),
                          (lambda m: setattr(m.errors[0], "delta_u", -0.5), "an error is >= 0"),
                          (lambda m: setattr(m.errors[0], "delta_u", math.nan), "must be finite"),
                          (lambda m: setattr(m.observed, "kind", 0), "unknown manoeuvre kind 0")):
        msg = wire(cv.evaluation_to_msg(rec))
        mutate(msg)
        with pytest.raises(cv.MessageError, match=re.escape(words)):
            cv.evaluation_from_msg(msg)
    summary = EvaluationSummaryRecord("d", 0.0, 1, 30, 0, (
        ModelSummary("QlkR:MX_S(1)", 2.0, 0.1, -3.0, 8.0, 10, 2, accuracy=0.5),))
    for mutate, words in ((lambda m: setattr(m.models[0], "zeros", 11), "11 zero errors"),
                          (lambda m: setattr(m.models[0], "accuracy", 1.5), "accuracy"),
                          (lambda m: setattr(m.models[0], "aic", math.inf), "aic")):
        msg = wire(cv.summary_to_msg(summary))
        mutate(msg)
        with pytest.raises(cv.MessageError, match=re.escape(words)):
            cv.summary_from_msg(msg)
    sig = cv.signals_to_msg(SignalSnapshot(1.0, {"5": "green"}, {"5": (2.0, "amber")}))
    sig.signals[0].state = 9
    with pytest.raises(cv.MessageError, match=r"signals\[0\]\.state: unknown signal state 9"):
        cv.signals_from_msg(sig)


# ----------------------------------------------------------------------------- workspace

def test_pth_runs_before_the_wheel_bootstrapper_and_finds_the_libraries():
    assert workspace.PTH_NAME < workspace.BOOTSTRAPPER_PTH
    text = workspace.pth_text()
    assert str(workspace.python_dir(workspace.interface_prefix())) in text.splitlines()[0]
    import os
    lib = str(workspace.interface_prefix() / "lib")
    assert lib in os.environ["LD_LIBRARY_PATH"].split(os.pathsep)


def test_colcon_installed_executable_runs_like_ros2_run():
    env = workspace.ros_environment()
    assert str(workspace.interface_prefix()) in env["AMENT_PREFIX_PATH"].split(":")
    exe = workspace.executable("hiergame_planner", "hiergame", env)
    assert exe == workspace.INSTALL / "hiergame_planner" / "lib" / "hiergame_planner" / "hiergame"
    out = subprocess.run([str(exe), "models"], env=env, capture_output=True, text=True,
                         check=True, timeout=120).stdout
    assert sum(name in out for name in BY_NAME) == 30
    with pytest.raises(workspace.WorkspaceError, match="no executable"):
        workspace.executable("hiergame_planner", "no-such-node", env)
