"""All evaluation results of one errors table, computed in one call (``evaluate_table``)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import pandas as pd

from ..models import S1_MODELS
from .accuracy import (GRANULARITIES, TRIVIAL_BASELINES, accuracy_table, confusion, labels_of,
                       scored, with_majority)
from .config import EstimationConfig, EstimationError
from .errors import BASELINES, ErrorTable
from .trajectory_errors import trajectory_summary
from .evaluation import (Mapper, ModelFit, fit_models, heldout, lambda_by_factor,
                         lambda_table, registry_order, rq3, split_games)


@dataclass(frozen=True)
class EvaluationResult:
    """Everything the report shows (tables as DataFrames, in model-registry order)."""

    table: ErrorTable
    cfg: EstimationConfig
    fits: dict[str, ModelFit]
    lambdas: pd.DataFrame
    by_factor: pd.DataFrame
    heldout: pd.DataFrame
    accuracy: pd.DataFrame
    confusions: dict[str, pd.DataFrame]
    rq3: pd.DataFrame
    rq3_pairs: pd.DataFrame
    confusion_by: str = "kind"
    info: dict = field(default_factory=dict)
    #: ``rq3.csv`` has exactly ``rq3.RQ3_COLUMNS``; this is ``rq3_detail.csv`` (lambda_MX,
    #: lambda_MM, CI, counts, Kruskal-Wallis H, Dunn's MX-vs-MM pair, ...).
    rq3_detail: pd.DataFrame = field(default_factory=pd.DataFrame)
    #: ``trajectory_errors.trajectory_summary`` of ``table.trajectories`` (per predictor)
    trajectory_errors: pd.DataFrame = field(default_factory=pd.DataFrame)

    @property
    def predictors(self) -> list[str]:
        """The confusion-matrix predictors: S(1) models present, then the baselines."""
        return list(self.confusions)


def evaluate_table(table: ErrorTable, cfg: EstimationConfig = EstimationConfig(),
                   confusion_by: str = "kind",
                   progress: Callable[[str, int, int], None] | None = None,
                   mapper: Mapper | None = None) -> EvaluationResult:
    """Fit every model of ``table``, score the held-out splits, tabulate accuracy and RQ3;
    the per-model fits and held-out scores through ``mapper`` (workers or Ray; default this
    process; the result is the same, ``evaluation`` module docstring)."""
    if confusion_by not in GRANULARITIES:
        raise EstimationError(f"confusion granularity must be one of {GRANULARITIES}, "
                              f"got {confusion_by!r}")
    if table.errors.empty:
        raise EstimationError("the errors table is empty: no usable game (counts: "
                              f"{table.counts})")
    names = registry_order(table.models)
    if progress:
        progress("fit", 0, len(names))
    fits = fit_models(table, cfg, names, mapper)
    if progress:
        progress("fit", len(names), len(names))
    held = heldout(table, fits, cfg,
                   None if progress is None else lambda k, n: progress("heldout", k, n),
                   mapper)
    s1 = [m.name for m in S1_MODELS if m.name in fits]
    predictors = s1 + list(BASELINES)
    predictions = with_majority(table.predictions(s1), confusion_by,
                                split_games(table.errors["game_id"], cfg))
    scores = scored(predictions, confusion_by)
    labels = labels_of(scores[scores["predictor"].isin(predictors)], confusion_by)
    confusions = {p: confusion(predictions, p, confusion_by, labels, scores)
                  for p in predictors}
    accuracy = accuracy_table(predictions, predictors + list(TRIVIAL_BASELINES), confusion_by,
                              scores)
    rq = rq3(fits, cfg)
    return EvaluationResult(table, cfg, fits, lambda_table(fits, held, cfg),
                            lambda_by_factor(fits), held, accuracy, confusions, rq.table,
                            rq.dunn, confusion_by, rq3_detail=rq.detail,
                            trajectory_errors=trajectory_summary(table.trajectories))
