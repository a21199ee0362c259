"""The simulator's ground truth: its file, the executed-manoeuvre mapping and the agreement keys.

Hand-built truth sequences check each row of the mapping table of
:mod:`hiergame_planner.ground_truth` (numbers chosen so the expected kind follows by reading the
table); a short generated scenario checks the file against the tracks and a vehicle at rest at
red; ``hiergame games --json`` on the default scenario carries the agreement keys.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hiergame_planner import cli
from hiergame_planner.commands.games import GameSummary
from hiergame_planner.ground_truth import LabelAgreement, agreement_summary, truth_manoeuvre
from hiergame_planner.spec import Manoeuvre, ManoeuvreKind as K, Mode
from hiergame_data.catalog import open_dataset
from hiergame_data.ground_truth import (GROUND_TRUTH_COLUMNS, GroundTruthFormatError, ground_truth_of,
                                 read_ground_truth, write_ground_truth)
from hiergame_data.scenario import ScenarioParams, generate_scenario

ROOT = Path(__file__).resolve().parents[1]
DEFAULTS = {"movement": "left", "reason": "free", "signal": "green", "amber_decision": "none",
            "gap_accepted": 1, "yield_cause": "none", "yield_to": -1, "held": 0,
            "leader_id": -1, "leader_movement": "none", "leader_in_junction": 0,
            "passed_line": 0, "in_junction": 0, "v": 10.0, "a": 0.0, "stopped": 0,
            "stops_within": 0}


def _rows(track_id: int, n: int = 60, first: int = 1, **columns) -> dict[str, list]:
    """Columns of one track of ``n`` frames: defaults, overridden by scalars or sequences."""
    out = {"track_id": [track_id] * n, "frame": list(range(first, first + n))}
    for name, default in DEFAULTS.items():
        value = columns.get(name, default)
        out[name] = list(value) if isinstance(value, (list, np.ndarray)) else [value] * n
    out["stopped"] = [int(v < 0.1) for v in out["v"]] if "stopped" not in columns \
        else out["stopped"]
    return out


def _truth(tmp_path: Path, *tracks: dict[str, list]):
    """Write the tracks as one truth file and read it back."""
    rows = {c: sum((t[c] for t in tracks), []) for c in GROUND_TRUTH_COLUMNS}
    return read_ground_truth(write_ground_truth(tmp_path / "ground_truth_000.csv", rows))


def _stopping(n: int = 60, at: int = 30, v0: float = 6.0) -> list[float]:
    """Speeds falling linearly from v0 to rest at row ``at``, then at rest."""
    return [max(v0 * (1 - k / at), 0.0) for k in range(n)]


def test_truth_file_round_trips_and_bad_fields_name_file_line_column(tmp_path):
    rows = _rows(4, n=3, reason=["free", "leader", "signal"], v=[1.25, 0.5, 0.0])
    truth = _truth(tmp_path, rows, _rows(7, n=2, first=10, movement="through"))
    track = truth.track("4")
    assert list(track["frame"]) == [1, 2, 3] and 4 in truth and 5 not in truth
    assert [track.name("reason", k) for k in range(3)] == ["free", "leader", "signal"]
    assert list(track["v"]) == [1.25, 0.5, 0.0] and list(track["stopped"]) == [0, 0, 1]
    assert track.index(2) == 1 and truth.track(7).name("movement", 1) == "through"
    with pytest.raises(KeyError, match="frame 9"):
        track.index(9)
    path = tmp_path / "ground_truth_000.csv"
    text = path.read_text().splitlines()
    text[2] = text[2].replace("leader", "sleepy", 1)
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(GroundTruthFormatError, match=r"ground_truth_000.csv:3: column 4 'reason'"):
        read_ground_truth(path)
    with pytest.raises(GroundTruthFormatError, match="unknown value"):
        write_ground_truth(path, {**rows, "signal": ["green", "blue", "red"]})


@pytest.mark.parametrize("case, expected", [
    (dict(v=[0.0] * 60, reason="signal", signal="red", amber_decision="stop"),
     K.WAIT_ON_RED),
    (dict(v=_stopping(), reason="signal", signal="amber", amber_decision="stop"),
     K.DECELERATE_TO_STOP),
    (dict(v=_stopping(), reason="conflict", gap_accepted=0, yield_cause="gap"),
     K.WAIT_FOR_ONCOMING),
    (dict(v=_stopping(), reason="pedestrian"), K.WAIT_FOR_PEDESTRIAN),
    (dict(v=[0.0] * 60, reason="signal", held=1), K.WAIT_FOR_LEAD_TO_CROSS),
    (dict(v=_stopping(), reason="conflict", yield_cause="room"), K.WAIT_FOR_LEAD_TO_CROSS),
    (dict(v=_stopping(), reason="leader", leader_id=99, leader_movement="left",
          leader_in_junction=1), K.WAIT_FOR_LEAD_TO_CROSS),
    (dict(reason=["leader"] * 40 + ["free"] * 20, leader_id=99, leader_movement="through"),
     K.FOLLOW_LEAD_INTO_INTERSECTION),
    (dict(movement="through", reason=["leader"] * 40 + ["free"] * 20, leader_id=99,
          leader_movement="through"), K.FOLLOW_LEAD),
    (dict(reason=["leader"] * 20 + ["free"] * 40), K.PROCEED_TURN),
    (dict(movement="through"), K.TRACK_SPEED),
    # braking for the red line, rest past the horizon (7 m/s at the end of W): no wait is
    # executed over W, so the proceeding kind its turn implies
    (dict(v=[12.0 - 0.1 * k for k in range(60)], reason="signal", signal="red",
          amber_decision="stop"), K.PROCEED_TURN),
    (dict(movement="through", v=[12.0 - 0.1 * k for k in range(60)], reason="signal",
          signal="red", amber_decision="stop"), K.TRACK_SPEED),
    # at rest within W by the labeller's rest speed (0.5 m/s), although never below 0.1 m/s
    (dict(v=[max(6.0 - 0.2 * k, 0.4) for k in range(60)], reason="signal", signal="red",
          amber_decision="stop"), K.DECELERATE_TO_STOP),
    # slowed for a gap but no longer held at the end of W: it turned
    (dict(v=[6.0] * 60, reason=["conflict"] * 20 + ["free"] * 40), K.PROCEED_TURN),
    # at rest, nothing binds any more (the light turned green): proceeding
    (dict(v=[0.0] * 10 + [1.0] * 50), K.PROCEED_TURN),
    # at rest at red until t0 + 2 s, then away: the decision at t0 was to wait
    (dict(v=[0.0] * 20 + [0.2 * k for k in range(40)], reason=["signal"] * 20 + ["free"] * 40,
          signal=["red"] * 20 + ["green"] * 40, amber_decision="stop"), K.WAIT_ON_RED),
    (dict(movement="through", v=_stopping(), reason="conflict", yield_cause="occupied"),
     K.DECELERATE_TO_STOP),
])
def test_each_row_of_the_mapping_table(tmp_path, case, expected):
    truth = _truth(tmp_path, _rows(5, **case), _rows(99, v=0.0, movement="through"))
    got = truth_manoeuvre(truth, 5, 0.1)
    assert got.manoeuvre == Manoeuvre(expected, Mode.NORMAL), got.cause


def test_queues_take_the_kind_of_what_holds_their_head(tmp_path):
    # 3 waits behind 2 behind 1; 1 is held by its red light; at rest from t0
    head = _rows(1, v=0.0, reason="signal", signal="red", amber_decision="stop")
    middle = _rows(2, v=0.0, reason="leader", leader_id=1, signal="red")
    tail = _rows(3, v=0.0, reason="leader", leader_id=2, signal="red",
                 leader_movement="left")
    truth = _truth(tmp_path, head, middle, tail)
    got = truth_manoeuvre(truth, 3, 0.1)
    assert got.manoeuvre.kind == K.WAIT_ON_RED and got.cause.startswith("queue")
    # the same queue at green whose head yields to oncoming traffic: the lead is yet to cross
    head = _rows(1, v=0.0, reason="conflict", yield_cause="gap")
    middle = _rows(2, v=0.0, reason="leader", leader_id=1, leader_movement="left")
    truth = _truth(tmp_path, head, middle)
    assert truth_manoeuvre(truth, 2, 0.1).manoeuvre.kind == K.WAIT_FOR_LEAD_TO_CROSS
    # still closing up on those queues at the end of W (3 m/s, rest past the horizon): no
    # wait is executed over W, whatever holds the head -- it follows its leader
    closing = dict(v=[8.0 - 0.1 * k for k in range(60)], reason="leader", leader_id=1)
    red = _truth(tmp_path, _rows(1, v=0.0, reason="signal", signal="red",
                                 amber_decision="stop"), _rows(2, **closing))
    got = truth_manoeuvre(red, 2, 0.1)
    assert got.manoeuvre.kind == K.FOLLOW_LEAD_INTO_INTERSECTION, got.cause
    oncoming = _truth(tmp_path, _rows(1, v=0.0, reason="conflict", yield_cause="gap"),
                      _rows(2, leader_movement="left", **closing))
    assert truth_manoeuvre(oncoming, 2, 0.1).manoeuvre.kind == K.FOLLOW_LEAD_INTO_INTERSECTION
    # ... and when it reaches rest inside W (at frame 41) it waits for what holds the head
    reaching = dict(closing, v=[max(4.0 - 0.1 * k, 0.0) for k in range(60)])
    red = _truth(tmp_path, _rows(1, v=0.0, reason="signal", signal="red",
                                 amber_decision="stop"), _rows(2, **reaching))
    got = truth_manoeuvre(red, 2, 0.1)
    assert got.manoeuvre.kind == K.DECELERATE_TO_STOP and got.decisive_frame == 36
    # a queue at rest whose head is free is followed
    free = _truth(tmp_path, _rows(1, v=3.0), _rows(2, leader_movement="left", **reaching))
    assert truth_manoeuvre(free, 2, 0.1).manoeuvre.kind == K.FOLLOW_LEAD_INTO_INTERSECTION


def test_a_queue_released_at_t0_or_discharging_is_waited_behind_not_on_red(tmp_path):
    """A row holds the step ending at its frame, so the head's colour from t0 on is the next
    row's: a light turning green at t0 releases the queue (not wait-on-red); a turner at rest
    through the planning period behind a lead that moves off waits for its lead."""
    colours = ["red"] + ["green"] * 59
    head = _rows(1, v=[0.0] * 5 + [1.0] * 55, reason="signal", signal=colours,
                 amber_decision="stop")
    tail = _rows(2, v=[0.0] * 15 + [1.0] * 45, reason="leader", leader_id=1,
                 signal=colours, leader_movement="left")
    got = truth_manoeuvre(_truth(tmp_path, head, tail), 2, 0.1)
    assert got.manoeuvre.kind == K.WAIT_FOR_LEAD_TO_CROSS, got.cause
    assert got.cause == "queue: at rest behind a discharging lead"
    # the same tail moving off at 0.5 s, inside the planning period: it proceeds
    tail = _rows(2, v=[0.0] * 5 + [1.0] * 55, reason="leader", leader_id=1,
                 signal=colours, leader_movement="left")
    got = truth_manoeuvre(_truth(tmp_path, head, tail), 2, 0.1)
    assert got.manoeuvre.kind not in (K.WAIT_ON_RED, K.WAIT_FOR_LEAD_TO_CROSS,
                                      K.DECELERATE_TO_STOP), got.cause


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0.0, 0.3, 0.5, 0.51, 1.0, 3.0]), min_size=60, max_size=60),
       st.sampled_from([0.1, 0.5, 1.0]))
def test_truth_waits_exactly_when_the_shared_rest_definition_says_so(speeds, rest_speed):
    """One meaning of "waiting": the truth executes a waiting kind iff the simulator's speed
    reaches the labeller's rest speed within W (frames 1..51), unless it is at rest at t0 and
    moves off within the planning period (frames 1..11; ``executes_wait``) -- brute force over
    the speeds; the first resting frame is the decisive one."""
    import tempfile

    from hiergame_planner.observed import WAITING, LabelsConfig, rest_index

    labels = LabelsConfig(wait_max_speed=rest_speed)
    with tempfile.TemporaryDirectory() as tmp:
        truth = _truth(Path(tmp), _rows(5, v=speeds, reason="signal", signal="red",
                                        amber_decision="stop"))
    got = truth_manoeuvre(truth, 5, 0.1, labels=labels)
    window = speeds[:51]
    rests = [k for k, v in enumerate(window) if v <= rest_speed]
    if rests and rests[0] == 0 and any(v > rest_speed for v in window[:11]):
        rests = []  # at rest at t0, on its way within the planning period: it proceeds
    assert (got.manoeuvre.kind in WAITING) == bool(rests)
    if rests:
        assert rest_index(window, labels) == rests[0]
        assert got.decisive_frame == 1 + rests[0]
        assert got.manoeuvre.kind == (K.WAIT_ON_RED if rests[0] == 0 else K.DECELERATE_TO_STOP)
    else:
        assert got.manoeuvre.kind == K.PROCEED_TURN and got.decisive_frame == 51


def test_a_turner_follows_into_the_intersection_only_behind_a_lead_yet_to_cross(tmp_path):
    """Paper tab:l1_manvs: follow-lead-into-intersection is following "a lead vehicle which is
    yet to execute the turn"; behind a lead that has cleared the junction at t0 it turns."""
    follower = _rows(5, reason="leader", leader_id=9, leader_movement="left")
    for passed, inside, expected in ((0, 0, K.FOLLOW_LEAD_INTO_INTERSECTION),
                                     (1, 1, K.FOLLOW_LEAD_INTO_INTERSECTION),
                                     (1, 0, K.PROCEED_TURN)):
        lead = _rows(9, passed_line=passed, in_junction=inside)
        got = truth_manoeuvre(_truth(tmp_path, follower, lead), 5, 0.1)
        assert got.manoeuvre.kind == expected, (passed, inside, got.cause)
    straight = _rows(5, movement="through", reason="leader", leader_id=9)
    lead = _rows(9, passed_line=1, in_junction=0)
    assert truth_manoeuvre(_truth(tmp_path, straight, lead), 5, 0.1).manoeuvre.kind \
        == K.FOLLOW_LEAD


