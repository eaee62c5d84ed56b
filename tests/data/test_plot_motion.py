"""The skeleton figure of ``poseaug plot motion``: axes in metres, the body on the floor, nothing cut off."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from poseaug_stream.data.bvh.quality import sole_heights
from poseaug_stream.data.procedural import generate_motion
from poseaug_stream.data.plot_motion import floor_lift_m, motion_figure, plot_motion


@pytest.fixture(scope="module")
def walk():
    return generate_motion("walk", seconds=2.0, seed=0)


def _line_ys(fig) -> np.ndarray:
    return np.concatenate([np.asarray(line.get_ydata(), float) for ax in fig.axes for line in ax.lines
                           if len(line.get_ydata()) == 2 and line.get_color() != "tab:brown"])


def test_a_model_output_with_zero_translation_stands_on_the_floor(walk):
    rootless = replace(walk, trans_m=walk.trans_m - walk.trans_m[0])  # pelvis at the origin
    _, joints = rootless.forward_kinematics()
    lift, why = floor_lift_m(rootless, joints)
    assert why == "translation starts at 0" and lift == pytest.approx(walk.trans_m[0, 1], abs=0.05)
    soles = sole_heights(joints + [0.0, lift, 0.0], rootless.skeleton()).min(axis=(1, 2))
    assert np.percentile(soles, 5) == pytest.approx(0.0, abs=1e-9)
    fig = motion_figure(rootless, [10, 60])
    ys = _line_ys(fig)
    assert ys.min() > -0.05 and ys.max() > 1.3  # legs above the floor, the head up where it belongs
    assert f"drawn lifted {lift:.2f} m to stand on the floor (translation starts at 0)" in fig._suptitle.get_text()


def test_sunk_feet_are_lifted_and_a_body_on_its_legs_is_left_alone(walk):
    _, joints = walk.forward_kinematics()
    assert floor_lift_m(walk, joints) == (0.0, "")
    sunk = replace(walk, trans_m=walk.trans_m - [0.0, 0.4, 0.0])
    lift, why = floor_lift_m(sunk, sunk.forward_kinematics()[1])
    assert why == "feet under the floor" and lift == pytest.approx(0.4, abs=0.02)
    assert "drawn lifted" not in motion_figure(walk, [10])._suptitle.get_text()


def test_axes_are_labelled_in_metres_and_a_climb_is_not_cut_off():
    climb = generate_motion("stairs_up", seconds=10.0, seed=1)
    fig = motion_figure(climb, [5, climb.num_frames - 5])
    for ax in fig.axes:
        lo, hi = ax.get_ylim()
        ys = np.concatenate([np.asarray(line.get_ydata(), float) for line in ax.lines if len(line.get_ydata()) == 2])
        assert lo <= ys.min() and ys.max() <= hi, "body outside the panel"
        assert ax.get_xlabel().endswith("(m)")
    assert _line_ys(fig).max() > 2.0  # up the stairs: higher than the old fixed 2 m limit
    assert fig.axes[0].get_ylabel() == "height, Y up (m)"
    assert fig.axes[0].get_xlabel() == "across the body, its left to the right (m)"


def test_png_is_written_and_bad_frames_are_refused(walk, tmp_path):
    out = plot_motion(walk, tmp_path / "walk.png", [0, 30])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match=r"frames \[500\] outside 0..119"):
        plot_motion(walk, tmp_path / "bad.png", [500])
    assert not (tmp_path / "bad.png").exists()
