"""``ImuSequence``: six-sensor IMU data as it crosses module boundaries, and its ``.npz`` format.

Two acceleration conventions, always named: ``frame="global"`` is free acceleration in the
global frame (m/s^2, gravity excluded, what TransPose consumes); ``frame="sensor"`` is specific
force in the sensor frame (m/s^2, gravity included: a sensor at rest reads +9.81 along its up
axis), what a real accelerometer reports. Orientations are sensor-to-global rotation matrices.

File format: ``format`` = "poseaug_stream.imu", ``schema_version`` 1, ``ori`` (T, S, 3, 3),
``acc_m_s2`` (T, S, 3), optional ``gyro_rad_s`` (T, S, 3), ``fps``, ``frame``, ``sites`` (S,)
strings, ``name``, ``source``, optional ``timestamps_s`` (T,), optional ``mounting`` (S, 3, 3)
(the sensor-to-joint rotations a synthesis used: the truth a calibration should recover) and
optional named frame ranges ``segment_names`` (K,) / ``segment_frames`` (K, 2) [start, stop).
The segments in :data:`CALIBRATION_LEAD_SEGMENTS` ("align", "tpose", "to_motion": what
``poseaug imu synth --calibration-lead`` prepends for the live calibration) are not motion:
evaluation skips them (:attr:`ImuSequence.motion_start`, :meth:`ImuSequence.without_calibration_lead`).

The record sits in ``data/``, the bottom layer, next to :class:`~poseaug_stream.data.motion.MotionSequence`:
dataset readers (``data/dip.py``) and ``data/resample.py`` build IMU sequences, and ``imu/`` (synthesis,
noise) builds on ``data/``, never the reverse (``tests/data/test_layering.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from poseaug_stream.errors import InputError
from poseaug_stream.utils.atomic import atomic_savez
from poseaug_stream.utils.npz import check_format, npz_field, npz_number, npz_optional, npz_string, open_npz

FORMAT_NAME = "poseaug_stream.imu"
SCHEMA_VERSION = 1
ACC_FRAMES = ("global", "sensor")
#: Segments that only serve the live calibration (stand still, T-pose, the move into the clip).
CALIBRATION_LEAD_SEGMENTS = ("align", "tpose", "to_motion")


@dataclass
class ImuSequence:
    """IMU readings of S sensors over T frames.

    Attributes:
        ori: (T, S, 3, 3) sensor-to-global rotations.
        acc_m_s2: (T, S, 3) acceleration, see ``frame``.
        fps: sample rate in Hz.
        frame: "global" (free acceleration, global frame) or "sensor" (specific force, sensor frame).
        sites: (S,) site names, e.g. ("left_forearm", ..., "pelvis").
        gyro_rad_s: optional (T, S, 3) angular velocity in the sensor frame.
        timestamps_s: optional (T,) sample times; ``None`` means uniform at ``fps``.
        mounting: optional (S, 3, 3) sensor-to-joint rotations of a synthesis
            (``R_sensor = R_joint @ R_mount``), the truth a calibration should recover.
        segments: named frame ranges ``(name, start, stop)``, e.g. a calibration lead.
    """

    ori: np.ndarray
    acc_m_s2: np.ndarray
    fps: float
    frame: str = "global"
    sites: tuple[str, ...] = ()
    name: str = ""
    source: str = ""
    gyro_rad_s: np.ndarray | None = None
    timestamps_s: np.ndarray | None = None
    mounting: np.ndarray | None = None
    segments: tuple[tuple[str, int, int], ...] = ()

    def __post_init__(self) -> None:
        src = self.name or "ImuSequence"
        self.ori = np.asarray(self.ori, dtype=np.float64)
        self.acc_m_s2 = np.asarray(self.acc_m_s2, dtype=np.float64)
        if self.ori.ndim != 4 or self.ori.shape[2:] != (3, 3):
            raise InputError(src, "ori", f"must be (T, S, 3, 3), got {self.ori.shape}")
        t, s = self.ori.shape[:2]
        if self.acc_m_s2.shape != (t, s, 3):
            raise InputError(src, "acc_m_s2", f"must be ({t}, {s}, 3), got {self.acc_m_s2.shape}")
        if self.gyro_rad_s is not None:
            self.gyro_rad_s = np.asarray(self.gyro_rad_s, dtype=np.float64)
            if self.gyro_rad_s.shape != (t, s, 3):
                raise InputError(src, "gyro_rad_s", f"must be ({t}, {s}, 3), got {self.gyro_rad_s.shape}")
        if self.timestamps_s is not None:
            self.timestamps_s = np.asarray(self.timestamps_s, dtype=np.float64)
            if self.timestamps_s.shape != (t,):
                raise InputError(src, "timestamps_s", f"must be ({t},), got {self.timestamps_s.shape}")
        if self.frame not in ACC_FRAMES:
            raise InputError(src, "frame", f"must be one of {ACC_FRAMES}, got {self.frame!r}")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise InputError(src, "fps", f"must be a positive number, got {self.fps}")
        self.fps = float(self.fps)
        self.sites = tuple(str(x) for x in self.sites)
        if self.sites and len(self.sites) != s:
            raise InputError(src, "sites", f"{len(self.sites)} names for {s} sensors")
        if self.mounting is not None:
            self.mounting = np.asarray(self.mounting, dtype=np.float64)
            if self.mounting.shape != (s, 3, 3):
                raise InputError(src, "mounting", f"must be ({s}, 3, 3), got {self.mounting.shape}")
        self.segments = _check_segments(self.segments, t, src)

    @property
    def num_frames(self) -> int:
        return int(self.ori.shape[0])

    @property
    def num_sensors(self) -> int:
        return int(self.ori.shape[1])

    @property
    def duration_s(self) -> float:
        return self.num_frames / self.fps

    @property
    def motion_start(self) -> int:
        """The first frame after the calibration lead (0 without one)."""
        return max((b for n, _, b in self.segments if n in CALIBRATION_LEAD_SEGMENTS), default=0)

    def without_calibration_lead(self) -> "ImuSequence":
        """The frames from :attr:`motion_start` on (what evaluation compares with the clip)."""
        return self.slice(self.motion_start)

    def slice(self, start: int, stop: int | None = None) -> "ImuSequence":
        a, b, _ = slice(start, stop).indices(self.num_frames)
        b = max(a, b)
        # segments follow the frames: shifted, cut to the kept range, dropped when empty
        segments = tuple((n, max(s0, a) - a, min(s1, b) - a) for n, s0, s1 in self.segments if min(s1, b) > max(s0, a))
        return replace(
            self, ori=self.ori[a:b], acc_m_s2=self.acc_m_s2[a:b],
            gyro_rad_s=None if self.gyro_rad_s is None else self.gyro_rad_s[a:b],
            timestamps_s=None if self.timestamps_s is None else self.timestamps_s[a:b],
            segments=segments,
        )


def _check_segments(segments, num_frames: int, src: str) -> tuple[tuple[str, int, int], ...]:
    out = []
    for seg in segments:
        try:
            name, a, b = seg
            a, b = int(a), int(b)
        except (TypeError, ValueError):
            raise InputError(src, "segments", f"each must be (name, start, stop), got {str(seg)[:60]}") from None
        if not 0 <= a < b <= num_frames:
            raise InputError(src, "segments", f"{name!s:.40}: frames [{a}, {b}) are not within [0, {num_frames})")
        out.append((str(name), a, b))
    return tuple(out)


def save_imu(path: str | Path, imu: ImuSequence) -> None:
    """Write ``imu`` to ``path`` (``.npz``) atomically."""
    arrays = {
        "format": np.array(FORMAT_NAME), "schema_version": np.array(SCHEMA_VERSION),
        "ori": imu.ori, "acc_m_s2": imu.acc_m_s2, "fps": np.array(imu.fps), "frame": np.array(imu.frame),
        "sites": np.array(imu.sites, dtype=str), "name": np.array(imu.name), "source": np.array(imu.source),
    }
    if imu.gyro_rad_s is not None:
        arrays["gyro_rad_s"] = imu.gyro_rad_s
    if imu.timestamps_s is not None:
        arrays["timestamps_s"] = imu.timestamps_s
    if imu.mounting is not None:
        arrays["mounting"] = imu.mounting
    if imu.segments:
        arrays["segment_names"] = np.array([n for n, _, _ in imu.segments], dtype=str)
        arrays["segment_frames"] = np.array([[a, b] for _, a, b in imu.segments], dtype=np.int64)
    atomic_savez(path, **arrays)


def load_imu(path: str | Path) -> ImuSequence:
    """Read a file written by :func:`save_imu`; raises :class:`InputError` naming the file and the field."""
    path = Path(path)
    with open_npz(path, expected=f"an IMU .npz ({FORMAT_NAME!r}, from 'poseaug imu synth')") as data:
        check_format(data, path, FORMAT_NAME, SCHEMA_VERSION)
        sites = npz_field(data, path, "sites")
        if sites.ndim != 1 or sites.dtype.kind not in "US":
            raise InputError(path, "sites", f"must be (S,) strings, got {sites.dtype} {sites.shape}")
        fields = dict(
            ori=npz_field(data, path, "ori", finite=True), acc_m_s2=npz_field(data, path, "acc_m_s2", finite=True),
            fps=npz_number(data, path, "fps", positive=True), frame=npz_string(data, path, "frame"),
            sites=tuple(str(s) for s in sites.tolist()), name=npz_string(data, path, "name"),
            source=npz_string(data, path, "source"),
            gyro_rad_s=npz_optional(data, path, "gyro_rad_s", finite=True),
            timestamps_s=npz_optional(data, path, "timestamps_s", finite=True),
            mounting=npz_optional(data, path, "mounting", finite=True),
            segments=_load_segments(data, path),
        )
    try:
        return ImuSequence(**fields)
    except InputError as exc:  # the record names the clip; the reader of a file names the file
        raise InputError(path, exc.field, exc.reason) from None


def _load_segments(data, path: Path) -> tuple[tuple[str, int, int], ...]:
    names = npz_optional(data, path, "segment_names")
    frames = npz_optional(data, path, "segment_frames")
    if names is None and frames is None:
        return ()
    if names is None or frames is None:
        raise InputError(path, "segment_frames" if frames is None else "segment_names",
                         "missing (segment_names and segment_frames go together)")
    if names.ndim != 1 or names.dtype.kind not in "US":
        raise InputError(path, "segment_names", f"must be (K,) strings, got {names.dtype} {names.shape}")
    if frames.shape != (len(names), 2) or frames.dtype.kind not in "iu":
        raise InputError(path, "segment_frames",
                         f"must be ({len(names)}, 2) integers, got {frames.dtype} {frames.shape}")
    return tuple((str(n), int(a), int(b)) for n, (a, b) in zip(names.tolist(), frames.tolist()))