def test_mode_is_aggressive_from_the_peak_acceleration_and_unknown_past_the_data(tmp_path):
    a = [0.0] * 60
    a[45] = -2.4  # inside W = frames 1..51
    late = [0.0] * 60
    late[55] = -3.0  # after W
    truth = _truth(tmp_path, _rows(5, a=a, movement="through"),
                   _rows(6, a=late, movement="through"),
                   _rows(8, n=20, stops_within=-1))
    got = truth_manoeuvre(truth, 5, 0.1)
    assert got.manoeuvre == Manoeuvre(K.TRACK_SPEED, Mode.AGGRESSIVE) and got.peak_accel == 2.4
    assert truth_manoeuvre(truth, 6, 0.1).manoeuvre.mode == Mode.NORMAL
    assert truth_manoeuvre(truth, 8, 0.5) is None  # the recording ends inside W
    assert truth_manoeuvre(truth, 5, 30.0) is None and truth_manoeuvre(truth, 77, 1.0) is None


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(list(K)), st.sampled_from(list(K)),
                          st.sampled_from(list(K)), st.booleans()), max_size=30))
def test_agreement_is_the_fraction_of_equal_pairs_counted_by_brute_force(triples):
    acc = LabelAgreement()
    pairs = [(Manoeuvre(t), Manoeuvre(x, Mode.AGGRESSIVE if agg else Mode.NORMAL),
              Manoeuvre(r)) for t, x, r, agg in triples]
    for t, x, r in pairs:
        acc.add(t, x, r)
    out = acc.result()
    n = len(pairs)
    assert out["label_agreement"]["games"] == n
    if n:
        assert out["label_agreement"]["kind"] == round(
            sum(t.kind == x.kind for t, x, _ in pairs) / n, 4)
        assert out["label_agreement"]["kind_mode"] == round(sum(t == x for t, x, _ in pairs) / n, 4)
        assert out["rule_agreement"]["kind"] == round(sum(t == r for t, _, r in pairs) / n, 4)
    assert sum(sum(row.values()) for row in out["label_confusion"].values()) == n
    assert agreement_summary(None, []) == {k: None for k in out}


