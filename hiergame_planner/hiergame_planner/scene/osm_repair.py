"""Repair of lanelet borders drawn as chained ways, before lanelet2 reads the map (issue 13).

Lanelet2 maps "from the wild" (other INTERACTION intersections, JOSM edits) sometimes draw one
lanelet border as 2-4 ways that continue each other.  lanelet2 then reports ``Lanelet has not
exactly one right border`` and builds the lanelet with an empty border, on which ``RoutingGraph``
segfaults -- so such a map must never reach lanelet2 unrepaired.

:func:`plan_border_repairs` looks at every ``type=lanelet`` relation of a validated
:class:`~.osm_check.OsmDocument`:

* a border (role ``left`` / ``right``) given by exactly one way is left alone;
* a border given by several ways is joined when it is unambiguous: the ways chain end to end
  through shared nodes into one open path without repeated nodes, and they agree on ``type``
  and ``subtype`` (else the line type of the joined border would be a guess).  The chain keeps
  the direction of the first listed way.  One :class:`BorderRepair` (and one
  :class:`MapRepairWarning`) per joined border;
* a ``multipolygon`` area whose outer (or inner) ways do not close into rings is dropped when
  no relation refers to it (:class:`AreaRepair`), refused otherwise (reason ``osm-area``);
* anything else -- no border, a non-way border member, a way of fewer than two nodes, pieces
  that do not chain, fork, close into a loop or differ in line type -- is refused with a
  :class:`~.osm_check.MapError` naming the relation and the line (reason ``osm-border``).

:func:`apply_repairs` rewrites the file bytes: the first member of a repaired border points at a
new way with the joined nodes, the other members become XML comments, and the new ways are
appended before ``</osm>``; dropped areas become comments.  Line breaks are kept, so every
original element keeps its line.
"""
from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

from .osm_check import MapError, OsmDocument, OsmMember, OsmRelation, OsmWay

__all__ = ["BorderRepair", "AreaRepair", "MapRepairWarning", "plan_border_repairs",
           "plan_area_repairs", "plan_repairs", "apply_repairs"]

_ROLES = ("left", "right")
_SAME_TAGS = ("type", "subtype")
_MEMBER_END = re.compile(rb"""<member(?:\s+[\w:.-]+\s*=\s*(?:"[^"]*"|'[^']*'))*\s*/>""")


class MapRepairWarning(UserWarning):
    """A map defect that was repaired unambiguously (one warning per repair)."""


@dataclass(frozen=True)
class BorderRepair:
    """One lanelet border joined from chained ways into the new way ``new_way``."""

    lanelet: int
    role: str
    ways: tuple[int, ...]
    new_way: int
    nodes: tuple[int, ...]
    line: int

    def describe(self) -> str:
        """One line for warnings and ``hiergame map-info --repairs``."""
        pieces = ", ".join(str(w) for w in self.ways)
        return (f"line {self.line}: lanelet {self.lanelet} {self.role} border drawn as "
                f"{len(self.ways)} chained ways ({pieces}) joined into way {self.new_way} "
                f"({len(self.nodes)} nodes)")


@dataclass(frozen=True)
class AreaRepair:
    """A ``multipolygon`` area whose rings do not close and that nothing refers to: dropped."""

    area: int
    role: str
    line: int

    def describe(self) -> str:
        """One line for warnings and ``hiergame map-info --repairs``."""
        return (f"line {self.line}: area {self.area} has an unclosed {self.role} ring and no "
                "lanelet or rule uses it; dropped")


def _refuse(doc: OsmDocument, rel: OsmRelation, message: str, line: int | None = None):
    return MapError(doc.path, f"lanelet {rel.id}: {message}", line=line or rel.line,
                    field=f"relation {rel.id}", reason="osm-border")


def _chain(pieces: list[OsmWay]) -> tuple[int, ...] | None:
    """The node sequence joining ``pieces`` end to end, or None when they are not one open
    chain (a terminal node on exactly two pieces' ends, every other end shared by two)."""
    ends = Counter(n for w in pieces for n in (w.nodes[0], w.nodes[-1]))
    terminals = [n for n, c in ends.items() if c == 1]
    if any(w.nodes[0] == w.nodes[-1] for w in pieces) or len(terminals) != 2 \
            or any(c not in (1, 2) for c in ends.values()):
        return None
    first, start = pieces[0], terminals[0]
    unused, nodes, current = list(pieces), [start], start
    while unused:
        piece = next((w for w in unused if current in (w.nodes[0], w.nodes[-1])), None)
        if piece is None:
            return None
        unused.remove(piece)
        seq = piece.nodes if piece.nodes[0] == current else piece.nodes[::-1]
        nodes.extend(seq[1:])
        current = seq[-1]
    if len(set(nodes)) != len(nodes):
        return None
    if _runs_against(nodes, first):
        nodes.reverse()
    return tuple(nodes)


def _runs_against(nodes: list[int], first: OsmWay) -> bool:
    """Whether the joined chain traverses the first listed way backwards."""
    i, j = nodes.index(first.nodes[0]), nodes.index(first.nodes[-1])
    return i > j


