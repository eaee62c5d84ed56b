"""The pose metrics (SIP, angular, positional, mesh, jitter, translation) on hand-made cases."""

from __future__ import annotations

import numpy as np
import pytest

from poseaug_stream.body.metrics import METRIC_KEYS, aggregate, jerk, mask_ignored, sequence_errors
from poseaug_stream.body.rotations import axis_angle_to_matrix


def test_identical_poses_give_zero(rng):
    local = axis_angle_to_matrix(rng.normal(0, 0.4, (30, 24, 3)))
    err = sequence_errors(local, local)
    for k in ("sip_deg", "ang_deg", "pos_cm"):
        assert err[k] == pytest.approx(0.0, abs=1e-9)
    assert err["mesh_cm"] is None and err["tran_err_1s_cm"] is None
    assert err["jitter"] == pytest.approx(err["jitter_gt"])
    assert tuple(err) == METRIC_KEYS


def test_known_90_degree_error():
    """Hips and shoulders turned 90 deg: SIP 90; their 16 descendants-or-self of 24 joints -> 60 mean."""
    t = 10
    true = np.tile(np.eye(3), (t, 24, 1, 1))
    pred = true.copy()
    pred[:, [1, 2, 16, 17]] = axis_angle_to_matrix(np.array([np.pi / 2, 0, 0]))
    err = sequence_errors(pred, true)
    assert err["sip_deg"] == pytest.approx(90.0, abs=1e-9)
    assert err["ang_deg"] == pytest.approx(90.0 * 16 / 24, abs=1e-9)
    assert err["pos_cm"] > 0


def test_a_tiny_error_is_measured_not_rounded_to_zero():
    """1e-7 rad at the hips and shoulders: the SIP error is that angle (arccos would give ~0 or 1e-6)."""
    true = np.tile(np.eye(3), (4, 24, 1, 1))
    pred = true.copy()
    pred[:, [1, 2, 16, 17]] = axis_angle_to_matrix(np.array([0.0, 1e-7, 0.0]))
    assert sequence_errors(pred, true)["sip_deg"] == pytest.approx(np.degrees(1e-7), rel=1e-6)


def test_ignored_joints_and_root_do_not_count(rng):
    true = axis_angle_to_matrix(rng.normal(0, 0.4, (8, 24, 3)))
    pred = true.copy()
    pred[:, [0, 7, 8, 10, 11, 20, 21, 22, 23]] = axis_angle_to_matrix(rng.normal(0, 1.0, (8, 9, 3)))
    err = sequence_errors(pred, true)
    assert err["ang_deg"] == pytest.approx(0.0, abs=1e-9) and err["pos_cm"] == pytest.approx(0.0, abs=1e-9)
    masked = mask_ignored(pred.astype(np.float32))
    assert masked.dtype == np.float64 and np.array_equal(masked[:, 7], np.tile(np.eye(3), (8, 1, 1)))


def test_wrong_shapes_are_refused():
    with pytest.raises(ValueError, match=r"\(T, 24, 3, 3\)"):
        sequence_errors(np.tile(np.eye(3), (5, 24, 1, 1)), np.tile(np.eye(3), (4, 24, 1, 1)))


def test_jerk_of_a_cubic():
    p = (np.arange(10.0) ** 3)[:, None, None] * np.ones((10, 1, 3)) / 60**3  # constant third derivative 6 per frame^3
    np.testing.assert_allclose(jerk(p, 60.0), 6 * np.sqrt(3))
    assert jerk(p[:3], 60.0).shape == (0, 1)


def test_translation_error_over_one_second():
    """The prediction drifts 1 cm/s against the truth: the 1 s displacement error is 1 cm."""
    t = 90
    local = np.tile(np.eye(3), (t, 24, 1, 1))
    true_trans = np.zeros((t, 3))
    pred_trans = np.zeros((t, 3))
    pred_trans[:, 0] = np.arange(t) / 60.0 * 0.01
    err = sequence_errors(local, local, pred_trans=pred_trans, true_trans=true_trans)
    assert err["tran_err_1s_cm"] == pytest.approx(1.0, abs=1e-9)
    assert sequence_errors(local[:60], local[:60], pred_trans=pred_trans[:60],
                           true_trans=true_trans[:60])["tran_err_1s_cm"] is None


def test_aggregate_is_mean_over_sequences():
    rows = [{"sip_deg": 1.0, "ang_deg": 2.0, "pos_cm": 3.0, "mesh_cm": None, "jitter": 1.0, "jitter_gt": 1.0,
             "tran_err_1s_cm": None},
            {"sip_deg": 3.0, "ang_deg": 4.0, "pos_cm": 5.0, "mesh_cm": None, "jitter": 3.0, "jitter_gt": 1.0,
             "tran_err_1s_cm": 2.0}]
    agg = aggregate(rows)
    assert agg["sip_deg"] == 2.0 and agg["pos_cm"] == 4.0 and agg["mesh_cm"] is None
    assert agg["tran_err_1s_cm"] == 2.0  # the mean over the sequences that have it


def test_mesh_error_with_an_smpl_file(tmp_path, rng):
    from poseaug_stream.body.smpl_model import load_smpl
    from tests.mocks.fake_datasets import write_fake_smpl

    smpl = load_smpl(write_fake_smpl(tmp_path / "SMPL_NEUTRAL.pkl"))
    local = axis_angle_to_matrix(rng.normal(0, 0.3, (5, 24, 3)))
    assert sequence_errors(local, local, smpl=smpl)["mesh_cm"] == pytest.approx(0.0, abs=1e-9)
    other = local.copy()
    other[:, 18] = axis_angle_to_matrix(np.array([0.0, 1.0, 0.0])) @ other[:, 18]
    assert sequence_errors(other, local, smpl=smpl)["mesh_cm"] > 0
