"""The nodes as rclpy nodes over DDS: parameters from the one config, and robustness.

Each test makes its own rclpy context on its own ``ROS_DOMAIN_ID`` and waits for matched
subscriptions (never a fixed sleep).  Malformed, out-of-order and unknown messages are logged
and counted in ``rejected``; the node keeps working on the next good message.
"""
from __future__ import annotations

import math
import os
import time
from pathlib import Path

import pytest

from ros_env import require_interfaces

require_interfaces()

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402

from hiergame_msgs import msg as M  # noqa: E402
from hiergame_planner.msgs.convert import (dataset_info_to_msg, frame_to_msg, game_set_to_msg,  # noqa: E402
                                      stream_end_to_msg)
from hiergame_planner.msgs.records import GameInfo  # noqa: E402
from hiergame_planner.config import Config  # noqa: E402
from hiergame_planner.examples import illustrative_games  # noqa: E402
from hiergame_planner.nodes import common  # noqa: E402
from hiergame_planner.nodes.game_builder import GameBuilderNode  # noqa: E402
from hiergame_planner.nodes.recorder import RecorderNode  # noqa: E402
from hiergame_planner.nodes.solver import SolverNode  # noqa: E402
from hiergame_data.catalog import open_dataset  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = 100 + os.getpid() % 60


