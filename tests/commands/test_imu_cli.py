"""``poseaug imu synth`` and ``poseaug plot imu`` through the real ``cli.main``.

If another team's command module is missing from the tree, ``main`` is run with only the
command modules that import (see the ``main`` fixture), so these tests exercise
our commands either way.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from poseaug_stream import cli
from poseaug_stream.body.rotations import rotation_angle
from poseaug_stream.data.motion import save_motion
from poseaug_stream.data.imu_sequence import load_imu
from tests.imu.helpers import waving_motion


@pytest.fixture
def main(monkeypatch):
    importable = []
    for name in cli.COMMAND_MODULES:
        try:
            importlib.import_module(name)
            importable.append(name)
        except ImportError:  # another group's module not written yet: run without it
            pass
    assert "poseaug_stream.commands.imu" in importable
    monkeypatch.setattr(cli, "COMMAND_MODULES", tuple(importable))
    return cli.main


@pytest.fixture
def motion_file(tmp_path):
    path = tmp_path / "walk.npz"
    save_motion(path, waving_motion(90))
    return path


def test_synth_then_plot(main, motion_file, tmp_path, capsys):
    out = tmp_path / "imu.npz"
    assert main(["imu", "synth", str(motion_file), "-o", str(out), "--noise", "realistic", "--frame", "sensor", "--seed", "3"]) == 0
    imu = load_imu(out)
    # --frame sensor is for replay: the calibration lead (17.5 s at 60 Hz) comes first by default
    assert imu.frame == "sensor" and imu.acc_m_s2.shape == (1050 + 90, 6, 3) and imu.gyro_rad_s is not None
    assert imu.motion_start == 1050 and [s[0] for s in imu.segments] == ["align", "tpose", "to_motion", "motion"]
    assert "the clip starts at frame 1050" in capsys.readouterr().out
    assert imu.sites[-1] == "pelvis"
    # a body near rest in the sensor frame: |f| stays around g
    assert 7.0 < np.median(np.linalg.norm(imu.acc_m_s2, axis=-1)) < 12.5
    again = tmp_path / "imu2.npz"
    main(["imu", "synth", str(motion_file), "-o", str(again), "--noise", "realistic", "--frame", "sensor", "--seed", "3"])
    np.testing.assert_array_equal(load_imu(again).acc_m_s2, imu.acc_m_s2)

    png = tmp_path / "imu.png"
    assert main(["plot", "imu", str(out), "-o", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert str(png) in capsys.readouterr().out


def test_missing_file_exits_2_naming_it(main, tmp_path, capsys):
    missing = tmp_path / "nope.npz"
    assert main(["imu", "synth", str(missing), "-o", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(missing) in err and "no such file" in err
    assert main(["plot", "imu", str(missing), "-o", str(tmp_path / "x.png")]) == 2
    assert str(missing) in capsys.readouterr().err


def test_wrong_field_exits_2_naming_file_and_field(main, motion_file, tmp_path, capsys):
    # a motion file given to the IMU plotter: wrong "format" field
    assert main(["plot", "imu", str(motion_file), "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(motion_file) in err and "format" in err
    # a motion file whose poses have the wrong shape
    bad = tmp_path / "bad.npz"
    with np.load(motion_file) as data:
        arrays = dict(data)
    arrays["poses"] = np.zeros((90, 22, 3))
    np.savez(bad, **arrays)
    assert main(["imu", "synth", str(bad), "-o", str(tmp_path / "y.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(bad) in err and "poses" in err
    assert not (tmp_path / "y.npz").exists() and not (tmp_path / "x.png").exists()


def test_calibration_lead_defaults_and_mounting(main, motion_file, tmp_path):
    out = tmp_path / "imu.npz"
    assert main(["imu", "synth", str(motion_file), "-o", str(out)]) == 0  # --frame global: no lead
    plain = load_imu(out)
    assert plain.num_frames == 90 and plain.segments == () and plain.mounting is None
    assert main(["imu", "synth", str(motion_file), "-o", str(out), "--frame", "sensor", "--no-calibration-lead",
                 "--mounting-deg", "30", "--seed", "2"]) == 0
    strapped = load_imu(out)
    assert strapped.num_frames == 90 and strapped.segments == ()
    ang = np.degrees(rotation_angle(strapped.mounting))
    assert ang.min() >= 9.0 - 1e-9 and ang.max() <= 30.0 + 1e-9  # 30-100 % of 30 deg
    assert main(["imu", "synth", str(motion_file), "-o", str(out), "--calibration-lead"]) == 0
    assert load_imu(out).frame == "global" and load_imu(out).motion_start == 1050


@pytest.mark.parametrize("value", ["-1", "181", "nan", "x"])
def test_bad_mounting_deg_is_a_usage_error(main, motion_file, tmp_path, capsys, value):
    with pytest.raises(SystemExit) as info:
        main(["imu", "synth", str(motion_file), "-o", str(tmp_path / "x.npz"), "--mounting-deg", value])
    assert info.value.code == 2 and "--mounting-deg" in capsys.readouterr().err
