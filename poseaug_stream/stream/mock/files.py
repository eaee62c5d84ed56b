"""What a mock device can play: any IMU file of this package, as a sensor-frame ImuSequence.

- ``.npz`` written by ``save_imu`` (``frame="global"`` is converted to sensor-frame specific
  force with its own orientations) or a stream recording (``poseaug stream --record``: the IMU
  exactly as it was received, inertial-frame quaternions);
- ``.pimu``, the C ``virtual_device`` recording;
- anything else: a raw capture of the device byte stream (``.bin``), decoded.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import check_input_file
from poseaug_stream.imu.frames import global_free_acc_to_sensor_specific_force
from poseaug_stream.data.imu_sequence import ImuSequence, load_imu


def _npz_format(path: Path) -> str:
    try:
        with np.load(path, allow_pickle=False) as data:
            return str(data["format"]) if "format" in data.files else ""
    except (OSError, ValueError) as exc:
        raise InputError(path, None, f"not a readable .npz file ({exc})") from None


def load_replay(path: str | Path) -> ImuSequence:
    """The file at ``path`` as an ImuSequence with ``frame="sensor"`` and site names."""
    from poseaug_stream.body.rotations import quat_wxyz_to_matrix
    from poseaug_stream.stream.protocol import decode_capture
    from poseaug_stream.stream.protocol.messages import site_name
    from poseaug_stream.stream.protocol.recording import load_recording
    from poseaug_stream.stream.sinks.recorder import RECORDING_FORMAT, load_stream_recording

    path = Path(path)
    check_input_file(path)
    if path.suffix == ".npz":
        if _npz_format(path) == RECORDING_FORMAT:
            return load_stream_recording(path).imu_sequence()
        imu = load_imu(path)
        if imu.frame == "global":
            imu = ImuSequence(ori=imu.ori, acc_m_s2=global_free_acc_to_sensor_specific_force(imu.acc_m_s2, imu.ori),
                              fps=imu.fps, frame="sensor", sites=imu.sites, name=imu.name, source=imu.source,
                              gyro_rad_s=imu.gyro_rad_s, timestamps_s=imu.timestamps_s)
        if not imu.sites:
            raise InputError(path, "sites", "the IMU file names no sensor sites")
        return imu
    if path.suffix == ".pimu":
        rec = load_recording(path)
        if rec.num_samples == 0:
            raise InputError(path, "sample_count", "the recording holds no samples")
        return ImuSequence(ori=quat_wxyz_to_matrix(rec.quat_q14 / 16384.0), acc_m_s2=rec.acc_raw / 200.0,
                           fps=rec.rate_hz, frame="sensor", sites=tuple(site_name(i) for i in rec.site_ids),
                           name=path.stem, source=str(path),
                           gyro_rad_s=None if rec.gyro_raw is None else rec.gyro_raw / 512.0)
    capture = decode_capture(path.read_bytes())
    return capture.to_imu_sequence(name=path.stem, source=str(path))
