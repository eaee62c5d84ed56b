"""The standing fuzz run of the wire protocol (issue 13): a hostile device, >= 1,000,000 inputs.

An input is one thing a device could put on the wire: a valid frame, a valid-CRC frame with one
field mutated (every header field and every field of every message in the schema, the IMU
records' sites, status, quaternions, accelerations and rates included, set to 0, 1, the type's
extremes, just outside the schema range or random), a payload cut short or extended, or byte
damage (a bit flip, junk, a delimiter inside a frame, runs of 0x00). Inputs are concatenated
into streams of ``--batch`` inputs (the sequence tracker sees duplicates, jumps and wraps
across them) and every stream goes through

- the streaming decoder, fed in random chunks, and the vectorised decoder (random block and
  batch sizes): frames and counters must be identical, and the decoder identity
  ``frames_seen == frames + malformed + duplicates + version/crc/cobs/length errors`` must hold;
  a stream that disagrees is bisected down to the inputs that cause it;
- every ``--pipeline-every``-th stream also through the whole Pipeline (replay source), whose
  stats JSON must leave 0 frames unaccounted.

Any exception is caught, counted and its traceback kept; the run goes on. Seeded; progress with
tqdm; prints and writes the counts to ``benchmarks/results/fuzz_protocol.json``.

    .venv/bin/python benchmarks/fuzz_protocol.py [--inputs 1000000] [--batch 250] [--seed 13]
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import time
import traceback
from collections import Counter
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from poseaug_stream.stream.protocol import layout  # noqa: E402
from poseaug_stream.stream.protocol.capture import decode_capture  # noqa: E402
from poseaug_stream.stream.protocol.decoder import StreamDecoder  # noqa: E402
from poseaug_stream.stream.protocol.framing import VERSION_BYTE, encode_frame  # noqa: E402
from poseaug_stream.stream.protocol.messages import (ImuSample, MalformedFrame, encode_message,  # noqa: E402
                                                     imu_payload_raw)
from poseaug_stream.utils.atomic import atomic_write_json  # noqa: E402
from poseaug_stream.utils.machine import LoadRecord, cpu_model, usable_cores  # noqa: E402

OUT = REPO / "benchmarks" / "results" / "fuzz_protocol.json"
PERIOD_US = 16667
_FMT = {"u8": "B", "i8": "b", "u16": "H", "i16": "h", "u32": "I", "i32": "i"}
_LIMITS = {"u8": (0, 0xFF), "i8": (-0x80, 0x7F), "u16": (0, 0xFFFF), "i16": (-0x8000, 0x7FFF),
           "u32": (0, 0xFFFFFFFF), "i32": (-0x80000000, 0x7FFFFFFF)}
MESSAGES = {name: spec for name, spec in layout.MESSAGES.items()}
IMU = MESSAGES["imu_sample"]
REC_FIELDS = IMU["repeat"]["fields"] + IMU["repeat"]["optional"]


def _targets() -> list[str]:
    """Every mutation target: header fields, each message's fields, the IMU record fields, damage."""
    out = [f"header.{name}" for name, *_ in layout.HEADER_FIELDS]
    for name, spec in MESSAGES.items():
        out += [f"{name}.{f[0]}" for f in spec["fields"]]
        out += [f"{name}.payload_cut", f"{name}.payload_extend", f"{name}.valid"]
    out += [f"imu_sample.sensors.{f[0]}" for f in REC_FIELDS]
    out += ["bytes.flip", "bytes.junk", "bytes.delimiter_inside", "bytes.zero_run"]
    return out


TARGETS = _targets()


