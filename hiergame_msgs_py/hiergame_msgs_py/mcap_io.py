"""rosbag2-compatible MCAP recordings: writing, reading and recovering torn files (DESIGN.md 11).

A recording is a directory ``<bag>/`` holding ``metadata.yaml`` (rosbag2 bag-file information,
version 8) and ``<bag>_0.mcap``: profile ``ros2``, message encoding ``cdr``, schema encoding
``ros2msg`` with the full dependency text of :mod:`hiergame_msgs_py.definitions`, channel
metadata ``offered_qos_profiles`` / ``topic_type_hash`` and a ``rosbag2`` metadata record, as
rosbag2's MCAP storage writes them; so ``ros2 bag``, rosbags, Foxglove and the mcap tools read it.

Crash safety (a SIGKILL loses at most ``flush_period`` of data): messages are grouped in
chunks; a chunk is closed and written through to the operating system

* before a message whose log time is ``flush_period`` or more after the chunk's first message
  (data clock: deterministic, so the same sequence of ``write`` calls gives byte-identical
  files; messages are re-encoded with zeroed CDR padding, see ``canonical_cdr``), and
* by a background timer once its first message has waited ``flush_period`` of wall-clock time
  (for live recording when messages stop coming; off with ``wall_clock_flush=False``), and
* when it exceeds ``chunk_size`` bytes (the mcap writer's own rule).

Hence after ``write`` returns for a message at log time t, every message logged before
t - flush_period is in a complete chunk on disk.  A killed writer leaves no summary section and
no ``metadata.yaml``; :func:`recover` copies every complete chunk into a new valid bag.
A finished file with a corrupt chunk is read chunk by chunk by
:func:`hiergame_msgs_py.mcap_damage.read_readable`.
Command line: ``hiergame mcap recover TORN_BAG NEW_BAG`` and ``hiergame mcap info BAG``
(:mod:`hiergame_planner.commands.mcap`; this layer imports no upper one).

Writing raw CDR bytes needs neither rclpy nor the generated messages;
:meth:`BagWriter.write_message` and :meth:`BagMessage.decode` use ``rclpy.serialization``.
The ``rosidl_runtime_py`` wheel does not exist on PyPI, so :func:`message_class` does what its
``utilities.get_message`` does.
"""
from __future__ import annotations

import importlib
import io
import os
import struct
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping

import mcap
import yaml
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer

from . import definitions
from .cdr import CanonicalCdr, CdrError
from .mcap_sort import rewrite_sorted

__all__ = ["BagError", "WriterConfig", "DEFAULT_QOS", "BagWriter", "BagMessage", "TopicInfo",
           "BagInfo", "RecoveryReport", "message_class", "type_name_of", "read_bag", "bag_info",
           "mcap_path", "recover", "check_finished"]

#: rosbag2 metadata version written (Humble..Jazzy read it; rosbags reads up to 8).
METADATA_VERSION = 8
_MAGIC = b"\x89MCAP0\r\n"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}
_INFINITE = {"sec": 9223372036, "nsec": 854775807}
#: QoS recorded with a topic when none is given: reliable, volatile, keep last 10 (rosbag2's
#: integer enums: history 1 = keep last, reliability 1 = reliable, durability 2 = volatile,
#: liveliness 1 = automatic; durations "infinite").
DEFAULT_QOS = ({"history": 1, "depth": 10, "reliability": 1, "durability": 2,
                "deadline": _INFINITE, "lifespan": _INFINITE, "liveliness": 1,
                "liveliness_lease_duration": _INFINITE,
                "avoid_ros_namespace_conventions": False},)


class BagError(ValueError):
    """A bag that cannot be written or read as asked (names the file and what is wrong)."""


