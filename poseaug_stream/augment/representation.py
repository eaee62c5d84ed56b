"""The 240-value motion frame of the PoseAugment VAE, both ways, batched, in torch.

A frame is ``[p_root, v_root, theta_root, p_joint, v_joint, theta_joint]``:

* ``p_root`` (3): global position of the root joint (metres, Y up), i.e. ``trans + rest_0``.
* ``v_root`` (3): its global velocity (m/s), central differences.
* ``theta_root`` (6): global root rotation in 6D (``[R[:,0], R[:,1]]``).
* ``p_joint`` (19 x 3): positions of the :data:`MODEL_JOINTS` relative to the root, expressed
  in the root frame: ``R_root^T (p_j - p_root)``.
* ``v_joint`` (19 x 3): the time derivative of those root-frame positions (central differences).
* ``theta_joint`` (19 x 6): rotations relative to the root, ``R_root^T R_j``, in 6D.

The 19 model joints are the SMPL joints other than the root, the feet (10, 11) and the hands
(22, 23); those four are leaves, so their rotations move nothing else and are copied from the
source motion when a pose is rebuilt. Velocities use central differences at the motion's frame
rate (one-sided at the two ends). Rebuilding a pose uses only the root position/rotation (taken
from the original when given) and the joint rotations; the local rotations follow from the
kinematic tree. Positions and velocities are kept in the frame because the VAE is conditioned
on them and refinement bounds them.

Frames are fed to the network z-scored (:class:`FrameNormalizer`); the statistics travel in the
checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from poseaug_stream.body.kinematics_torch import global_to_local
from poseaug_stream.body.rotations_torch import matrix_to_rot6d, rot6d_to_matrix
from poseaug_stream.body.skeleton import PARENTS
from poseaug_stream.data.motion import MotionSequence

LEAF_JOINTS: tuple[int, ...] = (10, 11, 22, 23)
MODEL_JOINTS: tuple[int, ...] = tuple(j for j in range(1, 24) if j not in LEAF_JOINTS)
NUM_MODEL_JOINTS = len(MODEL_JOINTS)  # 19
FRAME_SIZE = 3 + 3 + 6 + NUM_MODEL_JOINTS * (3 + 3 + 6)  # 240


class FrameLayout:
    """Where each part sits in the 240-value frame (slices of the last axis)."""

    root_pos = slice(0, 3)
    root_vel = slice(3, 6)
    root_rot = slice(6, 12)
    joint_pos = slice(12, 12 + 3 * NUM_MODEL_JOINTS)
    joint_vel = slice(12 + 3 * NUM_MODEL_JOINTS, 12 + 6 * NUM_MODEL_JOINTS)
    joint_rot = slice(12 + 6 * NUM_MODEL_JOINTS, FRAME_SIZE)
    parts = ("root_pos", "root_vel", "root_rot", "joint_pos", "joint_vel", "joint_rot")

    def as_dict(self) -> dict[str, list[int]]:
        return {k: [getattr(self, k).start, getattr(self, k).stop] for k in self.parts}


LAYOUT = FrameLayout()


def central_difference(x: torch.Tensor, fps: float, dim: int) -> torch.Tensor:
    """Time derivative of ``x`` along ``dim`` (central inside, one-sided at both ends), per second."""
    n = x.shape[dim]
    if n < 2:
        return torch.zeros_like(x)
    d = torch.empty_like(x)
    xm = x.movedim(dim, 0)
    dm = d.movedim(dim, 0)
    dm[1:-1] = (xm[2:] - xm[:-2]) * (fps / 2.0)
    dm[0] = (xm[1] - xm[0]) * fps
    dm[-1] = (xm[-1] - xm[-2]) * fps
    return d


def pose_to_frames(global_rot: torch.Tensor, joints_m: torch.Tensor, fps: float) -> torch.Tensor:
    """Global rotations (..., T, 24, 3, 3) and joint positions (..., T, 24, 3) -> frames (..., T, 240)."""
    if global_rot.shape[-3:] != (24, 3, 3) or joints_m.shape[-2:] != (24, 3):
        raise ValueError(f"expected (..., T, 24, 3, 3) and (..., T, 24, 3), got {tuple(global_rot.shape)}, "
                         f"{tuple(joints_m.shape)}")
    if global_rot.ndim < 4:
        raise ValueError("pose_to_frames needs a time axis: (..., T, 24, 3, 3)")
    r0 = global_rot[..., 0, :, :]
    p0 = joints_m[..., 0, :]
    idx = list(MODEL_JOINTS)
    # Row vector times R0 == (R0^T d)^T: root-frame coordinates.
    rel_pos = (joints_m[..., idx, :] - p0.unsqueeze(-2)) @ r0
    rel_rot = r0.unsqueeze(-3).transpose(-1, -2) @ global_rot[..., idx, :, :]
    tdim = -3  # time axis of (..., T, 19, 3)
    parts = [
        p0,
        central_difference(p0, fps, dim=-2),
        matrix_to_rot6d(r0),
        rel_pos.flatten(-2),
        central_difference(rel_pos, fps, dim=tdim).flatten(-2),
        matrix_to_rot6d(rel_rot).flatten(-2),
    ]
    return torch.cat(parts, dim=-1)


def frames_to_global(frames: torch.Tensor,
                     root_rot: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Frames (..., 240) -> root rotation (..., 3, 3) and model-joint global rotations (..., 19, 3, 3).

    ``root_rot`` replaces the frame's own root rotation (augmentation keeps the original root).
    6D values are Gram-Schmidt orthonormalised, so unrefined network output is accepted.
    """
    if root_rot is None:
        root_rot = rot6d_to_matrix(frames[..., LAYOUT.root_rot])
    rel = rot6d_to_matrix(frames[..., LAYOUT.joint_rot].unflatten(-1, (NUM_MODEL_JOINTS, 6)))
    return root_rot, root_rot.unsqueeze(-3) @ rel


