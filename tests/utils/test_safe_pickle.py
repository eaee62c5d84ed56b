"""The restricted unpickler: hostile pickles never run, allowed content loads exactly."""

from __future__ import annotations

import builtins
import collections
import io
import os
import pickle
import subprocess

import numpy as np
import pytest
import scipy.sparse as sp

from poseaug_stream.errors import InputError
from poseaug_stream.utils.safe_pickle import ChumpyArray, safe_load_pickle
from tests.mocks.fake_datasets import Py2Object, Py2Str, py2_pickle_dumps


class _Evil:
    def __init__(self, func, args):
        self.func, self.args = func, args

    def __reduce__(self):
        return self.func, self.args


def _sentinel_cases(sentinel):
    s = str(sentinel)
    return [
        ("os.system", _Evil(os.system, (f"touch {s}",))),
        ("builtins.eval", _Evil(builtins.eval, (f"open({s!r}, 'w').close()",))),
        ("builtins.exec", _Evil(builtins.exec, (f"open({s!r}, 'w').close()",))),
        ("subprocess.Popen", _Evil(subprocess.Popen, (["touch", s],))),
        ("builtins.open", _Evil(builtins.open, (s, "w"))),
    ]


@pytest.mark.parametrize("protocol", [0, 2, 5])
@pytest.mark.parametrize("case", range(5))
def test_malicious_pickle_does_not_run_and_names_the_global(tmp_path, protocol, case):
    sentinel = tmp_path / "pwned"
    label, evil = _sentinel_cases(sentinel)[case]
    # the payload hides behind allowed content, as a doctored model file would
    path = tmp_path / "model.pkl"
    path.write_bytes(pickle.dumps({"v_template": np.zeros((2, 3)), "x": evil}, protocol=protocol))
    with pytest.raises(InputError) as err:
        safe_load_pickle(path)
    assert not sentinel.exists()
    assert err.value.source == str(path)
    assert err.value.field is None
    assert err.value.reason.startswith("pickle refers to forbidden global ")
    module, name = err.value.reason.rsplit(" ", 1)[1].rsplit(".", 1)
    assert name == label.split(".")[1]
    assert module in {"posix", "nt", "os", "builtins", "subprocess", "io"}  # builtins.open pickles as io.open


def test_forbidden_message_is_exact(tmp_path):
    path = tmp_path / "x.pkl"
    path.write_bytes(b"\x80\x02cposix\nsystem\nX\x04\x00\x00\x00trueq\x00\x85R.")
    with pytest.raises(InputError) as err:
        safe_load_pickle(path)
    assert err.value.reason == "pickle refers to forbidden global posix.system"
    assert str(err.value) == f"{path}: pickle refers to forbidden global posix.system"


def test_py2_builtin_names_are_mapped_before_checking(tmp_path):
    # __builtin__.eval is Python 2's name of builtins.eval and must be refused under its new name
    path = tmp_path / "x.pkl"
    path.write_bytes(b"\x80\x02c__builtin__\neval\nU\x041+1q\x85R.")
    with pytest.raises(InputError, match="forbidden global builtins.eval"):
        safe_load_pickle(path)


def test_reconstructor_refuses_other_bases_and_classes(tmp_path):
    # copyreg._reconstructor(<stand-in>, dict, None): base must be object
    path = tmp_path / "a.pkl"
    path.write_bytes(b"\x80\x02ccopy_reg\n_reconstructor\ncchumpy.ch\nCh\nc__builtin__\ndict\nN\x87R.")
    with pytest.raises(InputError, match="not a readable pickle"):
        safe_load_pickle(path)
    # a protocol-0 pickle of an ordinary class goes through _reconstructor and names the class
    path.write_bytes(pickle.dumps(collections.Counter(a=1), protocol=0))
    with pytest.raises(InputError, match="forbidden global collections.Counter"):
        safe_load_pickle(path)


