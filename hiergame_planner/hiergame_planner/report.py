"""The evaluation report of a run: CSV tables, PNG figures and a one-page ``report.md``.

``write_report(result, out_dir)`` writes (DESIGN.md 10; the paper's figures and tables):

* ``lambda.csv``            per model: lambda, se, aic, n, zeros, ... (``lambda_table``)
* ``lambda_by_factor.csv``  mean lambda per state-factor level per model (``tab:x_l_table1/2``)
* ``loglik_splits.csv``     held-out log-likelihood per split and model (``fig:lambda_chart``b)
* ``accuracy.csv``          pure-strategy accuracy of the S(1) models and the baselines
* ``confusion_<name>.csv``  one confusion matrix per predictor (file-system-safe names)
* ``rq3.csv``, ``rq3_dunn.csv``  RQ3 (``tab:rq3``) and every Dunn pairwise comparison
* ``errors.csv``, ``baselines.csv``  the errors table and the baseline predictions
* ``lambda.png`` (lambda with SE error bars, AIC labels), ``errors_box.png`` (errors sorted by
  mean, ``fig:delta_u_distr``), ``heldout_box.png`` (held-out log-likelihood over the splits),
  ``confusion.png`` (all confusion matrices)
* ``report.md``             data summary, per-model table, best model by each criterion and
  how that compares with the paper's findings.

CSV floats are written with 10 significant digits and "\\n" line ends, PNGs without a
software/date stamp: the same input and seed give byte-identical files.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from .estimation.errors import BASELINES, PREVIOUS_BASELINE, RULE_BASELINE
from .estimation.results import EvaluationResult

FLOAT_FORMAT = "%.10g"
DPI = 110
#: The paper's headline numbers the report compares with (section "Experiment and evaluation").
PAPER = {
    "best_lambda": ("QlkR:BR-R:MX_S(1+B)", 22.1),
    "best_aic": ("QlkR:BR-R:MM_S(1+B)", -225.3),
    "accuracy": {RULE_BASELINE: 0.78, "QlkR:MX_S(1)": 0.75},
    "rq3_change_pct": {"Ql0:MX": 5.5, "Ql0:MM": 4.5, "Ql1:MX": 4.9, "Ql1:MM": 4.9,
                       "PNE-QE": 3.9, "QlkR": 6.3},
}


def safe_name(name: str) -> str:
    """A file-system-safe version of a model name: ``Ql0:MX_S(1+B)`` -> ``Ql0-MX_S1pB``."""
    text = name.replace(":", "-").replace("+", "p")
    return re.sub(r"[^A-Za-z0-9._-]+", "", text)


def _csv(frame: pd.DataFrame, path: Path, index: bool = False) -> Path:
    frame.to_csv(path, index=index, float_format=FLOAT_FORMAT, lineterminator="\n")
    return path


def write_tables(result: EvaluationResult, out: Path) -> list[Path]:
    """Every CSV of the module docstring."""
    files = [_csv(result.lambdas, out / "lambda.csv"),
             _csv(result.by_factor, out / "lambda_by_factor.csv"),
             _csv(result.heldout, out / "loglik_splits.csv"),
             _csv(result.accuracy, out / "accuracy.csv"),
             _csv(result.rq3, out / "rq3.csv"),
             _csv(result.rq3_pairs, out / "rq3_dunn.csv"),
             _csv(result.table.errors, out / "errors.csv"),
             _csv(result.table.baselines, out / "baselines.csv")]
    for name, matrix in result.confusions.items():
        files.append(_csv(matrix, out / f"confusion_{safe_name(name)}.csv", index=True))
    return files


# ---------------------------------------------------------------------------- figures

def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, metadata={"Software": None})
    _pyplot().close(fig)
    return path


def plot_lambda(result: EvaluationResult, path: Path) -> Path:
    """Mean lambda per model with its standard error; AIC in brackets (``fig:lambda_chart``a)."""
    plt = _pyplot()
    lam = result.lambdas.sort_values("lambda", na_position="first")
    fig, ax = plt.subplots(figsize=(8.5, 0.28 * len(lam) + 1.5))
    y = np.arange(len(lam))
    ax.errorbar(lam["lambda"], y, xerr=lam["se"], fmt="o", ms=4, capsize=3, color="#2166ac")
    for k, (_, row) in enumerate(lam.iterrows()):
        if np.isfinite(row["lambda"]):
            right = row["lambda"] + (row["se"] if np.isfinite(row["se"]) else 0.0)
            ax.annotate(f"({row['aic']:.1f})", (right, k), xytext=(4, 0),
                        textcoords="offset points", va="center", fontsize=7)
    ax.set_yticks(y, lam["model"], fontsize=7)
    finite = lam["lambda"][np.isfinite(lam["lambda"]) & (lam["lambda"] > 0)]
    if len(finite) and finite.max() / max(finite.min(), 1e-300) > 100:
        ax.set_xscale("log")
    ax.set_xlabel("precision parameter lambda (mean over games, +- SE); AIC in brackets")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_errors(result: EvaluationResult, path: Path) -> Path:
    """Boxplots of the errors Delta u per model, sorted by mean (``fig:delta_u_distr``)."""
    plt = _pyplot()
    errors = result.table.errors.dropna(subset=["error"])
    means = errors.groupby("model", sort=False)["error"].mean().sort_values()
    data = [errors.loc[errors["model"] == m, "error"].to_numpy() for m in means.index]
    fig, ax = plt.subplots(figsize=(8.5, 0.28 * len(data) + 1.5))
    ax.boxplot(data, orientation="horizontal", showmeans=True, flierprops={"markersize": 2})
    ax.set_yticks(np.arange(1, len(data) + 1), list(means.index), fontsize=7)
    ax.set_xlabel("error Delta u = U(a*) - U(a_obs) (sorted by mean; triangle = mean)")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_heldout(result: EvaluationResult, path: Path) -> Path:
    """Boxplots of the held-out sum log-likelihood over the splits (``fig:lambda_chart``b)."""
    plt = _pyplot()
    held = result.heldout[result.heldout["ok"]] if len(result.heldout) else result.heldout
    fig, ax = plt.subplots(figsize=(8.5, 0.28 * max(len(result.lambdas), 1) + 1.5))
    if held.empty:
        ax.text(0.5, 0.5, "no held-out splits (fewer than two games)", ha="center",
                transform=ax.transAxes)
    else:
        medians = held.groupby("model", sort=False)["loglik"].median().sort_values()
        data = [held.loc[held["model"] == m, "loglik"].to_numpy() for m in medians.index]
        ax.boxplot(data, orientation="horizontal", flierprops={"markersize": 2})
        ax.set_yticks(np.arange(1, len(data) + 1), list(medians.index), fontsize=7)
        values = held["loglik"].to_numpy()
        if np.nanmin(values) < 0 and np.nanmax(np.abs(values)) > 1e3:
            ax.set_xscale("symlog", linthresh=10.0)
        ax.set_xlabel(f"held-out sum log-likelihood over {held['split'].nunique()} splits "
                      f"(sorted by median)")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_confusions(result: EvaluationResult, path: Path) -> Path:
    """Every predictor's confusion matrix (colours: row-normalised, numbers: counts)."""
    plt = _pyplot()
    names = result.predictors
    cols = min(4, len(names))
    rows = math.ceil(len(names) / cols)
    labels = list(next(iter(result.confusions.values())).index)
    size = 0.45 * len(labels) + 2.2
    fig, axes = plt.subplots(rows, cols, figsize=(cols * size, rows * (size + 1.2)),
                             squeeze=False, layout="constrained")
    for ax in axes.flat[len(names):]:
        ax.axis("off")
    acc = result.accuracy.set_index("predictor")["accuracy"]
    for ax, name in zip(axes.flat, names):
        counts = result.confusions[name].to_numpy()
        totals = counts.sum(axis=1, keepdims=True)
        share = np.divide(counts, totals, out=np.zeros(counts.shape), where=totals > 0)
        ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
        for (r, c), v in np.ndenumerate(counts):
            if v:
                ax.text(c, r, str(v), ha="center", va="center", fontsize=6,
                        color="white" if share[r, c] > 0.6 else "black")
        ax.set_xticks(range(len(labels)), labels, rotation=90, fontsize=6)
        ax.set_yticks(range(len(labels)), labels, fontsize=6)
        a = acc.get(name, math.nan)
        ax.set_title(f"{name}\naccuracy {a:.0%}" if np.isfinite(a) else name, fontsize=8)
        ax.set_xlabel("predicted", fontsize=7)
        ax.set_ylabel("observed", fontsize=7)
    return _save(fig, path)


