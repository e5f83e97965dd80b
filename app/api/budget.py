"""A time budget per request: the work runs in a bounded pool, the answer is a 503 past it.

A request whose work (map tables, path search, smoothing, planning) outlasts its limit
gets ``503`` with ``Retry-After`` and the limit named; the work itself cannot be
interrupted inside numpy, so it finishes in the pool (its results, such as a map's
clearance tables, stay cached) while new requests wait for a free worker within their
own limit.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import threading
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout
from typing import Any, TypeVar

from .errors import ApiError

T = TypeVar("T")


class WorkPool:
    """Run request work with a time limit.

    Parameters
    ----------
    workers : int or None
        Threads; None means ``max(4, os.cpu_count())``.
    """

    def __init__(self, workers: int | None = None) -> None:
        self._workers = workers or max(4, os.cpu_count() or 1)
        self._pool: ThreadPoolExecutor | None = None
        self._lock = threading.Lock()

    def run(self, seconds: float, limit_name: str, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)``, or ApiError 503 naming ``limit_name`` after ``seconds``."""
        with self._lock:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(max_workers=self._workers,
                                                thread_name_prefix="mcdwa-work")
            future = self._pool.submit(fn, *args)
        try:
            return future.result(timeout=seconds)
        except FutureTimeout:
            raise ApiError(503, [], f"the request's work took longer than the limit of "
                                    f"{seconds:g} s ({limit_name}); a smaller or simpler map, "
                                    "or a path sent with the request, answers faster",
                           "time_limit", headers={"Retry-After": "5"}) from None

    def shutdown(self) -> None:
        """Stop the threads (queued work is cancelled); a later ``run`` starts new ones."""
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)


class ParsePool:
    """One spawned process that parses large request bodies.

    JSON decoding and validation hold the GIL for the whole body (about a second for a
    17 MiB map), which in a thread still stalls the event loop; in another process they
    stall only that process. Started on first use; ``shutdown`` ends it.
    """

    def __init__(self) -> None:
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()

    async def run(self, fn: Callable[..., T], *args: Any) -> T:
        with self._lock:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(max_workers=1,
                                                 mp_context=multiprocessing.get_context("spawn"))
            pool = self._pool
        return await asyncio.get_running_loop().run_in_executor(pool, fn, *args)

    def shutdown(self) -> None:
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)  # else the child can outlive us
