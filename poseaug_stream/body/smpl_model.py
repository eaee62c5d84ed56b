"""The SMPL body model as an immutable dataclass, loaded from the official ``.pkl`` or an ``.npz``.

Real SMPL v1.x ``.pkl`` files (Python 2 pickles) hold ``v_template`` (6890, 3), ``shapedirs``
(6890, 3, 10 or 300) as a ``chumpy.ch.Ch``, ``posedirs`` (6890, 3, 207), ``J_regressor`` (24,
6890) as a ``scipy.sparse`` CSC matrix, ``weights`` (6890, 24), ``f`` (13776, 3), ``kintree_table``
(2, 24) whose first row holds the parents (the root's as 4294967295) and more (``J``, priors,
``bs_style`` "lbs", ``bs_type`` "lrotmin"). They are read through
:func:`poseaug_stream.utils.safe_pickle.safe_load_pickle`, never with plain ``pickle``; ``.npz``
files are read with ``allow_pickle=False``. Only the 24-joint SMPL layout is accepted.

The model functions are pure numpy, batched over frames: :func:`smpl_joints` (rest joints for a
shape) and :func:`smpl_vertices` (linear blend skinning with shape and pose blend shapes, the
pose feature being ``(R_j - I)`` flattened row-major for joints 1..23, SMPL's "lrotmin"). The
root rotates about its rest joint and sits at ``trans + J0``, as in ``body/kinematics.py``.
Betas longer than the model's shape space are cut (TransPose keeps ``betas[:10]``), shorter
ones are zero-padded.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from poseaug_stream.body.skeleton import GENDERS, NUM_JOINTS, PARENTS, Skeleton, load_skeleton
from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import check_input_file
from poseaug_stream.utils.npz import npz_field, open_npz
from poseaug_stream.utils.safe_pickle import ChumpyArray, safe_load_pickle

NUM_POSE_FEATURES = 9 * (NUM_JOINTS - 1)  # 207
# LBS memory is frames * vertices * 12 floats; 64 frames of the full mesh is ~42 MB.
_FRAME_CHUNK = 64


@dataclass(frozen=True)
class SMPLModel:
    """An immutable SMPL model (all arrays read-only, float64 unless noted).

    Attributes:
        v_template: (V, 3) mean-shape rest vertices, metres, Y up.
        shapedirs: (V, 3, B) shape blend shapes.
        posedirs: (V, 3, 207) pose blend shapes.
        J_regressor: (24, V) joint regressor, dense array or ``scipy.sparse`` matrix.
        weights: (V, 24) skinning weights.
        faces: (F, 3) int64 triangle vertex indices.
        parents: (24,) kinematic tree, -1 for the root (equals the SMPL-24 tree).
        gender: "neutral", "male" or "female" (from the file name unless given).
    """

    v_template: np.ndarray
    shapedirs: np.ndarray
    posedirs: np.ndarray
    J_regressor: Any
    weights: np.ndarray
    faces: np.ndarray
    parents: tuple[int, ...] = PARENTS
    gender: str = "neutral"

    def __post_init__(self) -> None:
        v = self.v_template.shape[0]
        checks = {
            "v_template": (self.v_template.shape, (v, 3)),
            "shapedirs": (self.shapedirs.shape[:2], (v, 3)),
            "posedirs": (self.posedirs.shape, (v, 3, NUM_POSE_FEATURES)),
            "J_regressor": (tuple(self.J_regressor.shape), (NUM_JOINTS, v)),
            "weights": (self.weights.shape, (v, NUM_JOINTS)),
        }
        for name, (got, want) in checks.items():
            if tuple(got) != want:
                raise ValueError(f"SMPLModel.{name} must be {want}, got {got}")
        if self.shapedirs.ndim != 3:
            raise ValueError(f"SMPLModel.shapedirs must be (V, 3, B), got {self.shapedirs.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise ValueError(f"SMPLModel.faces must be (F, 3), got {self.faces.shape}")
        if tuple(self.parents) != PARENTS:
            raise ValueError("SMPLModel.parents differ from the SMPL-24 kinematic tree")
        if self.gender not in GENDERS:
            raise ValueError(f"SMPLModel.gender must be one of {GENDERS}, got {self.gender!r}")
        for a in (self.v_template, self.shapedirs, self.posedirs, self.weights, self.faces):
            a.setflags(write=False)
        if isinstance(self.J_regressor, np.ndarray):
            self.J_regressor.setflags(write=False)

    @property
    def num_vertices(self) -> int:
        return int(self.v_template.shape[0])

    @property
    def num_betas(self) -> int:
        return int(self.shapedirs.shape[2])

    def skeleton(self, betas: np.ndarray | None = None) -> Skeleton:
        """The SMPL-24 skeleton of this body shape (masses of the gender's mean body)."""
        return load_skeleton(self.gender).with_rest_joints(smpl_joints(self, betas))


def _betas(model: SMPLModel, betas: np.ndarray | None) -> np.ndarray:
    b = np.zeros(model.num_betas)
    if betas is not None:
        betas = np.asarray(betas, dtype=np.float64).reshape(-1)
        n = min(len(betas), model.num_betas)
        b[:n] = betas[:n]
    return b


def _regress(model: SMPLModel, verts: np.ndarray) -> np.ndarray:
    """(V, 3) -> (24, 3) through the (possibly sparse) joint regressor."""
    return np.asarray(model.J_regressor @ verts)


def smpl_shaped_vertices(model: SMPLModel, betas: np.ndarray | None = None) -> np.ndarray:
    """(V, 3) rest vertices of shape ``betas`` (B,): ``v_template + shapedirs @ betas``."""
    return model.v_template + model.shapedirs @ _betas(model, betas)


def smpl_joints(model: SMPLModel, betas: np.ndarray | None = None) -> np.ndarray:
    """(24, 3) rest joint positions in metres of shape ``betas`` (``J_regressor @ shaped vertices``)."""
    return _regress(model, smpl_shaped_vertices(model, betas))


def _joint_transforms(local_rot: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """(N, 24, 3, 3) local rotations, (24, 3) rest joints -> (N, 24, 3, 4) skinning transforms
    ``[G_j | p_j - G_j J_j]`` that carry rest-pose points to the posed body (without trans)."""
    n = local_rot.shape[0]
    g = np.empty((n, NUM_JOINTS, 3, 3))
    p = np.empty((n, NUM_JOINTS, 3))
    g[:, 0], p[:, 0] = local_rot[:, 0], joints[0]
    for j in range(1, NUM_JOINTS):
        par = PARENTS[j]
        g[:, j] = g[:, par] @ local_rot[:, j]
        p[:, j] = p[:, par] + g[:, par] @ (joints[j] - joints[par])
    t = p - np.einsum("njab,jb->nja", g, joints)
    return np.concatenate([g, t[..., None]], axis=-1)


def smpl_vertices(
    model: SMPLModel, local_rot: np.ndarray, trans: np.ndarray, betas: np.ndarray | None = None
) -> np.ndarray:
    """Skinned vertices (T, V, 3) in metres for local rotations (T, 24, 3, 3) and translations (T, 3).

    ``v = sum_j w_vj (G_j (v_posed - J_j) + p_j) + trans`` with ``v_posed`` = shaped vertices plus
    pose blend shapes ``posedirs @ (R_1..23 - I).ravel()``. Processed in chunks of frames.
    """
    local_rot = np.asarray(local_rot, dtype=np.float64)
    trans = np.asarray(trans, dtype=np.float64)
    if local_rot.ndim != 4 or local_rot.shape[1:] != (NUM_JOINTS, 3, 3):
        raise ValueError(f"local_rot must be (T, 24, 3, 3), got {local_rot.shape}")
    if trans.shape != (local_rot.shape[0], 3):
        raise ValueError(f"trans must be ({local_rot.shape[0]}, 3), got {trans.shape}")
    v_shaped = smpl_shaped_vertices(model, betas)
    joints = _regress(model, v_shaped)
    eye = np.eye(3)
    posedirs_flat = model.posedirs.reshape(-1, NUM_POSE_FEATURES)
    out = np.empty((local_rot.shape[0], model.num_vertices, 3))
    for a in range(0, local_rot.shape[0], _FRAME_CHUNK):
        rot = local_rot[a:a + _FRAME_CHUNK]
        feat = (rot[:, 1:] - eye).reshape(len(rot), NUM_POSE_FEATURES)
        # matmuls, not einsum, so that BLAS does the two large products
        v_posed = v_shaped + (feat @ posedirs_flat.T).reshape(len(rot), -1, 3)
        per_vertex = (model.weights @ _joint_transforms(rot, joints).reshape(len(rot), NUM_JOINTS, 12))
        per_vertex = per_vertex.reshape(len(rot), -1, 3, 4)
        out[a:a + _FRAME_CHUNK] = ((per_vertex[..., :3] @ v_posed[..., None])[..., 0]
                                   + per_vertex[..., 3] + trans[a:a + _FRAME_CHUNK, None])
    return out


# ---------------------------------------------------------------------------------------------
# Loading


def _gender_from_name(path: Path) -> str:
    stem = path.stem.lower()
    if "female" in stem or "_f_" in f"_{stem}_":
        return "female"
    if "male" in stem or "_m_" in f"_{stem}_":
        return "male"
    return "neutral"


def _dense(path: Path, key: str, value: Any, ndim: int) -> np.ndarray:
    try:
        arr = np.asarray(value.value if isinstance(value, ChumpyArray) else value)
    except (ValueError, TypeError) as exc:  # chumpy expressions and cycles, ragged sequences
        raise InputError(path, key, str(exc).splitlines()[0][:300]) from None
    if sp.issparse(value):
        arr = value.toarray()
    if arr.ndim != ndim or not np.issubdtype(arr.dtype, np.number):
        raise InputError(path, key, f"must be a {ndim}-d numeric array, got {arr.dtype} {arr.shape}")
    if not np.isfinite(arr).all():
        raise InputError(path, key, "contains NaN or Inf")
    return arr


_REQUIRED = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "f", "kintree_table")


def _read_npz(path: Path) -> dict[str, Any]:
    """The required arrays of an ``.npz`` (others, e.g. pickled priors, are never read)."""
    with open_npz(path, expected="an SMPL model (.pkl, or .npz of its arrays)") as data:
        return {k: npz_field(data, path, k) for k in _REQUIRED if k in data.files}


def load_smpl(path: str | Path, gender: str | None = None) -> SMPLModel:
    """Load an SMPL model from ``.pkl`` (restricted unpickler) or ``.npz``.

    ``gender`` defaults to the one in the file name (``SMPL_FEMALE.pkl``,
    ``basicModel_m_lbs_10_207_0_v1.0.0.pkl``, ... ; otherwise neutral). Raises
    :class:`InputError` naming the key for missing or malformed fields.
    """
    path = check_input_file(path)
    if path.suffix.lower() == ".npz":
        raw = _read_npz(path)
    else:
        raw = safe_load_pickle(path, encoding="latin1")
        if not isinstance(raw, dict):
            raise InputError(path, None, f"expected a dict, got {type(raw).__name__}")
    for key in _REQUIRED:
        if key not in raw:
            raise InputError(path, key, "missing field")
    jreg = raw["J_regressor"]
    if isinstance(jreg, ChumpyArray):
        jreg = _dense(path, "J_regressor", jreg, 2)
    elif sp.issparse(jreg):
        jreg = sp.csr_matrix(jreg, dtype=np.float64)  # row-major suits the (24, V) @ (V, 3) product
        if not np.isfinite(jreg.data).all():
            raise InputError(path, "J_regressor", "contains NaN or Inf")
    else:
        jreg = _dense(path, "J_regressor", jreg, 2)
    kintree = _dense(path, "kintree_table", raw["kintree_table"], 2)
    if kintree.shape != (2, NUM_JOINTS):
        raise InputError(path, "kintree_table", f"must be (2, 24) for SMPL, got {kintree.shape} (SMPL-H/X models are not supported)")
    parents = [int(p) for p in kintree[0].astype(np.int64)]
    parents[0] = -1  # stored as 2**32 - 1 (uint32 -1)
    faces = _dense(path, "f", raw["f"], 2)
    if not np.issubdtype(faces.dtype, np.integer):
        raise InputError(path, "f", f"must be integer vertex indices, got {faces.dtype}")
    try:
        return SMPLModel(
            v_template=_dense(path, "v_template", raw["v_template"], 2).astype(np.float64),
            shapedirs=_dense(path, "shapedirs", raw["shapedirs"], 3).astype(np.float64),
            posedirs=_dense(path, "posedirs", raw["posedirs"], 3).astype(np.float64),
            J_regressor=jreg.astype(np.float64) if isinstance(jreg, np.ndarray) else jreg,
            weights=_dense(path, "weights", raw["weights"], 2).astype(np.float64),
            faces=faces.astype(np.int64), parents=tuple(parents),
            gender=gender or _gender_from_name(path),
        )
    except ValueError as exc:
        raise InputError(path, None, str(exc)) from exc


__all__ = ["SMPLModel", "load_smpl", "smpl_joints", "smpl_shaped_vertices", "smpl_vertices"]
