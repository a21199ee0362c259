"""The Foxglove live view (issue 15) with a real WebSocket client speaking the protocol.

The harness runs the four nodes on a short window of the default scenario with the recorder's
``foxglove_port`` set, while :class:`foxglove_client.LiveClient` (``websockets``, subprotocol
``foxglove.sdk.v1``) connects, reads the advertisements and subscribes.  The advertised
channels must be the bag's topics with the bag's types and schema texts (``cdr`` / ``ros2msg``),
the messages must decode -- with rosbags, from the advertised schema text only -- into what the
bag holds, at the bag's log times, and the server time must follow ``/clock``.  A client that
subscribes to everything and then stops reading must not stall the run: the SDK drops its
oldest queued messages (counted), the bag still records everything.  A taken port is a one-line
error, exit 2, before anything runs (the CLI) or when the recorder starts (the node).
"""
from __future__ import annotations

import os
import re
import socket

import pytest

from ros_env import require_interfaces

require_interfaces()

from foxglove_client import SUBPROTOCOL, LiveClient, free_port  # noqa: E402
from hiergame_msgs_py import definitions  # noqa: E402
from hiergame_msgs_py.mcap_io import bag_info, read_bag  # noqa: E402
from hiergame_planner.harness import run_pipeline  # noqa: E402
from hiergame_planner.nodes.common import (TOPIC_AGENTS, TOPIC_CLOCK, TOPIC_DECISIONS,  # noqa: E402
                                           TOPIC_GAME_MARKERS, TOPIC_GAMES, TOPIC_MARKERS)

DOMAIN = 30 + os.getpid() % 50
MODELS = ("Ql1:MX_S(1)", "QlkR:MX_S(1)", "PNE-QE_S(1)")



@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    """One run with a reading client subscribed to every channel."""
    port = free_port()
    client = LiveClient(port).start()
    out = tmp_path_factory.mktemp("live") / "bag"
    try:
        run = run_pipeline("default", out, 120.0, 126.0, models=MODELS, domain_id=DOMAIN,
                           params={"report": False, "foxglove_port": port})
    finally:
        client.stop()
    assert client.error is None, client.error
    return run, client


def test_the_server_advertises_every_recorded_topic_with_the_bags_schema(live_run):
    run, client = live_run
    assert client.subprotocol == SUBPROTOCOL
    assert "time" in client.server_info["capabilities"]
    info = bag_info(run.bag)
    advertised = {c["topic"]: c for c in client.channels.values()}
    assert set(info.topics) <= set(advertised)
    assert TOPIC_GAME_MARKERS in info.topics  # the game panel's markers are recorded too
    for topic, entry in info.topics.items():
        channel = advertised[topic]
        assert (channel["encoding"], channel["schemaEncoding"]) == ("cdr", "ros2msg"), topic
        assert channel["schemaName"] == entry.msg_type, topic
        assert channel["schema"] == definitions.full_text(entry.msg_type), topic


def test_subscribed_messages_decode_into_what_the_bag_holds(live_run):
    run, client = live_run
    for topic, key in ((TOPIC_AGENTS, "frame_number"), (TOPIC_GAMES, "game_id"),
                       (TOPIC_DECISIONS, "game_id")):
        decode = client.decoder(topic)
        recorded = {}
        for m in read_bag(run.bag, [topic]):
            msg = decode(bytes(m.data))
            recorded[(m.log_time_ns, getattr(msg, key))] = msg
        live = client.by_topic(topic)
        assert len(live) >= 0.5 * len(recorded) > 0, topic  # joined during discovery
        for message in live:
            got = decode(message.payload)
            want = recorded[(message.log_time_ns, getattr(got, key))]  # the bag's log time
            assert got.header.stamp.sec * 10 ** 9 + got.header.stamp.nanosec \
                == message.log_time_ns
            parts = "agents" if topic == TOPIC_AGENTS else "games" if topic == TOPIC_GAMES \
                else "decisions"
            assert len(getattr(got, parts)) == len(getattr(want, parts)) > 0, topic
    decisions = [client.decoder(TOPIC_DECISIONS)(m.payload) for m in client.by_topic(
        TOPIC_DECISIONS)]
    assert {d.model for msg in decisions for d in msg.decisions} == set(MODELS)


def test_server_time_follows_clock_and_latched_map_reaches_the_client(live_run):
    run, client = live_run
    clock = [m.log_time_ns for m in read_bag(run.bag, [TOPIC_CLOCK])]
    assert client.times and set(client.times) <= set(clock)
    assert client.times == sorted(client.times)
    assert client.by_topic(TOPIC_MARKERS)  # published once, before the client subscribed
    assert re.search(r"foxglove ws://127\.0\.0\.1:\d+: [1-9]\d* messages served to 1 client",
                     run.text), run.text


