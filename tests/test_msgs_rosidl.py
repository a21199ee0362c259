"""The slot-by-slot message builders (``msgs/rosidl.py``, issue 11) and the bulk checks of
``decisions_from_msg``.

A built message must be the message rosidl's generated constructor makes from the same values:
equal slot by slot (same types, floats bit for bit, every slot of every sub-message set) and
the same CDR bytes (padding zeroed, ``CanonicalCdr``).  This is checked for each builder on
hand-built and random values, and for the conversions that use them (decisions, markers) on
the illustrative games, by rebuilding their output through the generated constructors.
"""
from __future__ import annotations

import math
import re
import struct
from array import array
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ros_env import require_interfaces

require_interfaces()

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402

from hiergame_msgs import msg as M  # noqa: E402
from hiergame_msgs_py.cdr import CanonicalCdr, CdrError  # noqa: E402
from hiergame_msgs_py.definitions import full_text  # noqa: E402
from hiergame_msgs_py.mcap_io import type_name_of  # noqa: E402
from hiergame_planner.examples import illustrative_games  # noqa: E402
from hiergame_planner.foxglove.game_view import game_view  # noqa: E402
from hiergame_planner.models import MODELS  # noqa: E402
from hiergame_planner.msgs import convert as cv, rosidl as R  # noqa: E402
from hiergame_planner.msgs.records import Decision  # noqa: E402
from hiergame_planner.nodes import markers  # noqa: E402
from hiergame_planner.solver import solve_models  # noqa: E402

_CDR = CanonicalCdr()


def is_message(value) -> bool:
    return hasattr(type(value), "_fields_and_field_types")


def regenerate(value):
    """``value`` rebuilt through the generated constructors (sequences copied as they copy)."""
    if is_message(value):
        return type(value)(**{name: regenerate(getattr(value, name))
                              for name in value.get_fields_and_field_types()})
    if isinstance(value, list):
        return [regenerate(v) for v in value]
    return value


def same(a, b, path: str = "msg") -> None:
    """Assert ``a`` and ``b`` are the same message: type, every slot (``_check_fields``
    included), arrays by type code and bytes, floats bit for bit."""
    assert type(a) is type(b), f"{path}: {type(a).__name__} vs {type(b).__name__}"
    if is_message(a):
        for slot in type(a).__slots__:
            same(getattr(a, slot), getattr(b, slot), f"{path}.{slot}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{path}[{k}]")
    elif isinstance(a, array):
        assert (a.typecode, a.tobytes()) == (b.typecode, b.tobytes()), path
    elif isinstance(a, float):
        assert struct.pack("<d", a) == struct.pack("<d", b), f"{path}: {a!r} vs {b!r}"
    else:
        assert a == b, f"{path}: {a!r} vs {b!r}"


def cdr(msg) -> bytes:
    """The message's CDR bytes with zeroed padding.  ``serialize_message`` on Fast DDS may
    leave bytes past the message's end (its buffer is sized by the type's estimate; the
    workers brief); ``CanonicalCdr`` names the true length and the bytes are cut there."""
    name = type_name_of(msg)
    _CDR.add(name, full_text(name))
    data = serialize_message(msg)
    try:
        return _CDR.canonical(data, name)
    except CdrError as exc:
        used = re.search(r"re-encode to (\d+) bytes \(trailing data", str(exc))
        if used is None:
            raise
        return _CDR.canonical(data[:int(used.group(1))], name)


def check(built, generated=None) -> None:
    """``built`` equals ``generated`` (default: itself rebuilt by the generated constructors)
    slot by slot and as CDR bytes."""
    generated = regenerate(built) if generated is None else generated
    same(built, generated)
    assert cdr(built) == cdr(generated)


floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
uint32 = st.integers(0, 2 ** 32 - 1)
doubles = st.lists(floats, max_size=8).map(lambda v: array("d", v))
text = st.text(max_size=12)


# ----------------------------------------------------------------------------- builders

@settings(max_examples=40, deadline=None)
@given(floats, floats, floats, st.integers(-2 ** 31, 2 ** 31 - 1), uint32, text)
def test_small_builders_are_the_generated_messages(x, y, z, sec, nanosec, frame):
    check(R.point(x, y, z), Point(x=x, y=y, z=z))
    check(R.stamp(sec, nanosec), Time(sec=sec, nanosec=nanosec))
    check(R.header(R.stamp(sec, nanosec), frame),
          Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame))
    xy = np.array([[x, y], [y, x]])
    for p, (a, b) in zip(R.points(xy, z), xy):
        check(p, Point(x=float(a), y=float(b), z=z))


