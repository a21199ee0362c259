"""The game builder node over DDS on faulty streams (issue 13 D1, D2).

Real rclpy nodes on a private ``ROS_DOMAIN_ID`` (the ``ros`` fixture of test_nodes), waiting
for matched subscriptions, never sleeping: a tester node publishes the replay's messages of the
default scenario -- every frame with its dataset-derived intents and its signals -- with one
fault, and receives the games.

* D1: one frame whose intent names an unknown lanelet is rejected with one log line (topic,
  stamp, field, reason) and leaves nothing behind: games per step 3,3,2,2,2 (were 3,0,0,0,0).
* D2: a frame whose signals message is missing no longer stalls the builder (it stayed at
  2 of 14 frames, silently): it is logged and handled by ``nodes.signals_policy``, whether the
  loss shows by a later frame's signals or, for the last frame, by the quiet timeout.
"""
from __future__ import annotations

import copy
import functools

import pytest

from ros_env import require_interfaces

require_interfaces()

from rclpy.node import Node  # noqa: E402

from hiergame_msgs import msg as M  # noqa: E402
from hiergame_planner.msgs.convert import (dataset_info_to_msg, frame_to_msg, from_stamp,  # noqa: E402
                                      signals_age_from_msg, signals_to_msg, stream_end_to_msg)
from hiergame_planner.msgs.records import SignalSnapshot  # noqa: E402
from hiergame_planner.config import Config  # noqa: E402
from hiergame_planner.nodes import common  # noqa: E402
from hiergame_planner.nodes.game_builder import GameBuilderNode  # noqa: E402
from stream_window import default_window  # noqa: E402
from test_nodes import ros, solver_and_games, spin_until  # noqa: E402,F401 -- the fixture, helpers


@functools.cache
def replay_messages(start: float, end: float):
    """The DatasetInfo and per frame (AgentStateArray, TrafficSignalArray) of the default
    scenario's window, as the replay node makes them (intents from matching whole tracks)."""
    rec, _, frames, intents = default_window(start, end)
    info = dataset_info_to_msg("default", "x", str(rec.map_path), rec.map_origin, frames[0].t,
                               frames[-1].t, len(frames))
    info.has_signals = True
    out = []
    for f, intent in zip(frames, intents):
        out.append((frame_to_msg(f, intent),
                    signals_to_msg(SignalSnapshot.from_timeline(rec.signals, f.t))))
    return info, out


class Stream:
    """A tester node with the replay's publishers and a subscriber of the games."""

    def __init__(self, context, executor, add, builder):
        self.node = add(Node("tester", context=context))
        self.executor, self.builder = executor, builder
        self.agents = self.node.create_publisher(M.AgentStateArray, common.TOPIC_AGENTS,
                                                 common.stream_qos())
        self.signals = self.node.create_publisher(M.TrafficSignalArray, common.TOPIC_SIGNALS,
                                                  common.stream_qos())
        self.end = self.node.create_publisher(M.StreamEnd, common.TOPIC_END, common.latched_qos())
        self.info = self.node.create_publisher(M.DatasetInfo, common.TOPIC_DATASET,
                                               common.latched_qos())
        self.games: list = []
        self.node.create_subscription(M.HierGameSet, common.TOPIC_GAMES, self.games.append,
                                      common.stream_qos())

    def start(self, info) -> None:
        """Publish the dataset info; wait for discovery and the builder's map."""
        self.info.publish(info)
        spin_until(self.executor, lambda: self.agents.get_subscription_count() > 0
                   and self.signals.get_subscription_count() > 0
                   and self.builder.games_pub.matched and self.builder.ready)

    def wait(self, frames: int) -> None:
        """Spin until the builder has handled ``frames`` and its games have arrived here."""
        spin_until(self.executor, lambda: self.builder.frames_done == frames
                   and len(self.games) == self.builder.games_sent, timeout=120.0)

    def per_step(self) -> dict[float, list]:
        out: dict[float, list] = {}
        for g in self.games:
            out.setdefault(from_stamp(g.header.stamp), []).append(g)
        return out


