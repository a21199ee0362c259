"""The precision parameter lambda: a Gamma(k=1) GLM with inverse link (DESIGN.md 10).

Paper, "Estimation of game parameters": for every behaviour model b the errors eps_{i,b} are
exponential with E[eps] = 1 / lambda_{i,b}(X_i), so ``glm(eps ~ beta X)`` with the Gamma family,
inverse link and scale fixed to 1 is their maximum likelihood fit, and the GLM's prediction is
1 / lambda.  With the inverse link the linear predictor *is* lambda: lambda_i = x_i . beta, so
its standard error is sqrt(x_i Cov(beta) x_i^T) -- the same number as the delta method applied
to the predicted mean's standard error (se_lambda = se_mu / mu^2).

The design is the treatment coding statsmodels' formula API builds for
``error ~ C(SEGMENT) + C(NEXT_CHANGE) + C(SPEED) + C(PEDESTRIAN) + C(RELEV_VEHICLE)`` (levels in
sorted order, the first one present the reference); ``PrecisionFit.formula`` is that formula
(family ``FAMILY_TEXT``, ``fit(scale=1.0)``) and the tests check that both agree to 1e-9.  It
is built here with numpy, and the GLM is fitted on the *cells* of the design (the distinct
factor combinations) with cell means as response and cell sizes as frequency weights: with
categorical regressors the exponential log-likelihood sum_i (log lambda_i - lambda_i eps_i)
only depends on the per-cell sums, so estimates, covariance and log-likelihood are exactly
those of the per-row fit, at the cost of a few dozen cells instead of thousands of rows (an
evaluation makes 30 x (1 + splits) fits).

Two solvers give that maximum likelihood estimate: ``statsmodels`` (``sm.GLM`` IRLS, used for
every full-data fit, i.e. every reported lambda, SE and AIC) and ``newton`` (used by default
for the many refits of the held-out splits, ``EstimationConfig.heldout_solver``): the inverse
link is the Gamma family's canonical link, so the log-likelihood is concave in beta and
Newton's method with step halving (keeping every cell's lambda > 0) converges to the same
optimum in a few vectorised iterations; the tests check both solvers agree.

Standard errors: ``cov`` is the inverse Fisher information (X^T W X)^-1 with
W = w / eta^2 evaluated at the final estimate eta = X beta-hat, for both solvers (statsmodels'
``cov_params()`` comes from the weights of the previous IRLS iterate; it is not used).

Rare levels: a factor level with fewer than ``EstimationConfig.min_cell_rows`` usable rows is
merged into that factor's most frequent level when the errors are prepared
(``merge_rare_levels``; listed in ``PreparedErrors.merged``), so no rare state cell gets a
coefficient of its own: a 2-row level whose errors are all zero would otherwise get
lambda ~ 1e7 from the zero replacements and dominate every mean over rows.  Merged rows keep
their errors; new rows at a merged level are encoded as the level they were merged into.

Documented fallbacks (never a traceback):
* a factor with a single level in the fitted rows is dropped from the formula (it is
  collinear with the intercept); factor levels absent from the rows simply get no column;
* rows with NaN in a factor, or with no model solution (NaN error), are left out and counted;
* if the GLM fails (IRLS error, non-finite estimates, no convergence, or a fitted
  lambda <= 0 that the inverse link allows), the fit falls back to the intercept-only model,
  lambda = 1 / mean(eps), and says so in ``fallback``;
* with no row left the fit is ``ok=False`` with NaN results and a note.
"""
from __future__ import annotations

import math
import warnings
import zlib
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pandas as pd
import statsmodels.api as sm

from .config import FACTORS, GLM_SOLVERS, EstimationConfig, EstimationError

FAMILY_TEXT = "sm.families.Gamma(link=sm.families.links.InversePower())"
#: IRLS convergence tolerance on the deviance change (statsmodels' default; a tighter absolute
#: tolerance is unreachable when zero replacements make coefficients of order 1e7).
GLM_TOLERANCE = 1e-8


def gamma_family() -> sm.families.Gamma:
    """Gamma family with inverse link (the paper's exponential GLM when scale = 1)."""
    return sm.families.Gamma(link=sm.families.links.InversePower())


# ------------------------------------------------------------------------ preparation

