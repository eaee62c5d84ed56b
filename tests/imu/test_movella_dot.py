"""Movella DOT CSV import: files written in the DOT app's exact layout, clean and hostile."""

from __future__ import annotations

import numpy as np
import pytest

from poseaug_stream import cli
from poseaug_stream.body.rotations import angle_between
from poseaug_stream.errors import InputError
from poseaug_stream.imu.calibration_lead import LeadConfig, random_mounting, synthesize_with_calibration_lead
from poseaug_stream.imu.frames import global_free_acc_to_sensor_specific_force
from poseaug_stream.imu.movella_dot import R_YUP_FROM_ENU, WRAP, dot_to_imu, read_dot_csv
from poseaug_stream.data.imu_sequence import load_imu
from poseaug_stream.imu.synth import synthesize_imu
from poseaug_stream.stream.calibration import CalibrationFlow, angle_deg, yaw_matrix
from tests.mocks.movella_dot import COLUMN_ROW, dot_csv_text, imu_to_enu, write_dot_csv

from .helpers import waving_motion

SITES = ("left_forearm", "right_forearm", "left_lower_leg", "right_lower_leg", "head", "pelvis")
DT_US = 16667  # 60 Hz, as the DOT's SampleTimeFine steps


def _write_session(tmp_path, imu, *, t0_us=WRAP - 2_000_000, starts=(0, 3, 1, 5, 2, 4), ends=(0, 2, 0, 7, 1, 3),
                   drop=None, synced=True):
    """Six CSVs of ``imu`` (global frame, Y up): synced clocks starting 2 s before the uint32 wrap,
    each sensor starting and stopping a few samples apart, ``drop`` = {sensor: rows removed}."""
    t = imu.num_frames
    files = {}
    for s, site in enumerate(imu.sites):
        rows = np.arange(starts[s], t - ends[s])
        if drop and s in drop:
            rows = np.setdiff1d(rows, drop[s])
        q, a = imu_to_enu(imu.ori[rows, s], imu.acc_m_s2[rows, s])
        files[site] = write_dot_csv(tmp_path / f"{site}.csv", 1000 + rows, t0_us + rows * DT_US, q, a,
                                    tag=str(s + 1), synced=synced)
    return files


def test_import_aligns_wraps_fills_drops_and_turns_enu_to_y_up(tmp_path):
    imu = synthesize_imu(waving_motion(240), frame="global")
    files = _write_session(tmp_path, imu, drop={2: np.arange(100, 106)})
    recs = {site: read_dot_csv(f) for site, f in files.items()}
    assert recs["left_lower_leg"].dropped == 6 and recs["left_forearm"].dropped == 0
    assert recs["head"].tag == "5" and recs["head"].synced is True and recs["head"].rate_hz == 60.0
    t = recs["pelvis"].time_us
    assert t[-1] - t[0] == (240 - 4 - 3 - 1) * DT_US  # unwrapped across 2^32
    out = dot_to_imu(recs)
    assert out.sites == SITES and out.frame == "global" and out.fps == 60.0
    first, last = max((0, 3, 1, 5, 2, 4)), 240 - max((0, 2, 0, 7, 1, 3))  # the time every sensor covers
    assert out.num_frames == last - first
    # the grid sits on the samples (60 Hz vs 16667 us: 1/3 us a frame of drift, interpolated)
    ref = imu.slice(first, last)
    err = np.degrees(angle_between(out.ori, ref.ori))
    assert np.delete(err, np.s_[100 - first:106 - first], axis=0).max() < 0.05
    assert err.max() < 3.0  # the six dropped packets, slerped over 0.12 s of a 5 rad/s elbow
    acc_err = np.abs(out.acc_m_s2 - ref.acc_m_s2)
    assert np.delete(acc_err[:, 2], np.s_[100 - first - 1:106 - first + 1], axis=0).max() < 0.2
    assert np.delete(acc_err, 2, axis=1).max() < 0.2


