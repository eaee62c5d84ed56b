"""The TransPose architecture as plain data: its five stages and :class:`TransPoseConfig`.

Torch-free, so the live side (the ONNX runtime of :mod:`poseaug_stream.stream.onnx_runtime`)
reads a model's config without the training stack; :mod:`poseaug_stream.mocap.model` builds the
network from the same records and re-exports them.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from poseaug_stream.imu.transpose_input import INPUT_SIZE
from poseaug_stream.body.joint_sets import NUM_FULL, NUM_LEAF, NUM_REDUCED

VARIANTS = ("online", "offline")
# Sizes a config may claim: 16x the paper's largest hidden size (an LSTM stage of 4096 is
# ~0.5 GB of weights) and 4x its layers. A file claiming more is hostile or damaged, and is
# refused before anything is allocated (a hidden size of 2**20 asked for 17 TB).
MAX_HIDDEN = 4096
MAX_LAYERS = 8


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_)) \
        and bool(np.isfinite(v))


@dataclass(frozen=True)
class StageSpec:
    """One stage: its name, which joint estimate it reads besides the imu, its output size."""

    name: str
    reads: str | None  # None: imu only; "leaf" / "full": that stage's positions + imu
    out_features: int
    unidirectional: bool = False  # True: unidirectional in both variants (Trans-B2)

    @property
    def in_features(self) -> int:
        return INPUT_SIZE + {None: 0, "leaf": 3 * NUM_LEAF, "full": 3 * NUM_FULL}[self.reads]


STAGES: tuple[StageSpec, ...] = (
    StageSpec("pose_s1", None, 3 * NUM_LEAF),
    StageSpec("pose_s2", "leaf", 3 * NUM_FULL),
    StageSpec("pose_s3", "full", 6 * NUM_REDUCED),
    StageSpec("tran_b1", "leaf", 2),
    StageSpec("tran_b2", "full", 3, unidirectional=True),
)
STAGE_NAMES: tuple[str, ...] = tuple(s.name for s in STAGES)


@dataclass(frozen=True)
class TransPoseConfig:
    """Architecture and the constants of the translation fusion.

    Attributes:
        variant: "online" (unidirectional, stateful, zero look-ahead) or "offline" (bidirectional).
        hidden: hidden sizes of pose_s1, pose_s2, pose_s3, tran_b1, tran_b2 (the paper's 256/64/128/64/256).
        num_layers: LSTM layers per stage (2 in the paper).
        dropout: dropout on each stage's input while training (TransPose's RNN: 0.2).
        prob_threshold: contact probabilities below the first value trust Trans-B2 fully, above the
            second Trans-B1 fully, linear between (TransPose: 0.5, 0.9).
        gravity_velocity: metres per frame added to Trans-B1's vertical velocity (TransPose: -0.018),
            so a body the feet do not hold up sinks until the floor stops it.
        vel_scale: Trans-B2's output is velocity (m/s) / vel_scale (TransPose: 3, keeps it near unit range).
        fps: the frame rate the model runs at (60 Hz, that of its training data).
    """

    variant: str = "online"
    hidden: tuple[int, int, int, int, int] = (256, 64, 128, 64, 256)
    num_layers: int = 2
    dropout: float = 0.2
    prob_threshold: tuple[float, float] = (0.5, 0.9)
    gravity_velocity: float = -0.018
    vel_scale: float = 3.0
    fps: float = 60.0

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        if isinstance(self.hidden, (str, bytes)) or not hasattr(self.hidden, "__len__") \
                or len(self.hidden) != len(STAGES) or not all(_is_int(h) and 1 <= h <= MAX_HIDDEN for h in self.hidden):
            raise ValueError(f"hidden must be {len(STAGES)} sizes in [1, {MAX_HIDDEN}] ({', '.join(STAGE_NAMES)}), "
                             f"got {str(self.hidden)[:80]}")
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        if not (_is_int(self.num_layers) and 1 <= self.num_layers <= MAX_LAYERS):
            raise ValueError(f"num_layers must be an integer in [1, {MAX_LAYERS}], got {str(self.num_layers)[:40]}")
        for name in ("dropout", "gravity_velocity", "vel_scale", "fps"):
            if not _is_number(getattr(self, name)):
                raise ValueError(f"{name} must be a finite number, got {str(getattr(self, name))[:40]}")
        if not (0.0 <= self.dropout < 1.0):
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")
        pt = self.prob_threshold
        if isinstance(pt, (str, bytes)) or not hasattr(pt, "__len__") or len(pt) != 2 or not all(map(_is_number, pt)):
            raise ValueError(f"prob_threshold must be two numbers, got {str(pt)[:40]}")
        lo, hi = (float(v) for v in pt)
        if not (0.0 <= lo < hi <= 1.0):
            raise ValueError(f"prob_threshold must be 0 <= lo < hi <= 1, got {self.prob_threshold}")
        object.__setattr__(self, "prob_threshold", (lo, hi))
        if not (self.vel_scale > 0 and self.fps > 0):
            raise ValueError(f"vel_scale and fps must be positive, got {self.vel_scale}, {self.fps}")

    def bidirectional(self, spec: StageSpec) -> bool:
        return self.variant == "offline" and not spec.unidirectional

    def as_json(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_json(cls, data: dict[str, Any] | str) -> "TransPoseConfig":
        """A config from its JSON object (or text); ValueError names a bad field. Unknown keys
        are ignored (files from newer versions); every known one is type- and size-checked."""
        d = json.loads(data) if isinstance(data, str) else data
        if not isinstance(d, dict):
            raise ValueError(f"config must be a JSON object, got {type(d).__name__}")
        names = cls.__dataclass_fields__
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k in names})
