"""Data types that cross layers (sim → detector → scoring). Frozen dataclasses, units in the names.

Frames and axes
---------------
* World: MuJoCo's, z up, metres.
* Body / IMU frame: x forward, y left, z up (MuJoCo convention for the quadrotor body). The IMU site is aligned with
  the body, so gyro and accelerometer vectors are expressed in this frame.
* Camera frame (``CameraPose.rotation_world_from_cam``): OpenCV convention, x right, y down, z along the optical
  axis. Pixel (u, v) = (column, row); (0, 0) is the centre of the top-left pixel.
* Image motion (``FrameMotion``): the displacement, in pixels, of the static background in the image from the
  previous frame to this one. A static scene point seen at (u, v) in frame t-1 is seen at (u + dx_px, v + dy_px)
  in frame t (for a pure camera rotation, to first order at the image centre). See docs/algorithm.md.
"""

from __future__ import annotations

import enum
import functools
import math
from dataclasses import dataclass, field

import numpy as np


class IntruderKind(enum.Enum):
    UAV = "uav"
    BIRD = "bird"


@dataclass(frozen=True)
class ImuSample:
    """One IMU reading. ``gyro_radps`` and ``accel_mps2`` have shape (3,), body frame (x fwd, y left, z up).

    The accelerometer measures specific force: at rest it reads about +9.81 m/s² along body +z.
    """

    t_s: float
    gyro_radps: np.ndarray
    accel_mps2: np.ndarray


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels for an image of ``width_px`` × ``height_px``."""

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float

    def matrix(self) -> np.ndarray:
        """3×3 camera matrix K."""
        return np.array([[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]])

    def pixel_to_ray_cam(self, u_px, v_px) -> np.ndarray:
        """Unit direction of the ray through pixel (u_px, v_px) in the camera frame (OpenCV axes: x right, y down,
        z along the optical axis): ``((u - cx) / fx, (v - cy) / fy, 1)`` normalised. Scalars give shape (3,);
        arrays broadcast to (..., 3). Pixel (0, 0) is the centre of the top-left pixel."""
        x = (np.asarray(u_px, dtype=float) - self.cx_px) / self.fx_px
        y = (np.asarray(v_px, dtype=float) - self.cy_px) / self.fy_px
        x, y = np.broadcast_arrays(x, y)
        ray = np.stack([x, y, np.ones_like(x)], axis=-1)
        return ray / np.linalg.norm(ray, axis=-1, keepdims=True)

    @staticmethod
    def from_hfov(width_px: int, height_px: int, hfov_deg: float) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre, horizontal field of view ``hfov_deg``."""
        fx = (width_px / 2.0) / np.tan(np.deg2rad(hfov_deg) / 2.0)
        return CameraIntrinsics(width_px, height_px, fx, fx, (width_px - 1) / 2.0, (height_px - 1) / 2.0)


@dataclass(frozen=True)
class CameraPose:
    """Camera position (world, m, shape (3,)) and rotation world←camera (3×3, OpenCV camera axes)."""

    position_m: np.ndarray
    rotation_world_from_cam: np.ndarray

    def project(self, intrinsics: CameraIntrinsics, point_world_m: np.ndarray) -> tuple[float, float, float]:
        """Project a world point; returns (u_px, v_px, depth_m). Depth <= 0 means behind the camera."""
        p_cam = self.rotation_world_from_cam.T @ (np.asarray(point_world_m, float) - self.position_m)
        z = float(p_cam[2])
        if z <= 1e-9:
            return float("nan"), float("nan"), z
        u = intrinsics.fx_px * p_cam[0] / z + intrinsics.cx_px
        v = intrinsics.fy_px * p_cam[1] / z + intrinsics.cy_px
        return float(u), float(v), z


