"""Reference detectors beside the paper's: OpenCV MOG2 (no compensation), HOMO (image-based compensation of the same
GMM by a feature-track homography; ``homo-imu``: the same model warp driven by the motion argument instead;
``sw-warp``: homo-imu with sw-subpix's decision rule) and an oracle that reads the ground truth. All use
detector/postprocess.py.
"""

from __future__ import annotations

import enum
import math
import time

import cv2
import numpy as np

from detector import _kernels
from detector.base import as_camera_frame, check_motion
from detector.params import GmmParams
from detector.postprocess import find_objects, two_1d_median
from detector.types import Box, CameraFrame, Detections, DetectorStats, FrameMotion


class Mog2Detector:
    """OpenCV's BackgroundSubtractorMOG2 on the gray frame, shadows off, no compensation (motion is validated,
    then ignored), followed by the shared median filters and object finder.

    ``history`` (frames), ``var_threshold`` (squared Mahalanobis distance), ``learning_rate`` (-1: OpenCV's
    automatic 1/history), ``median_window``, ``min_area_px`` (as GmmParams).
    """

    name = "mog2"

    def __init__(self, history: int = 500, var_threshold: float = 16.0, learning_rate: float = -1.0,
                 median_window: int = GmmParams.median_window, min_area_px: int = GmmParams.min_area_px):
        if history < 1 or var_threshold <= 0 or median_window < 1 or median_window % 2 == 0 or min_area_px < 1:
            raise ValueError(f"Mog2Detector: expected history >= 1, var_threshold > 0, odd median_window >= 1, "
                             f"min_area_px >= 1, found {history}, {var_threshold}, {median_window}, {min_area_px}")
        self.history, self.var_threshold, self.learning_rate = int(history), float(var_threshold), learning_rate
        self.median_window, self.min_area_px = int(median_window), int(min_area_px)
        self.reset()

    def reset(self) -> None:
        self._mog = cv2.createBackgroundSubtractorMOG2(history=self.history, varThreshold=self.var_threshold,
                                                       detectShadows=False)
        self._shape: tuple[int, int] | None = None

    def process(self, frame: CameraFrame | np.ndarray, motion: FrameMotion | None) -> Detections:
        t0 = time.perf_counter()
        frame = as_camera_frame(frame, self._shape)
        check_motion(motion)
        self._shape = frame.gray.shape
        fg = self._mog.apply(frame.gray, learningRate=self.learning_rate)
        mask = two_1d_median(fg > 0, self.median_window)
        boxes = find_objects(mask, self.min_area_px)
        return Detections(mask, boxes, DetectorStats(int(np.count_nonzero(mask)), len(boxes),
                                                     time.perf_counter() - t0))


class Registration(enum.Enum):
    """Where ``HomographyGmmDetector`` takes each frame's homography from."""

    FEATURES = "features"  # the frames themselves: tracked corners and a RANSAC fit (``homo``)
    MOTION = "motion"  # the motion argument (the IMU's estimate in a flight, or the truth): ``homo-imu``


