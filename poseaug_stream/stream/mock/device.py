"""The mock device: a real pseudo-terminal that plays IMU data through the protocol encoder.

A BrainFlow-style emulator: :class:`MockDevice` opens a pty (``os.openpty``), links its slave
side at ``config.link`` (a symlink, so ``poseaug stream --serial /tmp/poseaug-tty`` opens it
like ``/dev/ttyUSB0``) and writes frames to the master side at the recorded rate times
``speed``. It behaves like the wearable of PROTOCOL.md: a ``device_info`` frame when a host
opens the port, ``imu_sample`` frames with consecutive seqs and device timestamps, a ``status``
heartbeat, and an ``ack`` for every command (``cmd_start`` / ``cmd_stop`` / ``cmd_set_rate`` /
``cmd_identify`` / ``cmd_get_info``; duplicates from resends are answered too). With
``boot_idle`` it waits for ``cmd_start`` as the firmware does; the ``drop_commands`` fault loses
the first N commands on the way in, so the host has to resend.

The schedule starts when a host opens the port (the master stops reporting hang-up), after a
short settle so the opener's input flush cannot swallow frames. Faults (:mod:`.faults`) drop
or corrupt IMU frames, delay writes, and unplug the device: the pty is closed and the link
removed, and after ``disconnect_for_s`` a new pty appears at the same link. The device's clock
and seq run on while unplugged or while no host listens, as a battery-powered wearable's would,
so every frame the host did not get shows up as a sequence gap. :class:`MockDeviceStats` says
what happened to every IMU frame: ``generated`` (seqs used, the "sent" count) = ``written`` +
``dropped`` (faults) + ``lost_unplugged`` + ``lost_no_host`` + ``tx_dropped``.
"""

from __future__ import annotations

import logging
import os
import select
import threading
import time
import tty
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from poseaug_stream.body.rotations import matrix_to_quat_wxyz
from poseaug_stream.errors import InputError
from poseaug_stream.data.imu_sequence import ImuSequence
from poseaug_stream.stream.mock.faults import FaultConfig, FaultInjector
from poseaug_stream.stream.mock.ptylink import publish_link, remove_link
from poseaug_stream.stream.protocol import framing
from poseaug_stream.stream.protocol.decoder import StreamDecoder
from poseaug_stream.stream.protocol.messages import (DEVICE_FLAG_HAS_GYRO, DEVICE_FLAG_STREAMING, STATUS_FLAG_STREAMING,
                                                     STATUS_VALID, Ack, AckResult, Command, DeviceInfo,
                                                     MsgType, Status, UnknownFrame, encode_message, imu_payload_raw,
                                                     quantize_imu, sites_to_ids)
from poseaug_stream.stream.protocol_table import POSEAUG

log = logging.getLogger(__name__)

MOCK_DEVICE_ID = 0x4B434F4D  # "MOCK"
MOCK_FIRMWARE = (0, 1, 0)
MAX_RATE_HZ = int(POSEAUG.max_rate_hz)
_DRAIN_BEFORE_UNPLUG_S = 0.02


