"""DIP-IMU reading: sensor selection, NaN gap filling, skipping, the test split."""

from __future__ import annotations

import logging
import pickle

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.data.dip import (
    DIP_IMU_MASK, DIP_SENSORS, SITES, DipNanError, fill_nan_gaps, find_dip_test_split, read_dip, read_dip_motion,
)
from poseaug_stream.data.importers import import_motion
from poseaug_stream.errors import InputError
from poseaug_stream.imu.sites import site_names
from tests.mocks.fake_datasets import fake_dip_arrays, write_dip_tree, write_fake_dip


def test_sensor_table_matches_transpose_mask():
    assert DIP_IMU_MASK == (7, 8, 11, 12, 0, 2)
    assert [DIP_SENSORS[i] for i in DIP_IMU_MASK] == ["llowerarm", "rlowerarm", "llowerleg", "rlowerleg", "head", "pelvis"]
    assert SITES == ("left_forearm", "right_forearm", "left_lower_leg", "right_lower_leg", "head", "pelvis")


def test_sites_agree_with_the_imu_site_table():
    assert SITES == site_names()


def test_read_dip(tmp_path):
    arrays = fake_dip_arrays(200, seed=3)
    path = write_fake_dip(tmp_path / "s_09" / "05.pkl", num_frames=200, seed=3)
    seq = read_dip(path)
    np.testing.assert_array_equal(seq.imu.ori, arrays["imu_ori"][:, [7, 8, 11, 12, 0, 2]])
    np.testing.assert_array_equal(seq.imu.acc_m_s2, arrays["imu_acc"][:, [7, 8, 11, 12, 0, 2]])
    assert seq.imu.frame == "global" and seq.imu.fps == 60.0 and seq.imu.sites == SITES
    np.testing.assert_allclose(seq.motion.rotations, axis_angle_to_matrix(arrays["gt"].reshape(200, 24, 3)), atol=0)
    np.testing.assert_array_equal(seq.motion.trans_m, np.zeros((200, 3)))
    assert seq.motion.fps == 60.0 and seq.motion.gender == "male" and seq.motion.name == "s_09/05"
    assert not seq.filled.any()
    assert read_dip(path, trim_frames=6).imu.num_frames == 188
    m = read_dip_motion(path)
    np.testing.assert_array_equal(m.rotations, seq.motion.rotations)
    assert read_dip_motion(write_fake_dip(tmp_path / "s_06" / "01.pkl")).gender == "female"


def test_import_motion_reads_dip_at_60(tmp_path):
    m = import_motion(write_fake_dip(tmp_path / "s_01" / "01.pkl", num_frames=90))
    assert m.fps == 60.0 and m.num_frames == 90


def test_gap_filling_values(tmp_path):
    a = fake_dip_arrays(120, seed=1)
    ori, acc = a["imu_ori"].copy(), a["imu_acc"].copy()
    acc[10:13, 7] = np.nan                 # interior acc gap on left_forearm (3 frames)
    acc[50, 0, 1] = np.nan                 # a single NaN component marks the whole sample bad
    ori[20:24, 8] = np.nan                 # interior ori gap on right_forearm (4 frames)
    ori[0:3, 0] = np.nan                   # leading gap on the head
    acc[-2:, 2] = np.nan                   # trailing gap on the pelvis
    acc[:, 1] = np.nan                     # sternum is not one of our six: ignored
    seq = read_dip(write_fake_dip(tmp_path / "s_09" / "01.pkl", imu_ori=ori, imu_acc=acc, gt=a["gt"]))
    got_acc, got_ori = seq.imu.acc_m_s2, seq.imu.ori
    w = np.array([1, 2, 3])[:, None] / 4.0
    np.testing.assert_allclose(got_acc[10:13, 0], acc[9, 7] + w * (acc[13, 7] - acc[9, 7]), atol=1e-12)
    np.testing.assert_allclose(got_acc[50, 4], 0.5 * (acc[49, 0] + acc[51, 0]), atol=1e-12)
    np.testing.assert_array_equal(got_acc[-2:, 5], np.broadcast_to(acc[-3, 2], (2, 3)))
    want = Slerp([19, 24], Rotation.from_matrix(ori[[19, 24], 8]))([20, 21, 22, 23]).as_matrix()
    np.testing.assert_allclose(got_ori[20:24, 1], want, atol=1e-10)
    np.testing.assert_array_equal(got_ori[0:3, 4], np.broadcast_to(ori[3, 0], (3, 3, 3)))
    # everything else untouched
    np.testing.assert_array_equal(got_ori[30:, :], ori[30:, list(DIP_IMU_MASK)])
    assert seq.filled.sum() == 3 + 1 + 4 + 3 + 2
    assert seq.filled[10:13, 0].all() and seq.filled[20:24, 1].all() and seq.filled[0:3, 4].all()


