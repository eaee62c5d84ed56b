"""The CLI contract: dataset generate, transpose train / eval / export-onnx, bench onnx."""

from __future__ import annotations

import json

import pytest

from poseaug_stream.cli import main
from poseaug_stream.data.dataset import load_dataset
from poseaug_stream.data.procedural_dataset import plan_clips
from tests.mocap.helpers import write_swing_dataset


def test_generate_dataset(tmp_path, capsys):
    assert plan_clips(2.0, seed=3) == plan_clips(2.0, seed=3)
    assert main(["dataset", "generate", "-o", str(tmp_path / "gen"), "--minutes", "1.5", "--seed", "3", "--no-progress"]) == 0
    index = load_dataset(tmp_path / "gen")
    kinds = {e.source.split(",")[0] for e in index.ok}
    assert "generated:kind=mixed" in kinds and len(kinds) > 5
    assert 80 < index.duration_s() < 100 and index.files("train")
    first = (tmp_path / "gen" / index.ok[0].file).stat().st_mtime_ns
    main(["dataset", "generate", "-o", str(tmp_path / "gen"), "--minutes", "1.5", "--seed", "3", "--no-progress"])
    assert (tmp_path / "gen" / index.ok[0].file).stat().st_mtime_ns == first  # same plan: kept


def test_train_eval_export_bench(tmp_path, capsys):
    data = write_swing_dataset(tmp_path / "ds", n=6, seconds=2.0, split=(0.5, 0.25, 0.25))
    run = tmp_path / "run"
    assert main(["transpose", "train", "--data", str(data), "--out", str(run), "--epochs", "1", "--hidden",
                 "16", "8", "16", "8", "16", "--window", "60", "--threads", "1", "--imu-noise", "realistic",
                 "--jitter", "0.01", "--no-progress"]) == 0
    assert (run / "model.pt").is_file()
    # --resume finds the run's dataset in its config.json
    assert main(["transpose", "train", "--out", str(run), "--resume", "--epochs", "2", "--no-progress"]) == 0
    assert json.loads((run / "log.json").read_text())[-1]["epoch"] == 2
    assert main(["transpose", "train", "--data", str(data), "--out", str(run), "--resume", "--lr", "1"]) == 2
    assert main(["transpose", "train", "--out", str(tmp_path / "fresh"), "--epochs", "1"]) == 2
    assert "--data: required" in capsys.readouterr().err

    assert main(["transpose", "eval", "--ckpt", str(run / "model.pt"), "--data", str(data), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("sip_deg", "ang_deg", "pos_cm", "mesh_cm", "jitter"):
        assert key in out
    assert out["mesh_cm"] is None and out["sequences"] == 1

    onnx = tmp_path / "model.onnx"
    assert main(["transpose", "export-onnx", "--ckpt", str(run / "model.pt"), "-o", str(onnx), "--parity-frames", "20",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["parity_rot_max_abs"] <= 1e-4
    assert main(["bench", "onnx", "--model", str(onnx), "--frames", "30", "--warmup", "5", "--json"]) == 0
    bench = json.loads(capsys.readouterr().out)
    assert {"p50_ms", "p99_ms", "torch_p50_ms"} <= set(bench) and bench["machine"]["threads"] == 1


def test_bad_input_is_one_line_error(tmp_path, capsys):
    assert main(["transpose", "eval", "--ckpt", str(tmp_path / "none.pt"), "--data", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["transpose", "train", "--data", "x"])
