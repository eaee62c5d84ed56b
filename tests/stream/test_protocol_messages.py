"""Message layouts, fixed-point scales, versioning rules and the ImuSequence helpers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from poseaug_stream.errors import InputError
from poseaug_stream.stream.protocol import framing, layout
from poseaug_stream.stream.protocol import messages as m
from poseaug_stream.stream.protocol.capture import (decode_capture, encode_imu_sequence, encode_imu_sequence_frame,
                                                    imu_sample_from_sequence)


def imu_sample(n: int = 6, gyro: bool = True, seq: int = 7, ts: int = 123456) -> m.ImuSample:
    rng = np.random.default_rng(n)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return m.ImuSample(seq=seq, timestamp_us=ts, site_ids=np.arange(n, dtype=np.uint8), quat_wxyz=q,
                       acc_m_s2=rng.normal(scale=5, size=(n, 3)), gyro_rad_s=rng.normal(size=(n, 3)) if gyro else None)


def test_site_table_order_and_ids():
    assert m.SENSOR_SITES == ("left_forearm", "right_forearm", "left_lower_leg", "right_lower_leg", "head", "pelvis")
    assert [m.SITE_IDS[s] for s in m.SENSOR_SITES] == [0, 1, 2, 3, 4, 5]
    assert m.SITE_UNASSIGNED == 255
    assert m.site_name(9) == "site_9"
    with pytest.raises(InputError):
        m.sites_to_ids(["left_forearm", "tail"])


def test_message_ids_and_status_bits():
    assert (m.MsgType.IMU_SAMPLE, m.MsgType.DEVICE_INFO, m.MsgType.STATUS, m.MsgType.ACK) == (1, 2, 3, 4)
    assert [int(t) for t in (m.MsgType.CMD_START, m.MsgType.CMD_STOP, m.MsgType.CMD_SET_RATE,
                              m.MsgType.CMD_IDENTIFY, m.MsgType.CMD_GET_INFO)] == [0x10, 0x11, 0x12, 0x13, 0x14]
    assert (m.STATUS_VALID, m.STATUS_STALE, m.STATUS_ACC_CLIPPED, m.STATUS_GYRO_CLIPPED) == (1, 2, 4, 8)
    assert (m.STATUS_ACCURACY_MASK, m.STATUS_ACCURACY_SHIFT, m.STATUS_MAG_DISTURBED) == (0x30, 4, 0x40)


@pytest.mark.parametrize("n,gyro,wire_len", [(6, True, 146), (6, False, 110), (8, True, 190), (1, False, 30)])
def test_imu_frame_sizes(n, gyro, wire_len):
    wire = m.encode_message(imu_sample(n, gyro))
    # header 8 + (2 + n * (16 | 22)) + CRC 2 + COBS 1 + delimiter 1
    assert len(wire) == wire_len == 8 + 2 + n * (22 if gyro else 16) + 2 + 2
    assert len(wire) <= framing.MAX_WIRE_LEN == 256


def test_fixed_point_scales():
    assert (m.QUAT_LSB_PER_UNIT, m.ACC_LSB_PER_M_S2, m.GYRO_LSB_PER_RAD_S) == (16384, 200, 512)
    q, clip = m.quantize(np.array([1.0, -1.0, 0.5, 1 / 16384]), m.QUAT_LSB_PER_UNIT)
    assert q.tolist() == [16384, -16384, 8192, 1] and not clip.any()
    a, clip = m.quantize(np.array([9.80665, 16 * 9.80665, -16 * 9.80665, 20 * 9.80665]), m.ACC_LSB_PER_M_S2)
    assert a.tolist() == [1961, 31381, -31381, 32767]       # +-16 g fits, 20 g saturates
    assert clip.tolist() == [False, False, False, True]
    g, clip = m.quantize(np.radians([2000.0, -2000.0, 1.0]), m.GYRO_LSB_PER_RAD_S)
    assert g.tolist() == [17872, -17872, 9] and not clip.any()  # +-2000 deg/s fits


def test_imu_round_trip_within_half_lsb_and_clip_bits():
    s = imu_sample()
    s.acc_m_s2[2] = [300.0, 0.0, 0.0]   # beyond +-163.8 m/s^2
    s.gyro_rad_s[4] = [0.0, -80.0, 0.0]  # beyond +-64 rad/s
    back = m.parse_frame(m.message_frame(s))
    assert isinstance(back, m.ImuSample)
    assert (back.seq, back.timestamp_us, back.num_sensors) == (7, 123456, 6)
    assert np.abs(back.quat_wxyz - s.quat_wxyz).max() <= 0.5 / 16384
    ok = np.ones(6, bool)
    ok[2] = False
    assert np.abs(back.acc_m_s2 - s.acc_m_s2)[ok].max() <= 0.5 / 200 + 1e-12
    assert back.acc_m_s2[2, 0] == pytest.approx(32767 / 200)
    assert back.gyro_rad_s[4, 1] == pytest.approx(-32768 / 512)
    assert back.status.tolist() == [1, 1, 1 | 4, 1, 1 | 8, 1]
    # decoded values re-encode to the same bytes
    assert m.encode_message(back) == m.encode_message(s)


def test_other_messages_round_trip():
    msgs = [
        m.DeviceInfo(seq=1, timestamp_us=2, fw_major=1, fw_minor=2, fw_patch=3, sample_rate_hz=60, max_rate_hz=400,
                     acc_range_g=16, flags=m.DEVICE_FLAG_HAS_GYRO, gyro_range_dps=2000, device_id=0xC0FFEE42,
                     site_ids=(0, 1, 2, 3, 4, 5)),
        m.Status(seq=3, timestamp_us=4, battery_mv=3987, battery_pct=87, flags=1, uptime_s=0x01020304, i2c_errors=3,
                 sensor_resets=1, tx_dropped=0, rx_crc_errors=2, rx_framing_errors=65535),
        m.Ack(seq=5, timestamp_us=6, acked_type=m.MsgType.CMD_START, result=m.AckResult.OK, acked_seq=0x1234),
        m.Command(seq=7, timestamp_us=8, kind=m.MsgType.CMD_SET_RATE, rate_hz=100),
        m.Command(seq=9, timestamp_us=10, kind=m.MsgType.CMD_IDENTIFY, duration_ms=1500),
        m.Command(seq=11, timestamp_us=12, kind=m.MsgType.CMD_START),
    ]
    payload_lens = [22, 18, 4, 2, 2, 0]
    for msg, n in zip(msgs, payload_lens):
        assert len(m.encode_payload(msg)) == n
        back = m.parse_frame(m.message_frame(msg))
        assert back == msg
    info = m.parse_frame(m.message_frame(msgs[0]))
    assert info.sensor_count == 6 and info.has_gyro and info.sites[5] == "pelvis" and info.protocol_minor == 0


def test_versioning_rules():
    s = imu_sample(2)
    payload = m.encode_payload(s)
    # newer minor version with appended bytes: decoded with the v1 layout
    newer = m.parse_frame(framing.build_frame(1, 1, 0, payload + b"\x01\x02\x03", version=0x13))
    assert isinstance(newer, m.ImuSample) and newer.num_sensors == 2
    assert m.encode_payload(newer) == payload
    # unknown type: passed on, not an error
    unk = m.parse_frame(framing.build_frame(0x7E, 2, 0, b"abc"))
    assert isinstance(unk, m.UnknownFrame) and (unk.msg_type, unk.payload, unk.version) == (0x7E, b"abc", 0x10)
    assert m.encode_message(unk) == framing.encode_frame(0x7E, 2, 0, b"abc")
    # another major version: rejected
    with pytest.raises(m.FrameError) as exc:
        m.parse_frame(framing.build_frame(1, 3, 0, payload, version=0x20))
    assert exc.value.kind == "version"
    # too short for its type, and too many sensors
    for bad in (payload[:-1], bytes([9, 0]) + bytes(9 * 16), b"\x01"):
        with pytest.raises(m.FrameError) as exc:
            m.parse_frame(framing.build_frame(1, 4, 0, bad))
        assert exc.value.kind == "malformed"
    with pytest.raises(m.FrameError) as exc:
        m.parse_frame(framing.build_frame(1, 4, 0, payload)[:-1] + b"\x00")
    assert exc.value.kind == "crc"


def test_encoder_rejects_bad_samples():
    s = imu_sample()
    with pytest.raises(InputError):
        m.encode_message(dataclasses.replace(s, quat_wxyz=s.quat_wxyz[:, :3]))
    bad = s.acc_m_s2.copy()
    bad[0, 0] = np.nan
    with pytest.raises(InputError):
        m.encode_message(dataclasses.replace(s, acc_m_s2=bad))
    with pytest.raises(InputError):
        m.encode_message(imu_sample(9))


def test_dataclasses_cover_the_schema_fields():
    """The Python records carry every schema field (count fields are derived), so they cannot drift."""
    cls = {"device_info": m.DeviceInfo, "status": m.Status, "ack": m.Ack}
    for name, c in cls.items():
        spec = layout.MESSAGES[name]
        counts = {cnt for _, _, cnt, _ in spec["fields"] if isinstance(cnt, str)}
        schema = {f for f, _, _, _ in spec["fields"]} - counts
        assert schema <= {f.name for f in dataclasses.fields(c)}, name
    rec_fields = {f for f, *_ in layout.MESSAGES["imu_sample"]["repeat"]["fields"]}
    rec_fields |= {f for f, *_ in layout.MESSAGES["imu_sample"]["repeat"]["optional"]}
    assert rec_fields == {"site_id", "status", "quat_wxyz", "acc_m_s2", "gyro_rad_s"}
    assert m.IMU_DTYPES[True].itemsize == 22 and m.IMU_DTYPES[False].itemsize == 16


def make_sequence(frame: str = "sensor", t: int = 30):
    from poseaug_stream.body.rotations import axis_angle_to_matrix
    from poseaug_stream.data.imu_sequence import ImuSequence

    rng = np.random.default_rng(5)
    ori = axis_angle_to_matrix(rng.normal(scale=1.0, size=(t, 6, 3)))
    return ImuSequence(ori=ori, acc_m_s2=rng.normal(scale=4, size=(t, 6, 3)), fps=60.0, frame=frame,
                       sites=m.SENSOR_SITES, gyro_rad_s=rng.normal(size=(t, 6, 3)), name="synthetic")


def test_imu_sequence_to_wire_and_back():
    from poseaug_stream.body.rotations import angle_between

    imu = make_sequence()
    data = encode_imu_sequence(imu, start_seq=65530, start_timestamp_us=2**32 - 30000)
    assert len(data) == 30 * 146
    cap = decode_capture(data)
    assert cap.num_frames == 30 and cap.stats.seq_wraps == 1 and cap.stats.timestamp_wraps == 1
    back = cap.to_imu_sequence()
    assert back.frame == "sensor" and back.sites == m.SENSOR_SITES
    assert back.fps == pytest.approx(60.0, rel=1e-3)
    assert np.allclose(back.timestamps_s, np.arange(30) / 60.0, atol=1e-6)
    assert angle_between(back.ori, imu.ori).max() < 2e-4    # Q14 orientation error, radians
    assert np.abs(back.acc_m_s2 - imu.acc_m_s2).max() <= 0.0025 + 1e-12
    assert np.abs(back.gyro_rad_s - imu.gyro_rad_s).max() <= 0.5 / 512 + 1e-12
    # one frame at a time (the mock device path) gives the same bytes
    one = m.encode_message(imu_sample_from_sequence(imu, 3, seq=65533, timestamp_us=(2**32 - 30000 + 50000)))
    assert one == data[3 * 146:4 * 146]
    assert encode_imu_sequence_frame(imu, 29, seq=(65530 + 29) & 0xFFFF,
                                     timestamp_us=2**32 - 30000 + round(29e6 / 60)) == data[29 * 146:]


def test_imu_sequence_must_be_sensor_frame():
    with pytest.raises(InputError, match="frame"):
        encode_imu_sequence(make_sequence(frame="global"))
