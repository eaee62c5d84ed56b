"""Guided generation with the motion VAE: new copies of a motion that stay close to it.

Per time step ``t`` of a window (frame 0 of each window is the original frame):

1. the encoder sees the original frame ``x_t`` and the generated previous frame ``x^_{t-1}``;
   ``N`` latents are sampled from its posterior (spread scaled by ``latent_scale``) and the
   decoder turns each, with ``x^_{t-1}``,
   into a candidate ``x^_t``;
2. each candidate is refined (:func:`refine_frames`): positions within ``pos_bound_m`` of the
   original, velocities within a sign-aware ratio band around the original, 6D rotations
   re-orthonormalised;
3. the candidate closest to ``x_t`` (MSE over the z-scored frame, or over the joint rotations with
   ``select_on="rotations"``) is kept (:func:`select_closest`) and becomes the next condition.

Sequences are cut into windows of at most ``window`` frames (equal lengths, each started from its
original first frame, so drift cannot build up over a long clip). All windows of all sequences
and all copies go through the network together: one vectorised pass per time step, rows =
windows x copies (encoder) and windows x copies x candidates (decoder), split into groups of at
most ``max_rows`` decoder rows to bound memory. Windows that have ended drop out of the pass
(:func:`running_windows`) without changing what the others get.

Poses are rebuilt from the original root position/rotation and the generated joint rotations
(:func:`~poseaug_stream.augment.representation.frames_to_pose`); the leaves (feet, hands) keep
their original local rotations. Physics (stage 2) plugs in after this and takes the
:class:`~poseaug_stream.data.motion.MotionSequence` copies returned here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from poseaug_stream.augment.representation import (
    FRAME_SIZE, LAYOUT, LEAF_JOINTS, frames_to_pose, motion_to_frames, orthonormalize_rot6d_,
)
from poseaug_stream.augment.vae import MotionVAE
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.errors import InputError


@dataclass(frozen=True)
class GenerationConfig:
    """Guided generation settings (defaults are the paper's unless said otherwise)."""

    times: int = 4  # copies per sequence
    candidates: int = 2  # N of best-of-N sampling
    window: int = 200  # frames per independently generated window
    pos_bound_m: float = 0.15  # d_p: generated positions stay within this distance of the original
    vel_ratio: float = 2.0  # d_v: velocities stay within [v / d_v, d_v * v] (sign-aware)
    # Near-zero velocities would pin the band to ~0 (a joint at rest could never start moving):
    # the band is widened by this on both sides, so |v| << slack gives roughly [-slack, +slack].
    # 0.2 m/s is ~3 mm per frame at 60 Hz.
    vel_slack_mps: float = 0.2
    # Decoder rows (windows x copies x candidates) per vectorised pass. Memory is dominated by the
    # generated frames, max_rows / candidates x window x 240 floats: ~0.4 GB at 4096 rows.
    max_rows: int = 4096
    # Posterior spread multiplier for sampling, z = mu + latent_scale * sigma * eps (1 = the VAE's
    # own posterior, the paper's choice). Not the paper's default: a CPU-sized model trained on a
    # small set has a sharper posterior than the paper's AMASS model, and at 1.0 its copies are
    # less diverse (Bandai val split, 4x: d_pos 0.45 cm). 1.5, chosen on that val split, gives
    # d_pos 0.66 cm for +0.04 cm e_pos (2.42 -> 2.45 cm). Set 1.0 for the paper's sampling.
    latent_scale: float = 1.5
    # Best-of-N criterion: "frame" = MSE over the whole z-scored frame (default); "rotations" =
    # MSE over the raw 6D joint rotations only (what poses are rebuilt from).
    select_on: str = "frame"
    seed: int = 0

    def __post_init__(self) -> None:
        if self.times < 1:
            raise ValueError(f"times must be >= 1, got {self.times}")
        if self.candidates < 1:
            raise ValueError(f"candidates must be >= 1, got {self.candidates}")
        if self.window < 2:
            raise ValueError(f"window must be >= 2 frames, got {self.window}")
        if not self.pos_bound_m > 0:
            raise ValueError("pos_bound_m must be > 0")
        if not self.vel_ratio >= 1:
            raise ValueError("vel_ratio must be >= 1")
        if self.vel_slack_mps < 0:
            raise ValueError("vel_slack_mps must be >= 0")
        if not self.latent_scale >= 0:
            raise ValueError(f"latent_scale must be >= 0, got {self.latent_scale}")
        if self.select_on not in ("frame", "rotations"):
            raise ValueError(f"select_on must be 'frame' or 'rotations', got {self.select_on!r}")
        if self.max_rows < self.candidates:
            raise ValueError("max_rows must be >= candidates")


def velocity_bounds(v: torch.Tensor, ratio: float, slack: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Sign-aware band around original velocities ``v``: ``[v/ratio, v*ratio]`` for ``v > 0``,
    ``[v*ratio, v/ratio]`` for ``v < 0``, then widened by ``slack`` on both sides."""
    a, b = v / ratio, v * ratio
    return torch.minimum(a, b) - slack, torch.maximum(a, b) + slack


def _clamp_points(pred: torch.Tensor, orig: torch.Tensor, bound: float) -> torch.Tensor:
    """(..., 3k) points pulled onto the ball of radius ``bound`` around the original points."""
    d = (pred - orig).unflatten(-1, (-1, 3))
    n = d.norm(dim=-1, keepdim=True)
    scale = torch.clamp(bound / n.clamp_min(1e-12), max=1.0)
    return orig + (d * scale).flatten(-2)


def refine_frames(pred: torch.Tensor, orig: torch.Tensor, config: GenerationConfig) -> torch.Tensor:
    """Motion refinement of raw (not z-scored) frames ``pred`` (..., 240) against ``orig`` (broadcastable).

    * root and joint positions: each 3-D point kept within ``pos_bound_m`` (Euclidean) of its original;
    * root and joint velocities: each component clamped to :func:`velocity_bounds` of the original;
    * 6D rotations: Gram-Schmidt orthonormalised.
    """
    bounds = [velocity_bounds(orig[..., part], config.vel_ratio, config.vel_slack_mps)
              for part in (LAYOUT.root_vel, LAYOUT.joint_vel)]
    return _refine_(pred.clone(), orig, bounds, config.pos_bound_m)


def _refine_(pred: torch.Tensor, orig: torch.Tensor, vel_bounds: list[tuple[torch.Tensor, torch.Tensor]],
             pos_bound_m: float) -> torch.Tensor:
    """:func:`refine_frames` in place on ``pred``, with the velocity bands ``[(lo, hi)]`` of the
    root and joint velocities given (generation computes them once per window, not per step).
    The same operations on the same numbers as :func:`refine_frames`, so bitwise the same result."""
    for part in (LAYOUT.root_pos, LAYOUT.joint_pos):
        pred[..., part] = _clamp_points(pred[..., part], orig[..., part], pos_bound_m)
    for part, (lo, hi) in zip((LAYOUT.root_vel, LAYOUT.joint_vel), vel_bounds):
        pred[..., part] = torch.maximum(torch.minimum(pred[..., part], hi), lo)
    return orthonormalize_rot6d_(pred)


def closest_index(candidates: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Best-of-N: candidates (..., N, D) and target (..., D) -> index (...) of the closest by MSE."""
    return (candidates - target.unsqueeze(-2)).pow(2).mean(-1).argmin(dim=-1)


def select_closest(candidates: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Best-of-N: candidates (..., N, D) and target (..., D) -> the closest candidate (..., D)
    by mean squared error, and its index (...)."""
    idx = closest_index(candidates, target)
    best = torch.gather(candidates, -2, idx[..., None, None].expand(*idx.shape, 1, candidates.shape[-1]))
    return best.squeeze(-2), idx


def window_bounds(num_frames: int, window: int) -> list[tuple[int, int]]:
    """Cut ``num_frames`` into ``ceil(T / window)`` windows of near-equal length (<= window)."""
    n = max(1, math.ceil(num_frames / window))
    edges = np.linspace(0, num_frames, n + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


# MKL (torch's CPU BLAS) takes another kernel below 16 rows for some of the VAE's layer shapes,
# which rounds differently: the running batch never shrinks below this many encoder rows, so what
# a window gets does not depend on how many other windows are still running.
MIN_GEMM_ROWS = 16


def running_windows(lengths: list[int], times: int) -> tuple[list[int], list[int]]:
    """Which windows a generation step still has to compute, as (order, rows per step).

    ``order`` sorts the windows longest first, so the windows still running at step ``t`` are the
    prefix ``order[:rows[t]]`` and finished (padded) ones cost nothing. The prefix never goes below
    :data:`MIN_GEMM_ROWS` encoder rows and keeps ``rows * times`` even: torch's element-wise
    kernels compute the last ``size % 32`` values of a tensor (a 240-value frame row when the row
    count is odd) with scalar code whose ``elu`` rounds differently, so a window must not move into
    or out of that tail. If the full batch itself has an odd row count, or fewer than the minimum,
    nothing is skipped (every step computes all windows in their given order).
    """
    bsz = len(lengths)
    steps = max(lengths, default=0)
    if bsz * times < MIN_GEMM_ROWS or (bsz * times) % 2:
        return list(range(bsz)), [bsz] * steps
    order = sorted(range(bsz), key=lambda r: -lengths[r])  # stable: ties keep their order
    floor = -(-MIN_GEMM_ROWS // times)
    rows = []
    for t in range(steps):
        nb = max(sum(1 for L in lengths if L > t), floor)
        if (nb * times) % 2:
            nb += 1  # bsz * times is even here, so nb < bsz
        rows.append(min(nb, bsz))
    return order, rows


@torch.inference_mode()
def generate_windows(model: MotionVAE, windows: torch.Tensor, lengths: torch.Tensor, config: GenerationConfig,
                     generator: torch.Generator, progress: bool = False) -> torch.Tensor:
    """Guided generation of ``config.times`` copies of each window, all in one vectorised pass.

    Args:
        windows: (B, W, 240) raw original frames; rows shorter than W are padded (any values).
        lengths: (B,) valid frames per row.
    Returns:
        (B, times, W, 240) raw generated frames (frame 0 = the original's); frames past a row's
        length repeat its last valid frame. An inference tensor (``torch.inference_mode``): clone
        it outside that mode before autograd sees it.

    Each step computes only the windows still running (:func:`running_windows`) and draws the
    same random numbers as a pass over all of them would, so a window's frames do not depend on
    its neighbours' lengths: on one torch thread they are bitwise those of the plain loop over
    the whole batch (``tests/augment/test_generate_reference.py`` holds that loop).
    """
    model.eval()
    norm = model.normalizer
    bsz, w, d = windows.shape
    k, n = config.times, config.candidates
    lens = [int(x) for x in lengths]
    order, rows = running_windows(lens, k)
    perm = torch.tensor(order, dtype=torch.long)
    identity = order == list(range(bsz))
    # Time-major copies (T, B, ...): the rows a step reads and writes are contiguous prefixes.
    raw = (windows if identity else windows[perm]).transpose(0, 1).contiguous()
    orig_n = norm.normalize(raw)
    # The velocity bands depend on the original only: once per window, not once per step.
    vel_bounds = [velocity_bounds(raw[..., part], config.vel_ratio, config.vel_slack_mps)
                  for part in (LAYOUT.root_vel, LAYOUT.joint_vel)]
    log_scale2 = 2.0 * math.log(max(config.latent_scale, 1e-12)) if config.latent_scale != 1.0 else None
    gen = torch.empty(w, bsz, k, d, dtype=windows.dtype)
    gen[0] = orig_n[0, :, None]
    steps = len(rows)
    for t in tqdm(range(1, steps), desc="generate", unit="step", disable=not progress, leave=False, mininterval=2.0):
        nb = rows[t]
        x = orig_n[t, :nb, None].expand(nb, k, d).reshape(-1, d)
        c = gen[t - 1, :nb].view(-1, d)
        mu, logvar = model.encode(x, c)  # candidates share the posterior: encode once
        # One draw for all B x k x n rows, as a pass over the whole batch makes; running rows only.
        eps = torch.randn((bsz * k * n, mu.shape[-1]), generator=generator, dtype=mu.dtype, device=mu.device)
        eps = eps.view(bsz, k, n, -1)
        eps = eps[:nb] if identity else eps[perm[:nb]]
        if log_scale2 is not None:
            logvar = logvar + log_scale2
        # reparameterize() on the candidates' rows, broadcast instead of copied: same operations
        z = mu.view(nb, k, 1, -1) + eps * torch.exp(0.5 * logvar).view(nb, k, 1, -1)
        c_n = c.view(nb, k, 1, d).expand(nb, k, n, d).reshape(-1, d)
        y_raw = norm.denormalize(model.decode(z.view(nb * k * n, -1), c_n)).view(nb, k, n, d)
        raw_t = raw[t, :nb, None, None]
        y_raw = _refine_(y_raw, raw_t, [(lo[t, :nb, None, None], hi[t, :nb, None, None]) for lo, hi in vel_bounds],
                         config.pos_bound_m)
        y_n = norm.normalize(y_raw)
        if config.select_on == "frame":
            idx = closest_index(y_n, orig_n[t, :nb, None])
        else:  # "rotations": raw 6D joint rotations only
            idx = closest_index(y_raw[..., LAYOUT.joint_rot], raw[t, :nb, None, LAYOUT.joint_rot])
        torch.gather(y_n, 2, idx[..., None, None].expand(nb, k, 1, d), out=gen[t, :nb].unsqueeze(2))
    for r, length in enumerate(lens[i] for i in order):
        if 0 < length < w:
            gen[length:, r] = gen[length - 1, r]
    out = norm.denormalize(gen).permute(1, 2, 0, 3)
    if identity:
        return out.contiguous()
    result = torch.empty(bsz, k, w, d, dtype=windows.dtype)
    result[perm] = out
    return result


def _check_fps(motion: MotionSequence, fps: float) -> None:
    if abs(motion.fps - fps) > 1e-6:
        raise InputError(motion.name or "motion", "fps",
                         f"is {motion.fps:g} Hz but the VAE was trained at {fps:g} Hz (resample it first)")


def rebuild_motion(original: MotionSequence, frames: torch.Tensor, copy_index: int) -> MotionSequence:
    """Generated raw frames (T, 240) of ``original`` -> a MotionSequence named ``<name>_aug<k>``.

    Root translation/rotation and the leaf joints' local rotations come from the original.
    """
    return rebuild_copies(original, frames[None], first_index=copy_index)[0]


def rebuild_copies(original: MotionSequence, frames: torch.Tensor, first_index: int = 0) -> list[MotionSequence]:
    """:func:`rebuild_motion` for K copies at once: frames (K, T, 240) -> copies ``first_index`` ...
    (one batched pose rebuild per motion instead of one per copy; the same values)."""
    rot = torch.as_tensor(original.rotations)
    kk, t = frames.shape[:2]
    local, _ = frames_to_pose(
        frames.double(), torch.zeros(3, dtype=torch.float64),
        leaf_local_rot=rot[:, list(LEAF_JOINTS)].expand(kk, -1, -1, -1, -1), root_rot=rot[:, 0].expand(kk, -1, -1, -1),
        root_pos_m=torch.zeros(kk, t, 3, dtype=torch.float64),
    )
    local = local.numpy()
    return [MotionSequence(
        rotations=local[k], trans_m=original.trans_m.copy(), fps=original.fps, gender=original.gender,
        betas=None if original.betas is None else np.array(original.betas),
        rest_joints_m=None if original.rest_joints_m is None else np.array(original.rest_joints_m),
        name=f"{original.name}_aug{first_index + k}", source=original.source or original.name,
    ) for k in range(kk)]


def augment_motions(model: MotionVAE, motions: list[MotionSequence], fps: float,
                    config: GenerationConfig = GenerationConfig(),
                    progress: bool = False) -> list[list[MotionSequence]]:
    """``config.times`` augmented copies of every motion -> ``result[i][k]`` = copy k of motion i.

    Every window of every motion is generated in the same vectorised pass (split only when the
    rows exceed ``config.max_rows``). Deterministic for a given ``config.seed`` and batch layout.
    """
    for m in motions:
        _check_fps(m, fps)
    frames = [motion_to_frames(m, torch.float32) for m in motions]
    spans = [(i, a, b) for i, f in enumerate(frames) for a, b in window_bounds(f.shape[0], config.window)]
    per_window = config.times * config.candidates
    group = max(1, config.max_rows // per_window)
    out_frames = [torch.empty(config.times, f.shape[0], FRAME_SIZE) for f in frames]
    generator = torch.Generator().manual_seed(config.seed)
    for g in range(0, len(spans), group):
        chunk = spans[g:g + group]
        w = max(b - a for _, a, b in chunk)
        win = torch.zeros(len(chunk), w, FRAME_SIZE)
        for r, (i, a, b) in enumerate(chunk):
            win[r, :b - a] = frames[i][a:b]
            win[r, b - a:] = frames[i][b - 1]  # pad by holding the last frame
        lengths = torch.tensor([b - a for _, a, b in chunk])
        gen = generate_windows(model, win, lengths, config, generator, progress)
        for r, (i, a, b) in enumerate(chunk):
            out_frames[i][:, a:b] = gen[r, :, :b - a]
    return [rebuild_copies(m, out_frames[i]) for i, m in enumerate(motions)]
