"""RQ3 as the authors analysed it (paper table ``tab:rq3``, DESIGN.md 10).

"How does the choice of the response function in the lower action level game G_2 affect the
higher level solutions in G_1?"  For each G_1 metamodel/response group (``RQ3_GROUPS``:
Ql0:MX, Ql0:MM, Ql1:MX, Ql1:MM, PNE-QE, QlkR) and each sampling (S(1+B), S(1+G), and both
pooled), the errors eps of the group's MX and MM models (G_2 response) are stacked and a Gamma
GLM with inverse link and scale 1 (exponential errors) is fitted:

    eps ~ 1 + MX,   lambda = beta_0 + beta_1 MX

so beta_0 = lambda_MM, beta_0 + beta_1 = lambda_MX and ``delta_lambda`` = beta_1 =
lambda_MX - lambda_MM is in lambda units, like the table's +5.5, +4.5, +4.9, +4.9, +3.9, +6.3.
Its SE is sqrt of the inverse Fisher information at the estimate (``precision.fisher_cov``;
with one binary regressor it equals sqrt(lambda_MX^2 / n_MX + lambda_MM^2 / n_MM)), its
p-value the two-sided Wald test of beta_1 = 0.  The errors enter after the zero policy, as in
every other fit; for Ql1 the level-1 errors (the model's G_1 solution) are used.

Rank tests run on the errors eps as observed (zeros as 0, ties handled by the tie
correction), never on fitted lambda: ``kw_p_errors`` is the Kruskal-Wallis p-value of MX vs MM
errors for a sampling row and, for the ``pooled`` row, the authors' within-group test over the
group's four models (S(1+B):MX, S(1+B):MM, S(1+G):MX, S(1+G):MM), followed by Dunn's pairwise
test of those four (``RQ3Result.dunn``).

Group names in ``rq3.csv`` are ``<G1 group>/<sampling>``, e.g. ``Ql0:MX/S(1+B)``,
``QlkR/pooled``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats as sps

from ..models import BehaviourModel
from . import stats
from .config import EstimationConfig
from .precision import GLM_SOLVERS, _fit_design

#: The G_1 metamodel/response groups of table ``tab:rq3``, in its order.
RQ3_GROUPS = ("Ql0:MX", "Ql0:MM", "Ql1:MX", "Ql1:MM", "PNE-QE", "QlkR")
#: Samplings of the G_2 games, then both pooled.
RQ3_SAMPLINGS = ("S(1+B)", "S(1+G)", "pooled")
#: The columns of ``rq3.csv`` (exactly these).
RQ3_COLUMNS = ("group", "delta_lambda", "se", "p_value", "kw_p_errors")
#: The columns of ``rq3_detail.csv``.
DETAIL_COLUMNS = ("group", "g1_group", "sampling", "lambda_MX", "lambda_MM", "delta_lambda",
                  "se", "z", "p_value", "ci_low", "ci_high", "n_MX", "n_MM", "zeros_MX",
                  "zeros_MM", "kw_H", "kw_p_errors", "kw_scope", "dunn_z", "dunn_p_adj",
                  "solver")
DUNN_COLUMNS = ("group", "a", "b", "mean_rank_a", "mean_rank_b", "z", "p", "p_adj")


@dataclass(frozen=True)
class Sample:
    """One model's errors for RQ3: ``fit`` after the zero policy, ``raw`` as observed."""

    fit: np.ndarray
    raw: np.ndarray

    @property
    def zeros(self) -> int:
        return int(np.sum(self.raw == 0.0))


@dataclass(frozen=True)
class DeltaLambda:
    """The Gamma GLM eps ~ 1 + MX of one comparison (module docstring)."""

    lambda_mx: float
    lambda_mm: float
    delta: float
    se: float
    solver: str

    @property
    def z(self) -> float:
        return self.delta / self.se if self.se > 0 else math.nan

    @property
    def p_value(self) -> float:
        """Two-sided Wald p-value of delta = 0."""
        return float(2.0 * sps.norm.sf(abs(self.z))) if np.isfinite(self.z) else math.nan

    def conf_int(self, level: float = 0.95) -> tuple[float, float]:
        """Wald confidence interval of delta."""
        q = float(sps.norm.ppf(0.5 + level / 2.0))
        return self.delta - q * self.se, self.delta + q * self.se


@dataclass(frozen=True)
class RQ3Result:
    """``table`` = ``rq3.csv`` (``RQ3_COLUMNS``), ``detail`` = ``rq3_detail.csv``, ``dunn`` =
    ``rq3_dunn.csv`` (every pair of each group's models, on the errors)."""

    table: pd.DataFrame
    detail: pd.DataFrame
    dunn: pd.DataFrame


def rq3_group(model: BehaviourModel) -> str | None:
    """The ``tab:rq3`` group of a model with a G_2 response (None for S(1) models)."""
    if model.g2 is None:
        return None
    return f"{model.metamodel}:{model.g1}" if model.metamodel in ("Ql0", "Ql1") \
        else model.metamodel


