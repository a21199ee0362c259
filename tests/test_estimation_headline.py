"""Headline lambda, SE at the estimate, rare-level merging and RQ3 in lambda units
(DESIGN.md 10; issue 10 deliverables 5, 6, 9).

* the headline is the intercept-only maximum likelihood rate n / sum eps with SE
  lambda / sqrt(n) (hand-checkable), the authors' pooled mean is the ``pooled`` option;
* the covariance of both GLM solvers equals the inverse Fisher information computed here
  independently, row by row, at the estimate (1e-7 relative);
* a rare all-zero level is merged (brute-force property of ``merge_rare_levels``) and no longer
  drives lambda to ~1e5, on synthetic data and on the EP0 window 100..200 s where it did;
* RQ3: Delta lambda of synthetic exponential errors is recovered within its 95 % CI, equals
  the closed form, and the rank tests run on the errors;
(the report's AIC/1000 and "Paper vs here" rows are tested in ``test_estimation``).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats as sps

from hiergame_planner.estimation import (EstimationConfig, delta_lambda, fit_model, fit_models,
                                         fit_precision, lambda_by_factor, lambda_table,
                                         prepare_errors, rq3)
from hiergame_planner.estimation.errors import ErrorTable
from hiergame_planner.estimation.config import EstimationError
from hiergame_planner.estimation.evaluation import (RunningLambdas, fit_rate, registry_order,
                                                   running_lambdas)
from hiergame_planner.estimation.precision import gamma_family, level_codes, merge_rare_levels
from hiergame_planner.estimation.rq3 import RQ3_COLUMNS, RQ3_GROUPS
from hiergame_planner.models import MODELS

from shared_data import EP0, require_ep0
from test_estimation import factor_frame, table_of, true_lambda

MODEL = "QlkR:MX_S(1)"


@pytest.fixture(scope="module")
def simulated():
    rng = np.random.default_rng(21)
    frame = factor_frame(3000, rng)
    frame["error"] = rng.exponential(1.0 / true_lambda(frame))
    frame.loc[frame.index[::7], "error"] = 0.0  # scattered exact zeros
    return table_of(frame)


# ------------------------------------------------------------------------------ headline

def test_headline_is_the_ml_rate_over_all_rows():
    frame = table_of(factor_frame(4, np.random.default_rng(0)))
    frame["error"] = [0.1, 0.2, 0.3, 0.4]  # lambda = 4 / 1.0, SE = 4 / sqrt(4)
    row = lambda_table(fit_models(ErrorTable(frame, pd.DataFrame(), {}))).iloc[0]
    assert row["lambda"] == pytest.approx(4.0) and row["se"] == pytest.approx(2.0)
    assert row["headline"] == "mle" and row["n"] == 4 and row["zeros"] == 0


def test_headline_counts_zeros_and_matches_statsmodels_intercept_only(simulated):
    mf = fit_model(simulated, MODEL)
    lam, se = mf.headline()
    y = mf.prep.y
    assert lam == pytest.approx(len(y) / y.sum(), rel=1e-12)
    assert se == pytest.approx(lam / math.sqrt(len(y)), rel=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # DomainWarning of the inverse link
        res = smf.glm("error ~ 1", pd.DataFrame({"error": y}),
                      family=gamma_family()).fit(scale=1.0)
    assert float(res.params.iloc[0]) == pytest.approx(lam, rel=1e-8)
    table = lambda_table({MODEL: mf})
    assert table["zeros"].iloc[0] == int((simulated["error"] == 0).sum()) > 0
    assert list(table.columns[:7]) == ["model", "lambda", "se", "aic", "n", "zeros",
                                       "aic_per_1000"]
    assert table["aic_per_1000"].iloc[0] == pytest.approx(table["aic"].iloc[0] / 1000.0)


def test_pooled_option_is_the_mean_of_fitted_lambdas(simulated):
    cfg = EstimationConfig(headline="pooled")
    mf = fit_model(simulated, MODEL, cfg)
    row = lambda_table({MODEL: mf}, cfg=cfg).iloc[0]
    assert row["lambda"] == pytest.approx(float(np.mean(mf.fit.lam)), rel=1e-12)
    assert row["lambda_pooled"] == row["lambda"] and row["lambda_mle"] != row["lambda"]


def test_ql1_headline_is_the_level1_rate_with_its_mixture_alpha():
    rng = np.random.default_rng(4)
    frame = factor_frame(3000, rng)
    level0 = rng.random(3000) < 0.4
    frame["error_l0"] = np.where(level0, rng.exponential(1 / 40, 3000), rng.exponential(2, 3000))
    frame["error"] = np.where(level0, rng.exponential(2, 3000), rng.exponential(1 / 25, 3000))
    mf = fit_model(table_of(frame, "Ql1:MX_S(1)"), "Ql1:MX_S(1)")
    row = lambda_table({"Ql1:MX_S(1)": mf}).iloc[0]
    y1, y0 = mf.prep.y, mf.prep_l0.y
    assert row["lambda"] == pytest.approx(len(y1) / y1.sum())
    assert row["lambda_l0"] == pytest.approx(len(y0) / y0.sum())
    assert 0.0 <= row["alpha"] <= 1.0 and row["alpha"] == mf.ql1_rate.alpha
    assert row["alpha_glm"] == mf.ql1.alpha


def test_running_lambdas_are_the_final_headline_without_the_factor_glms():
    """The recorder's running summaries (issue 15) use ``fit_rate``, the part of ``fit_model``
    behind the ``mle`` headline: on the same rows they equal ``lambda_table``'s lambda, se, n
    and zeros, for an ordinary model and for Ql1, in registry order, on every prefix."""
    rng = np.random.default_rng(5)
    frame = factor_frame(400, rng)
    frame["error"] = rng.exponential(0.5, 400)
    frame.loc[frame.index[::5], "error"] = 0.0
    frame["error_l0"] = rng.exponential(2.0, 400)
    ql1 = table_of(frame, "Ql1:MX_S(1)")
    both = pd.concat([ql1, table_of(frame, MODEL)], ignore_index=True)
    both = both.iloc[np.argsort(np.tile(np.arange(400), 2), kind="stable")]  # interleaved
    for stop in (40, 401, 800):
        rows = both.iloc[:stop]
        running = running_lambdas(rows)
        final = lambda_table(fit_models(ErrorTable(rows, pd.DataFrame(), {}),
                                        models=list(running["model"])))
        assert list(running["model"]) == registry_order([MODEL, "Ql1:MX_S(1)"])
        for got, want in zip(running.to_dict("records"), final.to_dict("records")):
            assert got["model"] == want["model"]
            assert (got["lambda"], got["se"]) == (want["lambda"], want["se"])
            assert (got["n"], got["zeros"]) == (want["n"], want["zeros"]) and got["n"] > 0
    y = fit_rate(both.iloc[:40][both.iloc[:40]["model"] == MODEL], MODEL).prep.y
    assert running_lambdas(both.iloc[:40]).set_index("model").loc[MODEL, "lambda"] == \
        pytest.approx(len(y) / y.sum(), rel=1e-12)


def _running_rows(n: int = 300) -> pd.DataFrame:
    """Interleaved rows of three models (an ordinary one, Ql1 and one the registry lists
    first), with exact zeros, rows without a solution (NaN error, NaN level-0 error) and
    rows with a NaN factor."""
    rng = np.random.default_rng(9)
    frame = factor_frame(n, rng)
    frame["error"] = rng.exponential(0.5, n)
    frame.loc[frame.index[::5], "error"] = 0.0
    frame.loc[frame.index[3::11], "error"] = math.nan
    frame["error_l0"] = rng.exponential(2.0, n)
    frame.loc[frame.index[::4], "error_l0"] = 0.0
    frame.loc[frame.index[2::9], "error_l0"] = math.nan
    frame.loc[frame.index[1::13], "SPEED"] = None
    names = ["Ql1:MX_S(1)", MODEL, "PNE-QE_S(1)"]
    parts = pd.concat([table_of(frame, m) for m in names], ignore_index=True)
    return parts.iloc[np.argsort(np.tile(np.arange(n), len(names)), kind="stable")
                      ].reset_index(drop=True)


@pytest.mark.parametrize("cfg", [EstimationConfig(), EstimationConfig(zero_policy="epsilon"),
                                 EstimationConfig(zero_policy="drop"),
                                 EstimationConfig(ql1_method="em"),
                                 EstimationConfig(seed=3, zero_high=0.5)])
def test_running_lambdas_extended_block_by_block_equal_the_refit(cfg):
    """``RunningLambdas`` (the recorder's running summaries) fed blocks of rows equals
    ``running_lambdas`` of every row so far, exactly (every float bit, NaN where no row is
    usable), after each block, for every zero policy and the EM (which refits)."""
    rows = _running_rows()
    running = RunningLambdas(cfg)
    assert running.table().equals(running_lambdas(rows.iloc[:0], cfg))
    for start, stop in [(0, 1), (1, 2), (2, 40), (40, 41), (41, 500), (500, 900)]:
        running.extend(rows.iloc[start:stop].reset_index(drop=True))
        got, want = running.table(), running_lambdas(rows.iloc[:stop], cfg)
        pd.testing.assert_frame_equal(got, want, check_exact=True)
        assert [type(v) for v in got.iloc[0]] == [type(v) for v in want.iloc[0]]
    assert running.rows == len(rows) and (got["n"] > 0).all()
    assert got.loc[got["model"] == MODEL, "zeros"].item() > 0


@pytest.mark.parametrize("value, what", [(math.inf, "infinite"), (-1.0, "negative"),
                                         ("x", "non-numeric")])
@pytest.mark.parametrize("column, at", [("error", [70, 95]), ("error_l0", [69, 96])])
def test_running_lambdas_raise_what_running_lambdas_raises(value, what, column, at):
    """A bad error (infinite, negative, non-numeric; Ql1's level-0 column too) in a later
    block: the same ``EstimationError``, naming the same rows, as ``running_lambdas`` of all
    the rows."""
    rows = _running_rows(60).astype({column: object})
    rows.loc[at, column] = value
    running = RunningLambdas()
    running.extend(rows.iloc[:50])
    running.extend(rows.iloc[50:].reset_index(drop=True))
    with pytest.raises(EstimationError) as want:
        running_lambdas(rows)
    with pytest.raises(EstimationError) as got:
        running.table()
    assert str(got.value) == str(want.value) and what in str(got.value)


# ------------------------------------------------------------------ SE at the estimate

@pytest.mark.parametrize("solver", ["statsmodels", "newton"])
def test_cov_is_the_inverse_fisher_information_at_the_estimate(simulated, solver):
    prep = prepare_errors(simulated, "error", EstimationConfig(), MODEL)
    fit = fit_precision(prep, solver=solver)
    assert fit.ok and fit.solver == solver and not fit.fallback
    x, _ = fit.coding.matrix(prep.codes)  # one design row per error row, not per cell
    eta = x @ fit.params
    fisher = x.T @ (x / eta[:, None] ** 2)
    expected = np.linalg.inv(fisher)
    scale = np.sqrt(np.outer(np.diag(expected), np.diag(expected)))
    assert np.max(np.abs(fit.cov - expected) / scale) < 1e-7
    assert np.allclose(fit.se, np.sqrt(np.einsum("ij,jk,ik->i", x, expected, x)), rtol=1e-7)


# ------------------------------------------------------------------------- rare levels

@given(st.lists(st.sampled_from("abcdefg"), min_size=1, max_size=60),
       st.integers(min_value=1, max_value=12))
def test_merge_rare_levels_against_brute_force(values, min_rows):
    out, merged = merge_rare_levels(pd.Series(values), min_rows)
    counts = {v: values.count(v) for v in sorted(set(values))}
    target = max(counts, key=lambda v: (counts[v], -ord(v)))
    rare = {v for v, n in counts.items() if n < min_rows and v != target}
    assert merged == sorted((v, target, counts[v]) for v in rare)
    assert list(out) == [target if v in rare else v for v in values]


@given(st.lists(st.sampled_from(["a", "b", "B", "c d", "10", "9", "=0", "<=2"]), max_size=60),
       st.integers(min_value=1, max_value=12))
def test_level_codes_are_merge_rare_levels_then_categorical(values, min_rows):
    """What ``prepare_errors`` codes a factor with equals ``merge_rare_levels`` followed by
    ``pd.Categorical``: the same levels, codes and merged levels."""
    out, merged = merge_rare_levels(pd.Series(values, dtype=object), min_rows)
    cat = pd.Categorical(out)
    levels, codes, rare = level_codes(np.array(values, dtype=object), min_rows)
    assert levels == tuple(str(c) for c in cat.categories)
    assert codes.tolist() == cat.codes.tolist() and rare == merged


def rare_zero_frame(n: int = 300) -> pd.DataFrame:
    """Errors where two rows sit alone at SPEED=HIGH with errors exactly 0."""
    rng = np.random.default_rng(9)
    frame = factor_frame(n, rng)
    frame["error"] = rng.exponential(1.0 / true_lambda(frame))
    frame.loc[[3, 4], "SPEED"] = "HIGH"
    frame.loc[[3, 4], "error"] = 0.0
    return table_of(frame)


def test_rare_all_zero_level_is_merged_and_drives_no_summary():
    frame = rare_zero_frame()
    table = ErrorTable(frame, pd.DataFrame(), {})
    unmerged = EstimationConfig(min_cell_rows=1, headline="pooled")
    old = lambda_table(fit_models(table, unmerged), cfg=unmerged).iloc[0]
    assert old["lambda"] > 1e4  # the fragility: 1 / mean of two zero replacements, averaged
    fits = fit_models(table)
    row = lambda_table(fits).iloc[0]
    speed = frame["SPEED"].value_counts()
    target = speed.index[0]
    assert fits[MODEL].prep.merged == (("SPEED", "HIGH", target, 2),)
    assert row["merged_levels"] == f"SPEED=HIGH(2)>{target}"
    assert row["lambda"] < 100 and row["lambda_pooled"] < 100
    by = lambda_by_factor(fits)
    assert "HIGH" not in set(by.loc[by["factor"] == "SPEED", "level"])
    assert by.loc[(by["factor"] == "SPEED") & (by["level"] == target), "n"].iloc[0] == \
        speed[target] + 2
    codes = fits[MODEL].prep.encode(frame.loc[[3]])
    assert fits[MODEL].prep.levels[2][codes[0, 2]] == target


def test_fragile_ep0_window_is_robust_now():
    """EP0 100..200 s with speed-rule labels: a 3-row RELEV_VEHICLE level with all-zero cells
    drove the old headline (pooled mean, nothing merged) to ~1e5 for every model."""
    require_ep0()
    from hiergame_planner.config import Config
    from hiergame_planner.estimation.pipeline import errors_from_recording
    from hiergame_planner.models import get
    from hiergame_planner.scene.lanelet_map import IntersectionMap
    from hiergame_data.catalog import open_dataset
    import dataclasses

    core = Config()
    recording = open_dataset(f"interaction:{EP0}")
    imap = IntersectionMap.load(recording.map_path, dataclasses.replace(
        core.map, origin=tuple(recording.map_origin)))
    # the fragile cell arose with the old speed-rule labels (the nearest labels give other data)
    builder = dataclasses.replace(core.builder, start=100.0, end=200.0, labels=dataclasses.replace(
        core.builder.labels, method="speed-rule"))
    table = errors_from_recording(recording, imap, builder, (get(MODEL),), core.estimation, core)
    old_cfg = EstimationConfig(min_cell_rows=1, headline="pooled")
    old = lambda_table(fit_models(table, old_cfg), cfg=old_cfg).iloc[0]
    new = lambda_table(fit_models(table)).iloc[0]
    assert old["lambda"] > 1e4 and old["zero_cells"] >= 1
    assert "RELEV_VEHICLE=>2(3)><=2" in new["merged_levels"]
    assert 5.0 < new["lambda"] < 100.0 and 5.0 < new["lambda_pooled"] < 100.0
    assert new["lambda"] == pytest.approx(new["n"] / fit_model(
        table.model_rows(MODEL), MODEL).prep.y.sum())


# -------------------------------------------------------------------------------- RQ3

def rq3_table(n: int, lam_mx: float, lam_mm: float, seed: int = 13) -> ErrorTable:
    """Every G2 model's errors exponential with rate lam_mx (MX) or lam_mm (MM)."""
    rng = np.random.default_rng(seed)
    frames = []
    for model in MODELS:
        if model.g2 is None:
            continue
        frame = factor_frame(n, rng)
        frame["error"] = rng.exponential(1.0 / (lam_mx if model.g2 == "MX" else lam_mm), n)
        frame["error_l0"] = rng.exponential(0.5, n)
        frames.append(table_of(frame, model.name))
    return ErrorTable(pd.concat(frames, ignore_index=True), pd.DataFrame(), {})


def test_rq3_recovers_delta_lambda_in_lambda_units():
    result = rq3(fit_models(rq3_table(1500, 25.0, 20.0)))
    assert list(result.table.columns) == list(RQ3_COLUMNS)
    detail = result.detail.set_index("group")
    assert len(detail) == 3 * len(RQ3_GROUPS)
    pooled = detail[detail["sampling"] == "pooled"]
    assert list(pooled["g1_group"]) == list(RQ3_GROUPS)
    assert list(pooled.index) == [f"{g}/pooled" for g in RQ3_GROUPS]
    inside = (pooled["ci_low"] <= 5.0) & (5.0 <= pooled["ci_high"])  # the 95 % Wald CI
    assert inside.sum() >= 5  # P(2+ of 6 outside) = 3 %; seeded, so deterministic
    assert ((pooled["delta_lambda"] - 5.0).abs() <= 2.576 * pooled["se"]).all()  # 99 %
    assert (pooled["ci_low"] > 0).all() and (pooled["p_value"] < 1e-3).all()
    # SE ~ sqrt(25^2 + 20^2) / sqrt(3000) ~ 0.58: +5 is a lambda difference, not a percentage
    assert pooled["se"].between(0.4, 0.8).all()


def test_rq3_equals_the_closed_form_and_tests_the_errors():
    table = rq3_table(200, 30.0, 30.0, seed=2)
    fits = fit_models(table)
    detail = rq3(fits).detail.set_index("group")
    mx, mm = fits["Ql0:MX:MX_S(1+B)"].prep, fits["Ql0:MX:MM_S(1+B)"].prep
    l_mx, l_mm = len(mx.y) / mx.y.sum(), len(mm.y) / mm.y.sum()
    row = detail.loc["Ql0:MX/S(1+B)"]
    assert row["delta_lambda"] == pytest.approx(l_mx - l_mm, rel=1e-8)
    assert row["se"] == pytest.approx(math.sqrt(l_mx ** 2 / len(mx.y) + l_mm ** 2 / len(mm.y)),
                                      rel=1e-7)
    assert row["p_value"] == pytest.approx(2 * sps.norm.sf(abs(row["delta_lambda"] / row["se"])))
    assert row["kw_p_errors"] == pytest.approx(sps.kruskal(mx.raw, mm.raw).pvalue)
    est = delta_lambda(mx.y, mm.y)
    assert est.delta == pytest.approx(row["delta_lambda"])
