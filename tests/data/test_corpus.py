"""Corpus configs: the include/exclude rule (reserved clips never enter a dataset), name tags, the summary."""

from __future__ import annotations

import itertools
import json
import shutil

import pytest

from poseaug_stream.cli import main
from poseaug_stream.data.corpus import SourceSelection, load_corpus_config
from poseaug_stream.data.dataset import build_dataset, load_dataset
from poseaug_stream.data.dataset_summary import dataset_summary, plot_dataset_summary
from poseaug_stream.errors import InputError
from tests.conftest import REPO_ROOT

DS2_CONFIG = REPO_ROOT / "examples" / "corpus_bandai_ds2.toml"
# The ten contents and seven styles of Bandai Namco Motiondataset-2 (its README), takes 001-040.
DS2_CONTENTS = ("walk", "walk-turn-left", "walk-turn-right", "run", "raise-up-both-hands", "raise-up-left-hand",
                "raise-up-right-hand", "wave-both-hands", "wave-left-hand", "wave-right-hand")
DS2_STYLES = ("active", "elderly", "exhausted", "feminine", "masculine", "normal", "youthful")


def _ds2_name(content: str, style: str, take: int) -> str:
    return f"dataset-2_{content}_{style}_{take:03d}.bvh"


def test_shipped_ds2_rule_excludes_exactly_the_reserved_takes():
    sel = load_corpus_config(DS2_CONFIG).selection
    names = [_ds2_name(c, s, t) for c, s, t in itertools.product(DS2_CONTENTS, DS2_STYLES, range(1, 41))]
    rejected = {n for n in names if sel.rejects(n) is not None}
    reserved = {n for n in names if int(n[-7:-4]) <= 5}
    assert rejected == reserved
    assert len(reserved) == 10 * 7 * 5 == 350  # the dataset's 350 reserved clips
    # in a sub-folder too, and the sidecar JSON / other files are not taken
    assert sel.rejects("data/" + _ds2_name("run", "normal", 3)) is not None
    assert sel.rejects("data/" + _ds2_name("run", "normal", 6)) is None
    assert sel.rejects(_ds2_name("run", "normal", 50)) is None
    assert sel.rejects(_ds2_name("run", "normal", 10)) is None  # 010 is not 001-005
    assert sel.rejects("dataset-1_walk_normal_001.bvh") == "matches no include glob"
    tags = sel.tags_of(_ds2_name("walk-turn-left", "elderly", 12))
    assert tags == {"dataset": "2", "content": "walk-turn-left", "style": "elderly", "take": "012"}


def test_globs_are_case_sensitive_and_name_the_rule():
    sel = SourceSelection(exclude=("*_00[1-5].bvh",))
    assert sel.rejects("a_003.bvh") == "exclude '*_00[1-5].bvh'"
    assert sel.rejects("a_006.bvh") is None
    assert SourceSelection(include=("*.bvh",)).rejects("A.BVH") == "matches no include glob"


def test_bad_corpus_configs_name_the_key(tmp_path):
    cases = {
        "[corpus]\nexclud = ['x']\n": "corpus.exclud",
        "[corpus]\nexclude = 'x'\n": "corpus.exclude",
        "[corpus]\ntags = '(unclosed'\n": "corpus.tags",
        "[corpus]\ntags = 'no_groups'\n": "corpus.tags",
        "[build]\nframerate = 60\n": "build.framerate",
        "[corpora]\n": "corpora",
        "not toml [": "not valid TOML",
    }
    for i, (text, needle) in enumerate(cases.items()):
        path = tmp_path / f"c{i}.toml"
        path.write_text(text)
        with pytest.raises(InputError) as err:
            load_corpus_config(path)
        assert needle in str(err.value) and str(path) in str(err.value)


@pytest.fixture
def ds2_like(tmp_path, shared_mocap):
    """Four real Bandai clips under dataset-2 names: takes 001 and 004 are reserved, 006 and 011 are not."""
    src_dir = shared_mocap / "bandai_namco_ds1"
    clips = {"walk": "dataset-1_walk_normal_001.bvh", "run": "dataset-1_run_normal_001.bvh"}
    folder = tmp_path / "ds2"
    folder.mkdir()
    for (content, source), take in itertools.product(clips.items(), (1, 4, 6, 11)):
        shutil.copy(src_dir / source, folder / _ds2_name(content, "normal", take))
    return folder


def test_build_never_imports_reserved_clips_and_removes_earlier_ones(tmp_path, ds2_like):
    out = tmp_path / "out"
    open_build = build_dataset([ds2_like], out, progress=False)  # no rule: all 8 imported
    assert len(open_build.ok) == 8
    reserved_files = [out / e.file for e in open_build.ok if e.source.endswith(("_001.bvh", "_004.bvh"))]
    assert len(reserved_files) == 4 and all(f.is_file() for f in reserved_files)

    sel = load_corpus_config(DS2_CONFIG).selection
    index = build_dataset([ds2_like], out, progress=False, selection=sel)
    assert sorted(e.source.rsplit("_", 1)[1] for e in index.ok) == ["006.bvh"] * 2 + ["011.bvh"] * 2
    assert not any(f.exists() for f in reserved_files)  # an earlier build's reserved sequences are gone
    assert index.selection["excluded"] == {"exclude 'dataset-2_*_00[1-5].bvh'": 4}
    assert {e.tags["content"] for e in index.ok} == {"walk", "run"}
    on_disk = json.loads((out / "index.json").read_text())
    assert not any(e["source"].endswith(("_001.bvh", "_004.bvh")) for e in on_disk["entries"])


