"""The calibration lead: what a person does before a capture, prepended to a clip for replay.

A captured clip (a BVH take, an AMASS sequence) starts in the middle of a motion; the live
calibration (:mod:`poseaug_stream.stream.calibration`) asks for 3 s of sensor 1 held still on the
body's axes, then 3 s of T-pose, each after a 3 s countdown. :func:`with_calibration_lead` puts
that in front of the clip, on the same body (its skeleton, gender, floor height), so that
``poseaug imu synth`` makes a file a mock device can replay through ``poseaug stream
--calibrate`` exactly as a person with a suit would stream it:

1. ``align``: standing still, arms at the sides, holding the reference sensor with its axes on
   the body's (x left, y up, z forward) with a small hand tremor: its orientation is G (up to
   the tremor), its specific force gravity alone;
2. ``tpose``: the arms raised (``raise_s``), then the T-pose (SMPL's rest pose, facing +z), the
   reference sensor strapped back on its bone;
3. ``to_motion``: a smooth move from the T-pose into the clip's first frame (its heading and
   position; the root leaves at rest and arrives with the clip's velocity);
4. the clip itself (segment named ``motion``).

Sensor orientations, accelerations and gyro come from :func:`~poseaug_stream.imu.synth.synthesize_imu`
over the whole sequence with the caller's mountings (so the lead has the same sensor-to-bone
offsets the calibration must recover), and the caller's noise goes over all of it. The segments
are stored in the IMU file (:attr:`~poseaug_stream.data.imu_sequence.ImuSequence.segments`) so that
evaluation skips the lead.

Timing: the flow's step 1 ends 6 s after the first sample the host sees, step 2 captures from
3 s after that. ``align_s`` = 7.5 s leaves 1.5 s for a host that joins late (a mock device starts
when the port is opened: ~0.05 s); the T-pose is reached at ``align_s + raise_s`` = 8.5 s, before
step 2's capture starts (9 s at the earliest), and held to 16 s, past its latest end (13.5 s).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from poseaug_stream.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.errors import InputError
from poseaug_stream.imu.frames import global_free_acc_to_sensor_specific_force, orientation_to_gyro
from poseaug_stream.data.imu_sequence import ImuSequence

# SMPL-24 joints the lead moves: the shoulders lower the arms; the feet set the floor height.
_LEFT_SHOULDER, _RIGHT_SHOULDER = 16, 17
_FEET = (7, 8, 10, 11)  # ankles and toes


@dataclass(frozen=True)
class LeadConfig:
    """Durations (s) of the lead's parts (module docstring: why these), the arms' angle below
    horizontal while standing (75 deg: hanging at the sides, clear of the hips), the hand tremor
    of the held sensor (0.2 deg RMS: a steady hand; the stillness limit is 3 deg), the index of
    the reference sensor (0: left_forearm, the flow's sensor 1) and the tremor's seed."""

    align_s: float = 7.5
    raise_s: float = 1.0
    tpose_s: float = 7.5
    to_motion_s: float = 1.5
    arms_down_deg: float = 75.0
    tremor_deg: float = 0.2
    reference: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("align_s", "raise_s", "tpose_s", "to_motion_s"):
            if not getattr(self, name) > 0:
                raise InputError(None, name, f"must be > 0 s, got {getattr(self, name)}")
        if not 0 <= self.tremor_deg <= 3.0:
            raise InputError(None, "tremor_deg", f"must be within 0..3 deg (a still hand), got {self.tremor_deg}")


def _frames(seconds: float, fps: float) -> int:
    return max(2, int(round(seconds * fps)))


def _smoothstep(n: int) -> np.ndarray:
    """(n,) easing weights strictly between 0 and 1, zero slope at both ends."""
    u = np.arange(1, n + 1) / (n + 1)
    return u * u * (3.0 - 2.0 * u)


def _slerp_matrices(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(..., 3, 3) x2 and (n,) weights -> (n, ..., 3, 3) ``a exp(w log(a^T b))``."""
    rel = matrix_to_axis_angle(np.swapaxes(a, -1, -2) @ b)  # (..., 3)
    return a[None] @ axis_angle_to_matrix(w.reshape((-1,) + (1,) * rel.ndim) * rel[None])


def _stand_pose(arms_down_deg: float) -> np.ndarray:
    """(24, 3, 3) local rotations: the rest pose with the arms lowered to the sides."""
    rot = np.tile(np.eye(3), (24, 1, 1))
    a = np.radians(arms_down_deg)
    # the left arm points +x: a turn about +z by -a lowers it; the right arm (-x) needs +a
    rot[_LEFT_SHOULDER] = axis_angle_to_matrix(np.array([0.0, 0.0, -a]))
    rot[_RIGHT_SHOULDER] = axis_angle_to_matrix(np.array([0.0, 0.0, a]))
    return rot


def lead_motion(motion: MotionSequence, config: LeadConfig = LeadConfig()) -> tuple[MotionSequence, list]:
    """``motion`` with the lead in front (same body, rate, name) and the segments
    ``[(name, start, stop), ...]``: "align", "tpose", "to_motion", "motion"."""
    fps = motion.fps
    if motion.num_frames < 2:
        raise InputError(motion.name or None, "rotations", f"need at least 2 frames, got {motion.num_frames}")
    stand = _stand_pose(config.arms_down_deg)
    rest = np.tile(np.eye(3), (24, 1, 1))
    # the body stands where the clip starts, feet at the clip's first-frame foot height
    first = motion.slice(0, 1)
    _, joints0 = first.forward_kinematics()
    _, rest_joints = replace(first, rotations=rest[None], trans_m=np.zeros((1, 3))).forward_kinematics()
    floor_y = joints0[0, list(_FEET), 1].min()
    lead_trans = np.array([motion.trans_m[0, 0], floor_y - rest_joints[0, list(_FEET), 1].min(), motion.trans_m[0, 2]])

    n_align, n_raise = _frames(config.align_s, fps), _frames(config.raise_s, fps)
    n_tpose, n_move = _frames(config.tpose_s, fps), _frames(config.to_motion_s, fps)
    w_move = _smoothstep(n_move)
    parts_rot = [np.repeat(stand[None], n_align, 0), _slerp_matrices(stand, rest, _smoothstep(n_raise)),
                 np.repeat(rest[None], n_tpose, 0), _slerp_matrices(rest, motion.rotations[0], w_move)]
    # root: cubic Hermite from rest to the clip's first position, arriving with its velocity
    dur = (n_move + 1) / fps
    v1 = (motion.trans_m[1] - motion.trans_m[0]) * fps
    u = (np.arange(1, n_move + 1) / (n_move + 1))[:, None]
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    move_trans = lead_trans + h01 * (motion.trans_m[0] - lead_trans) + h11 * dur * v1
    n_still = n_align + n_raise + n_tpose
    trans = np.concatenate([np.repeat(lead_trans[None], n_still, 0), move_trans, motion.trans_m])
    rot = np.concatenate(parts_rot + [motion.rotations])
    bounds = np.cumsum([0, n_align, n_raise + n_tpose, n_move, motion.num_frames])
    segments = [(name, int(a), int(b)) for name, a, b in zip(("align", "tpose", "to_motion", "motion"),
                                                              bounds[:-1], bounds[1:])]
    extras = {k: v for k, v in motion.extras.items() if not (np.ndim(v) and len(v) == motion.num_frames)}
    return replace(motion, rotations=rot, trans_m=trans, extras=extras), segments


def hold_reference_sensor(imu: ImuSequence, align: tuple[int, int], config: LeadConfig = LeadConfig()) -> ImuSequence:
    """``imu`` with its reference sensor held on the body's axes over frames ``align``: orientation
    G plus a seeded hand tremor, specific force gravity alone (``frame="sensor"``) or zero free
    acceleration (``frame="global"``); the gyro follows the new orientations."""
    a, b = align
    rng = np.random.default_rng(config.seed)
    tremor = axis_angle_to_matrix(rng.normal(0.0, np.radians(config.tremor_deg) / np.sqrt(3), (b - a, 3)))
    ori, acc = imu.ori.copy(), imu.acc_m_s2.copy()
    ref = config.reference
    ori[a:b, ref] = tremor
    still = np.zeros((b - a, 3))
    acc[a:b, ref] = global_free_acc_to_sensor_specific_force(still, tremor) if imu.frame == "sensor" else still
    gyro = None if imu.gyro_rad_s is None else orientation_to_gyro(ori, imu.fps)
    return replace(imu, ori=ori, acc_m_s2=acc, gyro_rad_s=gyro)


def random_mounting(max_deg: float, num_sensors: int = 6, seed: int = 0) -> np.ndarray:
    """(S, 3, 3) sensor-to-joint rotations of a suit strapped on by hand: each sensor turned by
    30-100 % of ``max_deg`` about a random axis (seeded)."""
    if not 0 <= max_deg <= 180:
        raise InputError(None, "mounting_deg", f"must be within 0..180 deg, got {max_deg}")
    rng = np.random.default_rng([seed, 0x4D4F554E])  # its own stream: the noise seed stays independent
    axes = rng.normal(size=(num_sensors, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    return axis_angle_to_matrix(axes * np.radians(rng.uniform(0.3 * max_deg, max_deg, (num_sensors, 1))))


def synthesize_with_calibration_lead(motion: MotionSequence, *, frame: str = "sensor",
                                     mounting: np.ndarray | None = None, config: LeadConfig = LeadConfig(),
                                     smooth_n: int = 4, ends: str = "zero") -> ImuSequence:
    """Virtual IMUs of the lead and ``motion`` (module docstring), segments marked, ``mounting``
    (default: none, the identity) recorded as the truth a calibration should recover."""
    from poseaug_stream.imu.sites import load_sites
    from poseaug_stream.imu.synth import synthesize_imu

    full, segments = lead_motion(motion, config)
    if mounting is None:
        mounting = np.tile(np.eye(3), (len(load_sites()), 1, 1))
    imu = synthesize_imu(full, frame=frame, mounting=mounting, smooth_n=smooth_n, ends=ends)
    if not 0 <= config.reference < imu.num_sensors:
        raise InputError(motion.name or None, "reference", f"sensor {config.reference} of {imu.num_sensors}")
    imu = hold_reference_sensor(imu, segments[0][1:], config)
    return replace(imu, segments=tuple(segments), source=f"{imu.source}+calibration_lead")