# ----------------------------------------------------------------------------- report

def _fmt(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return f"{value:.{digits}g}" if abs(value) >= 1e4 else f"{value:.{digits}f}"


def _best(frame: pd.DataFrame, column: str, largest: bool) -> pd.Series | None:
    valid = frame[np.isfinite(frame[column].astype(float))]
    if valid.empty:
        return None
    return valid.loc[valid[column].idxmax() if largest else valid[column].idxmin()]


def _meta(name: str) -> str:
    return name.split(":")[0].split("_")[0]


def comparison(result: EvaluationResult) -> list[str]:
    """Bullet lines: the best model by each criterion and the paper's finding next to it."""
    lam, acc = result.lambdas, result.accuracy
    lines = []
    best_l = _best(lam, "lambda", True)
    best_a = _best(lam, "aic", False)
    best_h = _best(lam, "heldout_mean", True) if "heldout_mean" in lam else None
    for title, row, key in (("highest lambda", best_l, "lambda"), ("lowest AIC", best_a, "aic"),
                            ("best held-out log-likelihood", best_h, "heldout_mean")):
        if row is None:
            lines.append(f"- {title}: no valid estimate")
            continue
        verdict = "agrees" if _meta(row["model"]) == "QlkR" else "differs"
        lines.append(f"- {title}: **{row['model']}** ({_fmt(row[key])}); the paper finds QlkR "
                     f"best at the manoeuvre level: this {verdict}.")
    lines.append(f"- paper: highest lambda {PAPER['best_lambda'][0]} = {PAPER['best_lambda'][1]}"
                 f", lowest AIC {PAPER['best_aic'][0]} = {PAPER['best_aic'][1]}.")
    scored = acc[np.isfinite(acc["accuracy"])]
    if not scored.empty:
        top = scored.loc[scored["accuracy"].idxmax()]
        mine = {p: scored.set_index("predictor")["accuracy"].get(p, math.nan)
                for p in PAPER["accuracy"]}
        lines.append(f"- pure-strategy accuracy: best **{top['predictor']}** "
                     f"({top['accuracy']:.0%}); rule-based R(X) {_pct(mine[RULE_BASELINE])}, "
                     f"QlkR:MX_S(1) {_pct(mine['QlkR:MX_S(1)'])} (paper: 78% and 75%, "
                     f"rule-based best).")
    pooled = result.rq3[result.rq3["sampling"] == "pooled"]
    if not pooled.empty:
        higher = int((pooled["change_pct"] > 0).sum())
        lines.append(f"- RQ3: maxmax in G2 gives a higher lambda than maxmin in {higher} of "
                     f"{len(pooled)} G1 groups (paper: all six, +3.9% to +6.3%).")
    return lines


def _pct(value: float) -> str:
    return f"{value:.0%}" if np.isfinite(value) else "-"


def report_markdown(result: EvaluationResult, info: dict) -> str:
    """The one-page report (``info``: dataset name, run options and ``sections``, Markdown lines
    appended at the end)."""
    t, cfg = result.table, result.cfg
    c = t.counts
    n_models = len(result.lambdas)
    agents = "subjects only (agent 0)" if cfg.subjects_only else "all observed agents"
    lines = [f"# hiergame evaluation: {info.get('dataset', '')}", "",
             "## Data", "",
             f"- games built: {c.get('games', 0)}; horizon past the data (excluded): "
             f"{c.get('games_past_horizon', 0)}; used: {c.get('games_used', 0)}; "
             f"subjects: {t.errors['subject_id'].nunique()}",
             f"- agents in estimation: {agents}; rows per model: {len(t.errors) // max(n_models, 1)}; "
             f"unobserved agents left out: {c.get('agents_unobserved', 0)}",
             f"- models: {n_models}; zero policy `{cfg.zero_policy}`; held-out: {cfg.splits} "
             f"splits, test fraction {cfg.test_fraction}, seed {cfg.seed}; "
             f"Ql1 alpha: `{cfg.ql1_method}`"] + (
                [f"- {info['window']}"] if info.get("window") else []) + ["",
             "## Fit and prediction per model", "",
             "Sorted by lambda (mean over games of the fitted lambda-hat_i). *zero cells*: state "
             "cells whose errors are all 0; their lambda is 1/mean of the zero replacements and "
             "dominates the mean, so the median over games is shown too.", "",
             "| model | lambda | SE | median | AIC | held-out mean (sd) | n | zeros | zero cells "
             "| note |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for _, r in result.lambdas.sort_values("lambda", ascending=False).iterrows():
        note = ("alpha=" + _fmt(r["alpha"]) + "; " if np.isfinite(r["alpha"]) else "") + (
            "intercept-only fallback" if r["fallback"] else "")
        lines.append(f"| {r['model']} | {_fmt(r['lambda'])} | {_fmt(r['se'])} | "
                     f"{_fmt(r['lambda_median'])} | {_fmt(r['aic'], 4)} | "
                     f"{_fmt(r.get('heldout_mean'), 4)} ({_fmt(r.get('heldout_sd'), 3)}) | "
                     f"{r['n']} | {r['zeros']} | {r['zero_cells']} | {note.rstrip('; ')} |")
    lines += ["", f"## Pure-strategy accuracy (by {result.confusion_by})", "",
              "| predictor | n | accuracy | strict (first solution) | balanced | no prediction |",
              "|---|---:|---:|---:|---:|---:|"]
    for _, r in result.accuracy.iterrows():
        lines.append(f"| {r['predictor']} | {r['n']} | {_pct(r['accuracy'])} | "
                     f"{_pct(r['strict_accuracy'])} | {_pct(r['balanced_accuracy'])} | "
                     f"{r['missing']} |")
    lines += ["", "## RQ3: lambda by G2 response (pooled over S(1+B) and S(1+G))", "",
              "| G1 group | lambda MX | lambda MM | change % | Kruskal-Wallis p | Dunn p (adj.) |",
              "|---|---:|---:|---:|---:|---:|"]
    for _, r in result.rq3[result.rq3["sampling"] == "pooled"].iterrows():
        lines.append(f"| {r['group']} | {_fmt(r['lambda_MX'])} | {_fmt(r['lambda_MM'])} | "
                     f"{_fmt(r['change_pct'], 2)} | {_fmt(r['kw_p'], 2)} | "
                     f"{_fmt(r['dunn_p_adj'], 2)} |")
    lines += ["", "## Best model by criterion, compared with the paper", ""]
    lines += comparison(result)
    if cfg.ql1_method == "paper":
        lines.append("- Ql1 alpha by the paper's two steps (lambda_0, lambda_1 from GLMs on all "
                     "rows, then alpha): each GLM also fits the other component's games, which "
                     "can bias alpha; `--ql1-method em` gives the joint maximum likelihood.")
    lines += ["", f"Baselines: `{RULE_BASELINE}` predicts the rule manoeuvre R_i(X_i); "
              f"`{PREVIOUS_BASELINE}` best responds to the others' manoeuvres observed at the "
              "previous planning step (rows without such an observation have no prediction).",
              "", "![lambda](lambda.png)", "![held-out](heldout_box.png)",
              "![errors](errors_box.png)", "![confusion](confusion.png)", ""]
    lines += list(info.get("sections", ()))  # extra sections (e.g. labels vs ground truth)
    return "\n".join(lines)


def write_report(result: EvaluationResult, out_dir: str | Path, info: dict | None = None
                 ) -> list[Path]:
    """Write every file of the module docstring into ``out_dir`` (created); returns them."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = write_tables(result, out)
    files += [plot_lambda(result, out / "lambda.png"), plot_errors(result, out / "errors_box.png"),
              plot_heldout(result, out / "heldout_box.png"),
              plot_confusions(result, out / "confusion.png")]
    path = out / "report.md"
    path.write_text(report_markdown(result, info or {}), encoding="utf-8", newline="\n")
    files.append(path)
    return files


__all__ = ["write_report", "write_tables", "report_markdown", "comparison", "safe_name",
           "plot_lambda", "plot_errors", "plot_heldout", "plot_confusions", "BASELINES"]
