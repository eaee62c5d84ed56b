"""Every byte decoder a link can carry (ours and the adapters') behind one interface:
``feed(bytes) -> frames``, ``reset()``, ``stats`` (one DecoderStats), never raising."""

from __future__ import annotations

import numpy as np
import pytest

from poseaug_stream.errors import InputError
from poseaug_stream.stream.protocol import Decoder, DecoderStats, ImuSample
from poseaug_stream.stream.protocol.synthetic import synthetic_imu
from poseaug_stream.stream.protocol_table import PROTOCOL_TABLE, describe, make_decoder
from tests.stream.test_protocol_adapters import rvc_frame, wit_packet


def valid_frames(protocol: str, n: int = 5) -> list[bytes]:
    """``n`` one-sensor samples in ``protocol``'s bytes, one entry per sample."""
    if protocol == "poseaug":
        return synthetic_imu(n, n_sensors=1, gyro=False).wire_frames()
    if protocol == "bno08x_rvc":
        return [rvc_frame(i, (3000, -2000, 7000), (12, -5, 1000)) for i in range(n)]
    if protocol == "witmotion":  # acceleration then angles; no 0x55 inside the values
        return [wit_packet(0x51, (2048, -1024, 16000, 0)) + wit_packet(0x53, (16384, -8192, 4096 + i, 0))
                for i in range(n)]
    raise AssertionError(protocol)


def corrupt_last_byte(frame: bytes) -> bytes:
    """Flip the checksum's bits (our protocol: the byte before the delimiter, inside the CRC)."""
    k = len(frame) - (2 if frame.endswith(b"\x00") else 1)
    return frame[:k] + bytes([frame[k] ^ 0x5A]) + frame[k + 1:]


@pytest.mark.parametrize("protocol", list(PROTOCOL_TABLE))
def test_valid_frames_in_any_chunking(protocol):
    dec = make_decoder(protocol, site_id=2)
    assert isinstance(dec, Decoder) and type(dec.stats) is DecoderStats
    data = b"".join(valid_frames(protocol))
    out = [f for i in range(len(data)) for f in dec.feed(data[i:i + 1])]
    assert len(out) == 5 and all(isinstance(f, ImuSample) and f.num_sensors == 1 for f in out)
    assert all(np.isclose(np.linalg.norm(f.quat_wxyz[0]), 1.0, atol=1e-3) for f in out)
    st = dec.stats
    assert (st.bytes_in, st.frames, st.crc_errors, st.frames_by_type) == (len(data), 5, 0, {"imu_sample": 5})
    assert dec.pending_bytes == 0


@pytest.mark.parametrize("protocol", list(PROTOCOL_TABLE))
def test_garbage_never_raises_and_reset_forgets_the_partial_frame(protocol):
    dec = make_decoder(protocol)
    garbage = np.random.default_rng(7).integers(1, 256, 3000, dtype=np.uint8).tobytes()  # no delimiter
    assert dec.feed(garbage) == [] and dec.stats.frames == 0 and dec.stats.bytes_in == 3000
    first = valid_frames(protocol, 1)[0]
    dec.feed(first[:len(first) // 2])  # half a frame, then the link is reopened
    dec.reset()
    assert dec.pending_bytes == 0
    data = b"".join(valid_frames(protocol))
    out = dec.feed(data)
    assert len(out) == 5 and dec.stats.frames == 5  # the half frame did not swallow the next one
    assert dec.stats.bytes_in == 3000 + len(first) // 2 + len(data)  # counters kept over reset


@pytest.mark.parametrize("protocol", list(PROTOCOL_TABLE))
def test_a_bad_checksum_costs_one_sample_and_is_counted(protocol):
    frames = valid_frames(protocol)
    frames[2] = corrupt_last_byte(frames[2])
    dec = make_decoder(protocol)
    out = dec.feed(b"".join(frames))
    assert len(out) == 4 and dec.stats.crc_errors == 1 and dec.stats.frames == 4
    assert dec.stats.frames_seen >= 5  # every candidate frame is seen once, the bad one included


def test_the_table_describes_each_protocol_once_and_by_either_spelling():
    assert [d.cli_name for d in PROTOCOL_TABLE.values()] == ["poseaug", "bno08x-rvc", "witmotion"]
    assert describe("bno08x-rvc") is describe("bno08x_rvc") is PROTOCOL_TABLE["bno08x_rvc"]
    rvc, ours = describe("bno08x_rvc"), describe("poseaug")
    assert (rvc.rate_hz, rvc.baud, rvc.sensors_per_frame, rvc.commands) == (100.0, 115200, 1, False)
    assert (ours.baud, ours.sensors_per_frame, ours.commands, ours.max_rate_hz) == (921600, None, True, 1000.0)
    with pytest.raises(InputError, match="protocol"):
        describe("nmea")
