"""The per-frame fast paths against the straightforward computations they replace: the nearest
rotation by Newton's polar iteration (vs the SVD), the bordered Gram matrix of the force QP
(vs its blocks written out), DAQP given the Cholesky factor (vs given H and g)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from poseaug_stream.augment.physics.config import PhysicsConfig
from poseaug_stream.augment.physics.model import compute_frame_terms
from poseaug_stream.augment.physics.optimize import moving_average, nearest_rotation, prepare_reference
from poseaug_stream.augment.physics.qp import N_LAMBDA, ForceQP, FrameTargets, distance_weights
from poseaug_stream.augment.physics.qp_solvers import make_solver
from poseaug_stream.body.rotations import axis_angle_to_matrix, orthonormalize

from .conftest import add_jitter


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_nearest_rotation_matches_the_svd(dtype):
    rng = np.random.default_rng(0)
    # Means of three nearby rotations (what the angle targets average), batched (T, 24, 3, 3).
    base = axis_angle_to_matrix(rng.normal(size=(40, 24, 3)))
    near = base @ axis_angle_to_matrix(rng.normal(size=(40, 24, 3)) * 0.05)
    avg = moving_average(np.concatenate([base, near]), 1).astype(dtype)
    out = nearest_rotation(avg)
    assert out.shape == avg.shape and out.dtype == np.float64
    np.testing.assert_allclose(out, orthonormalize(avg.astype(np.float64)), atol=1e-13)
    np.testing.assert_allclose(out @ np.swapaxes(out, -1, -2), np.broadcast_to(np.eye(3), out.shape), atol=1e-13)
    np.testing.assert_allclose(np.linalg.det(out), 1.0, atol=1e-13)


def test_nearest_rotation_takes_the_svd_where_newton_cannot():
    """det < 0 (the polar factor is a reflection), a singular mean (two opposite rotations),
    arbitrary matrices: the same rotation as the SVD path, never a reflection or a NaN."""
    rng = np.random.default_rng(1)
    opposite = 0.5 * (np.eye(3) + np.diag([1.0, -1.0, -1.0]))
    m = np.concatenate([rng.normal(size=(200, 3, 3)), opposite[None], -np.eye(3)[None]])
    out = nearest_rotation(m)
    assert np.isfinite(out).all()
    np.testing.assert_allclose(out, orthonormalize(m), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(out), 1.0, atol=1e-12)


def _frame(body, generate, t=9):
    config = PhysicsConfig()
    motion = add_jitter(generate("walk", seconds=1.0, seed=2), 0.01)
    ref = prepare_reference(motion.rotations, motion.trans_m, motion.fps, body, config)
    q, v = ref.q[t], ref.v[t] + 0.1 * np.random.default_rng(t).normal(size=body.nv)
    terms = compute_frame_terms(body, body.model.createData(), q, v)
    err = pin.difference(body.model, q, ref.q_target[t + 1])[body.angular_columns].reshape(24, 3)
    tracked = np.asarray(config.tracked_indices)
    return config, terms, v, FrameTargets(err, ref.smoothed_positions[t + 1, tracked] - terms.positions[tracked])


def test_bordered_gram_has_the_objective_blocks(body, generate):
    """[[Qaa, -MWJ, ra], [-MWJ', Qll, rl], [ra', rl', c + 1]] from the objective's terms, one by one."""
    config, terms, v, targets = _frame(body, generate)
    qp = ForceQP(body, config)
    Q = qp.gram(terms, v, targets)
    Q = np.tril(Q) + np.tril(Q, -1).T
    nv = body.nv
    tracked = np.asarray(config.tracked_indices)
    w = qp.w_tau
    Jt = terms.jacobians[tracked].reshape(-1, nv)
    bt = (config.kp_p * targets.dp - config.kd_p * terms.velocities[tracked] - terms.jdot_v[tracked]).ravel()
    S = np.zeros((72, nv))
    S[np.arange(72), body.angular_columns] = 1.0
    b_theta = config.kp_theta * targets.theta_error.ravel() - config.kd_theta * v[body.angular_columns]
    Jc = terms.jacobians[1:].reshape(N_LAMBDA, nv)
    M, h = terms.M, terms.h
    Qaa = Jt.T @ Jt + S.T @ S + M @ np.diag(w) @ M
    MWJ = M @ np.diag(w) @ Jc.T
    Qll = Jc @ np.diag(w) @ Jc.T + np.diag(np.repeat(distance_weights(terms, config), 3))
    ra = -Jt.T @ bt - S.T @ b_theta + M @ (w * h)
    rl = -Jc @ (w * h)
    const = bt @ bt + b_theta @ b_theta + h @ (w * h)
    scale = np.abs(Q).max()
    np.testing.assert_allclose(Q[:nv, :nv], Qaa, atol=1e-12 * scale)
    np.testing.assert_allclose(Q[nv:-1, :nv], -MWJ.T, atol=1e-12 * scale)
    np.testing.assert_allclose(Q[nv:-1, nv:-1], Qll, atol=1e-12 * scale)
    np.testing.assert_allclose(Q[-1, :nv], ra, atol=1e-12 * scale)
    np.testing.assert_allclose(Q[-1, nv:-1], rl, atol=1e-12 * scale)
    np.testing.assert_allclose(Q[-1, -1], const + 1.0, rtol=1e-12)


def test_daqp_given_the_factor_solves_the_qp_given_h_and_g(body, generate):
    config, terms, v, targets = _frame(body, generate)
    qp = ForceQP(body, config)
    sol = qp.solve(terms, v, targets)
    assert sol.solved
    # The same frame's QP in x = lambda / sc, given as H and g to a fresh DAQP solver.
    rng = np.random.default_rng(3)
    A = rng.normal(size=(N_LAMBDA, N_LAMBDA))
    R = np.linalg.cholesky(A @ A.T + N_LAMBDA * np.eye(N_LAMBDA))
    w = rng.normal(size=N_LAMBDA)
    lb, ub = np.full(N_LAMBDA, -1e20), np.full(N_LAMBDA, 1e20)
    ub[1::3] = rng.uniform(0.0, 0.5, size=N_LAMBDA // 3)
    a = make_solver("daqp", qp.C, qp.l, qp.u, True, 1e-9, 1000, bounded=np.arange(1, N_LAMBDA, 3))
    b = make_solver("daqp", qp.C, qp.l, qp.u, True, 1e-9, 1000, bounded=np.arange(1, N_LAMBDA, 3))
    ra = a.solve_factored(R, w, None, lb, ub)
    rb = b.solve(R @ R.T, R @ w, None, lb, ub)
    assert ra.solved and rb.solved
    np.testing.assert_allclose(ra.x, rb.x, atol=1e-9)
    # Optimal: feasible, and some bounds active (not the unconstrained minimiser).
    x_free = -np.linalg.solve(R @ R.T, R @ w)
    assert np.abs(ra.x - x_free).max() > 1e-3
    assert (qp.C @ ra.x <= 1e-8).all() and (ra.x[1::3] <= ub[1::3] + 1e-8).all()


def test_kron_rows_are_recognised_and_gathered():
    """The friction pyramid is kron(I_23, B): DAQP forms its rows with one batched product; rows
    of another pattern are not taken for it."""
    from poseaug_stream.augment.physics.qp import friction_rows
    from poseaug_stream.augment.physics.qp_solvers import _kron_block

    C = friction_rows(0.6)
    B = _kron_block(C)
    np.testing.assert_array_equal(B, C[:4, :3])
    assert _kron_block(np.vstack([C, np.eye(N_LAMBDA)[:1]])) is None
    other = C.copy()
    other[5, 4] = 0.3
    assert _kron_block(other) is None


def test_blocked_triangular_inverse_matches_lapack():
    from scipy.linalg import lapack

    rng = np.random.default_rng(4)
    X = rng.normal(size=(N_LAMBDA, N_LAMBDA))
    R = np.asfortranarray(np.linalg.cholesky(X @ X.T + N_LAMBDA * np.eye(N_LAMBDA)))
    solver = make_solver("daqp", np.zeros((1, N_LAMBDA)), np.zeros(1), np.zeros(1), False, 1e-9, 100)
    Ri = solver._lower_inverse(R)
    np.testing.assert_allclose(Ri, lapack.dtrtri(R, lower=1)[0], atol=1e-14)
    np.testing.assert_allclose(Ri @ R, np.eye(N_LAMBDA), atol=1e-12)
    singular = R.copy()
    singular[40, 40] = 0.0
    assert solver._lower_inverse(singular) is None


def test_quaternions_are_scipys_bit_for_bit():
    """Rotations that pass scipy's own test skip it (assume_valid); any that do not (float32
    rounding, a reflection) take scipy's whole path: the same numbers, the same refusal."""
    from poseaug_stream.augment.physics.model import _rotations_to_quat_xyzw, wxyz_to_xyzw
    from poseaug_stream.body.rotations import matrix_to_quat_wxyz

    rng = np.random.default_rng(5)
    R = axis_angle_to_matrix(rng.normal(size=(50, 24, 3)) * 2.0)
    R[0, 0] = np.diag([1.0, -1.0, -1.0])                          # w = 0: scipy's canonical sign
    for m in (R, R.astype(np.float32).astype(np.float64)):
        out = _rotations_to_quat_xyzw(m)
        assert out.shape == (50, 24, 4)
        np.testing.assert_array_equal(out, wxyz_to_xyzw(matrix_to_quat_wxyz(m)))
    with pytest.raises(ValueError, match="determinant"):
        _rotations_to_quat_xyzw(np.stack([np.eye(3), np.diag([1.0, 1.0, -1.0])]))
