"""The hostile-file suite: every format we read, hostile but well-formed, through the real CLI.

Each row writes one file and runs the command that reads it in-process (``cli.main``). Every
one must end with exit code 2 and exactly one stderr line, ``poseaug: error: ...``, that names
the file (and the field where there is one): no traceback, no numpy RuntimeWarning, no
blocking on a FIFO, no reading ``/dev/zero`` forever, no hint to load a pickle unsafely.
A new case is one row of ``CASES``.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from poseaug_stream.cli import main
from tests.mocks import hostile_files as h
from tests.mocks.fake_datasets import write_fake_dip, write_fake_smpl

REPO = Path(__file__).resolve().parents[1]
TIMEOUT_S = 60  # a FIFO read blocks forever; the alarm turns that into a failure


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> h.GoodFiles:
    """Valid files of every kind (a tiny TransPose and its ONNX export, a VAE, ...)."""
    import torch

    from poseaug_stream.augment.vae import MotionVAE, VAEConfig, save_vae
    from poseaug_stream.data.bvh import write_bvh
    from poseaug_stream.data.motion import save_motion
    from poseaug_stream.data.imu_sequence import save_imu
    from poseaug_stream.imu.synth import synthesize_imu
    from poseaug_stream.mocap.model import TransPoseConfig, TransPoseNet, save_model
    from poseaug_stream.mocap.onnx_export import export_onnx
    from poseaug_stream.stream.calibration import identity_calibration, save_calibration
    from tests.mocap.helpers import TINY_HIDDEN, swing_motion

    d = tmp_path_factory.mktemp("good")
    motion = swing_motion(seconds=1.0)
    save_motion(d / "motion.npz", motion)
    save_imu(d / "imu.npz", synthesize_imu(motion))
    write_bvh(d / "clip.bvh", motion)
    torch.manual_seed(0)
    net = TransPoseNet(TransPoseConfig(hidden=TINY_HIDDEN)).eval()
    save_model(d / "model.pt", net, extra={"epoch": 1})
    export_onnx(net, d / "model.onnx", parity_frames=4)
    save_vae(d / "vae.pt", MotionVAE(VAEConfig(num_experts=2, gate_hidden=8)), fps=60.0)
    save_calibration(d / "calibration.json", identity_calibration())
    study = d / "study.toml"
    shutil.copy(REPO / "examples" / "experiment_bandai.toml", study)
    return h.GoodFiles(motion=d / "motion.npz", imu=d / "imu.npz", bvh=d / "clip.bvh", weights=d / "model.pt",
                       onnx=d / "model.onnx", vae=d / "vae.pt", smpl=write_fake_smpl(d / "SMPL_NEUTRAL.pkl"),
                       dip=write_fake_dip(d / "s_01" / "01.pkl", num_frames=60), calibration=d / "calibration.json",
                       study=study)


# Commands by what they read; {f} is the hostile file, {out} a fresh output path, {g.X} a good file.
MOTION_INFO = ["motion", "info", "{f}"]
MOTION_IMPORT = ["motion", "import", "{f}", "-o", "{out}.npz"]
PLOT_IMU = ["plot", "imu", "{f}", "-o", "{out}.png"]
STREAM_MODEL = ["stream", "--replay", "{g.imu}", "--model", "{f}", "--seconds", "0.1", "--quiet"]
BENCH_MODEL = ["bench", "onnx", "--model", "{f}", "--frames", "2", "--warmup", "0"]
BENCH_CKPT = ["bench", "onnx", "--model", "{g.onnx}", "--ckpt", "{f}", "--frames", "2", "--warmup", "0"]
EVAL_CKPT = ["transpose", "eval", "--ckpt", "{f}", "--data", "{out}"]
EXPORT_CKPT = ["transpose", "export-onnx", "--ckpt", "{f}", "-o", "{out}.onnx", "--parity-frames", "2"]
EVAL_SMPL = ["transpose", "eval", "--ckpt", "{g.weights}", "--data", "{out}", "--smpl", "{f}"]
AUGMENT_VAE = ["augment", "--vae", "{f}", "--input", "{g.motion}", "-o", "{out}", "--no-physics"]
CALIBRATION = ["stream", "--replay", "{g.imu}", "--model", "none", "--calibration", "{f}", "--seconds", "0.1", "--quiet"]
MAPPING = ["motion", "import", "{g.bvh}", "--mapping", "{f}", "-o", "{out}.npz"]
STUDY = ["experiment", "plan", "{f}", "-o", "{out}"]
PHYSICS_CONFIG = ["physics", "optimize", "{g.motion}", "-o", "{out}.npz", "--config", "{f}"]
DATASET = ["dataset", "info", "{f}"]
REPLAY = ["stream", "--replay", "{f}", "--model", "none", "--seconds", "0.1", "--quiet"]
DECODE = ["protocol", "decode", "{f}"]

TRANSPOSE_WEIGHTS = lambda g: g.weights  # noqa: E731
VAE = lambda g: g.vae  # noqa: E731


@dataclass(frozen=True)
class Case:
    id: str
    name: str  # the file's name (its suffix selects the reader)
    write: Callable[[Path, h.GoodFiles], Path]
    argv: list[str]
    field: str | None = None  # must appear in the message
    says: str | None = None  # and so must this


def _nan_weights(t: dict) -> dict:
    k = sorted(t)[0]
    t[k] = t[k].clone().fill_(float("nan"))
    return t


def _wrong_shape(t: dict) -> dict:
    k = next(k for k in sorted(t) if t[k].ndim == 2)
    t[k] = t[k][:-1].clone()
    return t


ROOT_X = 0  # the first channel of a frame line: the root's Xposition
ROOT_Z_ROT = 3  # the root's Zrotation

CASES = [
    # --- our motion .npz
    Case("motion-truncated", "m.npz", h.truncated(lambda g: g.motion), MOTION_INFO),
    Case("motion-garbage", "m.npz", h.garbage, MOTION_INFO),
    Case("motion-readme", "README.md", h.text("# poseaug\n\nnot motion\n"), MOTION_INFO, says="not one of our"),
    Case("motion-format-object-array", "m.npz", h.npz_edit(lambda g: g.motion, format=h.object_array({"a": 1})),
         MOTION_INFO, field="format"),
    Case("motion-schema-version-text", "m.npz", h.npz_edit(lambda g: g.motion, schema_version=np.array("one")),
         MOTION_INFO, field="schema_version"),
    Case("motion-fps-text", "m.npz", h.npz_edit(lambda g: g.motion, fps=np.array("fast")), MOTION_INFO, field="fps"),
    Case("motion-fps-negative", "m.npz", h.npz_edit(lambda g: g.motion, fps=np.array(-60.0)), MOTION_INFO, field="fps"),
    Case("motion-trans-nan", "m.npz", h.npz_edit(lambda g: g.motion, trans_m=np.full((60, 3), np.nan)),
         MOTION_INFO, field="trans_m"),
    Case("motion-poses-shape", "m.npz", h.npz_edit(lambda g: g.motion, poses=np.zeros((60, 23, 3))),
         MOTION_INFO, field="poses"),
    Case("motion-no-poses", "m.npz", h.npz_edit(lambda g: g.motion, poses=None), MOTION_INFO, field="poses"),
    Case("motion-name-object", "m.npz", h.npz_edit(lambda g: g.motion, name=h.object_array(["x"])),
         MOTION_INFO, field="name"),
    Case("import-npz-format-object", "m.npz", h.npz_edit(lambda g: g.motion, format=h.object_array(1)),
         MOTION_IMPORT, field="format"),
    Case("import-npz-garbage", "m.npz", h.garbage, MOTION_IMPORT),
    Case("import-unknown-suffix", "m.txt", h.text("hello"), MOTION_IMPORT, says="known:"),
    # --- our IMU .npz
    Case("imu-truncated", "i.npz", h.truncated(lambda g: g.imu), PLOT_IMU),
    Case("imu-garbage", "i.npz", h.garbage, PLOT_IMU),
    Case("imu-acc-inf", "i.npz", h.npz_edit(lambda g: g.imu, acc_m_s2=np.full((60, 6, 3), np.inf)),
         PLOT_IMU, field="acc_m_s2"),
    Case("imu-fps-object", "i.npz", h.npz_edit(lambda g: g.imu, fps=h.object_array(60)), PLOT_IMU, field="fps"),
    Case("imu-sites-count", "i.npz", h.npz_edit(lambda g: g.imu, sites=np.array(["a", "b"])), PLOT_IMU, field="sites"),
    # --- BVH
    Case("bvh-deep-10000", "deep.bvh", h.deep_bvh, MOTION_IMPORT, field="line", says="nested"),
    Case("bvh-truncated", "t.bvh", h.truncated(lambda g: g.bvh, 0.3), MOTION_IMPORT, field="line"),
    Case("bvh-garbage", "g.bvh", h.garbage, MOTION_IMPORT),
    Case("bvh-rotation-1e308", "r.bvh", h.bvh_edit(h.set_frame_value(ROOT_Z_ROT, "1e308")), MOTION_IMPORT, field="line"),
    Case("bvh-offset-1e308", "o.bvh", h.bvh_edit(h.set_joint_offset("left_knee", "1e308")), MOTION_IMPORT, field="line"),
    Case("bvh-root-position-1e308", "p.bvh", h.bvh_edit(h.set_frame_value(ROOT_X, "1e308")), MOTION_IMPORT,
         field="line"),
    Case("bvh-frame-time-1e-300", "f.bvh", h.bvh_edit(h.set_frame_time("1e-300")), MOTION_IMPORT, field="line"),
    Case("bvh-frame-time-zero", "z.bvh", h.bvh_edit(h.set_frame_time("0")), MOTION_IMPORT, field="line"),
    Case("bvh-value-nan", "n.bvh", h.bvh_edit(h.set_frame_value(5, "nan", frame=3)), MOTION_IMPORT, field="line"),
    Case("bvh-export", "e.bvh", h.bvh_edit(h.set_joint_offset("left_knee", "1e308")),
         ["motion", "export", "{f}", "-o", "{out}.bvh"], field="line"),
    # --- ONNX streaming model
    Case("onnx-garbage", "m.onnx", h.garbage, STREAM_MODEL),
    Case("onnx-truncated", "m.onnx", h.truncated(lambda g: g.onnx), BENCH_MODEL),
    Case("onnx-no-config", "m.onnx", h.onnx_edit(config=None), STREAM_MODEL, field="poseaug.config"),
    Case("onnx-no-config-bench", "m.onnx", h.onnx_edit(config=None), BENCH_MODEL, field="poseaug.config"),
    Case("onnx-state-not-json", "m.onnx", h.onnx_edit(state="{not json"), STREAM_MODEL, field="poseaug.state"),
    Case("onnx-config-list", "m.onnx", h.onnx_edit(config="[]"), BENCH_MODEL, field="poseaug.config"),
    Case("onnx-config-deep", "m.onnx", h.onnx_edit(config="[" * 100_000), STREAM_MODEL, field="poseaug.config"),
    Case("onnx-hidden-2^20", "m.onnx", h.onnx_config(hidden=[2**20] * 5), BENCH_MODEL, field="poseaug.config",
         says="hidden"),
    Case("onnx-state-huge", "m.onnx", h.onnx_edit(state=json.dumps({"h.pose_s1": [2, 1, 2**40]})), STREAM_MODEL,
         field="poseaug.state"),
    Case("onnx-float16-flag", "m.onnx", h.onnx_edit(float16_weights="maybe"), STREAM_MODEL,
         field="poseaug.float16_weights"),
    Case("onnx-wrong-format", "m.onnx", h.onnx_edit(format="something.else"), STREAM_MODEL, field="poseaug.format"),
    # --- TransPose weights (safetensors)
    Case("weights-extra-not-json", "w.pt", h.safetensors_edit(TRANSPOSE_WEIGHTS, extra="{oops"), EVAL_CKPT,
         field="extra"),
    Case("weights-extra-not-json-export", "w.pt", h.safetensors_edit(TRANSPOSE_WEIGHTS, extra="[1,"), EXPORT_CKPT,
         field="extra"),
    Case("weights-extra-not-json-bench", "w.pt", h.safetensors_edit(TRANSPOSE_WEIGHTS, extra="nope"), BENCH_CKPT,
         field="extra"),
    Case("weights-hidden-2^20", "w.pt", h.weights_config(TRANSPOSE_WEIGHTS, hidden=[2**20] * 5), EVAL_CKPT,
         field="config", says="hidden"),
    Case("weights-layers-huge", "w.pt", h.weights_config(TRANSPOSE_WEIGHTS, num_layers=10**9), EXPORT_CKPT,
         field="config"),
    Case("weights-hidden-text", "w.pt", h.weights_config(TRANSPOSE_WEIGHTS, hidden="big"), EVAL_CKPT, field="config"),
    Case("weights-config-list", "w.pt", h.safetensors_edit(TRANSPOSE_WEIGHTS, config="[]"), EVAL_CKPT, field="config"),
    Case("weights-no-config", "w.pt", h.safetensors_edit(TRANSPOSE_WEIGHTS, config=None), EVAL_CKPT, field="config"),
    Case("weights-wrong-shape", "w.pt", h.safetensors_edit(TRANSPOSE_WEIGHTS, tensors=_wrong_shape), EVAL_CKPT,
         field="tensors"),
    Case("weights-nan", "w.pt", h.safetensors_edit(TRANSPOSE_WEIGHTS, tensors=_nan_weights), EXPORT_CKPT,
         field="tensors"),
    Case("weights-garbage", "w.pt", h.garbage, EVAL_CKPT),
    Case("weights-truncated", "w.pt", h.truncated(TRANSPOSE_WEIGHTS), EXPORT_CKPT),
    # --- VAE checkpoint (safetensors)
    Case("vae-schema-version-one", "v.pt", h.safetensors_edit(VAE, schema_version="one"), AUGMENT_VAE,
         field="schema_version"),
    Case("vae-frame-size-2^20", "v.pt", h.weights_config(VAE, frame_size=2**20), AUGMENT_VAE, field="config"),
    Case("vae-config-unknown-key", "v.pt", h.weights_config(VAE, experts=3), AUGMENT_VAE, field="config"),
    Case("vae-fps-nan", "v.pt", h.safetensors_edit(VAE, fps="nan"), AUGMENT_VAE, field="fps"),
    Case("vae-info-list", "v.pt", h.safetensors_edit(VAE, info="[]"), AUGMENT_VAE, field="info"),
    Case("vae-garbage", "v.pt", h.garbage, AUGMENT_VAE),
    Case("vae-nan-weights", "v.pt", h.safetensors_edit(VAE, tensors=_nan_weights), AUGMENT_VAE, field="tensors"),
    # --- SMPL .pkl
    Case("smpl-chumpy-self-reference", "SMPL_NEUTRAL.pkl", h.smpl_self_referencing_chumpy, EVAL_SMPL,
         field="shapedirs"),
    Case("smpl-forbidden-global", "SMPL_NEUTRAL.pkl", h.forbidden_global_pickle, EVAL_SMPL, says="forbidden global"),
    Case("smpl-garbage", "SMPL_NEUTRAL.pkl", h.garbage, EVAL_SMPL),
    Case("smpl-truncated", "SMPL_NEUTRAL.pkl", h.truncated(lambda g: g.smpl), EVAL_SMPL),
    Case("smpl-nested-deep", "SMPL_NEUTRAL.pkl", h.nested_list_pickle("v_template", 100_000), EVAL_SMPL),
    # --- DIP-IMU .pkl
    Case("dip-garbage", "01.pkl", h.garbage, MOTION_IMPORT),
    Case("dip-not-a-dict", "01.pkl", h.pickle_of([1, 2, 3]), MOTION_IMPORT),
    Case("dip-gt-shape", "01.pkl", h.pickle_of({"gt": np.zeros((10, 71))}), MOTION_IMPORT, field="gt"),
    Case("dip-truncated", "01.pkl", h.truncated(lambda g: g.dip), MOTION_IMPORT),
    # --- calibration JSON
    Case("calibration-truncated", "c.json", h.truncated(lambda g: g.calibration), CALIBRATION),
    Case("calibration-garbage", "c.json", h.garbage, CALIBRATION),
    Case("calibration-list", "c.json", h.text("[]"), CALIBRATION),
    Case("calibration-deep", "c.json", h.text("[" * 100_000), CALIBRATION),
    Case("calibration-version-text", "c.json", h.json_edit(lambda g: g.calibration, version="one"), CALIBRATION,
         field="version"),
    Case("calibration-r-sb-shape", "c.json", h.json_edit(lambda g: g.calibration, r_sb=[[1, 0, 0]]), CALIBRATION,
         field="r_sb"),
    # --- BVH mapping config JSON
    Case("mapping-garbage", "map.json", h.garbage, MAPPING),
    Case("mapping-list", "map.json", h.text("[1, 2]"), MAPPING),
    Case("mapping-deep", "map.json", h.text("[" * 100_000), MAPPING),
    Case("mapping-toml-garbage", "map.toml", h.text("joints = [[[\n"), MAPPING),
    # --- study config TOML
    Case("study-truncated", "s.toml", h.truncated(lambda g: g.study, 0.37), STUDY),
    Case("study-garbage", "s.toml", h.garbage, STUDY),
    Case("study-deep", "s.toml", h.text("a = " + "[" * 100_000), STUDY),
    # --- physics config TOML
    Case("physics-config-garbage", "p.toml", h.garbage, PHYSICS_CONFIG),
    Case("physics-config-deep", "p.toml", h.text("a = " + "[" * 100_000), PHYSICS_CONFIG),
    Case("physics-config-not-a-table", "p.toml", h.text("physics = 3\n"), PHYSICS_CONFIG, field="physics"),
    Case("physics-config-unknown", "p.toml", h.text("[physics]\nbody_mass = 'heavy'\n"), PHYSICS_CONFIG),
    # --- dataset index JSON
    Case("dataset-index-list", "index.json", h.text("[]"), DATASET, field="format"),
    Case("dataset-index-garbage", "index.json", h.garbage, DATASET),
    Case("dataset-index-schema-text", "index.json",
         h.text('{"format": "poseaug_stream.dataset", "schema_version": "one", "entries": []}'), DATASET,
         field="schema_version"),
    Case("dataset-index-entries-text", "index.json",
         h.text('{"format": "poseaug_stream.dataset", "schema_version": 1, "entries": "abc"}'), DATASET, field="entries"),
]

# Paths that are not regular files, through one command of each kind.
PATH_KINDS = [
    ("directory", "is a directory"),
    ("fifo", "is not a regular file (FIFO)"),
    ("device", "is a device"),
    ("missing", "no such"),
]
PATH_COMMANDS = {
    "motion-info": MOTION_INFO, "motion-import-bvh": MOTION_IMPORT, "motion-import-pkl": MOTION_IMPORT,
    "plot-imu": PLOT_IMU, "stream-model": STREAM_MODEL, "bench-model": BENCH_MODEL, "eval-ckpt": EVAL_CKPT,
    "eval-smpl": EVAL_SMPL, "augment-vae": AUGMENT_VAE, "calibration": CALIBRATION, "mapping": MAPPING,
    "study": STUDY, "stream-replay-raw": REPLAY, "stream-replay-npz": REPLAY, "stream-replay-pimu": REPLAY,
    "protocol-decode": DECODE, "physics-config": PHYSICS_CONFIG, "dataset-index": DATASET,
}
_SUFFIX = {"motion-import-bvh": ".bvh", "motion-import-pkl": ".pkl", "stream-model": ".onnx", "bench-model": ".onnx",
           "calibration": ".json", "mapping": ".json", "study": ".toml", "stream-replay-raw": ".raw",
           "stream-replay-pimu": ".pimu", "protocol-decode": ".raw", "physics-config": ".toml", "dataset-index": ".json"}


def _argv(template: list[str], f: Path, out: Path, good: h.GoodFiles) -> list[str]:
    return [a.format(f=f, out=out, g=good) for a in template]


def _timeout(signum, frame):
    raise TimeoutError(f"the command did not return within {TIMEOUT_S} s (blocked on its input?)")


def run_hostile(capsys, argv: list[str]) -> tuple[int, str, str, list]:
    """Run the CLI in-process under an alarm, recording warnings."""
    old = signal.signal(signal.SIGALRM, _timeout)
    signal.alarm(TIMEOUT_S)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with np.errstate(all="warn"):
                code = main(argv)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    out, err = capsys.readouterr()
    return code, out, err, caught


def assert_one_line_error(code: int, err: str, caught: list, path: Path, field: str | None, says: str | None) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, err
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("poseaug: error: "), line
    assert str(path) in line, line
    if field is not None:
        assert field in line, line
    if says is not None:
        assert says in line, line
    assert "Traceback" not in err and "allow_pickle" not in line, line
    numpy_warnings = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    assert not numpy_warnings, [str(w.message) for w in numpy_warnings]
    return line


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile_file(case: Case, good, tmp_path, capsys):
    path = case.write(tmp_path / case.name, good)
    code, _, err, caught = run_hostile(capsys, _argv(case.argv, path, tmp_path / "out", good))
    assert_one_line_error(code, err, caught, path, case.field, case.says)


@pytest.mark.parametrize("command", sorted(PATH_COMMANDS))
@pytest.mark.parametrize("kind,says", PATH_KINDS, ids=[k for k, _ in PATH_KINDS])
def test_input_path_that_is_not_a_regular_file(kind, says, command, good, tmp_path, capsys):
    suffix = _SUFFIX.get(command, ".npz" if command != "eval-ckpt" and command != "augment-vae" else ".pt")
    if command == "eval-smpl":
        suffix = ".pkl"
    if kind == "device":
        path = Path("/dev/zero")
    else:
        path = tmp_path / f"input{suffix}"
        if kind == "directory":
            path.mkdir()
        elif kind == "fifo":
            os.mkfifo(path)
    code, _, err, caught = run_hostile(capsys, _argv(PATH_COMMANDS[command], path, tmp_path / "out", good))
    assert_one_line_error(code, err, caught, path, None, says)


def test_good_files_pass_the_same_commands(good, tmp_path, capsys):
    """The suite's commands do work on the good files (so a rejection is the file's doing)."""
    for template in (MOTION_INFO, PLOT_IMU):
        src = good.motion if template is MOTION_INFO else good.imu
        code, _, err, _ = run_hostile(capsys, _argv(template, src, tmp_path / "out", good))
        assert code == 0, err
    code, _, err, _ = run_hostile(capsys, _argv(MOTION_IMPORT, good.bvh, tmp_path / "bvh", good))
    assert code == 0, err
    code, _, err, _ = run_hostile(capsys, _argv(MOTION_IMPORT, good.dip, tmp_path / "dip", good))
    assert code == 0, err
    code, _, err, _ = run_hostile(capsys, _argv(BENCH_CKPT, good.weights, tmp_path / "bench", good))
    assert code == 0, err


# one per kind of reader (each process pays the torch import, ~5 s)
REAL_PROCESS = ["onnx-no-config", "bvh-deep-10000", "smpl-chumpy-self-reference", "motion-readme"]


@pytest.mark.parametrize("case_id", REAL_PROCESS)
def test_real_process_prints_one_line(case_id, good, tmp_path):
    """The same through a real ``poseaug`` process: logging and warnings go to the real stderr
    there (in-process, pytest captures them), and it still prints one line."""
    import subprocess
    import sys

    case = next(c for c in CASES if c.id == case_id)
    path = case.write(tmp_path / case.name, good)
    proc = subprocess.run([sys.executable, "-m", "poseaug_stream.cli", *_argv(case.argv, path, tmp_path / "out", good)],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path, stdin=subprocess.DEVNULL)
    assert_one_line_error(proc.returncode, proc.stderr, [], path, case.field, case.says)


def test_real_process_does_not_block_on_a_fifo(tmp_path):
    import subprocess
    import sys

    fifo = tmp_path / "m.bvh"
    os.mkfifo(fifo)
    proc = subprocess.run([sys.executable, "-m", "poseaug_stream.cli", "motion", "import", str(fifo), "-o",
                           str(tmp_path / "o.npz")], capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert_one_line_error(proc.returncode, proc.stderr, [], fifo, None, "is not a regular file (FIFO)")
