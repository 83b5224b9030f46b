"""The Detector protocol and the name → detector registry (``make_detector``)."""

from __future__ import annotations

import importlib
from typing import Protocol, runtime_checkable

import numpy as np

from detector.types import CameraFrame, Detections, FrameMotion


@runtime_checkable
class Detector(Protocol):
    """A moving-object detector fed one gray frame and the background motion since the previous frame."""

    name: str

    def reset(self) -> None:
        """Forget the background model; the next frame initialises it."""

    def process(self, frame: CameraFrame | np.ndarray, motion: FrameMotion | None) -> Detections:
        """Process one frame. ``frame``: a CameraFrame or a (H, W) uint8 gray image. ``motion``: the background
        shift since the previous frame (None = no compensation information, treated as zero)."""


def as_camera_frame(frame: CameraFrame | np.ndarray, expected_shape: tuple[int, int] | None = None) -> CameraFrame:
    """Wrap a bare gray image into a CameraFrame and validate the gray image: (H, W) uint8, and
    ``expected_shape`` (H, W) when the detector is already initialised. Raises ValueError naming what was found."""
    if isinstance(frame, np.ndarray):
        frame = CameraFrame(index=-1, t_s=float("nan"), gray=frame)
    if not isinstance(frame, CameraFrame):
        raise ValueError(f"detector input: expected a CameraFrame or a numpy array, found {type(frame).__name__}")
    gray = frame.gray
    if not isinstance(gray, np.ndarray):
        raise ValueError(f"frame {frame.index}: expected gray as a numpy array, found {type(gray).__name__}")
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise ValueError(
            f"frame {frame.index}: expected a (H, W) uint8 gray image, found shape {gray.shape} dtype {gray.dtype}"
        )
    if expected_shape is not None and gray.shape != tuple(expected_shape):
        raise ValueError(
            f"frame {frame.index}: expected shape {tuple(expected_shape)} (the detector's model), found {gray.shape}"
        )
    return frame


def check_motion(motion: FrameMotion | None) -> FrameMotion:
    """Validate the motion argument (finite, or None for zero)."""
    if motion is None:
        return FrameMotion(0.0, 0.0)
    if not isinstance(motion, FrameMotion):
        raise ValueError(f"motion: expected FrameMotion or None, found {type(motion).__name__}")
    if not (np.isfinite(motion.dx_px) and np.isfinite(motion.dy_px)):
        raise ValueError(f"motion: expected finite dx_px, dy_px, found ({motion.dx_px}, {motion.dy_px})")
    return motion


# name → "module:factory"; imported on first use so that heavy back ends (Verilator) load only when asked for.
_REGISTRY: dict[str, str] = {}


def register_detector(name: str, target: str) -> None:
    """Register a detector factory by import path ``"package.module:callable"``."""
    _REGISTRY[name] = target


def detector_names() -> list[str]:
    return sorted(_REGISTRY)


def make_detector(name: str, **params) -> Detector:
    """Build the detector registered as ``name`` with keyword parameters (see each detector's docstring)."""
    if name not in _REGISTRY:
        raise ValueError(f"make_detector: unknown detector {name!r}; expected one of {detector_names()}")
    module_name, _, attr = _REGISTRY[name].partition(":")
    factory = getattr(importlib.import_module(module_name), attr)
    return factory(**params)


for _name, _target in {
    "sw": "detector.gmm:make_sw",
    "sw-carry": "detector.gmm:make_sw_carry",
    "sw-subpix": "detector.gmm:make_sw_subpix",
    "gmm": "detector.gmm:make_plain_gmm",
    "mog2": "detector.baselines:Mog2Detector",
    "homo": "detector.baselines:HomographyGmmDetector",
    "homo-imu": "detector.baselines:make_homo_imu",
    "sw-warp": "detector.baselines:make_sw_warp",
    "oracle": "detector.baselines:OracleDetector",
    "fixed": "detector.fixed_point:FixedPointGmmDetector",
    "fixed-carry": "detector.fixed_point:make_fixed_carry",
    "rtl": "rtl_bridge.detector:RtlDetector",
    "rtl-carry": "rtl_bridge.detector:make_rtl_carry",
}.items():
    register_detector(_name, _target)
