"""The manoeuvre a simulated vehicle actually executed, from the simulator's own state (issue 10).

The default scenario's traffic model writes, per vehicle and frame, why it accelerates as it
does and what it decided (``ground_truth_<REC>.csv``, :mod:`hiergame_data.ground_truth`).  This module
maps that truth, for a vehicle at a planning time t0, to the level-1 manoeuvre of the paper's
table ``tab:l1_manvs`` it executed over the horizon W = [t0, t0 + Delta t_h] (5 s), so that the
labeller (:mod:`.observed`, which reads only the tracks and never this module) and the rule
manoeuvre R(X) (:mod:`.scene.rules`) can be measured against it (DESIGN.md 9, "Validation").

Decisive frame.  Every waiting manoeuvre of the table "generates a trajectory with terminal
velocity of zero", so the truth first asks whether the vehicle executes a wait over W: whether
the simulator's exact speed comes to rest within W, by :func:`.observed.executes_wait`, the one
definition the labeller applies to the observed track too (speed at most
``LabelsConfig.wait_max_speed``; a vehicle at rest at t0 that moves off within the planning
period proceeds, one at rest through it waits).  If it does, the *decisive frame* is the first frame at rest
in W and the constraint binding there (the simulator's IDM binding reason) says what it waits
for.  If it does not, it executes a proceeding kind, however hard it brakes (its rest, if any,
falls past the horizon, where no waiting trajectory of the game goes): following when the
leader bound it in most frames of W, else free.  Following is the table's follow-lead for a straight-through vehicle; a turning one follows
into the intersection (follow-lead-into-intersection, "a lead vehicle which is yet to execute
the turn") only while its leader at t0 has not cleared the junction (before its stop line or
in the junction: the game's ``lead_not_clear``), else it proceeds with its turn.  The mode is
aggressive when the simulator's peak |a| over W is at least
``LatticeConfig.aggressive_min_accel`` (2 m/s^2, the lattice's definition of an aggressive
trajectory).

=====================================================  ==========================================
simulator state at the decisive frame                  executed manoeuvre (kind)
=====================================================  ==========================================
at rest in W, binding at the first frame at rest:      (the rows down to "binding: leader --
                                                       otherwise")
binding: pedestrian (yields at a crosswalk)            wait-for-pedestrian
binding: signal line, stop decided (red / amber stop)  wait-on-red if already at rest at t0,
                                                       else decelerate-to-stop
binding: signal line, held by the sneaker limit        wait-for-lead-to-cross
binding: conflict zone, cause gap or occupied          turning: wait-for-oncoming; straight:
                                                       decelerate-to-stop
binding: conflict zone, cause room (slow leader)       wait-for-lead-to-cross
binding: leader -- queue head held by its signal       wait-on-red if at rest at t0, else
line (not the sneaker limit), vehicle before its line  decelerate-to-stop
binding: leader -- turning, leader turning and queue   wait-for-lead-to-cross
head yielding at a conflict zone / crosswalk / the
sneaker limit, or leader in the junction
binding: leader -- otherwise                           following (below); a turner at rest
                                                       through the planning period:
                                                       wait-for-lead-to-cross (it waits for
                                                       its lead to move off)
no rest in W, leader binding in most frames of W       following: straight: follow-lead;
                                                       turning: follow-lead-into-intersection
                                                       while the leader at t0 has not cleared
                                                       the junction, else proceed-turn
no rest in W, otherwise (free road, curve speed; also  turning: proceed-turn; straight:
at rest, but nothing binds any more)                   track-speed
=====================================================  ==========================================

The *queue head* of a vehicle bound by its leader is found by following the leader ids at the
decisive frame until a vehicle not bound by its leader (at most ``_MAX_CHAIN`` links).  A row
of the truth holds the step that ends at its frame, so the colour facing the head from the
decisive frame on is read from the next row: a light turning green at t0 releases the queue.

What is ambiguous and how it is resolved:

* Wait, then go within W (e.g. at rest at red until the light turns green at t0 + 2 s, or a
  stop at an all-way stop line): the decisive frame is the first frame at rest, so it is the
  waiting kind (the decision at t0 was to wait).  A vehicle at rest whose binding constraint
  is already gone (free) proceeds.  Vocabulary ambiguity: the game has no "wait, then go"
  trajectory (its waiting kinds stay at rest to the end of the horizon), so when the wait is
  short the nearest trajectory of the labeller is a proceeding kind's.
* Rest past the horizon: a vehicle braking for its signal line, yield point, crosswalk or a
  queue that reaches rest only after t0 + 5 s executes the proceeding kind its leader / turn
  implies.  The game has no trajectory for it among the waiting kinds (each reaches v = 0
  inside the horizon), and the labeller, which sees the same 5 s, cannot call it a wait
  either; the stop is the next game's decision.
* The sneaker limit: a left turner held at the line while enough left turners already wait in
  the junction waits for turning vehicles ahead of it to finish their turn:
  wait-for-lead-to-cross (wait-for-oncoming would also be defensible: the sneakers wait for the
  oncoming stream).
* Yielding behind a slow leader that would leave it in a conflict zone ("don't block the box"):
  wait-for-lead-to-cross (it waits for the lead to clear the junction).
* Straight-through vehicles yielding at a conflict zone (between phases, to amber runners or
  sneakers clearing): the table reserves wait-for-oncoming for turning vehicles, so
  decelerate-to-stop, as the rule table does (R(X) "straight through, conflicting vehicle with
  right of way").
* Queues: a vehicle at rest behind its leader waits for what holds the queue head (red
  light: wait-on-red / decelerate-to-stop; a turning lead yielding: wait-for-lead-to-cross).
  A queue whose head is free (discharging, or just slower) is followed:
  follow-lead(-into-intersection).
* Mode: the peak |a| is taken over the whole horizon W (a trajectory property, as in the
  lattice); the labeller may use a shorter window.

Where the labeller cannot follow, because the vocabulary itself is ambiguous (measured on the
default scenario, issue 10; these cells remain in the confusion):

* Waits that stop at the same place: when the stop of several waiting kinds coincides (a
  vehicle at rest; points all beyond what it can reach within the horizon; a vehicle already on
  the crosswalk), the game keeps only the first of them in the shared priority of R(X)
  (``rules.COINCIDING``, ``builder.distinct_manoeuvres``: relevant pedestrian, then conflicting
  vehicle with right of way, then lead still turning), so that is the label, while the
  simulator names the one constraint that binds.  From the track alone the vehicle's own
  motion does not say which of several present reasons it waits for (cells wait-for-oncoming
  -> wait-for-pedestrian, wait-for-lead-to-cross -> wait-for-oncoming / wait-for-pedestrian /
  decelerate-to-stop).
* Behind a lead that stops: follow-lead-into-intersection (the lead's speed, here 0) and
  wait-for-lead-to-cross (rest behind the lead) generate nearly the same trajectory; the
  priority picks the one R(X) would (cell wait-for-lead-to-cross ->
  follow-lead-into-intersection).
* Following a lead that does not hold the vehicle back: follow-lead-into-intersection at the
  lead's speed and proceed-turn at the curve speed coincide when the two speeds are close.  The
  truth's "the leader binds in most frames" is a fact of the simulator the track does not show;
  the labeller reads its observable counterpart, the time gap to the lead
  (:func:`.observed.follows_lead`, the HCM follower headway of 3 s), which disagrees near the
  threshold (cells follow-lead-into-intersection <-> proceed-turn).
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Iterable, Mapping, Protocol

import numpy as np

from .config import Config
from .observed import LabelsConfig, executes_wait, rest_index
from .spec import Manoeuvre, ManoeuvreKind as K, Mode

__all__ = ["TruthLabel", "truth_manoeuvre", "LabelAgreement", "agreement_summary",
           "truth_window"]

#: Longest leader chain followed to find a queue's head (more vehicles than fit on an approach).
_MAX_CHAIN = 60


class _Track(Protocol):
    """What :func:`truth_manoeuvre` reads of a :class:`hiergame_data.ground_truth.TruthTrack`."""

    track_id: int

    def __getitem__(self, column: str) -> np.ndarray: ...
    def __len__(self) -> int: ...
    def index(self, frame: int) -> int: ...
    def name(self, column: str, row: int) -> str: ...


class _Truth(Protocol):
    def track(self, track_id: int | str) -> _Track: ...
    def __contains__(self, track_id: object) -> bool: ...


@dataclass(frozen=True)
class TruthLabel:
    """The executed manoeuvre of one vehicle at t0 and why (the row of the module table).

    ``cause`` names the table row (e.g. ``"signal: at rest at t0"``), ``decisive_frame`` the
    frame it was read at, ``peak_accel`` the simulator's peak |a| over W [m/s^2].
    """

    vehicle_id: int
    frame: int
    manoeuvre: Manoeuvre
    cause: str
    decisive_frame: int
    peak_accel: float


def truth_manoeuvre(truth: _Truth, vehicle_id: int | str, t0: float, horizon: float = 5.0,
                    aggressive_accel: float = 2.0, labels: LabelsConfig = LabelsConfig(),
                    period: float = 1.0) -> TruthLabel | None:
    """The manoeuvre ``vehicle_id`` executed over [t0, t0 + horizon] (module table).

    ``labels`` gives the rest speed of :func:`.observed.rest_index` (the labeller's) and
    ``period`` the planning period of :func:`.observed.executes_wait`.  None
    when the truth does not cover W: the vehicle is absent at t0, or the recording ends inside
    W while the vehicle is still on the map and not yet at rest (such games are past the data
    anyway).
    """
    if vehicle_id not in truth:
        return None
    track = truth.track(vehicle_id)
    frame0 = int(round(t0 * 10))
    try:
        k0 = track.index(frame0)
    except KeyError:
        return None
    window = int(round(horizon * 10))
    k1 = min(k0 + window, len(track) - 1)
    speeds = track["v"][k0:k1 + 1]
    rest = rest_index(speeds, labels)
    rest_at_t0 = rest == 0
    if rest is None and k0 + window > len(track) - 1 and int(track["stops_within"][k0]) == -1:
        return None
    peak = float(np.max(np.abs(track["a"][k0:k1 + 1])))
    mode = Mode.AGGRESSIVE if peak >= aggressive_accel else Mode.NORMAL
    if executes_wait(np.arange(len(speeds)) / 10.0, speeds, period, labels) is False:
        kind, cause = _moving_kind(truth, track, k0, k1)
        k = k1
    else:
        k = k0 + rest
        kind, cause = _rest_kind(truth, track, k, k0, k1, rest_at_t0)
    return TruthLabel(int(track.track_id), frame0, Manoeuvre(kind, mode), cause,
                      int(track["frame"][k]), round(peak, 3))


def _turning(track: _Track) -> bool:
    return track.name("movement", 0) != "through"


def _rest_kind(truth: _Truth, track: _Track, k: int, k0: int, k1: int,
               rest_at_t0: bool) -> tuple[K, str]:
    """Kind and table row of a vehicle at rest from row ``k`` (module table, top to bottom)."""
    stop_point = _stop_point_kind(track, k, rest_at_t0)
    if stop_point is not None:
        return stop_point
    if track.name("reason", k) == "leader":
        return _queue_kind(truth, track, k, k0, rest_at_t0)
    return _moving_kind(truth, track, k0, k1)


def _stop_point_kind(track: _Track, k: int, rest_at_t0: bool) -> tuple[K, str] | None:
    """Kind when a stop point (crosswalk, signal line, conflict zone) binds at row ``k``."""
    reason = track.name("reason", k)
    if reason == "pedestrian":
        return K.WAIT_FOR_PEDESTRIAN, "pedestrian"
    if reason == "signal":
        signal_stop = (track.name("signal", k) != "green"
                       and track.name("amber_decision", k) == "stop")
        if track["held"][k] and not signal_stop:
            return K.WAIT_FOR_LEAD_TO_CROSS, "signal: held by the sneaker limit"
        if rest_at_t0:
            return K.WAIT_ON_RED, "signal: at rest at t0"
        return K.DECELERATE_TO_STOP, "signal: stopping"
    if reason == "conflict":
        cause = track.name("yield_cause", k)
        if cause == "room":
            return K.WAIT_FOR_LEAD_TO_CROSS, "conflict: no room behind a slow leader"
        if _turning(track):
            return K.WAIT_FOR_ONCOMING, f"conflict: {cause}"
        return K.DECELERATE_TO_STOP, f"conflict: {cause} (straight through)"
    return None


def _queue_kind(truth: _Truth, track: _Track, k: int, k0: int,
                rest_at_t0: bool) -> tuple[K, str]:
    """Kind of a vehicle at rest behind its leader at row ``k``: what holds the queue's head."""
    frame = int(track["frame"][k])
    head, head_row = _queue_head(truth, track, k, frame)
    head_reason = head.name("reason", head_row)
    held = bool(head["held"][head_row])
    if head_reason == "signal" and not held and not track["passed_line"][k] \
            and head.name("signal", min(head_row + 1, len(head) - 1)) != "green":
        # a row holds the step that ends at its frame; the colour facing the head from the
        # decisive frame on is the next row's (a light turning green at t0 releases the queue)
        return ((K.WAIT_ON_RED, "queue: head at red, at rest at t0") if rest_at_t0
                else (K.DECELERATE_TO_STOP, "queue: head at red"))
    if _turning(track):
        lead_turning = track.name("leader_movement", k) not in ("through", "none")
        head_turn = head_reason in ("conflict", "pedestrian") or (head_reason == "signal" and held)
        if lead_turning and (head_turn or track["leader_in_junction"][k]):
            return K.WAIT_FOR_LEAD_TO_CROSS, "queue: turning lead yet to cross"
    if rest_at_t0 and _turning(track):
        # at rest through the planning period (executes_wait) behind a lead that moves off:
        # it waits for its lead, it does not follow it yet
        return K.WAIT_FOR_LEAD_TO_CROSS, "queue: at rest behind a discharging lead"
    kind = _following_kind(truth, track, k0)
    return kind, ("queue: following the lead" if kind is not K.PROCEED_TURN
                  else "queue: following a lead that has cleared the junction")


def _queue_head(truth: _Truth, track: _Track, k: int, frame: int):
    """(track, row) of the first vehicle along the leader chain not bound by its leader."""
    current, row = track, k
    for _ in range(_MAX_CHAIN):
        leader = int(current["leader_id"][row])
        if current.name("reason", row) != "leader" or leader < 0 or leader not in truth:
            return current, row
        nxt = truth.track(leader)
        try:
            row = nxt.index(frame)
        except KeyError:
            return current, row
        current = nxt
    return current, row


def _moving_kind(truth: _Truth, track: _Track, k0: int, k1: int) -> tuple[K, str]:
    """Proceeding: following when the leader bound it in most frames of W, else free."""
    reasons = Counter(track.name("reason", k) for k in range(k0, k1 + 1))
    if reasons["leader"] * 2 > (k1 - k0 + 1):
        kind = _following_kind(truth, track, k0)
        return kind, ("moving: following the leader" if kind is not K.PROCEED_TURN
                      else "moving: following a leader that has cleared the junction")
    return (K.PROCEED_TURN if _turning(track) else K.TRACK_SPEED), "moving: free"


def _following_kind(truth: _Truth, track: _Track, k0: int) -> K:
    """The following kind (module table): follow-lead straight through; turning,
    follow-lead-into-intersection while the leader at t0 (row ``k0``) has not cleared the
    junction (paper: "a lead vehicle which is yet to execute the turn"), else proceed-turn."""
    if not _turning(track):
        return K.FOLLOW_LEAD
    leader = int(track["leader_id"][k0])
    if leader < 0 or leader not in truth:
        return K.PROCEED_TURN
    lead = truth.track(leader)
    try:
        row = lead.index(int(track["frame"][k0]))
    except KeyError:
        return K.PROCEED_TURN
    cleared = bool(lead["passed_line"][row]) and not bool(lead["in_junction"][row])
    return K.PROCEED_TURN if cleared else K.FOLLOW_LEAD_INTO_INTERSECTION


def truth_window(core: Config) -> tuple[float, float, LabelsConfig, float]:
    """(horizon [s], aggressive peak |a| [m/s^2], labeller config, planning period [s]) of the
    truth: the games' horizon and period, the lattice's aggressive threshold and the
    labeller's rest speed, so truth, game and label describe the same manoeuvres."""
    return (core.horizon.horizon, core.builder.lattice.aggressive_min_accel, core.labels,
            core.horizon.planning_period)


class LabelAgreement:
    """Counts of (ground truth, label) and (ground truth, R(X)) over games, one game at a time.

    Only games with both a truth and a label count (a label is None past the data).  ``cause``
    is the truth's table row (:attr:`TruthLabel.cause`); per row it counts the games and how
    many of them the label and R(X) agree with by kind, which shows how much each (possibly
    ambiguous) row of the mapping weighs in the agreement.
    """

    def __init__(self) -> None:
        self.labels: Counter = Counter()
        self.rules: Counter = Counter()
        self.causes: dict[str, Counter] = {}

    def add(self, truth: Manoeuvre | None, label: Manoeuvre | None,
            rule: Manoeuvre | None, cause: str = "") -> None:
        """Count one subject."""
        if truth is None or label is None:
            return
        self.labels[(truth, label)] += 1
        row = self.causes.setdefault(cause, Counter())
        row.update(games=1, label_agrees=int(label.kind == truth.kind))
        if rule is not None:
            self.rules[(truth, rule)] += 1
            row.update(rule_agrees=int(rule.kind == truth.kind))

    def result(self) -> dict:
        """``label_agreement``, ``label_confusion``, ``rule_agreement``, ``rule_confusion``,
        ``truth_causes`` (cause -> games, label_agrees, rule_agrees)."""
        return {"label_agreement": _agreement(self.labels),
                "label_confusion": _confusion(self.labels),
                "rule_agreement": _agreement(self.rules),
                "rule_confusion": _confusion(self.rules),
                "truth_causes": {c: {k: row[k] for k in ("games", "label_agrees",
                                                          "rule_agrees")}
                                 for c, row in sorted(self.causes.items())}}


def _agreement(pairs: Mapping[tuple[Manoeuvre, Manoeuvre], int]) -> dict:
    """Fraction equal by kind and by kind and mode, and the count (None when empty)."""
    n = sum(pairs.values())
    same_kind = sum(c for (t, x), c in pairs.items() if t.kind == x.kind)
    same = sum(c for (t, x), c in pairs.items() if t == x)
    return {"kind": round(same_kind / n, 4) if n else None,
            "kind_mode": round(same / n, 4) if n else None, "games": n}


def _confusion(pairs: Mapping[tuple[Manoeuvre, Manoeuvre], int]) -> dict:
    """Nested counts ground-truth kind -> label kind (sorted by name)."""
    out: dict[str, Counter] = {}
    for (t, x), c in pairs.items():
        out.setdefault(t.kind.value, Counter())[x.kind.value] += c
    return {t: dict(sorted(row.items())) for t, row in sorted(out.items())}


def agreement_summary(truth: _Truth | None, subjects: Iterable[tuple],
                      horizon: float = 5.0, aggressive_accel: float = 2.0,
                      labels: LabelsConfig = LabelsConfig(), period: float = 1.0) -> dict:
    """The agreement keys over ``(vehicle_id, t0, label, rule)`` of subjects; without truth
    every key is None (recorded data has no simulator)."""
    if truth is None:
        return {key: None for key in ("label_agreement", "label_confusion", "rule_agreement",
                                      "rule_confusion", "truth_causes")}
    acc = LabelAgreement()
    for vehicle_id, t0, label, rule in subjects:
        got = truth_manoeuvre(truth, vehicle_id, t0, horizon, aggressive_accel, labels, period)
        acc.add(None if got is None else got.manoeuvre, label, rule,
                "" if got is None else got.cause)
    return acc.result()
