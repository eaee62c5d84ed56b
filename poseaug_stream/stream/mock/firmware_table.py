"""The motion table the emulated firmware (``firmware_protocol/qemu``) streams from flash.

Made at build time by ``firmware_protocol/qemu/make_motion_table.py``, which calls
:func:`motion_table_recording` and writes :func:`motion_table_c` into the build folder: a few
seconds of virtual IMUs of a generated walk (sensors on the bones, no noise, inertial frame = G),
quantised to the wire's fixed point by the host encoder's own ``quantize_imu``. Tests call the
same function to know, value for value, what the firmware must send: sample ``k`` after a
``cmd_start`` is table row ``k mod rows`` (the device keeps its row across stop/start).
"""

from __future__ import annotations

import numpy as np

from poseaug_stream.stream.protocol.recording import DeviceRecording, recording_from_imu_sequence

#: The table the firmware build uses (4 s at 60 Hz: 240 rows, 30 KB of flash for six sensors).
TABLE_KIND = "walk"
TABLE_SECONDS = 4.0
TABLE_RATE_HZ = 60
TABLE_SEED = 0


def motion_table_recording(seconds: float = TABLE_SECONDS, rate_hz: int = TABLE_RATE_HZ,
                           seed: int = TABLE_SEED) -> DeviceRecording:
    """The table as wire integers (six sensors in the protocol's site order, with gyro)."""
    from poseaug_stream.data.procedural import generate_motion
    from poseaug_stream.imu.synth import synthesize_imu

    motion = generate_motion(TABLE_KIND, seconds=seconds, seed=seed, fps=float(rate_hz))
    return recording_from_imu_sequence(synthesize_imu(motion, frame="sensor"))


def _ints(values) -> str:
    return ", ".join(str(int(v)) for v in values)


def motion_table_c(rec: DeviceRecording, origin: str = "") -> str:
    """``motion_table.c`` (see ``firmware_protocol/qemu/motion_table.h``) for ``rec``."""
    if rec.gyro_raw is None:
        raise ValueError("the firmware table needs gyro values")
    rate = int(round(rec.rate_hz))
    if abs(rec.rate_hz - rate) > 1e-9:
        raise ValueError(f"the firmware schedules whole-hertz rates, got {rec.rate_hz}")
    t, n = rec.status.shape
    rows = []
    for i in range(t):
        for s in range(n):
            rows.append(f"    {{{int(rec.status[i, s])}, {{{_ints(rec.quat_q14[i, s])}}}, "
                        f"{{{_ints(rec.acc_raw[i, s])}}}, {{{_ints(rec.gyro_raw[i, s])}}}}},")
    head = [
        "/* GENERATED at build time by firmware_protocol/qemu/make_motion_table.py"
        + (f" ({origin})" if origin else "") + ". Do not edit or commit. */",
        '#include "motion_table.h"',
        "",
        f"const uint16_t motion_rate_hz = {rate};",
        f"const uint32_t motion_samples = {t};",
        f"const uint8_t motion_sensor_count = {n};",
        "const uint8_t motion_has_gyro = 1;",
        f"const uint8_t motion_site_ids[] = {{{_ints(rec.site_ids)}}};",
        "/* status, quat_wxyz (Q14), acc_m_s2 (200 LSB per m/s^2), gyro_rad_s (512 LSB per rad/s) */",
        '__attribute__((section(".motion_table"))) const motion_sensor_rec motion_table[] = {',
    ]
    return "\n".join(head + rows + ["};", ""])


def expected_rows(rec: DeviceRecording, first_row: int, count: int) -> np.ndarray:
    """Table row indices of ``count`` consecutive samples starting at ``first_row`` (looped)."""
    return (first_row + np.arange(count)) % rec.num_samples
