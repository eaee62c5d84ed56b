"""Stopping a long command on Ctrl-C (SIGINT) or SIGTERM: the same way for both, cleanly once,
at once twice.

The first signal raises :class:`StopRequested` (a ``KeyboardInterrupt``) in the main thread:
right away, or at the end of a :func:`deferred` block (bookkeeping that must not be cut in
half, e.g. the end-of-epoch checkpoint). Code that holds worker processes catches it, stops
them (:mod:`.worker_pool`), records what finished and re-raises; the command exits with
``128 + signal`` (130 for SIGINT, 143 for SIGTERM) and a one-line message. A second signal
does not wait for any of that: every child process is killed and the process exits at once.

Worker processes use :func:`init_worker` instead: they ignore the terminal's Ctrl-C (the parent
gets it too and decides), raise :class:`StopRequested` on SIGTERM only while a job runs
(:func:`job`; a job handed over after the signal is refused at once), and watch their parent:
when it is gone (even killed with SIGKILL) they stop as on SIGTERM and exit shortly after.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import signal
import sys
import threading
import time
from typing import Callable, Iterator

log = logging.getLogger(__name__)

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
PARENT_POLL_S = 0.5  # how often a worker checks that its parent is alive
ORPHAN_GRACE_S = 10.0  # a worker whose parent died exits after this even if its job did not stop


class StopRequested(KeyboardInterrupt):
    """SIGINT or SIGTERM asked this process to stop; ``exit_code`` is ``128 + signum``."""

    def __init__(self, signum: int = signal.SIGINT):
        self.signum = int(signum)
        super().__init__(f"stopped by {signal.Signals(self.signum).name}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    def __reduce__(self):  # crosses process boundaries (a worker's job result)
        return (StopRequested, (self.signum,))


def exit_code(exc: BaseException) -> int:
    """The exit code for an interruption: ``128 + signum`` (130 for a plain KeyboardInterrupt)."""
    return exc.exit_code if isinstance(exc, StopRequested) else 128 + signal.SIGINT


class _State:
    """This process's stop handling (signal handlers run in the main thread, one at a time)."""

    signum: int | None = None  # the first stop signal received
    raise_now = True  # False in an idle worker: the signal is only recorded
    in_job = False  # a worker is running a job()
    deferred = 0  # depth of deferred() blocks
    installed = 0  # depth of handle_signals() blocks (or 1 for good with init_worker)
    second_exits = True  # a second signal kills the children and exits (not in workers)


_S = _State()


def stop_requested() -> int | None:
    """The stop signal received so far, if any."""
    return _S.signum


def check_stop() -> None:
    """Raise :class:`StopRequested` if a stop signal was received (for loops that poll)."""
    if _S.signum is not None:
        raise StopRequested(_S.signum)


def kill_children() -> None:
    """SIGKILL every child process started through multiprocessing (pool workers included)."""
    import multiprocessing

    for child in multiprocessing.active_children():
        with contextlib.suppress(OSError):
            child.kill()


def _handler(signum: int, _frame) -> None:
    if _S.signum is not None:
        if not _S.second_exits:
            return
        sys.stderr.write(f"poseaug: {signal.Signals(signum).name} again: stopping at once; "
                         "run the same command again to resume\n")
        sys.stderr.flush()
        kill_children()
        os._exit(128 + signum)
    _S.signum = signum
    if _S.second_exits:
        sys.stderr.write(f"poseaug: {signal.Signals(signum).name}: stopping (again to stop at once)\n")
        sys.stderr.flush()
    if _S.raise_now and _S.deferred == 0:
        raise StopRequested(signum)


@contextlib.contextmanager
def handle_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`StopRequested` inside this block (a second one exits at
    once); the previous handlers come back afterwards. A no-op outside the main thread and when
    an enclosing block (or :func:`init_worker`) already handles them."""
    if _S.installed or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    _S.signum, _S.installed = None, 1
    for s in STOP_SIGNALS:
        signal.signal(s, _handler)
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, signal.SIG_DFL if h is None else h)  # None: a handler set outside Python
        _S.signum, _S.installed = None, 0


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """A stop signal arriving inside this block is raised when the block ends (a second signal
    still exits at once)."""
    _S.deferred += 1
    try:
        yield
    finally:
        _S.deferred -= 1
    if _S.deferred == 0 and _S.raise_now and _S.signum is not None:
        raise StopRequested(_S.signum)


@contextlib.contextmanager
def shielded() -> Iterator[None]:
    """A stop signal arriving inside this block is only recorded: work that is as good as done
    finishes and returns (the next :func:`job`, :func:`deferred` or :func:`check_stop` raises)."""
    _S.deferred += 1
    try:
        yield
    finally:
        _S.deferred -= 1


@contextlib.contextmanager
def blocked() -> Iterator[None]:
    """SIGINT and SIGTERM held back in this thread (delivered when the block ends): processes
    started inside inherit the mask, so a Ctrl-C cannot hit them before :func:`init_worker`."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def init_worker(parent_pid: int) -> None:
    """Signal handling of a pool worker process (see the module docstring)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _S.raise_now, _S.second_exits, _S.installed = False, False, 1
    signal.signal(signal.SIGTERM, _handler)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)  # see blocked()
    threading.Thread(target=_watch_parent, args=(parent_pid,), name="parent-watch", daemon=True).start()


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_POLL_S)
    log.warning("parent process %d is gone: stopping", parent_pid)
    os.kill(os.getpid(), signal.SIGTERM)  # the job stops as on SIGTERM (handler in the main thread)
    end = time.monotonic() + ORPHAN_GRACE_S
    while _S.in_job and time.monotonic() < end:
        time.sleep(0.05)
    os._exit(128 + signal.SIGTERM)  # nobody is left to hand out work or take results


@contextlib.contextmanager
def job() -> Iterator[None]:
    """A worker's unit of work: refused at once after a stop signal; SIGTERM raises inside."""
    check_stop()
    previous = _S.raise_now
    _S.raise_now, _S.in_job = True, True
    try:
        yield
    finally:
        _S.raise_now, _S.in_job = previous, False


def stoppable(hint: str) -> Callable[[Callable[..., int]], Callable[..., int]]:
    """Decorator of a command handler: runs it in :func:`handle_signals`; a stop ends it with one
    line on stderr (``poseaug: stopped by SIGTERM; <hint>``) and exit code ``128 + signal``."""

    def wrap(func: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(func)
        def run(*args, **kwargs) -> int:
            with handle_signals():
                try:
                    return func(*args, **kwargs)
                except StopRequested as exc:
                    sys.stderr.write(f"poseaug: {exc}; {hint}\n")
                    return exc.exit_code

        return run

    return wrap
