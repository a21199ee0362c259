"""``hiergame evaluate``: the paper's experiment on a dataset, end to end.

``hiergame evaluate --dataset default|default:K|interaction:DIR [--models NAME ...]
[--splits 30] [--seed S] [--start T] [--end T] [--config FILE.yaml] [--zero-policy P]
[--all-agents] [--ql1-method paper|em] [--confusion-by kind|manoeuvre] [--workers N]
[--ray [ADDRESS]] [--keep-going] [--cache DIR | --no-cache] --out DIR``

builds every game of every recording of the dataset
(:func:`~hiergame_planner.scene.builder.build_games`), solves each with the behaviour models
(all 30 by default), tabulates the errors, fits lambda per model on the pooled rows, scores the
held-out splits, computes the confusion matrices with the rule-based and
best-response-to-previous-step baselines and RQ3, and writes the report files of
:mod:`hiergame_planner.report` into ``DIR`` (with several recordings a "Recordings" section
gives each one's counts).  The games are built and solved as (recording, chunk) tasks
(:mod:`hiergame_planner.batch`): serially, in ``--workers`` processes or on Ray, each result
cached for resuming; the driver's per-model fits and held-out splits run on the same workers
or Ray (:func:`~hiergame_planner.batch.executors.fit_mapper`); the same input and seed give
byte-identical outputs for every executor.
Progress goes to stderr (a bar on a terminal).  Exit status 2 with a message on bad input; an
unreadable recording stops the run before anything is computed, or with ``--keep-going`` is
named and left out.
"""
from __future__ import annotations

import dataclasses
import sys
import time

from ..config import Config
from ..estimation.config import EstimationConfig
from ..models import MODELS, get
from .dataset_input import add_lenient_option, open_recordings, reader_config
from .outputs import add_force, check_output, study_inputs


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate", help="estimate and evaluate the behaviour models on a dataset (report)")
    parser.add_argument("--dataset", required=True,
                        help="default, default:K (seeds 0..K-1), default#S, interaction:DIR "
                             "(every recording in it) or interaction:DIR#REC")
    parser.add_argument("--out", required=True,
                        help="output directory (created; an existing non-empty one only with "
                             "--force; never one holding the dataset's files)")
    add_force(parser)
    parser.add_argument("--models", nargs="+", metavar="NAME",
                        help="behaviour model names (default: all 30)")
    parser.add_argument("--splits", type=int, default=EstimationConfig.splits,
                        help="random train/test splits (default 30)")
    parser.add_argument("--seed", type=int, default=EstimationConfig.seed,
                        help="seed of the splits and zero replacements (default 0)")
    parser.add_argument("--start", type=float, help="first planning time [s]")
    parser.add_argument("--end", type=float, help="last planning time [s]")
    add_lenient_option(parser)
    parser.add_argument("--config", help="YAML file of the core configuration")
    parser.add_argument("--zero-policy", default=EstimationConfig.zero_policy,
                        choices=("replace_uniform", "epsilon", "drop"),
                        help="treatment of zero errors (default replace_uniform)")
    parser.add_argument("--all-agents", action="store_true",
                        help="estimate from every observed agent, not only the subjects")
    parser.add_argument("--ql1-method", default=EstimationConfig.ql1_method,
                        choices=("paper", "em"), help="Ql1 alpha estimation (default paper)")
    parser.add_argument("--confusion-by", default="kind", choices=("kind", "manoeuvre"),
                        help="confusion-matrix labels (default kind)")
    add_batch_options(parser)
    parser.set_defaults(func=run)


def add_batch_options(parser) -> None:
    """``--workers``, ``--ray``, ``--keep-going``, ``--cache``/``--no-cache`` (issue 12)."""
    parser.add_argument("--workers", type=int, default=1,
                        help="worker processes on this machine for the tasks and the "
                             "per-model fits (default 1); outputs are byte-identical for "
                             "every value")
    parser.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                        help="run the tasks and fits on Ray: a local Ray with --workers "
                             "CPUs, or join the running cluster at ADDRESS (HOST:PORT of its "
                             "head, auto, ray://HOST:10001)")
    parser.add_argument("--keep-going", action="store_true",
                        help="leave out (and name) recordings that cannot be read or processed "
                             "instead of stopping")
    parser.add_argument("--cache", metavar="DIR",
                        help="resume cache of task results (default $HIERGAME_CACHE/tasks)")
    parser.add_argument("--no-cache", action="store_true",
                        help="neither read nor write the resume cache")