def test_enu_axes_map_to_y_up():
    # a sensor lying flat with x East (identity in ENU), at rest: its z axis points up in Y
    ori = np.einsum("ij,tjk->tik", R_YUP_FROM_ENU, np.tile(np.eye(3), (3, 1, 1)))
    np.testing.assert_allclose(ori[0] @ [0.0, 0.0, 1.0], [0.0, 1.0, 0.0])
    np.testing.assert_allclose(R_YUP_FROM_ENU @ [0.0, 1.0, 0.0], [0.0, 0.0, -1.0])  # North is -z (z South)
    assert np.linalg.det(R_YUP_FROM_ENU) == pytest.approx(1.0)
    # replayed as an accelerometer: +9.81 along the sensor's z (up), as a DOT lying flat reads
    np.testing.assert_allclose(global_free_acc_to_sensor_specific_force(np.zeros(3), ori[0]), [0.0, 0.0, 9.81])


def test_an_imported_session_calibrates_to_the_true_mounting(tmp_path):
    mount = random_mounting(35.0, seed=6)
    session = synthesize_with_calibration_lead(waving_motion(60), frame="global", mounting=mount,
                                               config=LeadConfig(seed=6))
    # the DOT's earth frame faces magnetic North, not the body: turn the whole session 130 deg
    turn = yaw_matrix(np.radians(130.0))
    session.ori = turn @ session.ori
    session.acc_m_s2 = session.acc_m_s2 @ turn.T
    files = _write_session(tmp_path, session, starts=(0,) * 6, ends=(0,) * 6)
    out = tmp_path / "dot.npz"
    argv = ["imu", "import-dot", "-o", str(out)] + [a for s, f in files.items() for a in ("--sensor", f"{s}={f}")]
    assert cli.main(argv) == 0
    imu = load_imu(out)
    f = global_free_acc_to_sensor_specific_force(imu.acc_m_s2, imu.ori)  # what a mock device sends
    flow = CalibrationFlow()
    cal = next(c for i in range(imu.num_frames) if (c := flow.feed(i / imu.fps, imu.ori[i], f[i])) is not None)
    assert flow.rejections == []
    assert angle_deg(cal.r_sb, np.swapaxes(mount, -1, -2)).max() < 0.1
    assert float(angle_deg(cal.r_gi, turn.T)) < 0.1


def test_unsynchronised_sensors_need_align_start(tmp_path):
    imu = synthesize_imu(waving_motion(60), frame="global")
    files = _write_session(tmp_path, imu.slice(0, 60), synced=False)
    recs = {s: read_dot_csv(f) for s, f in files.items()}
    with pytest.raises(InputError, match=r"left_forearm\.csv: SyncStatus: .*say Un-synced.*--align start"):
        dot_to_imu(recs)
    # first samples together: the shortest file (right_lower_leg, 5 + 7 rows shorter) sets the length
    assert dot_to_imu(recs, align="start").num_frames == 60 - 12


def test_rate_from_the_samples_when_no_header_says_it(tmp_path):
    imu = synthesize_imu(waving_motion(30), frame="global")
    q, a = imu_to_enu(imu.ori[:, 0], imu.acc_m_s2[:, 0])
    f = write_dot_csv(tmp_path / "a.csv", np.arange(30), 5 + np.arange(30) * 8333, q, a, synced=None)
    rec = read_dot_csv(f)
    assert rec.rate_hz is None
    out = dot_to_imu({"head": rec})
    assert out.fps == pytest.approx(1e6 / 8333) and out.sites == ("head",)
    assert dot_to_imu({"head": rec}, fps=60.0).num_frames == 29 * 8333 * 60 // 1_000_000 + 1


def _good_text(**kw) -> str:
    q = np.tile([1.0, 0.0, 0.0, 0.0], (5, 1))
    return dot_csv_text(np.arange(5), np.arange(5) * DT_US, q, np.zeros((5, 3)), **kw)


