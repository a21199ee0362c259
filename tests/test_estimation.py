"""Estimation and evaluation (paper "Estimation of game parameters", DESIGN.md 10).

Recovery: errors simulated from known per-state lambdas are fitted back within their
confidence intervals, a simulated Ql1 mixture gives alpha back.  Equivalence: lambda, its SE,
the log-likelihood and AIC equal a direct statsmodels formula-API fit; the held-out sum is the
paper's formula on a hand example.  Robustness: all-zero errors, single-level factors, one
game, NaN factors, negative errors.  Plus the errors table from really solved games, the
baselines, confusion matrices, Kruskal-Wallis / Dunn and byte-identical report files.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from scipy import stats as sps

from hiergame_planner import solution_concepts as sc
from hiergame_planner.examples import illustrative_games
from hiergame_planner.models import BY_NAME, MODELS, S1_MODELS
from hiergame_planner.report import safe_name, write_report, write_tables
from hiergame_planner.report_paper import paper_vs_here
from hiergame_planner.report_worker import WORKER_FIGURES, FigureWorker
from hiergame_planner.estimation import (
    BASELINES, FACTORS, EstimationConfig, EstimationError, GameRecord, dunn, errors_table,
    exp_loglik, fit_alpha, fit_model, fit_models, fit_precision,
    heldout, kruskal, lambda_by_factor, lambda_table, prepare_errors, rq3, split_games)
from hiergame_planner.estimation.errors import ErrorTable, map_by_kind, read_errors_csv
from hiergame_planner.estimation.precision import Coding, gamma_family
from hiergame_planner.estimation.results import evaluate_table
from hiergame_planner.estimation.stats import adjust
from hiergame_planner.spec import Manoeuvre, ManoeuvreKind, Mode

CFG = EstimationConfig()
Z99 = 2.576


def factor_frame(n: int, rng: np.random.Generator, **fixed) -> pd.DataFrame:
    """n rows of random state factors (``fixed`` pins factors to one level)."""
    levels = {"SEGMENT": ["prep-left-turn", "exec-left-turn", "OTHER LANES"],
              "NEXT_CHANGE": ["NA"], "SPEED": ["LOW", "MEDIUM"], "PEDESTRIAN": ["N", "Y"],
              "RELEV_VEHICLE": ["=0", "<=2", ">2"]}
    levels.update({k: [v] for k, v in fixed.items()})
    return pd.DataFrame({f: rng.choice(levels[f], n) for f in FACTORS})


def true_lambda(frame: pd.DataFrame) -> np.ndarray:
    """Per-state lambda, additive on the inverse-mean scale (the GLM's linear predictor)."""
    return (8.0 + 12.0 * (frame["SEGMENT"] == "OTHER LANES") + 5.0 * (frame["SEGMENT"] ==
            "exec-left-turn") + 6.0 * (frame["SPEED"] == "MEDIUM") + 3.0 *
            (frame["PEDESTRIAN"] == "Y") + 4.0 * (frame["RELEV_VEHICLE"] == ">2")).to_numpy()


def table_of(frame: pd.DataFrame, model: str = "QlkR:MX_S(1)") -> pd.DataFrame:
    """An errors-table slice for one model (one game per row)."""
    out = frame.copy()
    out.insert(0, "model", model)
    out.insert(0, "game_id", [f"g{k:05d}" for k in range(len(frame))])
    return out


@pytest.fixture(scope="module")
def simulated():
    rng = np.random.default_rng(11)
    frame = factor_frame(4000, rng)
    frame["error"] = rng.exponential(1.0 / true_lambda(frame))
    return table_of(frame)


# ------------------------------------------------------------------------------ recovery

def test_lambda_recovered_within_confidence_intervals(simulated):
    fit = fit_model(simulated, "QlkR:MX_S(1)").fit
    lam_true = true_lambda(fit.factor_frame())
    assert fit.ok and not fit.fallback and fit.solver == "statsmodels"
    assert fit.dropped_factors == {"NEXT_CHANGE": "single level 'NA'"}
    assert np.all(np.abs(fit.lam - lam_true) <= Z99 * fit.se)
    cells = pd.DataFrame({"lam": fit.lam, "se": fit.se, "true": lam_true}).drop_duplicates()
    assert len(cells) == 3 * 2 * 2 * 3
    mean, se = fit.mean_lambda()
    assert abs(mean - lam_true.mean()) <= Z99 * se
    assert fit.zeros == 0 and fit.n == 4000


def test_ql1_alpha_recovered():
    rng = np.random.default_rng(5)
    n, alpha, far = 4000, 0.3, 0.5
    frame = factor_frame(n, rng, PEDESTRIAN="N", RELEV_VEHICLE="=0")
    lam0 = np.where(frame["SEGMENT"] == "OTHER LANES", 30.0, 20.0)
    lam1 = np.where(frame["SPEED"] == "MEDIUM", 60.0, 40.0)
    level0 = rng.random(n) < alpha
    frame["error_l0"] = np.where(level0, rng.exponential(1 / lam0), rng.exponential(1 / far, n))
    frame["error"] = np.where(level0, rng.exponential(1 / far, n), rng.exponential(1 / lam1))
    a_true, _ = fit_alpha(exp_loglik(lam0, frame["error_l0"]), exp_loglik(lam1, frame["error"]))
    assert abs(a_true - alpha) < 0.05
    em = fit_model(table_of(frame, "Ql1:MX_S(1)"), "Ql1:MX_S(1)",
                   EstimationConfig(ql1_method="em"))
    assert abs(em.ql1.alpha - alpha) < 0.05 and em.ql1.iterations > 0
    assert abs(em.ql1.level1.mean_lambda()[0] - lam1.mean()) < 0.1 * lam1.mean()
    paper = fit_model(table_of(frame, "Ql1:MX_S(1)"), "Ql1:MX_S(1)")
    assert 0.0 <= paper.ql1.alpha <= 1.0 and paper.ql1.loglik <= em.ql1.loglik
    assert paper.aic == pytest.approx(-2 * paper.ql1.loglik + 2 * paper.ql1.rank)


def test_fit_alpha_end_points_and_concavity():
    rng = np.random.default_rng(0)
    eps = rng.exponential(0.1, 500)
    good, bad = exp_loglik(10.0, eps), exp_loglik(0.1, eps)
    assert fit_alpha(good, bad)[0] == 1.0
    assert fit_alpha(bad, good)[0] == 0.0
    assert math.isnan(fit_alpha(np.empty(0), np.empty(0))[0])


# --------------------------------------------------------------------------- equivalence

def test_lambda_equals_direct_statsmodels_formula_fit(simulated):
    fit = fit_model(simulated, "QlkR:MX_S(1)").fit
    data = simulated.loc[fit.index].copy()
    data["error"] = fit.y
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # DomainWarning of the inverse link; IRLS start
        res = smf.glm(fit.formula, data, family=gamma_family()).fit(scale=1.0)
        pred = res.get_prediction(data).summary_frame()
    assert fit.formula == "error ~ C(SEGMENT) + C(SPEED) + C(PEDESTRIAN) + C(RELEV_VEHICLE)"
    assert list(res.params.index) == list(fit.coding.columns)
    np.testing.assert_allclose(fit.lam, 1.0 / pred["mean"], rtol=1e-9)
    np.testing.assert_allclose(fit.se, pred["mean_se"] / pred["mean"] ** 2, rtol=1e-7)
    assert fit.loglik == pytest.approx(res.llf, rel=1e-9)
    assert fit.aic == pytest.approx(res.aic, rel=1e-9)
    assert fit.rank == len(res.params)
    lam_new, _, known = fit.predict(data.iloc[:5])
    np.testing.assert_allclose(lam_new, fit.lam[:5], rtol=1e-12)
    assert known.all()


def test_newton_and_statsmodels_agree(simulated):
    prep = prepare_errors(simulated, "error", CFG, "QlkR:MX_S(1)")
    a = fit_precision(prep, np.arange(0, 4000, 2), solver="statsmodels")
    b = fit_precision(prep, np.arange(0, 4000, 2), solver="newton")
    assert (a.solver, b.solver) == ("statsmodels", "newton")
    np.testing.assert_allclose(a.lam, b.lam, rtol=1e-8)
    np.testing.assert_allclose(a.se, b.se, rtol=1e-6)
    assert a.loglik == pytest.approx(b.loglik, rel=1e-10)


def test_heldout_is_the_papers_formula_on_a_hand_example():
    assert exp_loglik(2.0, 0.5) == pytest.approx(math.log(2.0) - 1.0)
    errors = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]
    frame = table_of(factor_frame(8, np.random.default_rng(0), SEGMENT="OTHER LANES",
                                  SPEED="LOW", PEDESTRIAN="N", RELEV_VEHICLE="=0"))
    frame["error"], frame["error_l0"] = errors, math.nan
    table = ErrorTable(frame, pd.DataFrame(), {})
    cfg = EstimationConfig(splits=3, seed=4)
    held = heldout(table, fit_models(table, cfg), cfg)
    tests = split_games(frame["game_id"], cfg)
    assert len(held) == 3 and all(len(t) == 2 for t in tests)
    for k, test in enumerate(tests):
        is_test = frame["game_id"].isin(test)
        lam = 1.0 / frame.loc[~is_test, "error"].mean()  # intercept-only: lambda = 1 / mean
        expected = np.sum(np.log(lam * np.exp(-lam * frame.loc[is_test, "error"])))
        assert held.loc[k, "loglik"] == pytest.approx(expected, rel=1e-12)
        assert held.loc[k, "n_test"] == 2 and held.loc[k, "n_unseen"] == 0
    assert split_games(frame["game_id"], cfg)[1].tolist() == tests[1].tolist()