@pytest.fixture
def ros():
    """A private rclpy context and executor; everything is destroyed afterwards."""
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    executor = SingleThreadedExecutor(context=context)
    nodes = []

    def add(node):
        nodes.append(node)
        executor.add_node(node)
        return node

    yield context, executor, add
    for node in nodes:
        if isinstance(node, RecorderNode):
            node.close()
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def spin_until(executor, condition, timeout=30.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "condition not reached"
        executor.spin_once(timeout_sec=0.01)


def solver_and_games(ros, models=("Ql1:MX_S(1)",)):
    """An inline solver node and a tester's publisher on the games topic, matched to it:
    (solver, games publisher, executor)."""
    context, executor, add = ros
    solver = add(SolverNode(context=context, parameter_overrides=common.overrides(
        {"models": list(models), "min_subscribers": 0})))
    tester = add(Node("tester", context=context))
    games = tester.create_publisher(M.HierGameSet, common.TOPIC_GAMES, common.stream_qos())
    spin_until(executor, lambda: games.get_subscription_count() >= 1)
    return solver, games, executor


def test_the_shipped_yaml_config_is_the_defaults():
    """Every default is written out (not just filled in on loading)."""
    import yaml

    path = ROOT / "hiergame_planner/params/hiergame.yaml"
    assert yaml.safe_load(path.read_text()) == Config().to_dict()
    assert Config.from_yaml(path).to_dict() == Config().to_dict()


def test_config_parameters_are_declared_with_types_and_descriptions(ros):
    context, _, add = ros
    node = add(SolverNode(context=context, parameter_overrides=common.overrides(
        {"utility.sigma": 2.5, "models": ["Ql1:MX_S(1)"], "ego": 7})))
    assert node.config.utility.sigma == 2.5
    assert [m.name for m in node.models] == ["Ql1:MX_S(1)"] and node.ego == 7
    names = {p for p in node._parameters}
    flat = common.flat_subset(Config(), SolverNode.SECTIONS)
    assert set(flat) <= names and {"config", "models", "ego", "precision"} <= names
    descriptor = node.describe_parameter("utility.weights")
    assert "utility.weights" in descriptor.description
    assert descriptor.type == common.parameter_type([0.25, 0.5, 0.25])
    rng = node.describe_parameter("ego").integer_range[0]
    assert (rng.from_value, rng.to_value) == (-1, 2 ** 62)


def _publisher(context, msg_type, topic, qos):
    node = Node("tester", context=context)
    return node, node.create_publisher(msg_type, topic, qos)


def test_game_builder_rejects_bad_frames_and_goes_on(ros):
    context, executor, add = ros
    rec = open_dataset("default").window(120.0, 121.0)
    builder = add(GameBuilderNode(context=context, parameter_overrides=common.overrides(
        {"min_subscribers": 0})))
    tester, agents = _publisher(context, M.AgentStateArray, common.TOPIC_AGENTS,
                                common.stream_qos())
    add(tester)

    def streams() -> set:
        return {s.topic_name for s in builder.subscriptions} & {common.TOPIC_AGENTS,
                                                                common.TOPIC_SIGNALS}

    assert not streams()  # it subscribes to the frames once it can build them (map loaded)
    info = tester.create_publisher(M.DatasetInfo, common.TOPIC_DATASET, common.latched_qos())
    msg = dataset_info_to_msg("default", "x", str(rec.map_path), rec.map_origin, 120.0, 121.0, 11)
    info.publish(msg)
    spin_until(executor, lambda: agents.get_subscription_count() > 0
               and builder.ready)
    assert streams() == {common.TOPIC_AGENTS, common.TOPIC_SIGNALS}
    frames = list(rec.frames())
    good = [frame_to_msg(f) for f in frames[:3]]
    bad = frame_to_msg(frames[3])
    bad.agents[0].x = math.nan  # NaN
    late = frame_to_msg(frames[0])  # time going backwards
    for m in (good[0], good[1], bad, late, good[2]):
        agents.publish(m)
    spin_until(executor, lambda: builder.frames_done == 5)
    assert builder.rejected == {common.TOPIC_AGENTS: 2}
    assert builder.builder.live.last_frame == frames[2].frame_id


def test_solver_and_recorder_reject_malformed_games_and_decisions(ros, tmp_path):
    context, executor, add = ros
    solver = add(SolverNode(context=context, parameter_overrides=common.overrides(
        {"models": ["Ql1:MX_S(1)", "QlkR:BR-R:MX_S(1+B)"], "min_subscribers": 0})))
    recorder = add(RecorderNode(context=context, parameter_overrides=common.overrides(
        {"out": str(tmp_path / "bag"), "report": False, "exit_when_done": False})))
    tester, games = _publisher(context, M.HierGameSet, common.TOPIC_GAMES, common.stream_qos())
    add(tester)
    decisions = tester.create_publisher(M.DecisionArray, common.TOPIC_DECISIONS,
                                        common.stream_qos())
    spin_until(executor, lambda: games.get_subscription_count() >= 2
               and decisions.get_subscription_count() >= 1
               and solver.decisions_pub.publisher.get_subscription_count() >= 1)
    specs = illustrative_games()
    good = game_set_to_msg(specs, GameInfo("g1", time=3.0))
    empty = M.HierGameSet(game_id="g0")
    broken = game_set_to_msg(specs, GameInfo("g2", time=4.0))
    broken.games[0].agents[0].options[0].manoeuvre.kind = 99  # unknown manoeuvre kind
    for m in (empty, broken, good):
        games.publish(m)
    bogus = M.DecisionArray(game_id="g1")
    bogus.decisions = [M.ModelDecision(model="no-such-model", game_id="g1", precision=1.0)]
    decisions.publish(bogus)
    spin_until(executor, lambda: solver.games_done == 3 and solver.decisions_sent == 1
               and recorder.received.get(common.TOPIC_DECISIONS, 0) == 2)
    assert solver.rejected == {common.TOPIC_GAMES: 2}
    # the recorder also rejects the good game: a hand-made game has no label contexts
    assert recorder.rejected == {common.TOPIC_GAMES: 3, common.TOPIC_DECISIONS: 1}
    assert recorder.seen[common.TOPIC_DECISIONS] == 2  # the bogus one counted, then rejected
    assert "g1" in recorder.stream._early  # the solver's good decisions, kept for their game
    end = tester.create_publisher(M.StreamEnd, common.TOPIC_END, common.latched_qos())
    end.publish(stream_end_to_msg("replay_node", common.TOPIC_AGENTS, 0, 0.0))
    spin_until(executor, lambda: common.TOPIC_AGENTS in recorder.ends)


def test_replay_loops_with_time_and_ids_shifted(ros):
    """loop: pass k replays the window k windows later, vehicle ids offset by k * 100000, so
    the stream stays monotonic and every pass is new data for the consumers."""
    from hiergame_planner.nodes.replay import ReplayNode

    context, executor, add = ros
    replay = add(ReplayNode(context=context, parameter_overrides=common.overrides(
        {"dataset": "default", "rate": "step", "start": 120.0, "end": 121.0, "loop": True,
         "wait_for_subscribers": 1})))
    tester = add(Node("tester", context=context))
    got = []
    tester.create_subscription(M.AgentStateArray, common.TOPIC_AGENTS, got.append,
                               common.stream_qos())
    spin_until(executor, replay.ready)
    for _ in range(25):
        assert replay.publish_next()
    spin_until(executor, lambda: len(got) == 25)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in got]
    assert all(b - a == pytest.approx(0.1, abs=1e-6) for a, b in zip(stamps, stamps[1:]))
    assert [m.frame_number for m in got] == list(range(1200, 1225))
    first = {a.id for a in got[0].agents if a.type == "car"}
    again = {a.id for a in got[11].agents if a.type == "car"}  # pass 1, same data time
    assert again == {str(int(i) + 100000) for i in first} and first
    assert [a.x for a in got[11].agents] == [a.x for a in got[0].agents]
    assert not replay._ended


