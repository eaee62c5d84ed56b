"""The study's pretrained motion prior (``[prior]``): read once, described, checked.

A "prior" arm's copies come from a VAE trained elsewhere (e.g. ``models/motion_prior_bandai_ds2.pt``,
trained on Bandai dataset-2, applied to dataset-1 basic sets it never saw: the paper's setting).
Nothing is trained; what the copies depend on is the file's content (its sha256), the sampling
spread and the basic clips.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from poseaug_stream.errors import InputError

FPS_TOLERANCE = 1e-6


@dataclass(frozen=True)
class PriorSettings:
    """The pretrained VAE of the ``vae = "prior"`` arms (``[prior]``).

    Attributes:
        file: its ``vae.pt`` (safetensors, :func:`~poseaug_stream.augment.vae.load_vae`); a
            relative path in the config is relative to the config file.
        latent_scale: its sampling spread (None: the file's ``recommended_latent_scale``, chosen
            on validation data when it was shipped, else ``[generation] latent_scale``).
    """

    file: str
    latent_scale: float | None = None

    def __post_init__(self) -> None:
        from poseaug_stream.augment.vae import MAX_LATENT_SCALE

        if not isinstance(self.file, str) or not self.file:
            raise ValueError(f"file must be a path, got {self.file!r}")
        v = self.latent_scale
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                              or not 0.0 < float(v) <= MAX_LATENT_SCALE):
            raise ValueError(f"latent_scale must be a number in (0, {MAX_LATENT_SCALE:g}], got {v!r}")



def file_sha256(path: str | Path) -> str:
    """The hex sha256 of a file's bytes (errors name the file)."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    except OSError as exc:
        raise InputError(path, None, f"cannot read the prior ({exc.strerror or exc})") from None
    return h.hexdigest()


def describe_prior(settings: PriorSettings, sha256: str, generation_scale: float) -> dict[str, Any]:
    """What the study needs to know of the prior file ``settings.file``:
    frame rate, decoder, the latent scale it samples with and where that came from ("config":
    ``[prior] latent_scale``; "file": the file's ``recommended_latent_scale``, chosen on
    validation data when it was shipped; "generation": ``[generation] latent_scale``)."""
    from poseaug_stream.augment.vae import load_vae

    loaded = load_vae(settings.file)  # safetensors, every field checked; errors name the file
    if settings.latent_scale is not None:
        scale, origin = float(settings.latent_scale), "config"
    elif loaded.info.get("recommended_latent_scale") is None:
        scale, origin = float(generation_scale), "generation"
    else:
        try:
            scale, origin = loaded.recommended_latent_scale(generation_scale), "file"
        except InputError as exc:  # the file's own text: name the file
            raise InputError(settings.file, exc.field, exc.reason) from None
    info = loaded.info
    return {"file": str(Path(settings.file).resolve()), "sha256": sha256, "fps": float(loaded.fps),
            "decoder": loaded.model.config.decoder, "latent_scale": scale, "latent_scale_from": origin,
            "name": str(info.get("name", Path(settings.file).stem))[:200],
            "data": str(info.get("data", ""))[:400]}


def check_prior(info: dict[str, Any], file: str | Path, train_fps: dict[str, float], arm_decoders: dict[str, str]) -> None:
    """The prior fits the study: the basic clips (``train_fps``: id -> frame rate) are at its frame
    rate and every prior arm (``arm_decoders``: name -> decoder) asks for its decoder."""
    for clip, fps in sorted(train_fps.items()):
        if abs(fps - info["fps"]) > FPS_TOLERANCE:
            raise InputError(file, "fps", f"the prior is {info['fps']:g} Hz but basic clip {clip} is {fps:g} Hz")
    for arm, decoder in arm_decoders.items():
        if decoder != info["decoder"]:
            raise InputError(file, "config.decoder", f"the prior has the {info['decoder']!r} decoder but arm "
                             f"{arm!r} asks for {decoder!r} (a prior with that decoder would have to be trained)")
