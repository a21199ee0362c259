"""Property tests: the vectorised solvers equal brute-force enumeration on random games."""
from __future__ import annotations

import numpy as np
from hypothesis import assume, given, strategies as st

from game_strategies import game_utilities, permute
from hiergame_planner import reference as ref
from hiergame_planner import solution_concepts as sc
from hiergame_planner.game import backward_induction, solve_level2
from hiergame_planner.utilities import GameUtilities

TOL = 1e-9


def rules_for(util, seed):
    rng = np.random.default_rng(seed)
    return tuple(int(rng.integers(m)) for m in util.shape)


def fast_sets(payoffs, metamodel, g1, rules):
    """The vectorised solvers' answers in the reference's format."""
    n = payoffs.shape[0]
    if metamodel == "Ql0":
        return [set(sc.ql0(payoffs, i, g1, TOL).manoeuvres) for i in range(n)]
    if metamodel == "Ql1":
        level0 = [sc.ql0(payoffs, j, g1, TOL) for j in range(n)]
        return [set(sc.ql1(payoffs, i, level0, 0.5, TOL).profiles) for i in range(n)]
    if metamodel == "QlkR":
        return [set(sc.qlkr(payoffs, i, rules, TOL).profiles) for i in range(n)]
    eq = sc.pure_nash(payoffs, TOL)
    return [set(sc.pne_qe(payoffs, i, eq).profiles) for i in range(n)]


CONCEPTS = [("Ql0", "MX"), ("Ql0", "MM"), ("Ql1", "MX"), ("Ql1", "MM"), ("QlkR", "BR-R"),
            ("PNE-QE", None)]


@given(game_utilities(), st.sampled_from(["MX", "MM"]))
def test_level2_reduction_equals_enumeration(util, response):
    fast = solve_level2(util, response)
    payoffs, choice = ref.level2_by_enumeration(util, response)
    np.testing.assert_array_equal(fast.sample, choice)
    np.testing.assert_array_equal(fast.game.payoffs, payoffs)


@given(game_utilities(), st.sampled_from(["MX", "MM"]),
       st.sampled_from([(0.1, 0.3, 0.6), (1 / 3, 1 / 3, 1 / 3), (7.3, 0.01, 2.0),
                        (0.0, 0.5, 0.5), (1e-300, 1.0, 1.0)]))
def test_level2_reduction_equals_enumeration_for_any_weights(util, response, weights):
    """The weighted sum taken before the minimum over the other agents (``_best_samples``)
    picks the same samples and payoffs, bit for bit, as summing after it, for weights whose
    roundings differ (and w_inh = 0, where every sample of equal other terms ties)."""
    util = GameUtilities.from_arrays(util.exc, util.ped,
                                     {k: b for k, b in util.inh.items() if k[0] < k[1]},
                                     weights, util.valid)
    fast = solve_level2(util, response)
    payoffs, choice = ref.level2_by_enumeration(util, response)
    np.testing.assert_array_equal(fast.sample, choice)
    np.testing.assert_array_equal(fast.game.payoffs, payoffs)


@given(game_utilities(), st.sampled_from(["MX", "MM"]), st.integers(0, 1000))
def test_level1_concepts_equal_enumeration(util, response, seed):
    payoffs = solve_level2(util, response).game.payoffs
    rules = rules_for(util, seed)
    for metamodel, g1 in CONCEPTS:
        for level0 in (["MX", "MM"] if metamodel in ("Ql0", "Ql1") else [g1]):
            expected = ref.solve_model_sets(payoffs, metamodel, level0, rules, TOL)
            assert fast_sets(payoffs, metamodel, level0, rules) == expected, metamodel


