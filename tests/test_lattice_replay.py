"""The lattice's output on real batches is pinned: the generate_many calls of the first EP0
games, replayed, give every LatticeResult equal (sha256 of all its arrays and reasons) to the
results of main at 568fa1a, so a speed-up of the lattice must be bit for bit (issues 11, 12)."""
from __future__ import annotations

import lattice_replay as replay
from hiergame_planner.scene.builder import GameBuilder

#: Games built, lattice calls they make and the combined digest of their results
#: (main 568fa1a; change it only with a deliberate change of the lattice, and say why).
GAMES = 150
CALLS = 269
DIGEST = "576760c6e6f1d39caf25dba5b6f024902471395900dec8c1d43e6afa0056d77d"


def test_replayed_lattice_batches_equal_main(ep0_scene):
    recording, imap = ep0_scene
    calls = replay.record(GameBuilder(recording, imap), games=GAMES)
    assert len(calls) == CALLS
    digests = replay.replay_digests(calls)
    # the replay is what the build got (fresh generators: the S(1+G) draws repeat) ...
    assert digests == [list(c.digests) for c in calls]
    # ... and what main's lattice computes for these batches
    assert replay.combined(digests) == DIGEST
