"""Model fit and predictive evaluation of the behaviour models (paper RQ1-RQ3, DESIGN.md 10).

* ``fit_models``: per model the lambda GLM on the full data (Ql1: lambda_0, lambda_1 and
  alpha) and the headline rate.  AIC is the factor GLM's (-2 loglik + 2 k with the scale-1
  likelihood; for Ql1 the mixture likelihood with k = k_0 + k_1 + 1), also as AIC/1000, the
  unit of the paper's figure ``fig:lambda_chart``(a) (its -225.3 is AIC/1000).
* Headline lambda (``lambda.csv``'s ``lambda``, ``se``; ``EstimationConfig.headline``):
  ``mle`` (default) is the maximum likelihood exponential rate over all the model's rows, the
  intercept-only fit lambda = n / sum eps with SE = lambda / sqrt(n) (inverse Fisher
  information), under the zero policy; ``pooled`` is the authors' recipe, the mean over rows
  of the factor GLM's lambda-hat_i with the SE of that linear combination.  Ql1's headline
  is its level-1 rate: lambda_0 and lambda_1 are the intercept-only rates of the level-0 and
  level-1 errors and alpha the maximum likelihood mixture weight given them (the paper's two
  steps, or EM with ``ql1_method="em"``); ``alpha`` and ``lambda_l0`` in ``lambda.csv`` come
  from the same fit as the headline (``pooled``: from the factor GLMs; ``alpha_glm`` is
  always the factor-GLM mixture's alpha).
* ``heldout``: ``splits`` seeded random splits of the games; fit on train, score test by
  sum log(lambda-hat e^{-lambda-hat Delta u}) (Ql1: the mixture density), ``fig:lambda_chart``(b).
* Parallel fits (issue 12): ``fit_models`` and ``heldout`` are one independent job per model
  (:func:`fit_model`; :func:`score_model`, all splits of one model), run through an optional
  ``mapper`` (``mapper(fn, items)`` yields ``fn(item)`` in item order, e.g. worker processes
  or Ray: :func:`hiergame_planner.batch.executors.fit_mapper`).  A job computes exactly what
  the serial loop computes, from the same arrays, so every output is byte-identical.
* ``lambda_table``, ``lambda_by_factor``: the per-model table and the paper's
  ``tab:x_l_table1/2`` (mean fitted lambda per state-factor level, each factor in isolation;
  levels with fewer than ``min_cell_rows`` rows are merged into the factor's most frequent
  level before the fit, ``precision.merge_rare_levels``, and appear under that level).
* ``rq3`` (module ``rq3``): Delta lambda = lambda_MX - lambda_MM in lambda units per G_1
  group and sampling from a Gamma GLM on the G_2 response, rank tests on the errors.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterable, Iterator, Sequence

import numpy as np
import pandas as pd

from ..models import BY_NAME, BehaviourModel
from .config import FACTORS, EstimationConfig, EstimationError
from .errors import ErrorTable
from .mixture import Ql1Fit, fit_ql1, paired_positions
from .precision import (PrecisionFit, PreparedErrors, _intercept_only, design_cells, exp_loglik,
                        fit_precision, prepare_errors, zero_policy)
from .stats import row_groups
from .rq3 import RQ3_GROUPS, RQ3Result, rq3, rq3_group  # noqa: F401  (re-exported)


@dataclass(frozen=True)
class ModelFit:
    """Full-data estimation of one behaviour model.

    ``prep`` is the model's error column, ``fit`` its lambda GLM (for Ql1 the level-1 GLM;
    ``prep_l0``, ``ql1`` and ``pairing`` hold the level-0 column, the mixture fit and the rows
    usable in both columns).  ``rate`` is the intercept-only fit of the headline (Ql1: the
    level-1 component of ``ql1_rate``, the intercept-only mixture).
    """

    model: BehaviourModel
    prep: PreparedErrors
    fit: PrecisionFit
    prep_l0: PreparedErrors | None = None
    ql1: Ql1Fit | None = None
    pairing: tuple[np.ndarray, np.ndarray] | None = None
    rate: PrecisionFit | None = None
    ql1_rate: Ql1Fit | None = None

    @property
    def name(self) -> str:
        return self.model.name

    @property
    def ok(self) -> bool:
        return self.ql1.ok if self.ql1 is not None else self.fit.ok

    @property
    def aic(self) -> float:
        return self.ql1.aic if self.ql1 is not None else self.fit.aic

    @property
    def loglik(self) -> float:
        return self.ql1.loglik if self.ql1 is not None else self.fit.loglik

    @property
    def rank(self) -> int:
        return self.ql1.rank if self.ql1 is not None else self.fit.rank

    def headline(self, how: str = "mle") -> tuple[float, float]:
        """(lambda, SE) of the model: ``mle`` or ``pooled`` (module docstring)."""
        if how == "pooled" or self.rate is None:
            return self.fit.mean_lambda()
        return rate_headline(self.rate)

    def mixture(self, how: str = "mle") -> tuple[float, float]:
        """(alpha, lambda_0) of a Ql1 model fitted like its ``headline`` (NaN otherwise)."""
        ql1 = self.ql1_rate if how == "mle" and self.ql1_rate is not None else self.ql1
        if ql1 is None or not ql1.ok:
            return math.nan, math.nan
        lam0 = float(ql1.level0.lam[0]) if ql1 is self.ql1_rate else ql1.level0.mean_lambda()[0]
        return float(ql1.alpha), lam0

    def row_lambda(self) -> pd.Series:
        """Fitted lambda-hat per errors-table row (the model's, level-1 for Ql1)."""
        return pd.Series(self.fit.lam, index=self.fit.index, name=self.name)

    def notes(self) -> str:
        """The fit's notes (and the level-0 fit's, for Ql1), "; "-joined."""
        parts = list(self.fit.notes)
        if self.ql1 is not None:
            parts += [f"level-0: {n}" for n in self.ql1.level0.notes if n not in parts]
        return "; ".join(dict.fromkeys(parts))


def _model(name: str) -> BehaviourModel:
    try:
        return BY_NAME[name]
    except KeyError:
        raise EstimationError(f"errors table names an unknown model {name!r}") from None


@dataclass(frozen=True)
class RateFit:
    """The intercept-only fit behind a model's ``mle`` headline, without the factor GLMs: the
    part of :func:`fit_model` that is cheap enough to repeat while a pipeline runs (the
    recorder's running summaries, issue 15).  Fields as in :class:`ModelFit`; ``ql1_rate`` is
    Ql1's intercept-only mixture (its ``alpha`` is not reported by running summaries)."""

    model: BehaviourModel
    prep: PreparedErrors
    rate: PrecisionFit
    prep_l0: PreparedErrors | None = None
    pairing: tuple[np.ndarray, np.ndarray] | None = None
    ql1_rate: Ql1Fit | None = None

    def headline(self) -> tuple[float, float]:
        """(lambda, SE): the ``mle`` headline, exactly ``ModelFit.headline("mle")``."""
        return rate_headline(self.rate)


def rate_headline(rate: PrecisionFit) -> tuple[float, float]:
    """(lambda, SE) of an intercept-only fit (NaN when it failed or had no rows)."""
    if not rate.ok or rate.n == 0:
        return math.nan, math.nan
    return float(rate.lam[0]), float(rate.se[0])


def fit_rate(rows: pd.DataFrame, name: str, cfg: EstimationConfig = EstimationConfig()
             ) -> RateFit:
    """The zero policy and the intercept-only (headline) fit of one model's rows (Ql1: the
    level-1 rate of the intercept-only mixture over the rows usable in both columns)."""
    model = _model(name)
    prep = prepare_errors(rows, "error", cfg, name)
    if model.metamodel != "Ql1":
        return RateFit(model, prep, fit_precision(prep, cfg=cfg, intercept_only=True))
    prep0 = prepare_errors(rows, "error_l0", cfg, name)
    pairing = paired_positions(prep0, prep)
    rate = fit_ql1(prep0, prep, cfg, pairing, intercept_only=True)
    return RateFit(model, prep, rate.level1, prep0, pairing, rate)


def fit_model(rows: pd.DataFrame, name: str, cfg: EstimationConfig = EstimationConfig()
              ) -> ModelFit:
    """Estimate one model from its rows of the errors table: ``fit_rate`` plus the factor
    GLMs (Ql1: the factor-GLM mixture)."""
    r = fit_rate(rows, name, cfg)
    if r.prep_l0 is None:
        return ModelFit(r.model, r.prep, fit_precision(r.prep, cfg=cfg), rate=r.rate)
    ql1 = fit_ql1(r.prep_l0, r.prep, cfg, r.pairing)
    return ModelFit(r.model, r.prep, ql1.level1, r.prep_l0, ql1, r.pairing, r.rate, r.ql1_rate)


def registry_order(names: Iterable[str]) -> list[str]:
    """``names`` in the model registry's order (unknown names last): the row order of every
    per-model table and summary."""
    order = {m: k for k, m in enumerate(BY_NAME)}
    return sorted(names, key=lambda m: order.get(m, len(order)))


def running_lambdas(errors: pd.DataFrame, cfg: EstimationConfig = EstimationConfig()
                    ) -> pd.DataFrame:
    """Per model of an errors table so far (rows in table order): model, lambda, se, n,
    zeros -- the ``mle`` headline of ``lambda_table`` (same ``fit_rate``) without the factor
    GLMs, held-out splits or mixture weight.  What a running summary publishes."""
    groups = dict(tuple(errors.groupby("model", sort=False)))
    out = []
    for name in registry_order(groups):
        r = fit_rate(groups[name], name, cfg)
        lam, se = r.headline()
        out.append({"model": name, "lambda": lam, "se": se, "n": r.rate.n,
                    "zeros": r.prep.zeros})
    return pd.DataFrame(out, columns=["model", "lambda", "se", "n", "zeros"])


#: The columns ``RunningLambdas`` reads: the model, both error columns, the state factors.
_RUNNING_COLUMNS = ("error", "error_l0") + FACTORS


class RunningLambdas:
    """:func:`running_lambdas` of an errors table that grows block by block (the recorder's
    running summaries, issue 11): ``extend`` with each game's rows, ``table`` at any time
    equals ``running_lambdas`` of all the rows so far, bit for bit, without refitting from
    a data frame of every row at every summary.

    The ``mle`` headline is an intercept-only rate, lambda = n / sum y with SE = lambda /
    sqrt(n) over a model's usable rows, so all it needs per row is the model, its errors and
    whether a factor is NaN; those are kept as arrays, and ``table`` applies the zero policy
    (:func:`~.precision.zero_policy`, the same draws) and the closed form
    (``precision._intercept_only``, the same sums) to each model's rows.  Ql1's rate is the
    level-1 rate over the rows usable in both columns (``fit_ql1``'s pairing); its mixture
    weight is not reported, so it is not fitted.  With ``ql1_method="em"`` the level-1 rate
    depends on the EM, so ``table`` then calls ``running_lambdas`` on the rows kept as
    frames.
    """

    def __init__(self, cfg: EstimationConfig = EstimationConfig()):
        self.cfg = cfg
        self.rows = 0
        self._parts: list[tuple] = []
        self._present: set[str] = set()
        self._frames: list[pd.DataFrame] | None = [] if cfg.ql1_method == "em" else None

    def extend(self, rows: pd.DataFrame) -> None:
        """Append errors rows (table order; each block's columns as ``ErrorTable.errors``)."""
        if self._frames is not None:
            self._frames.append(rows)
        n, part = len(rows), [rows["model"].to_numpy(dtype=object)]
        for column in ("error", "error_l0"):
            if column in rows.columns:
                eps = pd.to_numeric(rows[column], errors="coerce").to_numpy(dtype=float)
                part += [eps, rows[column].notna().to_numpy() & np.isnan(eps)]
            else:
                part += [np.full(n, math.nan), np.zeros(n, dtype=bool)]
        factors = [f for f in FACTORS if f in rows.columns]
        nan_factor = rows[factors].isna().any(axis=1).to_numpy() if len(factors) == \
            len(FACTORS) else np.ones(n, dtype=bool)
        self._parts.append(tuple(part) + (nan_factor,))
        self._present.update(c for c in _RUNNING_COLUMNS if c in rows.columns)
        self.rows += n

    def _columns(self) -> tuple:
        """The kept arrays of every row so far (joined once per call, then kept joined)."""
        if len(self._parts) > 1:
            self._parts = [tuple(np.concatenate(c) for c in zip(*self._parts))]
        return self._parts[0]

    def table(self) -> pd.DataFrame:
        """``running_lambdas`` of every row so far (the same columns, rows and bits)."""
        if self._frames is not None:
            rows = pd.concat(self._frames, ignore_index=True) if self._frames else \
                pd.DataFrame(columns=["model"])
            return running_lambdas(rows, self.cfg)
        out = []
        if self.rows:
            models, *columns = self._columns()
            names, positions = row_groups(pd.Series(models))
            at = dict(zip(names, positions))
            for name in registry_order(names):
                out.append(self._rate(name, at[name], columns))
        return pd.DataFrame(out, columns=["model", "lambda", "se", "n", "zeros"])

    def _column(self, name: str, column: str, at: np.ndarray, columns: tuple
                ) -> tuple[np.ndarray, np.ndarray, dict]:
        """(values, usable, counts) of one error column of one model (``prepare_errors``'
        checks, messages and zero policy, without the factor levels)."""
        missing = [c for c in (column,) + FACTORS if c not in self._present]
        if missing:
            raise EstimationError(f"errors table for model {name!r} lacks columns {missing}")
        eps, bad, eps_l0, bad_l0, nan_factor = columns
        eps, bad = (eps, bad) if column == "error" else (eps_l0, bad_l0)
        y, usable, _, counts = zero_policy(eps[at], bad[at], nan_factor[at], pd.Index(at),
                                           self.cfg, name, column)
        return y, usable, counts

    def _rate(self, name: str, at: np.ndarray, columns: tuple) -> dict:
        """One model's row of the table: ``fit_rate(rows, name).headline()``, n and zeros."""
        model = _model(name)
        y, usable, counts = self._column(name, "error", at, columns)
        if model.metamodel == "Ql1":
            y0, usable0, _ = self._column(name, "error_l0", at, columns)
            both = usable & usable0  # fit_ql1's pairing: usable in both columns
            if both.any():
                _intercept_only(y0[both], np.ones(int(both.sum())))  # (raises as fit_ql1 does)
            usable = both
        fitted = y[usable]
        lam = se = math.nan
        if len(fitted):
            params, cov, _ = _intercept_only(fitted, np.ones(len(fitted)))
            lam, se = float(params[0]), float(np.sqrt(np.maximum(cov[0, 0], 0.0)))
        return {"model": name, "lambda": lam, "se": se, "n": len(fitted),
                "zeros": counts["zeros"]}


#: ``mapper(fn, items)``: ``fn(item)`` for every item, yielded in item order.
Mapper = Callable[[Callable, Sequence], Iterator]


def serial_map(fn: Callable, items: Sequence) -> Iterator:
    """The mapper of this process: ``fn`` over ``items`` one after the other."""
    return map(fn, items)


def fit_models(table: ErrorTable, cfg: EstimationConfig = EstimationConfig(),
               models: Iterable[str] | None = None, mapper: Mapper | None = None
               ) -> dict[str, ModelFit]:
    """``fit_model`` for every model of the table (or the given ones), by name; one job per
    model through ``mapper`` (module docstring; default: this process)."""
    names = list(models) if models is not None else list(table.models)
    errors = table.errors
    used = [c for c in errors.columns if c in ("model", "error", "error_l0") + FACTORS]
    groups = dict(tuple(errors[used].groupby("model", sort=False)))  # what fit_model reads
    missing = [m for m in names if m not in groups]
    if missing:
        raise EstimationError(f"errors table has no rows for models {missing}")
    jobs = [(groups[m], m, cfg) for m in names]
    return dict(zip(names, (mapper or serial_map)(_fit_job, jobs)))


def _fit_job(job: tuple[pd.DataFrame, str, EstimationConfig]) -> ModelFit:
    """``fit_model(*job)``: a module-level function, so worker processes can run it."""
    return fit_model(*job)


# --------------------------------------------------------------------------- held-out

def game_universe(game_ids: Iterable[str]) -> np.ndarray:
    """The distinct game ids, sorted (object array): what the splits permute.  A Series is
    reduced with ``pd.unique`` first (iterating a million-row string column is slow)."""
    if isinstance(game_ids, pd.Series):
        distinct = np.asarray(pd.unique(game_ids), dtype=object).tolist()
    else:
        distinct = set(game_ids)
    return np.array(sorted(distinct), dtype=object)


def split_games(game_ids: Iterable[str], cfg: EstimationConfig) -> list[np.ndarray]:
    """The ``cfg.splits`` test sets (arrays of game ids); split k from default_rng([seed, k])."""
    games = game_universe(game_ids)
    if len(games) < 2:
        return []
    n_test = min(max(int(round(cfg.test_fraction * len(games))), 1), len(games) - 1)
    return [games[np.random.default_rng([cfg.seed, k]).permutation(len(games))[:n_test]]
            for k in range(cfg.splits)]


def heldout(table: ErrorTable, fits: dict[str, ModelFit],
            cfg: EstimationConfig = EstimationConfig(),
            progress: Callable[[int, int], None] | None = None,
            mapper: Mapper | None = None) -> pd.DataFrame:
    """Held-out log-likelihood per (split, model); no rows with fewer than two games.

    Columns: split, model, loglik (sum over scored test rows), n_test (rows scored),
    n_unseen (test rows with a factor level unseen in training: not scored), n_floor (scored
    with ``lambda_floor`` because lambda-hat <= 0), ok (the training fit succeeded).  Rows in
    split then model order; one :func:`score_model` job per model through ``mapper``
    (``progress(models done, models)``).
    """
    games = table.errors["game_id"]
    tests = split_games(games, cfg)
    universe = pd.Index(game_universe(games))
    in_test = np.zeros((len(tests), len(universe)), dtype=bool)
    for k, test in enumerate(tests):
        in_test[k, universe.get_indexer(test)] = True  # test ids are games of the universe
    game_of_row = universe.get_indexer(games)  # per errors-table row
    rows_of = table.errors.index
    jobs = [(mf, in_test[:, game_of_row[rows_of.get_indexer(mf.prep.index)]], cfg)
            for mf in fits.values()]
    scores = []
    for k, score in enumerate((mapper or serial_map)(score_model, jobs)):
        scores.append(score)
        if progress is not None:
            progress(k + 1, len(jobs))
    rows = [(k, name) + scores[m][k] for k in range(len(tests))
            for m, name in enumerate(fits)]
    return pd.DataFrame(rows, columns=["split", "model", "loglik", "n_test", "n_unseen",
                                       "n_floor", "ok"])


def score_model(job: tuple[ModelFit, np.ndarray, EstimationConfig]
                ) -> list[tuple[float, int, int, int, bool]]:
    """Every split of one model: ``job`` is (fit, test flags of its rows per split (splits x
    rows), cfg); :func:`_score_split` per split, in split order."""
    mf, flags, cfg = job
    return [_score_split(mf, test, cfg) for test in flags]


def _floored(lam: np.ndarray, cfg: EstimationConfig) -> tuple[np.ndarray, int]:
    bad = lam <= 0
    return np.where(bad, cfg.lambda_floor, lam), int(bad.sum())


def _score_split(mf: ModelFit, test: np.ndarray, cfg: EstimationConfig
                 ) -> tuple[float, int, int, int, bool]:
    """(loglik, n_test, n_unseen, n_floor, ok); ``test`` flags the rows of ``mf.prep``."""
    if mf.ql1 is None:
        fit = fit_precision(mf.prep, np.flatnonzero(~test), cfg=cfg, start=mf.fit,
                            solver=cfg.heldout_solver)
        if not fit.ok:
            return math.nan, 0, 0, 0, False
        pos = np.flatnonzero(test)
        lam, known = fit.predict_rows(pos)
        lam, floor = _floored(lam[known], cfg)
        ll = exp_loglik(lam, mf.prep.y[pos][known])
        return float(ll.sum()), int(known.sum()), int((~known).sum()), floor, True
    p0, p1 = mf.pairing
    pair_test = test[p1]
    ql1 = fit_ql1(mf.prep_l0, mf.prep, cfg, mf.pairing, np.flatnonzero(~pair_test), mf.ql1,
                  cfg.heldout_solver)
    if not ql1.ok:
        return math.nan, 0, 0, 0, False
    t0, t1 = p0[pair_test], p1[pair_test]
    lam0, k0 = ql1.level0.predict_rows(t0)
    lam1, k1 = ql1.level1.predict_rows(t1)
    known = k0 & k1
    lam0, f0 = _floored(lam0[known], cfg)
    lam1, f1 = _floored(lam1[known], cfg)
    ll = ql1.predict_loglik(lam0, mf.prep_l0.y[t0][known], lam1, mf.prep.y[t1][known])
    return float(ll.sum()), int(known.sum()), int((~known).sum()), max(f0, f1), True


# ----------------------------------------------------------------------------- tables

def lambda_table(fits: dict[str, ModelFit], held: pd.DataFrame | None = None,
                 cfg: EstimationConfig = EstimationConfig()) -> pd.DataFrame:
    """One row per model (the ``lambda.csv`` of a run): first model, lambda, se, aic, n,
    zeros, aic_per_1000 (lambda/se = the ``cfg.headline``; AIC/1000 is the paper's unit), then
    the details: both headlines (``lambda_mle``, ``lambda_pooled``), the Ql1 mixture, counts,
    the merged rare levels, notes and the held-out summary."""
    out = []
    for name, mf in fits.items():
        mle, pooled = mf.headline("mle"), mf.headline("pooled")
        lam, se = pooled if cfg.headline == "pooled" else mle
        alpha, lam0 = mf.mixture(cfg.headline)
        row = {"model": name, "lambda": lam, "se": se, "aic": mf.aic, "n": mf.fit.n,
               "zeros": mf.prep.zeros, "aic_per_1000": mf.aic / 1000.0,
               "loglik": mf.loglik, "k": mf.rank,
               "lambda_median": float(np.median(mf.fit.lam)) if mf.fit.ok and mf.fit.n
               else math.nan, "zero_cells": zero_cells(mf.fit),
               "metamodel": mf.model.metamodel, "g1": mf.model.g1 or "",
               "g2": mf.model.g2 or "", "sampling": mf.model.sampling,
               "alpha": alpha, "lambda_l0": lam0,
               "zeros_l0": mf.prep_l0.zeros if mf.prep_l0 is not None else 0,
               "no_solution": mf.prep.counts["no_solution"],
               "nan_factor": mf.prep.counts["nan_factor"],
               "zero_dropped": mf.prep.counts["zero_dropped"],
               "factors": " + ".join(mf.fit.coding.factors),
               "fallback": mf.fit.fallback, "headline": cfg.headline,
               "lambda_mle": mle[0], "se_mle": mle[1],
               "lambda_pooled": pooled[0], "se_pooled": pooled[1],
               "alpha_glm": mf.ql1.alpha if mf.ql1 is not None else math.nan,
               "merged_levels": merged_levels(mf), "notes": mf.notes()}
        if held is not None:
            mine = held.loc[(held["model"] == name) & held["ok"], "loglik"]
            row["heldout_mean"] = float(mine.mean()) if len(mine) else math.nan
            row["heldout_sd"] = float(mine.std(ddof=1)) if len(mine) > 1 else math.nan
        out.append(row)
    return pd.DataFrame(out)


def merged_levels(mf: ModelFit) -> str:
    """The rare levels merged before the model's GLM(s): ``FACTOR=level(n)>into``, "; "-joined
    (level-0 column of Ql1 prefixed ``l0:`` where it differs)."""
    own = [f"{f}={lv}({n})>{into}" for f, lv, into, n in mf.prep.merged]
    l0 = [f"l0:{f}={lv}({n})>{into}" for f, lv, into, n in
          (mf.prep_l0.merged if mf.prep_l0 is not None else ())
          if (f, lv, into, n) not in mf.prep.merged]
    return "; ".join(own + l0)


def zero_cells(fit: PrecisionFit) -> int:
    """Design cells (factor combinations of the fitted model) whose errors are all zero: their
    lambda is 1 / mean of the zero replacements (~1e7 with the default policy), which would
    dominate the ``pooled`` headline (a mean over rows); rare levels are merged against it."""
    if not fit.ok or fit.n == 0:
        return 0
    cells, inverse = design_cells(fit)
    nonzero = np.bincount(inverse, weights=(~fit.prep.is_zero[fit.positions]).astype(float),
                          minlength=len(cells))
    return int(np.sum(nonzero == 0))


def lambda_by_factor(fits: dict[str, ModelFit]) -> pd.DataFrame:
    """Mean fitted lambda per state-factor level (rows) per model (columns), each factor in
    isolation (tables ``tab:x_l_table1/2``); ``n`` counts the fitted rows at that level (the
    largest count over the models: models without a solution in some games fit fewer).

    Levels with fewer than ``min_cell_rows`` rows were merged into the factor's most frequent
    level before the fit (``lambda.csv``'s ``merged_levels``): their rows count, and their
    fitted lambda is averaged, under that level, so a rare level never gets a row of its own
    in this table nor in the recorder's ``by_state`` (built from it); only a factor's most
    frequent level can have fewer rows."""
    records: dict[tuple[str, str], dict] = {}
    for name, mf in fits.items():
        lam = pd.Series(mf.fit.lam, index=mf.fit.index)
        frame = mf.fit.factor_frame()
        for f in FACTORS:
            if f not in frame.columns or not mf.fit.ok:
                continue
            means = lam.groupby(frame[f].to_numpy()).agg(["mean", "size"])
            for level, (mean, size) in means.iterrows():
                rec = records.setdefault((f, level), {"factor": f, "level": level, "n": 0})
                rec["n"] = max(rec["n"], int(size))
                rec[name] = float(mean)
    order = {f: k for k, f in enumerate(FACTORS)}
    keys = sorted(records, key=lambda fl: (order[fl[0]], fl[1]))
    return pd.DataFrame([records[k] for k in keys],
                        columns=["factor", "level", "n"] + list(fits))
