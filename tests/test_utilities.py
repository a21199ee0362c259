"""Utilities of section "Game Structure: Utilities": closed forms, footprints, distances."""
from __future__ import annotations

import dataclasses
import itertools
import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy import integrate, stats
from scipy.special import erf

from hiergame_planner.config import UtilityConfig
from hiergame_planner.examples import illustrative_game, illustrative_games
from hiergame_planner.solver import _prototypes_of, sampling_games
from hiergame_planner.spec import (AgentSpec, CollisionType, GameSpec, Manoeuvre, ManoeuvreKind,
                                   Mode)
from hiergame_planner.utilities import (Footprints, GameUtilities, UtilityCache, excitatory,
                                        footprint_discs, min_gaps, pedestrian_inhibitory,
                                        vehicle_inhibitory)


@pytest.mark.parametrize("d", [-3.0, -0.5, 0.0, 0.7, 1.0, 2.5, 4.0, 9.0])
@pytest.mark.parametrize("d_star,sigma", [(1.0, 1.0), (2.0, 0.5), (3.0, 1.7)])
def test_closed_form_equals_the_papers_gaussian_integral(d, d_star, sigma):
    """int erf[(d - theta) / (sigma sqrt 2)] N(theta; d*, sigma) d theta = erf((d - d*)/(2 sigma))."""
    integrand = lambda th: erf((d - th) / (sigma * math.sqrt(2))) * stats.norm.pdf(th, d_star, sigma)
    numeric, _ = integrate.quad(integrand, -np.inf, np.inf, epsabs=1e-12, epsrel=1e-12)
    assert vehicle_inhibitory(np.array(d), d_star, sigma) == pytest.approx(numeric, abs=1e-6)


@given(st.floats(2.0, 8.0), st.floats(0.8, 2.6), st.floats(-1, 1), st.floats(-1, 1))
def test_discs_cover_the_footprint(length, width, fx, fy):
    offsets, radius = footprint_discs(length, width)
    point = np.array([fx * length / 2, fy * width / 2])       # any point of the rectangle
    dist = np.hypot(point[0] - offsets, point[1])
    assert dist.min() <= radius + 1e-9


def straight(x0, y0, yaw, v, steps=51, dt=0.1):
    t = np.arange(steps) * dt
    return np.stack([t, x0 + v * t * np.cos(yaw), y0 + v * t * np.sin(yaw),
                     np.full(steps, yaw), np.full(steps, v)], -1)


def loop_gap(a, b, disc_a, disc_b):
    """Minimum disc gap by explicit loops over time and disc pairs."""
    best = math.inf
    for ta, tb in zip(a, b):
        for oa, ob in itertools.product(disc_a[0], disc_b[0]):
            pa = ta[1:3] + oa * np.array([math.cos(ta[3]), math.sin(ta[3])])
            pb = tb[1:3] + ob * np.array([math.cos(tb[3]), math.sin(tb[3])])
            best = min(best, math.dist(pa, pb) - disc_a[1] - disc_b[1])
    return best


def test_vectorised_gaps_equal_loops_and_pruning_changes_nothing():
    rng = np.random.default_rng(3)
    a = np.stack([straight(*rng.uniform(-20, 20, 2), rng.uniform(-3, 3), rng.uniform(0, 12))
                  for _ in range(5)])
    b = np.stack([straight(*rng.uniform(-20, 20, 2), rng.uniform(-3, 3), rng.uniform(0, 12))
                  for _ in range(3)] + [straight(a[0, 0, 1], a[0, 0, 2] + 2.5, a[0, 0, 3],
                                                 a[0, 0, 4])])   # side by side all horizon
    da, db = footprint_discs(4.5, 1.8), footprint_discs(5.0, 2.0)
    fa, fb = Footprints.of(a, 4.5, 1.8), Footprints.of(b, 5.0, 2.0)
    gaps = min_gaps(fa, fb)
    for i, j in itertools.product(range(5), range(4)):
        assert gaps[i, j] == pytest.approx(loop_gap(a[i], b[j], da, db), abs=1e-4)
    pruned = min_gaps(fa, fb, prune_beyond=3.0)
    near = gaps < 3.0
    np.testing.assert_array_equal(pruned[near], gaps[near])
    assert np.all(pruned[~near] >= 3.0 - 1e-9) and np.all(pruned <= gaps + 1e-9)


