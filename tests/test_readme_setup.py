"""The README's set-up sections stay true: its two set-up commands are Makefile targets, and the
shared-data layout it describes names the clips the tests and examples actually read."""

from __future__ import annotations

import re

import pytest

from tests.conftest import REPO_ROOT, SHARED_MOCAP

README = (REPO_ROOT / "README.md").read_text(encoding="utf-8")


def _section(title: str) -> str:
    start = README.index(title)
    nxt = README.find("\n## ", start + len(title))
    return README[start:nxt if nxt > 0 else None]


def test_the_two_setup_commands_are_makefile_targets():
    quick = _section("## Quickstart")
    commands = re.findall(r"^make (\w[\w-]*)", quick, flags=re.M)
    assert commands[:2] == ["demo", "test"]
    makefile = (REPO_ROOT / "Makefile").read_text()
    for target in set(commands) | {"test-python"}:
        assert re.search(rf"^{re.escape(target)}:", makefile, flags=re.M), target


def test_the_shared_layout_names_the_clips_that_are_read():
    layout = _section("### Real mocap clips")
    listed = set(re.findall(r"\b(\d{2,3}_\d{2})\.bvh", layout))
    tests = (REPO_ROOT / "tests" / "data" / "test_bvh_real.py").read_text()
    read = set(re.findall(r'"(\d{2,3}_\d{2})"', tests)) | set(re.findall(r"cmu_cgspeed/(\d{2,3}_\d{2})\.bvh", README))
    assert listed == read == {"01_01", "131_01", "131_03"}
    for folder in ("bandai_namco_ds1", "cmu_cgspeed"):
        assert f"{folder}/" in layout
    assert "BandaiNamcoResearchInc/Bandai-Namco-Research-Motiondataset" in layout


def test_the_shared_folder_when_present_matches_the_layout():
    if not SHARED_MOCAP.is_dir():
        pytest.skip(f"shared data not present: {SHARED_MOCAP}")
    cmu = sorted(p.stem for p in (SHARED_MOCAP / "cmu_cgspeed").glob("*.bvh"))
    assert cmu == ["01_01", "131_01", "131_03"]
    bandai = list((SHARED_MOCAP / "bandai_namco_ds1").glob("dataset-1_*_*_*.bvh"))
    assert len(bandai) == int(re.search(r"\((\d+) clips, 30 fps\)", README).group(1))
