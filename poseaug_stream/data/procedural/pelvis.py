"""The pelvis trajectory that goes with a pair of foot trajectories.

In a gait the pelvis passes over each planted foot at mid-stance and travels evenly in
between (:func:`pelvis_xz_from_steps`); over feet that mostly stand it follows the ankles'
mean (:func:`pelvis_xz_from_feet`); both shift it sideways towards the stance foot (weight
transfer) and smooth it in time, which also gives the anticipatory shift before a first step.
The heading is the smoothed circular mean of the feet's yaw. Vertically the pelvis rides the
feet's ground level at standing height minus what the kind asks for; the legs' reach limit is
applied later by the solver.
"""

from __future__ import annotations

import numpy as np

from poseaug_stream.body.ik import axis_rotation
from poseaug_stream.data.procedural.curves import gaussian_smooth
from poseaug_stream.data.procedural.feet import FeetTrack, FootGeometry, Step

_Y = np.array([0.0, 1.0, 0.0])
_X = np.array([1.0, 0.0, 0.0])
_Z = np.array([0.0, 0.0, 1.0])


def heading_from_feet(feet: FeetTrack, fps: float, sigma_s: float = 0.15) -> np.ndarray:
    """(T,) unwrapped body heading (rad): the feet's circular mean yaw, smoothed."""
    mean = np.arctan2(np.sin(feet.yaw).sum(axis=1), np.cos(feet.yaw).sum(axis=1))
    return gaussian_smooth(np.unwrap(mean), sigma_s, fps)


def left_of(heading: np.ndarray) -> np.ndarray:
    """(T, 2) unit (x, z) vector to the body's left for a heading (T,)."""
    return np.stack([np.cos(heading), -np.sin(heading)], axis=-1)


def forward_of(heading: np.ndarray) -> np.ndarray:
    """(T, 2) unit (x, z) facing direction for a heading (T,)."""
    return np.stack([np.sin(heading), np.cos(heading)], axis=-1)


def stepping_activity(feet: FeetTrack, fps: float, sigma_s: float = 0.18) -> np.ndarray:
    """(T,) in [0, 1]: 1 while the feet are stepping, easing to 0 when both stand still (exactly
    0 from 3 sigma after the last swing, i.e. within a kind's final settling time)."""
    swinging = (~feet.contact).any(axis=1).astype(np.float64)
    return np.clip(1.6 * gaussian_smooth(swinging, sigma_s, fps), 0.0, 1.0)


def pelvis_xz_from_feet(feet: FeetTrack, heading: np.ndarray, foot: FootGeometry, fps: float,
                        sway: float = 0.8, sigma_s: float = 0.12) -> np.ndarray:
    """(T, 2) pelvis ground position (x, z) over feet that mostly stand: the ankles' mean plus
    the rest pose's offset, shifted sideways by ``sway`` of the weight shift towards a stance
    foot, smoothed over ``sigma_s`` seconds."""
    ankles = feet.ankle_m[:, :, [0, 2]]
    mean = ankles.mean(axis=1)
    weight = gaussian_smooth(feet.grounded.astype(np.float64), 0.05, fps) + 0.02
    support = np.sum(weight[..., None] * ankles, axis=1) / weight.sum(axis=1, keepdims=True)
    left = left_of(heading)
    shift = np.sum((support - mean) * left, axis=1, keepdims=True) * left
    off = foot.stance_pelvis_m[[0, 2]]
    fwd = forward_of(heading)
    return gaussian_smooth(mean + sway * shift, sigma_s, fps) + off[0] * left + off[1] * fwd


