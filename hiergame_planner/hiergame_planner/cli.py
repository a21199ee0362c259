"""The ``hiergame`` command line: one sub-command per module in ``hiergame_planner.commands``."""
from __future__ import annotations

import argparse
import importlib
import sys

#: Sub-command modules; each exposes ``add_parser(subparsers)`` registering a parser whose
#: ``func(args) -> int`` default runs the command.
COMMANDS = (
    "hiergame_planner.commands.models",
    "hiergame_planner.commands.demo",
    "hiergame_planner.commands.mapinfo",
    "hiergame_planner.commands.games",
    "hiergame_planner.commands.plotgame",
    "hiergame_planner.commands.scenario",
    "hiergame_planner.commands.evaluate",
    "hiergame_planner.commands.run",
    "hiergame_planner.commands.mcap",
)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser with every registered sub-command."""
    parser = argparse.ArgumentParser(
        prog="hiergame",
        description="Hierarchical games under bounded rationality for intersection driving.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(name).add_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hiergame`` console script."""
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
