"""A live 3D view with rerun (the ``viz`` extra): the skeleton, the six sensors, the counters.

Per output: the 24 joints as points and the bones as line strips under ``body/``, each
sensor's calibrated orientation as a small axis triad at its joint under ``sensors/``, on the
``device_time`` timeline (seconds of device clock). Poses are posed by forward kinematics on
the neutral skeleton, in our frame (right-handed, Y up; the view is told so). ``every`` logs one
frame in N to keep a slow viewer from holding up the loop (rerun buffers asynchronously).
"""

from __future__ import annotations

import logging

import numpy as np

from poseaug_stream.body.kinematics import forward_kinematics
from poseaug_stream.body.skeleton import PARENTS, Skeleton, load_skeleton
from poseaug_stream.errors import MissingExtraError
from poseaug_stream.imu.sites import load_sites
from poseaug_stream.stream.sinks.base import Sink
from poseaug_stream.stream.sinks.rerun_viewer import (DEFAULT_PORT, DEFAULT_WEB_PORT, MODES, ViewerProcess,
                                                      check_viewer, start_viewer)

log = logging.getLogger(__name__)
# How long closing waits for the viewer to take what was logged (a live view loses at most this).
FLUSH_TIMEOUT_S = 2.0

_BONES = [(PARENTS[j], j) for j in range(1, 24)]


def _rerun():
    try:
        import rerun as rr
    except ImportError as exc:
        raise MissingExtraError("rerun-sdk", "viz") from exc
    return rr


class RerunSink(Sink):
    """Logs poses to rerun: to a viewer started for it (``view="native"`` window or ``"web"``
    server, see :mod:`.rerun_viewer`, bound to ``bind``), to an ``.rrd`` file (``save_path``), or
    both; ``recording`` (an ``rr.RecordingStream``) uses a caller's stream instead (tests: memory)."""

    name = "rerun"
    blocking_io = True

    def __init__(self, app_id: str = "poseaug_stream", view: str | None = "native", save_path: str | None = None,
                 bind: str = "127.0.0.1", port: int = DEFAULT_PORT, web_port: int = DEFAULT_WEB_PORT, every: int = 1,
                 skeleton: Skeleton | None = None, recording=None):
        super().__init__()
        if view is not None and view not in MODES:
            raise ValueError(f"view must be one of {MODES} or None, got {view!r}")
        self.app_id, self.view, self.save_path = app_id, view, save_path
        self.bind_host, self.port, self.web_port = bind, int(port), int(web_port)
        self.every = max(1, int(every))
        self.skeleton = skeleton or load_skeleton("neutral")
        self._rec = recording
        self._count = 0
        self._joints = [s.joint for s in load_sites()]
        self.viewer: ViewerProcess | None = None
        self.frames_logged = 0

    def check(self) -> None:
        """What can fail before a capture starts (no rerun-sdk, no display, no viewer binary):
        raises at once, so a command can call it before loading a model or opening a device."""
        _rerun()
        if self.view is not None and self._rec is None:
            check_viewer(self.view, self.port)

    def _open(self) -> None:
        rr = _rerun()
        if self._rec is None:
            rec = rr.RecordingStream(self.app_id)
            sinks = []
            if self.save_path:
                sinks.append(rr.FileSink(str(self.save_path)))
            if self.view is not None:
                self.viewer = start_viewer(self.view, self.bind_host, self.port, self.web_port)
                sinks.append(rr.GrpcSink(self.viewer.url))
            if sinks:
                rec.set_sinks(*sinks)
            self._rec = rec
        self._rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)

    def _close(self) -> None:
        try:
            if self._rec is not None:
                # a viewer closed by the user (or never reached) must not turn the end of a capture
                # into a traceback: what was logged to it is lost, the .rrd file is complete
                self._rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
        except RuntimeError as exc:
            log.warning("rerun: the viewer did not take the last frames: %s", str(exc).splitlines()[0])
        finally:
            if self.viewer is not None:
                self.viewer.close()

    def _write(self, out) -> None:
        self._count += 1
        if out.pose is None or (self._count - 1) % self.every:
            return
        rr = _rerun()
        rec = self._rec
        rec.set_time("device_time", duration=out.device_time_us * 1e-6)
        glob, pos = forward_kinematics(out.pose.local_rot.astype(np.float64), out.pose.trans.astype(np.float64),
                                       self.skeleton)
        rec.log("body/joints", rr.Points3D(pos, radii=0.02))
        rec.log("body/bones", rr.LineStrips3D([[pos[a], pos[b]] for a, b in _BONES], radii=0.01))
        origins = pos[self._joints]
        axes = np.concatenate([out.bone_ori[:, :, k] for k in range(3)]) * 0.1
        colors = np.repeat(np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], np.uint8), len(origins), axis=0)
        rec.log("sensors", rr.Arrows3D(origins=np.tile(origins, (3, 1)), vectors=axes, colors=colors))
        self.frames_logged += 1