@pytest.fixture(scope="module")
def short_scenario(tmp_path_factory) -> Path:
    return generate_scenario(tmp_path_factory.mktemp("truth"),
                             ScenarioParams(seed=1, duration=60.0, warmup=60.0))


def test_generated_truth_matches_the_tracks_and_a_car_at_red_waits_on_red(short_scenario):
    recording = open_dataset(f"interaction:{short_scenario}")
    truth = ground_truth_of(recording)
    vehicles = {aid: t for aid, t in recording.tracks.items() if not aid.startswith("P")}
    assert set(truth.tracks) == {int(a) for a in vehicles}
    found = 0
    for aid, track in vehicles.items():
        rows = truth.track(aid)
        assert np.array_equal(rows["frame"], track.frame_id)
        # the written (noisy) speeds follow the simulator's exact ones
        assert np.percentile(np.abs(rows["v"] - track.v), 95) < 0.3
        red = np.flatnonzero((rows["stopped"] == 1) & (rows["signal"] == 2)
                             & (rows["amber_decision"] == 1)
                             & (rows["reason"] == 2) & (rows["held"] == 0))
        for k in red[red + 51 < len(rows)][:1]:
            got = truth_manoeuvre(truth, aid, rows["frame"][k] / 10.0)
            assert got.manoeuvre.kind == K.WAIT_ON_RED
            assert track.v[k] < 0.5  # at rest in the written track too
            found += 1
    assert found >= 3