def _builder(context, add, **params):
    return add(GameBuilderNode(context=context, parameter_overrides=common.overrides(
        {"min_subscribers": 1, **params})))


def test_a_frame_with_an_unknown_lanelet_is_rejected_and_leaves_nothing_behind(ros, capfd):
    """D1: the bad frame (t = 121.5 s) is one log line naming topic, stamp, field and reason;
    every planning step still has its games: 3,3,2,2,2."""
    context, executor, add = ros
    info, messages = replay_messages(120.0, 124.0)
    builder = _builder(context, add)
    stream = Stream(context, executor, add, builder)
    stream.start(info)
    for agents, signals in messages:
        if agents.frame_number == 1215:
            agents = copy.deepcopy(agents)
            bad = agents.agents[0]
            bad.route = list(bad.route) + [999999]
            bad.lanelet, bad.lanelet_s = 999999, 1.0
        stream.signals.publish(signals)
        stream.agents.publish(agents)
    stream.wait(len(messages))
    assert [len(g) for g in stream.per_step().values()] == [3, 3, 2, 2, 2]
    assert builder.rejected == {common.TOPIC_AGENTS: 1}
    lines = [ln for ln in capfd.readouterr().err.splitlines() if "rejected" in ln]
    assert len(lines) == 1, lines
    (line,) = lines
    field = f"agents[0].route[{len(messages[15][0].agents[0].route)}]"
    for part in (common.TOPIC_AGENTS, "t=121.500 s", field, "999999", "[unknown-lanelet]"):
        assert part in line, (part, line)


@pytest.mark.parametrize("policy", ["last_known", "skip"])
def test_a_missing_signals_message_is_logged_and_handled_by_the_policy(ros, capfd, policy):
    """D2: the frame at 121.0 s (a planning step) comes without its signals; the signals of
    the next frame show they are missing.  last_known: the step's games are built with the
    signals of 120.9 s, marked 0.1 s old; skip: the frame is dropped, counted."""
    context, executor, add = ros
    info, messages = replay_messages(120.0, 121.3)
    builder = _builder(context, add, **{"nodes.signals_policy": policy})
    stream = Stream(context, executor, add, builder)
    stream.start(info)
    for agents, signals in messages:
        if agents.frame_number != 1210:
            stream.signals.publish(signals)
        stream.agents.publish(agents)
    stream.wait(len(messages))  # was: stuck at 10 of 14
    steps = stream.per_step()
    assert [signals_age_from_msg(g) for g in steps[120.0]] == [None] * len(steps[120.0])
    if policy == "last_known":
        assert builder.stats == {"missing": 1, "last_known": 1, "skipped": 0, "late": 0,
                                 "unpaired": 0}
        ages = [signals_age_from_msg(g) for g in steps[121.0]]
        assert ages and all(a == pytest.approx(0.1, abs=1e-9) for a in ages)
        assert all(g.signals_last_known for g in steps[121.0])
        action = "built with the last known signals of t=120.900 s"
    else:
        assert builder.stats == {"missing": 1, "last_known": 0, "skipped": 1, "late": 0,
                                 "unpaired": 0}
        assert list(steps) == [120.0]
        action = "frame skipped"
    (line,) = [ln for ln in capfd.readouterr().err.splitlines() if "missing signals" in ln]
    for part in (common.TOPIC_SIGNALS, "t=121.000 s", "the signals of t=121.100 s came first",
                 action, f"policy {policy}"):
        assert part in line, (part, line)


def test_a_frame_waits_for_signals_that_come_after_it(ros):
    """Every signal arrives, some after their frame: each frame waits for its own (nothing
    is counted missing), so the games do not depend on the order the topics arrive in."""
    context, executor, add = ros
    info, messages = replay_messages(120.0, 121.3)
    builder = _builder(context, add)
    stream = Stream(context, executor, add, builder)
    stream.start(info)
    for k, (agents, signals) in enumerate(messages[:11]):
        stream.agents.publish(agents)
        spin_until(executor, lambda: len(builder.frames) == 1)  # queued, waiting
        stream.signals.publish(signals)
        stream.wait(k + 1)
    assert builder.stats == dict.fromkeys(builder.stats, 0)
    steps = stream.per_step()
    assert list(steps) == [120.0, 121.0]
    assert not any(g.signals_last_known for games in steps.values() for g in games)


