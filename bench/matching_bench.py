#!/usr/bin/env python3
"""Benchmark: map matching (``scene/matching.py::match_track``) of every vehicle track.

Opens a dataset (not timed), loads its map, then matches each vehicle track once, timing in
process CPU seconds (a shared machine's load changes wall time far more than CPU time):

* ``match_track``: the whole call, per track, summed;
* its parts, each called again on the same inputs: ``near`` (bounding-box candidates),
  ``project`` (the candidates' centerlines), ``contains`` (their polygons),
  ``transitions`` (the HMM's transition matrix), ``viterbi`` (the recursion).

``digest`` is a sha256 over every field of every ``MatchResult``: equal digests mean
bit-identical matching (compare one before and one after a change).  Prints one JSON object
(``--json``) or a short table.  Timings must run under ``flock /work/bench.lock``.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import time

import numpy as np

from hiergame_planner.config import Config
from hiergame_planner.scene import matching
from hiergame_planner.scene.lanelet_map import IntersectionMap
from hiergame_data.catalog import open_dataset

FIELDS = ("lanelet_ids", "inside", "outside_distance", "offset", "s", "heading_error")


def _cpu(fn, *args):
    """(result, CPU seconds) of one call."""
    start = time.process_time()
    out = fn(*args)
    return out, time.process_time() - start


def _contains(imap: IntersectionMap, x, y, boxed) -> np.ndarray:
    """The candidates' containment matrix (the whole map's, on code before ``columns``)."""
    try:
        return imap.contains(x, y, boxed)
    except TypeError:  # the code before this benchmark: all lanelets, then the columns
        return imap.contains(x, y)[:, boxed]


def _parts(imap: IntersectionMap, x, y, yaw, cfg: matching.MatchConfig) -> dict:
    """CPU seconds of match_track's steps on one track, called as match_track calls them."""
    boxed, t_near = _cpu(imap.near, x, y, cfg.candidate_radius_m)
    proj, t_project = _cpu(imap.project, x, y, boxed)
    inside, t_contains = _cpu(_contains, imap, x, y, boxed)
    keep = ((proj.dist <= cfg.candidate_radius_m) | inside).any(axis=0)
    states = imap.ids[boxed[keep]].tolist()
    logt, t_trans = _cpu(matching._transition_matrix, imap, states, cfg)
    emission = (-0.5 * (proj.dist[:, keep] / cfg.sigma_offset_m) ** 2
                + cfg.heading_kappa * (np.cos(yaw[:, None] - proj.heading[:, keep]) - 1.0)
                - cfg.outside_penalty * ~inside[:, keep])
    _, t_viterbi = _cpu(matching._viterbi, emission, logt)
    return {"near": t_near, "project": t_project, "contains": t_contains,
            "transitions": t_trans, "viterbi": t_viterbi, "states": len(states)}


def _digest(results) -> str:
    h = hashlib.sha256()
    for r in results:
        for name in FIELDS:
            a = np.ascontiguousarray(getattr(r, name))
            h.update(a.dtype.str.encode())
            h.update(a.tobytes())
        h.update(repr((r.route, r.passages, r.task, float(r.log_score).hex())).encode())
    return h.hexdigest()


def run(dataset: str) -> dict:
    """Match every vehicle track of ``dataset``; the figures (module docstring)."""
    core = Config()
    recording = open_dataset(dataset, config=core.reader)
    imap = IntersectionMap.load(recording.map_path, dataclasses.replace(
        core.map, origin=tuple(recording.map_origin)))
    cfg = core.builder.match or matching.MatchConfig()
    tracks = recording.vehicles()
    results, total = [], 0.0
    sums = dict.fromkeys(("near", "project", "contains", "transitions", "viterbi"), 0.0)
    states = points = 0
    for t in tracks:
        result, seconds = _cpu(matching.match_track, imap, t.x, t.y, t.yaw, cfg)
        results.append(result)
        total += seconds
        parts = _parts(imap, np.asarray(t.x, float), np.asarray(t.y, float),
                       np.asarray(t.yaw, float), cfg)
        states += parts.pop("states")
        points += len(t.x)
        for k, v in parts.items():
            sums[k] += v
    return {"dataset": dataset, "tracks": len(tracks), "points": points,
            "mean_states": round(states / max(len(tracks), 1), 2),
            "match_track_cpu_s": round(total, 3),
            "ms_per_track": round(1e3 * total / max(len(tracks), 1), 3),
            "parts_cpu_s": {k: round(v, 3) for k, v in sums.items()},
            "digest": _digest(results)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default="default")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    out = run(args.dataset)
    if args.json:
        print(json.dumps(out, indent=1))
        return
    print(f"{out['dataset']}: {out['tracks']} tracks, {out['points']} points, "
          f"{out['mean_states']} states per track")
    print(f"match_track {out['match_track_cpu_s']} s CPU ({out['ms_per_track']} ms per track)")
    for k, v in out["parts_cpu_s"].items():
        print(f"  {k:12s} {v} s")
    print(f"digest {out['digest']}")


if __name__ == "__main__":
    main()