def test_unseen_test_levels_are_counted_not_scored():
    rng = np.random.default_rng(3)
    frame = factor_frame(200, rng, SPEED="LOW", PEDESTRIAN="N", RELEV_VEHICLE="=0")
    frame.loc[0, "SPEED"] = "HIGH"  # one game at a level only it has
    frame["error"], frame["error_l0"] = rng.exponential(0.1, 200), math.nan
    table = ErrorTable(table_of(frame), pd.DataFrame(), {})
    cfg = EstimationConfig(splits=12, min_cell_rows=1)  # keep the 1-row level unmerged
    held = heldout(table, fit_models(table, cfg), cfg)
    in_test = [("g00000" in set(t)) for t in split_games(table.errors["game_id"], cfg)]
    assert held["n_unseen"].tolist() == [int(x) for x in in_test]
    assert (held["n_test"] + held["n_unseen"] == 50).all() and held["ok"].all()


# ---------------------------------------------------------------------------- robustness

def test_all_zero_errors_replace_epsilon_and_drop():
    frame = table_of(factor_frame(30, np.random.default_rng(1)))
    frame["error"] = 0.0
    fit = fit_model(frame, "QlkR:MX_S(1)").fit
    assert fit.ok and fit.zeros == 30 and np.isfinite(fit.lam).all()
    assert any("all errors are zero" in n for n in fit.notes)
    assert 1e7 <= fit.mean_lambda()[0] <= 1e9  # 1 / mean of uniform(1e-9, 1e-7) draws
    eps = fit_model(frame, "QlkR:MX_S(1)", EstimationConfig(zero_policy="epsilon")).fit
    assert np.allclose(eps.y, 1e-9)
    dropped = fit_model(frame, "QlkR:MX_S(1)", EstimationConfig(zero_policy="drop"))
    assert not dropped.ok and dropped.prep.counts["zero_dropped"] == 30
    row = lambda_table({"QlkR:MX_S(1)": dropped}).iloc[0]
    assert math.isnan(row["lambda"]) and row["zeros"] == 30 and "no rows" in row["notes"]


