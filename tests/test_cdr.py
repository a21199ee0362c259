"""Canonical CDR (issue 13, D8): bags whose bytes depend on the message values only.

rmw leaves CDR alignment padding uninitialised, so ``serialize_message`` of one message gives
different bytes in different processes.  The writer re-encodes with zero padding; checked here
across two fresh interpreters (the way two ``hiergame run`` differ), for the message types
whose padding varied (GameEvaluation, EvaluationSummary, AgentStateArray), against the values
(decoded back with rclpy), and for malformed bytes.
"""
from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from ros_env import require_interfaces

require_interfaces()

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from hiergame_planner.msgs import convert as cv  # noqa: E402
from hiergame_msgs_py import definitions as defs, mcap_io  # noqa: E402
from hiergame_msgs_py.cdr import CanonicalCdr, CdrError  # noqa: E402
from hiergame_msgs_py.mcap_io import BagError, BagWriter, WriterConfig  # noqa: E402
from hiergame_data.dataset import AgentState, Frame  # noqa: E402

TESTS = Path(__file__).resolve().parent
AGENTS_TYPE = "hiergame_msgs/msg/AgentStateArray"

#: Written in a fresh interpreter: the records of test_mcap_cli serialized by rclpy.
WRITE = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    import test_mcap_cli as t
    from hiergame_msgs_py.mcap_io import BagWriter, WriterConfig
    with BagWriter({out!r}, WriterConfig(wall_clock_flush=False,
                                         canonical_cdr={canonical})) as bag:
        for time, topic, msg in t.timeline():
            bag.write_message(topic, msg, round(time * 1e9))