@dataclass(frozen=True)
class WriterConfig:
    """Chunking and flushing of :class:`BagWriter` (module docstring: crash safety).

    chunk_size: uncompressed bytes after which the mcap writer closes a chunk.
    flush_period: seconds of data (log time) and of wall-clock waiting after which a chunk is
        closed and written through; bounds what a SIGKILL loses.
    wall_clock_flush: run the wall-clock timer (off for byte-identical batch output).
    compression: ``zstd``, ``lz4`` or ``none`` (per chunk) of the finished file.  With
        ``sort_on_close`` the file being recorded is rewritten at ``close``, so its chunks are
        written uncompressed and compressed once, by the rewrite (a torn recording is an
        uncompressed but valid MCAP for :func:`recover`).  Writing and closing the EP0
        harness's bag (224 MB, 56 MB compressed) took 2.2-3.0 s with the live chunks
        compressed too, 1.6-1.8 s without.
    fsync: also ``os.fsync`` after each flush (survives power loss, not only a killed process).
    canonical_cdr: re-encode every message with zeroed CDR padding (:mod:`.cdr`), so that the
        bytes depend on the values only; rmw leaves the padding uninitialised (issue 13, D8).
        Off in :func:`recover`, which copies bytes verbatim.
    sort_on_close: at ``close`` rewrite the file in canonical order (:mod:`.mcap_sort`:
        messages by log time, topic, sequence; channels by topic), so that equal messages
        give equal bytes however topics interleaved on arrival (D8).  Off in :func:`recover`.
    """

    chunk_size: int = 1 << 20
    flush_period: float = 1.0
    wall_clock_flush: bool = True
    compression: str = "zstd"
    fsync: bool = False
    canonical_cdr: bool = True
    sort_on_close: bool = True

    def __post_init__(self) -> None:
        if self.chunk_size <= 0 or not self.flush_period > 0:
            raise ValueError(f"chunk_size and flush_period must be > 0, got {self.chunk_size}, "
                             f"{self.flush_period}")
        if self.compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of {sorted(_COMPRESSION)}, got "
                             f"{self.compression!r}")


def message_class(msg_type: str) -> type:
    """The generated Python class of ``pkg/msg/Name`` (``rosidl_runtime_py``'s ``get_message``)."""
    package, name = definitions.split_type(msg_type)
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError) as exc:
        raise BagError(f"message type {msg_type!r} is not importable ({exc}); is its package "
                       f"built and on sys.path?") from None


def type_name_of(message: Any) -> str:
    """``pkg/msg/Name`` of a generated message instance or class."""
    cls = message if isinstance(message, type) else type(message)
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def mcap_path(path: Path | str) -> Path:
    """The .mcap file of a bag directory (``<dir>/<dir>_0.mcap`` or the only .mcap), or ``path``."""
    path = Path(path)
    if path.is_file():
        return path
    if not path.is_dir():
        raise BagError(f"{path}: [no-such-path] no such bag directory or MCAP file")
    named = path / f"{path.name}_0.mcap"
    if named.is_file():
        return named
    files = sorted(path.glob("*.mcap"))
    if len(files) != 1:
        raise BagError(f"{path}: [ambiguous-bag] expected one .mcap file, found {[f.name for f in files]}")
    return files[0]


@dataclass
class _Topic:
    name: str
    msg_type: str
    channel_id: int
    qos: str
    type_hash: str
    count: int = 0


