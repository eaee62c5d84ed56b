"""int8 LSTM copy of a streaming export: graph, metadata, closeness to the source, bad input."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import onnx
import pytest
import torch

from poseaug_stream.errors import InputError
from poseaug_stream.mocap.model import TransPoseConfig, TransPoseNet
from poseaug_stream.mocap.onnx_export import export_onnx
from poseaug_stream.mocap.onnx_quantize import QUANTIZED_FROM_KEY, QUANTIZED_KEY, parity, quantize_lstm_int8
from poseaug_stream.stream.onnx_runtime import load_model

# big enough that int8 weights are the bulk of the file (as in the shipped 2.6 M-parameter model)
HIDDEN = (128, 32, 64, 32, 128)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    torch.manual_seed(0)
    net = TransPoseNet(TransPoseConfig(hidden=HIDDEN)).eval()
    folder = tmp_path_factory.mktemp("quant")
    path = folder / "model.onnx"
    export_onnx(net, path, float16=True, parity_frames=10)
    return folder, path


@pytest.fixture(scope="module")
def quantized(exported):
    folder, path = exported
    out = folder / "model_int8.onnx"
    return out, quantize_lstm_int8(path, out, parity_frames=120)


def test_lstms_become_int8_and_the_file_shrinks(exported, quantized):
    _, src = exported
    out, report = quantized
    ops = [n.op_type for n in onnx.load(str(out)).graph.node]
    assert report.quantized_lstms == ops.count("DynamicQuantizeLSTM") == 10  # 5 stages x 2 layers
    assert "LSTM" not in ops
    # float16 source: int8 LSTM weights are half its size (the small layers go back to float32)
    assert report.size_bytes == out.stat().st_size < 0.7 * src.stat().st_size


def test_copy_keeps_the_runtime_metadata_and_says_what_it_is(exported, quantized):
    _, src = exported
    out, _ = quantized
    a, b = load_model(src), load_model(out)
    assert b.config == a.config and dict(b.shapes) == dict(a.shapes)
    assert not b.float16_weights and a.float16_weights
    assert "DynamicQuantizeLSTM" in b.metadata[QUANTIZED_KEY]
    name, digest = b.metadata[QUANTIZED_FROM_KEY].split(" sha256:")
    assert name == "model.onnx" and len(digest) == 64
    for key in a.metadata:
        if key not in ("poseaug.float16_weights",):
            assert b.metadata[key] == a.metadata[key], key


def test_outputs_stay_close_but_are_not_the_source(exported, quantized):
    _, src = exported
    out, report = quantized
    # rotation-matrix entries: quantization error, far below a visible pose change (0.05 ~ 3 deg)
    assert 1e-6 < report.parity_rot_max_abs < 0.05
    assert report.parity_trans_max_abs < 0.05
    rot, tr = parity(src, out, 60, seed=5)
    assert 1e-6 < rot < 0.05 and tr < 0.05
    assert parity(src, src, 20) == (0.0, 0.0)


def test_deterministic(exported, quantized, tmp_path):
    _, src = exported
    out, _ = quantized
    again = tmp_path / "again.onnx"
    quantize_lstm_int8(src, again, parity_frames=5)
    assert again.read_bytes() == out.read_bytes()


def test_bad_inputs_are_one_line_input_errors(exported, quantized, tmp_path):
    _, src = exported
    out, _ = quantized
    with pytest.raises(InputError, match="already quantized"):
        quantize_lstm_int8(out, tmp_path / "twice.onnx")
    with pytest.raises(InputError, match="must not overwrite"):
        quantize_lstm_int8(src, src)
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x08\x07garbage" * 10)
    with pytest.raises(InputError, match="junk.onnx"):
        quantize_lstm_int8(junk, tmp_path / "x.onnx")
    assert not (tmp_path / "x.onnx").exists()


def test_cli_quantize_and_exit_2(exported, tmp_path):
    _, src = exported
    out = tmp_path / "cli_int8.onnx"
    done = subprocess.run([sys.executable, "-m", "poseaug_stream.cli", "transpose", "quantize", str(src), "-o",
                           str(out), "--parity-frames", "20"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "10 LSTMs int8" in done.stdout and out.is_file()
    bad = subprocess.run([sys.executable, "-m", "poseaug_stream.cli", "transpose", "quantize", str(out), "-o",
                          str(tmp_path / "y.onnx")], capture_output=True, text=True)
    assert bad.returncode == 2 and "already quantized" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    np.testing.assert_equal(load_model(out).config.hidden, HIDDEN)
