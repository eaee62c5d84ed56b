"""Training loop of the motion VAE: scheduled sampling over 30-frame chunks, resumable.

Each epoch cuts every training sequence into chunks of ``chunk_len`` frames (a random start
offset per sequence and epoch), shuffles them and walks each batch of chunks step by step: the
model predicts frame ``t`` from frame ``t`` and the condition ``t - 1``, one Adam update per step
(as in MVAE and PoseAugment), and the prediction becomes the next condition with probability
``1 - p``, drawn per chunk and step. ``p`` is 1 for the teacher-forced part of the schedule, falls
linearly to 0 over the ramp and stays 0 (fully autoregressive) after it.

Run directory (all written atomically at the end of every epoch):

* ``vae.pt`` - the model for generation (safetensors, see :mod:`vae`).
* ``train_state.safetensors`` - model, Adam state and counters for ``--resume``: tensors are
  ``model.<name>`` and ``optim.<param index>.<key>``; the header metadata holds the config,
  the epoch, the update count, the Adam param groups and the log as JSON. Nothing is pickled.
* ``log.csv``, ``log.json`` - one row per epoch; ``loss_curve.png`` - train/val reconstruction.

Determinism: every random draw of epoch ``e`` comes from generators seeded with ``(seed, e)``,
so a run resumed after epoch ``e`` repeats exactly what an uninterrupted run does.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Iterator

import numpy as np
import torch
from safetensors.torch import save_file
from tqdm import tqdm

from poseaug_stream.augment.representation import FRAME_SIZE, FrameNormalizer
from poseaug_stream.augment.vae import MotionVAE, VAEConfig, save_vae, vae_loss
from poseaug_stream.errors import InputError
from poseaug_stream.utils.atomic import atomic_path, atomic_write_json
from poseaug_stream.utils import signals
from poseaug_stream.utils.run_logs import write_epoch_logs
from poseaug_stream.utils.signals import StopRequested
from poseaug_stream.utils.model_metadata import check_module_tensors
from poseaug_stream.utils.state_files import optimizer_state, read_state_file

log = logging.getLogger(__name__)

STATE_FORMAT = "poseaug_stream.vae_train_state"
VAE_FILE = "vae.pt"
STATE_FILE = "train_state.safetensors"


@dataclass(frozen=True)
class TrainConfig:
    """Hyper-parameters of VAE training. Defaults are sized for a CPU run of well under an hour
    on ~50k frames; every one is a CLI flag so a GPU run can scale them up."""

    epochs: int = 30
    batch_size: int = 64  # chunks per batch; MVAE's value
    chunk_len: int = 30  # L: frames per chunk (0.5 s at 60 Hz), the paper's
    lr: float = 3e-4  # higher than MVAE's 1e-4 so a CPU-sized run converges in few epochs
    warmup_steps: int = 300  # updates of linear warm-up from lr/10
    final_lr_fraction: float = 0.05  # cosine decay ends at lr * this
    beta: float = 3e-3  # KL weight, the paper's
    teacher_forced_fraction: float = 0.2  # share of the schedule with p = 1
    ramp_fraction: float = 0.4  # share over which p falls linearly from 1 to 0 (rest: p = 0)
    max_grad_norm: float = 5.0  # guards the autoregressive phase against rare spikes; 0 = off
    val_batch_size: int = 512
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size", "val_batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.chunk_len < 2:
            raise ValueError(f"chunk_len must be >= 2, got {self.chunk_len}")
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0, got {self.lr}")
        if self.warmup_steps < 0:
            raise ValueError("warmup_steps must be >= 0")
        if not 0 < self.final_lr_fraction <= 1:
            raise ValueError("final_lr_fraction must be in (0, 1]")
        if self.beta < 0:
            raise ValueError("beta must be >= 0")
        if not (0 <= self.teacher_forced_fraction and 0 <= self.ramp_fraction
                and self.teacher_forced_fraction + self.ramp_fraction <= 1):
            raise ValueError("teacher_forced_fraction and ramp_fraction must be >= 0 and sum to <= 1")
        if self.max_grad_norm < 0:
            raise ValueError("max_grad_norm must be >= 0")


def teacher_probability(progress: float, config: TrainConfig) -> float:
    """p (probability that the ground truth is the next condition) at ``progress`` in [0, 1]."""
    tf, ramp = config.teacher_forced_fraction, config.ramp_fraction
    if progress < tf:
        return 1.0
    if ramp <= 0 or progress >= tf + ramp:
        return 0.0
    return 1.0 - (progress - tf) / ramp


def learning_rate(step: int, progress: float, config: TrainConfig) -> float:
    """Linear warm-up over the first ``warmup_steps`` updates, then cosine decay with progress."""
    floor = config.final_lr_fraction
    cosine = floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * min(progress, 1.0)))
    warm = 1.0 if config.warmup_steps == 0 else min(1.0, 0.1 + 0.9 * step / config.warmup_steps)
    return config.lr * cosine * warm


def cut_chunks(sequences: list[torch.Tensor], chunk_len: int, rng: np.random.Generator | None) -> torch.Tensor:
    """(T_i, 240) sequences -> (N, chunk_len, 240) non-overlapping chunks.

    With ``rng`` each sequence starts at a random offset in ``[0, chunk_len)`` (when it is long
    enough to keep its chunk count), so successive epochs see different cuts.
    """
    chunks = []
    for seq in sequences:
        n = seq.shape[0]
        if n < chunk_len:
            continue
        off = 0
        if rng is not None:
            spare = n - (n // chunk_len) * chunk_len
            off = int(rng.integers(0, spare + 1)) if spare > 0 else 0
        k = (n - off) // chunk_len
        chunks.append(seq[off: off + k * chunk_len].reshape(k, chunk_len, -1))
    if not chunks:
        return torch.empty(0, chunk_len, FRAME_SIZE)
    return torch.cat(chunks, dim=0)


@dataclass
class TrainResult:
    model: MotionVAE
    history: list[dict]


def _epoch_generators(seed: int, epoch: int) -> tuple[np.random.Generator, torch.Generator]:
    rng = np.random.default_rng([seed, epoch])
    gen = torch.Generator().manual_seed(int(rng.integers(0, 2**62)))
    return rng, gen


def train_epoch(model: MotionVAE, optimizer: torch.optim.Optimizer, chunks: torch.Tensor, epoch: int,
                step: int, config: TrainConfig, gen: torch.Generator, progress: bool = True) -> tuple[dict, int]:
    """One epoch over shuffled, z-scored ``chunks`` (N, L, 240) -> (mean losses, new update count)."""
    model.train()
    n_batches = math.ceil(chunks.shape[0] / config.batch_size)
    sums = {"loss": 0.0, "recon": 0.0, "kl": 0.0}
    count = 0
    p = lr = float("nan")
    bar = tqdm(range(n_batches), desc=f"epoch {epoch + 1}/{config.epochs}", unit="batch",
               disable=not progress, leave=False, mininterval=2.0)
    for b in bar:
        x = chunks[b * config.batch_size:(b + 1) * config.batch_size]
        prog = (epoch + b / n_batches) / config.epochs
        p = teacher_probability(prog, config)
        lr = learning_rate(step, prog, config)
        for group in optimizer.param_groups:
            group["lr"] = lr
        cond = x[:, 0]
        for t in range(1, x.shape[1]):
            pred, mu, logvar = model(x[:, t], cond, generator=gen)
            loss, recon, kl = vae_loss(pred, x[:, t], mu, logvar, config.beta)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if config.max_grad_norm > 0:
                torch.nn.utils.clip_grad_norm_(model.parameters(), config.max_grad_norm)
            optimizer.step()
            step += 1
            keep_truth = torch.rand(x.shape[0], 1, generator=gen) < p
            cond = torch.where(keep_truth, x[:, t], pred.detach())
            sums["loss"] += loss.item()
            sums["recon"] += recon.item()
            sums["kl"] += kl.item()
            count += 1
        bar.set_postfix(recon=f"{sums['recon'] / count:.4f}", p=f"{p:.2f}")
    bar.close()
    out = {f"train_{k}": v / max(count, 1) for k, v in sums.items()}
    out.update(teacher_p=p, lr=lr, updates=count)
    return out, step


@torch.no_grad()
def validate(model: MotionVAE, chunks: torch.Tensor, config: TrainConfig) -> dict:
    """Fully autoregressive pass over z-scored ``chunks`` with z = mu (deterministic)."""
    if chunks.shape[0] == 0:
        # no number rather than NaN: the training state's JSON is strict (and NaN reads as a value)
        return {"val_loss": None, "val_recon": None, "val_kl": None}
    model.eval()
    sums = {"loss": 0.0, "recon": 0.0, "kl": 0.0}
    weight = 0
    for b in range(0, chunks.shape[0], config.val_batch_size):
        x = chunks[b:b + config.val_batch_size]
        cond = x[:, 0]
        for t in range(1, x.shape[1]):
            mu, logvar = model.encode(x[:, t], cond)
            pred = model.decode(mu, cond)
            loss, recon, kl = vae_loss(pred, x[:, t], mu, logvar, config.beta)
            n = x.shape[0]
            sums["loss"] += loss.item() * n
            sums["recon"] += recon.item() * n
            sums["kl"] += kl.item() * n
            weight += n
            cond = pred
    return {f"val_{k}": v / weight for k, v in sums.items()}


def _save_state(path: Path, model: MotionVAE, optimizer: torch.optim.Optimizer, config: TrainConfig,
                epoch: int, step: int, history: list[dict], fps: float, data_info: dict) -> None:
    tensors = {f"model.{k}": v.detach().contiguous().clone() for k, v in model.state_dict().items()}
    sd = optimizer.state_dict()
    for idx, st in sd["state"].items():
        for key, val in st.items():
            tensors[f"optim.{idx}.{key}"] = torch.as_tensor(val).detach().contiguous().clone()
    meta = {
        "format": STATE_FORMAT,
        "config": json.dumps(asdict(config), sort_keys=True),
        "model_config": json.dumps(asdict(model.config), sort_keys=True),
        "epoch": str(epoch),
        "step": str(step),
        "fps": repr(float(fps)),
        "history": json.dumps(history),
        "param_groups": json.dumps(sd["param_groups"]),
        "data": json.dumps(data_info, sort_keys=True),
    }
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=meta)


@dataclass
class TrainState:
    config: TrainConfig
    model_config: VAEConfig
    epoch: int
    step: int
    fps: float
    history: list[dict]
    model_tensors: dict[str, torch.Tensor]
    optimizer_state: dict


def load_train_state(path: str | Path) -> TrainState:
    """Read ``train_state.safetensors`` (safetensors + JSON; nothing is unpickled); a missing or
    mistyped field raises InputError naming the file and the field."""
    meta, tensors = read_state_file(path, STATE_FORMAT)
    model_config = meta.parsed("model_config", VAEConfig.from_json)
    model_tensors = {k[len("model."):]: v for k, v in tensors.items() if k.startswith("model.")}
    check_module_tensors(path, lambda: MotionVAE(model_config), model_tensors)
    return TrainState(
        config=meta.parsed("config", lambda d: TrainConfig(**d)),
        model_config=model_config,
        epoch=meta.integer("epoch", lo=0), step=meta.integer("step", lo=0), fps=meta.number("fps", lo=1e-3),
        history=meta.json("history", kind=list), model_tensors=model_tensors,
        optimizer_state={"state": optimizer_state(path, tensors), "param_groups": meta.json("param_groups", kind=list)},
    )


LOG_COLUMNS = ("epoch", "train_loss", "train_recon", "train_kl", "val_loss", "val_recon", "val_kl",
               "teacher_p", "lr", "updates", "epoch_time_s", "cpu_time_s")


def write_logs(run_dir: Path, history: list[dict]) -> None:
    """``log.csv``, ``log.json`` and ``loss_curve.png`` from the epoch rows."""
    write_epoch_logs(run_dir, history, LOG_COLUMNS)
    plot_loss_curve(history, run_dir / "loss_curve.png")


def plot_loss_curve(history: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from matplotlib.ticker import MaxNLocator

    ep = [h["epoch"] for h in history]
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
    ax.plot(ep, [h["train_recon"] for h in history], "o-", ms=3, label="train recon (scheduled sampling)")
    val = [h.get("val_recon") for h in history]
    if any(v is not None and math.isfinite(v) for v in val):
        ax.plot(ep, val, "s-", ms=3, label="val recon (fully autoregressive)")
    else:  # every val sequence is shorter than a chunk (or there is none)
        ax.plot([], [], "s-", ms=3, label="val recon: no validation chunks")
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))  # one epoch: a tick at 1, not 0.96..1.04
    if ep:
        ax.set_xlim(min(ep) - 0.5, max(ep) + 0.5)
    ax.set_ylabel("MSE of z-scored frame")
    ax2 = ax.twinx()
    # markers so that a single epoch still shows a point
    ax2.plot(ep, [h["teacher_p"] for h in history], ":", marker=".", ms=4, color="gray", label="teacher p")
    ax2.set_ylim(-0.05, 1.05)
    ax2.set_ylabel("teacher-forcing p", color="gray")
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title("motion VAE training")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def train_vae(train_frames: list[torch.Tensor], val_frames: list[torch.Tensor], fps: float, run_dir: str | Path,
              config: TrainConfig = TrainConfig(), resume: bool = False, progress: bool = True,
              data_info: dict | None = None, model_config: VAEConfig = VAEConfig(),
              stop_after: int | None = None, resume_epochs: int | None = None) -> TrainResult:
    """Train (or, with ``resume``, continue training) a motion VAE; writes ``run_dir``.

    Args:
        train_frames, val_frames: raw 240-value frames per sequence, (T_i, 240), at ``fps``.
        config: hyper-parameters of a new run; when resuming, the saved run's config is used.
        resume_epochs: when resuming, train up to this many epochs instead of the saved run's
            (raise it to train longer; the schedules stretch with it).
        stop_after: run at most this many epochs in this call (the schedules still span
            ``config.epochs``), e.g. to split a long run into budgeted sessions with ``resume``.
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    train_frames = [f.float() for f in train_frames]
    val_frames = [f.float() for f in val_frames]
    if not train_frames:
        raise InputError(run_dir, "data", "no training sequences")
    start_epoch, step, history = 0, 0, []
    state = None
    if resume and (run_dir / STATE_FILE).is_file():
        state = load_train_state(run_dir / STATE_FILE)
        if abs(state.fps - fps) > 1e-6:
            raise InputError(run_dir / STATE_FILE, "fps", f"run was trained at {state.fps} Hz, data is {fps} Hz")
        config = state.config if resume_epochs is None else replace(state.config, epochs=resume_epochs)
        model_config = state.model_config
        start_epoch, step, history = state.epoch, state.step, state.history
        log.info("resuming %s after epoch %d (%d updates)", run_dir, start_epoch, step)
    elif resume:
        log.info("nothing to resume in %s: starting a new run", run_dir)

    if state is None:
        normalizer = FrameNormalizer.fit(train_frames)
        with torch.random.fork_rng():  # initial weights depend on the seed only
            torch.manual_seed(config.seed)
            model = MotionVAE(model_config, normalizer)
    else:
        model = MotionVAE(model_config)
        model.load_state_dict(state.model_tensors)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, fused=True)  # fused: ~5x faster step on CPU
    if state is not None:
        optimizer.load_state_dict(state.optimizer_state)

    norm = model.normalizer
    train_n = [norm.normalize(f) for f in train_frames]
    val_chunks = cut_chunks([norm.normalize(f) for f in val_frames], config.chunk_len, None)
    n_train_chunks = cut_chunks(train_n, config.chunk_len, None).shape[0]
    if n_train_chunks == 0:
        raise InputError(run_dir, "data", f"no training sequence has {config.chunk_len} frames")
    info = dict(data_info or {}, train_sequences=len(train_frames), val_sequences=len(val_frames),
                train_frames=int(sum(f.shape[0] for f in train_frames)), train_chunks=n_train_chunks)
    atomic_write_json(run_dir / "config.json", {"train": asdict(config), "model": asdict(model_config),
                                                 "fps": fps, "data": info})

    end_epoch = config.epochs if stop_after is None else min(config.epochs, start_epoch + stop_after)
    # SIGTERM stops like Ctrl-C: at once, keeping the last finished epoch (see utils.signals)
    with signals.handle_signals(), _note_stop(run_dir, history):
        for epoch in range(start_epoch, end_epoch):
            t0, c0 = time.perf_counter(), time.process_time()
            rng, gen = _epoch_generators(config.seed, epoch)
            chunks = cut_chunks(train_n, config.chunk_len, rng)
            chunks = chunks[torch.as_tensor(rng.permutation(chunks.shape[0]))]
            row, step = train_epoch(model, optimizer, chunks, epoch, step, config, gen, progress)
            row.update(validate(model, val_chunks, config))
            row.update(epoch=epoch + 1, epoch_time_s=round(time.perf_counter() - t0, 2),
                       cpu_time_s=round(time.process_time() - c0, 2))
            if not all(math.isfinite(row[k]) for k in ("train_loss", "train_recon")):
                raise FloatingPointError(f"training diverged in epoch {epoch + 1}: {row}")
            log.info("epoch %d/%d  train recon %.4f kl %.3f  val recon %s  p %.2f  lr %.2e  %.0f s",
                     epoch + 1, config.epochs, row["train_recon"], row["train_kl"],
                     "-" if row["val_recon"] is None else f"{row['val_recon']:.4f}",
                     row["teacher_p"], row["lr"], row["epoch_time_s"])
            with signals.deferred():  # the epoch's checkpoint is written whole before a stop
                history.append(row)
                _save_state(run_dir / STATE_FILE, model, optimizer, config, epoch + 1, step, history, fps, info)
                save_vae(run_dir / VAE_FILE, model, fps, {"epoch": epoch + 1, "updates": step, "seed": config.seed,
                                                           "data": info})
                write_logs(run_dir, history)
    return TrainResult(model, history)


@contextlib.contextmanager
def _note_stop(run_dir: Path, history: list[dict]) -> Iterator[None]:
    try:
        yield
    except StopRequested:
        done = history[-1]["epoch"] if history else 0
        log.warning("%s: stopped in epoch %d; it keeps epoch %d (continue with --resume)", run_dir, done + 1, done)
        raise


def config_from_args(**overrides) -> TrainConfig:
    """A :class:`TrainConfig` from keyword overrides, ignoring ``None`` values (CLI helper)."""
    names = {f.name for f in fields(TrainConfig)}
    return TrainConfig(**{k: v for k, v in overrides.items() if v is not None and k in names})
