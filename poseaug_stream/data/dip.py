"""Read DIP-IMU recordings (``DIP_IMU/s_XX/NN.pkl``) as a motion plus six-sensor IMU data.

File format: a Python 2 pickle (protocol 2, read with ``encoding="latin1"`` through the
restricted unpickler) of a dict with ``imu_ori`` (T, 17, 3, 3) sensor-to-global rotations,
``imu_acc`` (T, 17, 3) accelerations in m/s^2, ``gt`` (T, 72) SMPL axis-angle poses, plus the
``sop``/``sip`` baselines we ignore; 60 Hz, no translation. The sensor order is DIP's
(:data:`DIP_SENSORS`: head, sternum, pelvis, shoulders, upper arms, lower arms, upper legs, lower
legs, hands, feet). Our six sites take sensors 7, 8, 11, 12, 0, 2 (left/right lower arm = the
forearm/wrist strap, left/right lower leg, head, pelvis), TransPose's ``imu_mask = [7, 8, 11, 12,
0, 2]`` in ``process_dipimu`` (Xinyu-Yi/TransPose ``preprocess.py``), which takes ``s_09`` and
``s_10`` as the test split.

Frames and units: DIP calibrates its sensors into the SMPL body frame, which is Y-up: TransPose
rotates AMASS by -90 deg about X "to align AMASS global frame with DIP" and feeds DIP's
``imu_ori``/``imu_acc`` to the network unchanged. ``imu_acc`` is taken as global free
acceleration (gravity removed): TransPose asks for accelerations "in the global frame" with "g
removed" (Xinyu-Yi/TransPose issue #62) and trains on gravity-free synthetic accelerations (the
second difference of vertex positions, as DIP's own ``genSynData.py`` does); so the
:class:`ImuSequence` has ``frame="global"``.

Missing samples: DIP's ``imu_acc``/``imu_ori`` contain NaN frames. Per sensor, NaN runs of up to
``max_gap_frames`` frames are filled: accelerations linearly between the neighbouring valid
frames, orientations by slerp between them, runs at either end by the nearest valid frame.
TransPose fills by four passes of nearest-neighbour copying from each side, i.e. gaps of up to 8
frames, which is our default. A clip that still has NaN (a longer gap, a sensor with no valid
frame, or NaN in ``gt``) is reported with ``logging.warning`` and raises :class:`DipNanError`
(an :class:`InputError`), so a dataset build can count and skip it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.data.resample import slerp_matrices
from poseaug_stream.errors import InputError
from poseaug_stream.data.imu_sequence import ImuSequence
from poseaug_stream.utils.input_files import check_input_file
from poseaug_stream.utils.safe_pickle import safe_load_pickle

log = logging.getLogger(__name__)

DIP_FPS = 60.0
DIP_SENSORS: tuple[str, ...] = (
    "head", "sternum", "pelvis", "lshoulder", "rshoulder", "lupperarm", "rupperarm", "llowerarm",
    "rlowerarm", "lupperleg", "rupperleg", "llowerleg", "rlowerleg", "lhand", "rhand", "lfoot", "rfoot",
)
# our site -> DIP sensor, in our site order (root sensor last)
DIP_SITE_SENSORS: dict[str, str] = {
    "left_forearm": "llowerarm", "right_forearm": "rlowerarm", "left_lower_leg": "llowerleg",
    "right_lower_leg": "rlowerleg", "head": "head", "pelvis": "pelvis",
}
SITES: tuple[str, ...] = tuple(DIP_SITE_SENSORS)
DIP_IMU_MASK: tuple[int, ...] = tuple(DIP_SENSORS.index(s) for s in DIP_SITE_SENSORS.values())  # (7, 8, 11, 12, 0, 2)
DIP_TEST_SUBJECTS: tuple[str, ...] = ("s_09", "s_10")
# DIP's metadata.txt: subject 6 is female, all others male (as quoted in eth-ait/aitviewer's DIP example).
DIP_SUBJECT_GENDER: dict[str, str] = {"s_06": "female"}
# TransPose's fill reaches 4 frames from each side of a gap.
DEFAULT_MAX_GAP_FRAMES = 8


class DipNanError(InputError):
    """A DIP clip whose IMU or pose data still holds NaN after gap filling (callers skip it)."""


@dataclass
class DipSequence:
    """One DIP-IMU clip.

    Attributes:
        motion: ground-truth SMPL motion at 60 Hz, zero translation (DIP records none).
        imu: the six sensors in :data:`SITES` order, ``frame="global"`` (free acceleration, m/s^2).
        filled: (T, 6) bool, True where a sensor's orientation or acceleration was gap-filled.
    """

    motion: MotionSequence
    imu: ImuSequence
    filled: np.ndarray


def _load(path: Path) -> dict:
    data = safe_load_pickle(check_input_file(path), encoding="latin1")
    if not isinstance(data, dict):
        raise InputError(path, None, f"expected a dict of arrays, got {type(data).__name__}")
    return data


def _array(data: dict, path: Path, key: str, tail: tuple[int, ...]) -> np.ndarray:
    if key not in data:
        raise InputError(path, key, "missing field")
    arr = data[key]
    if not isinstance(arr, np.ndarray) or not (np.issubdtype(arr.dtype, np.number)):
        raise InputError(path, key, f"must be a numeric array, got {type(arr).__name__}")
    if arr.ndim != 1 + len(tail) or arr.shape[1:] != tail:
        raise InputError(path, key, f"must be (T, {', '.join(map(str, tail))}), got {arr.shape}")
    return arr.astype(np.float64)


def _subject(path: Path) -> str:
    return path.parent.name


def _motion(gt: np.ndarray, path: Path) -> MotionSequence:
    if not np.isfinite(gt).all():
        bad = int((~np.isfinite(gt)).any(axis=1).sum())
        msg = f"{bad} frames of the ground-truth pose are NaN"
        log.warning("%s: %s; skipping the clip", path, msg)
        raise DipNanError(path, "gt", msg)
    t = gt.shape[0]
    return MotionSequence(
        rotations=axis_angle_to_matrix(gt.reshape(t, 24, 3)), trans_m=np.zeros((t, 3)), fps=DIP_FPS,
        gender=DIP_SUBJECT_GENDER.get(_subject(path), "male"), name=f"{_subject(path)}/{path.stem}",
        source=f"dip:{path}",
    )


def _runs(bad: np.ndarray) -> np.ndarray:
    """Length of the NaN run each frame belongs to (0 for valid frames), for a (T,) mask."""
    t = bad.shape[0]
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    out = np.zeros(t, dtype=np.int64)
    for a, b in zip(starts, stops):  # few runs per sensor; loop over runs, not frames
        out[a:b] = b - a
    return out


def _neighbours(valid_idx: np.ndarray, bad_idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Previous/next valid frame of each bad frame and the fraction between them (edges: nearest)."""
    k = np.searchsorted(valid_idx, bad_idx)
    prev = valid_idx[np.clip(k - 1, 0, len(valid_idx) - 1)]
    nxt = valid_idx[np.clip(k, 0, len(valid_idx) - 1)]
    span = (nxt - prev).astype(np.float64)
    frac = np.where(span > 0, (bad_idx - prev) / np.where(span > 0, span, 1.0), 0.0)
    return prev, nxt, np.clip(frac, 0.0, 1.0)


