"""BNO08x UART-RVC and WitMotion adapters: vendor frames -> the same ImuSample records."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from poseaug_stream.body.rotations import euler_to_matrix, matrix_to_quat_wxyz, quat_wxyz_to_matrix
from poseaug_stream.stream.adapters import Bno08xRvcDecoder, WitMotionDecoder, euler_zyx_deg_to_quat_wxyz
from poseaug_stream.stream.protocol.messages import STATUS_ACC_CLIPPED, STATUS_VALID, encode_message

G = 9.80665


def rvc_frame(index: int, ypr_cdeg: tuple[int, int, int], acc_mg: tuple[int, int, int]) -> bytes:
    body = struct.pack("<B3h3hBBB", index & 0xFF, *ypr_cdeg, *acc_mg, 0, 0, 0)
    return b"\xaa\xaa" + body + bytes([sum(body) & 0xFF])


def wit_packet(kind: int, values: tuple[int, int, int, int]) -> bytes:
    head = bytes([0x55, kind]) + struct.pack("<4h", *values)
    return head + bytes([sum(head) & 0xFF])


@pytest.mark.parametrize("ypr", [(30.0, -20.0, 70.0), (-170.0, 85.0, -5.0), (0.0, 0.0, 0.0)])
def test_euler_convention_matches_rotations_module(ypr):
    q = euler_zyx_deg_to_quat_wxyz(*ypr)
    ref = matrix_to_quat_wxyz(euler_to_matrix(np.radians(ypr), "ZYX"))
    assert np.allclose(q, ref, atol=1e-12)


def test_rvc_frame_decoding_and_chunking():
    frames = [rvc_frame(i, (3000, -2000, 7000), (12, -5, 1000)) for i in range(5)]
    assert all(len(f) == 19 for f in frames)
    data = b"\x01\xaa\x02" + b"".join(frames)  # junk, including a lone 0xAA, before the first header
    dec = Bno08xRvcDecoder(site_id=4)
    out = dec.feed(data)
    assert len(out) == 5 and dec.stats.bytes_discarded == 3 and dec.stats.crc_errors == 0
    s = out[0]
    assert s.site_ids.tolist() == [4] and s.gyro_rad_s is None and s.status.tolist() == [STATUS_VALID]
    assert np.allclose(s.quat_wxyz[0], euler_zyx_deg_to_quat_wxyz(30.0, -20.0, 70.0))
    assert np.allclose(s.acc_m_s2[0], np.array([12, -5, 1000]) * 1e-3 * G)
    assert [f.timestamp_us for f in out] == [0, 10000, 20000, 30000, 40000]
    byte_by_byte = Bno08xRvcDecoder(site_id=4)
    got = [x for b in data for x in byte_by_byte.feed(bytes([b]))]
    assert [encode_message(x) for x in got] == [encode_message(x) for x in out]
    assert encode_message(s)  # the records are ready for our own wire


def test_rvc_checksum_errors_and_index_gaps():
    good = [rvc_frame(i, (0, 0, 0), (0, 0, 1000)) for i in (250, 251, 254, 255, 1)]  # 252, 253 and 0 lost
    bad = bytearray(rvc_frame(252, (0, 0, 0), (0, 0, 1000)))
    bad[10] ^= 0xFF
    dec = Bno08xRvcDecoder()
    out = dec.feed(good[0] + good[1] + bytes(bad) + good[2] + good[3] + good[4])
    assert [s.seq for s in out] == [0, 1, 4, 5, 7]
    assert dec.stats.crc_errors == 1 and dec.stats.dropped_frames == 3
    assert out[-1].time_us == 70000


def test_rvc_linear_acceleration_gets_gravity_back():
    frame = rvc_frame(0, (4500, 0, 9000), (0, 0, 0))  # yaw 45, roll 90, at rest, no linear acceleration
    s = Bno08xRvcDecoder(acc_includes_gravity=False).feed(frame)[0]
    r = quat_wxyz_to_matrix(s.quat_wxyz[0])
    assert np.allclose(r @ s.acc_m_s2[0], [0.0, 0.0, G], atol=1e-9)  # specific force points up in the world
    assert np.allclose(s.acc_m_s2[0], [0.0, G, 0.0], atol=1e-9)


def test_witmotion_euler_sample():
    data = (wit_packet(0x51, (2048, -1024, 32767, 2500))      # 1 g, -0.5 g, clipped
            + wit_packet(0x52, (16384, 0, -16384, 0))       # +-1000 deg/s
            + wit_packet(0x54, (1, 2, 3, 4))                # magnetometer: ignored
            + wit_packet(0x53, (16384, -8192, 4096, 0)))    # roll 90, pitch -45, yaw 22.5
    dec = WitMotionDecoder(site_id=5, rate_hz=200.0)
    out = dec.feed(b"\x55\x00" + data)  # a false header before the packets
    assert len(out) == 1 and dec.stats.crc_errors == 1 and dec.stats.frames_seen - dec.stats.crc_errors == 4
    s = out[0]
    assert np.allclose(s.acc_m_s2[0], np.array([2048, -1024, 32767]) / 32768 * 16 * G)
    assert np.allclose(s.gyro_rad_s[0], np.radians([1000.0, 0.0, -1000.0]))
    assert np.allclose(s.quat_wxyz[0], euler_zyx_deg_to_quat_wxyz(22.5, -45.0, 90.0))
    assert s.status.tolist() == [STATUS_VALID | STATUS_ACC_CLIPPED]
    assert dec.packets_by_type == {0x51: 1, 0x52: 1, 0x53: 1, 0x54: 1}
    # the next sample starts clean, is timed from the rate, and needs an acceleration packet first
    out = dec.feed(wit_packet(0x53, (0, 0, 0, 0)) + wit_packet(0x51, (0, 0, 2048, 0)) + wit_packet(0x53, (0, 0, 0, 0)))
    assert len(out) == 1 and dec.stats.incomplete == 1
    assert out[0].status.tolist() == [STATUS_VALID] and out[0].gyro_rad_s is None
    assert (out[0].seq, out[0].timestamp_us) == (1, 5000)


def test_witmotion_quaternion_mode_and_time_packet():
    q = np.array([0.5, 0.5, -0.5, 0.5])
    raw = tuple(int(v) for v in np.rint(q * 32768).clip(-32768, 32767))
    time_pkt = bytes([0x55, 0x50, 24, 5, 17, 12, 30, 15, 0xF4, 0x01])  # 2024-05-17 12:30:15.500
    time_pkt += bytes([sum(time_pkt) & 0xFF])
    dec = WitMotionDecoder(orientation="quaternion")
    out = dec.feed(time_pkt + wit_packet(0x51, (0, 0, 2048, 0)) + wit_packet(0x53, (1, 2, 3, 0))
                   + wit_packet(0x59, raw))
    assert len(out) == 1
    assert np.allclose(out[0].quat_wxyz[0], q, atol=1e-4)
    t_us = ((12 * 60 + 30) * 60 + 15) * 1_000_000 + 500_000
    assert out[0].timestamp_us == t_us & 0xFFFFFFFF == out[0].time_us  # unwrapped from the first: the same
    with pytest.raises(ValueError):
        WitMotionDecoder(orientation="matrix")


def test_adapters_never_raise_on_noise():
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 256, 20000, dtype=np.uint8).tobytes()
    noise += b"\xaa\xaa\x55" * 50
    for dec in (Bno08xRvcDecoder(), WitMotionDecoder(), WitMotionDecoder(orientation="quaternion")):
        for i in range(0, len(noise), 333):
            dec.feed(noise[i:i + 333])
        assert dec.stats.bytes_in == len(noise)
        assert len(dec._buf) < 19