@dataclass(frozen=True)
class MockDeviceConfig:
    """How the mock device plays.

    Attributes:
        link: path of the symlink to the pty slave (None: no link; use :attr:`MockDevice.port`).
        rate_hz: frames per second of device time (None: the file's rate). Frames are played in
            order at this rate; no resampling.
        speed: wall-clock speed-up (1 = real time, 10 = ten times faster); device timestamps
            always advance at ``rate_hz``.
        loops: how many times to play the data (0 = forever); seq and clock keep running.
        duration_s: stop after this much device time (None: when the loops end).
        start_seq: the first frame's seq.
        status_every_s: device seconds between status heartbeats (0 = none).
        clock_drift_ppm, clock_offset_us: the device clock's rate error and start value (to
            exercise the host's clock mapping).
        settle_s: wait after a host opens the port before writing (its open flushes input).
        linger_s: keep the port open after the last frame so the host can read it all.
        boot_idle: send nothing but control frames until a ``cmd_start`` (as the firmware of
            ``firmware_protocol`` does); default False: stream as soon as a host opens the port.
        faults: see :class:`FaultConfig`.
    """

    link: str | None = None
    rate_hz: float | None = None
    speed: float = 1.0
    loops: int = 1
    duration_s: float | None = None
    start_seq: int = 0
    status_every_s: float = 1.0
    clock_drift_ppm: float = 0.0
    clock_offset_us: int = 0
    settle_s: float = 0.05
    linger_s: float = 0.5
    boot_idle: bool = False
    faults: FaultConfig = field(default_factory=FaultConfig)

    def __post_init__(self) -> None:
        if self.rate_hz is not None and not 0 < self.rate_hz <= MAX_RATE_HZ:
            raise InputError(None, "rate", f"must be in (0, {MAX_RATE_HZ}] Hz, got {self.rate_hz}")
        if not self.speed > 0:
            raise InputError(None, "speed", f"must be > 0, got {self.speed}")
        if self.loops < 0:
            raise InputError(None, "loops", f"must be >= 0, got {self.loops}")
        if self.duration_s is not None and self.duration_s <= 0:
            raise InputError(None, "duration_s", f"must be > 0, got {self.duration_s}")


@dataclass
class MockDeviceStats:
    """What happened to every frame (see the module docstring)."""

    generated: int = 0
    written: int = 0
    dropped: int = 0
    corrupted_frames: int = 0
    corrupted_bytes: int = 0
    lost_unplugged: int = 0
    lost_no_host: int = 0
    tx_dropped: int = 0
    tx_partial: int = 0
    control_frames: int = 0
    status_frames: int = 0
    commands: int = 0
    commands_dropped: int = 0
    bad_commands: int = 0
    disconnects: int = 0
    host_attaches: int = 0
    bytes_written: int = 0
    first_seq: int | None = None
    last_seq: int | None = None
    elapsed_s: float = 0.0
    finished: bool = False

    def as_dict(self) -> dict:
        return {**asdict(self), "sent": self.generated}


def imu_payloads(imu: ImuSequence, site_ids: np.ndarray) -> list[bytes]:
    """The ``imu_sample`` payload bytes of every frame of a sensor-frame ImuSequence."""
    quat = matrix_to_quat_wxyz(imu.ori)
    status = np.full(quat.shape[:2], STATUS_VALID, np.uint8)
    q, a, g, st = quantize_imu(quat, imu.acc_m_s2, imu.gyro_rad_s, status)
    return [imu_payload_raw(site_ids, st[i], q[i], a[i], None if g is None else g[i]) for i in range(len(q))]


