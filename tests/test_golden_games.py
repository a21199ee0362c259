"""Golden tests: small hand-built games whose answers are checked on paper."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hiergame_planner import solution_concepts as sc
from hiergame_planner.game import IntersectionGame, NormalFormGame, solve_level2
from hiergame_planner.models import S1_MODELS
from hiergame_planner.solver import solve_prepared
from hiergame_planner.spec import AgentSpec, GameSpec, Manoeuvre, ManoeuvreKind as K, Mode
from hiergame_planner.utilities import GameUtilities

W = (0.25, 0.5, 0.25)


def bimatrix(u_row, u_col):
    """payoffs[(0, 1)] from row-player and column-player matrices (agent 0 = rows)."""
    return NormalFormGame(np.array([u_row, u_col], dtype=float)).payoffs


def test_prisoners_dilemma_has_the_unique_equilibrium():
    # C = 0, D = 1; D strictly dominates C for both: unique PNE (D, D).
    p = bimatrix([[3, 0], [5, 1]], [[3, 5], [0, 1]])
    assert sc.pure_nash(p) == [(1, 1)]
    assert sc.pne_qe(p, 0, sc.pure_nash(p)).error(0) == pytest.approx(1.0)  # 1 - 0
    assert sc.ql0(p, 0, "MX").manoeuvres == (1,)       # max 5 beats max 3
    assert sc.ql0(p, 0, "MM").manoeuvres == (1,)       # min 1 beats min 0


def test_coordination_game_has_two_equilibria_kept_as_a_set():
    p = bimatrix([[2, 0], [0, 1]], [[2, 0], [0, 1]])
    eq = sc.pure_nash(p)
    assert eq == [(0, 0), (1, 1)]
    sol = sc.pne_qe(p, 0, eq)
    assert sol.manoeuvres == (0, 1)
    # eps = min over equilibria: playing 1 is exactly the (1, 1) equilibrium -> 0
    assert sol.error(1) == 0.0 and sol.error(0) == 0.0
    pi = sol.mixed(3.0)
    np.testing.assert_allclose(pi, [0.5, 0.5])


def test_matching_pennies_has_no_pure_equilibrium_and_says_so():
    p = bimatrix([[1, -1], [-1, 1]], [[-1, 1], [1, -1]])
    assert sc.pure_nash(p) == []
    sol = sc.pne_qe(p, 0, [])
    assert not sol.exists and sol.manoeuvres == ()
    assert math.isnan(sol.error(0))
    assert np.isnan(sol.mixed(1.0)).all()


def test_quantal_responses_follow_the_logit_equations():
    # Agent 0: max over column per row = [3, 5]; min = [0, 1].
    p = bimatrix([[3, 0], [5, 1]], [[3, 5], [0, 1]])
    lam = 0.7
    mx = sc.ql0(p, 0, "MX").mixed(lam)
    np.testing.assert_allclose(mx, np.exp(lam * np.array([3, 5])) / np.exp(lam * np.array([3, 5])).sum())
    mm = sc.ql0(p, 0, "MM").mixed(lam)
    np.testing.assert_allclose(mm, np.exp(lam * np.array([0, 1])) / np.exp(lam * np.array([0, 1])).sum())
    # QlkR with the column player's rule action 0: u_0(., 0) = [3, 5]
    kr = sc.qlkr(p, 0, (0, 0))
    assert kr.manoeuvres == (1,) and kr.error(0) == 2.0
    # Ql1 mixture with alpha: alpha * pi_QL0 + (1 - alpha) * pi_QBR (eq. eqn:ql1_g1)
    q1 = sc.ql1(p, 0, [sc.ql0(p, j, "MM") for j in range(2)], alpha=0.25)
    # column player's level-0 MM: mins over rows of [[3, 5], [0, 1]] -> [0, 1] -> action 1
    qbr = np.exp(lam * np.array([0, 1])) / np.exp(lam * np.array([0, 1])).sum()
    np.testing.assert_allclose(q1.mixed(lam), 0.25 * mm + 0.75 * qbr)


def hand_game():
    """The paper's illustrative structure with hand-picked utility terms.

    Agent 0 (right-turner): manoeuvres W, T with 2 trajectory samples each; agent 1
    (straight-through): D, U with 2 samples each.  exc and ped per sample, and u_v_inh per
    sample pair, are chosen so every G_2 can be solved by hand.
    """
    exc = [np.array([[0.0, 0.1], [0.4, 0.6]]),      # W: short paths; T: long
           np.array([[0.2, 0.3], [0.5, 0.7]])]      # D, U
    ped = [np.ones((2, 2)), np.ones((2, 2))]
    inh = np.ones((2, 2, 2, 2))                       # far apart unless T meets U
    inh[1, :, 1, :] = [[0.2, -0.6], [-0.2, -1.0]]     # T_k vs U_l: closer with faster samples
    inh[1, 1, 0, 1] = 0.6                             # fast T vs fast D
    return GameUtilities.from_arrays(exc, ped, {(0, 1): inh}, W)


def u(inh, ped, exc):
    return W[0] * inh + W[1] * ped + W[2] * exc


def test_hand_game_level2_solutions_by_hand():
    util = hand_game()
    mx = solve_level2(util, "MX")
    # Under (T, U), agent 0 MX: sample 0 best case max(0.2, -0.6) = 0.2 -> u(0.2,1,0.4)=0.65;
    # sample 1 best case max(-0.2, -1.0) = -0.2 -> u(-0.2,1,0.6) = 0.6  => sample 0.
    assert mx.sample[0][1, 1] == 0
    # agent 1 MX under (T, U): its sample 0 sees max(0.2, -0.2) = 0.2 -> u(0.2,1,0.5)=0.675;
    # sample 1 sees max(-0.6, -1.0) = -0.6 -> u(-0.6,1,0.7) = 0.525 => sample 0.
    assert mx.sample[1][1, 1] == 0
    assert mx.game.payoffs[0][1, 1] == pytest.approx(u(0.2, 1, 0.4))
    assert mx.game.payoffs[1][1, 1] == pytest.approx(u(0.2, 1, 0.5))
    # Under (T, D) agent 0 picks sample 1 (exc 0.6, and inh >= 0.6), agent 1 sample 1 (exc
    # 0.3, worst-case irrelevant for MX: max inh 1) -> played inh(T1, D1) = 0.6.
    assert (mx.sample[0][1, 0], mx.sample[1][1, 0]) == (1, 1)
    assert mx.game.payoffs[0][1, 0] == pytest.approx(u(0.6, 1, 0.6))
    assert mx.game.payoffs[1][1, 0] == pytest.approx(u(0.6, 1, 0.3))
    mm = solve_level2(util, "MM")
    # MM under (T, D): agent 0 sample 0 worst case 1 -> u(1,1,.4) = 0.85; sample 1 worst
    # case min(1, 0.6) = 0.6 -> u(.6,1,.6) = 0.8 => sample 0.
    assert mm.sample[0][1, 0] == 0
    assert mm.game.payoffs[0][1, 0] == pytest.approx(u(1.0, 1, 0.4))


def test_hand_game_g1_answers_by_hand():
    util = hand_game()
    p = solve_level2(util, "MX").game.payoffs
    # u_0 rows (W, T) x cols (D, U): W gives u(1,1,0.1) = 0.775 everywhere (sample 1);
    # T: vs D 0.8, vs U 0.65.  u_1: D (sample 1, 0.3) -> 0.825 except vs T: 0.725;
    # U vs W: u(1,1,.7) = 0.925, vs T: 0.675.
    np.testing.assert_allclose(p[0], [[0.775, 0.775], [0.8, 0.65]])
    np.testing.assert_allclose(p[1], [[0.825, 0.925], [0.725, 0.675]])
    assert sc.pure_nash(p) == [(0, 1), (1, 0)]          # (W, U) and (T, D)
    assert sc.ql0(p, 0, "MX").manoeuvres == (1,)       # max 0.8 > 0.775
    assert sc.ql0(p, 0, "MM").manoeuvres == (0,)       # min 0.775 > 0.65
    assert sc.qlkr(p, 0, (0, 1)).manoeuvres == (0,)    # others play rule U: 0.775 > 0.65


def spec_with_single_samples(rule_index=0):
    """A 2-agent GameSpec whose agents stand still far apart: u_v_inh = 1 everywhere."""
    def traj(x, v):
        t = np.arange(51) * 0.1
        return np.stack([t, x + v * t, np.zeros(51), np.zeros(51), np.full(51, v)], -1)[None]
    m = [Manoeuvre(K.TRACK_SPEED, Mode.NORMAL), Manoeuvre(K.TRACK_SPEED, Mode.AGGRESSIVE)]
    a = AgentSpec(1, tuple(m), (traj(0, 0.0), traj(0, 10.0)), 4.5, 1.8, m[rule_index])
    b = AgentSpec(2, tuple(m), (traj(500, 0.0), traj(500, 4.0)), 4.5, 1.8, m[0])
    return GameSpec((a, b), sampling="S(1)")


def test_models_on_a_game_without_interaction():
    spec = spec_with_single_samples()
    game = IntersectionGame(spec, GameUtilities.from_spec(spec))
    sols = solve_prepared({"S(1)": game}, S1_MODELS)
    # Both prefer progress (u_v_inh = 1 everywhere): the moving manoeuvre, in every model.
    for name, sol in sols.items():
        assert sol.manoeuvres(0) == (1,), name
        assert sol.error(0, 0) == pytest.approx(0.25 * (50 / 100)), name  # W3 * exc gap
