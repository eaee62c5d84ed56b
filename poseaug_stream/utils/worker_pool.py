"""Pools of spawned worker processes that stop when asked and never outlive their parent.

Workers are spawned (not forked: the parent may have run torch, whose thread pools do not
survive a fork) and set up with :func:`~poseaug_stream.utils.signals.init_worker`: they ignore
the terminal's Ctrl-C, stop their job on SIGTERM and exit when the parent is gone. Jobs go in
through :func:`submit` (the job runs inside :func:`~poseaug_stream.utils.signals.job`);
:func:`stop_pool` is what the parent does on a stop: cancel what no worker has started, SIGTERM
the workers, give the running jobs ``grace_s`` to return, then kill whatever is left.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import time
from concurrent.futures import Future, ProcessPoolExecutor, wait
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
