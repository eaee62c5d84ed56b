"""BVH parsing: hierarchies, channel layouts, rotation orders, FK, and malformed files."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from poseaug_stream.data.bvh.parser import parse_bvh_text, read_bvh
from poseaug_stream.errors import InputError

SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 1.0 2.0 3.0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Yrotation Xrotation Zrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
  JOINT Leg
  {
    OFFSET 2 -1 0
    CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 -8 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0083333
0 0 0 0 0 0 0 0 0 2 -1 0 0 0 0
10 20 30 90 0 0 30 0 0 2 -1 0 0 0 45
"""


def test_hierarchy_channels_and_end_sites():
    clip = parse_bvh_text(SMALL, "small.bvh")
    assert clip.names == ("Hips", "Chest", "Chest_end", "Leg", "Leg_end")
    assert clip.parents.tolist() == [-1, 0, 1, 0, 3]
    assert [j.rot_order for j in clip.joints] == ["ZXY", "YXZ", "", "XYZ", ""]
    assert [j.is_end_site for j in clip.joints] == [False, False, True, False, True]
    assert clip.joints[0].pos_channels == (0, 1, 2) and clip.joints[3].pos_channels == (9, 10, 11)
    assert clip.channels.shape == (2, 15)
    assert clip.fps == pytest.approx(120.0, rel=1e-4)
    np.testing.assert_allclose(clip.offsets[2], [0, 5, 0])


def test_forward_kinematics_matches_a_naive_chain():
    clip = parse_bvh_text(SMALL)
    rot, pos = clip.global_transforms()
    # frame 1 by hand: root at (10,20,30) (position channels replace the OFFSET), Rz(90)
    r_root = Rotation.from_euler("ZXY", [90, 0, 0], degrees=True).as_matrix()
    r_chest = r_root @ Rotation.from_euler("YXZ", [30, 0, 0], degrees=True).as_matrix()
    r_leg = r_root @ Rotation.from_euler("XYZ", [0, 0, 45], degrees=True).as_matrix()
    root = np.array([10.0, 20, 30])
    np.testing.assert_allclose(pos[1, 0], root)
    np.testing.assert_allclose(pos[1, 1], root + r_root @ [0, 10, 0], atol=1e-12)
    np.testing.assert_allclose(pos[1, 2], pos[1, 1] + r_chest @ [0, 5, 0], atol=1e-12)
    np.testing.assert_allclose(pos[1, 3], root + r_root @ [2, -1, 0], atol=1e-12)
    np.testing.assert_allclose(pos[1, 4], pos[1, 3] + r_leg @ [0, -8, 0], atol=1e-12)
    np.testing.assert_allclose(rot[1, 2], r_chest, atol=1e-12)  # End Sites carry their parent's frame
    # the rest pose is zero channels: offsets only
    g_rest, p_rest = clip.rest_transforms()
    np.testing.assert_allclose(p_rest[2], [1, 17, 3])
    np.testing.assert_allclose(g_rest, np.broadcast_to(np.eye(3), (5, 3, 3)))


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_every_rotation_order_is_intrinsic_in_listed_order(order):
    angles = [25.0, -40.0, 70.0]
    names = " ".join(f"{a}rotation" for a in order)
    text = (f"HIERARCHY\nROOT A\n{{\nOFFSET 0 0 0\nCHANNELS 3 {names}\nEnd Site\n{{\nOFFSET 1 0 0\n}}\n}}\n"
            f"MOTION\nFrames: 1\nFrame Time: 0.01\n{' '.join(map(str, angles))}\n")
    rot, pos = parse_bvh_text(text).global_transforms()
    expected = Rotation.from_euler(order, angles, degrees=True).as_matrix()
    np.testing.assert_allclose(rot[0, 0], expected, atol=1e-12)
    # intrinsic in listed order is the product of the single-axis matrices left to right
    product = np.eye(3)
    for axis, a in zip(order, angles):
        product = product @ Rotation.from_euler(axis, a, degrees=True).as_matrix()
    np.testing.assert_allclose(rot[0, 0], product, atol=1e-12)
    np.testing.assert_allclose(pos[0, 1], expected @ [1, 0, 0], atol=1e-12)


def test_two_rotation_channels_and_crlf_and_tabs():
    text = ("HIERARCHY\r\nROOT A\r\n{\r\n\tOFFSET 0 0 0\r\n\tCHANNELS 2 Zrotation Xrotation\r\n"
            "\tEnd Site\r\n\t{\r\n\t\tOFFSET 0 1 0\r\n\t}\r\n}\r\nMOTION\r\nFrames: 1\r\nFrame Time: 0.02\r\n90 90\r\n")
    clip = parse_bvh_text(text)
    rot, _ = clip.global_transforms()
    np.testing.assert_allclose(rot[0, 0], Rotation.from_euler("ZX", [90, 90], degrees=True).as_matrix(), atol=1e-12)
    assert clip.fps == pytest.approx(50.0)