@given(game_utilities(), st.integers(0, 1000))
def test_general_backward_induction_agrees(util, seed):
    """Algorithm 'Backward induction' on the general game = the vectorised 2-level solver."""
    def g2_maxmax(payoffs):
        firsts = [sc.argmax_set(sc.maxmax_values(payoffs, i), 0.0)[0]
                  for i in range(payoffs.shape[0])]
        return [tuple(firsts)]

    def g1_nash(payoffs):
        return sc.pure_nash(payoffs, TOL)

    solutions = backward_induction(ref.as_hierarchical_game(util), [g1_nash, g2_maxmax],
                                   ties="all")
    level1 = solve_level2(util, "MX")
    eq = sc.pure_nash(level1.game.payoffs, TOL)
    got = sorted(tuple(s[0] for s in sol.strategies) for sol in solutions)
    assert got == eq
    for sol in solutions:
        profile = tuple(s[0] for s in sol.strategies)
        assert [s[1] for s in sol.strategies] == list(level1.sample[(slice(None),) + profile])
        np.testing.assert_allclose(sol.values, level1.game[profile], rtol=0, atol=0)


@given(game_utilities(), st.randoms(use_true_random=False), st.integers(0, 1000))
def test_solutions_are_equivariant_under_agent_permutation(util, rnd, seed):
    perm = list(range(util.n_agents))
    rnd.shuffle(perm)
    permuted = permute(util, perm)
    rules = rules_for(util, seed)
    prules = tuple(rules[p] for p in perm)
    for response in ("MX", "MM"):
        a = solve_level2(util, response).game.payoffs
        b = solve_level2(permuted, response).game.payoffs
        np.testing.assert_array_equal(b, np.transpose(a[perm], [0] + [1 + p for p in perm]))
        for metamodel, g1 in CONCEPTS:
            g1 = response if metamodel in ("Ql0", "Ql1") else g1
            sa, sb = fast_sets(a, metamodel, g1, rules), fast_sets(b, metamodel, g1, prules)
            for new, old in enumerate(perm):
                mapped = {tuple(p[perm[k]] for k in range(len(perm))) if isinstance(p, tuple)
                          else p for p in sa[old]}
                assert sb[new] == mapped, (metamodel, g1)


@given(game_utilities(max_manoeuvres=3), st.integers(0, 4), st.sampled_from(["MX", "MM"]))
def test_strictly_dominated_manoeuvre_leaves_equilibria_unchanged(util, who, response):
    who = who % util.n_agents
    base = solve_level2(util, response).game.payoffs
    worst = util.weights[0] * -1 + util.weights[1] * -1   # u_v_inh = -1, u_p_inh = -1, exc 0
    assume(np.all(base[who] > worst + 1e-6))
    bigger = add_worst_manoeuvre(util, who)
    grown = solve_level2(bigger, response).game.payoffs
    assert sc.pure_nash(grown, TOL) == sc.pure_nash(base, TOL)


@given(game_utilities(min_agents=2, max_agents=2), st.sampled_from(["MX", "MM"]))
def test_two_player_games_always_have_a_pure_equilibrium(util, response):
    """With two players u_i = w0 u_v_inh(a_1, a_2) + c_i(a_i): an exact potential game."""
    assert sc.pure_nash(solve_level2(util, response).game.payoffs, TOL)


def add_worst_manoeuvre(util: GameUtilities, who: int) -> GameUtilities:
    """Append to agent ``who`` a manoeuvre with the worst possible utility in every profile."""
    k = util.n_samples
    grow = lambda arr, fill: np.concatenate([arr, np.full((1,) + arr.shape[1:], fill)], axis=0)
    exc = [grow(e, 0.0) if i == who else e for i, e in enumerate(util.exc)]
    ped = [grow(p, -1.0) if i == who else p for i, p in enumerate(util.ped)]
    valid = [np.concatenate([v, np.arange(k)[None] < 1]) if i == who else v
             for i, v in enumerate(util.valid)]
    inh = {}
    for (i, j), block in util.inh.items():
        if i < j:
            if i == who:
                block = np.concatenate([block, np.full((1,) + block.shape[1:], -1.0)], axis=0)
            if j == who:
                block = np.concatenate([block, np.full(block.shape[:2] + (1, k), -1.0)], axis=2)
            inh[(i, j)] = block
    return GameUtilities.from_arrays(exc, ped, inh, util.weights, valid)
