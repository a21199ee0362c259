"""Where tasks run: in this process, in worker processes, or on a Ray cluster (issue 12).

All three call the same :func:`~.tasks.run_task` and yield ``(task, result)`` as tasks finish
(any order; :func:`~.tasks.assemble` restores task order, so outputs never depend on the
executor).  Worker processes are started with ``forkserver`` (no fork of a process that may
hold threads; :func:`forkserver_context`), each opens the recordings and rebuilds the map
itself.  Ray: with no address a local Ray is started with ``workers`` CPUs and stopped
afterwards; with an address (``auto``, ``ray://HOST:10001``, ``HOST:6379``) the driver joins
that cluster, whose nodes need this package installed and the data at the same absolute paths.

The driver's fits (one job per behaviour model: the lambda GLMs, then all held-out splits of
the model) run through :func:`fit_mapper` on the same resources: ``workers`` processes, or Ray
tasks.  :func:`ray_session` keeps one Ray connection (local or the cluster) open for a whole
command, tasks and fits; :func:`run_ray` then neither starts nor stops it.
"""
from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager
from typing import Callable, Iterator, Sequence

from .tasks import Task, TaskFailure, TaskResult, run_task

#: Modules the fork server imports before it forks a worker (:func:`forkserver_context`).
_PRELOAD: set[str] = set()


def forkserver_context(module: str):
    """The ``forkserver`` multiprocessing context, its server asked to import ``module`` (and
    ``__main__``, its default) before it forks any worker -- if it has not started yet; once
    started it keeps what it has.  Each worker is then forked with the stack imported instead
    of importing it itself: about 2.5 s of CPU per worker process (the harness's builder and
    solver workers), paid once in the server."""
    _PRELOAD.add(module)
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["__main__", *sorted(_PRELOAD)])
    return context


def run_serial(tasks: Sequence[Task]) -> Iterator[tuple[Task, TaskResult | TaskFailure]]:
    """Run the tasks one after the other in this process."""
    for task in tasks:
        yield task, run_task(task)


def run_processes(tasks: Sequence[Task], workers: int
                  ) -> Iterator[tuple[Task, TaskResult | TaskFailure]]:
    """Run the tasks in ``workers`` forkserver processes, each with at most 2 queued, so
    finished results reach the driver (and the cache) promptly and memory stays bounded.

    Each process works through its own contiguous share of the tasks (:class:`_Shares`):
    a process opens a recording and matches its vehicles once for all the tasks it runs there
    (``tasks._context``), so handing the tasks out in turn would make every process open every
    recording and match its vehicles again (measured on ``default:10``, 2 processes: 71.8 s of
    set-up in 2050 s of task time).
    """
    context = forkserver_context(run_task.__module__)
    pools = [ProcessPoolExecutor(max_workers=1, mp_context=context) for _ in range(workers)]
    shares = _Shares(tasks, workers)
    try:
        running: dict = {}
        while True:
            for w, pool in enumerate(pools):
                while sum(1 for v in running.values() if v[0] == w) < 2:
                    task = shares.next(w)
                    if task is None:
                        break
                    running[pool.submit(run_task, task)] = (w, task)
            if not running:
                return
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in sorted(done, key=lambda f: running[f][1].index):
                yield running.pop(future)[1], future.result()
    finally:
        for pool in pools:
            pool.shutdown(cancel_futures=True)


class _Shares:
    """The tasks cut into one contiguous run per process; a process whose run is done takes
    tasks from the back of the longest other run (the end furthest from that run's owner)."""

    def __init__(self, tasks: Sequence[Task], workers: int):
        size = -(-len(tasks) // workers)
        self.runs = [list(tasks[k:k + size]) for k in range(0, size * workers, size)]

    def next(self, w: int) -> Task | None:
        """The next task for process ``w``, or None when every run is done."""
        if self.runs[w]:
            return self.runs[w].pop(0)
        victim = max(self.runs, key=len)
        return victim.pop() if victim else None


def run_ray(tasks: Sequence[Task], address: str | None, workers: int
            ) -> Iterator[tuple[Task, TaskResult | TaskFailure]]:
    """Run the tasks as Ray remote calls (module docstring); the local Ray is shut down after."""
    import ray  # lazy: start-up (ray takes about a second to import; only --ray needs it)

    started = _ray_init(address, workers)
    try:
        remote = ray.remote(num_cpus=1)(run_task)
        refs = {remote.remote(task): task for task in tasks}
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1)
            for ref in done:
                yield refs.pop(ref), ray.get(ref)
    finally:
        if started:
            ray.shutdown()


def _ray_init(address: str | None, workers: int) -> bool:
    """Connect to Ray unless connected: the cluster at ``address``, else a new local Ray with
    ``workers`` CPUs.  True when this call connected (the caller then shuts it down)."""
    import ray  # lazy: start-up (only --ray needs it)

    if ray.is_initialized():
        return False
    env = {"env_vars": {k: os.environ[k] for k in ("HIERGAME_CACHE",) if k in os.environ}}
    if address:
        ray.init(address=address, runtime_env=env, log_to_driver=False)
    else:
        ray.init(num_cpus=workers, include_dashboard=False, runtime_env=env,
                 log_to_driver=False)
    return True


@contextmanager
def ray_session(use_ray: bool, address: str | None, workers: int):
    """One Ray connection for the whole block (nothing without ``use_ray``), shut down after
    if this block made it."""
    started = use_ray and _ray_init(address, workers)
    try:
        yield
    finally:
        if started:
            import ray  # lazy: start-up (only --ray needs it)
            ray.shutdown()


@contextmanager
def fit_mapper(workers: int = 1, use_ray: bool = False):
    """The ``mapper`` of the driver's fits (:mod:`..estimation.evaluation`): Ray tasks (inside
    a :func:`ray_session`), ``workers`` forkserver processes started at the first call, or this
    process (None).  Results come back in job order whatever ran them."""
    if use_ray:
        yield _ray_map
        return
    if workers <= 1:
        yield None
        return
    pools: list[ProcessPoolExecutor] = []

    def process_map(fn: Callable, items: Sequence) -> Iterator:
        if not pools:
            pools.append(ProcessPoolExecutor(max_workers=workers,
                                             mp_context=forkserver_context(fn.__module__)))
        return pools[0].map(fn, items)

    try:
        yield process_map
    finally:
        for pool in pools:
            pool.shutdown()


def _ray_map(fn: Callable, items: Sequence) -> Iterator:
    """``fn`` over ``items`` as Ray remote calls, yielded in item order."""
    import ray  # lazy: start-up (only --ray needs it)

    remote = ray.remote(num_cpus=1)(fn)
    refs = [remote.remote(item) for item in items]
    for ref in refs:
        yield ray.get(ref)


def run_tasks(tasks: Sequence[Task], workers: int = 1, ray_address: str | None = None,
              use_ray: bool = False) -> Iterator[tuple[Task, TaskResult | TaskFailure]]:
    """Dispatch to the executor the options ask for (``use_ray``; else ``workers``)."""
    if not tasks:
        return iter(())
    if use_ray:
        return run_ray(tasks, ray_address, workers)
    if workers > 1 and len(tasks) > 1:
        return run_processes(tasks, workers)
    return run_serial(tasks)