class BagWriter:
    """Write a rosbag2-compatible MCAP bag directory; use as a context manager.

    ``add_topic`` registers a topic with its type (schema text from the ``.msg`` files unless
    given, as :func:`recover` does); ``write`` takes CDR bytes and a log time in nanoseconds;
    ``write_message`` serializes with rclpy first.  ``close`` finishes the MCAP file and writes
    ``metadata.yaml``.  Thread safe (the flush timer runs in a daemon thread).
    """

    def __init__(self, path: Path | str, config: WriterConfig = WriterConfig(), *,
                 custom_data: Mapping[str, str] | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path} exists already; a bag is never overwritten")
        self.config, self._clock = config, clock
        self.custom_data = dict(custom_data or {})
        self.path.mkdir(parents=True)
        self.file = self.path / f"{self.path.name}_0.mcap"
        self._stream = open(self.file, "wb")
        live = "none" if config.sort_on_close else config.compression
        self._writer = Writer(self._stream, chunk_size=config.chunk_size,
                              compression=_COMPRESSION[live])
        self._library = f"hiergame_msgs_py mcap_io; mcap {mcap.__version__}"
        self._writer.start(profile="ros2", library=self._library)
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._cdr = CanonicalCdr() if config.canonical_cdr else None
        self._lock = threading.RLock()
        self._chunk_start: int | None = None   # log time of the open chunk's first message
        self._chunk_wall: float | None = None  # wall time it arrived
        self._period_ns = int(round(config.flush_period * 1e9))
        self._span: list[int] = []  # [first, last] log time written
        self._count = 0
        self.flushes = 0
        self._closed = False
        self._stop = threading.Event()
        self._timer = None
        if config.wall_clock_flush:
            self._timer = threading.Thread(target=self._run_timer, name=f"bag-flush {self.path}",
                                           daemon=True)
            self._timer.start()

    # -------------------------------------------------------------- topics and messages
    def add_topic(self, topic: str, msg_type: str, *, definition: str | None = None,
                  type_hash: str | None = None, qos: str | None = None) -> None:
        """Register ``topic`` with type ``pkg/msg/Name`` (idempotent for the same type)."""
        msg_type = definitions.type_name(msg_type)
        with self._lock:
            self._check_open()
            known = self._topics.get(topic)
            if known is not None:
                if known.msg_type != msg_type:
                    raise BagError(f"{self.file}: topic {topic} has type {known.msg_type}, "
                                   f"not {msg_type}")
                return
            if msg_type not in self._schemas:
                text = definitions.full_text(msg_type) if definition is None else definition
                if self._cdr is not None:
                    try:
                        self._cdr.add(msg_type, text)
                    except CdrError as exc:
                        raise BagError(f"{self.file}: [bad-schema] topic {topic}: {exc}"
                                       ) from None
                self._schemas[msg_type] = self._writer.register_schema(
                    msg_type, "ros2msg", text.encode("utf-8"))
            digest = definitions.type_hash(msg_type) if type_hash is None else type_hash
            qos_text = yaml.safe_dump(list(DEFAULT_QOS), sort_keys=False) if qos is None else qos
            channel = self._writer.register_channel(
                topic, "cdr", self._schemas[msg_type],
                {"offered_qos_profiles": qos_text, "topic_type_hash": digest})
            self._topics[topic] = _Topic(topic, msg_type, channel, qos_text, digest)

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, already_canonical: bool = False) -> None:
        """Append one CDR-serialized message of a registered topic.

        ``already_canonical``: ``data`` came from :meth:`CanonicalCdr.canonical` or
        ``trimmed`` (a node's own message, ``nodes.common.serialized``), so its padding is
        zeroed and it is not walked a second time; bytes from elsewhere always are."""
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise BagError(f"{self.file}: log time must be >= 0 ns, got {log_time_ns}")
        with self._lock:
            self._check_open()
            entry = self._topics.get(topic)
            if entry is None:
                raise BagError(f"{self.file}: topic {topic!r} is not registered (add_topic)")
            if self._cdr is not None and not already_canonical:
                try:
                    data = self._cdr.canonical(data, entry.msg_type)
                except CdrError as exc:
                    raise BagError(f"{self.file}: [bad-cdr] topic {topic} at log time "
                                   f"{log_time_ns} ns: {exc}") from None
            if self._chunk_start is not None and \
                    abs(log_time_ns - self._chunk_start) >= self._period_ns:
                self._flush_locked()
            self._writer.add_message(entry.channel_id, log_time_ns, bytes(data),
                                     log_time_ns if publish_time_ns is None else
                                     int(publish_time_ns), entry.count)
            entry.count += 1
            self._count += 1
            self._span = [min(self._span[0], log_time_ns), max(self._span[1], log_time_ns)] \
                if self._span else [log_time_ns, log_time_ns]
            if self._chunk_start is None:
                self._chunk_start, self._chunk_wall = log_time_ns, self._clock()

    def write_message(self, topic: str, message: Any, log_time_ns: int,
                      publish_time_ns: int | None = None) -> None:
        """Serialize ``message`` with rclpy and write it (registers the topic if needed)."""
        from rclpy.serialization import serialize_message  # lazy: start-up (rclpy)

        self.add_topic(topic, type_name_of(message))
        self.write(topic, serialize_message(message), log_time_ns, publish_time_ns)

    # -------------------------------------------------------------- flushing
    def flush(self) -> None:
        """Close the open chunk and write everything through to the operating system."""
        with self._lock:
            self._check_open()
            self._flush_locked()

    def flush_due(self, now: float | None = None) -> bool:
        """Flush if the open chunk's first message has waited ``flush_period`` (wall clock).

        The timer thread calls this; ``now`` (seconds of the writer's clock) is for tests.
        Returns whether it flushed.
        """
        with self._lock:
            if self._closed or self._chunk_wall is None:
                return False
            now = self._clock() if now is None else now
            if now - self._chunk_wall < self.config.flush_period:
                return False
            self._flush_locked()
            return True

    def _flush_locked(self) -> None:
        if self._chunk_start is None:
            return
        self._writer.flush()
        if self.config.fsync:
            os.fsync(self._stream.fileno())
        self._chunk_start = self._chunk_wall = None
        self.flushes += 1

    def _run_timer(self) -> None:
        while not self._stop.wait(self.config.flush_period / 4.0):
            self.flush_due()

    # -------------------------------------------------------------- closing
    def close(self) -> "BagInfo":
        """Finish the MCAP file, write ``metadata.yaml``; returns the bag's :class:`BagInfo`."""
        with self._lock:
            if self._closed:
                return bag_info(self.path)
            self._stop.set()
            meta = self._metadata()
            self._writer.add_metadata("rosbag2", {"serialized_metadata": meta})
            self._writer.finish()
            self._stream.close()
            self._closed = True
        if self._timer is not None:
            self._timer.join()
        if self.config.sort_on_close and self._count:
            rewrite_sorted(self.file, meta, library=self._library,
                           chunk_size=self.config.chunk_size,
                           compression=_COMPRESSION[self.config.compression],
                           period_ns=self._period_ns)
        (self.path / "metadata.yaml").write_text(meta, encoding="utf-8")
        return bag_info(self.path)

    def _metadata(self) -> str:
        start, end = self._span or [0, 0]
        duration = end - start
        span = {"starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration}}
        info = {
            "version": METADATA_VERSION, "storage_identifier": "mcap",
            "relative_file_paths": [self.file.name], **span,
            "message_count": self._count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.msg_type,
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": t.qos,
                                    "type_description_hash": t.type_hash},
                 "message_count": t.count} for t in self._ordered_topics()],
            "compression_format": "", "compression_mode": "",
            "files": [{"path": self.file.name, **span, "message_count": self._count}],
            "custom_data": dict(self.custom_data), "ros_distro": "jazzy"}
        return yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)

    def _ordered_topics(self) -> list[_Topic]:
        """Topics in registration order, or by name when the file is sorted on close."""
        topics = list(self._topics.values())
        return sorted(topics, key=lambda t: t.name) if self.config.sort_on_close else topics

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"{self.file}: the bag is closed")

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ------------------------------------------------------------------------------ reading

