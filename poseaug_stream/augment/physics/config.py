"""All gains, weights and limits of stage 2 (physical optimisation) in one frozen dataclass.

Defaults are the paper's (PoseAugment, ECCV 2024, following PIP's dual PD controller). Units:
SI throughout (rad, m, N, N m, W), time step = 1 / motion fps (the paper's 60 Hz).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from poseaug_stream.body.skeleton import JOINT_NAMES

POSITION_TARGETS = ("velocity", "position")
SUPPORT_CONSTRAINTS = ("power", "speed")
# Dense QP solvers of the per-frame force QP (see qp_solvers.py); the first is the default.
QP_SOLVERS = ("daqp", "proxqp", "proxqp_warm", "quadprog", "piqp")


# Fields added after results were first recorded, with the value that reproduces those results:
# a record that lacks one was made with that value (fingerprints of finished work leave such a
# field out while it has that value, so adding a field retrains nothing).
FIELDS_ADDED_LATER: dict[str, Any] = {"qp_solver": "proxqp"}


@dataclass(frozen=True)
class PhysicsConfig:
    """Per-frame QP of stage 2.

    Objective (each term a squared 2-norm):
      eps_theta  = |q_ddot_rot - (kp_theta * (theta_ref - theta) - kd_theta * theta_dot)|^2
      eps_p      = |J q_ddot + J_dot q_dot - (kp_p * dp - kd_p * p_dot)|^2 over ``tracked_joints``
      eps_lambda = sum_i |k_lambda * lambda_i / d_i|^2   (d_i: distance of joint i to the root)
      eps_tau    = |k_root * tau_root|^2 + |k_joint * tau_rest|^2
    subject to M q_ddot + h = tau + J^T lambda, stationary support (|p_dot_i . lambda_i| <= delta_w,
    see ``support_constraint``) and the friction pyramid |lambda_x|, |lambda_z| <= mu * lambda_y
    on every non-root joint.

    The k's scale the residuals, as in the authors' implementation (their least-squares rows
    are ``k * I``): the effective weights are k^2. With ``weights_scale_residuals = False`` they
    multiply the squared norms instead (k_lambda * sum |lambda_i / d_i|^2, ...); with these
    values that makes support ~50x dearer than tracking, and a standing body then sags: the
    vertical forces sum to 0.51 m g on the first frame and 0.94 m g at rest (0.96-0.98 m g with
    the default; see the tests).
    """

    # Joint-angle PD (rad/s^2 per rad, per rad/s). With kd * dt = 1 at 60 Hz the new velocity
    # forgets the old one: each frame closes kp * dt^2 = 1/2 of the angle error (a 1-frame low-pass).
    kp_theta: float = 1800.0
    kd_theta: float = 60.0
    # Joint-position PD on dp, the displacement to make this step. The paper's dp = v_ref * dt
    # ("velocity") has no position feedback: the body then moves at kp_p * dt / kd_p = 2/3 of
    # v_ref at 60 Hz, the root falls behind (1/3 of the walking distance), stance feet slide and
    # the stationary-support constraint stops holding the body up. The default "position" uses
    # dp = pbar_ref(t+1) - p(t), pbar_ref the reference averaged over the same +-n frames as the
    # paper's v_ref: the same number while the body is on the reference, and a pull back when
    # it is not (each step closes kp_p * dt^2 = 2/3 of the gap).
    kp_p: float = 2400.0
    kd_p: float = 60.0
    position_target: str = "position"
    # Joints whose position is tracked: SMPL 0..21 without the feet (toes), as the paper.
    tracked_joints: tuple[str, ...] = tuple(n for n in JOINT_NAMES[:22] if n not in ("left_foot", "right_foot"))
    # Reference smoothing, +-n frames (n = 2 as the paper's data): joint velocities are central
    # differences over that span, the "position" target is the moving average over it.
    reference_smoothing_frames: int = 2
    # Joint-angle targets averaged over +-n frames (chordal mean of the rotations); 0 = the raw
    # input as in the paper. The angle PD is a one-frame low-pass (see kp_theta) and lets most
    # frame-to-frame noise through: on our stage 1 output (VAE jitter ~7x the original's, the
    # paper's was 2.4x) raw targets leave 1.4-1.6x the original jitter, +-1 frame 0.5x. On clean
    # generated motion it costs little (jitter 0.75x -> 0.66x of the input).
    theta_smoothing_frames: int = 1
    # Distance-to-root principle: support far from the pelvis is cheap. d_i is clamped below so
    # the joints next to the pelvis (hips, spine1 ~ 0.1 m) stay finite.
    k_lambda: float = 0.02
    min_root_distance_m: float = 0.05
    # Residual force/torque on the root (the "hand of god") is costlier than joint torques.
    k_root: float = 0.05
    k_joint: float = 0.02
    weights_scale_residuals: bool = True
    # Stationary support: a joint may push only while it (almost) does not move. "power" is the
    # paper's |p_dot_i . lambda_i| <= delta_w alone: it leaves a joint free to push at right
    # angles to its motion, so a foot swinging forward (or a head moving forward) may carry the
    # body (whenever |v_y| < mu |v_horizontal|): on generated stairs the swing foot then carries
    # 0.2-0.3 m g in the air. "speed" is sqrt(1 + 2 mu^2) |p_dot_i| lambda_iy <= delta_w: the
    # vertical force a joint can give falls as 1/speed whatever the direction, and inside the
    # pyramid it implies the paper's |p_dot_i . lambda_i| <= delta_w (a tightening of it). It
    # also means a sliding foot gives little support: on our VAE output, whose stance feet
    # skate (median 0.16 m/s vs 0.009 in the source clips), reaction forces then carry 0.63 m g
    # on average and the root residual the rest ("power": 0.97 m g).
    support_constraint: str = "speed"
    delta_w: float = 10.0
    mu: float = 0.6
    # Body: None = the skeleton's per-joint masses (71.8 kg for the 1.70 m neutral body).
    body_mass_kg: float | None = None
    # Solver. DAQP (dual active set, warm started from the previous frame's active set) is the
    # fastest on this small dense QP (~1.5x ProxQP over the whole stage, BENCHMARKS.md) and
    # exact up to eps_abs: joints within 1e-9 m and forces within 1e-3 N of the exact solutions,
    # where ProxQP's own tolerance leaves up to 1.5e-2 N on a captured walk (so DAQP and ProxQP
    # differ by that much there; 4e-3 N on noisy generated motion). The others stay selectable.
    qp_solver: str = QP_SOLVERS[0]
    # lambda is solved in units of m g, so eps_abs ~ 1e-6 m g ~ 1 mN (DAQP: its primal
    # tolerance). Warm starting ProxQP ("proxqp") from the previous frame's lambda costs more
    # iterations than its default equality-constrained initial guess on this problem (7.9 vs
    # 7.0 per frame), hence off; "proxqp_warm" restarts from the previous primal and duals.
    warm_start: bool = False
    eps_abs: float = 1e-6
    # ProxQP's initial inequality penalty (its default is 0.1): 1e-2 saves ~15 % of the
    # iterations on jittery clips; 1e-3 and below make some frames fail.
    qp_mu_in: float = 1e-2
    max_iter: int = 1000
    # Divergence guards: past these the frame falls back to the kinematic one.
    max_accel: float = 1e4           # |q_ddot| entries, SI
    max_deviation_m: float = 0.5     # any joint from its reference position
    max_force_n: float = 1e5

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"{f.name} must be finite, got {v}")
        for name in ("kp_theta", "kd_theta", "kp_p", "kd_p", "k_lambda", "k_root", "k_joint", "delta_w", "mu"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("k_root", "k_joint", "min_root_distance_m", "eps_abs", "qp_mu_in", "max_accel",
                     "max_deviation_m", "max_force_n"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.support_constraint not in SUPPORT_CONSTRAINTS:
            raise ValueError(f"support_constraint must be one of {SUPPORT_CONSTRAINTS}, "
                             f"got {self.support_constraint!r}")
        if self.position_target not in POSITION_TARGETS:
            raise ValueError(f"position_target must be one of {POSITION_TARGETS}, got {self.position_target!r}")
        if self.qp_solver not in QP_SOLVERS:
            raise ValueError(f"qp_solver must be one of {QP_SOLVERS}, got {self.qp_solver!r}")
        unknown = [n for n in self.tracked_joints if n not in JOINT_NAMES]
        if unknown:
            raise ValueError(f"tracked_joints has unknown SMPL joints {unknown}")
        if self.reference_smoothing_frames < 1:
            raise ValueError("reference_smoothing_frames must be >= 1")
        if self.theta_smoothing_frames < 0:
            raise ValueError("theta_smoothing_frames must be >= 0")
        if self.max_iter < 1:
            raise ValueError("max_iter must be >= 1")
        if self.body_mass_kg is not None and not (10.0 <= self.body_mass_kg <= 300.0):
            raise ValueError(f"body_mass_kg must be within 10..300 kg, got {self.body_mass_kg}")

    @property
    def lambda_weight(self) -> float:
        """Weight of sum |lambda_i / d_i|^2 in the objective."""
        return self.k_lambda**2 if self.weights_scale_residuals else self.k_lambda

    @property
    def root_weight(self) -> float:
        return self.k_root**2 if self.weights_scale_residuals else self.k_root

    @property
    def joint_weight(self) -> float:
        return self.k_joint**2 if self.weights_scale_residuals else self.k_joint

    @property
    def tracked_indices(self) -> tuple[int, ...]:
        return tuple(JOINT_NAMES.index(n) for n in self.tracked_joints)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["tracked_joints"] = list(self.tracked_joints)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "PhysicsConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown physics settings {unknown}")
        d = dict(d)
        if "tracked_joints" in d:
            d["tracked_joints"] = tuple(d["tracked_joints"])
        return cls(**d)
