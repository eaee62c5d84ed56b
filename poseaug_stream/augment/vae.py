"""The motion VAE of PoseAugment stage 1 (a mixture-of-experts conditional VAE in the MVAE family).

Frames are the z-scored 240-value frames of :mod:`representation`; ``x`` is the frame at ``t``,
``c`` (the condition) the frame at ``t - 1``.

* Encoder on ``[x, c]`` (480): a residual block (480 -> 480, added to its input), two parallel
  480 -> 480 layers whose outputs are summed, 480 -> 240, then heads for ``mu`` and ``logvar``.
* Decoder: ``z`` expanded 40 -> 240 (``z_exp``); a gating network (480 -> 64 -> 64 -> 6, softmax)
  on ``[z_exp, c]`` blends 6 experts in two mixture layers: 480 -> 480 on ``[z_exp, c]``, then
  480 -> 240 on ``[z_exp, c] + hidden`` (one residual connection). ELU throughout.

Checkpoint file (``RUN_DIR/vae.pt`` is the CLI's contract name): a **safetensors** file despite
the suffix, never a pickle. Tensors: the model's ``state_dict`` including the normalisation
buffers ``frame_mean``/``frame_std``. Header metadata: ``format`` = "poseaug_stream.vae",
``schema_version``, ``config`` (JSON of :class:`VAEConfig`), ``fps`` and free-form ``info`` JSON
(epoch, seed, data) written by the trainer.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
import torch.nn.functional as F
from safetensors.torch import save_file
from torch import nn

from poseaug_stream.augment.representation import FRAME_SIZE, FrameNormalizer
from poseaug_stream.errors import InputError
from poseaug_stream.utils.atomic import atomic_path
from poseaug_stream.utils.model_metadata import check_module_tensors
from poseaug_stream.utils.state_files import read_safetensors

CHECKPOINT_FORMAT = "poseaug_stream.vae"
CHECKPOINT_SCHEMA_VERSION = 1
DECODERS = ("poseaugment", "mvae")
# What a config may claim (the paper's sizes are 240 / 40 / 6 / 64): checked before anything is
# allocated, so a file claiming 2**20 cannot ask for terabytes.
_SIZE_LIMITS = {"frame_size": 4096, "latent_size": 4096, "num_experts": 64, "gate_hidden": 4096}


@dataclass(frozen=True)
class VAEConfig:
    """Sizes of the motion VAE (defaults are the paper's)."""

    frame_size: int = FRAME_SIZE
    latent_size: int = 40
    num_experts: int = 6
    gate_hidden: int = 64
    # exp(logvar) stays finite and the posterior cannot collapse to a point mass in float32.
    logvar_min: float = -10.0
    logvar_max: float = 10.0
    # Decoder network: "poseaugment" (the one described above) or "mvae" (MVAE's, for the
    # ablation study: poseaug_stream.augment.mvae). The encoder is the same for both.
    decoder: str = "poseaugment"

    def __post_init__(self) -> None:
        if self.decoder not in DECODERS:
            raise ValueError(f"decoder must be one of {DECODERS}, got {str(self.decoder)[:40]!r}")
        for name, top in _SIZE_LIMITS.items():
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= top):
                raise ValueError(f"{name} must be an integer in [1, {top}], got {str(v)[:40]}")
        for name in ("logvar_min", "logvar_max"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)):
                raise ValueError(f"{name} must be a finite number, got {str(v)[:40]}")
        if not self.logvar_min < self.logvar_max:
            raise ValueError("logvar_min must be < logvar_max")

    @classmethod
    def from_json(cls, data: dict) -> "VAEConfig":
        """A config from its JSON object; unknown or mistyped fields raise ValueError naming them."""
        if not isinstance(data, dict):
            raise ValueError(f"must be a JSON object, got {type(data).__name__}")
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(f"unknown fields {unknown[:5]}")
        return cls(**data)


