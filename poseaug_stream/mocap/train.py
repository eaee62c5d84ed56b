"""Training of TransPose on synthetic IMU from any dataset directory; resumable, data-parallel.

As in the literature (TransPose, following DIP): every stage is trained on its own with the
ground truth as its input (teacher forcing) plus Gaussian noise (sigma 0.04 m) on the joint
positions fed to the later stages, Adam at 1e-3, with the gradient norm clipped per stage. Pose
stages minimise the mean squared error of positions / 6D rotations, Trans-B1 the binary cross
entropy of the contact labels, Trans-B2 TransPose's cumulative velocity loss (squared error of
the velocity summed over consecutive runs of 1, 3, 9 and 27 frames). Training all five stages
in one loop with one Adam is the same as training them one after the other: their parameters
and losses are disjoint (Adam is per parameter; clipping is per stage).

Sequences are cut into windows of ``window`` frames (a new phase each epoch); the IMU input gets
the optional sensor noise model (a new draw per epoch and file) and the optional IMU-space
"Jitter" baseline (Gaussian noise of ``jitter`` sigma added to the 72 network inputs).

Randomness: every draw of epoch ``e``, step ``s`` comes from generators seeded by
``(seed, e, s)``, drawn for the whole global batch; so a resumed run repeats an uninterrupted one
and N data-parallel processes (each taking a contiguous slice of every global batch, gradients
averaged by ``DistributedDataParallel``, losses normalised by the global count of frames) follow
the loss curve of one process. Launch with ``torchrun --nproc-per-node N -m poseaug_stream.cli
transpose train ...`` (gloo on CPU, NCCL with ``--device cuda``).

Run directory (written atomically, by rank 0, at the end of every epoch):

* ``model.pt`` - the best epoch so far by validation angular error (last epoch without a val
  split): safetensors weights + JSON config (:func:`~poseaug_stream.mocap.model.load_model`);
* ``train_state.safetensors`` - model, Adam state, epoch, log and config for ``--resume``;
* ``config.json``, ``log.json``, ``log.csv``, ``learning_curve.png``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from poseaug_stream.errors import InputError
from poseaug_stream.imu.noise import NOISE_PRESETS, noise_preset
from poseaug_stream.mocap.dataset import SequenceFeatures, collate, cut_windows, load_features, network_input
from poseaug_stream.mocap.model import STAGES, TransPoseConfig, TransPoseNet, save_model
from poseaug_stream.mocap.run_files import STATE_FILE, load_train_state, save_train_state, write_logs
from poseaug_stream.utils import signals
from poseaug_stream.utils.atomic import atomic_write_json
from poseaug_stream.utils.signals import StopRequested

log = logging.getLogger(__name__)

MODEL_FILE = "model.pt"
VELOCITY_SPANS = (1, 3, 9, 27)  # TransPose's cumulative velocity loss
TARGET_OF = {"pose_s1": "leaf", "pose_s2": "full", "pose_s3": "rot6d", "tran_b1": "contact", "tran_b2": "velocity"}


@dataclass(frozen=True)
class TrainConfig:
    """Training settings (the CLI is a thin layer over these).

    Attributes:
        variant: "online" or "offline" (see :class:`~poseaug_stream.mocap.model.TransPoseConfig`).
        epochs: passes over the training windows.
        batch_size: windows per update, summed over all processes (CPU-sized; TransPose does not say).
        window: frames per window (200 = 3.3 s: longer than any stride or squat, short enough to batch).
        lr: Adam learning rate (TransPose and DIP: 1e-3).
        grad_clip: maximum gradient norm per stage (keeps the LSTMs' early updates bounded).
        joint_noise_m: sigma of the Gaussian noise on the joint positions fed to later stages (TransPose: 0.04 m).
        imu_noise: sensor noise preset for the synthetic IMU ("none" or "realistic").
        jitter: sigma of the IMU-space Jitter baseline on the 72 network inputs (0: off).
        hidden, dropout: architecture (see TransPoseConfig).
        seed: seed of every random draw.
        max_minutes: stop after the epoch that reaches this wall time (None: no limit).
        max_cpu_minutes: stop after the epoch that reaches this CPU time of the process, all its
            threads (None: no limit); on a shared machine this is the budget that means something.
        threads: torch CPU threads per process.
        device: "cpu" or "cuda".
    """

    variant: str = "online"
    epochs: int = 30
    batch_size: int = 32
    window: int = 200
    lr: float = 1e-3
    grad_clip: float = 1.0
    joint_noise_m: float = 0.04
    imu_noise: str = "none"
    jitter: float = 0.0
    hidden: tuple[int, int, int, int, int] = (256, 64, 128, 64, 256)
    dropout: float = 0.2
    seed: int = 0
    max_minutes: float | None = None
    max_cpu_minutes: float | None = None
    threads: int = 2
    device: str = "cpu"

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size", "window", "threads"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.window < max(VELOCITY_SPANS):
            raise ValueError(f"window must be at least {max(VELOCITY_SPANS)} frames, got {self.window}")
        for name in ("lr", "grad_clip"):
            if not (getattr(self, name) > 0 and math.isfinite(getattr(self, name))):
                raise ValueError(f"{name} must be a positive number, got {getattr(self, name)!r}")
        for name in ("joint_noise_m", "jitter"):
            if not (getattr(self, name) >= 0 and math.isfinite(getattr(self, name))):
                raise ValueError(f"{name} must be a number >= 0, got {getattr(self, name)!r}")
        if self.imu_noise not in NOISE_PRESETS:
            raise ValueError(f"imu_noise must be one of {NOISE_PRESETS}, got {self.imu_noise!r}")
        for name in ("max_minutes", "max_cpu_minutes"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise ValueError(f"{name} must be positive, got {v!r}")
        if self.device not in ("cpu", "cuda"):
            raise ValueError(f"device must be 'cpu' or 'cuda', got {self.device!r}")
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        self.model_config()  # validates variant, hidden, dropout

    def model_config(self) -> TransPoseConfig:
        return TransPoseConfig(variant=self.variant, hidden=self.hidden, dropout=self.dropout)

    def as_json(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "TrainConfig":
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k in cls.__dataclass_fields__})


# ---------------------------------------------------------------------------------------------
# Losses: each returns a list of (sum, count) terms; the stage loss is sum(sum_i / count_i), with
# the counts summed over processes so every process normalises by the global batch.


def _mse_terms(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
    err = (pred - target).pow(2).mean(dim=-1)
    return [((err * mask).sum(), mask.sum())]


def _bce_terms(logit: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
    err = F.binary_cross_entropy_with_logits(logit, target, reduction="none").mean(dim=-1)
    return [((err * mask).sum(), mask.sum())]


def _velocity_terms(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Squared error of the velocity summed over consecutive runs of n frames, n in VELOCITY_SPANS."""
    terms = []
    for n in VELOCITY_SPANS:
        t = (pred.shape[1] // n) * n
        if t == 0:
            continue
        d = ((pred - target) * mask.unsqueeze(-1))[:, :t].unflatten(1, (t // n, n)).sum(dim=2)
        m = mask[:, :t].unflatten(1, (t // n, n)).amin(dim=2)  # whole runs of real frames only
        terms.append(((d.pow(2).sum(dim=-1) * m).sum(), m.sum()))
    return terms


LOSS_OF = {"pose_s1": _mse_terms, "pose_s2": _mse_terms, "pose_s3": _mse_terms,
           "tran_b1": _bce_terms, "tran_b2": _velocity_terms}


class TeacherForcedLosses(nn.Module):
    """Forward of all five stages on ground-truth inputs -> the (sum, count) terms per stage.

    A module of its own so that ``DistributedDataParallel`` can wrap it.
    """

    def __init__(self, net: TransPoseNet):
        super().__init__()
        self.net = net

    def forward(self, batch: dict[str, torch.Tensor], rnd: dict[str, torch.Tensor]) -> dict[str, list]:
        imu = batch["imu"] + rnd["jitter"] if "jitter" in rnd else batch["imu"]
        out = {}
        for spec in STAGES:
            x = imu if spec.reads is None else torch.cat([batch[spec.reads] + rnd.get(spec.reads, 0.0), imu], dim=-1)
            pred, _ = self.net.stage(spec.name)(x, drop_mask=rnd.get(f"drop_{spec.name}"))
            out[spec.name] = LOSS_OF[spec.name](pred, batch[TARGET_OF[spec.name]], batch["mask"])
        return out


def draw_randoms(gen: torch.Generator, batch: int, frames: int, config: TrainConfig) -> dict[str, torch.Tensor]:
    """Dropout masks, joint-position noise and Jitter noise for a global batch of ``batch`` windows."""
    rnd: dict[str, torch.Tensor] = {}
    if config.dropout > 0:
        keep = 1.0 - config.dropout
        for spec in STAGES:
            rnd[f"drop_{spec.name}"] = torch.bernoulli(torch.full((batch, frames, spec.in_features), keep), generator=gen) / keep
    if config.joint_noise_m > 0:
        for key, n in (("leaf", 15), ("full", 69)):
            rnd[key] = torch.randn((batch, frames, n), generator=gen) * config.joint_noise_m
    if config.jitter > 0:
        rnd["jitter"] = torch.randn((batch, frames, 72), generator=gen) * config.jitter
    return rnd


# ---------------------------------------------------------------------------------------------
# Distributed helpers


@dataclass(frozen=True)
class DistInfo:
    rank: int = 0
    world: int = 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def init_distributed(device: str) -> DistInfo:
    """Join the process group torchrun describes (``WORLD_SIZE`` > 1), or run alone."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistInfo()
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group(backend="nccl" if device == "cuda" else "gloo")
    if device == "cuda":
        torch.cuda.set_device(int(os.environ.get("LOCAL_RANK", "0")))
    return DistInfo(dist.get_rank(), dist.get_world_size())


def _all_reduce(t: torch.Tensor, dist_info: DistInfo) -> torch.Tensor:
    if dist_info.world > 1:
        import torch.distributed as dist

        dist.all_reduce(t)
    return t


def _barrier(dist_info: DistInfo) -> None:
    if dist_info.world > 1:
        import torch.distributed as dist

        dist.barrier()


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0])


# ---------------------------------------------------------------------------------------------
# Data


def load_split(files: list[Path], cache_dir: Path | None, keep_pose: bool, progress: bool, desc: str) -> list[SequenceFeatures]:
    from tqdm import tqdm

    from poseaug_stream.errors import PoseaugError

    out = []
    for path in tqdm(files, desc=desc, unit="file", disable=not progress, leave=False):
        try:
            out.append(load_features(path, cache_dir, keep_pose=keep_pose))
        except PoseaugError as exc:
            log.warning("skipping %s: %s", path, exc)
    return out


class EpochInputs:
    """Network inputs of one epoch, made on first use per sequence (noise seeded by epoch and index)."""

    def __init__(self, feats: list[SequenceFeatures], config: TrainConfig, epoch: int, salt: int = 0):
        self.feats, self.epoch, self.salt = feats, epoch, salt
        self.noise = noise_preset(config.imu_noise)
        self.seed = config.seed
        self._cache: dict[int, np.ndarray] = {}

    def __getitem__(self, i: int) -> np.ndarray:
        if i not in self._cache:
            self._cache[i] = network_input(self.feats[i], self.noise, seed=_seed(self.seed, self.salt, self.epoch, i) % (2**31))
        return self._cache[i]


def make_batch(windows, feats: list[SequenceFeatures], inputs: EpochInputs, frames: int, device: str) -> dict[str, torch.Tensor]:
    arrays: dict[str, Any] = {"imu": inputs}
    for key in ("leaf", "full", "rot6d", "contact", "velocity"):
        arrays[key] = [getattr(f, key) for f in feats]
    out = collate(windows, arrays, frames)
    return {k: torch.from_numpy(v).to(device) for k, v in out.items()}


# ---------------------------------------------------------------------------------------------
# Epochs


def train_epoch(losses_module: nn.Module, net: TransPoseNet, optimizer: torch.optim.Optimizer,
                feats: list[SequenceFeatures], config: TrainConfig, epoch: int, dist_info: DistInfo,
                progress: bool) -> dict[str, float]:
    """One pass over the training windows; returns the mean global loss per stage and in total."""
    from tqdm import tqdm

    rng = np.random.default_rng(_seed(config.seed, epoch, 0))
    windows = cut_windows([f.num_frames for f in feats], config.window, rng)
    order = rng.permutation(len(windows))
    inputs = EpochInputs(feats, config, epoch)
    frames = config.window
    n_steps = math.ceil(len(windows) / config.batch_size)
    sums = {spec.name: 0.0 for spec in STAGES}
    net.train()
    bar = tqdm(total=n_steps, desc=f"epoch {epoch}", unit="batch", disable=not (progress and dist_info.is_main), leave=False)
    for step in range(n_steps):
        idx = order[step * config.batch_size:(step + 1) * config.batch_size]
        glob = [windows[i] for i in idx]
        gen = torch.Generator().manual_seed(_seed(config.seed, epoch, step + 1))
        rnd = draw_randoms(gen, len(glob), frames, config)
        # pad the global batch to a multiple of the process count with empty (all-masked) windows
        per = math.ceil(len(glob) / dist_info.world)
        lo, hi = dist_info.rank * per, min((dist_info.rank + 1) * per, len(glob))
        mine = glob[lo:hi]
        batch = make_batch(mine, feats, inputs, frames, config.device) if mine else None
        if batch is None or len(mine) < per:
            batch = _pad_batch(batch, per - len(mine), frames, config.device)
        r = {k: _pad(v[lo:hi], per, config.device) for k, v in rnd.items()}
        terms = losses_module(batch, r)
        counts = torch.stack([c for name in sums for _, c in terms[name]]).detach()
        counts = _all_reduce(counts.clone(), dist_info).clamp_min(1.0)
        k = 0
        stage_loss = {}
        for name in sums:
            total = 0.0
            for s, _ in terms[name]:
                total = total + s / counts[k]
                k += 1
            stage_loss[name] = total
        loss = sum(stage_loss.values()) * dist_info.world
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        for spec in STAGES:
            torch.nn.utils.clip_grad_norm_(net.stage(spec.name).parameters(), config.grad_clip)
        optimizer.step()
        values = _all_reduce(torch.stack([stage_loss[n].detach() for n in sums]), dist_info)
        for n, v in zip(sums, values.tolist()):
            sums[n] += v
        bar.update()
        bar.set_postfix(loss=f"{float(values.sum()):.4f}")
    bar.close()
    out = {f"train_{n}": v / max(n_steps, 1) for n, v in sums.items()}
    out["train_loss"] = sum(out.values())
    out["train_windows"] = len(windows)
    return out


def _pad(t: torch.Tensor, n: int, device: str) -> torch.Tensor:
    t = t.to(device)
    if t.shape[0] == n:
        return t
    return torch.cat([t, t.new_zeros((n - t.shape[0],) + t.shape[1:])], dim=0)


def _pad_batch(batch: dict[str, torch.Tensor] | None, extra: int, frames: int, device: str) -> dict[str, torch.Tensor]:
    sizes = {"imu": 72, "leaf": 15, "full": 69, "rot6d": 90, "contact": 2, "velocity": 3}
    empty = {k: torch.zeros((extra, frames, n), device=device) for k, n in sizes.items()}
    empty["mask"] = torch.zeros((extra, frames), device=device)
    if batch is None:
        return empty
    return {k: torch.cat([batch[k], empty[k]], dim=0) for k in batch}


@torch.no_grad()
def validate(net: TransPoseNet, feats: list[SequenceFeatures], config: TrainConfig) -> dict[str, float]:
    """Teacher-forced stage losses on the val windows (no dropout or joint noise) and the pipeline's
    SIP / angular / positional errors on the whole val sequences; the IMU noise draw is fixed."""
    from poseaug_stream.mocap.evaluate import EvalItem, evaluate_items

    net.eval()
    inputs = EpochInputs(feats, config, epoch=0, salt=1)
    windows = cut_windows([f.num_frames for f in feats], config.window, None)
    module = TeacherForcedLosses(net)
    sums: dict[str, list[list[float]]] = {}
    for a in range(0, len(windows), config.batch_size):
        batch = make_batch(windows[a:a + config.batch_size], feats, inputs, config.window, config.device)
        for name, terms in module(batch, {}).items():
            acc = sums.setdefault(name, [[0.0, 0.0] for _ in terms])
            for k, (s, c) in enumerate(terms):
                acc[k][0] += float(s)
                acc[k][1] += float(c)
    out = {f"val_{n}": sum(s / max(c, 1.0) for s, c in terms) for n, terms in sums.items()}
    out["val_loss"] = sum(out.values())
    items = [EvalItem(f.name, inputs[i], f.local_rot) for i, f in enumerate(feats)]
    report = evaluate_items(net, items)
    out.update({f"val_{k}": report.metrics[k] for k in ("sip_deg", "ang_deg", "pos_cm", "jitter")})
    return out


# ---------------------------------------------------------------------------------------------
# The run


@contextlib.contextmanager
def _note_stop(run_dir: Path, history: list[dict], dist_info: DistInfo) -> Iterator[None]:
    try:
        yield
    except StopRequested:
        if dist_info.is_main:
            done = history[-1]["epoch"] if history else 0
            log.warning("%s: stopped in epoch %d; it keeps epoch %d (continue with --resume)", run_dir, done + 1, done)
        raise


@dataclass
class TrainResult:
    run_dir: Path
    history: list[dict]
    best: dict
    stopped_early: bool


def train(data_dir: str | Path, run_dir: str | Path, config: TrainConfig | None = None, *, resume: bool = False,
          epochs: int | None = None, progress: bool = True, cache_dir: str | Path | None = "default") -> TrainResult:
    """Train on ``data_dir``'s train split (validation on its val split) into ``run_dir``.

    ``resume`` continues from ``run_dir/train_state.safetensors`` with its saved config unless
    ``config`` is given (``epochs`` may raise the total). ``cache_dir``: where the per-file IMU and targets are
    cached ("default": ``run_dir/cache``; None: not on disk).
    """
    from poseaug_stream.data.dataset import load_dataset

    run_dir = Path(run_dir)
    start_epoch, history, best, state = 0, [], {}, None
    if resume:
        state = load_train_state(run_dir / STATE_FILE)
        config = config or state["config"]
        start_epoch, history, best = state["epoch"], state["history"], state["best"]
    config = config or TrainConfig()
    if epochs is not None:
        config = replace(config, epochs=int(epochs))
    dist_info = init_distributed(config.device)
    torch.set_num_threads(config.threads)
    cache = (run_dir / "cache") if cache_dir == "default" else (None if cache_dir is None else Path(cache_dir))

    index = load_dataset(data_dir)
    train_files, val_files = index.files("train"), index.files("val")
    if not train_files:
        raise InputError(data_dir, "train", "the dataset has no train sequences")
    # rank 0 fills the cache, the others read it
    feats = val = []
    for turn in (0, 1):
        if (turn == 0) == dist_info.is_main:
            feats = load_split(train_files, cache, False, progress and dist_info.is_main, "train data")
            val = load_split(val_files, cache, True, progress and dist_info.is_main, "val data") if dist_info.is_main else []
        _barrier(dist_info)
    if not feats:
        raise InputError(data_dir, "train", "no readable train sequences")
    if dist_info.is_main and not val:
        log.warning("%s has no val split: model.pt is the last epoch", data_dir)
    data_info = {"data": str(data_dir), "train_files": len(feats), "val_files": len(val),
                 "train_frames": int(sum(f.num_frames for f in feats)), "val_frames": int(sum(f.num_frames for f in val))}

    torch.manual_seed(config.seed)
    net = TransPoseNet(config.model_config()).to(config.device)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.lr)
    if state is not None:
        net.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
    losses_module: nn.Module = TeacherForcedLosses(net)
    if dist_info.world > 1:
        from torch.nn.parallel import DistributedDataParallel

        ids = [torch.cuda.current_device()] if config.device == "cuda" else None
        losses_module = DistributedDataParallel(losses_module, device_ids=ids)
    if dist_info.is_main:
        run_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_json(run_dir / "config.json", {"train": config.as_json(), "model": config.model_config().as_json(),
                                                    "data": data_info, "world_size": dist_info.world})
        log.info("training %s TransPose on %d sequences (%.1f min), val %d; epochs %d..%d",
                 config.variant, len(feats), data_info["train_frames"] / 3600, len(val), start_epoch + 1, config.epochs)

    t_start, c_start = time.monotonic(), time.process_time()
    spent_before = float(history[-1].get("elapsed_s", 0.0)) if history else 0.0
    cpu_before = float(history[-1].get("cpu_elapsed_s", 0.0)) if history else 0.0
    stopped = False
    # SIGTERM stops like Ctrl-C: at once, keeping the last finished epoch (see utils.signals)
    with signals.handle_signals(), _note_stop(run_dir, history, dist_info):
        for epoch in range(start_epoch + 1, config.epochs + 1):
            t0, c0 = time.monotonic(), time.process_time()
            row: dict[str, Any] = {"epoch": epoch}
            row.update(train_epoch(losses_module, net, optimizer, feats, config, epoch, dist_info, progress))
            if dist_info.is_main:
                if val:
                    row.update(validate(net, val, config))
                row["epoch_time_s"] = round(time.monotonic() - t0, 3)
                row["cpu_time_s"] = round(time.process_time() - c0, 3)
                row["elapsed_s"] = round(spent_before + time.monotonic() - t_start, 3)
                row["cpu_elapsed_s"] = round(cpu_before + time.process_time() - c_start, 3)
                with signals.deferred():  # the epoch's checkpoint is written whole before a stop
                    history.append(row)
                    score = row.get("val_ang_deg", None)
                    if not best or score is None or score < best.get("val_ang_deg", math.inf):
                        best = {"epoch": epoch, **{k: v for k, v in row.items() if k.startswith("val_")}}
                        save_model(run_dir / MODEL_FILE, net, {"train_config": config.as_json(), "epoch": epoch,
                                                               "best": best, "data": data_info})
                    save_train_state(run_dir / STATE_FILE, net, optimizer, config, epoch, history, best, data_info)
                    write_logs(run_dir, history)
                log.info("epoch %d: train %.4f%s (%.0f s)", epoch, row["train_loss"],
                         "" if not val else f", val ang {row['val_ang_deg']:.2f} deg pos {row['val_pos_cm']:.2f} cm",
                         row["epoch_time_s"])
            over = (config.max_minutes is not None and spent_before + time.monotonic() - t_start >= 60 * config.max_minutes) or \
                (config.max_cpu_minutes is not None and cpu_before + time.process_time() - c_start >= 60 * config.max_cpu_minutes)
            flag = _all_reduce(torch.tensor([1.0 if over else 0.0]), dist_info)  # any rank over budget stops all
            if float(flag) > 0 and epoch < config.epochs:
                if dist_info.is_main:
                    log.info("time budget reached after epoch %d; resume with --resume", epoch)
                stopped = True
                break
    _barrier(dist_info)
    return TrainResult(run_dir, history, best, stopped)
