"""The sinks' writer thread: nothing lost or reordered, errors counted or re-raised, and a
recording made through it equal to one written on the loop's thread (issue 19)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from poseaug_stream.stream.pipeline import Pipeline, PipelineConfig
from poseaug_stream.stream.protocol import encode_imu_sequence
from poseaug_stream.stream.sinks import CallbackSink, Recorder, load_stream_recording
from poseaug_stream.stream.sinks.base import Sink
from poseaug_stream.stream.sinks.recorder import raw_path
from poseaug_stream.stream.sinks.worker import SinkWorker
from poseaug_stream.stream.sources import ReplaySource
from tests.mocks.pose_estimators import RecurrentDouble
from tests.stream.live_helpers import walk_imu


class SlowIoSink(Sink):
    """Records what it got, and on which thread, slowly (a disk that stalls)."""

    name = "slow"
    blocking_io = True

    def __init__(self, delay_s: float = 0.0, fail_every: int = 0, bug_at: int = -1):
        super().__init__()
        self.delay_s, self.fail_every, self.bug_at = delay_s, fail_every, bug_at
        self.items: list = []
        self.threads: set[str] = set()

    def _write(self, out) -> None:
        self.threads.add(threading.current_thread().name)
        if self.delay_s:
            time.sleep(self.delay_s)
        n = len(self.items)
        if n == self.bug_at:
            raise RuntimeError("sink bug")
        self.items.append(("pose", out))
        if self.fail_every and n % self.fail_every == 0:
            raise OSError("disk hiccup")

    def write_raw(self, data: bytes) -> None:
        self.items.append(("raw", data))


def test_a_full_queue_waits_and_close_drains_everything_in_order():
    sink = SlowIoSink(delay_s=0.002)
    worker = SinkWorker([sink], max_frames=3)
    sink.open()
    worker.start()
    for i in range(20):
        worker.write_raw(bytes([i]))
        worker.write(i, time.perf_counter())
    worker.close()
    expected = [x for i in range(20) for x in (("raw", bytes([i])), ("pose", i))]
    assert sink.items == expected and sink.threads == {"sinks"}
    assert worker.written == 20 and worker.done.count == 20 and worker.full_waits > 0 and worker.max_depth <= 3


def test_os_errors_are_counted_and_a_bug_is_raised_on_the_loop_thread():
    sink = SlowIoSink(fail_every=5)
    worker = SinkWorker([sink])
    sink.open()
    worker.start()
    for i in range(20):
        worker.write(i, time.perf_counter())
    worker.close()
    assert worker.errors == {"slow": 4} and len(sink.items) == 20

    buggy = SlowIoSink(bug_at=3)
    worker = SinkWorker([buggy])
    buggy.open()
    worker.start()
    with pytest.raises(RuntimeError, match="sink bug"):  # at the next write or at close
        for i in range(10):
            worker.write(i, time.perf_counter())
        worker.close()
    worker.close()  # the failure was reported once; the thread stops
    assert len(buggy.items) == 3  # not fed after its bug


def test_pipeline_runs_io_sinks_on_the_thread_and_counts_their_errors():
    imu = walk_imu(2.0)
    slow, inline = SlowIoSink(fail_every=10), []
    pipe = Pipeline(ReplaySource(encode_imu_sequence(imu), speed=0), RecurrentDouble(),
                    sinks=[slow, CallbackSink(inline.append)])
    pipe.run()
    stats = pipe.stats_json()
    poses = [x for kind, x in slow.items if kind == "pose"]
    assert [o.seq for o in poses] == [o.seq for o in inline] == list(range(imu.num_frames))
    assert slow.threads == {"sinks"} and slow.items[0][0] == "raw"
    assert stats["sink_errors"] == {"slow": imu.num_frames // 10}
    t = stats["sink_thread"]
    assert t["sinks"] == ["slow"] and t["written"] == imu.num_frames == t["done_ms"]["count"]


def _recording(tmp_path, name, sink_thread):
    imu = walk_imu(3.0)
    wire = encode_imu_sequence(imu)
    size = len(wire) // imu.num_frames
    wire = b"".join(wire[i:i + size] for i in range(0, len(wire), size) if i // size not in (40, 41))
    path = tmp_path / f"{name}.npz"
    pipe = Pipeline(ReplaySource(wire, speed=0), RecurrentDouble(), sinks=[Recorder(path, flush_interval_s=0.01)],
                    config=PipelineConfig(sink_thread=sink_thread))
    pipe.run()
    assert (pipe.sink_worker is not None) == sink_thread
    return path, load_stream_recording(path)


def test_a_recording_through_the_thread_equals_one_written_inline(tmp_path):
    path_a, a = _recording(tmp_path, "inline", False)
    path_b, b = _recording(tmp_path, "thread", True)
    assert raw_path(path_a).read_bytes() == raw_path(path_b).read_bytes()
    assert a.num_frames == b.num_frames == 180
    host_clock = {"arrival_s", "host_time_s"}  # when this run read the bytes: differs run to run
    assert set(a.frames) == set(b.frames) and host_clock <= set(a.frames)
    for key in sorted(set(a.frames) - host_clock):
        np.testing.assert_array_equal(a.frames[key], b.frames[key], err_msg=key)
    assert a.frames["filled"].sum() == 2
