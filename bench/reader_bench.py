#!/usr/bin/env python3
"""Benchmark: ``open_dataset`` of the default scenario and EP0, fast path vs row by row.

For each dataset, opens it ``--repeat`` times with the reader's fast path
(``interaction.USE_FAST_PATH``, issues 11 and 12) and as many times without it (every file row
by row, the reader before the fast path), timing process CPU seconds (a shared machine's load
changes wall time far more than CPU time) and keeping the fastest of the repeats.  The
scenario cache directory is located once first (not timed: on a cold cache it generates the
scenario).  ``digest`` is a sha256 over every field of every track: equal digests of the two
paths mean bit-identical Recordings.  Prints one JSON object (``--json``) or a short table.
Timings must run under ``flock /work/bench.lock``.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import time

import numpy as np

from hiergame_data import interaction
from hiergame_data.catalog import open_dataset, recording_files

EP0 = "interaction:/work/shared/data/interaction/DR_USA_Intersection_EP0"


def _digest(recording) -> str:
    """sha256 over every field of every track, in the tracks' order."""
    h = hashlib.sha256()
    for agent_id, track in recording.tracks.items():
        h.update(agent_id.encode() + b"\0")
        for f in dataclasses.fields(track):
            value = getattr(track, f.name)
            if isinstance(value, np.ndarray):
                h.update(value.dtype.str.encode() + value.tobytes())
            else:
                h.update(repr(value).encode())
    h.update(repr((recording.skipped, recording.skipped_rows)).encode())
    return h.hexdigest()


def _best_cpu(name: str, fast: bool, repeat: int) -> tuple[float, str]:
    """(fastest CPU seconds of ``repeat`` opens, digest of the Recording)."""
    interaction.USE_FAST_PATH = fast
    try:
        best, recording = float("inf"), None
        for _ in range(repeat):
            start = time.process_time()
            recording = open_dataset(name)
            best = min(best, time.process_time() - start)
    finally:
        interaction.USE_FAST_PATH = True
    return best, _digest(recording)


def run(names: list[str], repeat: int) -> dict:
    """The figures of the module docstring, per dataset name."""
    out = {}
    for name in names:
        recording_files(name)  # warm the scenario cache (and its imports), not timed
        fast, fast_digest = _best_cpu(name, True, repeat)
        slow, slow_digest = _best_cpu(name, False, repeat)
        out[name] = {"fast_cpu_s": round(fast, 3), "slow_cpu_s": round(slow, 3),
                     "speedup": round(slow / fast, 2), "identical": fast_digest == slow_digest,
                     "digest": fast_digest}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", action="append",
                        help=f"dataset name (repeatable; default: default and {EP0})")
    parser.add_argument("--repeat", type=int, default=2, help="opens per path (fastest kept)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    out = run(args.dataset or ["default", EP0], args.repeat)
    if args.json:
        print(json.dumps(out, indent=1))
        return
    for name, row in out.items():
        print(f"{name}: fast {row['fast_cpu_s']} s, row by row {row['slow_cpu_s']} s CPU "
              f"(x{row['speedup']}), identical {row['identical']}")


if __name__ == "__main__":
    main()