@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type, times (ns) and CDR bytes."""

    topic: str
    msg_type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes

    def decode(self) -> Any:
        """The message object (rclpy deserialization into the generated class)."""
        from rclpy.serialization import deserialize_message  # lazy: start-up (rclpy)

        return deserialize_message(self.data, message_class(self.msg_type))


@dataclass(frozen=True)
class TopicInfo:
    """A topic of a bag: its type and message count."""

    msg_type: str
    count: int


@dataclass(frozen=True)
class BagInfo:
    """What a finished bag holds (from the MCAP summary section)."""

    path: Path
    file: Path
    topics: Mapping[str, TopicInfo]
    messages: int
    chunks: int
    start_ns: int
    end_ns: int
    profile: str


#: Bytes of the smallest finished MCAP file: magic, footer record (opcode, length, two offsets,
#: CRC) and magic again; anything shorter cannot hold a summary section.
_MIN_FINISHED = 2 * len(_MAGIC) + 1 + 8 + 8 + 8 + 4
_RECOVER_HINT = "`hiergame mcap recover {file} NEW_BAG` copies the complete chunks"


def check_finished(file: Path) -> int:
    """The size of ``file`` if it can be a finished MCAP file; else a :class:`BagError`.

    Catches what the mcap reader reports badly: an empty file, a bad magic, a file shorter
    than magic + footer + magic (it used to raise ``[Errno 22] Invalid argument`` from a seek
    before the start) and a file without the closing magic (an unfinished recording).
    """
    size = file.stat().st_size
    if size == 0:
        raise BagError(f"{file}: [empty-file] the file is empty (0 bytes); not an MCAP file")
    with open(file, "rb") as stream:
        head = stream.read(len(_MAGIC))
        stream.seek(max(size - len(_MAGIC), 0))
        tail = stream.read(len(_MAGIC))
    if not (head == _MAGIC or (size < len(_MAGIC) and _MAGIC.startswith(head))):
        raise BagError(f"{file}: [bad-magic] not an MCAP file (bad magic)")
    if size < _MIN_FINISHED or tail != _MAGIC:
        raise BagError(f"{file}: [unfinished] only {size} bytes and no footer: an unfinished "
                       f"recording; " + _RECOVER_HINT.format(file=file))
    return size


def read_bag(path: Path | str, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """The messages of a finished bag (directory or .mcap file) in file order."""
    file = mcap_path(path)
    check_finished(file)
    wanted = None if topics is None else set(topics)
    with open(file, "rb") as stream:
        try:
            reader = make_reader(stream)
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                if wanted is None or channel.topic in wanted:
                    yield BagMessage(channel.topic, schema.name if schema else "",
                                     message.log_time, message.publish_time, message.data)
        except _CORRUPT as exc:
            raise BagError(f"{file}: [corrupt-record] not a complete MCAP file "
                           f"({type(exc).__name__}: {exc}); "
                           + _RECOVER_HINT.format(file=file)) from None


def bag_info(path: Path | str) -> BagInfo:
    """Topics, counts, chunks and time span of a finished bag."""
    file = mcap_path(path)
    check_finished(file)
    with open(file, "rb") as stream:
        try:
            reader = make_reader(stream)
            header = reader.get_header()
            summary = reader.get_summary()
        except (McapError, struct.error, ValueError, OSError) as exc:
            raise BagError(f"{file}: [bad-summary] not a complete MCAP file ({exc}); "
                           + _RECOVER_HINT.format(file=file)) from None
    if summary is None or summary.statistics is None:
        raise BagError(f"{file}: [no-summary] the MCAP file has no summary section "
                       f"(unfinished recording?); " + _RECOVER_HINT.format(file=file))
    stats = summary.statistics
    missing = sorted({c.schema_id for c in summary.channels.values()} - set(summary.schemas))
    if missing:
        raise BagError(f"{file}: [bad-summary] the summary section names schema {missing[0]} "
                       f"but holds no such schema (a damaged summary); "
                       + _RECOVER_HINT.format(file=file))
    topics = {c.topic: TopicInfo(summary.schemas[c.schema_id].name,
                                 stats.channel_message_counts.get(c.id, 0))
              for c in summary.channels.values()}
    return BagInfo(Path(path), file, topics, stats.message_count, stats.chunk_count,
                   stats.message_start_time, stats.message_end_time, header.profile)


# ------------------------------------------------------------------------------ recovery

@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover` copied: messages and chunks, and where and why reading stopped."""

    source: Path
    destination: Path
    messages: int
    chunks: int
    bytes_read: int
    bytes_total: int
    stopped: str
    topics: Mapping[str, int] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        """True when the source was a finished file (reading reached its footer)."""
        return self.stopped == "footer"