class MixtureLinear(nn.Module):
    """``num_experts`` linear layers blended per sample by gating coefficients.

    ``y = sum_k g_k (x W_k + b_k)``, computed as one matmul against the experts stored side by
    side (``weight`` is (in, experts, out), so no copy is made per call).
    """

    def __init__(self, num_experts: int, in_features: int, out_features: int):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(in_features, num_experts, out_features))
        self.bias = nn.Parameter(torch.empty(num_experts, out_features))
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default init, per expert
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor, coeff: torch.Tensor) -> torch.Tensor:
        """x (B, in), coeff (B, E) -> (B, out)."""
        i, e, o = self.weight.shape
        y = (x @ self.weight.view(i, e * o)).view(-1, e, o)
        # Without autograd y is scaled in place: the same products, one (B, E, out) temporary fewer.
        scaled = y.mul_(coeff.unsqueeze(-1)) if not torch.is_grad_enabled() else coeff.unsqueeze(-1) * y
        return scaled.sum(-2) + coeff @ self.bias


class MotionVAE(nn.Module):
    """Encoder/decoder over z-scored frames; the normalisation statistics are buffers."""

    def __init__(self, config: VAEConfig = VAEConfig(), normalizer: FrameNormalizer | None = None):
        super().__init__()
        self.config = config
        n, n2, nz = config.frame_size, 2 * config.frame_size, config.latent_size
        self.enc_res = nn.Linear(n2, n2)
        self.enc_a = nn.Linear(n2, n2)
        self.enc_b = nn.Linear(n2, n2)
        self.enc_out = nn.Linear(n2, n)
        self.enc_mu = nn.Linear(n, nz)
        self.enc_logvar = nn.Linear(n, nz)
        if config.decoder == "mvae":  # ablation hook: MVAE's decoder instead of ours
            from poseaug_stream.augment.mvae import MVAEDecoder

            self.mvae_decoder = MVAEDecoder(config)
        else:
            self.dec_z = nn.Linear(nz, n)
            self.gate = nn.Sequential(
                nn.Linear(n2, config.gate_hidden), nn.ELU(),
                nn.Linear(config.gate_hidden, config.gate_hidden), nn.ELU(),
                nn.Linear(config.gate_hidden, config.num_experts),
            )
            self.dec_hidden = MixtureLinear(config.num_experts, n2, n2)
            self.dec_out = MixtureLinear(config.num_experts, n2, n)
        # identity statistics on the CPU, also when built on the meta device (to size a file's model)
        norm = normalizer or FrameNormalizer(torch.zeros(n, device="cpu"), torch.ones(n, device="cpu"))
        self.register_buffer("frame_mean", norm.mean.clone().float())
        self.register_buffer("frame_std", norm.std.clone().float())

    @property
    def normalizer(self) -> FrameNormalizer:
        return FrameNormalizer(self.frame_mean, self.frame_std)

    def encode(self, x: torch.Tensor, c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Frame ``x`` (B, 240) and condition ``c`` (B, 240) -> mu, logvar (B, latent)."""
        h = torch.cat([x, c], dim=-1)
        h = h + F.elu(self.enc_res(h))
        h = F.elu(self.enc_a(h)) + F.elu(self.enc_b(h))
        h = F.elu(self.enc_out(h))
        logvar = self.enc_logvar(h).clamp(self.config.logvar_min, self.config.logvar_max)
        return self.enc_mu(h), logvar

    def decode(self, z: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        """Latent ``z`` (B, latent) and condition ``c`` (B, 240) -> predicted frame (B, 240)."""
        if self.config.decoder == "mvae":  # ablation hook (see __init__)
            return self.mvae_decoder(z, c)
        zc = torch.cat([F.elu(self.dec_z(z)), c], dim=-1)
        coeff = torch.softmax(self.gate(zc), dim=-1)
        h = F.elu(self.dec_hidden(zc, coeff))
        return self.dec_out(zc + h, coeff)

    def forward(self, x: torch.Tensor, c: torch.Tensor,
                generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Reparameterised pass: -> (prediction, mu, logvar)."""
        mu, logvar = self.encode(x, c)
        z = reparameterize(mu, logvar, generator)
        return self.decode(z, c), mu, logvar


def reparameterize(mu: torch.Tensor, logvar: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """``mu + eps * exp(logvar / 2)`` with ``eps ~ N(0, I)`` drawn from ``generator``."""
    eps = torch.randn(mu.shape, generator=generator, dtype=mu.dtype, device=mu.device)
    return mu + eps * torch.exp(0.5 * logvar)


def vae_loss(pred: torch.Tensor, target: torch.Tensor, mu: torch.Tensor, logvar: torch.Tensor,
             beta: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """beta-VAE loss -> (total, reconstruction MSE, KL), each averaged over elements.

    Reconstruction is the MSE over z-scored features; KL(q || N(0, I)) is averaged over the
    batch and the latent dimensions, so ``beta`` weighs two per-element means.
    """
    recon = F.mse_loss(pred, target)
    kl = -0.5 * torch.mean(1.0 + logvar - mu.pow(2) - logvar.exp())
    return recon + beta * kl, recon, kl


# A posterior spread beyond this many standard deviations samples noise, not motion.
MAX_LATENT_SCALE = 10.0


def save_vae(path: str | Path, model: MotionVAE, fps: float, info: dict | None = None) -> None:
    """Write the model (weights + normalisation) to ``path`` as safetensors, atomically."""
    tensors = {k: v.detach().contiguous().cpu() for k, v in model.state_dict().items()}
    meta = {
        "format": CHECKPOINT_FORMAT,
        "schema_version": str(CHECKPOINT_SCHEMA_VERSION),
        "config": json.dumps(asdict(model.config), sort_keys=True),
        "fps": repr(float(fps)),
        "info": json.dumps(info or {}, sort_keys=True),
    }
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=meta)


@dataclass
class LoadedVAE:
    """A model read from a checkpoint with the frame rate it was trained at."""

    model: MotionVAE
    fps: float
    info: dict

    def recommended_latent_scale(self, default: float) -> float:
        """The sampling spread the model's card chose on validation data (``info.recommended_latent_scale``,
        written when a model is shipped), else ``default``. The value is the file's untrusted text."""
        value = self.info.get("recommended_latent_scale")
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 < float(value) <= MAX_LATENT_SCALE:
            raise InputError(None, "info.recommended_latent_scale", f"must be a number in (0, {MAX_LATENT_SCALE:g}], "
                             f"got {str(value)[:40]}")
        return float(value)


def load_vae(path: str | Path) -> LoadedVAE:
    """Read a checkpoint written by :func:`save_vae` (safetensors; nothing is unpickled). Every
    metadata field is type-checked and the tensors are matched against the config's shapes
    before the model is allocated; errors name the file and the field."""
    from poseaug_stream.data.motion import MAX_FPS

    path = Path(path)
    if not path.exists():
        raise InputError(path, None, "no such file (expected RUN_DIR/vae.pt from 'poseaug vae train')")
    meta, tensors = read_safetensors(path, CHECKPOINT_FORMAT, "VAE checkpoint")
    version = meta.integer("schema_version", default=CHECKPOINT_SCHEMA_VERSION, lo=1)
    if version > CHECKPOINT_SCHEMA_VERSION:
        raise InputError(path, "schema_version", f"{version} is newer than this toolkit reads ({CHECKPOINT_SCHEMA_VERSION})")
    config = meta.parsed("config", VAEConfig.from_json)
    fps = meta.number("fps", lo=1e-3, hi=MAX_FPS)
    info = meta.json("info", default={}, kind=dict)
    check_module_tensors(path, lambda: MotionVAE(config), tensors)
    model = MotionVAE(config)
    model.load_state_dict(tensors)
    model.eval()
    return LoadedVAE(model, fps, info)