def _border(doc: OsmDocument, rel: OsmRelation, role: str,
            members: list[OsmMember]) -> tuple[int, ...] | None:
    """The joined node sequence of one border, None if it is a single way; refuses defects."""
    if not members:
        raise _refuse(doc, rel, f"has no {role} border")
    for m in members:
        if m.type != "way":
            raise _refuse(doc, rel, f"{role} border member is a {m.type} ({m.ref}), not a way",
                          m.line)
        if len(doc.ways[m.ref].nodes) < 2:
            raise _refuse(doc, rel, f"{role} border way {m.ref} has fewer than two nodes", m.line)
    if len(members) == 1:
        return None
    pieces = [doc.ways[m.ref] for m in members]
    ids = ", ".join(str(w.id) for w in pieces)
    for key in _SAME_TAGS:
        values = sorted({w.tags.get(key, "") for w in pieces})
        if len(values) > 1:
            raise _refuse(doc, rel, f"{role} border ways {ids} differ in {key} ({values}); "
                                    "cannot join them into one border")
    nodes = _chain(pieces)
    if nodes is None:
        raise _refuse(doc, rel, f"{role} border ways {ids} do not form one open chain (they "
                                "must continue each other end to end through shared nodes)")
    return nodes


def plan_border_repairs(doc: OsmDocument) -> tuple[BorderRepair, ...]:
    """Every chained-border repair the map needs; :class:`MapError` for what cannot be repaired."""
    next_id = 1 + max([0, *doc.nodes, *doc.ways, *doc.relations])
    repairs = []
    for rel in doc.relations.values():
        if rel.tags.get("type") != "lanelet":
            continue
        for role in _ROLES:
            members = [m for m in rel.members if m.role == role]
            nodes = _border(doc, rel, role, members)
            if nodes is not None:
                repairs.append(BorderRepair(rel.id, role, tuple(m.ref for m in members),
                                            next_id, nodes, members[0].line))
                next_id += 1
    return tuple(repairs)


def _rings_close(pieces: list[OsmWay]) -> bool:
    """Whether the ways of one ring role close into rings: every end node is shared by an
    even number of way ends (a closed way on its own counts twice)."""
    ends = Counter(n for w in pieces for n in (w.nodes[0], w.nodes[-1]))
    return bool(pieces) and all(c % 2 == 0 for c in ends.values())


def plan_area_repairs(doc: OsmDocument) -> tuple[AreaRepair, ...]:
    """Unclosed multipolygon areas that no relation refers to (dropped); an unclosed area that
    is referred to is refused (:class:`MapError`, reason ``osm-area``)."""
    used = {m.ref: r.id for r in doc.relations.values() for m in r.members
            if m.type == "relation"}
    repairs = []
    for rel in doc.relations.values():
        if rel.tags.get("type") != "multipolygon":
            continue
        for role in ("outer", "inner"):
            pieces = [doc.ways[m.ref] for m in rel.members if m.role == role and m.type == "way"]
            if (pieces or role == "outer") and not _rings_close(pieces):
                if rel.id in used:
                    raise MapError(doc.path, f"area {rel.id} has an unclosed {role} ring but "
                                             f"relation {used[rel.id]} uses it", line=rel.line,
                                   field=f"relation {rel.id}", reason="osm-area")
                repairs.append(AreaRepair(rel.id, role, rel.line))
                break
    return tuple(repairs)


def plan_repairs(doc: OsmDocument) -> tuple[BorderRepair | AreaRepair, ...]:
    """Every repair the map needs (borders first, then areas); refuses what is ambiguous."""
    return plan_border_repairs(doc) + plan_area_repairs(doc)


def _relation_span(data: bytes, rel: OsmRelation) -> tuple[int, int]:
    start, end = rel.span
    if data.startswith(b"</", end):  # expat points at the end tag of a non-empty element
        end = data.index(b">", end) + 1
    return start, end


def _member_span(data: bytes, member: OsmMember) -> tuple[int, int]:
    match = _MEMBER_END.match(data, member.offset)
    if match is None:  # validated XML, so only a <member>...</member> with content lands here
        raise ValueError(f"line {member.line}: cannot rewrite this <member> element")
    return match.start(), match.end()


def _new_way(repair: BorderRepair, tags) -> bytes:
    lines = [f"  <way id='{repair.new_way}' version='1'>"]
    lines += [f"    <nd ref='{n}' />" for n in repair.nodes]
    lines += [f"    <tag k={quoteattr(k)} v={quoteattr(v)} />" for k, v in sorted(tags.items())]
    return ("\n".join(lines + ["  </way>", ""])).encode()


def apply_repairs(doc: OsmDocument, data: bytes,
                  repairs: tuple[BorderRepair | AreaRepair, ...]) -> bytes:
    """The map bytes with every repair applied, original line numbers kept."""
    edits = []
    for r in repairs:
        if isinstance(r, AreaRepair):
            start, end = _relation_span(data, doc.relations[r.area])
            edits.append((start, end, f"<!-- area {r.area} dropped -->".encode()
                          + b"\n" * data.count(b"\n", start, end)))
            continue
        members = [m for m in doc.relations[r.lanelet].members if m.role == r.role]
        for k, m in enumerate(members):
            start, end = _member_span(data, m)
            breaks = b"\n" * data.count(b"\n", start, end)
            text = (f"<member type='way' ref='{r.new_way}' role='{r.role}' />" if k == 0
                    else f"<!-- way {m.ref} joined into way {r.new_way} -->").encode()
            edits.append((start, end, text + breaks))
    out, pos = [], 0
    for start, end, text in sorted(edits):
        out += [data[pos:start], text]
        pos = end
    rest = data[pos:]
    close = rest.rfind(b"</osm>")
    ways = b"".join(_new_way(r, doc.ways[r.ways[0]].tags) for r in repairs
                    if isinstance(r, BorderRepair))
    return b"".join(out) + rest[:close] + ways + rest[close:]