def test_zero_replacement_is_seeded_and_independent_of_other_models():
    frame = table_of(factor_frame(50, np.random.default_rng(2)))
    frame["error"] = np.where(np.arange(50) % 3 == 0, 0.0, 0.05)
    a = prepare_errors(frame, "error", CFG, "QlkR:MX_S(1)")
    b = prepare_errors(frame, "error", CFG, "QlkR:MX_S(1)")
    c = prepare_errors(frame, "error", EstimationConfig(seed=1), "QlkR:MX_S(1)")
    assert np.array_equal(a.y, b.y) and not np.array_equal(a.y, c.y)
    assert a.zeros == 17 and np.all((a.y[a.is_zero] >= 1e-9) & (a.y[a.is_zero] <= 1e-7))


def test_single_level_factors_and_one_game():
    frame = table_of(factor_frame(1, np.random.default_rng(0)))
    frame["error"] = 0.25
    mf = fit_model(frame, "Ql0:MX_S(1)")
    assert mf.ok and mf.fit.formula == "error ~ 1" and mf.fit.solver == "closed form"
    assert mf.fit.lam[0] == pytest.approx(4.0) and mf.fit.se[0] == pytest.approx(4.0)
    assert set(mf.fit.dropped_factors) == set(FACTORS)
    table = ErrorTable(frame.assign(error_l0=math.nan), pd.DataFrame(), {})
    assert heldout(table, {"Ql0:MX_S(1)": mf}, CFG).empty


