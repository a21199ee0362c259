"""The report's "Paper vs here" table: the paper's figures beside ours, in the same units.

``paper_vs_here(result, info)`` returns one ``PaperRow`` (quantity, paper, here, note) per
compared quantity; the rows come from the functions in ``PAPER_ROWS``, in order, each
``(result, info) -> list[PaperRow]``.  To add rows (e.g. the expected accuracy of R(X) and
QlkR:MX_S(1) beside the paper's 78 % / 75 %), append a function to ``PAPER_ROWS`` -- the
markdown table (``paper_section``) picks it up unchanged.

Units: the headline lambda is ``EstimationConfig.headline`` (default: the maximum likelihood
rate over all rows; the paper's 22.1 +- 0.22 is the mean over states of the GLM's fitted
lambda, our ``pooled`` option, also shown); AIC is compared as AIC/1000, the unit of the
paper's -225.3; RQ3 as Delta lambda = lambda_MX - lambda_MM in lambda units (``tab:rq3``).
Paper numbers are from its section "Experiment and evaluation"; where the text gives only a
ranking (the figure's other values are not in the text), the row says so.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd

from .estimation.errors import BASELINES, RULE_BASELINE
from .estimation.results import EvaluationResult

#: The paper's numbers (section "Experiment and evaluation"; model names as spelled here).
PAPER = {
    "best_lambda": ("QlkR:BR-R:MX_S(1+B)", 22.1, 0.22),
    "best_aic_per_1000": (("QlkR:BR-R:MM_S(1+B)", -225.3), ("QlkR:BR-R:MX_S(1+B)", -195.6)),
    "accuracy": {RULE_BASELINE: 0.78, "QlkR:MX_S(1)": 0.75},
    "rq3_delta_lambda": {"Ql0:MX": 5.5, "Ql0:MM": 4.5, "Ql1:MX": 4.9, "Ql1:MM": 4.9,
                         "PNE-QE": 3.9, "QlkR": 6.3},
    "games": 12526,
    "dataset": "Waterloo multi-agent intersection: signalized, 12526 games (left/right turns)",
}

#: How each headline is described in the report.
HEADLINE_TEXT = {"mle": "ML rate n / sum eps over all rows",
                 "pooled": "mean over rows of the GLM's lambda-hat_i (the authors' recipe)"}


@dataclass(frozen=True)
class PaperRow:
    """One line of the comparison: what, the paper's figure, ours, and a note."""

    quantity: str
    paper: str
    here: str
    note: str = ""


def dataset_note(source: str) -> str:
    """The dataset difference to state beside every comparison."""
    text = source.lower()
    if "ep0" in text or "interaction" in text:
        return ("INTERACTION DR_USA_Intersection_EP0: an all-way stop with yield arms, no "
                "signals (NEXT_CHANGE carries no signal information)")
    if "default" in text:
        return "default scenario: a simulated signalized 4-way intersection"
    return f"{source}: not the paper's data"


def _meta(name: str) -> str:
    return name.split(":")[0].split("_")[0]


