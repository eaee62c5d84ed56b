"""The support-force figure of ``poseaug plot forces`` (poseaug_stream/augment/physics/plot.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from poseaug_stream.augment.physics.model import build_body_model, motion_to_configuration
from poseaug_stream.augment.physics.optimize import optimize_motion
from poseaug_stream.augment.physics.plot import (
    FOOT_JOINTS,
    forces_figure,
    plot_forces,
    vertical_support,
)
from poseaug_stream.data.procedural import generate_motion
from poseaug_stream.units import GRAVITY_M_S2
from poseaug_stream.errors import InputError


@pytest.fixture(scope="module")
def walk():
    return optimize_motion(generate_motion("walk", seconds=2.0, seed=0)).motion


def _legend_texts(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_the_supports_add_up_to_what_the_body_needs(walk):
    """feet + other joints + residual on the pelvis = m (g + a_com,y), the centre of mass from
    Pinocchio on the optimised motion (its second difference: the integrator's own step)."""
    sup = vertical_support(walk)
    forces = walk.extras["reaction_forces_n"]
    np.testing.assert_allclose(sup.feet_n + sup.other_joints_n, forces[:, :, 1].sum(axis=1), rtol=1e-12)
    feet = [j - 1 for js in FOOT_JOINTS.values() for j in js]
    np.testing.assert_allclose(sup.feet_n, forces[:, feet, 1].sum(axis=1), rtol=1e-12)
    assert len(sup.other_joints) == 19 and not {"left_ankle", "right_foot"} & set(sup.other_joints)
    body = build_body_model(walk.skeleton())
    data = body.model.createData()
    q = motion_to_configuration(walk.rotations, walk.trans_m, body)
    com_y = np.array([pin.centerOfMass(body.model, data, qi)[1] for qi in q])
    acc = (com_y[2:] - 2 * com_y[1:-1] + com_y[:-2]) * walk.fps**2
    need = body.total_mass_kg * (GRAVITY_M_S2 + acc)
    mg = sup.body_weight_n
    assert mg == pytest.approx(walk.skeleton().total_mass_kg * GRAVITY_M_S2)
    gap = np.abs(sup.total_n[1:-1] - need) / mg
    assert gap.max() < 0.06 and gap.mean() < 0.01
    # walking: the feet carry part of the weight, the residual a visible share of the rest
    assert 0.3 < sup.feet_n.mean() / mg < 0.9 and sup.residual_n.mean() / mg > 0.02


def test_the_figure_separates_contact_from_the_soft_model_support(walk):
    fig, frames = forces_figure(walk)
    assert len(frames) == 4
    contact, support, body = fig.axes
    first = _legend_texts(contact)
    assert first[:2] == ["left foot (ankle + toes)", "right foot (ankle + toes)"] and "body weight" in first
    assert not any("joints" in t for t in first)  # the main panel shows the feet only
    second = _legend_texts(support)
    assert any(t.startswith("residual force on the pelvis, not a contact (mean ") for t in second)
    assert any(t.startswith("other joints' support, mostly ") for t in second)
    assert "total = m (g + vertical acceleration of the centre of mass)" in second and "body weight" in second
    notes = " ".join(t.get_text() for t in support.texts)
    assert "PoseAugment's softer contact model" in notes and "Only the feet's share is contact" in notes
    share = round(100 * vertical_support(walk).residual_n.mean() / vertical_support(walk).body_weight_n)
    assert f"(mean {share} %)" in " ".join(second)
    assert contact.get_ylabel() == support.get_ylabel() == "vertical force / body weight"


def test_without_torques_the_residual_is_said_to_be_missing(walk, tmp_path):
    bare = replace(walk, extras={k: v for k, v in walk.extras.items() if k != "torques_nm"})
    assert vertical_support(bare).residual_n is None
    fig, _ = forces_figure(bare, [10, 50])
    assert any("the residual force on the pelvis is not shown" in t for t in _legend_texts(fig.axes[1]))
    assert plot_forces(bare, tmp_path / "f.png", [10]) == [10]
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("field, value, message", [
    ("torques_nm", np.zeros((3, 75)), r"torques_nm.*must be \(120, 75\)"),
    ("reaction_forces_n", np.zeros((120, 24, 3)), r"reaction_forces_n.*must be \(120, 23, 3\)"),
    ("reaction_forces_n", np.full((120, 23, 3), np.nan), "reaction_forces_n.*non-finite"),
])
def test_bad_force_fields_are_named(walk, field, value, message):
    with pytest.raises(InputError, match=message):
        vertical_support(replace(walk, extras={**walk.extras, field: value}))
    with pytest.raises(InputError, match=r"frames.*\[500\] outside"):
        forces_figure(walk, [500])
