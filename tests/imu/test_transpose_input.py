import numpy as np
import pytest
import torch

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.errors import InputError
from poseaug_stream.data.imu_sequence import ImuSequence
from poseaug_stream.imu.synth import synthesize_imu
from poseaug_stream.imu.transpose_input import imu_transpose_input, transpose_input, transpose_input_torch

from .helpers import waving_motion

RY90 = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # +90 deg about Y
RX90 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # +90 deg about X


def _hand_case():
    ori = np.broadcast_to(np.eye(3), (1, 6, 3, 3)).copy()
    ori[0, 5] = RY90  # root
    ori[0, 1] = RX90
    acc = np.zeros((1, 6, 3))
    acc[0, 5] = [0.0, 0.0, 3.0]   # root
    acc[0, 0] = [30.0, 0.0, 3.0]  # sensor 0: root + (30, 0, 0)
    acc[0, 4] = [0.0, 6.0, 3.0]   # head: root + (0, 6, 0)
    acc[0, 1] = [0.0, 0.0, 3.0]   # sensor 1 moves with the root
    return ori, acc


def test_hand_made_case_known_numbers():
    ori, acc = _hand_case()
    x = transpose_input(ori, acc)
    assert x.shape == (1, 72)
    acc_part = x[0, :18].reshape(6, 3)
    # R_root^T = [[0,0,-1],[0,1,0],[1,0,0]]: (30,0,0) -> (0,0,30); (0,6,0) -> (0,6,0); root (0,0,3) -> (-3,0,0).
    np.testing.assert_allclose(acc_part[0], [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(acc_part[4], [0.0, 0.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(acc_part[1], [0.0, 0.0, 0.0], atol=1e-12)  # same acc as the root
    np.testing.assert_allclose(acc_part[2], [0.1, 0.0, 0.0], atol=1e-12)  # at rest: -root acc (0,0,-3) -> (3,0,0)/30
    np.testing.assert_allclose(acc_part[5], [-0.1, 0.0, 0.0], atol=1e-12)
    rot = x[0, 18:].reshape(6, 9)
    np.testing.assert_allclose(rot[0], [0, 0, -1, 0, 1, 0, 1, 0, 0], atol=1e-12)  # R_root^T I, row-major
    np.testing.assert_allclose(rot[1], (RY90.T @ RX90).ravel(), atol=1e-12)
    np.testing.assert_allclose(rot[1], [0, -1, 0, 0, 0, -1, 1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(rot[5], [0, 0, 1, 0, 1, 0, -1, 0, 0], atol=1e-12)  # the root's own rotation


def _naive(ori, acc, scale=30.0):
    """Frame-by-frame reference with the same maths."""
    out = []
    for r, a in zip(ori, acc):
        root = r[5]
        accs = [root.T @ (a[i] - a[5]) / scale for i in range(5)] + [root.T @ a[5] / scale]
        rots = [(root.T @ r[i]).ravel() for i in range(5)] + [root.ravel()]
        out.append(np.concatenate(accs + rots))
    return np.stack(out)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_numpy_torch_and_naive_agree(rng, dtype):
    ori = axis_angle_to_matrix(rng.normal(size=(20, 6, 3))).astype(dtype)
    acc = rng.normal(scale=10.0, size=(20, 6, 3)).astype(dtype)
    x_np = transpose_input(ori, acc)
    x_t = transpose_input_torch(torch.from_numpy(ori), torch.from_numpy(acc)).numpy()
    tol = 1e-5 if dtype == np.float32 else 1e-12
    assert x_np.dtype == dtype and x_t.dtype == dtype
    np.testing.assert_allclose(x_np, _naive(ori.astype(np.float64), acc.astype(np.float64)), atol=tol)
    np.testing.assert_allclose(x_t, x_np, atol=tol)
    # batch shapes beyond (T,) work the same
    np.testing.assert_allclose(transpose_input(ori.reshape(4, 5, 6, 3, 3), acc.reshape(4, 5, 6, 3)).reshape(20, 72), x_np, atol=tol)


def test_from_imu_sequence_either_frame():
    motion = waving_motion(30)
    g, s = synthesize_imu(motion, frame="global"), synthesize_imu(motion, frame="sensor")
    np.testing.assert_allclose(imu_transpose_input(s), imu_transpose_input(g), atol=1e-9)
    np.testing.assert_allclose(imu_transpose_input(g), transpose_input(g.ori, g.acc_m_s2))
    wrong = ImuSequence(g.ori, g.acc_m_s2, 60.0, sites=g.sites[::-1])
    with pytest.raises(InputError, match="sites"):
        imu_transpose_input(wrong)
    with pytest.raises(ValueError):
        transpose_input(g.ori[:, :5], g.acc_m_s2[:, :5])