class HomographyGmmDetector:
    """``homo``: the GMM of ``gmm``/``sw`` compensated by image registration instead of the IMU (the paper's HOMO
    row): Shi–Tomasi corners of the previous frame tracked into the current one by pyramidal Lucas–Kanade, a RANSAC
    homography previous → current, and every model plane (w, m and s² of each Gaussian) warped by it (bilinear at
    the point the homography maps each pixel to; a pixel whose point lies outside the previous frame's pixel
    centres gets the fill of docs/algorithm.md: w0, s0², m = the current pixel). Then the same GMM update (eqs.
    1–7), median filters and object finder. The warp, the fill and the update are one numba pass over the model
    (``detector._kernels.step_warp3``; float32 arithmetic, ``step_warp`` for K ≠ 3). The motion argument is
    validated and ignored.

    Falls back to the identity warp when fewer than ``min_inliers`` tracks support a homography (counted in
    ``fallback_frames``).

    ``registration=Registration.MOTION`` (``homo-imu``): the same warp and GMM, with the homography of the motion
    argument (``FrameMotion.homography()`` inverted: previous → current) and no feature tracking; the identity when
    the motion is None (counted in ``fallback_frames``). Beside ``sw-carry``/``sw-subpix`` on the same motions it
    separates the registration from the model's representation: a model resampled bilinearly every frame against
    one carried by whole cells (docs/detector.md, "Registration against representation").

    ``registration_px`` (None: the test above, BW = |X - B| > T with B after the update): sw-subpix's decision
    rule on the warped model instead, BW = |X - B| > T + registration_px · (|∂B/∂x| + |∂B/∂y|), with B the warped
    model's background (Σ w m, the fill's X where uncovered) before it learns X and the gradients half the
    central differences. ``sw-warp`` is homo-imu with this rule at ``SW_WARP_REGISTRATION_PX``.
    """

    name = "homo"

    def __init__(self, params: GmmParams | None = None, *, max_corners: int = 400, min_inliers: int = 12,
                 ransac_threshold_px: float = 2.0, registration: Registration | str = Registration.FEATURES,
                 registration_px: float | None = None, **param_kwargs):
        if params is not None and param_kwargs:
            raise ValueError(f"HomographyGmmDetector: expected params or keyword parameters, found both "
                             f"({sorted(param_kwargs)})")
        try:
            self.registration = Registration(registration)
        except ValueError:
            raise ValueError(f"HomographyGmmDetector: registration: expected one of "
                             f"{[r.value for r in Registration]}, found {registration!r}") from None
        if registration_px is not None and not (math.isfinite(registration_px) and registration_px >= 0.0):
            raise ValueError(f"HomographyGmmDetector: registration_px: expected None or a finite value >= 0 "
                             f"(pixels), found {registration_px!r}")
        self.registration_px = None if registration_px is None else float(registration_px)
        if self.registration is Registration.MOTION:
            self.name = "homo-imu" if registration_px is None else "sw-warp"
        self.params = params if params is not None else GmmParams.from_kwargs(**param_kwargs)
        self.max_corners, self.min_inliers, self.ransac_threshold_px = max_corners, min_inliers, ransac_threshold_px
        self.reset()

    def reset(self) -> None:
        self._shape: tuple[int, int] | None = None
        self._prev: np.ndarray | None = None
        self._w = self._m = self._v = None
        self.fallback_frames = 0
        self.last_homography = np.eye(3)

    def _homography(self, prev: np.ndarray, cur: np.ndarray) -> np.ndarray:
        pts = cv2.goodFeaturesToTrack(prev, maxCorners=self.max_corners, qualityLevel=0.01, minDistance=8,
                                      blockSize=7)
        if pts is None or len(pts) < self.min_inliers:
            self.fallback_frames += 1
            return np.eye(3)
        nxt, status, _err = cv2.calcOpticalFlowPyrLK(prev, cur, pts, None, winSize=(21, 21), maxLevel=3)
        ok = status.reshape(-1) == 1
        if int(ok.sum()) < self.min_inliers:
            self.fallback_frames += 1
            return np.eye(3)
        h, inl = cv2.findHomography(pts[ok], nxt[ok], cv2.RANSAC, self.ransac_threshold_px)
        if h is None or inl is None or int(inl.sum()) < self.min_inliers:
            self.fallback_frames += 1
            return np.eye(3)
        return h

    def _motion_homographies(self, motion: FrameMotion | None) -> tuple[np.ndarray, np.ndarray]:
        """(previous → current, current → previous) from ``motion`` (``homo-imu``, ``sw-warp``): the inverse of its
        homography, and the homography itself; the identity, counted as a fallback, for no motion or a singular
        homography."""
        if motion is not None:
            back = np.asarray(motion.homography(), dtype=np.float64)
            try:
                return np.linalg.inv(back), back
            except np.linalg.LinAlgError:
                pass
        self.fallback_frames += 1
        return np.eye(3), np.eye(3)

    def process(self, frame: CameraFrame | np.ndarray, motion: FrameMotion | None) -> Detections:
        t0 = time.perf_counter()
        frame = as_camera_frame(frame, self._shape)
        check_motion(motion)
        gray = np.ascontiguousarray(frame.gray)
        p = self.params
        if self._w is None:
            h, w = gray.shape
            if h < 2 or w < 2:
                raise ValueError(f"{self.name}: expected frames of at least 2 x 2 px (the bilinear warp), found "
                                 f"{w} x {h}")
            self._shape = (h, w)
            # one (H, W) plane per Gaussian and parameter: the kernel's update stores rows of them, vectorised
            self._w, self._m, self._v, self._w2, self._m2, self._v2 = (np.empty((p.k, h, w), np.float32)
                                                                       for _ in range(6))
            self._background = np.empty((h, w), np.float32)
            self._bw = np.empty((h, w), np.uint8)
            _kernels.gmm_init(*(np.transpose(a, (1, 2, 0)) for a in (self._w, self._m, self._v)), gray, p.s0_sq)
            self._prev = gray
            return Detections(np.zeros(gray.shape, bool), (), DetectorStats(0, 0, time.perf_counter() - t0))
        if self.registration is Registration.FEATURES:
            hmat = self._homography(self._prev, gray)
            try:
                back = np.linalg.inv(hmat)
            except np.linalg.LinAlgError:  # a degenerate RANSAC fit: no registration this frame
                self.fallback_frames += 1
                hmat = back = np.eye(3)
        else:
            hmat, back = self._motion_homographies(motion)
        self.last_homography = hmat
        step = _kernels.step_warp3 if p.k == 3 else _kernels.step_warp
        decide_before = self.registration_px is not None
        # the warp, the fill of the uncovered band and the GMM update in one pass (detector/_kernels.py)
        step(self._w, self._m, self._v, self._w2, self._m2, self._v2, gray, self._background, self._bw, back,
             p.alpha_w, p.d * p.d, p.t, p.w0, p.s0_sq, p.min_var,
             self.registration_px if decide_before else 0.0, decide_before)
        self._w, self._w2 = self._w2, self._w
        self._m, self._m2 = self._m2, self._m
        self._v, self._v2 = self._v2, self._v
        self._prev = gray
        mask = (_kernels.two_1d_median_u8(self._bw, p.median_window) if p.median_window > 1
                else self._bw.astype(bool))
        boxes = find_objects(mask, p.min_area_px)
        return Detections(mask, boxes, DetectorStats(int(np.count_nonzero(mask)), len(boxes),
                                                     time.perf_counter() - t0))


