"""Moving-object detectors (no MuJoCo here): arrays and IMU samples in, detections out."""

from detector.base import Detector, detector_names, make_detector, register_detector
from detector.params import GmmParams
from detector.types import (
    Box,
    CameraFrame,
    CameraIntrinsics,
    CameraPose,
    Detections,
    DetectorStats,
    FrameMotion,
    GroundTruthObject,
    ImuSample,
    IntruderKind,
)

__all__ = [
    "Box", "CameraFrame", "CameraIntrinsics", "CameraPose", "Detections", "Detector", "DetectorStats",
    "FrameMotion", "GmmParams", "GroundTruthObject", "ImuSample", "IntruderKind", "detector_names",
    "make_detector", "register_detector",
]
