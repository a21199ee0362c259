"""The manoeuvre-availability rules f_{i,1}(X_i), the rule manoeuvre R_i(X_i) and right of way.

Paper, section "Relevant agents and available actions": the manoeuvres of an agent are set up
"with the help of first order logic rules that take into account the task of the vehicle and
its situational state"; the description column of table ``tab:l1_manvs`` says in which context
each manoeuvre applies.  DESIGN.md 5 fixes the predicates and the priority of the
rule-following manoeuvre.  Everything here is *data*:

* :data:`AVAILABILITY` -- rows ``Rule(when, unless, enables)``; a row fires when all predicates
  of ``when`` hold and none of ``unless``; f_{i,1}(X_i) is the union of the manoeuvre kinds of
  every firing row, each in both modes (the 18 level-1 actions).
* :data:`RULE_PRIORITY` -- rows ``PriorityRule(when, unless, manoeuvre)`` in priority order;
  R_i(X_i) is the manoeuvre of the first firing row, in normal mode (QlkR's level-0).
  :func:`priority` is the one ranking of kinds derived from it, shared by R_i(X_i) and the
  observed-action labeller's tie-break.  Every
  row's conditions imply an availability row of its manoeuvre, so R_i(X_i) is in A_{i,1}
  for every combination of predicates (tests enumerate all of them).
* :data:`COINCIDING` -- rows ``OneOfRule(when, unless, kinds)``: where a row fires, its kinds
  are one physical behaviour, and only one of those the availability rows enable stays in
  A_{i,1} (and among R_i's fallbacks): R_i's order first, then the row's own.  At rest every
  waiting manoeuvre is "stay where you are" (issue 10, cause b).
* :data:`RIGHT_OF_WAY` -- rows over *pair* predicates (this agent vs one conflicting agent),
  first firing row decides whether the other agent has right of way.  It gives the predicate
  ``conflict_with_row`` and implements all-way stop first-come-first-served, yield signs,
  signals and "turning yields to straight through".

Predicates are computed from the scene by :mod:`.state` (one agent) and :mod:`.relevance`
(pairs); this module does not look at the map.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import AbstractSet, Iterable

from ..spec import Manoeuvre, ManoeuvreKind as K, Mode

__all__ = ["Pred", "PairPred", "Rule", "PriorityRule", "RowRule", "OneOfRule", "AVAILABILITY",
           "RULE_PRIORITY", "COINCIDING", "RIGHT_OF_WAY", "available_manoeuvres", "rule_manoeuvre",
           "rule_candidates", "priority", "firing_rules", "deciding_row", "other_has_right_of_way",
           "ALL_MANOEUVRES"]


class Pred(str, enum.Enum):
    """Named predicates over one agent's situation X_i (computed in :mod:`.state`)."""

    #: In a prep or exec segment of a left or right turn (a subject-like turning vehicle).
    TURNING = "turning"
    #: On a lanelet of the junction being traversed (past its entry / stop line).
    IN_JUNCTION = "in_junction"
    #: The entry of a junction lies ahead on the route within the preparation distance.
    BEFORE_JUNCTION = "before_junction"
    #: A lead vehicle on the own route ahead.
    HAS_LEAD = "has_lead"
    #: The lead vehicle is inside the junction (still executing its turn or crossing).
    LEAD_IN_JUNCTION = "lead_in_junction"
    #: The lead vehicle has not yet cleared the junction this agent is about to traverse.
    LEAD_NOT_CLEAR = "lead_not_clear"
    #: A stop line (stop sign, all-way stop, yield or signal line) ahead, not yet passed.
    STOP_LINE_AHEAD = "stop_line_ahead"
    #: The stop line ahead belongs to an all-way stop.
    ALL_WAY_STOP = "all_way_stop"
    #: The agent has already come to a stop at that stop line on this approach.
    HAS_STOPPED = "has_stopped"
    #: Speed below the stationary threshold.
    STOPPED = "stopped"
    #: The signal governing the lane ahead shows red / amber / green.
    SIGNAL_RED = "signal_red"
    SIGNAL_AMBER = "signal_amber"
    SIGNAL_GREEN = "signal_green"
    #: The agent can stop before the stop line with the normal deceleration (amber dilemma).
    CAN_STOP = "can_stop"
    #: A relevant pedestrian on or near a crosswalk of the route ahead.
    PEDESTRIAN = "pedestrian"
    #: A relevant vehicle in conflict with the route ahead.
    CONFLICT_VEHICLE = "conflict_vehicle"
    #: A conflicting relevant vehicle has right of way over this agent (:data:`RIGHT_OF_WAY`).
    CONFLICT_WITH_ROW = "conflict_with_row"
    #: The lead would come to rest before the point this agent yields at (the nearest conflict
    #: point of a vehicle with right of way, or a relevant pedestrian's crosswalk): the lead,
    #: not the yield point, is the first thing the agent can wait for (issue 10).
    LEAD_FIRST = "lead_first"


