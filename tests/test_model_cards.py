"""Every shipped model card's metrics table is the one benchmarks/model_cards.py made from the shipped file."""

from __future__ import annotations

import importlib.util
import json

import pytest

from tests.conftest import REPO_ROOT

RESULTS = REPO_ROOT / "benchmarks" / "results" / "model_cards.json"


def _per_frame_models():
    return sorted(p for p in (REPO_ROOT / "models").glob("*.onnx") if not p.name.endswith(".chunk.onnx"))


def _script():
    spec = importlib.util.spec_from_file_location("model_cards", REPO_ROOT / "benchmarks" / "model_cards.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_shipped_model_has_a_card_whose_table_is_the_measured_one():
    cards = _script()
    measured = json.loads(RESULTS.read_text())["models"]
    models = sorted(p.name for p in _per_frame_models())
    assert models and sorted(measured) == models  # no shipped model without measured rows
    for name, rows in measured.items():
        card = (REPO_ROOT / "models" / name).with_suffix(".md").read_text(encoding="utf-8")
        table = card.split(cards.BEGIN, 1)[1].split(cards.END, 1)[0].strip()
        assert table == cards.card_table(rows), f"{name}: card table differs from {RESULTS.name}; rerun the script"
        assert {r["imu_noise"] for r in rows} == {"none", "realistic"}
        assert "python benchmarks/model_cards.py" in card  # the card names the command that re-makes it


def test_update_card_replaces_only_between_the_markers(tmp_path):
    cards = _script()
    card = tmp_path / "m.md"
    card.write_text(f"# title\nbefore\n{cards.BEGIN}\nold table\n{cards.END}\nafter\n")
    row = {"test_set": "generated", "imu_noise": "none", "sequences": 2, "frames": 1234, "sip_deg": 1.0,
           "ang_deg": 2.0, "pos_cm": 3.0, "jitter": 4.0, "jitter_gt": 5.0, "tran_err_1s_cm": None}
    assert cards.update_card(card, cards.card_table([row]))
    text = card.read_text()
    assert text.startswith("# title\nbefore\n") and text.endswith(f"{cards.END}\nafter\n")
    assert "| generated test (2 clips, 1,234 frames) | none | 1.00 | 2.00 | 3.00 | 4.00 | 5.00 | n/a |" in text
    assert "old table" not in text
    (tmp_path / "plain.md").write_text("no markers")
    assert not cards.update_card(tmp_path / "plain.md", "x")
    assert (tmp_path / "plain.md").read_text() == "no markers"


def test_the_prior_card_table_is_the_measured_one_and_the_file_records_its_scale():
    from poseaug_stream.augment.vae import load_vae
    from poseaug_stream.utils.markdown import generated_block

    spec = importlib.util.spec_from_file_location("prior_card", REPO_ROOT / "benchmarks" / "prior_card.py")
    prior = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(prior)
    result = json.loads((REPO_ROOT / "benchmarks" / "results" / "motion_prior.json").read_text())
    card = (REPO_ROOT / "models" / "motion_prior_bandai_ds2.md").read_text(encoding="utf-8")
    assert generated_block(card) == prior.card_table(result)
    # the scale the card chose on val is the one the shipped file makes augment use by default
    val = [r for r in result["sweep"] if r["split"] == "val"]
    assert prior.choose(val)["latent_scale"] == result["chosen_latent_scale_on_val"]
    vae = load_vae(REPO_ROOT / "models" / "motion_prior_bandai_ds2.pt")
    assert vae.recommended_latent_scale(1.5) == result["chosen_latent_scale_on_val"]
    assert "CC BY-NC 4.0" in vae.info["licence"] and "CC BY-NC 4.0" in card


def test_every_quantized_model_is_made_from_the_shipped_file_it_names():
    import hashlib

    from poseaug_stream.mocap.onnx_quantize import QUANTIZED_FROM_KEY, QUANTIZED_KEY
    from poseaug_stream.stream.onnx_runtime import load_model

    quantized = [m for m in map(load_model, _per_frame_models()) if QUANTIZED_KEY in m.metadata]
    assert quantized  # models/transpose_online_captured_int8.onnx
    for model in quantized:
        name, digest = model.metadata[QUANTIZED_FROM_KEY].split(" sha256:")
        source = REPO_ROOT / "models" / name
        # a retrained source makes its quantized copy stale: re-run the card's "Made by" command
        assert hashlib.sha256(source.read_bytes()).hexdigest() == digest, f"{model.path.name} is not from {name}"
        card = model.path.with_suffix(".md").read_text(encoding="utf-8")
        assert f"poseaug transpose quantize models/{name} -o models/{model.path.name}" in card


def test_every_chunk_companion_computes_its_models_poses():
    from poseaug_stream.stream.onnx_chunk import chunk_path, companion_problem, load_chunk_model
    from poseaug_stream.stream.onnx_runtime import load_model

    chunks = sorted((REPO_ROOT / "models").glob("*.chunk.onnx"))
    assert chunks  # models/transpose_online_captured.chunk.onnx: the default model's, for --speed 0 replays
    for chunk in chunks:
        model = chunk.with_name(chunk.name.replace(".chunk.onnx", ".onnx"))
        assert chunk_path(model) == chunk and model.is_file()
        assert companion_problem(load_chunk_model(chunk), load_model(model), frames=60) is None
        card = model.with_suffix(".md").read_text(encoding="utf-8")
        assert "--chunk" in card and chunk.name in card  # the card says how the companion is made
