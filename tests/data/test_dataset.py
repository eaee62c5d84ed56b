"""Dataset building: mixed formats, bad files, seeded splits, resuming, parallel workers."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.data import dataset as ds
from poseaug_stream.data.bvh import write_bvh
from poseaug_stream.data.dataset import BuildConfig, assign_splits, build_dataset, collect_sources, load_dataset
from poseaug_stream.data.motion import MotionSequence, load_motion
from poseaug_stream.errors import InputError
from tests.mocks.fake_datasets import write_fake_amass, write_fake_dip


def _bvh(path, seed: int, frames: int = 30) -> None:
    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None, None] / 30.0
    aa = 0.3 * np.sin(2 * np.pi * rng.uniform(0.2, 1.0, (24, 3)) * t + rng.uniform(0, 6, (24, 3)))  # smooth
    trans = np.stack([np.zeros(frames), np.full(frames, 1.16), np.linspace(0, 1, frames)], -1)
    write_bvh(path, MotionSequence(axis_angle_to_matrix(aa), trans, fps=30.0, name=path.stem))


@pytest.fixture
def sources(tmp_path):
    src = tmp_path / "src"
    (src / "bvh").mkdir(parents=True)
    _bvh(src / "bvh" / "a.bvh", 0)
    _bvh(src / "bvh" / "b.bvh", 1, frames=60)
    write_fake_amass(src / "amass" / "s1" / "walk_poses.npz", num_frames=120, fps=120.0)
    write_fake_amass(src / "amass" / "s1" / "run_poses.npz", num_frames=60, fps=60.0, seed=3)
    write_fake_dip(src / "dip" / "s_01" / "01.pkl", num_frames=90)
    (src / "bvh" / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\nOFSET 0 0 0\n")
    np.savez(src / "amass" / "s1" / "shape.npz", betas=np.zeros(16))  # AMASS ships these: not motion
    (src / "notes.txt").write_text("not a motion file")
    return src


def test_build_mixed_formats_with_bad_files(tmp_path, sources, caplog):
    out = tmp_path / "data"
    with caplog.at_level(logging.WARNING, logger="poseaug_stream.data.dataset"):
        index = build_dataset([sources], out, progress=False)
    ok = {e.id: e for e in index.ok}
    assert sorted(ok) == ["src__amass__s1__run_poses", "src__amass__s1__walk_poses", "src__bvh__a", "src__bvh__b",
                          "src__dip__s_01__01"]
    assert sorted(e.id for e in index.bad) == ["src__amass__s1__shape", "src__bvh__broken"]
    broken = next(e for e in index.bad if e.id.endswith("broken"))
    assert broken.status == "skipped" and "line 4" in broken.reason and "expected OFFSET" in broken.reason
    assert any("broken.bvh" in r.getMessage() for r in caplog.records)
    # every sequence is at 60 Hz, with its duration; BVH entries carry the retargeting error
    assert ok["src__bvh__b"].frames == 119 and ok["src__bvh__b"].fps == 60.0
    assert ok["src__amass__s1__walk_poses"].frames == 60 and ok["src__amass__s1__walk_poses"].duration_s == 1.0
    assert ok["src__bvh__a"].quality["mapping"] == "smpl" and ok["src__bvh__a"].quality["mean_bone_dir_err_deg"] < 0.5
    m = load_motion(out / ok["src__dip__s_01__01"].file)
    assert m.fps == 60.0 and m.num_frames == 90
    # the split covers the good files exactly once, 80/10/10 of 5 -> 4/0/1 (rounded)
    loaded = load_dataset(out)
    assert sorted(p.name for p in loaded.files()) == sorted(f"{k}.npz" for k in ok)
    assert [len(loaded.files(s)) for s in ("train", "val", "test")] == [4, 0, 1]
    raw = json.loads((out / "index.json").read_text())
    assert raw["format"] == "poseaug_stream.dataset" and raw["schema_version"] == 1
    assert raw["splits"] == {"train": 4, "val": 0, "test": 1} and raw["skipped"] == 2
    assert loaded.duration_s() == pytest.approx(sum(e.duration_s for e in ok.values()))


def test_splits_are_seeded_exact_and_stable():
    ids = [f"clip_{i:03d}" for i in range(174)]
    a = assign_splits(ids, 0, (0.8, 0.1, 0.1))
    assert [sum(v == s for v in a.values()) for s in ("train", "val", "test")] == [139, 17, 18]
    assert a == assign_splits(list(reversed(ids)), 0, (0.8, 0.1, 0.1))  # order-independent
    assert a != assign_splits(ids, 1, (0.8, 0.1, 0.1))
    grown = assign_splits(ids + ["clip_new"], 0, (0.8, 0.1, 0.1))
    assert sum(grown[i] != a[i] for i in ids) <= 2  # a new file moves at most the ones at the cuts


def test_resume_skips_done_files_and_redoes_changed_ones(tmp_path, sources, monkeypatch):
    out = tmp_path / "data"
    build_dataset([sources], out, progress=False)
    calls = []
    real = ds._import_one
    monkeypatch.setattr(ds, "_import_one", lambda task: calls.append(task[0]) or real(task))
    build_dataset([sources], out, progress=False)
    assert calls == []  # nothing to do, bad files included (unchanged since they failed)
    a = sources / "bvh" / "a.bvh"
    _bvh(a, 5, frames=40)  # the file changes (size and mtime)
    (out / "sequences" / ".src__bvh__b.npz.1234.tmp.npz").write_bytes(b"half")  # a killed write
    index = build_dataset([sources], out, progress=False)
    assert calls == ["src__bvh__a"]
    assert next(e for e in index.ok if e.id == "src__bvh__a").frames == 79
    assert not list((out / "sequences").glob(".*tmp*"))
    calls.clear()
    build_dataset([sources], out, BuildConfig(fps=30.0), progress=False)  # another config: all again
    assert len(calls) == 7


def test_an_interrupted_build_continues(tmp_path, sources, monkeypatch):
    out = tmp_path / "data"
    real = ds._import_one
    done = []

    def interrupt_third(task):
        if len(done) == 2:
            raise KeyboardInterrupt
        done.append(task[0])
        return real(task)

    monkeypatch.setattr(ds, "_import_one", interrupt_third)
    with pytest.raises(KeyboardInterrupt):
        build_dataset([sources], out, progress=False)
    partial = load_dataset(out)  # the index holds what finished, nothing half-written
    assert sorted(e.id for e in partial.entries) == sorted(done)
    assert sorted(p.stem for p in (out / "sequences").iterdir()) == sorted(e.id for e in partial.ok)
    calls = []
    monkeypatch.setattr(ds, "_import_one", lambda task: calls.append(task[0]) or real(task))
    index = build_dataset([sources], out, progress=False)
    assert len(calls) == 5 and not set(calls) & set(done)
    assert len(index.entries) == 7


def test_parallel_build_equals_serial(tmp_path, sources):
    serial = build_dataset([sources], tmp_path / "one", progress=False)
    parallel = build_dataset([sources], tmp_path / "two", workers=2, progress=False)
    key = lambda idx: [(e.id, e.status, e.split, e.frames) for e in idx.entries]  # noqa: E731
    assert key(parallel) == key(serial)
    for e in serial.ok:
        a, b = load_motion(tmp_path / "one" / e.file), load_motion(tmp_path / "two" / e.file)
        np.testing.assert_array_equal(a.rotations, b.rotations)


def test_collect_sources_globs_files_and_collisions(tmp_path, sources, monkeypatch):
    (sources / "bvh" / "a.npz").write_bytes(b"")  # same stem as a.bvh
    monkeypatch.chdir(tmp_path)
    found = dict(collect_sources(["src/bvh/*", str(sources / "dip" / "s_01" / "01.pkl")]))
    assert sorted(found) == ["01", "a_bvh", "a_npz", "b", "broken"]
    with pytest.raises(InputError, match="no such file or folder"):
        collect_sources([tmp_path / "nope"])
    with pytest.raises(ValueError, match="split"):
        BuildConfig(split=(0.5, 0.2, 0.2))
    with pytest.raises(InputError, match="no such dataset index"):
        load_dataset(tmp_path)