def test_the_last_frames_missing_signals_time_out_and_late_ones_are_not_used(ros, capfd):
    """D2, the brief's case (signals of the third frame missing, the builder stuck at 2 of 14)
    and the last frame's signals missing too: nothing later can show that loss, so after
    ``nodes.signals_timeout_s`` of quiet the frame is skipped and the stream ends; the
    signals that come after all are logged as late and counted."""
    context, executor, add = ros
    info, messages = replay_messages(120.0, 121.3)
    builder = _builder(context, add, **{"nodes.signals_policy": "skip",
                                        "nodes.signals_timeout_s": 0.3})
    ends: list = []
    stream = Stream(context, executor, add, builder)
    stream.node.create_subscription(M.StreamEnd, common.TOPIC_END, ends.append,
                                    common.latched_qos(16))
    stream.start(info)
    last = len(messages) - 1
    for k, (agents, signals) in enumerate(messages):
        if k not in (2, last):
            stream.signals.publish(signals)
        stream.agents.publish(agents)
    stream.end.publish(stream_end_to_msg("replay_node", common.TOPIC_AGENTS, len(messages),
                                         from_stamp(messages[-1][0].header.stamp)))
    stream.wait(len(messages))
    spin_until(executor, lambda: any(e.node == "game_builder" for e in ends))
    assert builder.stats["missing"] == builder.stats["skipped"] == 2
    stream.signals.publish(messages[last][1])
    spin_until(executor, lambda: builder.stats["late"] == 1)
    err = capfd.readouterr().err
    missing = [ln for ln in err.splitlines() if "missing signals" in ln]
    assert len(missing) == 2
    assert "t=120.200 s (the signals of t=120.300 s came first)" in missing[0]
    assert "t=121.300 s (nothing arrived for 0.3 s)" in missing[1]
    assert "late signals on /hiergame/signals at t=121.300 s" in err
    assert "end of stream: 14 frames" in err and "skipped 2" in err
    assert len(stream.per_step()) == 2


# ----------------------------------------------------------------------------- D10

def _game_set(game_id: str = "g1", time: float = 3.0):
    from hiergame_planner.msgs.convert import game_set_to_msg
    from hiergame_planner.msgs.records import GameInfo
    from hiergame_planner.examples import illustrative_games

    return game_set_to_msg(illustrative_games(), GameInfo(game_id, time=time))


def _grow(msg, what: str, n: int):
    """The game set with one entry of ``what`` repeated to ``n`` (sizes only: rejected before
    conversion, so the copies need not make a valid game)."""
    msg = copy.deepcopy(msg)
    game = msg.games[0]
    if what == "players":
        game.agents = [game.agents[k % len(game.agents)] for k in range(n)]
    elif what == "manoeuvres":
        opts = game.agents[0].options
        game.agents[0].options = [opts[k % len(opts)] for k in range(n)]
    else:  # the first option's first sample, repeated n times or grown to n steps
        option = game.agents[0].options[0]
        steps = option.n_steps
        for name in ("t", "x", "y", "yaw", "v"):
            first = list(getattr(option, name)[:steps])
            setattr(option, name, first * n if what == "trajectories" else
                    first + [first[-1]] * (n - steps))
        option.n_samples, option.n_steps = (n, steps) if what == "trajectories" else (1, n)
        option.pedestrian_conflict = [False] * option.n_samples
    return msg


@pytest.mark.parametrize("what, field, limit", [
    ("players", "games[0].agents", "max_players"),
    ("manoeuvres", "games[0].agents[0].options", "max_manoeuvres"),
    ("trajectories", "games[0].agents[0].options[0].n_samples", "max_trajectories"),
    ("steps", "games[0].agents[0].options[0].n_steps", "max_steps"),
])
def test_game_size_limits_name_field_size_and_parameter(what, field, limit):
    """One over each limit is rejected naming the field and the parameter; at the limit the
    game is accepted (by the size check)."""
    from hiergame_planner.msgs.convert import MessageError
    from hiergame_planner.nodes.solver import check_size

    limits = Config().nodes
    n = getattr(limits, limit)
    check_size(_grow(_game_set(), what, n), limits)
    with pytest.raises(MessageError) as err:
        check_size(_grow(_game_set(), what, n + 1), limits)
    assert err.value.field == field
    assert f"{n + 1} entries, more than nodes.{limit} = {n} [game-too-large]" in str(err.value)


