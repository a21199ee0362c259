"""OSM validation before lanelet2 (issue 13: D4 bad coordinates, XML DTD / entities)."""
from __future__ import annotations

import re

import pytest

from hiergame_planner.cli import main as cli_main
from hiergame_planner.scene import IntersectionMap, MapError
from hiergame_planner.scene.osm_check import read_osm

from shared_data import EP0_MAP, require_ep0

HEAD = '<?xml version="1.0"?>\n'


def _ep0_copy(tmp_path, edit) -> tuple:
    """EP0's map with ``edit(lines)`` applied, written to tmp_path (never committed)."""
    require_ep0()
    lines = EP0_MAP.read_text(encoding="utf-8").splitlines(keepends=True)
    edit(lines)
    out = tmp_path / "edited.osm"
    out.write_text("".join(lines), encoding="utf-8")
    return out


def _node_line(lines, node_id: str) -> int:
    return next(k for k, t in enumerate(lines) if f"<node id='{node_id}'" in t)


def test_ep0_reads_cleanly_with_all_elements(ep0_dir):
    doc = read_osm(EP0_MAP)
    assert len(doc.nodes) == 458
    assert doc.nodes[1000].lat == pytest.approx(0.00884570148) and doc.nodes[1000].line == 3
    assert doc.ways[103876].line == 461 and doc.relations[30000].line == 1454
    assert [(m.type, m.ref, m.role) for m in doc.relations[30000].members] == [
        ("way", 10003, "left"), ("way", 10002, "right"), ("relation", 50000, "regulatory_element")]


@pytest.mark.parametrize("replace, detail", [
    (lambda t: re.sub(r" lat='[^']*'", "", t), "has no lat"),
    (lambda t: re.sub(r" lon='[^']*'", "", t), "has no lon"),
    (lambda t: re.sub(r" lat='[^']*'", " lat='north'", t), "lat='north' is not an ASCII"),
    (lambda t: re.sub(r" lat='[^']*'", " lat=''", t), "lat='' is not an ASCII"),
    (lambda t: re.sub(r" lon='[^']*'", " lon='\uff10.5'", t), "is not an ASCII"),
    (lambda t: re.sub(r" lon='[^']*'", " lon='0_0'", t), "is not an ASCII"),
    (lambda t: re.sub(r" lat='[^']*'", " lat='nan'", t), "is not an ASCII"),
    (lambda t: re.sub(r" lat='[^']*'", " lat='95.0'", t), "outside [-90, 90]"),
])
def test_d4_bad_node_coordinate_names_node_and_line(tmp_path, replace, detail):
    """D4: before, a node without lat loaded as (0, 0) and EP0's lane length became 2727 m."""
    def edit(lines):
        k = _node_line(lines, "1017")
        lines[k] = replace(lines[k])
    bad = _ep0_copy(tmp_path, edit)
    with pytest.raises(MapError) as info:
        IntersectionMap.load(bad)
    err = info.value
    assert err.line == 20 and err.field == "node 1017" and err.reason == "osm-coordinate"
    assert str(err).startswith(f"{bad}:20 [node 1017]: node 1017") and detail in str(err)


def test_d4_clean_ep0_keeps_its_length(ep0_dir):
    assert IntersectionMap.load(EP0_MAP).summary()["total_length_m"] == pytest.approx(781, abs=1)


def test_d4_bad_node_id_and_duplicate_node(tmp_path):
    def bad_id(lines):
        lines[_node_line(lines, "1005")] = lines[_node_line(lines, "1005")].replace(
            "id='1005'", "id='10O5'")
    with pytest.raises(MapError, match=r":8 \[node\]: node id is not an integer: '10O5'"):
        read_osm(_ep0_copy(tmp_path, bad_id))

    def duplicate(lines):
        lines[_node_line(lines, "1005")] = lines[_node_line(lines, "1005")].replace(
            "id='1005'", "id='1004'")
    with pytest.raises(MapError) as info:
        read_osm(_ep0_copy(tmp_path, duplicate))
    assert info.value.line == 8 and info.value.reason == "osm-duplicate-id"
    assert "repeats the node on line 7" in str(info.value)


