"""CSV files as the Movella DOT app exports them (one per sensor), for the importer's tests.

The layout follows the DOT SDK's logger: ``sep=,``, ``Key:,value`` metadata lines padded with
commas, a copyright line, an empty line, the column row, then rows joined with ``", "``.
Quaternions wxyz (sensor -> ENU earth frame), free acceleration in ENU, m/s^2.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from poseaug_stream.body.rotations import matrix_to_quat_wxyz
from poseaug_stream.imu.movella_dot import R_YUP_FROM_ENU, WRAP

PAD = "," * 17
COLUMN_ROW = "PacketCounter,SampleTimeFine,Quat_W,Quat_X,Quat_Y,Quat_Z,FreeAcc_X,FreeAcc_Y,FreeAcc_Z"


def dot_csv_text(packet: np.ndarray, time_us: np.ndarray, quat_wxyz: np.ndarray, free_acc_enu: np.ndarray, *,
                 tag: str = "1", synced: bool | None = True, rate_hz: int | None = 60, status: bool = False,
                 columns: str = COLUMN_ROW) -> str:
    """The text of one export; ``packet`` / ``time_us`` are taken modulo 2^32 (as the sensor's)."""
    head = ["sep=,", f"DeviceTag:,{tag}{PAD}", f"FirmwareVersion:,2.6.0{PAD}", f"AppVersion:,2023.6.0{PAD}"]
    if synced is not None:
        head += [f"SyncStatus:,{'Synced' if synced else 'Un-synced'}{PAD}", f"OutputRate:,{rate_hz}Hz{PAD}",
                 f"FilterProfile:,General{PAD}"]
    head += [f"Measurement Mode:,{'Extended' if status else 'Complete'} (Quaternion){PAD}",
             f"StartTime:,2024-05-02 10:11:12.134 +0200{PAD}", f"Movella Technologies B. V. 2005-2024,,{PAD}", ""]
    cols = columns + (",Status" if status else "")
    rows = []
    for i in range(len(packet)):
        cells = [str(int(packet[i]) % WRAP), str(int(time_us[i]) % WRAP)]
        cells += [f"{v:.9g}" for v in quat_wxyz[i]] + [f"{v:.6f}" for v in free_acc_enu[i]]
        if status:
            cells.append("0")
        rows.append(", ".join(cells))
    return "\n".join(head + [cols] + rows) + "\n"


def imu_to_enu(ori_yup: np.ndarray, free_acc_yup: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3, 3) sensor -> Y-up rotations and (T, 3) Y-up free acceleration -> (wxyz S -> ENU, ENU acc)."""
    r_enu_y = R_YUP_FROM_ENU.T
    return matrix_to_quat_wxyz(r_enu_y @ ori_yup), free_acc_yup @ r_enu_y.T


def write_dot_csv(path: Path, packet, time_us, quat_wxyz, free_acc_enu, **kw) -> Path:
    path.write_text(dot_csv_text(np.asarray(packet), np.asarray(time_us), np.asarray(quat_wxyz),
                                 np.asarray(free_acc_enu), **kw))
    return path
