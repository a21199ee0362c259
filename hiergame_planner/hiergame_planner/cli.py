"""The ``hiergame`` command line: one sub-command per module in ``hiergame_planner.commands``."""
from __future__ import annotations

import argparse
import importlib
import sys

#: Sub-command name -> its module; each module exposes ``add_parser(subparsers)`` registering
#: the parsers of its names, whose ``func(args) -> int`` default runs the command.
COMMANDS = {
    "models": "hiergame_planner.commands.models",
    "demo": "hiergame_planner.commands.demo",
    "map-info": "hiergame_planner.commands.mapinfo",
    "games": "hiergame_planner.commands.games",
    "plot-game": "hiergame_planner.commands.plotgame",
    "generate-scenario": "hiergame_planner.commands.scenario",
    "plot-scenario": "hiergame_planner.commands.scenario",
    "evaluate": "hiergame_planner.commands.evaluate",
    "run": "hiergame_planner.commands.run",
    "mcap": "hiergame_planner.commands.mcap",
}


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser: with ``argv`` naming a sub-command, only that one's module is
    imported (start-up: the study's modules pull in statsmodels, scipy and lanelet2, which
    ``hiergame mcap`` or ``hiergame models`` never need); otherwise every sub-command."""
    parser = argparse.ArgumentParser(
        prog="hiergame",
        description="Hierarchical games under bounded rationality for intersection driving.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    chosen = _command_of(argv)
    modules = dict.fromkeys(COMMANDS.values()) if chosen is None else [COMMANDS[chosen]]
    for module in modules:
        importlib.import_module(module).add_parser(subparsers)
    return parser


def _command_of(argv: list[str] | None) -> str | None:
    """The sub-command ``argv`` names (its first argument, when that is a known command)."""
    first = next(iter(argv), None) if argv is not None else None
    return first if first in COMMANDS else None


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hiergame`` console script."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv).parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
