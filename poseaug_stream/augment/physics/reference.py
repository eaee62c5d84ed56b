"""A straightforward implementation of the paper's per-frame problem, for tests and the benchmark.

All three blocks of unknowns x = (q_ddot, lambda, tau) (75 + 69 + 75), the objective built as
stacked least squares ``sum |A_k x - b_k|^2`` and handed to a generic QP interface each frame
(``proxsuite.proxqp.dense.solve``: P = 2 A^T A, the equation of motion as 75 equality rows,
friction pyramid and stationary support as inequality rows), warm started with the previous
frame's x. Kinematics come from one Pinocchio call per joint frame (``getFrameJacobian``,
``getFrameVelocity``, ``getFrameClassicalAcceleration`` in LOCAL_WORLD_ALIGNED).

The only deviation from the most literal code is the unit of lambda in the solver (lambda / m g,
as in :mod:`.qp`): without it ProxQP stops on ~10 % of the frames of a jittery clip, and a
reference that falls back to the kinematic pose would not be the same computation.
Same :class:`~.qp.FrameSolution` as :class:`~.qp.ForceQP`, so the sequence loop is shared.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import proxsuite

from poseaug_stream.augment.physics.config import PhysicsConfig
from poseaug_stream.augment.physics.model import BodyModel, FrameTerms
from poseaug_stream.augment.physics.qp import (
    N_CONTACT,
    N_LAMBDA,
    FrameSolution,
    FrameTargets,
    distance_weights,
    friction_rows,
    support_coefficients,
    torque_weights,
)
from poseaug_stream.units import GRAVITY_M_S2

_INF = 1e20


def reference_frame_terms(body: BodyModel, data: pin.Data, q: np.ndarray, v: np.ndarray) -> FrameTerms:
    """The same quantities as :func:`~.model.compute_frame_terms`, one Pinocchio call per frame."""
    model = body.model
    pin.computeAllTerms(model, data, q, v)
    M = data.M.copy()
    h = data.nle.copy()
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    pos, rot, jac, vel, acc = [], [], [], [], []
    for fid in body.frame_ids:
        pos.append(data.oMf[fid].translation.copy())
        rot.append(data.oMf[fid].rotation.copy())
        jac.append(pin.getFrameJacobian(model, data, fid, lwa)[:3].copy())
        vel.append(pin.getFrameVelocity(model, data, fid, lwa).linear.copy())
        acc.append(pin.getFrameClassicalAcceleration(model, data, fid, lwa).linear.copy())
    return FrameTerms(M, h, np.array(pos), np.array(rot), np.array(jac), np.array(vel), np.array(acc))


class ReferenceQP:
    """Three blocks of unknowns, generic QP call per frame."""

    def __init__(self, body: BodyModel, config: PhysicsConfig):
        self.body = body
        self.config = config
        self.x_prev: np.ndarray | None = None
        self.force_scale = body.total_mass_kg * GRAVITY_M_S2

    def reset(self) -> None:
        self.x_prev = None

    def solve(self, terms: FrameTerms, v: np.ndarray, targets: FrameTargets) -> FrameSolution:
        cfg, body = self.config, self.body
        nv = body.nv
        n = nv + N_LAMBDA + nv
        sc = self.force_scale
        # Block 1 (q_ddot): joint-angle PD rows, then joint-position PD rows.
        rows_a, rhs_a = [], []
        for j in range(24):
            cols = body.v_index[j] + np.arange(3)
            A = np.zeros((3, nv))
            A[:, cols] = np.eye(3)
            rows_a.append(A)
            rhs_a.append(cfg.kp_theta * targets.theta_error[j] - cfg.kd_theta * v[cols])
        for k, j in enumerate(cfg.tracked_indices):
            rows_a.append(terms.jacobians[j])
            rhs_a.append(cfg.kp_p * targets.dp[k] - cfg.kd_p * terms.velocities[j] - terms.jdot_v[j])
        A1, b1 = np.vstack(rows_a), np.concatenate(rhs_a)
        # Block 2 (lambda, in units of m g): distance-to-root weights.
        A2 = np.diag(np.sqrt(np.repeat(distance_weights(terms, cfg), 3))) * sc
        # Block 3 (tau): root and joint torque weights.
        A3 = np.diag(np.sqrt(torque_weights(body, cfg)))
        P = np.zeros((n, n))
        P[:nv, :nv] = 2.0 * A1.T @ A1
        P[nv:nv + N_LAMBDA, nv:nv + N_LAMBDA] = 2.0 * A2.T @ A2
        P[nv + N_LAMBDA:, nv + N_LAMBDA:] = 2.0 * A3.T @ A3
        g = np.zeros(n)
        g[:nv] = -2.0 * A1.T @ b1
        # Equation of motion: M q_ddot - J^T lambda - tau = -h.
        Jc = np.vstack([terms.jacobians[j] for j in range(1, 24)])
        A_eq = np.hstack([terms.M, -Jc.T * sc, -np.eye(nv)])
        b_eq = -terms.h
        # Inequalities on lambda: friction pyramid (C lambda <= 0), stationary support (|v . l| <= delta).
        C = np.zeros((5 * N_CONTACT, n))
        lo = np.empty(5 * N_CONTACT)
        hi = np.empty(5 * N_CONTACT)
        C[:4 * N_CONTACT, nv:nv + N_LAMBDA] = friction_rows(cfg.mu)
        lo[:4 * N_CONTACT], hi[:4 * N_CONTACT] = -_INF, 0.0
        rows = support_coefficients(terms.velocities[1:], cfg.support_constraint, cfg.mu)
        for i in range(N_CONTACT):
            C[4 * N_CONTACT + i, nv + 3 * i:nv + 3 * i + 3] = rows[i] * sc
        lo[4 * N_CONTACT:], hi[4 * N_CONTACT:] = -cfg.delta_w, cfg.delta_w
        guess = (proxsuite.proxqp.InitialGuess.WARM_START if self.x_prev is not None
                 else proxsuite.proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS)
        res = proxsuite.proxqp.dense.solve(P, g, A_eq, b_eq, C, lo, hi, x=self.x_prev, eps_abs=cfg.eps_abs,
                                           eps_rel=0.0, max_iter=cfg.max_iter, initial_guess=guess)
        solved = res.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        x = res.x.copy()
        self.x_prev = x if solved else None
        return FrameSolution(x[:nv], (x[nv:nv + N_LAMBDA] * sc).reshape(N_CONTACT, 3), x[nv + N_LAMBDA:],
                             bool(solved), int(res.info.iter))
