"""The 30 behaviour models and the CLI that lists and demonstrates them."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from hiergame_planner import models
from hiergame_planner.cli import main
from hiergame_planner.examples import illustrative_games
from hiergame_planner.solver import solve_models

#: The paper's synopsis table ch:oneshot:all_behaviourmodel_table, in its order.
PAPER_TABLE = """PNE-QE:MM_S(1+B) PNE-QE:MM_S(1+G) PNE-QE:MX_S(1+B) PNE-QE:MX_S(1+G) PNE-QE_S(1)
Ql0:MM:MM_S(1+B) Ql0:MM:MM_S(1+G) Ql0:MM:MX_S(1+B) Ql0:MM:MX_S(1+G) Ql0:MM_S(1)
Ql0:MX:MM_S(1+B) Ql0:MX:MM_S(1+G) Ql0:MX:MX_S(1+B) Ql0:MX:MX_S(1+G) Ql0:MX_S(1)
Ql1:MM:MM_S(1+B) Ql1:MM:MM_S(1+G) Ql1:MM:MX_S(1+B) Ql1:MM:MX_S(1+G) Ql1:MM_S(1)
Ql1:MX:MM_S(1+B) Ql1:MX:MM_S(1+G) Ql1:MX:MX_S(1+B) Ql1:MX:MX_S(1+G) Ql1:MX_S(1)
QlkR:BR-R:MM_S(1+B) QlkR:BR-R:MM_S(1+G) QlkR:BR-R:MX_S(1+B) QlkR:BR-R:MX_S(1+G) QlkR:MX_S(1)
""".split()


def test_registry_is_the_papers_table():
    assert [m.name for m in models.MODELS] == PAPER_TABLE
    assert len({(m.metamodel, m.g1, m.g2, m.sampling) for m in models.MODELS}) == 30
    assert [m.name for m in models.S1_MODELS] == [
        "PNE-QE_S(1)", "Ql0:MM_S(1)", "Ql0:MX_S(1)", "Ql1:MM_S(1)", "Ql1:MX_S(1)", "QlkR:MX_S(1)"]
    assert models.get("QlkR:BR-R:MX_S(1+B)").describe()["G1"] == "BR to traffic rule"
    with pytest.raises(KeyError, match="unknown behaviour model"):
        models.get("QlkR:XX")


def test_every_model_solves_the_illustrative_game():
    sols = solve_models(illustrative_games())
    assert list(sols) == PAPER_TABLE
    for name, sol in sols.items():
        for i in range(2):
            assert sol.agents[i].exists, name
            pi = sol.mixed(i, 5.0)
            assert pi.shape == (2,) and np.isclose(pi.sum(), 1.0)
            m, k = sol.chosen(i)
            assert m in sol.manoeuvres(i)
            for observed in range(2):
                assert sol.error(i, observed) >= 0.0
            assert min(sol.error(i, m) for m in sol.manoeuvres(i)) == 0.0
    # The S(1) example is a game of chicken: wait/speed-up and turn/slow-down are the PNE.
    assert sols["PNE-QE_S(1)"].agents[0].profiles == ((0, 1), (1, 0))
    assert sols["QlkR:MX_S(1)"].manoeuvres(0) == (0,)       # rule: the through car goes


def test_cli_models_and_demo(capsys):
    assert main(["models", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["model"] for r in rows] == PAPER_TABLE
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in PAPER_TABLE) and "30 models" in out


def test_console_script_runs():
    out = subprocess.run([sys.executable, "-m", "hiergame_planner.cli", "models"],
                         capture_output=True, text=True, check=True).stdout
    assert out.strip().endswith("30 models")