def test_nan_factor_rows_are_dropped_and_counted(simulated):
    frame = simulated.head(300).copy()
    frame.loc[frame.index[:7], "SPEED"] = None
    frame.loc[frame.index[7:9], "error"] = math.nan  # no solution
    fit = fit_model(frame, "QlkR:MX_S(1)").fit
    assert fit.n == 291 and fit.prep.counts["nan_factor"] == 7
    assert fit.prep.counts["no_solution"] == 2
    assert any("NaN in ['SPEED']" in n for n in fit.notes)


def test_bad_errors_give_clear_messages(simulated):
    frame = simulated.head(20).copy()
    frame.loc[frame.index[3], "error"] = -0.5
    with pytest.raises(EstimationError, match="negative errors in 'error' at rows \\[3\\]"):
        fit_model(frame, "QlkR:MX_S(1)")
    with pytest.raises(EstimationError, match="unknown model 'nope'"):
        fit_model(simulated.head(5), "nope")
    with pytest.raises(EstimationError, match="lacks columns \\['SPEED'\\]"):
        fit_model(simulated.head(5).drop(columns="SPEED"), "QlkR:MX_S(1)")
    with pytest.raises(EstimationError, match="zero_policy"):
        EstimationConfig(zero_policy="ignore")


def test_design_matrix_is_the_treatment_coding_of_the_codes():
    """``Coding.matrix`` (filled from lookup tables) is the formula API's treatment coding
    written out: intercept, then per kept factor one 0/1 column per seen level but the first;
    a row is known when every level of it was seen (unseen codes, -1 or out of range, give
    zero dummies); byte for byte, on random codings."""
    rng = np.random.default_rng(5)
    for _ in range(300):
        n_factors = int(rng.integers(0, 5))
        levels = tuple(tuple(f"l{i}" for i in range(rng.integers(1, 6)))
                       for _ in range(n_factors))
        seen = tuple(tuple(sorted(rng.choice(len(lv), rng.integers(0, len(lv) + 1),
                                             replace=False).tolist())) for lv in levels)
        kept = tuple(f for f in range(n_factors) if len(seen[f]) >= 2 and rng.random() < 0.8)
        coding = Coding(tuple(f"F{f}" for f in range(n_factors)), levels, seen, kept)
        n = int(rng.integers(0, 40))
        codes = np.array([[rng.integers(-2, len(lv) + 2) for lv in levels] for _ in range(n)],
                         dtype=np.intp).reshape(n, n_factors)
        x, known = coding.matrix(codes)
        expected = np.hstack([np.ones((n, 1))] + [
            (codes[:, f][:, None] == np.asarray(seen[f][1:])[None, :]).astype(float)
            for f in kept])
        assert x.shape == expected.shape and x.tobytes() == expected.tobytes()
        assert x.shape[1] == len(coding.columns)
        assert known.tolist() == [all(c in seen[f] for f, c in enumerate(row))
                                  for row in codes.tolist()]


def test_cell_fits_are_the_design_matrix_fits_bit_for_bit(simulated):
    """Every fit aggregates its rows by their factor cells (``PreparedErrors.cells``) instead
    of the rows' design matrix: on random subsets (a split's training rows, a level missing,
    a factor dropped) and weights, both solvers give exactly the estimates, covariance and
    log-likelihood of ``_glm_cells`` on the design matrix, ``predict_rows`` the lambdas of
    ``predict_codes``; ``zero_cells`` counts the same all-zero cells."""
    from hiergame_planner.estimation import precision
    from hiergame_planner.estimation.evaluation import zero_cells

    rows = simulated.copy()
    rows.loc[rows.index[:300], "error"] = 0.0  # replaced zeros: cells of tiny errors only
    rows.loc[rows.index[:300], "RELEV_VEHICLE"] = ">5"
    prep = prepare_errors(rows, "error", CFG, "QlkR:MX_S(1)")
    rng = np.random.default_rng(3)
    subsets = [np.flatnonzero(rng.random(len(prep.y)) < 0.75) for _ in range(4)]
    subsets += [np.flatnonzero(prep.codes[:, 0] != 1),  # a SEGMENT level unseen
                np.flatnonzero(prep.codes[:, 2] == 0),  # SPEED single-level: dropped
                np.arange(250, 600)]                    # few of the zeros
    for pos in subsets:
        for solver, weights in (("statsmodels", None), ("newton", None),
                                ("newton", rng.random(len(pos)))):
            fit = fit_precision(prep, pos, weights, solver=solver)
            x, _ = fit.coding.matrix(prep.codes[pos])
            w = np.ones(len(pos)) if weights is None else weights
            params, cov, rank, used, _ = precision._glm_cells(prep.y[pos], x, w, CFG, None,
                                                              solver)
            assert fit.params.tobytes() == params.tobytes() and used == fit.solver
            assert fit.cov.tobytes() == cov.tobytes() and fit.rank == rank
            assert fit.lam.tobytes() == (x @ params).tobytes()
            rest = np.setdiff1d(np.arange(len(prep.y)), pos)  # e.g. a split's test rows
            lam, _, known = fit.predict_codes(prep.codes[rest])
            assert [a.tobytes() for a in fit.predict_rows(rest)] == [lam.tobytes(),
                                                                     known.tobytes()]
            assert fit.loglik == float(np.sum(w * (np.log(x @ params) - (x @ params) *
                                                   prep.y[pos])))
        _, inverse = np.unique(x, axis=0, return_inverse=True)
        nonzero = np.bincount(inverse.reshape(-1), weights=(~prep.is_zero[pos]).astype(float))
        assert zero_cells(fit) == int(np.sum(nonzero == 0))
    assert zero_cells(fit_precision(prep)) >= 1


