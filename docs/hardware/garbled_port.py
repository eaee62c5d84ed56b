"""A pseudo-terminal that sends what a port opened at the wrong baud rate reads (docs/hardware.md).

``python docs/hardware/garbled_port.py CAPTURE --link /tmp/garbled --tx-baud 921600 --rx-baud 115200``
takes a byte capture of a device (``poseaug stream --record`` writes one beside the recording,
``out.raw``), turns it into the bytes a receiver at ``--rx-baud`` reads from a sender at
``--tx-baud`` (:mod:`uart_misread`), and plays them on a pty linked at ``--link``, in real time at
the receiver's byte rate, for ``--seconds``. A pty has no baud rate, so this is how the guide
shows what ``poseaug stream`` says when ``--baud`` does not match the device.
"""

from __future__ import annotations

import argparse
import os
import struct
import sys
import time
import tty
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from uart_misread import line_seconds, misread  # noqa: E402


def rvc_stream(seconds: float) -> bytes:
    """A BNO08x UART-RVC sensor lying still (yaw 0, 1 g up), 100 frames a second."""
    out = bytearray()
    for i in range(int(seconds * 100)):
        body = struct.pack("<B3h3h3B", i & 0xFF, 0, 0, 0, 0, 0, 1000, 0, 0, 0)
        out += b"\xaa\xaa" + body + bytes([sum(body) & 0xFF])
    return bytes(out)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("capture", help="a byte capture of the device, or 'rvc' for a still BNO08x in UART-RVC mode")
    p.add_argument("--link", required=True, type=Path)
    p.add_argument("--tx-baud", type=float, required=True)
    p.add_argument("--rx-baud", type=float, required=True)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--frame-delimiter", choices=("cobs", "none"), default="cobs",
                   help="cobs: bursts end at 0x00 (our protocol); none: fixed 512-byte bursts (adapters)")
    args = p.parse_args()
    raw = rvc_stream(args.seconds) if args.capture == "rvc" else Path(args.capture).read_bytes()
    if args.capture == "rvc":  # 19-byte frames every 10 ms: one burst each
        bursts = [raw[i:i + 19] for i in range(0, len(raw), 19)]
    elif args.frame_delimiter == "cobs":
        bursts = [b + b"\x00" for b in raw.split(b"\x00") if b]
    else:
        bursts = [raw[i:i + 512] for i in range(0, len(raw), 512)]
    period = 0.01 if args.capture == "rvc" else 1 / 60  # RVC: 100 Hz; the reference build: 60 Hz
    data = misread(bursts, args.tx_baud, args.rx_baud, period)
    rate = len(data) / line_seconds(bursts, args.tx_baud, period)  # bytes/s as the sender's timing delivers them
    master, slave = os.openpty()
    tty.setraw(slave)
    if args.link.is_symlink():
        args.link.unlink()
    args.link.symlink_to(os.ttyname(slave))
    print(f"garbled port: {len(raw)} bytes sent at {args.tx_baud:g} baud read at {args.rx_baud:g}: {len(data)} "
          f"bytes on {args.link}", file=sys.stderr, flush=True)
    t0 = time.monotonic()
    sent = 0
    try:
        while time.monotonic() - t0 < args.seconds:
            due = int((time.monotonic() - t0) * rate)
            while sent < due:
                chunk = data[sent % len(data):][:due - sent]
                os.write(master, chunk)
                sent += len(chunk)
            time.sleep(0.01)
    finally:
        args.link.unlink()
        os.close(master)
        os.close(slave)
    return 0


if __name__ == "__main__":
    sys.exit(main())