""")


def write_in_subprocess(out: Path, canonical: bool = True) -> bytes:
    script = WRITE.format(tests=str(TESTS), out=str(out), canonical=canonical)
    subprocess.run([sys.executable, "-c", script], check=True, timeout=300,
                   capture_output=True)
    return mcap_io.mcap_path(out).read_bytes()


def test_two_processes_write_byte_identical_bags(tmp_path):
    first, second = (write_in_subprocess(tmp_path / run / "bag") for run in ("a", "b"))
    assert first == second
    assert (tmp_path / "a" / "bag" / "metadata.yaml").read_bytes() == \
        (tmp_path / "b" / "bag" / "metadata.yaml").read_bytes()


def test_without_canonical_cdr_the_values_are_still_the_same(tmp_path):
    """What holds with raw rmw bytes too: same topics, counts, times and decoded values."""
    raw = tmp_path / "raw"
    write_in_subprocess(raw, canonical=False)
    write_in_subprocess(tmp_path / "canonical")
    a = list(mcap_io.read_bag(raw))
    b = list(mcap_io.read_bag(tmp_path / "canonical"))
    assert [(m.topic, m.log_time_ns, len(m.data)) for m in a] == \
        [(m.topic, m.log_time_ns, len(m.data)) for m in b]
    assert [repr(m.decode()) for m in a] == [repr(m.decode()) for m in b]


def cdr_of(msg_type: str) -> CanonicalCdr:
    cdr = CanonicalCdr()
    cdr.add(msg_type, defs.full_text(msg_type))
    return cdr


finite = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(finite, finite, finite, st.floats(0, 40), st.booleans()),
                min_size=0, max_size=5), st.integers(0, 10_000))
def test_canonical_bytes_decode_to_the_same_frame(agents, k):
    frame = Frame(k / 10, k, tuple(
        AgentState(str(i + 1), "car" if car else "pedestrian/bicycle", k / 10, x, y, yaw, v,
                   0.0, 4.5 if car else math.nan, 1.8 if car else math.nan)
        for i, (x, y, yaw, v, car) in enumerate(agents)))
    msg = cv.frame_to_msg(frame)
    raw = serialize_message(msg)
    cdr = cdr_of(AGENTS_TYPE)
    canonical = cdr.canonical(raw, AGENTS_TYPE)
    assert len(canonical) == len(raw)
    assert repr(deserialize_message(canonical, type(msg))) == repr(msg)
    assert cdr.canonical(canonical, AGENTS_TYPE) == canonical  # a fixed point


def test_malformed_bytes_are_a_bag_error_naming_the_topic(tmp_path):
    with BagWriter(tmp_path / "bag", WriterConfig(wall_clock_flush=False)) as bag:
        bag.add_topic("/hiergame/agents", AGENTS_TYPE)
        with pytest.raises(BagError, match=r"\[bad-cdr\] topic /hiergame/agents at log time 7"):
            bag.write("/hiergame/agents", b"\x00\x01\x00\x00\xff", 7)
    with pytest.raises(CdrError, match="not registered"):
        CanonicalCdr().canonical(b"", AGENTS_TYPE)
    with pytest.raises(CdrError, match="does not parse"):
        CanonicalCdr().add("pkg/msg/Bad", "int32[ x")


def test_equal_stamps_on_two_topics_give_the_same_bytes_in_either_arrival_order(tmp_path):
    """/clock and /hiergame/map_markers stamped alike swap on arrival; the file does not."""
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Header

    def record(out: Path, order: list[tuple[str, object, int]]) -> bytes:
        with BagWriter(out, WriterConfig(wall_clock_flush=False)) as bag:
            for topic, msg, ns in order:
                bag.write_message(topic, msg, ns)
        return mcap_io.mcap_path(out).read_bytes()

    clock = [("/clock", Clock(clock=cv.to_stamp(t)), round(t * 1e9)) for t in (0.0, 0.5, 1.0)]
    marker = ("/hiergame/map_markers", Header(frame_id="map"), 0)
    late = ("/hiergame/agents", cv.frame_to_msg(Frame(0.5, 5, ())), 500_000_000)
    first = record(tmp_path / "a" / "bag", [marker, clock[0], clock[1], late, clock[2]])
    second = record(tmp_path / "b" / "bag", [clock[0], clock[1], marker, clock[2], late])
    assert first == second
    read = [(m.topic, m.log_time_ns) for m in mcap_io.read_bag(tmp_path / "a" / "bag")]
    assert read == [("/clock", 0), ("/hiergame/map_markers", 0), ("/clock", 500_000_000),
                    ("/hiergame/agents", 500_000_000), ("/clock", 1_000_000_000)]
    assert mcap_io.bag_info(tmp_path / "a" / "bag").chunks == 2  # [0, 1) s and [1, 2) s


def test_dds_tail_padding_is_kept_and_zeroed():
    """A 45-byte TrafficSignalArray arrives over DDS as 48 bytes (options 0x0003)."""
    from hiergame_msgs.msg import TrafficSignal, TrafficSignalArray

    name = "hiergame_msgs/msg/TrafficSignalArray"
    msg = TrafficSignalArray(signals=[TrafficSignal(id="1", state=1, has_next_change=True,
                                                    time_to_change=3.0, next_state=2)])
    raw = serialize_message(msg)
    assert len(raw) == 45
    received = raw[:2] + b"\x00\x03" + raw[4:] + b"\xaa\xbb\xcc"
    canonical = cdr_of(name).canonical(received, name)
    assert len(canonical) == 48 and canonical[:4] == received[:4]
    assert canonical[-3:] == bytes(3)
    assert canonical[4:45] == cdr_of(name).canonical(raw, name)[4:]
    assert repr(deserialize_message(canonical, type(msg))) == repr(msg)
    with pytest.raises(CdrError, match="do not decode|re-encode to"):
        cdr_of(name).canonical(raw + bytes(7), name)


# ------------------------------------------------------------------ the fast walker vs rosbags

def pipeline_messages() -> list[tuple[str, bytes]]:
    """(type, rclpy CDR bytes) of one message of every kind the pipeline sends, from the
    illustrative games: games, decisions of all 30 models, markers, frames, evaluations."""
    from hiergame_planner.examples import illustrative_games
    from hiergame_planner.msgs.records import Decision, GameInfo
    from hiergame_planner.nodes.markers import plan_markers
    from hiergame_planner.solver import solve_models
    import test_mcap_cli

    specs = illustrative_games()
    solutions = solve_models(specs)
    ids = [a.agent_id for a in specs["S(1)"].agents]
    decisions = cv.decisions_to_msg([Decision.from_solution(s, ids, "g", 2.5)
                                     for s in solutions.values()], specs, 12.0)
    messages = [cv.game_set_to_msg(specs, GameInfo("g", "demo", 12.0, 120), [3], ["x"]),
                decisions, plan_markers(decisions, next(iter(solutions))),
                decisions.decisions[0].agents[0]]
    messages += [msg for _, _, msg in test_mcap_cli.timeline()]
    return [(mcap_io.type_name_of(m), serialize_message(m)) for m in messages]


@pytest.fixture(scope="module")
def samples():
    cdr = CanonicalCdr()
    out = pipeline_messages()
    for name, _ in out:
        cdr.add(name, defs.full_text(name))
    return cdr, out


def test_the_walker_gives_the_bytes_of_the_rosbags_reencode(samples):
    cdr, messages = samples
    assert {name.split("/")[-1] for name, _ in messages} >= {
        "HierGameSet", "DecisionArray", "MarkerArray", "AgentDecision", "AgentStateArray",
        "GameEvaluation", "EvaluationSummary", "Clock"}
    for name, raw in messages:
        fast = cdr.canonical(raw, name)
        assert fast == cdr.reencoded(raw, name), name
        assert len(fast) == len(raw) and cdr.canonical(fast, name) == fast


@settings(max_examples=200, deadline=None)
@given(st.data())
def test_any_byte_set_to_0_or_1_walks_like_the_reencode(samples, data):
    """A byte changed anywhere (a value, a length, a padding byte): where rosbags still
    decodes it, the walker gives the same bytes (padding zeroed, values kept); where it does
    not, the walker does not silently pass a shorter or longer message.  (0 or 1: rmw writes
    bools as 0/1, and the re-encode would normalise any other bool byte.)"""
    cdr, messages = samples
    name, raw = data.draw(st.sampled_from(messages))
    k = data.draw(st.integers(4, len(raw) - 1))
    changed = raw[:k] + bytes([data.draw(st.integers(0, 1))]) + raw[k + 1:]
    try:
        reference = cdr.reencoded(changed, name)
    except CdrError:
        try:
            assert len(cdr.canonical(changed, name)) == len(changed)
        except CdrError:
            pass
        return
    assert cdr.canonical(changed, name) == reference


def test_truncated_bytes_are_an_error(samples):
    cdr, messages = samples
    for name, raw in messages:
        if name.endswith("HierGameSet") or name.endswith("DecisionArray"):
            for cut in (5, len(raw) // 2, len(raw) - 9):
                with pytest.raises(CdrError, match="do not decode"):
                    cdr.canonical(raw[:cut], name)
    with pytest.raises(CdrError, match="little-endian"):
        cdr.canonical(b"\x00\x00\x00\x00" + raw[4:], name)


def test_trimmed_cuts_what_the_serializer_leaves_past_the_message(samples):
    """``serialize_message`` on Fast DDS returns a buffer sized by the type's size estimate:
    an ``AgentDecision`` with short sequences comes with unused bytes after it, which the
    canonical pass rejects.  ``trimmed`` gives the message's own bytes (issue 11: what a worker
    process hands its node to publish), the rosbags encoding of its values; a message that
    fills its buffer is only canonicalised."""
    from hiergame_msgs.msg import AgentDecision

    name = "hiergame_msgs/msg/AgentDecision"
    msg = AgentDecision(has_level0=True, mixed=[1.0])
    raw, cdr = serialize_message(msg), cdr_of(name)
    exact = cdr.trimmed(raw, name)
    assert len(raw) - len(exact) >= 4
    with pytest.raises(CdrError, match="re-encode to"):
        cdr.canonical(raw, name)
    assert exact == cdr.reencoded(exact, name) == cdr.canonical(exact, name)
    assert repr(deserialize_message(exact, AgentDecision)) == repr(msg)
    cdr, messages = samples
    for name, raw in messages:
        exact = cdr.trimmed(raw, name)
        assert exact == cdr.canonical(raw, name)[:len(exact)] and len(raw) - len(exact) < 4
        assert exact == cdr.reencoded(exact, name), name
    with pytest.raises(CdrError, match="do not decode"):
        cdr.trimmed(raw[:5], name)
