"""A finished bag rewritten in a canonical order (issue 13, D8).

Live recording writes messages as they arrive: two topics stamped with the same time (the
replay's ``/clock`` and ``/hiergame/map_markers``) arrive in either order, and topics are
registered (channel ids assigned) in order of first arrival.  :func:`rewrite_sorted`
rewrites the finished file with

* schemas and channels registered in order of topic name,
* messages ordered by (log time, topic, sequence) -- sequence is the per-topic arrival count,
  so each topic keeps its own order, and
* chunks closed by the data-clock rule of :class:`~hiergame_msgs_py.mcap_io.BagWriter` (and
  ``chunk_size``), never by the wall clock,

so that the same messages give the same bytes however they interleaved on arrival.  The new
file replaces the old one atomically (``os.replace``); the recording itself keeps the crash
safety of the writer, the rewrite only happens at ``close``.
"""
from __future__ import annotations

import itertools
import os
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer

__all__ = ["rewrite_sorted"]


def rewrite_sorted(file: Path, metadata: str, *, library: str, chunk_size: int,
                   compression, period_ns: int) -> None:
    """Rewrite the finished MCAP ``file`` in canonical order with the ``rosbag2`` record
    ``metadata`` (module docstring); ``compression`` is a ``mcap.writer.CompressionType``."""
    tmp = file.with_name(file.name + ".sorting")
    with open(file, "rb") as source, open(tmp, "wb") as target:
        reader = make_reader(source)
        summary = reader.get_summary()
        writer = Writer(target, chunk_size=chunk_size, compression=compression)
        writer.start(profile=reader.get_header().profile, library=library)
        channels = _register(writer, summary)
        chunk_start = None
        messages = reader.iter_messages(log_time_order=True)
        for _, group in itertools.groupby(messages, key=lambda item: item[2].log_time):
            for _, channel, message in sorted(group, key=lambda i: (i[1].topic, i[2].sequence)):
                if chunk_start is not None and message.log_time - chunk_start >= period_ns:
                    writer.flush()
                    chunk_start = None
                writer.add_message(channels[channel.id], message.log_time, message.data,
                                   message.publish_time, message.sequence)
                chunk_start = message.log_time if chunk_start is None else chunk_start
        writer.add_metadata("rosbag2", {"serialized_metadata": metadata})
        writer.finish()
    os.replace(tmp, file)


def _register(writer: Writer, summary) -> dict[int, int]:
    """Schemas and channels of ``summary`` registered in topic order: {old id: new id}."""
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    for channel in sorted(summary.channels.values(), key=lambda c: c.topic):
        schema = summary.schemas[channel.schema_id]
        if schema.id not in schemas:
            schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                        schema.data)
        channels[channel.id] = writer.register_channel(
            channel.topic, channel.message_encoding, schemas[schema.id],
            dict(sorted(channel.metadata.items())))
    return channels