@dataclass(frozen=True)
class PreparedErrors:
    """One error column of one model, cleaned for fitting (the zero policy applied once).

    ``y`` holds the values to fit for the usable rows ``index`` (labels of the errors table);
    ``codes[:, f]`` is the position of each row's level of factor ``factors[f]`` in
    ``levels[f]`` (the sorted levels of that factor among the usable rows, rare levels merged).
    ``is_zero`` marks rows whose error was zero before the zero policy; ``counts`` says how
    many rows were left out and why; ``merged`` lists (factor, level, merged into, rows) of
    the rare levels merged (module docstring).
    """

    model: str
    column: str
    index: pd.Index
    y: np.ndarray
    factors: tuple[str, ...]
    levels: tuple[tuple[str, ...], ...]
    codes: np.ndarray
    is_zero: np.ndarray
    counts: dict[str, int]
    notes: tuple[str, ...] = ()
    merged: tuple[tuple[str, str, str, int], ...] = ()
    #: ``cell_design`` per coding (filled on use; not part of the value)
    _designs: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def zeros(self) -> int:
        """Zero errors in the column (before the zero policy; ``drop`` removed them)."""
        return self.counts["zeros"]

    @property
    def raw(self) -> np.ndarray:
        """The errors as observed (zeros before the zero policy put back to 0)."""
        return np.where(self.is_zero, 0.0, self.y)

    @cached_property
    def cells(self) -> tuple[np.ndarray, np.ndarray]:
        """(codes of each distinct factor combination, cell of each row): computed once, so
        every fit on some of the rows (the held-out splits) aggregates its design cells by
        counting the rows' cell numbers instead of sorting its design matrix."""
        key = np.zeros(len(self.codes), dtype=np.int64)
        for f, levels in enumerate(self.levels):
            key = key * max(len(levels), 1) + self.codes[:, f]
        _, first, cell = np.unique(key, return_index=True, return_inverse=True)
        return self.codes[first], cell.reshape(-1)

    def cell_design(self, coding: "Coding") -> tuple[np.ndarray, np.ndarray]:
        """``coding.matrix`` of the cells' codes (``cells``), made once per coding: every fit
        on these rows with that coding (the full fit and most held-out splits share one)
        gathers its design rows from it.  Callers index it (a copy), never write to it."""
        if coding not in self._designs:
            self._designs[coding] = coding.matrix(self.cells[0])
        return self._designs[coding]

    def encode(self, frame: pd.DataFrame) -> np.ndarray:
        """Codes of new rows (-1 for a level these rows never had; merged levels map to the
        level they were merged into)."""
        out = np.empty((len(frame), len(self.factors)), dtype=np.intp)
        for f, (name, lv) in enumerate(zip(self.factors, self.levels)):
            into = {level: target for factor, level, target, _ in self.merged if factor == name}
            values = frame[name].astype(str).replace(into) if into else frame[name].astype(str)
            out[:, f] = pd.Categorical(values, categories=lv).codes
        return out

    def factor_frame(self, positions: np.ndarray | None = None) -> pd.DataFrame:
        """The factor levels (strings) of the rows at ``positions`` (all by default)."""
        codes = self.codes if positions is None else self.codes[positions]
        index = self.index if positions is None else self.index[positions]
        return pd.DataFrame({name: np.asarray(lv, dtype=object)[codes[:, f]]
                             for f, (name, lv) in enumerate(zip(self.factors, self.levels))},
                            index=index)


def prepare_errors(rows: pd.DataFrame, column: str, cfg: EstimationConfig,
                   model: str = "", factors: tuple[str, ...] = FACTORS) -> PreparedErrors:
    """Apply the zero policy and drop unusable rows of one error column (counted).

    The replacement draws come from ``default_rng([seed, crc32(model), crc32(column)])`` in
    table-row order, so they do not depend on which other models are evaluated.
    """
    missing = [c for c in (column,) + tuple(factors) if c not in rows.columns]
    if missing:
        raise EstimationError(f"errors table for model {model!r} lacks columns {missing}")
    eps = pd.to_numeric(rows[column], errors="coerce").to_numpy(dtype=float)
    bad = rows[column].notna().to_numpy() & np.isnan(eps)
    y, usable, zero, counts = zero_policy(eps, bad, rows[list(factors)].isna().any(axis=1)
                                          .to_numpy(), rows.index, cfg, model, column)
    notes = []
    if counts["nan_factor"]:
        bad_factors = [f for f in factors if rows[f].isna().any()]
        notes.append(f"{counts['nan_factor']} rows with NaN in {bad_factors} left out")
    if counts["no_solution"]:
        notes.append(f"{counts['no_solution']} rows without a model solution left out")
    levels, codes, merged = [], np.empty((int(usable.sum()), len(factors)), dtype=np.intp), []
    for f, name in enumerate(factors):
        values = np.asarray(rows[name].astype(str), dtype=object)[usable]
        kept, codes[:, f], rare = level_codes(values, cfg.min_cell_rows)
        levels.append(kept)
        merged += [(name, level, into, n) for level, into, n in rare]
    if merged:
        notes.append("rare levels merged: " + ", ".join(
            f"{f}={lv} ({n} rows) into {into}" for f, lv, into, n in merged))
    return PreparedErrors(model, column, rows.index[usable], y[usable], tuple(factors),
                          tuple(levels), codes, zero[usable], counts, tuple(notes),
                          tuple(merged))


