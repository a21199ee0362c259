"""Pure-strategy accuracy: confusion matrices of predicted against observed manoeuvres.

Paper, RQ1 (figure ``fig:ch-oneshot-l1_accu``): the G_1 pure-strategy solutions of the five
S(1) models, the rule-based model and the "best response to observed action" baseline, each
compared with the observed manoeuvre.  Labels are manoeuvre kinds (``by="kind"``, the
default) or kind and mode (``by="manoeuvre"``).

With several solutions a prediction is *correct* when the observed label is among the solution
set's labels; the confusion matrix then puts the row on the diagonal, otherwise in the column
of the first solution.  ``strict_accuracy`` counts only the first solution.  A model without a
solution predicts ``(none)`` (wrong); baseline rows with a ``status`` (no prediction possible,
e.g. no previous observation) are left out of that predictor and counted as ``missing``.
``accuracy`` is the fraction of correct rows; ``balanced_accuracy`` the mean over observed
labels of the per-label accuracy (the diagonal of the row-normalised matrix).
"""
from __future__ import annotations

import pandas as pd

from ..spec import Manoeuvre, ManoeuvreKind, Mode
from .config import EstimationError

NONE_LABEL = "(none)"
GRANULARITIES = ("kind", "manoeuvre")


def label(text: str, by: str = "kind") -> str:
    """The confusion-matrix label of a manoeuvre string ("" -> ``(none)``)."""
    if not text:
        return NONE_LABEL
    if by == "manoeuvre":
        return text
    if by != "kind":
        raise EstimationError(f"confusion granularity must be one of {GRANULARITIES}, got {by!r}")
    return Manoeuvre.parse(text).kind.value


def _order(by: str) -> list[str]:
    if by == "kind":
        return [k.value for k in ManoeuvreKind]
    return [str(Manoeuvre(k, m)) for k in ManoeuvreKind for m in (Mode.NORMAL, Mode.AGGRESSIVE)]


def scored(predictions: pd.DataFrame, by: str = "kind") -> pd.DataFrame:
    """Usable prediction rows with ``obs``, ``pred`` (matrix column), ``correct``, ``strict``."""
    rows = predictions[predictions["status"] == ""]
    obs = rows["observed"].map(lambda s: label(s, by))
    sets = rows["solution_set"].map(lambda s: {label(x, by) for x in s.split("|")} if s else set())
    correct = [o in s for o, s in zip(obs, sets)]
    first = rows["predicted"].map(lambda s: label(s, by))
    return pd.DataFrame({"predictor": rows["predictor"].to_numpy(), "obs": obs.to_numpy(),
                         "pred": [o if c else f for o, c, f in zip(obs, correct, first)],
                         "correct": correct, "strict": (first == obs).to_numpy()})


def labels_of(scores: pd.DataFrame, by: str = "kind") -> list[str]:
    """Labels present in ``scores`` (observed or predicted), in manoeuvre-table order."""
    present = set(scores["obs"]) | set(scores["pred"])
    known = [x for x in _order(by) if x in present]
    return known + sorted(present - set(known) - {NONE_LABEL}) + (
        [NONE_LABEL] if NONE_LABEL in present else [])


def confusion(predictions: pd.DataFrame, predictor: str, by: str = "kind",
              labels: list[str] | None = None) -> pd.DataFrame:
    """Counts: rows observed label, columns predicted label (``labels`` shared if given)."""
    scores = scored(predictions, by)
    labels = labels if labels is not None else labels_of(scores, by)
    mine = scores[scores["predictor"] == predictor]
    table = pd.crosstab(pd.Categorical(mine["obs"], categories=labels),
                        pd.Categorical(mine["pred"], categories=labels), dropna=False)
    table = table.reindex(index=labels, columns=labels, fill_value=0).astype(int)
    table.index.name, table.columns.name = "observed", "predicted"
    return table


def accuracy_table(predictions: pd.DataFrame, predictors: list[str],
                   by: str = "kind") -> pd.DataFrame:
    """Per predictor: n, correct, accuracy, strict_accuracy, balanced_accuracy, missing."""
    scores = scored(predictions, by)
    out = []
    for name in predictors:
        mine = scores[scores["predictor"] == name]
        missing = int(((predictions["predictor"] == name) & (predictions["status"] != "")).sum())
        n = len(mine)
        per_label = mine.groupby("obs")["correct"].mean()
        out.append({"predictor": name, "n": n, "correct": int(mine["correct"].sum()),
                    "accuracy": float(mine["correct"].mean()) if n else float("nan"),
                    "strict_accuracy": float(mine["strict"].mean()) if n else float("nan"),
                    "balanced_accuracy": float(per_label.mean()) if n else float("nan"),
                    "missing": missing})
    return pd.DataFrame(out)
