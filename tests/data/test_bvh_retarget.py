"""Retargeting on rigs the tests write: SMPL motion played on a BVH rig with another rest pose
(T, A, every bone along local x), other local axes, rotation orders, 3 or 6 channels, units and
up axes must come back as the same SMPL motion."""

from __future__ import annotations

import json

import numpy as np
import pytest

from poseaug_stream.body.kinematics import forward_kinematics
from poseaug_stream.body.rotations import angle_between, axis_angle_to_matrix, matrix_to_euler
from poseaug_stream.body.skeleton import JOINT_NAMES, PARENTS, load_skeleton
from poseaug_stream.data.bvh import import_bvh, parse_bvh_text, resolve_mapping, retarget_clip
from poseaug_stream.data.bvh.mapping import heuristic_mapping, load_mapping, split_name
from poseaug_stream.data.bvh.retarget import kabsch, swing, up_rotation
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.errors import InputError

MIXAMO = ("Hips", "LeftUpLeg", "RightUpLeg", "Spine", "LeftLeg", "RightLeg", "Spine1", "LeftFoot", "RightFoot",
          "Spine2", "LeftToeBase", "RightToeBase", "Neck", "LeftShoulder", "RightShoulder", "Head", "LeftArm",
          "RightArm", "LeftForeArm", "RightForeArm", "LeftHand", "RightHand", "LeftHandMiddle1", "RightHandMiddle1")
UE4 = ("pelvis", "thigh_l", "thigh_r", "spine_01", "calf_l", "calf_r", "spine_02", "foot_l", "foot_r", "spine_03",
       "ball_l", "ball_r", "neck_01", "clavicle_l", "clavicle_r", "head", "upperarm_l", "upperarm_r", "lowerarm_l",
       "lowerarm_r", "hand_l", "hand_r", "middle_01_l", "middle_01_r")
SMPL_STYLE = ("Pelvis", "L_Hip", "R_Hip", "Spine1", "L_Knee", "R_Knee", "Spine2", "L_Ankle", "R_Ankle", "Spine3",
              "L_Foot", "R_Foot", "Neck", "L_Collar", "R_Collar", "Head", "L_Shoulder", "R_Shoulder", "L_Elbow",
              "R_Elbow", "L_Wrist", "R_Wrist", "L_Hand", "R_Hand")
CHILDREN = [[c for c in range(24) if PARENTS[c] == j] for j in range(24)]
LEAF_DIR = {15: (0, 1, 0), 10: (0, 0, 1), 11: (0, 0, 1), 22: (1, 0, 0), 23: (-1, 0, 0)}
CHAIN = {0: 3, 3: 6, 6: 9, 9: 12, 12: 15, 13: 16, 14: 17}
AXIS_NAMES = {"X": "Xrotation", "Y": "Yrotation", "Z": "Zrotation"}