def pelvis_xz_from_steps(steps: list[Step], t: np.ndarray, foot: FootGeometry, fps: float, sway: float = 0.35,
                         lead_m: float = 0.0, sigma_s: float = 0.1) -> np.ndarray:
    """(T, 2) pelvis ground position (x, z) of a stepping gait, from its footsteps.

    The pelvis passes over each planted foot at mid-stance (half way from its landing to the
    other foot's next landing; ``lead_m`` ahead of it along the
    foot's heading, shifted sideways from the body's midline by ``sway`` of the foot's offset),
    travels at even speed in between (linear interpolation, then Gaussian smoothing) and rests
    in the canonical standing pose before the first and after the last step.
    """
    steps = sorted(steps, key=lambda st: st.t_land)
    start = [st for st in steps if np.isinf(st.t_land)]
    moving = [st for st in steps if not np.isinf(st.t_land)]
    if not moving:
        return np.broadcast_to(_stance_pelvis(start, foot), (t.size, 2)).copy()
    final = [st for st in steps if np.isinf(st.t_lift)]
    t_first = min(st.t_lift for st in start)
    key_t, key_p = [t[0], t_first], [_stance_pelvis(start, foot)] * 2
    for st in steps:
        if np.isinf(st.t_lift) or st.t_lift <= t_first:
            continue
        t_on = max(st.t_land, t_first)
        other = [o for o in steps if o.side != st.side]
        before = max((o for o in other if o.t_land <= t_on), key=lambda o: o.t_land)
        after = [o for o in other if o.t_land > t_on]
        nxt = min(after, key=lambda o: o.t_land) if after else before
        centre = 0.5 * st.xz + 0.25 * (before.xz + nxt.xz)
        fwd = np.array([np.sin(st.yaw), np.cos(st.yaw)])
        # Mid-stance: half way to the other foot's next landing (the middle of single support).
        key_t.append(0.5 * (t_on + min(nxt.t_land if after else st.t_lift, st.t_lift)))
        key_p.append(centre + sway * (st.xz - centre) + lead_m * fwd)
    t_last = max(st.t_land for st in final)
    end = _stance_pelvis(final, foot)
    key_t += [max(t_last + 0.15, key_t[-1] + 1e-3), max(t[-1], t_last + 0.2)]
    key_p += [end, end]
    order = np.argsort(key_t, kind="stable")
    kt, kp = np.array(key_t)[order], np.array(key_p)[order]
    lin = np.stack([np.interp(t, kt, kp[:, 0]), np.interp(t, kt, kp[:, 1])], axis=1)
    return gaussian_smooth(lin, sigma_s, fps)


def _stance_pelvis(pair: list[Step], foot: FootGeometry) -> np.ndarray:
    """(2,) pelvis ground position over two feet standing canonically."""
    mid = np.mean([st.xz for st in pair], axis=0)
    yaw = float(np.arctan2(np.sum([np.sin(st.yaw) for st in pair]), np.sum([np.cos(st.yaw) for st in pair])))
    off = foot.stance_pelvis_m[[0, 2]]
    c, s_ = np.cos(yaw), np.sin(yaw)
    return mid + np.array([c * off[0] + s_ * off[1], -s_ * off[0] + c * off[1]])


def pelvis_height(feet: FeetTrack, foot: FootGeometry, fps: float, drop_m: np.ndarray | float = 0.0,
                  sigma_s: float = 0.18) -> np.ndarray:
    """(T,) nominal pelvis joint height: the smoothed ground level of the feet + standing height - drop."""
    weight = feet.grounded.astype(np.float64) + 0.05
    level = np.sum(weight * feet.level_m, axis=1) / weight.sum(axis=1)
    return gaussian_smooth(level, sigma_s, fps) + foot.stand_pelvis_height_m - drop_m


def forward_offsets(feet: FeetTrack, pelvis_xz: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """(T, 2) how far each ankle is ahead of the pelvis along the heading (m)."""
    rel = feet.ankle_m[:, :, [0, 2]] - pelvis_xz[:, None, :]
    return np.sum(rel * forward_of(heading)[:, None, :], axis=-1)


def pelvis_rotation(heading: np.ndarray, yaw: np.ndarray | float = 0.0, tilt: np.ndarray | float = 0.0,
                    roll: np.ndarray | float = 0.0) -> np.ndarray:
    """(T, 3, 3) pelvis rotation: heading + ``yaw`` about Y, then anterior ``tilt`` (> 0 tips the
    top forward) about X, then ``roll`` (> 0 raises the left side) about Z, all radians."""
    heading = np.asarray(heading, dtype=np.float64)
    b = np.broadcast_to
    return (axis_rotation(_Y, heading + b(yaw, heading.shape)) @ axis_rotation(_X, b(tilt, heading.shape))
            @ axis_rotation(_Z, b(roll, heading.shape)))
