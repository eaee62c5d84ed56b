"""The link layer over a real pty: a device that finishes is not a lost link (issue 14, item 8), and
a hostile device_info mid-stream is dropped, logged and counted, keeping the last good one (issue 13)."""

from __future__ import annotations

import errno
import logging
import os
import threading

import pytest

from poseaug_stream.stream.pipeline import Pipeline
from poseaug_stream.stream.sources import ReconnectPolicy, SerialSource, SerialSourceConfig
from poseaug_stream.stream.sources.link import LinkLost, far_end_closed
from tests.stream.test_hostile_device import device_info, imu_frame

pytest.importorskip("serial", reason="package missing: pyserial")


def _run_against_pty(wire: bytes, caplog) -> tuple[SerialSource, dict]:
    """A pipeline on the slave end of a pty; the 'device' writes ``wire`` and then closes the master."""
    master, slave = os.openpty()
    name = os.ttyname(slave)
    os.close(slave)
    src = SerialSource(SerialSourceConfig(name, start_streaming=False,
                                          reconnect=ReconnectPolicy(initial_s=0.05, max_s=0.1)))
    pipe = Pipeline(src, None)

    def device() -> None:
        os.write(master, wire)
        threading.Timer(0.3, os.close, (master,)).start()

    threading.Timer(0.3, device).start()
    with caplog.at_level(logging.INFO, logger="poseaug_stream.stream.sources.link"):
        pipe.run(seconds=1.2)
    return src, pipe.stats_json()


def test_a_device_that_finishes_is_reported_as_finished_not_as_a_lost_link(caplog):
    src, stats = _run_against_pty(b"".join(imu_frame(i) for i in range(5)), caplog)
    assert stats["frames"] == 5 and stats["disconnects"] == 1 and stats["unaccounted"] == 0
    records = [r for r in caplog.records if r.name.endswith("sources.link")]
    assert not [r for r in records if r.levelno >= logging.WARNING], [r.getMessage() for r in records]
    assert any(r.levelno == logging.INFO and "device finished" in r.getMessage() for r in records)


def test_device_info_with_rate_zero_mid_stream_keeps_the_last_good_description(caplog):
    wire = (device_info(0, 100) + b"".join(imu_frame(i) for i in range(1, 4)) + device_info(4, 0)
            + b"".join(imu_frame(i) for i in range(5, 8)) + device_info(8, 0))
    src, stats = _run_against_pty(wire, caplog)
    assert src.info.rate_hz == 100.0 and src.device_info.sample_rate_hz == 100
    assert stats["frames"] == 6 and stats["malformed"] == 2 and stats["dropped"] == 0
    assert stats["malformed_by_field"] == {"device_info.sample_rate_hz": 2} and stats["unaccounted"] == 0
    warned = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING and "malformed" in r.getMessage()]
    assert len(warned) == 1 and "sample_rate_hz 0" in warned[0] and "keeping the last good" in warned[0]


def test_far_end_closed_recognises_eio_through_wrappers():
    import serial

    wrapped = serial.SerialException("read failed")
    wrapped.__cause__ = OSError(errno.EIO, "Input/output error")
    lost = LinkLost("read failed")
    lost.__cause__ = wrapped
    assert far_end_closed(lost)
    assert far_end_closed(LinkLost("read failed: [Errno 5] Input/output error"))  # pyserial keeps only the text
    assert not far_end_closed(LinkLost("port readable but no data: device disconnected"))
    assert not far_end_closed(OSError(errno.ENODEV, "No such device"))
