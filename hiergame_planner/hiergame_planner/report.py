"""The evaluation report of a run: CSV tables, PNG figures and a one-page ``report.md``.

``write_report(result, out_dir)`` writes (DESIGN.md 10; the paper's figures and tables):
* ``lambda.csv``            per model: model, lambda, se, aic, n, zeros, aic_per_1000, ...
                            (``lambda_table``; lambda = the headline, ``estimation.headline``)
* ``lambda_by_factor.csv``  mean lambda per state-factor level per model (``tab:x_l_table1/2``)
* ``loglik_splits.csv``     held-out log-likelihood per split and model (``fig:lambda_chart``b)
* ``accuracy.csv``          pure-strategy accuracy of the S(1) models, R(X) and the baselines
                            (``estimation.accuracy.ACCURACY_COLUMNS``: expected, balanced and
                            set accuracy; kind model / rule / baseline)
* ``confusion_<name>.csv``  one confusion matrix per predictor (file-system-safe names); the
                            counts are tie-broken (fractions, 6 decimals)
* ``trajectory_errors.csv`` ADE / FDE at 3 s and 5 s per model and trajectory baseline
                            (``estimation.trajectory_errors.SUMMARY_COLUMNS``)
* ``trajectory_rows.csv``   the same per game, agent and predictor (``TRAJECTORY_COLUMNS``)
* ``rq3.csv``               RQ3 (``tab:rq3``): group, delta_lambda, se, p_value, kw_p_errors
* ``rq3_detail.csv``, ``rq3_dunn.csv``  RQ3 details and every Dunn pairwise comparison
* ``errors.csv``, ``baselines.csv``  the errors table and the baseline predictions
* ``labels.csv``            every labelled agent's label by both methods (``ErrorTable.labels``)
* ``lambda.png`` (lambda with SE error bars, AIC labels), ``errors_box.png`` (errors sorted by
  mean, ``fig:delta_u_distr``), ``heldout_box.png`` (held-out log-likelihood over the splits),
  ``confusion.png`` (all confusion matrices)
* ``report.md``             data summary, per-model table, accuracy, RQ3 and a "Paper vs here"
  table (``paper_vs_here``: the paper's figures beside ours, same units).

CSV floats are written with 10 significant digits and "\\n" line ends, PNGs without a
software/date stamp: the same input and seed give byte-identical files.
"""
from __future__ import annotations

import math
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from .estimation.accuracy import CONFUSION_DECIMALS, MAJORITY_BASELINE
from .estimation.errors import (BASELINES, PREVIOUS_BASELINE, PROCEED_BASELINE, RULE_BASELINE,
                                WAIT_BASELINE)
from .estimation.trajectory_errors import CONSTANT_VELOCITY, NEAREST_PROTOTYPE, metamodel_summary
from .estimation.results import EvaluationResult
from .estimation.stats import row_groups
from .report_paper import (HEADLINE_TEXT, PAPER, _fmt, paper_section,  # noqa: F401
                           paper_vs_here)
from .observed import compare_labels

FLOAT_FORMAT = "%.10g"
DPI = 110
def safe_name(name: str) -> str:
    """A file-system-safe version of a model name: ``Ql0:MX_S(1+B)`` -> ``Ql0-MX_S1pB``."""
    text = name.replace(":", "-").replace("+", "p")
    return re.sub(r"[^A-Za-z0-9._-]+", "", text)


#: Rows formatted and written at a time by ``_csv`` (bounds the text held in memory).
CSV_CHUNK_ROWS = 100_000
#: Characters that make the csv module quote a field (QUOTE_MINIMAL, "\n" line ends).
_QUOTED = (",", '"', "\n", "\r")


def _csv(frame: pd.DataFrame, path: Path, index: bool = False,
         float_format: str = FLOAT_FORMAT) -> Path:
    """``frame.to_csv(path, index=index, float_format=float_format, lineterminator="\\n")``.

    A frame of plain columns (float64, integers, strings; no value or name the csv module
    would quote) is written by ``_plain_csv``, the same bytes several times faster (the
    errors table of a 40k-game study has over a million rows); any other frame by pandas.
    """
    if index or not _is_plain(frame):
        frame.to_csv(path, index=index, float_format=float_format, lineterminator="\n")
        return path
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(frame.columns) + "\n")
        for start in range(0, len(frame), CSV_CHUNK_ROWS):
            part = frame.iloc[start:start + CSV_CHUNK_ROWS]
            fields = [_csv_fields(part.iloc[:, j], float_format) for j in range(part.shape[1])]
            fh.write("\n".join(map(",".join, zip(*fields))) + "\n")
    return path


