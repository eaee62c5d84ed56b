"""TransPose (Yi et al. 2021): the five recurrent stages, pose and translation from their outputs.

Stages (each ``Linear -> ReLU -> 2-layer LSTM -> Linear``, dropout on the stage input while
training; hidden sizes of the paper by default):

=========  ===========================  ====================================================
stage      input                        output
=========  ===========================  ====================================================
pose_s1    imu (72)                     leaf joints 7, 8, 12, 20, 21 (15), root frame, metres
pose_s2    leaf (15) + imu              the 23 non-root joints (69), root frame, metres
pose_s3    full (69) + imu              6D rotations of the 15 reduced joints relative to the root (90)
tran_b1    leaf (15) + imu              logits of [left, right] foot contact (2)
tran_b2    full (69) + imu              root velocity in the root frame (3), m/s / ``vel_scale``
=========  ===========================  ====================================================

Positions are relative to the root joint, expressed in the root (pelvis) frame:
``R_root^T (p_j - p_root)``. 6D is ``[R[:,0], R[:,1]]`` of ``R_root^T G_j``. The imu input is
:func:`poseaug_stream.imu.transpose_input.transpose_input` (its last 9 values are the root
sensor's global orientation, row-major).

Two variants from one code path: ``offline`` (bidirectional LSTMs over a window of past and
future frames, as in the paper; Trans-B2 is unidirectional in both, as in the paper) and
``online`` (all unidirectional: zero look-ahead, the LSTM states carry the past).

Pose: Pose-S3's root-relative global rotations of the reduced joints (identity for the others)
-> local rotations through the kinematic tree, ignored joints set to identity, root rotation =
the root sensor's orientation. Translation: Trans-B1's velocity (the supporting foot's
displacement, plus a constant "gravity" velocity that keeps the body on the floor) and
Trans-B2's velocity (rotated to the world) are blended by the contact probability, then a floor
constraint stops the feet going below the floor. Velocities are metres per frame at
``config.fps`` (60 Hz); the translation is their running sum (SMPL ``trans``, zero at frame 0's
start, Y up).

Model apart from state: :class:`TransPoseNet` holds only weights and constants; the stream
state (LSTM states, last foot positions, translation) is a :class:`StreamState` and
:func:`step` is a pure function of ``(net, state, frame)`` (what the ONNX export traces).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from poseaug_stream.body.rotations_torch import rot6d_to_matrix
from poseaug_stream.body.skeleton import PARENTS, load_skeleton
from poseaug_stream.imu.transpose_input import INPUT_SIZE
from poseaug_stream.body.joint_sets import FOOT_JOINTS, NUM_REDUCED, REDUCED_JOINTS
# The architecture's records are torch-free (the live runtime reads them); re-exported here.
from poseaug_stream.stream.transpose_config import (  # noqa: F401
    MAX_HIDDEN, MAX_LAYERS, STAGE_NAMES, STAGES, VARIANTS, StageSpec, TransPoseConfig,
)


class RNNStage(nn.Module):
    """``Linear -> ReLU -> LSTM -> Linear`` over (B, T, in) batch-first sequences."""

    def __init__(self, in_features: int, out_features: int, hidden: int, num_layers: int, bidirectional: bool):
        super().__init__()
        self.linear1 = nn.Linear(in_features, hidden)
        self.rnn = nn.LSTM(hidden, hidden, num_layers, batch_first=True, bidirectional=bidirectional)
        self.linear2 = nn.Linear(hidden * (2 if bidirectional else 1), out_features)

    def forward(self, x: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor] | None = None,
                drop_mask: torch.Tensor | None = None) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        """(B, T, in) -> (B, T, out) and the LSTM state ``(h, c)``, each (layers * dirs, B, hidden).

        ``drop_mask`` (broadcastable to x, already scaled by 1 / (1 - p)) is the input dropout;
        the training loop draws it so that every process of a data-parallel run draws the same.
        """
        if drop_mask is not None:
            x = x * drop_mask
        y, state = self.rnn(F.relu(self.linear1(x)), state)
        return self.linear2(y), state


NetState = dict[str, tuple[torch.Tensor, torch.Tensor]]


@dataclass
class NetOutput:
    """Stage outputs over (B, T): leaf (15), full (69), rot6d (90), contact_logit (2), velocity (3)."""

    leaf: torch.Tensor
    full: torch.Tensor
    rot6d: torch.Tensor
    contact_logit: torch.Tensor
    velocity: torch.Tensor


class TransPoseNet(nn.Module):
    """The five stages plus the constants of the translation (the neutral SMPL body's legs)."""

    def __init__(self, config: TransPoseConfig = TransPoseConfig()):
        super().__init__()
        self.config = config
        self.stages = nn.ModuleDict({
            spec.name: RNNStage(spec.in_features, spec.out_features, h, config.num_layers, config.bidirectional(spec))
            for spec, h in zip(STAGES, config.hidden)
        })
        skel = load_skeleton("neutral")
        rest = skel.rest_joints_m
        self.register_buffer("offsets_m", torch.as_tensor(skel.offsets_m, dtype=torch.float32))
        # Feet relative to the root in the rest pose: the floor when the body stands at trans_y = 0.
        floor = float(min(rest[j, 1] - rest[0, 1] for j in FOOT_JOINTS))
        self.register_buffer("floor_y", torch.tensor(floor, dtype=torch.float32))

    def stage(self, name: str) -> RNNStage:
        return self.stages[name]

    def forward(self, imu: torch.Tensor, state: NetState | None = None) -> tuple[NetOutput, NetState]:
        """Chained inference: (B, T, 72) -> stage outputs and the new LSTM states.

        ``state`` (online variant) continues a stream; None starts from zeros.
        """
        state = state or {}
        new: NetState = {}

        def run(name: str, x: torch.Tensor) -> torch.Tensor:
            y, new[name] = self.stages[name](x, state.get(name))
            return y

        leaf = run("pose_s1", imu)
        full = run("pose_s2", torch.cat([leaf, imu], dim=-1))
        rot6d = run("pose_s3", torch.cat([full, imu], dim=-1))
        contact = run("tran_b1", torch.cat([leaf, imu], dim=-1))
        velocity = run("tran_b2", torch.cat([full, imu], dim=-1))
        return NetOutput(leaf, full, rot6d, contact, velocity), new

    def zero_state(self, batch: int = 1) -> NetState:
        """Zero LSTM states of every stage for ``batch`` streams (online variant)."""
        out = {}
        for spec, h in zip(STAGES, self.config.hidden):
            n = self.config.num_layers * (2 if self.config.bidirectional(spec) else 1)
            z = torch.zeros(n, batch, h, dtype=self.offsets_m.dtype, device=self.offsets_m.device)
            out[spec.name] = (z, z.clone())
        return out


# ---------------------------------------------------------------------------------------------
# Pose and translation from the stage outputs (pure functions over any leading batch shape).

# The reduced joints' parents are reduced joints or the root, so their local rotations follow from
# Pose-S3 alone; every other joint is ignored (identity). Index maps into the stacked matrices:
_PARENT_IN_REDUCED = [0 if PARENTS[j] == 0 else REDUCED_JOINTS.index(PARENTS[j]) + 1 for j in REDUCED_JOINTS]
_LOCAL_INDEX = [0] + [REDUCED_JOINTS.index(j) + 2 if j in REDUCED_JOINTS else 1 for j in range(1, 24)]


def reduced_to_local(rot6d: torch.Tensor, root_rot: torch.Tensor) -> torch.Tensor:
    """(..., 90) root-relative 6D rotations of the reduced joints and (..., 3, 3) root rotations
    -> (..., 24, 3, 3) local rotations: ``R_j = G_parent^T G_j`` through the kinematic tree (the
    root frame's identity for the root), the ignored joints identity, joint 0 = ``root_rot``."""
    batch = rot6d.shape[:-1]
    g = rot6d_to_matrix(rot6d.unflatten(-1, (NUM_REDUCED, 6)))  # (..., 15, 3, 3) in the root frame
    eye = torch.eye(3, dtype=g.dtype, device=g.device).expand(batch + (1, 3, 3))
    parents = torch.cat([eye, g], dim=-3)[..., _PARENT_IN_REDUCED, :, :]
    local = parents.transpose(-1, -2) @ g
    return torch.cat([root_rot.unsqueeze(-3), eye, local], dim=-3)[..., _LOCAL_INDEX, :, :]


_LEG_CHAIN = ((1, 2), (4, 5), (7, 8), (10, 11))  # hips, knees, ankles, toes; left then right


def feet_positions(local_rot: torch.Tensor, offsets_m: torch.Tensor) -> torch.Tensor:
    """(..., 24, 3, 3) local rotations -> (..., 2, 3) toe joints (10, 11) relative to the root
    joint, world axes (forward kinematics of the two legs, both at once)."""
    g = local_rot[..., :1, :, :]  # (..., 1, 3, 3): the root, shared by both legs
    p = None  # not zeros_like(...): a traced zeros_like freezes the batch shape in an ONNX export
    for joints in _LEG_CHAIN:
        term = (g @ offsets_m[list(joints)].unsqueeze(-1)).squeeze(-1)
        p = term if p is None else p + term
        if joints[0] != 10:
            g = g @ local_rot[..., list(joints), :, :]
    return p


def contact_weight(prob: torch.Tensor, thresholds: tuple[float, float]) -> torch.Tensor:
    """(..., 2) contact probabilities -> (...,) weight of Trans-B1 in the fusion, 0..1."""
    lo, hi = thresholds
    return (prob.amax(dim=-1).clamp(lo, hi) - lo) / (hi - lo)


def b1_velocity(feet: torch.Tensor, last_feet: torch.Tensor, prob: torch.Tensor, gravity: float) -> torch.Tensor:
    """Trans-B1: displacement of the root (m/frame) that keeps the likelier supporting foot in place:
    ``last_foot - foot`` of the foot with the higher contact probability (left on ties), plus
    ``gravity`` on Y. feet, last_feet (..., 2, 3); prob (..., 2)."""
    delta = last_feet - feet
    left = (prob[..., 0] >= prob[..., 1]).unsqueeze(-1)
    v = torch.where(left, delta[..., 0, :], delta[..., 1, :])
    g = torch.tensor([0.0, gravity, 0.0], dtype=v.dtype, device=v.device)
    return v + g


def b2_velocity(velocity: torch.Tensor, root_rot: torch.Tensor, config: TransPoseConfig) -> torch.Tensor:
    """Trans-B2: (..., 3) root-frame network output -> world displacement in m/frame."""
    return (root_rot @ velocity.unsqueeze(-1)).squeeze(-1) * (config.vel_scale / config.fps)


def fused_velocity(feet: torch.Tensor, last_feet: torch.Tensor, contact_logit: torch.Tensor,
                   velocity: torch.Tensor, root_rot: torch.Tensor, config: TransPoseConfig) -> torch.Tensor:
    """The contact-weighted blend of the two branches (before the floor constraint), m/frame."""
    prob = torch.sigmoid(contact_logit)
    v1 = b1_velocity(feet, last_feet, prob, config.gravity_velocity)
    v2 = b2_velocity(velocity, root_rot, config)
    w = contact_weight(prob, config.prob_threshold).unsqueeze(-1)
    return v2 + w * (v1 - v2)


def floor_constrained(vel: torch.Tensor, trans: torch.Tensor, feet: torch.Tensor, floor_y: torch.Tensor) -> torch.Tensor:
    """(..., 3) velocity with its Y raised so the lower foot stays on or above the floor:
    the foot height after the step is ``trans_y + min(foot_y) + v_y``; below ``floor_y`` the
    step ends on the floor instead (TransPose's penetration removal)."""
    foot_y = trans[..., 1] + feet[..., 1].amin(dim=-1)
    vy = torch.where(foot_y + vel[..., 1] <= floor_y, floor_y - foot_y, vel[..., 1])
    return torch.cat([vel[..., :1], vy.unsqueeze(-1), vel[..., 2:]], dim=-1)


# ---------------------------------------------------------------------------------------------
# Streaming (online variant): the state and the per-frame step.


@dataclass
class StreamState:
    """Everything a stream carries between frames (batch of streams B, usually 1).

    Attributes:
        rnn: LSTM ``(h, c)`` per stage, each (layers, B, hidden).
        last_feet: (B, 2, 3) toe positions of the previous frame relative to the root.
        trans: (B, 3) translation so far (metres).
        started: (B, 1) 0 before the first frame (no previous feet), else 1.
    """

    rnn: NetState
    last_feet: torch.Tensor
    trans: torch.Tensor
    started: torch.Tensor


def initial_state(net: TransPoseNet, batch: int = 1) -> StreamState:
    """The state before the first frame."""
    if net.config.variant != "online":
        raise ValueError("streaming needs the online variant (the offline one looks ahead)")
    z = net.offsets_m.new_zeros
    return StreamState(net.zero_state(batch), z(batch, 2, 3), z(batch, 3), z(batch, 1))


@dataclass
class PoseFrame:
    """One output frame per stream: local_rot (B, 24, 3, 3), trans (B, 3), contact_prob (B, 2)."""

    local_rot: torch.Tensor
    trans: torch.Tensor
    contact_prob: torch.Tensor


def step(net: TransPoseNet, state: StreamState, frame: torch.Tensor) -> tuple[PoseFrame, StreamState]:
    """One frame of the online model: (B, 72) imu input -> pose, translation and the next state.

    Pure: ``state`` is not modified. Written in tensor ops only (no Python branches on values),
    so it traces to an ONNX graph.
    """
    x = frame.unsqueeze(1)  # (B, 1, 72)
    out, rnn = net(x, state.rnn)
    root_rot = frame[..., -9:].unflatten(-1, (3, 3))
    local = reduced_to_local(out.rot6d[:, 0], root_rot)
    feet = feet_positions(local, net.offsets_m)
    # No previous frame: the feet have not moved.
    last = state.last_feet * state.started.unsqueeze(-1) + feet * (1.0 - state.started.unsqueeze(-1))
    vel = fused_velocity(feet, last, out.contact_logit[:, 0], out.velocity[:, 0], root_rot, net.config)
    vel = floor_constrained(vel, state.trans, feet, net.floor_y)
    trans = state.trans + vel
    new = StreamState(rnn, feet, trans, torch.ones_like(state.started))
    return PoseFrame(local, trans, torch.sigmoid(out.contact_logit[:, 0])), new


@dataclass
class PoseSequence:
    """A predicted sequence: local_rot (T, 24, 3, 3), trans (T, 3), contact_prob (T, 2) (numpy float32)."""

    local_rot: np.ndarray
    trans: np.ndarray
    contact_prob: np.ndarray


@torch.no_grad()
def predict_sequence(net: TransPoseNet, imu: torch.Tensor | np.ndarray) -> PoseSequence:
    """(T, 72) imu input -> the whole sequence at once (either variant; the online variant gives
    what :func:`step` gives frame by frame, the offline one sees the whole sequence)."""
    x = torch.as_tensor(np.asarray(imu, dtype=np.float32) if isinstance(imu, np.ndarray) else imu,
                        dtype=torch.float32, device=net.offsets_m.device)
    if x.ndim != 2 or x.shape[1] != INPUT_SIZE:
        raise ValueError(f"imu input must be (T, {INPUT_SIZE}), got {tuple(x.shape)}")
    was_training = net.training
    net.eval()
    out, _ = net(x.unsqueeze(0))
    if was_training:
        net.train()
    root_rot = x[:, -9:].unflatten(-1, (3, 3))
    local = reduced_to_local(out.rot6d[0], root_rot)
    feet = feet_positions(local, net.offsets_m)
    last = torch.cat([feet[:1], feet[:-1]], dim=0)  # frame 0: no previous feet
    vel = fused_velocity(feet, last, out.contact_logit[0], out.velocity[0], root_rot, net.config)
    # The floor constraint depends on the translation so far: a scan over frames.
    trans = torch.zeros_like(vel)
    cur = vel.new_zeros(3)
    for t in range(vel.shape[0]):
        cur = cur + floor_constrained(vel[t], cur, feet[t], net.floor_y)
        trans[t] = cur
    return PoseSequence(local.numpy(), trans.numpy(), torch.sigmoid(out.contact_logit[0]).numpy())


# ---------------------------------------------------------------------------------------------
# Weights files (safetensors: tensors + JSON metadata; nothing is unpickled).

MODEL_FORMAT = "poseaug_stream.transpose"


def save_model(path, net: TransPoseNet, extra: dict[str, Any] | None = None) -> None:
    """Write the weights and config of ``net`` to ``path`` atomically (safetensors)."""
    from safetensors.torch import save_file

    from poseaug_stream.utils.atomic import atomic_path

    tensors = {k: v.detach().to("cpu").contiguous().clone() for k, v in net.state_dict().items()}
    meta = {"format": MODEL_FORMAT, "config": json.dumps(net.config.as_json(), sort_keys=True),
            "extra": json.dumps(extra or {}, sort_keys=True)}
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=meta)


def load_model(path) -> tuple[TransPoseNet, dict[str, Any]]:
    """Read a file written by :func:`save_model` -> (net in eval mode, its extra metadata).

    Every metadata field is checked (:class:`~poseaug_stream.utils.model_metadata.MetadataReader`)
    and the tensors are matched against the config's shapes before the network is allocated."""
    from poseaug_stream.utils.model_metadata import check_module_tensors
    from poseaug_stream.utils.state_files import read_safetensors

    meta, tensors = read_safetensors(path, MODEL_FORMAT, "TransPose weights file")
    config = meta.parsed("config", TransPoseConfig.from_json)
    extra = meta.json("extra", default={}, kind=dict)
    check_module_tensors(path, lambda: TransPoseNet(config), tensors)
    net = TransPoseNet(config)
    net.load_state_dict(tensors)
    net.eval()
    return net, extra
