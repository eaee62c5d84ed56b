"""Scoring an exported ONNX model frame by frame gives the torch model's scores; the CLI takes --model."""

from __future__ import annotations

import json

import pytest
import torch

from poseaug_stream.body.metrics import METRIC_KEYS
from poseaug_stream.cli import main
from poseaug_stream.mocap.evaluate import evaluate_dataset
from poseaug_stream.mocap.model import TransPoseConfig, TransPoseNet
from poseaug_stream.mocap.onnx_export import export_onnx
from poseaug_stream.mocap.predictors import OnnxPredictor, TorchPredictor, as_predictor
from tests.mocap.helpers import TINY_HIDDEN, write_swing_dataset


@pytest.fixture(scope="module")
def trained_like(tmp_path_factory):
    """A tiny online model with non-trivial weights, its ONNX export and a small dataset."""
    root = tmp_path_factory.mktemp("pred")
    torch.manual_seed(3)
    net = TransPoseNet(TransPoseConfig(hidden=TINY_HIDDEN))
    with torch.no_grad():  # larger weights than the init, so the poses move away from identity
        for p in net.parameters():
            p.mul_(3.0)
    onnx_path = root / "tiny.onnx"
    export_onnx(net, onnx_path, parity_frames=30,
                metadata={"poseaug.training": json.dumps({"train_config": {"imu_noise": "realistic"}})})
    data = write_swing_dataset(root / "ds", n=6, seconds=3.0)
    return net, onnx_path, data


def test_onnx_scores_equal_torch_scores(trained_like):
    net, onnx_path, data = trained_like
    torch_report = evaluate_dataset(net, data, "test", imu_noise="realistic", seed=1)
    onnx_report = evaluate_dataset(OnnxPredictor(onnx_path), data, "test", imu_noise="realistic", seed=1)
    assert len(onnx_report.per_sequence) == len(torch_report.per_sequence) >= 1
    for key in METRIC_KEYS:
        a, b = torch_report.metrics[key], onnx_report.metrics[key]
        if a is None:
            assert b is None
        else:
            assert b == pytest.approx(a, abs=1e-4), key
    assert torch_report.metrics["ang_deg"] > 1.0  # a model that poses something, so equality means something


def test_as_predictor_wraps_a_net_and_keeps_a_predictor(trained_like):
    net, onnx_path, _ = trained_like
    assert isinstance(as_predictor(net), TorchPredictor)
    onnx = OnnxPredictor(onnx_path)
    assert as_predictor(onnx) is onnx and onnx.fps == 60.0
    assert onnx.training == {"train_config": {"imu_noise": "realistic"}}
    with pytest.raises(ValueError, match=r"\(T, 72\)"):
        onnx.predict(torch.zeros(5, 71).numpy())


def test_cli_eval_model_reads_the_training_noise(trained_like, capsys):
    _, onnx_path, data = trained_like
    assert main(["transpose", "eval", "--model", str(onnx_path), "--data", str(data), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["runtime"] == "onnx" and out["model"] == str(onnx_path)
    assert "imu_noise=realistic" in out["source"]
    direct = evaluate_dataset(OnnxPredictor(onnx_path), data, "test", imu_noise="realistic", seed=0)
    assert out["ang_deg"] == pytest.approx(direct.metrics["ang_deg"], abs=1e-9)
