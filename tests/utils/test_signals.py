"""Stop handling: the first SIGINT/SIGTERM raises (or waits for the end of a deferred block), the
second exits at once killing the children; pool workers ignore Ctrl-C and stop their job on SIGTERM."""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from poseaug_stream.utils import signals, worker_pool
from poseaug_stream.utils.signals import StopRequested


def test_stop_requested_carries_its_signal_across_processes():
    exc = pickle.loads(pickle.dumps(StopRequested(signal.SIGTERM)))
    assert isinstance(exc, KeyboardInterrupt) and exc.signum == signal.SIGTERM and exc.exit_code == 143
    assert str(exc) == "stopped by SIGTERM"
    assert signals.exit_code(KeyboardInterrupt()) == 130 and signals.exit_code(StopRequested()) == 130


def test_sigterm_raises_at_once_or_at_the_end_of_a_deferred_block():
    steps = []
    before = signal.getsignal(signal.SIGTERM)  # not always SIG_DFL: e.g. ray.init() installs its own
    with signals.handle_signals():
        with pytest.raises(StopRequested) as info:
            with signals.deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # the handler has run by now: it only recorded the signal
                steps.append("bookkeeping finished")
            steps.append("not reached")
        assert info.value.signum == signal.SIGTERM and steps == ["bookkeeping finished"]
        assert signals.stop_requested() == signal.SIGTERM
    # outside the block: the previous handler is back and the request is forgotten
    assert signal.getsignal(signal.SIGTERM) is before and signals.stop_requested() is None
    with signals.handle_signals():
        with pytest.raises(StopRequested) as info:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        assert info.value.exit_code == 130


def test_a_shielded_block_returns_and_the_next_check_raises():
    with signals.handle_signals():
        with signals.shielded():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
            finished = True
        assert finished
        with pytest.raises(StopRequested):
            signals.check_stop()


SECOND_SIGNAL = textwrap.dedent("""
    import multiprocessing, sys, time
    from poseaug_stream.utils import signals

    if __name__ == "__main__":
        child = multiprocessing.get_context("spawn").Process(target=time.sleep, args=(120,))
        child.start()
        with signals.handle_signals():
            print(child.pid, flush=True)  # only now: a signal before the handler is in would be Python's default
            try:
                time.sleep(120)
            except signals.StopRequested:
                print("cleaning up", flush=True)
                time.sleep(120)  # a slow clean-up: the second Ctrl-C must not wait for it
""")


def _alive(pid: int) -> bool:
    """Running (a killed process may stay a zombie until init reaps it)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(") ", 1)[1][0] != "Z"
    except FileNotFoundError:
        return False


def test_a_second_signal_exits_at_once_and_kills_the_children(tmp_path):
    script = tmp_path / "second.py"
    script.write_text(SECOND_SIGNAL)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        child = int(proc.stdout.readline())
        os.kill(proc.pid, signal.SIGINT)
        assert proc.stdout.readline().strip() == "cleaning up"
        t0 = time.monotonic()
        os.kill(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=10) == 130
        assert time.monotonic() - t0 < 3.0
        stderr = proc.stderr.read()
        assert "SIGINT again: stopping at once" in stderr and "Traceback" not in stderr
        time.sleep(0.2)
        assert not _alive(child)
    finally:
        proc.kill()


def _sleep_and_report(seconds: float) -> str:
    time.sleep(seconds)
    return "slept"


def test_pool_workers_ignore_ctrl_c_and_stop_on_sigterm():
    pool = worker_pool.spawn_pool(1)
    try:
        assert worker_pool.submit(pool, _sleep_and_report, 0.0).result(timeout=60) == "slept"
        running = worker_pool.submit(pool, _sleep_and_report, 60.0)
        queued = worker_pool.submit(pool, _sleep_and_report, 0.0)
        time.sleep(0.5)
        (proc,) = worker_pool._processes(pool)
        os.kill(proc.pid, signal.SIGINT)  # the terminal's Ctrl-C reaches the worker too: ignored
        time.sleep(0.3)
        assert proc.is_alive() and not running.done()
        t0 = time.monotonic()
        done, not_done = worker_pool.stop_pool(pool, [running, queued], grace_s=10.0)
        assert time.monotonic() - t0 < 5.0 and not not_done
        # Asked of the kernel, not of ``proc``: Popen.poll() answers "running" when waitpid raises
        # ECHILD (e.g. another waiter reaped the worker first), so
        # ``proc.is_alive()`` can stay True for a process that is gone (one clean-clone failure).
        deadline = time.monotonic() + 5.0
        while _alive(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert not _alive(proc.pid), f"worker {proc.pid} still running 5 s after stop_pool returned"
        with pytest.raises(StopRequested) as info:
            running.result()
        assert info.value.signum == signal.SIGTERM
        assert queued.cancelled() or isinstance(queued.exception(), StopRequested)  # never ran
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
