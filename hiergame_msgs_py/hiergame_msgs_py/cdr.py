"""Canonical CDR: message bytes with zeroed alignment padding (issue 13, D8; issue 11).

The rmw serializers behind ``rclpy.serialization.serialize_message`` (and so every message a
node publishes) leave the alignment padding of CDR uninitialised: the same message gives
different bytes in different processes.  :class:`CanonicalCdr` zeroes that padding in place:
from the topic's own schema text (``ros2msg``, as the bag stores it) it generates, once per
type, a walker that steps over the CDR layout (XCDR1, little endian: every primitive aligned
to its size relative to the payload after the 4-byte encapsulation header, sequences as a
uint32 count then the elements, aligned only when not empty) and overwrites every padding gap
with zeros.  Runs of fixed-size values (a ``float64[]``, a ``geometry_msgs/Point[]``) are
stepped over in one move, so the cost grows with the number of fields and sequences, not
with the number of values.  The values are untouched; the bytes are then a function of the
values only.  A message received over DDS ends with up to 3 bytes padding it to a multiple
of 4 (announced in the encapsulation options); they are kept, zeroed, so the length never
changes.  :meth:`CanonicalCdr.trimmed` cuts bytes that run on past the message (a serializer's
unused buffer) to the message's own length.

:meth:`CanonicalCdr.reencoded` is the brute-force twin the tests compare against: decode with
rosbags' pure-Python CDR decoder and encode again (which writes zero padding) -- the same
bytes, about ten times slower (it builds every value as an object).

It needs neither rclpy nor the generated messages: the types come from the schema text.
"""
from __future__ import annotations

import struct
from typing import Callable

from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

__all__ = ["CdrError", "CanonicalCdr"]

#: Size (= CDR alignment) of each primitive type.
_SIZES = {"bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
          "int32": 4, "uint32": 4, "float32": 4, "int64": 8, "uint64": 8, "float64": 8}
#: Little-endian CDR (XCDR1) encapsulation, as rosbags writes it: kind 0x0001, options 0.
_HEADER = b"\x00\x01\x00\x00"
_ZEROS = bytes(8)
_UINT32 = struct.Struct("<I").unpack_from


class CdrError(ValueError):
    """Bytes that do not decode with their type's schema, or a schema that does not parse."""


class _Truncated(Exception):
    """Raised by a walker whose bytes end before the layout does."""


def register_schema(store, msg_type: str, definition: str) -> None:
    """Register ``pkg/msg/Name`` and the types it uses, parsed from its ``ros2msg`` schema
    text, in the rosbags typestore ``store`` (those already there are kept); a text that does
    not parse is a :class:`CdrError` naming the type."""
    try:
        types = get_types_from_msg(definition, msg_type)
        store.register({k: v for k, v in types.items() if k not in store.fielddefs})
    except Exception as exc:  # rosbags raises its own parser / typesys errors
        raise CdrError(f"{msg_type}: the schema text does not parse "
                       f"({type(exc).__name__}: {_one_line(exc)})") from None


class CanonicalCdr:
    """Zeroes the CDR padding of messages of the types registered with :meth:`add`."""

    def __init__(self) -> None:
        self._store = get_typestore(Stores.EMPTY)
        self._types: set[str] = set()
        self._walkers: dict[str, Callable] = {}

    def add(self, msg_type: str, definition: str) -> None:
        """Register ``pkg/msg/Name`` and its dependencies from its ``ros2msg`` schema text."""
        if msg_type in self._types:
            return
        register_schema(self._store, msg_type, definition)
        _Compiler(self._store.fielddefs, self._walkers).walker(msg_type)
        self._types.add(msg_type)

    def canonical(self, data: bytes, msg_type: str) -> bytes:
        """``data`` (CDR of ``msg_type``) with every padding byte zeroed."""
        body, end = self._walk(data, msg_type)
        return self._finish(data, body, end + 4, msg_type)

    def trimmed(self, data: bytes, msg_type: str) -> bytes:
        """``data`` (CDR of ``msg_type``, then any number of unused bytes) cut to the
        message's own length, padding zeroed: the bytes a publisher sends for the message.
        ``rclpy.serialization.serialize_message`` on Fast DDS sizes its buffer by the type's
        size estimate and returns all of it (issue 11: worker processes serialize what their
        node then publishes as bytes); the unused bytes are not zeros."""
        body, end = self._walk(data, msg_type)
        return _HEADER + bytes(memoryview(body)[:end])

    def _walk(self, data: bytes, msg_type: str) -> tuple[bytearray, int]:
        """(the payload after the header with its padding zeroed, where the message ends
        in it)."""
        walk = self._walker(msg_type)
        if len(data) < 4 or bytes(data[:2]) != _HEADER[:2]:
            raise CdrError(f"{msg_type}: {len(data)} bytes do not decode as its CDR "
                           f"(not a little-endian CDR encapsulation)")
        body = bytearray(memoryview(data)[4:])
        try:
            return body, walk(body, 0, len(body))
        except (_Truncated, struct.error):
            raise CdrError(f"{msg_type}: {len(data)} bytes do not decode as its CDR "
                           f"(they end inside the message)") from None

    def reencoded(self, data: bytes, msg_type: str) -> bytes:
        """The same as :meth:`canonical` the slow way (decode and encode with rosbags); the
        reference the tests check :meth:`canonical` against."""
        self._walker(msg_type)
        try:
            value = self._store.deserialize_cdr(bytes(data), msg_type)
            out = bytes(self._store.serialize_cdr(value, msg_type))
        except Exception as exc:  # truncated or malformed bytes
            raise CdrError(f"{msg_type}: {len(data)} bytes do not decode as its CDR "
                           f"({type(exc).__name__}: {_one_line(exc)})") from None
        return self._finish(data, bytearray(out[4:]), len(out), msg_type)

    def _walker(self, msg_type: str) -> Callable:
        if msg_type not in self._types:
            raise CdrError(f"{msg_type}: type not registered (add)")
        return self._walkers[msg_type]

    @staticmethod
    def _finish(data: bytes, body: bytearray, used: int, msg_type: str) -> bytes:
        """Header plus ``body[:used - 4]``; DDS tail padding (up to 3 bytes to a multiple of
        4, announced in the encapsulation options, bytes 2-3) is kept with the options and
        zeroed; any other length mismatch is an error."""
        tail = len(data) - used
        if 0 < tail < 4 and len(data) % 4 == 0:
            return bytes(data[:4]) + bytes(body[:used - 4]) + bytes(tail)
        if tail:
            raise CdrError(f"{msg_type}: {len(data)} bytes re-encode to {used} bytes "
                           f"(trailing data or a schema that differs from the sender's)")
        return _HEADER + bytes(body)