def zero_policy(eps: np.ndarray, bad: np.ndarray, nan_factor: np.ndarray, labels: pd.Index,
                cfg: EstimationConfig, model: str, column: str
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, int]]:
    """The checks and the zero policy of ``prepare_errors`` on one error column as arrays:
    ``eps`` the errors (NaN: no solution), ``bad`` the non-numeric entries, ``nan_factor``
    the rows with a NaN factor, ``labels`` the rows' errors-table labels (for the messages).
    Returns (values, usable rows, zero rows, counts), the values to fit being
    ``values[usable]``; raises ``EstimationError`` as ``prepare_errors`` does.  Also what
    :class:`~.evaluation.RunningLambdas` applies to the rows of a running pipeline."""
    if bad.any():
        raise EstimationError(f"model {model!r}: column {column!r} has non-numeric values at "
                              f"rows {list(labels[bad][:5])}")
    if np.isinf(eps).any():
        raise EstimationError(f"model {model!r}: column {column!r} has infinite errors at rows "
                              f"{list(labels[np.isinf(eps)][:5])}")
    negative = eps < -cfg.negative_tolerance
    if negative.any():
        raise EstimationError(f"model {model!r}: negative errors in {column!r} at rows "
                              f"{list(labels[negative][:5])} (eps_ib >= 0 by definition)")
    no_solution = np.isnan(eps)
    nan_factor = nan_factor & ~no_solution
    usable = ~no_solution & ~nan_factor
    zero = usable & (eps <= cfg.zero_tolerance)
    y = np.maximum(eps, 0.0)
    counts = {"no_solution": int(no_solution.sum()), "nan_factor": int(nan_factor.sum()),
              "zeros": int(zero.sum()), "zero_dropped": 0}
    if cfg.zero_policy == "replace_uniform":
        rng = np.random.default_rng([cfg.seed, zlib.crc32(model.encode()),
                                     zlib.crc32(column.encode())])
        y[zero] = rng.uniform(cfg.zero_low, cfg.zero_high, int(zero.sum()))
    elif cfg.zero_policy == "epsilon":
        y[zero] = cfg.zero_low
    else:
        usable &= ~zero
        counts["zero_dropped"] = int(zero.sum())
    return y, usable, zero, counts


def level_codes(values: np.ndarray, min_rows: int
                ) -> tuple[tuple[str, ...], np.ndarray, list[tuple[str, str, int]]]:
    """(levels, codes, merged) of one factor's values (strings): ``merge_rare_levels``
    followed by ``pd.Categorical`` (the sorted levels left, each value's position among
    them, the merged levels as ``merge_rare_levels`` lists them), from one ``np.unique`` of
    the values and their counts instead of pandas' value counts, sorts and replace."""
    if len(values) == 0:
        return (), np.zeros(0, dtype=np.intp), []
    distinct, inverse = np.unique(values, return_inverse=True)
    counts = np.bincount(inverse.reshape(-1), minlength=len(distinct))
    target = int(np.argmax(counts))  # the most rows; ties: the first in sorted order
    rare = (counts < min_rows) & (np.arange(len(distinct)) != target)
    code = np.cumsum(~rare) - 1  # position among the levels left
    code[rare] = code[target]
    merged = [(str(distinct[k]), str(distinct[target]), int(counts[k]))
              for k in np.flatnonzero(rare)]
    return tuple(str(v) for v in distinct[~rare]), code[inverse.reshape(-1)], merged