@settings(max_examples=40, deadline=None)
@given(doubles, doubles, st.integers(0, 255), st.integers(0, 255),
       st.lists(uint32, max_size=4).map(lambda v: array("I", v)))
def test_game_and_decision_builders_are_the_generated_messages(a, b, kind, mode, profile):
    check(R.manoeuvre(kind, mode), M.Manoeuvre(kind=kind, mode=mode))
    check(R.trajectory(a, b, a, b, a), M.Trajectory(t=a, x=b, y=a, yaw=b, v=a))
    check(R.solution_profile(profile, a), M.SolutionProfile(profile=profile, values=a))


@settings(max_examples=40, deadline=None)
@given(st.integers(-2 ** 63, 2 ** 63 - 1), uint32, doubles, st.booleans(), floats, text,
       st.integers(0, 3))
def test_agent_and_model_decisions_are_the_generated_messages(agent_id, n, values, flag, alpha,
                                                              name, count):
    fields = dict(agent_id=agent_id, n_options=n, solution=array("I", range(count)),
                  solution_manoeuvres=[R.manoeuvre(k, 1) for k in range(count)],
                  profiles=[R.solution_profile(array("I", [k]), values) for k in range(count)],
                  mixed=values, has_chosen=flag, chosen_manoeuvre=n, chosen_sample=count,
                  chosen_trajectory=R.trajectory(values, values, values, values, values),
                  has_level0=not flag, alpha=alpha,
                  level0_profiles=[R.solution_profile(array("I"), array("d"))] * count)
    agent = R.agent_decision(**fields)
    check(agent, M.AgentDecision(**fields))
    check(R.model_decision(name, name[::-1], alpha, -alpha, name, [agent] * count),
          M.ModelDecision(model=name, game_id=name[::-1], precision=alpha, precision_l0=-alpha,
                          note=name, agents=[agent] * count))


@settings(max_examples=40, deadline=None)
@given(text, st.integers(-2 ** 31, 2 ** 31 - 1), st.sampled_from([Marker.CUBE, Marker.LINE_STRIP]),
       st.tuples(floats, floats, floats), st.tuples(floats, floats, floats, floats),
       st.integers(0, 2 ** 31 - 1), st.integers(0, 10 ** 9 - 1), st.integers(0, 3))
def test_markers_are_the_generated_messages(ns, k, kind, xyz, quaternion, sec, nanosec, count):
    header = Header(stamp=Time(sec=sec), frame_id="map")
    pts = [R.point(*xyz) for _ in range(count)]
    built = R.marker(header, ns, k, kind, xyz, (sec, nanosec), scale=xyz, position=xyz,
                     orientation=quaternion, points=pts, text=ns)
    generated = Marker(header=header, ns=ns, id=k, type=kind, action=Marker.ADD, points=pts,
                       text=ns)
    generated.color.r, generated.color.g, generated.color.b, generated.color.a = (*xyz, 1.0)
    generated.scale.x, generated.scale.y, generated.scale.z = xyz
    generated.pose.position.x, generated.pose.position.y, generated.pose.position.z = xyz
    o = generated.pose.orientation
    o.x, o.y, o.z, o.w = quaternion
    generated.lifetime.sec, generated.lifetime.nanosec = sec, nanosec
    check(built, generated)
    assert built.header is header  # used as given, as the generated setter does
    check(R.marker(header, ns, k, kind, (0.5, 0.5, 0.5), (0, 0)))  # the defaults


def test_every_slot_of_a_built_message_is_set():
    """A builder that missed a slot (e.g. after a .msg change) fails here by name."""
    for built in (R.agent_decision(1, 2, array("I"), [], [], array("d"), False, 0, 0,
                                   R.trajectory(*[array("d")] * 5), False, 0.0, []),
                  R.model_decision("m", "g", 1.0, 1.0, "", []),
                  R.marker(Header(), "", 0, Marker.CUBE, (0.0, 0.0, 0.0), (0, 0))):
        same(built, regenerate(built))
        assert deserialize_message(serialize_message(built), type(built)) == built


# ----------------------------------------------------------------------------- conversions

