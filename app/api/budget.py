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
from concurrent.futures import CancelledError as FutureCancelled
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from starlette.requests import Request

from .errors import ApiError
from .limits import PARSE_TIME_LIMIT_S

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


def _ready() -> int:
    """The parse process's first task: it has started and imported this module."""
    return os.getpid()


class ParsePool:
    """One spawned process that parses large request bodies and every uploaded map YAML.

    JSON decoding and validation hold the GIL for the whole body (about a second for a
    17 MiB map), which in a thread still stalls the event loop; in another process they
    stall only that process. Started on first use; ``shutdown`` ends it.

    Each task has a time limit (``seconds``, default ``time_limit_s``): past it the child
    is killed (parsing cannot be interrupted otherwise) and the answer is a 503 naming
    ``parse_time_limit_s``. When the child dies (killed, out of memory), the pool is
    replaced at once; until the new child has started, tasks are answered 503
    ``parse_unavailable`` with ``Retry-After``, and :attr:`status` is ``"restarting"``.

    Parameters
    ----------
    time_limit_s : float
        Seconds one task may take.
    """

    limit_name = "parse_time_limit_s"
    task = "reading the request body"
    purpose = "the parse process that reads large bodies and map uploads"
    unavailable_kind = "parse_unavailable"

    def __init__(self, time_limit_s: float = PARSE_TIME_LIMIT_S) -> None:
        self.time_limit_s = float(time_limit_s)
        self._pool: ProcessPoolExecutor | None = None
        self._started: Future | None = None  # the new child's first task, after a restart
        self._lock = threading.Lock()
        self._async_slot: tuple[Any, asyncio.Semaphore] | None = None
        self.restarts = 0

    @property
    def status(self) -> str:
        """``"ok"`` (running or not started yet) or ``"restarting"``."""
        started = self._started
        return "restarting" if started is not None and not started.done() else "ok"

    def _replace(self, broken: ProcessPoolExecutor | None) -> None:
        """A new pool in place of ``broken`` (unless another task has replaced it already)."""
        with self._lock:
            if broken is not None and self._pool is not broken:
                return
            self._pool = ProcessPoolExecutor(max_workers=1,
                                             mp_context=multiprocessing.get_context("spawn"))
            self._started = self._pool.submit(_ready)
            self.restarts += broken is not None
        if broken is not None:
            _kill(broken)
            broken.shutdown(wait=False, cancel_futures=True)

    def pid(self) -> int | None:
        """The child's process id, None before the first task."""
        pool = self._pool
        processes = getattr(pool, "_processes", None) or {}
        return next(iter(processes), None)

    START_S = 120.0  # the first start (spawn, imports) is waited for, outside the limit

    def _submit(self, fn: Callable[..., T], args: tuple) -> tuple[ProcessPoolExecutor, Future]:
        if self._pool is None:
            self._replace(None)
        with self._lock:
            pool, started = self._pool, self._started
        if started is not None and not started.done():
            if self.restarts:
                raise self._unavailable()
            try:  # the limit bounds the task, not the process's start
                started.result(timeout=self.START_S)
            except (BrokenProcessPool, FutureTimeout):
                self._replace(pool)
                raise self._unavailable() from None
        try:
            return pool, pool.submit(fn, *args)
        except (BrokenProcessPool, RuntimeError):  # died, or shut down by a restart
            self._replace(pool)
            raise self._unavailable() from None

    kill_on_timeout = True

    async def ready(self) -> None:
        """Start the child if needed and await its first start (a route's dependency: the
        spawn and imports, seconds on a busy machine, are not part of any time limit)."""
        if self._pool is None:
            self._replace(None)
        started = self._started
        if started is not None and not started.done() and not self.restarts:
            try:
                await asyncio.wait_for(asyncio.wrap_future(started), self.START_S)
            except (BrokenProcessPool, TimeoutError):
                pass  # the task's own submit answers the 503

    def _timed_out(self, pool: ProcessPoolExecutor, limit: float) -> ApiError:
        if self.kill_on_timeout:
            self._replace(pool)  # kills the busy child
        return ApiError(503, self.loc, f"{self.task} took longer than the limit of {limit:g} s "
                                       f"({self.limit_name})", "time_limit",
                        headers={"Retry-After": "5"})

    loc: list = ["body"]

    async def run(self, fn: Callable[..., T], *args: Any, seconds: float | None = None) -> T:
        """``fn(*args)`` in the child, awaited (the event loop stays free)."""
        limit = self.time_limit_s if seconds is None else float(seconds)
        await self.ready()
        loop = asyncio.get_running_loop()
        if self._async_slot is None or self._async_slot[0] is not loop:
            self._async_slot = (loop, asyncio.Semaphore(1))
        slot = self._async_slot[1]
        try:  # one task in the child at a time: the limit times the task, not its queue
            await asyncio.wait_for(slot.acquire(), limit)
        except TimeoutError:
            raise self._busy(limit) from None
        try:
            pool, future = self._submit(fn, args)
            try:
                return await asyncio.wait_for(asyncio.shield(asyncio.wrap_future(future)),
                                              limit)
            except asyncio.CancelledError:
                if not future.cancelled():
                    raise  # this request was cancelled (the client went away)
                self._replace(pool)  # a restart cancelled the task
                raise self._unavailable() from None
            except BrokenProcessPool:  # the child died during this task or before it
                self._replace(pool)
                raise self._unavailable() from None
            except TimeoutError:
                raise self._timed_out(pool, limit) from None
        finally:
            slot.release()

    def call(self, fn: Callable[..., T], *args: Any, seconds: float | None = None) -> T:
        """``fn(*args)`` in the child, waited for in this thread."""
        limit = self.time_limit_s if seconds is None else float(seconds)
        pool, future = self._submit(fn, args)
        try:
            return future.result(timeout=limit)
        except (BrokenProcessPool, FutureCancelled):  # died, or cancelled by a restart
            self._replace(pool)
            raise self._unavailable() from None
        except FutureTimeout:
            raise self._timed_out(pool, limit) from None

    def _busy(self, limit: float) -> ApiError:
        return ApiError(503, self.loc, f"{self.purpose} was busy with other requests for the "
                                       f"whole limit of {limit:g} s ({self.limit_name})",
                        "time_limit", headers={"Retry-After": "5"})

    def _unavailable(self) -> ApiError:
        return ApiError(503, [], f"{self.purpose} is restarting; retry in a moment",
                        self.unavailable_kind, headers={"Retry-After": "2"})

    def shutdown(self) -> None:
        with self._lock:
            pool, self._pool, self._started = self._pool, None, None
        if pool is not None:
            _kill(pool)  # a task past its limit would hold shutdown(wait=True)
            pool.shutdown(wait=True, cancel_futures=True)  # else the child can outlive us


