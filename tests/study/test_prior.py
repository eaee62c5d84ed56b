"""The study's prior file: its latent scale and where it comes from, and the checks that it fits
the basic set (frame rate) and the arms (decoder), with errors naming the file."""

from __future__ import annotations

import hashlib

import pytest

from poseaug_stream.augment.vae import MotionVAE, VAEConfig, save_vae
from poseaug_stream.errors import InputError
from poseaug_stream.study.config import PriorSettings
from poseaug_stream.study.prior import check_prior, describe_prior, file_sha256


def _prior(path, decoder="poseaugment", fps=60.0, info=None):
    save_vae(path, MotionVAE(VAEConfig(latent_size=4, num_experts=2, gate_hidden=8, decoder=decoder)), fps, info)
    return path


def test_latent_scale_from_config_then_file_then_generation(tmp_path):
    shipped = _prior(tmp_path / "shipped.pt", info={"recommended_latent_scale": 2.5, "name": "demo prior"})
    bare = _prior(tmp_path / "bare.pt")
    sha = file_sha256(shipped)
    assert sha == hashlib.sha256(shipped.read_bytes()).hexdigest()
    d = describe_prior(PriorSettings(str(shipped)), sha, 1.5)
    assert (d["latent_scale"], d["latent_scale_from"], d["name"], d["fps"], d["decoder"]) == \
        (2.5, "file", "demo prior", 60.0, "poseaugment")
    assert describe_prior(PriorSettings(str(shipped), 3.0), sha, 1.5)["latent_scale_from"] == "config"
    d = describe_prior(PriorSettings(str(bare)), file_sha256(bare), 1.5)
    assert (d["latent_scale"], d["latent_scale_from"], d["name"]) == (1.5, "generation", "bare")


def test_a_hostile_recommended_scale_names_the_file(tmp_path):
    bad = _prior(tmp_path / "bad.pt", info={"recommended_latent_scale": 1e9})
    with pytest.raises(InputError) as info:
        describe_prior(PriorSettings(str(bad)), "x", 1.5)
    assert info.value.source == str(bad) and info.value.field == "info.recommended_latent_scale"
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"\x00" * 64)
    with pytest.raises(InputError) as info:
        describe_prior(PriorSettings(str(garbage)), "x", 1.5)
    assert str(garbage) in str(info.value)


def test_the_prior_must_fit_the_basic_set_and_the_arms(tmp_path):
    path = _prior(tmp_path / "p.pt", decoder="poseaugment", fps=30.0)
    info = describe_prior(PriorSettings(str(path)), file_sha256(path), 1.5)
    with pytest.raises(InputError) as err:
        check_prior(info, path, {"clip_a": 30.0, "clip_b": 60.0}, {"PA": "poseaugment"})
    assert err.value.source == str(path) and err.value.field == "fps"
    assert "the prior is 30 Hz but basic clip clip_b is 60 Hz" in err.value.reason
    with pytest.raises(InputError) as err:
        check_prior(info, path, {"clip_a": 30.0}, {"PA": "poseaugment", "MVAE+opt": "mvae"})
    assert err.value.field == "config.decoder" and "arm 'MVAE+opt' asks for 'mvae'" in err.value.reason
    check_prior(info, path, {"clip_a": 30.0}, {"PA": "poseaugment"})  # fits: no error
    with pytest.raises(InputError, match="cannot read the prior"):
        file_sha256(tmp_path / "missing.pt")
