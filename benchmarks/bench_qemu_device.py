"""The device library on an emulated Cortex-M3: the firmware image's size and the live path from
the emulated UART to pose out.

The firmware of ``firmware_protocol/qemu`` (built as ``make test-firmware`` builds it) boots on
QEMU's ``mps2-an385`` with its UART on a pty; the host streams it with a ``SerialSource`` and
runs the shipped online TransPose (ONNX, one thread) frame by frame. Reported:

- image: text/data/bss of the linked ELF, the motion table's share, and per object file (the
  protocol library, the application) from the linker map;
- stream: latency from the host read that completed a frame's bytes (QEMU writes each UART byte
  to the pty as the firmware stores it, so this is the emulated UART's output) to after the last
  sink (p50/p99/max, the stats' fields), frames, drops, CRC errors, the accounting against the
  firmware's own counter of IMU frames sent, the device clock's rate against the host's, the
  delivery jitter (arrival minus the device time mapped to the host clock, above its minimum),
  and QEMU's host CPU share while streaming and idle;
- resend: a start with the first 3 commands lost on the way in: time to the first sample.

Writes ``benchmarks/results/qemu_device.json``.

    .venv/bin/python benchmarks/bench_qemu_device.py [--seconds 30]
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from poseaug_stream.utils.atomic import atomic_write_json  # noqa: E402
from poseaug_stream.utils.machine import cpu_model, load_average_1m  # noqa: E402

RESULTS = REPO / "benchmarks" / "results" / "qemu_device.json"
CHECK = REPO / "firmware_protocol" / "qemu" / "check_image.sh"


def image_sizes(image: Path) -> dict:
    """check_image.sh's sizes, and the linked bytes per object file from the map."""
    r = subprocess.run(["sh", str(CHECK), str(image)], capture_output=True, text=True, check=True)
    m = re.search(r"text=(\d+) data=(\d+) bss=(\d+) bytes \(motion table (\d+), code (\d+)\)", r.stdout)
    text, data, bss, table, code = map(int, m.groups())
    per_object: dict[str, int] = defaultdict(int)
    mapped = image.with_suffix(".map").read_text().split("Linker script and memory map", 1)[1]
    # input sections: " .text.name  0xADDR  0xSIZE path/object.c.obj" (one line, or the name alone
    # on the line before when it is long); flash-resident ones only (.text/.rodata/.motion_table)
    pending = None
    for line in mapped.splitlines():
        parts = line.split()
        if len(parts) == 1 and parts[0].startswith((".text", ".rodata", ".motion_table")):
            pending = parts[0]
            continue
        if pending and len(parts) == 3 and parts[0].startswith("0x"):
            parts = [pending] + parts
        pending = None
        if len(parts) == 4 and parts[0].startswith((".text", ".rodata", ".motion_table")) and parts[1].startswith("0x"):
            size = int(parts[2], 16)
            if size:
                per_object[Path(parts[3]).name.replace(".c.obj", "").replace(".obj", "")] += size
    library = per_object.get("poseaug_proto", 0) + per_object.get("poseaug_proto_gen", 0)
    return {"text_bytes": text, "data_bytes": data, "bss_bytes": bss, "flash_bytes": text + data,
            "motion_table_bytes": table, "code_bytes": code, "protocol_library_bytes": library,
            "application_bytes": code - library, "flash_by_object": dict(sorted(per_object.items())),
            "check": r.stdout.strip()}


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def stream_run(image: Path, seconds: float, tmp: Path) -> dict:
    from poseaug_stream.stream.inference import load_estimator
    from poseaug_stream.stream.mock.qemu import QemuDevice
    from poseaug_stream.stream.pipeline import Pipeline
    from poseaug_stream.stream.sinks import CallbackSink
    from poseaug_stream.stream.sources import ReconnectPolicy, SerialSource, SerialSourceConfig

    estimator = load_estimator(None)
    link = str(tmp / "tty")
    points: list[tuple[float, int, int]] = []
    with QemuDevice(image=image, link=link) as dev:
        idle0, t_idle0 = cpu_seconds(dev.proc.pid), time.monotonic()
        time.sleep(3.0)
        idle_share = (cpu_seconds(dev.proc.pid) - idle0) / (time.monotonic() - t_idle0)
        src = SerialSource(SerialSourceConfig(link, reconnect=ReconnectPolicy(connect_timeout_s=5.0)))
        pipe = Pipeline(src, estimator, sinks=[CallbackSink(lambda o: points.append((o.arrival_s, o.device_time_us, o.seq)))])
        load = load_average_1m()
        c0, t0 = cpu_seconds(dev.proc.pid), time.monotonic()
        pipe.run(seconds=seconds)
        stream_share = (cpu_seconds(dev.proc.pid) - c0) / (time.monotonic() - t0)
        stats = pipe.stats_json()
        statuses = [ev for ev in dev.log.events if ev["event"] == "status"]
    arrival = np.array([p[0] for p in points])
    device_s = np.array([p[1] for p in points]) * 1e-6
    seqs = np.array([p[2] for p in points])
    rate = float(np.polyfit(arrival, device_s, 1)[0])
    delay = (arrival - arrival[0]) - (device_s - device_s[0]) / rate
    delay -= delay.min()
    # the firmware keeps streaming after the host stops reading: compare at its last heartbeat
    # inside the run (it logs how many IMU frames it had sent before that status frame's seq)
    inside = [ev for ev in statuses if ev["seq"] <= seqs.max()]
    check = inside[-1] if inside else None
    accounting = None if check is None else {
        "status_seq": check["seq"], "firmware_imu_sent": check["imu_sent"],
        "host_imu_received": int((seqs < check["seq"]).sum()),
        "exact": check["imu_sent"] == int((seqs < check["seq"]).sum()) and check["tx_dropped"] == 0}
    return {
        "seconds": seconds, "estimator": stats["estimator"], "frames": stats["frames"], "poses": stats["poses"],
        "dropped": stats["dropped"], "crc_errors": stats["crc_errors"], "unaccounted": stats["unaccounted"],
        "rate_hz": stats["rate_hz"], "latency_p50_ms": stats["latency_p50_ms"], "latency_p99_ms": stats["latency_p99_ms"],
        "latency_mean_ms": stats["latency_mean_ms"], "latency_max_ms": stats["latency_max_ms"],
        "device_clock_per_host_s": round(rate, 6),
        "delivery_jitter_p50_ms": round(float(np.percentile(delay, 50)) * 1e3, 3),
        "delivery_jitter_p99_ms": round(float(np.percentile(delay, 99)) * 1e3, 3),
        "qemu_cpu_share_streaming": round(stream_share, 4), "qemu_cpu_share_idle": round(idle_share, 4),
        "accounting": accounting,
        "commands": {k: stats["source"][k] for k in ("commands_sent", "command_resends", "command_timeouts", "acks")},
        "load_average_1m_before": load,
    }


