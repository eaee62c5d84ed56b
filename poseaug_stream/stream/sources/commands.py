"""Host -> device commands with acknowledgements and resends (PROTOCOL.md section 3.4).

The device answers every command frame with an ``ack`` naming the command's seq. A host that
gets no ack within 200 ms resends the command; commands are idempotent, so a resend is safe.
:class:`CommandChannel` keeps the pending commands and does exactly that, a bounded number of
times, then gives up on the command:

- a command the stream needs (``required``: the ``cmd_start`` a link source sends on
  connecting) that is never acknowledged while no IMU sample ever arrived means the stream
  cannot start: :meth:`CommandChannel.poll` raises :class:`CommandTimeout`, one line naming the
  source and the command (``poseaug stream`` exits with code 2);
- any other command, and a required one once the stream has run (a device that reboots during
  a reconnect), costs a warning naming it; a required one is then tried again every
  :data:`RETRY_REQUIRED_AFTER_S` while no sample arrives on the link, so a live loop never dies
  of it.

It is pure apart from the ``write`` function and the ``clock`` it is given, so tests drive it
with a fake clock. Call :meth:`CommandChannel.on_frame` with every received frame (acks resolve
commands, IMU samples say the stream runs), :meth:`CommandChannel.poll` regularly, and
:meth:`CommandChannel.clear` when the link is lost.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Callable

from poseaug_stream.errors import InputError
from poseaug_stream.stream.protocol.messages import Ack, AckResult, Command, ImuSample, MsgType, encode_message

log = logging.getLogger(__name__)

#: PROTOCOL.md: "A host that gets no ack within 200 ms resends the command."
RESEND_AFTER_S = 0.200
# Five tries cover a second of a busy or briefly unplugged device; a device that has not
# answered by then is not listening (an adapter port, or the wrong baud rate).
MAX_ATTEMPTS = 5
# The command a stream needs gets three seconds: boards that opening the port resets (the DTR
# auto-reset of ESP32 DevKits) boot and set up their sensors before they answer.
REQUIRED_ATTEMPTS = 15
#: Once the stream has run, a required command given up on is sent again this often while the
#: link delivers no samples (it is never fatal then).
RETRY_REQUIRED_AFTER_S = 2.0


class CommandTimeout(InputError):
    """A command the stream needs was never acknowledged and no sample ever came."""


@dataclass
class PendingCommand:
    command: Command
    sent_at: float
    attempts: int = 1
    max_attempts: int = MAX_ATTEMPTS
    required: bool = False
    first_sent_at: float = 0.0


def command_name(kind: int) -> str:
    """``MsgType.CMD_START`` -> ``"cmd_start"``."""
    try:
        return MsgType(kind).name.lower()
    except ValueError:
        return f"command 0x{int(kind):02x}"


class CommandChannel:
    """Sends commands through ``write(bytes)``, matches acks, resends after ``resend_after_s``
    (see the module docstring). ``name`` (the source's) starts the error and warning lines.

    ``results`` maps the seq of every acknowledged command to its :class:`AckResult`;
    ``failed`` lists the names of the commands given up on, in order.
    """

    def __init__(self, write: Callable[[bytes], None], clock: Callable[[], float] = time.perf_counter,
                 resend_after_s: float = RESEND_AFTER_S, max_attempts: int = MAX_ATTEMPTS,
                 required_attempts: int = REQUIRED_ATTEMPTS, name: str | None = None):
        if resend_after_s <= 0 or max_attempts < 1 or required_attempts < 1:
            raise ValueError("resend_after_s must be > 0 and max_attempts, required_attempts >= 1")
        self._write = write
        self._clock = clock
        self.resend_after_s = float(resend_after_s)
        self.max_attempts = int(max_attempts)
        self.required_attempts = int(required_attempts)
        self.name = name
        self._seq = 0
        self.pending: dict[int, PendingCommand] = {}
        self.results: dict[int, int] = {}
        self.failed: list[str] = []
        self.sent = 0
        self.resends = 0
        self.timeouts = 0
        self.acks = 0
        self.samples_seen = 0  # IMU samples over every link
        self.samples_on_link = 0  # since the last clear()
        self._retry: dict[int, tuple[float, int, int]] = {}  # kind -> (when, rate_hz, duration_ms)

    def send(self, kind: int, rate_hz: int = 0, duration_ms: int = 0, required: bool = False) -> int:
        """Send a command (``MsgType.CMD_*``); returns its seq. ``required``: the stream cannot
        start without it (see the module docstring). Write errors propagate (OSError)."""
        seq = self._seq
        self._seq = (self._seq + 1) & 0xFFFF
        now = self._clock()
        cmd = Command(seq=seq, timestamp_us=self._now_us(), kind=MsgType(kind), rate_hz=rate_hz,
                      duration_ms=duration_ms)
        self.pending[seq] = PendingCommand(cmd, now, max_attempts=self.required_attempts if required else self.max_attempts,
                                           required=required, first_sent_at=now)
        self._write(encode_message(cmd))
        self.sent += 1
        return seq

    def on_frame(self, frame) -> None:
        """Resolve the pending command an :class:`Ack` names; count IMU samples; ignore the rest."""
        if isinstance(frame, ImuSample):
            self.samples_seen += 1
            self.samples_on_link += 1
            self._retry.clear()  # the stream runs
            return
        if not isinstance(frame, Ack):
            return
        self.acks += 1
        pending = self.pending.pop(frame.acked_seq, None)
        if pending is None:
            return  # the ack of a resend whose first ack already arrived
        self.results[frame.acked_seq] = frame.result
        if frame.result != AckResult.OK:
            log.warning("%sdevice answered %s with %s", self._prefix(), command_name(pending.command.kind),
                        _result_name(frame.result))

    def poll(self) -> None:
        """Resend every command without an ack for ``resend_after_s``; give up after its attempts
        (raises :class:`CommandTimeout` for a required one before any sample arrived)."""
        now = self._clock()
        for kind, (when, rate_hz, duration_ms) in list(self._retry.items()):
            if now >= when and self.samples_on_link == 0:
                del self._retry[kind]
                self.send(kind, rate_hz, duration_ms, required=True)
        for seq, p in list(self.pending.items()):
            if now - p.sent_at < self.resend_after_s:
                continue
            if p.attempts >= p.max_attempts:
                del self.pending[seq]
                self._give_up(p, now)
                continue
            p.attempts += 1
            p.sent_at = now
            self.resends += 1
            self._write(encode_message(p.command))

    def _give_up(self, p: PendingCommand, now: float) -> None:
        self.timeouts += 1
        name = command_name(p.command.kind)
        self.failed.append(name)
        tries = f"no ack after {p.attempts} tries in {now - p.first_sent_at:.1f} s"
        if p.required and self.samples_seen == 0:
            raise CommandTimeout(self.name, name, f"{tries} and no IMU sample: the device does not answer commands "
                                                  "(check the port and --baud; is its firmware speaking the poseaug "
                                                  "protocol, and powered?)")
        if p.required and self.samples_on_link == 0:
            c = p.command
            self._retry[int(c.kind)] = (now + RETRY_REQUIRED_AFTER_S, c.rate_hz, c.duration_ms)
            log.warning("%s%s: %s; sending it again every %g s while no samples arrive", self._prefix(), name, tries,
                        RETRY_REQUIRED_AFTER_S)
        else:
            log.warning("%s%s: %s; continuing without it", self._prefix(), name, tries)

    def clear(self) -> None:
        """Forget pending commands (the link was lost; the caller re-sends what it needs)."""
        self.pending.clear()
        self._retry.clear()
        self.samples_on_link = 0

    def _prefix(self) -> str:
        return f"{self.name}: " if self.name else ""

    def _now_us(self) -> int:
        return int(self._clock() * 1e6) & 0xFFFFFFFF


def _result_name(result: int) -> str:
    try:
        return AckResult(result).name.lower()
    except ValueError:
        return f"result {result}"