def test_same_seed_same_truth_file(short_scenario, tmp_path):
    again = generate_scenario(tmp_path, ScenarioParams(seed=1, duration=60.0, warmup=60.0))
    name = "ground_truth_000.csv"
    assert (again / name).read_bytes() == (short_scenario / name).read_bytes()


def test_the_labeller_never_reads_the_ground_truth():
    for path in (ROOT / "hiergame_planner/hiergame_planner").rglob("*.py"):
        if path.name in ("ground_truth.py", "truth_report.py") or "commands" in path.parts:
            continue
        text = path.read_text()
        assert "ground_truth" not in text, f"{path} reads the simulator's ground truth"


def test_games_json_on_default_has_agreement_fractions(capsys):
    assert cli.main(["games", "--dataset", "default", "--json", "--start", "100",
                     "--end", "130", "--workers", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("label_agreement", "rule_agreement"):
        assert out[key]["games"] > 0
        assert 0.0 <= out[key]["kind_mode"] <= out[key]["kind"] <= 1.0
    counted = sum(sum(row.values()) for row in out["label_confusion"].values())
    assert counted == out["label_agreement"]["games"]
    assert GameSummary().result({"fraction_inside": 1.0, "fraction_footprint_overlap": 0.0,
                                 "illegal_route_transitions": 0}, 0.0)["label_agreement"] is None


def _summary(triples: dict) -> dict:
    """Agreement keys of ``{(truth, label, rule) kind names: count}``."""
    acc = LabelAgreement()
    for names, n in triples.items():
        for _ in range(n):
            acc.add(*(Manoeuvre(K(name)) for name in names))
    return acc.result()


def test_truth_section_explains_a_weak_rule_agreement_from_its_largest_confusion():
    from hiergame_planner.truth_report import top_confusions, truth_section

    pt, wfo, wor, dts = "proceed-turn", "wait-for-oncoming", "wait-on-red", "decelerate-to-stop"
    # R(X) agrees on 8 of 10: not explained; the label on all
    summary = _summary({(pt, pt, pt): 8, (pt, pt, wfo): 1, (wor, wor, dts): 1})
    text = "\n".join(truth_section(summary))
    assert "## Labels vs simulator ground truth" in text and "| label | 100.0% |" in text
    assert "| R(X) | 80.0% |" in text and "largest disagreements" not in text
    # the documented ambiguities, one bullet each, from the ground-truth module's docstring
    assert "Ambiguities of the manoeuvre vocabulary" in text
    assert "\n- Wait, then go within W" in text and "\n- Waits that stop at the same place" in text
    # 3 gap-acceptance disagreements dominate over 1 stop/rest one: explained, gap first
    weak = _summary({(pt, pt, wfo): 3, (wor, wor, dts): 1, (pt, wfo, pt): 2})
    assert top_confusions(weak["rule_confusion"])[0] == (pt, wfo, 3)
    text = "\n".join(truth_section(weak))
    assert "R(X) agrees with the simulator on 33.3% of the games" in text
    first = text.split("largest disagreements")[1].splitlines()[1]
    assert first.startswith("- 3 games (75% of the disagreements; truth proceed-turn / R(X) "
                            "wait-for-oncoming 3)")
    assert "row_gap_s = 6 s" in first and "4.5-6.5 s" in first
    assert truth_section(agreement_summary(None, [])) == []


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 3), st.booleans()), min_size=1, max_size=40),
       st.integers(0, 6))
def test_stops_within_equals_a_brute_force_scan(rows, window):
    from hiergame_data.scenario.truth import _stops_within

    # tracks 1..3, each a run of consecutive frames starting at 1
    track = np.array(sorted(t for t, _ in rows))
    frame = np.concatenate([np.arange(1, (track == t).sum() + 1) for t in np.unique(track)])
    stopped = np.array([s for _, s in rows])
    last = int(frame.max())
    got = _stops_within(track, frame, stopped, window, last)
    for i in range(len(track)):
        same = (track == track[i]) & (frame >= frame[i]) & (frame <= frame[i] + window)
        if stopped[same].any():
            assert got[i] == 1
        else:
            ends_on_map = frame[track == track[i]].max() >= last
            assert got[i] == (-1 if ends_on_map and frame[i] + window > last else 0)
