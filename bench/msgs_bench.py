#!/usr/bin/env python3
"""Benchmark: the message conversions on the pipeline's hot path (issue 11), on EP0 games.

The games of the shared INTERACTION sample (EP0) in a window (``--start`` / ``--end`` [s],
default 0-30 s) are built by ``scene.builder.build_games`` and solved by all 30 models (as
the solver node does, ``nodes.solver.SolveTask``).  Then, per game, each conversion the nodes
make is timed, ``--repeat`` times (the median is printed), in ms per game:

* ``game_set_to_msg`` (game builder node): the ``HierGameSet`` of a built game;
* ``game_set_from_msg`` (solver and recorder nodes): of the game set as DDS delivers it
  (deserialised from CDR);
* ``decisions_to_msg`` (solver): the 30 models' ``DecisionArray``;
* ``decisions_from_msg`` (recorder): of the deserialised ``DecisionArray``;
* ``plan_markers`` (solver): the ego model's chosen trajectories as a ``MarkerArray``;
* ``game_markers`` (recorder): ``foxglove.game_view`` and ``nodes.markers.game_markers``,
  unlabelled and once labelled (observed track), as the recorder publishes both;
* ``serialize`` / ``deserialize``: rclpy's CDR of the game set and the decisions (not this
  layer's code; for scale);
* ``cdr_decode``: the same bytes decoded into light messages (``msgs.wire.from_cdr``, as the
  solver and recorder nodes now do instead of ``deserialize``), per type in
  ``cdr_decode_games`` / ``cdr_decode_decisions``;
* ``game_set_from_cdr`` / ``decisions_from_cdr``: the nodes' whole inbound path, decode and
  convert (the total below leaves these and the decoders out: it is the conversions of the
  rosidl messages, comparable across sessions).

Prints one JSON object (``--json``) or a short table; ``--profile`` prints the cProfile of
one pass instead.  CPU time of this process (``time.process_time``: steadier than wall time on a
shared machine); take the figures under ``flock /work/bench.lock``.
"""
from __future__ import annotations

import argparse
import cProfile
import dataclasses
import json
import pickle
import pstats
import statistics
import time
from pathlib import Path

from rclpy.serialization import deserialize_message, serialize_message

from hiergame_msgs import msg as M
from hiergame_data.catalog import open_dataset
from hiergame_planner import models as registry
from hiergame_planner.config import Config
from hiergame_planner.foxglove.game_view import game_view
from hiergame_planner.msgs.convert import (decisions_from_msg, decisions_to_msg,
                                           game_set_from_msg, game_set_to_msg, make_header)
from hiergame_planner.msgs.records import Decision, GameInfo
from hiergame_planner.msgs.wire import from_cdr
from hiergame_planner.nodes.markers import game_markers, plan_markers
from hiergame_planner.nodes.solver import DEFAULT_EGO_MODEL
from hiergame_planner.scene.builder import build_games
from hiergame_planner.scene.lanelet_map import IntersectionMap
from hiergame_planner.solver import Precisions, solve_models

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "interaction" / \
    "DR_USA_Intersection_EP0"


@dataclasses.dataclass
class Case:
    """One game and every message made from it (the inputs of the timed conversions)."""

    built: object
    info: GameInfo
    dropped: list
    decisions: list
    games_cdr: bytes = b""
    decisions_cdr: bytes = b""


def prepare(data: Path, start: float, end: float) -> list[Case]:
    """Build and solve the window's games (not timed)."""
    core = Config()
    recording = open_dataset(f"interaction:{data}")
    imap = IntersectionMap.load(recording.map_path, dataclasses.replace(
        core.map, origin=tuple(recording.map_origin)))
    cfg = dataclasses.replace(core.builder, start=start, end=end)
    precisions = {m.name: Precisions.from_config(m, core.solver, 1.0) for m in registry.MODELS}
    cases = []
    for built in build_games(recording, imap, cfg):
        meta = built.meta
        info = GameInfo.from_meta(meta)
        dropped = [f"{d.agent_id}:{d.manoeuvre}: {d.reason}" for d in meta.dropped]
        solutions = solve_models(built.specs, registry.MODELS, core, precisions)
        decisions = [Decision.from_solution(sol, meta.agent_ids, info.game_id,
                                            precisions[name].precision,
                                            precisions[name].precision_l0)
                     for name, sol in solutions.items()]
        case = Case(built, info, dropped, decisions)
        case.games_cdr = serialize_message(to_games(case))
        case.decisions_cdr = serialize_message(to_decisions(case))
        cases.append(case)
    return cases


def load(args) -> list[Case]:
    """The prepared cases, from ``--cache`` when it exists (else made, and saved there)."""
    if args.cache is not None and args.cache.exists():
        return [Case(**fields) for fields in pickle.loads(args.cache.read_bytes())]
    cases = prepare(args.data, args.start, args.end)
    if args.cache is not None:
        args.cache.write_bytes(pickle.dumps([vars(c) for c in cases]))
    return cases


def to_games(case: Case):
    meta = case.built.meta
    return game_set_to_msg(case.built.specs, case.info, meta.left_out, case.dropped, None)


def to_decisions(case: Case):
    return decisions_to_msg(case.decisions, case.built.specs, case.info.time)


