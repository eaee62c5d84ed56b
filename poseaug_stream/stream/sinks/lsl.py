"""An LSL outlet (pylsl, the ``lsl`` extra) for lab recordings next to EEG, EMG, eye trackers.

One sample per output frame, ``float32``, 99 channels: the 24 SMPL joints' local rotations as
quaternions wxyz (96 values, joint-major: ``<joint>_qw, _qx, _qy, _qz``), then the root
translation x, y, z in metres (Y up). Stream type ``MoCap``, nominal rate = the source's.
Timestamps are the frames' device times mapped to the host clock (the pipeline's clock
mapping), moved into LSL's clock, so LabRecorder aligns them with the other streams without
the transport jitter.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from poseaug_stream.body.rotations import matrix_to_quat_wxyz
from poseaug_stream.body.skeleton import JOINT_NAMES
from poseaug_stream.errors import MissingExtraError
from poseaug_stream.stream.sinks.base import Sink

CHANNELS: tuple[str, ...] = tuple(f"{j}_q{c}" for j in JOINT_NAMES for c in "wxyz") + ("trans_x", "trans_y", "trans_z")


def _pylsl():
    try:
        import pylsl
    except ImportError as exc:
        raise MissingExtraError("pylsl", "lsl") from exc
    return pylsl


def lsl_sample(local_rot: np.ndarray, trans_m: np.ndarray) -> np.ndarray:
    """(24, 3, 3) local rotations and (3,) translation -> (99,) float32 sample (see the module)."""
    q = matrix_to_quat_wxyz(np.asarray(local_rot, np.float64))
    return np.concatenate([q.reshape(-1), np.asarray(trans_m, np.float64)]).astype(np.float32)


def default_outlet(name: str, rate_hz: float, source_id: str):
    pylsl = _pylsl()
    info = pylsl.StreamInfo(name, "MoCap", len(CHANNELS), rate_hz, "float32", source_id)
    chans = info.desc().append_child("channels")
    for label in CHANNELS:
        ch = chans.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("unit", "m" if label.startswith("trans") else "quaternion_wxyz")
    return pylsl.StreamOutlet(info), pylsl.local_clock


class LslSink(Sink):
    """Pushes every pose to an LSL outlet at the stream's rate (``rate_hz`` when opened without a
    description); ``outlet_factory(name, rate, source_id) -> (outlet, clock)`` is injectable (tests)."""

    name = "lsl"
    blocking_io = True

    def __init__(self, stream_name: str = "poseaug", rate_hz: float = 60.0, source_id: str = "poseaug_stream",
                 outlet_factory: Callable | None = None):
        super().__init__()
        self.stream_name, self.rate_hz, self.source_id = stream_name, float(rate_hz), source_id
        self._factory = outlet_factory or default_outlet
        self._outlet = None
        self._clock = None
        self.samples_pushed = 0

    def _open(self) -> None:
        if self.description is not None:
            self.rate_hz = float(self.description.rate_hz)
        self._outlet, self._clock = self._factory(self.stream_name, self.rate_hz, self.source_id)

    def _close(self) -> None:
        self._outlet = None

    def _write(self, out) -> None:
        if out.pose is None:
            return
        # host_time_s is on time.perf_counter's clock; shift it onto LSL's
        ts = self._clock() - (time.perf_counter() - out.host_time_s)
        self._outlet.push_sample(lsl_sample(out.pose.local_rot, out.pose.trans), ts)
        self.samples_pushed += 1
