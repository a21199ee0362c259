"""MCAP recordings (DESIGN.md 11): real bags written to tmp_path, read back, torn and recovered.

The SIGKILL test writes from a subprocess and kills it mid-stream; what it checks is
deterministic: after ``write`` returned for the message at data time t, every message logged
before t - flush_period must be recoverable (the data-clock chunking rule), whatever the timing.
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings, strategies as st

from ros_env import require_interfaces

require_interfaces()

from mcap.reader import make_reader  # noqa: E402
from mcap.exceptions import EndOfFile  # noqa: E402
from mcap.records import Chunk  # noqa: E402
from mcap.stream_reader import StreamReader  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402

from hiergame_planner.msgs import convert as cv  # noqa: E402
from hiergame_msgs_py import definitions as defs, mcap_io  # noqa: E402
from hiergame_msgs_py.cdr import CanonicalCdr  # noqa: E402
from hiergame_msgs_py.mcap_io import BagError, BagWriter, WriterConfig  # noqa: E402
from hiergame_planner.msgs.records import Decision, GameInfo  # noqa: E402
from hiergame_planner.examples import illustrative_games  # noqa: E402
from hiergame_planner.models import MODELS  # noqa: E402
from hiergame_planner.solver import solve_models  # noqa: E402
from hiergame_data.dataset import AgentState, Frame  # noqa: E402

BATCH = WriterConfig(wall_clock_flush=False)
AGENTS = "/hiergame/agents"


def frame(k: int) -> Frame:
    """Frame k of a synthetic 10 Hz stream with three agents."""
    t = k / 10
    return Frame(t, k, tuple(AgentState(str(i), "car", t, i + 0.5 * k, 2.0 * i, 0.1 * i,
                                        5.0, 0.2, 4.5, 1.8) for i in range(1, 4)))


def write_frames(path: Path, n: int, config: WriterConfig = BATCH) -> list[bytes]:
    """Write n frames; returns the bytes the bag holds (canonical CDR unless switched off)."""
    payloads = [serialize_message(cv.frame_to_msg(frame(k))) for k in range(n)]
    with BagWriter(path, config) as bag:
        bag.add_topic(AGENTS, "hiergame_msgs/msg/AgentStateArray")
        for k, data in enumerate(payloads):
            bag.write(AGENTS, data, k * 100_000_000)
    if not config.canonical_cdr:
        return payloads
    cdr = CanonicalCdr()
    cdr.add("hiergame_msgs/msg/AgentStateArray",
            defs.full_text("hiergame_msgs/msg/AgentStateArray"))
    return [cdr.canonical(p, "hiergame_msgs/msg/AgentStateArray") for p in payloads]


def test_bag_round_trip_and_rosbag2_layout(tmp_path):
    specs = illustrative_games()
    solutions = solve_models(specs)
    decisions = [Decision.from_solution(solutions[m.name], [1, 2], "g", 1.0) for m in MODELS]
    game = cv.game_to_msg(specs["S(1+B)"], GameInfo("g", "demo", 1.0, 10))
    bag = tmp_path / "run"
    with BagWriter(bag, BATCH, custom_data={"dataset": "demo"}) as w:
        for k in range(20):
            w.write_message(AGENTS, cv.frame_to_msg(frame(k)), k * 100_000_000)
        w.write_message("/hiergame/games", game, 1_000_000_000)
        w.write_message("/hiergame/decisions", cv.decisions_to_msg(decisions, specs, 1.0),
                        1_000_000_001)
    info = mcap_io.bag_info(bag)
    assert info.profile == "ros2" and info.messages == 22
    assert info.topics[AGENTS] == mcap_io.TopicInfo("hiergame_msgs/msg/AgentStateArray", 20)
    assert info.start_ns == 0 and info.end_ns == 1_900_000_000

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 8 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["run_0.mcap"] and meta["message_count"] == 22
    assert meta["duration"]["nanoseconds"] == 1_900_000_000
    assert meta["custom_data"] == {"dataset": "demo"}
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert topics["/hiergame/games"]["topic_metadata"]["type"] == "hiergame_msgs/msg/HierGame"
    assert topics[AGENTS]["message_count"] == 20
    assert topics[AGENTS]["topic_metadata"]["type_description_hash"].startswith("RIHS01_")

    with open(bag / "run_0.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg"
            assert schema.data.decode() == defs.full_text(schema.name)
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert yaml.safe_load(channel.metadata["offered_qos_profiles"])[0]["reliability"] == 1
        names = [m.name for m in reader.iter_metadata()]
        assert names == ["rosbag2"]

    # the file is in (log time, topic) order (sort_on_close): frame 10 and the game share 1.0 s
    messages = list(mcap_io.read_bag(bag))
    assert [m.topic for m in messages] == [AGENTS] * 11 + ["/hiergame/games",
                                                           "/hiergame/decisions"] + [AGENTS] * 9
    messages = [m for m in messages if m.topic == AGENTS] + \
        [m for m in messages if m.topic != AGENTS]
    assert [cv.frame_from_msg(m.decode()) for m in messages[:20]] == [frame(k) for k in range(20)]
    spec, game_info = cv.game_from_msg(messages[20].decode())
    assert game_info == GameInfo("g", "demo", 1.0, 10) and spec.shape == (2, 2)
    assert cv.decisions_from_msg(messages[21].decode()) == decisions
    assert [m.topic for m in mcap_io.read_bag(bag, topics=["/hiergame/games"])] == \
        ["/hiergame/games"]


def test_real_recording_bag(ep0_dir, tmp_path):
    """Ten seconds of the shared sample at 10 Hz, written and read back frame for frame."""
    from hiergame_data.catalog import open_dataset
    frames = list(open_dataset(f"interaction:{ep0_dir}").frames(start=55.0, end=65.0))
    with BagWriter(tmp_path / "ep0", BATCH) as bag:
        for f in frames:
            bag.write_message(AGENTS, cv.frame_to_msg(f), round(f.t * 1e9))
    info = mcap_io.bag_info(tmp_path / "ep0")
    assert info.messages == len(frames) == 101 and info.chunks == 11
    assert [cv.frame_from_msg(m.decode()) for m in mcap_io.read_bag(tmp_path / "ep0")] == frames


def test_same_input_gives_byte_identical_bags(tmp_path):
    for run in ("1", "2"):
        write_frames(tmp_path / run / "bag", 50)
    for name in ("bag_0.mcap", "metadata.yaml"):
        assert (tmp_path / "1" / "bag" / name).read_bytes() == \
            (tmp_path / "2" / "bag" / name).read_bytes()


def test_a_nodes_own_canonical_bytes_are_written_as_they_are(tmp_path):
    """``already_canonical`` (the recorder's own messages, ``nodes.common.serialized``) skips
    the second padding walk and writes the same bytes; it is not a licence for raw input."""
    from hiergame_planner.nodes.common import serialized
    msgs = [cv.frame_to_msg(frame(k)) for k in range(20)]
    for run, flag in (("walked", False), ("as_is", True)):
        with BagWriter(tmp_path / run / "bag", BATCH) as bag:
            bag.add_topic(AGENTS, "hiergame_msgs/msg/AgentStateArray")
            for k, msg in enumerate(msgs):
                bag.write(AGENTS, serialized(msg), k * 100_000_000, already_canonical=flag)
    for name in ("bag_0.mcap", "metadata.yaml"):
        assert (tmp_path / "walked" / "bag" / name).read_bytes() == \
            (tmp_path / "as_is" / "bag" / name).read_bytes()


def test_chunks_close_every_flush_period_of_data(tmp_path):
    write_frames(tmp_path / "bag", 55, WriterConfig(wall_clock_flush=False, flush_period=1.0))
    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) == 6  # 5.5 s of data at 10 Hz, one chunk per second of log time
    assert all(c.message_end_time - c.message_start_time < 1_000_000_000 for c in chunks)
    assert [c.message_start_time for c in chunks] == [k * 1_000_000_000 for k in range(6)]



@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_chunks_are_compressed_once_in_the_finished_file(tmp_path, compression):
    """With ``sort_on_close`` the file being recorded holds uncompressed chunks (it is
    rewritten at close) and the finished one the configured compression, with the same
    messages; without it the chunks are compressed as they are written."""
    config = WriterConfig(wall_clock_flush=False, compression=compression)
    payloads = [serialize_message(cv.frame_to_msg(frame(k))) for k in range(25)]

    def torn_chunk_compressions(path: Path) -> set[str]:  # a file being recorded: no summary
        found: set[str] = set()
        with open(path, "rb") as f, contextlib.suppress(EndOfFile):
            found.update(r.compression for r in StreamReader(f, emit_chunks=True).records
                         if isinstance(r, Chunk))
        return found

    def chunk_compressions(path: Path) -> set[str]:
        with open(path, "rb") as f:
            return {c.compression for c in make_reader(f).get_summary().chunk_indexes}

    for sort in (True, False):
        bag = BagWriter(tmp_path / f"sort{sort}", dataclasses.replace(config, sort_on_close=sort))
        bag.add_topic(AGENTS, "hiergame_msgs/msg/AgentStateArray")
        for k, data in enumerate(payloads):
            bag.write(AGENTS, data, k * 100_000_000)
        bag.flush()
        expected = "" if compression == "none" else compression
        assert torn_chunk_compressions(bag.file) == {"" if sort else expected}
        assert mcap_io.recover(bag.path, tmp_path / f"live{sort}").messages == 25
        bag.close()
        assert chunk_compressions(bag.file) == {expected}
        assert [m.data for m in mcap_io.read_bag(bag.path)] == \
            [m.data for m in mcap_io.read_bag(tmp_path / f"live{sort}")]

def torn_copy(src: Path, dst: Path, size: int | None = None) -> Path:
    """A copy of a bag's .mcap cut to ``size`` bytes (default: as it is now), no metadata."""
    dst.mkdir()
    data = mcap_io.mcap_path(src).read_bytes()
    out = dst / f"{dst.name}_0.mcap"
    out.write_bytes(data if size is None else data[:size])
    return out


def test_wall_clock_flush_with_an_injected_clock(tmp_path):
    now = [100.0]
    bag = BagWriter(tmp_path / "live", WriterConfig(wall_clock_flush=False, flush_period=1.0),
                    clock=lambda: now[0])
    bag.add_topic(AGENTS, "hiergame_msgs/msg/AgentStateArray")
    bag.write(AGENTS, serialize_message(cv.frame_to_msg(frame(0))), 0)
    assert not bag.flush_due(100.5)
    report = mcap_io.recover(torn_copy(bag.path, tmp_path / "t1"), tmp_path / "r1")
    assert report.messages == 0 and not report.complete
    assert bag.flush_due(101.0) and not bag.flush_due(105.0)  # nothing pending any more
    assert mcap_io.recover(torn_copy(bag.path, tmp_path / "t2"), tmp_path / "r2").messages == 1
    bag.close()
    assert mcap_io.recover(bag.path, tmp_path / "r3").complete


def test_wall_clock_timer_thread_flushes_an_idle_writer(tmp_path):
    bag = BagWriter(tmp_path / "live", WriterConfig(flush_period=0.2))
    bag.add_topic(AGENTS, "hiergame_msgs/msg/AgentStateArray")
    bag.write(AGENTS, serialize_message(cv.frame_to_msg(frame(0))), 0)
    deadline = time.monotonic() + 30.0  # generous: only waits for the thread, asserts no timing
    while bag.flushes == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert bag.flushes == 1
    assert mcap_io.recover(torn_copy(bag.path, tmp_path / "t"), tmp_path / "r").messages == 1
    bag.close()


CHILD = textwrap.dedent("""
    import sys, time
    from rclpy.serialization import serialize_message
    from hiergame_planner.msgs import convert as cv
    from hiergame_msgs_py.mcap_io import BagWriter, WriterConfig
    from hiergame_data.dataset import AgentState, Frame
    bag = BagWriter(sys.argv[1], WriterConfig(flush_period=1.0))
    bag.add_topic("/hiergame/agents", "hiergame_msgs/msg/AgentStateArray")
    k = 0
    while True:  # 20 Hz of data, written 4x faster than real time, until killed
        t = k / 20
        f = Frame(t, k, (AgentState("1", "car", t, float(k), 0.0, 0.0, 5.0, 0.0, 4.5, 1.8),))
        bag.write("/hiergame/agents", serialize_message(cv.frame_to_msg(f)), k * 50_000_000)
        print(k, flush=True)
        k += 1
        time.sleep(0.0125)
""")


def test_sigkill_mid_stream_loses_at_most_one_second(tmp_path):
    bag = tmp_path / "killed"
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(bag)], stdout=subprocess.PIPE,
                             text=True, env=os.environ.copy())
    try:
        last = -1
        for line in child.stdout:
            last = int(line)
            if last >= 130:  # 6.5 s of data: several closed chunks and an open one
                break
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    assert last >= 130, "the writer subprocess died early"
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(BagError, match="recover"):
        list(mcap_io.read_bag(bag))
    report = mcap_io.recover(bag, tmp_path / "recovered")
    assert not report.complete and report.chunks >= 5
    # every message logged >= 1 s (20 messages) before the last acknowledged one survived
    assert report.messages >= last + 1 - 20
    messages = list(mcap_io.read_bag(tmp_path / "recovered"))
    assert len(messages) == report.messages == mcap_io.bag_info(tmp_path / "recovered").messages
    assert [m.log_time_ns for m in messages] == [k * 50_000_000 for k in range(len(messages))]
    assert [cv.frame_from_msg(m.decode()).agents[0].x for m in messages] == \
        [float(k) for k in range(len(messages))]
    meta = yaml.safe_load((tmp_path / "recovered" / "metadata.yaml").read_text())
    assert meta["rosbag2_bagfile_information"]["message_count"] == len(messages)