def _kill(pool: ProcessPoolExecutor) -> None:
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            process.kill()
        except (OSError, ValueError):  # already gone
            pass


class PathPool(ParsePool):
    """The process that plans global paths (A*, shortcutting) for /plan, /step without a
    path and the sessions' re-plans and new goals.

    A path search on a large map holds the GIL for seconds (scipy's Dijkstra, the
    shortcut's numpy loops); in a thread of the server it stalls every other client's
    planning cycle, so it runs here. The child keeps the maps it has been sent, with their
    clearance tables, by content id (:mod:`app.api.paths`). Past ``time_limit_s``
    (``plan_time_limit_s``) the answer is a 503 while the search finishes in the child
    (its tables stay there: the first search on a 2000 x 2000 map builds them for
    seconds); the tasks after it wait in its queue within their own limit.
    """

    kill_on_timeout = False

    limit_name = "plan_time_limit_s"
    task = "the path search"
    purpose = "the path-planning process"
    unavailable_kind = "planner_unavailable"
    loc: list = []

    def __init__(self, time_limit_s: float = 5.0) -> None:
        super().__init__(time_limit_s)


async def path_process_ready(request: Request) -> None:
    """A route dependency: the app's path process has started (:meth:`ParsePool.ready`)."""
    paths = request.app.state.paths
    if paths is not None:
        await paths.ready()