@pytest.fixture(scope="module")
def solved():
    specs = illustrative_games()
    solutions = solve_models(specs)
    ids = [a.agent_id for a in specs["S(1)"].agents]
    decisions = [Decision.from_solution(solutions[m.name], ids, "illustrative", 2.5)
                 for m in MODELS]
    return specs, decisions


def test_decisions_and_markers_are_the_generated_messages(solved):
    specs, decisions = solved
    msg = cv.decisions_to_msg(decisions, specs, 12.0)
    check(msg)
    check(markers.plan_markers(msg, decisions[0].model.name))
    spec = specs["S(1)"]
    view = game_view(spec, decisions, 12.0, "illustrative")
    check(markers.game_markers(view, cv.make_header(12.0)))
    observed = spec.agents[0].trajectories[0][0]
    labelled = game_view(spec, decisions, 12.0, "illustrative", observed, "track-speed")
    check(markers.game_markers(labelled, cv.make_header(13.0)))
    frame = M.AgentStateArray(header=cv.make_header(1.0), agents=[
        M.AgentState(id="7", type="car", x=1.0, y=2.0, yaw=0.3, length=4.0, width=1.8),
        M.AgentState(id="8", type="pedestrian", x=-1.0, y=0.5, yaw=-2.0, length=0.5,
                     width=0.5)])
    check(markers.agent_markers(frame))
    square = SimpleNamespace(polygon=[(0, 0), (1.0, 0), (1.0, 1.0)])
    check(markers.map_markers(SimpleNamespace(lanelets={1: square}, crosswalks=[square])))


def wired(solved):
    specs, decisions = solved
    msg = cv.decisions_to_msg(decisions, specs, 12.0)
    return deserialize_message(serialize_message(msg), M.DecisionArray)


def chosen_at(msg, skip: int = 0) -> tuple[int, int]:
    """(decision, agent) of the ``skip``-th agent with a chosen trajectory."""
    found = [(k, i) for k, d in enumerate(msg.decisions) for i, a in enumerate(d.agents)
             if a.has_chosen]
    return found[skip]


def test_bulk_checks_name_the_malformed_field(solved):
    msg = wired(solved)
    assert cv.decisions_from_msg(msg) == solved[1]
    k, i = chosen_at(msg, 5)
    where = f"decisions[{k}].agents[{i}]"

    def fails(mutate, field: str, words: str) -> None:
        bad = wired(solved)
        mutate(bad.decisions[k].agents[i])
        with pytest.raises(cv.MessageError, match=re.escape(field) + ".*" + re.escape(words)):
            cv.decisions_from_msg(bad)

    fails(lambda a: a.chosen_trajectory.v.__setitem__(3, -1.0),
          f"{where}.chosen_trajectory.v[3]", "speed must be >= 0")
    fails(lambda a: a.chosen_trajectory.x.__setitem__(2, math.nan),
          f"{where}.chosen_trajectory.x[2]", "must be finite")
    fails(lambda a: a.chosen_trajectory.yaw.pop(), f"{where}.chosen_trajectory.yaw",
          "values, t has")
    fails(lambda a: a.profiles[0].values.__setitem__(1, math.inf), f"{where}.profiles[0].values[1]",
          "must be finite")
    fails(lambda a: a.profiles[0].profile.append(0), f"{where}.profiles[0].profile",
          "entries for")
    fails(lambda a: a.mixed.__setitem__(0, math.nan), f"{where}.mixed[0]", "must be finite")


def test_the_first_malformed_decision_is_the_one_named(solved):
    """Bulk checks keep the order of the element-by-element ones: an earlier decision's fault
    is reported before a later decision's bad trajectory."""
    bad = wired(solved)
    k, i = chosen_at(bad, 10)
    bad.decisions[k].agents[i].chosen_trajectory.v[0] = -2.0
    bad.decisions[1].game_id = "other"
    with pytest.raises(cv.MessageError, match=re.escape("decisions[1].game_id")):
        cv.decisions_from_msg(bad)
    bad.decisions[1].game_id = bad.game_id
    with pytest.raises(cv.MessageError, match=re.escape(
            f"decisions[{k}].agents[{i}].chosen_trajectory.v[0]")):
        cv.decisions_from_msg(bad)


def test_decoded_evaluations_are_writable_copies(solved):
    back = cv.decisions_from_msg(wired(solved))
    for d in back:
        for sol in d.agents:
            assert sol.evaluations.dtype == np.float64 and sol.evaluations.flags.writeable
            assert sol.evaluations.flags.c_contiguous
