"""Training data for TransPose: per-sequence virtual IMUs and targets, noise, windows, batches.

For every motion file (any dataset directory: generated, BVH-derived, AMASS, augmented) we
synthesise the six virtual IMUs (global frame: sensor-to-world orientations and global free
acceleration, :func:`poseaug_stream.imu.synth.synthesize_imu`) and the stage targets from
forward kinematics (see :mod:`poseaug_stream.mocap.model` for their frames):

- ``leaf`` (T, 15), ``full`` (T, 69): ``R_root^T (p_j - p_root)`` in metres;
- ``rot6d`` (T, 90): 6D of ``R_root^T G_j`` for the reduced joints;
- ``contact`` (T, 2) in {0, 1}: the motion's ``extras["foot_contact"]`` when it has one (generated
  motion), else TransPose's label: a toe joint moving less than 0.008 m per frame (60 Hz);
- ``velocity`` (T, 3): root displacement per frame in the root frame times ``fps / vel_scale``
  (frame 0 copies frame 1).

The clean IMU and the targets are computed once per file and can be cached on disk
(``cache_dir``, one ``.npz`` per file keyed by its path, size, mtime and :data:`FEATURE_VERSION`).
The network input is made per epoch: optional sensor noise
(:func:`poseaug_stream.imu.noise.add_imu_noise`, a new seed per epoch and file), then
:func:`~poseaug_stream.imu.transpose_input.transpose_input`.
"""

from __future__ import annotations

import hashlib
import logging
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Sequence

import numpy as np

from poseaug_stream.data.motion import MotionSequence, load_motion
from poseaug_stream.errors import InputError
from poseaug_stream.imu.noise import NoiseConfig, add_imu_noise
from poseaug_stream.data.imu_sequence import ImuSequence
from poseaug_stream.imu.sites import site_names
from poseaug_stream.imu.synth import synthesize_imu
from poseaug_stream.imu.transpose_input import transpose_input
from poseaug_stream.body.joint_sets import FOOT_JOINTS, LEAF_JOINTS, REDUCED_JOINTS
from poseaug_stream.utils.atomic import atomic_savez

log = logging.getLogger(__name__)

FEATURE_VERSION = 1
MODEL_FPS = 60.0
# TransPose labels a foot as in contact when it moves less than this per frame at 60 Hz.
CONTACT_SPEED_M_PER_FRAME = 0.008
# TransPose's vel_scale: Trans-B2 learns velocity / 3 (m/s), near unit range.
VEL_SCALE = 3.0
TARGET_NAMES = ("leaf", "full", "rot6d", "contact", "velocity")


@dataclass
class SequenceFeatures:
    """Clean virtual IMU (float32) and stage targets of one sequence at 60 Hz.

    Attributes:
        name: the motion's name.
        ori: (T, 6, 3, 3) sensor-to-global rotations; acc: (T, 6, 3) global free acceleration, m/s^2.
        leaf, full, rot6d, contact, velocity: targets (see the module docstring).
        local_rot: optional (T, 24, 3, 3) ground-truth local rotations (kept for validation).
    """

    name: str
    ori: np.ndarray
    acc: np.ndarray
    leaf: np.ndarray
    full: np.ndarray
    rot6d: np.ndarray
    contact: np.ndarray
    velocity: np.ndarray
    local_rot: np.ndarray | None = None

    @property
    def num_frames(self) -> int:
        return int(self.ori.shape[0])

    def imu(self) -> ImuSequence:
        return ImuSequence(ori=self.ori, acc_m_s2=self.acc, fps=MODEL_FPS, frame="global",
                           sites=site_names(), name=self.name)


def contact_labels(motion: MotionSequence, joints_m: np.ndarray) -> np.ndarray:
    """(T, 2) float [left, right] contact: ``extras["foot_contact"]`` if present, else toe speed
    below :data:`CONTACT_SPEED_M_PER_FRAME` (scaled to the motion's rate)."""
    fc = motion.extras.get("foot_contact")
    if fc is not None and np.asarray(fc).shape == (motion.num_frames, 2):
        return np.asarray(fc, dtype=np.float32)
    feet = joints_m[:, list(FOOT_JOINTS)]
    speed = np.zeros(feet.shape[:2])
    speed[1:] = np.linalg.norm(feet[1:] - feet[:-1], axis=-1)
    if len(speed) > 1:
        speed[0] = speed[1]
    return (speed * motion.fps / MODEL_FPS < CONTACT_SPEED_M_PER_FRAME).astype(np.float32)


def motion_targets(motion: MotionSequence, vel_scale: float = VEL_SCALE) -> dict[str, np.ndarray]:
    """The stage targets of a motion (float32), see the module docstring."""
    glob, joints = motion.forward_kinematics()
    root_t = np.swapaxes(glob[:, 0], -1, -2)  # (T, 3, 3) R_root^T
    rel = joints - joints[:, :1]
    t = motion.num_frames

    def in_root(v: np.ndarray) -> np.ndarray:
        return np.einsum("tij,tkj->tki", root_t, v)

    leaf = in_root(rel[:, list(LEAF_JOINTS)]).reshape(t, -1)
    full = in_root(rel[:, 1:]).reshape(t, -1)
    rrel = root_t[:, None] @ glob[:, list(REDUCED_JOINTS)]  # (T, 15, 3, 3)
    rot6d = np.concatenate([rrel[..., :, 0], rrel[..., :, 1]], axis=-1).reshape(t, -1)
    disp = np.zeros((t, 3))
    disp[1:] = joints[1:, 0] - joints[:-1, 0]
    if t > 1:
        disp[0] = disp[1]
    velocity = np.einsum("tij,tj->ti", root_t, disp) * (motion.fps / vel_scale)
    out = {"leaf": leaf, "full": full, "rot6d": rot6d, "contact": contact_labels(motion, joints), "velocity": velocity}
    return {k: v.astype(np.float32) for k, v in out.items()}


