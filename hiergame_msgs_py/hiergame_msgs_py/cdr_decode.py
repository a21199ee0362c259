"""Messages decoded straight from their CDR bytes, without rclpy or rosidl objects (issue 11).

The solver and the recorder receive every ``HierGameSet`` and ``DecisionArray`` as CDR bytes
and read each field once, to validate and convert it.  ``rclpy``'s deserialiser first builds the
rosidl objects (a C message, then one Python object per sub-message through the generated
``__init__`` and property setters): about a third of the messages' cost in the harness profile.
:class:`CdrDecoder` generates, from a type's ``ros2msg`` schema text (as :mod:`.cdr` does for its
padding walker), one decoding function per type that builds *light* messages: an instance of a
``__slots__`` class per type with the type's field names and the values rclpy would give --
``int`` / ``float`` / ``bool`` / ``str``, a numeric sequence as an ``array.array`` of the type
code rosidl uses (``float64[]`` ``'d'``, ``int64[]`` ``'q'``, ``uint32[]`` ``'I'`` ...), a
``bool[]`` or ``string[]`` as a list, a sub-message as its light message.  The class has the
package as its ``__module__`` and the type's name, so ``mcap_io.type_name_of`` gives the same
``pkg/msg/Name``, and the conversions that validate a message (``hiergame_planner.msgs``) run on
it unchanged: one source of every rule and error message.

Layout (XCDR1, little endian, as :mod:`.cdr`): every primitive aligned to its size relative to
the payload after the 4-byte encapsulation header; a string is a uint32 length (its bytes and a
NUL) then the bytes; a sequence a uint32 count then the elements, aligned only when not empty.
Where the alignment of a field is known from the fields before it, consecutive primitives are
read in one ``struct`` call with the padding as pad bytes.

The values are those Fast DDS's deserialiser gives (checked by ``tests/test_cdr_decode.py``
against ``rclpy.serialization.deserialize_message``): a bool is any non-zero byte; a string
ends at its first NUL, and invalid UTF-8 becomes U+FFFD; bytes after the message are ignored.
What it rejects, :class:`~.cdr.CdrError` names (the type and why): bytes that end inside the
message, a count or string length running past the end, a string of length 0, an encapsulation
other than little-endian CDR.  Types with fixed-size arrays, ``wstring`` or ``byte`` / ``char``
sequences are not supported (an error at :meth:`CdrDecoder.add`; no message here has them).
"""
from __future__ import annotations

import struct
import sys
from array import array
from typing import Callable

from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_typestore

from .cdr import CdrError, register_schema

__all__ = ["CdrDecoder", "LightMessage"]

#: struct format character of each primitive type (bool: any non-zero byte is True).
_FORMATS = {"bool": "?", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
            "int32": "i", "uint32": "I", "float32": "f", "int64": "q", "uint64": "Q",
            "float64": "d"}
#: array type code (as rosidl stores the sequence) of each numeric primitive.
_CODES = {k: v for k, v in _FORMATS.items() if k != "bool"}
_SIZES = {k: struct.calcsize("<" + v) for k, v in _FORMATS.items()}
_HEADER = b"\x00\x01"
_UINT32 = struct.Struct("<I").unpack_from

if sys.byteorder != "little" or any(array(c).itemsize != _SIZES[t] for t, c in _CODES.items()):
    raise ImportError("cdr_decode needs a little-endian machine with array item sizes as CDR's")


class _Truncated(Exception):
    """Raised by a decoder whose bytes end before the layout does."""


class _ZeroLength(Exception):
    """Raised by a decoder reading a string of length 0 (not even its NUL)."""


class LightMessage:
    """Base of the decoded message classes: fields in ``__slots__``; equal when of the same
    class with equal fields."""

    __slots__ = ()

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and all(
            getattr(self, f) == getattr(other, f) for f in self.__slots__)

    __hash__ = None

    def __repr__(self) -> str:
        fields = ", ".join(f"{f}={getattr(self, f)!r}" for f in self.__slots__)
        return f"{type(self).__module__}.msg.{type(self).__name__}({fields})"


