"""``hiergame evaluate`` on a small real window of the shared INTERACTION sample (EP0).

Runs the whole pipeline (map, builder, solver, errors, estimation, report) in-process and
checks the written files: non-empty PNGs, CSVs that parse with one row per model (30, or the
``--models`` chosen), byte-identical CSVs for the same input and seed, and clear errors.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hiergame_planner import cli
from hiergame_planner.models import MODELS, S1_MODELS
from hiergame_planner.report import FLOAT_FORMAT, _csv, safe_name

from shared_data import EP0, MISSING  # noqa: E402
WINDOW = ["--start", "10", "--end", "13"]
PNG = b"\x89PNG\r\n\x1a\n"
SUBSET = ["QlkR:MX_S(1)", "Ql1:MX_S(1)", "PNE-QE:MX_S(1+B)"]

pytestmark = pytest.mark.skipif(
    not (EP0 / "vehicle_tracks_000.csv").is_file(),
    reason=MISSING)


def evaluate(out: Path, *extra: str) -> int:
    return cli.main(["evaluate", "--dataset", f"interaction:{EP0}", *WINDOW, "--out", str(out),
                     *extra])


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("evaluate_all")
    code = evaluate(out, "--splits", "4")
    return code, out


def test_all_models_write_every_file(full_run):
    code, out = full_run
    assert code == 0
    for png in ("lambda.png", "errors_box.png", "heldout_box.png", "confusion.png"):
        data = (out / png).read_bytes()
        assert data.startswith(PNG) and len(data) > 5000, png
    lam = pd.read_csv(out / "lambda.csv")
    assert len(lam) == 30 and set(lam["model"]) == {m.name for m in MODELS}
    assert lam["n"].min() > 0 and (lam["zeros"] >= 0).all() and lam["lambda"].notna().all()
    held = pd.read_csv(out / "loglik_splits.csv")
    assert len(held) == 4 * 30 and held["split"].nunique() == 4
    by_factor = pd.read_csv(out / "lambda_by_factor.csv", keep_default_na=False)
    assert {"factor", "level", "n"} <= set(by_factor.columns)
    assert set(by_factor.columns) - {"factor", "level", "n"} == {m.name for m in MODELS}
    for predictor in [m.name for m in S1_MODELS] + ["R(X)", "BR-prev"]:
        matrix = pd.read_csv(out / f"confusion_{safe_name(predictor)}.csv", index_col=0)
        assert matrix.shape[0] == matrix.shape[1] and matrix.to_numpy().sum() > 0
    rq3 = pd.read_csv(out / "rq3.csv")
    assert list(rq3.columns) == ["group", "delta_lambda", "se", "p_value", "kw_p_errors"]
    assert {g.split("/")[0] for g in rq3["group"]} <= {"Ql0:MX", "Ql0:MM", "Ql1:MX", "Ql1:MM",
                                                       "PNE-QE", "QlkR"}
    errors = pd.read_csv(out / "errors.csv")
    assert len(errors) == 30 * errors["game_id"].nunique()
    report = (out / "report.md").read_text()
    for section in ("## Data", "## Fit and prediction per model", "## Pure-strategy accuracy",
                    "## RQ3", "## Paper vs here"):
        assert section in report


def test_trajectory_rows_csv_is_the_per_row_table_behind_the_summary(full_run):
    """``trajectory_rows.csv`` holds every (game, agent, predictor) ADE / FDE row; per
    predictor, the count and the means of its complete rows are ``trajectory_errors.csv``."""
    from hiergame_planner.estimation.trajectory_errors import METRICS, TRAJECTORY_COLUMNS
    _, out = full_run
    rows = pd.read_csv(out / "trajectory_rows.csv")
    assert tuple(rows.columns) == TRAJECTORY_COLUMNS and len(rows) > 0
    summary = pd.read_csv(out / "trajectory_errors.csv").set_index("predictor")
    complete = rows.dropna(subset=list(METRICS))
    assert set(rows["predictor"]) == set(summary.index)
    for predictor, mine in complete.groupby("predictor"):
        assert len(mine) == summary.loc[predictor, "n"]
        for m in METRICS:
            assert mine[m].mean() == pytest.approx(summary.loc[predictor, m], rel=1e-6)


def test_model_subset_is_byte_identical_between_runs(tmp_path, capsys):
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        assert evaluate(out, "--models", *SUBSET, "--splits", "3", "--seed", "7") == 0
    assert "evaluate: " in capsys.readouterr().err
    lam = pd.read_csv(outs[0] / "lambda.csv")
    assert list(lam["model"]) == ["PNE-QE:MX_S(1+B)", "Ql1:MX_S(1)", "QlkR:MX_S(1)"]
    csvs = sorted(p.name for p in outs[0].glob("*.csv"))
    assert "confusion_QlkR-MX_S1.csv" in csvs and "confusion_Ql0-MX_S1.csv" not in csvs
    for name in csvs + ["report.md"]:
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name


def test_bad_input_exits_with_a_message(tmp_path, capsys):
    assert evaluate(tmp_path / "x", "--models", "QlkR:NOPE_S(1)") == 2
    assert "unknown behaviour model 'QlkR:NOPE_S(1)'" in capsys.readouterr().err
    code = cli.main(["evaluate", "--dataset", f"interaction:{tmp_path}/missing",
                     "--out", str(tmp_path / "y")])
    assert code == 2 and "hiergame evaluate: error:" in capsys.readouterr().err
    code = cli.main(["evaluate", "--dataset", f"interaction:{EP0}", "--start", "500",
                     "--out", str(tmp_path / "z")])
    assert code == 2 and "covers 0.1 .. 200.0 s [empty-window]" in capsys.readouterr().err


def test_csv_files_are_written_exactly_as_pandas_writes_them(tmp_path, monkeypatch):
    """``report._csv`` writes plain frames itself (speed): every file must be pandas'
    ``to_csv(float_format=FLOAT_FORMAT)`` byte for byte -- NaN, infinities, -0.0, tiny and huge
    floats, integers, empty and missing strings (nullable and object), non-ASCII text, rows
    split over several chunks -- and frames with fields the csv module quotes (commas, quotes,
    line breaks), a lone column, no rows or an index go through pandas."""
    from hiergame_planner import report

    monkeypatch.setattr(report, "CSV_CHUNK_ROWS", 4)
    values = [0.1, -0.0, np.nan, np.inf, -np.inf, 1e-300, 123456789012.5, 2.0 / 3.0, 5e-324]
    n = len(values)
    plain = pd.DataFrame({"a": values, "s": ["x", "", "ü-é", "t", "w", "v", "u", " t ", "r"],
                          "i": np.arange(n) - 3, "b": np.linspace(-1e9, 1e9, n),
                          "n": pd.array(["p", None, "o", "", "m", "l", "k", "j", "h"],
                                        dtype="string"),
                          "o": pd.Series(["a", None, np.nan, "d", "e", "f", "g", "h", "i"],
                                         dtype=object)})
    assert report._is_plain(plain)
    quoted = [plain.assign(s=["x", "y, z"] + ["w"] * (n - 2)),
              plain.assign(s=['q"'] + ["w"] * (n - 1)), plain.assign(s=["a\nb"] * n),
              plain.rename(columns={"a": "a,b"})]
    others = [plain[["a"]], plain.iloc[:0], plain.assign(m=[(1, 2)] * n)] + quoted
    assert not any(report._is_plain(f) for f in others)
    for k, frame in enumerate([plain] + others):
        for index in (False, True):
            expected = frame.to_csv(index=index, float_format=FLOAT_FORMAT,
                                    lineterminator="\n")
            path = _csv(frame, tmp_path / f"t{k}{index}.csv", index=index)
            assert path.read_bytes() == expected.encode("utf-8")
