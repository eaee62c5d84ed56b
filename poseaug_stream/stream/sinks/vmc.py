"""VMC protocol sender: live poses to VSeeFace, VirtualMotionCapture, Warudo, Blender VMC add-ons.

VMC is OSC over UDP (python-osc, the ``vmc`` extra). Each frame is one OSC bundle (time tag
"immediately") with, as a performer sends to a marionette (default ``127.0.0.1:39539``):

- ``/VMC/Ext/Root/Pos`` ``"root"`` p.x p.y p.z q.x q.y q.z q.w: the avatar root, at the
  model's translation (plus ``root_offset_m``, which puts the rest pose's feet on the floor:
  TransPose's translation starts at 0);
- ``/VMC/Ext/Bone/Pos`` ``name`` p.x p.y p.z q.x q.y q.z q.w for each Unity ``HumanBodyBones``
  bone of ``data/vmc_bones.json``: the local (parent-relative) position and rotation; ``Hips``
  is relative to the root, its position the rest pelvis;
- ``/VMC/Ext/OK`` 1 (avatar loaded) and ``/VMC/Ext/T`` seconds.

Conventions: our frame is right-handed, Y up, the body facing +Z with its left at +X; Unity's
is left-handed, Y up, an avatar facing +Z with its left at -X. The change of frame mirrors X:
positions (x, y, z) -> (-x, y, z) and rotations ``R -> M R M`` with M = diag(-1, 1, 1), which for
a quaternion wxyz (w, x, y, z) is (w, x, -y, -z), sent in VMC's order q.x q.y q.z q.w. Both rest
poses are the T-pose (VRM normalised bones), so local rotations carry over as they are.
"""

from __future__ import annotations

import json
import struct
import time
from functools import lru_cache
from importlib import resources

import numpy as np

from poseaug_stream.body.rotations import matrix_to_quat_wxyz
from poseaug_stream.body.skeleton import Skeleton, load_skeleton
from poseaug_stream.errors import InputError, MissingExtraError
from poseaug_stream.stream.sinks.base import Sink

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 39539  # the marionette's usual port in the VMC protocol
_MIRROR = np.array([-1.0, 1.0, 1.0])


@lru_cache(maxsize=None)
def vmc_bones() -> tuple[tuple[int, str], ...]:
    """(SMPL joint, Unity bone name) pairs of ``data/vmc_bones.json``, in SMPL order."""
    doc = json.loads(resources.files("poseaug_stream.stream").joinpath("data/vmc_bones.json").read_text())
    if doc.get("format") != "poseaug_stream.vmc_bones":
        raise RuntimeError("data/vmc_bones.json: wrong format")
    return tuple((int(b["smpl"]), str(b["unity"])) for b in doc["bones"])


def to_unity_position(p: np.ndarray) -> np.ndarray:
    """(..., 3) positions, ours -> Unity's: (x, y, z) -> (-x, y, z)."""
    return np.asarray(p, dtype=np.float64) * _MIRROR


