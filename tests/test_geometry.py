"""detector/geometry.py: the one quaternion ↔ matrix and field-of-view conversion that detector/ and sim/ share."""

import math

import numpy as np
import pytest

from detector.geometry import fovy_from_hfov, hfov_from_fovy, matrix_from_quat_wxyz, quat_wxyz_from_matrix


def test_quaternion_matrix_round_trip_and_convention():
    # a yaw of +90° about z (w, x, y, z) = (cos 45°, 0, 0, sin 45°) maps body x to world y
    q = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])
    np.testing.assert_allclose(matrix_from_quat_wxyz(q) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = rng.normal(size=4)
        r = matrix_from_quat_wxyz(q)  # normalised first
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        back = quat_wxyz_from_matrix(r)
        assert back[0] >= 0
        np.testing.assert_allclose(back, np.sign(q[0]) * q / np.linalg.norm(q), atol=1e-12)
    # without normalising, a non-unit quaternion gives a non-rotation (the caller promises unit norm)
    r2 = matrix_from_quat_wxyz(2.0 * q, normalise=False)
    assert not np.allclose(r2 @ r2.T, np.eye(3))


@pytest.mark.parametrize(("w", "h", "hfov"), [(640, 480, 60.0), (640, 480, 70.0), (1280, 720, 90.0)])
def test_field_of_view_conversions_are_inverse(w, h, hfov):
    fovy = fovy_from_hfov(w, h, hfov)
    assert math.tan(math.radians(fovy) / 2) == pytest.approx(math.tan(math.radians(hfov) / 2) * h / w, rel=1e-12)
    assert hfov_from_fovy(w, h, fovy) == pytest.approx(hfov, abs=1e-12)
