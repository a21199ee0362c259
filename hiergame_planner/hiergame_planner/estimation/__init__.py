"""Estimation and evaluation of the 30 behaviour models (paper "Estimation of game parameters"
and "Experiment and evaluation", DESIGN.md 10).  No ROS imports.

- ``config``      :class:`EstimationConfig` (zero policy, splits, seeds, subjects only, ...).
- ``errors``      the errors table (one row per game, agent and model) from solved games,
                  and the rule-based / best-response-to-previous-step baselines.
- ``precision``   lambda: Gamma GLM, inverse link, scale 1, on the five state factors.
- ``mixture``     the Ql1 mixture weight alpha by maximum likelihood.
- ``evaluation``  per-model fits (headline lambda, SE, AIC), held-out log-likelihood over
                  random splits, lambda by factor level.
- ``rq3``         Delta lambda (MX - MM) by Gamma GLM, Kruskal-Wallis and Dunn on the errors.
- ``accuracy``    tie-broken confusion matrices; expected, balanced, set and strict
                  accuracy beside the trivial baselines (majority, always-wait/-proceed).
- ``trajectory_errors``  ADE / FDE of the chosen trajectories, constant-velocity and
                  nearest-prototype baselines (beyond the paper).
- ``stats``       Kruskal-Wallis and Dunn's test with tie correction and Holm/Bonferroni.
- ``pipeline``    dataset -> games -> solutions -> errors table (the builder adapter).
"""
from .accuracy import accuracy_table, confusion
from .config import FACTORS, EstimationConfig, EstimationError
from .errors import (BASELINES, ERROR_COLUMNS, PREVIOUS_BASELINE, RULE_BASELINE, ErrorTable,
                     ErrorTableBuilder, GameRecord, errors_table, read_errors_csv)
from .evaluation import (ModelFit, fit_model, fit_models, heldout, lambda_by_factor,
                         lambda_table, rq3, split_games)
from .mixture import Ql1Fit, fit_alpha, fit_ql1, mixture_loglik
from .precision import (PrecisionFit, PreparedErrors, exp_loglik, fisher_cov, fit_precision,
                        prepare_errors)
from .rq3 import RQ3Result, delta_lambda
from .stats import dunn, kruskal

__all__ = ["FACTORS", "EstimationConfig", "EstimationError", "BASELINES", "ERROR_COLUMNS",
           "PREVIOUS_BASELINE", "RULE_BASELINE", "ErrorTable", "ErrorTableBuilder",
           "GameRecord", "errors_table", "read_errors_csv", "ModelFit", "fit_model",
           "fit_models", "heldout", "lambda_by_factor", "lambda_table", "rq3", "split_games",
           "Ql1Fit", "fit_alpha", "fit_ql1", "mixture_loglik", "PrecisionFit",
           "PreparedErrors", "exp_loglik", "fit_precision", "prepare_errors", "dunn",
           "fisher_cov", "RQ3Result", "delta_lambda",
           "kruskal", "accuracy_table", "confusion"]
