"""Stage 2 over one sequence: track the kinematic motion with the per-frame QP, integrate.

Loop (semi-implicit Euler at the motion's rate, the paper's 60 Hz): the state (q_t, v_t) is
output frame t; the QP at that state, with the reference of frame t+1 as PD target, gives
q_ddot, the reaction forces and the torques of frame t; then v_{t+1} = v_t + q_ddot dt and
q_{t+1} = q_t (+) v_{t+1} dt (Pinocchio ``integrate``). Frame 0 starts on the reference.

A frame whose solve fails (not solved, non-finite, |q_ddot| > max_accel, |lambda| > max_force)
or whose state drifted more than ``max_deviation_m`` from the reference, or whose input is not
finite, falls back: output = the kinematic frame (the last finite one for a NaN input), zero
forces and torques, ``physics_fallback[t] = True``, and the next step starts from the
kinematic frame t+1 with a cold solver. Nothing raises and no NaN is written.

Outputs, in ``MotionSequence.extras``: ``reaction_forces_n`` (T, 23, 3) world-frame force at
SMPL joints 1..23 (N), ``torques_nm`` (T, 75) generalised forces in SMPL joint-major order
(root: linear force (N) then torque (N m), both in the pelvis frame; joints 1..23: torque in
the child joint's frame, N m), ``physics_fallback`` (T,) bool.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import math
import time
from dataclasses import dataclass, replace
from typing import Callable, Iterator

import numpy as np
import pinocchio as pin

from poseaug_stream.augment.physics.blas import single_threaded_blas
from poseaug_stream.augment.physics.config import PhysicsConfig
from poseaug_stream.augment.physics.model import (
    BodyModel,
    build_body_model,
    compute_frame_terms,
    configuration_to_motion,
    motion_to_configuration,
)
from poseaug_stream.augment.physics.qp import ForceQP, FrameTargets
from poseaug_stream.body.kinematics import forward_kinematics
from poseaug_stream.body.rotations import orthonormalize
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.errors import InputError

log = logging.getLogger(__name__)

ProgressFn = Callable[[int], None]
_PROGRESS_EVERY = 120


@dataclass
class Reference:
    """The kinematic motion as the optimiser reads it (all finite). Arrays have T + 1 frames:
    the last one extrapolates the motion by one step (constant velocity), the PD target of the
    last frame, whose forces would otherwise be those of stopping dead."""

    q: np.ndarray            # (T + 1, nq) configurations
    q_target: np.ndarray     # (T + 1, nq) the same with rotations averaged over +-theta_smoothing_frames
    v: np.ndarray            # (T + 1, nv) configuration velocities (differences over +-n frames)
    positions: np.ndarray    # (T + 1, 24, 3) joint positions
    smoothed_positions: np.ndarray  # (T + 1, 24, 3) moving average over +-n frames
    joint_vel: np.ndarray    # (T + 1, 24, 3) joint velocities (central differences over +-n frames)
    valid: np.ndarray        # (T + 1,) bool: the input frame was finite


@dataclass
class ArrayResult:
    """What :func:`optimize_arrays` computes, per frame (Pinocchio ``q`` and ``v`` order)."""

    q: np.ndarray             # (T, nq)
    forces: np.ndarray        # (T, 23, 3) N, world frame, SMPL joints 1..23
    tau: np.ndarray           # (T, nv)
    fallback: np.ndarray      # (T,) bool
    iterations: np.ndarray    # (T,) ProxQP iterations (0 on fallback frames)
    solver_retries: int       # frames solved again from a fresh solver state


@dataclass
class PhysicsResult:
    """An optimised sequence and how it went."""

    motion: MotionSequence
    fallback_frames: int
    seconds: float
    mean_iterations: float
    solver_retries: int = 0

    @property
    def frames_per_s(self) -> float:
        return self.motion.num_frames / self.seconds if self.seconds > 0 else float("inf")


def smoothed_velocity(x: np.ndarray, fps: float, n: int) -> np.ndarray:
    """(T, ...) -> (T, ...) central difference over +-n frames (one-sided span at the ends)."""
    T = x.shape[0]
    if T < 2:
        return np.zeros_like(x)
    idx = np.arange(T)
    hi = np.minimum(idx + n, T - 1)
    lo = np.maximum(idx - n, 0)
    span = ((hi - lo) / fps).reshape((T,) + (1,) * (x.ndim - 1))
    return (x[hi] - x[lo]) / span


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """(T, ...) -> (T, ...) mean over frames t-n..t+n (the window shrinks symmetrically at the ends,
    so the first and last frames are kept)."""
    T = x.shape[0]
    c = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)], axis=0)
    idx = np.arange(T)
    half = np.minimum(np.minimum(idx, T - 1 - idx), n)
    return (c[idx + half + 1] - c[idx - half]) / (2 * half + 1).reshape((T,) + (1,) * (x.ndim - 1))


_POLAR_ITERATIONS = 12
_POLAR_TOL = 1e-14
# Cofactor matrix of a 3 x 3 matrix, entries row-major: C = X[_CA] * X[_CB] - X[_CC] * X[_CD]
# with X the nine entries (row-major) as rows of a (9, N) array.
_CA = np.array([4, 5, 3, 2, 0, 1, 1, 2, 0])
_CB = np.array([8, 6, 7, 7, 8, 6, 5, 3, 4])
_CC = np.array([5, 3, 4, 1, 2, 0, 2, 0, 1])
_CD = np.array([7, 8, 6, 8, 6, 7, 4, 5, 3])


def nearest_rotation(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 3, 3) the nearest rotation (Frobenius), the same as
    :func:`poseaug_stream.body.rotations.orthonormalize` to rounding, ~4x faster on a clip's
    worth of averaged rotations.

    Newton's iteration for the orthogonal polar factor, X <- (X + X^-T) / 2 (X^-T = cofactor
    matrix / det), converges quadratically from any non-singular matrix; from a mean of nearby
    rotations it takes 4-5 steps. The entries are kept as nine rows of a (9, N) array, so a
    step is a few whole-array operations. A matrix with det <= 0 (whose polar factor is not a
    rotation), nearly singular, or not converged after the steps goes through the SVD."""
    m = np.asarray(m, dtype=np.float64)
    flat = m.reshape(-1, 9)
    x = flat.T.copy()                                        # (9, N)
    scale3 = np.einsum("ij,ij->j", x, x) ** 1.5
    good = None
    with np.errstate(all="ignore"):
        for _ in range(_POLAR_ITERATIONS):
            cof = x[_CA] * x[_CB]
            cof -= x[_CC] * x[_CD]
            det = np.einsum("ij,ij->j", x[:3], cof[:3])
            if good is None:
                good = det > 1e-6 * scale3
            cof /= det
            cof -= x                                         # 2 x the step
            x += 0.5 * cof
            if float(np.abs(cof[:, good]).max(initial=0.0)) <= 2.0 * _POLAR_TOL:
                break
    bad = ~(good & (np.abs(cof).max(axis=0) <= 2.0 * _POLAR_TOL) & np.isfinite(x).all(axis=0))
    out = np.ascontiguousarray(x.T).reshape(-1, 3, 3)
    if bad.any():
        out[bad] = orthonormalize(flat.reshape(-1, 3, 3)[bad])
    return out.reshape(m.shape)


