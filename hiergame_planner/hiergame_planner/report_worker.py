"""Report figures rendered in another process while the caller goes on (issue 11).

The recorder's close spends about 3 s rendering the report's PNGs (EP0), on one core, after
the run.  A :class:`FigureWorker` is a ``python -m hiergame_planner.report_worker`` process
started with the recorder, so that its imports (matplotlib, pandas, the estimation results)
are done while the pipeline runs; at the close it renders :data:`WORKER_FIGURES` while the
recorder sorts the bag and renders the rest (:func:`~.report.write_report` with the job).
The figures are those ``write_report`` renders in-process, byte for byte: the same functions
(:data:`~.report.FIGURES`), Agg, no date or software stamp.

It is a plain subprocess, not a ``multiprocessing`` one: a spawned ``multiprocessing`` child
imports the parent's ``__main__`` again, which in an unguarded script runs the pipeline twice.
The job goes over a pickle file (its path on stdin), the answer is one JSON line on stdout.
"""
from __future__ import annotations

import importlib
import json
import os
import pickle
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from . import report

#: The figures a worker renders (about 2 of the 3 s on EP0); the caller renders the others.
WORKER_FIGURES = ("errors_box.png", "heldout_box.png", "confusion.png")
#: Seconds to wait for a worker's figures before rendering them in-process.
WORKER_TIMEOUT = 300.0


class FigureWorker:
    """One worker process, for one report (module docstring)."""

    def __init__(self):
        try:
            self._proc = subprocess.Popen([sys.executable, "-m", __name__],
                                          stdin=subprocess.PIPE, stdout=subprocess.PIPE)
            self._error = None
        except OSError as exc:  # no worker: every figure is rendered by the caller
            self._proc, self._error = None, f"{type(exc).__name__}: {exc}"

    def start(self, result, out_dir: str | Path,
              names: tuple[str, ...] = WORKER_FIGURES) -> "FigureJob":
        """Begin rendering the figures ``names`` of ``result`` into ``out_dir`` (created)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        if self._proc is None:
            return FigureJob(tuple(names), None, None, self._error)
        fd, job_file = tempfile.mkstemp(prefix="hiergame-figures-", suffix=".pkl")
        try:
            with os.fdopen(fd, "wb") as f:
                pickle.dump((result, str(out), tuple(names)), f, pickle.HIGHEST_PROTOCOL)
            self._proc.stdin.write(job_file.encode() + b"\n")
            self._proc.stdin.flush()
        except Exception as exc:  # noqa: BLE001 -- a dead worker: the caller renders them
            Path(job_file).unlink(missing_ok=True)
            return FigureJob(tuple(names), None, Path(job_file), f"{type(exc).__name__}: {exc}")
        return FigureJob(tuple(names), self._proc, Path(job_file))

    def close(self) -> None:
        """Stop the process if it still runs (a figure still rendering is abandoned)."""
        if self._proc is None:
            return
        if self._proc.poll() is None:
            self._proc.kill()
        self._proc.wait()
        for stream in (self._proc.stdin, self._proc.stdout):
            if not stream.closed:
                stream.close()


class FigureJob:
    """Figures a :class:`FigureWorker` is rendering; ``wait`` for them (``job_file``, the
    pickled job, is removed then)."""

    def __init__(self, names: tuple[str, ...], proc, job_file: Path | None,
                 error: str | None = None):
        self.names, self._proc, self.job_file, self.error = names, proc, job_file, error

    def wait(self, timeout: float = WORKER_TIMEOUT) -> bool:
        """Whether the worker rendered the figures (if not, ``error`` says why)."""
        if self._proc is None:
            return False
        try:
            answer, _ = self._proc.communicate(timeout=timeout)
            reply = json.loads(answer or b"{}")
            if not reply.get("done"):
                raise RuntimeError(reply.get("error") or
                                   f"worker exited with code {self._proc.returncode}")
            return True
        except Exception as exc:  # noqa: BLE001 -- the caller renders the figures itself
            self._proc.kill()
            self.error = f"{type(exc).__name__}: {exc}"
            return False
        finally:
            self.job_file.unlink(missing_ok=True)  # (a job with a process has its file)


def main() -> int:
    """The worker: warm up, read one job file's path from stdin, render, answer on stdout.
    Ctrl-C reaches the whole process group: the owner decides when the worker goes (it
    exits when the owner closes its stdin or dies), so SIGINT is ignored here."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for name in ("matplotlib.figure", "matplotlib.backends.backend_agg"):  # warm-up
        importlib.import_module(name)

    line = sys.stdin.buffer.readline().strip()
    if not line:  # the owner closed without a job
        return 0
    try:
        with open(line, "rb") as f:
            result, out, names = pickle.load(f)
        for name in names:
            report.FIGURES[name](result, Path(out) / name)
        reply = {"done": True}
    except Exception as exc:  # noqa: BLE001 -- reported to the owner, which renders them
        reply = {"error": f"{type(exc).__name__}: {exc}"}
    sys.stdout.write(json.dumps(reply) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
