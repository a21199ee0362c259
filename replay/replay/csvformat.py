"""Strict CSV primitives shared by the track reader and the signals reader.

Header and field checks live here once, so every reader reports problems the same way: a
:class:`~replay.errors.DatasetError` subclass naming file, line (1-based; the header is line 1)
and column (name and 1-based index).  Files are UTF-8 (a BOM is allowed; a line that is not
UTF-8 is reported with reason ``encoding``), with ``\n``, ``\r\n`` or ``\r`` line ends.
Completely empty lines carry no data and are ignored; surrounding whitespace of a field is
stripped.  Everything else is either parsed exactly or reported.
"""
from __future__ import annotations

import codecs
import csv
import io
import math
import re
from pathlib import Path
from typing import Iterator, Sequence

from .errors import DatasetError, SkipLog, report

__all__ = ["CsvTable", "parse_int", "parse_float", "parse_token"]

_INT_RE = re.compile(r"^[+-]?\d+$")


class CsvTable:
    """One CSV file with a validated header; iterate :meth:`rows` for ``(line, fields)``.

    ``columns`` is the required set of column names (any order, each exactly once, nothing
    else).  Header problems are always fatal (even in lenient mode): no row can be read safely.
    """

    def __init__(self, path: Path, columns: Sequence[str], error: type[DatasetError],
                 log: SkipLog | None = None) -> None:
        self.path = Path(path)
        self.error = error
        self.log = log
        self._handle = io.StringIO(self._decode(log), newline="")
        self._reader = csv.reader(self._handle)
        try:
            self.header = self._read_header(columns)
        except BaseException:
            self._handle.close()
            raise
        #: column name -> 0-based position in the file
        self.index = {name: i for i, name in enumerate(self.header)}

    def _decode(self, log: SkipLog | None) -> str:
        """The file as text (UTF-8, optional BOM).  A line that is not UTF-8 is reported
        (fatal in the header) and replaced by an empty line, keeping the line numbers."""
        data = self.path.read_bytes()
        if data.startswith(codecs.BOM_UTF8):
            data = data[len(codecs.BOM_UTF8):]
        try:
            return data.decode("utf-8")
        except UnicodeDecodeError:
            pass
        lines = []
        for number, raw in enumerate(data.splitlines(keepends=True), start=1):
            try:
                lines.append(raw.decode("utf-8"))
            except UnicodeDecodeError as exc:
                error = self._fail(f"not valid UTF-8 (byte {exc.start + 1} of the line)",
                                   "encoding", line=number)
                report(error, None if number == 1 else log)
                lines.append("\n")
        return "".join(lines)

    def _fail(self, detail: str, reason: str, line: int | None = 1, column: str | None = None,
              column_index: int | None = None) -> DatasetError:
        return self.error(detail, file=self.path, line=line, column=column,
                          column_index=column_index, reason=reason)

    def _read_header(self, columns: Sequence[str]) -> list[str]:
        try:
            header = [name.strip() for name in next(self._reader)]
        except StopIteration:
            raise self._fail("empty file: expected a header line "
                             + ",".join(columns), "missing-header") from None
        except csv.Error as exc:
            raise self._fail(f"unreadable header: {exc}", "csv-syntax") from None
        seen: set[str] = set()
        for i, name in enumerate(header, start=1):
            if name in seen:
                raise self._fail(f"duplicate column '{name}'", "duplicate-column", column=name,
                                 column_index=i)
            seen.add(name)
            if name not in columns:
                raise self._fail(f"unexpected column '{name}'; expected exactly the columns "
                                 + ",".join(columns), "extra-column", column=name, column_index=i)
        missing = [name for name in columns if name not in seen]
        if missing:
            raise self._fail("missing column(s) " + ", ".join(f"'{m}'" for m in missing)
                             + "; expected " + ",".join(columns), "missing-column")
        return header

    def __enter__(self) -> "CsvTable":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release the decoded text (also done when :meth:`rows` is exhausted)."""
        self._handle.close()

    def rows(self) -> Iterator[tuple[int, dict[str, str]]]:
        """Yield ``(line, {column: raw text})`` per data row; bad rows go through ``report``
        (raise in strict mode, skip and log in lenient mode)."""
        log = self.log
        width = len(self.header)
        with self._handle:
            while True:
                try:
                    fields = next(self._reader)
                except StopIteration:
                    return
                except csv.Error as exc:
                    report(self._fail(f"unreadable CSV row: {exc}", "csv-syntax",
                                      line=self._reader.line_num), log)
                    continue
                line = self._reader.line_num
                if not fields or (len(fields) == 1 and not fields[0].strip()):
                    continue
                if len(fields) != width:
                    report(self._fail(f"expected {width} fields, found {len(fields)}",
                                      "field-count", line=line), log)
                    continue
                yield line, {name: fields[i].strip() for i, name in enumerate(self.header)}

    def field_error(self, line: int, column: str, detail: str, reason: str) -> DatasetError:
        """The error for one field: located at ``line`` and the column's position."""
        return self._fail(detail, reason, line=line, column=column,
                          column_index=self.index[column] + 1)


def parse_int(table: CsvTable, line: int, row: dict[str, str], column: str) -> int:
    """The field as an integer literal (``12``, not ``12.0``), else a located error."""
    text = row[column]
    if not _INT_RE.match(text):
        raise table.field_error(line, column, f"expected an integer, found {text!r}",
                                "non-integer")
    return int(text)


def parse_float(table: CsvTable, line: int, row: dict[str, str], column: str) -> float:
    """The field as a finite float, else a located error (``nan``/``inf`` are rejected)."""
    text = row[column]
    try:
        value = float(text)
    except ValueError:
        raise table.field_error(line, column, f"expected a number, found {text!r}",
                                "non-numeric") from None
    if not math.isfinite(value):
        raise table.field_error(line, column, f"expected a finite number, found {text!r}",
                                "non-finite")
    return value


def parse_token(table: CsvTable, line: int, row: dict[str, str], column: str,
                pattern: re.Pattern[str], what: str) -> str:
    """The field as a string matching ``pattern`` (e.g. an id), else a located error."""
    text = row[column]
    if not pattern.match(text):
        raise table.field_error(line, column, f"expected {what}, found {text!r}", "bad-id")
    return text
