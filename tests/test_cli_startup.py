"""``hiergame`` start-up: a sub-command imports only its own module (issue 11).

The study's modules import statsmodels, pandas, scipy and lanelet2 (seconds of start-up);
``hiergame models`` and ``hiergame mcap`` need none of them.  Each case runs in a fresh
interpreter, so what it imports is exactly what the command imports.
"""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hiergame_planner import cli

HEAVY = ("statsmodels", "pandas", "scipy", "lanelet2", "matplotlib")


def imported_after(argv: list[str]) -> tuple[int, set[str]]:
    """(exit code of ``hiergame ARGV``, which of :data:`HEAVY` it imported)."""
    code = ("import json, sys\nfrom hiergame_planner import cli\n"
            f"try:\n    rc = cli.main({argv!r})\nexcept SystemExit as e:\n    rc = e.code\n"
            f"print(json.dumps([rc, [m for m in {HEAVY!r} if m in sys.modules]]))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True).stdout
    rc, heavy = json.loads(out.strip().splitlines()[-1])
    return rc, set(heavy)


@pytest.mark.parametrize("argv", [["models"], ["models", "--json"], ["mcap", "--help"]],
                         ids=" ".join)
def test_light_commands_import_no_study_module(argv):
    rc, heavy = imported_after(argv)
    assert rc == 0 and heavy == set()


def test_the_full_parser_knows_every_command_and_a_named_one_only_its_own():
    full = cli.build_parser()
    names = set(full._subparsers._group_actions[0].choices)
    assert names == set(cli.COMMANDS)
    one = cli.build_parser(["mcap", "info", "x.mcap"])
    assert set(one._subparsers._group_actions[0].choices) == {"mcap"}
    scenario = set(cli.build_parser(["plot-scenario"])._subparsers._group_actions[0].choices)
    assert scenario == {"generate-scenario", "plot-scenario"}  # one module, two commands
    assert one.parse_args(["mcap", "info", "x.mcap"]).action == "info"
    # not a command (an option first, or a typo): every command, so argparse can list them
    assert set(cli.build_parser(["-h"])._subparsers._group_actions[0].choices) == names
    assert set(cli.build_parser(["model"])._subparsers._group_actions[0].choices) == names


def test_an_unknown_command_is_a_usage_error_listing_the_commands(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["model"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'model'" in err and "evaluate" in err and "mcap" in err
