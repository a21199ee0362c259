"""Messages decoded from CDR bytes (``msgs.wire``, ``hiergame_msgs_py.cdr_decode``) equal rclpy's.

Every ``HierGameSet``, ``DecisionArray`` and ``AgentStateArray`` of a harness bag (EP0, 0-20 s)
decodes to the same values as ``rclpy.serialization.deserialize_message`` gives, field by field
(arrays by type code and bytes, floats by bit pattern), and converts to the same core objects.
Damaged bytes -- truncated, a count or string length too large, a NaN in a trajectory, an
unknown enum code or name, random bytes overwritten -- give the same ``MessageError`` text both
ways, or, where rclpy cannot deserialise them, a ``CdrError`` naming the type.
"""
from __future__ import annotations

import dataclasses
import enum
import math
import os
import struct
from array import array

import numpy as np
import pytest
from hypothesis import given, strategies as st
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ros_env import require_interfaces

require_interfaces()

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from hiergame_msgs import msg as M  # noqa: E402
from hiergame_msgs_py.cdr import CdrError  # noqa: E402
from hiergame_msgs_py.cdr_decode import CdrDecoder  # noqa: E402
from hiergame_msgs_py.definitions import full_text  # noqa: E402
from hiergame_msgs_py.mcap_io import read_bag, type_name_of  # noqa: E402
from hiergame_planner.harness import run_pipeline  # noqa: E402
from hiergame_planner.msgs.convert import (MessageError, decisions_from_msg,  # noqa: E402
                                           frame_from_msg, game_set_from_msg)
from hiergame_planner.msgs.wire import from_cdr  # noqa: E402
from shared_data import EP0, require_ep0  # noqa: E402
import test_nodes  # noqa: E402

ros = test_nodes.ros  # the live nodes' fixture (pytest finds it by its name here)
spin_until = test_nodes.spin_until

DOMAIN = 50 + os.getpid() % 50

TYPES = {"/hiergame/games": M.HierGameSet, "/hiergame/decisions": M.DecisionArray,
         "/hiergame/agents": M.AgentStateArray}
CONVERT = {M.HierGameSet: game_set_from_msg, M.DecisionArray: decisions_from_msg,
           M.AgentStateArray: frame_from_msg}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> dict:
    """{message class: [CDR bytes, ...]} of a harness run on EP0 0-20 s (all 30 models)."""
    require_ep0()
    bag = tmp_path_factory.mktemp("cdr") / "bag"
    run_pipeline(f"interaction:{EP0}", bag, 0.0, 20.0, domain_id=DOMAIN,
                 params={"report": False})
    out: dict = {cls: [] for cls in TYPES.values()}
    for m in read_bag(bag, list(TYPES)):
        out[TYPES[m.topic]].append(m.data)
    assert all(out.values())
    return out


#: rosbags' pure-Python CDR decoder of the three types (the referee where rclpy is lenient).
_ROSBAGS = get_typestore(Stores.EMPTY)
for _cls in CONVERT:
    _ROSBAGS.register(get_types_from_msg(full_text(type_name_of(_cls)), type_name_of(_cls)))


# ------------------------------------------------------------------ comparisons
def same_fields(light, rosidl, path: str = "msg") -> None:
    """``light`` has the class name, the fields and the values (of the same types) of the
    rosidl message ``rosidl``."""
    assert type_name_of(light) == type_name_of(rosidl), path
    names = list(rosidl.get_fields_and_field_types())
    assert list(type(light).__slots__) == names, path
    for name in names:
        same_value(getattr(light, name), getattr(rosidl, name), f"{path}.{name}")


def same_value(a, b, path: str) -> None:
    if hasattr(b, "get_fields_and_field_types"):
        same_fields(a, b, path)
    elif isinstance(b, list):
        assert type(a) is list and len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b)):
            same_value(x, y, f"{path}[{k}]")
    elif isinstance(b, array):
        assert type(a) is array and a.typecode == b.typecode and a.tobytes() == b.tobytes(), path
    elif isinstance(b, float):
        assert type(a) is float and struct.pack("<d", a) == struct.pack("<d", b), path
    else:
        assert type(a) is type(b) and a == b, path


