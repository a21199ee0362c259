"""Output paths that never clobber (issue 13, D7): one check for every command that writes.

Every command with an output (``games --out``, ``evaluate --out``, ``run --out``,
``generate-scenario --out``, ``plot-scenario --out``, ``plot-game --out``, ``mcap recover``)
calls :func:`check_output` before doing any work.  It refuses, with an :class:`OutputError`
naming the path and a reason code:

* ``output-is-input``: the output is (or, for a directory, holds or is) an input file of the
  dataset (tracks, pedestrian tracks, signals, map, ground truth) or the bag being read;
* ``not-empty``: a directory output exists and is not empty (``--force`` allows it);
* ``exists``: a file output exists (``--force`` allows it), or a bag directory exists (a bag
  is never overwritten, :class:`hiergame_msgs_py.mcap_io.BagWriter`);
* ``not-a-directory`` / ``is-a-directory``: the path has the wrong kind.

The commands print ``hiergame CMD: error: PATH: [reason] detail`` and exit with status 2.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

#: Output kinds: a plain file, a directory of files, a new rosbag2 bag directory.
KINDS = ("file", "dir", "bag")


class OutputError(ValueError):
    """An output path that would destroy data or mix runs; ``reason`` is a short code."""

    def __init__(self, path: Path | str, reason: str, detail: str):
        self.path, self.reason, self.detail = Path(path), reason, detail
        super().__init__(f"{path}: [{reason}] {detail}")


def add_force(parser) -> None:
    """The ``--force`` option of commands whose output may exist already."""
    parser.add_argument("--force", action="store_true",
                        help="write into an existing output (a non-empty directory or an "
                             "existing file); never over an input file")


def dataset_inputs(name: str) -> tuple[Path, ...]:
    """The input files of the dataset ``name`` (tracks, pedestrians, signals, map, truth).

    Located as :func:`hiergame_data.catalog.open_dataset` locates them, without reading them; a
    name that does not resolve raises the same ``DatasetError`` opening it would.
    """
    from hiergame_data.errors import DatasetNameError  # lazy: start-up
    from hiergame_data.catalog import split_recording  # lazy: start-up
    from hiergame_data.interaction import locate_recording  # lazy: start-up

    text = str(name).strip()
    if text == "default" or text.startswith(("default#", "default:")):
        return _default_inputs()
    if not text.startswith("interaction:"):
        raise DatasetNameError(f"unknown dataset name {name!r}", reason="unknown-dataset")
    directory, recording = split_recording(text[len("interaction:"):])
    files = locate_recording(Path(directory).expanduser(), recording)
    found = [files.vehicle_csv, files.pedestrian_csv, files.signals_csv, files.map_path]
    found += sorted(files.map_path.parent.glob("ground_truth_*.csv"))
    found += sorted(files.directory.glob("ground_truth_*.csv"))
    return tuple(dict.fromkeys(p for p in found if p is not None))


def study_inputs(names: Iterable[str]) -> list[Path]:
    """The input files of every single-recording dataset name in ``names`` (one study of many
    recordings; the generated scenarios' cache listed once)."""
    seen, files = set(), []
    for name in names:
        key = "default" if name.startswith("default") else name
        if key not in seen:
            seen.add(key)
            files += dataset_inputs(key)
    return files


def _default_inputs() -> tuple[Path, ...]:
    """Every file of the cached default scenarios (not generated here: that takes minutes)."""
    try:
        from hiergame_data.scenario.generate import cache_root  # lazy: start-up
    except ImportError:
        return ()
    root = Path(cache_root())
    return tuple(sorted(p for p in root.rglob("*") if p.is_file())) if root.is_dir() else ()


def check_output(path: Path | str, kind: str, inputs: Iterable[Path | str] = (),
                 force: bool = False) -> Path:
    """``path`` if writing it as a ``kind`` output destroys nothing, else :class:`OutputError`.

    ``inputs`` are the files the command reads; an output equal to one of them (for a
    directory: equal to, or an ancestor of, one of them) is refused even with ``force``.
    """
    if kind not in KINDS:
        raise ValueError(f"output kind must be one of {KINDS}, got {kind!r}")
    path = Path(path)
    target = _real(path)
    for source in inputs:
        real = _real(Path(source))
        if target == real or (kind != "file" and target in real.parents):
            what = "is" if target == real else "holds"
            raise OutputError(path, "output-is-input",
                              f"the output {what} the input {source}; choose another output")
    if not path.exists():
        return path
    if kind == "file":
        if path.is_dir():
            raise OutputError(path, "is-a-directory", "expected a file, found a directory")
        if not force:
            raise OutputError(path, "exists", "the file exists; pass --force to replace it")
        return path
    if not path.is_dir():
        raise OutputError(path, "not-a-directory", "expected a directory, found a file")
    if kind == "bag":
        raise OutputError(path, "exists", "the bag directory exists already; a bag is "
                                          "never overwritten, choose a new path")
    if not force and any(path.iterdir()):
        raise OutputError(path, "not-empty", "the directory is not empty; pass --force to "
                                             "write into it")
    return path


def _real(path: Path) -> Path:
    """``path`` made absolute with symbolic links resolved (it need not exist)."""
    return Path(os.path.realpath(path))