def test_unique_rows_is_numpy_unique_by_rows():
    """``unique_rows`` (what the fits aggregate cells with) equals ``np.unique(x, axis=0,
    return_inverse=True)`` byte for byte: dummy matrices with repeated rows, one row, other
    values, and a design whose rows are all distinct."""
    from hiergame_planner.estimation.precision import unique_rows

    rng = np.random.default_rng(8)
    cases = [np.hstack([np.ones((60, 1)), rng.integers(0, 2, (60, 5)).astype(float)]),
             np.ones((1, 3)), rng.choice([0.0, 0.5, 1.0, 7.0], (40, 3)),
             np.eye(6)[rng.permutation(6)], rng.integers(0, 2, (200, 1)).astype(float)]
    for x in cases:
        cells, inverse = unique_rows(x)
        want, want_inverse = np.unique(x, axis=0, return_inverse=True)
        assert cells.shape == want.shape and cells.tobytes() == want.tobytes()
        assert inverse.tolist() == want_inverse.reshape(-1).tolist()
        assert cells[inverse].tobytes() == x.tobytes()


def test_delta_lambda_is_the_stacked_design_fit():
    """RQ3's eps ~ 1 + MX from its two cells equals ``_glm_cells`` on the stacked design."""
    from hiergame_planner.estimation import precision
    from hiergame_planner.estimation.rq3 import delta_lambda

    rng = np.random.default_rng(8)
    mx, mm = rng.exponential(0.1, 500), rng.exponential(0.2, 300)
    est = delta_lambda(mx, mm)
    y = np.concatenate([mx, mm])
    x = np.column_stack([np.ones(len(y)), np.r_[np.ones(len(mx)), np.zeros(len(mm))]])
    params, cov, _, solver, _ = precision._glm_cells(y, x, np.ones(len(y)), CFG)
    assert (est.lambda_mx, est.lambda_mm, est.delta) == (
        float(params[0] + params[1]), float(params[0]), float(params[1]))
    assert est.se == float(math.sqrt(cov[1, 1])) and est.solver == solver


def test_rank_deficient_design_still_fits():
    """Two confounded factors (RELEV_VEHICLE a function of SEGMENT): the design has more
    columns than rank; pinv gives the same fitted lambdas, AIC counts the rank."""
    rng = np.random.default_rng(9)
    frame = factor_frame(400, rng, PEDESTRIAN="N")
    frame["RELEV_VEHICLE"] = frame["SEGMENT"].map({"prep-left-turn": "=0",
                                                   "exec-left-turn": "<=2",
                                                   "OTHER LANES": ">2"})
    frame["error"] = rng.exponential(1.0 / true_lambda(frame))
    fit = fit_model(table_of(frame), "QlkR:MX_S(1)").fit
    assert fit.ok and fit.rank == 4 and len(fit.coding.columns) == 6
    assert np.all(fit.lam > 0) and fit.aic == pytest.approx(-2 * fit.loglik + 8)
    lam_true = true_lambda(fit.factor_frame())
    assert np.all(np.abs(fit.lam - lam_true) <= Z99 * fit.se)


