"""Independent blocks of numpy work on every core: numpy's loops (and BLAS) let go of the GIL.

Each block's result is kept by its index and the caller combines them in
block order, so the result is the same, to the last bit, whatever the
number of threads (the blocks are taken as threads become free).
"""

from __future__ import annotations

import os
import threading
from typing import Callable, TypeVar

__all__ = ["map_blocks", "worker_count"]

T = TypeVar("T")


def worker_count() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def map_blocks(fn: Callable[[int], T], count: int, workers: int | None = None) -> list[T]:
    """``[fn(0), ..., fn(count - 1)]``, computed by up to ``workers`` threads (default: one a
    core; one thread, the caller's, for a single block). The first exception raised is raised here."""
    workers = min(worker_count() if workers is None else workers, count)
    if workers <= 1:
        return [fn(b) for b in range(count)]
    results: list = [None] * count
    errors: list[BaseException] = []
    blocks = iter(range(count))  # shared: each next() is atomic under the GIL

    def work() -> None:
        try:
            for b in blocks:
                if errors:
                    return
                results[b] = fn(b)
        except BaseException as e:  # raised in the caller
            errors.append(e)

    threads = [threading.Thread(target=work, daemon=True) for _ in range(workers - 1)]
    for t in threads:
        t.start()
    work()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
    return results
