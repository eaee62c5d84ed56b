"""Writers of hostile but well-formed input files, for the hostile-file suite.

Each ``write_*`` takes the output path (and the good files to start from, a :class:`GoodFiles`)
and writes one file that a careless reader would crash on, block on or accept: right format
tags with missing, mistyped or absurd fields, truncations, garbage, self-references, nesting a
recursive parser dies on, numbers that overflow.
"""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from tests.mocks.fake_datasets import fake_chumpy_module, fake_smpl_arrays


@dataclass(frozen=True)
class GoodFiles:
    """Valid files of every kind the hostile variants start from."""

    motion: Path    # our motion .npz
    imu: Path       # our IMU .npz (six sensors, global frame)
    bvh: Path       # SMPL-skeleton BVH (built-in "smpl" mapping)
    weights: Path   # tiny online TransPose (safetensors)
    onnx: Path      # its ONNX export
    vae: Path       # a VAE checkpoint (safetensors)
    smpl: Path      # fake SMPL .pkl
    dip: Path       # fake DIP-IMU .pkl
    calibration: Path  # calibration JSON
    study: Path     # study config TOML


def garbage(path: Path, good: GoodFiles | None = None, n: int = 4096, seed: int = 7) -> Path:
    path.write_bytes(np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8).tobytes())
    return path


def truncated(source: Callable[[GoodFiles], Path], fraction: float = 0.5) -> Callable[[Path, GoodFiles], Path]:
    """A writer that copies the first ``fraction`` of a good file."""
    def write(path: Path, good: GoodFiles) -> Path:
        data = source(good).read_bytes()
        path.write_bytes(data[: int(len(data) * fraction)])
        return path
    return write


def text(content: str) -> Callable[[Path, GoodFiles], Path]:
    def write(path: Path, good: GoodFiles) -> Path:
        path.write_text(content)
        return path
    return write


# -------------------------------------------------------------------------------------- .npz


