"""Sinks learn the stream at open(): a StreamDescription, not the pipeline; raw bytes via write_raw."""

from __future__ import annotations

import pytest

from poseaug_stream.stream.pipeline import Pipeline
from poseaug_stream.stream.protocol import SENSOR_SITES, encode_imu_sequence
from poseaug_stream.stream.sinks import CallbackSink, StreamDescription
from poseaug_stream.stream.sinks.base import Sink
from poseaug_stream.stream.sources import ReplaySource
from tests.mocks.pose_estimators import RecurrentDouble
from tests.stream.live_helpers import walk_imu


class Spy(Sink):
    """Keeps what it was opened with, the frame count the live counters showed at each write,
    and every raw chunk."""

    name = "spy"

    def __init__(self):
        super().__init__()
        self.opened_with: list[StreamDescription | None] = []
        self.frames_seen_live: list[int] = []
        self.raw = bytearray()

    def _open(self):
        self.opened_with.append(self.description)

    def _write(self, out):
        self.frames_seen_live.append(self.description.live_stats()["frames"])

    def write_raw(self, data):
        self.raw += data


@pytest.mark.parametrize("with_model", [True, False])
def test_sinks_are_opened_with_the_stream_description(with_model):
    imu = walk_imu(1.0)
    wire = encode_imu_sequence(imu)
    spy = Spy()
    pipe = Pipeline(ReplaySource(wire, speed=0), RecurrentDouble() if with_model else None, sinks=[spy])
    pipe.run()
    (d,) = spy.opened_with
    assert d.sites == SENSOR_SITES and d.num_sensors == 6 and d.rate_hz == imu.fps and d.protocol == "poseaug"
    assert d.source["kind"] == "replay" and d.estimator == (pipe.estimator.name if with_model else None)
    assert d.outputs == ("sample", "bone_ori", "acc_global", "model_input") + (("pose",) if with_model else ())
    assert spy.frames_seen_live == list(range(1, imu.num_frames + 1))  # counters as of each output
    assert d.calibration() is pipe.calibration and d.calibration().method == "identity"
    assert bytes(spy.raw) == wire  # the replay's bytes, through the Sink interface


def test_a_sink_alone_opens_without_a_description_and_ignores_raw_bytes():
    outs = []
    sink = CallbackSink(outs.append)
    with sink:
        assert sink.is_open and sink.description is None
        sink.write_raw(b"\x00\x01")  # the base ignores raw bytes
        sink.write("out")
    assert outs == ["out"] and not sink.is_open


def test_a_description_needs_a_rate():
    with pytest.raises(ValueError, match="rate_hz"):
        StreamDescription(sites=("pelvis",), rate_hz=0.0)
