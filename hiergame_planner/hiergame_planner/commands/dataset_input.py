"""Dataset input shared by every command that reads one: ``--lenient`` and the window check.

* ``--lenient`` (issue 13): bad rows are skipped, each one counted, instead of stopping at the
  first; the command prints a skip summary on stderr (:func:`skip_summary`) so no row is lost
  without a word.  It sets ``reader.lenient`` (:class:`hiergame_data.interaction.ReaderConfig`).
* Empty windows (issue 13): ``--start``/``--end`` that are reversed or lie wholly outside the
  data select nothing; that is an error naming the data's time range, never "0 games".
"""
from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass

from hiergame_data.errors import DatasetError

#: How many skipped rows the summary lists one by one (the counts cover all of them).
SHOWN_SKIPS = 5


def add_lenient_option(parser) -> None:
    """Add ``--lenient`` to a sub-command that reads a dataset."""
    parser.add_argument("--lenient", action="store_true",
                        help="skip bad dataset rows (each counted, summary on stderr) instead "
                             "of stopping at the first (reader.lenient)")


def reader_config(lenient: bool, base=None):
    """``base`` (the ``reader`` section of a loaded config; default: the defaults) with
    ``--lenient`` applied."""
    from hiergame_data.interaction import ReaderConfig  # lazy: start-up

    base = ReaderConfig() if base is None else base
    return dataclasses.replace(base, lenient=True) if lenient else base


def open_recording(name: str, reader, command: str):
    """Open dataset ``name`` with ``reader`` (a ReaderConfig); in lenient mode print the skip
    summary to stderr, prefixed with the command (``hiergame games``)."""
    from hiergame_data.catalog import open_dataset  # lazy: start-up

    recording = open_dataset(name, config=reader)
    if reader.lenient:
        print(f"{command}: {skip_summary(recording)}", file=sys.stderr)
    return recording


def skip_summary(recording) -> str:
    """``lenient: N rows skipped (reason n, ...)`` and the first rows' messages, or 0 rows."""
    total = len(recording.skipped_rows)
    if not total:
        return "lenient: 0 rows skipped"
    counts = ", ".join(f"{reason} {n}" for reason, n in recording.skipped.items())
    lines = [f"lenient: {total} row{'s' if total != 1 else ''} skipped ({counts})"]
    lines += [f"  skipped {row.message}" for row in recording.skipped_rows[:SHOWN_SKIPS]]
    if total > SHOWN_SKIPS:
        lines.append(f"  ... and {total - SHOWN_SKIPS} more")
    return "\n".join(lines)


def check_window(recording, start: float | None, end: float | None) -> None:
    """Raise a ``DatasetError`` [empty-window] if ``start..end`` [s] selects no frame of
    ``recording``: reversed, or wholly before or after the data (``None``: unbounded)."""
    lo, hi = recording.start, recording.end
    covers = f"{recording.source} covers {lo:.1f} .. {hi:.1f} s"
    if start is not None and end is not None and start > end:
        raise DatasetError(f"--start {start:g} is after --end {end:g}; {covers}",
                           reason="empty-window")
    if start is not None and start > hi + 1e-9:
        raise DatasetError(f"--start {start:g} s is after the data; {covers}",
                           reason="empty-window")
    if end is not None and end < lo - 1e-9:
        raise DatasetError(f"--end {end:g} s is before the data; {covers}",
                           reason="empty-window")


@dataclass(frozen=True)
class RecordingInfo:
    """What a study needs of a recording once it has been read and checked (issue 12): its
    frame ids (the planning steps), source, map path and recording id (game ids, ground
    truth), without its tracks.  A driver of many recordings keeps these instead of the
    recordings (tens of MB each), and each task reads its recording itself."""

    source: str
    map_path: str
    recording_id: str
    frame_ids: tuple[int, ...]

    @classmethod
    def of(cls, recording) -> "RecordingInfo":
        """The info of an opened recording."""
        return cls(recording.source, str(recording.map_path),
                   getattr(recording, "recording_id", "") or "",
                   tuple(int(f) for f in recording.frame_ids))


def open_recordings(names, reader, command: str, keep_going: bool, start, end,
                    light: bool = False):
    """Open every recording of the dataset (``names``: single-recording names) and check the
    window on each.  Bad ones are all named; without ``keep_going`` that is an error before
    anything is computed, with it they are left out.  Returns (recordings, names, skipped);
    with ``light`` the recordings are :class:`RecordingInfo` (each recording is dropped once
    checked, so only one is in memory at a time)."""
    opened, kept, bad = [], [], []
    for name in names:
        try:
            recording = open_recording(name, reader, command)
            check_window(recording, start, end)
        except (ValueError, OSError) as exc:
            if len(names) == 1:
                raise  # one recording: its own one-line error, as every command gives it
            bad.append(f"{name}: {exc}")
            continue
        opened.append(RecordingInfo.of(recording) if light else recording)
        kept.append(name)
        del recording
    if bad and (not keep_going or not opened):
        more = "" if keep_going else " (--keep-going leaves them out)"
        raise ValueError(f"{len(bad)} of {len(names)} recording(s) cannot be used{more}:\n  "
                         + "\n  ".join(bad))
    for message in bad:
        print(f"{command}: left out {message}", file=sys.stderr)
    return opened, kept, tuple(bad)
