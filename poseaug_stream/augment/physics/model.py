"""The SMPL-24 body as a Pinocchio multibody model, built in code (no URDF).

Structure: a free-flyer root at the pelvis joint plus the 23 other SMPL joints as **spherical**
joints (``JointModelSpherical``), each with a frame of its SMPL name at its origin. Joints are
added in depth-first order (:data:`PIN_ORDER`): Pinocchio's CRBA needs every subtree to own a
contiguous range of ``v`` (SMPL's own order is breadth-first and gives a wrong mass matrix), so
``BodyModel.q_index`` / ``v_index`` give each SMPL joint's slice of ``q`` and ``v``.

Why spherical rather than the paper's 3 revolute DoF per joint: the SMPL pose *is* a rotation per
joint, so a quaternion configuration carries it without an Euler decomposition (no gimbal lock,
no angle wrapping), ``nv`` is the same (3 per joint, 75 in all) and Pinocchio's algorithms are
cheaper on one 3-DoF joint than on three chained 1-DoF joints. The joint velocity of a spherical
joint is the child's angular velocity relative to its parent, **expressed in the child frame**;
the free-flyer velocity is (linear, angular) expressed in the pelvis frame.

Conventions: metres, Y up, gravity (0, -9.81, 0). Pinocchio's quaternions in ``q`` are **xyzw**
(``[p_root(3), quat_root(4), then one quaternion per joint in PIN_ORDER]``, ``nq = 99``,
``nv = 75``); the rest of
this package uses wxyz; :func:`motion_to_configuration` and :func:`configuration_to_motion`
convert at this boundary. The root position is the pelvis joint, ``trans + rest_joint_0`` (SMPL).

Segments (``data/segments.csv``): the body of joint ``j`` carries the mass the skeleton gives
joint ``j`` (the per-joint masses of the reference SMPL body), modelled as a solid cylinder from
the joint toward its child (or the mean of its children, or a fixed length for the leaves: head,
toes, fingers), its centre of mass at a fraction of that segment (de Leva 1996 for the limbs),
radius scaled with the skeleton.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from poseaug_stream.body.rotations import matrix_to_quat_wxyz, quat_wxyz_to_matrix
from poseaug_stream.body.skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS, Skeleton, load_skeleton
from poseaug_stream.units import GRAVITY_M_S2

NQ = 7 + 4 * (NUM_JOINTS - 1)
NV = 6 + 3 * (NUM_JOINTS - 1)


def _depth_first(parents: tuple[int, ...]) -> tuple[int, ...]:
    order, stack = [], [0]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed([c for c in range(len(parents)) if parents[c] == j]))
    return tuple(order)


# SMPL joints in the order they are added to the Pinocchio model (depth first).
PIN_ORDER: tuple[int, ...] = _depth_first(PARENTS)


@dataclass(frozen=True)
class Segment:
    """Geometry of the rigid body attached to one joint (rest pose, joint frame = world axes)."""

    com_m: np.ndarray        # (3,) centre of mass relative to the joint origin
    axis: np.ndarray         # (3,) unit vector along the segment
    length_m: float
    radius_m: float


@dataclass(frozen=True)
class BodyModel:
    """An immutable Pinocchio model of one SMPL body (create a ``pin.Data`` per user).

    Attributes:
        model: the Pinocchio model (do not mutate).
        skeleton: the SMPL skeleton it was built from.
        masses_kg: (24,) body masses used (scaled to ``total_mass_kg``).
        segments: the 24 segment geometries, SMPL order.
        joint_ids: Pinocchio joint id of each SMPL joint, SMPL order.
        frame_ids: Pinocchio frame id of each SMPL joint's frame, SMPL order.
        q_index: (24,) first ``q`` index of each joint's quaternion (xyzw), SMPL order.
        v_index: (24,) first ``v`` index of each joint's angular velocity (3 for the root, whose
            ``v[0:3]`` is the linear velocity), SMPL order.
        support_mask: (24, nv) bool, True where a velocity coordinate moves joint j's origin
            (``support_float`` is the same as 0/1 floats).
        angular_columns: (72,) the three angular-velocity columns of each SMPL joint, joint-major.
    """

    model: pin.Model
    skeleton: Skeleton
    masses_kg: np.ndarray
    segments: tuple[Segment, ...]
    joint_ids: tuple[int, ...]
    frame_ids: tuple[int, ...]
    q_index: np.ndarray
    v_index: np.ndarray
    support_mask: np.ndarray
    angular_columns: np.ndarray
    support_float: np.ndarray

    @property
    def total_mass_kg(self) -> float:
        return float(self.masses_kg.sum())

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    def neutral_configuration(self) -> np.ndarray:
        """The rest pose with the pelvis joint at its rest position (``trans = 0``)."""
        q = pin.neutral(self.model)
        q[:3] = self.skeleton.rest_joints_m[0]
        return q


@lru_cache(maxsize=None)
def _segment_table() -> tuple[dict[str, str], ...]:
    text = resources.files("poseaug_stream.augment.physics").joinpath("data/segments.csv").read_text()
    rows = tuple(csv.DictReader(text.splitlines()))
    if [r["joint"] for r in rows] != list(JOINT_NAMES):
        raise RuntimeError("segments.csv does not list the SMPL joints in order")
    return rows


def _segments(skeleton: Skeleton) -> tuple[Segment, ...]:
    rest = skeleton.rest_joints_m
    children = {j: [c for c in range(NUM_JOINTS) if PARENTS[c] == j] for j in range(NUM_JOINTS)}
    out = []
    for j, row in enumerate(_segment_table()):
        toward = row["toward"]
        if toward == "mean_children":
            vec = rest[children[j]].mean(axis=0) - rest[j]
        elif toward == "extend_parent":
            d = rest[j] - rest[PARENTS[j]]
            vec = d / np.linalg.norm(d) * float(row["length_m"]) * skeleton.scale
        elif toward == "up":
            vec = np.array([0.0, float(row["length_m"]) * skeleton.scale, 0.0])
        else:
            vec = rest[JOINT_NAMES.index(toward)] - rest[j]
        length = float(np.linalg.norm(vec))
        axis = vec / length
        out.append(Segment(com_m=vec * float(row["com_fraction"]), axis=axis, length_m=length,
                           radius_m=float(row["radius_m"]) * skeleton.scale))
    return tuple(out)


def cylinder_inertia(mass_kg: float, radius_m: float, length_m: float, axis: np.ndarray) -> np.ndarray:
    """(3, 3) rotational inertia about the centre of a solid cylinder along unit ``axis``."""
    i_axial = 0.5 * mass_kg * radius_m**2
    i_trans = mass_kg * (3.0 * radius_m**2 + length_m**2) / 12.0
    uu = np.outer(axis, axis)
    return i_trans * (np.eye(3) - uu) + i_axial * uu


def build_body_model(skeleton: Skeleton | None = None, *, gender: str = "neutral", height_m: float | None = None,
                     mass_kg: float | None = None) -> BodyModel:
    """The Pinocchio model of ``skeleton`` (default: ``load_skeleton(gender, height_m)``).

    ``mass_kg`` rescales the per-joint masses to that total (default: the skeleton's, 71.8 kg
    for the neutral 1.70 m body); inertias follow the masses.
    """
    if skeleton is None:
        skeleton = load_skeleton(gender, height_m)
    elif height_m is not None:
        raise ValueError("give either a skeleton or a height, not both")
    masses = np.asarray(skeleton.masses_kg, dtype=np.float64).copy()
    if mass_kg is not None:
        if not (np.isfinite(mass_kg) and 10.0 <= mass_kg <= 300.0):
            raise ValueError(f"mass_kg must be within 10..300 kg, got {mass_kg}")
        masses *= mass_kg / masses.sum()
    segments = _segments(skeleton)
    offsets = skeleton.offsets_m

    model = pin.Model()
    model.name = f"smpl24_{skeleton.gender}"
    model.gravity = pin.Motion(np.array([0.0, -GRAVITY_M_S2, 0.0]), np.zeros(3))
    joint_ids = [0] * NUM_JOINTS
    frame_ids = [0] * NUM_JOINTS
    for j in PIN_ORDER:
        if j == 0:
            jid = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), JOINT_NAMES[0])
        else:
            placement = pin.SE3(np.eye(3), offsets[j].copy())
            jid = model.addJoint(joint_ids[PARENTS[j]], pin.JointModelSpherical(), placement, JOINT_NAMES[j])
        joint_ids[j] = jid
        seg = segments[j]
        inertia = pin.Inertia(float(masses[j]), seg.com_m.copy(),
                              cylinder_inertia(float(masses[j]), seg.radius_m, seg.length_m, seg.axis))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        frame_ids[j] = model.addJointFrame(jid, -1)

    support = np.zeros((NUM_JOINTS, model.nv), dtype=bool)
    for j in range(NUM_JOINTS):
        for anc in model.supports[joint_ids[j]]:
            if anc == 0:
                continue
            i0, n = model.idx_vs[anc], model.nvs[anc]
            support[j, i0:i0 + n] = True
    q_index = np.array([model.idx_qs[joint_ids[j]] + (3 if j == 0 else 0) for j in range(NUM_JOINTS)])
    v_index = np.array([model.idx_vs[joint_ids[j]] + (3 if j == 0 else 0) for j in range(NUM_JOINTS)])
    angular_columns = (v_index[:, None] + np.arange(3)[None, :]).ravel()
    support_float = support.astype(np.float64)
    for a in (support, q_index, v_index, masses, angular_columns, support_float):
        a.setflags(write=False)
    return BodyModel(model, skeleton, masses, segments, tuple(joint_ids), tuple(frame_ids), q_index, v_index,
                     support, angular_columns, support_float)


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def _quat_columns(body: BodyModel) -> np.ndarray:
    """(24, 4) indices into ``q`` of each SMPL joint's quaternion (xyzw)."""
    return body.q_index[:, None] + np.arange(4)[None, :]


