"""What a UART receiver reads when its baud rate is not the sender's (for docs/hardware.md).

``misread(data, tx_baud, rx_baud)`` simulates 8N1 framing bit by bit: the sender puts each
byte on the line as a start bit (0), eight data bits LSB first and a stop bit (1), bytes back
to back within a burst and the line idle (1) between bursts; the receiver waits for a falling
edge, samples the middle of each of its own bit times, and delivers the byte (a 0 stop bit is a
framing error, delivered as 0x00, as Linux does without IGNPAR/PARMRK). Used to make the
wrong-baud capture the hardware guide's troubleshooting section replays.
"""

from __future__ import annotations

import numpy as np


def _line(bursts: list[bytes], tx_baud: float, period_s: float | None) -> np.ndarray:
    bits = [1] * 200  # the line idles high before the first byte
    for burst in bursts:
        for byte in burst:
            bits.append(0)
            bits.extend((byte >> k) & 1 for k in range(8))
            bits.append(1)
        idle = 200 if period_s is None else max(1, int(period_s * tx_baud) - 10 * len(burst))
        bits.extend([1] * idle)
    return np.array(bits, np.uint8)


def line_seconds(bursts: list[bytes], tx_baud: float, period_s: float | None = None) -> float:
    """How long sending ``bursts`` takes (what the receiver's bytes are spread over)."""
    return len(_line(bursts, tx_baud, period_s)) / tx_baud


def misread(bursts: list[bytes], tx_baud: float, rx_baud: float, period_s: float | None = None) -> bytes:
    """The bytes a receiver at ``rx_baud`` reads from ``bursts`` sent at ``tx_baud``, one burst
    every ``period_s`` (None: back to back with 200 idle bits between)."""
    line = _line(bursts, tx_baud, period_s)
    t_end = len(line) / tx_baud

    def level(t: float) -> int:
        i = int(t * tx_baud)
        return int(line[i]) if i < len(line) else 1

    out = bytearray()
    step = 1.0 / (16 * rx_baud)  # the receiver looks for the start edge at 16x its bit rate
    falls = np.flatnonzero(np.diff(line.astype(np.int8)) == -1) + 1  # falling edges of the line
    t = 0.0
    k = 0
    while True:
        while k < len(falls) and falls[k] / tx_baud < t:
            k += 1
        if k >= len(falls):
            break
        t = max(t, falls[k] / tx_baud) + step  # the edge, seen on the next oversampling tick
        byte = sum(level(t + (j + 1.5) / rx_baud) << j for j in range(8))  # mid-bit samples
        stop = level(t + 9.5 / rx_baud)
        out.append(byte if stop else 0)
        t += 9.5 / rx_baud
        if t > t_end:
            break
    return bytes(out)
