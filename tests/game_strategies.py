"""Hypothesis strategies for random hierarchical games (shared by the property tests)."""
from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from hiergame_planner.utilities import GameUtilities

#: Upper bound on prod_i (total samples of agent i): keeps brute-force enumeration fast.
MAX_JOINT = 3000


@st.composite
def game_utilities(draw, min_agents=2, max_agents=5, max_manoeuvres=4, max_samples=9,
                   discrete=None):
    """A random ``GameUtilities``: 2-5 agents, 1-4 manoeuvres, 1-9 samples per manoeuvre.

    With ``discrete`` (drawn when None) utility terms come from a coarse grid, which makes
    exact ties frequent so tie handling is exercised as well.
    """
    n = draw(st.integers(min_agents, max_agents))
    shapes, budget = [], MAX_JOINT
    for i in range(n):
        m = draw(st.integers(1, max_manoeuvres))
        cap = max(1, int((budget // max(1, 2 ** (n - i - 1))) // m))
        counts = [draw(st.integers(1, max(1, min(max_samples, cap)))) for _ in range(m)]
        shapes.append(counts)
        budget = max(1, budget // sum(counts))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    coarse = draw(st.booleans()) if discrete is None else discrete
    rng = np.random.default_rng(seed)
    k = max(max(c) for c in shapes)

    def terms(size, low, high):
        x = rng.uniform(low, high, size)
        return np.round(x * 4) / 4 if coarse else x

    valid = [np.arange(k)[None, :] < np.array(c)[:, None] for c in shapes]
    exc = [np.where(v, terms(v.shape, 0, 1), np.nan) for v in valid]
    ped = [np.where(v, rng.choice([-1.0, 1.0], v.shape, p=[0.2, 0.8]), np.nan) for v in valid]
    inh = {}
    for i in range(n):
        for j in range(i + 1, n):
            block = terms((len(shapes[i]), k, len(shapes[j]), k), -1, 1)
            mask = valid[i][:, :, None, None] & valid[j][None, None]
            inh[(i, j)] = np.where(mask, block, np.nan)
    return GameUtilities.from_arrays(exc, ped, inh, valid=valid)


def permute(util: GameUtilities, perm: list[int]) -> GameUtilities:
    """The same game with agents reordered: new agent a is old agent perm[a]."""
    inh = {(a, b): util.inh[(perm[a], perm[b])] for a in range(len(perm))
           for b in range(len(perm)) if a < b}
    return GameUtilities.from_arrays([util.exc[p] for p in perm], [util.ped[p] for p in perm],
                                     inh, util.weights, [util.valid[p] for p in perm])