@pytest.fixture(scope="module")
def finished_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "full"
    payloads = write_frames(path, 60, WriterConfig(wall_clock_flush=False, flush_period=0.5))
    return path, payloads


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 1.0))
def test_recovery_of_any_truncation_keeps_a_prefix(finished_bag, tmp_path_factory, fraction):
    path, payloads = finished_bag
    data = mcap_io.mcap_path(path).read_bytes()
    size = int(fraction * len(data))
    work = tmp_path_factory.mktemp("cut")
    report = mcap_io.recover(torn_copy(path, work / "torn", size), work / "rec")
    got = [m.data for m in mcap_io.read_bag(work / "rec")]
    assert got == payloads[:len(got)] and report.messages == len(got)
    assert report.bytes_read <= max(size, 8)
    if size == len(data):
        assert report.complete and got == payloads


def test_recovery_stops_at_a_corrupt_chunk(finished_bag, tmp_path):
    path, payloads = finished_bag
    with open(mcap_io.mcap_path(path), "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    data = bytearray(mcap_io.mcap_path(path).read_bytes())
    third = chunks[2]
    data[third.chunk_start_offset + third.chunk_length - 5] ^= 0xFF  # inside its compressed data
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "bad_0.mcap").write_bytes(bytes(data))
    report = mcap_io.recover(tmp_path / "bad", tmp_path / "rec")
    assert report.stopped.startswith("corrupt record at byte")
    assert report.chunks == 2 and report.messages == 10  # two chunks of 0.5 s at 10 Hz
    assert [m.data for m in mcap_io.read_bag(tmp_path / "rec")] == payloads[:10]