def prepare_sequence(motion: MotionSequence, keep_pose: bool = False) -> SequenceFeatures:
    """Virtual IMU + targets of ``motion`` (resampled to 60 Hz when it has another rate)."""
    if abs(motion.fps - MODEL_FPS) > 1e-6:
        from poseaug_stream.data.resample import resample_motion

        motion = resample_motion(motion, MODEL_FPS)
    if motion.num_frames < 3:
        raise InputError(motion.name or None, "rotations", f"needs at least 3 frames, got {motion.num_frames}")
    imu = synthesize_imu(motion, frame="global")
    tg = motion_targets(motion)
    return SequenceFeatures(
        name=motion.name, ori=imu.ori.astype(np.float32), acc=imu.acc_m_s2.astype(np.float32), **tg,
        local_rot=motion.rotations.astype(np.float32) if keep_pose else None)


def _cache_key(path: Path) -> str:
    st = path.stat()
    text = f"{FEATURE_VERSION}:{path.resolve()}:{st.st_size}:{st.st_mtime_ns}"
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def load_features(path: str | Path, cache_dir: str | Path | None = None, keep_pose: bool = False) -> SequenceFeatures:
    """:func:`prepare_sequence` of a motion file, through the on-disk cache when ``cache_dir`` is set."""
    path = Path(path)
    cached = None if cache_dir is None else Path(cache_dir) / f"{_cache_key(path)}.npz"
    if cached is not None and cached.is_file():
        try:
            with np.load(cached, allow_pickle=False) as data:
                arrays = {f.name: (data[f.name] if f.name in data.files else None) for f in fields(SequenceFeatures)}
            arrays["name"] = str(arrays["name"])
            if keep_pose and arrays["local_rot"] is None:
                raise KeyError("local_rot")
            if not keep_pose:
                arrays["local_rot"] = None
            return SequenceFeatures(**arrays)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
            log.warning("ignoring unreadable cache file %s (%s)", cached, exc)
    feats = prepare_sequence(load_motion(path), keep_pose=True)
    if cached is not None:
        arrays = {f.name: getattr(feats, f.name) for f in fields(SequenceFeatures)}
        arrays["name"] = np.array(feats.name)
        atomic_savez(cached, compress=False, **arrays)
    if not keep_pose:
        feats.local_rot = None
    return feats


def network_input(feats: SequenceFeatures, noise: NoiseConfig | None = None, seed: int = 0) -> np.ndarray:
    """(T, 72) float32 TransPose input of ``feats``, with sensor noise drawn from ``seed`` if given."""
    if noise is None or noise.is_zero:
        ori, acc = feats.ori, feats.acc
    else:
        noisy = add_imu_noise(feats.imu(), noise, seed=seed)
        ori, acc = noisy.ori, noisy.acc_m_s2
    return transpose_input(ori, acc).astype(np.float32)


# ---------------------------------------------------------------------------------------------
# Windows and batches


@dataclass(frozen=True)
class Window:
    """Frames ``start:start + length`` of sequence ``seq``."""

    seq: int
    start: int
    length: int


def cut_windows(lengths: list[int], window: int, rng: np.random.Generator | None) -> list[Window]:
    """Cover every sequence with windows of exactly ``window`` frames (so no window is padded
    and bidirectional stages never see padding), at a random phase per sequence (``rng``; None:
    phase 0); the first and last windows are aligned to the sequence ends, overlapping their
    neighbours. A sequence shorter than ``window`` is one (padded) window of its own."""
    out = []
    for i, n in enumerate(lengths):
        if n <= window:
            out.append(Window(i, 0, n))
            continue
        off = 0 if rng is None else int(rng.integers(0, window))
        starts = list(range(off, n - window + 1, window))
        if not starts or starts[0] > 0:
            starts.insert(0, 0)
        if starts[-1] + window < n:
            starts.append(n - window)
        out.extend(Window(i, a, window) for a in starts)
    return out


def collate(windows: list[Window], arrays: dict[str, Sequence[np.ndarray]], window: int) -> dict[str, np.ndarray]:
    """Stack ``windows`` of every per-sequence array in ``arrays`` (indexed by ``Window.seq``) into
    (B, window, ...) float32 arrays, zero-padded, plus ``mask`` (B, window) with 1 on real frames."""
    b = len(windows)
    if b == 0:
        raise ValueError("no windows to collate")
    first = windows[0].seq
    out = {k: np.zeros((b, window) + v[first].shape[1:], dtype=np.float32) for k, v in arrays.items()}
    mask = np.zeros((b, window), dtype=np.float32)
    for i, w in enumerate(windows):
        for k, v in arrays.items():
            out[k][i, :w.length] = v[w.seq][w.start:w.start + w.length]
        mask[i, :w.length] = 1.0
    out["mask"] = mask
    return out
