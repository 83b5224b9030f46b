"""Cross-layer type contracts."""

import numpy as np
import pytest

from detector.base import as_camera_frame, check_motion, make_detector
from detector.params import GmmParams
from detector.types import CameraIntrinsics, CameraPose, FrameMotion


def test_projection_of_point_on_optical_axis_is_principal_point():
    k = CameraIntrinsics.from_hfov(640, 480, 90.0)
    assert k.fx_px == pytest.approx(320.0)
    pose = CameraPose(np.zeros(3), np.eye(3))
    u, v, z = pose.project(k, [0.0, 0.0, 5.0])
    assert (u, v, z) == pytest.approx((k.cx_px, k.cy_px, 5.0))
    u, v, _ = pose.project(k, [1.0, -1.0, 1.0])  # right and up in OpenCV axes
    assert u > k.cx_px and v < k.cy_px


def test_non_finite_motion_rejected():
    with pytest.raises(ValueError, match="finite"):
        FrameMotion(float("nan"), 0.0)
    assert check_motion(None) == FrameMotion(0.0, 0.0)


@pytest.mark.parametrize(
    "bad, pattern",
    [
        (np.zeros((4, 4, 3), np.uint8), r"\(H, W\) uint8.*\(4, 4, 3\)"),
        (np.zeros((4, 4), np.float32), "float32"),
    ],
)
def test_bad_frames_rejected_with_expected_and_found(bad, pattern):
    with pytest.raises(ValueError, match=pattern):
        as_camera_frame(bad)
    with pytest.raises(ValueError, match=r"expected shape \(5, 4\).*found \(4, 4\)"):
        as_camera_frame(np.zeros((4, 4), np.uint8), expected_shape=(5, 4))


def test_unknown_detector_and_parameter_named():
    with pytest.raises(ValueError, match="unknown detector 'nope'"):
        make_detector("nope")
    with pytest.raises(ValueError, match="unknown parameter"):
        GmmParams.from_kwargs(alpha=0.1)
    with pytest.raises(ValueError, match="median_window"):
        GmmParams(median_window=4)
