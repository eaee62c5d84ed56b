"""Foot trajectories from a list of footsteps: planted in stance, a clearance arc in swing.

A :class:`Step` places one foot flat at a ground position and heading for ``[t_land, t_lift]``;
between two steps of the same foot the foot first rolls on its ball (heel rising), then swings
with minimum-jerk progress (optionally rising before moving, for stairs up, or moving before
sinking, for stairs down) and a clearance bump, and lands rolling on its heel (or ball) down to
flat. The free swing's ankle height is raised by exactly what keeps heel and ball above the
interpolated ground. Side 0 is the left foot, 1 the right. Y up, metres, radians, yaw about +Y
(0 = facing +Z).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from poseaug_stream.body.ik import axis_rotation
from poseaug_stream.body.skeleton import Skeleton
from poseaug_stream.data.procedural.curves import envelope, minjerk, skewed_window, smooth_abs, window, wrap_angle

ANKLES = (7, 8)
TOES = (10, 11)
HIPS = (1, 2)
KNEES = (4, 5)
# Sole geometry the SMPL joints do not give: the back of the heel behind the ankle joint and
# the toe tips beyond the toe joint (an SMPL foot is ~25 cm long), at scale 1.
HEEL_BEHIND_ANKLE_M = 0.055
TOE_TIP_BEYOND_TOE_JOINT_M = 0.06
# Lead profiles of a free swing: (horizontal start, end, vertical start, end) as fractions of it;
# "lift" rises before it moves (stairs up), "reach" moves before it sinks (stairs down).
LEADS = {"even": (0.0, 1.0, 0.0, 1.0), "lift": (0.25, 1.0, 0.0, 0.55), "reach": (0.0, 0.6, 0.35, 1.0)}
TOE_RELAX_CLEARANCE_M = 0.04  # sole clearance at which bent toes have relaxed (the tips clear the ground)
_PITCH_EPS = 0.02  # rad: rounding of |sin(pitch)| where the lowest sole point swaps heel <-> ball


@dataclass(frozen=True)
class FootGeometry:
    """Where the soles are relative to the SMPL foot joints, per side (0 left, 1 right).

    Attributes:
        ankle_height_m: (2,) ankle joint above the sole of a flat foot.
        heel_m, ball_m: (2, 3) heel and ball sole points in the ankle's frame (rest orientation).
        tip_m: (2, 3) toe-tip sole point in the toe joint's frame.
        stance_ankles_m: (2, 3) rest ankle positions relative to the stance centre (the ground
            point under the ankles' midpoint), i.e. the canonical standing stance.
        stance_pelvis_m: (3,) rest pelvis joint relative to the stance centre.
        floor_height_m: the skeleton's floor height (trans_y = -floor_height_m stands on y = 0).
        toe_height_m: (2,) toe joint above the sole. scale: the skeleton's uniform scale.
    """

    ankle_height_m: np.ndarray
    heel_m: np.ndarray
    ball_m: np.ndarray
    tip_m: np.ndarray
    stance_ankles_m: np.ndarray
    stance_pelvis_m: np.ndarray
    floor_height_m: float
    toe_height_m: np.ndarray
    scale: float = 1.0

    @classmethod
    def from_skeleton(cls, skeleton: Skeleton) -> "FootGeometry":
        rest = skeleton.rest_joints_m
        floor = skeleton.floor_height_m
        s = skeleton.scale
        ankle = rest[list(ANKLES)]
        toe = rest[list(TOES)]
        h_a = ankle[:, 1] - floor
        toe_h = toe[:, 1] - floor
        toe_rel = toe - ankle
        heel = np.stack([np.zeros(2), -h_a, np.full(2, -HEEL_BEHIND_ANKLE_M * s)], axis=1)
        ball = toe_rel - np.stack([np.zeros(2), toe_h, np.zeros(2)], axis=1)
        fwd = toe_rel * np.array([1.0, 0.0, 1.0])
        fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
        tip = TOE_TIP_BEYOND_TOE_JOINT_M * s * fwd - np.stack([np.zeros(2), toe_h, np.zeros(2)], axis=1)
        centre = np.array([ankle[:, 0].mean(), floor, ankle[:, 2].mean()])
        return cls(h_a, heel, ball, tip, ankle - centre, rest[0] - centre, float(floor), toe_h, float(s))

    @property
    def stand_pelvis_height_m(self) -> float:
        """Pelvis joint height above the ground when standing in the rest pose."""
        return float(self.stance_pelvis_m[1])

    def stance_xz(self, centre_xz: np.ndarray, heading: float, side: int) -> np.ndarray:
        """(2,) ground position of one ankle in the canonical stance about ``centre_xz``."""
        c, s_ = np.cos(heading), np.sin(heading)
        x, z = self.stance_ankles_m[side, 0], self.stance_ankles_m[side, 2]
        return np.asarray(centre_xz, float) + np.array([c * x + s_ * z, -s_ * x + c * z])


@dataclass
class Step:
    """One placement of one foot, flat, and the swing that brought it there.

    Attributes:
        side: 0 left, 1 right. xz: (2,) ankle position on the ground plane. yaw: foot heading.
        ground: height of the surface it stands on. t_land, t_lift: stance interval (s); use
            -inf / inf for a foot already standing at the start / staying at the end.
        clearance: peak lift of the sole in the swing that lands here (m).
        pitch_off: toes-down pitch at push-off (rad, > 0); pitch_land: pitch before landing
            (> 0 toes down, < 0 toes up). lead: a key of ``LEADS``. peak: where the lift peaks.
        roll: fractions (a, b) of the swing: the foot rolls on its ball until a, swings free
            until b, then rolls down on its heel (toes-up landing) or ball (toes-down) to flat.
    """

    side: int
    xz: np.ndarray
    yaw: float
    ground: float
    t_land: float
    t_lift: float
    clearance: float = 0.05
    pitch_off: float = 0.0
    pitch_land: float = 0.0
    lead: str = "even"
    peak: float = 0.5
    roll: tuple[float, float] = (0.15, 0.9)


@dataclass
class FeetTrack:
    """Both feet over time. Shapes (T, 2, ...) with side on axis 1.

    Attributes:
        ankle_m: (T, 2, 3) ankle joint targets. rot: (T, 2, 3, 3) global foot rotations.
        yaw, pitch: (T, 2) foot heading and pitch (> 0 toes down). toe_rad: (T, 2) toe-joint flexion.
        contact: (T, 2) planted flat (ankle and toe joints still). grounded: (T, 2) the sole
        touches the ground (planted, or rolling on ball or heel). level_m: (T, 2) ground level the foot moves over,
        interpolated through the swing (continuous). lift_m: (T, 2) clearance part of the sole height.
        phase: (T, 2) progress through the current swing, 0..1 (0 in stance).
        free: (T, 2) 0..1 weight of the free (airborne) part of a swing, 0 when the sole is down.
        clear: (T, 2) 0..1 weight of being well clear of the ground (near the swing's peak lift).
    """

    ankle_m: np.ndarray
    rot: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    toe_rad: np.ndarray
    contact: np.ndarray
    grounded: np.ndarray
    level_m: np.ndarray
    lift_m: np.ndarray
    phase: np.ndarray
    free: np.ndarray
    clear: np.ndarray


def _turn(v: np.ndarray, yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """``R_y(yaw) @ R_x(pitch) @ v`` for (T, 3) vectors and (T,) angles."""
    c, s = np.cos(pitch), np.sin(pitch)
    y = v[:, 1] * c - v[:, 2] * s
    z = v[:, 1] * s + v[:, 2] * c
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.stack([cy * v[:, 0] + sy * z, y, -sy * v[:, 0] + cy * z], axis=1)


def _side_track(steps: list[Step], t: np.ndarray, foot: FootGeometry, side: int) -> dict[str, np.ndarray]:
    steps = sorted(steps, key=lambda st: st.t_land)
    if not steps:
        raise ValueError(f"no steps for side {side}")
    if steps[0].t_land > t[0]:
        raise ValueError("the first step of each foot must be standing at the start (t_land <= t[0])")
    for a, b in zip(steps[:-1], steps[1:]):
        if not (a.t_land <= a.t_lift < b.t_land):
            raise ValueError(f"steps of side {side} overlap in time: {a.t_land, a.t_lift} then {b.t_land}")
    land = np.array([st.t_land for st in steps])
    lift = np.array([st.t_lift for st in steps])
    h_a = foot.ankle_height_m[side]
    flat = np.array([[st.xz[0], st.ground + h_a, st.xz[1]] for st in steps], dtype=np.float64)
    yaw = np.array([st.yaw for st in steps])
    ground = np.array([st.ground for st in steps])

    k = np.clip(np.searchsorted(land, t, side="right") - 1, 0, len(steps) - 1)
    stance = t <= lift[k]
    n = np.minimum(k + 1, len(steps) - 1)  # the step a swing lands on
    s = np.where(stance, 0.0, np.clip((t - lift[k]) / np.maximum(land[n] - lift[k], 1e-9), 0.0, 1.0))

    def of(attr):  # the landing step's swing parameter, per frame
        return np.array([getattr(st, attr) for st in steps], dtype=np.float64)[n]

    roll = np.array([st.roll for st in steps])[n]
    pitch_off, pitch_land = of("pitch_off"), of("pitch_land")
    # Toes-down push-off peaking at toe-off; the landing pitch builds through the swing and
    # peaks at touch-down, then rolls to flat.
    off_stop = np.clip(2.0 * roll[:, 0] + 0.15, 0.3, 0.8)
    off_peak = np.clip(roll[:, 0] + 0.02, 0.35 * off_stop, 0.65 * off_stop)
    pitch = (pitch_off * skewed_window(s, 0.0, off_stop, off_peak)
             + pitch_land * skewed_window(s, 0.4, 1.0, np.clip(roll[:, 1], 0.55, 0.85)))
    # The free swing runs over u in [0, 1]; before it the foot rolls on its ball, after it on
    # the heel (toes-up landing) or the ball (toes-down landing).
    u = np.clip((s - roll[:, 0]) / np.maximum(roll[:, 1] - roll[:, 0], 1e-9), 0.0, 1.0)
    lead = np.array([LEADS[st.lead] for st in steps])[n]
    m_h = minjerk((u - lead[:, 0]) / (lead[:, 1] - lead[:, 0]))
    m_v = minjerk((u - lead[:, 2]) / (lead[:, 3] - lead[:, 2]))
    peak = np.clip(of("peak"), 0.3, 0.7)
    lift_m = of("clearance") * window(u ** (np.log(0.5) / np.log(peak)), 0.0, 1.0)
    level = ground[k] + (ground[n] - ground[k]) * m_v
    f_yaw = yaw[k] + wrap_angle(yaw[n] - yaw[k]) * m_h

    # A sole reference point travels from the ball (where the foot leaves the ground) to the
    # landing pivot; the ankle hangs off it at the current yaw and pitch, so each roll pivots
    # exactly on its sole point. Mid-swing the reference slides from one point to the other.
    ball = np.broadcast_to(foot.ball_m[side], (t.size, 3))
    pivot_on = np.where((pitch_land <= 0)[:, None], foot.heel_m[side], foot.ball_m[side])
    ref_start = flat[k] + _turn(ball, yaw[k], np.zeros(t.size))
    ref_stop = flat[n] + _turn(pivot_on, yaw[n], np.zeros(t.size))
    ref = ref_start + (ref_stop - ref_start) * m_h[:, None]
    ref_rel = ball + (pivot_on - ball) * minjerk((u - 0.35) / 0.3)[:, None]
    p_xz = (ref - _turn(ref_rel, f_yaw, pitch))[:, [0, 2]]
    # Ankle above the lowest of heel and ball for the current pitch (exactly h_a when flat).
    l_ball, b_heel = foot.ball_m[side, 2], -foot.heel_m[side, 2]
    sin_p = np.sin(pitch)
    need = (h_a * np.cos(pitch) + 0.5 * (l_ball - b_heel) * sin_p
            + 0.5 * (l_ball + b_heel) * smooth_abs(sin_p, _PITCH_EPS))
    # Toes stay flat on the ground while the foot rolls on its ball, and relax once it is clear;
    # the toe joint sits above the sole, so rolling lowers it: lift the foot by as much.
    toes_down = 1.0 - minjerk(lift_m / (TOE_RELAX_CLEARANCE_M * foot.scale))
    toe = -np.maximum(pitch, 0.0) * toes_down
    need = need + foot.toe_height_m[side] * (1.0 - np.cos(np.maximum(pitch, 0.0))) * toes_down
    ankle = np.stack([p_xz[:, 0], level + lift_m + need, p_xz[:, 1]], axis=1)
    free = np.where(stance, 0.0, envelope(u, 0.0, 1.0, 0.12))
    clear = free * minjerk(lift_m / np.maximum(0.8 * of("clearance"), 1e-6))
    grounded = stance | (u <= 0.0) | (u >= 1.0)

    for arr in (pitch, toe, lift_m):
        arr[stance] = 0.0
    ankle[stance] = flat[k][stance]
    f_yaw[stance] = yaw[k][stance]
    level[stance] = ground[k][stance]
    return {"ankle_m": ankle, "yaw": f_yaw, "pitch": pitch, "toe_rad": toe, "contact": stance,
            "grounded": grounded, "level_m": level, "lift_m": lift_m, "phase": s, "free": free,
            "clear": clear}


def build_feet_track(steps: list[Step], t: np.ndarray, foot: FootGeometry) -> FeetTrack:
    """Evaluate both feet's footsteps at times ``t`` (T,)."""
    sides = [_side_track([st for st in steps if st.side == s], t, foot, s) for s in (0, 1)]
    out = {key: np.stack([sides[0][key], sides[1][key]], axis=1) for key in sides[0]}
    rot = axis_rotation([0.0, 1.0, 0.0], out["yaw"]) @ axis_rotation([1.0, 0.0, 0.0], out["pitch"])
    return FeetTrack(rot=rot, **out)


def sole_points_m(joints_m: np.ndarray, global_rot: np.ndarray, foot: FootGeometry) -> np.ndarray:
    """World sole points (T, 2, 3, 3): per foot [heel, ball, toe tip] from FK joints and rotations."""
    out = np.empty(joints_m.shape[:-2] + (2, 3, 3))
    for side in (0, 1):
        a, toe = ANKLES[side], TOES[side]
        out[..., side, 0, :] = joints_m[..., a, :] + global_rot[..., a, :, :] @ foot.heel_m[side]
        out[..., side, 1, :] = joints_m[..., a, :] + global_rot[..., a, :, :] @ foot.ball_m[side]
        out[..., side, 2, :] = joints_m[..., toe, :] + global_rot[..., toe, :, :] @ foot.tip_m[side]
    return out


Terrain = Callable[[np.ndarray], np.ndarray]
"""Ground height (...,) under horizontal positions (..., 2) given as (x, z)."""


def flat_terrain(xz: np.ndarray) -> np.ndarray:
    """The floor, y = 0 everywhere."""
    return np.zeros(np.asarray(xz).shape[:-1])
