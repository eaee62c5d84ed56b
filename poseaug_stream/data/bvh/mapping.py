"""Joint mappings from a BVH hierarchy to the SMPL-24 body: files, built-ins and name heuristics.

A mapping says, per SMPL joint, which source joint drives it: a name (or a list of alternative
names, the first present wins), or a point part-way along a source bone
(``{"joint": "Hips", "toward": "Spine", "fraction": 0.4}``). SMPL joints left out are either
placed along the source chain by arc length (spine1/spine2 when the source spine has another
joint count; see :func:`resolve_mapping`) or, for leaves, keep their parent's orientation.
Optional keys: ``base_pose`` (local Euler angles in degrees of a neutral pose, for rigs whose
zero-channel rest is not a human pose), ``base_pose_order`` (Euler order of those angles, default
each joint's channel order), ``up_axis`` ("+Y", "+Z", ...; default detected) and ``floor``
("auto": put the feet on y = 0; "source": the file's y = 0 is the floor). Mapping files
are TOML or JSON with the same keys (``mappings/example_mapping.toml`` is a commented one); the
built-in ones live in ``mappings/*.json``.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from poseaug_stream.body.rotations import euler_to_matrix
from poseaug_stream.body.skeleton import JOINT_NAMES, PARENTS
from poseaug_stream.data.bvh.parser import BvhClip
from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import read_input_text

SMPL_INDEX = {n: i for i, n in enumerate(JOINT_NAMES)}
# Heuristic role -> SMPL joint(s): (left, right) for sided roles, a single index for the centre.
_ROLE_JOINTS: dict[str, tuple[int, ...]] = {
    "hip": (1, 2), "knee": (4, 5), "ankle": (7, 8), "foot": (10, 11), "collar": (13, 14),
    "shoulder": (16, 17), "elbow": (18, 19), "wrist": (20, 21), "hand": (22, 23), "neck": (12,), "head": (15,),
}
# The child that continues each SMPL chain (for placing unmapped joints between mapped ones).
CHAIN_CHILD: dict[int, int] = {0: 3, 3: 6, 6: 9, 9: 12, 12: 15, 1: 4, 4: 7, 7: 10, 2: 5, 5: 8, 8: 11,
                               13: 16, 16: 18, 18: 20, 20: 22, 14: 17, 17: 19, 19: 21, 21: 23}
_AXES = {"+X": (0, 1.0), "-X": (0, -1.0), "+Y": (1, 1.0), "-Y": (1, -1.0), "+Z": (2, 1.0), "-Z": (2, -1.0)}


@dataclass(frozen=True)
class JointSpec:
    """Where one SMPL joint is in the source: at ``joint`` or ``fraction`` of the way to ``toward``."""

    joint: tuple[str, ...]
    toward: tuple[str, ...] = ()
    fraction: float = 0.0


@dataclass(frozen=True)
class MappingSpec:
    """A mapping as written in a file (names, not indices); see the module docstring."""

    name: str
    joints: dict[str, JointSpec]
    base_pose_deg: dict[str, tuple[float, float, float]] | None = None
    base_pose_order: str | None = None
    up_axis: str | None = None
    floor: str = "auto"
    description: str = ""
    source: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The JSON/TOML form (what :func:`load_mapping` reads back)."""
        joints: dict[str, Any] = {}
        for k, s in self.joints.items():
            names = list(s.joint) if len(s.joint) > 1 else s.joint[0]
            joints[k] = names if not s.toward else {"joint": names, "toward": list(s.toward), "fraction": s.fraction}
        out: dict[str, Any] = {"name": self.name, "joints": joints}
        if self.base_pose_deg:
            out["base_pose"] = {k: list(v) for k, v in self.base_pose_deg.items()}
        if self.base_pose_order:
            out["base_pose_order"] = self.base_pose_order
        if self.up_axis:
            out["up_axis"] = self.up_axis
        if self.floor != "auto":
            out["floor"] = self.floor
        return out


