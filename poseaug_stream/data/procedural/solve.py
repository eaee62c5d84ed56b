"""Turn a :class:`BodyPlan` into SMPL local rotations and root translation.

In order: add the performer's small smooth per-joint noise; lower the pelvis wherever a leg
cannot reach its ankle target with a slightly bent knee (by a smooth curve that is never below
what is needed, so planted feet stay exactly planted); draw airborne feet the pelvis still
leaves out of reach towards the hip; solve each leg by analytic two-bone IK with the knee turned
towards the foot's heading; let a foot well clear of the ground follow its shank within the
ankle's range; aim neck and head (half each) at the gaze. Y up, metres, radians.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from poseaug_stream.body.ik import axis_rotation, hinge_distance_m, solve_two_bone
from poseaug_stream.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from poseaug_stream.body.skeleton import Skeleton
from poseaug_stream.data.procedural.curves import minjerk, smooth_noise, smooth_upper_bound
from poseaug_stream.data.procedural.feet import ANKLES, HIPS, KNEES, TOES
from poseaug_stream.data.procedural.pelvis import stepping_activity
from poseaug_stream.data.procedural.plan import BodyPlan
from poseaug_stream.data.procedural.upper import ARMS, SPINE

logger = logging.getLogger(__name__)

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
KNEE_RANGE_RAD = (0.0, np.radians(150.0))
# Per-joint noise amplitude (deg RMS at style.noise = 1): small, slow postural wander.
NOISE_DEG = {SPINE[0]: 0.8, SPINE[1]: 0.6, SPINE[2]: 0.6, ARMS[0][0]: 0.8, ARMS[1][0]: 0.8,
             ARMS[0][1]: 1.5, ARMS[1][1]: 1.5, ARMS[0][2]: 1.5, ARMS[1][2]: 1.5,
             ARMS[0][3]: 2.5, ARMS[1][3]: 2.5, ARMS[0][4]: 1.5, ARMS[1][4]: 1.5}
PELVIS_NOISE_DEG = 0.6
GAZE_NOISE_DEG = (4.0, 2.0)  # yaw, pitch: the head looks around a little
REACH_SMOOTH_S = 0.05  # time scale of the pelvis lowering where legs are at full stretch
KNEE_MIN_STEPPING_RAD = np.radians(5.0)  # stance knees in gait: ~5-15 deg
SWING_KNEE_EXTRA_RAD = np.radians(10.0)  # airborne legs keep this much more knee flexion
ANKLE_SWING_RANGE_RAD = (np.radians(-32.0), np.radians(45.0))  # dorsi (-) / plantar (+) in swing
ANKLE_SWING_SIDE_RAD = (np.radians(-22.0), np.radians(22.0))  # inversion / eversion in swing


@dataclass(frozen=True)
class Solved:
    """Solver output: (T, 24, 3, 3) local rotations, (T, 3) SMPL translation, (T, 3) pelvis used."""

    rotations: np.ndarray
    trans_m: np.ndarray
    pelvis_m: np.ndarray


def _with_noise(plan: BodyPlan, t: np.ndarray, rng: np.random.Generator, gain: float):
    joints = list(NOISE_DEG)
    n = smooth_noise(t, rng, 3 * len(joints) + 3 + 2, band_hz=(0.05, 0.35))
    amp = np.radians([NOISE_DEG[j] for j in joints for _ in range(3)] + [PELVIS_NOISE_DEG] * 3
                     + list(GAZE_NOISE_DEG)) * gain
    n = n * amp
    upper = plan.upper.copy()
    upper[:, joints] = upper[:, joints] @ axis_angle_to_matrix(n[:, : 3 * len(joints)].reshape(-1, len(joints), 3))
    k = 3 * len(joints)
    pelvis_rot = plan.pelvis_rot @ axis_angle_to_matrix(n[:, k : k + 3])
    return upper, pelvis_rot, plan.gaze_yaw + n[:, k + 3], plan.gaze_pitch + n[:, k + 4]


def _reach_m(skeleton: Skeleton, side: int, knee_rad) -> np.ndarray:
    off = skeleton.offsets_m
    return hinge_distance_m(off[KNEES[side]], off[ANKLES[side]], X, knee_rad) * (1 - 1e-7)


def reach_limited_height(pelvis_m: np.ndarray, pelvis_rot: np.ndarray, ankles_m: np.ndarray,
                         skeleton: Skeleton, fps: float, knee_min_rad: np.ndarray) -> np.ndarray:
    """(T,) pelvis heights at or below ``pelvis_m[:, 1]`` from which both legs reach their ankle
    targets (T, 2, 3) with the knees flexed at least ``knee_min_rad`` (T, 2); lowered by a smooth
    curve only where needed."""
    off = skeleton.offsets_m
    limit = np.full(pelvis_m.shape[0], np.inf)
    for side in (0, 1):
        hip_off = pelvis_rot @ off[HIPS[side]]
        reach = _reach_m(skeleton, side, knee_min_rad[:, side])
        d_xz = pelvis_m[:, [0, 2]] + hip_off[:, [0, 2]] - ankles_m[:, side, [0, 2]]
        vertical = np.sqrt(np.maximum(reach**2 - np.sum(d_xz**2, axis=1), 0.0))
        limit = np.minimum(limit, ankles_m[:, side, 1] + vertical - hip_off[:, 1])
    excess = np.maximum(pelvis_m[:, 1] - limit, 0.0)
    return pelvis_m[:, 1] - smooth_upper_bound(excess, REACH_SMOOTH_S, fps)


def tuck_swing_targets(ankles_m: np.ndarray, hips_m: np.ndarray, skeleton: Skeleton, free: np.ndarray,
                       knee_min_rad: np.ndarray) -> np.ndarray:
    """Ankle targets (T, 2, 3) with airborne feet (``free`` (T, 2) > 0) drawn towards the hip
    (along the hip-ankle line, i.e. up and in) where the knee would be straighter than
    ``knee_min_rad`` (T, 2); a safety net for what the pelvis height could not provide."""
    out = ankles_m.copy()
    k = 0.005  # m: rounding of the soft cap
    for side in (0, 1):
        v = ankles_m[:, side] - hips_m[:, side]
        d = np.linalg.norm(v, axis=1)
        cap = _reach_m(skeleton, side, knee_min_rad[:, side])
        soft = cap - k * np.logaddexp(0.0, (cap - d) / k)
        d_new = d - free[:, side] * np.maximum(d - soft, 0.0)
        out[:, side] = hips_m[:, side] + v * (d_new / np.maximum(d, 1e-9))[:, None]
    return out


def _soft_clip(x: np.ndarray, lo: float, hi: float, k: float) -> np.ndarray:
    """``x`` eased into [lo, hi] (softplus shoulders of width ``k``; unchanged well inside)."""
    return x - k * np.logaddexp(0.0, (x - hi) / k) + k * np.logaddexp(0.0, (lo - x) / k)


def _soft_limit_ankle(ankle_rot: np.ndarray, pitch_weight: np.ndarray, side_weight: np.ndarray) -> np.ndarray:
    """Ankle rotations (T, 3, 3) with dorsi/plantarflexion (x) and inversion/eversion (z) eased
    into their ranges where the weights (T,) are > 0: a swinging foot follows the shank instead
    of keeping its designed world orientation."""
    aa = matrix_to_axis_angle(ankle_rot)
    k = np.radians(4.0)
    for axis, (lo, hi), w in ((0, ANKLE_SWING_RANGE_RAD, pitch_weight), (2, ANKLE_SWING_SIDE_RAD, side_weight)):
        x = aa[:, axis]
        aa[:, axis] = x + w * (_soft_clip(x, lo, hi, k) - x)
    return axis_angle_to_matrix(aa)


def _rest_pole(upper: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """(3,) the knee direction of the rest leg (roughly +Z): with it, a leg whose foot is where
    the rest pose puts it solves to exactly the rest rotations."""
    a = upper + lower
    a = a / np.linalg.norm(a)
    n = X - (X @ a) * a
    return np.cross(a, n / np.linalg.norm(n))


def solve_plan(plan: BodyPlan, skeleton: Skeleton, t: np.ndarray, fps: float,
               rng: np.random.Generator, noise_gain: float) -> Solved:
    """Local rotations and translation that realise ``plan`` on ``skeleton``."""
    upper, pelvis_rot, gaze_yaw, gaze_pitch = _with_noise(plan, t, rng, noise_gain * plan.noise)
    feet = plan.feet
    pelvis = plan.pelvis_m.copy()
    # A stepping leg never locks straight: near full extension the knee angle is so sensitive to
    # the hip-ankle distance that millimetres of pelvis motion would whip the knee. A leg that
    # has just left the ground keeps it bent further (a straight trailing leg would whip at
    # toe-off); reaching forward for the next step it may straighten again.
    early = feet.free * (1.0 - minjerk((feet.phase - 0.45) / 0.25))
    knee_min = (KNEE_MIN_STEPPING_RAD * stepping_activity(feet, fps))[:, None] + SWING_KNEE_EXTRA_RAD * early
    pelvis[:, 1] = reach_limited_height(pelvis, pelvis_rot, feet.ankle_m, skeleton, fps, knee_min)
    off = skeleton.offsets_m
    hips = np.stack([pelvis + pelvis_rot @ off[HIPS[s]] for s in (0, 1)], axis=1)
    targets = tuck_swing_targets(feet.ankle_m, hips, skeleton, feet.free, knee_min)

    local = upper
    local[:, 0] = pelvis_rot
    knee_out = plan.knee_out()
    unreached = 0
    for side in (0, 1):
        hip, knee, ankle, toe = HIPS[side], KNEES[side], ANKLES[side], TOES[side]
        hip_pos = hips[:, side]
        pole_yaw = feet.yaw[:, side] + (knee_out if side == 0 else -knee_out)
        pole = axis_rotation(Y, pole_yaw) @ _rest_pole(off[knee], off[ankle])
        sol = solve_two_bone(off[knee], off[ankle], X, targets[:, side] - hip_pos, pole, KNEE_RANGE_RAD)
        unreached += int((~sol.reached).sum())
        knee_rot = axis_rotation(X, sol.hinge_angle_rad)
        local[:, hip] = np.swapaxes(pelvis_rot, -1, -2) @ sol.upper_rot
        local[:, knee] = knee_rot
        ankle_rot = np.swapaxes(sol.upper_rot @ knee_rot, -1, -2) @ feet.rot[:, side]
        # Only a foot well clear of the ground may pitch away from its design (its toes or heel
        # would dip); a sideways roll lowers a foot edge by less, so any airborne foot may roll.
        local[:, ankle] = _soft_limit_ankle(ankle_rot, feet.clear[:, side], feet.free[:, side])
        local[:, toe] = axis_rotation(X, feet.toe_rad[:, side])
    if unreached:
        logger.debug("leg IK: %d foot-frames out of reach", unreached)

    chest = pelvis_rot @ local[:, SPINE[0]] @ local[:, SPINE[1]] @ local[:, SPINE[2]]
    gaze = axis_rotation(Y, gaze_yaw) @ axis_rotation(X, gaze_pitch)
    half = axis_angle_to_matrix(0.5 * matrix_to_axis_angle(np.swapaxes(chest, -1, -2) @ gaze))
    local[:, 12] = half
    local[:, 15] = half
    return Solved(local, pelvis - skeleton.rest_joints_m[0], pelvis)
