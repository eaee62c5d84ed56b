"""Retarget a BVH clip onto the SMPL-24 body by global bone directions and orientations.

Local Euler angles are never copied: the source's rest pose, local axes and proportions may be
anything (A-pose, every bone along local x, 3 or 6 channels). Steps, per clip:

1. Source FK in file units; the up axis (mapping's ``up_axis`` or the median pelvis->spine3
   direction, snapped to a signed axis) is turned to +Y. The heading is kept.
2. A *base pose*: the zero-channel rest when it is a standing pose (legs within 45 degrees of
   down, spine within 45 degrees of up), else the mapping's ``base_pose``, else the most upright
   frame of the clip (logged). Per SMPL joint j the base pose gives a correction ``Fix_j``
   that turns the source bones leaving j onto SMPL's T-pose directions (a minimal swing for one
   bone, a Wahba fit for branching joints, an End Site direction or the parent's correction
   for leaves). ``F_j = Fix_j @ Gbase_seg(j)`` is the source segment's frame when SMPL joint j is
   at rest, so the twist about each bone comes from the source segment, relative to its base.
3. Per frame ``O_j = G_seg(j) @ F_j^T``. Chain joints: ``G_j = swing(O_j r, d) @ O_j`` with r
   the SMPL rest bone direction and d the source bone direction, so the bone direction is
   exact. Branching joints (pelvis, spine3) take ``O_j``: their ``Fix_j`` is a two-vector Wahba
   fit of the lateral axis and the trunk, and their source segment is rigid with its children;
   a per-frame Kabsch fit of the child bones instead tilts the pelvis by the rigs' geometric
   differences (15 degrees for CMU standing still) and makes it follow the lumbar bend. The
   remaining child-direction errors are the rigs' differences, reported per bone. Leaves take
   ``O_j``; unmapped joints keep their parent's orientation.
4. Root: the source hip midpoint scaled by SMPL leg length / source leg length (hip-knee-
   ankle), then shifted vertically so the 5th percentile of the lowest sole is at y = 0.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poseaug_stream.body.kinematics import forward_kinematics, global_to_local
from poseaug_stream.body.skeleton import PARENTS, Skeleton, load_skeleton
from poseaug_stream.data.bvh.mapping import MappingSpec, ResolvedMapping, load_mapping, resolve_mapping
from poseaug_stream.data.bvh.parser import BvhClip, chain_transforms, read_bvh
from poseaug_stream.data.bvh.quality import bone_direction_error_deg, foot_contacts, sole_heights
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.errors import InputError

log = logging.getLogger(__name__)

UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048,
           "cmu": 0.0254 / 0.45}  # CMU ASF/cgspeed length unit: 1/0.45 inch
# Hip-knee-ankle length of an adult (SMPL mean: 0.78 m); a file's unit is the one that makes
# its leg closest to this, in log ratio. Override with unit= for children or giants.
TYPICAL_LEG_M = 0.80
# SMPL T-pose directions of the leaf segments (no SMPL bone leaves them): head up, toes forward,
# fingers along the arms. Used with a source End Site.
_LEAF_DIR = {15: (0.0, 1.0, 0.0), 10: (0.0, 0.0, 1.0), 11: (0.0, 0.0, 1.0), 22: (1.0, 0.0, 0.0), 23: (-1.0, 0.0, 0.0)}
_CHILDREN = [[c for c in range(24) if PARENTS[c] == j] for j in range(24)]
# Frame times are printed with 6-7 digits (0.0333333, .0083333); a rate within this relative
# distance of a whole number of Hz is that number (30.00003 -> 30), so that 30 -> 60 Hz
# resampling lands on the source frames exactly.
_FPS_SNAP = 1e-4
_AXIS_VEC = {"+X": (1, 0, 0), "-X": (-1, 0, 0), "+Y": (0, 1, 0), "-Y": (0, -1, 0), "+Z": (0, 0, 1), "-Z": (0, 0, -1)}


@dataclass(frozen=True)
class RetargetResult:
    """A retargeted clip and what is needed to judge it.

    Attributes:
        motion: the SMPL motion at the source frame rate (``extras["foot_contact"]`` (T, 2) bool).
        source_points: (T, 24, 3) the mapped source points (NaN where unmapped) in the output
            frame: Y up, scaled like the root, on the same floor, hip midpoints coinciding.
        measured: (24,) bool, bone parent(k)->k has a source counterpart of non-zero length.
        mapping: the bound mapping.
        unit, unit_m: the file's length unit and metres per unit.
        scale: output metres per file unit (SMPL leg length / source leg length).
        source_leg_m: source hip-knee-ankle length in metres (by ``unit``).
        up_axis: the source axis turned to +Y; base_pose: "rest", "mapping" or "frame N".
        source_joints: (T, J, 3) every source joint (End Sites included) in the same frame as
            ``source_points``; source_parents: (J,) their parents (for drawing the source).
        base_rotations: (24, 3, 3) SMPL global rotations retargeted from the base pose, and
            base_points: (24, 3) its mapped source points (scaled, Y up; directions only): the
            rigs' geometric differences, see :func:`poseaug_stream.data.bvh.quality.structural_bone_error_deg`.
    """

    motion: MotionSequence
    source_points: np.ndarray
    measured: np.ndarray
    mapping: ResolvedMapping
    unit: str
    unit_m: float
    scale: float
    source_leg_m: float
    up_axis: str
    base_pose: str
    source_fps: float
    source_joints: np.ndarray
    source_parents: np.ndarray
    base_rotations: np.ndarray
    base_points: np.ndarray


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def swing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3) unit vectors a, b -> (..., 3, 3) the smallest rotation taking a onto b."""
    a, b = np.broadcast_arrays(_unit(np.asarray(a, float)), _unit(np.asarray(b, float)))
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    k = np.zeros(v.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    k = k - np.swapaxes(k, -1, -2)
    opposite = c < -1.0 + 1e-9
    r = np.eye(3) + k + (k @ k) / np.maximum(1.0 + c, 1e-12)[..., None, None]
    if opposite.any():  # half turn about any axis perpendicular to a
        ao = a[opposite]
        perp = np.where(np.abs(ao[:, :1]) < 0.9, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
        axis = _unit(np.cross(ao, perp))
        r[opposite] = 2 * axis[:, :, None] * axis[:, None, :] - np.eye(3)
    return r


def kabsch(b: np.ndarray) -> np.ndarray:
    """(..., 3, 3) ``B = sum_k w_k y_k x_k^T`` -> the rotation R maximising ``sum_k w_k y_k . R x_k``."""
    u, _, vt = np.linalg.svd(b)
    d = np.sign(np.linalg.det(u @ vt))
    d = np.where(d == 0, 1.0, d)
    u = u.copy()
    u[..., :, -1] *= d[..., None]
    return u @ vt


def up_rotation(axis: str) -> np.ndarray:
    """(3, 3) rotation taking the signed source axis (e.g. "+Z") to +Y, keeping X where it can."""
    if axis not in _AXIS_VEC:
        raise ValueError(f"axis must be one of {', '.join(_AXIS_VEC)}, got {axis!r}")
    if axis == "-Y":
        return np.diag([1.0, -1.0, -1.0])  # half turn about X
    return swing(np.array(_AXIS_VEC[axis], float), np.array([0.0, 1.0, 0.0]))


def detect_unit(leg_length_units: float) -> str:
    """The unit in :data:`UNITS_M` that makes a hip-knee-ankle length most like an adult's."""
    name = min(UNITS_M, key=lambda u: abs(np.log(leg_length_units * UNITS_M[u] / TYPICAL_LEG_M)))
    ratio = leg_length_units * UNITS_M[name] / TYPICAL_LEG_M
    if not 0.6 < ratio < 1.6:
        log.warning("leg length %.4g file units fits no unit well (%.2f m as %s); pass unit=",
                    leg_length_units, leg_length_units * UNITS_M[name], name)
    return name


def _points(pos: np.ndarray, m: ResolvedMapping) -> np.ndarray:
    """(T, J, 3) source joint positions -> (T, 24, 3) mapped points, NaN where unmapped."""
    out = np.full(pos.shape[:-2] + (24, 3), np.nan)
    ok = m.point_a >= 0
    a = pos[..., m.point_a[ok], :]
    has_b = m.point_b[ok] >= 0
    b = pos[..., np.where(has_b, m.point_b[ok], m.point_a[ok]), :]
    f = np.where(has_b, m.fraction[ok], 0.0)[:, None]
    out[..., ok, :] = (1.0 - f) * a + f * b
    return out


def _base_transforms(clip: BvhClip, m: ResolvedMapping, rot_up: np.ndarray, points_t: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """(J, 3, 3) global rotations and (J, 3) positions of the base pose (Y up) and its label."""
    if m.base_pose is not None:
        g, p = chain_transforms(m.base_pose[None], clip.offsets[None].copy(), clip.parents)
        return rot_up @ g[0], p[0] @ rot_up.T, "mapping"
    g, p = clip.rest_transforms()
    g, p = rot_up @ g, p @ rot_up.T
    if _uprightness(_points(p[None], m))[0] < 45.0:
        return g, p, "rest"
    frame = int(np.argmin(_uprightness(points_t)))
    log.warning("%s: the zero-channel rest is not a standing pose and the mapping gives no base_pose; "
                "using frame %d, the most upright one, as the base pose", clip.source, frame)
    g, p = clip.global_transforms(slice(frame, frame + 1))
    return rot_up @ g[0], p[0] @ rot_up.T, f"frame {frame}"


def _uprightness(q: np.ndarray) -> np.ndarray:
    """(T,) the largest angle in degrees of thighs/shins from down and of the spine from up."""
    down = np.array([0.0, -1.0, 0.0])
    worst = np.zeros(q.shape[0])
    for a, b, ref in ((1, 4, down), (2, 5, down), (4, 7, down), (5, 8, down), (0, 9, -down)):
        d = _unit(q[:, b] - q[:, a])
        ang = np.degrees(np.arccos(np.clip(d @ ref, -1, 1)))
        worst = np.maximum(worst, np.where(np.isfinite(ang), ang, 0.0))
    return worst


def _detect_up(q: np.ndarray, source: str) -> str:
    """The signed file axis nearest the median pelvis -> spine3 (or head) direction."""
    top = 9 if np.isfinite(q[:, 9]).all() else 15
    if not np.isfinite(q[:, [0, top]]).all():
        raise InputError(source, "mapping", "map spine3 or head to detect the up axis, or set up_axis")
    d = np.median(_unit(q[:, top] - q[:, 0]), axis=0)
    k = int(np.argmax(np.abs(d)))
    return ("+" if d[k] > 0 else "-") + "XYZ"[k]


def _leaf_direction(clip: BvhClip, seg: int, base_pos: np.ndarray) -> np.ndarray | None:
    kids = clip.children(seg)
    if len(kids) != 1:
        return None
    d = base_pos[kids[0]] - base_pos[seg]
    n = np.linalg.norm(d)
    return d / n if n > 1e-6 * max(1.0, np.abs(base_pos).max()) else None


def retarget_clip(clip: BvhClip, mapping: ResolvedMapping | MappingSpec | None = None, unit: str | None = None,
                  height_m: float | str | None = None, gender: str = "neutral", floor: str | None = None) -> RetargetResult:
    """Retarget a parsed BVH clip onto the SMPL-24 body (see the module docstring).

    ``height_m``: stature of the SMPL body (None: the mean shape, 1.70 m neutral; "source": the
    performer's, from the leg length and ``unit``). ``floor``: "auto" puts the lowest soles on
    y = 0, "source" keeps the file's y = 0 as the floor (default: the mapping's, else "auto").
    Returns the motion at the clip's own rate.
    """
    m = mapping if isinstance(mapping, ResolvedMapping) else resolve_mapping(clip, mapping)
    # The parser bounds every value, but products of bounded values can still overflow (a
    # leg of 1e-150 units scales the body by 1e150): compute quietly, then refuse non-finite
    # results by name instead of printing numpy RuntimeWarnings and importing NaN.
    with np.errstate(all="ignore"):
        return _retarget(clip, m, unit, height_m, gender, floor)


def _retarget(clip: BvhClip, m: ResolvedMapping, unit: str | None, height_m: float | str | None, gender: str,
              floor: str | None) -> RetargetResult:
    floor = floor or m.floor
    if floor not in ("auto", "source"):
        raise InputError(clip.source, "floor", f"must be 'auto' or 'source', got {floor!r}")
    if unit is not None and unit not in UNITS_M:
        raise InputError(clip.source, "unit", f"must be one of {', '.join(UNITS_M)}, got {unit!r}")
    fps = snap_fps(clip.fps)
    g_src, p_src = clip.global_transforms()
    if not (np.isfinite(g_src).all() and np.isfinite(p_src).all()):
        raise InputError(clip.source, "hierarchy", "forward kinematics of the offsets and channels is not finite")
    q_raw = _points(p_src, m)
    up = m.up_axis or _detect_up(q_raw, clip.source)
    rot_up = up_rotation(up)
    g_src = rot_up @ g_src
    p_src = p_src @ rot_up.T
    q = q_raw @ rot_up.T
    gb, pb, base_label = _base_transforms(clip, m, rot_up, q)
    qb = _points(pb[None], m)[0]

    legs = [np.linalg.norm(qb[a] - qb[b]) for a, b in ((1, 4), (4, 7), (2, 5), (5, 8))]
    if not np.all(np.isfinite(legs)) or min(legs) <= 0:
        raise InputError(clip.source, "mapping", "hips, knees and ankles must be mapped to measure the legs")
    leg_src = 0.5 * float(sum(legs))
    unit = unit or detect_unit(leg_src)
    if height_m == "source":
        mean = load_skeleton(gender)
        height_m = mean.stature_m * leg_src * UNITS_M[unit] / _leg_length(mean.rest_joints_m)
    try:
        skel = load_skeleton(gender, None if height_m is None else float(height_m))
    except ValueError as exc:
        raise InputError(clip.source, "height_m" if height_m is not None else "gender", str(exc)) from None
    scale = _leg_length(skel.rest_joints_m) / leg_src
    _check_handedness(clip, q)

    glob = _solve_rotations(clip, m, g_src, q, gb, pb, qb, skel)
    base_glob = _solve_rotations(clip, m, gb[None], qb[None], gb, pb, qb, skel)[0]  # the base pose itself
    motion_trans, lift, contacts, _ = _root_translation(glob, q, scale, skel, fps, floor == "auto")
    measured = _measured(m, qb, leg_src)
    shift = np.array([0.0, lift, 0.0])
    source_points = q * scale + shift
    rotations = global_to_local(glob)
    for field, value in (("rotations", rotations), ("root translation", motion_trans),
                         ("source points", source_points[np.isfinite(q)])):
        if not np.isfinite(value).all():
            raise InputError(clip.source, "channels", f"retargeting gives non-finite {field} "
                             f"(scale {scale:.3g} m per file unit): absurd offsets or channel values")
    try:
        motion = MotionSequence(
            rotations=rotations, trans_m=motion_trans, fps=fps, gender=skel.gender,
            rest_joints_m=None if height_m is None else skel.rest_joints_m.copy(),
            name=Path(clip.source).stem, source=f"bvh:{m.name}:{Path(clip.source).name}",
            extras={"foot_contact": contacts},
        )
    except InputError as exc:  # the record names the clip; name the file
        raise InputError(clip.source, exc.field, exc.reason) from None
    # The source body is what hangs from the joint mapped to the pelvis; helpers above it (a
    # 'joint_Root' at the world origin) are not drawn.
    body = _subtree(clip.parents, int(m.point_a[0]))
    parents = np.where(body & np.isin(clip.parents, np.flatnonzero(body)), clip.parents, -1)
    joints_src = np.where(body[None, :, None], p_src * scale + shift, np.nan)
    return RetargetResult(motion, source_points, measured, m, unit, UNITS_M[unit], scale,
                          leg_src * UNITS_M[unit], up, base_label, fps, joints_src, parents, base_glob, qb * scale)


def _subtree(parents: np.ndarray, top: int) -> np.ndarray:
    """(J,) bool: ``top`` and its descendants (one pass: parents come before children)."""
    out = np.zeros(len(parents), dtype=bool)
    if top < 0:
        return out
    out[top] = True
    for i in range(top + 1, len(parents)):
        out[i] = parents[i] >= 0 and out[parents[i]]
    return out


def snap_fps(fps: float) -> float:
    """A frame rate read from a rounded frame time, snapped to a whole number of Hz when within 1e-4."""
    r = round(fps)
    return float(r) if r > 0 and abs(fps - r) < _FPS_SNAP * fps else float(fps)


def _leg_length(rest: np.ndarray) -> float:
    return 0.5 * float(sum(np.linalg.norm(rest[a] - rest[b]) for a, b in ((1, 4), (4, 7), (2, 5), (5, 8))))


def _measured(m: ResolvedMapping, qb: np.ndarray, leg: float) -> np.ndarray:
    out = np.zeros(24, bool)
    for k in range(1, 24):
        p = PARENTS[k]
        if m.point_a[k] >= 0 and m.point_a[p] >= 0:
            out[k] = np.linalg.norm(qb[k] - qb[p]) > 1e-3 * leg
    return out


def _check_handedness(clip: BvhClip, q: np.ndarray) -> None:
    """Knees bend forward: in a mirrored (left-handed) file, or one with left/right names swapped,
    they bend backwards of ``left x up``. Bent frames dominate the sum; straight legs add ~0."""
    if not np.isfinite(q[:, [1, 2, 4, 5, 7, 8]]).all():
        return
    forward = np.cross(q[:, 1] - q[:, 2], np.array([0.0, 1.0, 0.0]))
    total = 0.0
    for hip, knee, ankle in ((1, 4, 7), (2, 5, 8)):
        axis = _unit(q[:, ankle] - q[:, hip])
        rel = q[:, knee] - q[:, hip]
        bulge = rel - np.sum(rel * axis, axis=-1, keepdims=True) * axis  # knee off the hip-ankle line
        total += float(np.sum(bulge * _unit(forward)))
    if total < 0:
        raise InputError(clip.source, "hierarchy", "the knees bend backwards for a right-handed Y-up body: the file "
                         "is mirrored (left-handed axes) or its left/right joint names are swapped")


def _branch_fix(j: int, kids: list[int], r: np.ndarray, db: np.ndarray, trunk: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    """Base-pose correction of a branching joint (pelvis, spine3): a two-vector Wahba fit of the
    lateral axis (left minus right child) and the trunk (pelvis -> spine3, spine3 -> neck), so an
    upright source gives an upright SMPL pelvis and chest wherever the rig puts its root or chest
    joint between the hips or shoulders. Without a left/right pair: Kabsch of all child bones."""
    pairs = {0: (1, 2), 9: (13, 14)}.get(j)
    if pairs and all(p in kids for p in pairs) and trunk is not None:
        il, ir = kids.index(pairs[0]), kids.index(pairs[1])
        lat_r, lat_d = _unit(r[il] - r[ir]), _unit(db[il] - db[ir])
        return kabsch(np.outer(lat_r, lat_d) + np.outer(*trunk))
    return kabsch(np.einsum("ka,kb->ab", r, db))


def _trunk(j: int, m: ResolvedMapping, rest: np.ndarray, qb: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(SMPL rest, source base) unit directions of the trunk above branching joint ``j``."""
    for top in ((9, 12) if j == 0 else (12, 15) if j == 9 else ()):
        if m.point_a[top] >= 0 and np.isfinite(qb[top]).all():
            return _unit(rest[top] - rest[j]), _unit(qb[top] - qb[j])
    return None


def _solve_rotations(clip: BvhClip, m: ResolvedMapping, g_src: np.ndarray, q: np.ndarray, gb: np.ndarray,
                     pb: np.ndarray, qb: np.ndarray, skel: Skeleton) -> np.ndarray:
    """(T, 24, 3, 3) SMPL global rotations from the source segments and bone directions."""
    t = g_src.shape[0]
    rest = skel.rest_joints_m
    leg = _leg_length(qb) if np.isfinite(qb[[1, 2, 4, 5, 7, 8]]).all() else 1.0
    fix = np.broadcast_to(np.eye(3), (24, 3, 3)).copy()
    glob = np.broadcast_to(np.eye(3), (t, 24, 3, 3)).copy()
    for j in range(24):
        par = PARENTS[j]
        if m.point_a[j] < 0:
            glob[:, j] = glob[:, par] if par >= 0 else np.eye(3)
            fix[j] = fix[par] if par >= 0 else np.eye(3)
            continue
        kids = [c for c in _CHILDREN[j] if m.point_a[c] >= 0 and np.linalg.norm(qb[c] - qb[j]) > 1e-3 * leg]
        r = np.array([_unit(rest[c] - rest[j]) for c in kids]).reshape(-1, 3)
        db = np.array([_unit(qb[c] - qb[j]) for c in kids]).reshape(-1, 3)
        seg = m.segment[j]
        if len(kids) == 1:
            fix[j] = swing(db[0], r[0])
        elif len(kids) > 1:
            fix[j] = _branch_fix(j, kids, r, db, _trunk(j, m, rest, qb))
        else:
            leaf = _leaf_direction(clip, seg, pb) if j in _LEAF_DIR else None
            fix[j] = swing(leaf, np.array(_LEAF_DIR[j])) if leaf is not None else (fix[par] if par >= 0 else np.eye(3))
        frame = fix[j] @ gb[seg]  # source segment frame when SMPL joint j is at rest
        orient = g_src[:, seg] @ frame.T  # (T, 3, 3)
        if len(kids) == 1:
            d = _unit(q[:, kids[0]] - q[:, j])
            glob[:, j] = swing(np.einsum("tab,b->ta", orient, r[0]), d) @ orient
        else:  # branching joints and leaves: the source segment's orientation
            glob[:, j] = orient
    return glob


def _root_translation(glob: np.ndarray, q: np.ndarray, scale: float, skel: Skeleton, fps: float, auto_floor: bool):
    """SMPL ``trans_m`` (T, 3) putting the hip midpoint at the scaled source one, feet on the floor.

    Returns (trans, vertical lift applied, foot contacts (T, 2) bool, point contacts (T, 2, 2)).
    """
    rest = skel.rest_joints_m
    hips_ok = np.isfinite(q[:, [1, 2]]).all()
    anchor_src = 0.5 * (q[:, 1] + q[:, 2]) if hips_ok else q[:, 0]
    anchor_rest = 0.5 * (rest[1] + rest[2]) if hips_ok else rest[0]
    trans = anchor_src * scale - rest[0] - np.einsum("tab,b->ta", glob[:, 0], anchor_rest - rest[0])
    _, joints = forward_kinematics(global_to_local(glob), trans, skel)
    lowest = sole_heights(joints, skel).min(axis=(1, 2))  # (T,)
    lift = -float(np.percentile(lowest, 5)) if auto_floor else 0.0
    trans[:, 1] += lift
    joints[..., 1] += lift
    contacts, points = foot_contacts(joints, fps, skel)
    return trans, lift, contacts, points


def retarget_bvh(path: str | Path, mapping: str | Path | MappingSpec | None = None, unit: str | None = None,
                 height_m: float | str | None = None, gender: str = "neutral", floor: str | None = None) -> RetargetResult:
    """Read a BVH file and retarget it (``mapping``: a file path, a spec, or None to detect)."""
    clip = read_bvh(path)
    spec = load_mapping(mapping) if isinstance(mapping, (str, Path)) else mapping
    return retarget_clip(clip, spec, unit=unit, height_m=height_m, gender=gender, floor=floor)


def bone_errors(result: RetargetResult) -> np.ndarray:
    """(T, 24) per-frame bone-direction error in degrees of ``result`` (NaN where not measured)."""
    _, joints = result.motion.forward_kinematics()
    return bone_direction_error_deg(joints, result.source_points, result.measured)
