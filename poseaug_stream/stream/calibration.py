"""Sensor-to-body calibration as the live TransPose / PIP demos do it, in pure maths and as a flow.

Frames (matrices act on column vectors, ``R_AB`` maps B coordinates to A):

- ``I``: a sensor's inertial (fusion) frame, what its quaternion is relative to (``R_IS``,
  wxyz on the wire). Every sensor of a suit shares it (same gravity, same north).
- ``G``: the body's global frame, SMPL convention: x left, y up, z forward, as the model was
  trained in. ``S``: a sensor's own frame. ``B``: the bone (joint) frame it is strapped to.

Two steps, each held still for ``capture_s`` (3 s in the literature):

1. **Align**: hold the reference sensor (sensor 1, ``left_forearm``) with its axes on the body's
   axes (x left, y up, z forward). Then ``S = G``, so ``R_GI = mean(R_IS)^T``. The small tilt
   of a hand-held sensor is then removed with gravity: I's up axis (``R_IS f`` at rest, f the
   specific force, snapped to the nearest axis of I) is turned onto G's +y by the smallest
   rotation, keeping the heading the user chose (:func:`global_from_inertial`).
2. **T-pose**: every bone is at its rest orientation ``R_GB = I`` (SMPL's rest pose is the
   T-pose), so each sensor's bone offset is ``R_SB = (R_GI R_IS)^T``, and the acceleration
   offset is the mean global free acceleration measured while standing still (ideally 0; what
   remains is bias and residual tilt, subtracted afterwards, as TransPose's live demo does).

Per frame afterwards: bone orientation ``R_GB = R_GI R_IS R_SB`` and global free acceleration
``a_G = R_GI R_IS f + g_G - offset`` with ``g_G = (0, -9.81, 0)``: the specific force in the
sensor frame is rotated to G with the *sensor's* orientation (not the bone's) and gravity
removed (:func:`sensor_specific_force_to_global_free_acc`).

A **heading reset** turns G about the vertical so the pelvis bone faces +z again (undoing
common heading drift, or turning the avatar to face the screen), without a new calibration pose.

:class:`CalibrationFlow` is the guided version: countdown, capture, stillness check (a moving
user is rejected and the step repeats), for the CLI or a program; it is driven by sample times,
so replays at any speed go through it the same way.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from poseaug_stream.body.rotations import angle_between, quat_wxyz_to_matrix
from poseaug_stream.errors import InputError, PoseaugError
from poseaug_stream.imu.frames import sensor_specific_force_to_global_free_acc
from poseaug_stream.units import GRAVITY_M_S2
from poseaug_stream.stream.protocol.messages import SENSOR_SITES
from poseaug_stream.utils.atomic import atomic_write_json
from poseaug_stream.utils.input_files import read_input_text

CALIBRATION_FORMAT = "poseaug_stream.calibration"
CALIBRATION_VERSION = 1
ROOT_SITE = "pelvis"
# Loaded matrices must be rotations to this tolerance (JSON keeps ~16 digits; the slack allows
# files written by other tools in float32).
_ROTATION_TOL = 1e-5
# An acceleration offset is a sensor bias measured standing still, well under 1 g in practice;
# past 10 g it is a broken or hostile file, not a bias.
_MAX_ACC_OFFSET_M_S2 = 98.1


def _rotation_problem(r: np.ndarray) -> str | None:
    """Why ``(..., 3, 3)`` matrices are not rotations (to ``_ROTATION_TOL``), or None."""
    if r.size == 0:  # no sensors yet (a stream that has not described itself)
        return None
    with np.errstate(over="ignore", invalid="ignore"):  # entries of 1e308: inf/nan, refused below
        err = float(np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)).max())
    if not err <= _ROTATION_TOL or (np.linalg.det(r) <= 0).any():
        return f"is not a rotation (|R^T R - I| = {err:.3g}, or det <= 0)"
    return None


def _offset_problem(acc_m_s2: np.ndarray) -> str | None:
    """Why acceleration offsets are not plausible sensor biases, or None."""
    if acc_m_s2.size and np.abs(acc_m_s2).max() > _MAX_ACC_OFFSET_M_S2:
        return f"an offset of {np.abs(acc_m_s2).max():.3g} m/s^2 is not a sensor bias (limit {_MAX_ACC_OFFSET_M_S2:g})"
    return None


class CalibrationError(PoseaugError):
    """Calibration could not be completed (e.g. the user kept moving)."""


# --------------------------------------------------------------------------- rotation helpers


def mean_rotation(rot: np.ndarray) -> np.ndarray:
    """(T, ..., 3, 3) rotations -> (..., 3, 3) chordal L2 mean (SVD projection of the average)."""
    m = np.asarray(rot, dtype=np.float64).mean(axis=0)
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    u[..., :, -1] *= d[..., None]
    return u @ vt


def rotation_between_vectors(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3,) x2 -> (3, 3) the smallest rotation taking direction ``a`` onto direction ``b``."""
    a = np.asarray(a, np.float64) / np.linalg.norm(a)
    b = np.asarray(b, np.float64) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # opposite: a half turn about any axis perpendicular to a
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def yaw_matrix(angle_rad: float) -> np.ndarray:
    """(3, 3) rotation by ``angle_rad`` about +y (up)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def heading_of(rot: np.ndarray) -> float:
    """Heading (rad) of a body orientation (3, 3) in G: the angle about +y from +z to its forward
    axis projected on the floor (0 = facing +z, positive toward +x)."""
    fwd = np.asarray(rot)[:, 2]
    return math.atan2(fwd[0], fwd[2])


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3, 3) x2 -> (...) angle of ``a^T b`` in degrees, in float64 (:func:`angle_between`)."""
    return np.degrees(angle_between(np.asarray(a, np.float64), np.asarray(b, np.float64)))


