"""``hiergame models``: list the 30 behaviour models of the paper's synopsis table."""
from __future__ import annotations

import json

from ..models import MODELS

_COLUMNS = ("model", "metamodel", "G1", "G2", "sampling")


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("models", help="list the 30 behaviour models")
    parser.add_argument("--json", action="store_true", help="print one JSON list")
    parser.set_defaults(func=run)


def run(args) -> int:
    rows = [m.describe() for m in MODELS]
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(format_table(rows, _COLUMNS))
    print(f"{len(rows)} models")
    return 0


def format_table(rows: list[dict], columns: tuple[str, ...]) -> str:
    """A plain fixed-width text table."""
    widths = [max(len(c), *(len(str(r[c])) for r in rows)) for c in columns]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(str(r[c]).ljust(w) for c, w in zip(columns, widths)) for r in rows]
    return "\n".join(lines)
