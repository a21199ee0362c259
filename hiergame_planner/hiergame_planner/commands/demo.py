"""``hiergame demo``: the paper's illustrative right-turn game solved with all 30 models."""
from __future__ import annotations

import json

import numpy as np

from ..config import Config
from ..examples import LABELS, illustrative_games
from ..solver import solve_models
from .models import format_table


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo", help="solve the paper's illustrative right-turn game with all 30 models")
    parser.add_argument("--seed", type=int, default=0, help="seed of the S(1+G) samples")
    parser.add_argument("--config", help="YAML configuration file")
    parser.add_argument("--json", action="store_true", help="print the table as JSON")
    parser.set_defaults(func=run)


def run(args) -> int:
    cfg = Config.from_yaml(args.config) if args.config else Config()
    specs = illustrative_games(args.seed)
    solutions = solve_models(specs, cfg=cfg)
    labels = [[LABELS[m] for m in a.manoeuvres] for a in specs["S(1)"].agents]
    rows = [_row(name, sol, labels, cfg.solver.precision) for name, sol in solutions.items()]
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print("The paper's illustrative right-turn game (figure fig:hier_game_matrix), all 30 models.")
    print("Right-turner 14 (subject): W = wait-for-oncoming, T = proceed-turn; "
          "straight-through 26: D = decelerate-to-stop, U = track-speed.\n")
    for key in ("S(1)", "S(1+B):MX", "S(1+B):MM", "S(1+G):MX", "S(1+G):MM"):
        sol = next(s for s in solutions.values()
                   if f"{s.model.sampling}:{s.model.g2}".replace(":None", "") == key)
        print(_matrix(key, sol.level1.game.payoffs, labels))
    print(format_table(rows, tuple(rows[0])))
    print(f"\n{len(rows)} models; mixed responses at lambda = {cfg.solver.precision}, "
          f"Ql1 alpha = {cfg.solver.ql1_alpha}; (m, k) = manoeuvre, trajectory sample.")
    return 0


def _row(name, sol, labels, precision) -> dict:
    def names(i):
        if not sol.agents[i].exists:
            return "none"
        if sol.model.metamodel == "PNE-QE":  # equilibria are joint: show the profiles
            return " ".join("(" + ",".join(labels[j][a] for j, a in enumerate(p)) + ")"
                            for p in sol.agents[i].profiles)
        return "{" + ",".join(labels[i][m] for m in sol.manoeuvres(i)) + "}"
    chosen = [sol.chosen(i) for i in range(2)]
    pi = sol.mixed(0, precision)
    return {"model": name, "14 solution": names(0), "26 solution": names(1),
            "14 plays": "-" if chosen[0] is None else f"{labels[0][chosen[0][0]]}/{chosen[0][1]}",
            "26 plays": "-" if chosen[1] is None else f"{labels[1][chosen[1][0]]}/{chosen[1][1]}",
            "pi_14(W,T)": "-" if np.isnan(pi).any() else f"{pi[0]:.2f},{pi[1]:.2f}",
            "note": sol.note or ""}


def _matrix(title: str, payoffs: np.ndarray, labels) -> str:
    """G_1 bimatrix like the paper's figure: rows 26's actions, columns 14's, (u_26, u_14)."""
    lines = [f"G1 after G2 [{title}]   (u_26, u_14)"]
    lines.append(" " * 4 + "".join(f"{c:>18}" for c in labels[0]))
    for r, row_label in enumerate(labels[1]):
        cells = "".join(f"  ({payoffs[1][c, r]:.3f}, {payoffs[0][c, r]:.3f})"
                        for c in range(len(labels[0])))
        lines.append(f"{row_label:>4}{cells}")
    return "\n".join(lines) + "\n"