def make_homo_imu(**params) -> HomographyGmmDetector:
    """``homo-imu``: ``HomographyGmmDetector`` with ``registration=Registration.MOTION`` (keyword parameters as
    that class's)."""
    return HomographyGmmDetector(registration=Registration.MOTION, **params)


#: sw-warp's registration uncertainty (px) in its gradient threshold, measured on the library (docs/detector.md)
SW_WARP_REGISTRATION_PX = 1.25


def make_sw_warp(*, registration_px: float = SW_WARP_REGISTRATION_PX, **params) -> HomographyGmmDetector:
    """``sw-warp``: homo-imu's model, warped bilinearly every frame along the motion argument's homography, with
    sw-subpix's decision rule (``HomographyGmmDetector``'s ``registration_px``); keyword parameters as that
    class's."""
    return HomographyGmmDetector(registration=Registration.MOTION, registration_px=registration_px, **params)


class OracleDetector:
    """``oracle`` — NOT A DETECTOR: returns the ground truth. For fast policy work and as the upper bound in
    reports, where it is always labelled as the oracle.

    Rendered frames (with ``instance_ids``): mask = instance ids > 0, boxes = the frame's ground-truth object boxes.
    Physics-only frames (``Simulation(render=False)``: an empty (0, 0) ``gray``, no ``instance_ids``, ``objects``
    from geometry and ``intrinsics`` set): boxes = the object boxes, mask = those boxes filled, at the intrinsics'
    size (H, W). Raises ValueError on a bare image or a frame with neither instance ids nor intrinsics.
    """

    name = "oracle"
    is_oracle = True

    def __init__(self, min_area_px: int = 1):
        self.min_area_px = int(min_area_px)
        self._shape: tuple[int, int] | None = None

    def reset(self) -> None:
        self._shape = None

    def process(self, frame: CameraFrame | np.ndarray, motion: FrameMotion | None) -> Detections:
        t0 = time.perf_counter()
        physics_only = (isinstance(frame, CameraFrame) and frame.instance_ids is None
                        and isinstance(frame.gray, np.ndarray) and frame.gray.size == 0
                        and frame.intrinsics is not None)
        if physics_only:
            check_motion(motion)
            shape = (frame.intrinsics.height_px, frame.intrinsics.width_px)
            if self._shape is not None and shape != self._shape:
                raise ValueError(f"frame {frame.index}: expected shape {self._shape} (the detector's model), "
                                 f"found intrinsics of {shape}")
        else:
            frame = as_camera_frame(frame, self._shape)
            check_motion(motion)
            if frame.instance_ids is None:
                raise ValueError(f"oracle: frame {frame.index}: expected ground truth (instance_ids, or a "
                                 f"physics-only frame with intrinsics), found none (the oracle only runs on "
                                 f"simulated frames)")
            shape = frame.gray.shape
        self._shape = shape
        boxes = sorted((Box(o.box.x0, o.box.y0, o.box.x1, o.box.y1, o.box.area_px) for o in frame.objects
                        if o.box.area_px >= self.min_area_px or o.visible_px >= self.min_area_px),
                       key=lambda b: (b.y0, b.x0, b.y1, b.x1, b.area_px))
        if physics_only:
            mask = np.zeros(shape, bool)
            for b in boxes:
                mask[b.y0:b.y1 + 1, b.x0:b.x1 + 1] = True
        else:
            mask = np.asarray(frame.instance_ids) > 0
        return Detections(mask, tuple(boxes), DetectorStats(int(np.count_nonzero(mask)), len(boxes),
                                                            time.perf_counter() - t0))
