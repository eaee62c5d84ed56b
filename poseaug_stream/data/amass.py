"""Read AMASS ``*_poses.npz`` files into a Y-up SMPL-24 :class:`MotionSequence`.

AMASS keys: ``poses`` (T, D) float64 axis-angle, ``trans`` (T, 3) metres, ``betas`` (16,) or (10,),
``gender`` (0-d unicode or bytes array), and the rate as ``mocap_framerate`` (SMPL+H releases) or
``mocap_frame_rate`` (SMPL-X releases). The file is opened with ``allow_pickle=False``.

Joint mapping (a table, :data:`AMASS_TO_SMPL24`, keyed by the pose width): SMPL-24 joints 0..21
are the body joints every model shares. SMPL's two hand joints 22/23 (left/right hand) become
the first finger joint of each hand, the index-finger base, the closest match to SMPL's hand
joint: SMPL-H (D = 156, 52 joints: 22..36 left hand, 37..51 right hand) uses joints 22 and 37;
SMPL-X (D = 165, 55 joints: 22 jaw, 23/24 eyes, 25..39 left hand, 40..54 right hand) uses 25 and
40; SMPL (D = 72) is taken as it is. This is the convention of TransPose / PIP / PoseAugment:
TransPose's ``preprocess.py`` (``process_amass``, Xinyu-Yi/TransPose) views ``poses`` as (N, 52, 3),
sets ``pose[:, 23] = pose[:, 37]  # right hand`` and keeps ``pose[:, :24]``, i.e. ``poses[:, :72]``
with ``poses[:, 69:72] = poses[:, 111:114]``.

World frame: AMASS is Z-up, we are Y-up. The fixed world rotation ``R_W`` = [[1, 0, 0],
[0, 0, 1], [0, -1, 0]] (-90 deg about X: x stays, y <- z, z <- -y; the ``amass_rot`` TransPose
applies "to align AMASS global frame with DIP") is applied to the root orientation,
``R_root' = R_W @ R_root``. SMPL rotates the body about the root joint, which sits at
``trans + J0`` (J0 = rest root joint), so every body point is ``R_root (x - J0) + J0 + trans``;
rotating the world about the origin and solving for the new translation gives
``trans' = R_W @ (trans + J0) - J0``, with J0 the root rest joint of the body this motion is
played on (:meth:`MotionSequence.skeleton`, or the real SMPL model's joints when ``smpl_model``
is given). TransPose uses ``trans' = R_W @ trans``, which shifts the body by ``(I - R_W) J0``
(about 0.3 m for the mean body) relative to the exact transform; joint positions here equal
``R_W`` applied to the positions computed in the Z-up frame.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.data.motion import MAX_FPS, MotionSequence
from poseaug_stream.errors import InputError
from poseaug_stream.utils.npz import npz_field, open_npz

log = logging.getLogger(__name__)

# AMASS world (Z up) -> our world (Y up).
R_ZUP_TO_YUP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

# pose width -> (body model, source joint of each SMPL-24 joint)
AMASS_TO_SMPL24: dict[int, tuple[str, tuple[int, ...]]] = {
    72: ("smpl", tuple(range(24))),
    156: ("smplh", tuple(range(22)) + (22, 37)),   # left_index1, right_index1 (TransPose: pose[:, 23] = pose[:, 37])
    165: ("smplx", tuple(range(22)) + (25, 40)),   # after jaw 22 and eyes 23/24
}
FRAME_RATE_KEYS = ("mocap_framerate", "mocap_frame_rate")
GENDERS = ("neutral", "male", "female")


def _get(data: Any, path: Path, key: str) -> np.ndarray:
    if key not in data.files:
        hint = " (AMASS shape.npz files hold only the body shape)" if key == "poses" else ""
        raise InputError(path, key, f"missing field{hint}")
    return npz_field(data, path, key)


def _float_array(data: Any, path: Path, key: str, shape_ok, expect: str) -> np.ndarray:
    arr = _get(data, path, key)
    if not np.issubdtype(arr.dtype, np.number):
        raise InputError(path, key, f"must be numeric, got dtype {arr.dtype}")
    if not shape_ok(arr.shape):
        raise InputError(path, key, f"must be {expect}, got {arr.shape}")
    arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        raise InputError(path, key, "contains NaN or Inf")
    return arr


def _gender(data: Any, path: Path) -> str:
    if "gender" not in data.files:
        log.warning("%s: no gender field, using the neutral body", path)
        return "neutral"
    raw = _get(data, path, "gender")
    value = raw.item() if raw.size == 1 else raw
    if isinstance(value, bytes):
        value = value.decode("latin-1")
    g = str(value).strip().lower()
    if g not in GENDERS:
        raise InputError(path, "gender", f"must be one of {GENDERS}, got {g[:40]!r}")
    return g


def _frame_rate(data: Any, path: Path) -> float:
    for key in FRAME_RATE_KEYS:
        if key in data.files:
            fps = _get(data, path, key)
            if fps.size != 1 or not np.issubdtype(fps.dtype, np.number):
                raise InputError(path, key, f"must be a number, got {fps!r}")
            fps = float(fps.reshape(()))
            if not (np.isfinite(fps) and 0 < fps <= MAX_FPS):
                raise InputError(path, key, f"must be positive and at most {MAX_FPS:g} Hz, got {fps}")
            return fps
    raise InputError(path, FRAME_RATE_KEYS[0], f"missing field (looked for {' or '.join(FRAME_RATE_KEYS)})")


def zup_to_yup(root_rot: np.ndarray, trans_m: np.ndarray, root_rest_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Move an SMPL root from the AMASS Z-up world to the Y-up world.

    ``root_rot`` (T, 3, 3) root orientations, ``trans_m`` (T, 3) SMPL translations (metres),
    ``root_rest_m`` (3,) the rest root joint J0. Returns ``R_W @ root_rot`` and
    ``R_W @ (trans + J0) - J0`` (see the module docstring for the derivation).
    """
    j0 = np.asarray(root_rest_m, dtype=np.float64)
    return R_ZUP_TO_YUP @ root_rot, (trans_m + j0) @ R_ZUP_TO_YUP.T - j0