def same_core(a, b, path: str = "out") -> None:
    """Core objects equal in type and value, arrays by dtype, shape and bytes, floats by bit
    pattern (NaN equals NaN)."""
    assert type(a) is type(b), path
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            same_core(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), path
    elif isinstance(a, dict):
        assert list(a) == list(b), path
        for k in a:
            same_core(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b)):
            same_core(x, y, f"{path}[{k}]")
    elif isinstance(a, float):
        assert struct.pack("<d", a) == struct.pack("<d", b), path
    elif isinstance(a, (str, int, bool, enum.Enum, type(None))):
        assert a == b, path
    else:
        assert a == b, path


def outcome(data: bytes, cls, decode):
    """("cdr", None) when ``decode`` cannot decode the bytes, else ("error", the
    ``MessageError`` text) or ("ok", the core objects) of the conversion."""
    try:
        msg = decode(data)
    except CdrError as exc:
        assert type_name_of(cls) in str(exc)
        return "cdr", None
    except Exception:  # noqa: BLE001 -- rclpy's RMWError and friends
        return "cdr", None
    try:
        return "ok", CONVERT[cls](msg)
    except MessageError as exc:
        return "error", str(exc)


def same_outcome(data: bytes, cls) -> str:
    """Both decoders give the same outcome for ``data``; its kind.  Only where the bytes end
    inside the message may rclpy go on (a sequence count past the end: Fast DDS's type support
    prints "sequence size exceeds remaining buffer" and returns the message filled so far,
    defaults after) while the light decoder raises ``CdrError``; rosbags' decoder must then
    fail too."""
    rosidl = outcome(data, cls, lambda d: deserialize_message(d, cls))
    light = outcome(data, cls, lambda d: from_cdr(d, cls))
    if light[0] == "cdr" and rosidl[0] != "cdr":
        with pytest.raises(Exception):  # noqa: B017 -- any decoding error
            _ROSBAGS.deserialize_cdr(data, type_name_of(cls))
        return "cdr"
    assert rosidl[0] == light[0], (rosidl[0], light[0], rosidl[1] if rosidl[0] == "error"
                                   else None)
    if rosidl[0] == "ok":
        same_core(light[1], rosidl[1])
    else:
        assert rosidl[1] == light[1]
    return rosidl[0]


# ------------------------------------------------------------------ clean messages
@pytest.mark.parametrize("cls", list(CONVERT))
def test_every_recorded_message_decodes_as_rclpy_does(recorded, cls):
    for data in recorded[cls]:
        light, rosidl = from_cdr(data, cls), deserialize_message(data, cls)
        same_fields(light, rosidl)
        same_core(CONVERT[cls](light), CONVERT[cls](rosidl))


def test_bytes_after_the_message_are_ignored_as_rclpy_does(recorded):
    data = recorded[M.DecisionArray][0]
    assert same_outcome(data + b"\x07" * 11, M.DecisionArray) == "ok"
    # serialize_message's own output runs on past the message (its buffer estimate)
    rosidl = deserialize_message(data, M.DecisionArray)
    same_fields(from_cdr(serialize_message(rosidl), M.DecisionArray), rosidl)


def test_light_messages_compare_and_print_by_value(recorded):
    data = recorded[M.HierGameSet][0]
    a, b = from_cdr(data, M.HierGameSet), from_cdr(data, M.HierGameSet)
    assert a == b and a is not b
    b.games[0].agents[0].options[0].manoeuvre.kind += 1
    assert a != b
    assert repr(a).startswith("hiergame_msgs.msg.HierGameSet(header=std_msgs.msg.Header(")