def _rotations_to_quat_xyzw(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations -> (..., 4) unit quaternions xyzw, w >= 0: exactly
    :func:`~poseaug_stream.body.rotations.matrix_to_quat_wxyz` (reordered), ~4x faster on a
    clip. scipy's ``from_matrix`` first checks every matrix (a batched LAPACK determinant and
    Gram matrix, most of its time); the same test done here with whole-array products lets
    the conversion skip it (``assume_valid``) when every matrix passes. Otherwise, all go
    through scipy's own path (which projects or refuses them)."""
    flat = m.reshape(-1, 3, 3)
    rows = (flat[:, 0], flat[:, 1], flat[:, 2])
    # scipy's test: det > 0 and Gram close to I (atol 1e-12, rtol 1e-5), the Gram entries as
    # row dot products; for such a matrix the determinant is ~+-1, so its sign from the triple
    # product is the same as LAPACK's.
    ok = all(np.all(np.abs(np.einsum("ni,ni->n", rows[i], rows[j]) - (i == j)) <= 1e-12 + 1e-5 * (i == j))
             for i in range(3) for j in range(i, 3))
    if ok:
        det = np.einsum("ni,ni->n", rows[0], np.cross(rows[1], rows[2]))
        if np.all(det > 0):
            quat = Rotation.from_matrix(flat, assume_valid=True).as_quat(canonical=True)
            return quat.reshape(m.shape[:-2] + (4,))
    return wxyz_to_xyzw(matrix_to_quat_wxyz(m))


