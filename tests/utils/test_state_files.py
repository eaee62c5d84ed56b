"""Resumable training states (TransPose and VAE) read through the validated metadata reader."""

from __future__ import annotations

import pytest
import torch

from poseaug_stream.errors import InputError
from tests.mocks.hostile_files import safetensors_edit


@pytest.fixture(scope="module")
def states(tmp_path_factory):
    from poseaug_stream.augment import train_vae
    from poseaug_stream.augment.vae import MotionVAE, VAEConfig
    from poseaug_stream.mocap.model import TransPoseConfig, TransPoseNet
    from poseaug_stream.mocap.run_files import save_train_state
    from poseaug_stream.mocap.train import TrainConfig
    from tests.mocap.helpers import TINY_HIDDEN

    d = tmp_path_factory.mktemp("states")
    net = TransPoseNet(TransPoseConfig(hidden=TINY_HIDDEN))
    opt = torch.optim.Adam(net.parameters())
    net(torch.zeros(1, 2, 72))[0].leaf.sum().backward()
    opt.step()
    save_train_state(d / "tp.safetensors", net, opt, TrainConfig(hidden=TINY_HIDDEN, epochs=2), 1,
                     [{"epoch": 1}], {"epoch": 1}, {"clips": 3})
    vae = MotionVAE(VAEConfig(num_experts=2, gate_hidden=8))
    vopt = torch.optim.Adam(vae.parameters())
    train_vae._save_state(d / "vae.safetensors", vae, vopt, train_vae.TrainConfig(epochs=2), 1, 5, [{"epoch": 1}], 60.0, {})
    return d


def _tp(states):
    return states / "tp.safetensors"


def _vae(states):
    return states / "vae.safetensors"


def test_good_states_load(states):
    from poseaug_stream.augment.train_vae import load_train_state as load_vae_state
    from poseaug_stream.mocap.run_files import load_train_state

    tp = load_train_state(_tp(states))
    assert (tp["epoch"], tp["history"], tp["data"], tp["config"].epochs) == (1, [{"epoch": 1}], {"clips": 3}, 2)
    assert set(tp["optimizer"]["state"]) <= set(tp["optimizer"]["param_groups"][0]["params"])
    assert tp["optimizer"]["state"] and all("exp_avg" in v for v in tp["optimizer"]["state"].values())
    v = load_vae_state(_vae(states))
    assert (v.epoch, v.step, v.fps, v.model_config.num_experts) == (1, 5, 60.0, 2)


@pytest.mark.parametrize("which, edit, field, says", [
    ("tp", dict(history="[{"), "history", "not valid JSON"),
    ("tp", dict(epoch="one"), "epoch", "must be an integer"),
    ("tp", dict(best="[]"), "best", "must be a JSON object"),
    ("tp", dict(config='{"epochs": "many"}'), "config", "bad value"),
    ("tp", dict(param_groups=None), "param_groups", "missing"),
    ("vae", dict(model_config='{"frame_size": 1048576}'), "model_config", "frame_size must be an integer in [1, 4096]"),
    ("vae", dict(model_config='{"latent_size": 41}'), "tensors: enc_mu.weight", "the config implies (41, 240)"),
    ("vae", dict(fps="Infinity"), "fps", "must be a finite number"),
    ("vae", dict(step="-1"), "step", "must be within [0, None]"),
    ("vae", dict(config='{"epochz": 3}'), "config", "bad value"),
])
def test_hostile_state_metadata_names_the_field(states, tmp_path, which, edit, field, says):
    from poseaug_stream.augment.train_vae import load_train_state as load_vae_state
    from poseaug_stream.mocap.run_files import load_train_state

    src, load = (_tp, load_train_state) if which == "tp" else (_vae, load_vae_state)
    path = safetensors_edit(lambda _: src(states), **edit)(tmp_path / "s.safetensors", None)
    with pytest.raises(InputError) as info:
        load(path)
    assert (info.value.source, info.value.field) == (str(path), field) and says in info.value.reason, str(info.value)


def test_misnamed_optimizer_tensor(states, tmp_path):
    from poseaug_stream.mocap.run_files import load_train_state

    def rename(t):
        t["optim.x.exp_avg"] = t.pop(sorted(k for k in t if k.startswith("optim."))[0])
        return t

    path = safetensors_edit(lambda _: _tp(states), tensors=rename)(tmp_path / "s.safetensors", None)
    with pytest.raises(InputError, match="is not named optim.<param index>.<key>") as info:
        load_train_state(path)
    assert info.value.field == "tensors: optim.x.exp_avg"


def test_missing_state_says_nothing_to_resume(tmp_path):
    from poseaug_stream.mocap.run_files import load_train_state

    with pytest.raises(InputError, match="no training state to resume from"):
        load_train_state(tmp_path / "train_state.safetensors")
    with pytest.raises(InputError, match="is a directory"):
        load_train_state(tmp_path)
