"""Sitting down on a chair behind the performer and standing up again, repeatedly.

The feet stay planted. Sitting down, the hips travel back first and then down while the trunk
leans forward to keep the weight over the feet, then settles upright on the seat; standing up
runs the same path backwards. Extras: ``chair_seat_height_m``, ``chair_position_m`` (the seat
point under the seated hips) and ``seated`` (T,) bool.
"""

from __future__ import annotations

import numpy as np

from poseaug_stream.data.procedural.curves import keyframes
from poseaug_stream.data.procedural.in_place import standing_plan
from poseaug_stream.data.procedural.gait import steps_from_placements
from poseaug_stream.data.procedural.plan import BodyPlan
from poseaug_stream.data.procedural.style import Context
from poseaug_stream.data.procedural.upper import ArmPose

SEAT_RANGE_M = (0.42, 0.48)  # chair seat heights at scale 1
HIP_ABOVE_SEAT_M = 0.085  # hip joint centres above the seat surface when sitting


def sit_stand(ctx: Context) -> BodyPlan:
    """Sit down, stay seated a while (looking around), stand up, stand; repeated while time lasts."""
    st, s, rng, t = ctx.style, ctx.scale, ctx.rng, ctx.t
    dur, sp, n = ctx.duration_s, ctx.speed, ctx.num_frames
    foot, rest = ctx.foot, ctx.skeleton.rest_joints_m
    seat = rng.uniform(*SEAT_RANGE_M) * s
    hip_back = rng.uniform(0.30, 0.36) * s  # seated hip joints behind the ankles
    root_above_hips = rest[0, 1] - rest[[1, 2], 1].mean()
    stand_root = foot.stance_pelvis_m
    sit_root = np.array([0.0, seat + HIP_ABOVE_SEAT_M * s + root_above_hips,
                         -hip_back + (rest[0, 2] - rest[[1, 2], 2].mean())])
    back, drop = stand_root[2] - sit_root[2], stand_root[1] - sit_root[1]

    kt, kv = [0.0, rng.uniform(0.6, 1.2)], [0.0, 0.0]
    while True:
        down, seated, up, standing = (rng.uniform(1.5, 2.1) / sp, rng.uniform(1.2, 3.0), rng.uniform(1.4, 1.9) / sp,
                                      rng.uniform(0.8, 1.6))
        tk = kt[-1]
        if tk + down + seated + up > dur - 0.6:
            break
        kt += [tk + down, tk + down + seated, tk + down + seated + up, tk + down + seated + up + standing]
        kv += [1.0, 1.0, 0.0, 0.0]
    u = keyframes(t, np.array(kt + [kt[-1] + 10.0]), np.array(kv + [0.0]))
    # Back first, then down; the trunk leans forward most just before the seat is reached.
    back_u = 1.0 - (1.0 - u) ** 2
    down_u = u * u * (3.0 - 2.0 * u)
    lean = np.sin(np.pi * u**0.85)
    sitting = u**3

    arm_style = rng.integers(2)  # 0: arms swing forward to balance, 1: hands go to the thighs
    left = ArmPose.relaxed(n, st.arm_hang_rad, st.elbow_rad)
    if arm_style == 0:
        left = left.plus(flex=np.radians(45.0) * lean + np.radians(30.0) * sitting,
                         elbow=np.radians(25.0) * lean + np.radians(55.0) * sitting)
    else:
        left = left.plus(flex=np.radians(35.0) * u, elbow=np.radians(60.0) * u, abd=-0.4 * st.arm_hang_rad * u)
    right = ArmPose(**vars(left))
    gt = np.array(kt + [kt[-1] + 10.0])
    look = keyframes(t, gt, rng.uniform(-0.5, 0.5, size=gt.size) * np.array(kv + [0.0]))
    plan = standing_plan(ctx, steps_from_placements(ctx, np.zeros(2), 0.0, 0.0, []), left, right,
                         forward=-back * back_u, down=drop * down_u,
                         tilt=np.radians(30.0) * lean - np.radians(8.0) * sitting,
                         spine_flex=np.radians(22.0) * lean + np.radians(6.0) * sitting,
                         gaze_yaw=look * sitting, gaze_pitch=np.radians(10.0) * lean,
                         knee_out=np.radians(6.0) * u, sway=0.0)
    seat_xz = np.array([0.0, sit_root[2] - (rest[0, 2] - rest[[1, 2], 2].mean())])
    plan.extras.update({"chair_seat_height_m": np.array(seat), "seated": u > 0.98,
                        "chair_position_m": np.array([seat_xz[0], seat, seat_xz[1]])})
    plan.point_keys = frozenset({"chair_position_m"})
    return plan
