"""``poseaug protocol ...``: decode captures, check the golden vectors, encode IMU files for the wire."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import read_input_bytes


def register(groups) -> None:
    g = groups.group("protocol", "the wearable wire protocol: decode captures, golden vectors, encode")

    p = g.add_parser("decode", help="frame counts, rate, gaps and errors of a recorded byte stream")
    p.add_argument("file", type=Path, help="raw capture of the device byte stream (or HID reports with --hid)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument("--hid", action="store_true", help="the file is a sequence of 64-byte HID reports")
    p.add_argument("--streaming", action="store_true",
                   help="use the incremental decoder instead of the vectorised one (same results, slower)")
    p.set_defaults(func=_decode)

    p = g.add_parser("vectors", help="check the committed golden vectors against the Python codec")
    mode = p.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="decode, compare fields, re-encode, compare bytes")
    mode.add_argument("--write", type=Path, metavar="DIR", help="write the Python encoding of every vector to DIR")
    p.add_argument("--dir", type=Path, default=None, help="vector folder (default: firmware_protocol/vectors)")
    p.set_defaults(func=_vectors)

    p = g.add_parser("encode", help="turn an IMU .npz (frame='sensor') into a capture or a virtual_device recording")
    p.add_argument("file", type=Path, help="ImuSequence .npz written by 'poseaug imu ...'")
    p.add_argument("-o", "--output", required=True, type=Path,
                   help="file to write: wire bytes (--format capture) or a virtual_device recording (.pimu)")
    p.add_argument("--format", choices=("capture", "recording"), default="capture",
                   help="capture: protocol frames (.bin); recording: virtual_device input (.pimu)")
    p.add_argument("--start-seq", type=int, default=0,
                   help="sequence number of the first frame (taken mod 65536, as the u16 wire field wraps; default 0)")
    p.set_defaults(func=_encode)


def decode_summary(path: Path, hid: bool = False, streaming: bool = False) -> dict:
    """Counters and IMU summary of a capture file as a JSON-able dict."""
    from poseaug_stream.stream.protocol import HidReassembler, StreamDecoder, decode_capture
    from poseaug_stream.stream.protocol.hid import REPORT_LEN

    data = read_input_bytes(path)
    bad_reports = None
    if hid:
        if len(data) % REPORT_LEN:
            raise InputError(path, None, f"{len(data)} bytes is not a whole number of {REPORT_LEN}-byte reports")
        reasm = HidReassembler()
        data = b"".join(reasm.feed(data[i:i + REPORT_LEN]) for i in range(0, len(data), REPORT_LEN))
        bad_reports = reasm.bad_reports
    if streaming:
        from poseaug_stream.stream.protocol import ImuSample

        dec = StreamDecoder()
        frames = dec.feed(data)
        stats = dec.stats
        imu = [f for f in frames if isinstance(f, ImuSample)]
        if imu:  # the same layout rule as the vectorised path: the most common sensor count
            counts = [f.num_sensors for f in imu]
            sensors = max(set(counts), key=lambda c: (counts.count(c), -c))
            skipped = len(imu) - counts.count(sensors)
            imu = [f for f in imu if f.num_sensors == sensors]
        else:
            sensors, skipped = 0, 0
        times = [f.time_us for f in imu]
        sites = [int(i) for i in imu[0].site_ids] if imu else []
    else:
        cap = decode_capture(data)
        stats = cap.stats
        skipped = cap.skipped_layout
        times = cap.time_us.tolist()
        sensors = cap.num_sensors if cap.num_frames else 0
        sites = [int(i) for i in cap.site_ids[0]] if cap.num_frames else []
    rate = None
    if len(times) > 1:
        import numpy as np

        step = float(np.median(np.diff(times)))
        rate = round(1e6 / step, 3) if step > 0 else None
    out = {"file": str(path), "bytes": len(data), "imu_frames": len(times), "imu_other_layout": skipped,
           "sensors": sensors, "site_ids": sites,
           "rate_hz": rate, "duration_s": round((times[-1] - times[0]) / 1e6, 6) if len(times) > 1 else 0.0,
           **stats.as_dict()}
    if bad_reports is not None:
        out["hid_bad_reports"] = bad_reports
    return out


def _decode(args: argparse.Namespace) -> int:
    info = decode_summary(args.file, hid=args.hid, streaming=args.streaming)
    # An empty capture is a result, not an error (rc 0: scripts decoding many files keep going),
    # but it is never silent: one line on stderr, apart from the --json output on stdout.
    if info["bytes"] == 0:
        print(f"poseaug: note: {info['file']}: empty file (0 bytes), no frames", file=sys.stderr)
    elif info["frames"] == 0:
        print(f"poseaug: note: {info['file']}: no valid frame in {info['bytes']} bytes "
              f"({info['frames_seen']} chunks rejected)", file=sys.stderr)
    if args.json:
        print(json.dumps(info))
        return 0
    print(f"{info['file']}: {info['bytes']} bytes, {info['frames']} frames "
          + ", ".join(f"{k} {v}" for k, v in sorted(info["frames_by_type"].items())))
    rate = "n/a" if info["rate_hz"] is None else f"{info['rate_hz']:g} Hz"
    other = f" (+{info['imu_other_layout']} with another sensor count)" if info["imu_other_layout"] else ""
    print(f"  imu: {info['imu_frames']} frames x {info['sensors']} sensors{other}, rate {rate}, "
          f"duration {info['duration_s']:g} s")
    print(f"  gaps: {info['seq_gaps']} ({info['dropped_frames']} frames dropped), duplicates {info['duplicates']}, "
          f"out of order {info['out_of_order']}, seq wraps {info['seq_wraps']}, clock wraps {info['timestamp_wraps']}")
    print(f"  errors: crc {info['crc_errors']}, cobs {info['cobs_errors']}, length {info['length_errors']} "
          f"(resyncs {info['resyncs']}, {info['bytes_discarded']} bytes discarded), version {info['version_errors']}, "
          f"malformed {info['malformed']}, unknown type {info['unknown_type']}")
    return 0


def _vectors(args: argparse.Namespace) -> int:
    from poseaug_stream.stream.protocol.vectors import VECTOR_FILES, check_vectors, default_vectors_dir, vector_bytes
    from poseaug_stream.utils.atomic import atomic_write_bytes

    if args.write is not None:
        for name in VECTOR_FILES:
            atomic_write_bytes(args.write / name, vector_bytes(name))
        print(f"wrote {len(VECTOR_FILES)} vector files to {args.write}")
        return 0
    directory = args.dir or default_vectors_dir()
    if directory is None or not Path(directory).is_dir():
        raise InputError(directory or "firmware_protocol/vectors", None,
                         "vector folder not found (run from the repository or pass --dir)")
    problems = check_vectors(directory)
    for p in problems:
        print(f"FAIL {p}")
    if problems:
        return 1
    sizes = ", ".join(f"{n} {(Path(directory) / n).stat().st_size} B" for n in VECTOR_FILES)
    print(f"golden vectors OK ({directory}): {sizes}")
    return 0


def _encode(args: argparse.Namespace) -> int:
    from poseaug_stream.data.imu_sequence import load_imu
    from poseaug_stream.stream.protocol import encode_imu_sequence
    from poseaug_stream.stream.protocol.recording import recording_from_imu_sequence, save_recording
    from poseaug_stream.utils.atomic import atomic_write_bytes

    imu = load_imu(args.file)
    if args.format == "recording":
        rec = recording_from_imu_sequence(imu)
        save_recording(args.output, rec)
        print(f"wrote {args.output}: {rec.num_samples} samples x {len(rec.site_ids)} sensors at {rec.rate_hz:g} Hz")
    else:
        data = encode_imu_sequence(imu, start_seq=args.start_seq)
        atomic_write_bytes(args.output, data)
        print(f"wrote {args.output}: {imu.num_frames} frames, {len(data)} bytes")
    return 0