def fill_nan_gaps(
    ori: np.ndarray, acc: np.ndarray, max_gap_frames: int | None = DEFAULT_MAX_GAP_FRAMES
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fill NaN frames of (T, S, 3, 3) orientations and (T, S, 3) accelerations per sensor.

    Runs of at most ``max_gap_frames`` NaN frames (``None``: any length) are filled: slerp /
    linear interpolation between the neighbouring valid frames, the nearest valid frame at the
    ends. Longer runs and sensors without any valid frame stay NaN. Returns copies of ``ori``,
    ``acc`` and a (T, S) bool mask of the frames that were filled.
    """
    ori, acc = ori.copy(), acc.copy()
    t, s = acc.shape[:2]
    filled = np.zeros((t, s), dtype=bool)
    for values, bad_all, interp in (
        (ori, ~np.isfinite(ori).all(axis=(-1, -2)), "slerp"),
        (acc, ~np.isfinite(acc).all(axis=-1), "linear"),
    ):
        for j in range(s):
            bad = bad_all[:, j]
            valid_idx = np.flatnonzero(~bad)
            if not bad.any() or valid_idx.size == 0:
                continue
            fillable = bad if max_gap_frames is None else bad & (_runs(bad) <= max_gap_frames)
            bad_idx = np.flatnonzero(fillable)
            if bad_idx.size == 0:
                continue
            prev, nxt, frac = _neighbours(valid_idx, bad_idx)
            v = values[:, j]
            if interp == "slerp":
                v[bad_idx] = slerp_matrices(v[prev], v[nxt], frac)
            else:
                v[bad_idx] = v[prev] + frac[:, None] * (v[nxt] - v[prev])
            filled[bad_idx, j] = True
    return ori, acc, filled


def read_dip(
    path: str | Path, *, max_gap_frames: int | None = DEFAULT_MAX_GAP_FRAMES, trim_frames: int = 0
) -> DipSequence:
    """Read one DIP-IMU ``.pkl`` as ground-truth motion + six IMUs at 60 Hz, NaN gaps filled.

    ``trim_frames`` drops that many frames at each end after filling (TransPose's evaluation
    uses 6). Raises :class:`InputError` for unreadable files or bad fields and
    :class:`DipNanError` (logged as a warning) for clips that still hold NaN.
    """
    path = Path(path)
    data = _load(path)
    ori = _array(data, path, "imu_ori", (len(DIP_SENSORS), 3, 3))[:, list(DIP_IMU_MASK)]
    acc = _array(data, path, "imu_acc", (len(DIP_SENSORS), 3))[:, list(DIP_IMU_MASK)]
    gt = _array(data, path, "gt", (72,))
    n = min(len(ori), len(acc), len(gt))
    if not (len(ori) == len(acc) == len(gt)):
        log.warning("%s: imu_ori/imu_acc/gt have %d/%d/%d frames; using the first %d",
                    path, len(ori), len(acc), len(gt), n)
    if n == 0:
        raise InputError(path, None, "has no frames")
    if trim_frames < 0 or n - 2 * trim_frames <= 0:
        raise InputError(path, None, f"{n} frames cannot be trimmed by {trim_frames} at each end")
    ori, acc, filled = fill_nan_gaps(ori[:n], acc[:n], max_gap_frames)
    sl = slice(trim_frames, n - trim_frames)
    ori, acc, filled, gt = ori[sl], acc[sl], filled[sl], gt[:n][sl]
    for key, arr, axes in (("imu_ori", ori, (-1, -2)), ("imu_acc", acc, (-1,))):
        bad = ~np.isfinite(arr).all(axis=axes)
        if bad.any():
            sensors = [SITES[j] for j in np.flatnonzero(bad.any(axis=0))]
            msg = (f"{int(bad.sum())} sensor frames still NaN after filling gaps of up to "
                   f"{max_gap_frames} frames (sensors: {', '.join(sensors)})")
            log.warning("%s: %s: %s; skipping the clip", path, key, msg)
            raise DipNanError(path, key, msg)
    if filled.any():
        log.info("%s: filled %d NaN sensor frames", path, int(filled.sum()))
    motion = _motion(gt, path)
    imu = ImuSequence(ori=ori, acc_m_s2=acc, fps=DIP_FPS, frame="global", sites=SITES,
                      name=motion.name, source=motion.source)
    return DipSequence(motion=motion, imu=imu, filled=filled)


def read_dip_motion(path: str | Path, **_: Any) -> MotionSequence:
    """The ground-truth motion of a DIP-IMU ``.pkl`` (60 Hz, zero translation); the IMU data is not checked."""
    path = Path(path)
    return _motion(_array(_load(path), path, "gt", (72,)), path)


def find_dip_test_split(dip_dir: str | Path) -> list[Path]:
    """The ``.pkl`` files of the DIP-IMU test subjects (``s_09``, ``s_10``), sorted.

    ``dip_dir`` is the folder holding ``s_01`` ... ``s_10``, or a parent of it as unpacked from
    the download (``DIP_IMU_and_Others/DIP_IMU[/DIP_IMU]``). Raises :class:`InputError` when no
    test subject folder is found.
    """
    dip_dir = Path(dip_dir)
    for base in (dip_dir, dip_dir / "DIP_IMU", dip_dir / "DIP_IMU" / "DIP_IMU"):
        subjects = [base / s for s in DIP_TEST_SUBJECTS if (base / s).is_dir()]
        if subjects:
            if len(subjects) < len(DIP_TEST_SUBJECTS):
                log.warning("%s: only %s of the test subjects %s found", base,
                            [p.name for p in subjects], DIP_TEST_SUBJECTS)
            return [f for subj in subjects for f in sorted(subj.glob("*.pkl"))]
    raise InputError(dip_dir, None, f"no DIP-IMU test subject folders {DIP_TEST_SUBJECTS} found")


__all__ = [
    "DIP_IMU_MASK", "DIP_SENSORS", "DIP_SITE_SENSORS", "DIP_TEST_SUBJECTS", "DipNanError", "DipSequence",
    "SITES", "fill_nan_gaps", "find_dip_test_split", "read_dip", "read_dip_motion",
]