class PairPred(str, enum.Enum):
    """Predicates over (this agent "me", one conflicting agent "other") for right of way."""

    ME_IN_JUNCTION = "me_in_junction"
    OTHER_IN_JUNCTION = "other_in_junction"
    #: The agent's signal demands a stop (red, or amber when it can still stop).
    ME_SIGNAL_STOP = "me_signal_stop"
    OTHER_SIGNAL_STOP = "other_signal_stop"
    #: A right-of-way element makes my lane yield to the other's lane (and vice versa).
    ME_YIELDS = "me_yields"
    OTHER_YIELDS = "other_yields"
    #: Both approach the same all-way stop.
    BOTH_ALL_WAY_STOP = "both_all_way_stop"
    #: The other stopped at its line strictly earlier than me (first come, first served).
    OTHER_ARRIVED_FIRST = "other_arrived_first"
    ME_TURNING = "me_turning"
    OTHER_TURNING = "other_turning"
    ME_LEFT = "me_left"
    OTHER_RIGHT = "other_right"


@dataclass(frozen=True)
class Rule:
    """One availability row: when all of ``when`` hold and none of ``unless``, ``enables``."""

    name: str
    when: frozenset
    unless: frozenset
    enables: tuple[K, ...]

    def fires(self, true: AbstractSet) -> bool:
        """Whether the row applies given the set of true predicates."""
        return self.when <= true and not (self.unless & true)


@dataclass(frozen=True)
class PriorityRule:
    """One row of the rule-following priority list: its manoeuvre kind, in normal mode."""

    name: str
    when: frozenset
    unless: frozenset
    manoeuvre: K

    def fires(self, true: AbstractSet) -> bool:
        return self.when <= true and not (self.unless & true)


@dataclass(frozen=True)
class OneOfRule:
    """Where all of ``when`` hold and none of ``unless``, the ``kinds`` generate the same
    trajectories: only one of the enabled ones stays available -- the first whose
    :data:`RULE_PRIORITY` row fires (R_i's order), else the first in the row's own order."""

    name: str
    when: frozenset
    unless: frozenset
    kinds: tuple

    def keep(self, true: AbstractSet, enabled: AbstractSet):
        """The one kind of ``kinds`` kept among the ``enabled`` ones (None: none enabled)."""
        candidates = [k for k in self.kinds if k in enabled]
        return next((k for k in priority(true, firing_only=True) if k in candidates),
                    candidates[0] if candidates else None)

    def fires(self, true: AbstractSet) -> bool:
        return self.when <= true and not (self.unless & true)


@dataclass(frozen=True)
class RowRule:
    """One right-of-way row over pair predicates; ``other_has_row`` is its verdict.

    ``gap``: a stream rule (yield sign, turning across straight traffic): the other's
    precedence makes me wait only when it reaches the conflict point within the critical gap
    (``RelevanceConfig.row_gap_s``) -- gap acceptance; a far-off vehicle does not.
    """

    name: str
    when: frozenset
    unless: frozenset
    other_has_row: bool
    gap: bool = False

    def fires(self, true: AbstractSet) -> bool:
        return self.when <= true and not (self.unless & true)