HOSTILE = {
    "truncated": (lambda t: t[:t.rindex(", ") - 3], "FreeAcc_Z", r"line 17 has 8 of 9 columns \(truncated file\?\)"),
    "nan": (lambda t: t.replace("\n2, 33334, 1,", "\n2, 33334, nan,"), "Quat_W", "line 15: not a finite number"),
    "missing column": (lambda t: t.replace(",FreeAcc_Z", ""), "FreeAcc_Z", "missing column"),
    "text": (lambda t: t.replace("\n3, 50001,", "\n3, fifty,"), "SampleTimeFine", "line 16: 'fifty' is not a number"),
    "euler": (lambda t: t.replace("Quat_W,Quat_X,Quat_Y,Quat_Z", "Euler_X,Euler_Y,Euler_Z"), "Quat_W",
              "exported with Euler angles"),
    "repeated row": (lambda t: t.replace("\n3, 50001,", "\n2, 33334,"), "PacketCounter",
                     r"line 16: does not increase"),
    "negative": (lambda t: t.replace("\n1, 16667,", "\n1, -16667,"), "SampleTimeFine", "unsigned 32-bit"),
    "zero quaternion": (lambda t: t.replace("\n4, 66668, 1,", "\n4, 66668, 0,"), "Quat_W", "line 17: quaternion norm 0"),
    "no column row": (lambda t: t.replace("PacketCounter,", "Packet,"), "PacketCounter", "no column row"),
    "one row": (lambda t: t[:t.index("\n1, 16667")] + "\n", "PacketCounter", "1 data rows"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_files_are_one_line_errors_naming_file_and_column(tmp_path, case, capsys):
    edit, column, reason = HOSTILE[case]
    path = tmp_path / "bad.csv"
    path.write_text(edit(_good_text()))
    with pytest.raises(InputError, match=reason) as info:
        read_dot_csv(path)
    assert str(info.value).startswith(f"{path}: {column}: ")
    code = cli.main(["imu", "import-dot", "--sensor", f"head={path}", "-o", str(tmp_path / "x.npz")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and err.startswith(f"poseaug: error: {path}: {column}: ")
    assert not (tmp_path / "x.npz").exists()


def test_bad_sensor_arguments(tmp_path, capsys):
    good = tmp_path / "a.csv"
    good.write_text(_good_text())
    for argv, reason in ((["--sensor", f"elbow={good}"], "unknown site 'elbow'"),
                         (["--sensor", str(good)], "expected SITE=FILE"),
                         (["--sensor", f"head={good}", "--sensor", f"head={good}"], "head given twice"),
                         (["--sensor", f"head={tmp_path / 'none.csv'}"], "no such file")):
        assert cli.main(["imu", "import-dot", "-o", str(tmp_path / "x.npz"), *argv]) == 2
        assert reason in capsys.readouterr().err


def test_a_long_gap_is_refused_not_invented(tmp_path):
    t = np.concatenate([np.arange(10), np.arange(100, 110)])
    q = np.tile([1.0, 0.0, 0.0, 0.0], (20, 1))
    f = write_dot_csv(tmp_path / "gap.csv", t, t * DT_US, q, np.zeros((20, 3)))
    with pytest.raises(InputError, match=r"gap\.csv: SampleTimeFine: a gap of 1\.52 s after packet 9"):
        dot_to_imu({"pelvis": read_dot_csv(f)})
    assert dot_to_imu({"pelvis": read_dot_csv(f)}, max_gap_s=2.0).num_frames == 110 * DT_US * 60 // 1_000_000


def test_label_and_status_columns_are_read(tmp_path):
    text = _good_text(status=True, columns="Label," + COLUMN_ROW)
    text = text.replace("\n0, 0,", "\nwalk, 0, 0,").replace("\n1, ", "\nwalk, 1, ").replace("\n2, ", "\nwalk, 2, ")
    text = text.replace("\n3, ", "\nwalk, 3, ").replace("\n4, ", "\nwalk, 4, ")
    path = tmp_path / "labelled.csv"
    path.write_text(text)
    rec = read_dot_csv(path)
    assert rec.packet.tolist() == [0, 1, 2, 3, 4] and rec.time_us[-1] == 4 * DT_US