def test_dangling_relation_member_names_relation_and_member_line(tmp_path):
    def edit(lines):
        k = next(i for i, t in enumerate(lines) if "<relation id='30000'" in t)
        lines[k + 1] = lines[k + 1].replace("ref='10003'", "ref='99999'")
    bad = _ep0_copy(tmp_path, edit)
    with pytest.raises(MapError) as info:
        IntersectionMap.load(bad)
    assert info.value.line == 1455 and info.value.field == "relation 30000"
    assert "member way 99999 (role 'left') is not in the file" in str(info.value)


def test_small_file_defects(tmp_path):
    cases = {
        "root": ('<map/>\n', 1, "osm-root"),
        "member": ('<osm>\n <relation id="5">\n  <member type="area" ref="1" role="x"/>\n'
                   ' </relation>\n</osm>\n', 3, "osm-member-type"),
        "ndref": ('<osm>\n <node id="1" lat="0" lon="0"/>\n <way id="2">\n  <nd ref="1"/>\n'
                  '  <nd/>\n </way>\n</osm>\n', 5, "osm-reference"),
        "syntax": ('<osm>\n <node id="1" lat="0" lon="0">\n</osm>\n', 3, "xml-syntax"),
    }
    for name, (body, line, reason) in cases.items():
        f = tmp_path / f"{name}.osm"
        f.write_text(HEAD + body)
        with pytest.raises(MapError) as info:
            read_osm(f)
        assert (info.value.line, info.value.reason) == (line + 1, reason), name
        assert str(info.value).startswith(f"{f}:{line + 1}")


def test_negative_josm_ids_and_forward_relation_refs_are_fine(tmp_path):
    f = tmp_path / "josm.osm"
    f.write_text(HEAD + '<osm>\n <node id="-1" lat="-0.5" lon="1e-3"/>\n'
                 ' <relation id="-3">\n  <member type="relation" ref="-4" role="r"/>\n'
                 ' </relation>\n <relation id="-4"/>\n</osm>\n')
    doc = read_osm(f)
    assert doc.nodes[-1].lat == -0.5 and doc.nodes[-1].lon == 0.001
    assert doc.relations[-3].members[0].ref == -4 and not doc.relations[-4].members


BILLION_LAUGHS = HEAD + (
    '<!DOCTYPE osm [\n <!ENTITY a "lol">\n'
    + "".join(f' <!ENTITY {chr(98 + k)} "' + f"&{chr(97 + k)};" * 10 + '">\n' for k in range(9))
    + ']>\n<osm version="0.6">\n <node id="1" lat="0" lon="0"/>\n'
    ' <way id="2">\n  <nd ref="1"/>\n  <tag k="type" v="&j;"/>\n </way>\n</osm>\n')
XXE = HEAD + ('<!DOCTYPE osm [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n'
              '<osm version="0.6">\n <node id="1" lat="0" lon="0">\n'
              '  <tag k="name" v="&x;"/>\n </node>\n</osm>\n')


@pytest.mark.parametrize("text", [BILLION_LAUGHS, XXE, HEAD + '<!DOCTYPE osm>\n<osm/>\n'],
                         ids=["billion-laughs", "xxe", "bare-doctype"])
def test_any_dtd_is_refused_at_its_line(tmp_path, text):
    f = tmp_path / "dtd.osm"
    f.write_text(text)
    with pytest.raises(MapError) as info:
        IntersectionMap.load(f)
    assert info.value.line == 2 and info.value.reason == "xml-dtd"
    assert str(info.value) == (f"{f}:2: document type declaration <!DOCTYPE osm> is not allowed "
                               "in a map (DTDs and entity declarations are refused) [xml-dtd]")


def test_dtd_in_ep0_copy_is_refused(tmp_path):
    bad = _ep0_copy(tmp_path, lambda lines: lines.insert(1, '<!DOCTYPE osm [<!ENTITY e "x">]>\n'))
    with pytest.raises(MapError, match=r"edited.osm:2: document type declaration"):
        IntersectionMap.load(bad)


def test_cli_map_info_reports_one_line_and_exit_2(tmp_path, capsys):
    def edit(lines):
        k = _node_line(lines, "1017")
        lines[k] = re.sub(r" lat='[^']*'", "", lines[k])
    bad = _ep0_copy(tmp_path, edit)
    assert cli_main(["map-info", "--map", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"{bad}:20 [node 1017]: node 1017 has no lat [osm-coordinate]" in err