def test_glm_failure_falls_back_to_intercept_only(monkeypatch):
    """When both solvers fail the fit is the intercept-only model, and says why."""
    from hiergame_planner.estimation import precision
    monkeypatch.setattr(precision, "_newton", lambda *a: "forced failure")
    monkeypatch.setattr(precision, "_statsmodels", lambda *a: "forced failure")
    frame = table_of(factor_frame(100, np.random.default_rng(2)))
    frame["error"] = np.linspace(0.01, 1.0, 100)
    fit = fit_model(frame, "QlkR:MX_S(1)").fit
    assert fit.fallback == "statsmodels failed: forced failure; newton failed: forced failure"
    assert fit.formula == "error ~ 1" and fit.solver == "closed form"
    assert fit.lam[0] == pytest.approx(1.0 / frame["error"].mean())


# ------------------------------------------------------------------- errors from real games

def records(n_steps: int = 6, seed: int = 0, past_last: bool = True) -> list[GameRecord]:
    """Solved illustrative games at consecutive steps with random observed manoeuvres."""
    from hiergame_planner.solver import solve_models
    rng = np.random.default_rng(seed)
    out = []
    for step in range(n_steps):
        specs = illustrative_games(seed=step)
        mans = [a.manoeuvres for a in specs["S(1)"].agents]
        observed = tuple(m[int(rng.integers(len(m)))] for m in mans)
        factors = tuple({"SEGMENT": str(rng.choice(["prep-right-turn", "exec-right-turn"])),
                         "NEXT_CHANGE": "NA", "SPEED": "LOW", "PEDESTRIAN": "N",
                         "RELEV_VEHICLE": "<=2"} for _ in mans)
        out.append(GameRecord(f"t={step}/subject=14", float(step), "14", ("14", "26"), factors,
                              observed, specs, solve_models(specs),
                              past_horizon=past_last and step == n_steps - 1))
    return out


@pytest.fixture(scope="module")
def solved():
    return records()


def test_errors_table_from_solved_games(solved):
    table = errors_table(solved)
    e = table.errors
    assert table.counts["games"] == 6 and table.counts["games_past_horizon"] == 1
    assert table.counts["games_used"] == 5 and table.counts["agents_not_subject"] == 5
    assert len(e) == 5 * 30 and set(e["model"]) == {m.name for m in MODELS}
    assert (e["agent"] == 0).all() and (e["error"] >= 0).all()
    ql1 = e[e["metamodel"] == "Ql1"]
    assert ql1["error_l0"].notna().all() and e.loc[e["metamodel"] != "Ql1", "error_l0"].isna().all()
    first = solved[0]
    for name in ("QlkR:MX_S(1)", "PNE-QE:MX_S(1+B)", "Ql1:MM:MX_S(1+G)"):
        sol = first.solutions[name]
        spec = first.specs[sol.model.sampling]
        k = spec.agents[0].manoeuvres.index(first.observed[0])
        row = e[(e["game_id"] == first.game_id) & (e["model"] == name)].iloc[0]
        assert row["error"] == sol.error(0, k)
        assert row["solution_set"].split("|") == [str(spec.agents[0].manoeuvres[a])
                                                  for a in sol.manoeuvres(0)]
        assert row["rule"] == str(spec.agents[0].rule) and row["observed"] == str(first.observed[0])
    every = errors_table(solved, EstimationConfig(subjects_only=False))
    assert len(every.errors) == 2 * 5 * 30 and set(every.errors["agent"]) == {0, 1}


def test_baselines_rule_and_best_response_to_previous_step(solved):
    table = errors_table(solved)
    b = table.baselines
    assert set(b["predictor"]) == set(BASELINES) | {"always-wait", "always-proceed"}
    rule = b[b["predictor"] == "R(X)"]
    assert (rule["predicted"] == str(solved[0].specs["S(1)"].agents[0].rule)).all()
    prev = b[b["predictor"] == "BR-prev"].set_index("game_id")
    assert "no observation of 26" in prev.loc[solved[0].game_id, "status"]
    for before, now in zip(solved[:-2], solved[1:-1]):
        spec = now.specs["S(1)"]
        belief = [0, map_by_kind(before.observed[1], spec.agents[1].manoeuvres)]
        payoffs = now.solutions["QlkR:MX_S(1)"].level1.game.payoffs
        br = sc.best_responses(payoffs, 0, [belief])
        assert prev.loc[now.game_id, "solution_set"].split("|") == [
            str(spec.agents[0].manoeuvres[a]) for a in br.manoeuvres]
        assert prev.loc[now.game_id, "status"] == ""
    assert table.counts["BR-prev missing"] == 1


