"""Trajectory errors (beyond the paper): ADE and FDE of the chosen trajectories (DESIGN.md 10).

For every scored (game, agent) row of the errors table whose observed 5 s track is known
(``GameRecord.observed_trajectories``, the real track resampled to the game's states, DESIGN.md
9) and for every predictor:
* a model -- the level-2 action it chooses for the agent: ``ModelSolution.chosen(i)``, the
  (manoeuvre, trajectory sample) of its first solution profile, taken from the game of the
  model's own sampling scheme (NaN when the model has no solution);
* ``constant-velocity`` -- the observed state at t0 extrapolated along its heading at its
  speed: x(t) = x0 + v0 cos(yaw0) t, y(t) = y0 + v0 sin(yaw0) t;
* ``nearest-prototype`` -- the lower bound: over every trajectory the agent has in any sampling
  scheme of the game, the smallest value of *each* error separately (so each column bounds
  every model's value of that column from below, row by row).

With d(t) the Euclidean distance between predicted and observed positions at the game's states
(both on the same time grid, t = 0, dt, ..., horizon), ``ade_Ts`` is the mean of d(t) over
0 < t <= T and ``fde_Ts`` is d(T), for T = 3 s and 5 s (``HORIZONS``) [m].

``trajectory_summary`` gives, per predictor, ``n`` rows with a value, ``missing`` rows without
(no model solution), the means and the medians (``<column>_median``); ``metamodel_summary`` the
same with every model's rows pooled into its metamodel (Ql0, Ql1, QlkR, PNE-QE).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pandas as pd

from ..spec import T, V, X, Y, YAW
from .config import EstimationError
from .stats import row_groups
from ..models import BY_NAME

CONSTANT_VELOCITY = "constant-velocity"
NEAREST_PROTOTYPE = "nearest-prototype"
TRAJECTORY_BASELINES = (CONSTANT_VELOCITY, NEAREST_PROTOTYPE)
#: Horizons [s] of the ADE / FDE columns.
HORIZONS = (3.0, 5.0)
METRICS = tuple(f"{m}_{h:g}s" for h in HORIZONS for m in ("ade", "fde"))
#: Columns of the per-row table ``ErrorTable.trajectories``.
TRAJECTORY_COLUMNS = ("game_id", "time", "agent", "agent_id", "predictor", "kind") + METRICS
#: Columns of ``trajectory_errors.csv`` (``trajectory_summary``).
SUMMARY_COLUMNS = ("predictor", "kind", "n", "missing") + METRICS + tuple(
    f"{m}_median" for m in METRICS)
_TOL = 1e-9


def displacement_errors(predicted: np.ndarray, observed: np.ndarray) -> tuple[float, ...]:
    """(ade_3s, fde_3s, ade_5s, fde_5s) of one predicted trajectory against the observed one.

    Both are (n_steps, 5) arrays on the same time grid (columns ``spec.STATE_FIELDS``); the
    observed time column decides which states lie within each horizon.
    """
    return tuple(float(v) for v in batch_errors(np.asarray(predicted, float)[None], observed)[0])


def batch_errors(predicted: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """``displacement_errors`` of every trajectory of ``predicted`` (n, n_steps, 5): (n, 4)."""
    observed = np.asarray(observed, float)
    if predicted.shape[1:] != observed.shape:
        raise EstimationError(f"trajectory shapes differ: predicted {predicted.shape[1:]}, "
                              f"observed {observed.shape}")
    t = observed[:, T]
    d = np.hypot(predicted[:, :, X] - observed[:, X], predicted[:, :, Y] - observed[:, Y])
    out = []
    for horizon in HORIZONS:
        inside = np.flatnonzero((t > _TOL) & (t <= horizon + _TOL))
        if not len(inside) or t[inside[-1]] < horizon - _TOL:
            raise EstimationError(f"observed trajectory ends at t = {t[-1]:.2f} s, before the "
                                  f"{horizon:g} s horizon")
        out += [d[:, inside].mean(axis=1), d[:, inside[-1]]]
    return np.column_stack(out)


def constant_velocity(observed: np.ndarray) -> np.ndarray:
    """The constant-velocity trajectory from the observed state at t0 (same time grid)."""
    observed = np.asarray(observed, float)
    t = observed[:, T] - observed[0, T]
    x0, y0, yaw0, v0 = observed[0, X], observed[0, Y], observed[0, YAW], observed[0, V]
    out = np.empty_like(observed)
    out[:, T] = observed[:, T]
    out[:, X] = x0 + v0 * math.cos(yaw0) * t
    out[:, Y] = y0 + v0 * math.sin(yaw0) * t
    out[:, YAW] = yaw0
    out[:, V] = v0
    return out


def nearest_errors(candidates: Sequence[np.ndarray], observed: np.ndarray) -> tuple[float, ...]:
    """Per error column, its minimum over ``candidates`` (each (n_traj, n_steps, 5))."""
    blocks = [np.asarray(b, float) for b in candidates if len(b)]
    if not blocks:
        raise EstimationError("nearest-prototype: the agent has no trajectory")
    values = batch_errors(np.concatenate(blocks), observed)
    return tuple(float(v) for v in values.min(axis=0))


def _chosen(solution, i: int):
    """(manoeuvre, sample) of agent i: ``ModelSolution.chosen(i)`` or a ``Decision.chosen[i]``."""
    chosen = solution.chosen
    return chosen(i) if callable(chosen) else chosen[i]


def trajectory_rows(record, i: int) -> list[tuple]:
    """The ``TRAJECTORY_COLUMNS`` rows of agent i of a solved game (none without its track).

    ``record`` is a :class:`hiergame_planner.estimation.errors.GameRecord`; not imported here,
    since ``errors`` imports this module (its rows are built from these).
    """
    if not record.observed_trajectories or record.observed_trajectories[i] is None:
        return []
    observed = record.observed_trajectories[i]
    head = (record.game_id, float(record.time), i, record.agent_ids[i])
    rows = []
    done: dict[tuple, tuple[float, ...]] = {}  # (scheme, manoeuvre, sample) -> its errors
    for name, sol in record.solutions.items():
        chosen = _chosen(sol, i)
        if chosen is None:
            values = (math.nan,) * len(METRICS)
        else:  # models that choose the same trajectory share its errors (computed once)
            key = (sol.model.sampling,) + tuple(chosen)
            if key not in done:
                spec = record.specs[key[0]] if key[0] in record.specs else record.s1_spec
                m, k = chosen
                done[key] = displacement_errors(spec.agents[i].trajectories[m][k], observed)
            values = done[key]
        rows.append(head + (name, "model") + values)
    rows.append(head + (CONSTANT_VELOCITY, "baseline") +
                displacement_errors(constant_velocity(observed), observed))
    pool = [t for spec in record.specs.values() for t in spec.agents[i].trajectories]
    rows.append(head + (NEAREST_PROTOTYPE, "baseline") + nearest_errors(pool, observed))
    return rows


def trajectory_summary(rows: pd.DataFrame) -> pd.DataFrame:
    """Per predictor (first-seen order): n, missing, mean and median of every metric."""
    out = []
    names, positions = row_groups(rows["predictor"])
    for name, at in zip(names, positions):
        mine = rows.iloc[at]
        valid = mine.dropna(subset=list(METRICS))
        row = {"predictor": name, "kind": mine["kind"].iloc[0], "n": len(valid),
               "missing": len(mine) - len(valid)}
        for m in METRICS:
            row[m] = float(valid[m].mean()) if len(valid) else math.nan
        for m in METRICS:
            row[f"{m}_median"] = float(valid[m].median()) if len(valid) else math.nan
        out.append(row)
    return pd.DataFrame(out, columns=list(SUMMARY_COLUMNS))


def metamodel_summary(rows: pd.DataFrame) -> pd.DataFrame:
    """``trajectory_summary`` with the models' rows pooled per metamodel (baselines kept)."""

    predictor, names = pd.factorize(rows["predictor"])
    kind, kinds = pd.factorize(rows["kind"])
    pairs, pair_of = np.unique(predictor.astype(np.int64) * max(len(kinds), 1) + kind,
                               return_inverse=True)  # each distinct (predictor, kind) once
    pooled = np.empty(len(pairs), dtype=object)
    pooled[:] = [BY_NAME[p].metamodel if k == "model" and p in BY_NAME else p
                 for p, k in zip(names[pairs // max(len(kinds), 1)],
                                 kinds[pairs % max(len(kinds), 1)])]
    return trajectory_summary(rows.assign(predictor=pooled[pair_of.reshape(-1)].tolist()))
