"""``poseaug vae train`` and ``poseaug augment`` end to end on a tiny hand-made dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest

from poseaug_stream.cli import main
from poseaug_stream.data.dataset import build_dataset, load_dataset
from poseaug_stream.data.motion import load_motion, save_motion
from tests.augment.helpers import single_thread, swing_motion  # noqa: F401 (autouse fixture)


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    src = tmp_path_factory.mktemp("clips")
    for s in range(5):
        save_motion(src / f"clip{s}.npz", swing_motion(70, seed=s))
    out = tmp_path_factory.mktemp("ds")
    build_dataset([src], out, progress=False)
    return out


@pytest.fixture(scope="module")
def trained(tiny_dataset, tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    args = ["vae", "train", "--data", str(tiny_dataset), "--out", str(run), "--epochs", "1", "--batch-size", "8",
            "--no-progress", "--threads", "1"]
    assert main(args) == 0
    return run


def test_train_then_resume(trained, tiny_dataset):
    assert (trained / "vae.pt").is_file() and (trained / "loss_curve.png").is_file()
    assert main(["vae", "train", "--data", str(tiny_dataset), "--out", str(trained), "--epochs", "2", "--resume",
                 "--batch-size", "8", "--no-progress", "--threads", "1"]) == 0
    assert [row["epoch"] for row in json.loads((trained / "log.json").read_text())] == [1, 2]


def test_augment_dataset_split_is_resumable(trained, tiny_dataset, tmp_path, capsys):
    out, report = tmp_path / "aug", tmp_path / "r.json"
    argv = ["augment", "--vae", str(trained / "vae.pt"), "--data", str(tiny_dataset), "--split", "test",
            "--times", "2", "--no-physics", "-o", str(out), "--report-json", str(report), "--no-progress",
            "--threads", "1"]
    assert main(argv) == 0
    r = json.loads(report.read_text())
    assert {"e_pos_cm", "d_pos_cm", "e_rot_deg", "d_rot_deg", "frames_per_s"} <= set(r)
    assert r["skipped"] == 0 and r["e_pos_cm"] > 0 and r["d_pos_cm"] > 0
    n_test = len(load_dataset(tiny_dataset).files("test"))
    aug = load_dataset(out)
    assert len(aug.files("test")) == 2 * n_test and not aug.files("train")
    first = aug.files("test")[0]
    assert first.name.endswith("_aug0.npz") and load_motion(first).num_frames == 70
    first_summary = capsys.readouterr().out
    assert f"wrote {2 * n_test} clips" in first_summary and "frames/s" in first_summary
    assert main(argv) == 0  # second run: nothing left to generate, same metrics
    again = json.loads(report.read_text())
    assert again["skipped"] == n_test and again["e_pos_cm"] == pytest.approx(r["e_pos_cm"])
    assert again["generated_frames"] == 0 and again["frames_per_s"] is None  # no speed to report, not NaN
    summary = capsys.readouterr().out
    assert "nan" not in summary.lower(), summary
    assert f"nothing to generate: all {n_test} sources were done before" in summary


def test_augment_single_file(trained, tmp_path):
    clip = tmp_path / "walk.npz"
    save_motion(clip, swing_motion(50, seed=9))
    report = tmp_path / "r.json"
    assert main(["augment", "--vae", str(trained / "vae.pt"), "--input", str(clip), "--times", "3",
                 "-o", str(tmp_path / "out"), "--no-progress", "--threads", "1", "--physics-executor", "serial",
                 "--report-json", str(report)]) == 0
    assert sorted(p.name for p in (tmp_path / "out").glob("*.npz")) == [f"walk_aug{k}.npz" for k in range(3)]
    # Physics is the default stage 2: every copy carries its reaction forces, and no frame is NaN.
    for k in range(3):
        m = load_motion(tmp_path / "out" / f"walk_aug{k}.npz")
        assert m.extras["reaction_forces_n"].shape == (50, 23, 3)
        assert np.isfinite(m.extras["reaction_forces_n"]).all()
    phys = json.loads(report.read_text())["physics"]
    assert phys["jitter_out"] < phys["jitter_in"]


def test_bad_checkpoint_is_a_clean_error(tmp_path, capsys):
    bad = tmp_path / "vae.pt"
    bad.write_text("not a model")
    clip = tmp_path / "c.npz"
    save_motion(clip, swing_motion(20))
    assert main(["augment", "--vae", str(bad), "--input", str(clip), "-o", str(tmp_path / "o")]) == 2
    assert "safetensors" in capsys.readouterr().err


def test_augment_defaults_to_the_models_recommended_latent_scale(trained, tiny_dataset, tmp_path, capsys):
    from poseaug_stream.augment.vae import load_vae, save_vae

    vae = load_vae(trained / "vae.pt")
    shipped, hostile = tmp_path / "prior.pt", tmp_path / "hostile.pt"
    save_vae(shipped, vae.model, vae.fps, {**vae.info, "recommended_latent_scale": 2.5})
    save_vae(hostile, vae.model, vae.fps, {**vae.info, "recommended_latent_scale": "lots"})
    base = ["--data", str(tiny_dataset), "--split", "test", "--times", "2", "--no-physics", "--no-progress",
            "--threads", "1"]
    for model, extra, expected in ((shipped, [], 2.5), (shipped, ["--latent-scale", "1.0"], 1.0),
                                   (trained / "vae.pt", [], 1.5)):
        report = tmp_path / f"r{expected}.json"
        assert main(["augment", "--vae", str(model), *base, *extra, "-o", str(tmp_path / f"o{expected}"),
                     "--report-json", str(report)]) == 0
        assert json.loads(report.read_text())["latent_scale"] == expected
    capsys.readouterr()
    assert main(["augment", "--vae", str(hostile), *base, "-o", str(tmp_path / "oh")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(hostile) in err and "recommended_latent_scale" in err


def test_augment_sharded_over_two_workers_writes_the_local_copies(trained, tiny_dataset, tmp_path):
    common = ["augment", "--vae", str(trained / "vae.pt"), "--data", str(tiny_dataset), "--times", "2", "--no-physics",
              "--max-rows", "16", "--no-progress", "--threads", "1"]
    assert main(common + ["-o", str(tmp_path / "local")]) == 0
    report = tmp_path / "r.json"
    assert main(common + ["-o", str(tmp_path / "two"), "--executor", "process", "--workers", "2",
                          "--report-json", str(report)]) == 0
    r = json.loads(report.read_text())
    assert r["executor"] == "process" and r["workers"] == 2 and r["failed"] == 0 and r["skipped"] == 0
    local, two = load_dataset(tmp_path / "local"), load_dataset(tmp_path / "two")
    assert [p.name for p in two.files("train")] == [p.name for p in local.files("train")]
    assert len(two.files("train")) + len(two.files("val")) + len(two.files("test")) == 2 * 5
    for split in ("train", "val", "test"):
        for a, b in zip(local.files(split), two.files(split)):
            np.testing.assert_array_equal(load_motion(a).rotations, load_motion(b).rotations)


def test_augment_sharded_reports_a_bad_clip_and_keeps_the_others(trained, tmp_path, capsys):
    src = tmp_path / "clips"
    src.mkdir()
    for s in range(2):
        save_motion(src / f"clip{s}.npz", swing_motion(70, seed=s))
    ds = tmp_path / "ds"
    build_dataset([src], ds, progress=False)
    victim = sorted((ds / "sequences").glob("*.npz"))[0]
    victim.write_bytes(b"garbage")  # corrupted after the build: the dataset still lists it
    report = tmp_path / "r.json"
    assert main(["augment", "--vae", str(trained / "vae.pt"), "--data", str(ds), "--times", "2", "--no-physics",
                 "-o", str(tmp_path / "out"), "--executor", "process", "--workers", "2", "--no-progress",
                 "--report-json", str(report)]) == 0
    r = json.loads(report.read_text())
    assert r["failed"] == 1 and r["errors"][0]["clip"] == str(victim)
    assert "1 sources FAILED" in capsys.readouterr().out
    aug = load_dataset(tmp_path / "out")
    names = [p.name for s in ("train", "val", "test") for p in aug.files(s)]
    assert len(names) == 2 and not any(victim.stem in n for n in names)