def markers(case: Case):
    spec, meta = next(iter(case.built.specs.values())), case.built.meta
    header = make_header(case.info.time)
    game_markers(game_view(spec, case.decisions, case.info.time, case.info.game_id), header)
    if meta.observed_trajectories[0] is not None:
        game_markers(game_view(spec, case.decisions, case.info.time, case.info.game_id,
                               meta.observed_trajectories[0], meta.observed[0]), header)


def conversions(cases: list[Case]) -> dict:
    """{name: f(case)} of every timed conversion; inputs are made before timing starts."""
    games_in = [deserialize_message(c.games_cdr, M.HierGameSet) for c in cases]
    decisions_in = [deserialize_message(c.decisions_cdr, M.DecisionArray) for c in cases]
    by_case = {id(c): k for k, c in enumerate(cases)}
    return {
        "game_set_to_msg": to_games,
        "game_set_from_msg": lambda c: game_set_from_msg(games_in[by_case[id(c)]]),
        "decisions_to_msg": to_decisions,
        "decisions_from_msg": lambda c: decisions_from_msg(decisions_in[by_case[id(c)]]),
        "plan_markers": lambda c: plan_markers(decisions_in[by_case[id(c)]], DEFAULT_EGO_MODEL),
        "game_markers": markers,
        "serialize": lambda c: (serialize_message(games_in[by_case[id(c)]]),
                                serialize_message(decisions_in[by_case[id(c)]])),
        "deserialize": lambda c: (deserialize_message(c.games_cdr, M.HierGameSet),
                                  deserialize_message(c.decisions_cdr, M.DecisionArray)),
        "cdr_decode": lambda c: (from_cdr(c.games_cdr, M.HierGameSet),
                                 from_cdr(c.decisions_cdr, M.DecisionArray)),
        "cdr_decode_games": lambda c: from_cdr(c.games_cdr, M.HierGameSet),
        "cdr_decode_decisions": lambda c: from_cdr(c.decisions_cdr, M.DecisionArray),
        "game_set_from_cdr": lambda c: game_set_from_msg(from_cdr(c.games_cdr, M.HierGameSet)),
        "decisions_from_cdr": lambda c: decisions_from_msg(
            from_cdr(c.decisions_cdr, M.DecisionArray)),
    }


#: Timed for scale, not this layer's conversions of rosidl messages (left out of the total).
NOT_IN_TOTAL = ("serialize", "deserialize", "cdr_decode", "cdr_decode_games",
                "cdr_decode_decisions", "game_set_from_cdr", "decisions_from_cdr")


def fresh(decision: Decision) -> Decision:
    """A copy of a decision whose solutions hold nothing computed yet (``AgentSolution``
    computes its regrets once and keeps them), as the solver node's decisions are."""
    def solution(s):
        return dataclasses.replace(s, level0=None if s.level0 is None else solution(s.level0))
    return dataclasses.replace(decision, agents=tuple(solution(a) for a in decision.agents))


def time_all(cases: list[Case], repeat: int) -> dict:
    """Median over ``repeat`` passes of each conversion's ms per game (``decisions_to_msg``
    on fresh decisions each pass, made untimed)."""
    out = {}
    for name, convert in conversions(cases).items():
        runs = []
        for _ in range(repeat):
            if name == "decisions_to_msg":
                for case in cases:
                    case.decisions = [fresh(d) for d in case.decisions]
            started = time.process_time()
            for case in cases:
                convert(case)
            runs.append((time.process_time() - started) * 1e3 / len(cases))
        out[name] = {"ms_per_game": statistics.median(runs), "runs": runs}
    return out


def profile(cases: list[Case], top: int) -> None:
    convert = conversions(cases)
    prof = cProfile.Profile()
    prof.enable()
    for name, f in convert.items():
        if name not in NOT_IN_TOTAL:
            for case in cases:
                f(case)
    prof.disable()
    pstats.Stats(prof).sort_stats("tottime").print_stats(top)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--start", type=float, default=0.0)
    parser.add_argument("--end", type=float, default=30.0)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--cache", type=Path, default=None,
                        help="pickle of the built and solved games (made if absent)")
    parser.add_argument("--profile", type=int, default=0, metavar="TOP",
                        help="print the cProfile of one pass (TOP lines) instead")
    args = parser.parse_args()
    cases = load(args)
    if args.profile:
        profile(cases, args.profile)
        return
    times = time_all(cases, args.repeat)
    out = {"dataset": str(args.data), "start": args.start, "end": args.end,
           "games": len(cases), "models": len(registry.MODELS), "repeat": args.repeat,
           "decisions_kb": statistics.mean(len(c.decisions_cdr) for c in cases) / 1e3,
           "games_kb": statistics.mean(len(c.games_cdr) for c in cases) / 1e3,
           "conversions": times,
           "total_ms_per_game": sum(t["ms_per_game"] for k, t in times.items()
                                    if k not in NOT_IN_TOTAL)}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{out['games']} games, {out['models']} models, median of {args.repeat}")
    for name, t in times.items():
        print(f"  {name:20s} {t['ms_per_game']:8.3f} ms/game")
    print(f"  {'total (ours)':20s} {out['total_ms_per_game']:8.3f} ms/game")


if __name__ == "__main__":
    main()