def delta_lambda(mx: np.ndarray, mm: np.ndarray, cfg: EstimationConfig = EstimationConfig()
                 ) -> DeltaLambda:
    """Fit eps ~ 1 + MX (Gamma, inverse link, scale 1) on the stacked MX and MM errors."""
    mx, mm = np.asarray(mx, dtype=float), np.asarray(mm, dtype=float)
    y = np.concatenate([mx, mm])
    # the design rows (1, 1) of MX and (1, 0) of MM as cells, in np.unique's order
    cells = np.array([[1.0, 0.0], [1.0, 1.0]])
    of_row = np.r_[np.ones(len(mx), dtype=np.intp), np.zeros(len(mm), dtype=np.intp)]
    fitted = _fit_design(y, np.ones(len(y)), cells, of_row, cfg, None, GLM_SOLVERS[0])
    if isinstance(fitted, str):
        return DeltaLambda(math.nan, math.nan, math.nan, math.nan, f"failed: {fitted}")
    params, cov, _, solver, _ = fitted
    return DeltaLambda(float(params[0] + params[1]), float(params[0]), float(params[1]),
                       float(math.sqrt(max(cov[1, 1], 0.0))), solver)


def collect(fits) -> dict[str, dict[str, Sample]]:
    """{G1 group: {"<sampling>:<G2>": Sample}} from ``evaluation.ModelFit``s (level-1 errors
    for Ql1: ``ModelFit.prep`` is the model's G_1 error column)."""
    groups: dict[str, dict[str, Sample]] = {}
    for mf in fits.values():
        group = rq3_group(mf.model)
        if group is not None and len(mf.prep.y):
            groups.setdefault(group, {})[f"{mf.model.sampling}:{mf.model.g2}"] = Sample(
                mf.prep.y, mf.prep.raw)
    return groups


def rq3(fits, cfg: EstimationConfig = EstimationConfig()) -> RQ3Result:
    """RQ3 of the fitted models (module docstring); groups without both responses skipped."""
    groups = collect(fits)
    rows, pairs = [], []
    order = [g for g in RQ3_GROUPS if g in groups] + sorted(set(groups) - set(RQ3_GROUPS))
    for group in order:
        samples = groups[group]
        raw = {k: s.raw for k, s in samples.items()}
        dunn = stats.dunn(raw, cfg.dunn_adjust) if len(raw) >= 2 else None
        if dunn is not None:
            pairs.append(dunn.assign(group=group))
        for sampling in RQ3_SAMPLINGS:
            row = _comparison(group, sampling, samples, dunn, cfg)
            if row is not None:
                rows.append(row)
    detail = pd.DataFrame(rows, columns=list(DETAIL_COLUMNS))
    dunn = pd.concat(pairs, ignore_index=True)[list(DUNN_COLUMNS)] if pairs \
        else pd.DataFrame(columns=list(DUNN_COLUMNS))
    return RQ3Result(detail[list(RQ3_COLUMNS)].copy(), detail, dunn)


def _side(samples: dict[str, Sample], sampling: str, g2: str) -> Sample | None:
    """The MX or MM sample of one sampling, or both samplings concatenated (pooled)."""
    keys = [k for k in samples if k.endswith(f":{g2}")] if sampling == "pooled" \
        else [f"{sampling}:{g2}"] if f"{sampling}:{g2}" in samples else []
    if not keys:
        return None
    return Sample(np.concatenate([samples[k].fit for k in keys]),
                  np.concatenate([samples[k].raw for k in keys]))


def _comparison(group: str, sampling: str, samples: dict[str, Sample],
                dunn: pd.DataFrame | None, cfg: EstimationConfig) -> dict | None:
    """One row of ``rq3_detail.csv`` (None when a side has no errors)."""
    mx, mm = _side(samples, sampling, "MX"), _side(samples, sampling, "MM")
    if mx is None or mm is None or not (len(mx.fit) and len(mm.fit)):
        return None
    est = delta_lambda(mx.fit, mm.fit, cfg)
    if sampling == "pooled":
        scope = " ".join(sorted(samples))
        h, p = stats.kruskal({k: s.raw for k, s in samples.items()})
        dz, dp = math.nan, math.nan
    else:
        scope = f"{sampling}:MX {sampling}:MM"
        h, p = stats.kruskal({"MX": mx.raw, "MM": mm.raw})
        dz, dp = _dunn_pair(dunn, f"{sampling}:MX", f"{sampling}:MM")
    low, high = est.conf_int(1.0 - cfg.alpha_level)
    return {"group": f"{group}/{sampling}", "g1_group": group, "sampling": sampling,
            "lambda_MX": est.lambda_mx, "lambda_MM": est.lambda_mm,
            "delta_lambda": est.delta, "se": est.se, "z": est.z, "p_value": est.p_value,
            "ci_low": low, "ci_high": high, "n_MX": len(mx.fit), "n_MM": len(mm.fit),
            "zeros_MX": mx.zeros, "zeros_MM": mm.zeros, "kw_H": h, "kw_p_errors": p,
            "kw_scope": scope, "dunn_z": dz, "dunn_p_adj": dp, "solver": est.solver}


def _dunn_pair(dunn: pd.DataFrame | None, mx: str, mm: str) -> tuple[float, float]:
    """Dunn's z (> 0: the MX errors rank higher, i.e. are larger, than the MM errors) and the
    adjusted p of the MX-vs-MM pair."""
    if dunn is None:
        return math.nan, math.nan
    pair = dunn[((dunn["a"] == mx) & (dunn["b"] == mm)) | ((dunn["a"] == mm) & (dunn["b"] == mx))]
    if pair.empty:
        return math.nan, math.nan
    sign = 1.0 if pair["a"].iloc[0] == mx else -1.0
    return sign * float(pair["z"].iloc[0]), float(pair["p_adj"].iloc[0])