def test_summary_minutes_per_tag_and_png(tmp_path, ds2_like):
    index = build_dataset([ds2_like], tmp_path / "out", progress=False,
                          selection=load_corpus_config(DS2_CONFIG).selection)
    info = dataset_summary(index)
    by_content = info["by_tag"]["content"]
    for content in ("walk", "run"):
        expected = sum(e.duration_s for e in index.ok if e.tags["content"] == content) / 60.0
        assert by_content[content]["files"] == 2
        assert by_content[content]["minutes"] == pytest.approx(expected, abs=1e-3)
        assert expected > 0.01  # real clips of a second or more each
    assert info["minutes_by_content_style"]["walk"]["normal"] == pytest.approx(by_content["walk"]["minutes"], abs=2e-3)
    assert "take" not in info["by_tag"]
    png = plot_dataset_summary(info, tmp_path / "s.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_cli_build_with_config_writes_summary_and_resumes(tmp_path, ds2_like, capsys):
    out = tmp_path / "cli"
    argv = ["dataset", "build", str(ds2_like), "--config", str(DS2_CONFIG), "-o", str(out), "--no-progress", "--json"]
    assert main(argv) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["files"] == 4 and sum(info["selection"]["excluded"].values()) == 4
    assert (out / "summary.png").is_file() and json.loads((out / "summary.json").read_text())["files"] == 4
    assert load_dataset(out).config["split"] == [0.9, 0.05, 0.05]  # the config's [build] applies
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "sequences").glob("*.npz")}
    assert main(argv) == 0  # a rerun imports nothing
    capsys.readouterr()
    assert {p: p.stat().st_mtime_ns for p in (out / "sequences").glob("*.npz")} == mtimes
    assert main(["dataset", "info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "excluded by exclude 'dataset-2_*_00[1-5].bvh': 4 files" in text and "content: run" in text


def test_merge_keeps_each_parts_split_and_copies_nothing(tmp_path, ds2_like, capsys):
    from poseaug_stream.data.dataset_merge import merge_datasets, parse_part
    from poseaug_stream.data.procedural_dataset import generate_dataset

    a = build_dataset([ds2_like], tmp_path / "a", progress=False)
    b = generate_dataset(tmp_path / "b", minutes=1.0, seed=0, progress=False)
    merged = merge_datasets([(tmp_path / "a", ("train", "val", "test")), parse_part(f"{tmp_path / 'b'}:train")],
                            tmp_path / "m")
    # every part's split is kept: a's test clips stay test, b contributes its train clips only
    want = {f"a__{e.id}": e.split for e in a.ok} | {f"b__{e.id}": "train" for e in b.ok if e.split == "train"}
    assert {e.id: e.split for e in merged.ok} == want
    assert len(merged.files("train")) == sum(1 for s in want.values() if s == "train")
    assert all(p.is_file() for p in merged.files()) and not (tmp_path / "m" / "sequences").exists()
    assert {e.tags["part"] for e in merged.ok} == {"a", "b"}
    assert merged.duration_s("test") == pytest.approx(a.duration_s("test"))
    with pytest.raises(InputError, match="unknown split 'tst'"):
        parse_part(f"{tmp_path / 'b'}:tst")
    train_only = merge_datasets([(b.root, ("train",))], tmp_path / "train_only").root
    with pytest.raises(InputError, match="has no sequences in val"):
        merge_datasets([(train_only, ("val",))], tmp_path / "m2")
    assert main(["dataset", "merge", str(tmp_path / "a"), f"{tmp_path / 'b'}:train,val", "-o", str(tmp_path / "m3"),
                 "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert set(info["by_tag"]["part"]) == {"a", "b"}


def test_merge_weights_a_parts_train_split_only(tmp_path, ds2_like):
    from poseaug_stream.data.dataset_merge import merge_datasets, parse_part

    a = build_dataset([ds2_like], tmp_path / "a", progress=False)
    assert parse_part(f"{a.root}:train,val@3") == (a.root, ("train", "val"), 3)
    assert parse_part(f"{a.root}@2")[1:] == (("train", "val", "test"), 2)
    merged = merge_datasets([parse_part(f"{a.root}@3")], tmp_path / "m")
    train = [e for e in a.ok if e.split == "train"]
    # train listed 3 times (distinct ids, same files), val and test once: their metrics keep their weights
    assert len(merged.files("train")) == 3 * len(train)
    assert {e.id for e in merged.ok if e.split == "train"} == {
        f"a__{e.id}" + sfx for e in train for sfx in ("", "__r1", "__r2")}
    assert merged.duration_s("train") == pytest.approx(3 * a.duration_s("train"))
    assert merged.duration_s("val") == pytest.approx(a.duration_s("val"))
    assert merged.duration_s("test") == pytest.approx(a.duration_s("test"))
    for bad in ("@0", "@x", "@101", "@"):
        with pytest.raises(InputError, match="@K takes the train split K times"):
            parse_part(f"{a.root}:train{bad}")

