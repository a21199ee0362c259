"""Test helper: cut lanelet borders of an OSM map into chained ways (maps are built in tmp_path,
never committed)."""
from __future__ import annotations

import re
from pathlib import Path

_WAY = re.compile(r"(  <way id='(\d+)'[^>]*>\n)((?:    <nd ref='\d+' />\n)+)"
                  r"((?:    <tag [^\n]*\n)*)(  </way>\n)")


def cut_way(text: str, way_id: int, cuts: list[int], new_ids: list[int], *,
            reverse: tuple[int, ...] = (), order: tuple[int, ...] | None = None) -> str:
    """``text`` with way ``way_id`` cut at node indices ``cuts`` into ``len(cuts) + 1`` ways
    sharing the cut nodes; piece 0 keeps the id, the others get ``new_ids``.  Pieces listed in
    ``reverse`` are drawn backwards; every relation member naming the way is replaced by one
    member per piece, in ``order`` (default 0, 1, ...)."""
    match = next(m for m in _WAY.finditer(text) if int(m.group(2)) == way_id)
    nds = match.group(3).splitlines(keepends=True)
    bounds = [0, *cuts, len(nds) - 1]
    ids = [way_id, *new_ids]
    ways = []
    for k, (a, b) in enumerate(zip(bounds, bounds[1:])):
        piece = nds[a:b + 1][::-1] if k in reverse else nds[a:b + 1]
        head = match.group(1).replace(f"id='{way_id}'", f"id='{ids[k]}'")
        ways.append(head + "".join(piece) + match.group(4) + match.group(5))
    text = text[:match.start()] + "".join(ways) + text[match.end():]
    order = order if order is not None else tuple(range(len(ids)))

    def members(m: re.Match) -> str:
        return "".join(m.group(0).replace(f"ref='{way_id}'", f"ref='{ids[k]}'") for k in order)
    return re.sub(rf"    <member type='way' ref='{way_id}' role='[a-z]+' />\n", members, text)


def write(tmp_path: Path, text: str, name: str = "chained.osm") -> Path:
    out = tmp_path / name
    out.write_text(text, encoding="utf-8")
    return out
