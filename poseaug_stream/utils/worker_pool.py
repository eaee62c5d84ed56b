"""Pools of spawned worker processes that stop when asked and never outlive their parent.

Workers are spawned (not forked: the parent may have run torch, whose thread pools do not
survive a fork) and set up with :func:`~poseaug_stream.utils.signals.init_worker`: they ignore
the terminal's Ctrl-C, stop their job on SIGTERM and exit when the parent is gone. Jobs go in
through :func:`submit` (the job runs inside :func:`~poseaug_stream.utils.signals.job`);
:func:`stop_pool` is what the parent does on a stop: cancel what no worker has started, SIGTERM
the workers, give the running jobs ``grace_s`` to return, then kill whatever is left.
:func:`run_unordered` is the whole loop: jobs in, each result handed back as it finishes, and
a stop (Ctrl-C, SIGTERM, a failing callback) turned into :func:`stop_pool`.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Callable, Iterable

from poseaug_stream.utils import signals

log = logging.getLogger(__name__)


def _init(parent_pid: int, initializer: Callable | None, initargs: tuple) -> None:
    signals.init_worker(parent_pid)
    if initializer is not None:
        initializer(*initargs)


def spawn_pool(workers: int, initializer: Callable | None = None, initargs: tuple = ()) -> ProcessPoolExecutor:
    """A ``ProcessPoolExecutor`` of ``workers`` spawned processes set up as described above
    (``initializer(*initargs)`` runs after that in each worker)."""
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=_init,
                               initargs=(os.getpid(), initializer, initargs))


def _in_job(fn: Callable, args: tuple) -> Any:
    with signals.job():
        return fn(*args)


def submit(pool: ProcessPoolExecutor, fn: Callable, *args: Any) -> Future:
    """``pool.submit(fn, *args)`` as a stoppable job. The pool starts its processes here: stop
    signals are held back meanwhile, so that none reaches a worker before it is set up."""
    with signals.blocked():
        return pool.submit(_in_job, fn, args)


def _processes(pool: ProcessPoolExecutor) -> list:
    # The public API offers no way to signal the workers; ``_processes`` ({pid: Process}) is
    # where every CPython since 3.2 keeps them.
    return list((getattr(pool, "_processes", None) or {}).values())


def stop_pool(pool: ProcessPoolExecutor, futures: Iterable[Future], grace_s: float) -> tuple[set, set]:
    """Stop ``pool`` (see the module docstring) -> (futures that finished, futures that did not)."""
    futures = list(futures)
    procs = _processes(pool)
    end = time.monotonic() + grace_s
    for fut in futures:
        fut.cancel()  # only those not handed to a worker yet
    for proc in procs:
        if proc.is_alive():
            try:
                os.kill(proc.pid, signal.SIGTERM)
            except OSError:
                pass
    done, not_done = wait(futures, timeout=grace_s)
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.join(max(0.5, end - time.monotonic()))
        if proc.is_alive():
            log.warning("worker %d did not stop within %.0f s: killed", proc.pid, grace_s)
            proc.kill()
            proc.join(5.0)
    return done, not_done


def run_unordered(workers: int, fn: Callable, jobs: Iterable[tuple],
                  on_result: Callable[[int, Any, BaseException | None], None], grace_s: float, initializer: Callable | None = None, initargs: tuple = ()) -> None:
    """``fn(*job)`` for every job in a pool of ``workers`` spawned processes; ``on_result(i, result,
    exc)`` in the parent as job ``i`` finishes (``exc`` None or the job's exception, ``result`` None
    then). A worker stopped by SIGTERM, Ctrl-C or an exception of ``on_result`` stops the pool
    (nothing more starts; running jobs get ``grace_s``) and is re-raised."""
    pool = spawn_pool(workers, initializer, initargs)
    pending: set = set()
    try:
        futures = {submit(pool, fn, *job): i for i, job in enumerate(jobs)}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                exc = f.exception()
                if isinstance(exc, KeyboardInterrupt):  # a worker was stopped (SIGTERM to it)
                    raise exc
                on_result(futures[f], None if exc else f.result(), exc)
    except BaseException:
        # the outputs of a job are written whole or not at all, so stopping mid-job loses nothing
        with signals.deferred():
            stop_pool(pool, pending, grace_s)
        raise
    pool.shutdown(wait=True)
