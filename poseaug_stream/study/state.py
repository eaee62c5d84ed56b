"""A study's ``state.json`` and the bookkeeping of its units: what is done, running, failed.

:class:`StudyState` is the file (one record per unit: status, fingerprint, timings, result;
saved atomically on every change); :class:`UnitLedger` runs one unit against it (skip it when it
is done with the same fingerprint, resume it when it was cut short, start it again when its
fingerprint changed); :class:`StudyLock` keeps two processes from writing the same state.
Readers of a finished study (:mod:`.report`) need only :class:`StudyState`.
"""

from __future__ import annotations

import json
import logging
import os
import resource
import shutil
import time
from pathlib import Path
from typing import Any, Callable

from poseaug_stream.errors import InputError
from poseaug_stream.utils import signals
from poseaug_stream.utils.atomic import atomic_write_json

log = logging.getLogger(__name__)

STATE_FILE = "state.json"
STATE_FORMAT = "poseaug_stream.experiment_state"  # a file format name: kept when the code moved to study/


class StudyState:
    """``state.json``: one record per unit (status, fingerprint, timings, result), saved atomically
    on every change."""

    def __init__(self, path: Path):
        self.path = path
        self.units: dict[str, dict[str, Any]] = {}
        self.command: str | None = None  # the command line of the last `experiment run` (for the report)
        if path.is_file():
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise InputError(path, None, f"unreadable study state ({exc}); remove it to start again") from exc
            if data.get("format") != STATE_FORMAT:
                raise InputError(path, "format", f"not a study state (expected {STATE_FORMAT!r})")
            self.units = data.get("units", {})
            self.command = data.get("command") if isinstance(data.get("command"), str) else None

    def get(self, key: str) -> dict[str, Any] | None:
        return self.units.get(key)

    def update(self, key: str, **values: Any) -> None:
        self.units.setdefault(key, {}).update(values)
        self.save()

    def save(self) -> None:
        atomic_write_json(self.path, {"format": STATE_FORMAT, "version": 1, "command": self.command,
                                      "units": self.units})


class StudyLock:
    """``RESULTS_DIR/.lock`` holding this process's pid while a study runs, so that two runs never
    write the same state; a lock whose process is gone is taken over."""

    def __init__(self, root: Path):
        self.path = root / ".lock"

    def __enter__(self) -> "StudyLock":
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    pid = int(self.path.read_text().strip() or "0")
                except (OSError, ValueError):
                    pid = 0
                if pid > 0 and _alive(pid):
                    raise InputError(self.path.parent, None, f"another study is running in this folder (pid {pid})")
                self.path.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(str(os.getpid()))
            return self
        raise InputError(self.path, None, "could not take the study lock")

    def __exit__(self, *exc) -> None:
        self.path.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _child_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S")


class UnitLedger:
    """Runs units against a :class:`StudyState`: one record per unit key, fingerprinted."""

    def __init__(self, state: StudyState):
        self.state = state

    def start(self, key: str, fp: str, outputs: list[Path], label: str | None = None,
              queued: bool = False) -> dict[str, Any] | None:
        """Mark ``key`` running unless it is done with fingerprint ``fp`` (then None). Returns
        ``{"resuming": bool, "spent": time already recorded}``; when the settings changed, the
        stale ``outputs`` are removed first. ``queued``: handed to a worker, which says when it starts."""
        rec = self.state.get(key)
        if rec is not None and rec.get("fingerprint") == fp and rec.get("status") == "done":
            return None
        resuming = rec is not None and rec.get("fingerprint") == fp
        if rec is not None and not resuming:
            log.info("%s: settings changed since it ran: starting it again", key)
            for path in outputs:
                if path.is_dir():
                    shutil.rmtree(path)
        log.info("%s %s", "queued" if queued else "resuming" if resuming else "starting", label or key)
        self.state.update(key, fingerprint=fp, status="running", started=_now(), error=None)
        return {"resuming": resuming, "spent": dict(rec.get("spent") or {}) if resuming else {}}

    def finish(self, key: str, label: str | None, result: dict[str, Any], spent: dict[str, float],
               started: dict[str, Any]) -> None:
        """Record ``key`` done with ``result``; ``spent`` is added to the time recorded before a resume."""
        prev = started["spent"]
        total = {k: round(v + float(prev.get(k, 0.0)), 2) for k, v in spent.items()}
        self.state.update(key, status="done", result=result, spent=total, finished=_now())
        log.info("%s done in %.0f s (cpu %.0f s)", label or key, spent["wall_s"], spent["cpu_s"] + spent["child_cpu_s"])

    def run(self, key: str, fp: str, work: Callable[[bool], dict[str, Any]], outputs: list[Path],
            label: str | None = None) -> dict[str, Any]:
        """Run ``work(resuming)`` as unit ``key`` unless it is done with fingerprint ``fp`` (then its
        recorded result); ``outputs`` are removed when ``fp`` changed. An interrupted or failed
        ``work`` is recorded as such and re-raised."""
        started = self.start(key, fp, outputs, label)
        if started is None:
            return self.state.get(key)["result"]
        t0, c0, k0 = time.perf_counter(), time.process_time(), _child_cpu_s()
        try:
            result = work(started["resuming"])
        except KeyboardInterrupt:
            self.state.update(key, status="interrupted")
            raise
        except Exception as exc:
            self.state.update(key, status="failed", error=f"{type(exc).__name__}: {exc}")
            raise
        spent = {"wall_s": round(time.perf_counter() - t0, 2), "cpu_s": round(time.process_time() - c0, 2),
                 "child_cpu_s": round(_child_cpu_s() - k0, 2)}
        with signals.deferred():  # a unit that finished is recorded as finished
            self.finish(key, label, result, spent, started)
        return result