def test_long_gap_is_reported_and_skipped(tmp_path, caplog):
    a = fake_dip_arrays(100)
    a["imu_acc"][30:39, 11] = np.nan  # 9 frames > TransPose's reach of 8
    path = write_fake_dip(tmp_path / "s_10" / "03.pkl", imu_acc=a["imu_acc"])
    with caplog.at_level(logging.WARNING, logger="poseaug_stream.data.dip"):
        with pytest.raises(DipNanError) as err:
            read_dip(path)
    assert isinstance(err.value, InputError) and err.value.field == "imu_acc"
    assert "9 sensor frames still NaN" in err.value.reason and "left_lower_leg" in err.value.reason
    assert str(path) in caplog.text and "skipping" in caplog.text
    seq = read_dip(path, max_gap_frames=None)  # unlimited filling accepts it
    assert seq.filled[30:39, 2].all()
    a["imu_acc"][32:38, 11] = 1.0  # two short gaps of 2 and 1 frames are fine
    assert read_dip(write_fake_dip(tmp_path / "ok.pkl", imu_acc=a["imu_acc"])).filled.sum() == 3


def test_sensor_without_valid_frames_and_nan_pose(tmp_path):
    a = fake_dip_arrays(50)
    a["imu_ori"][:, 2] = np.nan
    with pytest.raises(DipNanError, match="pelvis") as err:
        read_dip(write_fake_dip(tmp_path / "a.pkl", imu_ori=a["imu_ori"]), max_gap_frames=None)
    assert err.value.field == "imu_ori"
    gt = fake_dip_arrays(50)["gt"]
    gt[7, 3] = np.nan
    path = write_fake_dip(tmp_path / "b.pkl", gt=gt)
    for reader in (read_dip, read_dip_motion):
        with pytest.raises(DipNanError, match="1 frames of the ground-truth pose") as err:
            reader(path)
        assert err.value.field == "gt"


def test_dataset_build_counts_and_skips(tmp_path):
    # the pattern a dataset build uses: catch the typed error, count it, keep going
    good = write_fake_dip(tmp_path / "s_09" / "01.pkl", num_frames=40)
    a = fake_dip_arrays(40)
    a["imu_acc"][:, 7] = np.nan
    bad = write_fake_dip(tmp_path / "s_09" / "02.pkl", imu_acc=a["imu_acc"])
    kept, skipped = [], []
    for p in (good, bad):
        try:
            kept.append(read_dip(p))
        except DipNanError:
            skipped.append(p)
    assert len(kept) == 1 and skipped == [bad]


def test_fill_nan_gaps_is_pure():
    a = fake_dip_arrays(20)
    ori, acc = a["imu_ori"][:, :2].copy(), a["imu_acc"][:, :2].copy()
    acc[5, 1] = np.nan
    o2, a2, filled = fill_nan_gaps(ori, acc)
    assert np.isnan(acc[5, 1]).all() and np.isfinite(a2).all()
    assert filled.shape == (20, 2) and filled.sum() == 1 and filled[5, 1]
    np.testing.assert_array_equal(o2, ori)


@pytest.mark.parametrize("change,field,match", [
    (dict(drop=("imu_ori",)), "imu_ori", "missing field"),
    (dict(drop=("gt",)), "gt", "missing field"),
    (dict(imu_acc=np.zeros((50, 6, 3))), "imu_acc", r"\(T, 17, 3\)"),
    (dict(gt=np.zeros((50, 24, 3))), "gt", r"\(T, 72\)"),
])
def test_field_errors(tmp_path, change, field, match):
    with pytest.raises(InputError, match=match) as err:
        read_dip(write_fake_dip(tmp_path / "e.pkl", num_frames=50, **change))
    assert err.value.field == field


def test_file_errors(tmp_path):
    not_dict = tmp_path / "list.pkl"
    not_dict.write_bytes(pickle.dumps([np.zeros(3)], protocol=2))
    with pytest.raises(InputError, match="expected a dict"):
        read_dip(not_dict)
    evil = tmp_path / "evil.pkl"
    evil.write_bytes(b"\x80\x02cposix\nsystem\nX\x04\x00\x00\x00trueq\x00\x85R.")
    with pytest.raises(InputError, match="forbidden global posix.system"):
        read_dip_motion(evil)
    good = write_fake_dip(tmp_path / "g.pkl").read_bytes()
    (tmp_path / "trunc.pkl").write_bytes(good[: len(good) // 3])
    with pytest.raises(InputError, match="not a readable pickle"):
        read_dip(tmp_path / "trunc.pkl")
    with pytest.raises(InputError, match="no such file"):
        read_dip(tmp_path / "none.pkl")


def test_frame_count_mismatch_uses_the_common_part(tmp_path, caplog):
    a = fake_dip_arrays(60)
    with caplog.at_level(logging.WARNING):
        seq = read_dip(write_fake_dip(tmp_path / "m.pkl", gt=a["gt"][:55]))
    assert seq.imu.num_frames == seq.motion.num_frames == 55 and "using the first 55" in caplog.text


def test_find_test_split(tmp_path):
    dip = write_dip_tree(tmp_path / "DIP_IMU_and_Others", {"s_01": 1, "s_09": 2, "s_10": 1}, num_frames=20)
    want = [dip / "s_09" / "01.pkl", dip / "s_09" / "02.pkl", dip / "s_10" / "01.pkl"]
    assert find_dip_test_split(dip) == want
    assert find_dip_test_split(dip.parent) == want  # the unpacked download's parent folder works too
    nested = write_dip_tree(tmp_path / "x" / "DIP_IMU", {"s_10": 1}, num_frames=20)  # .../DIP_IMU/DIP_IMU/s_10
    assert find_dip_test_split(tmp_path / "x") == [nested / "s_10" / "01.pkl"]
    with pytest.raises(InputError, match="no DIP-IMU test subject"):
        find_dip_test_split(tmp_path / "empty")