def _is_plain(frame: pd.DataFrame) -> bool:
    """Rows, at least two columns (pandas quotes a lone empty field), string column names,
    and only float64, integer and string columns whose values need no quoting."""
    if frame.empty or frame.shape[1] < 2 or not isinstance(frame.columns, pd.Index) or \
            isinstance(frame.columns, pd.MultiIndex):
        return False
    names = list(frame.columns)
    if not all(isinstance(c, str) for c in names) or _needs_quotes(names):
        return False
    for j, dtype in enumerate(frame.dtypes):
        if isinstance(dtype, np.dtype) and (dtype == np.float64 or dtype.kind in "iu"):
            continue
        column = frame.iloc[:, j]
        if not (isinstance(dtype, pd.StringDtype) or dtype == object):
            return False
        distinct = pd.unique(column)
        if pd.api.types.infer_dtype(distinct, skipna=True) not in ("string", "empty") or \
                _needs_quotes([v for v in distinct if isinstance(v, str)]):
            return False
    return True


def _needs_quotes(values) -> bool:
    text = "\x00".join(values)
    return any(c in text for c in _QUOTED)


def _csv_fields(column: pd.Series, float_format: str) -> list[str]:
    """The column's fields as ``to_csv`` writes them: floats ``float_format % value``, NaN
    and missing strings empty, integers ``str``."""
    dtype = column.dtype
    if isinstance(dtype, np.dtype) and dtype == np.float64:
        return [float_format % v if v == v else "" for v in column.tolist()]
    if isinstance(dtype, np.dtype) and dtype.kind in "iu":
        return [str(v) for v in column.tolist()]
    return column.to_numpy(dtype=object, na_value="").tolist()


def write_tables(result: EvaluationResult, out: Path) -> list[Path]:
    """Every CSV of the module docstring."""
    files = [_csv(result.lambdas, out / "lambda.csv"),
             _csv(result.by_factor, out / "lambda_by_factor.csv"),
             _csv(result.heldout, out / "loglik_splits.csv"),
             _csv(result.accuracy, out / "accuracy.csv"),
             _csv(result.trajectory_errors, out / "trajectory_errors.csv"),
             _csv(result.table.trajectories, out / "trajectory_rows.csv"),
             _csv(result.rq3, out / "rq3.csv"),
             _csv(result.rq3_detail, out / "rq3_detail.csv"),
             _csv(result.rq3_pairs, out / "rq3_dunn.csv"),
             _csv(result.table.errors, out / "errors.csv"),
             _csv(result.table.baselines, out / "baselines.csv"),
             _csv(result.table.labels, out / "labels.csv")]
    for name, matrix in result.confusions.items():
        files.append(_csv(matrix, out / f"confusion_{safe_name(name)}.csv", index=True,
                          float_format=f"%.{CONFUSION_DECIMALS}f"))
    return files


# ---------------------------------------------------------------------------- figures

def _figure(**kwargs):
    """A ``matplotlib.figure.Figure``, without pyplot: no figure manager, no backend switch
    and no pyplot import (about 1-3 s of a run's close); ``savefig`` renders PNGs with the
    Agg canvas, the same bytes as a pyplot figure on the Agg backend."""
    from matplotlib.figure import Figure  # lazy: start-up

    return Figure(**kwargs)


def _tight(fig):
    """``fig.tight_layout()``, then no layout engine: tight_layout leaves a placeholder engine
    behind, and with any engine ``savefig`` draws the whole figure once more (rendering
    disabled, for the layout) before drawing it; the layout is done, so the PNG is the same."""
    fig.tight_layout()
    fig.set_layout_engine(None)
    return fig