def _fill_invalid(x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Replace the frames of ``x`` where ``valid`` is False by the previous valid frame (the
    first valid one before it)."""
    idx = np.where(valid, np.arange(len(valid)), -1)
    idx = np.maximum.accumulate(idx)
    idx[idx < 0] = int(np.argmax(valid))
    return x[idx]


def prepare_reference(rotations: np.ndarray, trans_m: np.ndarray, fps: float, body: BodyModel,
                      config: PhysicsConfig, source: str = "motion") -> Reference:
    rotations = np.asarray(rotations, dtype=np.float64)
    trans_m = np.asarray(trans_m, dtype=np.float64)
    valid = np.isfinite(rotations).all(axis=(1, 2, 3)) & np.isfinite(trans_m).all(axis=1)
    if not valid.any():
        raise InputError(source, "rotations", "no finite frame to optimise")
    if not valid.all():
        rotations = _fill_invalid(rotations, valid)
        trans_m = _fill_invalid(trans_m, valid)
    _, positions = forward_kinematics(rotations, trans_m, body.skeleton)
    q = motion_to_configuration(rotations, trans_m, body)
    n = config.reference_smoothing_frames
    T = q.shape[0]
    v = np.zeros((T, body.nv))
    lo = np.maximum(np.arange(T) - n, 0)
    hi = np.minimum(np.arange(T) + n, T - 1)
    moving = hi > lo
    if moving.any():
        diff = pin.difference
        v[moving] = np.array([diff(body.model, q[a], q[b]) for a, b in zip(lo[moving], hi[moving])]) \
            * (fps / (hi - lo)[moving])[:, None]
    joint_vel = smoothed_velocity(positions, fps, n)
    smoothed = moving_average(positions, n)
    if config.theta_smoothing_frames > 0:
        q_target = motion_to_configuration(nearest_rotation(moving_average(rotations, config.theta_smoothing_frames)),
                                           trans_m, body)
    else:
        q_target = q
    q_target = np.concatenate([q_target, pin.integrate(body.model, q_target[-1], v[-1] / fps)[None]])
    q = np.concatenate([q, pin.integrate(body.model, q[-1], v[-1] / fps)[None]])
    v = np.concatenate([v, v[-1:]])
    positions = np.concatenate([positions, positions[-1:] + joint_vel[-1:] / fps])
    smoothed = np.concatenate([smoothed, smoothed[-1:] + joint_vel[-1:] / fps])
    joint_vel = np.concatenate([joint_vel, joint_vel[-1:]])
    return Reference(q, q_target, v, positions, smoothed, joint_vel, np.concatenate([valid, valid[-1:]]))


def _torques_smpl_order(tau: np.ndarray, body: BodyModel) -> np.ndarray:
    """(T, nv) Pinocchio v order -> (T, 75) SMPL joint-major: root linear, root angular, joints."""
    order = np.concatenate([np.arange(3), body.angular_columns])
    return tau[:, order]


IMPLEMENTATIONS = ("ours", "reference")


def _implementation(name: str, body: BodyModel, config: PhysicsConfig):
    """(frame-terms function, per-frame QP) of an implementation."""
    if name == "ours":
        return compute_frame_terms, ForceQP(body, config)
    if name == "reference":
        from poseaug_stream.augment.physics.reference import ReferenceQP, reference_frame_terms

        return reference_frame_terms, ReferenceQP(body, config)
    raise ValueError(f"implementation must be one of {IMPLEMENTATIONS}, got {name!r}")


def optimize_arrays(rotations: np.ndarray, trans_m: np.ndarray, fps: float, body: BodyModel,
                    config: PhysicsConfig, progress: ProgressFn | None = None, source: str = "motion",
                    implementation: str = "ours", profile: dict[str, float] | None = None) -> ArrayResult:
    """Core loop on arrays (the input may contain non-finite frames: they fall back).
    ``implementation="reference"`` runs the straightforward three-block formulation
    (:mod:`.reference`) in the same loop. ``profile``, a dict, receives this thread's CPU
    seconds per phase of the loop ("dynamics": Pinocchio's frame terms; "assembly", "solve",
    "recover": see :class:`.qp.ForceQP`; "loop": everything else per frame, targets and
    integration) and "reference" (preparing the reference motion)."""
    with single_threaded_blas():
        return _optimize_arrays(rotations, trans_m, fps, body, config, progress, source, implementation, profile)


_INNER_PHASES = ("dynamics", "assembly", "solve", "recover")


def _timed_terms(frame_terms, profile: dict[str, float]):
    def timed(*args):
        t0 = time.thread_time()
        out = frame_terms(*args)
        profile["dynamics"] = profile.get("dynamics", 0.0) + (time.thread_time() - t0)
        return out

    return timed


@contextlib.contextmanager
def _gc_paused() -> Iterator[None]:
    """The cyclic garbage collector off inside the block (restored after). The sequence loop
    makes no reference cycles, only many short-lived small arrays freed by reference counting:
    the collector would only walk them (~2-3 % of the loop's time, measured with perf)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def _finite(x: np.ndarray) -> bool:
    """All entries of a 1-D array finite, in one reduction: the sum of squares is finite iff
    they are (and below ~1e154, which every guard here rejects anyway)."""
    return math.isfinite(x @ x)


_max = np.maximum.reduce      # ndarray.max() without its Python-level wrapper (per-frame calls)


def _acceptable(sol, config: PhysicsConfig) -> bool:
    # A NaN makes max() NaN and the comparison False: the bounds also reject non-finite values.
    return (sol.solved and _max(np.abs(sol.q_ddot)) <= config.max_accel
            and _max(np.abs(sol.forces), axis=None) <= config.max_force_n and _finite(sol.tau))


def _optimize_arrays(rotations, trans_m, fps, body, config, progress, source, implementation, profile=None):
    frame_terms, qp = _implementation(implementation, body, config)
    if profile is not None:
        frame_terms = _timed_terms(frame_terms, profile)
        qp.profile = profile
        t_start = time.thread_time()
    ref = prepare_reference(rotations, trans_m, fps, body, config, source)
    if profile is not None:
        t_loop = time.thread_time()
        profile["reference"] = profile.get("reference", 0.0) + (t_loop - t_start)
        inner0 = sum(profile.get(k, 0.0) for k in _INNER_PHASES)
    T = ref.q.shape[0] - 1
    dt = 1.0 / fps
    model = body.model
    data = model.createData()
    tracked = np.asarray(config.tracked_indices)
    rot_cols = body.angular_columns
    position_mode = config.position_target == "position"
    # The tracked joints' targets, gathered once: (T + 1, len(tracked), 3).
    target_positions = (ref.smoothed_positions if position_mode else ref.joint_vel)[:, tracked]
    valid = ref.valid.tolist()

    def solve_frame(t: int, q: np.ndarray, v: np.ndarray):
        """The QP of frame t at state (q, v), or None when the frame must fall back."""
        if not (valid[t] and _finite(q) and _finite(v)):
            return None
        terms = frame_terms(body, data, q, v)
        # M depends on q alone (finite here, unit quaternions): h (with v) is the one to check.
        if not (_finite(terms.h)
                and _max(np.abs(terms.positions - ref.positions[t]), axis=None) <= config.max_deviation_m):
            return None
        # Rotation error per joint, in the joint's own frame: the angular part of log(q^-1 q_ref)
        # (pinocchio.difference), like the joint velocities.
        err = pin.difference(model, q, ref.q_target[t + 1])[rot_cols].reshape(24, 3)
        if position_mode:
            dp = target_positions[t + 1] - terms.positions[tracked]
        else:
            dp = target_positions[t + 1] * dt
        try:
            sol = qp.solve(terms, v, FrameTargets(err, dp))
        except (ValueError, np.linalg.LinAlgError) as exc:       # e.g. Cholesky of a broken state
            log.debug("frame %d: QP assembly failed: %s", t, exc)
            return None
        return sol if _acceptable(sol, config) else None

    q_out = np.empty((T, body.nq))
    forces = np.zeros((T, 23, 3))
    tau = np.zeros((T, body.nv))
    fallback = np.zeros(T, dtype=bool)
    iters = np.zeros(T, dtype=np.int64)
    q, v = ref.q[0].copy(), ref.v[0].copy()
    with np.errstate(all="ignore"), _gc_paused():    # a broken frame is detected and falls back, silently
        for t in range(T):
            sol = solve_frame(t, q, v)
            if sol is not None:
                q_out[t] = q
                forces[t] = sol.forces
                tau[t] = sol.tau
                iters[t] = sol.iterations
                v = v + sol.q_ddot * dt
                q = pin.integrate(model, q, v * dt)
            else:
                fallback[t] = True
                q_out[t] = ref.q[t]
                q, v = ref.q[t + 1].copy(), ref.v[t + 1].copy()
                qp.reset()
            if progress is not None and (t + 1) % _PROGRESS_EVERY == 0:
                progress(_PROGRESS_EVERY)
    if progress is not None and T % _PROGRESS_EVERY:
        progress(T % _PROGRESS_EVERY)
    if profile is not None:
        inner = sum(profile.get(k, 0.0) for k in _INNER_PHASES) - inner0
        profile["loop"] = profile.get("loop", 0.0) + (time.thread_time() - t_loop) - inner
    return ArrayResult(q_out, forces, tau, fallback, iters, int(getattr(qp, "retries", 0)))


def motion_jitter(motion: MotionSequence) -> float:
    """Jitter of a motion's joint positions in 100 m/s^3 (:func:`poseaug_stream.augment.metrics.jitter`)."""
    from poseaug_stream.augment.metrics import jitter

    return jitter(motion.forward_kinematics()[1], motion.fps)


def optimize_motion(motion: MotionSequence, config: PhysicsConfig | None = None, body: BodyModel | None = None,
                    progress: ProgressFn | None = None, implementation: str = "ours",
                    profile: dict[str, float] | None = None) -> PhysicsResult:
    """Stage 2 on one sequence: physically optimised poses, forces and torques (see module doc).
    ``profile``: see :func:`optimize_arrays`."""
    config = config or PhysicsConfig()
    kd_dt = max(config.kd_theta, config.kd_p) / motion.fps
    if kd_dt > 1.0 + 1e-9:
        # Semi-implicit Euler with these gains needs kd * dt <= 1 (at kd * dt = 2 the velocity
        # flips sign every step).
        raise InputError(motion.name or "motion", "fps", f"{motion.fps:g} Hz is too slow for kd = "
                         f"{max(config.kd_theta, config.kd_p):g}: resample to >= 60 Hz first "
                         "('poseaug physics optimize' does)")
    t0 = time.perf_counter()          # the whole stage: model, reference, loop, conversion back
    if body is None:
        body = build_body_model(motion.skeleton(), mass_kg=config.body_mass_kg)
    # The conversion back too: one multi-threaded BLAS call here leaves OpenBLAS's threads
    # spinning through the next sequence's start (measured: ~10 % of a core).
    with single_threaded_blas():
        arr = optimize_arrays(motion.rotations, motion.trans_m, motion.fps, body, config, progress,
                              motion.name or "motion", implementation, profile)
        rot, trans = configuration_to_motion(arr.q, body)
    seconds = time.perf_counter() - t0
    extras = dict(motion.extras)
    extras["reaction_forces_n"] = arr.forces
    extras["torques_nm"] = _torques_smpl_order(arr.tau, body)
    extras["physics_fallback"] = arr.fallback
    fallback, iters = arr.fallback, arr.iterations
    out = replace(motion, rotations=rot, trans_m=trans, extras=extras,
                  source=f"{motion.source}+physics" if motion.source else "physics")
    n_fb = int(fallback.sum())
    if n_fb:
        log.info("%s: %d of %d frames fell back to the kinematic pose", motion.name or "motion", n_fb, len(fallback))
    solved = ~fallback
    return PhysicsResult(out, n_fb, seconds, float(iters[solved].mean()) if solved.any() else 0.0, arr.solver_retries)
