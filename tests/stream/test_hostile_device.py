"""A hostile device (issue 13): valid-CRC nonsense must never stop the live loop or skew its counters.

Each defect of the issue is one case here; then valid-CRC frames with every field mutated go
through the streaming decoder, the vectorised decoder and the whole Pipeline (replay source),
with no exception and the accounting identity of the stats JSON holding (docs: PROTOCOL.md
section 2, "Accounting"):

    frames_seen = frames + bad_samples + late_samples + layout_errors + other_frames
                  + commands_ignored + malformed + duplicates + version_errors
                  + crc_errors + cobs_errors + length_errors + frames_pending
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from poseaug_stream.stream.pipeline import IDENTITY_TERMS, Pipeline, unaccounted_frames
from poseaug_stream.stream.protocol.capture import decode_capture
from poseaug_stream.stream.protocol.decoder import StreamDecoder
from poseaug_stream.stream.protocol.framing import VERSION_BYTE, encode_frame
from poseaug_stream.stream.protocol.messages import (DeviceInfo, MalformedFrame, MsgType, encode_message,
                                                     imu_payload_raw)
from poseaug_stream.stream.sources import ReplaySource

PERIOD_US = 16667
SITES6 = np.arange(6, dtype=np.uint8)
FUZZ = settings(derandomize=True, database=None, max_examples=120, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def imu_frame(seq: int, ts: int | None = None, quat=None, sites=SITES6, gyro: bool = False) -> bytes:
    """One valid-CRC imu_sample: identity quaternions (Q14) and gravity on y unless given."""
    n = len(sites)
    q = np.zeros((n, 4), np.int16)
    q[:, 0] = 16384
    if quat is not None:
        q = np.asarray(quat, np.int16).reshape(n, 4)
    a = np.zeros((n, 3), np.int16)
    a[:, 1] = 1961
    g = np.zeros((n, 3), np.int16) if gyro else None
    payload = imu_payload_raw(np.asarray(sites, np.uint8), np.ones(n, np.uint8), q, a, g)
    return encode_frame(MsgType.IMU_SAMPLE, seq, seq * PERIOD_US if ts is None else ts, payload)


def device_info(seq: int, rate_hz: int, max_rate_hz: int = 400, sites=tuple(range(6))) -> bytes:
    return encode_message(DeviceInfo(seq=seq, timestamp_us=seq * PERIOD_US, fw_major=1, fw_minor=0, fw_patch=0,
                                     sample_rate_hz=rate_hz, max_rate_hz=max_rate_hz, acc_range_g=16, flags=0,
                                     gyro_range_dps=2000, device_id=7, site_ids=tuple(sites)))


def run_pipeline(wire: bytes, **kw) -> tuple[Pipeline, dict]:
    pipe = Pipeline(ReplaySource(wire, speed=0), None, **kw)
    pipe.run()
    stats = pipe.stats_json()
    assert stats["unaccounted"] == 0 == unaccounted_frames(stats), {k: stats[k] for k in IDENTITY_TERMS}
    return pipe, stats


def decoder_identity(stats) -> int:
    s = stats
    return s.frames_seen - (s.frames + s.malformed + s.duplicates + s.version_errors + s.crc_errors
                            + s.cobs_errors + s.length_errors)


def both_decoders(wire: bytes):
    """Streaming and vectorised results of ``wire``; asserts they agree (frames and counters)."""
    dec = StreamDecoder()
    out = [f for f in dec.feed(wire) if not isinstance(f, MalformedFrame)]
    cap = decode_capture(wire)
    assert cap.stats.as_dict() == dec.stats.as_dict()
    assert decoder_identity(dec.stats) == 0
    return out, dec.stats, cap


# ------------------------------------------------------------------------ the defects of the issue


def test_zero_quaternion_is_a_counted_missing_sample():
    quat = np.tile([16384, 0, 0, 0], (6, 1))
    quat[2] = 0
    wire = imu_frame(0) + imu_frame(1, quat=quat) + imu_frame(2)
    pipe, stats = run_pipeline(wire)
    assert stats["frames"] == 2 and stats["bad_samples"] == 1
    assert stats["bad_quaternions"] == {"left_lower_leg": 1}
    # handled as a missing sample: the gap policy fills its time slot, marked filled
    assert stats["poses"] == 3 and stats["filled"] == 1 and stats["dropped"] == 0


def test_far_from_unit_quaternions_are_rejected_and_near_unit_ones_kept():
    far = np.tile([16384, 0, 0, 0], (6, 1))
    far[0] = (30000, 30000, 30000, 30000)  # norm 3.7: not an orientation
    near = np.tile([16500, 0, 0, 0], (6, 1))  # norm 1.007: fixed-point fusion slack
    outs = []
    from poseaug_stream.stream.sinks import CallbackSink

    pipe = Pipeline(ReplaySource(imu_frame(0, quat=near) + imu_frame(1, quat=far), speed=0), None,
                    sinks=[CallbackSink(outs.append)])
    pipe.run()
    stats = pipe.stats_json()
    assert stats["bad_quaternions"] == {"left_forearm": 1} and stats["frames"] == 1
    # kept as received (recordings hold what the device sent); the orientation is a rotation
    np.testing.assert_array_equal(outs[0].sample.quat_wxyz[:, 0], 16500 / 16384)
    np.testing.assert_allclose(outs[0].bone_ori @ np.swapaxes(outs[0].bone_ori, -1, -2), np.tile(np.eye(3), (6, 1, 1)),
                               atol=1e-12)


def test_zero_quaternion_replay_through_the_cli(tmp_path):
    quat = np.tile([16384, 0, 0, 0], (6, 1))
    quat[2] = 0
    cap = tmp_path / "zero.bin"
    cap.write_bytes(imu_frame(0) + imu_frame(1, quat=quat))
    out = tmp_path / "stats.json"
    r = subprocess.run([sys.executable, "-m", "poseaug_stream.cli", "stream", "--replay", str(cap), "--speed", "0",
                        "--quiet", "--model", "off", "--stats-json", str(out)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    stats = json.loads(out.read_text())
    assert stats["bad_quaternions"] == {"left_lower_leg": 1} and stats["frames"] == 1


@pytest.mark.parametrize("first_good", [False, True])
def test_device_info_with_rate_zero_is_rejected_keeping_the_last_good(first_good):
    head = device_info(0, 100) if first_good else b""
    wire = head + device_info(1, 0) + b"".join(imu_frame(i) for i in range(2, 6))
    out, stats, _ = both_decoders(wire)
    assert stats.malformed == 1 and stats.malformed_by_field == {"device_info.sample_rate_hz": 1}
    assert [type(f).__name__ for f in out] == ["DeviceInfo"] * first_good + ["ImuSample"] * 4
    src = ReplaySource(wire, speed=0)
    assert src.info.rate_hz == (100.0 if first_good else 60.0)
    _, js = run_pipeline(wire)
    assert js["malformed"] == 1 and js["frames"] == 4 and js["dropped"] == 0


def test_out_of_range_device_descriptions():
    cases = {"device_info.sensor_count": device_info(0, 60, sites=()),
             "device_info.max_rate_hz": device_info(0, 60, max_rate_hz=5000),
             "device_info.sample_rate_hz": device_info(0, 500, max_rate_hz=400)}
    for name, wire in cases.items():
        out, stats, _ = both_decoders(wire)
        assert out == [] and stats.malformed_by_field == {name: 1}, name


def test_sensor_count_zero_is_malformed_in_both_decoders(tmp_path):
    frame = encode_frame(MsgType.IMU_SAMPLE, 0, 0, bytes([0, 0]))
    assert len(frame) == 14
    out, stats, cap = both_decoders(frame)
    assert out == [] and stats.malformed == 1 and stats.malformed_by_field == {"imu_sample.sensor_count": 1}
    assert cap.num_frames == 0
    f = tmp_path / "count0.bin"
    f.write_bytes(frame)
    for extra in ([], ["--streaming"]):
        r = subprocess.run([sys.executable, "-m", "poseaug_stream.cli", "protocol", "decode", str(f), "--json",
                            *extra], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        info = json.loads(r.stdout)
        assert info["malformed"] == 1 and info["imu_frames"] == 0 and info["frames"] == 0


def test_nine_sensors_is_malformed_in_both_decoders():
    payload = bytes([9, 0]) + bytes(9 * 16)
    out, stats, _ = both_decoders(encode_frame(MsgType.IMU_SAMPLE, 0, 0, payload))
    assert out == [] and stats.malformed_by_field == {"imu_sample.sensor_count": 1}


def test_duplicates_dropped_by_the_decoder_are_reported():
    _, stats = run_pipeline(imu_frame(0) * 5000)
    assert stats["frames"] == 1 and stats["duplicates"] == 4999 and stats["frames_seen"] == 5000


def test_a_malformed_frame_is_counted_once_not_as_dropped():
    short = encode_frame(MsgType.IMU_SAMPLE, 1, PERIOD_US, bytes([6, 0, 1, 2]))  # valid CRC, payload too short
    _, stats = run_pipeline(imu_frame(0) + short + imu_frame(2))
    assert stats["malformed"] == 1 and stats["dropped"] == 0 and stats["source"]["malformed"] == 1


def test_command_frames_from_the_device_are_not_drops():
    cmd = encode_frame(MsgType.CMD_START, 1, PERIOD_US + 5, b"")
    # the device numbered the command in its own sequence, between two samples one period apart
    wire = imu_frame(0, ts=0) + cmd + imu_frame(2, ts=PERIOD_US)
    _, stats = run_pipeline(wire)
    assert stats["commands_ignored"] == 1 and stats["dropped"] == 0 and stats["filled"] == 0
    assert stats["poses"] == 2


def test_unknown_sites_and_late_samples_do_not_stop_the_loop():
    wire = (imu_frame(0, sites=[9, 10, 11, 12, 13, 14]) + imu_frame(1) + imu_frame(3)
            + imu_frame(2) + imu_frame(4))  # seq 2 arrives late: its time is before the previous sample's
    _, stats = run_pipeline(wire)
    assert stats["layout_errors"] == 4 and stats["frames"] == 1  # the stream's sites are the first frame's
    _, stats = run_pipeline(imu_frame(1) + imu_frame(3) + imu_frame(2) + imu_frame(4))
    assert stats["late_samples"] == 1 and stats["frames"] == 3 and stats["out_of_order"] == 1


# --------------------------------------------------------------------- valid-CRC mutations of every field


def _payload_for(draw, msg_type: int) -> bytes:
    if msg_type == MsgType.IMU_SAMPLE:
        n = draw(st.sampled_from([0, 1, 6, 6, 6, 8, 9, 255]))
        flags = draw(st.sampled_from([0, 1, 0xFE, 0xFF]))
        rec = 22 if flags & 1 else 16
        body = bytearray(draw(st.binary(min_size=min(n, 8) * rec, max_size=min(n, 8) * rec)))
        mode = draw(st.sampled_from(["clean"] * 4 + ["mixed", "garbage"]))
        for i in range(0, len(body), rec):
            if mode == "garbage":
                continue
            body[i] = i // rec  # the sites of a six-sensor suit, in order
            good = [(16384, 0, 0, 0), (11585, 11585, 0, 0), (16400, 3, -2, 1), (-11585, 0, 11585, 0)]
            bad = [(0, 0, 0, 0), (-32768, -32768, 32767, 32767), (8000, 0, 0, 0)]
            q = draw(st.sampled_from(good + (bad if mode == "mixed" else [])))
            body[i + 2:i + 10] = struct.pack("<4h", *q)
        cut = draw(st.sampled_from([0, 0, 0, 1, 5, len(body) + 1]))
        extra = draw(st.binary(max_size=4))  # a newer minor's appended fields
        return (bytes([n, flags]) + bytes(body))[:max(0, 2 + len(body) - cut)] + extra
    if msg_type == MsgType.DEVICE_INFO:
        n = draw(st.sampled_from([0, 1, 6, 8, 9]))
        rate = draw(st.sampled_from([0, 1, 60, 400, 401, 1000, 65535]))
        max_rate = draw(st.sampled_from([0, 60, 400, 1000, 1001, 65535]))
        fixed = struct.pack("<BBBBHHBBHI", 1, 0, 0, n, rate, max_rate, 16, draw(st.integers(0, 255)), 2000, 1)
        sites = bytes(draw(st.lists(st.integers(0, 255), min_size=min(n, 8), max_size=min(n, 8))))
        return (fixed + sites)[:draw(st.sampled_from([100, 100, 15, 3]))]
    return draw(st.binary(max_size=40))


@st.composite
def hostile_stream(draw) -> bytes:
    parts = []
    seq, ts = draw(st.integers(0, 0xFFFF)), draw(st.integers(0, 0xFFFFFFFF))
    for _ in range(draw(st.integers(1, 30))):
        kind = draw(st.sampled_from(["frame"] * 6 + ["junk", "flip", "empty"]))
        if kind == "junk":
            parts.append(draw(st.binary(min_size=1, max_size=300)))
            continue
        if kind == "empty":
            parts.append(b"\x00" * draw(st.integers(1, 3)))
            continue
        msg_type = draw(st.sampled_from([1, 1, 1, 1, 2, 3, 4, 0x10, 0x12, 0x14, 0x7F, 0xFF]))
        version = draw(st.sampled_from([VERSION_BYTE] * 6 + [0x13, 0x20, 0x00, 0xFF]))
        step = draw(st.sampled_from([1, 1, 1, 1, 0, 2, 40, -1, 0x8000, 0xFFFF]))
        seq = (seq + step) & 0xFFFF
        ts = (ts + draw(st.sampled_from([PERIOD_US] * 4 + [0, -PERIOD_US, 2**31, 2**32 - 1, 5]))) & 0xFFFFFFFF
        payload = _payload_for(draw, msg_type)[:244]
        wire = encode_frame(msg_type, seq, ts, payload, version)
        if kind == "flip":
            b = bytearray(wire)
            b[draw(st.integers(0, len(b) - 2))] ^= 1 << draw(st.integers(0, 7))
            wire = bytes(b)
        parts.append(wire)
    return b"".join(parts)


@FUZZ
@given(hostile_stream(), st.lists(st.integers(0, 10_000), max_size=6))
def test_mutated_valid_crc_streams_through_both_decoders(wire, cuts):
    out, stats, cap = both_decoders(wire)
    # any chunking gives the same frames and counters
    dec = StreamDecoder()
    got = []
    bounds = sorted({c % (len(wire) + 1) for c in cuts} | {0, len(wire)})
    for a, b in zip(bounds, bounds[1:]):
        got += [f for f in dec.feed(wire[a:b]) if not isinstance(f, MalformedFrame)]
    assert dec.stats.as_dict() == stats.as_dict()
    assert [encode_message(f) for f in got] == [encode_message(f) for f in out]
    imu = [f for f in out if type(f).__name__ == "ImuSample" and f.num_sensors == cap.num_sensors]
    if cap.num_frames:
        assert cap.seq.tolist() == [f.seq for f in imu] and cap.time_us.tolist() == [f.time_us for f in imu]
        np.testing.assert_array_equal(cap.quat_wxyz, np.stack([f.quat_wxyz for f in imu]))


@FUZZ
@given(hostile_stream())
def test_mutated_valid_crc_streams_through_the_pipeline(wire):
    run_pipeline(wire)