def _broken(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize("old, new, line, reason", [
    ("HIERARCHY", "HIERARCHIES", 1, "expected HIERARCHY"),
    ("  OFFSET 0 10 0", "  OFSET 0 10 0", 8, "expected OFFSET"),
    ("  OFFSET 0 10 0", "  OFFSET 0 10", 8, "OFFSET needs 3 numbers"),
    ("  OFFSET 0 10 0", "  OFFSET 0 ten 0", 8, "non-number"),
    ("CHANNELS 3 Yrotation Xrotation Zrotation", "CHANNELS 3 Yrotation Xrotation", 9, "CHANNELS says 3 but lists 2"),
    ("CHANNELS 3 Yrotation Xrotation Zrotation", "CHANNELS 3 Yrotation Xrotation Wrotation", 9, "unknown or repeated channel"),
    ("CHANNELS 3 Yrotation Xrotation Zrotation", "CHANNELS 3 Yrotation Yrotation Zrotation", 9, "unknown or repeated channel"),
    ("  JOINT Leg", "  BONE Leg", 15, "expected JOINT, End Site or '}'"),
    ("Frames: 2", "Frames: two", 26, "expected 'Frames: N'"),
    ("Frame Time: 0.0083333", "Frame Time: 0", 27, "frame time must be within"),
    ("0 0 0 0 0 0 0 0 0 2 -1 0 0 0 0", "0 0 0 0 0 0 0 0 0 2 -1 0 0 0", 28, "frame 0 has 14 values, expected 15"),
    ("10 20 30 90 0 0 30 0 0 2 -1 0 0 0 45", "10 20 30 90 0 0 30 0 0 2 -1 0 nan 0 45", 29, "non-number 'nan'"),
    ("10 20 30 90 0 0 30 0 0 2 -1 0 0 0 45\n", "", 28, "file ends after 1 frames, 'Frames:' says 2"),
])
def test_malformed_files_name_the_line(old, new, line, reason):
    with pytest.raises(InputError) as info:
        parse_bvh_text(_broken(SMALL, old, new), "bad.bvh")
    assert info.value.field == f"line {line}"
    assert reason in info.value.reason
    assert str(info.value).startswith(f"bad.bvh: line {line}: ")


def test_truncated_hierarchy_extra_frames_and_second_root():
    with pytest.raises(InputError, match="unexpected end of file"):
        parse_bvh_text(SMALL[: SMALL.index("  JOINT Leg")])
    with pytest.raises(InputError, match="more frame lines than 'Frames: 2'") as info:
        parse_bvh_text(SMALL + "0 0 0 0 0 0 0 0 0 2 -1 0 0 0 0\n")
    assert info.value.field == "line 30"
    second = SMALL.replace("MOTION", "ROOT Other\n{\nOFFSET 0 0 0\n}\nMOTION")
    with pytest.raises(InputError, match="more than one ROOT"):
        parse_bvh_text(second)


def test_read_bvh_files(tmp_path):
    path = tmp_path / "a.bvh"
    path.write_text(SMALL)
    assert read_bvh(path).num_frames == 2
    with pytest.raises(InputError, match="no such file"):
        read_bvh(tmp_path / "missing.bvh")
    with pytest.raises(InputError, match="is a directory"):
        read_bvh(tmp_path)
    empty = tmp_path / "empty.bvh"
    empty.write_text("")
    with pytest.raises(InputError, match="unexpected end of file, expected HIERARCHY"):
        read_bvh(empty)
    no_frames = tmp_path / "none.bvh"
    no_frames.write_text(SMALL.split("MOTION")[0] + "MOTION\nFrames: 0\nFrame Time: 0.01\n")
    with pytest.raises(InputError, match="no frames"):
        read_bvh(no_frames)


def _chain(depth: int) -> str:
    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0", "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for i in range(depth):
        lines += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * (depth + 1)
    return "\n".join(lines + ["MOTION", "Frames: 1", "Frame Time: 0.02", " ".join(["10"] * (6 + 3 * depth))]) + "\n"


def test_deep_hierarchies_parse_without_recursion_and_too_deep_ones_are_refused():
    import sys

    from poseaug_stream.data.bvh.parser import MAX_DEPTH

    old = sys.getrecursionlimit()
    sys.setrecursionlimit(100)  # a recursive parser would die at depth ~100
    try:
        clip = parse_bvh_text(_chain(MAX_DEPTH - 2))
    finally:
        sys.setrecursionlimit(old)
    assert len(clip.joints) == MAX_DEPTH  # root + chain + End Site
    assert clip.parents[-1] == MAX_DEPTH - 2 and clip.names[-1] == f"j{MAX_DEPTH - 3}_end"
    assert np.isfinite(clip.global_transforms()[1]).all()
    with pytest.raises(InputError, match=f"nested more than {MAX_DEPTH} levels") as info:
        parse_bvh_text(_chain(10_000), "deep.bvh")
    assert info.value.field == f"line {5 + 4 * MAX_DEPTH - 3}"


@pytest.mark.parametrize("old, new, reason", [
    ("  OFFSET 0 10 0", "  OFFSET 0 1e308 0", "beyond +-1e+07 file units"),
    ("10 20 30 90 0 0", "1e308 20 30 90 0 0", "frame 1 channel 0 (Hips Xposition) is 1e308, beyond +-1e+07 file units"),
    ("10 20 30 90 0 0", "10 20 30 1e308 0 0", "frame 1 channel 3 (Hips Zrotation) is 1e308, beyond +-1e+06 degrees"),
    ("10 20 30 90 0 0", "10 20 30 1e999 0 0", "frame 1 channel 3 (Hips Zrotation) is 1e999"),
    ("Frame Time: 0.0083333", "Frame Time: 1e-300", "frame time must be within [0.0001, 10) s, got 1e-300"),
])
def test_absurd_numbers_are_refused_with_the_line(old, new, reason):
    with pytest.raises(InputError) as info:
        parse_bvh_text(_broken(SMALL, old, new), "bad.bvh")
    assert reason in info.value.reason
    assert info.value.field.startswith("line ")


def test_large_but_real_values_still_parse():
    clip = parse_bvh_text(_broken(SMALL, "10 20 30 90 0 0", "10 20 30 7200 0 0"))  # 20 turns, unwrapped
    np.testing.assert_allclose(clip.global_transforms()[0][1, 0], np.eye(3), atol=1e-9)