def merge_rare_levels(values: pd.Series, min_rows: int
                      ) -> tuple[pd.Series, list[tuple[str, str, int]]]:
    """Levels with fewer than ``min_rows`` rows relabelled as the most frequent level.

    Returns the relabelled values and (level, merged into, rows) per merged level.  The most
    frequent level (ties: the first in sorted order) is never merged, so a factor whose every
    level is rare collapses to one level and drops out of the formula.
    """
    counts = values.value_counts()
    if counts.empty:
        return values, []
    counts = counts.sort_index(kind="stable").sort_values(ascending=False, kind="stable")
    target = str(counts.index[0])
    rare = [(str(level), target, int(n)) for level, n in counts.items()
            if n < min_rows and str(level) != target]
    if not rare:
        return values, []
    return values.replace({level: target for level, _, _ in rare}), sorted(rare)


# ---------------------------------------------------------------------------- design

@dataclass(frozen=True)
class Coding:
    """Treatment coding of the kept factors (what ``C(F)`` builds in the formula API).

    ``seen[f]`` are the sorted codes of factor f's levels in the fitted rows (every factor,
    kept or not); ``kept`` are the factors with at least two of them.  The first level of a
    kept factor is the reference and gets no column.  A row is *known* when each of its
    levels was seen: a dropped (single-level) factor still only knows its one level.
    """

    names: tuple[str, ...]
    levels: tuple[tuple[str, ...], ...]
    seen: tuple[tuple[int, ...], ...] = ()
    kept: tuple[int, ...] = ()

    @classmethod
    def from_codes(cls, prep: PreparedErrors, codes: np.ndarray) -> tuple["Coding", dict]:
        """Coding of rows with ``codes``; returns it with ``{factor: reason}`` for dropped
        factors (single level)."""
        seen = tuple(tuple(sorted(set(codes[:, f].tolist())))
                     for f in range(len(prep.factors)))  # np.unique of each column
        dropped = {name: (f"single level {prep.levels[f][seen[f][0]]!r}" if seen[f]
                          else "no data")
                   for f, name in enumerate(prep.factors) if len(seen[f]) < 2}
        kept = tuple(f for f in range(len(prep.factors)) if len(seen[f]) >= 2)
        return cls(prep.factors, prep.levels, seen, kept), dropped

    def intercept_only(self) -> "Coding":
        """The same seen levels without any factor column (the fallback model)."""
        return Coding(self.names, self.levels, self.seen, ())

    @property
    def factors(self) -> tuple[str, ...]:
        """Names of the factors in the formula."""
        return tuple(self.names[f] for f in self.kept)

    @property
    def columns(self) -> tuple[str, ...]:
        """Column names as the formula API spells them."""
        return ("Intercept",) + tuple(f"C({self.names[f]})[T.{self.levels[f][c]}]"
                                      for f in self.kept for c in self.seen[f][1:])

    def formula(self, column: str = "error") -> str:
        """The equivalent ``statsmodels.formula.api.glm`` formula."""
        terms = " + ".join(f"C({f})" for f in self.factors) or "1"
        return f"{column} ~ {terms}"

    def matrix(self, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(design matrix, known) for rows with ``codes``; ``known`` is False where a factor
        has a level this coding has not seen (such rows get zero dummies).  Filled through a
        per-factor lookup table of each level's column (the dummies as 0.0 / 1.0)."""
        n = len(codes)
        known = np.ones(n, dtype=bool)
        x = np.zeros((n, 1 + sum(len(self.seen[f]) - 1 for f in self.kept)))
        x[:, 0] = 1.0
        rows = np.arange(n)
        offset = 1
        for f, seen in enumerate(self.seen):
            # slot 0: code -1 (a level the preparation never saw) or any code out of range
            at = codes[:, f] + 1
            at[(at < 0) | (at > len(self.levels[f]))] = 0
            column = np.full(len(self.levels[f]) + 1, -1, dtype=np.intp)
            column[np.asarray(seen, dtype=np.intp) + 1] = 0
            known &= column[at] >= 0
            if f in self.kept:
                column[np.asarray(seen[1:], dtype=np.intp) + 1] = offset + np.arange(
                    len(seen) - 1)
                offset += len(seen) - 1
                col = column[at]
                hit = col > 0
                x[rows[hit], col[hit]] = 1.0
        return x, known


# ------------------------------------------------------------------------------- fit

@dataclass(frozen=True)
class PrecisionFit:
    """A fitted lambda GLM of one error column on some rows of a ``PreparedErrors``.

    ``positions`` are the fitted rows (into the preparation), ``index`` their errors-table
    labels; ``lam``/``se`` are lambda-hat and its standard error per fitted row; ``loglik`` is
    sum_i w_i (log lambda_i - lambda_i eps_i), the exponential (Gamma, scale 1) log-likelihood;
    ``rank`` counts the estimated coefficients (AIC); ``solver`` says which solver gave the
    estimate (``closed form`` for the intercept-only model).
    """

    prep: PreparedErrors = field(repr=False)
    ok: bool
    coding: Coding
    params: np.ndarray
    cov: np.ndarray
    positions: np.ndarray
    weights: np.ndarray
    rank: int
    dropped_factors: dict[str, str]
    solver: str = ""
    fallback: str = ""
    notes: tuple[str, ...] = ()

    @cached_property
    def lam(self) -> np.ndarray:
        """lambda-hat of each fitted row (NaN when the fit failed); computed on first use, like
        ``se`` and ``loglik``: the held-out refits only need the estimates."""
        if not self.ok:
            return np.full(len(self.positions), math.nan)
        x, _ = self._design(self.positions)
        return x @ self.params

    @cached_property
    def se(self) -> np.ndarray:
        """Standard error of each fitted row's lambda-hat, sqrt(x_i Cov x_i^T)."""
        if not self.ok:
            return np.full(len(self.positions), math.nan)
        x, _ = self._design(self.positions)
        return np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", x, self.cov, x), 0.0))

    @cached_property
    def loglik(self) -> float:
        """sum_i w_i (log lambda_i - lambda_i eps_i) over the fitted rows."""
        if not self.ok:
            return math.nan
        return float(np.sum(self.weights * (np.log(self.lam) - self.lam * self.y)))

    @property
    def model(self) -> str:
        return self.prep.model

    @property
    def column(self) -> str:
        return self.prep.column

    @property
    def index(self) -> pd.Index:
        return self.prep.index[self.positions]

    @property
    def y(self) -> np.ndarray:
        """The fitted responses (after the zero policy)."""
        return self.prep.y[self.positions]

    @property
    def n(self) -> int:
        """Rows fitted."""
        return len(self.positions)

    @property
    def zeros(self) -> int:
        """Zero errors among the fitted rows (before the zero policy)."""
        return int(self.prep.is_zero[self.positions].sum())

    @property
    def aic(self) -> float:
        """-2 loglik + 2 rank (statsmodels' GLM AIC with scale 1)."""
        return -2.0 * self.loglik + 2.0 * self.rank if self.ok else math.nan

    @property
    def formula(self) -> str:
        """The equivalent formula-API model (family: ``FAMILY_TEXT``, ``fit(scale=1.0)``)."""
        return self.coding.formula(self.column)

    def factor_frame(self) -> pd.DataFrame:
        """State factors (strings) of the fitted rows."""
        return self.prep.factor_frame(self.positions)

    def predict_codes(self, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lambda, se, known) for rows given by factor codes; unknown levels give NaN."""
        if not self.ok:
            nan = np.full(len(codes), math.nan)
            return nan, nan.copy(), np.zeros(len(codes), dtype=bool)
        x, known = self.coding.matrix(codes)
        lam = self._lambda(x, known)
        se = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", x, self.cov, x), 0.0))
        se[~known] = math.nan
        return lam, se, known

    def predict_rows(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lambda, known) of the rows at ``positions`` of the fit's own preparation (e.g. a
        split's test rows): ``predict_codes`` of their codes without the standard errors."""
        if not self.ok:
            return np.full(len(positions), math.nan), np.zeros(len(positions), dtype=bool)
        x, known = self._design(positions)
        return self._lambda(x, known), known

    def _design(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``coding.matrix(prep.codes[positions])``, gathered from the design rows of the
        preparation's cells (each row of the matrix depends on its codes only)."""
        x, known = self.prep.cell_design(self.coding)
        at = self.prep.cells[1][positions]
        return x[at], known[at]

    def _lambda(self, x: np.ndarray, known: np.ndarray) -> np.ndarray:
        lam = x @ self.params
        lam[~known] = math.nan
        return lam

    def predict(self, frame: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lambda, se, known) for new rows with the five factor columns."""
        return self.predict_codes(self.prep.encode(frame))

    def mean_lambda(self) -> tuple[float, float]:
        """(mean over fitted rows of lambda_i, its standard error).

        mean_i x_i . beta = xbar . beta is linear in beta, so its standard error is exactly
        sqrt(xbar Cov xbar^T) (the paper's "mean estimate along with the standard error of
        the precision parameter across every state").
        """
        if not self.ok or self.n == 0:
            return math.nan, math.nan
        x, _ = self._design(self.positions)
        xbar = np.average(x, axis=0, weights=self.weights)
        return float(xbar @ self.params), float(math.sqrt(max(xbar @ self.cov @ xbar, 0.0)))


def fit_precision(prep: PreparedErrors, positions: np.ndarray | None = None,
                  weights: np.ndarray | None = None,
                  cfg: EstimationConfig = EstimationConfig(),
                  start: PrecisionFit | None = None,
                  solver: str = "statsmodels", intercept_only: bool = False) -> PrecisionFit:
    """Fit lambda on ``prep`` (all its rows, or the ``positions`` into it) with the GLM.

    ``intercept_only`` fits one rate for all rows instead (closed form lambda = sum w /
    sum w eps, SE = lambda / sqrt(sum w)): the headline maximum likelihood rate of DESIGN.md 10.
    ``weights`` are frequency weights (used by the Ql1 EM; 1 by default).  ``start`` is an
    earlier fit (e.g. on all rows) whose estimates start IRLS when it has the same design
    columns: a split's fit then converges in a few iterations to the same optimum.  ``solver``
    is ``statsmodels`` or ``newton`` (module docstring).  Falls back as the module docstring
    says; never raises on degenerate data.
    """
    if solver not in GLM_SOLVERS:
        raise EstimationError(f"GLM solver must be one of {GLM_SOLVERS}, got {solver!r}")
    pos = np.arange(len(prep.y)) if positions is None else np.asarray(positions, dtype=np.intp)
    w = np.ones(len(pos)) if weights is None else np.asarray(weights, dtype=float)
    y = prep.y[pos]
    if len(pos) == 0 or not w.sum() > 0:
        return PrecisionFit(prep, False, Coding(prep.factors, prep.levels),
                            np.full(1, math.nan), np.full((1, 1), math.nan), pos, w, 0, {},
                            notes=prep.notes + ("no rows to fit",))
    row_cell, occupied = _occupied(prep, pos)
    coding, dropped = Coding.from_codes(prep, prep.cells[0][occupied])
    if intercept_only:
        coding, dropped = coding.intercept_only(), {}
    notes = list(prep.notes)
    if dropped:
        notes.append("factors dropped: " + ", ".join(f"{f} ({why})" for f, why in dropped.items()))
    warm = _start_params(start, coding)
    fitted = _fit_design(y, w, *_design_cells(coding, prep, row_cell, occupied), cfg, warm,
                         solver)
    fallback = ""
    if isinstance(fitted, str):
        fallback = fitted
        notes.append(f"GLM failed ({fitted}); intercept-only fallback, lambda = 1/mean(eps)")
        coding = coding.intercept_only()
        fitted = _intercept_only(y, w) + ("closed form", ())
    params, cov, rank, used, solver_notes = fitted
    notes += [f"{n}; {used} used" for n in solver_notes]
    if prep.is_zero[pos].all():
        notes.append("all errors are zero: lambda reflects the zero policy only")
    return PrecisionFit(prep, True, coding, params, cov, pos, w, rank, dropped, used, fallback,
                        tuple(notes))


def _occupied(prep: PreparedErrors, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cell of each row at ``positions``, the cells these rows fill) (``PreparedErrors.cells``)."""
    cell_codes, cell_of = prep.cells
    row_cell = cell_of[positions]
    return row_cell, np.flatnonzero(np.bincount(row_cell, minlength=len(cell_codes)))


def _design_cells(coding: Coding, prep: PreparedErrors, row_cell: np.ndarray,
                  occupied: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distinct design rows, the design row of each row) for rows with cells ``row_cell``
    filling the cells ``occupied``, without building the rows' design matrix: the distinct
    rows are the occupied cells' design rows, sorted as ``np.unique(x, axis=0)`` sorts them,
    so both are exactly ``np.unique(x, axis=0, return_inverse=True)`` of the rows' ``x``."""
    cell_codes = prep.cells[0]
    cells, of_occupied = unique_rows(prep.cell_design(coding)[0][occupied])
    of_cell = np.zeros(len(cell_codes), dtype=np.intp)
    of_cell[occupied] = of_occupied
    return cells, of_cell[row_cell]


def unique_rows(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(x, axis=0, return_inverse=True)`` of a 2-D float array without NaN or
    negative zeros (design matrices): the distinct rows in lexicographic order and each row's
    one, by a lexsort of the columns instead of a sort of the rows viewed as structured
    values (same result: those compare field by field, i.e. lexicographically)."""
    if len(x) == 0:
        return x[:0].copy(), np.zeros(0, dtype=np.intp)
    order = np.lexsort(x.T[::-1])
    ranked = x[order]
    new = np.empty(len(x), dtype=bool)
    new[0] = True
    np.any(ranked[1:] != ranked[:-1], axis=1, out=new[1:])
    inverse = np.empty(len(x), dtype=np.intp)
    inverse[order] = np.cumsum(new) - 1
    return ranked[new], inverse


def design_cells(fit: PrecisionFit) -> tuple[np.ndarray, np.ndarray]:
    """(distinct design rows, design row of each fitted row) of a fit (``_design_cells``)."""
    return _design_cells(fit.coding, fit.prep, *_occupied(fit.prep, fit.positions))


def _fit_design(y: np.ndarray, w: np.ndarray, cells: np.ndarray, inverse: np.ndarray,
                cfg: EstimationConfig, start_params: np.ndarray | None, solver: str):
    """``_glm_cells`` of rows whose design rows are ``cells[inverse]``: the same cells,
    weights and means as ``_cells`` (``bincount`` in row order), from ``_design_cells``."""
    if cells.shape[1] == 1:
        return _intercept_only(y, w) + ("closed form", ())
    weight = np.bincount(inverse, weights=w, minlength=len(cells))
    total = np.bincount(inverse, weights=w * y, minlength=len(cells))
    keep = weight > 0
    return _fit_cells(cells[keep], weight[keep], total[keep] / weight[keep], cfg, start_params,
                      solver)


def _start_params(start: PrecisionFit | None, coding: Coding) -> np.ndarray | None:
    """``start``'s estimates on ``coding``'s columns (a column it lacks starts at 0)."""
    if start is None or not start.ok or start.fallback:
        return None
    if start.coding == coding:
        return start.params
    known = dict(zip(start.coding.columns, start.params))
    return np.array([known.get(c, 0.0) for c in coding.columns])


def _cells(x: np.ndarray, y: np.ndarray, w: np.ndarray):
    """Distinct design rows, their total weight and weighted mean response (weight > 0)."""
    cells, inverse = np.unique(x, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    weight = np.bincount(inverse, weights=w, minlength=len(cells))
    total = np.bincount(inverse, weights=w * y, minlength=len(cells))
    keep = weight > 0
    return cells[keep], weight[keep], total[keep] / weight[keep]


def _glm_cells(y: np.ndarray, x: np.ndarray, w: np.ndarray, cfg: EstimationConfig,
               start_params: np.ndarray | None = None, solver: str = "statsmodels"):
    """(params, cov, rank, solver used, notes) of the Gamma/inverse GLM with scale 1 on the
    design's cells, or the reason it failed.  The other solver is tried when the requested
    one fails (statsmodels' IRLS has no step control and can leave lambda > 0)."""
    if x.shape[1] == 1:
        return _intercept_only(y, w) + ("closed form", ())
    return _fit_cells(*_cells(x, y, w), cfg, start_params, solver)


def _fit_cells(cells: np.ndarray, weight: np.ndarray, mean: np.ndarray, cfg: EstimationConfig,
               start_params: np.ndarray | None = None, solver: str = "statsmodels"):
    """``_glm_cells`` on the aggregated cells (distinct design rows, weights, mean response)."""
    notes = []
    for name in (solver,) + tuple(s for s in GLM_SOLVERS if s != solver):
        fitted = (_newton(cells, weight, mean, start_params, cfg.glm_max_iter) if name == "newton"
                  else _statsmodels(cells, weight, mean, start_params, cfg.glm_max_iter))
        if not isinstance(fitted, str):
            params, cov, rank = fitted
            if not (np.all(np.isfinite(params)) and np.all(np.isfinite(cov))):
                fitted = "non-finite estimates"
            elif np.any(cells @ params <= 0):
                fitted = "fitted lambda <= 0 for some rows"
            else:
                return params, cov, rank, name, tuple(notes)
        notes.append(f"{name} failed: {fitted}")
    return "; ".join(notes)


def _statsmodels(cells: np.ndarray, weight: np.ndarray, mean: np.ndarray,
                 start: np.ndarray | None, max_iter: int):
    """``sm.GLM`` IRLS on the cells: (params, cov, rank) or the reason it failed."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # DomainWarning (inverse link), IRLS overflow
            res = sm.GLM(mean, cells, family=gamma_family(), freq_weights=weight).fit(
                start_params=start, scale=1.0, maxiter=max_iter, tol=GLM_TOLERANCE)
            params = np.asarray(res.params, dtype=float)
    except (ValueError, np.linalg.LinAlgError, FloatingPointError, ZeroDivisionError) as exc:
        return f"{type(exc).__name__}: {exc}"
    if not res.converged:
        return f"IRLS did not converge in {max_iter} iterations"
    eta = cells @ params
    if np.any(eta <= 0):
        return "fitted lambda <= 0 for some rows"
    return params, fisher_cov(cells, weight, eta), int(round(res.df_model)) + 1


def fisher_cov(cells: np.ndarray, weight: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """(X^T W X)^-1 with W = weight / eta^2: the inverse Fisher information of the
    exponential GLM with inverse link at the linear predictor ``eta`` (= lambda).

    Computed as pinv(A) pinv(A)^T with A = diag(sqrt(W)) X, which stays accurate when the
    cells' lambdas span many orders of magnitude (replaced zeros next to ordinary cells).
    """
    pinv = np.linalg.pinv(cells * (np.sqrt(weight) / eta)[:, None])
    return pinv @ pinv.T


def _cell_loglik(eta: np.ndarray, weight: np.ndarray, mean: np.ndarray) -> float:
    return float(np.sum(weight * (np.log(eta) - eta * mean)))


def _newton(cells: np.ndarray, weight: np.ndarray, mean: np.ndarray,
            start: np.ndarray | None, max_iter: int):
    """Newton's method for max sum_c W_c (log eta_c - eta_c ybar_c), eta = X beta > 0.

    Gradient X^T W (1/eta - ybar) = A^T b and Hessian -X^T diag(W / eta^2) X = -A^T A with
    A = diag(sqrt(W) / eta) X, b = sqrt(W) (1 - eta ybar): the step is the least-squares
    solution of A step = b (well conditioned where A^T A is not, e.g. a cell of replaced zeros
    with lambda ~ 1e7 next to cells with lambda ~ 10).  The objective is concave, so halving a
    step until the likelihood does not drop and every eta stays positive converges to the
    maximum.  Returns (beta, Cov = ``fisher_cov`` at beta, rank) or the reason it failed.
    """
    beta = np.zeros(cells.shape[1])
    beta[0] = float(np.sum(weight) / np.sum(weight * mean))  # intercept-only start: eta > 0
    if start is not None and np.all(cells @ start > 0):
        beta = np.asarray(start, dtype=float).copy()
    eta = cells @ beta
    ll = _cell_loglik(eta, weight, mean)
    root = np.sqrt(weight)
    for _ in range(max_iter):
        a = cells * (root / eta)[:, None]
        step = np.linalg.lstsq(a, root * (1.0 - eta * mean), rcond=None)[0]
        t = 1.0
        while t > 1e-12:
            trial = beta + t * step
            eta_t = cells @ trial
            if np.all(eta_t > 0):
                ll_t = _cell_loglik(eta_t, weight, mean)
                if ll_t >= ll - 1e-12 * abs(ll):
                    break
            t *= 0.5
        else:
            return "Newton step found no ascent with lambda > 0"
        beta, eta, gain, ll = trial, eta_t, ll_t - ll, ll_t
        if t == 1.0 and abs(gain) <= GLM_TOLERANCE * 1e-4 * (1.0 + abs(ll)):
            return beta, fisher_cov(cells, weight, eta), int(np.linalg.matrix_rank(cells))
    return f"Newton did not converge in {max_iter} iterations"


def _intercept_only(y: np.ndarray, w: np.ndarray):
    """Closed form of the one-parameter fit: lambda = 1 / weighted mean, Var = lambda^2 / n."""
    lam = float(np.sum(w)) / float(np.sum(w * y))
    return np.array([lam]), np.array([[lam * lam / float(np.sum(w))]]), 1


def exp_loglik(lam: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """log(lambda e^{-lambda eps}) per observation: the paper's held-out likelihood of an
    observed action, pi = lambda-hat exp(-lambda-hat Delta u)."""
    lam = np.asarray(lam, dtype=float)
    return np.log(lam) - lam * np.asarray(eps, dtype=float)