@pytest.mark.parametrize("workers", [0, 1])
def test_solver_publishes_the_ego_plan_of_its_model(ros, workers):
    """With ``ego`` set, the decision of ``ego_model`` for that vehicle in its own game (it is
    the subject) is the plan; in another subject's game (ego 26, a predicted player) there is
    none.  Inline and with a worker process the messages are the same."""
    from hiergame_planner.msgs.convert import decisions_from_msg
    from hiergame_planner.solver import solve_models
    from hiergame_planner.models import get

    context, executor, add = ros
    model = "QlkR:BR-R:MX_S(1+B)"
    topics = ("games", "plan", "plan_markers", "decisions", "end")
    solvers = [add(SolverNode(context=context, cli_args=["--ros-args"] + [
                   a for t in topics for a in ("-r", f"/hiergame/{t}:=/n{ego}/hiergame/{t}")],
                              parameter_overrides=common.overrides(
                                  {"models": ["Ql1:MX_S(1)", model], "ego": ego,
                                   "ego_model": model, "min_subscribers": 1,
                                   "workers": workers})))
               for ego in (14, 26)]
    from visualization_msgs.msg import MarkerArray

    got = {}
    for ego, solver in zip((14, 26), solvers):
        tester, games = _publisher(context, M.HierGameSet, f"/n{ego}/hiergame/games",
                                   common.stream_qos())
        add(tester)
        plans, decided, drawn = [], [], []
        got[ego] = (games, plans, decided, drawn)
        tester.create_subscription(M.AgentDecision, f"/n{ego}/hiergame/plan", plans.append, 10)
        tester.create_subscription(MarkerArray, f"/n{ego}/hiergame/plan_markers",
                                   drawn.append, 10)
        tester.create_subscription(M.DecisionArray, f"/n{ego}/hiergame/decisions",
                                   decided.append, common.stream_qos())
    spin_until(executor, lambda: all(
        got[e][0].get_subscription_count() >= 1 and s.plan_pub.get_subscription_count() >= 1
        and s.decisions_pub.matched for e, s in zip((14, 26), solvers)))
    specs = illustrative_games()
    for ego in (14, 26):
        got[ego][0].publish(game_set_to_msg(specs, GameInfo("g1", time=3.0)))
    spin_until(executor, lambda: got[14][1] and all(got[e][2] and got[e][3] for e in got),
               timeout=180.0)  # (with a worker: its start-up on a loaded machine)
    for _ in range(20):  # a plan for 26 would follow its decisions at once: give it the time
        executor.spin_once(timeout_sec=0.01)
    assert got[26][1] == [] and solvers[1].plans_sent == 0
    (plan,) = got[14][1]
    want = solve_models(specs, [get(model)])[model]
    assert plan.agent_id == 14 and plan.has_chosen
    assert (plan.chosen_manoeuvre, plan.chosen_sample) == want.chosen(0)
    assert list(plan.solution) == list(want.manoeuvres(0))
    # the plan markers draw every player's chosen trajectory of ego_model, the ego's as well
    (markers,) = got[14][3]
    assert [m.ns for m in markers.markers] == ["plans/g1", "plans/g1"]
    line = markers.markers[0]
    assert [(p.x, p.y) for p in line.points] == list(zip(plan.chosen_trajectory.x,
                                                         plan.chosen_trajectory.y))
    (decisions,) = [decisions_from_msg(d) for d in got[14][2]]
    assert [d.model.name for d in decisions] == ["Ql1:MX_S(1)", model]
    from hiergame_msgs_py import definitions  # (NaN alpha: compare the canonical bytes)
    from hiergame_msgs_py.cdr import CanonicalCdr
    from rclpy.serialization import serialize_message
    cdr, kind = CanonicalCdr(), "hiergame_msgs/msg/DecisionArray"
    cdr.add(kind, definitions.full_text(kind))
    assert cdr.canonical(serialize_message(got[14][2][0]), kind) == cdr.canonical(
        serialize_message(got[26][2][0]), kind)