# --------------------------------------------------------------------------------- the maths


LEVEL_MODES = ("axis", "gravity", "none")


def global_from_inertial(ref_ori: np.ndarray, ref_specific_force: np.ndarray | None = None,
                         level: str = "axis") -> np.ndarray:
    """Step 1. (T, 3, 3) ``R_IS`` of the reference sensor held on the body axes (and its (T, 3)
    specific force) -> (3, 3) ``R_GI``.

    ``level`` removes the tilt of a hand-held sensor: "axis" (default) measures the up direction
    in I from gravity (``R_IS f`` at rest) and snaps it to the nearest axis of I, since sensor
    fusion frames have up on an axis (y-up, ENU z-up, NED -z): exact, whatever the
    accelerometer's bias; "gravity" uses the measured direction as it is (biased by tens of mg
    on consumer parts, i.e. 1-3 deg); "none" trusts the user's alignment.
    """
    if level not in LEVEL_MODES:
        raise ValueError(f"level must be one of {LEVEL_MODES}, got {level!r}")
    r_gi = mean_rotation(ref_ori).T
    if level != "none" and ref_specific_force is not None:
        up_i = np.einsum("tij,tj->i", np.asarray(ref_ori, np.float64), np.asarray(ref_specific_force, np.float64))
        if np.linalg.norm(up_i) > 1e-9:
            if level == "axis":
                k = int(np.argmax(np.abs(up_i)))
                up_i = np.eye(3)[k] * np.sign(up_i[k])
            r_gi = rotation_between_vectors(r_gi @ up_i, np.array([0.0, 1.0, 0.0])) @ r_gi
    return r_gi


def sensor_to_bone(r_gi: np.ndarray, tpose_ori: np.ndarray, bone_ori: np.ndarray | None = None) -> np.ndarray:
    """Step 2. ``R_GI`` and (T, S, 3, 3) ``R_IS`` during the T-pose -> (S, 3, 3) ``R_SB`` with
    ``R_GB = R_GI R_IS R_SB``; ``bone_ori`` (S, 3, 3) is the pose's true ``R_GB`` (identity)."""
    r_gs = r_gi @ mean_rotation(tpose_ori)
    target = np.eye(3) if bone_ori is None else np.asarray(bone_ori, np.float64)
    return np.swapaxes(r_gs, -1, -2) @ target


def acceleration_offsets(r_gi: np.ndarray, tpose_ori: np.ndarray, tpose_specific_force: np.ndarray) -> np.ndarray:
    """(T, S, 3) specific force while standing still -> (S, 3) mean global free acceleration."""
    return sensor_specific_force_to_global_free_acc(tpose_specific_force, r_gi @ tpose_ori).mean(axis=0)