def read_amass(path: str | Path, smpl_model: Any = None, **_: Any) -> MotionSequence:
    """Read an AMASS ``.npz`` as a (T, 24) SMPL motion at the file's native rate, Y up.

    ``smpl_model`` (a :class:`poseaug_stream.body.smpl_model.SMPLModel`, optional) sets the rest
    joints from the file's ``betas``; without it the motion plays on the mean skeleton of its
    gender. Raises :class:`InputError` naming the field for missing keys, wrong shapes, NaN,
    unknown pose widths or a damaged file.
    """
    path = Path(path)
    with open_npz(path, expected="an AMASS .npz (poses, trans, betas, mocap_framerate) or our motion .npz") as data:
        poses = _float_array(data, path, "poses", lambda s: len(s) == 2, "(T, 72 | 156 | 165)")
        if poses.shape[1] not in AMASS_TO_SMPL24:
            raise InputError(path, "poses", f"width {poses.shape[1]} is none of SMPL 72, SMPL-H 156, SMPL-X 165")
        t = poses.shape[0]
        if t == 0:
            raise InputError(path, "poses", "has no frames")
        trans = _float_array(data, path, "trans", lambda s: s == (t, 3), f"({t}, 3) like poses")
        betas = _float_array(data, path, "betas", lambda s: len(s) == 1 and s[0] > 0, "(B,) e.g. (16,) or (10,)")
        fps = _frame_rate(data, path)
        gender = _gender(data, path)

    model_name, joints = AMASS_TO_SMPL24[poses.shape[1]]
    rot = axis_angle_to_matrix(poses.reshape(t, -1, 3)[:, list(joints)])
    rest = None
    if smpl_model is not None:
        rest = smpl_model.skeleton(betas).rest_joints_m
    # J0 must be the root of the body the returned motion plays on, so ask MotionSequence for it
    zup = MotionSequence(rot, trans, fps, gender=gender, betas=betas, rest_joints_m=rest)
    root, trans_yup = zup_to_yup(rot[:, 0], trans, zup.skeleton().rest_joints_m[0])
    rot[:, 0] = root
    log.debug("%s: %s, %d frames at %g Hz, %s", path, model_name, t, fps, gender)
    return MotionSequence(rot, trans_yup, fps, gender=gender, betas=betas, rest_joints_m=rest,
                          name=path.stem, source=f"amass:{path}")


__all__ = ["AMASS_TO_SMPL24", "R_ZUP_TO_YUP", "read_amass", "zup_to_yup"]
