"""The live loop: source frames -> accounting -> calibration -> model -> sinks, with counters.

One small class with its state spelled out (:class:`PipelineState`), and one step per frame
(:meth:`Pipeline.process`): take the frame's device time as its source's decoder unwrapped it
(``time_us``: sequence numbers and the device clock are tracked there, across connections, see
:mod:`~poseaug_stream.stream.protocol.sequence`), map it to the host clock, feed the
calibration flow while it runs, fill a gap before the sample
(hold or interpolate, :mod:`.sync`), calibrate (bone orientations, global free acceleration),
build the TransPose input, step the model, hand the :class:`PoseOutput` to every sink, and time
it: latency is from the host read that completed the frame's bytes to after the last sink, in
total and per stage (decode, queue, calibrate, infer, sinks: :mod:`.latency`).

The estimator object carries the model's recurrent state (its weights are immutable); the
calibration is an immutable value the state points to (a heading reset swaps it).

Whatever a device sends, each frame ends in exactly one counter, so the stats JSON satisfies
(for our protocol's sources: serial, HID, replay; see :data:`IDENTITY_TERMS`)::

    frames_seen = frames + bad_samples + late_samples + layout_errors + other_frames
                  + commands_ignored + malformed + duplicates + version_errors
                  + crc_errors + cobs_errors + length_errors + frames_pending

``frames_seen`` is every frame-sized chunk the decoders saw; the first seven terms are what the
pipeline did with the frames delivered to it, the rest what the decoders dropped or a replay has
not released yet. ``unaccounted`` in the JSON is the difference (0).
``dropped`` is not a term: it counts sequence numbers that never arrived intact (a frame lost to
a CRC error is both a ``crc_errors`` and a ``dropped``); malformed frames, commands and other
device frames carry real sequence numbers and are accounted in sequence, so they are not drops.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Iterator

import numpy as np

from poseaug_stream.body.rotations import quat_wxyz_to_matrix
from poseaug_stream.stream.calibration import ROOT_SITE, Calibration, CalibrationFlow, identity_calibration
from poseaug_stream.stream.inference import PoseEstimator, PoseFrame, model_input
from poseaug_stream.stream.latency import LatencyHistogram, StageLatency
from poseaug_stream.errors import InputError
from poseaug_stream.stream.protocol.messages import SENSOR_SITES, Command, ImuSample, MalformedFrame, site_id_of
from poseaug_stream.stream.sample_check import unusable_quaternions
from poseaug_stream.stream.sensor_flags import SensorFlags
from poseaug_stream.stream.sinks.base import Sink
from poseaug_stream.stream.sinks.description import BASE_OUTPUTS, StreamDescription
from poseaug_stream.stream.sinks.worker import SinkWorker
from poseaug_stream.stream.sources.base import Arrival, Source
from poseaug_stream.stream.sync import GAP_POLICIES, ClockMapper, fill_samples, missing_samples

log = logging.getLogger(__name__)

#: Keys of :meth:`Pipeline.stats_json` that add up to ``frames_seen`` (module docstring).
IDENTITY_TERMS = ("frames", "bad_samples", "late_samples", "layout_errors", "other_frames", "commands_ignored",
                  "malformed", "duplicates", "version_errors", "crc_errors", "cobs_errors", "length_errors",
                  "frames_pending")


def unaccounted_frames(stats: dict) -> int | None:
    """``frames_seen`` minus the :data:`IDENTITY_TERMS` of a stats JSON (0 when every frame is
    accounted for); None for sources whose decoders do not count frames seen (adapters)."""
    if stats.get("frames_seen") is None:
        return None
    return int(stats["frames_seen"]) - sum(int(stats[k]) for k in IDENTITY_TERMS)


@dataclass(frozen=True)
class PipelineConfig:
    """How the loop treats gaps and waits.

    ``gap_policy``: "interpolate" (default: the sample after a gap is already there, so
    interpolating costs no delay) or "hold". ``max_fill``: longest gap filled, in samples; 30 is
    0.5 s at 60 Hz, beyond which filler would be invented motion and the model just continues.
    ``rate_hz``: sample rate for gap sizes (None: the source's, from ``device_info`` when sent).
    ``read_timeout_s``: how long one read waits for bytes (bounds how late a stop is noticed).
    ``realtime``: run the loop's thread with SCHED_FIFO while it runs (:mod:`.realtime`).
    ``sink_thread``: run the sinks that do file or network I/O (``Sink.blocking_io``: recorder,
    VMC, LSL, rerun) on a writer thread behind a bounded queue (:mod:`.sinks.worker`), so a
    frame's latency ends when its pose is handed over; False writes them on the loop's thread.
    ``model_batch``: frames per model call when one read delivers several (an offline replay at
    ``--speed 0``) and the estimator has ``step_many``: the frames of a read are calibrated one
    by one, then stepped together (the same poses, several times the throughput with a chunk
    model, :mod:`.onnx_chunk`), then written. 1 (default, live): each frame alone, as it comes.
    """

    gap_policy: str = "interpolate"
    max_fill: int = 30
    rate_hz: float | None = None
    read_timeout_s: float = 0.02
    realtime: bool = False
    sink_thread: bool = True
    model_batch: int = 1

    def __post_init__(self) -> None:
        if self.gap_policy not in GAP_POLICIES:
            raise ValueError(f"gap_policy must be one of {GAP_POLICIES}, got {self.gap_policy!r}")
        if self.max_fill < 0 or self.read_timeout_s < 0 or (self.rate_hz is not None and self.rate_hz <= 0):
            raise ValueError("max_fill and read_timeout_s must be >= 0 and rate_hz > 0")
        if self.model_batch < 1:
            raise ValueError(f"model_batch must be >= 1, got {self.model_batch}")


@dataclass
class PoseOutput:
    """One output frame.

    Attributes:
        seq: the device frame's seq (-1 for a filled frame).
        device_time_us: device clock, unwrapped (monotonic across wraps and reconnects).
        host_time_s: the device time mapped to the host clock (:class:`~.sync.ClockMapper`).
        arrival_s: host time the frame's bytes were read (a filled frame: that of the sample that
            revealed the gap).
        filled: True for a gap-filled frame.
        sample: the IMU sample in the calibration's site order (wxyz sensor-to-inertial,
            sensor-frame specific force).
        bone_ori: (S, 3, 3) calibrated bone orientations in G; acc_global: (S, 3) global free
            acceleration m/s^2; model_input: (72,) float32.
        pose: the model's :class:`PoseFrame` (None without an estimator).
    """

    seq: int
    device_time_us: int
    host_time_s: float
    arrival_s: float
    filled: bool
    sample: ImuSample
    bone_ori: np.ndarray
    acc_global: np.ndarray
    model_input: np.ndarray
    pose: PoseFrame | None


@dataclass
class StreamStats:
    """Counters of a run. ``frames``: IMU frames used (calibration included); ``poses``:
    outputs produced; ``filled``: samples synthesised for gaps; ``unfilled_gaps``: gaps longer
    than ``max_fill``. Frames not used: ``layout_errors`` (samples whose sites did not match),
    ``bad_samples`` (a quaternion that is no orientation, e.g. all zero before the sensor's
    fusion starts; per site in ``bad_quaternions``; the sample counts as missing and its slot is
    filled), ``late_samples`` (not after the previous sample in device time: a recurrent model
    cannot go back), ``other_frames`` (device_info, status, ack, unknown types),
    ``commands_ignored`` (command-type frames: our own echoed by a loop-back port, or a device
    breaking the protocol), ``malformed`` (per ``"message.field"`` in ``malformed_by_field``)."""

    frames: int = 0
    poses: int = 0
    filled: int = 0
    unfilled_gaps: int = 0
    layout_errors: int = 0
    bad_samples: int = 0
    bad_quaternions: dict[str, int] = field(default_factory=dict)
    late_samples: int = 0
    other_frames: int = 0
    commands_ignored: int = 0
    malformed: int = 0
    malformed_by_field: dict[str, int] = field(default_factory=dict)
    sink_errors: dict[str, int] = field(default_factory=dict)
    heading_resets: int = 0
    started_s: float = field(default_factory=time.perf_counter)
    first_frame_s: float | None = None
    last_frame_s: float | None = None
    stages: StageLatency = field(default_factory=StageLatency)

    @property
    def latency(self) -> LatencyHistogram:
        """Byte arrival to pose out of every frame so far (the breakdown's total)."""
        self.stages.fold()
        return self.stages.total

    def rate_hz(self) -> float | None:
        if self.first_frame_s is None or self.last_frame_s is None or self.frames < 2:
            return None
        span = self.last_frame_s - self.first_frame_s
        return (self.frames - 1) / span if span > 0 else None


@dataclass
class PipelineState:
    """Everything the loop carries between frames."""

    clock: ClockMapper = field(default_factory=ClockMapper)
    calibration: Calibration | None = None
    flow: CalibrationFlow | None = None
    last_sample: ImuSample | None = None
    last_time_us: int | None = None  # device time of the last sample used (calibration included)
    stats: StreamStats = field(default_factory=StreamStats)
    # site ids as bytes -> (order, is the identity) or None when the sites do not match
    order_cache: dict[bytes, tuple[np.ndarray, bool] | None] = field(default_factory=dict)


class Pipeline:
    """Source -> poses -> sinks. Use :meth:`run` (blocking, returns when done) or :meth:`poses`
    (a generator of outputs for programs); both open and close the source and sinks.

    ``calibration``: a fixed calibration; ``flow``: a guided calibration run on the first
    samples (outputs start once it is done); neither: :func:`identity_calibration`.
    ``on_calibrated(cal)`` is called when the flow finishes (e.g. to save it).
    """

    def __init__(self, source: Source, estimator: PoseEstimator | None = None, *,
                 calibration: Calibration | None = None, flow: CalibrationFlow | None = None,
                 sinks: list[Sink] | tuple[Sink, ...] = (), config: PipelineConfig = PipelineConfig(),
                 on_calibrated: Callable[[Calibration], None] | None = None):
        self.source = source
        self.estimator = estimator
        self.sinks = list(sinks)
        self.config = config
        self.on_calibrated = on_calibrated
        sites = flow.sites if flow is not None else (calibration.sites if calibration else source.info.sites)
        self.sites = tuple(sites)
        self._full_body = self.sites == SENSOR_SITES  # the TransPose input needs this order
        if estimator is not None and self.sites != SENSOR_SITES:
            raise InputError(source.info.name, "sites", f"the pose model needs the six sites {list(SENSOR_SITES)} "
                                                        f"in that order, the stream has {list(self.sites)}")
        self.state = PipelineState(calibration=calibration if flow is None else None, flow=flow)
        if self.state.calibration is None and flow is None:
            self.state.calibration = identity_calibration(self.sites)
        self._heading_reset = threading.Event()
        self._stop = threading.Event()
        self._sink_warned: set[str] = set()
        self.sensor_flags = SensorFlags(self.sites)  # per-sensor status bits, warned once each
        self.scheduling = "normal"
        self._infer_s = 0.0  # model time of the frame being processed (per-stage latency)
        # model_batch: outputs calibrated but not stepped yet, with their arrival, decoded and
        # start times (per-stage latency), in order
        self._batched = config.model_batch > 1 and callable(getattr(estimator, "step_many", None))
        self._pending: list[tuple[PoseOutput, float, float | None, float]] = []
        self._inline_sinks = list(self.sinks)
        self.sink_worker: SinkWorker | None = None

    # -- control (thread-safe) ---------------------------------------------------------------

    def request_heading_reset(self) -> None:
        """Turn the body frame so the pelvis faces forward at the next frame (any thread)."""
        self._heading_reset.set()

    def stop(self) -> None:
        """Ask :meth:`run` / :meth:`poses` to return after the current read (any thread)."""
        self._stop.set()

    @property
    def calibration(self) -> Calibration | None:
        return self.state.calibration

    @property
    def stats(self) -> StreamStats:
        return self.state.stats

    # -- the per-frame step ----------------------------------------------------------------------

    def process(self, arrival: Arrival) -> list[PoseOutput]:
        """One frame in -> the outputs it produces (none, one, or a gap fill and one)."""
        started_s = time.perf_counter()
        st = self.state
        stats = st.stats
        frame = arrival.frame
        # The source's decoder accounted the seq of every frame with a valid CRC (duplicates
        # never get here) and unwrapped its clock; a source without a tracker gives the raw one.
        t_us = frame.time_us if frame.time_us is not None else frame.timestamp_us
        if isinstance(frame, MalformedFrame):  # counted and logged by the source's decoder
            stats.malformed += 1
            stats.malformed_by_field[frame.key] = stats.malformed_by_field.get(frame.key, 0) + 1
            return []
        if isinstance(frame, Command):
            stats.commands_ignored += 1
            return []
        if not isinstance(frame, ImuSample):
            stats.other_frames += 1
            return []
        sample = self._in_site_order(frame)
        if sample is None:
            return []
        for warning in self.sensor_flags.observe(sample.status):
            log.warning("%s; counting further samples", warning)
        bad = unusable_quaternions(sample.quat_wxyz)
        if bad.any():
            self._count_bad_sample(bad)
            return []  # a missing sample: the next good one fills its slot (gap policy)
        if st.last_time_us is not None and t_us <= st.last_time_us:
            stats.late_samples += 1
            return []
        st.last_time_us = t_us
        sample.time_us = t_us
        stats.frames += 1
        stats.first_frame_s = stats.first_frame_s or arrival.arrival_s
        stats.last_frame_s = arrival.arrival_s
        st.clock.update(t_us * 1e-6, arrival.arrival_s)

        if st.flow is not None and not st.flow.done:
            cal = st.flow.feed(t_us * 1e-6, quat_wxyz_to_matrix(sample.quat_wxyz), sample.acc_m_s2)
            st.last_sample = sample
            if cal is not None:
                st.calibration = cal
                if self.estimator is not None:
                    self._step_pending()  # frames before the reset belong to the old stream
                    self.estimator.reset()
                st.last_sample = None  # the model starts with the next sample: no fill across
                if self.on_calibrated is not None:
                    self.on_calibrated(cal)
            return []

        outs: list[PoseOutput] = []
        self._infer_s = 0.0
        prev = st.last_sample
        if prev is not None:
            n = missing_samples(int(prev.time_us), t_us, 1e6 / self._rate())
            if n > self.config.max_fill:
                stats.unfilled_gaps += 1
            elif n:
                for f in fill_samples(prev, sample, n, self.config.gap_policy):
                    outs.append(self._output(f, arrival.arrival_s, True))
                stats.filled += n
        outs.append(self._output(sample, arrival.arrival_s, False))
        st.last_sample = sample
        stats.poses += len(outs)
        decoded_s = arrival.arrival_s if arrival.decoded_s is None else arrival.decoded_s
        if self._batched:  # stepped, written and timed by _flush, with the other frames of this read
            # one latency row per arrival, as below: on its sample's output (after the gap fills)
            self._pending.extend((out, arrival.arrival_s, decoded_s if i == len(outs) - 1 else None, started_s)
                                 for i, out in enumerate(outs))
            return []
        sinks_s = time.perf_counter()
        for out in outs:
            self._emit(out, arrival.arrival_s)
        done_s = time.perf_counter()
        # contiguous stages: calibrate is everything before the sinks except the model steps
        stats.stages.stamp(arrival.arrival_s, decoded_s, started_s, sinks_s - self._infer_s, sinks_s, done_s)
        return outs

    def _output(self, sample: ImuSample, arrival_s: float, filled: bool) -> PoseOutput:
        st = self.state
        ori = quat_wxyz_to_matrix(sample.quat_wxyz)
        bone, acc = st.calibration.apply(ori, sample.acc_m_s2)
        if self._heading_reset.is_set() and not filled and ROOT_SITE in self.sites:
            self._heading_reset.clear()
            st.calibration = st.calibration.heading_reset(bone[self.sites.index(ROOT_SITE)])
            st.stats.heading_resets += 1
            bone, acc = st.calibration.apply(ori, sample.acc_m_s2)
        x = model_input(bone, acc) if self._full_body else np.zeros(0, np.float32)
        pose = None
        if self.estimator is not None and not self._batched:
            t0 = time.perf_counter()
            pose = self.estimator.step(x)
            self._infer_s += time.perf_counter() - t0
        t = int(sample.time_us)
        return PoseOutput(int(sample.seq), t, st.clock.to_host(t * 1e-6), arrival_s, filled, sample, bone, acc, x,
                          pose)

    def _step_pending(self) -> float:
        """Step the model over the pending outputs that have no pose yet (one ``step_many``);
        returns the model time in seconds."""
        todo = [p[0] for p in self._pending if p[0].pose is None]
        if not todo or self.estimator is None:
            return 0.0
        t0 = time.perf_counter()
        poses = self.estimator.step_many(np.stack([o.model_input for o in todo]))
        for out, pose in zip(todo, poses):
            out.pose = pose
        return time.perf_counter() - t0

    def _flush(self) -> list[PoseOutput]:
        """``model_batch``: step, write and time the pending outputs; returns them in order."""
        if not self._pending:
            return []
        infer_s = self._step_pending()
        sinks_s = time.perf_counter()
        for out, arrival_s, _, _ in self._pending:
            self._emit(out, arrival_s)
        done_s = time.perf_counter()
        share = infer_s / len(self._pending)  # each frame's part of the chunk's model time
        for out, arrival_s, decoded_s, started_s in self._pending:
            if decoded_s is not None:
                self.state.stats.stages.stamp(arrival_s, decoded_s, started_s, sinks_s - share, sinks_s, done_s)
        outs = [p[0] for p in self._pending]
        self._pending = []
        return outs

    def _emit(self, out: PoseOutput, arrival_s: float) -> None:
        if self.sink_worker is not None:
            self.sink_worker.write(out, arrival_s)
        for sink in self._inline_sinks:
            try:
                sink.write(out)
            except OSError as exc:  # a network or disk hiccup must not stop the capture
                errs = self.state.stats.sink_errors
                errs[sink.name] = errs.get(sink.name, 0) + 1
                if sink.name not in self._sink_warned:
                    self._sink_warned.add(sink.name)
                    log.warning("sink %s failed (%s); counting further errors", sink.name, exc)

    def _count_bad_sample(self, bad: np.ndarray) -> None:
        stats = self.state.stats
        if stats.bad_samples == 0:
            log.warning("sample with an unusable quaternion (zero or far from unit norm) at %s: treated as "
                        "missing; counting further ones", [s for s, b in zip(self.sites, bad) if b])
        stats.bad_samples += 1
        for site, b in zip(self.sites, bad):
            if b:
                stats.bad_quaternions[site] = stats.bad_quaternions.get(site, 0) + 1

    def _in_site_order(self, sample: ImuSample) -> ImuSample | None:
        key = sample.site_ids.tobytes() if isinstance(sample.site_ids, np.ndarray) and \
            sample.site_ids.dtype == np.uint8 else bytes(np.asarray(sample.site_ids, np.uint8))
        cache = self.state.order_cache
        if key not in cache:
            ids = list(key)
            want = [site_id_of(s) for s in self.sites]
            match = None not in want and sorted(ids) == sorted(want)
            order = np.array([ids.index(w) for w in want]) if match else None
            # whether the order is the identity is decided once per layout, not per frame
            cache[key] = None if order is None else (order, bool(np.array_equal(order, np.arange(len(order)))))
            if order is None:
                log.error("samples carry sites %s, expected %s: skipping them", ids, want)
        entry = cache[key]
        if entry is None:
            self.state.stats.layout_errors += 1
            return None
        order, identity = entry
        if identity:
            return replace(sample)
        return replace(sample, site_ids=sample.site_ids[order], quat_wxyz=sample.quat_wxyz[order],
                       acc_m_s2=sample.acc_m_s2[order],
                       gyro_rad_s=None if sample.gyro_rad_s is None else sample.gyro_rad_s[order],
                       status=None if sample.status is None else sample.status[order])

    def _rate(self) -> float:
        return self.config.rate_hz or self.source.info.rate_hz

    # -- running ---------------------------------------------------------------------------------

    def description(self) -> StreamDescription:
        """What the sinks are opened with: the stream as known before the source connects."""
        info = self.source.info
        outputs = BASE_OUTPUTS + (("model_input",) if self._full_body else ()) + (
            ("pose",) if self.estimator is not None else ())
        return StreamDescription(sites=self.sites, rate_hz=float(self._rate()), protocol=info.protocol,
                                 source=info.as_json(), estimator=getattr(self.estimator, "name", None),
                                 outputs=outputs, live_stats=self.live_stats, calibration=lambda: self.calibration)

    def open(self) -> None:
        threaded = [s for s in self.sinks if s.blocking_io] if self.config.sink_thread else []
        self._inline_sinks = [s for s in self.sinks if s not in threaded]
        self.sink_worker = SinkWorker(threaded) if threaded else None
        if self.sinks:
            sinks, worker = tuple(self._inline_sinks), self.sink_worker

            def raw_listener(data: bytes) -> None:
                if worker is not None:
                    worker.write_raw(data)
                for sink in sinks:
                    sink.write_raw(data)

            self.source.raw_listener = raw_listener
        description = self.description()
        for sink in self.sinks:
            sink.open(description)
        self.source.open()
        if self.sink_worker is not None:
            self.sink_worker.start()  # after the source: a source that fails to open leaves no thread
        if self.config.realtime:
            from poseaug_stream.stream.realtime import request_realtime

            self.scheduling = request_realtime()

    def close(self) -> None:
        if self.config.realtime:
            from poseaug_stream.stream.realtime import restore_normal

            restore_normal()
        try:
            self.source.close()
        finally:
            try:
                if self.sink_worker is not None:
                    self.sink_worker.close()  # every queued frame written before the sinks close
            finally:
                for sink in self.sinks:
                    sink.close()

    def poses(self, seconds: float | None = None, max_frames: int | None = None,
              stop: Callable[[], bool] | None = None, idle_timeout_s: float | None = None) -> Iterator[PoseOutput]:
        """Run and yield every output until ``seconds`` of wall time, ``max_frames`` received
        frames, ``stop()`` true, :meth:`stop` called, a finite source exhausted, or no frame for
        ``idle_timeout_s`` after the first one."""
        self.open()
        try:
            t_end = None if seconds is None else time.perf_counter() + seconds
            while not self._stop.is_set():
                now = time.perf_counter()
                if t_end is not None and now >= t_end:
                    break
                if stop is not None and stop():
                    break
                if max_frames is not None and self.state.stats.frames >= max_frames:
                    break
                last = self.state.stats.last_frame_s
                if idle_timeout_s is not None and last is not None and now - last > idle_timeout_s:
                    break
                arrivals = self.source.read(self.config.read_timeout_s)
                if not arrivals and self.source.exhausted:
                    break
                for a in arrivals:
                    yield from self.process(a)
                    if len(self._pending) >= self.config.model_batch:
                        yield from self._flush()
                yield from self._flush()  # never hold a read's frames back for the next read
                if self.sink_worker is not None:
                    self.sink_worker.flush_raw()  # chunks that completed no pose (calibration, other frames)
        finally:
            self.close()

    def run(self, seconds: float | None = None, max_frames: int | None = None,
            stop: Callable[[], bool] | None = None, idle_timeout_s: float | None = None) -> StreamStats:
        """Blocking form of :meth:`poses`; returns the counters."""
        for _ in self.poses(seconds, max_frames, stop, idle_timeout_s):
            pass
        return self.state.stats

    def _sink_errors(self) -> dict[str, int]:
        errs = dict(self.state.stats.sink_errors)
        if self.sink_worker is not None:
            for name, n in dict(self.sink_worker.errors).items():
                errs[name] = errs.get(name, 0) + n
        return errs

    def live_stats(self) -> dict:
        """:meth:`stats_json` with latency percentiles over the last 256 frames (for displays)."""
        out = self.stats_json()
        lat = self.state.stats.latency
        for p in (50, 99):
            v = lat.recent_percentile(p)
            out[f"latency_p{p}_ms"] = None if v is None else round(v * 1e3, 4)
        return out

    def stats_json(self) -> dict:
        """The counters as JSON: at least frames, dropped, crc_errors, latency_p50_ms,
        latency_p99_ms, reconnects (latency = byte arrival to pose out, over the whole run), and
        ``latency_ms``: count, p50/p99/max/mean of the total and of each stage of
        :data:`~poseaug_stream.stream.latency.STAGES` over the frames that produced poses."""
        st = self.state
        s = st.stats
        src = self.source.stats
        lat = s.latency

        def ms(v):
            return None if v is None else round(v * 1e3, 4)

        out = {
            "frames": s.frames, "poses": s.poses, "dropped": src.dropped_frames, "seq_gaps": src.seq_gaps,
            "duplicates": src.duplicates, "out_of_order": src.out_of_order,
            "device_restarts": src.device_restarts, "long_gaps": src.long_gaps, "filled": s.filled,
            "unfilled_gaps": s.unfilled_gaps,
            "crc_errors": src.crc_errors, "cobs_errors": src.cobs_errors, "length_errors": src.length_errors,
            "bad_reports": src.bad_reports, "torn_frames": src.torn_frames, "reconnects": src.reconnects,
            "disconnects": src.disconnects,
            "disconnected_s": round(src.disconnected_s, 4), "layout_errors": s.layout_errors,
            "frames_seen": src.frames_seen if self.source.info.protocol == "poseaug" else None,
            "bad_samples": s.bad_samples, "bad_quaternions": dict(s.bad_quaternions), "late_samples": s.late_samples,
            "other_frames": s.other_frames, "commands_ignored": s.commands_ignored, "malformed": s.malformed,
            "malformed_by_field": dict(s.malformed_by_field), "version_errors": src.version_errors,
            "frames_pending": src.frames_pending,
            "latency_p50_ms": ms(lat.percentile(50)), "latency_p99_ms": ms(lat.percentile(99)),
            "latency_mean_ms": ms(lat.total / lat.count) if lat.count else None, "latency_max_ms": ms(lat.max or None),
            "latency_frames": lat.count, "latency_ms": s.stages.as_json(), "rate_hz": s.rate_hz(),
            "elapsed_s": round(time.perf_counter() - s.started_s, 3),
            "clock": {"offset_s": st.clock.offset_s, "drift_ppm": st.clock.drift_ppm},
            "sink_errors": self._sink_errors(), "sink_thread": None if self.sink_worker is None else
            self.sink_worker.as_json(), "heading_resets": s.heading_resets,
            "sensor_flags": self.sensor_flags.as_json(),
            "calibration": None if st.calibration is None else st.calibration.method,
            "estimator": getattr(self.estimator, "name", None), "scheduling": self.scheduling,
            "source": {**self.source.info.as_json(), **{k: v for k, v in src.as_dict().items() if k != "outages"}},
        }
        out["unaccounted"] = unaccounted_frames(out)
        return out