def run(args) -> int:
    """Run the whole pipeline; 0 on success, 2 with a message on bad input."""
    from hiergame_data.catalog import recording_names  # lazy: start-up
    from ..batch.cache import TaskCache, default_root  # lazy: start-up
    from ..batch.driver import recordings_section, run_study  # lazy: start-up
    from ..batch.executors import fit_mapper, ray_session  # lazy: start-up
    from ..batch.progress import Progress  # lazy: start-up
    from ..batch.tasks import install_context, make_tasks  # lazy: start-up
    from ..estimation.results import evaluate_table  # lazy: start-up
    from ..report import write_report  # lazy: start-up

    try:
        if args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
        names = recording_names(args.dataset)
        check_output(args.out, "dir", study_inputs(names), args.force)
        models = tuple(get(n) for n in args.models) if args.models else MODELS
        core = Config.from_yaml(args.config) if args.config else Config()
        core = dataclasses.replace(core, reader=reader_config(args.lenient, core.reader))
        cfg = dataclasses.replace(core.estimation, splits=args.splits, seed=args.seed,
                                  zero_policy=args.zero_policy,
                                  subjects_only=not args.all_agents, ql1_method=args.ql1_method)
        light = len(names) > 1  # keep RecordingInfo only: the tasks read the recordings
        recordings, names, skipped = open_recordings(
            names, core.reader, "hiergame evaluate", args.keep_going, args.start, args.end,
            light)
        study = make_tasks(recordings, names, [m.name for m in models], cfg, core,
                           args.start, args.end)
        if args.workers == 1 and args.ray is None and not light:
            install_context(names[0], core, recordings[0])  # serial: reuse what is open
        cache = TaskCache(None if args.no_cache else (args.cache or default_root()))
        progress = Progress("evaluate", len(study.tasks), len(models),
                            interval_s=core.batch.progress_interval_s)
        use_ray = args.ray is not None
        with ray_session(use_ray, args.ray or None, args.workers):
            done = run_study(study, cache, progress, args.workers, use_ray, args.ray or None,
                             args.keep_going)
            progress.done(f"{done.games} games built, {done.solved} solved in "
                          f"{len(study.tasks)} tasks ({done.computed} computed, {done.cached} "
                          f"from cache; {done.seconds_tasks:.1f} s of task time, "
                          f"{done.seconds_setup:.1f} s of it opening recordings)")
            started = time.perf_counter()
            with fit_mapper(args.workers, use_ray) as mapper:
                result = evaluate_table(done.table, cfg, args.confusion_by, progress.stage,
                                        mapper)
        window = ("window " + f"{args.start if args.start is not None else 'start'}"
                  f"..{args.end if args.end is not None else 'end'} s"
                  if args.start is not None or args.end is not None else "")
        source = "; ".join(r.source for r in recordings)
        sections = _truth_lines(recordings, done.table, core) + recordings_section(done,
                                                                                   skipped)
        files = write_report(result, args.out, {"dataset": source, "window": window,
                                                "sections": sections})
    except KeyError as exc:  # unknown model name
        print(f"hiergame evaluate: error: {exc.args[0]}", file=sys.stderr)
        return 2
    except (ValueError, OSError) as exc:  # DatasetError, MapError, EstimationError, ...
        print(f"hiergame evaluate: error: {exc}", file=sys.stderr)
        return 2
    progress.done(f"estimation and report {time.perf_counter() - started:.1f} s; "
                  f"{len(files)} files in {args.out}")
    return 0


def _truth_lines(recordings, table, core: Config) -> list[str]:
    """The "Labels vs simulator ground truth" section (none for recorded data); with several
    recordings one per recording, each over that recording's games."""
    from hiergame_data.ground_truth import ground_truth_of  # lazy: start-up
    from ..ground_truth import agreement_summary, truth_window  # lazy: start-up
    from ..scene.builder import dataset_tag  # lazy: start-up
    from ..truth_report import subjects_from_table, truth_section  # lazy: start-up

    lines = []
    for recording in recordings:
        truth = ground_truth_of(recording)
        if truth is None:
            continue
        own = table
        if len(recordings) > 1:
            base = table.baselines
            own = dataclasses.replace(table, baselines=base[base["game_id"].str.startswith(
                dataset_tag(recording) + "/")])
        summary = agreement_summary(truth, subjects_from_table(own), *truth_window(core))
        section = truth_section(summary, core)
        if section and len(recordings) > 1:
            section = section[:2] + ["", f"Recording {recording.source}."] + section[2:]
        lines += section
    return lines
