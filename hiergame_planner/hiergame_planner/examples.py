"""The paper's illustrative example (figure ``fig:hier_game_matrix``) as real games.

A right-turning vehicle (id 14, the subject) chooses wait (W) or turn (T) while a
straight-through vehicle (id 26) approaching from its left chooses to slow down (D) or speed
up / keep its speed (U).  The right-turner merges into the through lane ahead of the
through vehicle, a side-collision pair.  Each manoeuvre's trajectories are sampled with the
three schemes, so the same scene yields the S(1), S(1+B) and S(1+G) games of all 30 models.
"""
from __future__ import annotations

import math

import numpy as np

from .spec import AgentSpec, CollisionType, GameSpec, Manoeuvre, ManoeuvreKind as K, Mode
from .trajectories import ManoeuvreEnvelope, Path, sample_trajectories

WAIT = Manoeuvre(K.WAIT_FOR_ONCOMING, Mode.NORMAL)
TURN = Manoeuvre(K.PROCEED_TURN, Mode.NORMAL)
SLOW_DOWN = Manoeuvre(K.DECELERATE_TO_STOP, Mode.NORMAL)
SPEED_UP = Manoeuvre(K.TRACK_SPEED, Mode.NORMAL)

#: Short labels of the figure.
LABELS = {WAIT: "W", TURN: "T", SLOW_DOWN: "D", SPEED_UP: "U"}

_RIGHT_TURN = Path.arc(start=(8.0, -14.0), heading=math.pi / 2, straight_in=8.0, radius=6.0,
                       angle=-math.pi / 2, straight_out=70.0)
_THROUGH = Path(np.array([[-30.0, 0.0], [120.0, 0.0]]))

#: (path, start speed, {manoeuvre: envelope}) of the two vehicles.
_ENVELOPES = {
    14: (_RIGHT_TURN, 4.0, {
        WAIT: ManoeuvreEnvelope(0.0, 0.0, 1.0, 0.5, accel=2.0, decel=2.0),
        TURN: ManoeuvreEnvelope(7.0, 5.0, 9.0, 0.5, accel=2.0, decel=2.0)}),
    26: (_THROUGH, 10.0, {
        SLOW_DOWN: ManoeuvreEnvelope(4.0, 2.0, 6.0, 0.5, accel=2.0, decel=2.0),
        SPEED_UP: ManoeuvreEnvelope(11.0, 10.0, 13.0, 0.5, accel=2.0, decel=2.0)}),
}
_RULES = {14: WAIT, 26: SPEED_UP}


def illustrative_game(sampling: str = "S(1+B)", seed: int = 0) -> GameSpec:
    """The right-turn example under one sampling scheme (S(1+G) draws are seeded)."""
    agents = []
    for agent_id, (path, v0, envelopes) in _ENVELOPES.items():
        trajs = []
        for index, (man, env) in enumerate(envelopes.items()):
            rng = np.random.default_rng([seed, agent_id, index])
            trajs.append(sample_trajectories(path, 0.0, v0, env, sampling, rng))
        agents.append(AgentSpec(agent_id, tuple(envelopes), tuple(trajs), length=4.5,
                                width=1.8, rule=_RULES[agent_id]))
    return GameSpec(tuple(agents), {(0, 1): CollisionType.SIDE}, sampling,
                    game_id=f"illustrative-{sampling}")


def illustrative_games(seed: int = 0) -> dict[str, GameSpec]:
    """The example under every sampling scheme, keyed by scheme."""
    return {s: illustrative_game(s, seed) for s in ("S(1)", "S(1+B)", "S(1+G)")}