def motion_to_configuration(rotations: np.ndarray, trans_m: np.ndarray, body: BodyModel) -> np.ndarray:
    """SMPL local rotations (..., 24, 3, 3) and translation (..., 3) -> Pinocchio ``q`` (..., 99)."""
    rotations = np.asarray(rotations, dtype=np.float64)
    trans_m = np.asarray(trans_m, dtype=np.float64)
    quat = _rotations_to_quat_xyzw(rotations)                    # (..., 24, 4) xyzw
    q = np.empty(rotations.shape[:-3] + (body.nq,))
    q[..., :3] = trans_m + body.skeleton.rest_joints_m[0]
    q[..., _quat_columns(body)] = quat
    return q


def configuration_to_motion(q: np.ndarray, body: BodyModel) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio ``q`` (..., 99) -> SMPL local rotations (..., 24, 3, 3) and translation (..., 3)."""
    q = np.asarray(q, dtype=np.float64)
    quat = xyzw_to_wxyz(q[..., _quat_columns(body)])
    return quat_wxyz_to_matrix(quat), q[..., :3] - body.skeleton.rest_joints_m[0]


def configuration_velocity(q: np.ndarray, body: BodyModel, fps: float) -> np.ndarray:
    """(T, nq) configurations -> (T, nv) velocities by backward differences (forward at t = 0)."""
    T = q.shape[0]
    v = np.zeros((T, body.nv))
    for t in range(1, T):
        v[t] = pin.difference(body.model, q[t - 1], q[t]) * fps
    if T > 1:
        v[0] = v[1]
    return v


@dataclass
class FrameTerms:
    """Dynamics and kinematics of one state (q, v), world frame (Y up), SMPL joint order.

    Attributes:
        M: (nv, nv) joint-space inertia matrix (symmetric).
        h: (nv,) nonlinear effects, Coriolis + centrifugal + gravity: M q_ddot + h = tau + J^T f.
        positions: (24, 3) joint origins.
        rotations: (24, 3, 3) global joint orientations.
        jacobians: (24, 3, nv) point Jacobians of the joint origins (LOCAL_WORLD_ALIGNED linear
            part: p_dot = J v), so J^T f is the generalised force of a world-frame force f there.
        velocities: (24, 3) joint origin velocities.
        jdot_v: (24, 3) J_dot v, the classical acceleration of each joint origin at q_ddot = 0.
    """

    M: np.ndarray
    h: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray
    jacobians: np.ndarray
    velocities: np.ndarray
    jdot_v: np.ndarray


# [p]x = p @ _SKEW reshaped to 3 x 3 (row-major [[0, -pz, py], [pz, 0, -px], [-py, px, 0]]):
# the cross-product matrices of many rows p in one product.
_SKEW = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0],
                  [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0],
                  [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
_NEG_SKEW = -_SKEW
_EYE3 = np.eye(3)
# The rows of J's angular-column block whose products sum to p, after the block itself:
# p_x = ([p]x R)_2. . R_1., p_y = ([p]x R)_0. . R_2., p_z = ([p]x R)_1. . R_0. (row-wise dot
# over each joint's 3 columns; rows 0-2 of J are [p]x R, rows 3-5 are R).
_ROWS_FOR_P = np.array([0, 1, 2, 3, 4, 5, 2, 0, 1, 4, 5, 3])[:, None]


def compute_frame_terms(body: BodyModel, data: pin.Data, q: np.ndarray, v: np.ndarray) -> FrameTerms:
    """M, h, joint positions, Jacobians and J_dot v for state (q, v), vectorised over the joints.

    One ``computeAllTerms`` (M, h and the world-frame joint Jacobians ``data.J``) plus one
    ``computeJointJacobiansTimeVariation`` (``data.dJ``); the per-joint quantities are read off
    those two 6 x nv matrices: the three angular columns of joint j are ``R_j`` (angular rows)
    and ``[p_j]x R_j`` (linear rows), which gives ``p_j``; a point Jacobian is
    ``S_j * [I, -[p_j]x] J`` with ``S_j`` the columns supporting joint j, and its time
    derivative times v is ``[I, -[p_j]x, -[p_dot_j]x] (S_j dJ_lin v, S_j dJ_ang v, S_j J_ang v)``.
    (Checked against ``getFrameJacobian`` / ``getFrameClassicalAcceleration`` in
    LOCAL_WORLD_ALIGNED in the tests.) Few, whole-array numpy calls: this runs once per frame.
    """
    model = body.model
    pin.computeAllTerms(model, data, q, v)
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    J = data.J
    nv = J.shape[1]
    cols = body.angular_columns
    n = len(cols) // 3
    JA = J[_ROWS_FOR_P, cols[None, :]]               # (12, 3n): J's 6 rows, then the rows p needs
    p = np.add.reduce((JA[6:9] * JA[9:]).reshape(3, n, 3), axis=-1).T  # (n, 3)
    # K_j = [I, -[p_j]x, -[p_dot_j]x], one 3 x 9 block per joint.
    K = np.empty((n, 3, 9))
    K[:, :, :3] = _EYE3
    K[:, :, 3:6] = (p @ _NEG_SKEW).reshape(n, 3, 3)
    jac = (K[:, :, :6].reshape(3 * n, 6) @ J).reshape(n, 3, nv)
    jac *= body.support_float[:, None, :]
    vel = (jac.reshape(3 * n, nv) @ v).reshape(n, 3)
    K[:, :, 6:] = (vel @ _NEG_SKEW).reshape(n, 3, 3)
    # Per joint, summed over its supporting columns: dJ v (linear, angular) and the angular
    # velocity J_ang v, in one product.
    X = np.empty((9, nv))
    np.multiply(data.dJ, v, out=X[:6])
    np.multiply(J[3:], v, out=X[6:])
    Y = body.support_float @ X.T                     # (n, 9)
    jdot_v = (K @ Y[:, :, None])[:, :, 0]
    return FrameTerms(data.M.copy(), data.nle.copy(), p, JA[3:6].reshape(3, n, 3).transpose(1, 0, 2), jac, vel,
                      jdot_v)