def _constrained(fig):
    """The figure's constrained layout, done once at the saving resolution (``DPI``, the
    renderer ``savefig`` would lay it out with), then no layout engine: with an engine
    ``savefig`` draws the whole figure twice (the first time rendering disabled, for the
    layout); the layout is the same, so the PNG is the same."""
    engine, dpi = fig.get_layout_engine(), fig.dpi
    fig.dpi = DPI
    try:
        engine.execute(fig)
    finally:
        fig.dpi = dpi
    fig.set_layout_engine(None)
    return fig


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, metadata={"Software": None})
    return path


def plot_lambda(result: EvaluationResult, path: Path) -> Path:
    """Headline lambda per model with its standard error; AIC/1000 (the paper's unit) in
    brackets (``fig:lambda_chart``a)."""
    lam = result.lambdas.sort_values("lambda", na_position="first")
    fig = _figure(figsize=(8.5, 0.28 * len(lam) + 1.5))
    ax = fig.subplots()
    y = np.arange(len(lam))
    ax.errorbar(lam["lambda"], y, xerr=lam["se"], fmt="o", ms=4, capsize=3, color="#2166ac")
    for k, (_, row) in enumerate(lam.iterrows()):
        if np.isfinite(row["lambda"]):
            right = row["lambda"] + (row["se"] if np.isfinite(row["se"]) else 0.0)
            ax.annotate(f"({row['aic_per_1000']:.3f})", (right, k), xytext=(4, 0),
                        textcoords="offset points", va="center", fontsize=7)
    ax.set_yticks(y, lam["model"], fontsize=7)
    finite = lam["lambda"][np.isfinite(lam["lambda"]) & (lam["lambda"] > 0)]
    if len(finite) and finite.max() / max(finite.min(), 1e-300) > 100:
        ax.set_xscale("log")
    ax.set_xlabel(f"precision parameter lambda ({HEADLINE_TEXT[result.cfg.headline]}, +- SE); "
                  "AIC/1000 in brackets")
    ax.grid(axis="x", alpha=0.3)
    return _save(_tight(fig), path)


def plot_errors(result: EvaluationResult, path: Path) -> Path:
    """Boxplots of the errors Delta u per model, sorted by mean (``fig:delta_u_distr``)."""
    errors = result.table.errors.dropna(subset=["error"])
    means = errors.groupby("model", sort=False)["error"].mean().sort_values()
    names, positions = row_groups(errors["model"])
    values = errors["error"].to_numpy()
    of_model = {name: values[at] for name, at in zip(names, positions)}
    data = [of_model[m] for m in means.index]
    fig = _figure(figsize=(8.5, 0.28 * len(data) + 1.5))
    ax = fig.subplots()
    ax.boxplot(data, orientation="horizontal", showmeans=True, flierprops={"markersize": 2})
    ax.set_yticks(np.arange(1, len(data) + 1), list(means.index), fontsize=7)
    ax.set_xlabel("error Delta u = U(a*) - U(a_obs) (sorted by mean; triangle = mean)")
    ax.grid(axis="x", alpha=0.3)
    return _save(_tight(fig), path)


def plot_heldout(result: EvaluationResult, path: Path) -> Path:
    """Boxplots of the held-out sum log-likelihood over the splits (``fig:lambda_chart``b)."""
    held = result.heldout[result.heldout["ok"]] if len(result.heldout) else result.heldout
    fig = _figure(figsize=(8.5, 0.28 * max(len(result.lambdas), 1) + 1.5))
    ax = fig.subplots()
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
    return _save(_tight(fig), path)