class _Compiler:
    """Generates one walker function per message type: ``walk(b, p, n) -> p``, stepping over
    ``b`` (the payload after the header, a bytearray of length ``n``) from offset ``p``,
    zeroing each alignment gap, returning the offset after the message."""

    def __init__(self, fielddefs: dict, walkers: dict[str, Callable]):
        self.fielddefs, self.walkers = fielddefs, walkers

    def walker(self, name: str) -> Callable:
        if name not in self.walkers:
            for _, (kind, desc) in self.fielddefs[name][1]:  # dependencies first
                for sub in _names(kind, desc):
                    self.walker(sub)
            self.walkers[name] = self._compile(name)
        return self.walkers[name]

    def flat(self, kind, desc) -> tuple[int, int] | None:
        """(size, alignment) of a field whose layout never has padding inside once its
        start is aligned: a primitive, or a message of primitives all of one size (Point,
        Quaternion, ColorRGBA, Time); else None."""
        if kind == Nodetype.BASE:
            size = _SIZES.get(desc[0])
            return (size, size) if size else None
        if kind != Nodetype.NAME:
            return None
        parts = [self.flat(k, d) for _, (k, d) in self.fielddefs[desc][1]]
        if not parts or None in parts or len({a for _, a in parts}) != 1:
            return None
        return sum(s for s, _ in parts), parts[0][1]

    def _compile(self, name: str) -> Callable:
        lines = ["def walk(b, p, n):"]
        for field, (kind, desc) in self.fielddefs[name][1]:
            lines += [f"    # {field}"] + self._field(kind, desc, "    ", 0)
        lines += ["    if p > n:", "        raise _Truncated", "    return p"]
        scope = {"_Truncated": _Truncated, "_UINT32": _UINT32, "_ZEROS": _ZEROS,
                 "W": self.walkers}
        exec(compile("\n".join(lines), f"<cdr walker {name}>", "exec"), scope)  # noqa: S102
        return scope["walk"]

    def _field(self, kind, desc, ind: str, depth: int) -> list[str]:
        """Code stepping over one value of the field type ``(kind, desc)``."""
        flat = self.flat(kind, desc)
        if flat is not None:
            return _align(flat[1], ind) + [f"{ind}p += {flat[0]}"]
        if kind == Nodetype.BASE:
            if desc[0] != "string":
                raise CdrError(f"CDR type {desc[0]!r} is not supported")
            return _align(4, ind) + _count(ind, "L") + [f"{ind}p += L"]
        if kind == Nodetype.NAME:
            return [f"{ind}p = W[{desc!r}](b, p, n)"]
        sub_kind, sub_desc = desc[0]
        if kind == Nodetype.ARRAY:
            lines, count = [], str(int(desc[1]))
        else:  # SEQUENCE
            lines, count = _align(4, ind) + _count(ind, f"c{depth}"), f"c{depth}"
        sub_flat = self.flat(sub_kind, sub_desc)
        if sub_flat is not None:  # one move over the whole run, aligned if not empty
            size, alignment = sub_flat
            body = _align(alignment, ind + "    ") + [f"{ind}    p += {count} * {size}"]
            return lines + [f"{ind}if {count}:"] + body
        return lines + [f"{ind}for _ in range({count}):"] + \
            self._field(sub_kind, sub_desc, ind + "    ", depth + 1)


def _align(alignment: int, ind: str) -> list[str]:
    """Code zeroing the gap up to the next multiple of ``alignment`` and stepping over it."""
    if alignment == 1:
        return []
    return [f"{ind}r = p & {alignment - 1}", f"{ind}if r:",
            f"{ind}    r = {alignment} - r",
            f"{ind}    if p + r > n:", f"{ind}        raise _Truncated",
            f"{ind}    b[p:p + r] = _ZEROS[:r]", f"{ind}    p += r"]


def _count(ind: str, var: str) -> list[str]:
    """Code reading a uint32 count (sequence length, string length) into ``var``."""
    return [f"{ind}{var} = _UINT32(b, p)[0]", f"{ind}p += 4",
            f"{ind}if {var} > n:", f"{ind}    raise _Truncated"]


def _names(kind, desc) -> list[str]:
    """Message types a field type refers to."""
    if kind == Nodetype.NAME:
        return [desc]
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return _names(*desc[0])
    return []


def _one_line(exc: Exception) -> str:
    """The message of ``exc`` on one line (rosbags' parser errors span several)."""
    return " ".join(str(exc).split())
