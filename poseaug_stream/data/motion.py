"""``MotionSequence``: the record every stage passes on, and our ``.npz`` file format.

File format (``schema_version`` 1, written atomically, no pickled objects):
``format`` = "poseaug_stream.motion", ``schema_version`` (int), ``poses`` (T, 24, 3) float64
local axis-angle in SMPL order, ``trans_m`` (T, 3) float64 SMPL translation (root joint at
``trans + rest_joint_0``), ``fps`` (float), ``gender``, ``name``, ``source`` (strings), optional
``betas`` (B,), optional ``rest_joints_m`` (24, 3), and any per-sequence arrays under
``extra__<name>`` (reaction forces, contacts, ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from poseaug_stream.body.kinematics import forward_kinematics
from poseaug_stream.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from poseaug_stream.body.skeleton import Skeleton, load_skeleton
from poseaug_stream.errors import InputError
from poseaug_stream.utils.atomic import atomic_savez
from poseaug_stream.utils.npz import check_format, npz_field, npz_number, npz_optional, npz_string, open_npz

FORMAT_NAME = "poseaug_stream.motion"
SCHEMA_VERSION = 1
_EXTRA_PREFIX = "extra__"
# Optical mocap records at up to ~2 kHz; a rate above this is a damaged or hostile file (a
# frame time of 1e-300 s made a clip of one output frame).
MAX_FPS = 10_000.0


@dataclass
class MotionSequence:
    """A motion clip on the SMPL-24 body.

    Attributes:
        rotations: (T, 24, 3, 3) local joint rotations (parent-relative), float64.
        trans_m: (T, 3) root translation in metres, Y up (SMPL convention).
        fps: frame rate in Hz.
        gender: body model gender ("neutral", "male", "female").
        betas: optional (B,) SMPL shape coefficients, kept for users with a real SMPL model.
        rest_joints_m: optional (24, 3) rest joints when the body differs from the mean shape.
        name, source: where the clip came from (e.g. "walk_s0", "generated:walk").
        extras: other per-sequence arrays, first axis = frames where it applies.
    """

    rotations: np.ndarray
    trans_m: np.ndarray
    fps: float
    gender: str = "neutral"
    betas: np.ndarray | None = None
    rest_joints_m: np.ndarray | None = None
    name: str = ""
    source: str = ""
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.rotations = np.asarray(self.rotations, dtype=np.float64)
        self.trans_m = np.asarray(self.trans_m, dtype=np.float64)
        src = self.name or "MotionSequence"
        if self.rotations.ndim != 4 or self.rotations.shape[1:] != (24, 3, 3):
            raise InputError(src, "rotations", f"must be (T, 24, 3, 3), got {self.rotations.shape}")
        if self.trans_m.shape != (self.rotations.shape[0], 3):
            raise InputError(src, "trans_m", f"must be ({self.rotations.shape[0]}, 3), got {self.trans_m.shape}")
        if not np.isfinite(self.rotations).all():
            raise InputError(src, "rotations", "contains NaN or Inf")
        if not np.isfinite(self.trans_m).all():
            raise InputError(src, "trans_m", "contains NaN or Inf")
        if not (np.isfinite(self.fps) and 0 < self.fps <= MAX_FPS):
            raise InputError(src, "fps", f"must be a number in (0, {MAX_FPS:g}] Hz, got {self.fps}")
        self.fps = float(self.fps)
        if self.rest_joints_m is not None:
            self.rest_joints_m = np.asarray(self.rest_joints_m, dtype=np.float64)
            if self.rest_joints_m.shape != (24, 3):
                raise InputError(src, "rest_joints_m", f"must be (24, 3), got {self.rest_joints_m.shape}")

    @property
    def num_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def duration_s(self) -> float:
        return self.num_frames / self.fps

    @property
    def dt_s(self) -> float:
        return 1.0 / self.fps

    def skeleton(self) -> Skeleton:
        """The body this motion is played on (mean shape of ``gender`` unless rest joints are set)."""
        base = load_skeleton(self.gender if self.gender in ("male", "female") else "neutral")
        if self.rest_joints_m is None:
            return base
        s = float(np.linalg.norm(self.rest_joints_m[15] - self.rest_joints_m[10]) /
                  np.linalg.norm(base.rest_joints_m[15] - base.rest_joints_m[10]))
        return Skeleton(self.rest_joints_m.copy(), base.masses_kg * s**3, base.gender, s)

    def forward_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """(T, 24, 3, 3) global rotations and (T, 24, 3) global joint positions in metres."""
        return forward_kinematics(self.rotations, self.trans_m, self.skeleton())

    def slice(self, start: int, stop: int | None = None) -> "MotionSequence":
        """Frames ``start:stop`` (extras whose first axis is frames are sliced too)."""
        n = self.num_frames
        extras = {k: (v[start:stop] if v.ndim and v.shape[0] == n else v) for k, v in self.extras.items()}
        return replace(self, rotations=self.rotations[start:stop], trans_m=self.trans_m[start:stop], extras=extras)


def save_motion(path: str | Path, motion: MotionSequence) -> None:
    """Write ``motion`` to ``path`` (``.npz``) atomically."""
    arrays: dict[str, np.ndarray] = {
        "format": np.array(FORMAT_NAME),
        "schema_version": np.array(SCHEMA_VERSION),
        "poses": matrix_to_axis_angle(motion.rotations),
        "trans_m": motion.trans_m,
        "fps": np.array(motion.fps),
        "gender": np.array(motion.gender),
        "name": np.array(motion.name),
        "source": np.array(motion.source),
    }
    if motion.betas is not None:
        arrays["betas"] = np.asarray(motion.betas, dtype=np.float64)
    if motion.rest_joints_m is not None:
        arrays["rest_joints_m"] = motion.rest_joints_m
    for k, v in motion.extras.items():
        arrays[_EXTRA_PREFIX + k] = np.asarray(v)
    atomic_savez(path, **arrays)


def load_motion(path: str | Path) -> MotionSequence:
    """Read a motion written by :func:`save_motion`; raises :class:`InputError` naming the file and the field."""
    path = Path(path)
    with open_npz(path, expected=f"a motion .npz ({FORMAT_NAME!r}; 'poseaug motion import' reads AMASS .npz, "
                                 "DIP-IMU .pkl and .bvh)") as data:
        check_format(data, path, FORMAT_NAME, SCHEMA_VERSION,
                     hint=" (use 'poseaug motion import' for other formats)")
        poses = npz_field(data, path, "poses", finite=True)
        if poses.ndim != 3 or poses.shape[1:] != (24, 3):
            raise InputError(path, "poses", f"must be (T, 24, 3), got {poses.shape}")
        extras = {k[len(_EXTRA_PREFIX):]: npz_field(data, path, k) for k in data.files if k.startswith(_EXTRA_PREFIX)}
        fields = dict(
            rotations=axis_angle_to_matrix(poses.astype(np.float64)),
            trans_m=npz_field(data, path, "trans_m", finite=True),
            fps=npz_number(data, path, "fps", positive=True),
            gender=npz_string(data, path, "gender"),
            betas=npz_optional(data, path, "betas", finite=True),
            rest_joints_m=npz_optional(data, path, "rest_joints_m", finite=True),
            name=npz_string(data, path, "name"),
            source=npz_string(data, path, "source"),
            extras=extras,
        )
    try:
        return MotionSequence(**fields)
    except InputError as exc:  # the record names the clip; the reader of a file names the file
        raise InputError(path, exc.field, exc.reason) from None