def smpl_motion(frames: int = 40, seed: int = 0) -> MotionSequence:
    """Smooth random SMPL motion walking along +Z, feet near the floor."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / 30.0
    amp = rng.uniform(0.1, 0.6, (24, 3))
    aa = amp * np.sin(2 * np.pi * rng.uniform(0.3, 1.2, (24, 3)) * t[:, None, None] + rng.uniform(0, 6, (24, 3)))
    aa[:, 0] *= 0.5
    aa[:, 4, 0] = 0.4 + 0.4 * np.sin(3 * t)  # knees bend forward (positive about +X)
    aa[:, 5, 0] = 0.4 + 0.4 * np.cos(3 * t)
    aa[:, 4, 1:] = aa[:, 5, 1:] = 0.0
    trans = np.stack([0.1 * np.sin(t), 1.1 + 0.03 * np.sin(4 * t), 1.2 * t], -1)
    return MotionSequence(axis_angle_to_matrix(aa), trans, fps=30.0, name="synthetic")


def _x_along_bone(rng: np.random.Generator, rest: np.ndarray) -> np.ndarray:
    """Joint frames with local x along the bone to the chain child and a random twist about it."""
    frames = np.empty((24, 3, 3))
    for j in range(24):
        child = CHAIN.get(j, CHILDREN[j][0] if CHILDREN[j] else None)
        d = rest[child] - rest[j] if child is not None else np.array(LEAF_DIR[j], float)
        if j in (0, 9):
            frames[j] = axis_angle_to_matrix(rng.normal(size=3))
            continue
        base = swing(np.array([1.0, 0, 0]), d / np.linalg.norm(d))
        frames[j] = base @ axis_angle_to_matrix(np.array([rng.uniform(-np.pi, np.pi), 0, 0]))
    return frames


def rig_bvh(motion: MotionSequence, names=MIXAMO, rig_frames: np.ndarray | None = None, orders="ZXY",
            channels: int = 3, unit: float = 100.0, up: str = "+Y", offsets_scale: np.ndarray | None = None,
            leaf_m: float = 0.08) -> str:
    """BVH text of ``motion`` played on a rig with the SMPL tree, joint frames ``rig_frames``
    (the joint's global frame when SMPL is at rest; None = identity = T-pose), per-joint
    Euler ``orders``, ``channels`` 3 or 6, ``unit`` file units per metre, ``up`` axis, and
    bone lengths scaled per joint by ``offsets_scale`` (24,)."""
    skel = load_skeleton()
    rest = skel.rest_joints_m.copy()
    off = skel.offsets_m.copy()
    if offsets_scale is not None:
        off[1:] *= offsets_scale[1:, None]
        rest = np.zeros_like(rest)
        rest[0] = off[0]
        for j in range(1, 24):
            rest[j] = rest[PARENTS[j]] + off[j]
        skel = skel.with_rest_joints(rest)
    to_file = up_rotation(up).T  # Y-up world -> the file's axes
    # joint frames expressed so that the file's zero-channel rest stands along its own up axis
    frames = up_rotation(up) @ (np.broadcast_to(np.eye(3), (24, 3, 3)) if rig_frames is None else rig_frames)
    glob, joints = forward_kinematics(motion.rotations, motion.trans_m, skel)
    src = to_file @ glob @ frames  # (T, 24, 3, 3) source joint frames
    local = src.copy()
    local[:, 1:] = np.swapaxes(src[:, list(PARENTS[1:])], -1, -2) @ src[:, 1:]
    orders = [orders] * 24 if isinstance(orders, str) else list(orders)
    lines = ["HIERARCHY"]
    cols: list[np.ndarray] = []

    def joint(j: int, depth: int) -> None:
        pad = "  " * depth
        lines.append(pad + (f"ROOT {names[j]}" if j == 0 else f"JOINT {names[j]}"))
        lines.append(pad + "{")
        o = np.zeros(3) if j == 0 else frames[PARENTS[j]].T @ off[j] * unit
        lines.append(pad + f"  OFFSET {o[0]:.9f} {o[1]:.9f} {o[2]:.9f}")
        rot_names = " ".join(AXIS_NAMES[a] for a in orders[j])
        if j == 0 or channels == 6:
            lines.append(pad + f"  CHANNELS 6 Xposition Yposition Zposition {rot_names}")
            pos = (joints[:, 0] @ to_file.T) * unit if j == 0 else np.broadcast_to(o, (motion.num_frames, 3))
            cols.append(pos)
        else:
            lines.append(pad + f"  CHANNELS 3 {rot_names}")
        cols.append(np.degrees(matrix_to_euler(local[:, j], orders[j])))
        for c in CHILDREN[j]:
            joint(c, depth + 1)
        if not CHILDREN[j]:
            e = frames[j].T @ (np.array(LEAF_DIR[j], float) * leaf_m) * unit
            lines.extend([pad + "  End Site", pad + "  {", pad + f"    OFFSET {e[0]:.9f} {e[1]:.9f} {e[2]:.9f}", pad + "  }"])
        lines.append(pad + "}")

    joint(0, 0)
    data = np.concatenate(cols, axis=1)
    lines += ["MOTION", f"Frames: {motion.num_frames}", f"Frame Time: {1 / motion.fps:.9f}"]
    lines += [" ".join(f"{v:.9f}" for v in row) for row in data]
    return "\n".join(lines) + "\n"


def base_pose_mapping(names, frames: np.ndarray, orders="ZXY") -> dict:
    """A mapping naming every joint, with the rig's bind pose (``frames``) as ``base_pose``."""
    base = {}
    for j in range(24):
        loc = frames[j] if j == 0 else frames[PARENTS[j]].T @ frames[j]
        base[names[j]] = [float(v) for v in np.degrees(matrix_to_euler(loc, orders))]
    return {"name": "test_rig", "joints": {JOINT_NAMES[j]: names[j] for j in range(24)},
            "base_pose": base, "base_pose_order": orders}


def assert_same_motion(result, motion: MotionSequence, tol_deg: float = 1e-5, scale: float = 0.01) -> None:
    ang = np.degrees(angle_between(result.motion.rotations, motion.rotations))
    assert ang.max() < tol_deg, f"max rotation error {ang.max():.3g} deg at joint {JOINT_NAMES[int(ang.max(0).argmax())]}"
    assert result.scale == pytest.approx(scale, rel=1e-6)
    d = result.motion.trans_m - motion.trans_m  # horizontal exact, vertical by a constant (floor)
    np.testing.assert_allclose(d[:, [0, 2]], 0.0, atol=1e-6)
    np.testing.assert_allclose(d[:, 1], d[0, 1], atol=1e-6)


def test_tpose_rig_with_mixamo_names_round_trips_exactly():
    motion = smpl_motion()
    clip = parse_bvh_text(rig_bvh(motion), "mixamo.bvh")
    res = retarget_clip(clip)
    assert res.mapping.name == "heuristic" and res.base_pose == "rest" and res.unit == "cm"
    assert res.mapping.labels[:4] == ("Hips", "LeftUpLeg", "RightUpLeg", "Spine")
    assert_same_motion(res, motion)


@pytest.mark.parametrize("order", ["XYZ", "YZX", "ZYX", "XZY"])
@pytest.mark.parametrize("channels", [3, 6])
def test_apose_rest_any_rotation_order_and_channel_count(order, channels):
    """Arms 45 degrees down in the zero-channel rest: the base pose is the rest and the arms swing up."""
    motion = smpl_motion(seed=1)
    rest = load_skeleton().rest_joints_m
    frames = np.broadcast_to(np.eye(3), (24, 3, 3)).copy()
    for j, sign in ((16, 1), (18, 1), (20, 1), (17, -1), (19, -1), (21, -1)):  # arm bones 45 degrees down
        bone = rest[CHILDREN[j][0]] - rest[j]
        lowered = axis_angle_to_matrix(np.array([0, 0, -sign * np.pi / 4])) @ bone
        frames[j] = swing(lowered, bone)  # so the offsets hold the lowered bones
    text = rig_bvh(motion, SMPL_STYLE, frames, orders=order, channels=channels, unit=1.0)
    clip = parse_bvh_text(text, "apose.bvh")
    _, rest_file = clip.rest_transforms()
    arm = rest_file[clip.index("L_Elbow")] - rest_file[clip.index("L_Shoulder")]
    bone = rest[18] - rest[16]
    tpose = np.degrees(np.arctan2(-bone[1], bone[0]))
    assert np.degrees(np.arctan2(-arm[1], np.hypot(arm[0], arm[2]))) == pytest.approx(45.0 + tpose, abs=1.0)  # A-pose
    res = retarget_clip(clip)
    assert res.base_pose == "rest" and res.unit == "m"
    assert_same_motion(res, motion, scale=1.0)


def test_apose_rest_of_another_construction_costs_only_twist():
    """A rig author's A-pose (the whole arm turned 45 degrees about the forward axis): the
    minimal swing back to the T-pose differs from that turn by a few degrees of twist about the
    bone (SMPL's arm bones are not exactly perpendicular to the turn axis); directions stay exact."""
    motion = smpl_motion(seed=1)
    frames = np.broadcast_to(np.eye(3), (24, 3, 3)).copy()
    for left, right in ((16, 17), (18, 19), (20, 21), (22, 23)):
        frames[left] = axis_angle_to_matrix(np.array([0, 0, np.pi / 4]))
        frames[right] = axis_angle_to_matrix(np.array([0, 0, -np.pi / 4]))
    res = retarget_clip(parse_bvh_text(rig_bvh(motion, SMPL_STYLE, frames), "apose2.bvh"))
    ang = np.degrees(angle_between(res.motion.rotations, motion.rotations)).max(axis=0)
    assert ang[[16, 17, 18, 19, 20, 21, 22, 23]].max() < 10.0
    assert ang[:16].max() < 1e-5
    from poseaug_stream.data.bvh.retarget import bone_errors

    assert np.nanmax(bone_errors(res)) < 1e-4


def test_bones_along_local_x_need_the_base_pose_from_the_mapping(tmp_path):
    motion = smpl_motion(seed=2)
    rest = load_skeleton().rest_joints_m
    frames = _x_along_bone(np.random.default_rng(3), rest)
    orders = ["ZXY", "YXZ", "XYZ", "ZYX", "YZX", "XZY"] * 4
    text = rig_bvh(motion, UE4, frames, orders=orders, channels=6)
    clip = parse_bvh_text(text, "xbone.bvh")
    for j in (1, 4, 16, 18):  # every chain bone lies along its parent's local x
        o = clip.offsets[clip.index(UE4[CHAIN.get(j, CHILDREN[j][0])])]
        assert abs(o[1]) < 1e-6 and abs(o[2]) < 1e-6 and o[0] > 0
    mapping = base_pose_mapping(UE4, frames)
    # base_pose angles in each joint's own channel order: convert to per-joint orders via TOML
    toml = ['name = "ue_xbone"', "", "[joints]"] + [f'{k} = "{v}"' for k, v in mapping["joints"].items()]
    toml += ["", "[base_pose]"] + [f'{k} = [{", ".join(f"{a:.12g}" for a in np.degrees(matrix_to_euler(frames[j] if j == 0 else frames[PARENTS[j]].T @ frames[j], orders[j])))}]'
                                   for j, k in enumerate(UE4)]
    path = tmp_path / "ue.toml"
    path.write_text("\n".join(toml) + "\n")
    res = retarget_clip(clip, load_mapping(path))
    assert res.base_pose == "mapping"
    assert_same_motion(res, motion)
    # without the base pose the degenerate rest is detected and an upright frame is used instead
    res = retarget_clip(clip, heuristic_mapping(clip))
    assert res.base_pose.startswith("frame ")


@pytest.mark.parametrize("up", ["+Z", "-Y", "+X"])
def test_other_up_axes_are_detected(up):
    motion = smpl_motion(seed=4)
    res = retarget_clip(parse_bvh_text(rig_bvh(motion, MIXAMO, up=up, unit=1 / 0.0254), f"{up}.bvh"))
    assert res.up_axis == up and res.unit == "in"
    assert_same_motion(res, motion, scale=0.0254)


def test_other_proportions_keep_chain_directions_exact_and_scale_by_leg_length():
    motion = smpl_motion(seed=5)
    scale = np.ones(24)
    scale[[4, 5, 7, 8]] = 1.15  # longer shins and thighs
    scale[[16, 17, 18, 19]] = 0.9  # shorter arms
    clip = parse_bvh_text(rig_bvh(motion, MIXAMO, offsets_scale=scale), "long_legs.bvh")
    res = retarget_clip(clip)
    assert res.scale == pytest.approx(0.01 / 1.15, rel=1e-9)  # SMPL leg / source leg, per file unit
    ang = np.degrees(angle_between(res.motion.rotations, motion.rotations))
    assert ang.max() < 1e-4  # only lengths changed, so every rotation is the same
    assert _mean_bone_error(res) < 1e-3


def _mean_bone_error(res) -> float:
    from poseaug_stream.data.bvh.retarget import bone_errors

    return float(np.nanmean(bone_errors(res)[:, res.measured]))


def test_mirrored_file_is_rejected():
    motion = smpl_motion(seed=6)
    names = list(MIXAMO)
    for i, n in enumerate(names):  # swap left and right names: knees now bend backwards
        names[i] = n.replace("Left", "Tmp").replace("Right", "Left").replace("Tmp", "Right")
    with pytest.raises(InputError, match="knees bend backwards"):
        retarget_clip(parse_bvh_text(rig_bvh(motion, tuple(names)), "mirrored.bvh"))


def test_report_of_an_import(tmp_path):
    motion = smpl_motion(frames=60, seed=7)
    path = tmp_path / "clip.bvh"
    path.write_text(rig_bvh(motion, SMPL_STYLE))
    out = import_bvh(path, fps=60.0)
    rep = out.report
    assert rep["frames"] == 119 and rep["fps"] == 60.0 and rep["source_fps"] == 30.0 and rep["source_frames"] == 60
    assert rep["joints_mapped"] == 24 and rep["bones_measured"] == 23
    assert rep["mean_bone_dir_err_deg"] < 0.5 and rep["max_bone_dir_err_deg"] < 3.0  # 30 -> 60 Hz interpolation only
    assert set(rep["per_joint"]) == set(JOINT_NAMES[1:])
    assert out.motion.extras["foot_contact"].shape == (119, 2)
    # the rigs agree: no structural error, every bone as long as SMPL's, joints on the source's
    assert rep["matched"].startswith("bone directions; bone lengths are SMPL's")
    assert rep["max_structural_err_deg"] < 1e-4 and rep["max_tracking_err_deg"] < 3.0
    assert rep["max_joint_offset_cm"] < 1.0
    for entry in rep["per_joint"].values():
        assert entry["length_ratio"] == pytest.approx(1.0, abs=1e-4) and entry["structural_deg"] < 1e-4
    json.dumps(rep)  # JSON-able


def _spine_rig(tmp_path, spine_scale, frames: int = 40, seed: int = 9):
    """A Mixamo-named rig with spine bones S1..S3 scaled by ``spine_scale`` and spine1/spine2
    left to arc-length placement; its BVH path and mapping file."""
    names = list(MIXAMO)
    names[3], names[6], names[9] = "S1", "S2", "S3"
    scale = np.ones(24)
    scale[[3, 6, 9]] = spine_scale
    path = tmp_path / "spine.bvh"
    path.write_text(rig_bvh(smpl_motion(frames=frames, seed=seed), tuple(names), offsets_scale=scale))
    mapping = tmp_path / "spine.json"
    mapping.write_text(json.dumps({"joints": {JOINT_NAMES[j]: names[j] for j in range(24) if j not in (3, 6)}}))
    return path, mapping


def test_report_splits_rig_geometry_from_tracking(tmp_path):
    """A rig with a long lower spine: the trunk leans elsewhere in the base pose, so the bones
    leaving the pelvis keep a constant (structural) error, spine1 lands on the Hips -> S1 bone
    (rigid with the pelvis: no tracking part), and every chain bone stays exact."""
    path, mapping = _spine_rig(tmp_path, (2.0, 1.0, 0.5))
    rep = import_bvh(path, fps=None, mapping=mapping).report
    assert rep["joints"]["spine1"].startswith("Hips+")
    for joint in ("left_hip", "right_hip", "spine1"):
        e = rep["per_joint"][joint]
        assert e["structural_deg"] > 2.0 and e["tracking_max_deg"] < 1e-6, joint
        assert e["mean_deg"] == pytest.approx(e["structural_deg"], abs=1e-6)
        assert e["max_deg"] == pytest.approx(e["structural_deg"], abs=1e-6)
    assert rep["per_joint"]["left_hip"]["length_ratio"] == pytest.approx(1.0, abs=1e-6)
    assert rep["max_structural_err_joint"] == "spine1"
    assert rep["max_structural_err_deg"] == pytest.approx(max(e["structural_deg"] for e in rep["per_joint"].values()))
    assert rep["max_tracking_err_deg"] < 1e-6
    for joint in ("left_knee", "left_ankle", "left_foot", "right_knee", "left_elbow", "head"):
        e = rep["per_joint"][joint]
        assert e["max_deg"] < 1e-5 and e["structural_deg"] < 1e-5 and e["tracking_max_deg"] < 1e-5, joint
    # SMPL keeps its own spine: the head is off by the source's longer trunk
    assert rep["per_joint"]["head"]["offset_mean_cm"] > 3.0


def test_tracking_error_is_what_the_source_bends_beyond_the_base_pose(tmp_path):
    """With a short S1, spine1 lands on the S1 -> S2 bone and moves against the pelvis segment,
    which the SMPL pelvis follows: a tracking error on top of the structural one, and per frame
    |error - structural| <= tracking <= error + structural (angles on a sphere)."""
    from poseaug_stream.data.bvh.quality import bone_errors_of

    path, mapping = _spine_rig(tmp_path, (0.5, 1.0, 1.0))
    out = import_bvh(path, fps=None, mapping=mapping)
    res = out.retarget
    assert res.mapping.labels[3].startswith("S1+")
    rot, joints = res.motion.forward_kinematics()
    e = bone_errors_of(rot, joints, res.source_points, res.base_rotations, res.base_points,
                       res.motion.skeleton().offsets_m, res.measured)
    k = res.measured
    assert np.nanmax(e.tracking_deg[:, 3]) > 3.0 and e.structural_deg[3] > 1.0
    assert np.ptp(e.direction_deg[:, 3]) > 1.0  # not a constant offset
    assert np.all(e.direction_deg[:, k] <= e.structural_deg[k] + e.tracking_deg[:, k] + 1e-6)
    assert np.all(np.abs(e.direction_deg[:, k] - e.structural_deg[k]) <= e.tracking_deg[:, k] + 1e-6)
    chain = [j for j in range(4, 24) if k[j] and j not in (13, 14)]  # bones not leaving the pelvis or spine3
    assert np.nanmax(e.direction_deg[:, chain]) < 1e-5 and np.nanmax(e.tracking_deg[:, chain]) < 1e-5
    rep = out.report
    assert rep["max_tracking_err_joint"] == "spine1"
    assert rep["max_tracking_err_deg"] == pytest.approx(np.nanmax(e.tracking_deg[:, 3]), abs=1e-3)


@pytest.mark.parametrize("names", [MIXAMO, UE4, SMPL_STYLE, tuple(f"mixamorig:{n}" for n in MIXAMO)])
def test_name_heuristics_map_common_rigs_one_to_one(names):
    clip = parse_bvh_text(rig_bvh(smpl_motion(frames=3), names), "rig.bvh")
    spec = heuristic_mapping(clip)
    assert {k: v.joint[0] for k, v in spec.joints.items()} == {JOINT_NAMES[j]: names[j] for j in range(24)}


def test_split_name():
    assert split_name("mixamorig:LeftUpLeg") == ("left", "upleg")
    assert split_name("Thigh_L") == ("left", "thigh")
    assert split_name("R_Shoulder") == ("right", "shoulder")
    assert split_name("lhand") == ("left", "hand")
    assert split_name("lowerback") == (None, "lowerback")
    assert split_name("Bip01 R Calf") == ("right", "calf")


@pytest.mark.parametrize("spine_scale", [(1.0, 1.0, 1.0), (2.0, 1.0, 0.5)])
def test_unmapped_spine_joints_are_placed_by_smpl_arc_length(spine_scale):
    """spine1/spine2 left out of the mapping land on the source path Hips -> S1 -> S2 -> S3 at
    SMPL's arc-length fractions (on the joints themselves when the proportions are SMPL's)."""
    from poseaug_stream.data.bvh.mapping import mapping_from_dict

    names = list(MIXAMO)
    names[3], names[6], names[9] = "S1", "S2", "S3"
    scale = np.ones(24)
    scale[[3, 6, 9]] = spine_scale
    clip = parse_bvh_text(rig_bvh(smpl_motion(frames=3), tuple(names), offsets_scale=scale), "spine.bvh")
    spec = mapping_from_dict({"joints": {JOINT_NAMES[j]: names[j] for j in range(24) if j not in (3, 6)}})
    m = resolve_mapping(clip, spec)
    assert m.placed.tolist() == [k in (3, 6) for k in range(24)]
    seg = [np.linalg.norm(clip.offsets[clip.index(n)]) for n in ("S1", "S2", "S3")]
    arc_at = {"Hips": 0.0, "S1": seg[0], "S2": seg[0] + seg[1]}
    bone = np.linalg.norm(load_skeleton().offsets_m, axis=1)[[3, 6, 9]]
    for k, frac in ((3, bone[0] / bone.sum()), (6, bone[:2].sum() / bone.sum())):
        a, b, lam = m.point_a[k], m.point_b[k], m.fraction[k]
        arc = arc_at[clip.names[a]] + lam * np.linalg.norm(clip.offsets[b])
        assert arc / sum(seg) == pytest.approx(frac, abs=1e-9)
        assert m.segment[k] == a  # the orientation follows the bone the point lies on
    if spine_scale == (1.0, 1.0, 1.0):
        res = retarget_clip(clip, spec)
        assert res.mapping.labels[3].startswith("Hips+") or res.mapping.labels[3].startswith("S1")
        _, joints = res.motion.forward_kinematics()
        np.testing.assert_allclose(res.source_points[:, [3, 6]], joints[:, [3, 6]], atol=1e-6)


def test_mapping_file_errors(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"joints": {"pelvis": "Hips", "left_elbw": "LeftForeArm"}}')
    with pytest.raises(InputError, match="not an SMPL joint") as info:
        load_mapping(bad)
    assert info.value.field == "joints.left_elbw"
    bad.write_text('{"joints": {"left_hip": "LeftUpLeg"}}')
    with pytest.raises(InputError, match="the pelvis must be mapped"):
        load_mapping(bad)
    bad.write_text('{"joints": {"pelvis": "Hips"}, "up_axis": "up"}')
    with pytest.raises(InputError, match="up_axis"):
        load_mapping(bad)
    toml = tmp_path / "bad.toml"
    toml.write_text("[joints\npelvis = 'Hips'\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_mapping(toml)
    toml.write_text('[joints]\npelvis = "Hips"\nleft_hip = "NoSuchJoint"\n')
    clip = parse_bvh_text(rig_bvh(smpl_motion(frames=3)), "rig.bvh")
    with pytest.raises(InputError, match=r"names joints not in the file: left_hip \(NoSuchJoint\)"):
        resolve_mapping(clip, load_mapping(toml))
    toml.write_text('[joints]\npelvis = "Hips"\nleft_hip = "Hips"\n')
    with pytest.raises(InputError, match="mapped twice: Hips"):
        resolve_mapping(clip, load_mapping(toml))
    toml.write_text('[joints]\npelvis = "LeftUpLeg"\nleft_knee = "RightLeg"\n')
    with pytest.raises(InputError, match="'RightLeg' is not below 'LeftUpLeg'"):
        resolve_mapping(clip, load_mapping(toml))


def test_the_example_mapping_file_works_on_a_mixamo_rig():
    from importlib import resources

    path = resources.files("poseaug_stream.data.bvh").joinpath("mappings/example_mapping.toml")
    motion = smpl_motion(seed=8)
    res = retarget_clip(parse_bvh_text(rig_bvh(motion, MIXAMO), "mixamo.bvh"), load_mapping(str(path)))
    assert res.mapping.name == "my_rig" and res.mapping.placed[[3, 6]].all()
    assert res.mapping.labels[9] == "Spine2"  # the second alternative: the rig has no 'Chest'
    from poseaug_stream.data.bvh.retarget import bone_errors

    assert np.nanmean(bone_errors(res)) < 1.0


def test_unmappable_rig_asks_for_a_mapping_file():
    text = rig_bvh(smpl_motion(frames=3), tuple(f"bone{j}" for j in range(24)))
    with pytest.raises(InputError, match="pass a mapping file"):
        retarget_clip(parse_bvh_text(text, "anon.bvh"))


def test_swing_and_kabsch_against_naive(rng):
    a = rng.normal(size=(200, 3))
    b = rng.normal(size=(200, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    b[0] = -a[0]  # antiparallel
    r = swing(a, b)
    np.testing.assert_allclose(np.einsum("tab,tb->ta", r, a), b, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-9)
    axis = np.cross(a[1:], b[1:])  # the minimal rotation turns about a x b
    np.testing.assert_allclose(np.einsum("tab,tb->ta", r[1:], axis), axis, atol=1e-9)
    rot = axis_angle_to_matrix(rng.normal(size=(50, 3)))
    x = rng.normal(size=(5, 3))
    bmat = np.einsum("tka,kb->tab", np.einsum("tab,kb->tka", rot, x), x)
    np.testing.assert_allclose(kabsch(bmat), rot, atol=1e-9)
