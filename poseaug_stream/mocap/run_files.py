"""The files of a TransPose run directory: the resumable training state, the logs, the learning curve.

``train_state.safetensors``: tensors ``model.<name>`` and ``optim.<param index>.<key>`` (Adam);
header metadata (JSON strings) holds the train config, the epoch, the log rows, the best epoch
so far, the Adam param groups and a description of the data. Nothing is pickled.
``log.json`` / ``log.csv``: one row per epoch. ``learning_curve.png``: stage losses and
validation errors per epoch.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from poseaug_stream.mocap.model import STAGES, TransPoseNet
from poseaug_stream.utils.atomic import atomic_path
from poseaug_stream.utils.run_logs import write_epoch_logs
from poseaug_stream.utils.state_files import optimizer_state, read_state_file

STATE_FILE = "train_state.safetensors"
STATE_FORMAT = "poseaug_stream.transpose_train_state"




def save_train_state(path: Path, net: TransPoseNet, optimizer: torch.optim.Optimizer, config,
                epoch: int, history: list[dict], best: dict, data_info: dict) -> None:
    from safetensors.torch import save_file

    tensors = {f"model.{k}": v.detach().cpu().contiguous().clone() for k, v in net.state_dict().items()}
    sd = optimizer.state_dict()
    for idx, st in sd["state"].items():
        for key, val in st.items():
            tensors[f"optim.{idx}.{key}"] = torch.as_tensor(val).detach().cpu().contiguous().clone()
    meta = {"format": STATE_FORMAT, "config": json.dumps(config.as_json(), sort_keys=True), "epoch": str(epoch),
            "history": json.dumps(history), "best": json.dumps(best), "param_groups": json.dumps(sd["param_groups"]),
            "data": json.dumps(data_info, sort_keys=True)}
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=meta)


def load_train_state(path: str | Path) -> dict[str, Any]:
    """Read ``train_state.safetensors`` -> dict(config, epoch, history, best, data, model, optimizer);
    a missing or mistyped field raises InputError naming the file and the field."""
    meta, tensors = read_state_file(path, STATE_FORMAT)
    from poseaug_stream.mocap.train import TrainConfig

    return {"config": meta.parsed("config", TrainConfig.from_json), "epoch": meta.integer("epoch", lo=0),
            "history": meta.json("history", kind=list), "best": meta.json("best", kind=dict),
            "data": meta.json("data", kind=dict),
            "model": {k[len("model."):]: v for k, v in tensors.items() if k.startswith("model.")},
            "optimizer": {"state": optimizer_state(path, tensors), "param_groups": meta.json("param_groups", kind=list)}}


LOG_COLUMNS = ("epoch", "train_loss", "val_loss", "val_sip_deg", "val_ang_deg", "val_pos_cm", "val_jitter",
               "epoch_time_s", "cpu_time_s", "train_windows")


def write_logs(run_dir: Path, history: list[dict]) -> None:
    write_epoch_logs(run_dir, history, LOG_COLUMNS)
    plot_learning_curve(history, run_dir / "learning_curve.png")


def plot_learning_curve(history: list[dict], path: Path) -> None:
    """Left: each stage's train (solid) and val (dashed, teacher forced) loss, log scale; right:
    the pipeline's val errors (angular, SIP, positional)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from matplotlib.ticker import MaxNLocator

    ep = [h["epoch"] for h in history]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 3.8), dpi=100)
    for k, spec in enumerate(STAGES):  # markers: a run of one epoch still shows its points
        color = f"C{k}"
        ax.plot(ep, [h.get(f"train_{spec.name}") for h in history], "-", marker="o", ms=3, color=color,
                label=spec.name)
        if any(h.get(f"val_{spec.name}") is not None for h in history):
            ax.plot(ep, [h.get(f"val_{spec.name}") for h in history], "--", marker="x", ms=4, color=color)
    for a in (ax, ax2):  # whole epochs (one epoch: a tick at 1, not 0.96..1.04)
        a.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
        if ep:
            a.set_xlim(min(ep) - 0.5, max(ep) + 0.5)
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss (solid/o train, dashed/x val)")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("stage losses")
    for key, label, style in (("val_ang_deg", "angular (deg)", "o-"), ("val_sip_deg", "SIP (deg)", "s-"),
                              ("val_pos_cm", "positional (cm)", "^-")):
        if any(h.get(key) is not None for h in history):
            ax2.plot(ep, [h.get(key) for h in history], style, ms=3, label=label)
    ax2.set_xlabel("epoch")
    ax2.set_ylabel("val error of the whole pipeline")
    ax2.legend(fontsize=7, loc="upper right")
    ax2.set_title("validation")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