@dataclass(frozen=True)
class StillnessReport:
    """How still sensors were over a window: ``rotation_rms_deg`` (S,) (RMS angle from each
    sensor's mean orientation) and ``acc_std_m_s2`` (S,) (norm of the per-axis std of the
    specific force). ``still`` when every sensor is within both limits."""

    rotation_rms_deg: np.ndarray
    acc_std_m_s2: np.ndarray
    max_rotation_rms_deg: float
    max_acc_std_m_s2: float

    @property
    def still(self) -> bool:
        return bool((self.rotation_rms_deg <= self.max_rotation_rms_deg).all()
                    and (self.acc_std_m_s2 <= self.max_acc_std_m_s2).all())

    def worst(self, sites: tuple[str, ...]) -> str:
        i = int(np.argmax(self.rotation_rms_deg / self.max_rotation_rms_deg))
        j = int(np.argmax(self.acc_std_m_s2 / self.max_acc_std_m_s2))
        return (f"{sites[i]} turned {self.rotation_rms_deg[i]:.1f} deg RMS (max {self.max_rotation_rms_deg:g}), "
                f"{sites[j]} acceleration std {self.acc_std_m_s2[j]:.2f} m/s^2 (max {self.max_acc_std_m_s2:g})")


# A still accelerometer reads 1 g whatever its orientation (bias and scale errors of consumer
# parts are a few %); outside 0.5-1.5 g the sensor is not sending accelerations (a missing
# sensor's slot reads 0) or not in m/s^2.
_STILL_G_RANGE = (0.5, 1.5)


def gravity_problem(specific_force: np.ndarray, sites: tuple[str, ...]) -> str | None:
    """(T, S, 3) specific force of sensors held still -> why one does not read gravity, or None."""
    g = np.linalg.norm(np.asarray(specific_force, np.float64).mean(axis=0), axis=-1) / GRAVITY_M_S2
    lo, hi = _STILL_G_RANGE
    bad = np.flatnonzero((g < lo) | (g > hi))
    if not len(bad):
        return None
    i = int(bad[0])
    return (f"{sites[i]} reads {g[i] * GRAVITY_M_S2:.2f} m/s^2 standing still where a still accelerometer reads "
            f"{GRAVITY_M_S2:g} (missing or not started: such a sensor sends zeros; or not in m/s^2)")


def stillness(ori: np.ndarray, specific_force: np.ndarray, max_rotation_rms_deg: float,
              max_acc_std_m_s2: float) -> StillnessReport:
    """(T, S, 3, 3) orientations and (T, S, 3) specific force over a window -> StillnessReport."""
    ori = np.asarray(ori, np.float64)
    mean = mean_rotation(ori)
    ang = angle_deg(mean[None], ori)
    rms = np.sqrt((ang ** 2).mean(axis=0))
    acc_std = np.linalg.norm(np.asarray(specific_force, np.float64).std(axis=0), axis=-1)
    return StillnessReport(rms, acc_std, max_rotation_rms_deg, max_acc_std_m_s2)


# ----------------------------------------------------------------------------- the calibration