#: What a damaged record can raise while it is parsed, checked (CRC) and decompressed.
_CORRUPT = (McapError, struct.error, ValueError, EOFError, RuntimeError, zstandard.ZstdError)


def _records(data: bytes) -> Iterator[tuple[int, int, bytes]]:
    """(offset, opcode, body) of every whole top-level record after the magic.

    Stops at the first record whose length runs past the end of the data (the torn tail).
    """
    pos = len(_MAGIC)
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        end = pos + 9 + length
        if end > len(data):
            return
        yield pos, opcode, data[pos + 9:end]
        pos = end


def recover(source: Path | str, destination: Path | str,
            config: WriterConfig = WriterConfig(wall_clock_flush=False, canonical_cdr=False,
                                                sort_on_close=False)) -> RecoveryReport:
    """Copy every complete chunk (and unchunked message) of a possibly torn bag into a new bag.

    Reads the source record by record; a chunk counts when it is whole and its CRC and
    decompression check out.  Reading stops at the first incomplete or corrupt record.  Schemas
    (with their definition text) and channels (QoS, type hash) are copied verbatim, so no
    ``.msg`` file or rclpy is needed.
    """
    file = mcap_path(source)
    data = file.read_bytes()
    if not (data.startswith(_MAGIC) or _MAGIC.startswith(data)):
        raise BagError(f"{file}: [bad-magic] not an MCAP file (bad magic)")
    state = _Scan(min(len(_MAGIC), len(data)))
    if not data:  # a writer killed before its first flush leaves an empty file
        state.stopped = "empty file (0 bytes)"
    writer = BagWriter(destination, config)
    try:
        for offset, opcode, body in _records(data):
            if not state.take(writer, offset, opcode, body):
                break
    finally:
        writer.close()
    return RecoveryReport(file, Path(destination), state.count, state.chunks, state.read,
                          len(data), state.stopped, dict(state.topics))