def test_side_by_side_cars_gap():
    # Two 4 x 2 cars side by side, centres 3 m apart: 2 discs of radius hypot(1, 1).
    a, b = straight(0, 0, 0, 0)[None], straight(0, 3, 0, 0)[None]
    gap = min_gaps(Footprints.of(a, 4, 2), Footprints.of(b, 4, 2))[0, 0]
    assert gap == pytest.approx(3 - 2 * math.sqrt(2))


def test_excitatory_and_pedestrian_terms():
    t = straight(0, 0, 0.3, 10.0)                 # 50 m in 5 s
    assert excitatory(t[None], 100.0)[0] == pytest.approx(0.5)
    assert excitatory(straight(0, 0, 0, 30.0)[None], 100.0)[0] == 1.0   # saturates
    np.testing.assert_array_equal(pedestrian_inhibitory([True, False]), [-1.0, 1.0])


def test_illustrative_utilities_by_hand():
    """Every utility term of the S(1) example, recomputed here from the trajectories."""
    spec = illustrative_game("S(1)")
    cfg = UtilityConfig()
    util = GameUtilities.from_spec(spec, cfg)
    assert spec.collision_type(0, 1) is CollisionType.SIDE
    discs = [footprint_discs(a.length, a.width) for a in spec.agents]
    for i, agent in enumerate(spec.agents):
        for m, traj in enumerate(agent.trajectories):
            path = sum(math.dist(p[1:3], q[1:3]) for p, q in zip(traj[0][:-1], traj[0][1:]))
            assert util.exc[i][m, 0] == pytest.approx(min(path / 100.0, 1.0), abs=1e-12)
            assert util.ped[i][m, 0] == 1.0
    for m0, m1 in itertools.product(range(2), range(2)):
        g = loop_gap(spec.agents[0].trajectories[m0][0], spec.agents[1].trajectories[m1][0],
                     discs[0], discs[1])
        expected = math.erf((g - 1.0) / 2.0)           # side collision: d* = 1 m, sigma = 1
        assert util.inh[(0, 1)][m0, 0, m1, 0] == pytest.approx(expected, abs=1e-5)  # float32 sweep
        assert util.inh[(1, 0)][m1, 0, m0, 0] == util.inh[(0, 1)][m0, 0, m1, 0]
    # turning (T) while the through vehicle keeps its speed (U) brings them close
    assert util.inh[(0, 1)][1, 0, 1, 0] < 0 < util.inh[(0, 1)][0, 0, 0, 0]


def full_sweep_gaps(fa: Footprints, fb: Footprints) -> np.ndarray:
    """Every disc pair at every time step, float32 as ``min_gaps``: the brute-force sweep."""
    origin = (fa.cx[0, 0], fa.cy[0, 0])
    best = None
    for xa, ya in zip(fa.x, fa.y):
        for xb, yb in zip(fb.x, fb.y):
            dx = (xa - origin[0]).astype(np.float32)[:, None] - \
                (xb - origin[0]).astype(np.float32)[None]
            dy = (ya - origin[1]).astype(np.float32)[:, None] - \
                (yb - origin[1]).astype(np.float32)[None]
            d2 = dx * dx + dy * dy
            best = d2 if best is None else np.minimum(best, d2)
    return np.sqrt(best.min(axis=-1).astype(np.float64)) - fa.radius - fb.radius


@given(st.integers(0, 10_000), st.sampled_from([(4.5, 1.8), (4.0, 2.0), (12.0, 2.5)]),
       st.floats(1.0, 30.0))
def test_time_window_of_the_exact_sweep_is_bit_identical(seed, size, prune):
    """The candidate time window (a lower/upper-bound argument) skips only steps that cannot
    hold the minimum: near pairs' gaps equal the full sweep bit for bit, far pairs get a
    lower bound >= ``prune``.  Covers odd and even disc counts (3, 2 and 5 discs)."""
    rng = np.random.default_rng(seed)

    def curved(n):
        out = []
        for _ in range(n):
            yaw0, turn, v = rng.uniform(-3, 3), rng.uniform(-0.5, 0.5), rng.uniform(0, 12)
            t = np.arange(51) * 0.1
            yaw = yaw0 + turn * t
            x = rng.uniform(-25, 25) + np.cumsum(v * 0.1 * np.cos(yaw))
            y = rng.uniform(-25, 25) + np.cumsum(v * 0.1 * np.sin(yaw))
            out.append(np.stack([t, x, y, yaw, np.full(51, v)], -1))
        return np.stack(out)

    fa, fb = Footprints.of(curved(7), 4.5, 1.8), Footprints.of(curved(5), *size)
    gaps, full = min_gaps(fa, fb, prune_beyond=prune), full_sweep_gaps(fa, fb)
    origin = (fa.cx[0, 0], fa.cy[0, 0])
    centre = [((f.cx - origin[0]).astype(np.float32), (f.cy - origin[1]).astype(np.float32))
              for f in (fa, fb)]
    d2 = (centre[0][0][:, None] - centre[1][0][None]) ** 2 + \
        (centre[0][1][:, None] - centre[1][1][None]) ** 2
    near = np.sqrt(d2.min(axis=-1).astype(np.float64)) - fa.bound - fb.bound < prune
    np.testing.assert_array_equal(gaps[near], full[near])
    assert np.all(gaps[~near] >= prune) and np.all(gaps <= full)
    np.testing.assert_array_equal(min_gaps(fa, fb), full)