class CdrDecoder:
    """Decodes the CDR bytes of the types registered with :meth:`add` into light messages."""

    def __init__(self) -> None:
        self._store = get_typestore(Stores.EMPTY)
        self._decoders: dict[str, Callable] = {}
        self.classes: dict[str, type] = {}

    def add(self, msg_type: str, definition: str) -> None:
        """Register ``pkg/msg/Name`` and its dependencies from its ``ros2msg`` schema text."""
        if msg_type in self._decoders:
            return
        register_schema(self._store, msg_type, definition)
        _Compiler(self._store.fielddefs, self._decoders, self.classes).decoder(msg_type)

    def decode(self, data: bytes, msg_type: str) -> LightMessage:
        """The light message of ``data`` (the CDR bytes of ``msg_type``, header included)."""
        decode = self._decoders.get(msg_type)
        if decode is None:
            raise CdrError(f"{msg_type}: type not registered (add)")
        data = bytes(data)
        if data[:2] != _HEADER or len(data) < 4:
            raise CdrError(f"{msg_type}: {len(data)} bytes do not decode as its CDR "
                           f"(not a little-endian CDR encapsulation)")
        try:
            msg, _ = decode(data, 4, len(data))
        except (_Truncated, struct.error):
            raise CdrError(f"{msg_type}: {len(data)} bytes do not decode as its CDR "
                           f"(they end inside the message)") from None
        except _ZeroLength:
            raise CdrError(f"{msg_type}: {len(data)} bytes do not decode as its CDR "
                           f"(a string of length 0)") from None
        return msg


def _string_code(target: str, ind: str) -> list[str]:
    """Code assigning the string of ``L`` bytes at ``p`` to ``target`` as rosidl gives it: up
    to its first NUL, invalid UTF-8 replaced."""
    return [f"{ind}t = b[p:p + L]", f"{ind}k = t.find(0)",
            f"{ind}{target} = (t if k < 0 else t[:k]).decode('utf-8', 'replace')"]