def frames_to_pose(
    frames: torch.Tensor,
    rest_root_m: torch.Tensor,
    leaf_local_rot: torch.Tensor | None = None,
    root_rot: torch.Tensor | None = None,
    root_pos_m: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Frames (..., 240) -> local rotations (..., 24, 3, 3) and SMPL translation (..., 3).

    Args:
        frames: the 240-value frames (raw units, not z-scored).
        rest_root_m: (3,) rest position of the root joint (translation = root position - it).
        leaf_local_rot: (..., 4, 3, 3) local rotations of the leaf joints 10, 11, 22, 23 (taken
            from the source motion); identity when omitted.
        root_rot, root_pos_m: (..., 3, 3) and (..., 3) root rotation and root-joint position that
            replace the frame's own (augmentation keeps the original root).
    """
    root, glob_model = frames_to_global(frames, root_rot)
    batch = frames.shape[:-1]
    glob = torch.zeros(batch + (24, 3, 3), dtype=frames.dtype, device=frames.device)
    glob[..., 0, :, :] = root
    glob[..., list(MODEL_JOINTS), :, :] = glob_model
    if leaf_local_rot is None:
        leaf_local_rot = torch.eye(3, dtype=frames.dtype).expand(batch + (len(LEAF_JOINTS), 3, 3))
    leaf_parents = [PARENTS[j] for j in LEAF_JOINTS]  # all model joints, already filled
    glob[..., list(LEAF_JOINTS), :, :] = glob[..., leaf_parents, :, :] @ leaf_local_rot
    local = global_to_local(glob)
    pos = frames[..., LAYOUT.root_pos] if root_pos_m is None else root_pos_m
    return local, pos - rest_root_m


def motion_to_frames(motion: MotionSequence, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """A motion -> its frames (T, 240), forward kinematics on the motion's own skeleton."""
    glob, joints = motion.forward_kinematics()
    return pose_to_frames(torch.as_tensor(glob), torch.as_tensor(joints), motion.fps).to(dtype)


def orthonormalize_rot6d(frames: torch.Tensor) -> torch.Tensor:
    """Frames (..., 240) with every 6D block replaced by its Gram-Schmidt orthonormal version."""
    return orthonormalize_rot6d_(frames.clone())


def orthonormalize_rot6d_(frames: torch.Tensor) -> torch.Tensor:
    """:func:`orthonormalize_rot6d` in place (returns ``frames``). The two columns are
    :func:`~poseaug_stream.body.rotations_torch.rot6d_to_matrix`'s first two, computed by the same
    operations (so bitwise equal) without building the third column and the matrix."""
    for part in (LAYOUT.root_rot, LAYOUT.joint_rot):
        r6 = frames[..., part].unflatten(-1, (-1, 6))
        a, b = r6[..., :3], r6[..., 3:]
        x = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-8)
        b = b - (x * b).sum(dim=-1, keepdim=True) * x
        r6[..., 3:] = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-8)
        r6[..., :3] = x
    return frames


# Features whose spread over the training set is below this are treated as having this spread,
# so a (nearly) constant feature neither divides by zero nor dominates the loss. 1e-3 is 1 mm
# for positions and ~0.06 deg for 6D entries: below anything the augmentation cares about.
MIN_STD = 1e-3


@dataclass(frozen=True)
class FrameNormalizer:
    """z-score statistics of the training frames: ``(x - mean) / std`` per feature."""

    mean: torch.Tensor  # (240,)
    std: torch.Tensor  # (240,)

    def __post_init__(self) -> None:
        if self.mean.shape != (FRAME_SIZE,) or self.std.shape != (FRAME_SIZE,):
            raise ValueError(f"mean/std must be ({FRAME_SIZE},), got {tuple(self.mean.shape)}, {tuple(self.std.shape)}")
        if not bool((self.std > 0).all()):
            raise ValueError("std must be positive")

    @classmethod
    def fit(cls, frames: list[torch.Tensor] | torch.Tensor) -> "FrameNormalizer":
        """Statistics over all frames of a list of (T_i, 240) tensors (float64 accumulation)."""
        x = torch.cat(list(frames), dim=0) if isinstance(frames, (list, tuple)) else frames
        x = x.reshape(-1, FRAME_SIZE).double()
        if x.shape[0] < 2:
            raise ValueError("need at least two frames to fit the normalisation")
        return cls(x.mean(0).float(), x.std(0).clamp_min(MIN_STD).float())

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean.to(x)) / self.std.to(x)

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.std.to(x) + self.mean.to(x)

