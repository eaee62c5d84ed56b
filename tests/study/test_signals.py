"""Stopping a parallel study: Ctrl-C (SIGINT to the process group), SIGTERM to the parent and
SIGKILL of the parent, each in the middle of the runs, then a resume that finishes the study.

Checked each time: how fast the command exits and with which code, that no process of the study
is left (every process of its session), that ``state.json`` says ``done`` for every run that
finished (it has its ``result.json``) and never ``running``, that no run started training after
the signal, and that the resumed runs continue from their last epoch.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from poseaug_stream.study.scheduler import STOP_GRACE_S
from poseaug_stream.utils.signals import ORPHAN_GRACE_S, PARENT_POLL_S
from tests.mocap.helpers import TINY_HIDDEN, write_swing_dataset

EPOCHS = 10
RUNS = ("noaug", "jitter", "jitter-2")
SEEDS = (0, 1)


def _write_config(tmp_path: Path, data_dir: Path) -> Path:
    """Three TransPose-only arms (no VAE) x two seeds, two runs at once, a few seconds per run."""
    text = f"""
[study]
name = "signals"
seeds = [0, 1]
threads = 1
jobs = 2
physics_executor = "serial"
physics_workers = 1
metrics = ["pos_cm", "ang_deg"]

[data]
kind = "dataset"
path = "{data_dir}"

[transpose]
epochs = {EPOCHS}
batch_size = 2
window = 60
hidden = {list(TINY_HIDDEN)}
budget = "epochs"

[[arms]]
name = "NoAug"
kind = "noaug"

[[arms]]
name = "Jitter"
kind = "jitter"
sigma = 0.05

[[arms]]
name = "Jitter 2"
kind = "jitter"
sigma = 0.1
"""
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


STARTED: list[int] = []


@pytest.fixture(autouse=True)
def _kill_leftovers():
    """Whatever a failed check left running is killed (every process group the test started)."""
    yield
    for pgid in STARTED:
        try:
            os.killpg(pgid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    STARTED.clear()


def _start(config: Path, out: Path, log: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "poseaug_stream.cli", "experiment", "run", str(config), "-o", str(out),
           "--no-progress"]
    # a session of its own: every process the study starts is found by its session id
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log.open("w"), start_new_session=True)
    STARTED.append(proc.pid)
    return proc


def _session_processes(sid: int) -> list[str]:
    """``pid command`` of every live process in session ``sid`` (zombies excluded)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        state, session = fields[0], int(fields[3])
        if session == sid and state != "Z":
            found.append(f"{entry.name} {cmdline[:120]}")
    return found


def _state(out: Path) -> dict[str, dict]:
    try:
        return json.loads((out / "state.json").read_text())["units"]
    except (OSError, ValueError, KeyError):
        return {}


def _runs(out: Path) -> dict[str, str | None]:
    units = _state(out)
    return {f"{v}/s{s}": (units.get(f"run/{v}/s{s}") or {}).get("status") for v in RUNS for s in SEEDS}


def _epochs(out: Path, run: str) -> list[int]:
    variant, seed = run.split("/")
    try:
        return [r["epoch"] for r in json.loads((out / "runs" / f"{variant}_{seed}" / "log.json").read_text())]
    except (OSError, ValueError):
        return []


def _log_mtime(out: Path, run: str) -> int:
    variant, seed = run.split("/")
    return (out / "runs" / f"{variant}_{seed}" / "log.json").stat().st_mtime_ns


def _wait(pred, timeout_s: float, what: str, proc: subprocess.Popen, log: Path) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return
        if proc.poll() is not None:
            pytest.fail(f"the study exited ({proc.returncode}) before {what}:\n{log.read_text()[-3000:]}")
        time.sleep(0.05)
    proc.kill()
    pytest.fail(f"timed out waiting for {what}:\n{log.read_text()[-3000:]}")


def _training(out: Path) -> list[str]:
    """Runs that are part-way through their epochs."""
    return [r for r in _runs(out) if 0 < len(_epochs(out, r)) < EPOCHS]


def _started_after(out: Path, t_wall: float) -> list[str]:
    """Runs whose training started (config.json written) after wall time ``t_wall``."""
    return [p.parent.name for p in (out / "runs").glob("*/config.json") if p.stat().st_mtime > t_wall]