def test_solver_rejects_too_large_and_backward_games_and_goes_on(ros, capfd):
    """D10: a 2-player game with 60 trajectories per option (it blocked the solver for 50 s)
    and a trajectory with v < 0 are rejected, each with one log line; the next game is
    solved."""
    solver, games, executor = solver_and_games(ros)
    big = _grow(_game_set("big"), "trajectories", 60)
    backwards = _game_set("backwards")
    backwards.games[0].agents[1].options[0].v[7] = -0.5
    for m in (big, backwards, _game_set("good")):
        games.publish(m)
    spin_until(executor, lambda: solver.games_done == 3)
    assert solver.rejected == {common.TOPIC_GAMES: 2} and solver.decisions_sent == 1
    lines = [ln for ln in capfd.readouterr().err.splitlines() if "rejected" in ln]
    assert len(lines) == 2
    assert "options[0].n_samples: 60 entries, more than nodes.max_trajectories" in lines[0]
    assert "agents[1].options[0].v[7]: (sample 0, step 7) speed must be >= 0, got -0.5" \
        in lines[1]


def test_builder_and_recorder_agree_on_a_negative_stamp(ros, tmp_path, capfd):
    """D10: a frame stamped before t = 0 is rejected by both (it was built, then not
    recorded), the next good frame is taken by both."""
    from hiergame_planner.nodes.recorder import RecorderNode

    context, executor, add = ros
    info, messages = replay_messages(120.0, 121.3)
    builder = _builder(context, add, **{"min_subscribers": 0})
    recorder = add(RecorderNode(context=context, parameter_overrides=common.overrides(
        {"out": str(tmp_path / "bag"), "report": False, "exit_when_done": False})))
    stream = Stream(context, executor, add, builder)
    stream.info.publish(info)
    spin_until(executor, lambda: stream.agents.get_subscription_count() >= 2
               and builder.ready)
    early = copy.deepcopy(messages[0][0])
    early.header.stamp.sec = -1
    stream.agents.publish(early)
    stream.signals.publish(messages[0][1])
    stream.agents.publish(messages[0][0])
    spin_until(executor, lambda: builder.frames_done == 2
               and recorder.received.get(common.TOPIC_AGENTS, 0) == 2)
    assert builder.rejected == {common.TOPIC_AGENTS: 1}
    assert recorder.rejected.get(common.TOPIC_AGENTS) == 1
    assert builder.builder.live.last_frame == 1200
    assert "[negative-stamp]" in capfd.readouterr().err


def test_a_decision_needs_a_finite_positive_precision(ros):
    """D10: NaN precision is refused where a decision is made (the record) and where it is
    configured (the solver's ``precision`` parameter: ROS's range check refuses NaN)."""
    import math

    from hiergame_planner.msgs.records import Decision
    from hiergame_planner.examples import illustrative_games
    from hiergame_planner.models import get
    from hiergame_planner.nodes.solver import SolverNode
    from hiergame_planner.solver import solve_models

    (solution,) = solve_models(illustrative_games(), [get("Ql1:MX_S(1)")]).values()
    for bad in (math.nan, 0.0, -1.0, math.inf):
        with pytest.raises(ValueError, match="precision must be finite and > 0"):
            Decision.from_solution(solution, [1, 2], "g", bad)
    from rclpy.exceptions import InvalidParameterValueException

    context, _, _ = ros
    with pytest.raises(InvalidParameterValueException, match="precision out of range"):
        SolverNode(context=context, parameter_overrides=common.overrides(
            {"models": ["Ql1:MX_S(1)"], "precision": math.nan}))
