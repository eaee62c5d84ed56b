"""The recorder: every output into our ``.npz`` plus the raw byte stream, crash-safe.

Files for ``--record out.npz``:

- ``out.npz``: the recording (format ``poseaug_stream.stream_recording``), always a complete,
  valid file, written atomically (temp file, fsync, rename) and kept up to date while the
  capture runs: at each segment boundary (every ``flush_interval_s``, 1 s) the frames so far
  are merged into it. A user who opens ``out.npz`` after a crash (``np.load`` or
  :func:`load_stream_recording`) finds all but the last interval.
- ``out.npz.parts/NNNNNN.npz``: one small segment per interval, each written atomically, kept
  until it is merged into ``out.npz`` (``segments_merged`` in the main file says up to which);
  a crash between the two leaves it for :func:`load_stream_recording` to add.
- ``out.raw``: the bytes as read from the device, appended, flushed and fsynced each interval.

All file I/O runs on a background writer thread: the loop's thread only queues arrays (a write
can wait behind another file's fsync in the filesystem journal). Merging rewrites the whole
file, so its cost grows with the recording; it is kept bounded: the writer keeps the frames in
memory (about 1.5 kB per six-sensor frame: 5 MB a minute at 60 Hz) instead of reading the file
back, streams them into the zip in numpy's 16 MiB chunks (the loop's thread is never held for
long), and spends at most ``merge_budget`` (25 %) of its time merging: a merge that took 40 ms
waits at least 120 ms before the next. Up to tens of minutes every interval is merged; on longer
captures merges space out (an hour at 60 Hz: a ~300 MB file, merged every few seconds).
``merge_budget=0`` merges at close only.

Arrays are float32 (poses, IMU) / float64 (times); per frame: ``seq`` (-1 = gap-filled),
``device_time_us``, ``host_time_s``, ``arrival_s``, ``filled``, the IMU as received
(``quat_wxyz`` sensor-to-inertial, ``acc_m_s2`` sensor-frame specific force, ``gyro_rad_s`` NaN
when not sent, ``status``), calibrated ``bone_ori`` and ``acc_global`` (global free
acceleration), and the pose ``local_rot`` (24, 3, 3) / ``trans`` (3,) (NaN without a model).
"""

from __future__ import annotations

import io
import json
import logging
import os
import queue
import shutil
import threading
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import check_input_file
from poseaug_stream.stream.sinks.base import Sink
from poseaug_stream.utils.atomic import atomic_path, atomic_write_bytes

log = logging.getLogger(__name__)

RECORDING_FORMAT = "poseaug_stream.stream_recording"
RECORDING_VERSION = 1
FRAME_KEYS = ("seq", "device_time_us", "host_time_s", "arrival_s", "filled", "quat_wxyz", "acc_m_s2", "gyro_rad_s",
              "status", "bone_ori", "acc_global", "local_rot", "trans")
_DTYPES = {"seq": np.int32, "device_time_us": np.int64, "host_time_s": np.float64, "arrival_s": np.float64,
           "filled": np.bool_, "status": np.uint8}


def parts_dir(path: Path) -> Path:
    return path.with_name(path.name + ".parts")


def raw_path(path: Path) -> Path:
    return path.with_suffix(".raw")


def _npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # uncompressed: segments are small and the loop's second is short
    return buf.getvalue()


# Bytes handed to the zip writer at a time when merging: its CRC and the file write release the
# interpreter on each piece, so the capture loop's thread waits for one piece at most.
_MERGE_CHUNK_BYTES = 1 << 20


