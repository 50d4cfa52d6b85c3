"""Independent blocks of numpy work on every core: numpy's loops (and BLAS) let go of the GIL.

Each block's result is kept by its index and the caller combines them in
block order, so the result is the same, to the last bit, whatever the
number of threads (the blocks are taken as threads become free).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import TypeVar

__all__ = ["Background", "map_blocks", "worker_count"]

T = TypeVar("T")


def worker_count() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def map_blocks(fn: Callable[[int], T], count: int, workers: int | None = None) -> list[T]:
    """``[fn(0), ..., fn(count - 1)]``, computed by up to ``workers`` threads (default: one a
    core; one thread, the caller's, for a single block).

    An exception is raised as the sequential loop would raise it: that of the
    first block that raises (every block before it is run; blocks after it may not be).
    """
    workers = min(worker_count() if workers is None else workers, count)
    if workers <= 1:
        return [fn(b) for b in range(count)]
    results: list = [None] * count
    errors: dict[int, BaseException] = {}
    blocks = iter(range(count))  # shared, handed out in order: each next() is atomic under the GIL

    def work() -> None:
        for b in blocks:
            if errors and b > min(errors):
                return
            try:
                results[b] = fn(b)
            except BaseException as e:  # raised in the caller, if no earlier block raises
                errors[b] = e

    threads = [threading.Thread(target=work, daemon=True) for _ in range(workers - 1)]
    for t in threads:
        t.start()
    work()
    for t in threads:
        t.join()
    if errors:
        raise errors[min(errors)]
    return results


class Background:
    """``fn(*args)`` run in a thread, its result (or exception) kept for ``result()``.

    pyarrow's CSV reader and numpy's loops let go of the GIL, so the parse and
    the checks of a big file overlap.
    """

    def __init__(self, fn, *args) -> None:
        self._value, self._error = None, None
        self._thread = threading.Thread(target=self._run, args=(fn, args), daemon=True)
        self._thread.start()

    def _run(self, fn, args) -> None:
        try:
            self._value = fn(*args)
        except BaseException as e:  # kept for result(), raised there
            self._error = e

    def join(self) -> None:
        self._thread.join()

    def result(self):
        self.join()
        if self._error is not None:
            raise self._error
        return self._value