class MockDevice:
    """Plays ``imu`` (``frame="sensor"``, site names set) through a pty; see the module docstring.

    >>> dev = MockDevice(imu, MockDeviceConfig(link="/tmp/poseaug-tty", speed=10))
    >>> dev.open(); dev.start()       # background thread; or dev.run() to block
    >>> ...                           # a host opens /tmp/poseaug-tty
    >>> dev.join(); dev.stats.generated
    """

    def __init__(self, imu: ImuSequence, config: MockDeviceConfig = MockDeviceConfig()):
        if imu.frame != "sensor":
            raise InputError(imu.name or "replay", "frame", "the device sends sensor-frame specific force; "
                                                            "convert global free acceleration first")
        if not imu.sites:
            raise InputError(imu.name or "replay", "sites", "the data must name its sensor sites")
        self.config = config
        self.imu = imu
        self.site_ids = sites_to_ids(imu.sites, imu.name or "replay")
        self.rate_hz = float(config.rate_hz or imu.fps)
        self.has_gyro = imu.gyro_rad_s is not None
        self.payloads = imu_payloads(imu, self.site_ids)
        self.stats = MockDeviceStats()
        self.faults = FaultInjector(config.faults)
        self._master: int | None = None
        self.port: str | None = None
        self._seq = config.start_seq & 0xFFFF
        self._streaming = not config.boot_idle
        self._attached_at: float | None = None
        # the protocol's own decoder, without sequence tracking: a resent command keeps its seq
        # and must be answered again
        self._reader = StreamDecoder(track_sequence=False)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = 0.0
        self._i = 0
        self._total: int | None = None

    # -- lifecycle -------------------------------------------------------------------------------

    def open(self) -> str:
        """Create the pty and the link; returns the path a host should open."""
        if self._master is None:
            self._open_pty()
        return self.config.link or self.port

    def close(self) -> None:
        self._close_pty()

    def start(self) -> None:
        """Run in a background thread (``join()`` waits, ``stop()`` ends it early)."""
        self.open()
        self._thread = threading.Thread(target=self.run, name="mock-device", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()

    def join(self, timeout: float | None = None) -> None:
        if self._thread is not None:
            self._thread.join(timeout)

    def __enter__(self) -> "MockDevice":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
        self.join(5.0)
        self.close()

    # -- the loop --------------------------------------------------------------------------------

    def run(self) -> MockDeviceStats:
        """Play everything (blocking); returns the counters. Closes the pty at the end."""
        cfg = self.config
        t_start = time.monotonic()
        self.open()
        try:
            if not self._wait_for_host():
                return self.stats
            self._send_control(self._device_info())
            n = len(self.payloads)
            total = None if cfg.loops == 0 else n * cfg.loops
            if cfg.duration_s is not None:
                by_time = int(np.ceil(cfg.duration_s * self.rate_hz))
                total = by_time if total is None else min(total, by_time)
            self._total = total
            outages = list(cfg.faults.disconnect_at_s)
            next_status = cfg.status_every_s
            self._t0, self._i = time.monotonic(), 0
            jitter_for, jitter = -1, 0.0
            while not self._stop.is_set() and (total is None or self._i < total):
                i = self._i
                t_dev = i / self.rate_hz
                if jitter_for != i:  # each frame's own write delay, not carried over to the next
                    jitter_for, jitter = i, self.faults.delay_s()
                due = self._t0 + t_dev / cfg.speed + jitter
                now = time.monotonic()
                if now < due or not self._streaming:
                    self._service(min(max(due - now, 0.0), 0.01) if self._streaming else 0.01)
                    continue
                if outages and t_dev >= outages[0]:
                    outages.pop(0)
                    self._unplug(cfg.faults.disconnect_for_s)
                    continue
                self._send_imu(i, last=total is not None and i == total - 1)
                self._i += 1
                if cfg.status_every_s and t_dev >= next_status:
                    next_status += cfg.status_every_s
                    if self._host_ready():
                        self._send_control(self._status())
                        self.stats.status_frames += 1
            self.stats.finished = self._i == total
            end = time.monotonic() + cfg.linger_s
            while not self._stop.is_set() and time.monotonic() < end:
                self._service(0.01)
        finally:
            self.stats.elapsed_s = time.monotonic() - t_start
            self._close_pty()
        return self.stats

    def _send_imu(self, i: int, last: bool) -> None:
        st = self.stats
        seq = self._next_seq()
        st.first_seq = seq if st.first_seq is None else st.first_seq
        st.last_seq = seq
        st.generated += 1
        if self._master is None:
            st.lost_unplugged += 1
            return
        if not self._host_ready():
            st.lost_no_host += 1
            return
        payload = self.payloads[i % len(self.payloads)]
        wire = self.faults.frame(framing.encode_frame(MsgType.IMU_SAMPLE, seq, self._clock_us(i), payload), last)
        fs = self.faults.stats
        st.dropped, st.corrupted_frames, st.corrupted_bytes = fs.dropped, fs.corrupted_frames, fs.corrupted_bytes
        if wire is None:
            return
        written = self._write(wire)
        if written == len(wire):
            st.written += 1
        elif written == 0:
            st.tx_dropped += 1
        else:
            st.tx_partial += 1

    def _send_control(self, msg) -> None:
        if self._master is None:
            return
        self._write(encode_message(replace(msg, seq=self._next_seq())))
        self.stats.control_frames += 1

    def _next_seq(self) -> int:
        seq = self._seq
        self._seq = (self._seq + 1) & 0xFFFF
        return seq

    def _clock_us(self, i: int) -> int:
        cfg = self.config
        t = cfg.clock_offset_us + i * 1e6 / self.rate_hz * (1.0 + cfg.clock_drift_ppm * 1e-6)
        return int(round(t)) & 0xFFFFFFFF

    # -- commands --------------------------------------------------------------------------------

    def _service(self, wait_s: float) -> None:
        """Wait up to ``wait_s`` for host bytes and answer any commands in them."""
        if self._master is None:
            time.sleep(wait_s)
            return
        try:
            ready, _, _ = select.select([self._master], [], [], wait_s)
        except (OSError, ValueError):
            return
        if not ready:
            return
        try:
            data = os.read(self._master, 4096)
        except BlockingIOError:
            return
        except OSError:
            # EIO: no host has the slave open (it closed); poll() tracks that
            time.sleep(min(wait_s, 0.005))
            return
        for frame in self._reader.feed(data):
            self._answer(frame)
        self.stats.bad_commands = self._bad_commands()

    def _bad_commands(self) -> int:
        """Host frames that did not decode (bad COBS, CRC, length, version or payload)."""
        st = self._reader.stats
        return st.crc_errors + st.cobs_errors + st.length_errors + st.version_errors + st.malformed

    def _answer(self, frame) -> None:
        self.stats.commands += 1
        if isinstance(frame, (Command, UnknownFrame)) and self.faults.command():
            self.stats.commands_dropped += 1  # lost on the way in: no effect, no ack
            return
        kind = frame.msg_type
        result = AckResult.OK
        if isinstance(frame, Command):
            if kind == MsgType.CMD_START:
                if not self._streaming:
                    self._resume()
            elif kind == MsgType.CMD_STOP:
                self._streaming = False
            elif kind == MsgType.CMD_SET_RATE:
                if 0 < frame.rate_hz <= MAX_RATE_HZ:
                    self._set_rate(float(frame.rate_hz))
                else:
                    result = AckResult.BAD_ARGUMENT
        elif isinstance(frame, UnknownFrame):
            result = AckResult.UNKNOWN_COMMAND
        else:
            return  # a device frame echoed back: not a command
        self._send_control(Ack(seq=0, timestamp_us=self._clock_us(self._i), acked_type=kind, result=int(result),
                               acked_seq=frame.seq))
        if isinstance(frame, Command) and kind == MsgType.CMD_GET_INFO:
            self._send_control(self._device_info())

    def _resume(self) -> None:
        # continue the schedule from now: the device was idle, not late
        self._t0 = time.monotonic() - self._i / self.rate_hz / self.config.speed
        self._streaming = True

    def _set_rate(self, rate: float) -> None:
        # keep device time continuous: frame i at the old rate = frame i' at the new one
        t_dev = self._i / self.rate_hz
        self.rate_hz = rate
        self._i = int(round(t_dev * rate))
        self._t0 = time.monotonic() - t_dev / self.config.speed

    # -- the pty ---------------------------------------------------------------------------------

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no line discipline: bytes pass unchanged (no CR/LF mapping, echo, XON/XOFF)
        self.port = os.ttyname(slave)
        os.close(slave)  # from now on POLLHUP on the master says "no host has the port open"
        os.set_blocking(master, False)
        self._master = master
        self._attached_at = None
        if self.config.link:
            publish_link(self.config.link, self.port)

    def _close_pty(self) -> None:
        remove_link(self.config.link, self.port)
        if self._master is not None:
            os.close(self._master)
            self._master = None

    def _unplug(self, seconds: float) -> None:
        self.stats.disconnects += 1
        log.info("mock device: unplugged for %.2f s", seconds)
        # Unplug between frames, once the host had a moment to read what is in flight: closing
        # the master discards unread bytes, which would make "written" frames vanish.
        self._service(_DRAIN_BEFORE_UNPLUG_S)
        self._close_pty()
        end = time.monotonic() + seconds
        # frames keep being generated (and lost) while unplugged: the loop counts them
        while not self._stop.is_set() and time.monotonic() < end:
            due = self._t0 + self._i / self.rate_hz / self.config.speed
            if self._total is not None and self._i >= self._total:
                time.sleep(min(0.005, max(0.0, end - time.monotonic())))
            elif time.monotonic() >= due:
                self._send_imu(self._i, last=False)
                self._i += 1
            else:
                time.sleep(min(0.005, max(0.0, end - time.monotonic())))
        self._open_pty()

    def _host_ready(self) -> bool:
        """A host has the port open, for at least ``settle_s``."""
        if self._master is None:
            return False
        p = select.poll()
        p.register(self._master, select.POLLHUP)
        hup = any(ev & select.POLLHUP for _, ev in p.poll(0))
        now = time.monotonic()
        if hup:
            self._attached_at = None
            return False
        if self._attached_at is None:
            self._attached_at = now
            self.stats.host_attaches += 1
        return now - self._attached_at >= self.config.settle_s

    def _wait_for_host(self) -> bool:
        while not self._stop.is_set():
            if self._host_ready():
                return True
            time.sleep(0.005)
        return False

    def _write(self, data: bytes) -> int:
        """Write all of ``data``; returns the bytes written. A frame that does not fit at all is
        not sent (0: the device's TX buffer overflowed); once started, a frame is finished (up
        to 1 s of waiting for the host to read), as a UART's DMA would, so the host never gets a
        torn frame merging into the next one."""
        done = 0
        deadline = None
        while done < len(data) and self._master is not None:
            try:
                done += os.write(self._master, data[done:])
            except BlockingIOError:
                if done == 0:
                    return 0  # the host is not reading: the device's TX buffer overflows
                now = time.monotonic()
                deadline = deadline or now + 1.0
                if now > deadline:
                    break
                select.select([], [self._master], [], 0.005)
            except OSError:
                break
        self.stats.bytes_written += done
        return done

    # -- frames ----------------------------------------------------------------------------------

    def _device_info(self) -> DeviceInfo:
        flags = (DEVICE_FLAG_HAS_GYRO if self.has_gyro else 0) | (DEVICE_FLAG_STREAMING if self._streaming else 0)
        return DeviceInfo(seq=0, timestamp_us=self._clock_us(self._i), fw_major=MOCK_FIRMWARE[0],
                          fw_minor=MOCK_FIRMWARE[1], fw_patch=MOCK_FIRMWARE[2],
                          sample_rate_hz=int(round(self.rate_hz)), max_rate_hz=MAX_RATE_HZ, acc_range_g=16, flags=flags,
                          gyro_range_dps=2000, device_id=MOCK_DEVICE_ID,
                          site_ids=tuple(int(s) for s in self.site_ids))

    def _status(self) -> Status:
        uptime = int(self._i / self.rate_hz)
        return Status(seq=0, timestamp_us=self._clock_us(self._i), battery_mv=3900, battery_pct=80,
                      flags=STATUS_FLAG_STREAMING if self._streaming else 0, uptime_s=uptime, i2c_errors=0,
                      sensor_resets=0, tx_dropped=min(self.stats.tx_dropped, 65535),
                      rx_crc_errors=min(self._bad_commands(), 65535), rx_framing_errors=0)


def write_stats(path: str | Path, stats: MockDeviceStats, extra: dict | None = None) -> None:
    """The device's counters as JSON (atomically), for a host to check its accounting against."""
    from poseaug_stream.utils.atomic import atomic_write_json

    atomic_write_json(path, {**stats.as_dict(), **(extra or {})})
