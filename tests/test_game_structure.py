"""Game structure: GameSpec validation, the general K-level game and backward induction."""
from __future__ import annotations

import numpy as np
import pytest

from hiergame_planner import solution_concepts as sc
from hiergame_planner.examples import illustrative_game, illustrative_games
from hiergame_planner.game import HierarchicalGame, NormalFormGame, backward_induction
from hiergame_planner.spec import AgentSpec, CollisionType, GameSpec, Manoeuvre, ManoeuvreKind as K


def agent(**over):
    base = dict(agent_id=1, manoeuvres=(Manoeuvre(K.TRACK_SPEED),),
                trajectories=(np.zeros((2, 51, 5)),), length=4.5, width=1.8,
                rule=Manoeuvre(K.TRACK_SPEED))
    base.update(over)
    return AgentSpec(**base)


@pytest.mark.parametrize("over,message", [
    (dict(manoeuvres=(), trajectories=()), "empty manoeuvre set"),
    (dict(trajectories=(np.zeros((2, 51, 4)),)), "shape"),
    (dict(trajectories=(np.zeros((0, 51, 5)),)), "shape"),
    (dict(trajectories=(np.full((1, 51, 5), np.nan),)), "non-finite t in trajectory 0"),
    (dict(length=-1.0), "footprint"),
    (dict(rule=Manoeuvre(K.WAIT_ON_RED)), "rule manoeuvre"),
    (dict(ped_conflict=(np.zeros(3, bool),)), "pedestrian flags"),
    (dict(manoeuvres=(Manoeuvre(K.TRACK_SPEED),) * 2,
          trajectories=(np.zeros((1, 51, 5)),) * 2), "duplicate manoeuvres"),
])
def test_agent_spec_rejects_bad_input(over, message):
    with pytest.raises(ValueError, match=message):
        agent(**over)


def test_game_spec_rejects_bad_games():
    with pytest.raises(ValueError, match="at least one agent"):
        GameSpec(())
    with pytest.raises(ValueError, match="duplicate agent ids"):
        GameSpec((agent(), agent()))
    with pytest.raises(ValueError, match="horizon steps"):
        GameSpec((agent(), agent(agent_id=2, trajectories=(np.zeros((1, 41, 5)),))))
    with pytest.raises(ValueError, match="collision pair"):
        GameSpec((agent(), agent(agent_id=2)), {(0, 0): CollisionType.SIDE})


def test_select_gives_the_s1_game_and_manoeuvre_parsing_round_trips():
    spec = illustrative_game("S(1+B)")
    s1 = spec.select([0])
    assert all(len(t) == 1 for a in s1.agents for t in a.trajectories)
    np.testing.assert_array_equal(s1.agents[0].trajectories[1][0], spec.agents[0].trajectories[1][0])
    for m in spec.agents[0].manoeuvres:
        assert Manoeuvre.parse(str(m)) == m
    assert spec.rule_profile() == (0, 1)


def test_s1_g_samples_are_seeded():
    a, b = illustrative_games(seed=4)["S(1+G)"], illustrative_games(seed=4)["S(1+G)"]
    c = illustrative_games(seed=5)["S(1+G)"]
    np.testing.assert_array_equal(a.agents[1].trajectories[0], b.agents[1].trajectories[0])
    assert not np.array_equal(a.agents[1].trajectories[0], c.agents[1].trajectories[0])


def nash(payoffs):
    return sc.pure_nash(payoffs)


def test_backward_induction_over_three_levels_by_hand():
    """u_0 = 3 a1 - a2 + a3 b3, u_1 = b1 + b2 - 2 a1 b1 + b3 with binary actions per level.

    Level 3 (every root): b3 = 1 dominates, then a3 = 1.  Level 2 with those values:
    a2 = 0, b2 = 1.  Level 1: a1 = 1 dominates (3 > 0); given it, b1 = 0 (2 > 1).
    """
    def utility(profile):
        (a1, a2, a3), (b1, b2, b3) = profile
        return [3 * a1 - a2 + a3 * b3, b1 + b2 - 2 * a1 * b1 + b3]

    game = HierarchicalGame(2, 3, lambda i, partial: [0, 1], utility)
    (sol,) = backward_induction(game, [nash, nash, nash])
    assert sol.strategies == ((1, 0, 1), (0, 1, 1))
    assert sol.values == (4.0, 2.0)


def test_backward_induction_tracks_multiple_solutions():
    def actions(i, partial):
        return ["x", "y"]

    def utility(profile):                      # all payoffs equal: every profile solves
        return [1.0, 1.0]

    game = HierarchicalGame(2, 2, actions, utility)
    every = backward_induction(game, [nash, nash], ties="all")
    assert len(every) == 4 ** 4 * 4            # 4 level-2 solutions per root, 4 roots, 4 at top
    first = backward_induction(game, [nash, nash], ties="first")
    assert [s.strategies for s in first] == [(("x", "x"), ("x", "x"))]
    with pytest.raises(ValueError, match="max_branches"):
        backward_induction(game, [nash, nash], ties="all", max_branches=10)


def test_backward_induction_values_propagate_up():
    # Level 2: each agent's own trajectory choice adds to its level-1 choice; MX per agent.
    def actions(i, partial):
        return [0, 1] if not partial else [0, 1, 2]

    def utility(profile):
        (a1, a2), (b1, b2) = profile
        return [a1 * 2 - a2 + b1, b1 + b2 - 4 * a1 * b1]

    def each_max(payoffs):
        return [tuple(int(np.argmax(sc.maxmax_values(payoffs, i))) for i in range(2))]

    (sol,) = backward_induction(HierarchicalGame(2, 2, actions, utility), [nash, each_max])
    # Level 2: agent 0 picks a2 = 0, agent 1 picks b2 = 2.  G1: u_0 = 2 a1 + b1,
    # u_1 = b1 + 2 - 4 a1 b1 -> PNE: a1 = 1 (dominant), then b1 = 0 (2 > -1): (1, 0).
    assert sol.strategies == ((1, 0), (0, 2)) and sol.values == (2.0, 2.0)


def test_normal_form_game_validation():
    with pytest.raises(ValueError, match="shape"):
        NormalFormGame(np.zeros((3, 2, 2)))
    with pytest.raises(ValueError, match="finite"):
        NormalFormGame(np.full((2, 2, 2), np.nan))
    g = NormalFormGame(np.arange(8.0).reshape(2, 2, 2))
    np.testing.assert_array_equal(g[(1, 0)], [2.0, 6.0])