@dataclass(frozen=True)
class ResolvedMapping:
    """A mapping bound to one hierarchy (indices into ``clip.joints``), per SMPL joint (24,).

    ``point_a``/``point_b``/``fraction``: the SMPL joint sits at ``(1-f) p[a] + f p[b]`` (``b`` = -1:
    at ``a``; ``a`` = -1: unmapped). ``segment``: the source joint whose orientation drives the
    SMPL joint. ``placed``: put there by arc length, not named in the mapping. ``base_pose``:
    (J, 3, 3) local rotations of the neutral pose, or None for the zero-channel rest.
    """

    name: str
    point_a: np.ndarray
    point_b: np.ndarray
    fraction: np.ndarray
    segment: np.ndarray
    placed: np.ndarray
    base_pose: np.ndarray | None
    up_axis: str | None
    floor: str = "auto"
    labels: tuple[str, ...] = field(default=("",) * 24)

    @property
    def mapped(self) -> np.ndarray:
        return self.point_a >= 0


def _names(value: Any, where: str, source: str) -> tuple[str, ...]:
    if isinstance(value, str) and value:
        return (value,)
    if isinstance(value, list) and value and all(isinstance(v, str) and v for v in value):
        return tuple(value)
    raise InputError(source, where, "must be a joint name or a list of alternative names")


def mapping_from_dict(data: Any, source: str = "<mapping>") -> MappingSpec:
    """Validate the JSON/TOML form of a mapping; errors name the key."""
    if not isinstance(data, dict):
        raise InputError(source, None, "a mapping must be a table/object")
    unknown = set(data) - {"name", "description", "joints", "base_pose", "base_pose_order", "up_axis", "floor"}
    if unknown:
        raise InputError(source, ", ".join(sorted(unknown)), "unknown key")
    raw = data.get("joints")
    if not isinstance(raw, dict) or not raw:
        raise InputError(source, "joints", "missing or empty (a table SMPL joint name -> source joint)")
    joints: dict[str, JointSpec] = {}
    for k, v in raw.items():
        if k not in SMPL_INDEX:
            raise InputError(source, f"joints.{k}", f"not an SMPL joint (known: {', '.join(JOINT_NAMES)})")
        if isinstance(v, dict):
            if set(v) - {"joint", "toward", "fraction"} or "joint" not in v:
                raise InputError(source, f"joints.{k}", "a point needs 'joint' and optionally 'toward' and 'fraction'")
            frac = v.get("fraction", 0.5 if "toward" in v else 0.0)
            if not isinstance(frac, (int, float)) or not 0.0 <= frac <= 1.0:
                raise InputError(source, f"joints.{k}.fraction", f"must be a number within [0, 1], got {frac!r}")
            toward = _names(v["toward"], f"joints.{k}.toward", source) if "toward" in v else ()
            joints[k] = JointSpec(_names(v["joint"], f"joints.{k}.joint", source), toward, float(frac))
        else:
            joints[k] = JointSpec(_names(v, f"joints.{k}", source))
    if "pelvis" not in joints:
        raise InputError(source, "joints.pelvis", "the pelvis must be mapped")
    base = data.get("base_pose")
    base_pose = None
    if base is not None:
        if not isinstance(base, dict):
            raise InputError(source, "base_pose", "must be a table joint name -> [a, b, c] degrees")
        base_pose = {}
        for k, v in base.items():
            if not (isinstance(v, list) and len(v) == 3 and all(isinstance(x, (int, float)) for x in v)):
                raise InputError(source, f"base_pose.{k}", "must be three angles in degrees")
            base_pose[k] = tuple(float(x) for x in v)
    order = data.get("base_pose_order")
    if order is not None and (not isinstance(order, str) or sorted(order) != ["X", "Y", "Z"]):
        raise InputError(source, "base_pose_order", f"must be an intrinsic order such as 'ZXY', got {order!r}")
    up = data.get("up_axis")
    if up is not None and up not in _AXES:
        raise InputError(source, "up_axis", f"must be one of {', '.join(_AXES)}, got {up!r}")
    floor = data.get("floor", "auto")
    if floor not in ("auto", "source"):
        raise InputError(source, "floor", f"must be 'auto' or 'source', got {floor!r}")
    return MappingSpec(str(data.get("name", Path(source).stem)), joints, base_pose, order, up, floor,
                       str(data.get("description", "")), source)


