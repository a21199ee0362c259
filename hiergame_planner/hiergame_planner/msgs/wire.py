"""Inbound messages decoded from their CDR bytes, without rclpy's deserialiser (issue 11).

The solver and the recorder receive each ``HierGameSet`` and ``DecisionArray`` (the recorder
also each ``AgentStateArray``) as CDR bytes and read every field once, to validate and convert
it.  :func:`from_cdr` decodes the bytes into light messages
(:mod:`hiergame_msgs_py.cdr_decode`: the same field names and values as the rosidl objects
``rclpy.serialization.deserialize_message`` gives, without building them), on which the
conversions of this package (``game_set_from_msg``, ``decisions_from_msg``,
``frame_from_msg``) run unchanged: the same results and the same :class:`MessageError`\\ s,
one source of every rule.  Bytes that do not decode raise :class:`CdrError` (a ``ValueError``,
naming the type), which a node's subscription guard logs and counts like a malformed message.

The schema text each decoder is generated from is the type's full ``ros2msg`` definition
(:func:`hiergame_msgs_py.definitions.full_text`, the ``.msg`` files the messages are built
from), so the decoder follows a changed definition.
"""
from __future__ import annotations

from typing import Callable

from hiergame_msgs_py.cdr import CdrError
from hiergame_msgs_py.cdr_decode import CdrDecoder, LightMessage
from hiergame_msgs_py.definitions import full_text
from hiergame_msgs_py.mcap_io import type_name_of

__all__ = ["CdrError", "LightMessage", "from_cdr", "cdr_decoder"]

_DECODER = CdrDecoder()


def from_cdr(data: bytes, msg_class: type) -> LightMessage:
    """The message of type ``msg_class`` (a generated class) in ``data``, its CDR bytes, as a
    light message; :class:`CdrError` when the bytes do not decode."""
    return cdr_decoder(msg_class)(data)


def cdr_decoder(msg_class: type) -> Callable[[bytes], LightMessage]:
    """:func:`from_cdr` of one type, its decoder generated now (a node's subscription
    callback)."""
    name = type_name_of(msg_class)
    _DECODER.add(name, full_text(name))
    decode = _DECODER.decode

    def decoded(data: bytes) -> LightMessage:
        return decode(data, name)

    return decoded
