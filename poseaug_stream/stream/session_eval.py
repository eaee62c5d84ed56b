"""Scoring a live run against a synthetic session's ground truth (demo and benchmarks).

:class:`LiveCollector` is a callback sink that keeps what scoring needs from every output and a
running SIP error for the status line. :func:`live_vs_offline` then compares, per motion clip,
the live poses with the ground truth and with the *same model* run offline, frame by frame
from the same first frame, on the same noisy sensor data with the *true* calibration and no
wire (no quantisation, no drops): what the model achieves on that data. The difference is what
the live path (protocol, pty, calibration estimate, gap filling) adds. It also re-runs the
model on exactly the inputs the live path fed it: that must reproduce the live poses.
Metrics: :func:`poseaug_stream.body.metrics.sequence_errors` (SIP, angular, positional).
"""

from __future__ import annotations

import time

import numpy as np

from poseaug_stream.body.kinematics import local_to_global
from poseaug_stream.stream.inference import model_input

_METRICS = ("sip_deg", "ang_deg", "pos_cm")


class LiveCollector:
    """``CallbackSink(LiveCollector(session))``: per output the session frame index (from the
    device clock, which the mock device starts at 0), the pose, the model input, filled."""

    def __init__(self, truth_local: np.ndarray, fps: float):
        from poseaug_stream.body.joint_sets import SIP_JOINTS
        from poseaug_stream.body.rotations import angle_between

        self._angle, self._sip = angle_between, list(SIP_JOINTS)  # imported now, not on a live frame
        self.truth_global = local_to_global(np.asarray(truth_local, np.float64))
        self.fps = float(fps)
        self.index: list[int] = []
        self.local: list[np.ndarray] = []
        self.x: list[np.ndarray] = []
        self.filled: list[bool] = []
        self.latency_s: list[float] = []  # byte arrival to this sink, received frames only
        self._sip_sum, self._sip_n = 0.0, 0

    def __call__(self, out) -> None:
        if not out.filled:
            self.latency_s.append(time.perf_counter() - out.arrival_s)
        i = int(round(out.device_time_us * self.fps / 1e6))
        self.index.append(i)
        self.local.append(out.pose.local_rot)
        self.x.append(out.model_input)
        self.filled.append(bool(out.filled))
        if 0 <= i < len(self.truth_global):
            g = local_to_global(out.pose.local_rot.astype(np.float64)[None])[0]
            sip = self._sip
            self._sip_sum += float(np.degrees(self._angle(g[sip], self.truth_global[i, sip])).mean())
            self._sip_n += 1

    def status(self) -> str:
        return f"SIP error {self._sip_sum / self._sip_n:.1f} deg" if self._sip_n else "calibrating"


def live_vs_offline(session, collector: LiveCollector, estimator) -> dict:
    """Per clip and mean: live and offline errors, and the replay parity (see the module)."""
    from poseaug_stream.body.metrics import sequence_errors

    if not collector.index:
        return {"per_clip": {}, "mean": {}, "first_live_frame": None, "replay_max_abs_diff": None}
    idx = np.array(collector.index)
    live = np.stack(collector.local).astype(np.float64)
    filled = np.array(collector.filled)
    first = int(idx[0])
    estimator.reset()
    offline = np.zeros((session.imu.num_frames, 24, 3, 3))
    for i in range(first, session.imu.num_frames):
        offline[i] = estimator.step(model_input(session.ideal_bone_ori[i], session.ideal_acc_global[i])).local_rot
    estimator.reset()
    replay = np.stack([estimator.step(x).local_rot for x in collector.x]).astype(np.float64)
    rows = {}
    for name, a, b in session.segments[2:]:
        sel = (idx >= a) & (idx < b) & ~filled
        if sel.sum() < 4:
            continue
        frames = idx[sel]
        e_live = sequence_errors(live[sel], session.truth_local[frames], fps=collector.fps)
        e_off = sequence_errors(offline[frames], session.truth_local[frames], fps=collector.fps)
        rows[name] = {"frames": int(sel.sum()), **{f"live_{k}": e_live[k] for k in _METRICS},
                      **{f"offline_{k}": e_off[k] for k in _METRICS}}
    mean = {}
    if rows:
        w = np.array([r["frames"] for r in rows.values()], float)
        for who in ("live", "offline"):
            for k in _METRICS:
                mean[f"{who}_{k}"] = float(np.average([r[f"{who}_{k}"] for r in rows.values()], weights=w))
        for k in _METRICS:
            mean[f"diff_{k}"] = mean[f"live_{k}"] - mean[f"offline_{k}"]
    return {"per_clip": rows, "mean": mean, "first_live_frame": first,
            "replay_max_abs_diff": float(np.abs(replay - live).max()), "_offline": offline}
