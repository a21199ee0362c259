"""Recorded lattice batches: the :func:`~hiergame_planner.lattice.generate_many` calls a game
build makes, replayed on their own, and a digest of their results.

A change to the lattice that must not change its output is checked by replaying the calls of
real games and comparing the digest of every :class:`~hiergame_planner.lattice.LatticeResult`
with the one recorded before the change (``tests/test_lattice_replay.py``); timed on its own,
the replay measures the lattice in seconds instead of a whole build (``bench/build_bench.py
--lattice-only``).
"""
from __future__ import annotations

import copy
import hashlib
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from hiergame_planner import lattice as lat
from hiergame_planner.config import HorizonConfig
from hiergame_planner.scene import builder as builder_module


@dataclass(frozen=True)
class LatticeCall:
    """One recorded :func:`generate_many` call (the S(1+G) generators in their state before
    it) and the digests of the results it gave (:func:`result_digest`)."""

    path: lat.RoutePath
    state: object
    requests: tuple[lat.LatticeRequest, ...]
    config: lat.LatticeConfig
    horizon: object
    digests: tuple[str, ...]

    def fresh(self) -> list[lat.LatticeRequest]:
        """The requests with fresh copies of their generators (so the call can be replayed)."""
        return [copy.deepcopy(r) if r.rng is not None else r for r in self.requests]

    def run(self, requests: Sequence[lat.LatticeRequest] | None = None
            ) -> list[lat.LatticeResult]:
        """The call again, on ``requests`` from :meth:`fresh` (default: new ones)."""
        return lat.generate_many(self.path, self.state,
                                 self.fresh() if requests is None else requests,
                                 config=self.config, horizon=self.horizon)


def record(builder: "builder_module.GameBuilder", games: int | None = None) -> list[LatticeCall]:
    """The lattice calls of building the first ``games`` games (all: None) in this process."""
    calls: list[LatticeCall] = []
    original = lat.generate_many

    def recording(path, state, requests, *, config=lat.DEFAULT_LATTICE,
                  horizon=HorizonConfig()):
        requests = tuple(requests)
        before = tuple(copy.deepcopy(r) if r.rng is not None else r for r in requests)
        results = original(path, state, requests, config=config, horizon=horizon)
        calls.append(LatticeCall(path, state, before, config, horizon,
                                 tuple(result_digest(r) for r in results)))
        return results

    lat.generate_many = recording      # the builder calls it as lat.generate_many
    try:
        for k, _ in enumerate(builder.games(1)):
            if games is not None and k + 1 >= games:
                break
    finally:
        lat.generate_many = original
    return calls


def result_digest(result: lat.LatticeResult) -> str:
    """sha256 of everything a :class:`LatticeResult` holds (arrays by their bytes)."""
    h = hashlib.sha256()
    h.update(repr((result.target, result.scheme, result.reasons, result.codes)).encode())
    arrays = [result.trajectories, result.feasible, result.severity, result.accel]
    for arr in arrays + ([] if result.rest_s is None else [result.rest_s]):
        h.update(repr((arr.dtype.str, arr.shape)).encode())
        h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()


def replay_digests(calls: Iterable[LatticeCall]) -> list[list[str]]:
    """Per call, the digest of each of its results."""
    return [[result_digest(r) for r in call.run()] for call in calls]


def combined(digests: Sequence[Sequence[str]]) -> str:
    """One sha256 over every result digest, in order."""
    return hashlib.sha256("\n".join(" ".join(d) for d in digests).encode()).hexdigest()


def save(calls: Sequence[LatticeCall], file: Path) -> None:
    """Pickle recorded calls (route paths shared between calls are stored once)."""
    with open(file, "wb") as out:
        pickle.dump(list(calls), out, protocol=pickle.HIGHEST_PROTOCOL)


def load(file: Path) -> list[LatticeCall]:
    with open(file, "rb") as src:
        return pickle.load(src)
