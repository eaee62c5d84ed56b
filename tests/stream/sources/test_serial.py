"""The serial source: pyserial URLs, adapters, commands with resend, reconnect and its lifecycle."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from poseaug_stream.errors import InputError, NotConnectedError
from poseaug_stream.stream.mock import MockDevice, MockDeviceConfig
from poseaug_stream.stream.protocol import encode_imu_sequence
from poseaug_stream.stream.protocol.messages import Ack, AckResult, Command, ImuSample, MsgType, parse_frame
from poseaug_stream.stream.protocol import framing
from poseaug_stream.stream.sources import ReconnectPolicy, SerialSource, SerialSourceConfig
from poseaug_stream.stream.sources.commands import RESEND_AFTER_S, CommandChannel
from tests.stream.live_helpers import walk_imu

pytest.importorskip("serial", reason="package missing: pyserial")


def _read_all(src, until, timeout_s=3.0):
    got = []
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not until(got):
        got += src.read(0.02)
    return got


def test_describes_itself_before_connecting_and_enforces_the_lifecycle():
    src = SerialSource(SerialSourceConfig("loop://", start_streaming=False))
    assert src.info.kind == "serial" and len(src.info.sites) == 6 and src.info.rate_hz == 60.0
    assert "quat_wxyz" in src.info.frame_layout and not src.is_open
    with pytest.raises(NotConnectedError):
        src.read()
    with src:
        assert src.is_open and src.link_up
    assert not src.is_open
    with pytest.raises(InputError, match="protocol"):
        SerialSourceConfig("loop://", protocol="nmea")


def test_loop_url_carries_protocol_frames():
    imu = walk_imu(0.5)
    wire = encode_imu_sequence(imu)
    with SerialSource(SerialSourceConfig("loop://", start_streaming=False)) as src:
        got = []
        for i in range(0, len(wire), 1000):  # loop:// buffers 4 kB: write and read in turns
            src._port.write(wire[i:i + 1000])
            got += src.read(0.01)
        got += _read_all(src, lambda g: len(got) + len(g) >= imu.num_frames)
    assert [a.frame.seq for a in got] == list(range(imu.num_frames))
    assert all(isinstance(a.frame, ImuSample) and a.arrival_s > 0 for a in got)
    assert src.stats.frames == imu.num_frames and src.stats.crc_errors == 0


def _rvc_frame(index: int, yaw: float, ax: float) -> bytes:
    import struct

    body = struct.pack("<B6h3B", index, int(yaw * 100), 0, 0, int(ax * 1000), 0, 1000, 0, 0, 0)
    return b"\xaa\xaa" + body + bytes([sum(body) & 0xFF])


def test_commodity_adapter_on_a_port_gives_single_sensor_samples():
    cfg = SerialSourceConfig("loop://", protocol="bno08x_rvc", site="head", rate_hz=100.0)
    with SerialSource(cfg) as src:
        assert src.info.sites == ("head",) and not src.start_streaming  # no commands to an RVC board
        src._port.write(b"".join(_rvc_frame(i, 10.0 * i, 0.1) for i in range(5)) + b"\xaa\xaa\x00garbage")
        got = _read_all(src, lambda g: len(g) >= 5)
    s = got[0].frame
    assert len(got) == 5 and s.num_sensors == 1 and s.site_ids[0] == 4 and s.gyro_rad_s is None
    np.testing.assert_allclose(s.acc_m_s2[0, 2], 9.80665, atol=1e-6)
    assert [a.frame.timestamp_us for a in got] == [0, 10_000, 20_000, 30_000, 40_000]


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_commands_are_resent_after_200_ms_until_acked():
    assert RESEND_AFTER_S == 0.2
    clock, wire = FakeClock(), []
    ch = CommandChannel(wire.append, clock=clock, max_attempts=3)
    seq = ch.send(MsgType.CMD_START)
    ch.poll()
    assert len(wire) == 1
    clock.t = 0.19
    ch.poll()
    assert len(wire) == 1
    clock.t = 0.21
    ch.poll()
    assert len(wire) == 2 and wire[0] == wire[1] and ch.resends == 1  # the same frame, same seq
    cmd = parse_frame(framing.cobs_decode(wire[1][:-1]))
    assert isinstance(cmd, Command) and cmd.kind == MsgType.CMD_START and cmd.seq == seq
    ch.on_frame(Ack(seq=5, timestamp_us=0, acked_type=MsgType.CMD_START, result=AckResult.OK, acked_seq=seq))
    clock.t = 1.0
    ch.poll()
    assert len(wire) == 2 and ch.results == {seq: AckResult.OK} and not ch.pending
    # never answered: 3 tries, then given up
    other = ch.send(MsgType.CMD_SET_RATE, rate_hz=100)
    for k in range(1, 6):
        clock.t = 1.0 + 0.25 * k
        ch.poll()
    assert ch.timeouts == 1 and other not in ch.pending and ch.resends == 3


def test_source_sends_start_on_connect_and_the_device_acks(tmp_path):
    imu = walk_imu(2.0)
    link = str(tmp_path / "tty")
    dev = MockDevice(imu, MockDeviceConfig(link=link))
    dev.open()
    dev.start()
    try:
        with SerialSource(SerialSourceConfig(link)) as src:
            got = _read_all(src, lambda g: sum(isinstance(a.frame, ImuSample) for a in g) >= 5)
            st = src.stats
        assert sum(isinstance(a.frame, ImuSample) for a in got) >= 5
        assert st.commands_sent == 2 and st.acks == 2 and st.command_resends == 0
        assert src.device_info is not None and src.info.rate_hz == 60.0 and src.info.has_gyro
        assert dev.stats.commands == 2
    finally:
        dev.stop()
        dev.join(5)


def test_missing_port_fails_fast_or_waits_for_it(tmp_path):
    link = str(tmp_path / "tty")
    with pytest.raises(InputError, match="cannot open"):
        SerialSource(SerialSourceConfig(link)).open()
    imu = walk_imu(1.0)
    dev = MockDevice(imu, MockDeviceConfig(link=link, speed=4.0))
    threading.Timer(0.3, lambda: (dev.open(), dev.start())).start()
    src = SerialSource(SerialSourceConfig(link, reconnect=ReconnectPolicy(connect_timeout_s=5.0)))
    src.open()  # waits until the device appears
    try:
        assert src.stats.open_failures > 0 and src.link_up
        got = _read_all(src, lambda g: sum(isinstance(a.frame, ImuSample) for a in g) >= 10)
        assert len(got) >= 10
    finally:
        src.close()
        dev.stop()
        dev.join(5)


def test_unplug_and_replug_is_survived_and_reported(tmp_path):
    imu = walk_imu(4.0)
    link = str(tmp_path / "tty")
    from poseaug_stream.stream.mock import FaultConfig

    dev = MockDevice(imu, MockDeviceConfig(link=link, speed=4.0, faults=FaultConfig(disconnect_at_s=(1.0, 2.0),
                                                                                   disconnect_for_s=0.1)))
    dev.open()
    dev.start()
    src = SerialSource(SerialSourceConfig(link, reconnect=ReconnectPolicy(initial_s=0.02)))
    src.open()
    links = set()
    try:
        end = time.monotonic() + 6
        while dev._thread.is_alive() and time.monotonic() < end:
            links |= {a.link for a in src.read(0.02)}  # never raises
    finally:
        src.close()
    st = src.stats
    assert st.reconnects == 2 and st.disconnects >= 2 and links == {0, 1, 2}
    assert len(st.outages) >= 2 and all(b > a for a, b in st.outages[:2]) and st.disconnected_s > 0.15
    assert st.commands_sent == 6  # get_info + start on each of the three connections
