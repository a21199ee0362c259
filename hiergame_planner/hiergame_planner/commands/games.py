"""``hiergame games``: build every game of a dataset and summarise them.

``hiergame games --dataset default|default:K|interaction:DIR [--json] [--out FILE] [--start T]
[--end T] [--workers N]``
runs :func:`hiergame_planner.scene.builder.build_games` (all three sampling schemes) and prints
the number of games and subject vehicles, the histogram of players per game, the subjects'
tasks and state factors, how often each manoeuvre is available / the rule manoeuvre / observed
(kind and mode), the dropped manoeuvres and why, games capped at ``max_players`` (vehicles
left out), the map fit of the tracks (:func:`~hiergame_planner.scene.matching.map_fit_report`),
the build time and the work done (agent builds, lattice calls), and how often two of the
subject's manoeuvres have identical prototypes (:func:`identical_prototypes`; the builder keeps
one of such twins, the others are counted in ``dropped_reasons`` as ``coincides``, so this
checks that none is left; ``coinciding_fraction`` is the share of games in which the subject had
such twins before that merge, the raw rate of physically coinciding manoeuvres).  ``--json``
prints one JSON object instead of text; ``--out FILE`` writes one JSON line per game
(:meth:`GameMeta.summary` plus the game's shape per scheme), byte-identical between runs and
for any ``--workers``.  Games are counted as they are built, not kept in memory.

On the generated default scenario the subjects' labels and R(X) are also compared with the
simulator's ground truth (:mod:`hiergame_planner.ground_truth`, games past the data excluded):
``label_agreement`` and ``rule_agreement`` (``{"kind": fraction equal by kind, "kind_mode":
fraction equal by kind and mode, "games": n}``), ``label_confusion`` and ``rule_confusion``
(ground-truth kind -> label / R(X) kind -> count) and ``truth_causes`` (row of the truth
mapping -> games, label_agrees, rule_agrees).  For datasets without ground truth (recorded
data) these five keys are null.

A dataset of several recordings (``interaction:DIR`` with many ``vehicle_tracks_NNN.csv``,
``default:K``; issue 12) is built recording by recording, each with ``--workers`` processes,
and summarised once pooled (:func:`pooled`: counts summed, fractions over the pooled games,
the ground-truth keys null) and once per recording (``recordings``: each recording's own
summary, with its ground-truth agreement); ``--out`` holds the games of every recording in
dataset order.  Every recording is opened and its window checked before anything is built: an
unreadable one is named, and nothing is built.
"""
from __future__ import annotations

import dataclasses
import itertools
import json
import os
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from ..config import Config
from ..observed import compare_labels
from ..ground_truth import agreement_summary, truth_window
from ..scene.builder import BuiltGame, GameBuilder, planning_frames, same_trajectory
from ..scene.lanelet_map import IntersectionMap
from ..scene.matching import map_fit_report
from ..batch.progress import Progress
from .dataset_input import RecordingInfo, add_lenient_option, open_recordings, reader_config
from .outputs import add_force, check_output, study_inputs
from hiergame_data.catalog import open_dataset, recording_names


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "games", help="build the hierarchical games of a recording and summarise them")
    parser.add_argument("--dataset", required=True,
                        help="default, default:K (seeds 0..K-1), default#S, interaction:DIR "
                             "(every recording in it) or interaction:DIR#REC")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--out", help="write one JSON line per game to this file (never an "
                                      "input file; an existing file only with --force)")
    add_force(parser)
    parser.add_argument("--start", type=float, help="first planning time [s]")
    parser.add_argument("--end", type=float, help="last planning time [s]")
    add_lenient_option(parser)
    parser.add_argument("--config", help="YAML configuration file (hiergame_planner.config)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="processes building planning steps in parallel; the games are "
                             "identical for any value (default: one per CPU)")
    parser.set_defaults(func=run)


