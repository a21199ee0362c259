"""Chained lanelet borders (issue 13, "maps from the wild"): joined when unambiguous, refused
otherwise, never handed to lanelet2 broken.  Test maps cut EP0's borders in tmp_path."""
from __future__ import annotations

import warnings

import pytest

from hiergame_planner.cli import main as cli_main
from hiergame_planner.scene import IntersectionMap, MapError
from hiergame_planner.scene.osm_check import read_osm
from hiergame_planner.scene.osm_repair import MapRepairWarning, plan_border_repairs

from osm_cut import cut_way, write
from shared_data import EP0_MAP, require_ep0

HEAD = '<?xml version="1.0"?>\n'


@pytest.fixture(scope="module")
def ep0_text():
    require_ep0()
    return EP0_MAP.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def ep0_summary():
    require_ep0()
    summary = IntersectionMap.load(EP0_MAP).summary()
    summary.pop("map")
    return summary


def _load(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        imap = IntersectionMap.load(path)
    return imap, [str(w.message) for w in caught if w.category is MapRepairWarning]


def test_chained_borders_are_joined_and_the_map_is_unchanged(tmp_path, ep0_text, ep0_summary):
    """2, 3 and 4 pieces, reversed pieces, members listed out of order, and a cut way that
    borders two lanelets (10055): the repaired map equals EP0 in every summary count."""
    text = cut_way(ep0_text, 10002, [3], [900001])
    text = cut_way(text, 10007, [2, 6], [900002, 900003], reverse=(1,), order=(2, 0, 1))
    text = cut_way(text, 10065, [2, 5, 8], [900004, 900005, 900006], reverse=(0, 3))
    text = cut_way(text, 10055, [2], [900007], order=(1, 0))
    imap, messages = _load(write(tmp_path, text))
    summary = imap.summary()
    summary.pop("map")
    assert summary.pop("repairs") == len(imap.repairs) == len(messages)
    ep0 = dict(ep0_summary)
    assert ep0.pop("repairs") == 0 and summary == ep0
    assert summary["total_length_m"] == pytest.approx(781.5, abs=0.1)
    doc = read_osm(EP0_MAP)
    uses = [(r.id, m.role) for r in doc.relations.values() if r.tags.get("type") == "lanelet"
            for m in r.members if m.ref in (10002, 10007, 10065, 10055)]
    assert len(uses) == 6 and sorted((r.lanelet, r.role) for r in imap.repairs) == sorted(uses)
    by_ways = {r.ways: r for r in imap.repairs}
    assert (900003, 10007, 900002) in by_ways and (900007, 10055) in by_ways
    r = next(r for r in imap.repairs if r.ways == (10002, 900001))
    assert r.nodes == read_osm(EP0_MAP).ways[10002].nodes
    assert all(str(tmp_path) in m and "chained ways" in m for m in messages)


def test_borders_of_ep0_match_after_repair(tmp_path, ep0_text):
    """Every lanelet's centerline is the original one, point for point."""
    base = IntersectionMap.load(EP0_MAP)
    text = cut_way(ep0_text, 10007, [2, 6], [900002, 900003], reverse=(0, 2), order=(1, 2, 0))
    imap, _ = _load(write(tmp_path, text))
    for lid, info in base.lanelets.items():
        assert imap.lanelets[lid].centerline == pytest.approx(info.centerline, abs=1e-9)


def test_unrepairable_border_before_and_after(tmp_path, ep0_text):
    """A gap in the chain: lanelet2 would say 'not exactly one right border' and build an empty
    border; now the relation and its line are named and nothing reaches lanelet2."""
    text = cut_way(ep0_text, 10002, [3], [900001])
    shared = "    <nd ref='" + str(read_osm(EP0_MAP).ways[10002].nodes[3]) + "' />\n"
    head, tail = text.split("<way id='900001'", 1)
    text = head + "<way id='900001'" + tail.replace(shared, "", 1)
    bad = write(tmp_path, text)
    with pytest.raises(MapError) as info:
        IntersectionMap.load(bad)
    err = info.value
    line = next(k for k, t in enumerate(text.splitlines(), 1) if "<relation id='30000'" in t)
    assert (err.line, err.field, err.reason) == (line, "relation 30000", "osm-border")
    assert "right border ways 10002, 900001 do not form one open chain" in str(err)


def _tiny(tmp_path, ways: dict[int, tuple[list[int], str]], left: list[int], right: list[int]):
    """A hand-written map: nodes 1..9 on a grid, the given ways, one lanelet 100."""
    nodes = "".join(f' <node id="{k}" lat="{0.0001 * (k % 3)}" lon="{0.0001 * (k // 3)}"/>\n'
                    for k in range(1, 10))
    body = "".join(f' <way id="{w}">\n' + "".join(f'  <nd ref="{n}"/>\n' for n in nds)
                   + f'  <tag k="type" v="line_thin"/>\n  <tag k="subtype" v="{sub}"/>\n </way>\n'
                   for w, (nds, sub) in ways.items())
    members = "".join(f'  <member type="way" ref="{w}" role="left"/>\n' for w in left) + "".join(
        f'  <member type="way" ref="{w}" role="right"/>\n' for w in right)
    f = tmp_path / "tiny.osm"
    f.write_text(HEAD + '<osm version="0.6">\n' + nodes + body + ' <relation id="100">\n'
                 + members + '  <tag k="type" v="lanelet"/>\n  <tag k="subtype" v="road"/>\n'
                 ' </relation>\n</osm>\n')
    return f


@pytest.mark.parametrize("ways, left, right, detail", [
    ({10: ([1, 4], "solid"), 11: ([4, 7], "dashed"), 20: ([3, 9], "solid")}, [10, 11], [20],
     "left border ways 10, 11 differ in subtype (['dashed', 'solid'])"),
    ({10: ([1, 4], "solid"), 11: ([4, 7], "solid"), 12: ([4, 8], "solid"),
      20: ([3, 9], "solid")}, [10, 11, 12], [20], "do not form one open chain"),
    ({10: ([1, 4], "solid"), 11: ([4, 7], "solid"), 12: ([7, 1], "solid"),
      20: ([3, 9], "solid")}, [10, 11, 12], [20], "do not form one open chain"),
    ({10: ([1, 4, 7], "solid"), 11: ([7, 4], "solid"), 20: ([3, 9], "solid")}, [10, 11], [20],
     "do not form one open chain"),
    ({10: ([1, 7], "solid")}, [10], [], "has no right border"),
    ({10: ([1, 7], "solid"), 20: ([3], "solid")}, [10], [20], "fewer than two nodes"),
])
def test_ambiguous_borders_are_refused(tmp_path, ways, left, right, detail):
    f = _tiny(tmp_path, ways, left, right)
    with pytest.raises(MapError) as info:
        IntersectionMap.load(f)
    assert info.value.reason == "osm-border" and info.value.field == "relation 100"
    assert detail in str(info.value) and str(info.value).startswith(f"{f}:")


def test_tiny_chain_joins_in_first_way_direction(tmp_path):
    f = _tiny(tmp_path, {10: ([4, 7], "solid"), 11: ([4, 1], "solid"), 20: ([3, 6, 9], "solid")},
              [10, 11], [20])
    (repair,) = plan_border_repairs(read_osm(f))
    assert (repair.lanelet, repair.role, repair.ways, repair.nodes) == (
        100, "left", (10, 11), (1, 4, 7))
    imap, messages = _load(f)
    assert len(messages) == 1 and imap.lanelets[100].length == pytest.approx(22.2, abs=0.5)


def test_map_info_lists_repairs(tmp_path, ep0_text, capsys):
    bad = write(tmp_path, cut_way(ep0_text, 10002, [3], [900001]))
    assert cli_main(["map-info", "--map", str(bad), "--repairs"]) == 0
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and "hiergame map-info: warning:" in captured.err
    assert "== repairs (1)" in captured.out
    assert "lanelet 30000 right border drawn as 2 chained ways (10002, 900001)" in captured.out


def test_unclosed_unused_area_is_dropped_with_a_warning(tmp_path, ep0_text, ep0_summary):
    """Before: lanelet2 'Could not complete boundary around linestring 10012' (3 errors)."""
    gap = "    <member type='way' ref='10072' role='outer' />\n"
    assert gap in ep0_text
    imap, messages = _load(write(tmp_path, ep0_text.replace(gap, "")))
    assert [r.describe() for r in imap.repairs] == [
        "line 2090: area 1771728 has an unclosed outer ring and no lanelet or rule uses it; "
        "dropped"] and len(messages) == 1
    summary = imap.summary()
    summary.pop("map")
    assert summary.pop("repairs") == 1
    assert summary == {k: v for k, v in ep0_summary.items() if k != "repairs"}
    assert len(imap.lanelet_map.areaLayer) == 0


def test_unclosed_area_in_use_is_refused(tmp_path, ep0_text):
    gap = "    <member type='way' ref='10072' role='outer' />\n"
    user = ("  <relation id='990000'>\n    <member type='relation' ref='1771728' role='refers' />"
            "\n    <tag k='type' v='regulatory_element' />\n  </relation>\n</osm>")
    text = ep0_text.replace(gap, "").replace("</osm>", user)
    with pytest.raises(MapError) as info:
        IntersectionMap.load(write(tmp_path, text))
    assert (info.value.line, info.value.reason) == (2090, "osm-area")
    assert "area 1771728 has an unclosed outer ring but relation 990000 uses it" in str(info.value)
