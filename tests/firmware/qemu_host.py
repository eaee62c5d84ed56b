"""A minimal host for the emulated firmware tests: a raw serial port, our decoder, commands."""

from __future__ import annotations

import select
import time

from poseaug_stream.stream.protocol import StreamDecoder
from poseaug_stream.stream.protocol.messages import Command, encode_message


class Host:
    """Opens ``path`` raw, decodes everything into ``frames`` as (arrival_s, frame)."""

    def __init__(self, path: str):
        import serial

        self.port = serial.Serial(path, timeout=0)
        self.decoder = StreamDecoder()
        self.frames: list = []

    def send(self, kind: int, seq: int, **kw) -> None:
        self.send_raw(encode_message(Command(seq=seq, timestamp_us=0, kind=kind, **kw)))

    def send_raw(self, wire: bytes) -> None:
        self.port.write(wire)

    def pump(self, seconds: float) -> None:
        self.until(lambda: False, seconds)

    def until(self, done, timeout_s: float = 5.0) -> bool:
        """Read until ``done()`` (checked after every read) or the timeout; True if done."""
        end = time.monotonic() + timeout_s
        while True:
            if done():
                return True
            left = end - time.monotonic()
            if left <= 0:
                return False
            select.select([self.port.fileno()], [], [], min(left, 0.05))
            data = self.port.read(65536)
            now = time.monotonic()
            self.frames += [(now, f) for f in self.decoder.feed(data)]

    def of(self, cls) -> list:
        return [f for _, f in self.frames if isinstance(f, cls)]

    def close(self) -> None:
        self.port.close()
