"""Validation of an OSM (Lanelet2) map file before lanelet2 ever reads it (issue 13, D4, XML).

lanelet2's reader is lenient where it must not be: a node with a missing or non-numeric
``lat``/``lon`` loads as (0, 0) -- on EP0 the total lane length then becomes 2727 m instead of
781 m and the junctions change -- and a DTD with entity declarations is accepted (the entities
are not expanded, but a billion-laughs file still loads).  :func:`read_osm` therefore parses the
file once with expat, element by element, and raises a :class:`MapError` naming the file, the
1-based line, the element and a reason code for the first defect:

* any ``<!DOCTYPE`` (so any DTD, entity declaration or external entity) -- rejected outright,
  before anything after it is parsed (``xml-dtd``);
* XML that is not well formed (``xml-syntax``), a root that is not ``<osm>`` (``osm-root``);
* a node, way or relation whose ``id`` is not an ASCII decimal integer (``osm-id``) or repeats
  an id of the same kind (``osm-duplicate-id``);
* a node whose ``lat`` or ``lon`` is missing, not an ASCII decimal number, not finite or out of
  range (``osm-coordinate``);
* a way ``<nd ref>`` or relation ``<member ref>`` that is malformed or names an element not in
  the file (``osm-reference``), a member ``type`` other than node / way / relation
  (``osm-member-type``).

The result, :class:`OsmDocument`, keeps every element with its line so later passes (border
repair) can point at the file.  No ROS and no lanelet2 here.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Mapping
from xml.parsers import expat

__all__ = ["MapError", "OsmNode", "OsmWay", "OsmMember", "OsmRelation", "OsmDocument",
           "read_osm"]


class MapError(ValueError):
    """A map file that is missing, unreadable, or inconsistent; names the file (and line).

    The message reads ``file:line [field]: detail [reason]``; ``reason`` is a short code
    (``xml-dtd``, ``osm-coordinate``, ...) and is omitted for errors reported by lanelet2.
    """

    def __init__(self, path: str | Path, message: str, *, line: int | None = None,
                 field: str | None = None, reason: str | None = None):
        self.path, self.line, self.field, self.reason = Path(path), line, field, reason
        where = f"{path}:{line}" if line else str(path)
        what = f" [{field}]" if field else ""
        code = f" [{reason}]" if reason else ""
        super().__init__(f"{where}{what}: {message}{code}")


@dataclass(frozen=True)
class OsmNode:
    """A node: id, WGS84 latitude / longitude [deg] and its 1-based line in the file."""

    id: int
    lat: float
    lon: float
    line: int


@dataclass(frozen=True)
class OsmWay:
    """A way: id, ordered node ids, tags, its line and the line of every ``<nd>``."""

    id: int
    nodes: tuple[int, ...]
    tags: Mapping[str, str]
    line: int
    nd_lines: tuple[int, ...]


@dataclass(frozen=True)
class OsmMember:
    """A relation member: ``type`` (node / way / relation), ``ref``, ``role`` and line."""

    type: str
    ref: int
    role: str
    line: int
    offset: int = -1  #: byte offset of ``<member`` in the file (for border repair)


@dataclass(frozen=True)
class OsmRelation:
    """A relation: id, members in file order, tags and its line."""

    id: int
    members: tuple[OsmMember, ...]
    tags: Mapping[str, str]
    line: int
    #: byte offsets [start, end) of the whole element in the file (for dropping it)
    span: tuple[int, int] = (-1, -1)


@dataclass(frozen=True)
class OsmDocument:
    """Every node, way and relation of a validated OSM file, keyed by id."""

    path: Path
    nodes: Mapping[int, OsmNode]
    ways: Mapping[int, OsmWay]
    relations: Mapping[int, OsmRelation]


#: ASCII decimal integer / number only: no full-width or Arabic-Indic digits, no ``_``
#: separators, no ``inf`` / ``nan`` (Python's int() and float() accept all of those).
_INT = re.compile(r"[+-]?[0-9]+\Z")
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
_RANGE = {"lat": 90.0, "lon": 180.0}
_KINDS = ("node", "way", "relation")


class _Reader:
    """Expat callbacks collecting elements; each defect raises :class:`MapError` at once."""

    def __init__(self, path: Path, parser):
        self.path, self.parser = path, parser
        self.nodes: dict[int, OsmNode] = {}
        self.ways: dict[int, OsmWay] = {}
        self.relations: dict[int, OsmRelation] = {}
        self.depth = 0
        self.open: dict | None = None  # the way / relation being read

    def fail(self, message: str, reason: str, *, field: str | None = None,
             line: int | None = None) -> MapError:
        return MapError(self.path, message, line=line or self.parser.CurrentLineNumber,
                        field=field, reason=reason)

    def doctype(self, name, *_args) -> None:
        """Any DTD is refused before its content is read (billion laughs, XXE)."""
        raise self.fail(f"document type declaration <!DOCTYPE {name}> is not allowed in a map "
                        "(DTDs and entity declarations are refused)", "xml-dtd")

    def start(self, tag: str, attrs: dict) -> None:
        self.depth += 1
        if self.depth == 1:
            if tag != "osm":
                raise self.fail(f"root element is <{tag}>, expected <osm>", "osm-root")
        elif self.depth == 2 and tag in _KINDS:
            self._start_element(tag, attrs)
        elif self.depth == 3 and self.open is not None:
            self._child(tag, attrs)

    def end(self, tag: str) -> None:
        if self.depth == 2 and self.open is not None:
            self.open["end"] = self.parser.CurrentByteIndex
            self._finish(self.open)
            self.open = None
        self.depth -= 1

    def _int(self, text: str | None, what: str, field: str, reason: str) -> int:
        if text is None or not _INT.match(text.strip()):
            shown = "missing" if text is None else f"not an integer: {text!r}"
            raise self.fail(f"{what} is {shown}", reason, field=field)
        return int(text)

    def _start_element(self, kind: str, attrs: dict) -> None:
        line = self.parser.CurrentLineNumber
        eid = self._int(attrs.get("id"), f"{kind} id", kind, "osm-id")
        table = {"node": self.nodes, "way": self.ways, "relation": self.relations}[kind]
        if eid in table:
            raise self.fail(f"{kind} id {eid} repeats the {kind} on line {table[eid].line}",
                            "osm-duplicate-id", field=f"{kind} {eid}")
        if kind == "node":
            lat, lon = (self._coordinate(attrs.get(k), k, eid) for k in ("lat", "lon"))
            self.nodes[eid] = OsmNode(eid, lat, lon, line)
        self.open = {"kind": kind, "id": eid, "line": line, "tags": {}, "items": [],
                     "start": self.parser.CurrentByteIndex}

    def _coordinate(self, text: str | None, key: str, node_id: int) -> float:
        field = f"node {node_id}"
        if text is None:
            raise self.fail(f"node {node_id} has no {key}", "osm-coordinate", field=field)
        value = text.strip()
        if not _NUMBER.match(value):
            raise self.fail(f"node {node_id}: {key}={text!r} is not an ASCII decimal number",
                            "osm-coordinate", field=field)
        number = float(value)
        if not math.isfinite(number) or abs(number) > _RANGE[key]:
            raise self.fail(f"node {node_id}: {key}={text!r} is outside "
                            f"[-{_RANGE[key]:g}, {_RANGE[key]:g}]", "osm-coordinate", field=field)
        return number

    def _child(self, tag: str, attrs: dict) -> None:
        item, line = self.open, self.parser.CurrentLineNumber
        field = f"{item['kind']} {item['id']}"
        if tag == "tag":
            item["tags"][attrs.get("k", "")] = attrs.get("v", "")
        elif tag == "nd" and item["kind"] == "way":
            ref = self._int(attrs.get("ref"), "nd ref", field, "osm-reference")
            item["items"].append((ref, line))
        elif tag == "member" and item["kind"] == "relation":
            kind = attrs.get("type")
            if kind not in _KINDS:
                raise self.fail(f"member type {kind!r} is not node, way or relation",
                                "osm-member-type", field=field)
            ref = self._int(attrs.get("ref"), "member ref", field, "osm-reference")
            item["items"].append(OsmMember(kind, ref, attrs.get("role", ""), line,
                                           self.parser.CurrentByteIndex))

    def _finish(self, item: dict) -> None:
        tags = MappingProxyType(dict(item["tags"]))
        if item["kind"] == "way":
            refs = item["items"]
            self.ways[item["id"]] = OsmWay(item["id"], tuple(r for r, _ in refs), tags,
                                           item["line"], tuple(l for _, l in refs))
        elif item["kind"] == "relation":
            self.relations[item["id"]] = OsmRelation(item["id"], tuple(item["items"]), tags,
                                                     item["line"], (item["start"], item["end"]))

    def check_references(self) -> None:
        """Every ``nd`` and ``member`` names an element of the file (checked after reading,
        so forward references between relations are fine)."""
        for way in self.ways.values():
            for ref, line in zip(way.nodes, way.nd_lines):
                if ref not in self.nodes:
                    raise self.fail(f"way {way.id} refers to nonexisting points: node {ref}",
                                    "osm-reference", field=f"way {way.id}", line=line)
        tables = {"node": self.nodes, "way": self.ways, "relation": self.relations}
        for rel in self.relations.values():
            for m in rel.members:
                if m.ref not in tables[m.type]:
                    raise self.fail(f"relation {rel.id} member {m.type} {m.ref} (role "
                                    f"{m.role!r}) is not in the file", "osm-reference",
                                    field=f"relation {rel.id}", line=m.line)


def read_osm(path: str | Path) -> OsmDocument:
    """Parse and validate an OSM file; :class:`MapError` (file, line, element, reason) on the
    first defect.  The file must exist and be readable (the caller checks that)."""
    path = Path(path)
    parser = expat.ParserCreate()
    reader = _Reader(path, parser)
    parser.StartDoctypeDeclHandler = reader.doctype
    parser.StartElementHandler = reader.start
    parser.EndElementHandler = reader.end
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    try:
        with open(path, "rb") as fh:
            parser.ParseFile(fh)
    except expat.ExpatError as exc:
        raise MapError(path, f"not well-formed XML: {expat.ErrorString(exc.code)} "
                             f"(column {exc.offset + 1})", line=exc.lineno,
                       reason="xml-syntax") from exc
    except OSError as exc:
        raise MapError(path, f"cannot read the map file: {exc.strerror or exc}") from exc
    reader.check_references()
    return OsmDocument(path, MappingProxyType(reader.nodes), MappingProxyType(reader.ways),
                       MappingProxyType(reader.relations))
