"""The float GMM detectors: ``sw`` (the paper's modified GMM), ``sw-carry`` (no cumulative resampling) and ``gmm``
(the same GMM without compensation). The algorithm, signs and index conventions are docs/algorithm.md's.

State: three (H, W, K) float32 arrays (weight w, mean m, variance s²), K contiguous per pixel, double buffered (the
compensation reads neighbours that an in-place update would already have overwritten). Per frame one fused numba
kernel (detector/_kernels.py) compensates, updates, normalises and thresholds; then the shared median filters and the
object finder (detector/postprocess.py) run on the BW image.
"""

from __future__ import annotations

import enum
import math
import time

import numpy as np

from detector import _kernels
from detector.base import as_camera_frame, check_motion
from detector.params import GmmParams
from detector.postprocess import find_objects
from detector.types import CameraFrame, Detections, DetectorStats, FrameMotion


class CompensationMode(enum.Enum):
    """How the background model follows the camera's ego-motion."""

    NONE = "none"  # plain GMM: the model never moves (the paper's "GMM based BS" row)
    INTERPOLATE = "interpolate"  # the paper: integer shift + fractional interpolation of every memory, every frame
    CARRY = "carry"  # integer shifts only (per pixel along the rotation); the fractional remainder is carried
    SUBPIX = "subpix"  # moved as CARRY; learned from and compared with the frame at the sub-pixel position


def split_offset(p: float) -> tuple[int, float]:
    """Eqs. 10–11 on the sampling offset p = -d (docs/algorithm.md): I = ceil(p), f = I - p with 0 <= f < 1."""
    i = math.ceil(p)
    return int(i), float(i - p)


def carry_round(p_acc: float) -> int:
    """The integer shift sw-carry applies for an accumulated offset: round half up, n = floor(p_acc + 0.5), so
    the remainder p_acc - n lies in [-0.5, 0.5)."""
    return int(math.floor(p_acc + 0.5))


