"""``hiergame run``: the whole ROS 2 pipeline in one process (the launch-free harness).

``hiergame run --dataset default|interaction:DIR [--start T] [--duration S | --end T]
[--models NAME ...] [--config FILE.yaml] [--domain-id N] [--foxglove [PORT]
[--foxglove-host HOST]] --out DIR``

runs the replay, game-builder, solver and recorder nodes over DDS in one process, stepping
sim time itself (:mod:`hiergame_planner.harness`), and leaves in ``DIR`` the rosbag2 MCAP
(``metadata.yaml`` + ``DIR_0.mcap``: every topic, the evaluations and the summary) and the
study's report (``DIR/report``).  Inspect the log with ``hiergame mcap info|summary DIR``.
``--foxglove [PORT]`` (default 8765, on 127.0.0.1 unless ``--foxglove-host``) serves every
recorded topic live on a Foxglove WebSocket server while the run lasts (the recorder's
``foxglove_port``); a port in use is an error (exit 2) before anything runs.

One recording per run (issue 12): the pipeline replays one recording on one sim clock into one
bag, and recordings of a dataset overlap in time (each starts at 0 s), so a dataset of several
recordings (``default:K``, ``interaction:DIR`` holding several ``vehicle_tracks_NNN.csv``) is
refused naming ``--dataset`` and the single-recording forms; a study over many recordings is
``hiergame evaluate`` (``--workers``/``--ray``), or one ``hiergame run`` per recording.
"""
from __future__ import annotations

import sys

from .dataset_input import add_lenient_option, check_window, open_recording, reader_config
from .outputs import check_output, dataset_inputs
from ..foxglove.config import DEFAULT_PORT

LAYOUT_NAME = "hiergame_planner/foxglove/hiergame.layout.json"


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "run", help="run the ROS 2 node pipeline in one process and record it to MCAP")
    parser.add_argument("--dataset", default="default",
                        help="one recording: default, default#S, interaction:DIR (of one "
                             "recording) or interaction:DIR#REC; a dataset of several "
                             "recordings is refused (one bag, one sim clock: run them one by "
                             "one, or use hiergame evaluate)")
    parser.add_argument("--out", required=True, help="output bag directory (must not exist)")
    parser.add_argument("--start", type=float, help="first data time replayed [s]")
    parser.add_argument("--end", type=float, help="last data time replayed [s]")
    parser.add_argument("--duration", type=float,
                        help="seconds of data to replay from --start (instead of --end)")
    parser.add_argument("--models", nargs="+", metavar="NAME",
                        help="behaviour model names (default: all 30)")
    parser.add_argument("--config", default="", help="YAML file of the core configuration")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID of the run's DDS traffic")
    parser.add_argument("--foxglove", type=int, nargs="?", const=DEFAULT_PORT, metavar="PORT",
                        help=f"serve every recorded topic live to Foxglove on a WebSocket "
                             f"(default port {DEFAULT_PORT}; layout: {LAYOUT_NAME})")
    parser.add_argument("--foxglove-host", metavar="HOST",
                        help="interface the Foxglove server binds (default 127.0.0.1)")
    add_lenient_option(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    """Run the pipeline; 0 on success, 2 with a message on bad input or a stalled run."""
    from ..harness import HarnessError, run_pipeline  # lazy: start-up

    end = args.end
    if args.duration is not None:
        if args.end is not None:
            print("hiergame run: error: give --end or --duration, not both", file=sys.stderr)
            return 2
        end = (args.start or 0.0) + args.duration
    try:
        _one_recording(args.dataset)
        live = _live_params(args)
        check_output(args.out, "bag", dataset_inputs(args.dataset))
        _check_input(args, end)
        result = run_pipeline(args.dataset, args.out, args.start, end, args.config,
                              tuple(args.models or ()), domain_id=args.domain_id,
                              params={**live, **({"reader.lenient": True} if args.lenient
                                                 else {})} or None)
    except (ValueError, OSError, KeyError, HarnessError) as exc:
        print(f"hiergame run: error: {exc}", file=sys.stderr)
        return 2
    # (the recorder has logged its summary: topics, evaluations, best lambdas)
    print(f"{result.data_seconds:.1f} s of data in {result.seconds:.1f} s "
          f"({result.real_time_factor:.1f}x real time): {result.frames} frames, "
          f"{result.games} games, {result.decisions} decision sets, "
          f"{result.evaluations} evaluations")
    print(f"MCAP: {result.bag}/  (hiergame mcap info {result.bag}; hiergame mcap summary "
          f"{result.bag})")
    if result.result is not None:
        print(f"report: {result.bag}/report/report.md")
    return 0


def _one_recording(dataset: str) -> None:
    """Refuse a dataset of several recordings (module docstring), naming them and the forms
    that select one."""
    from hiergame_data.catalog import recording_names  # lazy: start-up

    names = recording_names(dataset)
    if len(names) > 1:
        shown = ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")
        raise ValueError(f"--dataset {dataset} has {len(names)} recordings ({shown}); hiergame "
                         "run replays one recording into one bag on one sim clock: choose one "
                         "(interaction:DIR#REC, default#S) or run the study over all of them "
                         "with hiergame evaluate")


def _live_params(args) -> dict:
    """The recorder's ``foxglove_port``/``foxglove_host`` for ``--foxglove``; the port is
    checked free here, before anything runs (``PortInUseError`` names it)."""
    if args.foxglove is None:
        if args.foxglove_host is not None:
            raise ValueError("--foxglove-host needs --foxglove")
        return {}
    from ..config import Config  # lazy: start-up
    from ..foxglove.bridge import check_port_free  # lazy: start-up

    host = args.foxglove_host or (Config.from_yaml(args.config) if args.config
                                  else Config()).foxglove.host
    if not 0 < args.foxglove <= 65535:
        raise ValueError(f"--foxglove: port must be in 1..65535, got {args.foxglove}")
    check_port_free(host, args.foxglove)
    print(f"hiergame run: Foxglove live view on ws://{host}:{args.foxglove} "
          f"(layout: {LAYOUT_NAME})", file=sys.stderr)
    return {"foxglove_port": int(args.foxglove), "foxglove_host": host}


def _check_input(args, end: float | None) -> None:
    """Read the dataset once up front: the skip summary (``--lenient``) and the empty-window
    check, before any node starts (the replay node reads it again with the same config)."""
    from ..config import Config  # lazy: start-up

    base = Config.from_yaml(args.config).reader if args.config else None
    recording = open_recording(args.dataset, reader_config(args.lenient, base), "hiergame run")
    check_window(recording, args.start, end)
