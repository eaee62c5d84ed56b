"""Reading our safetensors files (tensors + JSON metadata; nothing is unpickled).

Weights (TransPose ``model.pt``, the VAE's ``vae.pt``) and resumable training states share
one reader: the path goes through :func:`~poseaug_stream.utils.input_files.check_input_file`,
safetensors' own errors become one :class:`InputError`, and the metadata comes back as a
:class:`~poseaug_stream.utils.model_metadata.MetadataReader` whose ``format`` tag is checked.
"""

from __future__ import annotations

from pathlib import Path

from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import check_input_file
from poseaug_stream.utils.model_metadata import MetadataReader


def read_safetensors(path: str | Path, format_name: str, what: str, missing: str | None = None
                     ) -> tuple[MetadataReader, dict]:
    """``(metadata, tensors)`` of a safetensors file whose metadata ``format`` is ``format_name``;
    a missing (``missing``: the message), malformed or foreign file raises InputError naming it."""
    from safetensors import safe_open

    path = Path(path)
    if missing is not None and not path.exists():
        raise InputError(path, None, missing)
    path = check_input_file(path)
    try:
        with safe_open(str(path), framework="pt") as fh:
            raw = fh.metadata()
            tensors = {k: fh.get_tensor(k) for k in fh.keys()}
    except Exception as exc:  # safetensors' own error types for malformed files
        raise InputError(path, None, f"not a safetensors {what} ({str(exc).splitlines()[0][:200]})") from None
    meta = MetadataReader(path, raw, "safetensors metadata")
    meta.require("format", format_name)
    return meta, tensors


def read_state_file(path: str | Path, format_name: str, what: str = "training state") -> tuple[MetadataReader, dict]:
    """``(metadata, tensors)`` of a resumable training state (see :func:`read_safetensors`)."""
    return read_safetensors(path, format_name, what, missing=f"no {what} to resume from")


def optimizer_state(path: str | Path, tensors: dict) -> dict[int, dict]:
    """The ``optim.<param index>.<key>`` tensors of a training state as an optimizer ``state`` dict."""
    state: dict[int, dict] = {}
    for k, v in tensors.items():
        if k.startswith("optim."):
            parts = k.split(".", 2)
            if len(parts) != 3 or not parts[1].isdigit() or len(parts[1]) > 9:
                raise InputError(path, f"tensors: {k}", "is not named optim.<param index>.<key>")
            state.setdefault(int(parts[1]), {})[parts[2]] = v
    return state
