"""VAE training: schedules, loss goes down on a tiny set, resume repeats an uninterrupted run."""

from __future__ import annotations

import json

import pytest
import torch

from poseaug_stream.augment.representation import motion_to_frames
from poseaug_stream.augment.train_vae import (
    STATE_FILE, VAE_FILE, TrainConfig, cut_chunks, learning_rate, load_train_state, teacher_probability, train_vae,
    validate,
)
from poseaug_stream.augment.vae import VAEConfig, load_vae

from .helpers import single_thread, swing_motion  # noqa: F401 (autouse fixture)

TINY = dict(batch_size=8, chunk_len=10, warmup_steps=5, lr=1e-3)
SMALL = VAEConfig(num_experts=2)  # same code paths, a third of the decoder: keeps the tests fast


@pytest.fixture(scope="module")
def frames():
    return [motion_to_frames(swing_motion(60, s), torch.float32) for s in range(4)]


def test_config_validation():
    with pytest.raises(ValueError, match="chunk_len"):
        TrainConfig(chunk_len=1)
    with pytest.raises(ValueError, match="sum"):
        TrainConfig(teacher_forced_fraction=0.7, ramp_fraction=0.5)


def test_schedules():
    cfg = TrainConfig(teacher_forced_fraction=0.2, ramp_fraction=0.4, warmup_steps=100, lr=1e-3)
    assert teacher_probability(0.1, cfg) == 1.0
    assert teacher_probability(0.4, cfg) == pytest.approx(0.5)
    assert teacher_probability(0.7, cfg) == 0.0
    assert learning_rate(0, 0.0, cfg) == pytest.approx(1e-4)
    assert learning_rate(100, 0.0, cfg) == pytest.approx(1e-3)
    assert learning_rate(10_000, 1.0, cfg) == pytest.approx(1e-3 * cfg.final_lr_fraction)


def test_cut_chunks(frames):
    assert cut_chunks(frames, 10, None).shape == (24, 10, 240)
    import numpy as np
    shifted = cut_chunks([frames[0][:55]], 10, np.random.default_rng(0))
    assert shifted.shape == (5, 10, 240)


def test_few_steps_lower_the_loss(frames, tmp_path):
    cfg = TrainConfig(epochs=3, teacher_forced_fraction=1.0, ramp_fraction=0.0, **TINY)
    result = train_vae(frames, frames[:1], 60.0, tmp_path, cfg, progress=False, model_config=SMALL)
    first, last = result.history[0], result.history[-1]
    assert last["train_recon"] < 0.7 * first["train_recon"]
    assert last["val_recon"] < first["val_recon"]
    for name in (VAE_FILE, STATE_FILE, "log.csv", "log.json", "loss_curve.png", "config.json"):
        assert (tmp_path / name).is_file(), name
    assert len(json.loads((tmp_path / "log.json").read_text())) == 3
    assert load_vae(tmp_path / VAE_FILE).info["epoch"] == 3


def test_resume_continues_where_it_stopped(frames, tmp_path):
    cfg = TrainConfig(epochs=3, seed=7, **TINY)
    straight = train_vae(frames, frames[:1], 60.0, tmp_path / "a", cfg, progress=False, model_config=SMALL)
    # "interrupted" after two of three epochs
    train_vae(frames, frames[:1], 60.0, tmp_path / "b", cfg, progress=False, stop_after=2, model_config=SMALL)
    assert load_train_state(tmp_path / "b" / STATE_FILE).epoch == 2
    # resuming ignores the config passed in: the saved run's settings (seed 7, 3 epochs) apply
    resumed = train_vae(frames, frames[:1], 60.0, tmp_path / "b", TrainConfig(), resume=True, progress=False)
    assert [h["epoch"] for h in resumed.history] == [1, 2, 3]
    for (k, a), b in zip(straight.model.state_dict().items(), resumed.model.state_dict().values()):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=k)
    assert resumed.history[-1]["train_loss"] == straight.history[-1]["train_loss"]
    state = load_train_state(tmp_path / "b" / STATE_FILE)
    assert state.epoch == 3 and state.step == straight.history[0]["updates"] * 3


def test_validation_is_deterministic(frames, tmp_path):
    cfg = TrainConfig(epochs=1, **TINY)
    model = train_vae(frames, [], 60.0, tmp_path, cfg, progress=False, model_config=SMALL).model
    chunks = cut_chunks([model.normalizer.normalize(f) for f in frames], 10, None)
    assert validate(model, chunks, cfg) == validate(model, chunks, cfg)


def test_loss_curve_of_one_epoch_shows_every_series(monkeypatch, tmp_path):
    from poseaug_stream.augment.train_vae import plot_loss_curve
    from tests.plot_checks import capture_figures, drawn_lines

    figures = capture_figures(monkeypatch)
    plot_loss_curve([{"epoch": 1, "train_recon": 0.5, "val_recon": 0.7, "teacher_p": 1.0}], tmp_path / "c.png")
    ax, ax_p = figures[0].axes
    assert drawn_lines(ax) == {"train recon (scheduled sampling)": 1, "val recon (fully autoregressive)": 1}
    assert list(drawn_lines(ax_p).values()) == [1]  # teacher p
    assert [t for t in ax.get_xticks() if 0.5 <= t <= 1.5] == [1.0]  # whole epochs only
    # no validation data (val split shorter than a chunk): said in the legend, not an empty series
    figures.clear()
    plot_loss_curve([{"epoch": 1, "train_recon": 0.5, "val_recon": None, "teacher_p": 1.0}], tmp_path / "c.png")
    assert drawn_lines(figures[0].axes[0]) == {"train recon (scheduled sampling)": 1,
                                                "val recon: no validation chunks": 0}
