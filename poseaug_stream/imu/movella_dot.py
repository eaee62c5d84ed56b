"""Movella (Xsens) DOT CSV exports -> our IMU sequence, for replay, calibration and evaluation.

The Movella DOT app exports one CSV per sensor. What the file holds (the DOT SDK's logger and
the DOT user manual, XD0502P, sections 4.1-4.2):

- metadata lines before the column row, each ``Key:,value`` padded with commas: ``sep=,``,
  ``DeviceTag:``, ``FirmwareVersion:``, ``AppVersion:``, optionally ``SyncStatus:`` (``Synced`` /
  ``Un-synced``), ``OutputRate:`` (e.g. ``60Hz``), ``FilterProfile:``, then ``Measurement Mode:``,
  ``StartTime:``, a copyright line and an empty line;
- the column row, e.g. ``PacketCounter,SampleTimeFine,Quat_W,Quat_X,Quat_Y,Quat_Z,FreeAcc_X,
  FreeAcc_Y,FreeAcc_Z[,Status]`` (a ``Label`` column may come first), then one row per sample,
  values separated by ``", "``;
- ``PacketCounter``: +1 per generated packet (a gap is a dropped packet), wraps at 2^32;
  ``SampleTimeFine``: the sensor's 1 MHz clock (us) since power-on, uint32, wraps at 2^32 us
  (~71.6 min); synchronised sensors (``SyncStatus: Synced``) share its time base;
- ``Quat_W..Z``: orientation of the sensor frame S in the local earth frame L, wxyz; L is
  East-North-Up (x magnetic East, y magnetic North, z up);
- ``FreeAcc_X..Z``: acceleration in L with gravity removed, m/s^2.

This project is Y up: L is turned to ``Y = (East, Up, South)`` (:data:`R_YUP_FROM_ENU`; right-handed:
East x Up = South), so the sequence is ``frame="global"`` (free acceleration, Y up) with ``ori`` =
``R_YL R_LS``. Its heading is magnetic, not the body's: the live calibration (or a heading reset)
turns it onto the body, as for any suit. Sensors are aligned on SampleTimeFine (or on their first
samples, ``align="start"``, for unsynchronised ones), resampled onto one uniform grid over the
time all of them cover (quaternions slerped, accelerations interpolated linearly), so dropped
packets and different lengths are handled; a gap longer than ``max_gap_s`` is refused.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poseaug_stream.body.rotations import quat_wxyz_to_matrix
from poseaug_stream.errors import InputError
from poseaug_stream.data.imu_sequence import ImuSequence
from poseaug_stream.imu.sites import site_names
from poseaug_stream.utils.input_files import read_input_text

log = logging.getLogger(__name__)

COLUMNS = ("PacketCounter", "SampleTimeFine", "Quat_W", "Quat_X", "Quat_Y", "Quat_Z", "FreeAcc_X", "FreeAcc_Y",
           "FreeAcc_Z")
WRAP = 1 << 32  # PacketCounter and SampleTimeFine are uint32
#: ENU (x East, y North, z Up) -> this project's Y-up frame (x East, y Up, z South).
R_YUP_FROM_ENU = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
# A DOT streams at 1..120 Hz; a larger file is not one recording of one sensor.
_MAX_BYTES = 512 << 20
ALIGN_MODES = ("time", "start")


@dataclass(frozen=True)
class DotRecording:
    """One sensor's export. ``time_us`` and ``packet`` are unwrapped (int64, increasing);
    ``quat_wxyz`` (N, 4) unit, S -> L (ENU); ``free_acc_enu_m_s2`` (N, 3) in L."""

    path: Path
    tag: str
    synced: bool | None
    rate_hz: float | None
    packet: np.ndarray
    time_us: np.ndarray
    quat_wxyz: np.ndarray
    free_acc_enu_m_s2: np.ndarray

    @property
    def dropped(self) -> int:
        """Packets missing between the first and the last (PacketCounter gaps)."""
        return int(self.packet[-1] - self.packet[0] + 1 - len(self.packet))


def _unwrap(values: np.ndarray) -> np.ndarray:
    """uint32 counter -> int64 that keeps increasing across wraps (a step back of more than half
    the range is a wrap)."""
    v = values.astype(np.int64)
    steps = np.diff(v)
    wraps = np.concatenate([[0], np.cumsum(steps < -(WRAP // 2))])
    return v + wraps * WRAP


def _meta(lines: list[str]) -> dict[str, str]:
    out = {}
    for line in lines:
        cells = [c.strip() for c in line.split(",")]
        if cells and cells[0].endswith(":"):
            out[cells[0][:-1].strip()] = cells[1] if len(cells) > 1 else ""
    return out


def read_dot_csv(path: str | Path) -> DotRecording:
    """Parse one DOT export (module docstring); InputError names the file, column and line."""
    path = Path(path)
    lines = read_input_text(path, _MAX_BYTES).splitlines()
    # the column row: "PacketCounter" first, or second after a "Label" column
    header_at = next((i for i, line in enumerate(lines)
                      if "PacketCounter" in [c.strip() for c in line.split(",")[:2]]), None)
    if header_at is None:
        raise InputError(path, "PacketCounter", "no column row (a Movella DOT export has 'PacketCounter,"
                                                "SampleTimeFine,Quat_W,...' after its metadata lines)")
    names = [c.strip() for c in lines[header_at].split(",")]
    for col in COLUMNS:
        if col not in names:
            euler = col.startswith("Quat") and "Euler_X" in names
            hint = " (exported with Euler angles: export quaternions)" if euler else ""
            raise InputError(path, col, f"missing column{hint}; the file has {','.join(n for n in names if n)}")
    idx = [names.index(c) for c in COLUMNS]
    rows, line_no = [], []
    for n, line in enumerate(lines[header_at + 1:], start=header_at + 2):
        if not line.strip():
            continue
        line_no.append(n)
        cells = line.split(",")
        if len(cells) <= max(idx):
            raise InputError(path, COLUMNS[int(np.argmax(np.array(idx) >= len(cells)))],
                             f"line {n} has {len(cells)} of {len(names)} columns (truncated file?)")
        try:
            rows.append([float(cells[i]) for i in idx])
        except ValueError:
            bad = next(i for i in idx if not _is_number(cells[i]))
            raise InputError(path, names[bad], f"line {n}: {cells[bad].strip()[:30]!r} is not a number") from None
    if len(rows) < 2:
        raise InputError(path, "PacketCounter", f"{len(rows)} data rows: need at least 2")
    data = np.array(rows)

    def fail(col: str, bad: np.ndarray, reason: str, offset: int = 0):
        raise InputError(path, col, f"line {line_no[int(np.argmax(bad)) + offset]}: {reason}")

    for j, col in enumerate(COLUMNS):
        if not np.isfinite(data[:, j]).all():
            fail(col, ~np.isfinite(data[:, j]), "not a finite number")
    for j, col in enumerate(COLUMNS[:2]):
        c = data[:, j]
        bad = (c < 0) | (c >= WRAP) | (c != np.round(c))
        if bad.any():
            fail(col, bad, "must be an unsigned 32-bit integer")
    packet, time_us = _unwrap(data[:, 0]), _unwrap(data[:, 1])
    for col, c in (("PacketCounter", packet), ("SampleTimeFine", time_us)):
        if (np.diff(c) <= 0).any():
            fail(col, np.diff(c) <= 0, "does not increase (duplicated or reordered rows)", offset=1)
    quat = data[:, 2:6]
    norm = np.linalg.norm(quat, axis=1)
    if (np.abs(norm - 1.0) > 0.05).any():  # as the live loop's limit (stream/sample_check.py)
        k = int(np.argmax(np.abs(norm - 1.0) > 0.05))
        fail("Quat_W", np.arange(len(norm)) == k, f"quaternion norm {norm[k]:.3g} is not 1")
    meta = _meta(lines[:header_at])
    rate = re.match(r"\s*([0-9.]+)\s*Hz", meta.get("OutputRate", ""))
    sync = meta.get("SyncStatus")
    return DotRecording(path, meta.get("DeviceTag", ""), None if sync is None else sync.lower() == "synced",
                        float(rate.group(1)) if rate and float(rate.group(1)) > 0 else None, packet, time_us,
                        quat / norm[:, None], data[:, 6:9])


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _slerp(q0: np.ndarray, q1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(N, 4) x2 unit quaternions, (N,) weights -> (N, 4) slerp on the shorter arc."""
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    small = theta < 1e-6
    s = np.where(small, 1.0, np.sin(theta))
    a = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / s)
    b = np.where(small, w, np.sin(w * theta) / s)
    q = a[:, None] * q0 + b[:, None] * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _resample(rec: DotRecording, t_us: np.ndarray, grid_us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    i = np.clip(np.searchsorted(t_us, grid_us, side="right") - 1, 0, len(t_us) - 2)
    w = np.clip((grid_us - t_us[i]) / (t_us[i + 1] - t_us[i]), 0.0, 1.0)
    quat = _slerp(rec.quat_wxyz[i], rec.quat_wxyz[i + 1], w)
    acc = rec.free_acc_enu_m_s2[i] * (1 - w)[:, None] + rec.free_acc_enu_m_s2[i + 1] * w[:, None]
    return quat, acc


def dot_to_imu(recordings: dict[str, DotRecording], fps: float | None = None, align: str = "time",
               max_gap_s: float = 1.0, name: str = "movella_dot") -> ImuSequence:
    """Per-site recordings -> one ``frame="global"`` ImuSequence (Y up, module docstring), in the
    project's site order, at ``fps`` (default: the files' OutputRate, else their median rate)."""
    known = site_names()
    if not recordings:
        raise InputError(None, "sensor", "no sensor given")
    for site in recordings:
        if site not in known:
            raise InputError(None, "sensor", f"unknown site {site!r}; sites: {', '.join(known)}")
    if align not in ALIGN_MODES:
        raise InputError(None, "align", f"must be one of {ALIGN_MODES}, got {align!r}")
    sites = tuple(s for s in known if s in recordings)
    recs = [recordings[s] for s in sites]
    if align == "time":
        unsynced = [r.path.name for r in recs if r.synced is False]
        if len(recs) > 1 and unsynced:
            raise InputError(next(r.path for r in recs if r.synced is False), "SyncStatus",
                             f"{', '.join(unsynced)} say{'s' if len(unsynced) == 1 else ''} Un-synced: their "
                             "SampleTimeFine clocks are not shared; "
                             "synchronise the sensors in the DOT app, or align on the first samples (--align start)")
    # one time base: each clock taken modulo 2^32 to the wrap nearest the first sensor's start
    ref = recs[0].time_us[0]
    times = []
    for r in recs:
        if align == "start":
            t = r.time_us - r.time_us[0]
        else:
            t = r.time_us - round((r.time_us[0] - ref) / WRAP) * WRAP - ref
        times.append(t.astype(np.float64))
    for r, t in zip(recs, times):
        gap = np.diff(t).max() * 1e-6
        if gap > max_gap_s:
            k = int(np.argmax(np.diff(t)))
            raise InputError(r.path, "SampleTimeFine", f"a gap of {gap:.2f} s after packet {r.packet[k] % WRAP} "
                                                       f"(longer than {max_gap_s:g} s: not filled)")
    rate = fps or next((r.rate_hz for r in recs if r.rate_hz), None) or float(
        np.median([1e6 / np.median(np.diff(t)) for t in times]))
    if not (math.isfinite(rate) and 0 < rate <= 1000):
        raise InputError(recs[0].path, "OutputRate", f"rate must be in (0, 1000] Hz, got {rate}")
    start, stop = max(t[0] for t in times), min(t[-1] for t in times)
    if stop <= start:
        raise InputError(None, "SampleTimeFine", "the sensors' recordings do not overlap in time "
                                                 "(not synchronised? try --align start)")
    grid = start + np.arange(int(math.floor((stop - start) * rate / 1e6)) + 1) * (1e6 / rate)
    if len(grid) < 3:
        raise InputError(None, "SampleTimeFine", f"the recordings overlap for {(stop - start) * 1e-6:.3f} s only")
    quats, accs = zip(*(_resample(r, t, grid) for r, t in zip(recs, times)))
    ori = np.einsum("ij,tsjk->tsik", R_YUP_FROM_ENU, quat_wxyz_to_matrix(np.stack(quats, axis=1)))
    acc = np.einsum("ij,tsj->tsi", R_YUP_FROM_ENU, np.stack(accs, axis=1))
    for s, r in zip(sites, recs):
        if r.dropped:
            log.info("%s (%s): %d dropped packets interpolated", r.path, s, r.dropped)
    return ImuSequence(ori=ori, acc_m_s2=acc, fps=rate, frame="global", sites=sites, name=name,
                       source="movella_dot:" + ",".join(f"{s}={r.path.name}" for s, r in zip(sites, recs)))