def plot_confusions(result: EvaluationResult, path: Path) -> Path:
    """Every predictor's confusion matrix (colours: row-normalised, numbers: tie-broken
    counts); the title gives the expected accuracy."""
    names = result.predictors
    cols = min(4, len(names))
    rows = math.ceil(len(names) / cols)
    labels = list(next(iter(result.confusions.values())).index)
    size = 0.45 * len(labels) + 2.2
    fig = _figure(figsize=(cols * size, rows * (size + 1.2)), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat[len(names):]:
        ax.axis("off")
    acc = result.accuracy.set_index("predictor")["expected_accuracy"]
    for ax, name in zip(axes.flat, names):
        counts = result.confusions[name].to_numpy()
        totals = counts.sum(axis=1, keepdims=True)
        share = np.divide(counts, totals, out=np.zeros(counts.shape), where=totals > 0)
        ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
        for (r, c), v in np.ndenumerate(counts):
            if v > 0:
                ax.text(c, r, f"{v:.0f}" if float(v).is_integer() else f"{v:.1f}",
                        ha="center", va="center", fontsize=6,
                        color="white" if share[r, c] > 0.6 else "black")
        ax.set_xticks(range(len(labels)), labels, rotation=90, fontsize=6)
        ax.set_yticks(range(len(labels)), labels, fontsize=6)
        a = acc.get(name, math.nan)
        ax.set_title(f"{name}\nexpected accuracy {a:.0%}" if np.isfinite(a) else name,
                     fontsize=8)
        ax.set_xlabel("predicted", fontsize=7)
        ax.set_ylabel("observed", fontsize=7)
    return _save(_constrained(fig), path)


# ----------------------------------------------------------------------------- report

def lambda_section(result: EvaluationResult) -> list[str]:
    """The per-model table: headline lambda, the authors' pooled recipe, AIC raw and /1000."""
    cfg = result.cfg
    lines = ["## Fit and prediction per model", "",
             f"Sorted by lambda = {HEADLINE_TEXT[cfg.headline]} (zero policy "
             f"`{cfg.zero_policy}`), SE from the inverse Fisher information; *pooled* = "
             f"{HEADLINE_TEXT['pooled'] if cfg.headline != 'pooled' else 'the same'}; AIC of the "
             f"factor GLM, raw and /1000 (the paper's unit). Factor levels with fewer than "
             f"{cfg.min_cell_rows} rows are merged into the factor's most frequent level "
             f"(`merged_levels` in lambda.csv); *zero cells*: GLM cells whose errors are all 0.",
             "",
             "| model | lambda | SE | pooled | AIC | AIC/1000 | held-out mean (sd) | n | zeros "
             "| zero cells | note |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for _, r in result.lambdas.sort_values("lambda", ascending=False).iterrows():
        note = ("alpha=" + _fmt(r["alpha"]) + "; " if np.isfinite(r["alpha"]) else "") + (
            "intercept-only fallback" if r["fallback"] else "")
        lines.append(f"| {r['model']} | {_fmt(r['lambda'])} | {_fmt(r['se'])} | "
                     f"{_fmt(r['lambda_pooled'])} | {_fmt(r['aic'], 4)} | "
                     f"{_fmt(r['aic_per_1000'], 3)} | "
                     f"{_fmt(r.get('heldout_mean'), 4)} ({_fmt(r.get('heldout_sd'), 3)}) | "
                     f"{r['n']} | {r['zeros']} | {r['zero_cells']} | {note.rstrip('; ')} |")
    merged = sorted({m for v in result.lambdas["merged_levels"] for m in str(v).split("; ") if m})
    if merged:
        lines += ["", "Merged rare levels (level(rows)>into, over the models): "
                  + ", ".join(merged) + "."]
    return lines


def rq3_section(result: EvaluationResult) -> list[str]:
    """RQ3 in lambda units: Delta lambda = lambda_MX - lambda_MM per G1 group (``tab:rq3``)."""
    detail = result.rq3_detail
    lines = ["## RQ3: Delta lambda = lambda_MX - lambda_MM by G2 response", "",
             "Gamma GLM (inverse link, scale 1) of the errors on the G2 response per G1 group; "
             "Wald p; Kruskal-Wallis on the errors (pooled: over the group's four models; Dunn "
             "pairs in rq3_dunn.csv).", "",
             "| G1 group | Delta lambda pooled (SE) | p | KW p (errors) | S(1+B) | S(1+G) "
             "| paper |", "|---|---:|---:|---:|---:|---:|---:|"]
    if detail.empty:
        return lines + ["| - | - | - | - | - | - | - |"]
    by = detail.set_index(["g1_group", "sampling"])
    for group in dict.fromkeys(detail["g1_group"]):
        cell = {s: by.loc[(group, s)] if (group, s) in by.index else None
                for s in ("pooled", "S(1+B)", "S(1+G)")}
        pooled = cell["pooled"]
        side = [_fmt(cell[s]["delta_lambda"], 2) if cell[s] is not None else "-"
                for s in ("S(1+B)", "S(1+G)")]
        paper = PAPER["rq3_delta_lambda"].get(group)
        lines.append(f"| {group} | {_fmt(pooled['delta_lambda'], 2)} ({_fmt(pooled['se'], 2)}) "
                     f"| {_fmt(pooled['p_value'], 2)} | {_fmt(pooled['kw_p_errors'], 2)} | "
                     f"{side[0]} | {side[1]} | {'-' if paper is None else f'{paper:+.1f}'} |"
                     if pooled is not None else f"| {group} | - | - | - | {side[0]} | "
                     f"{side[1]} | - |")
    return lines


def _pct(value: float) -> str:
    return f"{value:.0%}" if np.isfinite(value) else "-"


def labels_section(labels: pd.DataFrame) -> list[str]:
    """"Labels": both methods' label distributions by kind and their agreement (DESIGN.md 9)."""

    cmp = compare_labels(Counter(zip(labels["label"].tolist(),
                                     labels["label_speed_rule"].tolist())))
    lines = ["", "## Labels", "",
             f"Observed manoeuvres of {cmp['n']} labelled agents (`labels.csv`): the label used "
             f"(nearest lattice trajectories, unless `labels.method` says otherwise) beside the "
             f"old 1 s speed rule. Equal labels: {_pct(cmp['fraction_equal'] or math.nan)} "
             f"(same kind: {_pct(cmp['fraction_equal_kind'] or math.nan)}).", "",
             "| kind | label | speed rule | same kind |", "|---|---:|---:|---:|"]
    for kind in sorted(set(cmp["label"]) | set(cmp["speed_rule"])):
        lines.append(f"| {kind} | {cmp['label'].get(kind, 0)} | {cmp['speed_rule'].get(kind, 0)}"
                     f" | {_pct(cmp['by_kind'].get(kind, math.nan))} |")
    return lines


_KIND_BASELINES = {
    MAJORITY_BASELINE: "held out: the most frequent observed label of each split's train "
                       "games, scored on its test games (in sample only without splits)",
    WAIT_BASELINE: "uniform over the agent's available waiting kinds (normal mode where "
                   "available)",
    PROCEED_BASELINE: "uniform over the agent's available proceeding kinds (normal mode where "
                      "available)"}


def accuracy_section(result: EvaluationResult) -> list[str]:
    """Markdown lines: the accuracy table (expected, balanced, set, strict) and its legend."""
    lines = ["", f"## Pure-strategy accuracy (by {result.confusion_by})", "",
             "*expected*: ties in a solution set broken uniformly (a row scores the share of its "
             "solutions with the observed label); *balanced*: mean over observed classes of the "
             "per-class expected recall; *set*: the observed label anywhere in the solution set "
             "(optimistic: a predictor returning every manoeuvre scores 100%); *strict*: the "
             "first solution only.  Confusion matrices spread each row's 1 over its solution "
             "set.", "",
             "| predictor | kind | n | expected | balanced | set | strict | no prediction |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for _, r in result.accuracy.iterrows():
        lines.append(f"| {r['predictor']} | {r['kind']} | {r['n']} | "
                     f"{_pct(r['expected_accuracy'])} | {_pct(r['balanced_accuracy'])} | "
                     f"{_pct(r['set_accuracy'])} | {_pct(r['strict_accuracy'])} | "
                     f"{r['missing']} |")
    lines += ["", "Trivial baselines: " + "; ".join(
        f"`{name}` {text}" for name, text in _KIND_BASELINES.items()) + "."]
    return lines


def trajectory_section(result: EvaluationResult) -> list[str]:
    """Markdown lines: ADE / FDE at 3 s and 5 s per model and trajectory baseline."""
    frame = result.trajectory_errors
    lines = ["", "## Trajectory errors (beyond the paper)", ""]
    if frame.empty:
        return lines + ["No observed tracks in this run (no trajectory errors)."]
    lines += ["Each model's chosen level-2 trajectory (its first solution profile) against "
              "the observed track, per scored agent [m]: ADE = mean distance over 0 < t <= T, "
              f"FDE = distance at T.  `{CONSTANT_VELOCITY}` extrapolates the observed state at "
              f"t0; `{NEAREST_PROTOTYPE}` is, per row and column, the best any available "
              "trajectory of any sampling scheme achieves (a lower bound).  Sorted by mean ADE "
              "at 5 s.", ""]
    head = ["| predictor | n | ADE 3 s | FDE 3 s | ADE 5 s | FDE 5 s | median ADE 5 s "
            "| median FDE 5 s |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    lines += head + _trajectory_rows(frame)
    lines += ["", "Pooled per metamodel (every model of the metamodel, all sampling schemes):",
              ""] + head + _trajectory_rows(metamodel_summary(result.table.trajectories))
    return lines


def _trajectory_rows(frame: pd.DataFrame) -> list[str]:
    """Table rows of a ``trajectory_summary`` frame, sorted by mean ADE at 5 s."""
    return [f"| {r['predictor']} | {r['n']} | {_fmt(r['ade_3s'], 2)} | {_fmt(r['fde_3s'], 2)} | "
            f"{_fmt(r['ade_5s'], 2)} | {_fmt(r['fde_5s'], 2)} | {_fmt(r['ade_5s_median'], 2)} | "
            f"{_fmt(r['fde_5s_median'], 2)} |"
            for _, r in frame.sort_values("ade_5s", na_position="last", kind="stable").iterrows()]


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
                [f"- {info['window']}"] if info.get("window") else []) + [""]
    lines += lambda_section(result)
    lines += accuracy_section(result)
    lines += trajectory_section(result)
    lines += [""] + rq3_section(result)
    lines += labels_section(t.labels)
    lines += [""] + paper_section(result, info)
    if cfg.ql1_method == "paper":
        lines.append("\nQl1 alpha by the paper's two steps (lambda_0, lambda_1 from GLMs on all "
                     "rows, then alpha): each GLM also fits the other component's games, which "
                     "can bias alpha; `--ql1-method em` gives the joint maximum likelihood.")
    lines += ["", f"Baselines: `{RULE_BASELINE}` predicts the rule manoeuvre R_i(X_i); "
              f"`{PREVIOUS_BASELINE}` best responds to the others' manoeuvres observed at the "
              "previous planning step (rows without such an observation have no prediction).",
              "", "![lambda](lambda.png)", "![held-out](heldout_box.png)",
              "![errors](errors_box.png)", "![confusion](confusion.png)", ""]
    lines += list(info.get("sections", ()))  # extra sections (e.g. labels vs ground truth)
    return "\n".join(lines)


#: The report's figures in the order ``write_report`` lists them: file name -> plot function.
FIGURES = {"lambda.png": plot_lambda, "errors_box.png": plot_errors,
           "heldout_box.png": plot_heldout, "confusion.png": plot_confusions}


def write_report(result: EvaluationResult, out_dir: str | Path, info: dict | None = None,
                 job=None) -> list[Path]:
    """Write every file of the module docstring into ``out_dir`` (created); returns them.

    ``job``: a :class:`~.report_worker.FigureJob`, figures another process is already
    rendering into ``out_dir``; they are waited for (and rendered here if it failed), so the
    files are the same either way.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = write_tables(result, out)
    remote = job.names if job is not None else ()
    figures = {name: plot(result, out / name) for name, plot in FIGURES.items()
               if name not in remote}
    if job is not None and not job.wait():  # the worker failed: its figures are drawn here
        figures.update((name, FIGURES[name](result, out / name)) for name in remote)
    files += [figures.get(name, out / name) for name in FIGURES]
    path = out / "report.md"
    path.write_text(report_markdown(result, info or {}), encoding="utf-8", newline="\n")
    files.append(path)
    return files


__all__ = ["write_report", "FIGURES", "write_tables", "report_markdown", "lambda_section",
           "rq3_section", "paper_vs_here", "paper_section", "safe_name", "accuracy_section",
           "trajectory_section", "labels_section",
           "plot_lambda", "plot_errors", "plot_heldout", "plot_confusions", "BASELINES"]