class _Scan:
    """Recovery state: schemas and channels seen, what was copied, where and why it stopped."""

    def __init__(self, read: int) -> None:
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.topics: dict[str, int] = {}
        self.count = self.chunks = 0
        self.read = read  # the magic (or the part of it the file has)
        self.stopped = "end of data (torn file)"

    def take(self, writer: BagWriter, offset: int, opcode: int, body: bytes) -> bool:
        """Copy one whole top-level record's messages; False when reading must stop."""
        try:
            inner = _decode_record(opcode, body)
        except _CORRUPT as exc:
            self.stopped = f"corrupt record at byte {offset}: {type(exc).__name__}: {exc}"
            return False
        for record in inner:
            if isinstance(record, Schema):
                self.schemas[record.id] = record
            elif isinstance(record, Channel):
                self.channels[record.id] = record
            elif isinstance(record, Message):
                channel = self.channels.get(record.channel_id)
                if channel is None or channel.schema_id not in self.schemas:
                    self.stopped = (f"message on unknown channel {record.channel_id} in the "
                                    f"record at byte {offset}")
                    return False
                _copy(writer, record, self.schemas[channel.schema_id], channel)
                self.topics[channel.topic] = self.topics.get(channel.topic, 0) + 1
                self.count += 1
        self.chunks += opcode == Opcode.CHUNK
        self.read = offset + 9 + len(body)
        if opcode == Opcode.FOOTER:
            self.stopped = "footer"
            return False
        return True


def _decode_record(opcode: int, body: bytes) -> list:
    """The schema / channel / message records inside one top-level record."""
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.CHUNK:
        return breakup_chunk(Chunk.read(stream), validate_crc=True)
    if opcode == Opcode.SCHEMA:
        return [Schema.read(stream)]
    if opcode == Opcode.CHANNEL:
        return [Channel.read(stream)]
    if opcode == Opcode.MESSAGE:
        return [Message.read(stream, len(body))]
    return []


def _copy(writer: BagWriter, message: Message, schema: Schema, channel: Channel) -> None:
    """Write one recovered message, registering its topic from the source's records."""
    writer.add_topic(channel.topic, schema.name, definition=schema.data.decode("utf-8"),
                     type_hash=channel.metadata.get("topic_type_hash", ""),
                     qos=channel.metadata.get("offered_qos_profiles", ""))
    writer.write(channel.topic, message.data, message.log_time, message.publish_time)