def _row(cls, name, when=(), unless=(), *rest):
    return cls(name, frozenset(when), frozenset(unless), *rest)


P = Pred
#: f_{i,1}: the description column of table ``tab:l1_manvs`` as rows (union of firing rows).
AVAILABILITY: tuple[Rule, ...] = (
    _row(Rule, "turning: wait for a vehicle with right of way, or turn", [P.TURNING], [],
         (K.WAIT_FOR_ONCOMING, K.PROCEED_TURN)),
    _row(Rule, "straight through: track the speed limit", [], [P.TURNING], (K.TRACK_SPEED,)),
    _row(Rule, "straight through with a lead: follow it", [P.HAS_LEAD], [P.TURNING],
         (K.FOLLOW_LEAD,)),
    _row(Rule, "junction ahead: stop before it", [P.BEFORE_JUNCTION], [],
         (K.DECELERATE_TO_STOP,)),
    _row(Rule, "stop line ahead: stop at it", [P.STOP_LINE_AHEAD], [], (K.DECELERATE_TO_STOP,)),
    _row(Rule, "red ahead: stop, or wait on red", [P.SIGNAL_RED, P.STOP_LINE_AHEAD], [],
         (K.DECELERATE_TO_STOP, K.WAIT_ON_RED)),
    _row(Rule, "amber ahead: stop, or wait on red", [P.SIGNAL_AMBER, P.STOP_LINE_AHEAD], [],
         (K.DECELERATE_TO_STOP, K.WAIT_ON_RED)),
    _row(Rule, "turning with a lead: wait for it to cross", [P.TURNING, P.HAS_LEAD], [],
         (K.WAIT_FOR_LEAD_TO_CROSS,)),
    _row(Rule, "turning behind a lead yet to cross: follow it in",
         [P.TURNING, P.HAS_LEAD, P.LEAD_NOT_CLEAR], [], (K.FOLLOW_LEAD_INTO_INTERSECTION,)),
    _row(Rule, "turning with a relevant pedestrian: wait for it", [P.TURNING, P.PEDESTRIAN], [],
         (K.WAIT_FOR_PEDESTRIAN,)),
)

#: R_i: the manoeuvre the traffic rules demand (DESIGN.md 5), first firing row wins.
RULE_PRIORITY: tuple[PriorityRule, ...] = (
    _row(PriorityRule, "stopped at red", [P.SIGNAL_RED, P.STOP_LINE_AHEAD, P.STOPPED], [],
         K.WAIT_ON_RED),
    _row(PriorityRule, "stopped at amber", [P.SIGNAL_AMBER, P.CAN_STOP, P.STOP_LINE_AHEAD,
                                            P.STOPPED], [], K.WAIT_ON_RED),
    _row(PriorityRule, "red ahead", [P.SIGNAL_RED, P.STOP_LINE_AHEAD], [], K.DECELERATE_TO_STOP),
    _row(PriorityRule, "amber ahead and able to stop (dilemma zone: proceed otherwise)",
         [P.SIGNAL_AMBER, P.CAN_STOP, P.STOP_LINE_AHEAD], [], K.DECELERATE_TO_STOP),
    _row(PriorityRule, "behind a lead that stops before the yield point: wait for it",
         [P.TURNING, P.HAS_LEAD, P.LEAD_FIRST], [], K.WAIT_FOR_LEAD_TO_CROSS),
    _row(PriorityRule, "relevant pedestrian", [P.TURNING, P.PEDESTRIAN], [],
         K.WAIT_FOR_PEDESTRIAN),
    _row(PriorityRule, "all-way stop: stop at the line first",
         [P.ALL_WAY_STOP, P.STOP_LINE_AHEAD], [P.HAS_STOPPED], K.DECELERATE_TO_STOP),
    _row(PriorityRule, "turning, conflicting vehicle with right of way",
         [P.TURNING, P.CONFLICT_WITH_ROW], [], K.WAIT_FOR_ONCOMING),
    _row(PriorityRule, "straight through, conflicting vehicle with right of way",
         [P.CONFLICT_WITH_ROW, P.BEFORE_JUNCTION], [P.TURNING], K.DECELERATE_TO_STOP),
    _row(PriorityRule, "lead still turning", [P.TURNING, P.HAS_LEAD, P.LEAD_IN_JUNCTION],
         [P.IN_JUNCTION], K.WAIT_FOR_LEAD_TO_CROSS),
    _row(PriorityRule, "lead yet to cross", [P.TURNING, P.HAS_LEAD, P.LEAD_NOT_CLEAR], [],
         K.FOLLOW_LEAD_INTO_INTERSECTION),
    _row(PriorityRule, "turning, way clear", [P.TURNING], [], K.PROCEED_TURN),
    _row(PriorityRule, "straight through behind a lead", [P.HAS_LEAD], [P.TURNING],
         K.FOLLOW_LEAD),
    _row(PriorityRule, "straight through, road clear", [], [P.TURNING], K.TRACK_SPEED),
)