class _Compiler:
    """Generates ``decode(b, p, n) -> (message, p)`` per type: ``b`` the whole CDR bytes
    (payload from offset 4), ``p`` where the message starts, ``n`` = ``len(b)``.  While
    generating, ``self.known`` = (m, r): the offset in the payload is known to be r mod m."""

    def __init__(self, fielddefs: dict, decoders: dict, classes: dict):
        self.fielddefs, self.decoders, self.classes = fielddefs, decoders, classes
        self.known = (1, 0)
        self.scope: dict = {}

    def decoder(self, name: str) -> Callable:
        if name not in self.fielddefs:
            raise CdrError(f"{name}: no such message type (unknown field type)")
        if name not in self.decoders:
            for _, (kind, desc) in self.fielddefs[name][1]:  # dependencies first
                if kind == Nodetype.NAME:
                    self.decoder(desc)
                elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE) and \
                        desc[0][0] == Nodetype.NAME:
                    self.decoder(desc[0][1])
            self.decoders[name] = self._compile(name)
        return self.decoders[name]

    def _compile(self, name: str) -> Callable:
        fields = [f for f, _ in self.fielddefs[name][1]]
        package, _, base = name.split("/")
        cls = type(base, (LightMessage,), {"__slots__": tuple(fields), "__module__": package,
                                           "__qualname__": base})
        self.classes[name] = cls
        self.known, self.scope = (1, 0), {
            "_Truncated": _Truncated, "_ZeroLength": _ZeroLength, "_UINT32": _UINT32,
            "_array": array, "_new": object.__new__, "C": cls}
        lines = ["def decode(b, p, n):", "    o = _new(C)"]
        run: list = []
        for field, (kind, desc) in self.fielddefs[name][1]:
            if kind == Nodetype.BASE and desc[0] in _FORMATS:
                run.append((field, desc[0]))
                continue
            lines += self._run(run)
            run = []
            lines += [f"    # {field}"] + self._field(field, kind, desc, name)
        lines += self._run(run) + ["    return o, p"]
        exec(compile("\n".join(lines), f"<cdr decoder {name}>", "exec"), self.scope)  # noqa: S102
        return self.scope["decode"]

    def _align(self, alignment: int, ind: str = "    ") -> list[str]:
        """Code stepping over the padding to the next multiple of ``alignment``, none when
        the offset is known aligned; updates :attr:`known`."""
        m, r = self.known
        if alignment == 1:
            return []
        if m >= alignment:
            pad = -r % alignment
            self.known = (m, (r + pad) % m)
            return [f"{ind}p += {pad}"] if pad else []
        self.known = (alignment, 0)
        return [f"{ind}p += (4 - p) & {alignment - 1}"]

    def _step(self, size: int) -> None:
        m, r = self.known
        self.known = (m, (r + size) % m)

    def _run(self, run: list) -> list[str]:
        """Code reading consecutive primitive fields: one ``struct`` format for each stretch
        whose padding is known (pad bytes ``x``), a new one where it is not."""
        lines: list[str] = []
        k = 0
        while k < len(run):
            lines += self._align(_SIZES[run[k][1]])
            fmt, names = "<", []
            while k < len(run):
                size = _SIZES[run[k][1]]
                m, r = self.known
                if size > m:
                    break
                pad = -r % size
                fmt += "x" * pad + _FORMATS[run[k][1]]
                self._step(pad + size)
                names.append(run[k][0])
                k += 1
            unpack = f"_S{len(self.scope)}"
            self.scope[unpack] = struct.Struct(fmt).unpack_from
            target = ", ".join(f"o.{f}" for f in names) + ("," if len(names) == 1 else "")
            lines += [f"    {target} = {unpack}(b, p)", f"    p += {struct.calcsize(fmt)}"]
        return lines

    def _field(self, field: str, kind, desc, name: str) -> list[str]:
        """Code reading a string, sub-message or sequence field into ``o.field``."""
        if kind == Nodetype.BASE and desc[0] == "string":
            lines = self._count("L")
            self.known = (1, 0)
            return lines + ["    if not L:", "        raise _ZeroLength"] + \
                _string_code(f"o.{field}", "    ") + ["    p += L"]
        if kind == Nodetype.BASE:
            raise CdrError(f"{name}.{field}: {desc[0]} is not supported by the decoder")
        if kind == Nodetype.NAME:
            self.known = (1, 0)
            return [f"    o.{field}, p = {self._ref(desc)}(b, p, n)"]
        if kind != Nodetype.SEQUENCE:
            raise CdrError(f"{name}.{field}: fixed-size arrays are not supported by the decoder")
        return self._sequence(field, *desc[0], name)

    def _sequence(self, field: str, kind, desc, name: str) -> list[str]:
        lines = self._count("c")
        if kind == Nodetype.NAME:
            self.known = (1, 0)
            return lines + [f"    d = {self._ref(desc)}", "    s = []",
                            "    for _ in range(c):", "        v, p = d(b, p, n)",
                            "        s.append(v)", f"    o.{field} = s"]
        if desc[0] == "string":
            self.known = (1, 0)
            return lines + ["    s = []", "    for _ in range(c):",
                            "        L = _UINT32(b, p + ((4 - p) & 3))[0]",
                            "        p += ((4 - p) & 3) + 4", "        if not L:",
                            "            raise _ZeroLength", "        if L > n - p:",
                            "            raise _Truncated"] + _string_code("v", "        ") + [
                "        s.append(v)", "        p += L", f"    o.{field} = s"]
        if desc[0] not in _FORMATS:
            raise CdrError(f"{name}.{field}: {desc[0]}[] is not supported by the decoder")
        size = _SIZES[desc[0]]
        self.known = (min(4, size), 0)
        pad = f"        p += (4 - p) & {size - 1}" if size == 8 else None
        check = ["    q = p + c * %d" % size, "    if q > n:", "        raise _Truncated"]
        value = "list(map(bool, b[p:q]))" if desc[0] == "bool" else \
            f"_array({_CODES[desc[0]]!r}, b[p:q])"
        return lines + (["    if c:", pad] if pad else []) + check + \
            [f"    o.{field} = {value}", "    p = q"]

    def _count(self, var: str) -> list[str]:
        """Code reading a uint32 (a sequence count or string length) into ``var``, checked
        against the bytes left (every element takes at least one byte)."""
        lines = self._align(4) + [f"    {var} = _UINT32(b, p)[0]", "    p += 4",
                                  f"    if {var} > n - p:", "        raise _Truncated"]
        self._step(4)
        return lines

    def _ref(self, name: str) -> str:
        """The scope name of the decoder of sub-message type ``name``."""
        key = "D_" + name.replace("/", "_")
        self.scope[key] = self.decoders[name]
        return key
