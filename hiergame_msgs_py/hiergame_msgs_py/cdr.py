"""Canonical CDR: message bytes with zeroed alignment padding (issue 13, D8).

The rmw serializers behind ``rclpy.serialization.serialize_message`` (and so every message a
node publishes) leave the alignment padding of CDR uninitialised: the same message gives
different bytes in different processes.  :class:`CanonicalCdr` decodes the bytes with the
topic's own schema text (``ros2msg``, as the bag stores it) and encodes them again with
rosbags' pure-Python CDR encoder, which writes zero padding.  The values are unchanged (the
decoded message is the same); the bytes are then a function of the values only.  A message
received over DDS ends with up to 3 bytes padding it to a multiple of 4 (announced in the
encapsulation options); they are kept, zeroed, so the length never changes.

It needs neither rclpy nor the generated messages: the types come from the schema text.
"""
from __future__ import annotations

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

__all__ = ["CdrError", "CanonicalCdr"]


class CdrError(ValueError):
    """Bytes that do not decode with their type's schema, or a schema that does not parse."""


class CanonicalCdr:
    """Re-encoder of CDR messages for the types registered with :meth:`add`."""

    def __init__(self) -> None:
        self._store = get_typestore(Stores.EMPTY)
        self._types: set[str] = set()

    def add(self, msg_type: str, definition: str) -> None:
        """Register ``pkg/msg/Name`` and its dependencies from its ``ros2msg`` schema text."""
        if msg_type in self._types:
            return
        try:
            types = get_types_from_msg(definition, msg_type)
            fresh = {k: v for k, v in types.items() if k not in self._store.fielddefs}
            self._store.register(fresh)
        except Exception as exc:  # rosbags raises its own parser / typesys errors
            raise CdrError(f"{msg_type}: the schema text does not parse "
                           f"({type(exc).__name__}: {_one_line(exc)})") from None
        self._types.add(msg_type)

    def canonical(self, data: bytes, msg_type: str) -> bytes:
        """``data`` (CDR of ``msg_type``) decoded and encoded again with zero padding."""
        if msg_type not in self._types:
            raise CdrError(f"{msg_type}: type not registered (add)")
        try:
            value = self._store.deserialize_cdr(bytes(data), msg_type)
            out = bytes(self._store.serialize_cdr(value, msg_type))
        except Exception as exc:  # truncated or malformed bytes
            raise CdrError(f"{msg_type}: {len(data)} bytes do not decode as its CDR "
                           f"({type(exc).__name__}: {_one_line(exc)})") from None
        tail = len(data) - len(out)
        if 0 < tail < 4 and len(data) % 4 == 0:
            # DDS pads the payload to a multiple of 4 and says so in the encapsulation
            # options (bytes 2-3); keep both, with the padding zeroed
            return bytes(data[:4]) + out[4:] + bytes(tail)
        if tail:
            raise CdrError(f"{msg_type}: {len(data)} bytes re-encode to {len(out)} bytes "
                           f"(trailing data or a schema that differs from the sender's)")
        return out


def _one_line(exc: Exception) -> str:
    """The message of ``exc`` on one line (rosbags' parser errors span several)."""
    return " ".join(str(exc).split())
