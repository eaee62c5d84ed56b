"""``poseaug_stream.utils.atomic``: files appear whole, with the permissions the user's umask asks for."""

from __future__ import annotations

import contextlib
import os
import stat

import numpy as np
import pytest

from poseaug_stream.utils.atomic import atomic_path, atomic_savez, atomic_write_json, atomic_write_text


@contextlib.contextmanager
def umask(mask: int):
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_new_files_honour_the_umask(tmp_path, mask, expected):
    with umask(mask):
        atomic_write_text(tmp_path / "a.txt", "x")
        atomic_write_json(tmp_path / "sub" / "b.json", {"k": 1})
        atomic_savez(tmp_path / "c.npz", a=np.zeros(3))
    assert [mode(tmp_path / n) for n in ("a.txt", "sub/b.json", "c.npz")] == [expected] * 3


def test_a_rewrite_takes_the_umask_of_the_writer(tmp_path):
    target = tmp_path / "r.json"
    with umask(0o077):
        atomic_write_json(target, {"v": 1})
    with umask(0o022):
        atomic_write_json(target, {"v": 2})
    assert mode(target) == 0o644 and target.read_text() == '{\n  "v": 2\n}\n'


def test_a_failed_write_leaves_the_old_file_and_no_temp_file(tmp_path):
    target = tmp_path / "keep.txt"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("writer crashed")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


def test_temp_file_keeps_the_suffix_and_is_hidden_beside_the_target(tmp_path):
    with atomic_path(tmp_path / "m.npz") as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".m.npz.") and tmp.name.endswith(".tmp.npz")
        assert tmp.exists() and tmp.stat().st_size == 0
        np.savez(tmp, a=np.arange(2))
    assert np.load(tmp_path / "m.npz")["a"].tolist() == [0, 1]


def test_two_writers_get_distinct_temp_files(tmp_path):
    with atomic_path(tmp_path / "x.txt") as t1, atomic_path(tmp_path / "x.txt") as t2:
        assert t1 != t2
        t1.write_text("one")
        t2.write_text("two")
    assert (tmp_path / "x.txt").read_text() == "one"  # the outer writer finishes last


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o077, 0o600)])
def test_a_writer_that_recreates_the_file_still_gets_the_umask(tmp_path, mask, expected):
    """safetensors' save_file replaces the temp file (mode 0600): the umask's mode is given back."""
    import torch
    from safetensors.torch import save_file

    with umask(mask):
        with atomic_path(tmp_path / "w.safetensors") as tmp:
            save_file({"w": torch.zeros(2)}, str(tmp))
    assert mode(tmp_path / "w.safetensors") == expected
