"""The validated reader of model metadata and the allocation-free tensor check."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from poseaug_stream.errors import InputError
from poseaug_stream.utils.model_metadata import MAX_VALUE_CHARS, MetadataReader, check_module_tensors


def _err(fn, *args, **kwargs) -> InputError:
    with pytest.raises(InputError) as info:
        fn(*args, **kwargs)
    return info.value


META = {"format": "x.model", "n": "12", "f": "0.5", "flag": "true", "cfg": '{"a": [1, 2]}', "lst": "[1]",
        "nan": '{"a": NaN}', "big": '{"a": 1e999}', "deep": "[" * 100_000, "bad": "{oops", "neg": "-3", "word": "one"}


def test_typed_fields():
    m = MetadataReader("m.pt", META)
    m.require("format", "x.model")
    assert (m.integer("n", lo=0, hi=12), m.number("f", lo=0.0), m.flag("flag"), m.json("cfg")) == (12, 0.5, True, {"a": [1, 2]})
    assert m.integer("missing", default=7) == 7 and m.json("missing", default={}) == {} and not m.flag("missing")
    assert m.parsed("cfg", lambda d: sum(d["a"])) == 3


@pytest.mark.parametrize("call, field, says", [
    (lambda m: m.require("format", "y.model"), "format", "expected 'y.model', got 'x.model'"),
    (lambda m: m.require("nothing", "y.model"), "nothing", "got nothing"),
    (lambda m: m.integer("word"), "word", "must be an integer, got 'one'"),
    (lambda m: m.integer("neg", lo=0), "neg", "must be within [0, None], got -3"),
    (lambda m: m.number("word"), "word", "must be a finite number"),
    (lambda m: m.flag("word"), "word", "must be one of 'true', 'false'"),
    (lambda m: m.json("bad"), "bad", "not valid JSON"),
    (lambda m: m.json("nan"), "nan", "NaN is not a number"),
    (lambda m: m.json("big"), "big", "out of range"),
    (lambda m: m.json("deep", kind=list), "deep", "nested too deeply"),
    (lambda m: m.json("lst"), "lst", "must be a JSON object, got list"),
    (lambda m: m.json("absent"), "absent", "missing from the metadata"),
    (lambda m: m.parsed("cfg", lambda d: d["b"]), "cfg", "bad value ('b')"),
])
def test_each_bad_field_is_one_input_error_naming_file_and_key(call, field, says):
    err = _err(call, MetadataReader("m.pt", META))
    assert (err.source, err.field) == ("m.pt", field) and says in err.reason, str(err)


def test_the_map_itself_is_checked():
    assert "must be a string map" in _err(MetadataReader, "m.onnx", ["a"]).reason
    assert "values must be strings" in _err(MetadataReader, "m.onnx", {"a": 1}).reason
    assert f"more than {MAX_VALUE_CHARS}" in _err(MetadataReader, "m.onnx", {"a": "x" * (MAX_VALUE_CHARS + 1)}).reason
    assert MetadataReader("m.onnx", None).meta == {}


def test_tensor_check_needs_no_allocation_of_the_claimed_model():
    small = nn.Linear(3, 2).state_dict()
    check_module_tensors("w.pt", lambda: nn.Linear(3, 2), small)
    # a config claiming 2**20 x 2**20 (4 TB) is compared on the meta device
    err = _err(check_module_tensors, "w.pt", lambda: nn.Linear(2**20, 2**20), small)
    assert err.field == "tensors: weight" and "the config implies (1048576, 1048576)" in err.reason
    assert "unexpected extra" in _err(check_module_tensors, "w.pt", lambda: nn.Linear(3, 2), {**small, "extra": small["bias"]}).reason
    assert "contains NaN" in _err(check_module_tensors, "w.pt", lambda: nn.Linear(3, 2),
                                  {**small, "bias": torch.tensor([float("nan"), 0.0])}).reason
    assert "expected floating point" in _err(check_module_tensors, "w.pt", lambda: nn.Linear(3, 2),
                                             {**small, "bias": torch.tensor([1, 2])}).reason