def test_stamps_read_from_the_bytes_equal_the_decoded_stamps():
    """The recorder reads the log time of a topic it only records from the CDR bytes
    (common.stamp_reader); it is stamp_of of the decoded message for every recorded type:
    a stamp (header or clock first) or none (marker arrays, the plan); types whose stamp
    needs decoding say so (None)."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Header
    from visualization_msgs.msg import Marker, MarkerArray

    from hiergame_data.dataset import Frame
    from hiergame_planner.msgs.convert import make_header, to_stamp

    t = 1234.5678901
    samples = [Clock(clock=to_stamp(t)), M.TrafficSignalArray(header=make_header(t)),
               frame_to_msg(Frame(t, 12345, ())),
               MarkerArray(markers=[Marker(header=make_header(t))]), M.AgentDecision(),
               M.StreamEnd(), Header(stamp=to_stamp(t))]
    for msg in samples:
        read = common.stamp_reader(type(msg))
        assert read is not None, type(msg)
        assert read(serialize_message(msg)) == common.stamp_of(msg), type(msg)
    assert common.stamp_of(samples[0]) == t and common.stamp_of(samples[3]) is None
    from action_msgs.msg import GoalInfo  # its stamp comes after the goal id: decode

    assert common.stamp_reader(GoalInfo) is None


@pytest.mark.parametrize("frames_before", [0, 1, 2])
def test_held_recording_logs_the_map_at_the_first_data_time_however_late_it_comes(
        ros, tmp_path, frames_before):
    """With ``hold`` (the harness) the latched map markers are logged at the earliest data
    time whether they arrive before the first frame or after some: pipelined, the replay runs
    ahead, and the markers were once logged at the second frame's time, so the bag depended
    on timing.  The recorder's own subscription callbacks get the CDR bytes."""
    from rclpy.serialization import serialize_message
    from visualization_msgs.msg import Marker, MarkerArray

    from hiergame_data.dataset import Frame
    from hiergame_msgs_py.mcap_io import read_bag

    context, _, add = ros
    recorder = add(RecorderNode(context=context, parameter_overrides=common.overrides(
        {"out": str(tmp_path / "bag"), "report": False, "exit_when_done": False,
         "wall_clock_flush": False, "hold": True})))
    feed = {s.topic_name: s.callback for s in recorder.subscriptions}
    frames = [serialize_message(frame_to_msg(Frame(0.1 * k, k, ()))) for k in (1, 2, 3)]
    markers = serialize_message(MarkerArray(markers=[Marker(ns="map")]))
    for k, data in enumerate(frames):
        if k == frames_before:
            feed[common.TOPIC_MARKERS](markers)
        feed[common.TOPIC_AGENTS](data)
    recorder.close()
    logged: dict = {}
    for m in read_bag(tmp_path / "bag"):
        logged.setdefault(m.topic, []).append(m.log_time_ns)
    assert logged[common.TOPIC_AGENTS] == [100_000_000, 200_000_000, 300_000_000]
    assert logged[common.TOPIC_MARKERS] == [100_000_000]
