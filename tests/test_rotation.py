"""replay.rotation, the one rotation helper, against scipy's Rotation (an independent
implementation): ROS fixed-axis RPY = intrinsic Z-Y-X (yaw, pitch, roll), quaternions x, y, z, w."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from replay.rotation import (
    matrix_to_quat,
    quat_multiply,
    quat_slerp,
    quat_to_matrix,
    quat_to_rpy,
    rpy_to_matrix,
    rpy_to_quat,
)

RNG = np.random.default_rng(7)
N = 200
ROLL = RNG.uniform(-np.pi, np.pi, N)
PITCH = RNG.uniform(-1.5, 1.5, N)  # away from gimbal lock, where RPY is not unique
YAW = RNG.uniform(-np.pi, np.pi, N)
REF = Rotation.from_euler("ZYX", np.column_stack([YAW, PITCH, ROLL]))


def _same_rotation(q: np.ndarray, ref: np.ndarray) -> bool:
    return bool(np.allclose(np.abs(np.sum(q * ref, axis=-1)), 1.0, atol=1e-12))


def test_rpy_to_quat_and_matrix_match_scipy() -> None:
    assert _same_rotation(rpy_to_quat(ROLL, PITCH, YAW), REF.as_quat())
    np.testing.assert_allclose(rpy_to_matrix(ROLL, PITCH, YAW), REF.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(REF.as_quat()), REF.as_matrix(), atol=1e-12)


def test_inverse_conversions_round_trip() -> None:
    roll, pitch, yaw = quat_to_rpy(REF.as_quat())
    np.testing.assert_allclose(np.column_stack([roll, pitch, yaw]),
                               np.column_stack([ROLL, PITCH, YAW]), atol=1e-9)
    for m, q in zip(REF.as_matrix(), REF.as_quat(), strict=True):
        assert _same_rotation(matrix_to_quat(m)[None], q[None])


def test_product_and_slerp_match_scipy() -> None:
    a, b = REF[: N // 2], REF[N // 2 :]
    assert _same_rotation(quat_multiply(a.as_quat(), b.as_quat()), (a * b).as_quat())
    frac = RNG.uniform(0, 1, N // 2)
    ref = [(a[i] * Rotation.from_rotvec(frac[i] * (a[i].inv() * b[i]).as_rotvec())).as_quat()
           for i in range(N // 2)]
    assert _same_rotation(quat_slerp(a.as_quat(), b.as_quat(), frac), np.asarray(ref))


def test_scalar_and_broadcast_shapes() -> None:
    assert rpy_to_quat(0.1, 0.2, 0.3).shape == (4,)
    assert rpy_to_matrix(0.1, 0.2, np.zeros(5)).shape == (5, 3, 3)
