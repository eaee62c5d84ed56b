"""What differs between the byte protocols a link can carry: one frozen description per protocol.

BrainFlow keeps every board's rate and channel layout in one table; this is ours. The CLI
(``poseaug stream --protocol``), the link and serial sources and the mock device read these rows
instead of branching on protocol names. It imports nothing heavy (the decoders load when one is
made), so building the CLI parser can read it. ``rate_hz`` is the nominal rate until a device says otherwise
(ours sends it in ``device_info``); ``sensors_per_frame`` None means "as many as the device
announces" (our protocol, 1..N sites per ``imu_sample``), 1 a single-sensor adapter that needs
its site from the user; ``baud`` is the line speed such devices use out of the box.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable
from typing import TYPE_CHECKING

from poseaug_stream.errors import InputError

if TYPE_CHECKING:
    from poseaug_stream.stream.protocol.base import Decoder


@dataclass(frozen=True)
class ProtocolDescription:
    """One byte protocol.

    Attributes:
        name: the identifier in sources and stats (``SourceInfo.protocol``).
        cli_name: how ``--protocol`` spells it.
        rate_hz: nominal sample rate in Hz.
        max_rate_hz: the highest rate a device of this protocol streams at.
        sensors_per_frame: None (the device's ``device_info`` says) or a fixed count.
        baud: default line speed in bit/s (ptys ignore it).
        baud_note: where that speed comes from (for the wrong-baud hint).
        framing: one line: how frames are delimited and checked.
        has_gyro: whether samples carry angular rates (None: the device says).
        commands: whether the host can command the device (``cmd_start`` on connect).
        new_decoder: ``site_id -> Decoder``, a fresh decoder (the site only for single-sensor ones).
    """

    name: str
    cli_name: str
    rate_hz: float
    max_rate_hz: float
    sensors_per_frame: int | None
    baud: int
    baud_note: str
    framing: str
    has_gyro: bool | None
    commands: bool
    new_decoder: Callable[[int], "Decoder"]

    @property
    def single_sensor(self) -> bool:
        return self.sensors_per_frame == 1


def _poseaug_decoder(site_id: int) -> "Decoder":
    from poseaug_stream.stream.protocol.decoder import StreamDecoder

    # malformed frames are passed on so the link can log them once per kind
    return StreamDecoder(yield_malformed=True)


def _bno08x_rvc_decoder(site_id: int) -> "Decoder":
    from poseaug_stream.stream.adapters.bno08x_rvc import Bno08xRvcDecoder

    return Bno08xRvcDecoder(site_id)


def _witmotion_decoder(site_id: int) -> "Decoder":
    from poseaug_stream.stream.adapters.witmotion import WitMotionDecoder

    return WitMotionDecoder(site_id)


POSEAUG = ProtocolDescription(
    # max_rate_hz: the top of device_info.max_rate_hz in schema.toml (HID full speed polls every 1 ms)
    name="poseaug", cli_name="poseaug", rate_hz=60.0, max_rate_hz=1000.0, sensors_per_frame=None,
    # six sensors with gyro at 60 Hz need 87.6 kbit/s (PROTOCOL.md 3.1), 200 Hz 292 kbit/s
    baud=921600, baud_note="921600 for the reference ESP32 build",
    framing="COBS, 0x00-delimited, 8-byte header (version, type, seq u16, timestamp u32 us), CRC-16/CCITT-FALSE",
    has_gyro=None, commands=True, new_decoder=_poseaug_decoder)

BNO08X_RVC = ProtocolDescription(
    name="bno08x_rvc", cli_name="bno08x-rvc", rate_hz=100.0, max_rate_hz=100.0, sensors_per_frame=1,
    baud=115200, baud_note="115200 for a BNO08x in UART-RVC mode",
    framing="19-byte frames after 0xAA 0xAA, 8-bit frame index, sum-of-bytes checksum; no clock",
    has_gyro=False, commands=False, new_decoder=_bno08x_rvc_decoder)

WITMOTION = ProtocolDescription(
    name="witmotion", cli_name="witmotion", rate_hz=60.0, max_rate_hz=200.0, sensors_per_frame=1,
    baud=9600, baud_note="9600 or 115200 for WitMotion",
    framing="11-byte packets after 0x55 (acceleration, angular rate, angles, quaternion, time), sum checksum",
    has_gyro=None, commands=False, new_decoder=_witmotion_decoder)

#: Every protocol a link can carry, by ``name``.
PROTOCOL_TABLE: dict[str, ProtocolDescription] = {d.name: d for d in (POSEAUG, BNO08X_RVC, WITMOTION)}


def describe(protocol: str, source: str | None = None) -> ProtocolDescription:
    """The description of ``protocol`` (its ``name`` or ``cli_name``); InputError when unknown."""
    for d in PROTOCOL_TABLE.values():
        if protocol in (d.name, d.cli_name):
            return d
    raise InputError(source, "protocol", f"must be one of {tuple(PROTOCOL_TABLE)}, got {protocol!r}")


def make_decoder(protocol: str, site_id: int = 0) -> "Decoder":
    """A fresh byte decoder for ``protocol``."""
    return describe(protocol).new_decoder(int(site_id))
