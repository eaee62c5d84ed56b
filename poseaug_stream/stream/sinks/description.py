"""What a sink receives at ``open()``: a description of the stream it will be written.

Sinks learn the stream from this record, not from the pipeline object: the sensor sites (in
sample order), the nominal rate, the source's protocol and description, what each output
carries, and two read-only views of the run that change while it goes: the counters now
(``live_stats``, for a status display) and the calibration in use (``calibration``, for a
recording's metadata; it changes when a guided calibration ends or at a heading reset).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

#: What every output carries (``PoseOutput`` fields), whatever the model.
BASE_OUTPUTS = ("sample", "bone_ori", "acc_global")


def _no_stats() -> dict:
    return {}


def _no_calibration() -> None:
    return None


@dataclass(frozen=True)
class StreamDescription:
    """The stream a sink will be written.

    Attributes:
        sites: sensor sites in sample order (names of the protocol's site table).
        rate_hz: nominal sample rate, Hz.
        protocol: the source's byte protocol ("poseaug", "bno08x_rvc", ...).
        source: the source's own description (``SourceInfo.as_json()``).
        estimator: the pose model's name, None without one.
        outputs: the :class:`~poseaug_stream.stream.pipeline.PoseOutput` fields that carry data:
            :data:`BASE_OUTPUTS`, plus ``model_input`` for the six TransPose sites and ``pose``
            with a model.
        live_stats: ``() -> dict``, the run's counters now (``Pipeline.live_stats``).
        calibration: ``() -> Calibration | None``, the calibration in use now.
    """

    sites: tuple[str, ...]
    rate_hz: float
    protocol: str = "poseaug"
    source: dict = field(default_factory=dict)
    estimator: str | None = None
    outputs: tuple[str, ...] = BASE_OUTPUTS
    live_stats: Callable[[], dict] = field(default=_no_stats, compare=False, repr=False)
    calibration: Callable[[], Any] = field(default=_no_calibration, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {self.rate_hz}")

    @property
    def num_sensors(self) -> int:
        return len(self.sites)
