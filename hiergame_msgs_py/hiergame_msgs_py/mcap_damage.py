"""Reading what is readable of a damaged, finished bag (issue 13, D3).

:func:`read_readable` reads a finished bag chunk by chunk through the summary section's chunk
indexes: a chunk whose CRC, decompression or framing fails is reported as a
:class:`CorruptChunk` (byte offset, length, log-time range and topics from its index) and the
next chunk is read.  ``hiergame mcap info|summary`` use it to show the rest of the bag.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Message

from .mcap_io import (_CORRUPT, _RECOVER_HINT, BagError, BagMessage, _decode_record,
                      check_finished, mcap_path)

__all__ = ["CorruptChunk", "read_readable"]


@dataclass(frozen=True)
class CorruptChunk:
    """A chunk of a finished bag that cannot be read (CRC, decompression or framing).

    ``offset`` and ``length`` locate its record in the file; the log-time range and topics
    come from the summary section's chunk index (what the chunk held).
    """

    offset: int
    length: int
    start_ns: int
    end_ns: int
    topics: tuple[str, ...]
    error: str


def read_readable(path: Path | str, topics: Iterable[str] | None = None,
                  corrupt: list | None = None) -> Iterator[BagMessage]:
    """The messages of every readable chunk of a finished bag, in file order.

    Unlike :func:`read_bag` a corrupt chunk does not end the reading: it is appended to
    ``corrupt`` (a list, as a :class:`CorruptChunk`) and the next chunk is read.  Chunks are
    located through the summary section's chunk indexes, so the summary must be intact.
    """
    file = mcap_path(path)
    check_finished(file)
    wanted = None if topics is None else set(topics)
    with open(file, "rb") as stream:
        summary = _summary(file, stream)
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            stream.seek(index.chunk_start_offset)
            raw = stream.read(index.chunk_length)
            try:
                records = _chunk_records(raw)
            except _CORRUPT as exc:
                if corrupt is not None:
                    corrupt.append(_corrupt_chunk(index, summary, exc))
                continue
            for record in records:
                channel = summary.channels.get(getattr(record, "channel_id", -1))
                if not isinstance(record, Message) or channel is None or \
                        (wanted is not None and channel.topic not in wanted):
                    continue
                schema = summary.schemas.get(channel.schema_id)
                yield BagMessage(channel.topic, schema.name if schema else "",
                                 record.log_time, record.publish_time, record.data)


def _summary(file: Path, stream):
    """The summary section of a finished file, or a :class:`BagError`."""
    try:
        summary = make_reader(stream).get_summary()
    except (McapError, struct.error, ValueError, OSError) as exc:
        raise BagError(f"{file}: [bad-summary] the summary section is unreadable ({exc}); "
                       + _RECOVER_HINT.format(file=file)) from None
    if summary is None:
        raise BagError(f"{file}: [no-summary] the MCAP file has no summary section "
                       f"(unfinished recording?); " + _RECOVER_HINT.format(file=file))
    return summary


def _chunk_records(raw: bytes) -> list:
    """The records inside one chunk record (opcode, length, body), CRC-checked."""
    opcode, length = struct.unpack_from("<BQ", raw, 0)
    if opcode != Opcode.CHUNK or 9 + length != len(raw):
        raise ValueError(f"expected a chunk record of {len(raw)} bytes, found opcode "
                         f"{opcode:#04x} of length {length}")
    return _decode_record(opcode, raw[9:])


def _corrupt_chunk(index, summary, exc: Exception) -> CorruptChunk:
    """A :class:`CorruptChunk` from a chunk index and the error its reading raised."""
    topics = sorted({summary.channels[c].topic for c in index.message_index_offsets
                     if c in summary.channels})
    return CorruptChunk(index.chunk_start_offset, index.chunk_length, index.message_start_time,
                        index.message_end_time, tuple(topics), f"{type(exc).__name__}: {exc}")
