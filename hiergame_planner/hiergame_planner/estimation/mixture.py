"""The Ql1 mixture weight alpha (paper eq. ``eqn:ql1_g1`` and "Estimation of game parameters").

Under Ql1 the observed manoeuvre is explained by level-0 with probability alpha and by
level-1 with probability 1 - alpha; on the paper's continuous scale the likelihood of game i
is alpha f0_i + (1 - alpha) f1_i with f_k = lambda_k e^{-lambda_k eps_k}, where eps_0 is the
level-0 error and eps_1 the level-1 error of that game, and lambda_0, lambda_1 come from their
own GLMs.  "Once we estimate the individual precision parameters ... we estimate alpha by
maximizing the likelihood": the log-likelihood is concave in alpha, so a bounded 1-D search
on (0, 1) plus the two end points finds its maximum.

``fit_ql1`` also offers the joint maximum likelihood by EM (``ql1_method="em"``): E-step
responsibilities r_i = alpha f0_i / (alpha f0_i + (1 - alpha) f1_i), M-step alpha = mean r and
the two GLMs refitted with frequency weights r and 1 - r; it starts from the paper's estimate
and never lowers the likelihood.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.special import logsumexp

from .config import EstimationConfig
from .precision import PrecisionFit, PreparedErrors, exp_loglik, fit_precision


def mixture_loglik(alpha: float, logf0: np.ndarray, logf1: np.ndarray) -> float:
    """sum_i log(alpha f0_i + (1 - alpha) f1_i), computed stably from log densities."""
    with np.errstate(divide="ignore"):
        la, lb = math.log(alpha) if alpha > 0 else -math.inf, \
            math.log1p(-alpha) if alpha < 1 else -math.inf
    return float(np.sum(np.logaddexp(la + logf0, lb + logf1)))


def fit_alpha(logf0: np.ndarray, logf1: np.ndarray, tol: float = 1e-8) -> tuple[float, float]:
    """(alpha-hat, log-likelihood): maximum likelihood of the mixture weight on [0, 1]."""
    logf0, logf1 = np.asarray(logf0, float), np.asarray(logf1, float)
    if logf0.size == 0:
        return math.nan, math.nan
    res = minimize_scalar(lambda a: -mixture_loglik(a, logf0, logf1), bounds=(0.0, 1.0),
                          method="bounded", options={"xatol": tol})
    candidates = [(mixture_loglik(a, logf0, logf1), a) for a in (0.0, 1.0, float(res.x))]
    best = max(candidates, key=lambda c: (c[0], -abs(c[1] - 0.5)))
    return best[1], best[0]


def responsibilities(alpha: float, logf0: np.ndarray, logf1: np.ndarray) -> np.ndarray:
    """P(level-0 | eps) per game: the E-step of the EM."""
    with np.errstate(divide="ignore"):
        a = np.log(alpha) + logf0
        b = np.log1p(-alpha) + logf1
    return np.exp(a - logsumexp(np.stack([a, b]), axis=0))


@dataclass(frozen=True)
class Ql1Fit:
    """lambda_0 and lambda_1 GLMs and alpha for one Ql1 model (``rank`` counts all three)."""

    level0: PrecisionFit
    level1: PrecisionFit
    alpha: float
    loglik: float
    iterations: int
    method: str

    @property
    def ok(self) -> bool:
        return self.level0.ok and self.level1.ok and not math.isnan(self.alpha)

    @property
    def rank(self) -> int:
        return self.level0.rank + self.level1.rank + 1

    @property
    def aic(self) -> float:
        return -2.0 * self.loglik + 2.0 * self.rank if self.ok else math.nan

    def predict_loglik(self, lam0: np.ndarray, eps0: np.ndarray, lam1: np.ndarray,
                       eps1: np.ndarray) -> np.ndarray:
        """Per-game log(alpha f0 + (1 - alpha) f1) with given lambdas (held-out scoring)."""
        with np.errstate(divide="ignore"):
            la, lb = np.log(self.alpha), np.log1p(-self.alpha)
        return np.logaddexp(la + exp_loglik(lam0, eps0), lb + exp_loglik(lam1, eps1))


def paired_positions(prep0: PreparedErrors, prep1: PreparedErrors
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Positions into prep0 and prep1 of the rows usable in both columns (prep1's order)."""
    where0 = prep0.index.get_indexer(prep1.index)
    both = where0 >= 0
    return where0[both], np.flatnonzero(both)


def fit_ql1(prep0: PreparedErrors, prep1: PreparedErrors, cfg: EstimationConfig,
            pairing: tuple[np.ndarray, np.ndarray] | None = None,
            subset: np.ndarray | None = None, start: "Ql1Fit | None" = None,
            solver: str = "statsmodels", intercept_only: bool = False) -> Ql1Fit:
    """Fit lambda_0, lambda_1 and alpha on the rows usable in both columns.

    ``pairing`` is ``paired_positions(prep0, prep1)`` (computed if not given) and ``subset``
    selects pairs (indices into it; all by default), e.g. a training set; ``start`` an earlier
    fit whose GLM estimates start the iterations; ``solver`` the GLM solver.
    ``intercept_only`` fits one rate per level (lambda_0, lambda_1 constant over the rows) in
    place of the factor GLMs: the mixture behind Ql1's headline lambda (``evaluation``).
    """
    p0, p1 = pairing if pairing is not None else paired_positions(prep0, prep1)
    if subset is not None:
        p0, p1 = p0[subset], p1[subset]
    fit0 = fit_precision(prep0, p0, cfg=cfg, start=start.level0 if start else None,
                         solver=solver, intercept_only=intercept_only)
    fit1 = fit_precision(prep1, p1, cfg=cfg, start=start.level1 if start else None,
                         solver=solver, intercept_only=intercept_only)
    if not (fit0.ok and fit1.ok):
        return Ql1Fit(fit0, fit1, math.nan, math.nan, 0, cfg.ql1_method)
    logf0, logf1 = exp_loglik(fit0.lam, fit0.y), exp_loglik(fit1.lam, fit1.y)
    alpha, loglik = fit_alpha(logf0, logf1, cfg.alpha_tolerance)
    iterations = 0
    if cfg.ql1_method == "em":
        while iterations < cfg.em_max_iter:
            iterations += 1
            r = responsibilities(alpha, logf0, logf1)
            new0 = fit_precision(prep0, p0, weights=r, cfg=cfg, start=fit0, solver=solver,
                                 intercept_only=intercept_only)
            new1 = fit_precision(prep1, p1, weights=1.0 - r, cfg=cfg, start=fit1,
                                 solver=solver, intercept_only=intercept_only)
            if not (new0.ok and new1.ok):
                break
            new_alpha = float(np.mean(r))
            n0, n1 = exp_loglik(new0.lam, new0.y), exp_loglik(new1.lam, new1.y)
            new_ll = mixture_loglik(new_alpha, n0, n1)
            if new_ll < loglik - 1e-9 * abs(loglik):
                break
            improved = new_ll - loglik
            fit0, fit1, alpha, loglik, logf0, logf1 = new0, new1, new_alpha, new_ll, n0, n1
            if improved < cfg.em_tolerance:
                break
    return Ql1Fit(fit0, fit1, alpha, loglik, iterations, cfg.ql1_method)
