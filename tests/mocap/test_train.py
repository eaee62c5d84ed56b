"""TransPose training: the loss goes down, resume repeats the run, two gloo processes match one."""

from __future__ import annotations

import json
import os
import socket
from dataclasses import replace

import numpy as np
import pytest
import torch

from poseaug_stream.mocap.model import load_model
from poseaug_stream.mocap.train import TrainConfig, train
from tests.mocap.helpers import TINY_HIDDEN, write_swing_dataset

TINY = TrainConfig(epochs=3, batch_size=8, window=60, lr=5e-3, hidden=TINY_HIDDEN, threads=1, imu_noise="realistic",
                   jitter=0.01)


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    return write_swing_dataset(tmp_path_factory.mktemp("tp") / "ds", n=8, seconds=3.0, split=(0.75, 0.25, 0.0))


def _losses(run_dir):
    return [row["train_loss"] for row in json.loads((run_dir / "log.json").read_text())]


def test_tiny_training_lowers_the_loss(tiny_data, tmp_path):
    res = train(tiny_data, tmp_path / "run", replace(TINY, epochs=4), progress=False)
    losses = [h["train_loss"] for h in res.history]
    assert losses[-1] < losses[0]
    for name in ("model.pt", "train_state.safetensors", "learning_curve.png", "log.csv", "config.json"):
        assert (tmp_path / "run" / name).is_file()
    net, extra = load_model(tmp_path / "run" / "model.pt")
    assert extra["epoch"] == res.best["epoch"] and "val_ang_deg" in res.best
    assert net.config.hidden == TINY_HIDDEN


def test_resume_repeats_an_uninterrupted_run(tiny_data, tmp_path):
    train(tiny_data, tmp_path / "a", replace(TINY, epochs=2), progress=False, cache_dir=None)
    train(tiny_data, tmp_path / "a", resume=True, epochs=3, progress=False, cache_dir=None)
    train(tiny_data, tmp_path / "b", TINY, progress=False, cache_dir=None)
    np.testing.assert_allclose(_losses(tmp_path / "a"), _losses(tmp_path / "b"), rtol=1e-6)


def test_config_is_validated():
    for bad in ({"epochs": 0}, {"window": 10}, {"imu_noise": "loud"}, {"jitter": -1.0}, {"variant": "x"},
                {"hidden": (1, 2)}, {"lr": 0.0}):
        with pytest.raises(ValueError):
            TrainConfig(**bad)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ddp_worker(rank: int, world: int, port: int, data: str, out: str, config: TrainConfig) -> None:
    os.environ.update({"MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port), "RANK": str(rank),
                       "WORLD_SIZE": str(world), "LOCAL_RANK": str(rank)})
    import torch.distributed as dist

    try:
        train(data, out, config, progress=False, cache_dir=None)
    finally:
        if dist.is_initialized():
            dist.destroy_process_group()


def test_two_gloo_processes_follow_one(tiny_data, tmp_path):
    config = replace(TINY, batch_size=6)  # 6 windows: 3 per process
    train(tiny_data, tmp_path / "one", config, progress=False, cache_dir=None)
    torch.multiprocessing.spawn(_ddp_worker, args=(2, _free_port(), str(tiny_data), str(tmp_path / "two"), config),
                                nprocs=2, join=True)
    np.testing.assert_allclose(_losses(tmp_path / "two"), _losses(tmp_path / "one"), rtol=1e-4)
    assert json.loads((tmp_path / "two" / "config.json").read_text())["world_size"] == 2


def test_learning_curve_of_one_epoch_shows_every_stage(monkeypatch, tmp_path):
    from poseaug_stream.mocap.model import STAGES
    from poseaug_stream.mocap.run_files import plot_learning_curve
    from tests.plot_checks import capture_figures, drawn_lines

    figures = capture_figures(monkeypatch)
    row = {"epoch": 1, "val_ang_deg": 30.0, "val_sip_deg": 40.0, "val_pos_cm": 10.0}
    for k, spec in enumerate(STAGES):
        row.update({f"train_{spec.name}": 0.3 + 0.1 * k, f"val_{spec.name}": 0.4 + 0.1 * k})
    plot_learning_curve([row], tmp_path / "curve.png")
    stages, pipeline = figures[0].axes
    shown = drawn_lines(stages)
    assert sum(shown.values()) == 2 * len(STAGES) and all(n == 1 for n in shown.values()), shown
    assert sorted(drawn_lines(pipeline).values()) == [1, 1, 1]
    assert [t for t in stages.get_xticks() if 0.5 <= t <= 1.5] == [1.0]