def resend_run(image: Path, tmp: Path, drop: int = 3) -> dict:
    from poseaug_stream.stream.mock.qemu import QemuDevice
    from poseaug_stream.stream.protocol.messages import ImuSample
    from poseaug_stream.stream.sources import ReconnectPolicy, SerialSource, SerialSourceConfig

    link = str(tmp / "tty-drop")
    with QemuDevice(image=image, link=link, drop_commands=drop) as dev:
        src = SerialSource(SerialSourceConfig(link, reconnect=ReconnectPolicy(connect_timeout_s=5.0)))
        t0 = time.perf_counter()
        first = None
        with src:
            while first is None and time.perf_counter() - t0 < 10:
                if any(isinstance(a.frame, ImuSample) for a in src.read(0.02)):
                    first = time.perf_counter() - t0
            st = src.stats
        lost = dev.log.counters().get("commands_dropped")
    return {"commands_lost": lost, "first_sample_after_s": None if first is None else round(first, 3),
            "commands_sent": st.commands_sent, "command_resends": st.command_resends,
            "command_timeouts": st.command_timeouts}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="length of the streaming run")
    args = ap.parse_args()
    from poseaug_stream.stream.mock.qemu import MACHINE, QEMU, build_image

    image = build_image()
    version = subprocess.run([QEMU, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    results = {"benchmark": "qemu_device", "command": f"python benchmarks/bench_qemu_device.py --seconds {args.seconds:g}",
               "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
               "machine": {"cpu_model": cpu_model(), "cores": os.cpu_count(), "python": platform.python_version(),
                           "platform": platform.platform()},
               "qemu": {"version": version, "machine": MACHINE, "cpu": "cortex-m3", "icount": None},
               "image": image_sizes(image)}
    with tempfile.TemporaryDirectory() as tmp:
        print(f"streaming {args.seconds:g} s from the emulated board ...", flush=True)
        results["stream"] = stream_run(image, args.seconds, Path(tmp))
        print("start with 3 commands lost ...", flush=True)
        results["resend"] = resend_run(image, Path(tmp))
    atomic_write_json(RESULTS, results)
    s, i = results["stream"], results["image"]
    print(f"image: text {i['text_bytes']} B (table {i['motion_table_bytes']} B, library {i['protocol_library_bytes']} B), "
          f"bss {i['bss_bytes']} B; latency p50 {s['latency_p50_ms']} ms p99 {s['latency_p99_ms']} ms over "
          f"{s['frames']} frames; wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
