"""Memory of the vectorised capture decoder (issue 13, item 7), measured in a subprocess.

Budget: the decoder's transient memory (tracemalloc peak minus what the result keeps) stays
under 4x the input and under a fixed cap (32 MiB for inputs that hold no frames, whatever their
size): delimiter-dense input once took 29x the file (50 MB of 0x00 -> 1.4 GB). Results do not
depend on the block and batch sizes.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings

from poseaug_stream.stream.protocol.capture import decode_capture
from tests.stream.test_hostile_device import hostile_stream

MIB = 1 << 20

_PROBE = r"""
import json, sys, tracemalloc
import numpy as np
from poseaug_stream.stream.protocol.capture import decode_capture
kind, size = sys.argv[1], int(sys.argv[2])
if kind == "zeros":
    data = bytes(size)
elif kind == "alternating":  # the densest runs: one byte between delimiters
    data = b"\x01\x00" * (size // 2)
elif kind == "random":
    data = np.random.default_rng(0).integers(0, 256, size, dtype=np.uint8).tobytes()
else:
    from poseaug_stream.stream.protocol.synthetic import synthetic_imu
    data = synthetic_imu(size // 146, seed=1).wire()
tracemalloc.start()
before = tracemalloc.get_traced_memory()[0]
cap = decode_capture(data)
kept, peak = tracemalloc.get_traced_memory()
print(json.dumps({"bytes": len(data), "transient": peak - kept, "kept": kept - before, "frames": cap.num_frames}))
"""


def _measure(kind: str, size: int) -> dict:
    r = subprocess.run([sys.executable, "-c", _PROBE, kind, str(size)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.mark.parametrize("kind", ["zeros", "alternating", "random", "imu"])
def test_transient_memory_is_under_4x_the_input(kind):
    m = _measure(kind, 16 * MIB)
    assert m["transient"] <= 4 * m["bytes"], m
    assert (m["frames"] > 100_000) == (kind == "imu")


def test_transient_memory_does_not_grow_with_delimiter_dense_input():
    m = _measure("alternating", 48 * MIB)
    assert m["transient"] <= 32 * MIB, m


@settings(derandomize=True, database=None, max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(hostile_stream())
def test_block_and_batch_sizes_do_not_change_the_result(wire):
    ref = decode_capture(wire)
    cap = decode_capture(wire, block_bytes=97, batch_frames=3)
    assert cap.stats.as_dict() == ref.stats.as_dict()
    assert cap.seq.tolist() == ref.seq.tolist() and cap.time_us.tolist() == ref.time_us.tolist()
    assert (cap.quat_wxyz == ref.quat_wxyz).all() and cap.other_frames == ref.other_frames