def to_unity_quat_xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) rotations wxyz in our frame -> (..., 4) the same rotation in Unity's frame, xyzw
    (VMC's order): (w, x, y, z) -> (x, -y, -z, w)."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return np.stack([q[..., 1], -q[..., 2], -q[..., 3], q[..., 0]], axis=-1)


def parse_host_port(text: str) -> tuple[str, int]:
    """``"127.0.0.1:39539"`` -> ("127.0.0.1", 39539); a bare host gets the default port."""
    host, _, port = str(text).rpartition(":")
    if not host:
        host, port = port, str(DEFAULT_PORT)
    try:
        p = int(port)
    except ValueError:
        raise InputError(None, "vmc", f"expected HOST:PORT, got {text!r}") from None
    if not 0 < p < 65536:
        raise InputError(None, "vmc", f"port must be 1..65535, got {p}")
    return host, p


def _osc():
    try:
        from pythonosc import osc_bundle_builder, osc_message_builder, udp_client
    except ImportError as exc:
        raise MissingExtraError("python-osc", "vmc") from exc
    return osc_bundle_builder, osc_message_builder, udp_client


class VmcFrameBuilder:
    """Builds the OSC bundle of one frame (no socket).

    python-osc encodes the bundle once, with placeholder values; every message of a frame has
    the same address, type tags and bone name, so only its floats change. Per frame the floats
    are packed (big-endian float32, as OSC wants) into a copy of that template at their
    offsets: the same bytes python-osc would build, at ~1/50 of the cost (its builder takes
    milliseconds for the 25 messages of a frame).
    """

    def __init__(self, skeleton: Skeleton | None = None, root_offset_m: np.ndarray | None = None):
        self.skeleton = skeleton or load_skeleton("neutral")
        self.bones = vmc_bones()
        self.joints = np.array([j for j, _ in self.bones])
        offsets = self.skeleton.offsets_m.copy()  # row 0: the rest pelvis (relative to the root)
        self.positions = to_unity_position(offsets[self.joints])
        if root_offset_m is None:
            root_offset_m = np.array([0.0, -self.skeleton.floor_height_m, 0.0])
        self.root_offset_m = np.asarray(root_offset_m, np.float64)
        self._bb, self._mb, _ = _osc()
        self._template, self._float_at, self._time_at = self._encode_template()

    def messages(self, local_rot: np.ndarray, trans_m: np.ndarray, time_s: float) -> list[tuple[str, list]]:
        """The (address, args) of one frame: Root/Pos, one Bone/Pos per bone, OK, T."""
        quats = to_unity_quat_xyzw(matrix_to_quat_wxyz(np.asarray(local_rot, np.float64)[self.joints]))
        root = to_unity_position(np.asarray(trans_m, np.float64) + self.root_offset_m)
        out = [("/VMC/Ext/Root/Pos", ["root", *root.tolist(), 0.0, 0.0, 0.0, 1.0])]
        for (_, name), p, q in zip(self.bones, self.positions.tolist(), quats.tolist()):
            out.append(("/VMC/Ext/Bone/Pos", [name, *p, *q]))
        out.append(("/VMC/Ext/OK", [1]))
        out.append(("/VMC/Ext/T", [float(time_s)]))
        return out

    def _python_osc_bundle(self, messages: list[tuple[str, list]]):
        bb = self._bb.OscBundleBuilder(self._bb.IMMEDIATELY)
        for address, args in messages:
            m = self._mb.OscMessageBuilder(address=address)
            for a in args:
                m.add_arg(a, "s" if isinstance(a, str) else ("i" if isinstance(a, int) else "f"))
            bb.add_content(m.build())
        return bb.build()

    def _encode_template(self) -> tuple[bytearray, list[int], int]:
        msgs = self.messages(np.tile(np.eye(3), (24, 1, 1)), np.zeros(3), 0.0)
        dgram = bytearray(self._python_osc_bundle(msgs).dgram)
        # bundle: "#bundle\0", 8-byte time tag, then (int32 size, message) per element; a
        # message's float arguments are its last bytes
        pos, float_at = 16, []
        for address, args in msgs:
            size = struct.unpack_from(">i", dgram, pos)[0]
            end = pos + 4 + size
            nf = sum(isinstance(a, float) for a in args)
            if address.endswith("/Pos"):
                float_at.append(end - 4 * nf)
            elif address == "/VMC/Ext/T":
                time_at = end - 4
            pos = end
        return dgram, float_at, time_at

    def bundle_bytes(self, local_rot: np.ndarray, trans_m: np.ndarray, time_s: float) -> bytes:
        """The OSC bundle datagram of one frame."""
        quats = to_unity_quat_xyzw(matrix_to_quat_wxyz(np.asarray(local_rot, np.float64)[self.joints]))
        root = to_unity_position(np.asarray(trans_m, np.float64) + self.root_offset_m)
        values = np.empty((len(self.bones) + 1, 7), ">f4")
        values[0, :3], values[0, 3:] = root, (0.0, 0.0, 0.0, 1.0)
        values[1:, :3], values[1:, 3:] = self.positions, quats
        out = bytearray(self._template)
        raw = values.tobytes()
        for k, at in enumerate(self._float_at):
            out[at:at + 28] = raw[28 * k:28 * (k + 1)]
        struct.pack_into(">f", out, self._time_at, float(time_s))
        return bytes(out)

    def bundle(self, local_rot: np.ndarray, trans_m: np.ndarray, time_s: float):
        """The frame as a python-osc ``OscBundle`` (parsed from :meth:`bundle_bytes`)."""
        from pythonosc.osc_bundle import OscBundle

        return OscBundle(self.bundle_bytes(local_rot, trans_m, time_s))


class _Datagram:
    """What python-osc's ``UDPClient.send`` needs of a message or bundle: its ``dgram``."""

    __slots__ = ("dgram",)

    def __init__(self, dgram: bytes):
        self.dgram = dgram


class VmcSink(Sink):
    """Sends every output's pose as a VMC bundle to ``host:port`` over UDP."""

    name = "vmc"
    blocking_io = True

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, skeleton: Skeleton | None = None,
                 root_offset_m: np.ndarray | None = None):
        super().__init__()
        self.host, self.port = host, int(port)
        self._skeleton, self._root_offset = skeleton, root_offset_m
        self._builder: VmcFrameBuilder | None = None
        self._client = None
        self._t0 = 0.0
        self.bundles_sent = 0

    def _open(self) -> None:
        _, _, udp_client = _osc()
        self._builder = VmcFrameBuilder(self._skeleton, self._root_offset)
        self._client = udp_client.UDPClient(self.host, self.port)
        self._t0 = time.perf_counter()

    def _close(self) -> None:
        sock = getattr(self._client, "_sock", None)
        if sock is not None:
            sock.close()
        self._client = None

    def _write(self, out) -> None:
        if out.pose is None:
            return
        dgram = self._builder.bundle_bytes(out.pose.local_rot, out.pose.trans, out.host_time_s - self._t0)
        self._client.send(_Datagram(dgram))
        self.bundles_sent += 1