def _save_npz_streaming(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez(path, **arrays)`` (same file: uncompressed zip of .npy members) without a copy
    of each array: its memory goes to the zip writer in ``_MERGE_CHUNK_BYTES`` pieces (numpy's
    own writer copies 16 MiB at a time with the interpreter held: 20-30 ms pauses of the loop)."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
        for key, value in arrays.items():
            a = np.asarray(value)
            a = a if a.flags.c_contiguous else a.copy(order="C")  # (ascontiguousarray makes 0-d arrays 1-d)
            with zf.open(f"{key}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array_header_1_0(fh, np.lib.format.header_data_from_array_1_0(a))
                data = memoryview(a.reshape(-1).view(np.uint8))  # the array's own bytes, no copy
                for i in range(0, len(data), _MERGE_CHUNK_BYTES):
                    fh.write(data[i:i + _MERGE_CHUNK_BYTES])


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _empty_frames(num_sensors: int) -> dict[str, np.ndarray]:
    s = num_sensors
    shapes = {"quat_wxyz": (s, 4), "acc_m_s2": (s, 3), "gyro_rad_s": (s, 3), "status": (s,), "bone_ori": (s, 3, 3),
              "acc_global": (s, 3), "local_rot": (24, 3, 3), "trans": (3,)}
    return {k: np.zeros((0,) + shapes.get(k, ()), _DTYPES.get(k, np.float32)) for k in FRAME_KEYS}


class _FrameStore:
    """Every frame recorded so far, per key, in arrays grown by doubling (amortised O(1) append)."""

    def __init__(self) -> None:
        self._arrays: dict[str, np.ndarray] = {}
        self.n = 0

    def append(self, arrays: dict[str, np.ndarray]) -> None:
        k = len(arrays["seq"])
        if not self._arrays:
            self._arrays = {key: np.empty((max(64, 2 * k),) + a.shape[1:], a.dtype) for key, a in arrays.items()}
        cap = len(self._arrays["seq"])
        if self.n + k > cap:
            cap = max(2 * cap, self.n + k)
            for key, a in self._arrays.items():
                grown = np.empty((cap,) + a.shape[1:], a.dtype)
                grown[:self.n] = a[:self.n]
                self._arrays[key] = grown
        for key, a in arrays.items():
            self._arrays[key][self.n:self.n + k] = a
        self.n += k

    def frames(self, num_sensors: int) -> dict[str, np.ndarray]:
        if not self._arrays:
            return _empty_frames(num_sensors)
        return {key: a[:self.n] for key, a in self._arrays.items()}


@dataclass
class StreamRecording:
    """A loaded recording: ``frames`` (arrays of :data:`FRAME_KEYS`, first axis = frame) and
    ``meta`` (sites, rate_hz, calibration, source, estimator, created)."""

    frames: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)
    path: Path | None = None

    @property
    def num_frames(self) -> int:
        return int(len(self.frames["seq"]))

    @property
    def sites(self) -> tuple[str, ...]:
        return tuple(self.meta.get("sites", ()))

    @property
    def rate_hz(self) -> float:
        return float(self.meta.get("rate_hz", 60.0))

    @property
    def has_pose(self) -> bool:
        return self.num_frames > 0 and bool(np.isfinite(self.frames["local_rot"]).all())

    def imu_sequence(self, include_filled: bool = False):
        """The IMU as received: an ImuSequence with ``frame="sensor"`` (inertial-frame
        orientations, sensor-frame specific force), timestamps from the device clock."""
        from poseaug_stream.body.rotations import quat_wxyz_to_matrix
        from poseaug_stream.data.imu_sequence import ImuSequence

        keep = np.ones(self.num_frames, bool) if include_filled else ~self.frames["filled"]
        if not keep.any():
            raise InputError(self.path, "frames", "the recording holds no received frames")
        f = {k: v[keep] for k, v in self.frames.items()}
        gyro = f["gyro_rad_s"].astype(np.float64)
        t = f["device_time_us"].astype(np.float64) * 1e-6
        return ImuSequence(ori=quat_wxyz_to_matrix(f["quat_wxyz"].astype(np.float64)),
                           acc_m_s2=f["acc_m_s2"].astype(np.float64), fps=self.rate_hz, frame="sensor",
                           sites=self.sites, name=self.path.stem if self.path else "recording",
                           source=str(self.path or ""), gyro_rad_s=gyro if np.isfinite(gyro).all() else None,
                           timestamps_s=t - t[0])

    def motion(self):
        """The estimated poses as a MotionSequence (for BVH export); InputError without poses."""
        from poseaug_stream.body.rotations import orthonormalize
        from poseaug_stream.data.motion import MotionSequence

        if not self.has_pose:
            raise InputError(self.path, "local_rot", "the recording has no poses (it was made without a model)")
        rot = orthonormalize(self.frames["local_rot"].astype(np.float64))
        return MotionSequence(rotations=rot, trans_m=self.frames["trans"].astype(np.float64), fps=self.rate_hz,
                              name=self.path.stem if self.path else "recording", source=f"live:{self.path or ''}")


def load_stream_recording(path: str | Path) -> StreamRecording:
    """Read a recording, including segments a crash left un-merged."""
    path = Path(path)
    check_input_file(path)
    try:
        main = _read_npz(path)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(path, None, f"not a readable .npz file ({exc})") from None
    if str(main.get("format", "")) != RECORDING_FORMAT:
        raise InputError(path, "format", f"expected {RECORDING_FORMAT!r}, got {str(main.get('format', ''))!r}")
    meta = json.loads(str(main["meta"]))
    merged = int(main["segments_merged"])
    parts = [main]
    pdir = parts_dir(path)
    if pdir.is_dir():
        for seg in sorted(pdir.glob("*.npz")):
            try:
                if int(seg.stem) > merged:
                    parts.append(_read_npz(seg))
            except (ValueError, OSError, EOFError):
                log.warning("%s: unreadable segment %s skipped", path, seg.name)
    frames = {k: np.concatenate([p[k] for p in parts]) for k in FRAME_KEYS}
    return StreamRecording(frames, meta, path)


def export_bvh(recording: str | Path, bvh_path: str | Path, unit: str = "cm") -> Path:
    """Write the poses of a recording as BVH (``poseaug_stream.data.bvh.write_bvh``)."""
    from poseaug_stream.data.bvh.writer import write_bvh

    return write_bvh(bvh_path, load_stream_recording(recording).motion(), unit=unit)


class Recorder(Sink):
    """Records outputs (see the module docstring). ``meta`` is stored with the frames."""

    name = "recorder"
    blocking_io = True

    def __init__(self, path: str | Path, flush_interval_s: float = 1.0, raw: bool = True, meta: dict | None = None,
                 merge_budget: float = 0.25):
        super().__init__()
        if not flush_interval_s > 0:
            raise ValueError("flush_interval_s must be > 0")
        if not 0 <= merge_budget < 1:
            raise ValueError(f"merge_budget must be in [0, 1), got {merge_budget}")
        self.path = Path(path)
        self.flush_interval_s = float(flush_interval_s)
        self.raw = raw
        self.meta = dict(meta or {})
        self.merge_budget = float(merge_budget)
        self._store = _FrameStore()
        self._next_merge = 0.0
        self.merges = 0
        self.merge_s_max = 0.0
        self._buf: dict[str, list] = {k: [] for k in FRAME_KEYS}
        self._raw_fh = None
        self._raw_buf = bytearray()
        self._last_flush = 0.0
        self._segment = 0
        self._jobs: queue.Queue = queue.Queue()
        self._writer: threading.Thread | None = None
        self._error: BaseException | None = None
        self._num_sensors: int | None = None
        self.frames_written = 0

    def _open(self) -> None:
        d = self.description
        if d is not None:
            self.meta.setdefault("sites", list(d.sites))
            self.meta.setdefault("rate_hz", float(d.rate_hz))
            self.meta.setdefault("source", dict(d.source))
            self.meta.setdefault("estimator", d.estimator)
        self.meta.setdefault("sites", [])
        self.meta.setdefault("rate_hz", 60.0)
        self.meta["created"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        self._num_sensors = len(self.meta["sites"]) or None
        pdir = parts_dir(self.path)
        if pdir.exists():
            shutil.rmtree(pdir)
        pdir.mkdir(parents=True)
        self._write_main(_empty_frames(self._num_sensors or 0), merged=0)
        if self.raw:
            self._raw_fh = open(raw_path(self.path), "wb")
        self._writer = threading.Thread(target=self._work, name="recorder", daemon=True)
        self._writer.start()
        self._last_flush = time.perf_counter()

    def write_raw(self, data: bytes) -> None:
        if self._raw_fh is not None:
            self._raw_buf += data  # the writer thread writes it: no file I/O on the loop's thread
            if time.perf_counter() - self._last_flush >= self.flush_interval_s:
                self.flush()  # also while no poses come out (during calibration)

    def _write(self, out) -> None:
        if self._error is not None:
            err, self._error = self._error, None
            raise OSError(f"recorder: {err}")
        b = self._buf
        s = out.sample
        n = len(s.site_ids)
        b["seq"].append(out.seq)
        b["device_time_us"].append(out.device_time_us)
        b["host_time_s"].append(out.host_time_s)
        b["arrival_s"].append(out.arrival_s)
        b["filled"].append(out.filled)
        b["quat_wxyz"].append(s.quat_wxyz)
        b["acc_m_s2"].append(s.acc_m_s2)
        b["gyro_rad_s"].append(np.full((n, 3), np.nan) if s.gyro_rad_s is None else s.gyro_rad_s)
        b["status"].append(np.zeros(n, np.uint8) if s.status is None else s.status)
        b["bone_ori"].append(out.bone_ori)
        b["acc_global"].append(out.acc_global)
        if out.pose is None:
            b["local_rot"].append(np.full((24, 3, 3), np.nan, np.float32))
            b["trans"].append(np.full(3, np.nan, np.float32))
        else:
            b["local_rot"].append(out.pose.local_rot)
            b["trans"].append(out.pose.trans)
        if time.perf_counter() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        """Queue the buffered frames as a segment and sync the raw file (non-blocking for the loop)."""
        self._last_flush = time.perf_counter()
        if self._buf["seq"]:
            arrays = {k: np.asarray(v, dtype=_DTYPES.get(k, np.float32)) for k, v in self._buf.items()}
            self._buf = {k: [] for k in FRAME_KEYS}
            self._segment += 1
            self._jobs.put(("segment", self._segment, arrays))
        if self._raw_fh is not None and self._raw_buf:
            data, self._raw_buf = bytes(self._raw_buf), bytearray()
            self._jobs.put(("raw", None, data))

    def _close(self) -> None:
        self.flush()
        self._jobs.put(("final", None, None))
        self._writer.join()
        if self._raw_fh is not None:
            self._raw_fh.close()
            self._raw_fh = None
        if self._error is not None:
            err, self._error = self._error, None
            raise OSError(f"recorder: {err}")

    # -- the writer thread -----------------------------------------------------------------------

    def _work(self) -> None:
        while True:
            kind, index, arrays = self._jobs.get()
            try:
                if kind == "segment":
                    self._store.append(arrays)  # first: a segment that fails to write is still merged
                    atomic_write_bytes(parts_dir(self.path) / f"{index:06d}.npz", _npz_bytes(arrays))
                    self.frames_written += len(arrays["seq"])
                    if self.merge_budget and time.perf_counter() >= self._next_merge:
                        self._merge(index)
                elif kind == "raw":
                    fh = self._raw_fh
                    if fh is not None:
                        fh.write(arrays)
                        fh.flush()
                        os.fsync(fh.fileno())
                elif kind == "final":
                    self._merge(self._segment)
                    shutil.rmtree(parts_dir(self.path), ignore_errors=True)
                    return
            except (OSError, ValueError) as exc:
                self._error = exc
                if kind == "final":
                    return

    def _merge(self, upto: int) -> None:
        """Rewrite ``out.npz`` with every frame so far, then drop the segments it now holds."""
        t0 = time.perf_counter()
        self._write_main(self._store.frames(self._num_sensors or 0), merged=upto)
        for seg in parts_dir(self.path).glob("*.npz"):
            try:
                if int(seg.stem) <= upto:
                    seg.unlink()
            except ValueError:
                pass
        took = time.perf_counter() - t0
        self.merges += 1
        self.merge_s_max = max(self.merge_s_max, took)
        # merging takes at most merge_budget of the writer's time: took / (took + wait) <= budget
        self._next_merge = time.perf_counter() + took * (1.0 / self.merge_budget - 1.0) if self.merge_budget else 0.0

    def _write_main(self, frames: dict, merged: int) -> None:
        arrays = {"format": np.array(RECORDING_FORMAT), "schema_version": np.array(RECORDING_VERSION),
                  "meta": np.array(json.dumps(self._meta_json(), sort_keys=True)),
                  "segments_merged": np.array(merged), **frames}
        # straight into the temp file (no in-memory copy of a file that grows with the capture)
        with atomic_path(self.path) as tmp:
            _save_npz_streaming(tmp, arrays)

    def _meta_json(self) -> dict:
        meta = dict(self.meta)
        cal = self.description.calibration() if self.description is not None else None
        if cal is not None:
            meta["calibration"] = cal.as_json()
        return meta