def run(args) -> int:
    try:
        if args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
        names = recording_names(args.dataset)
        if args.out:
            check_output(args.out, "file", study_inputs(names), args.force)
        core = Config.from_yaml(args.config) if args.config else Config()
        reader = reader_config(args.lenient, core.reader)
        recordings, names, _ = open_recordings(names, reader, "hiergame games", False,
                                               args.start, args.end, light=len(names) > 1)
        window = dataclasses.replace(core.builder, start=args.start, end=args.end)
        steps = [len(planning_frames(r.frame_ids, window)) for r in recordings]
        progress = Progress("games", sum(steps), interval_s=core.batch.progress_interval_s,
                            unit="steps")
        out_file = None
        if args.out:
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            out_file = open(args.out, "w", encoding="utf-8", newline="\n")
        started = time.perf_counter()
        try:
            parts = [_summarise_recording(_reopened(recording, name, reader), core, window,
                                          args.workers, out_file, progress, sum(steps[:k]))
                     for k, (recording, name) in enumerate(zip(recordings, names))]
        finally:
            if out_file is not None:
                out_file.close()
        seconds = time.perf_counter() - started
    except (ValueError, KeyError, OSError) as exc:  # DatasetError, MapError, ... are ValueErrors
        print(f"hiergame games: error: {exc}", file=sys.stderr)
        return 2
    out = parts[0][0] if len(parts) == 1 else pooled(parts, seconds)
    progress.done(f"{out['games']} games built in {seconds:.1f} s")
    print(json.dumps(out, indent=1) if args.json else format_text(out), end="" if not args.json
          else "\n")
    return 0


def _reopened(recording, name: str, reader):
    """``recording``, or read again when only its :class:`RecordingInfo` was kept (one
    recording of many in memory at a time)."""
    if isinstance(recording, RecordingInfo):
        return open_dataset(name, config=reader)
    return recording


def _summarise_recording(recording, core: Config, window, workers: int, out_file, progress,
                         offset: int) -> tuple[dict, "GameSummary", int]:
    """Build every game of one recording (``workers`` processes), count it and write its
    lines.  Returns the recording's summary (:meth:`GameSummary.result` with ``work`` and
    ``dataset``), its counts and its map-fit track points (what :func:`pooled` pools).  ``offset``: planning steps of the recordings before it (for
    ``progress``)."""
    imap = IntersectionMap.load(recording.map_path,
                                dataclasses.replace(core.map, origin=tuple(recording.map_origin)))
    started = time.perf_counter()
    builder = GameBuilder(recording, imap, window)
    acc = GameSummary(_truth(recording), core)
    for game in _stepped(builder.games(workers=workers), builder.planning_frames(), progress,
                         offset):
        acc.add(game)
        if out_file is not None:
            out_file.write(game_line(game))
    seconds = time.perf_counter() - started
    fit = map_fit_report(imap, {t.agent_id: t for t in recording.vehicles()}, window.match,
                         {vid: scene.match for vid, scene in builder.scenes.items()})
    out = acc.result(fit, seconds)
    out["work"] = dict(builder.stats)
    out["dataset"] = recording.source
    return out, acc, fit["points"]


#: Keys of a recording's summary that are not counts (pooled otherwise, or left null).
_NOT_SUMMED = ("dataset", "seconds", "map_fit_inside_fraction", "map_fit_footprint_overlap",
               "identical_prototype_fraction", "coinciding_fraction", "label_method_agreement",
               "label_agreement", "rule_agreement", "label_confusion", "rule_confusion",
               "truth_causes")


def pooled(parts: list[tuple[dict, "GameSummary", int]], seconds: float) -> dict:
    """The summary of a dataset of several recordings (``parts``: what
    :func:`_summarise_recording` returned for each): every count summed over the recordings
    (``subjects``: the subject vehicles of each recording, added up), the fractions
    recomputed over the pooled games (map fit: over the pooled track points; the label-method
    agreement over the pooled label pairs), and ``recordings``: each recording's own summary.
    The ground-truth agreement compares labels with one recording's simulator truth, so it is
    given per recording only (null here)."""
    summaries = [p[0] for p in parts]
    out: dict = {}
    for key, value in summaries[0].items():
        if key in _NOT_SUMMED:
            out[key] = None
        elif isinstance(value, dict):
            out[key] = _sum_counts([s[key] for s in summaries])
        else:
            out[key] = sum(s[key] for s in summaries)
    games, points = max(out["games"], 1), max(sum(p[2] for p in parts), 1)
    out["identical_prototype_fraction"] = round(out["identical_prototype_games"] / games, 6)
    out["coinciding_fraction"] = round(sum(p[1].totals["coinciding_games"] for p in parts)
                                       / games, 6)
    out["label_method_agreement"] = compare_labels(sum((p[1].label_pairs for p in parts),
                                                       Counter()))
    for key in ("map_fit_inside_fraction", "map_fit_footprint_overlap"):
        out[key] = round(sum(s[key] * p[2] for s, p in zip(summaries, parts)) / points, 6)
    out["seconds"] = round(seconds, 3)
    out["dataset"] = "; ".join(s["dataset"] for s in summaries)
    out["recordings"] = summaries
    return out