class Generator:
    """Seeded inputs, one at a time, with the sender's seq and clock carried between them."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.seq = int(rng.integers(0, 0x10000))
        self.ts = int(rng.integers(0, 2**32))

    def _value(self, t: str, rng_lo_hi: tuple | None) -> int:
        lo, hi = _LIMITS[t]
        picks = [0, 1, lo, hi, int(self.rng.integers(lo, hi, endpoint=True))]
        if rng_lo_hi is not None:
            a, b = (x for x in rng_lo_hi)
            for v in (a, b) if isinstance(b, int) else (a,):
                picks += [v - 1, v, v + 1]
            if isinstance(b, int):
                picks.append(b + 1)
        v = picks[int(self.rng.integers(len(picks)))]
        return min(hi, max(lo, v))

    def _imu_payload(self) -> tuple[bytearray, int, bool]:
        rng = self.rng
        n = int(rng.choice([6, 6, 6, 1, 2, 8]))
        gyro = bool(rng.integers(2))
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        quat = np.rint(q * 16384).astype(np.int16)
        acc = np.rint((np.array([0.0, 9.81, 0.0]) + rng.normal(scale=2.0, size=(n, 3))) * 200).astype(np.int16)
        gy = np.rint(rng.normal(scale=2.0, size=(n, 3)) * 512).astype(np.int16) if gyro else None
        status = np.full(n, 1 | (3 << 4), np.uint8)
        return bytearray(imu_payload_raw(np.arange(n, dtype=np.uint8), status, quat, acc, gy)), n, gyro

    def _base_payload(self, name: str) -> bytearray:
        rng = self.rng
        if name == "imu_sample":
            return self._imu_payload()[0]
        spec = MESSAGES[name]
        out = bytearray()
        for fname, t, count, _ in spec["fields"]:
            if fname == "sensor_count":
                out += struct.pack("<B", 6)
            elif fname == "sample_rate_hz":
                out += struct.pack("<H", 60)
            elif fname == "max_rate_hz":
                out += struct.pack("<H", 400)
            elif isinstance(count, str):
                out += bytes(range(6))
            else:
                lo, hi = _LIMITS[t]
                k = count or 1
                out += struct.pack(f"<{k}{_FMT[t]}", *(int(v) for v in rng.integers(lo, hi, size=k, endpoint=True)))
        return out

    def next(self) -> tuple[str, bytes]:
        """One input: (its target, its wire bytes)."""
        rng = self.rng
        target = TARGETS[int(rng.integers(len(TARGETS)))]
        group, _, what = target.partition(".")
        if group == "bytes" and what in ("junk", "zero_run"):
            size = int(rng.integers(1, 300))
            data = rng.integers(0, 256, size=size, dtype=np.uint8).tobytes() if what == "junk" else bytes(size)
            return target, data
        name = "imu_sample" if group in ("header", "bytes") else group
        spec = MESSAGES[name]
        msg_type, version = spec["id"], VERSION_BYTE
        self.seq = (self.seq + 1) & 0xFFFF
        self.ts = (self.ts + PERIOD_US) & 0xFFFFFFFF
        seq, ts = self.seq, self.ts
        payload = self._base_payload(name)
        if group == "header":
            if what == "version":
                version = int(rng.choice([0x11, 0x1F, 0x20, 0x00, 0xFF, int(rng.integers(256))]))
            elif what == "msg_type":
                msg_type = int(rng.integers(256))
                payload = bytearray(rng.integers(0, 256, size=int(rng.integers(0, 60)), dtype=np.uint8).tobytes())
            elif what == "seq":
                seq = (seq + int(rng.choice([-1, -2, 1, 40, 0x7FFF, 0x8000, int(rng.integers(0x10000))]))) & 0xFFFF
                self.seq = seq if rng.integers(2) else self.seq
            else:
                ts = (ts + int(rng.choice([-PERIOD_US, -2**31, 2**31, 2**32 - 1, int(rng.integers(2**32))]))) \
                    & 0xFFFFFFFF
        elif what == "payload_cut":
            payload = payload[:int(rng.integers(0, len(payload) + 1))]
        elif what == "payload_extend":
            payload += rng.integers(0, 256, size=int(rng.integers(1, 20)), dtype=np.uint8).tobytes()
        elif what.startswith("sensors."):
            payload, n, gyro = self._imu_payload()
            fname = what.split(".", 1)[1]
            _, t, count, off = next(f for f in REC_FIELDS if f[0] == fname)
            rec = 22 if gyro else 16
            i = int(rng.integers(n))
            at = IMU["fixed_len"] + i * rec + off
            if at < len(payload):
                k = count or 1
                if fname == "quat_wxyz" and rng.integers(2):  # whole quaternions: zero, huge, near unit
                    vals = [(0, 0, 0, 0), (32767,) * 4, (-32768,) * 4, (16384, 5, -5, 0), (8192, 0, 0, 0)]
                    struct.pack_into("<4h", payload, at, *vals[int(rng.integers(len(vals)))])
                else:
                    j = int(rng.integers(k))
                    struct.pack_into(f"<{_FMT[t]}", payload, at + j * struct.calcsize(_FMT[t]), self._value(t, None))
        elif group != "bytes" and what != "valid":
            f = next(f for f in spec["fields"] if f[0] == what)
            fname, t, count, off = f
            if isinstance(count, str):  # the variable array: random ids
                payload[off:] = rng.integers(0, 256, size=max(0, len(payload) - off), dtype=np.uint8).tobytes()
            else:
                k = count or 1
                j = int(rng.integers(k))
                struct.pack_into(f"<{_FMT[t]}", payload, off + j * struct.calcsize(_FMT[t]),
                                 self._value(t, spec["ranges"].get(fname)))
        wire = encode_frame(msg_type, seq, ts, bytes(payload[:244]), version)
        if group == "bytes":
            b = bytearray(wire)
            if what == "flip":
                pos = int(rng.integers(len(b) - 1))
                b[pos] ^= 1 << int(rng.integers(8))
            else:
                b.insert(int(rng.integers(1, len(b) - 1)), 0)
            wire = bytes(b)
        return target, wire


def _decoder_identity(s) -> int:
    return s.frames_seen - (s.frames + s.malformed + s.duplicates + s.version_errors + s.crc_errors
                            + s.cobs_errors + s.length_errors)


def compare(stream: bytes, rng: np.random.Generator) -> list[str]:
    """Problems found on one stream (empty when both decoders agree and the identity holds)."""
    problems = []
    dec = StreamDecoder()
    cuts = np.sort(rng.integers(0, len(stream) + 1, size=int(rng.integers(0, 12))))
    out = []
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(stream)]):
        out += [f for f in dec.feed(stream[int(a):int(b)]) if not isinstance(f, MalformedFrame)]
    cap = decode_capture(stream, block_bytes=int(rng.choice([97, 4096, 1 << 20])),
                         batch_frames=int(rng.choice([3, 64, 1 << 16])))
    if cap.stats.as_dict() != dec.stats.as_dict():
        a, b = cap.stats.as_dict(), dec.stats.as_dict()
        problems.append("counters differ: " + ", ".join(f"{k} {a[k]} != {b[k]}" for k in a if a[k] != b[k]))
    if _decoder_identity(dec.stats):
        problems.append(f"decoder identity off by {_decoder_identity(dec.stats)}")
    others = [f for f in out if not isinstance(f, ImuSample)]
    if [encode_message(f) for f in others] != [encode_message(f) for f in cap.other_frames] or \
            [f.time_us for f in others] != [f.time_us for f in cap.other_frames]:
        problems.append("non-IMU frames differ")
    imu = [f for f in out if isinstance(f, ImuSample) and f.num_sensors == cap.num_sensors]
    if cap.num_frames != len(imu) or (imu and not (
            cap.seq.tolist() == [f.seq for f in imu] and cap.time_us.tolist() == [f.time_us for f in imu]
            and np.array_equal(cap.quat_wxyz, np.stack([f.quat_wxyz for f in imu]))
            and np.array_equal(cap.acc_m_s2, np.stack([f.acc_m_s2 for f in imu]))
            and np.array_equal(cap.site_ids, np.stack([f.site_ids for f in imu]))
            and np.array_equal(cap.status, np.stack([f.status for f in imu])))):
        problems.append("IMU frames differ")
    return problems


def pipeline_unaccounted(stream: bytes) -> int:
    from poseaug_stream.stream.pipeline import Pipeline
    from poseaug_stream.stream.sources import ReplaySource

    pipe = Pipeline(ReplaySource(stream, speed=0), None)
    pipe.run()
    return int(pipe.stats_json()["unaccounted"])


def main(argv: list[str] | None = None) -> int:
    import logging

    from tqdm import tqdm

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--inputs", type=int, default=1_000_000)
    ap.add_argument("--batch", type=int, default=250, help="inputs per stream")
    ap.add_argument("--pipeline-every", type=int, default=20, help="every N-th stream also through the Pipeline")
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    logging.disable(logging.WARNING)  # the sources log every kind of malformed frame once per stream

    load = LoadRecord.current()
    rng = np.random.default_rng(args.seed)
    gen = Generator(rng)
    targets: Counter[str] = Counter()
    totals: Counter[str] = Counter()
    malformed_by_field: Counter[str] = Counter()
    exceptions: list[dict] = []
    mismatches: list[dict] = []
    n_exc = n_mismatch = n_pipeline = n_pipeline_bad = 0
    t0, cpu0 = time.perf_counter(), time.process_time()
    n_batches = (args.inputs + args.batch - 1) // args.batch
    done = 0
    for b in tqdm(range(n_batches), unit="stream", desc="fuzz", mininterval=5.0):
        k = min(args.batch, args.inputs - done)
        items = [gen.next() for _ in range(k)]
        done += k
        for target, _ in items:
            targets[target] += 1
        stream = b"".join(w for _, w in items)
        totals["bytes"] += len(stream)
        try:
            problems = compare(stream, rng)
            if problems:
                n_mismatch += 1
                culprits = [t for t, w in items if compare(w, np.random.default_rng(0))]
                if len(mismatches) < 20:
                    mismatches.append({"stream": b, "problems": problems, "inputs_alone": culprits,
                                       "hex": stream.hex() if len(stream) < 4000 else None})
            st = StreamDecoder()
            st.feed(stream)
            for key in ("frames_seen", "frames", "malformed", "duplicates", "version_errors", "crc_errors",
                        "cobs_errors", "length_errors", "unknown_type", "dropped_frames", "out_of_order"):
                totals[key] += getattr(st.stats, key)
            malformed_by_field.update(st.stats.malformed_by_field)
            if b % args.pipeline_every == 0:
                n_pipeline += 1
                n_pipeline_bad += pipeline_unaccounted(stream) != 0
        except Exception as exc:  # the point of the run: count and keep every uncaught exception
            n_exc += 1
            if len(exceptions) < 20:
                exceptions.append({"stream": b, "error": repr(exc), "traceback": traceback.format_exc(),
                                   "hex": stream.hex() if len(stream) < 4000 else None})
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    load = LoadRecord(load.load_average_1m, load.usable_cores, cpu / wall if wall > 0 else None)
    mutated = sum(v for t, v in targets.items() if not t.endswith(".valid") and not t.startswith("bytes."))
    result = {
        "command": "python benchmarks/fuzz_protocol.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "seed": args.seed, "inputs": done, "streams": n_batches, "inputs_per_stream": args.batch,
        "valid_crc_mutations": mutated, "targets": dict(sorted(targets.items())), "totals": dict(totals),
        "malformed_by_field": dict(sorted(malformed_by_field.items())),
        "decoder_mismatches": n_mismatch, "uncaught_exceptions": n_exc,
        "pipeline_streams": n_pipeline, "pipeline_unaccounted_streams": n_pipeline_bad,
        "wall_s": round(wall, 1), "cpu_s": round(cpu, 1), "inputs_per_s": round(done / wall, 1),
        "machine": {"cpu_model": cpu_model(), "usable_cores": usable_cores(), "python": sys.version.split()[0],
                    "numpy": np.__version__},
        "load": {**load.as_json(), "quiet": load.quiet, "described": load.describe()},
        "mismatches": mismatches, "exceptions": exceptions,
    }
    atomic_write_json(args.out, result)
    print(f"fuzz_protocol: {done:,} inputs ({mutated:,} valid-CRC field mutations over {len(targets)} targets) "
          f"in {n_batches:,} streams, {totals['bytes']:,} bytes, {totals['frames_seen']:,} frames seen; "
          f"decoder mismatches {n_mismatch}, uncaught exceptions {n_exc}, pipeline streams {n_pipeline} "
          f"({n_pipeline_bad} with unaccounted frames); {wall:.0f} s wall ({load.describe()}); wrote {args.out}")
    return 0 if n_exc == n_mismatch == n_pipeline_bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
