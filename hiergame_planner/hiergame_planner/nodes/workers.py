"""Worker processes behind a node (issue 11: use the second core), results in order.

A node with parameter ``workers`` > 0 hands its heavy work (building a frame's games, solving
a game) to an :class:`OrderedPool` and goes on receiving; the pool gives the results back
strictly in submission order, on the node's executor thread (a guard condition wakes it), so
the node publishes exactly the messages, in exactly the order, it would have published inline
-- only later.  Tasks carry CDR bytes or plain picklable records, never rclpy objects, and
the results are CDR bytes too (:func:`.common.serialized`), which the node publishes as they are: a
generated message object is slow to pickle and unpickle, and the node would serialise it again
to publish it.  The workers are started with the ``forkserver`` method (never ``fork`` after
``rclpy.init``: DDS threads do not survive a fork), the server importing the initializer's
module first (:func:`..batch.executors.forkserver_context`), and never initialise rclpy
themselves.
"""
from __future__ import annotations

import concurrent.futures as cf
import copyreg
import types
from collections import deque
from typing import Any, Callable

from ..batch.executors import forkserver_context

__all__ = ["OrderedPool"]


def _read_only(items: dict) -> types.MappingProxyType:
    return types.MappingProxyType(items)


# read-only mappings (frames, signal states) travel to the workers as what they wrap
copyreg.pickle(types.MappingProxyType, lambda m: (_read_only, (dict(m),)))


class OrderedPool:
    """``workers`` processes, each set up by ``initializer(*initargs)``; ``submit`` a task,
    and ``on_result(future, tag)`` is called for each finished task in submission order."""

    def __init__(self, node, workers: int, initializer: Callable, initargs: tuple,
                 on_result: Callable[[cf.Future, Any], None]):
        self._executor = cf.ProcessPoolExecutor(
            int(workers), mp_context=forkserver_context(initializer.__module__),
            initializer=initializer, initargs=initargs)
        self._pending: deque = deque()
        self._on_result = on_result
        self._wake = node.create_guard_condition(self.drain)

    def submit(self, fn: Callable, *args, tag: Any = None) -> None:
        """Run ``fn(*args)`` in a worker; its result comes back in submission order."""
        future = self._executor.submit(fn, *args)
        self._pending.append((future, tag))
        future.add_done_callback(lambda _: self._wake.trigger())

    def done(self, value: Any = None, tag: Any = None) -> None:
        """A task already finished here (``value``), kept in order with the submitted ones."""
        future: cf.Future = cf.Future()
        future.set_result(value)
        self._pending.append((future, tag))
        self._wake.trigger()

    @property
    def pending(self) -> int:
        """Tasks whose results have not been handed back yet."""
        return len(self._pending)

    def drain(self) -> int:
        """Hand back every finished task at the head of the queue; how many."""
        n = 0
        while self._pending and self._pending[0][0].done():
            future, tag = self._pending.popleft()
            self._on_result(future, tag)
            n += 1
        return n

    def close(self) -> None:
        """Stop the workers (what is still queued is dropped)."""
        self._executor.shutdown(wait=True, cancel_futures=True)