def load_mapping(path: str | Path) -> MappingSpec:
    """Read a mapping file (``.toml`` or ``.json``)."""
    path = Path(path)
    text = read_input_text(path, what="mapping file")
    try:
        if path.suffix.lower() == ".toml":
            try:
                import tomllib
            except ModuleNotFoundError:  # Python 3.10
                import tomli as tomllib
            data = tomllib.loads(text)
        else:
            data = json.loads(text)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError and TOMLDecodeError are ValueErrors
        reason = "nested too deeply" if isinstance(exc, RecursionError) else exc
        raise InputError(path, None, f"not valid {path.suffix.lstrip('.').upper() or 'JSON'} ({reason})") from None
    return mapping_from_dict(data, str(path))


BUILTIN_MAPPINGS = ("smpl", "bandai_namco", "cmu_cgspeed")


@lru_cache(maxsize=None)
def builtin_mapping(name: str) -> MappingSpec:
    """One of :data:`BUILTIN_MAPPINGS`."""
    if name not in BUILTIN_MAPPINGS:
        raise InputError(name, None, f"no built-in mapping (known: {', '.join(BUILTIN_MAPPINGS)})")
    text = resources.files("poseaug_stream.data.bvh").joinpath(f"mappings/{name}.json").read_text()
    return mapping_from_dict(json.loads(text), f"builtin:{name}")


# ---------------------------------------------------------------------------------------------
# Name heuristics


@lru_cache(maxsize=None)
def _heuristics() -> dict[str, Any]:
    return json.loads(resources.files("poseaug_stream.data.bvh").joinpath("mappings/name_heuristics.json").read_text())


def split_name(name: str) -> tuple[str | None, str]:
    """A joint name -> (side "left"/"right"/None, core keyword), e.g. 'mixamorig:LeftUpLeg' -> ('left', 'upleg')."""
    h = _heuristics()
    base = re.split(r"[:|]", name)[-1]
    base = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", base)  # camelCase boundaries
    tokens = [t for t in re.split(r"[\s_.\-]+", base.lower()) if t]
    while len(tokens) > 1 and tokens[0] in h["strip_prefixes"]:
        tokens = tokens[1:]
    side = None
    for s, words in h["side_tokens"].items():
        for pos in (0, -1):
            if len(tokens) > 1 and tokens[pos] in words:
                side = s
                tokens = tokens[1:] if pos == 0 else tokens[:-1]
                break
        if side:
            break
    core = "".join(tokens)
    if side is None and len(core) > 1 and core[0] in "lr":
        keywords = {k for _, kws in h["roles"] for k in kws}
        if core[1:] in keywords:  # 'lhand', 'RFingers' written without a separator
            side, core = ("left" if core[0] == "l" else "right"), core[1:]
    return side, core


def ancestors(parents: np.ndarray, i: int) -> list[int]:
    """``i`` and its ancestors up to the root, in that order."""
    out = []
    while i >= 0:
        out.append(i)
        i = int(parents[i])
    return out


def _common_ancestor(parents: np.ndarray, a: int, b: int) -> int:
    up = set(ancestors(parents, a))
    return next(i for i in ancestors(parents, b) if i in up)


