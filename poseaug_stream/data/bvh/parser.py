"""BVH parsing and forward kinematics for any hierarchy, in the file's own units and axes.

A BVH file is a joint tree (``ROOT``/``JOINT`` with ``OFFSET``, ``CHANNELS`` and ``End Site``
leaves) followed by ``MOTION``: a frame count, a frame time and one row of channel values per
frame. Rotation channels are degrees, applied in the listed order as intrinsic rotations (BVH
``Zrotation Xrotation Yrotation`` = ``R = Rz @ Rx @ Ry``); position channels of a joint replace
its ``OFFSET`` (the convention of MotionBuilder and of files that animate every joint's
translation, such as Bandai Namco's). The rest pose is all channels zero. Errors name the line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poseaug_stream.body.rotations import euler_to_matrix
from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import read_input_text

_POS = {"xposition": 0, "yposition": 1, "zposition": 2}
_ROT = {"xrotation": "X", "yrotation": "Y", "zrotation": "Z"}
_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")
# Limits that no motion capture reaches and that keep the maths finite: a value beyond them
# is a damaged or hostile file (1e308 degrees or file units overflowed to NaN downstream).
MAX_ANGLE_DEG = 1e6  # 2,777 turns: unwrapped angles of a spinning joint stay far below
MAX_LENGTH = 1e7  # file units: 10 km in millimetres
MIN_FRAME_TIME_S = 1e-4  # 10 kHz; optical mocap records at up to ~2 kHz
MAX_FRAME_TIME_S = 10.0
MAX_DEPTH = 256  # nesting levels; a full-body rig with fingers and a face is ~15 deep
MAX_JOINTS = 4096  # joints and End Sites


@dataclass(frozen=True)
class BvhJoint:
    """One node of the hierarchy: a joint with channels, or an End Site (no channels).

    ``pos_channels[k]`` is the column of axis k's position channel or -1; ``rot_channels`` are
    the columns of the rotation channels in ``rot_order`` (e.g. "ZXY"), or empty.
    """

    name: str
    parent: int
    offset: tuple[float, float, float]
    channel_names: tuple[str, ...]
    pos_channels: tuple[int, int, int]
    rot_channels: tuple[int, ...]
    rot_order: str
    is_end_site: bool = False


@dataclass(frozen=True)
class BvhClip:
    """A parsed BVH file.

    Attributes:
        joints: nodes in file order (parents before children); End Sites included.
        channels: (T, C) float64 channel values in file order (degrees, file units).
        frame_time_s: seconds per frame.
        source: path or label, for messages.
    """

    joints: tuple[BvhJoint, ...]
    channels: np.ndarray
    frame_time_s: float
    source: str = ""

    @property
    def num_frames(self) -> int:
        return int(self.channels.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time_s

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def parents(self) -> np.ndarray:
        return np.array([j.parent for j in self.joints], dtype=np.int64)

    @property
    def offsets(self) -> np.ndarray:
        """(J, 3) rest offsets from the parent (file units); row 0 is the root's OFFSET."""
        return np.array([j.offset for j in self.joints], dtype=np.float64)

    def index(self, name: str) -> int:
        """Index of joint ``name`` (exact match); raises ``KeyError`` naming the joint."""
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)

    def children(self, i: int) -> list[int]:
        return [k for k, j in enumerate(self.joints) if j.parent == i]

    def local_transforms(self, frames: slice | np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(T, J, 3, 3) local rotations and (T, J, 3) local translations (file units)."""
        ch = self.channels if frames is None else self.channels[frames]
        t = ch.shape[0]
        nj = len(self.joints)
        rot = np.broadcast_to(np.eye(3), (t, nj, 3, 3)).copy()
        trans = np.broadcast_to(self.offsets, (t, nj, 3)).copy()
        for i, j in enumerate(self.joints):
            if j.rot_channels:
                angles = np.deg2rad(ch[:, list(j.rot_channels)])
                order = j.rot_order
                if len(order) < 3:  # fewer rotation channels: the missing axes come last, at zero
                    order += "".join(a for a in "XYZ" if a not in order)
                    angles = np.pad(angles, ((0, 0), (0, 3 - angles.shape[1])))
                rot[:, i] = euler_to_matrix(angles, order)
            for axis, col in enumerate(j.pos_channels):
                if col >= 0:
                    trans[:, i, axis] = ch[:, col]
        return rot, trans

    def global_transforms(self, frames: slice | np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(T, J, 3, 3) global rotations and (T, J, 3) global positions (file units and axes)."""
        rot, trans = self.local_transforms(frames)
        return chain_transforms(rot, trans, self.parents)

    def rest_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """(J, 3, 3) global rotations (identity) and (J, 3) positions of the rest pose (zero channels)."""
        nj = len(self.joints)
        rot = np.broadcast_to(np.eye(3), (1, nj, 3, 3)).copy()
        g, p = chain_transforms(rot, self.offsets[None].copy(), self.parents)
        return g[0], p[0]


def chain_transforms(rot: np.ndarray, trans: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """FK of any tree: local (T, J, 3, 3) rotations and (T, J, 3) translations, ``parents`` (J,)
    with parents before children -> (T, J, 3, 3) global rotations and (T, J, 3) positions."""
    glob = np.empty_like(rot)
    pos = np.empty_like(trans)
    for i, p in enumerate(parents):
        if p < 0:
            glob[:, i] = rot[:, i]
            pos[:, i] = trans[:, i]
        else:
            glob[:, i] = glob[:, p] @ rot[:, i]
            pos[:, i] = pos[:, p] + np.einsum("tab,tb->ta", glob[:, p], trans[:, i])
    return glob, pos


class _Lines:
    """Tokenised hierarchy lines with their 1-based line numbers, for error messages."""

    def __init__(self, source: str, lines: list[str]):
        self.source = source
        self.lines = lines
        self.i = 0

    def error(self, reason: str, line: int | None = None) -> InputError:
        n = self.i if line is None else line
        return InputError(self.source, f"line {n}", reason)

    def next(self, what: str) -> list[str]:
        while self.i < len(self.lines):
            self.i += 1
            tok = self.lines[self.i - 1].split()
            if tok:
                return tok
        raise InputError(self.source, f"line {self.i}", f"unexpected end of file, expected {what}")


def _floats(lines: _Lines, tok: list[str], n: int, what: str) -> tuple[float, ...]:
    if len(tok) != n + 1:
        raise lines.error(f"{what} needs {n} numbers, got {len(tok) - 1}")
    try:
        vals = tuple(float(v) for v in tok[1:])
    except ValueError:
        raise lines.error(f"{what} has a non-number: {' '.join(tok[1:])!r}") from None
    if not all(np.isfinite(vals)):
        raise lines.error(f"{what} is not finite")
    if max(abs(v) for v in vals) > MAX_LENGTH:
        raise lines.error(f"{what} {' '.join(tok[1:])} is beyond +-{MAX_LENGTH:g} file units")
    return vals


def _open_joint(lines: _Lines, name: str, parent: int, joints: list[BvhJoint], ncols: list[int], end_site: bool) -> None:
    """Read a joint's ``{``, ``OFFSET`` and ``CHANNELS`` lines and append it to ``joints``."""
    tok = lines.next("{")
    if tok != ["{"]:
        raise lines.error(f"expected '{{' after joint {name!r}, got {' '.join(tok)!r}")
    tok = lines.next("OFFSET")
    if tok[0].upper() != "OFFSET":
        raise lines.error(f"expected OFFSET in joint {name!r}, got {tok[0]!r}")
    offset = _floats(lines, tok, 3, "OFFSET")
    pos, rot, order, names = [-1, -1, -1], [], "", ()
    if not end_site:
        tok = lines.next("CHANNELS")
        if tok[0].upper() != "CHANNELS":
            raise lines.error(f"expected CHANNELS in joint {name!r}, got {tok[0]!r}")
        try:
            n = int(tok[1])
        except (IndexError, ValueError):
            raise lines.error("CHANNELS needs a count") from None
        names = tuple(tok[2:])
        if len(names) != n:
            raise lines.error(f"CHANNELS says {n} but lists {len(names)}")
        for c in names:
            key = c.lower()
            if key in _POS and pos[_POS[key]] < 0:
                pos[_POS[key]] = ncols[0]
            elif key in _ROT and _ROT[key] not in order:
                rot.append(ncols[0])
                order += _ROT[key]
            else:
                raise lines.error(f"unknown or repeated channel {c!r} in joint {name!r}")
            ncols[0] += 1
    if len(joints) >= MAX_JOINTS:
        raise lines.error(f"more than {MAX_JOINTS} joints and End Sites; no body rig has that many")
    joints.append(BvhJoint(name, parent, offset, names, tuple(pos), tuple(rot), order, end_site))


def _parse_hierarchy(lines: _Lines, root: str) -> tuple[list[BvhJoint], int]:
    """The joint tree after ``ROOT name`` -> joints in file order and the channel count.

    A loop over an explicit stack of the open joints, not recursion: nesting depth is limited
    by :data:`MAX_DEPTH` with a message, never by Python's stack."""
    joints: list[BvhJoint] = []
    ncols = [0]
    _open_joint(lines, root, -1, joints, ncols, False)
    stack = [0]  # indices of the joints whose '}' is still to come
    while stack:
        me = stack[-1]
        joint = joints[me]
        tok = lines.next("'}'")
        key = tok[0].upper()
        if tok == ["}"]:
            stack.pop()
            continue
        if joint.is_end_site:
            raise lines.error(f"expected '}}' closing End Site of {joints[joint.parent].name!r}, got {tok[0]!r}")
        if key == "JOINT":
            if len(tok) < 2:
                raise lines.error("JOINT needs a name")
            name, end_site = " ".join(tok[1:]), False
        elif key == "END":
            name, end_site = f"{joint.name}_end", True
        else:
            raise lines.error(f"expected JOINT, End Site or '}}' in joint {joint.name!r}, got {tok[0]!r}")
        if len(stack) >= MAX_DEPTH:
            raise lines.error(f"joints nested more than {MAX_DEPTH} levels deep; no body rig is")
        _open_joint(lines, name, me, joints, ncols, end_site)
        stack.append(len(joints) - 1)
    return joints, ncols[0]


def parse_bvh_text(text: str, source: str = "<bvh>") -> BvhClip:
    """Parse BVH text into a :class:`BvhClip`; malformed input raises ``InputError`` with the line."""
    lines = text.splitlines()
    reader = _Lines(source, lines)
    tok = reader.next("HIERARCHY")
    if tok[0].upper() != "HIERARCHY":
        raise reader.error(f"expected HIERARCHY, got {tok[0]!r}")
    tok = reader.next("ROOT")
    if tok[0].upper() != "ROOT" or len(tok) < 2:
        raise reader.error(f"expected 'ROOT name', got {' '.join(tok)!r}")
    joints, ncols = _parse_hierarchy(reader, " ".join(tok[1:]))
    tok = reader.next("MOTION")
    if tok[0].upper() == "ROOT":
        raise reader.error("more than one ROOT is not supported")
    if tok[0].upper() != "MOTION":
        raise reader.error(f"expected MOTION, got {tok[0]!r}")
    tok = reader.next("Frames:")
    if tok[0].lower() != "frames:" or len(tok) != 2 or not tok[1].isdigit():
        raise reader.error(f"expected 'Frames: N', got {' '.join(tok)!r}")
    nframes = int(tok[1])
    tok = reader.next("Frame Time:")
    if [t.lower() for t in tok[:2]] != ["frame", "time:"] or len(tok) != 3 or not _NUMBER.match(tok[2]):
        raise reader.error(f"expected 'Frame Time: seconds', got {' '.join(tok)!r}")
    frame_time = float(tok[2])
    if not (MIN_FRAME_TIME_S <= frame_time < MAX_FRAME_TIME_S):
        raise reader.error(f"frame time must be within [{MIN_FRAME_TIME_S:g}, {MAX_FRAME_TIME_S:g}) s, got {frame_time:g}")
    labels = [f"{j.name} {c}" for j in joints for c in j.channel_names]  # columns are in joint order
    channels = _parse_frames(reader, nframes, ncols, _rotation_columns(joints, ncols), labels)
    return BvhClip(tuple(joints), channels, frame_time, source)


def _rotation_columns(joints: list[BvhJoint], ncols: int) -> np.ndarray:
    """(C,) bool: which channels are rotations (degrees) rather than positions (file units)."""
    out = np.zeros(ncols, dtype=bool)
    for j in joints:
        out[list(j.rot_channels)] = True
    return out


def _limits(rot_cols: np.ndarray) -> np.ndarray:
    return np.where(rot_cols, MAX_ANGLE_DEG, MAX_LENGTH)


def _parse_frames(reader: _Lines, nframes: int, ncols: int, rot_cols: np.ndarray, labels: list[str]) -> np.ndarray:
    first = reader.i  # index of the first frame line
    body = [ln for ln in reader.lines[first:]]
    limit = _limits(rot_cols)
    # Fast path: one split of the whole block. Only when a count or a value is off do we walk
    # the lines to name the one that is wrong.
    flat = " ".join(body).split()
    if len(flat) == nframes * ncols:
        try:
            values = np.array(flat, dtype=np.float64).reshape(nframes, ncols)
        except ValueError:
            values = None
        if values is not None and np.isfinite(values).all() and (np.abs(values) <= limit).all():
            return values if nframes else np.zeros((0, ncols))
    row = 0
    for k, ln in enumerate(body):
        tok = ln.split()
        if not tok:
            continue
        n = first + k + 1
        if row >= nframes:
            raise reader.error(f"more frame lines than 'Frames: {nframes}'", n)
        if len(tok) != ncols:
            raise reader.error(f"frame {row} has {len(tok)} values, expected {ncols} (one per channel)", n)
        for t in tok:
            if not _NUMBER.match(t):
                raise reader.error(f"frame {row} has a non-number {t!r}", n)
        vals = np.array(tok, dtype=np.float64)
        bad = np.flatnonzero(~(np.abs(vals) <= limit))  # also catches 1e999 (inf)
        if bad.size:
            c = int(bad[0])
            unit = f"+-{MAX_ANGLE_DEG:g} degrees" if rot_cols[c] else f"+-{MAX_LENGTH:g} file units"
            raise reader.error(f"frame {row} channel {c} ({labels[c]}) is {tok[c]}, beyond {unit}", n)
        row += 1
    raise reader.error(f"file ends after {row} frames, 'Frames:' says {nframes}", len(reader.lines))


def read_bvh(path: str | Path) -> BvhClip:
    """Read and parse a BVH file (see :func:`parse_bvh_text`)."""
    path = Path(path)
    text = read_input_text(path, errors="replace")
    clip = parse_bvh_text(text, str(path))
    if clip.num_frames == 0:
        raise InputError(path, "MOTION", "no frames")
    return clip