def test_writer_and_reader_errors(tmp_path):
    write_frames(tmp_path / "bag", 3)
    with pytest.raises(BagError, match="exists already"):
        BagWriter(tmp_path / "bag")
    with BagWriter(tmp_path / "new", BATCH) as bag:
        with pytest.raises(BagError, match="not registered"):
            bag.write("/nope", b"\x00", 0)
        bag.add_topic(AGENTS, "hiergame_msgs/msg/AgentStateArray")
        with pytest.raises(BagError, match="has type"):
            bag.add_topic(AGENTS, "hiergame_msgs/msg/HierGame")
        with pytest.raises(BagError, match="log time must be >= 0"):
            bag.write(AGENTS, b"", -1)
    with pytest.raises(BagError, match="closed"):
        bag.write(AGENTS, b"", 0)
    with pytest.raises(BagError, match="no such bag"):
        mcap_io.bag_info(tmp_path / "missing")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk_0.mcap").write_bytes(b"not an mcap file")
    with pytest.raises(BagError, match="bad magic"):
        mcap_io.recover(tmp_path / "junk", tmp_path / "out")
    with pytest.raises(BagError, match="not importable"):
        mcap_io.message_class("nosuch_msgs/msg/Thing")
    with pytest.raises(ValueError, match="compression"):
        WriterConfig(compression="bz2")