class ModifiedGmmDetector:
    """GMM background subtraction with ego-motion compensation of the model (Cho et al. 2018, eqs. 1–17).

    Parameters: ``params`` (GmmParams) or its fields as keywords; ``mode`` a CompensationMode (or its value);
    ``registration_px`` (mode SUBPIX only): BW is |X - B| > T + registration_px · (|∂B/∂x| + |∂B/∂y|), the
    gradient in gray levels per pixel, so an edge of the background that the model is off by a fraction of a pixel
    does not become foreground (0: the plain threshold). ``process(frame, motion)``: frame (H, W) uint8 or a CameraFrame; motion the background shift since the previous
    frame in pixels (FrameMotion; None = 0). Returns Detections with the median-filtered mask (H, W) bool and the
    boxes of its 8-connected regions of at least ``min_area_px`` pixels.
    """

    def __init__(self, params: GmmParams | None = None, *, mode: CompensationMode | str = CompensationMode.INTERPOLATE,
                 name: str | None = None, registration_px: float = 0.0, **param_kwargs):
        if params is not None and param_kwargs:
            raise ValueError(f"ModifiedGmmDetector: expected params or keyword parameters, found both "
                             f"({sorted(param_kwargs)})")
        self.params = params if params is not None else GmmParams.from_kwargs(**param_kwargs)
        try:
            self.mode = CompensationMode(mode)
        except ValueError:
            raise ValueError(f"ModifiedGmmDetector: mode: expected one of {[m.value for m in CompensationMode]}, "
                             f"found {mode!r}") from None
        if not (math.isfinite(registration_px) and registration_px >= 0.0):
            raise ValueError(f"ModifiedGmmDetector: registration_px: expected a finite value >= 0 (pixels), found "
                             f"{registration_px!r}")
        if registration_px and self.mode is not CompensationMode.SUBPIX:
            raise ValueError(f"ModifiedGmmDetector: registration_px applies to mode 'subpix' only, found mode "
                             f"{self.mode.value!r} with registration_px={registration_px!r}")
        self.registration_px = float(registration_px)
        default_names = {CompensationMode.NONE: "gmm", CompensationMode.INTERPOLATE: "sw",
                         CompensationMode.CARRY: "sw-carry", CompensationMode.SUBPIX: "sw-subpix"}
        self.name = name or default_names[self.mode]
        self.reset()

    # -- state ---------------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the model; the next frame initialises it (w = (1, 0, ..), m = X, s² = s0²)."""
        self._shape: tuple[int, int] | None = None
        self._w = self._m = self._v = None
        self._w2 = self._m2 = self._v2 = None
        self._bw = None
        self._background = None  # sw-subpix: each cell's B before this frame's update, (H, W) float32
        # sw-carry and sw-subpix: per model cell, the sub-pixel offset of the scene point it describes from the pixel it sits
        # at in the current frame (x, y), pixels, about [-0.5, 0.5): the remainder not yet applied
        self._off_x = self._off_y = self._off_x2 = self._off_y2 = None

    @property
    def shape(self) -> tuple[int, int] | None:
        """(H, W) of the model, or None before the first frame."""
        return self._shape

    @property
    def carry_px(self) -> tuple[float, float]:
        """sw-carry's remainder (x, y) of the sampling offset not yet applied, at the image centre: the model's
        pixel (u, v) describes the scene point that the current frame shows at (u - carry_x, v - carry_y). Under a
        pure translation the remainder is the same everywhere; under a rotation it varies (``offset_field_px``).
        (0, 0) for the other modes and before the first frame."""
        if self._off_x is None:
            return 0.0, 0.0
        h, w = self._shape
        return -float(self._off_x[h // 2, w // 2]), -float(self._off_y[h // 2, w // 2])

    def offset_field_px(self) -> tuple[np.ndarray, np.ndarray]:
        """sw-carry: copies of the per-cell offsets (x, y), each (H, W) float32, pixels: model cell (u, v) describes
        the scene point that the current frame shows at (u + off_x, v + off_y). Raises ValueError in other modes or
        before the first frame."""
        if self._off_x is None:
            raise ValueError(f"{self.name}: expected an offset field (sw-carry after its first frame), found none")
        return self._off_x.copy(), self._off_y.copy()

    def model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of the current model (w, m, s²), each (H, W, K) float32. Raises ValueError before the first frame."""
        if self._w is None:
            raise ValueError(f"{self.name}: expected a model, found none (no frame processed since reset)")
        return self._w.copy(), self._m.copy(), self._v.copy()

    def background(self) -> np.ndarray:
        """Background image B = Σ w_k m_k (eq. 8), (H, W) float32 gray levels."""
        if self._w is None:
            raise ValueError(f"{self.name}: expected a model, found none (no frame processed since reset)")
        return _kernels.gmm_background(self._w, self._m)

    @property
    def model_bytes_per_px(self) -> int:
        """Bytes of model state per pixel (w, m, s² for K Gaussians, float32; sw-carry also its two float32
        offsets), not counting the double buffer."""
        return 3 * self.params.k * 4 + (8 if self._carries else 0)

    @property
    def _carries(self) -> bool:
        return self.mode in (CompensationMode.CARRY, CompensationMode.SUBPIX)

    def _allocate(self, shape: tuple[int, int]) -> None:
        h, w = shape
        k = self.params.k
        self._w, self._m, self._v, self._w2, self._m2, self._v2 = (np.empty((h, w, k), np.float32) for _ in range(6))
        self._bw = np.zeros((h, w), np.uint8)  # the first frame writes no BW: raw_foreground() is then all 0
        if self._carries:
            self._off_x, self._off_y = np.zeros((h, w), np.float32), np.zeros((h, w), np.float32)
            self._off_x2, self._off_y2 = np.empty((h, w), np.float32), np.empty((h, w), np.float32)
        if self.mode is CompensationMode.SUBPIX:
            self._background = np.empty((h, w), np.float32)
        self._shape = (h, w)

    # -- processing ----------------------------------------------------------------------------------------------
    def process(self, frame: CameraFrame | np.ndarray, motion: FrameMotion | None) -> Detections:
        """One frame: compensate the model by ``motion`` (ignored in mode NONE), update it, threshold, filter, find."""
        t0 = time.perf_counter()
        frame = as_camera_frame(frame, self._shape)
        motion = check_motion(motion)
        gray = np.ascontiguousarray(frame.gray)
        p = self.params
        if self._w is None:
            self._allocate(gray.shape)
            _kernels.gmm_init(self._w, self._m, self._v, gray, p.s0_sq)
            mask = np.zeros(gray.shape, bool)  # the first frame defines the background: nothing moves yet
            return Detections(mask, (), DetectorStats(0, 0, time.perf_counter() - t0))
        args = (p.alpha_w, p.d * p.d, p.t, p.w0, p.s0_sq, p.min_var)
        k3 = p.k == 3  # the register-specialised kernels (same semantics) for the paper's K = 3
        step_integer = _kernels.step_integer3 if k3 else _kernels.step_integer
        step_interp = _kernels.step_interp_rows
        if self.mode is CompensationMode.NONE:
            step_integer(self._w, self._m, self._v, self._w2, self._m2, self._v2, gray, self._bw,
                                  0, 0, *args)
        elif self.mode is CompensationMode.CARRY:
            step_field = _kernels.step_field3 if k3 else _kernels.step_field
            step_field(self._w, self._m, self._v, self._w2, self._m2, self._v2, self._off_x, self._off_y,
                       self._off_x2, self._off_y2, gray, self._bw, motion.homography(), *args)
            self._off_x, self._off_x2 = self._off_x2, self._off_x
            self._off_y, self._off_y2 = self._off_y2, self._off_y
        elif self.mode is CompensationMode.SUBPIX:
            step_subpix = _kernels.step_subpix3 if k3 else _kernels.step_subpix
            step_subpix(self._w, self._m, self._v, self._w2, self._m2, self._v2, self._off_x, self._off_y,
                        self._off_x2, self._off_y2, gray, self._background, self._bw, motion.homography(),
                        p.alpha_w, p.d * p.d, p.t, p.w0, p.s0_sq, p.min_var, self.registration_px)
            self._off_x, self._off_x2 = self._off_x2, self._off_x
            self._off_y, self._off_y2 = self._off_y2, self._off_y
        else:
            # the sampling offset p = -d: the new model's (u, v) is the old model's (u - dx, v - dy)
            ix, fx = split_offset(-float(motion.dx_px))
            iy, fy = split_offset(-float(motion.dy_px))
            step_interp(self._w, self._m, self._v, self._w2, self._m2, self._v2, gray, self._bw,
                                 ix, iy, fx, fy, *args)
        self._w, self._w2 = self._w2, self._w
        self._m, self._m2 = self._m2, self._m
        self._v, self._v2 = self._v2, self._v
        mask = (_kernels.two_1d_median_u8(self._bw, p.median_window) if p.median_window > 1
                else self._bw.astype(bool))
        boxes = find_objects(mask, p.min_area_px)
        fg = int(np.count_nonzero(mask))
        return Detections(mask, boxes, DetectorStats(fg, len(boxes), time.perf_counter() - t0))

    def raw_foreground(self) -> np.ndarray:
        """The last BW image (eq. 9) before the median filters, (H, W) bool."""
        if self._bw is None:
            raise ValueError(f"{self.name}: expected a processed frame, found none")
        return self._bw.astype(bool)


def make_sw(**params) -> ModifiedGmmDetector:
    """``sw``: the paper's modified GMM (integer shift with fill, then interpolation x then y, every frame)."""
    return ModifiedGmmDetector(mode=CompensationMode.INTERPOLATE, **params)


def make_sw_carry(**params) -> ModifiedGmmDetector:
    """``sw-carry``: integer shifts only, the fractional remainder carried to the next frame (docs/algorithm.md)."""
    return ModifiedGmmDetector(mode=CompensationMode.CARRY, **params)


SUBPIX_REGISTRATION_PX = 2.0  # chosen on the library's cloudy twins and clear-sky scenarios (docs/detector.md)


def make_sw_subpix(*, registration_px: float = SUBPIX_REGISTRATION_PX, **params) -> ModifiedGmmDetector:
    """``sw-subpix``: moved as sw-carry (whole cells, remainder carried, never resampled); each cell learns the
    frame sampled at the point it describes and each pixel is compared with the background read at its own position
    (docs/detector.md, "sw-subpix"); the threshold grows by ``registration_px`` × the background's gradient there
    (see ``ModifiedGmmDetector``; 0 gives the plain threshold T)."""
    return ModifiedGmmDetector(mode=CompensationMode.SUBPIX, registration_px=registration_px, **params)


def make_plain_gmm(**params) -> ModifiedGmmDetector:
    """``gmm``: the same GMM without compensation (the motion argument is validated, then ignored)."""
    return ModifiedGmmDetector(mode=CompensationMode.NONE, **params)


PlainGmmDetector = make_plain_gmm


def compensate_reference(w: np.ndarray, m: np.ndarray, v: np.ndarray, frame: np.ndarray, motion: FrameMotion,
                         params: GmmParams, mode: CompensationMode = CompensationMode.INTERPOLATE,
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plain-numpy reference of the compensation step, staged exactly as docs/algorithm.md writes it.

    ``w``, ``m``, ``v``: the previous model, (H, W, K); ``frame``: the current gray image (H, W) uint8 (the fill
    of the means). INTERPOLATE: I = ceil(p), f = I - p with p = -d; S on the (H+1) × (W+1) grid with the fill; Sx
    (x first), then M' (y). CARRY/NONE: ``motion`` is taken as the integer shift to apply (p = -d must be
    integral), M' = S(u + 1, v + 1). Returns float64 arrays (H, W, K). Slow; for tests and for other models to
    compare against (the fused kernels are checked against it).
    """
    h, wd, k = w.shape
    px, py = -float(motion.dx_px), -float(motion.dy_px)
    if mode is CompensationMode.INTERPOLATE:
        ix, fx = split_offset(px)
        iy, fy = split_offset(py)
    else:
        if px != round(px) or py != round(py):
            raise ValueError(f"compensate_reference: expected an integer shift for mode {mode.value}, found "
                             f"({motion.dx_px}, {motion.dy_px})")
        ix, iy, fx, fy = int(round(px)), int(round(py)), 0.0, 0.0
    uu = np.arange(wd + 1)[None, :] + ix - 1  # source column of S(u, v)
    vv = np.arange(h + 1)[:, None] + iy - 1  # source row
    inside = (uu >= 0) & (uu < wd) & (vv >= 0) & (vv < h)
    src_r = np.clip(vv, 0, h - 1) * np.ones_like(uu)
    src_c = np.clip(uu, 0, wd - 1) * np.ones_like(vv)
    fill_x = frame.astype(np.float64)[np.minimum(np.arange(h + 1), h - 1)][:, np.minimum(np.arange(wd + 1), wd - 1)]
    out = []
    for plane, which in ((w, "w"), (m, "m"), (v, "v")):
        s = plane.astype(np.float64)[src_r, src_c]  # (H+1, W+1, K)
        fill = {"w": np.full((h + 1, wd + 1), params.w0), "v": np.full((h + 1, wd + 1), params.s0_sq),
                "m": fill_x}[which]
        s = np.where(inside[..., None], s, fill[..., None])
        sx = fx * s[:, :-1] + (1.0 - fx) * s[:, 1:]  # (H+1, W, K), eqs. 12–14
        out.append(fy * sx[:-1] + (1.0 - fy) * sx[1:])  # (H, W, K), eqs. 15–17
    return out[0], out[1], out[2]
