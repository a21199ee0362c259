"""Property tests of the OSM checks against brute force (issue 13, D4 and chained borders)."""
from __future__ import annotations

from pathlib import Path
from types import MappingProxyType

from hypothesis import given
from hypothesis import strategies as st

from hiergame_planner.scene.osm_check import (MapError, OsmDocument, OsmMember, OsmRelation,
                                              OsmWay, _NUMBER)
from hiergame_planner.scene.osm_repair import plan_border_repairs

ASCII_NUMBER_CHARS = set("0123456789+-.eE")


def _brute_is_number(text: str) -> bool:
    """ASCII decimal number by brute force: only these characters, and float() parses it."""
    if not text or not set(text) <= ASCII_NUMBER_CHARS:
        return False
    try:
        float(text)
    except ValueError:
        return False
    return True


@given(st.text(alphabet="0123456789+-.eE_ \uff10\u0660infa", max_size=8))
def test_coordinate_syntax_matches_brute_force(text):
    assert bool(_NUMBER.match(text)) == _brute_is_number(text)


def _doc(ways: list[tuple[int, ...]], order: list[int]) -> OsmDocument:
    """One lanelet whose left border is ``ways`` (listed in ``order``), right border way 99."""
    table = {10 + k: OsmWay(10 + k, nodes, MappingProxyType({"type": "line_thin"}), 1, ())
             for k, nodes in enumerate(ways)}
    table[99] = OsmWay(99, (1000, 1001), MappingProxyType({}), 1, ())
    members = tuple(OsmMember("way", 10 + k, "left", 2) for k in order) + (
        OsmMember("way", 99, "right", 3),)
    rel = OsmRelation(5, members, MappingProxyType({"type": "lanelet"}), 1)
    return OsmDocument(Path("p.osm"), MappingProxyType({}), MappingProxyType(table),
                       MappingProxyType({5: rel}))


@st.composite
def cut_paths(draw):
    """A path of distinct nodes cut into 2-4 pieces, some reversed, listed in any order."""
    n = draw(st.integers(3, 12))
    path = tuple(draw(st.permutations(range(1, n + 1))))
    k = draw(st.integers(1, min(3, n - 2)))
    cuts = sorted(draw(st.sets(st.integers(1, n - 2), min_size=k, max_size=k)))
    bounds = [0, *cuts, n - 1]
    pieces = [path[a:b + 1] for a, b in zip(bounds, bounds[1:])]
    flips = draw(st.lists(st.booleans(), min_size=len(pieces), max_size=len(pieces)))
    pieces = [p[::-1] if f else p for p, f in zip(pieces, flips)]
    order = draw(st.permutations(range(len(pieces))))
    return path, pieces, list(order)


@given(cut_paths())
def test_any_cut_path_is_rejoined_in_the_first_listed_direction(case):
    path, pieces, order = case
    (repair,) = plan_border_repairs(_doc(pieces, order))
    first = pieces[order[0]]
    expected = path if path.index(first[0]) < path.index(first[-1]) else path[::-1]
    assert repair.nodes == expected and repair.ways == tuple(10 + k for k in order)


@given(cut_paths(), st.integers(0, 3))
def test_a_dropped_piece_or_gap_is_refused_or_still_a_chain(case, drop):
    """Removing one piece leaves a gap unless it was an end piece: brute force (are the path
    segments still covered a contiguous run?) decides which."""
    path, pieces, order = case
    drop = drop % len(pieces)
    rest = [k for k in order if k != drop]
    if len(rest) < 2:
        return
    covered = set().union(*(set(pieces[k]) for k in rest))
    where = {v: i for i, v in enumerate(path)}
    edges = sorted(min(where[a], where[b]) for k in rest
                   for a, b in zip(pieces[k], pieces[k][1:]))
    brute_chain = edges == list(range(edges[0], edges[-1] + 1))
    try:
        (repair,) = plan_border_repairs(_doc(pieces, rest))
        assert brute_chain and set(repair.nodes) == covered
    except MapError as exc:
        assert not brute_chain and exc.reason == "osm-border"
