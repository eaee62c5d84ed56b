"""Every per-frame QP solver gives the same solutions (joints within 1e-6 m, forces within 0.01 N
of ProxQP's); a missing package is a one-line error naming the extra. No timings here."""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin
import pytest

from poseaug_stream.augment.physics.config import QP_SOLVERS, PhysicsConfig
from poseaug_stream.augment.physics.model import compute_frame_terms
from poseaug_stream.augment.physics.optimize import optimize_motion, prepare_reference
from poseaug_stream.augment.physics.qp import ForceQP, FrameTargets
from poseaug_stream.augment.physics.qp_solvers import SOLVER_PACKAGES, make_solver, solver_available
from poseaug_stream.errors import MissingExtraError

from .conftest import add_jitter

DEFAULT = QP_SOLVERS[0]
JOINT_TOL_M = 1e-6
FORCE_TOL_N = 0.01


def _require(name: str) -> None:
    """Skip a non-default solver whose package is absent; the default must be installed."""
    if name != DEFAULT and not solver_available(name):
        pytest.skip(f"package {SOLVER_PACKAGES[name]!r} missing (solver {name!r}, physics extra)")


def _consecutive_frames(body, motion, config, count):
    """(terms, v, targets) of ``count`` consecutive frames on the reference trajectory (close to
    each other, as the sequence loop gives them: what the warm starts see)."""
    ref = prepare_reference(motion.rotations, motion.trans_m, motion.fps, body, config)
    data = body.model.createData()
    tracked = np.asarray(config.tracked_indices)
    out = []
    for t in range(count):
        q, v = ref.q[t], ref.v[t]
        terms = compute_frame_terms(body, data, q, v)
        err = pin.difference(body.model, q, ref.q_target[t + 1])[body.angular_columns].reshape(24, 3)
        dp = ref.smoothed_positions[t + 1, tracked] - terms.positions[tracked]
        out.append((terms, v, FrameTargets(err, dp)))
    return out


@pytest.fixture(scope="module")
def jittery_walk(generate):
    return add_jitter(generate("walk", seconds=1.0, seed=3), 0.01)


@pytest.fixture(scope="module")
def tight_solutions(body, jittery_walk):
    """ProxQP solved to 1e-11 on the frames of both support forms: the exact solutions."""
    out = {}
    for support in ("speed", "power"):
        config = PhysicsConfig(support_constraint=support, qp_solver="proxqp", eps_abs=1e-11)
        frames = _consecutive_frames(body, jittery_walk, config, 12)
        qp = ForceQP(body, config)
        out[support] = (frames, [qp.solve(*f) for f in frames])
    return out


@pytest.mark.parametrize("support", ["speed", "power"])
@pytest.mark.parametrize("name", QP_SOLVERS)
def test_every_solver_gives_the_same_frame_solutions(body, tight_solutions, name, support):
    _require(name)
    frames, exact = tight_solutions[support]
    qp = ForceQP(body, PhysicsConfig(support_constraint=support, qp_solver=name))
    for (terms, v, targets), ref in zip(frames, exact):
        sol = qp.solve(terms, v, targets)
        assert sol.solved and ref.solved
        np.testing.assert_allclose(sol.forces, ref.forces, atol=FORCE_TOL_N)     # N, body weight ~700 N
        # One 60 Hz step of q_ddot moves a joint by J a dt^2: within 1e-6 m.
        dt2 = (1.0 / 60.0) ** 2
        moved = terms.jacobians.reshape(-1, body.nv) @ (sol.q_ddot - ref.q_ddot) * dt2
        assert float(np.abs(moved).max()) < JOINT_TOL_M
    assert qp.retries == 0


@pytest.mark.parametrize("name", [n for n in QP_SOLVERS if n != "proxqp"])
def test_every_solver_gives_todays_sequence(generate, body, name):
    """A whole short sequence (1 s, integrated) with each solver against today's ProxQP."""
    _require(name)
    motion = add_jitter(generate("walk", seconds=1.0, seed=5), 0.01)
    base = optimize_motion(motion, PhysicsConfig(qp_solver="proxqp"), body=body)
    other = optimize_motion(motion, PhysicsConfig(qp_solver=name), body=body)
    assert base.fallback_frames == other.fallback_frames == 0
    p_base, p_other = base.motion.forward_kinematics()[1], other.motion.forward_kinematics()[1]
    assert float(np.abs(p_other - p_base).max()) < JOINT_TOL_M
    f_base, f_other = base.motion.extras["reaction_forces_n"], other.motion.extras["reaction_forces_n"]
    assert float(np.abs(f_other - f_base).max()) < FORCE_TOL_N
    # Not a trivial agreement: the body is carried (most of m g on the supports).
    assert float(f_base[:, :, 1].sum(axis=1).mean()) > 0.3 * body.total_mass_kg * 9.81


def test_daqp_warm_starts_from_the_previous_active_set(body, jittery_walk):
    config = PhysicsConfig(qp_solver="daqp")
    frames = _consecutive_frames(body, jittery_walk, config, 20)
    warm, cold = ForceQP(body, config), ForceQP(body, config)
    it_warm, it_cold = [], []
    for f in frames:
        it_warm.append(warm.solve(*f).iterations)
        cold.reset()
        it_cold.append(cold.solve(*f).iterations)
    assert it_warm[0] == it_cold[0]
    # After the first frame the previous working set is nearly right: a few changes per frame.
    assert np.mean(it_warm[1:]) < 0.75 * np.mean(it_cold[1:])


def test_the_default_solver_is_daqp_and_unknown_names_are_refused():
    assert PhysicsConfig().qp_solver == "daqp"
    with pytest.raises(ValueError, match="qp_solver must be one of"):
        PhysicsConfig(qp_solver="cvxopt")
    with pytest.raises(ValueError, match="qp_solver must be one of"):
        make_solver("cvxopt", np.zeros((1, 2)), np.zeros(1), np.zeros(1), False, 1e-6, 10)


@pytest.mark.parametrize("name", ["daqp", "quadprog", "piqp"])
def test_a_missing_package_names_the_physics_extra(body, monkeypatch, name):
    monkeypatch.setitem(sys.modules, SOLVER_PACKAGES[name], None)      # import now raises ImportError
    assert not solver_available(name)
    with pytest.raises(MissingExtraError, match=r"pip install 'poseaug-stream\[physics\]'") as exc:
        ForceQP(body, PhysicsConfig(qp_solver=name))
    assert SOLVER_PACKAGES[name] in str(exc.value)


def test_every_solver_reports_an_infeasible_problem_as_unsolved():
    """x >= 1 and x <= 0: no solver may call that solved (the sequence loop then falls back)."""
    C, l, u = np.array([[1.0], [1.0]]), np.array([1.0, -1e20]), np.array([1e20, 0.0])
    for name in QP_SOLVERS:
        if name != DEFAULT and not solver_available(name):
            continue
        res = make_solver(name, C, l, u, False, 1e-6, 200).solve(np.eye(1), np.zeros(1), None, None, None)
        assert not res.solved, name
