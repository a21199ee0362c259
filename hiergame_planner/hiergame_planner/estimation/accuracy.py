"""Pure-strategy accuracy: confusion matrices of predicted against observed manoeuvres.

Paper, RQ1 (figure ``fig:ch-oneshot-l1_accu``): the G_1 pure-strategy solutions of the five
S(1) models, the rule-based model and the "best response to observed action" baseline, each
compared with the observed manoeuvre; DESIGN.md 10.  Labels are manoeuvre kinds (``by="kind"``,
the default) or kind and mode (``by="manoeuvre"``).

A predictor's row (one game and agent) has a *solution set* (multiple solutions are sets).
Ties are broken uniformly over that set, so a row scores

* ``expected`` -- the share of its solutions whose label equals the observed label (the
  accuracy expected when one solution is drawn at random: ties 1/2, 1/3, ...);
* ``in_set``   -- 1 when the observed label is anywhere in the set (*set accuracy*, the old and
  optimistic measure: a predictor that returns every manoeuvre scores 1);
* ``strict``   -- 1 when the first solution's label is the observed one.

Per predictor (``accuracy_table``): ``expected_accuracy`` (mean of ``expected``),
``balanced_accuracy`` (mean over the observed classes of the per-class expected recall, so a
predictor that always names the most frequent class scores 1 / number of classes),
``set_accuracy``, ``strict_accuracy``, ``n`` rows scored and ``missing`` rows without a
prediction.  A model without a solution, and a baseline row with a ``status`` (e.g. no previous
observation), have no prediction: left out of that predictor and counted as ``missing``.

The confusion matrices use the same tie-breaking: each row spreads 1 over its solution set's
labels (a set {wait, proceed, proceed} gives wait 1/3 and proceed 2/3); the diagonal sum over
the total is the expected accuracy.

Trivial baselines (``kind == "baseline"`` beside ``BR-prev``; ``errors.py`` builds the last
two with the agents' available manoeuvres):

* ``majority``       -- *held out*, like the log-likelihood: in each of the evaluation's seeded
  splits of the games (``evaluation.split_games``) the most frequent observed label of the
  *train* games is the prediction for every row of the *test* games; a row's solution set is
  the train majorities of the splits that hold it out (so ``expected`` is the share of those
  splits whose train majority is its label), a row never held out is ``missing``.  Without
  splits (``estimation.splits`` 0, fewer than two games) it is counted *in sample*, on the rows
  it is scored on (optimistic; the report says which).  Ties go to the first label in the
  manoeuvre table's order;
* ``always-wait``    -- uniform over the agent's available waiting kinds (``errors.WAITING``);
* ``always-proceed`` -- uniform over the agent's available proceeding kinds.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..spec import Manoeuvre, ManoeuvreKind, Mode
from .config import EstimationError
from .errors import (BASELINE_COLUMNS, PREVIOUS_BASELINE, PROCEED_BASELINE, RULE_BASELINE,
                     WAIT_BASELINE)

NONE_LABEL = "(none)"
GRANULARITIES = ("kind", "manoeuvre")
MAJORITY_BASELINE = "majority"
#: The trivial baselines, in report order (after the paper's R(X) and BR-prev).
TRIVIAL_BASELINES = (MAJORITY_BASELINE, WAIT_BASELINE, PROCEED_BASELINE)
#: Columns of ``accuracy_table`` (and ``accuracy.csv``).
ACCURACY_COLUMNS = ("predictor", "kind", "n", "expected_accuracy", "balanced_accuracy",
                    "set_accuracy", "strict_accuracy", "missing")
#: Decimals of the tie-broken confusion counts written to CSV (1/3 -> 0.333333).
CONFUSION_DECIMALS = 6


def label(text: str, by: str = "kind") -> str:
    """The confusion-matrix label of a manoeuvre string ("" -> ``(none)``)."""
    if not text:
        return NONE_LABEL
    if by == "manoeuvre":
        return text
    if by != "kind":
        raise EstimationError(f"confusion granularity must be one of {GRANULARITIES}, got {by!r}")
    return Manoeuvre.parse(text).kind.value


def predictor_kind(name: str) -> str:
    """``rule`` for R(X), ``baseline`` for BR-prev and the trivial baselines, else ``model``."""
    if name == RULE_BASELINE:
        return "rule"
    return "baseline" if name in (PREVIOUS_BASELINE,) + TRIVIAL_BASELINES else "model"


def _order(by: str) -> list[str]:
    if by == "kind":
        return [k.value for k in ManoeuvreKind]
    return [str(Manoeuvre(k, m)) for k in ManoeuvreKind for m in (Mode.NORMAL, Mode.AGGRESSIVE)]


def _set_labels(solution_set: str, by: str) -> tuple[str, ...]:
    """The labels of a ``|``-separated solution set, one per solution (with repeats)."""
    return tuple(label(x, by) for x in solution_set.split("|")) if solution_set else ()


def _per_value(values: pd.Series, fn) -> tuple[np.ndarray, np.ndarray]:
    """(codes, ``fn`` of each distinct value): ``fn`` runs once per distinct string, not per
    row (a 40k-game study has ~10^6 prediction rows but a few hundred distinct sets)."""
    codes, uniques = pd.factorize(values, use_na_sentinel=False)
    out = np.empty(len(uniques), dtype=object)
    out[:] = [fn(u) for u in uniques]
    return codes, out


def scored(predictions: pd.DataFrame, by: str = "kind") -> pd.DataFrame:
    """Usable prediction rows: ``predictor``, ``obs``, ``labels`` (one per solution),
    ``expected`` (share of solutions labelled ``obs``), ``in_set`` and ``strict``.  Labels
    and scores are computed once per distinct (observed, solution set) pair."""
    rows = predictions[predictions["status"] == ""]
    obs_code, obs_labels = _per_value(rows["observed"], lambda s: label(s, by))
    set_code, set_labels = _per_value(rows["solution_set"], lambda s: _set_labels(s, by))
    first_code, first_labels = _per_value(rows["predicted"], lambda s: label(s, by))
    pairs, pair_of = np.unique(obs_code.astype(np.int64) * max(len(set_labels), 1) + set_code,
                               return_inverse=True)
    pair_obs = obs_labels[pairs // max(len(set_labels), 1)]
    pair_set = set_labels[pairs % max(len(set_labels), 1)]
    expected = np.array([sum(x == o for x in s) / len(s) if s else 0.0
                         for o, s in zip(pair_obs, pair_set)], dtype=float)
    in_set = np.array([o in s for o, s in zip(pair_obs, pair_set)], dtype=bool)
    obs = obs_labels[obs_code]
    return pd.DataFrame({"predictor": rows["predictor"].to_numpy(), "obs": obs.tolist(),
                         "labels": set_labels[set_code].tolist(),
                         "expected": expected[pair_of.reshape(-1)],
                         "in_set": in_set[pair_of.reshape(-1)],
                         "strict": first_labels[first_code] == obs})


def labels_of(scores: pd.DataFrame, by: str = "kind") -> list[str]:
    """Labels present in ``scores`` (observed or predicted), in manoeuvre-table order."""
    sets = pd.unique(scores["labels"])
    present = set(scores["obs"]) | {x for s in sets for x in s}
    if any(not s for s in sets):
        present.add(NONE_LABEL)
    known = [x for x in _order(by) if x in present]
    return known + sorted(present - set(known) - {NONE_LABEL}) + (
        [NONE_LABEL] if NONE_LABEL in present else [])


def _majority_label(observed: list[str], by: str) -> str:
    """The most frequent label (ties: manoeuvre-table order first)."""
    counts = pd.Series(observed).value_counts()
    order = {x: k for k, x in enumerate(_order(by))}
    return min(counts[counts == counts.max()].index, key=lambda x: (order.get(x, len(order)), x))


def with_majority(predictions: pd.DataFrame, by: str = "kind",
                  tests: list | None = None) -> pd.DataFrame:
    """``predictions`` plus the ``majority`` rows, one per scored (game, agent) (module
    docstring): held out over the test sets ``tests`` (arrays of game ids, one per split, e.g.
    ``evaluation.split_games``), in sample when ``tests`` is None or empty."""
    usable = predictions[predictions["status"] == ""]
    cases = usable.drop_duplicates(["game_id", "agent"])
    if cases.empty:
        return predictions
    codes, labels = _per_value(cases["observed"], lambda s: label(s, by))
    observed = labels[codes]
    rows = cases[list(BASELINE_COLUMNS)].assign(predictor=MAJORITY_BASELINE)
    if not tests:
        top = _majority_label(list(observed), by)
        rows = rows.assign(predicted=top, solution_set=top, status="")
        return pd.concat([predictions, rows], ignore_index=True)
    lists, which = _held_majorities(cases["game_id"], observed, tests, by)
    predicted = [_majority_label(h, by) if h else "" for h in lists]
    joined = ["|".join(h) for h in lists]
    rows = rows.assign(predicted=[predicted[w] for w in which],
                       solution_set=[joined[w] for w in which],
                       status=["" if lists[w] else "never held out" for w in which])
    return pd.concat([predictions, rows], ignore_index=True)


def _held_majorities(games: pd.Series, observed: np.ndarray, tests: list, by: str
                     ) -> tuple[list[list[str]], np.ndarray]:
    """(distinct lists, list of each case): per case the train majorities of the splits that
    hold its game out, in split order; splits whose test set holds every case are skipped.
    A few dozen distinct lists serve tens of thousands of cases."""
    game_code, universe = pd.factorize(games)
    index = pd.Index(universe)
    tops: list[str] = []
    held = np.zeros((len(games), len(tests)), dtype=np.int32)  # label number + 1, 0: not held
    for k, test in enumerate(tests):
        where = index.get_indexer(np.asarray(test, dtype=object))
        in_test = np.isin(game_code, where[where >= 0])
        if in_test.all():
            continue
        top = _majority_label(list(observed[~in_test]), by)
        if top not in tops:
            tops.append(top)
        held[in_test, k] = tops.index(top) + 1
    # each case's held labels first (split order kept), then the zeros: one row per list
    packed = np.take_along_axis(held, np.argsort(held == 0, axis=1, kind="stable"), axis=1)
    distinct, which = np.unique(packed, axis=0, return_inverse=True)
    return [[tops[c - 1] for c in row if c] for row in distinct], which.reshape(-1)


def confusion(predictions: pd.DataFrame, predictor: str, by: str = "kind",
              labels: list[str] | None = None, scores: pd.DataFrame | None = None
              ) -> pd.DataFrame:
    """Tie-broken counts: rows observed label, columns predicted label (``labels`` shared if
    given); each row of ``predictor`` spreads 1 uniformly over its solution set.  ``scores``
    is ``scored(predictions, by)`` when the caller already has it."""
    scores = scores if scores is not None else scored(predictions, by)
    labels = labels if labels is not None else labels_of(scores, by)
    mine = scores[scores["predictor"] == predictor]
    sets = [s or (NONE_LABEL,) for s in mine["labels"]]
    sizes = np.array([len(s) for s in mine["labels"]], dtype=float)
    repeats = np.array([len(s) for s in sets], dtype=np.intp)
    flat_obs = np.repeat(np.asarray(mine["obs"], dtype=object), repeats)
    flat_sol = np.array([x for s in sets for x in s], dtype=object)
    index = pd.Index(labels)
    o, x = index.get_indexer(flat_obs), index.get_indexer(flat_sol)
    bad = np.flatnonzero((o < 0) | (x < 0))
    if len(bad):
        raise EstimationError(f"confusion of {predictor!r}: label {flat_obs[bad[0]]!r} or "
                              f"{flat_sol[bad[0]]!r} is not among the shared labels {labels}")
    # bincount adds the weights in row order, exactly like a loop of table[o, x] += w
    weight = np.repeat(1.0 / np.maximum(sizes, 1.0), repeats)
    table = np.bincount(o * len(labels) + x, weights=weight,
                        minlength=len(labels) ** 2).reshape(len(labels), len(labels))
    frame = pd.DataFrame(table, index=pd.Index(labels, name="observed"),
                         columns=pd.Index(labels, name="predicted"))
    return frame


def accuracy_table(predictions: pd.DataFrame, predictors: list[str],
                   by: str = "kind", scores: pd.DataFrame | None = None) -> pd.DataFrame:
    """Per predictor the ``ACCURACY_COLUMNS`` (see the module docstring); ``scores`` is
    ``scored(predictions, by)`` when the caller already has it."""
    scores = scores if scores is not None else scored(predictions, by)
    missing = predictions.loc[predictions["status"] != "", "predictor"].value_counts()
    out = []
    for name in predictors:
        mine = scores[scores["predictor"] == name]
        n = len(mine)
        nan = float("nan")
        out.append({"predictor": name, "kind": predictor_kind(name), "n": n,
                    "expected_accuracy": float(mine["expected"].mean()) if n else nan,
                    "balanced_accuracy": float(mine.groupby("obs")["expected"].mean().mean())
                    if n else nan,
                    "set_accuracy": float(mine["in_set"].mean()) if n else nan,
                    "strict_accuracy": float(mine["strict"].mean()) if n else nan,
                    "missing": int(missing.get(name, 0))})
    return pd.DataFrame(out, columns=list(ACCURACY_COLUMNS))