def test_map_by_kind_prefers_same_manoeuvre_then_normal_mode():
    wait_n = Manoeuvre(ManoeuvreKind.WAIT_FOR_ONCOMING, Mode.NORMAL)
    wait_a = Manoeuvre(ManoeuvreKind.WAIT_FOR_ONCOMING, Mode.AGGRESSIVE)
    turn = Manoeuvre(ManoeuvreKind.PROCEED_TURN)
    assert map_by_kind(wait_a, (turn, wait_n, wait_a)) == 2
    assert map_by_kind(wait_a, (turn, wait_n)) == 1
    assert map_by_kind(turn, (wait_n, wait_a)) is None


def test_errors_csv_round_trip(solved, tmp_path):
    table = errors_table(solved)
    result = evaluate_table(table, EstimationConfig(splits=2))
    write_tables(result, tmp_path)
    back = read_errors_csv(tmp_path / "errors.csv")
    assert back.shape == table.errors.shape
    assert (back["NEXT_CHANGE"] == "NA").all()
    np.testing.assert_allclose(back["error"], table.errors["error"], rtol=1e-9, atol=1e-300)


# -------------------------------------------------------------------- accuracy, statistics

def test_dunn_matches_kruskal_for_two_groups_with_ties():
    rng = np.random.default_rng(4)
    a, b = rng.integers(0, 6, 40).astype(float), rng.integers(1, 7, 35).astype(float)
    h, p = kruskal({"a": a, "b": b})
    ref = sps.kruskal(a, b)
    assert h == pytest.approx(ref.statistic) and p == pytest.approx(ref.pvalue)
    d = dunn({"a": a, "b": b})
    assert d.loc[0, "z"] ** 2 == pytest.approx(ref.statistic, rel=1e-12)
    assert d.loc[0, "p"] == pytest.approx(ref.pvalue, rel=1e-9)
    three = dunn({"x": a, "y": b, "z": a + 3.0})
    assert len(three) == 3 and (three["p_adj"] >= three["p"]).all()
    assert math.isnan(kruskal({"a": [1.0, 1.0], "b": [1.0]})[0])


def test_holm_and_bonferroni():
    np.testing.assert_allclose(adjust([0.01, 0.04, 0.03]), [0.03, 0.06, 0.06])
    np.testing.assert_allclose(adjust([0.01, 0.04, 0.5], "bonferroni"), [0.03, 0.12, 1.0])
    assert np.isnan(adjust([np.nan, 0.2])[0]) and adjust([np.nan, 0.2])[1] == 0.2


def test_rq3_detects_higher_lambda_under_maxmax():
    rng = np.random.default_rng(8)
    frames = []
    for model in MODELS:
        if model.g2 is None:
            continue
        frame = factor_frame(600, rng)
        scale = 1.3 if model.g2 == "MX" else 1.0
        frame["error"] = rng.exponential(1.0 / (scale * true_lambda(frame)))
        frame["error_l0"] = rng.exponential(0.1, 600)
        frames.append(table_of(frame, model.name))
    table = ErrorTable(pd.concat(frames, ignore_index=True), pd.DataFrame(), {})
    result = rq3(fit_models(table))
    detail = result.detail
    pooled = detail[detail["sampling"] == "pooled"].set_index("g1_group")
    assert list(pooled.index) == ["Ql0:MX", "Ql0:MM", "Ql1:MX", "Ql1:MM", "PNE-QE", "QlkR"]
    assert (pooled["delta_lambda"] > 0).all() and (pooled["p_value"] < 0.05).all()
    assert (pooled["kw_p_errors"] < 0.05).all()
    # smaller errors under MX: MX ranks lower in Dunn's test of each sampling
    per = detail[detail["sampling"] != "pooled"]
    assert (per["dunn_z"] < 0).all() and (per["dunn_p_adj"] < 0.05).all()
    assert len(result.dunn) == 6 * 6


def test_lambda_by_factor_means_per_level(simulated):
    fits = fit_models(ErrorTable(simulated.assign(error_l0=math.nan), pd.DataFrame(), {}))
    table = lambda_by_factor(fits)
    lam = fits["QlkR:MX_S(1)"].row_lambda()
    row = table[(table["factor"] == "SPEED") & (table["level"] == "MEDIUM")].iloc[0]
    medium = simulated.loc[lam.index, "SPEED"] == "MEDIUM"
    assert row["QlkR:MX_S(1)"] == pytest.approx(lam[medium].mean())
    assert row["n"] == int(medium.sum())
    assert table["factor"].tolist()[0] == "SEGMENT"