def _no_process_left(sid: int, within_s: float) -> list[str]:
    end = time.monotonic() + within_s
    while (left := _session_processes(sid)) and time.monotonic() < end:
        time.sleep(0.1)
    return left


def _check_stopped(out: Path, proc: subprocess.Popen, log: Path, t_signal: float, code: int) -> None:
    rc = proc.wait(timeout=30)
    exit_s = time.monotonic() - t_signal
    text = log.read_text()
    assert rc == code, text[-3000:]
    # seconds on a quiet machine; under the bound the workers stopped on their own (at the bound
    # the parent kills them)
    assert exit_s < STOP_GRACE_S, f"exited {exit_s:.1f} s after the signal"
    assert _no_process_left(proc.pid, 5.0) == []
    runs = _runs(out)
    assert "running" not in runs.values(), runs
    for run, status in runs.items():
        variant, seed = run.split("/")
        if (out / "runs" / f"{variant}_{seed}" / "result.json").is_file():
            assert status == "done", (run, runs)  # trained to completion: recorded as such
    assert "Traceback" not in text, text[-3000:]


@pytest.mark.slow
def test_sigint_sigterm_sigkill_then_resume(tmp_path):
    data_dir = write_swing_dataset(tmp_path / "data", n=6, seconds=2.0, split=(0.5, 0.25, 0.25))
    config = _write_config(tmp_path, data_dir)
    out = tmp_path / "results"
    log = tmp_path / "study.log"

    # 1. Ctrl-C (the terminal sends SIGINT to the whole foreground group) while two runs train
    proc = _start(config, out, log)
    _wait(lambda: "done" in _runs(out).values() and _training(out), 120, "a run done and one training", proc, log)
    t_signal, wall_signal = time.monotonic(), time.time()
    os.killpg(proc.pid, signal.SIGINT)
    _check_stopped(out, proc, log, t_signal, 130)
    assert _started_after(out, wall_signal + 0.5) == []
    after_int = _runs(out)
    assert "interrupted" in after_int.values() and "done" in after_int.values(), after_int
    trained = {r: _epochs(out, r) for r in after_int}

    # 2. the same command again, SIGTERM to the parent only (what `kill PID` and service managers send)
    proc = _start(config, out, log)
    _wait(lambda: any(len(_epochs(out, r)) > len(trained[r]) for r in trained), 120, "training to resume",
          proc, log)
    t_signal, wall_signal = time.monotonic(), time.time()
    proc.send_signal(signal.SIGTERM)
    _check_stopped(out, proc, log, t_signal, 143)
    assert _started_after(out, wall_signal + 0.5) == []
    for run, before in trained.items():  # continued from the last epoch, no epoch twice
        now = _epochs(out, run)
        assert now[:len(before)] == before and now == list(range(1, len(now) + 1)), (run, before, now)
    trained = {r: _epochs(out, r) for r in trained}

    # 3. SIGKILL of the parent: the workers notice that it is gone and stop within seconds
    proc = _start(config, out, log)
    _wait(lambda: any(len(_epochs(out, r)) > len(trained[r]) for r in trained), 120, "training to resume",
          proc, log)
    proc.kill()
    proc.wait(timeout=10)
    # ~2 s on a quiet machine (a worker finishes the checkpoint it is writing); the backstop is
    # ORPHAN_GRACE_S after the worker noticed
    assert _no_process_left(proc.pid, ORPHAN_GRACE_S + 2 * PARENT_POLL_S) == []

    # 4. the study finishes; what was done is not trained again
    done_before = {r: _log_mtime(out, r) for r, s in _runs(out).items() if s == "done"}
    assert done_before
    proc = _start(config, out, log)
    assert proc.wait(timeout=180) == 0, log.read_text()[-3000:]
    assert _runs(out) == {r: "done" for r in _runs(out)}
    for run in _runs(out):
        assert _epochs(out, run) == list(range(1, EPOCHS + 1)), run
    for run, mtime in done_before.items():
        assert _log_mtime(out, run) == mtime, run  # not trained again
    results = json.loads((out / "results.json").read_text())
    assert len(results["runs"]) == 6 and all(r["status"] == "done" for r in results["runs"])
