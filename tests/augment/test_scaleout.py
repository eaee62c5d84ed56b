"""Stage 1 + stage 2 sharded over workers: the same files whatever the number of workers, resumable,
and one bad clip reported while the others finish."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from poseaug_stream.augment.files import SourceClip, augment_clips
from poseaug_stream.augment.generate import GenerationConfig
from poseaug_stream.augment.physics.config import PhysicsConfig
from poseaug_stream.augment.representation import FrameNormalizer, motion_to_frames
from poseaug_stream.augment.vae import MotionVAE
from poseaug_stream.data.motion import load_motion, save_motion
from poseaug_stream.errors import InputError

from .helpers import single_thread, swing_motion  # noqa: F401 (autouse fixture)

# 4 decoder rows per window (2 copies x 2 candidates) and 2 windows per clip: max_rows 8 makes
# every clip a group of its own, so 3 clips are 3 shards.
CONFIG = GenerationConfig(times=2, candidates=2, window=30, max_rows=8, seed=3)
FRAMES = (40, 50, 60)


@pytest.fixture(scope="module")
def clips(tmp_path_factory) -> list[SourceClip]:
    src = tmp_path_factory.mktemp("src")
    out = []
    for s, n in enumerate(FRAMES):
        save_motion(src / f"clip{s}.npz", swing_motion(n, seed=s))
        out.append(SourceClip(src / f"clip{s}.npz", "train"))
    return out


@pytest.fixture(scope="module")
def model(clips) -> MotionVAE:
    torch.manual_seed(0)
    return MotionVAE(normalizer=FrameNormalizer.fit([motion_to_frames(load_motion(c.path), torch.float32)
                                                     for c in clips]))


def _arrays(folder: Path) -> dict[str, dict[str, np.ndarray]]:
    out = {}
    for p in sorted(folder.glob("*.npz")):
        with np.load(p) as z:
            out[p.name] = {k: z[k] for k in z.files}
    return out


def _assert_same_files(a: Path, b: Path, close: tuple[str, ...] = ()) -> None:
    """Bitwise the same files, except those named in ``close``: within 1e-9 (rad, m, N)."""
    fa, fb = _arrays(a), _arrays(b)
    assert sorted(fa) == sorted(fb) == sorted(f"clip{s}_aug{k}.npz" for s in range(3) for k in range(2))
    for name in fa:
        assert sorted(fa[name]) == sorted(fb[name]), name
        for key in fa[name]:
            if name in close and fa[name][key].dtype.kind == "f":
                np.testing.assert_allclose(fa[name][key], fb[name][key], rtol=0, atol=1e-9, err_msg=f"{name}:{key}")
            else:
                np.testing.assert_array_equal(fa[name][key], fb[name][key], err_msg=f"{name}:{key}")


@pytest.fixture(scope="module")
def stage1_local(clips, model, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local")
    before = torch.get_num_threads()
    torch.set_num_threads(1)  # what every worker runs with (module fixtures run outside single_thread)
    try:
        augment_clips(model, 60.0, clips, out, CONFIG, progress=False)
    finally:
        torch.set_num_threads(before)
    return out


@pytest.mark.parametrize("workers", [1, 2])
def test_process_shards_write_the_local_copies_bitwise(clips, model, stage1_local, tmp_path, workers):
    report = augment_clips(model, 60.0, clips, tmp_path, CONFIG, progress=False, executor="process", workers=workers)
    assert report.failed == [] and report.skipped == 0 and report.physics is None
    assert report.generated_frames == sum(FRAMES) * 2
    assert [o.clip.name for o in report.outputs] == ["clip0", "clip1", "clip2"]  # shard order, not finish order
    _assert_same_files(stage1_local, tmp_path)
    local = augment_clips(model, 60.0, clips, stage1_local, CONFIG, progress=False)  # all skipped: read back
    # the same metrics, up to the axis-angle round trip of the files they are read back from
    assert report.metrics.as_dict() == pytest.approx(local.metrics.as_dict(), rel=1e-9)


@pytest.fixture(scope="module")
def physics_one_worker(clips, model, tmp_path_factory):
    out = tmp_path_factory.mktemp("phys1")
    report = augment_clips(model, 60.0, clips, out, CONFIG, progress=False, executor="process", workers=1,
                           physics=PhysicsConfig())
    return out, report


def test_two_workers_give_the_one_worker_files_with_stage_2(clips, model, physics_one_worker, tmp_path):
    one, r1 = physics_one_worker
    r2 = augment_clips(model, 60.0, clips, tmp_path, CONFIG, progress=False, executor="process", workers=2,
                       physics=PhysicsConfig())
    _assert_same_files(one, tmp_path)
    for r in (r1, r2):
        assert r.failed == [] and r.physics.failed == []
        assert len(r.physics.sequences) == 6 and sum(s.frames for s in r.physics.sequences) == 2 * sum(FRAMES)
    m = load_motion(tmp_path / "clip2_aug1.npz")
    assert m.extras["reaction_forces_n"].shape == (60, 23, 3) and "physics_fallback" in m.extras


def test_resume_skips_done_clips_and_finishes_stage_2(clips, model, physics_one_worker, tmp_path):
    one, _ = physics_one_worker
    for name in ("clip0_aug0.npz", "clip0_aug1.npz"):  # clip0 done by an earlier run
        (tmp_path / name).write_bytes((one / name).read_bytes())
    stage1_only = augment_clips(model, 60.0, clips[1:2], tmp_path, CONFIG, progress=False)  # clip1: no stage 2 yet
    assert stage1_only.generated_frames == 2 * FRAMES[1]
    before = (tmp_path / "clip0_aug0.npz").stat().st_mtime_ns
    report = augment_clips(model, 60.0, clips, tmp_path, CONFIG, progress=False, executor="process", workers=2,
                           physics=PhysicsConfig())
    assert report.skipped == 2 and report.generated_frames == 2 * FRAMES[2]  # only clip2 generated
    assert (tmp_path / "clip0_aug0.npz").stat().st_mtime_ns == before
    # clip1's stage-1 copies got their stage 2 (2 sequences) and clip2 both stages (2 more)
    assert sorted(s.name for s in report.physics.sequences) == ["clip1_aug0", "clip1_aug1", "clip2_aug0", "clip2_aug1"]
    # clip1's stage 2 started from its file (rotations through axis-angle and back), not from the
    # generated copy in memory: the same solution to rounding (measured 2e-15 rad, 2e-11 N)
    _assert_same_files(one, tmp_path, close=("clip1_aug0.npz", "clip1_aug1.npz"))


def test_a_bad_clip_is_reported_and_the_others_finish(clips, model, tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 not a zip at all")
    wrong_fps = tmp_path / "fast.npz"
    m = swing_motion(40, seed=7)
    m.fps = 120.0
    save_motion(wrong_fps, m)
    items = [clips[0], SourceClip(bad, "train"), SourceClip(wrong_fps, "train"), clips[2]]
    with pytest.raises(InputError, match="bad.npz"):  # not asked to keep going: the bad read stops the run
        augment_clips(model, 60.0, items, tmp_path / "out", CONFIG, progress=False, executor="process", workers=2)
    report = augment_clips(model, 60.0, items, tmp_path / "out", CONFIG, progress=False, executor="process",
                           workers=2, keep_going=True)
    assert [o.clip.name for o in report.outputs] == ["clip0", "clip2"]
    assert [c for c, _ in report.failed] == [str(bad), str(wrong_fps)]
    assert "fps" in report.failed[1][1] and "120 Hz" in report.failed[1][1]
    assert sorted(p.name for p in (tmp_path / "out").glob("*.npz")) == [
        "clip0_aug0.npz", "clip0_aug1.npz", "clip2_aug0.npz", "clip2_aug1.npz"]
    assert report.as_dict()["failed"] == 2


def test_ray_shards_match_the_process_shards(clips, model, stage1_local, tmp_path):
    ray = pytest.importorskip("ray", reason="package missing: ray (pip install 'poseaug-stream[dist]')")
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    except Exception as exc:  # noqa: BLE001 - a sandbox without the ports or /dev/shm Ray needs
        pytest.skip(f"Ray cannot start here: {exc}")
    try:
        report = augment_clips(model, 60.0, clips, tmp_path, CONFIG, progress=False, executor="ray", workers=2)
    finally:
        ray.shutdown()
    assert report.failed == [] and [o.clip.name for o in report.outputs] == ["clip0", "clip1", "clip2"]
    _assert_same_files(stage1_local, tmp_path)
