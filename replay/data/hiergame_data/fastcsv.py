"""Fast path of the strict CSV readers (issues 11, 12): prove a whole file clean in C-speed passes.

The row-by-row reader (:class:`hiergame_data.csvformat.CsvTable` and its field parsers) is the
single source of truth for every rule, error message and lenient skip, and costs about 40 us a
row.  This module only answers, for a whole file, "is every line certainly well-formed?": if
so, :func:`clean_columns` returns the raw text of each column, otherwise ``None`` and the caller
reads the file row by row, which then reports exactly what it always reported.  It is
*conservative*: anything it is not sure about sends the file to the slow path, so it can change
the time of a read, never its outcome.

Why a clean verdict means the slow path sees the same fields: the bytes decode as UTF-8 the
same way (one leading BOM dropped); there is no ``"`` (csv quoting never applies) and no ``\\r``
(lines split on ``\\n`` exactly as on ``\\r\\n|\\r|\\n``); the header is exactly the required
columns in some order, without whitespace; every non-empty line fullmatches one regex built
from the header's column order, whose field patterns contain neither ``,`` nor whitespace, so
``csv.reader`` splits it into exactly those fields and ``str.strip`` leaves them unchanged.
Empty lines are skipped by both paths; a line of only whitespace goes to the slow path.  Each
field pattern below is a subset of what the slow path accepts for that column.
"""
from __future__ import annotations

import codecs
import functools
import re
from pathlib import Path
from typing import Iterable, Mapping

__all__ = ["INTEGER", "TIMESTAMP", "DECIMAL", "choice", "decode_clean", "clean_columns"]

#: Non-negative integer without sign, spaces or ``_``; at most 15 digits, so ``100 * value``
#: fits in int64 and converts to float64 exactly (a subset of ``csvformat._INT_RE``).
INTEGER = r"[0-9]{1,15}"
#: A millisecond timestamp: like :data:`INTEGER`, up to 17 digits (100 * a 15-digit frame id).
TIMESTAMP = r"[0-9]{1,17}"
#: Decimal without ``+`` or exponent and at most 20 + 20 digits, so ``float()`` of it is finite
#: (below 1e20) and its squares cannot overflow (a subset of ``csvformat._FLOAT_RE``).
DECIMAL = r"-?(?:[0-9]{1,20}(?:\.[0-9]{0,20})?|\.[0-9]{1,20})"


def choice(words: Iterable[str]) -> str:
    """A pattern matching exactly one of ``words`` (longest first, so no prefix wins early)."""
    return "(?:" + "|".join(re.escape(w) for w in sorted(words, key=len, reverse=True)) + ")"


def decode_clean(path: Path) -> str | None:
    """The file as text if it is UTF-8 without ``"`` or ``\\r`` (module docstring), else None."""
    data = Path(path).read_bytes()
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8):]
    if b'"' in data or b"\r" in data:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


@functools.lru_cache(maxsize=32)
def _body_regex(fields: tuple[str, ...]) -> re.Pattern[str]:
    """Lines (``\\n``-terminated, the last one optionally not) that are empty or fullmatch the
    fields joined by ``,``; atomic groups, so a bad line fails in linear time."""
    line = ",".join(fields)
    return re.compile(rf"(?:(?>{line})?\n)*+(?>{line})?")


def clean_columns(path: Path, patterns: Mapping[str, str]) -> dict[str, list[str]] | None:
    """Column name -> the raw text of its fields, in file order, if ``path`` is certainly clean
    for ``patterns`` (column name -> field regex; the header must hold exactly these names,
    any order); ``None`` if anything is uncertain (the caller then reads row by row)."""
    text = decode_clean(path)
    if text is None:
        return None
    head, _, body = text.partition("\n")
    header = head.split(",")
    if len(header) != len(patterns) or set(header) != set(patterns):
        return None
    if _body_regex(tuple(patterns[name] for name in header)).fullmatch(body) is None:
        return None
    if "\n\n" in body or body.startswith("\n"):
        body = "\n".join(line for line in body.split("\n") if line)
    cells = body.rstrip("\n").replace("\n", ",").split(",") if body.strip("\n") else []
    width = len(header)
    return {name: cells[i::width] for i, name in enumerate(header)}