def _sum_counts(counts: list[dict]) -> dict:
    """Counts (possibly nested one level, e.g. factor -> level -> n) summed key by key, keys
    sorted as :func:`_sorted` sorts them."""
    total: dict = {}
    for one in counts:
        for key, value in one.items():
            if isinstance(value, dict):
                total.setdefault(key, []).append(value)
            else:
                total[key] = total.get(key, 0) + value
    merged = {k: _sum_counts(v) if isinstance(v, list) else v for k, v in total.items()}
    return dict(sorted(merged.items(), key=lambda kv: _count_key(kv[0])))


def _count_key(key: str):
    """Numeric keys (the players histogram) in number order, others as text."""
    return (0, int(key), "") if key.isdigit() else (1, 0, key)


def _stepped(games, frames: list[int], progress, offset: int = 0):
    """The games, unchanged, telling ``progress`` (stderr; issue 12) how many of the planning
    steps ``frames`` are done: every step before the frame of the game that arrives
    (``offset``: steps done before ``frames``, e.g. of earlier recordings)."""
    index = {frame: k for k, frame in enumerate(frames)}
    built = progress.games
    for game in games:
        progress.advance(offset + index.get(game.meta.frame_id, 0), built)
        built += 1
        yield game
    progress.advance(offset + len(frames), built)


def _truth(recording):
    from hiergame_data.ground_truth import ground_truth_of  # lazy: start-up
    return ground_truth_of(recording)


def _sorted(counter: Counter) -> dict:
    return {str(k): v for k, v in sorted(counter.items(), key=lambda kv: (str(kv[0])))}


class GameSummary:
    """Counts over built games, accumulated one game at a time (games are not kept)."""

    def __init__(self, truth=None, core: Config | None = None) -> None:
        core = core or Config()
        self.truth = truth
        self.truth_window = truth_window(core)
        self.truth_subjects: list[tuple] = []
        #: a subject at most this fast at game time is stationary (``StateConfig``)
        self.stopped_speed_mps = core.builder.state.stopped_speed_mps
        self.games = 0
        self.subjects: set[int] = set()
        self.counters = {k: Counter() for k in (
            "players_hist", "tasks", "available_manoeuvres", "rule_manoeuvres",
            "observed_manoeuvres", "observed_kinds", "dropped", "dropped_reasons",
            "identical_prototype_pairs")}
        self.totals = Counter()
        self.factors: dict[str, Counter] = {}
        #: (label, speed-rule label) -> agents labelled so (counted, not kept per agent)
        self.label_pairs: Counter = Counter()

    def add(self, game: BuiltGame) -> None:
        """Count one game."""
        m, c = game.meta, self.counters
        self.games += 1
        self.subjects.add(m.subject_id)
        c["players_hist"][len(m.agent_ids)] += 1
        c["tasks"][m.tasks[0].value] += 1
        for name, level in m.factors[0].as_dict().items():
            self.factors.setdefault(name, Counter())[level] += 1
        self.totals.update(horizon_past_data=int(m.horizon_past_data),
                           fallbacks=len(m.fallbacks), games_capped=int(bool(m.left_out)),
                           left_out_vehicles=len(m.left_out))
        for avail, rule, obs, rem in zip(m.available, m.rules, m.observed_manoeuvres,
                                         m.observed_remapped):
            c["available_manoeuvres"].update(str(a) for a in avail)
            c["rule_manoeuvres"][str(rule)] += 1
            if obs is not None:
                c["observed_manoeuvres"][str(obs)] += 1
                c["observed_kinds"][obs.kind.value] += 1
                self.totals["observed_remapped"] += int(rem)
        self.label_pairs.update(zip(m.observed_manoeuvres, m.observed_speed_rule))
        if self.truth is not None and not m.horizon_past_data:
            self.truth_subjects.append((m.subject_id, m.time, m.observed_manoeuvres[0],
                                        m.rules[0]))
        for d in m.dropped:
            c["dropped"][str(d.manoeuvre)] += 1
            c["dropped_reasons"]["+".join(d.codes) or "unknown"] += 1
        self.totals["coinciding_games"] += int(any(
            "coincides" in d.codes and d.agent_id == m.subject_id for d in m.dropped))
        if "S(1)" in game.specs:
            pairs = identical_prototypes(game.specs["S(1)"].agents[0])
            stationary = bool(pairs) and game.specs["S(1)"].agents[0].trajectories[0][0, 0, 4] \
                <= self.stopped_speed_mps
            self.totals.update(identical_prototype_games=int(bool(pairs)),
                               identical_prototype_stationary=int(stationary))
            c["identical_prototype_pairs"].update({
                " = ".join(sorted((a.kind.value, b.kind.value))) for a, b in pairs})

    def result(self, fit: dict, seconds: float) -> dict:
        """The summary dict (the keys of ``--json``)."""
        c, t = self.counters, self.totals
        return {
            "games": self.games,
            "subjects": len(self.subjects),
            "players_hist": {str(k): v for k, v in sorted(c["players_hist"].items())},
            "subject_factors": {k: _sorted(v) for k, v in self.factors.items()},
            **{k: _sorted(c[k]) for k in ("tasks", "available_manoeuvres",
                                          "rule_manoeuvres", "observed_manoeuvres",
                                          "observed_kinds")},
            "observed_remapped": t["observed_remapped"],
            "label_method_agreement": compare_labels(self.label_pairs),
            "horizon_past_data": t["horizon_past_data"],
            "dropped": _sorted(c["dropped"]),
            "dropped_reasons": _sorted(c["dropped_reasons"]),
            "fallbacks": t["fallbacks"],
            "identical_prototype_fraction": round(t["identical_prototype_games"]
                                                  / max(self.games, 1), 6),
            "identical_prototype_games": t["identical_prototype_games"],
            "identical_prototype_stationary": t["identical_prototype_stationary"],
            "identical_prototype_pairs": _sorted(c["identical_prototype_pairs"]),
            "coinciding_fraction": round(t["coinciding_games"] / max(self.games, 1), 6),
            "games_capped": t["games_capped"],
            "left_out_vehicles": t["left_out_vehicles"],
            "map_fit_inside_fraction": fit["fraction_inside"],
            "map_fit_footprint_overlap": fit["fraction_footprint_overlap"],
            "illegal_route_transitions": fit["illegal_route_transitions"],
            **agreement_summary(self.truth, self.truth_subjects, *self.truth_window),
            "seconds": round(seconds, 3),
        }