#: Kinds that coincide in a state, so that only one of them is offered (:class:`OneOfRule`).
#: Table ``tab:l1_manvs``: every waiting kind "generates a trajectory with terminal velocity of
#: zero"; for a vehicle already at rest (STOPPED) each of them is standing still where it is,
#: one and the same level-2 action whose utilities tie in every game.  The table tells them
#: apart only by what the vehicle waits for, so at rest the vehicle has the wait the rules
#: give it: R_i's when R_i waits (wait-on-red at a red light, a lead that stops before the
#: yield point, a relevant pedestrian, the all-way stop line not yet stopped at, a conflicting
#: vehicle with right of way, a lead still turning), else the first enabled in the row's order: wait-on-red ("waiting on red light"),
#: wait-for-pedestrian, wait-for-lead-to-cross (a lead in front of a turning vehicle),
#: wait-for-oncoming, and last decelerate-to-stop, which "indicates vehicles coming to a stop"
#: -- a vehicle at rest is not, unless the rules demand its stop at the line.
COINCIDING: tuple[OneOfRule, ...] = (
    OneOfRule("at rest every wait is standing still", frozenset({P.STOPPED}), frozenset(),
              (K.WAIT_ON_RED, K.WAIT_FOR_PEDESTRIAN, K.WAIT_FOR_LEAD_TO_CROSS,
               K.WAIT_FOR_ONCOMING, K.DECELERATE_TO_STOP)),
)

Q = PairPred
#: Right of way of one conflicting agent over this one; first firing row decides, else no.
RIGHT_OF_WAY: tuple[RowRule, ...] = (
    _row(RowRule, "other already in the junction clears first", [Q.OTHER_IN_JUNCTION],
         [Q.ME_IN_JUNCTION], True),
    _row(RowRule, "I am already in the junction", [Q.ME_IN_JUNCTION], [Q.OTHER_IN_JUNCTION],
         False),
    _row(RowRule, "my signal shows stop, the other's does not", [Q.ME_SIGNAL_STOP],
         [Q.OTHER_SIGNAL_STOP], True),
    _row(RowRule, "the other's signal shows stop", [Q.OTHER_SIGNAL_STOP], [Q.ME_SIGNAL_STOP],
         False),
    _row(RowRule, "my lane yields to the other's (right-of-way element)", [Q.ME_YIELDS],
         [Q.OTHER_YIELDS], True, True),
    _row(RowRule, "the other's lane yields to mine", [Q.OTHER_YIELDS], [Q.ME_YIELDS], False),
    _row(RowRule, "all-way stop: the other stopped first", [Q.BOTH_ALL_WAY_STOP,
                                                            Q.OTHER_ARRIVED_FIRST], [], True),
    _row(RowRule, "all-way stop: I was not later", [Q.BOTH_ALL_WAY_STOP], [], False),
    _row(RowRule, "turning yields to straight through", [Q.ME_TURNING], [Q.OTHER_TURNING],
         True, True),
    _row(RowRule, "left turn yields to the other's right turn", [Q.ME_LEFT, Q.OTHER_RIGHT], [],
         True, True),
)