def heuristic_mapping(clip: BvhClip) -> MappingSpec:
    """Infer a mapping from joint names and the hierarchy (see ``mappings/name_heuristics.json``).

    Raises ``InputError`` listing what is missing when the hips, knees, ankles, shoulders,
    elbows, wrists or head cannot be found; write a mapping file for such rigs.
    """
    joints = [(i, j) for i, j in enumerate(clip.joints) if not j.is_end_site]
    split = {i: split_name(j.name) for i, j in joints}
    taken: set[int] = set()
    found: dict[int, int] = {}
    for role, keywords in _heuristics()["roles"]:
        targets = _ROLE_JOINTS[role]
        sides: tuple[str | None, ...] = ("left", "right") if len(targets) == 2 else (None,)
        for smpl, side in zip(targets, sides):
            for kw in keywords:
                cands = [i for i, (s, c) in split.items() if s == side and c == kw and i not in taken]
                if cands:
                    found[smpl] = cands[0]
                    taken.add(cands[0])
                    break
    parents = clip.parents
    for collar, shoulder, elbow in ((13, 16, 18), (14, 17, 19)):
        if shoulder not in found and collar in found and elbow in found:
            found[shoulder] = found.pop(collar)  # 'LeftShoulder -> LeftElbow' rigs have no collar
    need = [1, 2, 4, 5, 7, 8, 15, 16, 17, 18, 19, 20, 21]
    missing = [JOINT_NAMES[k] for k in need if k not in found]
    if missing:
        raise InputError(clip.source, "mapping", f"cannot infer {', '.join(missing)} from the joint names; "
                         "pass a mapping file (--mapping map.toml; example: poseaug_stream/data/bvh/mappings/example_mapping.toml)")
    found[0] = _common_ancestor(parents, found[1], found[2])
    arm = (found[13], found[14]) if 13 in found and 14 in found else (found[16], found[17])
    found[9] = _common_ancestor(parents, *arm)
    if found[0] not in ancestors(parents, found[9]) or found[0] == found[9]:
        raise InputError(clip.source, "mapping", "the arms do not hang from the spine above the legs; pass a mapping file")
    if 12 in found and found[9] not in ancestors(parents, found[12]):
        del found[12]
    if 12 in found:  # a neck joint at the top of the spine (zero offset) is the spine's end, not SMPL's neck
        kids = [c for c in clip.children(found[12]) if split.get(c, (None, ""))[1].startswith("neck")]
        if np.linalg.norm(clip.offsets[found[12]]) < 1e-6 and kids:
            found[12] = kids[0]
    path = ancestors(parents, found[9])
    between = [i for i in path[1:path.index(found[0])] if np.linalg.norm(clip.offsets[i]) > 1e-9][::-1]
    if len(between) == 2:  # the common case (Mixamo: Spine, Spine1 under Spine2): one to one
        found[3], found[6] = between
    spec = {JOINT_NAMES[k]: JointSpec((clip.joints[i].name,)) for k, i in sorted(found.items())}
    return MappingSpec("heuristic", spec, description="inferred from joint names", source="heuristic")


# ---------------------------------------------------------------------------------------------
# Binding a mapping to a hierarchy


def _find(clip: BvhClip, names: tuple[str, ...]) -> int:
    for n in names:
        for i, j in enumerate(clip.joints):
            if j.name == n and not j.is_end_site:
                return i
    return -1


def _bind(clip: BvhClip, spec: MappingSpec) -> tuple[dict[int, tuple[int, int, float]], list[str]]:
    points: dict[int, tuple[int, int, float]] = {}
    missing: list[str] = []
    for smpl_name, js in spec.joints.items():
        a = _find(clip, js.joint)
        b = _find(clip, js.toward) if js.toward else -1
        if a < 0 or (js.toward and b < 0):
            missing.append(f"{smpl_name} ({'/'.join(js.joint if a < 0 else js.toward)})")
            continue
        if b >= 0 and a not in ancestors(clip.parents, b):
            raise InputError(spec.source, f"joints.{smpl_name}", f"{clip.joints[b].name!r} is not below {clip.joints[a].name!r}")
        points[SMPL_INDEX[smpl_name]] = (a, b, js.fraction if b >= 0 else 0.0)
    return points, missing


def _path_length(clip: BvhClip, top: int, bottom: int) -> tuple[list[int], np.ndarray]:
    """Source joints from ``top`` down to ``bottom`` and the arc length at each (file units)."""
    path = ancestors(clip.parents, bottom)
    path = path[: path.index(top) + 1][::-1]
    seg = [0.0] + [float(np.linalg.norm(clip.offsets[i])) for i in path[1:]]
    return path, np.cumsum(seg)