# ------------------------------------------------------------------------ report, determinism

def test_report_worker_renders_the_figures_write_report_renders(solved, tmp_path, monkeypatch):
    """The recorder's figure worker (issue 11) gives the in-process files byte for byte, and
    a worker that dies leaves write_report rendering them itself (the same files again)."""
    result = evaluate_table(errors_table(solved), EstimationConfig(splits=4, seed=3))
    local = write_report(result, tmp_path / "local", {"dataset": "demo"})
    worker = FigureWorker()
    job = worker.start(result, tmp_path / "worker")
    remote = write_report(result, tmp_path / "worker", {"dataset": "demo"}, job)
    worker.close()
    assert job.error is None and set(job.names) == set(WORKER_FIGURES)
    dead = FigureWorker()
    late = dead.start(result, tmp_path / "dead")
    dead.close()  # killed before it answers
    fallback = write_report(result, tmp_path / "dead", {"dataset": "demo"}, late)
    assert late.error
    monkeypatch.setattr("sys.executable", str(tmp_path / "no-python"))
    absent = FigureWorker()  # no process could start: everything is rendered here
    none = absent.start(result, tmp_path / "none")
    alone = write_report(result, tmp_path / "none", {"dataset": "demo"}, none)
    absent.close()
    assert "no-python" in none.error
    for files in (remote, fallback, alone):
        assert [p.name for p in files] == [p.name for p in local]
        for a, b in zip(local, files):
            assert a.read_bytes() == b.read_bytes(), b
    assert not job.job_file.exists() and not late.job_file.exists()


def test_report_files_are_byte_identical(solved, tmp_path):
    table = errors_table(solved)
    cfg = EstimationConfig(splits=4, seed=3)
    first = write_report(evaluate_table(table, cfg), tmp_path / "a", {"dataset": "demo"})
    second = write_report(evaluate_table(errors_table(records()), cfg), tmp_path / "b",
                          {"dataset": "demo"})
    for a, b in zip(first, second):
        assert a.name == b.name and a.read_bytes() == b.read_bytes(), a.name
    names = {p.name for p in first}
    for s1 in S1_MODELS:
        assert f"confusion_{safe_name(s1.name)}.csv" in names
    lam = pd.read_csv(tmp_path / "a" / "lambda.csv")
    assert len(lam) == 30 and list(lam.columns[:6]) == ["model", "lambda", "se", "aic", "n",
                                                        "zeros"]
    assert set(lam["model"]) == set(BY_NAME)
    assert lam.columns[6] == "aic_per_1000"
    assert np.allclose(lam["aic_per_1000"], lam["aic"] / 1000.0, rtol=1e-9, equal_nan=True)
    text = (tmp_path / "a" / "report.md").read_text()
    assert "## Paper vs here" in text and "| AIC | AIC/1000 |" in text
    assert "mean over games" not in text
    rq3_csv = pd.read_csv(tmp_path / "a" / "rq3.csv")
    assert list(rq3_csv.columns) == ["group", "delta_lambda", "se", "p_value", "kw_p_errors"]
    rows = paper_vs_here(evaluate_table(table, cfg), {"dataset": "default"})
    quantity = {r.quantity: r for r in rows}
    assert "simulated signalized" in quantity["dataset"].note
    assert quantity["lowest AIC/1000"].paper.endswith("-195.6")
    best = lam.loc[lam["aic_per_1000"].idxmin()]
    assert quantity["lowest AIC/1000"].here.startswith(
        f"{best['model']} {best['aic_per_1000']:.3f}")
    acc = pd.read_csv(tmp_path / "a" / "accuracy.csv").set_index("predictor")
    own = acc[~acc.index.isin(["majority", "always-wait", "always-proceed"])]
    top = own["expected_accuracy"].idxmax()
    assert quantity["best model or baseline (expected accuracy)"].here.startswith(top + " ")
    assert f"expected {acc.loc['R(X)', 'expected_accuracy']:.0%}" in quantity["accuracy R(X)"].here


def test_safe_names_are_unique_and_portable():
    names = [safe_name(m.name) for m in MODELS] + [safe_name(b) for b in BASELINES]
    assert len(set(names)) == len(names)
    assert all(ch.isalnum() or ch in "._-" for n in names for ch in n)

