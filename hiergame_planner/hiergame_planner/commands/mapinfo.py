"""``hiergame map-info``: what the map layer makes of a Lanelet2 map (and how tracks fit it).

``hiergame map-info --map FILE.osm [--json] [--details]`` prints :meth:`IntersectionMap.summary`
(lanelets, junction lanelets by turn, conflict pairs by class, crosswalks, stop lines,
regulatory elements).  With ``--dataset interaction:DIR`` (the map defaults to the recording's)
it also map-matches every vehicle track and prints :func:`map_fit_report`.  ``--repairs`` lists
the repairs made on load (lanelet borders drawn as chained ways joined, unclosed areas that
nothing uses dropped; scene/osm_repair.py);
each repair is also a ``MapRepairWarning`` on stderr.
"""
from __future__ import annotations

import json
import sys
import warnings

from ..scene.lanelet_map import IntersectionMap, MapConfig
from ..scene.matching import map_fit_report
from ..scene.osm_repair import MapRepairWarning
from .dataset_input import add_lenient_option, open_recording, reader_config


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "map-info", help="summarise a Lanelet2 map: conflicts, crosswalks, stop lines, rules")
    parser.add_argument("--map", dest="map_path", help="Lanelet2 .osm file (lat/lon)")
    parser.add_argument("--dataset", help="also map-match its vehicle tracks, e.g. interaction:DIR")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    add_lenient_option(parser)
    parser.add_argument("--details", action="store_true",
                        help="also list conflicts, crosswalks, stop lines and rules")
    parser.add_argument("--repairs", action="store_true",
                        help="list the repairs made on load (chained borders joined, "
                             "unused unclosed areas dropped)")
    parser.set_defaults(func=run)


def run(args) -> int:
    try:
        recording = open_recording(args.dataset, reader_config(args.lenient),
                                   "hiergame map-info") if args.dataset else None
        if args.map_path is None and recording is None:
            raise ValueError("give --map FILE.osm or --dataset NAME")
        map_path = args.map_path or recording.map_path
        origin = tuple(recording.map_origin) if recording is not None else (0.0, 0.0)
        imap = _load(map_path, MapConfig(origin=origin))
        out = {"summary": imap.summary()}
        if args.details:
            out["details"] = details(imap)
        if args.repairs:
            out["repairs"] = [r.describe() for r in imap.repairs]
        if recording is not None:
            out["track_fit"] = map_fit_report(imap, {t.agent_id: t for t in recording.vehicles()})
    except ValueError as exc:  # MapError, DatasetError, MatchError are ValueErrors
        print(f"hiergame map-info: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(out, indent=1) if args.json else format_text(out))
    return 0


def _load(map_path, config: MapConfig) -> IntersectionMap:
    """Load the map, printing each repair warning as one stderr line."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MapRepairWarning)
        imap = IntersectionMap.load(map_path, config)
    for w in caught:
        if issubclass(w.category, MapRepairWarning):
            print(f"hiergame map-info: warning: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return imap


def details(imap: IntersectionMap) -> dict:
    """Per-item lists behind the summary counts (JSON-friendly)."""
    return {
        "conflicts": [{"a": c.a, "b": c.b, "kind": c.kind.value,
                       "collision": c.collision_type.value,
                       "point": [round(v, 3) for v in c.point], "s_a": round(c.s_a, 3),
                       "s_b": round(c.s_b, 3), "angle_deg": round(c.angle_deg, 1),
                       "overlap_m2": round(c.overlap_area_m2, 2)} for c in imap.conflicts],
        "junctions": [sorted(j) for j in imap.junctions],
        "turns": {str(i): imap.turn(i).value for i in sorted(imap.junction_lanelets)},
        "approach_lanelets": sorted(imap.approach_lanelets),
        "crosswalks": [{"id": c.id, "lines": list(c.line_ids), "lanelets": list(c.lanelets)}
                       for c in imap.crosswalks],
        "stop_lines": [{"id": s.id, "lanelets": list(s.lanelets)} for s in imap.stop_lines],
        "all_way_stops": [{"id": a.id, "lanelets": list(a.lanelets),
                           "stop_lines": list(a.stop_lines)} for a in imap.all_way_stops],
        "right_of_way": [{"id": r.id, "right_of_way": list(r.right_of_way),
                          "yield": list(r.yielding), "stop_line": r.stop_line}
                         for r in imap.right_of_way],
        "traffic_lights": [{"id": t.id, "lights": list(t.lights), "stop_line": t.stop_line,
                            "lanelets": list(t.lanelets)} for t in imap.traffic_lights],
    }


def _flat(prefix: str, value) -> list[str]:
    if isinstance(value, dict):
        inner = ", ".join(f"{k} {v}" for k, v in value.items() if not isinstance(v, (dict, list)))
        return [f"{prefix:<30} {inner}"]
    if isinstance(value, list):
        return [f"{prefix:<30} " + "; ".join(json.dumps(v, separators=(",", ":")) for v in value)]
    return [f"{prefix:<30} {value}"]


def format_text(out: dict) -> str:
    """Plain-text rendering: one line per summary entry, then details and track fit."""
    lines = []
    for section in ("summary", "track_fit"):
        if section in out:
            lines.append(f"== {section.replace('_', ' ')}")
            for key, value in out[section].items():
                lines += _flat(key.replace("_", " "), value)
    if "repairs" in out:
        lines.append(f"== repairs ({len(out['repairs'])})")
        lines += [f"   {r}" for r in out["repairs"]]
    if "details" in out:
        lines.append("== details")
        for key, value in out["details"].items():
            items = value.items() if isinstance(value, dict) else enumerate(value)
            lines.append(f"-- {key.replace('_', ' ')} ({len(value)})")
            lines += [f"   {json.dumps(v, separators=(',', ':')) if not isinstance(v, str) else k}"
                      + (f" {v}" if isinstance(v, str) else "") for k, v in items]
    return "\n".join(lines)
