"""The per-frame QP of stage 2, reduced to the reaction forces and solved by a dense QP solver.

The paper's problem has three blocks of unknowns, q_ddot (nv = 75), lambda (23 x 3 = 69) and
tau (75), the equation of motion as 75 equalities and the friction pyramid and stationary
support as inequalities on lambda. Two exact eliminations make it a 69-variable QP:

1. tau = M q_ddot + h - J_c^T lambda (the equation of motion solved for tau; the root rows
   included, since tau_root is penalised, not zero). eps_tau becomes a quadratic in
   (q_ddot, lambda); no equality is left.
2. q_ddot has no constraint, and the objective is strictly convex in it (the eps_theta rows
   cover every rotational DoF, M W M is positive definite), so for a given lambda it is
   q_ddot*(lambda) = Qaa^-1 (MWJ lambda - ra). Substituting gives the Schur complement in
   lambda. Both come from one Cholesky of the bordered (q_ddot, lambda, 1) Gram matrix
   (:meth:`ForceQP.gram`): its blocks are the factor of Qaa, the factor of the Schur
   complement (the QP's Hessian, as DAQP takes it) and the linear terms already divided by
   those factors.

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
from scipy.linalg import blas, lapack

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
    """The reduced per-frame QP of one sequence (reuse it frame after frame: it warm starts).

    Per frame: one symmetric product gives the bordered Gram matrix of the (q_ddot, lambda)
    least squares and one Cholesky of it gives, in its blocks, everything the QP in lambda
    needs: the factor of Qaa (to recover q_ddot), the factor of the Schur complement H (the
    QP's Hessian) and H's linear term already divided by that factor (what DAQP's
    least-distance form wants). See :meth:`gram` and :meth:`solve`."""

    def __init__(self, body: BodyModel, config: PhysicsConfig):
        self.body = body
        self.config = config
        nv = body.nv
        self.tracked = np.asarray(config.tracked_indices)
        self.w_tau = torque_weights(body, config)
        self.w_sqrt = np.sqrt(self.w_tau)
        self._n_tracked_rows = nt = 3 * len(self.tracked)
        # Columns of the bordered least squares: q_ddot (nv), lambda (69), the right-hand side.
        self._n = n = nv + N_LAMBDA + 1
        # Rows: the tracked joints' positions, then the torques (Fortran order: BLAS's syrk
        # reads it without a transposed copy). Its tracked rows' lambda block stays zero.
        self._G = np.zeros((nt + nv, n), order="F")
        self._neg_w_sqrt = -self.w_sqrt[:, None]
        self._w_sqrt_col = self.w_sqrt[:, None]
        # Flat (Fortran) indices into the Gram matrix of what is added to it after the product:
        # the eps_theta rows' diagonal (rotational columns), the lambda weights' diagonal, the
        # eps_theta part of the last row (its linear term), the corner.
        cols = body.angular_columns
        self._theta_diag = cols * (n + 1)
        self._lambda_diag = ((nv + np.arange(N_LAMBDA)) * (n + 1)).reshape(N_CONTACT, 3)
        self._theta_rhs = cols * n + (n - 1)
        self._corner = n * n - 1
        # Constraints: the friction pyramid as general rows. Stationary support: "power" rows
        # |p_dot_i . lambda_i| <= delta are general rows too; "speed" rows only involve
        # lambda_iy, so they are upper bounds on it and go to the solvers' box constraints (the
        # same problem, ~15 % fewer ProxQP iterations than as general rows).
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
        self._support_c = np.sqrt(1.0 + 2.0 * config.mu * config.mu)
        # One solver object for the whole sequence (workspace, factorisations, warm start: see
        # :mod:`.qp_solvers`; config.warm_start is the primal warm start of "proxqp" only).
        self.solver = make_solver(config.qp_solver, self.C, self.l, self.u, self._box, config.eps_abs,
                                  config.max_iter, mu_in=config.qp_mu_in, primal_warm_start=config.warm_start,
                                  bounded=np.arange(1, N_LAMBDA, 3))     # only x_iy gets bounds
        # Solve for x = lambda / force_scale (body weight), so that x = O(1) whatever the mass.
        self.force_scale = body.total_mass_kg * GRAVITY_M_S2
        self._R = np.zeros((N_LAMBDA, N_LAMBDA), order="F")
        self._Q = np.zeros((n, n), order="F")      # the Gram matrix, then its Cholesky factor
        self._rhs = np.zeros(n)                    # [L21' lambda + l31', 0]: the q_ddot solve
        self._fresh = True
        self.retries = 0          # frames solved again from a fresh solver state
        # When a dict: this thread's CPU seconds per phase ("assembly": the Gram matrix, its
        # Cholesky and the constraint data; "solve": the QP solver; "recover": q_ddot and tau).
        self.profile: dict[str, float] | None = None

    def reset(self) -> None:
        """Forget the warm start (next solve re-initialises the solver)."""
        self.solver.reset()
        self._fresh = True

    def gram(self, terms: FrameTerms, v: np.ndarray, targets: FrameTargets) -> np.ndarray:
        """The bordered Gram matrix of the frame's objective in z = (q_ddot, lambda) after
        eliminating tau: ``[[Q, r], [r', c]]`` (lower triangle, Fortran order, (nv + 70)^2)
        with f(z) = z'Qz + 2 r'z + c - 1, i.e. Q = [[Qaa, -MWJ], [-MWJ', Qll]], r = (ra, rl).

        With W = diag(torque weights): the tracked rows [J_t, 0, -b_t] (b_t = kp dp - kd p_dot
        - J_dot v) and the torque rows W^1/2 [M, -J_c^T, h] give it in one symmetric product;
        eps_theta (unit rows on the rotational columns, target b_theta) and eps_lambda (D =
        diag(lambda_weight / d_i^2)) are diagonal and added after. The corner gets 1 more than
        the constant so that its pivot stays >= 1 whatever the fit. The matrix is an internal
        buffer: the next call (and :meth:`solve`, which factorises it in place) overwrites it."""
        cfg = self.config
        nv = self.body.nv
        nt = self._n_tracked_rows
        G = self._G
        tracked = self.tracked
        G[:nt, :nv] = terms.jacobians[tracked].reshape(nt, nv)
        G[:nt, -1] = ((cfg.kd_p * terms.velocities + terms.jdot_v)[tracked] - cfg.kp_p * targets.dp).ravel()
        # M is symmetric: M' (a Fortran view of it) fills the Fortran block without a transposing copy.
        np.multiply(terms.M.T, self._w_sqrt_col, out=G[nt:, :nv])
        np.multiply(terms.jacobians[1:].reshape(N_LAMBDA, nv).T, self._neg_w_sqrt, out=G[nt:, nv:-1])
        np.multiply(terms.h, self.w_sqrt, out=G[nt:, -1])
        # Into the same buffer every frame (a fresh 145 x 145 result would be zero-filled and
        # mapped anew each time); only its lower triangle is ever written, the rest stays zero.
        Q = blas.dsyrk(1.0, G, beta=0.0, c=self._Q, trans=1, lower=1, overwrite_c=1)
        b_theta = cfg.kp_theta * targets.theta_error.ravel() - cfg.kd_theta * v[self.body.angular_columns]
        flat = Q.reshape(-1, order="F")          # a view: Q is Fortran-contiguous
        flat[self._theta_diag] += 1.0
        # distance_weights, as a column broadcast over each joint's three diagonal entries
        d = terms.positions[1:] - terms.positions[0]
        flat[self._lambda_diag] += cfg.lambda_weight / np.maximum(np.add.reduce(d * d, axis=1),
                                                                  cfg.min_root_distance_m ** 2)[:, None]
        flat[self._theta_rhs] -= b_theta
        flat[self._corner] += 1.0 + float(b_theta @ b_theta)
        return Q

    def solve(self, terms: FrameTerms, v: np.ndarray, targets: FrameTargets) -> FrameSolution:
        prof = self.profile
        if prof is not None:
            t0 = time.thread_time()
        nv = self.body.nv
        ll = slice(nv, nv + N_LAMBDA)
        # Cholesky of the bordered Gram: [[L11, 0, 0], [L21, L22, 0], [l31, l32, .]] with
        # L11 L11' = Qaa, L21 = -MWJ' L11^-T, L22 L22' = H0 = Qll - L21 L21' (the Schur
        # complement) and l32 = L22^-1 (rl - L21 l31'): in lambda the QP is
        # min lambda'H0 lambda + 2 (L22 l32)'lambda, and for a given lambda
        # q_ddot = -L11^-T (L21' lambda + l31').
        L, info = lapack.dpotrf(self.gram(terms, v, targets), lower=1, clean=0, overwrite_a=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"the frame's Gram matrix is not positive definite (dpotrf info {info})")
        sc = self.force_scale
        # In x = lambda / sc: H = R R', g = R w with R = sc L22, w = l32.
        R = self._R
        np.multiply(L[ll, ll], sc, out=R)
        w = L[-1, ll]
        C = self.C
        if self._box:
            # c |p_dot_i| sc x_iy <= delta  <=>  x_iy <= delta / (c |p_dot_i| sc)  (support_coefficients)
            vel = terms.velocities[1:]
            coef = np.sqrt(np.add.reduce(vel * vel, axis=1))
            coef *= self._support_c * sc
            # delta / coef, or "no bound" (_INF) where that is beyond it (coef ~ 0)
            np.minimum(self.config.delta_w / np.maximum(coef, 1e-300), _INF, out=self._ub[1::3])
        else:
            rows = support_coefficients(terms.velocities[1:], self.config.support_constraint, self.config.mu)
            C[self._support_rows, self._support_cols] = sc * rows.ravel()
        box = (self._lb, self._ub) if self._box else (None, None)
        C_now = None if self._box else C              # "speed": the rows never change
        fresh = self._fresh
        if prof is not None:
            t1 = time.thread_time()
        res = self.solver.solve_factored(R, w, C_now, *box)
        if not res.solved and not fresh:
            # The solver state carried over from earlier frames (ProxQP: preconditioner,
            # penalties) can make it stop with a spurious "primal infeasible" (lambda = 0 is
            # always feasible): start it afresh on this frame once.
            self.retries += 1
            self.solver.reset()
            res = self.solver.solve_factored(R, w, C_now, *box)
        self._fresh = not res.solved
        if not res.solved:
            self.solver.reset()
        if prof is not None:
            t2 = time.thread_time()
        lam = res.x * sc
        # L' x = [u, 0, 0] has x = [L11^-T u, 0, 0]: the whole factor, no copy of its block.
        rhs = self._rhs
        np.matmul(L[ll, :nv].T, lam, out=rhs[:nv])
        rhs[:nv] += L[-1, :nv]
        a = blas.dtrsv(L, rhs, lower=1, trans=1)[:nv]
        a *= -1.0
        Jc = terms.jacobians[1:].reshape(-1, nv)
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
