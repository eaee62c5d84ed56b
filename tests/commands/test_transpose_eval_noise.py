"""``poseaug transpose eval`` scores with the IMU noise the model was trained with (read from its
metadata) unless told otherwise, and every summary says which noise it used and why."""

from __future__ import annotations

import json

import pytest
import torch

from poseaug_stream.cli import main
from poseaug_stream.mocap.evaluate import evaluate_dataset, training_imu_noise
from poseaug_stream.errors import InputError
from poseaug_stream.mocap.model import TransPoseConfig, TransPoseNet, save_model
from tests.mocap.helpers import TINY_HIDDEN, write_swing_dataset


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_swing_dataset(tmp_path_factory.mktemp("ds") / "ds", n=5, seconds=2.0, split=(0.4, 0.2, 0.4))


def _net() -> TransPoseNet:
    torch.manual_seed(0)
    return TransPoseNet(TransPoseConfig(hidden=TINY_HIDDEN))


def _ckpt(tmp_path, extra) -> str:
    path = tmp_path / "model.pt"
    save_model(path, _net(), extra)
    return str(path)


def _eval_json(capsys, *argv: str) -> dict:
    assert main(["transpose", "eval", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_default_is_the_training_noise_and_the_scores_are_those_of_that_noise(tmp_path, data, capsys):
    ckpt = _ckpt(tmp_path, {"train_config": {"imu_noise": "realistic"}})
    out = _eval_json(capsys, "--ckpt", ckpt, "--data", str(data))
    assert out["imu_noise"] == "realistic" and out["imu_noise_seed"] == 0
    assert out["imu_noise_from"] == "the model's training setting"
    realistic = evaluate_dataset(_net(), data, "test", "realistic", 0).metrics
    clean = evaluate_dataset(_net(), data, "test", "none", 0).metrics
    assert out["ang_deg"] == pytest.approx(realistic["ang_deg"], rel=1e-9)
    assert out["ang_deg"] != pytest.approx(clean["ang_deg"], rel=1e-6)  # the noise does change the score


def test_explicit_noise_overrides_the_training_setting(tmp_path, data, capsys):
    ckpt = _ckpt(tmp_path, {"train_config": {"imu_noise": "realistic"}})
    out = _eval_json(capsys, "--ckpt", ckpt, "--data", str(data), "--imu-noise", "none")
    assert out["imu_noise"] == "none" and out["imu_noise_from"] == "as given (--imu-noise)"


def test_text_summary_names_the_noise(tmp_path, data, capsys):
    ckpt = _ckpt(tmp_path, {"train_config": {"imu_noise": "realistic"}})
    assert main(["transpose", "eval", "--ckpt", ckpt, "--data", str(data), "--seed", "3"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1] == "  IMU noise: realistic (seed 3), the model's training setting"


def test_model_without_a_training_setting_is_scored_clean_and_says_so(tmp_path, data, capsys, caplog):
    ckpt = _ckpt(tmp_path, {})
    out = _eval_json(capsys, "--ckpt", ckpt, "--data", str(data))
    assert out["imu_noise"] == "none"
    assert out["imu_noise_from"] == "default: the model's metadata has no training noise setting"
    assert "no training noise setting" in caplog.text


def test_dip_is_real_sensors_without_synthetic_noise():
    from poseaug_stream.mocap.evaluate import EvalReport, format_table

    report = EvalReport({}, [{"frames": 3}], source="dip:/x", imu_noise=None,
                        imu_noise_from="real sensors (DIP-IMU)")
    assert format_table(report).splitlines()[1] == "  IMU noise: none added, real sensors (DIP-IMU)"
    assert report.as_json()["imu_noise"] is None


@pytest.mark.parametrize("extra, reason", [
    ({"train_config": {"imu_noise": "loud"}}, "'loud' is not one of ('none', 'realistic')"),
    ({"train_config": {"imu_noise": ["realistic"]}}, "must be a string, got list"),
    ({"train_config": "realistic"}, "must be an object, got str"),
])
def test_a_nonsense_training_setting_is_a_one_line_error(tmp_path, data, capsys, extra, reason):
    ckpt = _ckpt(tmp_path, extra)
    assert main(["transpose", "eval", "--ckpt", ckpt, "--data", str(data)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("poseaug: error: ") and "model.pt" in err and "train_config" in err
    assert reason in err and "--imu-noise" in err and len(err.splitlines()) == 1


def test_training_imu_noise_reads_only_the_training_config():
    assert training_imu_noise({"train_config": {"imu_noise": "none"}}, "m.pt") == "none"
    assert training_imu_noise({"epoch": 3}, "m.pt") is None
    with pytest.raises(InputError, match="train_config.imu_noise"):
        training_imu_noise({"train_config": {"imu_noise": 3}}, "m.pt")


def test_help_says_the_default_is_the_training_setting(capsys):
    with pytest.raises(SystemExit):
        main(["transpose", "eval", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "default: the noise the model was trained with" in text


def test_a_model_trained_by_transpose_train_is_scored_with_its_training_noise(tmp_path, data, capsys):
    run = tmp_path / "run"
    assert main(["transpose", "train", "--data", str(data), "--out", str(run), "--epochs", "1", "--hidden",
                 *map(str, TINY_HIDDEN), "--window", "60", "--threads", "1", "--imu-noise", "realistic",
                 "--no-progress"]) == 0
    capsys.readouterr()
    out = _eval_json(capsys, "--ckpt", str(run / "model.pt"), "--data", str(data))
    assert (out["imu_noise"], out["imu_noise_from"]) == ("realistic", "the model's training setting")
