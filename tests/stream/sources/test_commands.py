"""Host commands on a lossy line: bounded resends, then one clear line naming the command (an error
when the stream cannot start, a warning when it runs), against a fake clock, the Python mock
device that loses the first N commands, and a HID device that never answers."""

from __future__ import annotations

import logging
import re

import pytest

from poseaug_stream.cli import main
from poseaug_stream.stream.mock import FaultConfig, MockDevice, MockDeviceConfig
from poseaug_stream.stream.pipeline import Pipeline
from poseaug_stream.stream.protocol import encode_imu_sequence
from poseaug_stream.stream.protocol.messages import Ack, AckResult, ImuSample, MsgType
from poseaug_stream.stream.sources import HidSource, HidSourceConfig, ReconnectPolicy, SerialSource, SerialSourceConfig
from poseaug_stream.stream.sources.commands import (MAX_ATTEMPTS, REQUIRED_ATTEMPTS, RETRY_REQUIRED_AFTER_S,
                                                    CommandChannel, CommandTimeout)
from poseaug_stream.stream.protocol import StreamDecoder
from tests.mocks.hid import FakeHidDevice
from tests.stream.live_helpers import walk_imu


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _sample() -> ImuSample:
    return StreamDecoder().feed(encode_imu_sequence(walk_imu(0.5)))[0]


def _run(ch: CommandChannel, clock: FakeClock, until_s: float, step_s: float = 0.125) -> None:
    """Poll every ``step_s`` (exact in binary: a 200 ms resend then falls due at every other step,
    so the tries are 0.25 s apart)."""
    while clock.t < until_s:
        clock.t += step_s
        ch.poll()


def test_a_start_never_acked_before_any_sample_is_an_error_naming_the_command():
    clock, wire = FakeClock(), []
    ch = CommandChannel(wire.append, clock=clock, name="serial:/dev/ttyUSB0")
    ch.send(MsgType.CMD_GET_INFO)
    ch.send(MsgType.CMD_START, required=True)
    _run(ch, clock, 3.6)
    # get_info gave up after its 5 tries (a warning); start is still being resent
    assert ch.failed == ["cmd_get_info"] and len(ch.pending) == 1 and REQUIRED_ATTEMPTS == 15
    with pytest.raises(CommandTimeout) as e:
        _run(ch, clock, 3.8)
    msg = str(e.value)
    assert msg.startswith("serial:/dev/ttyUSB0: cmd_start: no ack after 15 tries in 3.8 s and no IMU sample: "
                          "the device does not answer commands")
    assert "--baud" in msg and "\n" not in msg
    assert len(wire) == MAX_ATTEMPTS + REQUIRED_ATTEMPTS and ch.resends == 4 + 14 and ch.timeouts == 2
    assert wire.count(wire[0]) == 5 and wire.count(wire[1]) == 15  # every resend is the same frame (same seq)


def test_a_late_ack_or_a_device_that_streams_anyway_is_no_error(caplog):
    clock, wire = FakeClock(), []
    ch = CommandChannel(wire.append, clock=clock, name="serial:x")
    seq = ch.send(MsgType.CMD_START, required=True)
    _run(ch, clock, 2.0)
    ch.on_frame(Ack(seq=9, timestamp_us=0, acked_type=MsgType.CMD_START, result=AckResult.OK, acked_seq=seq))
    _run(ch, clock, 5.0)
    assert ch.results == {seq: AckResult.OK} and not ch.pending and ch.failed == []
    # a device that ignores commands but streams: the start times out with a warning only
    with caplog.at_level(logging.WARNING):
        ch.send(MsgType.CMD_START, required=True)
        ch.on_frame(_sample())
        _run(ch, clock, clock.t + 4.0)
    assert ch.failed == ["cmd_start"]
    assert "serial:x: cmd_start: no ack after 15 tries in 3.8 s; continuing without it" in caplog.text


