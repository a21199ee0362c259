"""Kruskal-Wallis and Dunn's pairwise test (RQ3: "Dunn's pairwise comparison test after
Kruskal-Wallis test indicated significant within group difference").

Dunn (1964): rank all observations together (average ranks for ties); for groups a, b with
mean ranks R_a, R_b and sizes n_a, n_b out of N,

    z = (R_a - R_b) / sqrt((N (N + 1) / 12 - sum(t^3 - t) / (12 (N - 1))) (1/n_a + 1/n_b))

where t runs over the sizes of the tie groups; p = 2 (1 - Phi(|z|)), adjusted over all pairs by
Holm's step-down or Bonferroni.  With the same tie correction, for two groups z^2 equals the
Kruskal-Wallis H (a property the tests check against ``scipy.stats.kruskal``).
"""
from __future__ import annotations

import itertools
import math
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import stats

from .config import EstimationError


def row_groups(values: pd.Series) -> tuple[pd.Index, list[np.ndarray]]:
    """(distinct values in first-seen order, positions of each one's rows in table order):
    what ``frame[frame[col] == v]`` selects for every v, by one stable sort instead of one
    comparison of the whole column per value (tens of models over a million rows)."""
    codes, names = pd.factorize(values)
    order = np.argsort(codes, kind="stable")
    bounds = np.searchsorted(codes[order], np.arange(len(names) + 1))
    return names, [order[bounds[k]:bounds[k + 1]] for k in range(len(names))]


def kruskal(groups: Mapping[str, Sequence[float]]) -> tuple[float, float]:
    """(H, p) of the Kruskal-Wallis test; NaN when it is undefined (fewer than two groups
    with data, or all values equal)."""
    data = [np.asarray(v, float) for v in groups.values() if len(v)]
    if len(data) < 2:
        return math.nan, math.nan
    pooled = np.concatenate(data)
    if np.all(pooled == pooled[0]):
        return math.nan, math.nan
    res = stats.kruskal(*data)
    return float(res.statistic), float(res.pvalue)


def adjust(p: Sequence[float], method: str = "holm") -> np.ndarray:
    """Family-wise adjusted p-values (``holm`` step-down or ``bonferroni``); NaNs kept."""
    p = np.asarray(p, dtype=float)
    out = np.full_like(p, math.nan)
    ok = ~np.isnan(p)
    m = int(ok.sum())
    if m == 0:
        return out
    if method == "bonferroni":
        out[ok] = np.minimum(p[ok] * m, 1.0)
        return out
    if method != "holm":
        raise EstimationError(f"unknown p-value adjustment {method!r}")
    idx = np.flatnonzero(ok)
    order = idx[np.argsort(p[idx], kind="stable")]
    running = 0.0
    for k, j in enumerate(order):
        running = max(running, min((m - k) * p[j], 1.0))
        out[j] = running
    return out


def dunn(groups: Mapping[str, Sequence[float]], method: str = "holm") -> pd.DataFrame:
    """Dunn's pairwise test for every pair of groups (in the mapping's order).

    Returns columns a, b, mean_rank_a, mean_rank_b, z, p, p_adj.  Pairs with an empty group, or
    data without variation, get NaN.
    """
    names = list(groups)
    data = {k: np.asarray(groups[k], float) for k in names}
    pooled = np.concatenate([data[k] for k in names]) if names else np.empty(0)
    n = pooled.size
    ranks = stats.rankdata(pooled) if n else pooled
    _, tie_sizes = np.unique(pooled, return_counts=True)
    tie_term = float(np.sum(tie_sizes.astype(float) ** 3 - tie_sizes)) / (12.0 * (n - 1)) \
        if n > 1 else 0.0
    base = n * (n + 1) / 12.0 - tie_term
    mean_rank, start = {}, 0
    for k in names:
        size = data[k].size
        mean_rank[k] = float(np.mean(ranks[start:start + size])) if size else math.nan
        start += size
    rows = []
    for a, b in itertools.combinations(names, 2):
        na, nb = data[a].size, data[b].size
        if na == 0 or nb == 0 or base <= 0:
            z = p = math.nan
        else:
            z = (mean_rank[a] - mean_rank[b]) / math.sqrt(base * (1.0 / na + 1.0 / nb))
            p = float(2.0 * stats.norm.sf(abs(z)))
        rows.append((a, b, mean_rank[a], mean_rank[b], z, p))
    frame = pd.DataFrame(rows, columns=["a", "b", "mean_rank_a", "mean_rank_b", "z", "p"])
    frame["p_adj"] = adjust(frame["p"].to_numpy(), method)
    return frame