def test_a_client_that_stops_reading_does_not_stall_the_run(tmp_path):
    """All 30 models (MBs of decisions); the client's queue holds 4 messages."""
    config = tmp_path / "small_backlog.yaml"
    config.write_text("foxglove: {client_backlog: 4}\n")
    port = free_port()
    client = LiveClient(port, read=False).start()
    try:
        run = run_pipeline("default", tmp_path / "bag", 120.0, 126.0, config=str(config),
                           domain_id=DOMAIN + 1, params={"report": False, "foxglove_port": port},
                           timeout=120.0)
    finally:
        client.stop()
    assert client.error is None, client.error
    counts = {t: e.count for t, e in bag_info(run.bag).topics.items()}
    assert counts[TOPIC_DECISIONS] == run.decisions > 0 and counts[TOPIC_AGENTS] == run.frames
    episodes = int(re.search(r"(\d+) slow-client drop episode", run.text).group(1))
    assert episodes >= 1, run.text
    # a stall is the harness's HarnessError (no progress for ``timeout`` s); the bridge's close
    # does not wait for the SDK's server stop, which for such a client took ~40 s


@pytest.fixture
def taken_port():
    """A port another socket listens on."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


def test_port_in_use_is_one_line_exit_2_before_anything_runs(taken_port, tmp_path, capsys):
    from hiergame_planner.cli import main

    out = tmp_path / "bag"
    code = main(["run", "--dataset", "default", "--start", "120", "--duration", "1",
                 "--foxglove", str(taken_port), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not out.exists()
    assert len(err) == 1 and err[0].startswith("hiergame run: error: foxglove port "
                                               f"{taken_port} on 127.0.0.1 is in use")


def test_foxglove_host_without_foxglove_is_an_error(tmp_path, capsys):
    from hiergame_planner.cli import main

    code = main(["run", "--foxglove-host", "0.0.0.0", "--out", str(tmp_path / "bag")])
    assert code == 2 and "--foxglove-host needs --foxglove" in capsys.readouterr().err


def test_recorder_parameter_has_a_range_and_a_taken_port_fails_at_start(taken_port, tmp_path):
    import rclpy
    from rclpy.context import Context

    from hiergame_planner.foxglove.bridge import PortInUseError
    from hiergame_planner.nodes.common import overrides
    from hiergame_planner.nodes.recorder import RecorderNode

    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN + 2)
    try:
        node = RecorderNode(context=context, parameter_overrides=overrides(
            {"out": str(tmp_path / "off")}))
        assert node.live is None
        rng = node.describe_parameter("foxglove_port").integer_range[0]
        assert (rng.from_value, rng.to_value) == (0, 65535)
        assert "Foxglove" in node.describe_parameter("foxglove_port").description
        node.close()
        node.destroy_node()
        with pytest.raises(PortInUseError, match=f"foxglove port {taken_port} on 127.0.0.1"):
            RecorderNode(context=context, parameter_overrides=overrides(
                {"out": str(tmp_path / "on"), "foxglove_port": taken_port}))
    finally:
        rclpy.try_shutdown(context=context)


def test_latched_topics_reach_late_subscribers_and_unsubscribed_ones_are_counted():
    """The bridge alone (no ROS): a map message published before any client subscribed is
    sent when one does; a topic nobody subscribed to is counted, not sent."""
    from hiergame_planner.foxglove.bridge import FoxgloveBridge
    from hiergame_planner.foxglove.config import FoxgloveConfig

    bridge = FoxgloveBridge(FoxgloveConfig(port=free_port()),
                            {TOPIC_MARKERS: "visualization_msgs/msg/MarkerArray",
                             TOPIC_CLOCK: "rosgraph_msgs/msg/Clock"}, latched=[TOPIC_MARKERS])
    payload = b"\x00\x01\x00\x00" + b"\x00" * 4  # an empty MarkerArray in CDR
    bridge.publish(TOPIC_MARKERS, payload, 5)
    bridge.publish(TOPIC_CLOCK, b"\x00\x01\x00\x00" + b"\x00" * 8, 5)
    client = LiveClient(bridge.port, topics=frozenset({TOPIC_MARKERS})).start()
    try:
        import time

        deadline = time.monotonic() + 30
        while not client.by_topic(TOPIC_MARKERS) and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        client.stop()
        stats = bridge.close()
    assert [(m.log_time_ns, m.payload) for m in client.by_topic(TOPIC_MARKERS)] == [(5, payload)]
    assert client.decoder(TOPIC_MARKERS)(payload).markers == []
    assert stats.unsubscribed == 2 and stats.clients == 1 and stats.total_served == 0
