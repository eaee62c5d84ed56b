"""PNG plot of an :class:`ImuSequence`: one row per sensor site, against time.

Columns: acceleration (x, y, z in m/s^2, in the sequence's own frame: global free acceleration or
sensor-frame specific force, as the title says), orientation as intrinsic Y-X-Z Euler angles in
degrees (yaw about global up, then pitch, then roll: the decomposition that keeps walking
heading in one curve; unwrapped over time, so a turn past 180 degrees stays one curve instead
of jumping by 360), and the gyroscope (deg/s, sensor frame) when present. Drawn with
matplotlib's Agg canvas directly (no pyplot state, safe off the main thread) and written
atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from poseaug_stream.body.rotations import matrix_to_euler
from poseaug_stream.data.imu_sequence import ImuSequence
from poseaug_stream.utils.atomic import atomic_path

_AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")
_ACC_LABEL = {"global": "free acc, global (m/s²)", "sensor": "specific force, sensor (m/s²)"}


def orientation_euler_deg(ori: np.ndarray) -> np.ndarray:
    """(T, S, 3, 3) orientations -> (T, S, 3) intrinsic Y-X-Z Euler angles (yaw, pitch, roll) in
    degrees, each unwrapped along time (steps of more than 180 degrees between frames taken as
    the short way round), so the values may leave -180..180."""
    return np.degrees(np.unwrap(matrix_to_euler(ori, "YXZ"), axis=0))


def plot_imu(imu: ImuSequence, path: str | Path, dpi: int = 100) -> Path:
    """Write a PNG of ``imu`` (S rows of acceleration / orientation / gyro panels) to ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    t = imu.timestamps_s if imu.timestamps_s is not None else np.arange(imu.num_frames) / imu.fps
    euler_deg = orientation_euler_deg(imu.ori)  # (T, S, 3): yaw, pitch, roll
    panels = [("acc", imu.acc_m_s2, _ACC_LABEL[imu.frame], ("x", "y", "z")),
              ("ori", euler_deg, "orientation, YXZ Euler (deg, unwrapped)", ("yaw", "pitch", "roll"))]
    if imu.gyro_rad_s is not None:
        panels.append(("gyro", np.degrees(imu.gyro_rad_s), "gyro, sensor (deg/s)", ("x", "y", "z")))
    rows, cols = imu.num_sensors, len(panels)
    fig = Figure(figsize=(4.5 * cols, 1.7 * rows + 0.8), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_2d(fig.subplots(rows, cols, sharex=True, squeeze=False))
    names = imu.sites or tuple(f"sensor {i}" for i in range(rows))
    for c, (_, data, title, labels) in enumerate(panels):
        axes[0, c].set_title(title, fontsize=9)
        for r in range(rows):
            ax = axes[r, c]
            for k in range(3):
                ax.plot(t, data[:, r, k], color=_AXIS_COLOURS[k], lw=0.8, label=labels[k])
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
            if c == 0:
                ax.set_ylabel(names[r], fontsize=8)
            if r == 0:
                ax.legend(fontsize=6, loc="upper right", ncol=3)
        axes[-1, c].set_xlabel("time (s)", fontsize=8)
    fig.suptitle(f"{imu.name or 'IMU'}: {imu.num_frames} frames at {imu.fps:g} Hz ({imu.source})", fontsize=9)
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return path
