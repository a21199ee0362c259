"""The input contract of the 2-level intersection game: ``GameSpec``.

A ``GameSpec`` is what the scene code builds for one subject vehicle at one planning step and
what every solver consumes.  It is the paper's N-player 2-level hierarchical game (section
"Game Structure"): level-1 actions A_{i,1} are manoeuvres (table ``tab:l1_manvs``), level-2
actions A_{i,2} = f_{i,2}(a_{i,1}) are the trajectory samples of that manoeuvre.  Everything is
validated on construction, so a solver never sees a malformed game.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

#: Columns of one trajectory state: time [s], x [m], y [m], yaw [rad], speed [m/s].
STATE_FIELDS = ("t", "x", "y", "yaw", "v")
T, X, Y, YAW, V = range(len(STATE_FIELDS))


class ManoeuvreKind(enum.Enum):
    """The nine level-1 manoeuvres of the paper's table ``tab:l1_manvs``."""

    WAIT_FOR_ONCOMING = "wait-for-oncoming"
    PROCEED_TURN = "proceed-turn"
    TRACK_SPEED = "track-speed"
    FOLLOW_LEAD = "follow-lead"
    DECELERATE_TO_STOP = "decelerate-to-stop"
    WAIT_FOR_LEAD_TO_CROSS = "wait-for-lead-to-cross"
    FOLLOW_LEAD_INTO_INTERSECTION = "follow-lead-into-intersection"
    WAIT_ON_RED = "wait-on-red"
    WAIT_FOR_PEDESTRIAN = "wait-for-pedestrian"


class Mode(enum.Enum):
    """Manoeuvre mode; aggressive trajectories reach |a| >= 2 m/s^2 (table ``tab:l1_manvs``)."""

    NORMAL = "normal"
    AGGRESSIVE = "aggressive"


class CollisionType(enum.Enum):
    """Collision type of an agent pair; it fixes the safe gap d* of u_v_inh (DESIGN.md 7)."""

    REAR_END = "rear-end"
    SIDE = "side"
    ANGLE = "angle"


@dataclass(frozen=True, order=True)
class Manoeuvre:
    """A level-1 action a_{i,1}: a manoeuvre kind in a mode, e.g. proceed-turn (normal)."""

    kind: ManoeuvreKind
    mode: Mode = Mode.NORMAL

    def __str__(self) -> str:
        return f"{self.kind.value} ({self.mode.value})"

    @classmethod
    def parse(cls, text: str) -> "Manoeuvre":
        """Inverse of ``str``: ``"proceed-turn (aggressive)"`` or just ``"proceed-turn"``."""
        kind, _, rest = text.strip().partition(" (")
        mode = Mode(rest.rstrip(")")) if rest else Mode.NORMAL
        return cls(ManoeuvreKind(kind), mode)


@dataclass(frozen=True)
class AgentSpec:
    """One player: its available manoeuvres A_{i,1}, and per manoeuvre its trajectories.

    ``trajectories[m]`` has shape ``(n_traj, n_steps, 5)`` with columns ``STATE_FIELDS``;
    sample 0 of every manoeuvre is its S(1) prototype.  ``ped_conflict[m]`` flags, per
    trajectory, whether it enters a relevant pedestrian's crosswalk while that pedestrian has
    the right of way (u_p_inh = -1).  ``rule`` is R_i(X_i), the rule-following manoeuvre, and
    must be one of ``manoeuvres``.
    """

    agent_id: int
    manoeuvres: tuple[Manoeuvre, ...]
    trajectories: tuple[np.ndarray, ...]
    length: float
    width: float
    rule: Manoeuvre
    ped_conflict: tuple[np.ndarray, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "manoeuvres", tuple(self.manoeuvres))
        trajs = tuple(np.asarray(t, dtype=float) for t in self.trajectories)
        object.__setattr__(self, "trajectories", trajs)
        if not self.ped_conflict:
            flags = tuple(np.zeros(len(t), dtype=bool) for t in trajs)
        else:
            flags = tuple(np.asarray(f, dtype=bool).reshape(-1) for f in self.ped_conflict)
        object.__setattr__(self, "ped_conflict", flags)
        self._validate()

    def _validate(self) -> None:
        who = f"agent {self.agent_id}"
        if not self.manoeuvres:
            raise ValueError(f"{who}: empty manoeuvre set A_i1 (every agent needs an action)")
        if len(set(self.manoeuvres)) != len(self.manoeuvres):
            raise ValueError(f"{who}: duplicate manoeuvres in {list(map(str, self.manoeuvres))}")
        if len(self.trajectories) != len(self.manoeuvres):
            raise ValueError(
                f"{who}: {len(self.trajectories)} trajectory arrays for "
                f"{len(self.manoeuvres)} manoeuvres")
        if len(self.ped_conflict) != len(self.manoeuvres):
            raise ValueError(f"{who}: ped_conflict needs one flag array per manoeuvre")
        if not (np.isfinite(self.length) and np.isfinite(self.width)
                and self.length > 0 and self.width > 0):
            raise ValueError(f"{who}: footprint must be positive, got {self.length} x {self.width}")
        if self.rule not in self.manoeuvres:
            raise ValueError(f"{who}: rule manoeuvre {self.rule} is not among its manoeuvres")
        steps = None
        for man, traj, flags in zip(self.manoeuvres, self.trajectories, self.ped_conflict):
            where = f"{who}, manoeuvre {man}"
            if traj.ndim != 3 or traj.shape[2] != len(STATE_FIELDS) or traj.shape[0] == 0:
                raise ValueError(
                    f"{where}: trajectories must have shape (n_traj>=1, n_steps, 5), "
                    f"got {traj.shape}")
            if not np.all(np.isfinite(traj)):
                bad = np.argwhere(~np.isfinite(traj))[0]
                raise ValueError(
                    f"{where}: non-finite {STATE_FIELDS[bad[2]]} in trajectory {bad[0]} "
                    f"at step {bad[1]}")
            if steps is None:
                steps = traj.shape[1]
            elif traj.shape[1] != steps:
                raise ValueError(f"{where}: {traj.shape[1]} steps, other manoeuvres have {steps}")
            if flags.shape != (traj.shape[0],):
                raise ValueError(f"{where}: {flags.shape[0]} pedestrian flags for "
                                 f"{traj.shape[0]} trajectories")

    @property
    def n_steps(self) -> int:
        """Number of states per trajectory (51 for a 5 s horizon at 0.1 s)."""
        return self.trajectories[0].shape[1]

    def index_of(self, manoeuvre: Manoeuvre) -> int:
        """Index of ``manoeuvre`` in A_{i,1}; ``ValueError`` naming the agent if absent."""
        try:
            return self.manoeuvres.index(manoeuvre)
        except ValueError:
            raise ValueError(f"agent {self.agent_id}: manoeuvre {manoeuvre} not available; "
                             f"has {[str(m) for m in self.manoeuvres]}") from None