def test_codecs_encode_only_for_latin1(tmp_path):
    path = tmp_path / "a.pkl"
    path.write_bytes(b"\x80\x02c_codecs\nencode\nX\x03\x00\x00\x00abcX\x05\x00\x00\x00rot13\x86R.")
    with pytest.raises(InputError, match="latin1"):
        safe_load_pickle(path)


@pytest.mark.parametrize("data", [b"", b"\x80\x02}q\x00(X\x01", b"this is not a pickle at all", b"\x80\x02K\x01K\x02e."])
def test_damaged_pickles_raise_input_error(tmp_path, data):
    path = tmp_path / "bad.pkl"
    path.write_bytes(data)
    with pytest.raises(InputError, match="not a readable pickle"):
        safe_load_pickle(path)


def test_truncated_real_pickle(tmp_path):
    full = pickle.dumps({"a": np.arange(1000.0), "b": np.ones((10, 3))}, protocol=2)
    for cut in (5, len(full) // 2, len(full) - 1):
        path = tmp_path / f"t{cut}.pkl"
        path.write_bytes(full[:cut])
        with pytest.raises(InputError, match="not a readable pickle"):
            safe_load_pickle(path)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        safe_load_pickle(tmp_path / "nope.pkl")


@pytest.mark.parametrize("protocol", [0, 1, 2, 4, 5])
def test_allowed_content_round_trips(tmp_path, protocol):
    obj = {
        "f64": np.linspace(-1, 1, 7).reshape(7, 1), "f32": np.arange(6, dtype=np.float32).reshape(2, 3),
        "i64": np.array([-(2**40), 3]), "u32": np.array([4294967295, 0], dtype=np.uint32),
        "bool": np.array([True, False]), "c128": np.array([1 + 2j]), "fortran": np.asfortranarray(np.arange(6.0).reshape(2, 3)),
        "str": np.array("male"), "scalar": np.float64(2.5), "iscalar": np.int32(-7),
        "set": {1, 2}, "frozen": frozenset({"a"}), "tuple": (1, "x", None), "list": [1.5, [2]],
        "bytes": b"\x00\xff", "od": collections.OrderedDict(a=1), "complex": 1 - 1j,
    }
    path = tmp_path / "ok.pkl"
    path.write_bytes(pickle.dumps(obj, protocol=protocol))
    got = safe_load_pickle(path)
    assert set(got) == set(obj)
    for k, v in obj.items():
        if isinstance(v, np.ndarray):
            assert got[k].dtype == v.dtype and np.array_equal(got[k], v), k
        else:
            assert got[k] == v and type(got[k]) is type(v), k


def test_python2_stream_with_latin1(tmp_path):
    # raw float bytes above 0x7f are py2 str: latin1 keeps them intact
    a = np.array([np.pi, -1e300, 7.0]).reshape(3, 1)
    path = tmp_path / "py2.pkl"
    path.write_bytes(py2_pickle_dumps({"a": a, "s": Py2Str(b"lbs"), "k": np.array([1, 2], dtype=np.uint32)}))
    got = safe_load_pickle(path)
    assert np.array_equal(got["a"], a) and got["a"].dtype == np.float64
    assert got["s"] == "lbs" and got["k"].dtype == np.uint32
    got_file = safe_load_pickle(io.BytesIO(path.read_bytes()))  # file objects work too
    assert np.array_equal(got_file["a"], a)


@pytest.mark.parametrize("fmt", ["csc", "csr"])
@pytest.mark.parametrize("protocol", [2, 5])
def test_scipy_sparse_rebuilt(tmp_path, fmt, protocol):
    dense = np.zeros((4, 9))
    dense[[0, 1, 3, 3], [2, 8, 0, 5]] = [0.5, 0.25, 1.0, -2.0]
    m = getattr(sp, f"{fmt}_matrix")(dense)
    path = tmp_path / "s.pkl"
    path.write_bytes(pickle.dumps({"J_regressor": m, "nested": [m]}, protocol=protocol))
    got = safe_load_pickle(path)
    assert type(got["J_regressor"]) is type(m)
    assert np.array_equal(got["J_regressor"].toarray(), dense)
    assert got["nested"][0] is got["J_regressor"]  # shared references stay shared


def test_legacy_scipy_module_name(tmp_path):
    m = sp.csc_matrix(np.eye(3))
    state = {"_shape": (3, 3), "maxprint": 50, "format": "csc", "indices": m.indices, "indptr": m.indptr, "data": m.data}
    path = tmp_path / "s.pkl"
    path.write_bytes(py2_pickle_dumps({"J": Py2Object("scipy.sparse.csc", "csc_matrix", state)}))
    got = safe_load_pickle(path)["J"]
    assert isinstance(got, sp.csc_matrix) and np.array_equal(got.toarray(), np.eye(3))


def test_sparse_with_out_of_range_indices_is_refused(tmp_path):
    state = {"_shape": (3, 3), "indices": np.array([0, 7], np.int32), "indptr": np.array([0, 1, 2, 2], np.int32),
             "data": np.array([1.0, 2.0])}
    path = tmp_path / "s.pkl"
    path.write_bytes(py2_pickle_dumps({"J": Py2Object("scipy.sparse.csc", "csc_matrix", state)}))
    with pytest.raises(InputError, match="not a readable pickle"):
        safe_load_pickle(path)


def test_chumpy_objects(tmp_path):
    x = np.arange(24.0).reshape(2, 3, 4)
    ch = Py2Object("chumpy.ch", "Ch", {"x": x, "_dirty_vars": {"x"}, "_itr": None, "_depends_on_deps": {}})
    expr = Py2Object("chumpy.ch_ops", "add", {"a": ch, "b": Py2Object("chumpy.ch", "Ch", {"x": np.ones(1)})})
    path = tmp_path / "c.pkl"
    path.write_bytes(py2_pickle_dumps({"shapedirs": ch, "expr": expr}))
    got = safe_load_pickle(path)
    assert isinstance(got["shapedirs"], ChumpyArray) and got["shapedirs"].chumpy_class == "chumpy.ch.Ch"
    assert np.array_equal(np.asarray(got["shapedirs"]), x)
    assert np.array_equal(np.asarray(got["expr"].state["a"]), x)
    with pytest.raises(ValueError, match=r"chumpy.ch_ops.add is a chumpy expression \(terms \['a', 'b'\]\)"):
        np.asarray(got["expr"])


def test_chumpy_private_names_are_forbidden(tmp_path):
    path = tmp_path / "c.pkl"
    path.write_bytes(b"\x80\x02cchumpy.ch\n_private\n)R.")
    with pytest.raises(InputError, match="forbidden global chumpy.ch._private"):
        safe_load_pickle(path)


def test_self_referencing_chumpy_object_is_an_error_not_a_recursion(tmp_path):
    from tests.mocks.hostile_files import smpl_self_referencing_chumpy

    data = safe_load_pickle(smpl_self_referencing_chumpy(tmp_path / "SMPL_MALE.pkl"))
    ch = data["shapedirs"]
    assert ch.state["x"] is ch
    with pytest.raises(ValueError, match="holds itself as its value"):
        ch.value


def test_nesting_is_capped(tmp_path):
    import pickle

    from poseaug_stream.utils.safe_pickle import MAX_NESTING
    from tests.mocks.hostile_files import nested_list, nested_list_pickle

    ok = nested_list_pickle("a", MAX_NESTING - 2)(tmp_path / "ok.pkl")
    assert safe_load_pickle(ok) == pickle.loads(ok.read_bytes()) == {"a": nested_list(MAX_NESTING - 3)}
    deep = nested_list_pickle("a", 100_000)(tmp_path / "deep.pkl")
    with pytest.raises(InputError, match=f"nested more than {MAX_NESTING} levels deep"):
        safe_load_pickle(deep)