def npz_edit(source: Callable[[GoodFiles], Path], **changes: Any) -> Callable[[Path, GoodFiles], Path]:
    """A copy of a good ``.npz`` with fields replaced (``None`` drops one); object arrays allowed."""
    def write(path: Path, good: GoodFiles) -> Path:
        with np.load(source(good), allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        for k, v in changes.items():
            if v is None:
                arrays.pop(k, None)
            else:
                arrays[k] = v
        with open(path, "wb") as fh:  # np.savez would append .npz to a path without it
            np.savez(fh, **arrays)
        return path
    return write


def object_array(value: Any) -> np.ndarray:
    out = np.empty((), dtype=object)
    out[()] = value
    return out


def json_edit(source: Callable[[GoodFiles], Path], **changes: Any) -> Callable[[Path, GoodFiles], Path]:
    """A copy of a good JSON file with top-level fields replaced."""
    def write(path: Path, good: GoodFiles) -> Path:
        doc = json.loads(source(good).read_text())
        doc.update(changes)
        path.write_text(json.dumps(doc))
        return path
    return write


# -------------------------------------------------------------------------------------- .bvh


def deep_bvh(path: Path, good: GoodFiles | None = None, depth: int = 10_000) -> Path:
    """A chain of ``depth`` nested joints (a recursive parser overflows the stack)."""
    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0",
             "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for i in range(depth):
        lines += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * (depth + 1)
    lines += ["MOTION", "Frames: 1", "Frame Time: 0.0333333", " ".join(["0"] * (6 + 3 * depth))]
    path.write_text("\n".join(lines) + "\n")
    return path


def bvh_edit(edit: Callable[[list[str]], None]) -> Callable[[Path, GoodFiles], Path]:
    """A copy of the good BVH with its lines changed by ``edit(lines)`` in place."""
    def write(path: Path, good: GoodFiles) -> Path:
        lines = good.bvh.read_text().splitlines()
        edit(lines)
        path.write_text("\n".join(lines) + "\n")
        return path
    return write


def _first_frame(lines: list[str]) -> int:
    return next(i for i, ln in enumerate(lines) if ln.startswith("Frame Time:")) + 1


def set_frame_value(column: int, value: str, frame: int = 0) -> Callable[[list[str]], None]:
    def edit(lines: list[str]) -> None:
        i = _first_frame(lines) + frame
        tok = lines[i].split()
        tok[column] = value
        lines[i] = " ".join(tok)
    return edit


def set_joint_offset(joint: str, value: str) -> Callable[[list[str]], None]:
    def edit(lines: list[str]) -> None:
        i = next(k for k, ln in enumerate(lines) if ln.strip() == f"JOINT {joint}")
        lines[i + 2] = f"OFFSET {value} 0 0"
    return edit


def set_frame_time(value: str) -> Callable[[list[str]], None]:
    def edit(lines: list[str]) -> None:
        lines[_first_frame(lines) - 1] = f"Frame Time: {value}"
    return edit


# ----------------------------------------------------------------------- safetensors and ONNX


def safetensors_edit(source: Callable[[GoodFiles], Path], tensors: Callable[[dict], dict] | None = None,
                     **meta: str | None) -> Callable[[Path, GoodFiles], Path]:
    """A copy of a good safetensors file with metadata entries replaced (``None`` drops one)."""
    def write(path: Path, good: GoodFiles) -> Path:
        from safetensors import safe_open
        from safetensors.torch import save_file

        with safe_open(str(source(good)), framework="pt") as fh:
            m = dict(fh.metadata() or {})
            t = {k: fh.get_tensor(k) for k in fh.keys()}
        for k, v in meta.items():
            if v is None:
                m.pop(k, None)
            else:
                m[k] = v
        save_file(tensors(t) if tensors else t, str(path), metadata=m)
        return path
    return write


def onnx_edit(**meta: str | None) -> Callable[[Path, GoodFiles], Path]:
    """A copy of the good ONNX model with ``poseaug.*`` metadata replaced (``None`` drops one);
    keys are given without the ``poseaug.`` prefix."""
    def write(path: Path, good: GoodFiles) -> Path:
        import onnx

        model = onnx.load(str(good.onnx))
        props = {p.key: p.value for p in model.metadata_props}
        for k, v in meta.items():
            if v is None:
                props.pop(f"poseaug.{k}", None)
            else:
                props[f"poseaug.{k}"] = v
        del model.metadata_props[:]
        for k, v in props.items():
            model.metadata_props.add(key=k, value=v)
        path.write_bytes(model.SerializeToString())
        return path
    return write


def onnx_config(**changes: Any) -> Callable[[Path, GoodFiles], Path]:
    """The good ONNX model whose ``poseaug.config`` JSON has fields changed."""
    def write(path: Path, good: GoodFiles) -> Path:
        import onnx

        props = {p.key: p.value for p in onnx.load(str(good.onnx)).metadata_props}
        config = json.loads(props["poseaug.config"])
        config.update(changes)
        return onnx_edit(config=json.dumps(config))(path, good)
    return write


def weights_config(source: Callable[[GoodFiles], Path], key: str = "config", **changes: Any) -> Callable[[Path, GoodFiles], Path]:
    """A copy of a good safetensors file whose JSON ``key`` has fields changed."""
    def write(path: Path, good: GoodFiles) -> Path:
        from safetensors import safe_open

        with safe_open(str(source(good)), framework="pt") as fh:
            config = json.loads(fh.metadata()[key])
        config.update(changes)
        return safetensors_edit(source, **{key: json.dumps(config)})(path, good)
    return write


# ---------------------------------------------------------------------------------- pickles


def smpl_self_referencing_chumpy(path: Path, good: GoodFiles | None = None) -> Path:
    """A SMPL ``.pkl`` whose ``shapedirs`` chumpy object holds itself as its value."""
    arrays = fake_smpl_arrays()
    with fake_chumpy_module() as Ch:
        ch = Ch(arrays["shapedirs"])
        ch.x = ch
        arrays["shapedirs"] = ch
        path.write_bytes(pickle.dumps(arrays, protocol=2))
    return path


def pickle_of(obj: Any) -> Callable[[Path, GoodFiles], Path]:
    def write(path: Path, good: GoodFiles) -> Path:
        path.write_bytes(pickle.dumps(obj, protocol=2))
        return path
    return write


def nested_list(depth: int) -> list:
    out: list = []
    for _ in range(depth):
        out = [out]
    return out


def nested_list_pickle(key: str, depth: int) -> Callable[[Path, GoodFiles], Path]:
    """A protocol-2 pickle of ``{key: [[[...]]]}`` nested ``depth`` deep, written opcode by
    opcode (``pickle.dumps`` itself recurses and cannot write it): EMPTY_LIST ``depth`` times,
    then APPEND ``depth - 1`` times folds them into one another."""
    def write(path: Path, good: GoodFiles | None = None) -> Path:
        k = key.encode()
        path.write_bytes(b"\x80\x02}X" + len(k).to_bytes(4, "little") + k + b"]" * depth + b"a" * (depth - 1) + b"s.")
        return path
    return write


class _Exec:
    """Pickles as a call of ``os.system`` (a reader that runs it has lost)."""

    def __reduce__(self):
        import os

        return (os.system, ("echo pwned",))


def forbidden_global_pickle(path: Path, good: GoodFiles | None = None) -> Path:
    path.write_bytes(pickle.dumps({"v_template": _Exec()}, protocol=2))
    return path
