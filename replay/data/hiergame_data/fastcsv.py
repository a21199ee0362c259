"""Fast path of the strict CSV readers (issues 11, 12): prove a whole file clean in C-speed passes.

The row-by-row reader (:class:`hiergame_data.csvformat.CsvTable` and its field parsers) is the
single source of truth for every rule, error message and lenient skip, and costs about 40 us a
row.  This module only answers, for a whole file, "is every line certainly well-formed?": if
so, :func:`clean_lines` returns its lines (:func:`column_chunks` splits them into columns),
otherwise ``None`` and the caller reads the file row by row, which then reports exactly what
it always reported.  It is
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

The second half holds the per-track value rules as array operations over the rows grouped by
track (:func:`group_rows`; each row is checked against its predecessor in the track, which is
what a row-by-row reader that accepts every row compares it with).
"""
from __future__ import annotations

import codecs
import functools
import re
from pathlib import Path
from typing import Iterable, Iterator, Mapping

import numpy as np

__all__ = ["INTEGER", "TIMESTAMP", "DECIMAL", "MARGIN", "choice", "decode_clean", "clean_lines",
           "column_chunks", "group_rows", "increasing", "constant", "plausible"]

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


def clean_lines(path: Path, patterns: Mapping[str, str]) -> tuple[list[str], list[str]] | None:
    """(header, the non-empty data lines) if ``path`` is certainly clean for ``patterns``
    (column name -> field regex; the header must hold exactly these names, any order);
    ``None`` if anything is uncertain (the caller then reads row by row)."""
    text = decode_clean(path)
    if text is None:
        return None
    head, _, body = text.partition("\n")
    header = head.split(",")
    if len(header) != len(patterns) or set(header) != set(patterns):
        return None
    if _body_regex(tuple(patterns[name] for name in header)).fullmatch(body) is None:
        return None
    return header, [line for line in body.split("\n") if line]


def column_chunks(header: list[str], lines: list[str],
                  size: int = 1 << 14) -> Iterator[dict[str, list[str]]]:
    """Column name -> the raw fields of ``lines`` (clean, see :func:`clean_lines`), ``size``
    lines at a time, so that only one chunk's field strings are alive at once."""
    width = len(header)
    for start in range(0, len(lines), size):
        cells = ",".join(lines[start:start + size]).split(",")
        yield {name: cells[i::width] for i, name in enumerate(header)}


#: Relative margin of :func:`plausible`: a value within it of a limit is "not certain" and the
#: file goes to the slow path.  Both paths compute the same IEEE operations on the same
#: operands except ``hypot`` (``math.hypot`` there, ``numpy.hypot`` here), each within 1 ulp of
#: the exact value, so a speed, a displacement-implied speed or the mismatch of two such speeds
#: (all bounded by ``max_speed`` once checked) differs between the paths by at most ~1e-15
#: relative to ``max_speed``: 1e-9 is a million times that.
MARGIN = 1e-9


def group_rows(ids: list[str]) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(the ids in order of first appearance, the row order that groups the rows by id in
    that order and keeps file order within each, ``same``: whether grouped row i+1 belongs to
    the id of grouped row i)."""
    first = {agent_id: i for i, agent_id in enumerate(dict.fromkeys(ids))}
    codes = np.fromiter(map(first.__getitem__, ids), np.int64, len(ids))
    order = np.argsort(codes, kind="stable")
    grouped = codes[order]
    return list(first), order, grouped[1:] == grouped[:-1]


def increasing(frames: np.ndarray, same: np.ndarray, consecutive: bool) -> bool:
    """Grouped frame ids strictly increasing within each id (so none repeats); with
    ``consecutive``, by exactly one."""
    steps = np.diff(frames)[same]
    return bool((steps == 1).all() if consecutive else (steps >= 1).all())


def constant(values: np.ndarray, same: np.ndarray) -> bool:
    """Grouped ``values`` equal within each id (``==``: transitive, as no NaN reaches here)."""
    return bool((values[1:] == values[:-1])[same].all())


def plausible(x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, frames: np.ndarray,
              frame_period: float, same: np.ndarray, max_speed: float,
              max_mismatch: float) -> bool:
    """Certainly (by :data:`MARGIN`) every recorded speed ``hypot(vx, vy)``, every implied
    speed ``|p_i - p_prev| / dt`` within an id at most ``max_speed``, and the implied speed
    within ``max_mismatch`` of the two rows' mean recorded speed (grouped rows;
    ``dt = (frame_i - frame_prev) * frame_period``, computed as the row-by-row reader does)."""
    speed_limit = max_speed * (1.0 - MARGIN)
    v = np.hypot(vx, vy)
    if not (v <= speed_limit).all():
        return False
    dt = np.diff(frames)[same] * frame_period
    implied = np.hypot(np.diff(x)[same], np.diff(y)[same]) / dt
    if not (implied <= speed_limit).all():
        return False
    recorded = 0.5 * (v[1:][same] + v[:-1][same])
    limit = max_mismatch - MARGIN * (max_mismatch + 2.0 * max_speed)
    return bool((np.abs(implied - recorded) <= limit).all())
