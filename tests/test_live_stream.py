"""The live track store and game builder on bad input (issue 13 D1) and aged signals (D2).

No ROS here: :class:`LiveGameBuilder` is the core the game builder node feeds.  A rejected
frame must leave no state behind -- the builder that rejected it builds exactly the games of
a builder that never saw it -- and the last known signals carried forward to a later frame
must say what the signal timeline says then, whenever it had at most the announced change.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from collections import Counter

import numpy as np
import pytest
from hypothesis import given, strategies as st

from hiergame_planner.config import Config
from hiergame_planner.scene.live import (Intent, LiveGameBuilder, LiveTracks, SignalState,
                                         StreamError)
from hiergame_data.catalog import open_dataset
from stream_window import default_window

START, END = 120.0, 124.0


@pytest.fixture(scope="module")
def stream():
    """(recording window, map, frames, intents per frame) of the default scenario, 120-124 s."""
    return default_window(START, END)


def _fingerprint(built) -> tuple:
    """What identifies a built game to the bit: ids, factors, manoeuvres, every trajectory."""
    return (built.meta.game_id, built.meta.agent_ids, built.meta.factors, built.meta.available,
            tuple((scheme, tuple(a.agent_id for a in spec.agents),
                   tuple(t.tobytes() for a in spec.agents for t in a.trajectories))
                  for scheme, spec in built.specs.items()))


def _run(imap, frames, intents, bad_at=None, bad=None):
    """Games per planning frame and the errors of a builder fed the frames (``bad`` replaces
    the intents of frame ``bad_at``)."""
    builder = LiveGameBuilder(imap, "t", Config().builder)
    games, errors = {}, []
    for k, (frame, intent) in enumerate(zip(frames, intents)):
        if k == bad_at:
            intent = bad(intent, intents[k - 1])
        try:
            built = builder.add(frame, intent)
        except StreamError as exc:
            errors.append(exc)
            continue
        if builder.is_planning_frame(frame.frame_id):
            games[frame.frame_id] = [_fingerprint(b) for b in built]
    return games, errors, builder


def _unknown_lanelet(intents, previous=None):
    """The first vehicle's intent names lanelet 999999 (on its route, so the message is
    well-formed; only the map says it does not exist)."""
    aid = min(intents)
    i = intents[aid]
    return {**intents, aid: Intent(i.task, i.route + (999999,), 999999, 1.0)}


def _backwards(intents, previous):
    """The first vehicle jumps back to the first lanelet of its route after leaving it."""
    aid = next(a for a, i in sorted(intents.items())
               if a in previous and i.route.index(previous[a].lanelet) > 0)
    i = intents[aid]
    return {**intents, aid: Intent(i.task, i.route, i.route[0], 0.0)}


@pytest.mark.parametrize("bad, reason, field", [
    (_unknown_lanelet, "unknown-lanelet", None),
    (_backwards, "route-order", "route"),
])
def test_a_rejected_frame_leaves_no_state_behind(stream, bad, reason, field):
    """Issue 13 D1: games per step were 3,0,0,0,0 after one bad intent; now the builder that
    rejected the frame builds, to the bit, the games of one that never saw it: 3,3,2,2,2."""
    _, imap, frames, intents = stream
    k = next(k for k, f in enumerate(frames) if f.frame_id == 1215)
    games, errors, _ = _run(imap, frames, intents, bad_at=k, bad=bad)
    (error,) = errors
    assert error.reason == reason
    if reason == "unknown-lanelet":
        route = _unknown_lanelet(intents[k])[error.agent_id].route
        assert error.field == f"route[{len(route) - 1}]" and route[-1] == 999999
        assert "999999 is not a vehicle lanelet" in str(error)
    else:
        assert error.field == field and "do not lie in order on the route" in str(error)
    without, none, _ = _run(imap, frames[:k] + frames[k + 1:], intents[:k] + intents[k + 1:])
    assert not none
    assert [len(g) for g in games.values()] == [3, 3, 2, 2, 2]
    assert games == without


def test_a_bad_planning_frame_is_rejected_whole_and_the_next_step_is_as_without_it(stream):
    """The bad frame is a planning frame: it gives no games, the later steps are as if it had
    never come (before: KeyError, then IndexError at every later step)."""
    _, imap, frames, intents = stream
    k = next(k for k, f in enumerate(frames) if f.frame_id == 1210)
    games, errors, builder = _run(imap, frames, intents, bad_at=k, bad=_unknown_lanelet)
    assert [e.reason for e in errors] == ["unknown-lanelet"]
    without, _, _ = _run(imap, frames[:k] + frames[k + 1:], intents[:k] + intents[k + 1:])
    assert 1210 not in games and games == without
    assert [len(g) for g in games.values()] == [3, 2, 2, 2]
    assert builder.live.last_frame == frames[-1].frame_id


def test_rollback_restores_the_store(stream):
    """``rollback`` takes the last frame back: tracks, intents and route positions as before
    (new agents removed), so the same frame can be added again."""
    _, _, frames, intents = stream
    live = LiveTracks()
    for f, i in zip(frames[:5], intents[:5]):
        live.add(f, i)
    before = {aid: t.x.tobytes() for aid, t in live.tracks().items()}
    positions = dict(live._route_pos)
    live.add(frames[5], intents[5])
    live.rollback()
    assert {aid: t.x.tobytes() for aid, t in live.tracks().items()} == before
    assert live._route_pos == positions and live.last_frame == frames[4].frame_id
    with pytest.raises(StreamError, match="no frame to take back"):
        live.rollback()
    live.add(frames[5], intents[5])
    assert live.last_frame == frames[5].frame_id


def test_tracks_grow_past_their_buffers_and_equal_the_recording(stream):
    """Tracks kept in growing buffers (16 rows, doubled when full) are the recording's own,
    every array bit for bit, also after a rollback at a buffer boundary; ``all_known`` says
    whether every intent of the agent so far was known."""
    rec, _, frames, intents = stream
    live = LiveTracks()
    for k, (f, i) in enumerate(zip(frames, intents)):
        live.add(f, i)
        if k in (15, 16, 32):  # the 16th row fills the first buffer, the 17th grows it
            live.rollback()
            live.add(f, i)
    window = dict(rec.tracks)
    assert len(frames) > 33 and set(live.tracks()) == set(window)
    for aid, track in live.tracks().items():
        whole = window[aid]
        for name in ("frame_id",) + track._ARRAYS:
            assert getattr(track, name).tobytes() == getattr(whole, name).tobytes(), (aid, name)
        assert live.all_known(aid) == all(i.known for i in live.intents(aid))


def test_frame_checks_name_agent_field_and_reason(stream):
    """Duplicates, non-finite states, a lanelet off its route, time going backwards: each is
    an error naming the agent, the field and a reason code, and nothing is added."""
    _, _, frames, intents = stream
    live = LiveTracks()
    live.add(frames[0], intents[0])
    agent = frames[1].agents[0]
    vid = min(intents[1])
    off_route = {**intents[1], vid: dataclasses.replace(intents[1][vid], lanelet=-5)}
    cases = [
        (dataclasses.replace(frames[1], agents=frames[1].agents + (agent,)), intents[1],
         "duplicate-agent", "id"),
        (dataclasses.replace(frames[1], agents=(dataclasses.replace(agent, y=math.inf),)
                             + frames[1].agents[1:]), intents[1], "non-finite", "y"),
        (frames[1], off_route, "lanelet-off-route", "lanelet"),
        (frames[0], intents[0], "time-order", None),
    ]
    for frame, intent, reason, field in cases:
        with pytest.raises(StreamError) as err:
            live.add(frame, intent)
        assert (err.value.reason, err.value.field) == (reason, field), err.value
        assert str(err.value).endswith(f"[{reason}]")
    assert live.last_frame == frames[0].frame_id and len(live.track(agent.agent_id)) == 1


def test_a_route_that_changes_keeps_the_history_in_order(stream):
    """A live source may change an agent's route: accepted while the lanelets so far lie on
    the new route in order, rejected (and not added) when the new route drops one."""
    _, _, frames, intents = stream
    first, last = intents[0], intents[-1]
    vid = next(v for v in sorted(first) if v in last and first[v].lanelet != last[v].lanelet)
    route = first[vid].route
    live = LiveTracks()
    live.add(frames[0], first)
    dropped = tuple(r for r in route if r != first[vid].lanelet)
    with pytest.raises(StreamError) as err:
        live.add(frames[-1], {**last, vid: dataclasses.replace(last[vid], route=dropped)})
    assert (err.value.agent_id, err.value.field, err.value.reason) == (vid, "route",
                                                                       "route-order")
    assert live.last_frame == frames[0].frame_id
    longer = route + (route[-1],)
    live.add(frames[-1], {**last, vid: dataclasses.replace(last[vid], route=longer)})
    assert live._route_pos[vid] == (longer, route.index(last[vid].lanelet))


def _timeline_snapshot(timeline, t: float) -> SignalState:
    states = timeline.state_at(t)
    changes = {s: c for s in states if (c := timeline.next_change(s, t)) is not None}
    return SignalState(t, states, changes)


@functools.cache
def _timeline():
    return open_dataset("default").signals


@given(t0=st.integers(0, 5990), age=st.integers(0, 80))
def test_last_known_signals_carried_forward_match_the_timeline(t0, age):
    """Brute force: the timeline's signals at frame t0 aged by ``age`` frames equal its
    signals at t0 + age -- states always when each signal changed at most once meanwhile,
    next changes too when it did not change."""
    timeline = _timeline()
    t_known, t = t0 / 10, (t0 + age) / 10
    aged = _timeline_snapshot(timeline, t_known).aged(t)
    truth = _timeline_snapshot(timeline, t)
    assert aged.t == t and aged.signal_ids == _timeline_snapshot(timeline, t_known).signal_ids
    for sid in truth.signal_ids:
        changes = 0
        probe = t_known
        while (c := timeline.next_change(sid, probe)) is not None and probe + c[0] <= t + 1e-9:
            changes, probe = changes + 1, probe + c[0]
        if changes <= 1:
            assert aged.state_at(t)[sid] == truth.state_at(t)[sid]
        if changes == 0:
            got, want = aged.next_change(sid, t), truth.next_change(sid, t)
            assert (got is None) == (want is None)
            if got is not None:
                assert got[1] == want[1] and got[0] == pytest.approx(want[0], abs=1e-6)
        elif changes == 1:
            assert aged.next_change(sid, t) is None


def test_signals_cannot_be_carried_back():
    with pytest.raises(StreamError, match="carried back"):
        SignalState(5.0, {"1": "red"}, {}).aged(4.9)
    assert np.isclose(SignalState(5.0, {"1": "red"}, {"1": (2.0, "green")}).aged(5.5)
                      .next_change("1", 5.5)[0], 1.5)


def test_ego_first_emits_the_ego_games_first_and_builds_the_same_games(stream):
    """``add(..., first=ego, emit=)`` (the ego planner): the games ego plays in go to ``emit``
    and the others are returned; every game is bit for bit the one of the plain order."""
    _, imap, frames, intents = stream
    plain, _, _ = _run(imap, frames, intents)
    counts = Counter(a for games in plain.values() for g in games for a in g[1])
    ego = min(counts, key=lambda a: (-counts[a], a))  # the busiest player
    builder = LiveGameBuilder(imap, "t", Config().builder)
    for frame, intent in zip(frames, intents):
        emitted = []
        rest = [_fingerprint(g) for g in builder.add(
            frame, intent, first=ego, emit=lambda g: emitted.append(_fingerprint(g)))]
        if not builder.is_planning_frame(frame.frame_id):
            assert not emitted and not rest
            continue
        assert emitted == [g for g in plain[frame.frame_id] if ego in g[1]]
        assert rest == [g for g in plain[frame.frame_id] if ego not in g[1]]
    assert sum(ego in g[1] for games in plain.values() for g in games) > 1
    assert sum(ego not in g[1] for games in plain.values() for g in games) > 1
