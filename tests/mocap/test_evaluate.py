"""Evaluation runs: the report table, the DIP-IMU loader on generated files, a dataset split.

The metrics themselves are tested in tests/body/test_metrics.py.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from poseaug_stream.body.metrics import aggregate
from poseaug_stream.mocap.evaluate import EvalReport, dip_items, evaluate_dataset, evaluate_dip, format_table
from poseaug_stream.mocap.model import TransPoseConfig, TransPoseNet
from tests.mocap.helpers import TINY_HIDDEN, write_swing_dataset
from tests.mocks.fake_datasets import fake_dip_arrays, write_dip_tree, write_fake_dip


def test_table_says_what_is_unavailable():
    rows = [{"sip_deg": 1.0, "ang_deg": 2.0, "pos_cm": 3.0, "mesh_cm": None, "jitter": 1.0, "jitter_gt": 1.0,
             "tran_err_1s_cm": None},
            {"sip_deg": 3.0, "ang_deg": 4.0, "pos_cm": 5.0, "mesh_cm": None, "jitter": 3.0, "jitter_gt": 1.0,
             "tran_err_1s_cm": None}]
    table = format_table(EvalReport(aggregate(rows), [{"frames": 3, **r} for r in rows], source="x"))
    assert table.splitlines()[0] == "x: 2 sequences, 6 frames"
    assert "SIP error (deg)" in table and "  2.00" in table
    assert "unavailable (needs a real SMPL model file, --smpl)" in table
    assert "unavailable (no ground-truth translation)" in table


def test_dip_loader_on_generated_files(tmp_path):
    dip = write_dip_tree(tmp_path, {"s_01": 1, "s_09": 2, "s_10": 1}, num_frames=60)
    # a test clip whose pelvis sensor loses 20 frames: still NaN after filling -> skipped
    arrays = fake_dip_arrays(60, seed=3)
    arrays["imu_acc"][10:30, 2] = np.nan
    write_fake_dip(dip / "s_10" / "09.pkl", imu_ori=arrays["imu_ori"], imu_acc=arrays["imu_acc"], gt=arrays["gt"])
    skipped: list = []
    items = list(dip_items(dip, skipped))
    assert len(items) == 3 and len(skipped) == 1 and "09.pkl" in skipped[0]["file"]
    for item in items:
        assert item.imu.shape == (60 - 12, 72) and item.true_local.shape == (48, 24, 3, 3)
        assert np.isfinite(item.imu).all()
        assert item.name.startswith(("s_09", "s_10"))
    torch.manual_seed(0)
    report = evaluate_dip(TransPoseNet(TransPoseConfig(hidden=TINY_HIDDEN)), dip)
    data = report.as_json()
    assert data["sequences"] == 3 and len(data["skipped"]) == 1
    for k in ("sip_deg", "ang_deg", "pos_cm", "jitter"):
        assert np.isfinite(data[k])
    assert data["mesh_cm"] is None


def test_dataset_evaluation_with_synthetic_imu(tmp_path):
    write_swing_dataset(tmp_path / "ds", n=5, seconds=2.0, split=(0.4, 0.2, 0.4))
    torch.manual_seed(0)
    net = TransPoseNet(TransPoseConfig(hidden=TINY_HIDDEN))
    report = evaluate_dataset(net, tmp_path / "ds", "test", imu_noise="realistic")
    assert len(report.per_sequence) == 2 and report.metrics["tran_err_1s_cm"] is not None