#: The 18 level-1 actions: nine kinds x {aggressive, normal} (table ``tab:l1_manvs``).
ALL_MANOEUVRES: tuple[Manoeuvre, ...] = tuple(Manoeuvre(k, m) for k in K for m in Mode)


_PRED_SET = frozenset(Pred)


def _true_set(predicates: Iterable) -> frozenset:
    """The predicates as a frozenset of :class:`Pred` (names are converted, unknown ones fail)."""
    if isinstance(predicates, frozenset) and predicates <= _PRED_SET:
        return predicates
    return frozenset(Pred(p) for p in predicates)


def firing_rules(predicates: Iterable) -> tuple[Rule, ...]:
    """The availability rows that fire for the given true predicates (for explanations)."""
    true = _true_set(predicates)
    return tuple(r for r in AVAILABILITY if r.fires(true))


def available_manoeuvres(predicates: Iterable) -> tuple[Manoeuvre, ...]:
    """f_{i,1}(X_i): every kind enabled by a firing row, in both modes, in canonical order.

    The order is that of ``ManoeuvreKind`` then aggressive before normal (deterministic).
    Of the kinds of a firing :data:`COINCIDING` row only one stays (:meth:`OneOfRule.keep`).
    """
    true = _true_set(predicates)
    kinds = {k for r in firing_rules(true) for k in r.enables}
    for row in COINCIDING:
        if row.fires(true):
            kinds -= set(row.kinds) - {row.keep(true, kinds)}
    return tuple(m for m in ALL_MANOEUVRES if m.kind in kinds)


def priority(predicates: Iterable, firing_only: bool = False) -> tuple[K, ...]:
    """Manoeuvre kinds best first: the one priority order of R_i(X_i) and of the labeller.

    The kinds of the :data:`RULE_PRIORITY` rows that fire, in row order (the first is R_i's
    kind); then, unless ``firing_only``, every other kind in the order of its first row, so
    that any two kinds can be ranked.  Both :func:`rule_candidates` and the observed-action
    labeller's tie-break (:mod:`hiergame_planner.observed`, DESIGN.md 9) use it.
    """
    true = _true_set(predicates)
    firing = tuple(dict.fromkeys(row.manoeuvre for row in RULE_PRIORITY if row.fires(true)))
    if firing_only:
        return firing
    rest = tuple(k for k in dict.fromkeys(row.manoeuvre for row in RULE_PRIORITY)
                 if k not in firing)
    return firing + rest


def rule_candidates(predicates: Iterable) -> tuple[Manoeuvre, ...]:
    """Normal-mode manoeuvres of every firing priority row, best first (no duplicates).

    The first is R_i(X_i); the builder falls back to the next one when a manoeuvre had to be
    dropped for lack of a feasible trajectory.  The order is :func:`priority`'s; kinds a
    :data:`COINCIDING` row takes out of A_{i,1} are no fallbacks (R_i's own kind, the first by
    priority, is never taken out).
    """
    true = _true_set(predicates)
    kinds = {m.kind for m in available_manoeuvres(true)}
    return tuple(Manoeuvre(k, Mode.NORMAL) for k in priority(true, firing_only=True)
                 if k in kinds)


def rule_manoeuvre(predicates: Iterable) -> Manoeuvre:
    """R_i(X_i): the manoeuvre of the first firing row of :data:`RULE_PRIORITY`, normal mode."""
    return rule_candidates(predicates)[0]


def deciding_row(pair_predicates: Iterable) -> RowRule | None:
    """The first :data:`RIGHT_OF_WAY` row that fires (None: no rule decides)."""
    true = frozenset(PairPred(p) for p in pair_predicates)
    return next((row for row in RIGHT_OF_WAY if row.fires(true)), None)


def other_has_right_of_way(pair_predicates: Iterable) -> tuple[bool, str]:
    """Whether the other agent has right of way, and the name of the deciding row."""
    row = deciding_row(pair_predicates)
    if row is None:
        return False, "no rule gives the other right of way"
    return row.other_has_row, row.name
