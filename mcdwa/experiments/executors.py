"""Where benchmark tasks run: this process, a local process pool, or Ray.

- ``local``: :class:`concurrent.futures.ProcessPoolExecutor` with ``workers``
  processes (``workers=1`` or a single task runs in this process, no pool);
- ``ray``: one Ray task per task (``ray`` is imported only then), on a local
  Ray instance or on an existing cluster given by ``address``.

Every executor calls ``function(task)`` once per task and hands each result to
``collect`` as it finishes (completion order, not task order).
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

EXECUTORS = ("local", "ray")


def run_on(executor: str, function: Callable[[Any], Any], tasks: Sequence[Any],
           collect: Callable[[Any], None], *, workers: int | None = None,
           address: str | None = None) -> None:
    """Run ``function`` on every task with the named executor.

    Parameters
    ----------
    executor : {"local", "ray"}
    function : callable(task) -> result
        Must be picklable (a module-level function) for a pool or Ray.
    tasks : sequence
    collect : callable(result)
        Called in this process with each result as it finishes.
    workers : int, optional
        Local processes (default ``os.cpu_count()``; 1 = in this process).
        With Ray and no address: the CPUs of the local Ray instance.
    address : str, optional
        Ray cluster address (``ray.init(address=...)``); None starts or reuses
        a local instance.

    Raises
    ------
    ValueError
        An unknown executor, ``workers`` < 1, or Ray not installed.
    """
    if executor not in EXECUTORS:
        raise ValueError(f"--executor must be 'local' or 'ray', got {executor!r}")
    if workers is not None and int(workers) < 1:
        raise ValueError(f"--workers must be >= 1, got {workers!r}")
    if executor == "ray":
        _run_ray(function, tasks, collect, workers, address)
    else:
        _run_local(function, tasks, collect, workers)


def _run_local(function: Callable[[Any], Any], tasks: Sequence[Any],
               collect: Callable[[Any], None], workers: int | None) -> None:
    processes = workers or os.cpu_count() or 1
    if processes == 1 or len(tasks) <= 1:
        for task in tasks:
            collect(function(task))
        return
    with ProcessPoolExecutor(max_workers=min(processes, len(tasks)),
                             initializer=_leave_ctrl_c_to_the_parent) as pool:
        try:
            for future in as_completed([pool.submit(function, t) for t in tasks]):
                collect(future.result())
        except BaseException:  # Ctrl-C or a failed task: drop the queued tasks, let the
            pool.shutdown(wait=False, cancel_futures=True)  # running ones finish
            raise


def _leave_ctrl_c_to_the_parent() -> None:
    """Pool workers ignore SIGINT: Ctrl-C reaches the whole process group, and the parent
    alone stops the run (no traceback from every worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_ray(function: Callable[[Any], Any], tasks: Sequence[Any],
             collect: Callable[[Any], None], workers: int | None, address: str | None) -> None:
    try:
        import ray
    except ImportError:
        raise ValueError("--executor ray needs Ray: pip install 'mcdwa[ray]'") from None
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"address": address} if address else {"num_cpus": workers}
        ray.init(include_dashboard=False, log_to_driver=False, logging_level="WARNING", **kwargs)
    remote = ray.remote(num_cpus=1)(function)
    pending = [remote.remote(task) for task in tasks]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            collect(ray.get(ref))