@given(st.integers(0, 10_000), st.sampled_from([(4.5, 1.8), (4.0, 2.0), (12.0, 2.5)]),
       st.floats(1.0, 30.0), st.floats(0.0, 60.0))
def test_far_agents_and_sparse_steps_are_bit_identical(seed, size, prune, apart):
    """Two bundles of nearby tracks (an agent's samples) ``apart`` metres apart: when the
    bundles' per-step circles stay beyond ``prune`` nothing is swept, else near pairs are
    evaluated only at the steps that can hold their minimum.  Near pairs equal the full sweep
    bit for bit, every other pair gets a lower bound >= ``prune``, and without pruning every
    gap is exact."""
    rng = np.random.default_rng(seed)

    def bundle(n, x0, y0):
        yaw0 = rng.uniform(-3, 3)
        return np.stack([_curved_track(rng, x0, y0, yaw0) for _ in range(n)])

    fa = Footprints.of(bundle(9, 0.0, 0.0), 4.5, 1.8)
    fb = Footprints.of(bundle(6, apart, rng.uniform(-5, 5)), *size)
    full = full_sweep_gaps(fa, fb)
    gaps = min_gaps(fa, fb, prune_beyond=prune)
    near = full < prune      # so every lower bound is < prune too: computed exactly
    np.testing.assert_array_equal(gaps[near], full[near])
    exact = gaps == full
    assert np.all(gaps[~exact] >= prune) and np.all(gaps <= full)
    np.testing.assert_array_equal(min_gaps(fa, fb), full)


def _curved_track(rng, x0: float, y0: float, yaw0: float) -> np.ndarray:
    """A 51-step constant-speed, constant-turn-rate track near (x0, y0): (t, x, y, yaw, v)."""
    turn, v = rng.uniform(-0.4, 0.4), rng.uniform(0, 12)
    t = np.arange(51) * 0.1
    yaw = yaw0 + turn * t
    x = x0 + rng.normal(0, 1) + np.cumsum(v * 0.1 * np.cos(yaw))
    y = y0 + rng.normal(0, 1) + np.cumsum(v * 0.1 * np.sin(yaw))
    return np.stack([t, x, y, yaw, np.full(51, v)], -1)


def _assert_same_utilities(a: GameUtilities, b: GameUtilities) -> None:
    """Every term equal bit for bit (NaN padding included)."""
    assert a.shape == b.shape and a.weights == b.weights and a.inh.keys() == b.inh.keys()
    for x, y in [*zip(a.valid, b.valid), *zip(a.exc, b.exc), *zip(a.ped, b.ped),
                 *((a.inh[k], b.inh[k]) for k in a.inh)]:
        np.testing.assert_array_equal(x, y, strict=True)


def _bundle_game(seed: int, n_agents: int, apart: float) -> GameSpec:
    """Agents with bundles of nearby curved tracks (4 manoeuvres, up to 9 samples each, the
    first the prototype), their starts up to ``apart`` m apart, every collision type."""
    rng = np.random.default_rng(seed)
    kinds = [Manoeuvre(k, m) for k in ManoeuvreKind for m in Mode][:4]
    agents = []
    for a in range(n_agents):
        x0, y0, yaw0 = rng.uniform(-apart, apart), rng.uniform(-apart, apart), rng.uniform(-3, 3)
        trajs = []
        for _ in kinds:
            trajs.append(np.stack([_curved_track(rng, x0, y0, yaw0)
                                   for _ in range(rng.integers(1, 10))]))
        flags = tuple(rng.random(len(t)) < 0.3 for t in trajs)
        agents.append(AgentSpec(a, tuple(kinds), tuple(trajs), 4.5, 1.8, kinds[0], flags))
    collision = {(i, j): list(CollisionType)[(i + j) % 3]
                 for i in range(n_agents) for j in range(i + 1, n_agents)}
    return GameSpec(tuple(agents), collision, "S(1+G)")


