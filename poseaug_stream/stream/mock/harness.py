"""A synthetic session through the whole live path: mock device process -> pty -> pipeline -> report.

Used by ``poseaug demo`` and ``benchmarks/bench_stream.py``. The device runs in its own process
(``python -m poseaug_stream.stream.mock``, or the C ``virtual_device``) so it does not share the
host's interpreter; the host streams with a :class:`SerialSource`, runs the guided calibration
on the session's preamble and the estimator frame by frame, and the report puts the device's
counters next to the host's (sent = received + dropped), the recovered calibration next to the
true mounting, and the live pose error next to the offline one (:mod:`..session_eval`).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np

from poseaug_stream.data.imu_sequence import save_imu
from poseaug_stream.stream.calibration import CalibrationFlow, angle_deg, save_calibration
from poseaug_stream.stream.mock.faults import FaultConfig
from poseaug_stream.stream.pipeline import Pipeline, PipelineConfig
from poseaug_stream.stream.session_eval import LiveCollector, live_vs_offline
from poseaug_stream.stream.sinks import CallbackSink, Recorder, StatusLine
from poseaug_stream.stream.sources import ReconnectPolicy, SerialSource, SerialSourceConfig


class _EchoStream:
    """A text stream that hands each status line to ``echo``."""

    def __init__(self, echo: Callable[[str], None]):
        self.echo = echo

    def write(self, text: str) -> None:
        text = text.strip("\r\n")
        if text:
            self.echo(text)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False


def _device_command(session_file: Path, link: str, stats: Path, speed: float, writer: str,
                    faults: FaultConfig | None, loops: int) -> list[str]:
    cmd = [sys.executable, "-m", "poseaug_stream.stream.mock", "--replay", str(session_file), "--link", link,
           "--speed", f"{speed:g}", "--loops", str(loops), "--stats-json", str(stats), "--writer", writer]
    if faults is not None:
        cmd += ["--drop", str(faults.drop), "--corrupt", str(faults.corrupt), "--jitter-ms", str(faults.jitter_ms),
                "--disconnect-for", str(faults.disconnect_for_s), "--drop-commands", str(faults.drop_commands),
                "--seed", str(faults.seed)]
        for t in faults.disconnect_at_s:
            cmd += ["--disconnect-at", str(t)]
    return cmd


def public(report: dict) -> dict:
    """The JSON part of a report (keys starting with ``_`` hold arrays and objects)."""
    return {k: public(v) if isinstance(v, dict) else v for k, v in report.items() if not str(k).startswith("_")}


def run_session(session, out_dir: str | Path, estimator, *, speed: float = 1.0, writer: str = "python",
                faults: FaultConfig | None = None, loops: int = 1, record: bool = True, sinks: list | None = None,
                echo: Callable[[str], None] | None = None, status_every_s: float = 5.0, score: bool = True,
                name: str = "live", realtime: bool = False, collect: bool = True,
                on_running: Callable[[Pipeline], None] | None = None) -> dict:
    """Play ``session`` (:class:`~.scenario.Session`) through the mock device and the pipeline;
    returns the report (also written to ``out_dir/<name>_report.json``). ``collect=False`` keeps
    no per-frame data (long soaks; no scoring then); ``on_running(pipeline)`` is called once the
    pipeline is built (e.g. to start a monitor)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    echo = echo or (lambda text: None)
    fps = session.imu.fps
    session_file = out / f"{name}_session_imu.npz"
    save_imu(session_file, session.imu)
    stats_path = out / f"{name}_device.json"
    if stats_path.exists():
        stats_path.unlink()
    link_dir = tempfile.mkdtemp(prefix="poseaug-session-")
    link = os.path.join(link_dir, "tty")
    collector = LiveCollector(session.truth_local, fps) if collect else None
    calibration: dict = {}
    flow = CalibrationFlow(on_prompt=lambda t: echo(t))
    all_sinks = ([Recorder(out / f"{name}_recording.npz")] if record else [])
    all_sinks += [CallbackSink(collector)] if collector is not None else []
    all_sinks += list(sinks or [])
    if status_every_s:
        all_sinks.append(StatusLine(stream=_EchoStream(echo), log_every_s=status_every_s,
                                    extra=collector.status if collector is not None else None))
    proc = subprocess.Popen(_device_command(session_file, link, stats_path, speed, writer, faults, loops),
                            stderr=subprocess.DEVNULL)
    try:
        source = SerialSource(SerialSourceConfig(link, reconnect=ReconnectPolicy(connect_timeout_s=60.0)))
        pipeline = Pipeline(source, estimator, flow=flow, sinks=all_sinks, config=PipelineConfig(realtime=realtime),
                            on_calibrated=lambda cal: calibration.update(cal=cal))
        if on_running is not None:
            on_running(pipeline)
        budget = session.imu.num_frames * max(1, loops) / fps / speed + 120.0
        t0 = time.perf_counter()
        pipeline.run(seconds=budget, stop=lambda: proc.poll() is not None and not source.link_up)
        wall_s = time.perf_counter() - t0
    finally:
        if proc.poll() is None:
            proc.terminate()
        proc.wait(30)
        shutil.rmtree(link_dir, ignore_errors=True)
    stats = pipeline.stats_json()
    try:
        device = json.loads(stats_path.read_text())
    except (OSError, ValueError):
        device = {}
    sent = device.get("sent")
    if sent is None and writer == "c" and proc.returncode == 0:
        # virtual_device keeps no counters; having exited 0 it played the whole recording
        sent = session.imu.num_frames * max(1, loops)
        device = {"sent": sent, "note": "C virtual_device: sent = frames of the recording (it exited 0)"}
    report = {"wall_s": wall_s, "speed": speed, "writer": writer, "estimator": getattr(estimator, "name", None),
              "frames_in_session": session.imu.num_frames * max(1, loops), "stream": stats, "device": device,
              "accounting": {"sent": sent, "received": stats["frames"], "dropped": stats["dropped"],
                             "exact": sent is not None and sent == stats["frames"] + stats["dropped"]}}
    cal = calibration.get("cal")
    if cal is not None:
        save_calibration(out / f"{name}_calibration.json", cal)
        err = angle_deg(cal.r_sb, session.true_r_sb)
        report["calibration"] = {"mounting_error_deg": dict(zip(cal.sites, np.round(err, 4).tolist())),
                                 "max_mounting_error_deg": float(err.max()),
                                 "r_gi_error_deg": float(angle_deg(cal.r_gi, session.r_ig.T)),
                                 "rejections": cal.info.get("rejections", [])}
    if score and collector is not None:
        report["pose"] = live_vs_offline(session, collector, estimator)
    report["_collector"] = collector
    from poseaug_stream.utils.atomic import atomic_write_json

    atomic_write_json(out / f"{name}_report.json", public(report))
    return report