@dataclass(frozen=True)
class Calibration:
    """An immutable sensor-to-body calibration (see the module docstring).

    Attributes:
        r_gi: (3, 3) inertial-to-global rotation ``R_GI``.
        r_sb: (S, 3, 3) sensor-to-bone offsets ``R_SB``.
        acc_offset_m_s2: (S, 3) global free-acceleration offsets subtracted after conversion.
        sites: (S,) site names in sample order.
        method: how it was made ("align+tpose", "identity", ...); created: ISO time.
    """

    r_gi: np.ndarray
    r_sb: np.ndarray
    acc_offset_m_s2: np.ndarray
    sites: tuple[str, ...] = SENSOR_SITES
    method: str = "align+tpose"
    created: str = ""
    info: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        for name, shape in (("r_gi", (3, 3)), ("r_sb", (len(self.sites), 3, 3)),
                            ("acc_offset_m_s2", (len(self.sites), 3))):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != shape or not np.isfinite(arr).all():
                raise InputError("calibration", name, f"must be finite {shape}, got {arr.shape}")
            problem = _rotation_problem(arr) if name != "acc_offset_m_s2" else _offset_problem(arr)
            if problem:  # a calibration file is untrusted: its matrices must be rotations, its offsets biases
                raise InputError("calibration", name, problem)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "sites", tuple(self.sites))

    @property
    def num_sensors(self) -> int:
        return len(self.sites)

    def apply(self, ori_is: np.ndarray, specific_force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., S, 3, 3) ``R_IS`` and (..., S, 3) sensor-frame specific force (m/s^2) ->
        ((..., S, 3, 3) bone orientations ``R_GB``, (..., S, 3) global free acceleration m/s^2)."""
        r_gs = self.r_gi @ np.asarray(ori_is, np.float64)
        acc = sensor_specific_force_to_global_free_acc(specific_force, r_gs) - self.acc_offset_m_s2
        return r_gs @ self.r_sb, acc

    def apply_quat(self, quat_wxyz: np.ndarray, specific_force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`apply` with (..., S, 4) quaternions wxyz sensor-to-inertial."""
        return self.apply(quat_wxyz_to_matrix(quat_wxyz), specific_force)

    def heading_reset(self, root_bone_ori: np.ndarray) -> "Calibration":
        """A copy whose G is turned about +y so that ``root_bone_ori`` (3, 3), the pelvis bone in
        the current G, faces +z."""
        turn = yaw_matrix(-heading_of(root_bone_ori))
        return Calibration(turn @ self.r_gi, self.r_sb, np.einsum("ij,sj->si", turn, self.acc_offset_m_s2),
                           self.sites, self.method + "+heading_reset", _now_iso(), dict(self.info))

    def as_json(self) -> dict:
        return {"format": CALIBRATION_FORMAT, "version": CALIBRATION_VERSION, "method": self.method,
                "created": self.created, "sites": list(self.sites), "r_gi": self.r_gi.tolist(),
                "r_sb": self.r_sb.tolist(), "acc_offset_m_s2": self.acc_offset_m_s2.tolist(),
                "conventions": "R_GB = R_GI R_IS R_SB; a_G = R_GI R_IS f + (0, -9.81, 0) - acc_offset; "
                               "G: x left, y up, z forward (SMPL); quaternions on the wire wxyz",
                "info": self.info}

    @classmethod
    def from_json(cls, doc: dict, source: str | Path | None = None) -> "Calibration":
        if doc.get("format") != CALIBRATION_FORMAT:
            raise InputError(source, "format", f"expected {CALIBRATION_FORMAT!r}, got {doc.get('format')!r}")
        version = doc.get("version", 0)
        if not isinstance(version, int) or isinstance(version, bool):
            raise InputError(source, "version", f"must be an integer, got {str(version)[:40]}")
        if version > CALIBRATION_VERSION:
            raise InputError(source, "version", f"newer than {CALIBRATION_VERSION}")
        try:
            return cls(np.array(doc["r_gi"], float), np.array(doc["r_sb"], float),
                       np.array(doc["acc_offset_m_s2"], float), tuple(doc["sites"]), str(doc.get("method", "")),
                       str(doc.get("created", "")), dict(doc.get("info", {})))
        except KeyError as exc:
            raise InputError(source, str(exc.args[0]), "missing field") from None
        except InputError as exc:  # the record says "calibration"; name the file
            raise InputError(source, exc.field, exc.reason) from None
        except (TypeError, ValueError) as exc:
            raise InputError(source, None, f"malformed calibration ({exc})") from None


def identity_calibration(sites: tuple[str, ...] = SENSOR_SITES) -> Calibration:
    """No correction: sensors are taken as mounted on their bones in the body's global frame
    (right for synthetic data made without mounting rotations)."""
    n = len(sites)
    return Calibration(np.eye(3), np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)), tuple(sites), "identity", _now_iso())


def calibrate(align_ori: np.ndarray, align_specific_force: np.ndarray, tpose_ori: np.ndarray,
              tpose_specific_force: np.ndarray, sites: tuple[str, ...] = SENSOR_SITES, reference: int = 0,
              level: str = "axis") -> Calibration:
    """Both steps at once from recorded windows: (T1, S, 3, 3) / (T1, S, 3) while the reference
    sensor is held on the body axes and (T2, S, 3, 3) / (T2, S, 3) in the T-pose."""
    align_ori, tpose_ori = np.asarray(align_ori, np.float64), np.asarray(tpose_ori, np.float64)
    r_gi = global_from_inertial(align_ori[:, reference], np.asarray(align_specific_force)[:, reference], level)
    r_sb = sensor_to_bone(r_gi, tpose_ori)
    offsets = acceleration_offsets(r_gi, tpose_ori, tpose_specific_force)
    return Calibration(r_gi, r_sb, offsets, tuple(sites), "align+tpose", _now_iso(),
                       {"reference_sensor": sites[reference], "level": level})


def save_calibration(path: str | Path, cal: Calibration) -> None:
    """Write ``cal`` as JSON atomically."""
    atomic_write_json(path, cal.as_json())