@dataclass(frozen=True)
class FrameMotion:
    """Background image shift since the previous frame, pixels (see module docstring for the sign).

    ``dx_px``, ``dy_px``: the shift of the background at the principal point (the paper's single global shift).
    ``homography_prev_from_cur``: optionally the whole rotation's image mapping, 9 floats (a 3 × 3 matrix, row
    major): a static background point at pixel (u, v) of this frame was at H·(u, v, 1) (homogeneous, pixels) in
    the previous frame. For a pure camera rotation R (previous camera ← current camera) H = K R K⁻¹; it carries what
    one global shift cannot (roll, and the wider flow towards the image edges of a wide field of view). Detectors
    that compensate per pixel use it; the paper's ``sw`` and the RTL core use (dx, dy) only. None when only the
    shift is known (a converted flight without a rotation, a synthetic translation).
    """

    dx_px: float
    dy_px: float
    homography_prev_from_cur: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dx_px) and np.isfinite(self.dy_px)):
            raise ValueError(f"FrameMotion: expected finite dx_px, dy_px, found ({self.dx_px!r}, {self.dy_px!r})")
        h = self.homography_prev_from_cur
        if h is not None:
            if type(h) is tuple and all(type(x) is float for x in h):
                values = h  # already 9 floats (as from_rotation builds it): the same tuple the conversion gives
            else:
                values = tuple(float(x) for x in np.asarray(h, dtype=float).reshape(-1))
            if len(values) != 9 or not all(map(math.isfinite, values)) or values[8] == 0.0:
                raise ValueError(f"FrameMotion: homography_prev_from_cur: expected 9 finite values (a 3 x 3 matrix, "
                                 f"row major, H[2, 2] != 0), found {h!r}")
            object.__setattr__(self, "homography_prev_from_cur", values)

    def homography(self) -> np.ndarray:
        """H (3, 3) float64, previous-frame pixel ← current-frame pixel: the given homography, or else the pure
        translation by the shift, [[1, 0, -dx], [0, 1, -dy], [0, 0, 1]]."""
        if self.homography_prev_from_cur is not None:
            return np.array(self.homography_prev_from_cur, dtype=np.float64).reshape(3, 3)
        return np.array([[1.0, 0.0, -self.dx_px], [0.0, 1.0, -self.dy_px], [0.0, 0.0, 1.0]])

    @staticmethod
    def from_rotation(rotation_prev_from_cur_cam: np.ndarray, intrinsics: CameraIntrinsics) -> FrameMotion:
        """The motion of a pure camera rotation. ``rotation_prev_from_cur_cam`` (3, 3): a direction in the current
        camera's axes (OpenCV) → the same direction in the previous camera's. (dx, dy): the previous principal ray,
        projected into the current camera, minus the principal point; H = K R K⁻¹. Raises ValueError for a rotation
        of 90° or more (the previous optical axis is then behind the camera: no shift is defined)."""
        r = np.asarray(rotation_prev_from_cur_cam, dtype=np.float64)
        ray = r.T @ np.array([0.0, 0.0, 1.0])  # the previous principal ray in the current camera
        if ray[2] <= 1e-9:
            angle = float(np.degrees(np.arccos(np.clip(ray[2], -1.0, 1.0))))
            raise ValueError(f"FrameMotion.from_rotation: expected a rotation below 90 degrees between frames, "
                             f"found {angle:.1f} degrees")
        k, k_inv = _matrix_and_inverse(intrinsics)
        h = k @ r @ k_inv
        h = h / h[2, 2]
        return FrameMotion(float(intrinsics.fx_px * ray[0] / ray[2]), float(intrinsics.fy_px * ray[1] / ray[2]),
                           tuple(h.reshape(-1).tolist()))


@functools.lru_cache(maxsize=16)
def _matrix_and_inverse(intrinsics: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """K and K⁻¹ (3, 3 each, read-only) of ``intrinsics``, kept per intrinsics: a loop asks for them every frame
    with the same camera, and the 3 × 3 inverse was most of ``from_rotation``'s cost."""
    k = intrinsics.matrix()
    k_inv = np.linalg.inv(k)
    k.flags.writeable = k_inv.flags.writeable = False
    return k, k_inv


ZERO_MOTION = FrameMotion(0.0, 0.0)


@dataclass(frozen=True)
class Box:
    """Axis-aligned box in pixels, inclusive: columns x0..x1, rows y0..y1. ``area_px`` = pixels in the region."""

    x0: int
    y0: int
    x1: int
    y1: int
    area_px: int = 0

    @property
    def width_px(self) -> int:
        return self.x1 - self.x0 + 1

    @property
    def height_px(self) -> int:
        return self.y1 - self.y0 + 1

    def overlaps(self, other: Box) -> bool:
        return not (self.x1 < other.x0 or other.x1 < self.x0 or self.y1 < other.y0 or other.y1 < self.y0)

    def iou(self, other: Box) -> float:
        ix = min(self.x1, other.x1) - max(self.x0, other.x0) + 1
        iy = min(self.y1, other.y1) - max(self.y0, other.y0) + 1
        if ix <= 0 or iy <= 0:
            return 0.0
        inter = ix * iy
        return inter / (self.width_px * self.height_px + other.width_px * other.height_px - inter)


@dataclass(frozen=True)
class GroundTruthObject:
    """One intruder visible in a frame: instance id (as in the mask), kind, box, range and projected centre."""

    object_id: int
    kind: IntruderKind
    box: Box
    range_m: float
    center_px: tuple[float, float]
    visible_px: int


@dataclass(frozen=True)
class CameraFrame:
    """One camera frame as the detector sees it, with ground truth where it exists.

    ``gray``: (H, W) uint8. ``rgb``: (H, W, 3) uint8 or None. ``instance_ids``: (H, W) int32 intruder ids
    (0 = background) or None for real footage. ``true_motion``: the true background shift, or None.
    """

    index: int
    t_s: float
    gray: np.ndarray
    rgb: np.ndarray | None = None
    instance_ids: np.ndarray | None = None
    objects: tuple[GroundTruthObject, ...] = ()
    intrinsics: CameraIntrinsics | None = None
    pose: CameraPose | None = None
    true_motion: FrameMotion | None = None


@dataclass(frozen=True)
class DetectorStats:
    """Per-frame detector statistics. ``cycles`` is the simulated clock count (RTL only, else None)."""

    foreground_px: int
    boxes: int
    process_time_s: float
    cycles: int | None = None


@dataclass(frozen=True)
class Detections:
    """Detector output: ``mask`` (H, W) bool after the median filters, ``boxes`` sorted by (y0, x0, y1, x1)."""

    mask: np.ndarray
    boxes: tuple[Box, ...]
    stats: DetectorStats = field(default_factory=lambda: DetectorStats(0, 0, 0.0))
