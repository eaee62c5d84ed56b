"""Upper-body poses from anatomical angles: spine, collars, arms (local SMPL rotations).

Kinds describe arms as :class:`ArmPose` angles that mean the same for both sides (flexion lifts
the arm forward, abduction sideways, twist > 0 is external rotation); this module turns them into
SMPL local rotations, the right side being the mirror image of the left (``M R M`` with
``M = diag(-1, 1, 1)``). Neck and head are not set here: the solver aims them at the gaze.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from poseaug_stream.body.ik import axis_rotation
from poseaug_stream.body.rotations import axis_angle_to_matrix

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])
_MIRROR = np.diag([-1.0, 1.0, 1.0])
SPINE = (3, 6, 9)
# Joints of each arm: collar, shoulder, elbow, wrist, hand.
ARMS = ((13, 16, 18, 20, 22), (14, 17, 19, 21, 23))
SPINE_SHARE = (0.4, 0.3, 0.3)  # lumbar, lower and upper thoracic share of trunk bending


@dataclass
class ArmPose:
    """One arm over time; every field (T,) radians, 0 = hanging straight down, palm to the thigh.

    Attributes:
        flex: forward elevation about the shoulder's lateral axis (< 0 swings backward).
        abd: sideways elevation (pi/2 = horizontal, as in the T-pose); beyond ``hang`` it is
            raised in ``plane``. hang: the resting abduction.
        twist: humeral rotation about the arm, > 0 external (palm turns forward).
        elbow: elbow flexion. wrist_flex: palm-side wrist flexion. wrist_dev: wrist deviation.
        collar_elev: shoulder-girdle elevation. collar_fwd: protraction.
        plane: the plane ``abd`` raises the arm in beyond its hanging angle, 0 = sideways, pi/2 =
            straight forwards (an arm raised at 30 deg is in the scapular plane).
    """

    flex: np.ndarray
    abd: np.ndarray
    twist: np.ndarray
    elbow: np.ndarray
    wrist_flex: np.ndarray
    wrist_dev: np.ndarray
    collar_elev: np.ndarray
    collar_fwd: np.ndarray
    plane: np.ndarray
    hang: np.ndarray

    @classmethod
    def relaxed(cls, num_frames: int, hang_rad: float, elbow_rad: float) -> "ArmPose":
        """Arms hanging ``hang_rad`` away from the body with a relaxed elbow."""
        z = np.zeros(num_frames)
        return cls(z.copy(), z + hang_rad, z.copy(), z + elbow_rad, z + np.radians(5.0), z.copy(),
                   z.copy(), z.copy(), z.copy(), z + hang_rad)

    def plus(self, **deltas: np.ndarray | float) -> "ArmPose":
        """A copy with ``deltas`` added to the named fields."""
        return replace(self, **{k: getattr(self, k) + v for k, v in deltas.items()})


def _left_arm(p: ArmPose) -> list[np.ndarray]:
    collar = axis_rotation(Z, p.collar_elev) @ axis_rotation(Y, -p.collar_fwd)
    # Hang, raise about the axis normal to the raising plane (Z sideways, -X forwards), swing
    # forward about the lateral axis; external rotation of the left humerus is a negative turn
    # about its bone axis (+X).
    raise_axis = np.stack([-np.sin(p.plane), np.zeros_like(p.plane), np.cos(p.plane)], axis=-1)
    raised = _about(raise_axis, p.abd - p.hang)
    shoulder = (axis_rotation(X, -p.flex) @ raised @ axis_rotation(Z, p.hang - np.pi / 2)
                @ axis_rotation(X, -p.twist))
    elbow = axis_rotation(Y, -p.elbow)
    wrist = axis_rotation(Z, -p.wrist_flex) @ axis_rotation(Y, p.wrist_dev)
    hand = axis_rotation(Z, -0.3 * p.wrist_flex)
    return [collar, shoulder, elbow, wrist, hand]


def _about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (T, 3, 3) about per-frame unit axes (T, 3) by angles (T,)."""
    return axis_angle_to_matrix(axis * np.asarray(angle)[:, None])


def spine_rotations(flex: np.ndarray, lateral: np.ndarray, twist: np.ndarray) -> list[np.ndarray]:
    """Trunk flexion (> 0 forward), lateral bend (> 0 to the left) and twist (> 0 turns the
    chest left), each (T,) radians for the whole trunk -> three (T, 3, 3) local spine rotations."""
    return [axis_rotation(Y, w * twist) @ axis_rotation(X, w * flex) @ axis_rotation(Z, -w * lateral)
            for w in SPINE_SHARE]


def upper_body(num_frames: int, left: ArmPose, right: ArmPose, spine_flex: np.ndarray,
               spine_lateral: np.ndarray, spine_twist: np.ndarray) -> np.ndarray:
    """(T, 24, 3, 3) local rotations with spine and arms set; every other joint identity."""
    local = np.tile(np.eye(3), (num_frames, 24, 1, 1))
    for j, r in zip(SPINE, spine_rotations(spine_flex, spine_lateral, spine_twist)):
        local[:, j] = r
    for j, r in zip(ARMS[0], _left_arm(left)):
        local[:, j] = r
    for j, r in zip(ARMS[1], _left_arm(right)):
        local[:, j] = _MIRROR @ r @ _MIRROR
    return local