def load_calibration(path: str | Path) -> Calibration:
    """Read a file written by :func:`save_calibration`; InputError names what is wrong."""
    path = Path(path)
    try:
        doc = json.loads(read_input_text(path))
    except (ValueError, RecursionError) as exc:  # RecursionError: nested too deep
        raise InputError(path, None, f"not a JSON file ({exc})") from None
    if not isinstance(doc, dict):
        raise InputError(path, None, "not a calibration object")
    return Calibration.from_json(doc, path)


def _now_iso() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


# ------------------------------------------------------------------------------- guided flow


@dataclass(frozen=True)
class CalibrationFlowConfig:
    """The guided calibration.

    ``countdown_s``: time to get into position after each prompt; ``capture_s``: the still
    window (3 s, as TransPose's and PIP's live demos); stillness limits: a person holding still
    stays well under 1 deg RMS and 0.1 m/s^2 (sensor noise is ~0.5 deg and ~0.01 m/s^2), walking
    is tens of degrees, so 3 deg and 0.5 m/s^2 separate them with margin. ``reference_sensor``:
    index of "sensor 1" (0, left_forearm). ``max_attempts`` per step, then CalibrationError.
    """

    countdown_s: float = 3.0
    capture_s: float = 3.0
    max_rotation_rms_deg: float = 3.0
    max_acc_std_m_s2: float = 0.5
    reference_sensor: int = 0
    max_attempts: int = 5
    level: str = "axis"

    def __post_init__(self) -> None:
        if self.countdown_s < 0 or self.capture_s <= 0 or self.max_attempts < 1:
            raise ValueError("need countdown_s >= 0, capture_s > 0 and max_attempts >= 1")


_STEPS = ("align", "tpose")