def _fmt(value, digits: int = 3) -> str:
    """A report number: ``-`` for None / NaN, integers as such, else ``digits`` decimals
    (significant digits from 1e4 on)."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return f"{value:.{digits}g}" if abs(value) >= 1e4 else f"{value:.{digits}f}"


def _ranked(lam: pd.DataFrame, column: str, largest: bool) -> pd.DataFrame:
    """Models with a finite ``column``, best first (ties: registry order)."""
    valid = lam[np.isfinite(pd.to_numeric(lam[column], errors="coerce"))]
    return valid.sort_values(column, ascending=not largest, kind="stable")


def _top(lam: pd.DataFrame, column: str, largest: bool, k: int = 5, digits: int = 3) -> str:
    ranked = _ranked(lam, column, largest).head(k)
    return "; ".join(f"{r['model']} {_fmt(r[column], digits)}" for _, r in ranked.iterrows()) \
        or "-"


def lambda_rows(result: EvaluationResult, info: dict) -> list[PaperRow]:
    """Best headline lambda (and the authors' pooled recipe on the same data)."""
    lam = result.lambdas
    paper = PAPER["best_lambda"]
    rows = []
    best = _ranked(lam, "lambda", True).head(1)
    here = "-" if best.empty else (f"{best['model'].iloc[0]} {_fmt(best['lambda'].iloc[0])} "
                                   f"+- {_fmt(best['se'].iloc[0])}")
    rows.append(PaperRow("highest lambda", f"{paper[0]} {paper[1]} +- {paper[2]}", here,
                         HEADLINE_TEXT[result.cfg.headline]))
    if result.cfg.headline != "pooled" and "lambda_pooled" in lam:
        best = _ranked(lam, "lambda_pooled", True).head(1)
        here = "-" if best.empty else (f"{best['model'].iloc[0]} "
                                       f"{_fmt(best['lambda_pooled'].iloc[0])}")
        rows.append(PaperRow("highest lambda, authors' pooled recipe",
                             f"{paper[0]} {paper[1]}", here, HEADLINE_TEXT["pooled"]))
    return rows


def aic_rows(result: EvaluationResult, info: dict) -> list[PaperRow]:
    """Lowest AIC, in the paper's unit AIC/1000."""
    lam = result.lambdas
    best = _ranked(lam, "aic_per_1000", False).head(2)
    here = "; ".join(f"{r['model']} {r['aic_per_1000']:.3f}" for _, r in best.iterrows()) or "-"
    paper = "; ".join(f"{m} {v}" for m, v in PAPER["best_aic_per_1000"])
    n = int(lam["n"].max()) if len(lam) else 0
    per_row = (f"{best['aic'].iloc[0] / best['n'].iloc[0]:.2f}" if len(best) and
               best["n"].iloc[0] > 0 else "-")
    return [PaperRow("lowest AIC/1000", paper, here,
                     f"AIC grows with the rows: paper {PAPER['games']} games "
                     f"({PAPER['best_aic_per_1000'][0][1] * 1000 / PAPER['games']:.2f} per "
                     f"game), here {n} rows per model ({per_row} per row; raw AIC in "
                     f"lambda.csv)")]


def rq3_rows(result: EvaluationResult, info: dict) -> list[PaperRow]:
    """RQ3: the sign count and Delta lambda per G1 group (pooled samplings), lambda units."""
    detail = result.rq3_detail
    if detail.empty:
        return [PaperRow("RQ3 groups with lambda_MX > lambda_MM", "6 of 6", "-",
                         "no G2 models evaluated")]
    pooled = detail[detail["sampling"] == "pooled"].set_index("g1_group")
    paper = PAPER["rq3_delta_lambda"]
    level = result.cfg.alpha_level
    higher = int((pooled["delta_lambda"] > 0).sum())
    significant = int(((pooled["delta_lambda"] > 0) & (pooled["p_value"] < level)).sum())
    rows = [PaperRow("RQ3 groups with lambda_MX > lambda_MM (pooled samplings)",
                     "6 of 6, all significant (Dunn, p < 0.05)",
                     f"{higher} of {len(pooled)}, {significant} with Wald p < {level}",
                     "Gamma GLM eps ~ MX per group; rq3.csv per sampling")]
    for group, value in paper.items():
        if group not in pooled.index:
            continue
        r = pooled.loc[group]
        rows.append(PaperRow(f"RQ3 Delta lambda {group}", f"{value:+.1f}",
                             f"{r['delta_lambda']:+.2f} +- {r['se']:.2f} (p {r['p_value']:.2g})",
                             f"Kruskal-Wallis on errors p {r['kw_p_errors']:.2g}"))
    return rows


def ranking_rows(result: EvaluationResult, info: dict) -> list[PaperRow]:
    """Top 5 models by each criterion and the metamodel ranking."""
    lam = result.lambdas
    rows = [PaperRow("top 5 by lambda", "QlkR:BR-R:MX_S(1+B) first; QlkR models highest",
                     _top(lam, "lambda", True), "the figure's other values are not in the text"),
            PaperRow("top 5 by AIC/1000 (lowest)",
                     "QlkR:BR-R:MM_S(1+B), QlkR:BR-R:MX_S(1+B) lowest",
                     _top(lam, "aic_per_1000", False), "")]
    if "heldout_mean" in lam:
        rows.append(PaperRow("top 5 by held-out log-likelihood", "QlkR (S(1+B)) best",
                             _top(lam, "heldout_mean", True, digits=4),
                             f"{result.cfg.splits} seeded 75:25 splits"))
    valid = _ranked(lam, "lambda", True)
    order = list(dict.fromkeys(_meta(m) for m in valid["model"]))
    rows.append(PaperRow("metamodel ranking (best model's lambda)",
                         "QlkR first by lambda, AIC and held-out; order of the rest not stated",
                         " > ".join(order) or "-", ""))
    return rows


def accuracy_rows(result: EvaluationResult, info: dict) -> list[PaperRow]:
    """Pure-strategy accuracy of R(X) and QlkR:MX_S(1) beside the paper's "mean accuracy"
    (figure ``fig:ch-oneshot-l1_accu``: 78 % and 75 %).  The paper does not say whether its
    mean is over rows or over manoeuvre classes, so both the expected (ties broken uniformly)
    and the balanced accuracy are shown, with the best trivial baseline as the yardstick."""
    acc = result.accuracy.set_index("predictor") if len(result.accuracy) else None
    rows = []
    for predictor, value in PAPER["accuracy"].items():
        here = "-"
        if acc is not None and predictor in acc.index:
            r = acc.loc[predictor]
            here = (f"expected {r['expected_accuracy']:.0%}, balanced "
                    f"{r['balanced_accuracy']:.0%} (set {r['set_accuracy']:.0%})")
        rows.append(PaperRow(f"accuracy {predictor}", f"{value:.0%}", here,
                             "R(X) best in the paper" if predictor == RULE_BASELINE else ""))
    if acc is not None:
        trivial = acc[acc["kind"] == "baseline"].drop(index=list(BASELINES), errors="ignore")
        scored = acc.drop(index=trivial.index)
        scored = scored[np.isfinite(scored["expected_accuracy"].astype(float))]
        if len(trivial) and len(scored):
            best = scored["expected_accuracy"].astype(float).idxmax()
            top = trivial["expected_accuracy"].astype(float).idxmax()
            rows.append(PaperRow("best model or baseline (expected accuracy)", "R(X)",
                                 f"{best} {scored.loc[best, 'expected_accuracy']:.0%}",
                                 f"best trivial baseline: {top} "
                                 f"{trivial.loc[top, 'expected_accuracy']:.0%}"))
    return rows


def dataset_rows(result: EvaluationResult, info: dict) -> list[PaperRow]:
    """The data each side is computed on."""
    games = result.table.counts.get("games_used", result.table.errors["game_id"].nunique())
    return [PaperRow("dataset", PAPER["dataset"],
                     f"{games} games", dataset_note(str(info.get("dataset", ""))))]


#: Row functions of the table, in order (append to add rows; module docstring).
PAPER_ROWS: list[Callable[[EvaluationResult, dict], list[PaperRow]]] = [
    dataset_rows, lambda_rows, aic_rows, rq3_rows, ranking_rows, accuracy_rows]


def paper_vs_here(result: EvaluationResult, info: dict | None = None) -> list[PaperRow]:
    """Every row of ``PAPER_ROWS``."""
    info = info or {}
    return [row for make in PAPER_ROWS for row in make(result, info)]


def paper_section(result: EvaluationResult, info: dict | None = None) -> list[str]:
    """The markdown section "Paper vs here"."""
    lines = ["## Paper vs here", "",
             "| quantity | paper | here | note |", "|---|---|---|---|"]
    for row in paper_vs_here(result, info):
        cells = (c.replace("|", "/") for c in (row.quantity, row.paper, row.here, row.note))
        lines.append("| " + " | ".join(cells) + " |")
    return lines