def identical_prototypes(agent) -> list[tuple]:
    """Pairs (manoeuvre, manoeuvre) of an agent whose S(1) prototypes (sample 0) are the same
    trajectory (:func:`~hiergame_planner.scene.builder.same_trajectory`): their utilities tie
    in every S(1) game, so the game cannot tell them apart (issue 10)."""
    protos = [np.asarray(t[0]) for t in agent.trajectories]
    return [(a, b) for (i, a), (j, b) in itertools.combinations(enumerate(agent.manoeuvres), 2)
            if same_trajectory(protos[i], protos[j])]


def summarise(games, fit: dict, seconds: float) -> dict:
    """The summary of an iterable of games (see :class:`GameSummary`)."""
    acc = GameSummary()
    for g in games:
        acc.add(g)
    return acc.result(fit, seconds)


def game_line(game: BuiltGame) -> str:
    """One JSON line: the game's meta summary and its level-1 shape and samples per scheme."""
    row = game.meta.summary()
    row["shape"] = {s: list(spec.shape) for s, spec in game.specs.items()}
    row["samples"] = {s: [[len(t) for t in a.trajectories] for a in spec.agents]
                      for s, spec in game.specs.items()}
    return json.dumps(row, sort_keys=True, separators=(",", ":")) + "\n"


def write_games(games, path: Path) -> None:
    """Write :func:`game_line` of every game to ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        for g in games:
            fh.write(game_line(g))


def format_text(out: dict) -> str:
    """Plain-text rendering of the summary (nested counts indented one level)."""
    lines = [f"{'dataset':<28} {out.get('dataset', '')}"]

    def flat(value) -> str:
        if not isinstance(value, dict):
            return str(value)
        return ", ".join(f"{k} {v}" for k, v in value.items()) or "-"

    for key, value in out.items():
        if key == "dataset":
            continue
        if key == "recordings":
            lines.append("recordings")
            lines += [f"  {r['dataset']:<26} games {r['games']}, subjects {r['subjects']}, "
                      f"fallbacks {r['fallbacks']}, games capped {r['games_capped']}"
                      for r in value]
            continue
        name = key.replace("_", " ")
        if isinstance(value, dict) and any(isinstance(v, dict) for v in value.values()):
            lines.append(name)
            lines += [f"  {k:<26} {flat(v)}" for k, v in value.items()]
        elif isinstance(value, dict):
            lines.append(f"{name:<28} {flat(value)}")
        else:
            lines.append(f"{name:<28} {value}")
    return "\n".join(lines) + "\n"