# ------------------------------------------------------------------ damaged bytes
@pytest.mark.parametrize("cls", list(CONVERT))
def test_truncated_bytes_fail_both_ways(recorded, cls):
    data = recorded[cls][1]
    cuts = sorted(set(range(0, 64)) | set(range(64, len(data), max(1, len(data) // 60))))
    for cut in cuts:
        assert same_outcome(data[:cut], cls) == "cdr", cut
    with pytest.raises(CdrError, match=r"HierGameSet: 10 bytes do not decode as its CDR "
                       r"\(they end inside the message\)") if cls is M.HierGameSet else \
            pytest.raises(CdrError, match="end inside"):
        from_cdr(data[:10], cls)


def _game_set_counts(data: bytes) -> tuple[int, int]:
    """Offsets of the ``games`` count and of the first game's ``game_id`` length in the CDR of
    a ``HierGameSet`` (header: stamp 8 bytes, frame_id string; then the game_id string)."""
    p = 4 + 8
    p += 4 + struct.unpack_from("<I", data, p)[0]  # header.frame_id
    p += -(p - 4) % 4
    p += 4 + struct.unpack_from("<I", data, p)[0]  # game_id
    games = p + (-(p - 4) % 4)
    q = games + 4 + 8  # games[0].header.stamp
    q += 4 + struct.unpack_from("<I", data, q)[0]
    return games, q + (-(q - 4) % 4)


@pytest.mark.parametrize("value", [2 ** 32 - 1, 10 ** 6, 4])
def test_a_count_or_length_too_large_fails_both_ways(recorded, value):
    data = recorded[M.HierGameSet][0]
    games, game_id = _game_set_counts(data)
    for offset in (games, game_id):
        bad = bytearray(data)
        old = struct.unpack_from("<I", data, offset)[0]
        struct.pack_into("<I", bad, offset, old + value if value == 4 else value)
        assert same_outcome(bytes(bad), M.HierGameSet) == "cdr"


def test_a_string_of_length_zero_fails_both_ways(recorded):
    data = recorded[M.HierGameSet][0]
    bad = bytearray(data)
    struct.pack_into("<I", bad, _game_set_counts(data)[1], 0)
    assert same_outcome(bytes(bad), M.HierGameSet) == "cdr"
    with pytest.raises(CdrError, match="a string of length 0"):
        from_cdr(bytes(bad), M.HierGameSet)


def _damaged(data: bytes, cls, change) -> bytes:
    """The CDR of the rosidl message of ``data`` after ``change(msg)``."""
    msg = deserialize_message(data, cls)
    change(msg)
    return serialize_message(msg)


def _nan(msg):
    option = msg.games[0].agents[0].options[0]
    option.x[3] = math.nan


def _kind(msg):
    msg.games[-1].agents[-1].options[-1].manoeuvre.kind = 99


def _level(msg):
    msg.games[0].agents[0].has_factors = True
    msg.games[0].agents[0].factors.segment = "nowhere"


def _collision(msg):
    game = next(g for g in msg.games if g.collisions)  # StopIteration: not this game set
    game.collisions[0].type = 7


def _speed(msg):
    agent = next(a for d in msg.decisions for a in d.agents if a.has_chosen)
    agent.chosen_trajectory.v[1] = -0.5


def _model(msg):
    msg.decisions[3].model = "NoSuchModel"


def _profile(msg):
    agent = next(a for d in msg.decisions for a in d.agents if a.profiles)
    agent.profiles[0].profile[0] = 77


def _frame(msg):
    msg.agents[0].v = math.inf


@pytest.mark.parametrize("cls,change,text", [
    (M.HierGameSet, _nan, r"games\[0\]\.agents\[0\]\.options\[0\]\.x\[3\]: \(sample 0, step 3\) "
     r"must be finite, got nan"),
    (M.HierGameSet, _kind, r"manoeuvre\.kind: unknown manoeuvre kind 99"),
    (M.HierGameSet, _level, r"factors\.segment: unknown value 'nowhere'"),
    (M.HierGameSet, _collision, r"collisions\[0\]\.type: unknown collision type 7"),
    (M.DecisionArray, _speed, r"chosen_trajectory\.v\[1\]: speed must be >= 0, got -0.5"),
    (M.DecisionArray, _model, r"decisions\[3\]\.model: "),
    (M.DecisionArray, _profile, r"profiles\[0\]\.profile\[0\]: index 77 out of range"),
    (M.AgentStateArray, _frame, r"agents\[0\]\.v: must be finite, got inf"),
])
def test_invalid_values_give_the_same_message_error(recorded, cls, change, text):
    data = None
    for good in recorded[cls][2:]:  # the first message the change applies to
        try:
            data = _damaged(good, cls, change)
            break
        except StopIteration:
            continue
    assert data is not None
    assert same_outcome(data, cls) == "error"
    with pytest.raises(MessageError, match=text):
        CONVERT[cls](from_cdr(data, cls))


@given(st.data())
def test_overwritten_bytes_give_the_same_outcome_both_ways(recorded, data):
    cls = data.draw(st.sampled_from(list(CONVERT)))
    raw = bytearray(data.draw(st.sampled_from(recorded[cls][:4])))
    for _ in range(data.draw(st.integers(1, 4))):
        offset = data.draw(st.integers(0, len(raw) - 1))
        raw[offset] = data.draw(st.sampled_from([0, 1, 2, 0x7f, 0x80, 0xff]))
    same_outcome(bytes(raw), cls)


def test_unknown_encapsulation_and_unregistered_types_are_named():
    decoder = CdrDecoder()
    with pytest.raises(CdrError, match="type not registered"):
        decoder.decode(b"\x00\x01\x00\x00", "hiergame_msgs/msg/StreamEnd")
    data = serialize_message(M.StreamEnd(node="n", topic="t", count=1))
    for head in (b"\x00\x00", b"\x00\x03", b""):
        with pytest.raises(CdrError, match=r"StreamEnd: .*\(not a little-endian CDR"):
            from_cdr(head + data[2:] if head else b"\x00", M.StreamEnd)


def test_strings_as_rosidl_gives_them():
    """A string ends at its first NUL; invalid UTF-8 becomes U+FFFD; any non-zero bool byte
    is True (what Fast DDS and rosidl do)."""
    good = bytearray(serialize_message(M.StateFactors(segment="ab", next_change="x",
                                                      speed="yz", pedestrian=True,
                                                      relev_vehicle="w")))
    for offset, value in ((9, 0), (10, ord("c")), (8, 0xff), (27, 2), (27, 0xff)):
        bad = bytearray(good)
        bad[offset] = value
        same_fields(from_cdr(bytes(bad), M.StateFactors),
                    deserialize_message(bytes(bad), M.StateFactors))


def test_unsupported_layouts_are_refused_when_registered():
    decoder = CdrDecoder()
    for text in ("float64[3] xyz\n", "byte[] data\n", "wstring w\n"):
        with pytest.raises(CdrError):
            decoder.add("test_msgs/msg/Odd", text)
        decoder = CdrDecoder()


def test_the_solver_rejects_bytes_that_do_not_decode_and_goes_on(ros, capfd):
    """A game set cut short is rejected with one log line naming the type and why, counted as
    a game handled (so the solver's end of stream still comes); the next game is solved."""
    from hiergame_planner.examples import illustrative_games
    from hiergame_planner.msgs.convert import game_set_to_msg
    from hiergame_planner.msgs.records import GameInfo
    from hiergame_planner.nodes import common

    solver, games, executor = test_nodes.solver_and_games(ros)
    good = common.serialized(game_set_to_msg(illustrative_games(), GameInfo("g1", time=3.0)))
    games.publish(good[:len(good) // 2])
    games.publish(good)
    spin_until(executor, lambda: solver.games_done == 2)
    assert solver.rejected == {common.TOPIC_GAMES: 1} and solver.decisions_sent == 1
    lines = [ln for ln in capfd.readouterr().err.splitlines() if "rejected" in ln]
    assert len(lines) == 1
    assert f"/hiergame/games: hiergame_msgs/msg/HierGameSet: {len(good) // 2} bytes do not " \
        "decode as its CDR (they end inside the message)" in lines[0]