def _place_chains(clip: BvhClip, points: dict[int, tuple[int, int, float]]) -> set[int]:
    """Place unmapped SMPL joints between mapped chain ends by SMPL arc length (in place)."""
    from poseaug_stream.body.skeleton import load_skeleton

    bone = np.linalg.norm(load_skeleton().offsets_m, axis=1)
    placed: set[int] = set()
    for top in sorted(points):
        for first in [c for c in range(24) if PARENTS[c] == top and c not in points]:
            chain = [top]
            j: int | None = first
            while j is not None and j not in points:
                chain.append(j)
                j = CHAIN_CHILD.get(j)
            if j is None:
                continue
            chain.append(j)
            a, b = points[top], points[j]
            if a[0] not in ancestors(clip.parents, b[0]):
                continue
            path, arc = _path_length(clip, a[0], b[0])
            if len(path) < 2:
                continue
            s0 = a[2] * (arc[path.index(a[1])] if a[1] in path else 0.0)
            s1 = arc[-1]
            smpl_arc = np.cumsum([0.0] + [bone[k] for k in chain[1:]])
            for k, frac in zip(chain[1:-1], smpl_arc[1:-1] / smpl_arc[-1]):
                s = s0 + frac * (s1 - s0)
                seg = int(np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(path) - 2))
                length = arc[seg + 1] - arc[seg]
                lam = 0.0 if length <= 0 else float(np.clip((s - arc[seg]) / length, 0.0, 1.0))
                points[k] = (path[seg], path[seg + 1], lam)
                placed.add(k)
    return placed


def _base_pose(clip: BvhClip, spec: MappingSpec) -> np.ndarray | None:
    if not spec.base_pose_deg:
        return None
    rot = np.broadcast_to(np.eye(3), (len(clip.joints), 3, 3)).copy()
    for name, deg in spec.base_pose_deg.items():
        i = _find(clip, (name,))
        if i < 0:
            raise InputError(spec.source, f"base_pose.{name}", "no such joint in the file")
        order = spec.base_pose_order or clip.joints[i].rot_order
        if len(order) != 3:
            raise InputError(spec.source, f"base_pose.{name}", "joint has no 3 rotation channels; set base_pose_order")
        rot[i] = euler_to_matrix(np.deg2rad(np.array(deg)), order)
    return rot


def resolve_mapping(clip: BvhClip, spec: MappingSpec | None = None) -> ResolvedMapping:
    """Bind ``spec`` to ``clip``; without one, the first built-in mapping whose joints all exist,
    else :func:`heuristic_mapping`. SMPL joints left out between two mapped joints of a chain
    (e.g. spine1/spine2 for a 2-joint source spine) are placed along the source path at the SMPL
    arc-length fractions; their orientation follows the source bone they land on.
    """
    if spec is None:
        for name in BUILTIN_MAPPINGS:
            try:
                _, missing = _bind(clip, builtin_mapping(name))
            except InputError:  # names present but in another arrangement: not this rig
                continue
            if not missing:
                spec = builtin_mapping(name)
                break
        else:
            spec = heuristic_mapping(clip)
    points, missing = _bind(clip, spec)
    if missing:
        raise InputError(clip.source, "mapping", f"mapping {spec.name!r} names joints not in the file: {', '.join(missing)}")
    used = [p[0] for k, p in points.items() if p[1] < 0]
    dup = sorted({clip.joints[i].name for i in used if used.count(i) > 1})
    if dup:
        raise InputError(spec.source, "joints", f"source joints mapped twice: {', '.join(dup)}")
    for k in points:
        anc = next((p for p in ancestors(np.array(PARENTS), k)[1:] if p in points), None)
        if anc is not None and points[anc][0] not in ancestors(clip.parents, points[k][0]):
            raise InputError(spec.source, f"joints.{JOINT_NAMES[k]}",
                             f"{clip.joints[points[k][0]].name!r} is not below {clip.joints[points[anc][0]].name!r} "
                             f"(mapped to {JOINT_NAMES[anc]})")
    placed = _place_chains(clip, points)
    a = np.full(24, -1)
    b = np.full(24, -1)
    f = np.zeros(24)
    for k, (pa, pb, lam) in points.items():
        a[k], b[k], f[k] = pa, pb, lam
    segment = a.copy()
    labels = tuple("" if a[k] < 0 else clip.joints[a[k]].name if b[k] < 0 else
                   f"{clip.joints[a[k]].name}+{f[k]:.2f}>{clip.joints[b[k]].name}" for k in range(24))
    return ResolvedMapping(spec.name, a, b, f, segment, np.array([k in placed for k in range(24)]),
                           _base_pose(clip, spec), spec.up_axis, spec.floor, labels)
