"""The per-frame QP of stage 2, reduced to the reaction forces and solved by a dense QP solver.

The paper's problem has three blocks of unknowns, q_ddot (nv = 75), lambda (23 x 3 = 69) and
tau (75), the equation of motion as 75 equalities and the friction pyramid and stationary
support as inequalities on lambda. Two exact eliminations make it a 69-variable QP:

1. tau = M q_ddot + h - J_c^T lambda (the equation of motion solved for tau; the root rows
   included, since tau_root is penalised, not zero). eps_tau becomes a quadratic in
   (q_ddot, lambda); no equality is left.
2. q_ddot has no constraint, and the objective is strictly convex in it (the eps_theta rows
   cover every rotational DoF, M W M is positive definite), so for a given lambda it is
   q_ddot*(lambda) = Qaa^-1 (MWJ lambda - ra) (one Cholesky of the 75 x 75 block). Substituting
   gives the Schur complement in lambda.

Same minimiser as the three-block problem (the tests compare with :mod:`.reference`), one small
dense QP per frame (69 unknowns; 92 friction rows, plus 23 stationary-support rows or, for the
default "speed" form whose rows only involve lambda_y, 23 upper bounds on x as a box), with
one solver object per sequence, warm started from the previous frame (``config.qp_solver``,
see :mod:`.qp_solvers`: DAQP by default, ProxQP, quadprog, PIQP).

With no equality left, ProxQP would be built with ``n_eq = 0``, which is reported to crash
proxsuite 0.8's dense backend (not reproduced with this build, sizes up to 144 x 115, with and
without box constraints or updates); every ProxQP object is made by :func:`make_dense_qp`, which
always gives the solver at least one (zero) equality row, and a test runs that path in a child
process so a crash would fail it rather than kill pytest.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from poseaug_stream.augment.physics.config import PhysicsConfig
from poseaug_stream.augment.physics.model import BodyModel, FrameTerms
from poseaug_stream.augment.physics.qp_solvers import make_dense_qp, make_solver, pad_equalities  # noqa: F401
from poseaug_stream.units import GRAVITY_M_S2

N_CONTACT = 23                 # every non-root joint may be supported
N_LAMBDA = 3 * N_CONTACT
_INF = 1e20                    # "no bound" (ProxQP's convention; the other solvers get +-inf)


@dataclass
class FrameSolution:
    """Result of one frame: generalised acceleration, forces at the 23 non-root joints (world
    frame, N, SMPL joints 1..23), generalised forces (N for the root's linear rows, N m else),
    ProxQP's status and iterations."""

    q_ddot: np.ndarray
    forces: np.ndarray          # (23, 3)
    tau: np.ndarray
    solved: bool
    iterations: int


@dataclass
class FrameTargets:
    """PD targets of one frame.

    theta_error: (24, 3) rotation vector from the current to the reference orientation of each
        joint, in the joint's own (child) frame, like the spherical joint velocity.
    dp: (len(tracked), 3) target displacement of each tracked joint for this step (m).
    """

    theta_error: np.ndarray
    dp: np.ndarray


def distance_weights(terms: FrameTerms, config: PhysicsConfig) -> np.ndarray:
    """(23,) weight of |lambda_i|^2: lambda_weight / d_i^2, d_i = distance of joint i to the root
    (clamped below)."""
    d = np.linalg.norm(terms.positions[1:] - terms.positions[0], axis=-1)
    return config.lambda_weight / np.maximum(d, config.min_root_distance_m) ** 2


def torque_weights(body: BodyModel, config: PhysicsConfig) -> np.ndarray:
    """(nv,) weight of tau^2: root_weight on the free-flyer rows, joint_weight on the rest."""
    w = np.full(body.nv, config.joint_weight)
    w[:6] = config.root_weight
    return w


def support_coefficients(velocities: np.ndarray, mode: str, mu: float) -> np.ndarray:
    """(23, 3) joint velocities -> (23, 3) row of the stationary-support constraint
    ``|row_i . lambda_i| <= delta`` of each joint: the velocity itself ("power": the power of the
    force, the paper's), or (0, c |p_dot_i|, 0) with c = sqrt(1 + 2 mu^2) ("speed": speed times
    vertical force). Inside the friction pyramid |lambda| <= c lambda_y, so "speed" implies
    "power": |p_dot . lambda| <= |p_dot| c lambda_y <= delta."""
    if mode == "power":
        return velocities
    out = np.zeros_like(velocities)
    out[:, 1] = np.sqrt(1.0 + 2.0 * mu * mu) * np.linalg.norm(velocities, axis=-1)
    return out


def friction_rows(mu: float) -> np.ndarray:
    """(4 * 23, 69) rows of |lambda_x| <= mu lambda_y, |lambda_z| <= mu lambda_y as ``C lambda <= 0``."""
    block = np.array([[1.0, -mu, 0.0], [-1.0, -mu, 0.0], [0.0, -mu, 1.0], [0.0, -mu, -1.0]])
    C = np.zeros((4 * N_CONTACT, N_LAMBDA))
    for i in range(N_CONTACT):
        C[4 * i:4 * i + 4, 3 * i:3 * i + 3] = block
    return C


class ForceQP:
    """The reduced per-frame QP of one sequence (reuse it frame after frame: it warm starts)."""

    def __init__(self, body: BodyModel, config: PhysicsConfig):
        self.body = body
        self.config = config
        self.tracked = np.asarray(config.tracked_indices)
        self.w_tau = torque_weights(body, config)
        self.w_sqrt = np.sqrt(self.w_tau)
        self._n_tracked_rows = 3 * len(self.tracked)
        self._B = np.zeros((self._n_tracked_rows + body.nv, body.nv))
        self._c = np.zeros(self._n_tracked_rows + body.nv)
        self.rot_select = np.zeros(body.nv)
        self.rot_select[body.angular_columns] = 1.0
        # Constraints: the friction pyramid as general rows. Stationary support: "power" rows
        # |p_dot_i . lambda_i| <= delta are general rows too; "speed" rows only involve
        # lambda_iy, so they are upper bounds on it and go to ProxQP's box constraints (the
        # same problem, ~15 % fewer iterations than as general rows).
        n_fric = 4 * N_CONTACT
        self._box = config.support_constraint == "speed"
        n_rows = n_fric if self._box else n_fric + N_CONTACT
        self.C = np.zeros((n_rows, N_LAMBDA))
        self.C[:n_fric] = friction_rows(config.mu)
        self.l = np.full(n_rows, -_INF)
        self.u = np.zeros(n_rows)
        if not self._box:
            self.l[n_fric:], self.u[n_fric:] = -config.delta_w, config.delta_w
            self._support_rows = n_fric + np.repeat(np.arange(N_CONTACT), 3)
            self._support_cols = np.arange(N_LAMBDA)
        self._lb = np.full(N_LAMBDA, -_INF)
        self._ub = np.full(N_LAMBDA, _INF)
        # One solver object for the whole sequence (workspace, factorisations, warm start: see
        # :mod:`.qp_solvers`; config.warm_start is the primal warm start of "proxqp" only).
        self.solver = make_solver(config.qp_solver, self.C, self.l, self.u, self._box, config.eps_abs,
                                  config.max_iter, mu_in=config.qp_mu_in, primal_warm_start=config.warm_start,
                                  bounded=np.arange(1, N_LAMBDA, 3))     # only x_iy gets bounds
        # Solve for x = lambda / force_scale (body weight), so that x = O(1) whatever the mass.
        self.force_scale = body.total_mass_kg * GRAVITY_M_S2
        self._fresh = True
        self.retries = 0          # frames solved again from a fresh solver state
        # When a dict: this thread's CPU seconds per phase ("assembly": objective, Schur
        # complement and constraint data; "solve": the QP solver; "recover": q_ddot and tau).
        self.profile: dict[str, float] | None = None

    def reset(self) -> None:
        """Forget the warm start (next solve re-initialises the solver)."""
        self.solver.reset()
        self._fresh = True

    def objective(self, terms: FrameTerms, v: np.ndarray, targets: FrameTargets):
        """Blocks of the (q_ddot, lambda) objective after eliminating tau:
        f = a'Qaa a + 2 a'Qal l + l'Qll l + 2 ra'a + 2 rl'l (+ const); returns
        (Qaa, MWJ, Qll, ra, rl) with Qal = -MWJ.

        With W = diag(torque weights), N = W^1/2 M, K = W^1/2 J_c^T and B = [J_t; N]:
        Qaa = B'B + S'S, MWJ = N'K, Qll = K'K + D, ra = N'W^1/2 h - S'b_theta - J_t'b_t,
        rl = -K'W^1/2 h: two symmetric products and one general one.
        """
        cfg = self.config
        nv = self.body.nv
        nt = self._n_tracked_rows
        M, h = terms.M, terms.h
        # eps_theta target, placed on the rotational velocity columns.
        cols = self.body.angular_columns
        b_theta = np.zeros(nv)
        b_theta[cols] = cfg.kp_theta * targets.theta_error.ravel() - cfg.kd_theta * v[cols]
        # eps_p: J_t a - b_t with b_t = kp dp - kd p_dot - J_dot v.
        B = self._B
        B[:nt] = terms.jacobians[self.tracked].reshape(nt, nv)
        B[nt:] = M * self.w_sqrt[:, None]
        c = self._c
        c[:nt] = (cfg.kp_p * targets.dp - cfg.kd_p * terms.velocities[self.tracked]
                  - terms.jdot_v[self.tracked]).ravel()
        c[nt:] = -self.w_sqrt * h
        # K = W^1/2 J_c^T; the tracked rows of [0; K] are zero, so N'K = M W J_c^T (M symmetric)
        # is one 75 x 75 product, and B'B one symmetric product (numpy uses syrk for X.T @ X).
        Jc_T = terms.jacobians[1:].reshape(N_LAMBDA, nv).T
        K = Jc_T * self.w_sqrt[:, None]
        Qaa = B.T @ B
        Qaa[np.diag_indices(nv)] += self.rot_select
        MWJ = M @ (Jc_T * self.w_tau[:, None])
        ra = -(B.T @ c) - self.rot_select * b_theta
        Qll = K.T @ K
        Qll[np.diag_indices(N_LAMBDA)] += np.repeat(distance_weights(terms, cfg), 3)
        rl = K.T @ c[nt:]
        return Qaa, MWJ, Qll, ra, rl

    def solve(self, terms: FrameTerms, v: np.ndarray, targets: FrameTargets) -> FrameSolution:
        prof = self.profile
        if prof is not None:
            t0 = time.thread_time()
        Qaa, MWJ, Qll, ra, rl = self.objective(terms, v, targets)
        # Qaa = L L^T; with Z = L^-1 [MWJ | ra]: H = Qll - Z1^T Z1, g = rl + Z1^T z2 and
        # q_ddot = L^-T (Z1 lambda - z2). (An explicit triangular inverse and matmuls are ~2x
        # faster than LAPACK's multi-right-hand-side triangular solves at this size.)
        L, info = lapack.dpotrf(Qaa, lower=1, clean=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"Qaa is not positive definite (dpotrf info {info})")
        Li, info = lapack.dtrtri(L, lower=1)
        if info != 0:
            raise np.linalg.LinAlgError("singular Cholesky factor")
        Z = Li @ np.concatenate([MWJ, ra[:, None]], axis=1)
        Z1, z2 = Z[:, :N_LAMBDA], Z[:, N_LAMBDA]
        sc = self.force_scale
        H = Qll - Z1.T @ Z1
        H = (0.5 * sc * sc) * (H + H.T)
        g = sc * (rl + Z1.T @ z2)
        rows = support_coefficients(terms.velocities[1:], self.config.support_constraint, self.config.mu)
        C = self.C
        if self._box:
            # c |p_dot_i| sc x_iy <= delta  <=>  x_iy <= delta / (c |p_dot_i| sc)
            coef = rows[:, 1] * sc
            self._ub[1::3] = np.where(coef > self.config.delta_w / _INF, self.config.delta_w / np.maximum(coef, 1e-300),
                                      _INF)
        else:
            C[self._support_rows, self._support_cols] = sc * rows.ravel()
        box = (self._lb, self._ub) if self._box else (None, None)
        C_now = None if self._box else C              # "speed": the rows never change
        fresh = self._fresh
        if prof is not None:
            t1 = time.thread_time()
        res = self.solver.solve(H, g, C_now, *box)
        if not res.solved and not fresh:
            # The solver state carried over from earlier frames (ProxQP: preconditioner,
            # penalties) can make it stop with a spurious "primal infeasible" (lambda = 0 is
            # always feasible): start it afresh on this frame once.
            self.retries += 1
            self.solver.reset()
            res = self.solver.solve(H, g, C_now, *box)
        self._fresh = not res.solved
        if not res.solved:
            self.solver.reset()
        if prof is not None:
            t2 = time.thread_time()
        lam = res.x * sc
        a = Li.T @ (Z1 @ lam - z2)
        Jc = terms.jacobians[1:].reshape(-1, self.body.nv)
        tau = terms.M @ a + terms.h - Jc.T @ lam
        if prof is not None:
            t3 = time.thread_time()
            prof["assembly"] = prof.get("assembly", 0.0) + (t1 - t0)
            prof["solve"] = prof.get("solve", 0.0) + (t2 - t1)
            prof["recover"] = prof.get("recover", 0.0) + (t3 - t2)
        return FrameSolution(a, lam.reshape(N_CONTACT, 3), tau, bool(res.solved), int(res.iterations))


def constraint_residuals(terms: FrameTerms, sol: FrameSolution, config: PhysicsConfig) -> dict[str, float]:
    """Largest violation of each constraint of the paper's problem by a frame solution:
    ``eom`` |M a + h - tau - J^T lambda|, ``friction`` max(|lx| - mu ly, |lz| - mu ly, 0) (N),
    ``support`` max(|row . lambda| - delta, 0) (W) with the row of :func:`support_coefficients`,
    ``power`` max(|p_dot . lambda| - delta, 0) (W), the paper's form, implied by either mode."""
    Jc = terms.jacobians[1:].reshape(-1, terms.M.shape[0])
    lam = sol.forces
    eom = terms.M @ sol.q_ddot + terms.h - sol.tau - Jc.T @ lam.ravel()
    fric = np.maximum(np.abs(lam[:, [0, 2]]) - config.mu * lam[:, 1:2], 0.0)
    rows = support_coefficients(terms.velocities[1:], config.support_constraint, config.mu)
    power = np.abs(np.sum(rows * lam, axis=-1))
    paper = np.abs(np.sum(terms.velocities[1:] * lam, axis=-1))
    return {"eom": float(np.abs(eom).max()), "friction": float(fric.max()),
            "support": float(np.maximum(power - config.delta_w, 0.0).max()),
            "power": float(np.maximum(paper - config.delta_w, 0.0).max())}