@dataclass(frozen=True)
class GameSpec:
    """An N-player 2-level hierarchical game (paper section "Hierarchical Games").

    ``collision`` gives the collision type of every unordered agent pair, keyed by index pairs
    ``(i, j)`` with ``i < j``; missing pairs default to ``CollisionType.ANGLE``.  Agent 0 is by
    convention the subject vehicle from whose perspective the game was built.
    """

    agents: tuple[AgentSpec, ...]
    collision: Mapping[tuple[int, int], CollisionType] = field(default_factory=dict)
    sampling: str = "S(1)"
    game_id: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "agents", tuple(self.agents))
        if not self.agents:
            raise ValueError("GameSpec needs at least one agent")
        ids = [a.agent_id for a in self.agents]
        if len(set(ids)) != len(ids):
            raise ValueError(f"GameSpec {self.game_id!r}: duplicate agent ids {ids}")
        steps = {a.n_steps for a in self.agents}
        if len(steps) != 1:
            raise ValueError(f"GameSpec {self.game_id!r}: agents disagree on horizon steps {steps}")
        n = len(self.agents)
        normal = {}
        for (i, j), kind in dict(self.collision).items():
            if not (0 <= i < n and 0 <= j < n) or i == j:
                raise ValueError(f"GameSpec {self.game_id!r}: collision pair {(i, j)} is not a "
                                 f"pair of distinct agent indices below {n}")
            normal[(min(i, j), max(i, j))] = CollisionType(kind)
        object.__setattr__(self, "collision", normal)

    @property
    def n_agents(self) -> int:
        """N, the number of players."""
        return len(self.agents)

    @property
    def shape(self) -> tuple[int, ...]:
        """(|A_{1,1}|, ..., |A_{N,1}|): the shape of the level-1 game."""
        return tuple(len(a.manoeuvres) for a in self.agents)

    def collision_type(self, i: int, j: int) -> CollisionType:
        """Collision type of agents ``i`` and ``j`` (symmetric)."""
        return self.collision.get((min(i, j), max(i, j)), CollisionType.ANGLE)

    def rule_profile(self) -> tuple[int, ...]:
        """Indices of every agent's rule manoeuvre R_i(X_i)."""
        return tuple(a.index_of(a.rule) for a in self.agents)

    def select(self, samples: Sequence[int] | slice) -> "GameSpec":
        """The same game restricted to the given trajectory samples of every manoeuvre.

        ``select([0])`` is the S(1) game of any S(1+B)/S(1+G) game whose sample 0 is the
        prototype.  Indices past a manoeuvre's sample count are skipped.
        """
        agents = []
        for a in self.agents:
            keep = [np.asarray(range(len(t)))[samples] if isinstance(samples, slice)
                    else [k for k in samples if k < len(t)] for t in a.trajectories]
            agents.append(AgentSpec(
                a.agent_id, a.manoeuvres, tuple(t[k] for t, k in zip(a.trajectories, keep)),
                a.length, a.width, a.rule, tuple(f[k] for f, k in zip(a.ped_conflict, keep))))
        return GameSpec(tuple(agents), self.collision, self.sampling, self.game_id)