def test_after_a_reconnect_an_unanswered_start_is_retried_not_fatal(caplog):
    clock, wire = FakeClock(), []
    ch = CommandChannel(wire.append, clock=clock, name="hid:1209:0001")
    ch.on_frame(_sample())  # the stream ran ...
    ch.clear()  # ... then the link was lost and reopened: the device rebooted and waits for a start
    with caplog.at_level(logging.WARNING):
        ch.send(MsgType.CMD_START, required=True)
        _run(ch, clock, 3.75)  # tries at 0, 0.25, ... 3.5: given up at 3.75
    assert ch.failed == ["cmd_start"] and not ch.pending
    assert (f"hid:1209:0001: cmd_start: no ack after 15 tries in 3.8 s; sending it again every "
            f"{RETRY_REQUIRED_AFTER_S:g} s while no samples arrive") in caplog.text
    sent = ch.sent
    _run(ch, clock, 3.75 + RETRY_REQUIRED_AFTER_S - 0.25)
    assert ch.sent == sent  # not before the pause
    _run(ch, clock, 3.75 + RETRY_REQUIRED_AFTER_S)
    assert ch.sent == sent + 1 and len(ch.pending) == 1  # a new round, with a new seq
    ch.on_frame(_sample())  # samples again: the device heard one of them
    _run(ch, clock, 20.0)
    assert ch.sent == sent + 1  # no more rounds once samples arrive (the pending one gives up quietly)


def test_mock_device_losing_three_commands_gets_them_resent(tmp_path):
    link = str(tmp_path / "tty")
    dev = MockDevice(walk_imu(2.0), MockDeviceConfig(link=link, boot_idle=True,
                                                     faults=FaultConfig(drop_commands=3)))
    dev.open()
    dev.start()
    try:
        src = SerialSource(SerialSourceConfig(link, reconnect=ReconnectPolicy(connect_timeout_s=5.0)))
        pipe = Pipeline(src)
        pipe.run(seconds=10, max_frames=30)
        st = src.stats
    finally:
        dev.stop()
        dev.join(5)
    assert pipe.stats.frames == 30 and st.command_timeouts == 0
    # get_info and start lost, then get_info's first resend; start's resend starts the stream
    assert st.commands_sent == 2 and st.command_resends >= 3 and st.acks >= 2
    assert dev.stats.commands_dropped == 3 and dev.stats.commands == st.commands_sent + st.command_resends
    assert src.device_info is not None  # get_info got through in the end


def test_stream_exits_2_naming_cmd_start_when_the_device_never_answers(tmp_path, capsys):
    link = str(tmp_path / "tty")
    dev = MockDevice(walk_imu(2.0), MockDeviceConfig(link=link, boot_idle=True,
                                                     faults=FaultConfig(drop_commands=10_000)))
    dev.open()
    dev.start()
    try:
        code = main(["stream", "--serial", link, "--model", "off", "--quiet", "--seconds", "20",
                     "--record", str(tmp_path / "rec.npz")])
    finally:
        dev.stop()
        dev.join(5)
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert re.match(rf"poseaug: error: serial:{re.escape(link)}: cmd_start: no ack after 15 tries in 3\.\d s and "
                    "no IMU sample: the device does not answer commands", err[-1]), err[-1]
    assert dev.stats.generated == 0  # nothing was streamed: the device never saw a start


def test_a_device_that_streams_without_answering_costs_warnings_not_the_stream(tmp_path, caplog):
    link = str(tmp_path / "tty")
    dev = MockDevice(walk_imu(4.0), MockDeviceConfig(link=link, faults=FaultConfig(drop_commands=10_000)))
    dev.open()
    dev.start()
    try:
        src = SerialSource(SerialSourceConfig(link, reconnect=ReconnectPolicy(connect_timeout_s=5.0)))
        pipe = Pipeline(src)
        with caplog.at_level(logging.WARNING):
            pipe.run(seconds=3.6)
    finally:
        dev.stop()
        dev.join(5)
    assert pipe.stats.frames > 150 and src.commands.failed == ["cmd_get_info", "cmd_start"]
    assert pipe.stats_json()["source"]["command_timeouts"] == 2
    assert "cmd_get_info: no ack after 5 tries" in caplog.text
    assert re.search(r"cmd_start: no ack after 15 tries in 3\.\d s; continuing without it", caplog.text)


def test_hid_device_that_never_answers_is_the_same_one_line_error():
    dev = FakeHidDevice()
    src = HidSource(HidSourceConfig(0x1209, 0x0001), transport_factory=dev.transport)
    src.commands.required_attempts = 3  # 0.6 s instead of 3 s: the policy, not its length, is under test
    with pytest.raises(CommandTimeout, match=r"^hid:1209:0001: cmd_start: no ack after 3 tries in 0\.\d s and no IMU"):
        Pipeline(src).run(seconds=5)
    assert len(dev.written) >= 4 and not src.is_open  # commands went out as reports; the source was closed