class CalibrationFlow:
    """Two guided steps fed with samples: ``feed(time_s, R_IS (S, 3, 3), f (S, 3))`` returns the
    :class:`Calibration` when done, else None; prompts go to ``on_prompt(text)``.

    Each step: a prompt, a countdown (one prompt per second), then ``capture_s`` of samples
    checked for stillness (the reference sensor in step 1, every sensor in step 2). A moving
    user is told what moved and the step starts over; after ``max_attempts`` CalibrationError.
    """

    def __init__(self, config: CalibrationFlowConfig = CalibrationFlowConfig(), sites: tuple[str, ...] = SENSOR_SITES,
                 on_prompt: Callable[[str], None] | None = None):
        if not 0 <= config.reference_sensor < len(sites):
            raise ValueError(f"reference_sensor {config.reference_sensor} out of range for {len(sites)} sensors")
        self.config = config
        self.sites = tuple(sites)
        self.on_prompt = on_prompt or (lambda text: None)
        self.step = 0
        self.attempt = 1
        self.result: Calibration | None = None
        self.rejections: list[str] = []
        self._r_gi: np.ndarray | None = None
        self._align: tuple[np.ndarray, np.ndarray] | None = None
        self._start: float | None = None
        self._announced = -1
        self._ori: list[np.ndarray] = []
        self._acc: list[np.ndarray] = []
        self._first_time_s: float | None = None
        self._last_time_s: float | None = None

    @property
    def done(self) -> bool:
        return self.result is not None

    @property
    def phase(self) -> str:
        return "done" if self.done else _STEPS[self.step]

    def _instruction(self) -> str:
        ref = self.sites[self.config.reference_sensor]
        if self.step == 0:
            return (f"Calibration 1/2: hold sensor {self.config.reference_sensor + 1} ({ref}) with its axes on your "
                    f"body's: x to your left, y up, z forward; keep it still")
        return ("Calibration 2/2: stand in a T-pose (arms straight out to the sides, palms down, face forward); "
                "keep still")

    @property
    def step_s(self) -> float:
        """Seconds one step takes when the user is still: countdown + capture."""
        return self.config.countdown_s + self.config.capture_s

    def what_to_do(self) -> str:
        """The whole procedure in one clause, for messages."""
        ref = self.sites[self.config.reference_sensor]
        return (f"stand still holding sensor {self.config.reference_sensor + 1} ({ref}) with its axes on your body's "
                f"(x left, y up, z forward) for {self.step_s:g} s, then stand still in a T-pose for {self.step_s:g} s")

    def _failure(self, what: str) -> str:
        return (f"calibration did not finish: {what}; {self.what_to_do()} (a replayed file needs that lead first: "
                f"'poseaug imu synth --calibration-lead')")

    def incomplete_error(self) -> CalibrationError:
        """What to raise when the samples ended (stream over, stopped) before the flow was done:
        one line saying how far it got, what was rejected and what to do."""
        if self._first_time_s is None:
            return CalibrationError(self._failure("no IMU sample arrived"))
        seen = self._last_time_s - self._first_time_s
        rejected = [r for r in self.rejections if r.startswith(f"step {self.step + 1}:")]
        times = "once" if len(rejected) == 1 else f"{len(rejected)} times"
        why = f"; rejected {times}, last: {rejected[-1].split(': ', 1)[1]}" if rejected else ""
        step = "holding sensor 1 on the body axes" if self.step == 0 else "T-pose"
        return CalibrationError(self._failure(
            f"the samples ended after {seen:.1f} s in step {self.step + 1}/2 ({step}), attempt {self.attempt}{why}"))

    def feed(self, time_s: float, ori_is: np.ndarray, specific_force: np.ndarray) -> Calibration | None:
        if self.done:
            return self.result
        cfg = self.config
        if self._first_time_s is None:
            self._first_time_s = time_s
        self._last_time_s = time_s
        if self._start is None:
            self._start = time_s
            self._announced = -1
            self.on_prompt(self._instruction() + (f" (attempt {self.attempt})" if self.attempt > 1 else ""))
        elapsed = time_s - self._start
        if elapsed < cfg.countdown_s:
            left = int(math.ceil(cfg.countdown_s - elapsed))
            if left != self._announced:
                self._announced = left
                self.on_prompt(f"  {left}...")
            return None
        if not self._ori:
            self.on_prompt(f"  hold still ({cfg.capture_s:g} s)")
        self._ori.append(np.array(ori_is, np.float64, copy=True))
        self._acc.append(np.array(specific_force, np.float64, copy=True))
        if elapsed < cfg.countdown_s + cfg.capture_s:
            return None
        return self._finish_step()

    def _finish_step(self) -> Calibration | None:
        cfg = self.config
        ori, acc = np.stack(self._ori), np.stack(self._acc)
        self._ori, self._acc, self._start = [], [], None
        idx = [cfg.reference_sensor] if self.step == 0 else list(range(len(self.sites)))
        broken = gravity_problem(acc[:, idx], tuple(self.sites[i] for i in idx))
        if broken:  # repeating the step cannot help: say it now
            raise CalibrationError(f"calibration failed in step {self.step + 1}/2: {broken}")
        report = stillness(ori[:, idx], acc[:, idx], cfg.max_rotation_rms_deg, cfg.max_acc_std_m_s2)
        if not report.still:
            why = report.worst(tuple(self.sites[i] for i in idx))
            self.rejections.append(f"step {self.step + 1}: {why}")
            if self.attempt >= cfg.max_attempts:
                raise CalibrationError(self._failure(f"step {self.step + 1}/2 was rejected {self.attempt} times, "
                                                     f"last: {why}"))
            self.attempt += 1
            self.on_prompt(f"  moved too much: {why}; again")
            return None
        if self.step == 0:
            self._align = (ori, acc)
            self.step, self.attempt = 1, 1
            self.on_prompt("  step 1 done")
            return None
        align_ori, align_acc = self._align
        cal = calibrate(align_ori, align_acc, ori, acc, self.sites, cfg.reference_sensor, cfg.level)
        residual = float(np.abs(cal.acc_offset_m_s2).max())
        self.result = Calibration(cal.r_gi, cal.r_sb, cal.acc_offset_m_s2, cal.sites, cal.method, cal.created,
                                  {**cal.info, "max_acc_offset_m_s2": residual, "rejections": list(self.rejections)})
        self.on_prompt(f"  calibrated (largest acceleration offset {residual:.2f} m/s^2)")
        return self.result


def gravity_specific_force(ori_is: np.ndarray, up_i: np.ndarray = np.array([0.0, 1.0, 0.0])) -> np.ndarray:
    """(..., 3, 3) ``R_IS`` -> (..., 3) specific force of a sensor at rest, ``R_IS^T (9.81 up_I)``
    (synthetic data and tests)."""
    return np.einsum("...ji,j->...i", np.asarray(ori_is, np.float64), GRAVITY_M_S2 * np.asarray(up_i, np.float64))