def test_command_line_info_and_recover(tmp_path, capsys):
    from hiergame_planner import cli  # the command line is the top layer, above mcap_io

    write_frames(tmp_path / "bag", 25)  # chunks of 10, 10 and 5 messages
    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as f:
        last = make_reader(f).get_summary().chunk_indexes[-1]
    torn = torn_copy(tmp_path / "bag", tmp_path / "torn", last.chunk_start_offset + 40)
    assert cli.main(["mcap", "recover", str(torn.parent), str(tmp_path / "fixed")]) == 0
    assert "recovered 20 messages from 2 chunks" in capsys.readouterr().out
    assert cli.main(["mcap", "info", str(tmp_path / "fixed")]) == 0
    assert "/hiergame/agents  hiergame_msgs/msg/AgentStateArray  20" in capsys.readouterr().out
    assert cli.main(["mcap", "info", str(torn.parent)]) == 2
    assert "error:" in capsys.readouterr().err


def test_raw_writing_and_recovery_need_no_rclpy(tmp_path):
    """The MCAP side works without rclpy (blocked in a fresh interpreter)."""
    script = textwrap.dedent(f"""
        import sys
        sys.modules["rclpy"] = None
        from hiergame_msgs_py.mcap_io import BagWriter, WriterConfig, recover, read_bag
        with BagWriter({str(tmp_path / 'raw')!r}, WriterConfig(wall_clock_flush=False)) as bag:
            bag.add_topic("/x", "std_msgs/msg/Header")
            bag.write("/x", b"\\x00\\x01\\x00\\x00" + bytes(8) + b"\\x01" + bytes(4), 5)
        r = recover({str(tmp_path / 'raw')!r}, {str(tmp_path / 'copy')!r})
        print(r.messages, r.complete, len(list(read_bag({str(tmp_path / 'copy')!r}))))
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True, timeout=120).stdout
    assert out.split() == ["1", "True", "1"]


def test_command_reports_a_non_mcap_file_without_a_traceback(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    out = subprocess.run([sys.executable, "-m", "hiergame_planner.cli", "mcap", "info", str(junk)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.startswith("hiergame mcap info: error: ") and str(junk) in out.stderr