@pytest.mark.parametrize("seed,n_agents,apart", [(0, 2, 5.0), (1, 3, 20.0), (2, 4, 40.0),
                                                 (3, 5, 80.0), (4, 3, 2.0)])
def test_given_s1_game_takes_the_restricted_utilities_bit_for_bit(seed, n_agents, apart):
    """``sampling_games`` gives a sent S(1) game (another scheme's sample 0) that scheme's
    utilities restricted to sample 0: equal, term by term and bit for bit, to computing them
    from the S(1) game itself (agents near and far, so some pairs are pruned in one game and
    not the other); an S(1) game that is not sample 0 is computed from itself."""
    parent = _bundle_game(seed, n_agents, apart)
    s1 = dataclasses.replace(parent.select([0]), sampling="S(1)")
    games = sampling_games({"S(1)": s1, "S(1+G)": parent})
    assert list(games) == ["S(1)", "S(1+G)"] and games["S(1)"].spec is s1
    _assert_same_utilities(games["S(1)"].utilities, GameUtilities.from_spec(s1))
    moved = list(s1.agents)
    trajs = list(moved[0].trajectories)
    trajs[0] = trajs[0] + np.array([0, 0.5, 0, 0, 0])
    moved[0] = dataclasses.replace(moved[0], trajectories=tuple(trajs))
    other = dataclasses.replace(s1, agents=tuple(moved))
    assert _prototypes_of(s1, parent) and not _prototypes_of(other, parent)
    games = sampling_games({"S(1)": other, "S(1+G)": parent})
    _assert_same_utilities(games["S(1)"].utilities, GameUtilities.from_spec(other))


def test_illustrative_s1_game_is_sample_0_of_the_others():
    """The example's S(1) game is S(1+B)'s sample 0, so its utilities are shared (and equal)."""
    specs = illustrative_games()
    assert _prototypes_of(specs["S(1)"], specs["S(1+B)"])
    games = sampling_games(specs)
    _assert_same_utilities(games["S(1)"].utilities, GameUtilities.from_spec(specs["S(1)"]))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**16), orders=st.lists(st.permutations(range(5)), min_size=2,
                                                    max_size=6),
       capacity=st.sampled_from([(1, 1), (3, 4), (64, 512)]))
def test_cache_shared_by_games_gives_each_games_own_utilities(seed, orders, capacity):
    """Games of one step share players (in any order and subset, with any collision types);
    through one ``UtilityCache`` -- even one too small to hold them -- every game's terms
    equal, bit for bit, those computed without it.  A player that has the id of a cached one
    but other arrays (moved, or other pedestrian flags) is computed anew."""
    pool = _bundle_game(seed, 5, 10.0).agents
    moved = dataclasses.replace(pool[1], trajectories=tuple(
        t + np.array([0, 0.25, 0, 0, 0]) for t in pool[1].trajectories))
    flagged = dataclasses.replace(pool[2], ped_conflict=tuple(
        ~f for f in pool[2].ped_conflict))
    cache = UtilityCache(*capacity)
    for k, order in enumerate(orders + [[1, 0, 2], [0, 1, 2]]):
        players = [pool[a] for a in order[:2 + k % 4]]
        if k == len(orders):
            players = [moved if p is pool[1] else flagged if p is pool[2] else p
                       for p in players]
        kinds = list(CollisionType)
        collision = {(i, j): kinds[(i + j + k) % 3] for i in range(len(players))
                     for j in range(i + 1, len(players))}
        spec = GameSpec(tuple(players), collision, "S(1+G)")
        cached = GameUtilities.from_spec(spec, cache=cache)
        _assert_same_utilities(cached, GameUtilities.from_spec(spec))
        assert not any(a.flags.writeable for a in (*cached.exc, *cached.inh.values()))


def test_a_pickled_cache_arrives_empty():
    """A worker process gets the cache's capacities, not its entries."""
    cache = UtilityCache(5, 7)
    GameUtilities.from_spec(_bundle_game(0, 3, 5.0), cache=cache)
    copy = pickle.loads(pickle.dumps(cache))
    assert copy.capacity == (5, 7) and not copy._agents and not copy._pairs
    assert len(cache._agents) == 3 and len(cache._pairs) == 3
