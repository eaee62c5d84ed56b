"""Our .npz reading helpers: every bad field named, nothing unpickled, no unsafe-loading advice."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pytest

from poseaug_stream.errors import InputError
from poseaug_stream.utils.npz import check_format, npz_field, npz_int, npz_number, npz_string, open_npz


def _write(path, **arrays):
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def _reason(path, fn=None, *args):
    with pytest.raises(InputError) as info:
        with open_npz(path) as data:
            fn(data, path, *args)
    return info.value


def test_text_and_npy_files_are_not_our_formats(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# title\n")
    with pytest.raises(InputError) as info:
        with open_npz(readme, expected="a motion .npz"):
            pass
    assert str(info.value) == f"{readme}: is not one of our formats (not an .npz archive); expected a motion .npz"
    np.save(tmp_path / "a.npy", np.zeros(3))
    with pytest.raises(InputError, match="a single .npy array"):
        with open_npz(tmp_path / "a.npy"):
            pass


def test_object_arrays_are_refused_without_suggesting_pickle(tmp_path):
    obj = np.empty((), dtype=object)
    obj[()] = {"a": 1}
    path = _write(tmp_path / "o.npz", format=obj)
    err = _reason(path, npz_field, "format")
    assert err.field == "format" and "never loaded" in err.reason and "allow_pickle" not in str(err)


def test_a_member_declaring_more_bytes_than_it_holds_is_refused_before_allocating(tmp_path):
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": (10**13,)})
    path = tmp_path / "huge.npz"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("poses.npy", buf.getvalue() + b"\0" * 32)
    err = _reason(path, npz_field, "poses")
    assert err.field == "poses" and "declares 80000000000000 bytes" in err.reason and "holds 32" in err.reason


def test_typed_scalars(tmp_path):
    path = _write(tmp_path / "s.npz", fps=np.array("fast"), n=np.array(2.5), name=np.array([1, 2]),
                  ok=np.array(60.0), neg=np.array(-1.0), i=np.array(3), s=np.array("walk"))
    assert "must be a number, got <U4" in _reason(path, npz_number, "fps").reason
    assert "must be an integer, got float64" in _reason(path, npz_int, "n").reason
    assert "must be a string, got int64 (2,)" in _reason(path, npz_string, "name").reason
    assert "must be a positive number, got -1.0" in _reason(path, npz_number, "neg", True).reason
    with open_npz(path) as data:
        assert (npz_number(data, path, "ok", True), npz_int(data, path, "i"), npz_string(data, path, "s")) == (60.0, 3, "walk")


@pytest.mark.parametrize("fields, field, says", [
    ({}, "format", "missing field"),
    ({"format": np.array("other")}, "format", "expected 'poseaug_stream.motion', got 'other'"),
    ({"format": np.array("poseaug_stream.motion"), "schema_version": np.array("one")}, "schema_version", "must be an integer"),
    ({"format": np.array("poseaug_stream.motion"), "schema_version": np.array(9)}, "schema_version", "version 9"),
    ({"format": np.array("poseaug_stream.motion"), "schema_version": np.array(0)}, "schema_version", "must be >= 1"),
])
def test_check_format(tmp_path, fields, field, says):
    path = _write(tmp_path / "f.npz", x=np.zeros(1), **fields)
    err = _reason(path, check_format, "poseaug_stream.motion", 1)
    assert err.field == field and says in err.reason
