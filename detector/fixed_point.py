"""``fixed``: the bit-exact integer golden model of the RTL core (rtl_bridge/rtl/).

Same structure as docs/algorithm.md (integer shift onto the (H+1) × (W+1) grid S with the fill rules, x then y
interpolation, GMM update, weight normaliser, background, BW, two 1-D median filters, object finder), but every
quantity is an integer of the width the hardware has. The word widths, rounding and saturation rules are tabled in
rtl_bridge/rtl/README.md; in short:

* weight w: u16, Q1.15 (1.0 = 32768);  mean m: u16, Q8.8;  variance s²: u16, Q12.4 (saturates at 4095.9375).
* registers: α_w, w0 Q1.15; s0², min_var Q12.4; D² u8 Q4.4; T u16 Q8.8; dx, dy s24 Q15.8 (1/256 px).
* products are rounded half up: (a·b + 2^(s-1)) >> s (arithmetic shift for signed values).
* α_k = α_w / w_k: a 15-stage pipelined restoring divider, α_k = floor(α_w·2^15 / w_k) (Q1.15), and 1.0 (32768)
  when w_k <= α_w (the clamp α_k <= 1 of eq. 5, also covering w_k = 0).
* weight normaliser: r = floor(2^30 / Σw) (a 20-stage divider; r = 2^20 - 1 when Σw <= 2^10), w_k ← min((w_k·r +
  2^14) >> 15, 65535).

The ``MotionDriver`` turns FrameMotion into the per-frame registers (dx, dy, interpolator bypass) for both this
model and the RTL, so that both see exactly the same integers, in both schemes:

* ``sw`` (mode "interpolate"): dx_q8 = round_half_up(dx · 256); the core decomposes p = -dx_q8 into
  I = ceil(p / 256) and f = I·256 - p (Q.8) and interpolates.
* ``sw-carry`` (mode "carry"): the driver accumulates p_acc (Q.8 integer) += -dx_q8, applies n = floor((p_acc +
  128) / 256) as dx register -n·256 with the interpolator bypassed, and carries p_acc - 256 n.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from detector.base import as_camera_frame, check_motion
from detector.params import GmmParams
from detector.postprocess import find_objects, two_1d_median
from detector.types import CameraFrame, Detections, DetectorStats, FrameMotion

W_ONE = 1 << 15  # weight 1.0 in Q1.15
MOTION_FRAC_BITS = 8  # dx, dy registers: Q15.8
MOTION_BITS = 24  # signed register width
ALPHA_Q_BITS = 15  # quotient bits of the α_k divider
NORM_Q_BITS = 20  # quotient bits of the normaliser's reciprocal divider
NORM_DIVIDEND_SHIFT = 30  # r = 2^30 / Σw
U16_MAX = 0xFFFF

MODES = ("interpolate", "carry")


def _round_half_up(x: float) -> int:
    return int(np.floor(x + 0.5))


@dataclass(frozen=True)
class CoreRegisters:
    """The static (per-run) registers of the core, all integers (see the README table for formats)."""

    alpha_w_q15: int
    w0_q15: int
    s0_q4: int
    min_var_q4: int
    d2_q4: int
    t_q8: int
    min_area_px: int

    @staticmethod
    def from_params(p: GmmParams) -> CoreRegisters:
        """Quantise GmmParams (floats) to the register formats: round half up, saturate to the field."""
        def q(x: float, scale: int, lo: int, hi: int) -> int:
            return int(min(max(_round_half_up(x * scale), lo), hi))
        return CoreRegisters(
            alpha_w_q15=q(p.alpha_w, 1 << 15, 1, W_ONE - 1),
            w0_q15=q(p.w0, 1 << 15, 1, W_ONE - 1),
            s0_q4=q(p.s0_sq, 16, 1, U16_MAX),
            min_var_q4=q(p.min_var, 16, 1, U16_MAX),
            d2_q4=q(p.d * p.d, 16, 0, 255),
            t_q8=q(p.t, 256, 0, U16_MAX),
            min_area_px=int(min(p.min_area_px, (1 << 21) - 1)),
        )


@dataclass(frozen=True)
class FrameRegisters:
    """Per-frame registers: dx, dy (signed Q15.8 pixels, the background shift), interpolator bypass, init."""

    dx_q8: int
    dy_q8: int
    bypass: bool
    init: bool


def quantise_motion(d_px: float) -> int:
    """dx or dy in pixels → the signed Q15.8 register value (round half up, saturated to 24 bits)."""
    lim = (1 << (MOTION_BITS - 1)) - 1
    return int(min(max(_round_half_up(float(d_px) * (1 << MOTION_FRAC_BITS)), -lim), lim))


def decompose(d_q8: int, bypass: bool) -> tuple[int, int]:
    """The decomposition unit (eqs. 10–11) on one axis: p = -d; I = ceil(p / 256); f = I·256 - p in 0..255 (Q.8).
    With the interpolator bypassed f is forced to 0 (the fraction bits are ignored). Returns (I, f)."""
    p = -int(d_q8)
    i = (p + 255) >> 8
    f = (i << 8) - p
    return i, (0 if bypass else f)


class MotionDriver:
    """Turns FrameMotion into FrameRegisters for one stream of frames (shared by ``fixed`` and ``rtl``).

    ``mode``: "interpolate" (the paper, ``sw``) or "carry" (``sw-carry``: integer shifts with the interpolator
    bypassed, the fractional remainder carried in Q.8 by the driver).
    """

    def __init__(self, mode: str = "interpolate"):
        if mode not in MODES:
            raise ValueError(f"MotionDriver: mode: expected one of {MODES}, found {mode!r}")
        self.mode = mode
        self.reset()

    def reset(self) -> None:
        self._first = True
        self._acc_x = 0  # carry mode: accumulated sampling offset, Q.8 (integer), in [-128, 128)
        self._acc_y = 0

    def next(self, motion: FrameMotion) -> FrameRegisters:
        """Registers for the next frame; the first frame after reset is the init frame (motion ignored)."""
        if self._first:
            self._first = False
            return FrameRegisters(0, 0, self.mode == "carry", True)
        qx, qy = quantise_motion(motion.dx_px), quantise_motion(motion.dy_px)
        if self.mode == "interpolate":
            return FrameRegisters(qx, qy, False, False)
        self._acc_x -= qx
        self._acc_y -= qy
        nx = (self._acc_x + 128) >> 8
        ny = (self._acc_y + 128) >> 8
        self._acc_x -= nx << 8
        self._acc_y -= ny << 8
        lim = (1 << (MOTION_BITS - 1 - MOTION_FRAC_BITS)) - 1
        nx, ny = min(max(nx, -lim), lim), min(max(ny, -lim), lim)
        return FrameRegisters(-nx << 8, -ny << 8, True, False)

    @property
    def carry_q8(self) -> tuple[int, int]:
        """The carried remainder (x, y) in Q.8 (carry mode; always (0, 0) in interpolate mode)."""
        return self._acc_x, self._acc_y


@njit(cache=True, nogil=True, inline="always")
def _s_sample(w, m, v, gray, cc, rr, ix, iy, k, h, wd, w0, s0):
    """S(cc, rr) of docs/algorithm.md for Gaussian k: (w, m, s²) of the old model or the fill."""
    sc = cc + ix - 1
    sr = rr + iy - 1
    if 0 <= sc < wd and 0 <= sr < h:
        return np.int64(w[sr, sc, k]), np.int64(m[sr, sc, k]), np.int64(v[sr, sc, k])
    xr = rr if rr < h else h - 1
    xc = cc if cc < wd else wd - 1
    return np.int64(w0), np.int64(gray[xr, xc]) << 8, np.int64(s0)


@njit(cache=True, nogil=True, inline="always")
def _lerp(f, a, b):
    """Interpolator arithmetic: (f·a + (256 - f)·b + 128) >> 8, f in 0..255 (Q.8)."""
    return (f * a + (256 - f) * b + 128) >> 8


@njit(cache=True, nogil=True)
def fixed_step(w, m, v, w2, m2, v2, gray, bw, ix, iy, fx, fy, bypass, init,
               aw, w0, s0, minvar, d2q, tq):
    """One frame of the core: compensate (w, m, v) → update → write (w2, m2, v2) and BW.

    w, m, v, w2, m2, v2: (H, W, K) uint16 (Q1.15, Q8.8, Q12.4). gray: (H, W) uint8. bw: (H, W) uint8 out (0/1).
    ix, iy: integer parts, fx, fy: fractions (Q.8) from ``decompose``. init: write the initial model, BW = 0.
    """
    h, wd, kn = w.shape
    cw = np.zeros(8, np.int64)
    cm = np.zeros(8, np.int64)
    cv = np.zeros(8, np.int64)
    wu = np.zeros(8, np.int64)
    for r in range(h):
        interior_rows = 0 <= r + iy - 1 and r + iy < h
        for c in range(wd):
            xs = np.int64(gray[r, c]) << 8
            if init:
                for k in range(kn):
                    w2[r, c, k] = W_ONE if k == 0 else 0
                    m2[r, c, k] = xs
                    v2[r, c, k] = s0
                bw[r, c] = 0
                continue
            # -- camera motion compensator: integer shift + interpolation (or bypass) --
            for k in range(kn):
                if bypass and 0 <= r + iy < h and 0 <= c + ix < wd:
                    cw[k] = w[r + iy, c + ix, k]
                    cm[k] = m[r + iy, c + ix, k]
                    cv[k] = v[r + iy, c + ix, k]
                elif bypass:
                    a, b, e = _s_sample(w, m, v, gray, c + 1, r + 1, ix, iy, k, h, wd, w0, s0)
                    cw[k] = a
                    cm[k] = b
                    cv[k] = e
                elif interior_rows and 0 <= c + ix - 1 and c + ix < wd:
                    sc = c + ix - 1
                    sr = r + iy - 1
                    cw[k] = _lerp(fy, _lerp(fx, np.int64(w[sr, sc, k]), np.int64(w[sr, sc + 1, k])),
                                  _lerp(fx, np.int64(w[sr + 1, sc, k]), np.int64(w[sr + 1, sc + 1, k])))
                    cm[k] = _lerp(fy, _lerp(fx, np.int64(m[sr, sc, k]), np.int64(m[sr, sc + 1, k])),
                                  _lerp(fx, np.int64(m[sr + 1, sc, k]), np.int64(m[sr + 1, sc + 1, k])))
                    cv[k] = _lerp(fy, _lerp(fx, np.int64(v[sr, sc, k]), np.int64(v[sr, sc + 1, k])),
                                  _lerp(fx, np.int64(v[sr + 1, sc, k]), np.int64(v[sr + 1, sc + 1, k])))
                else:
                    w00, m00, v00 = _s_sample(w, m, v, gray, c, r, ix, iy, k, h, wd, w0, s0)
                    w10, m10, v10 = _s_sample(w, m, v, gray, c + 1, r, ix, iy, k, h, wd, w0, s0)
                    w01, m01, v01 = _s_sample(w, m, v, gray, c, r + 1, ix, iy, k, h, wd, w0, s0)
                    w11, m11, v11 = _s_sample(w, m, v, gray, c + 1, r + 1, ix, iy, k, h, wd, w0, s0)
                    cw[k] = _lerp(fy, _lerp(fx, w00, w10), _lerp(fx, w01, w11))
                    cm[k] = _lerp(fy, _lerp(fx, m00, m10), _lerp(fx, m01, m11))
                    cv[k] = _lerp(fy, _lerp(fx, v00, v10), _lerp(fx, v01, v11))
            # -- weight calculator + match (eq. 1): (X - m)² <= D² s²  in Q.16 --
            best = -1
            best_w = np.int64(-1)
            for k in range(kn):
                d = xs - cm[k]
                if d * d <= (d2q * cv[k]) << 8:
                    if cw[k] > best_w:
                        best = k
                        best_w = cw[k]
            if best >= 0:
                for k in range(kn):
                    t = (cw[k] * (W_ONE - aw) + (1 << 14)) >> 15
                    if k == best:
                        t += aw
                    wu[k] = t if t < U16_MAX else U16_MAX
                # α_k divider (eq. 5)
                wo = cw[best]
                if wo <= aw:
                    alpha = np.int64(W_ONE)
                else:
                    alpha = (aw << 15) // wo
                d = xs - cm[best]
                # mean calculator (eq. 3)
                mnew = cm[best] + ((alpha * d + (1 << 14)) >> 15)
                # variance calculator (eq. 4), with the old mean
                dd = (d * d + (1 << 11)) >> 12
                if dd > U16_MAX:
                    dd = U16_MAX
                vnew = cv[best] + ((alpha * (dd - cv[best]) + (1 << 14)) >> 15)
                if vnew < minvar:
                    vnew = minvar
                cm[best] = mnew
                cv[best] = vnew
            else:
                low = 0
                low_w = cw[0]
                for k in range(1, kn):
                    if cw[k] <= low_w:
                        low = k
                        low_w = cw[k]
                for k in range(kn):
                    wu[k] = cw[k]
                wu[low] = w0
                cm[low] = xs
                cv[low] = s0
            # -- weight normaliser: r = 2^30 / Σw --
            tot = np.int64(0)
            for k in range(kn):
                tot += wu[k]
            if tot <= (1 << 10):
                rcp = np.int64((1 << 20) - 1)
            else:
                rcp = (np.int64(1) << 30) // tot
            # -- background calculator (eq. 8) and background subtractor (eq. 9) --
            bsum = np.int64(0)
            for k in range(kn):
                wn = (wu[k] * rcp + (1 << 14)) >> 15
                if wn > U16_MAX:
                    wn = U16_MAX
                w2[r, c, k] = wn
                m2[r, c, k] = cm[k]
                v2[r, c, k] = cv[k]
                bsum += wn * cm[k]
            bg = (bsum + (1 << 14)) >> 15
            if bg > U16_MAX:
                bg = U16_MAX
            diff = xs - bg
            if diff < 0:
                diff = -diff
            bw[r, c] = 1 if diff > tq else 0


class FixedPointGmmDetector:
    """``fixed``: the integer golden model of the RTL core (bit-exact with ``rtl``), a detector in its own right.

    Parameters: ``params`` (GmmParams) or its fields as keywords; ``mode`` "interpolate" (the paper, like ``sw``,
    default) or "carry" (like ``sw-carry``: the interpolator bypassed, the remainder carried by the driver).
    ``process(frame, motion)``: frame (H, W) uint8 or CameraFrame, motion the background shift in pixels.
    Returns Detections (mask (H, W) bool after the two 1-D median filters, boxes sorted by (y0, x0, y1, x1, area)).
    State: (H, W, K) uint16 arrays w (Q1.15), m (Q8.8), s² (Q12.4), double buffered.
    """

    def __init__(self, params: GmmParams | None = None, *, mode: str = "interpolate", name: str | None = None,
                 **param_kwargs):
        if params is not None and param_kwargs:
            raise ValueError(f"FixedPointGmmDetector: expected params or keyword parameters, found both "
                             f"({sorted(param_kwargs)})")
        self.params = params if params is not None else GmmParams.from_kwargs(**param_kwargs)
        if mode not in MODES:
            raise ValueError(f"FixedPointGmmDetector: mode: expected one of {MODES}, found {mode!r}")
        self.mode = mode
        self.name = name or ("fixed" if mode == "interpolate" else "fixed-carry")
        self.regs = CoreRegisters.from_params(self.params)
        self.driver = MotionDriver(mode)
        self.reset()

    def reset(self) -> None:
        """Forget the model; the next frame initialises it."""
        self._shape: tuple[int, int] | None = None
        self._state = None
        self.driver.reset()
        self.last_frame_registers: FrameRegisters | None = None

    def model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of (w Q1.15, m Q8.8, s² Q12.4), each (H, W, K) uint16."""
        if self._state is None:
            raise ValueError(f"{self.name}: expected a model, found none (no frame processed since reset)")
        return tuple(a.copy() for a in self._state[:3])

    def step_raw(self, gray: np.ndarray, fr: FrameRegisters) -> np.ndarray:
        """Run one frame with explicit frame registers; returns the BW image (H, W) uint8 before the medians."""
        if self._state is None:
            h, w = gray.shape
            k = self.params.k
            self._state = [np.zeros((h, w, k), np.uint16) for _ in range(6)] + [np.zeros((h, w), np.uint8)]
            self._shape = (h, w)
        w, m, v, w2, m2, v2, bw = self._state
        ix, fx = decompose(fr.dx_q8, fr.bypass)
        iy, fy = decompose(fr.dy_q8, fr.bypass)
        g = self.regs
        fixed_step(w, m, v, w2, m2, v2, np.ascontiguousarray(gray), bw, ix, iy, fx, fy, fr.bypass, fr.init,
                   g.alpha_w_q15, g.w0_q15, g.s0_q4, g.min_var_q4, g.d2_q4, g.t_q8)
        self._state = [w2, m2, v2, w, m, v, bw]
        return bw

    def process(self, frame: CameraFrame | np.ndarray, motion: FrameMotion | None) -> Detections:
        """Compensate, update, threshold, filter, find (see the class docstring)."""
        t0 = time.perf_counter()
        frame = as_camera_frame(frame, self._shape)
        motion = check_motion(motion)
        fr = self.driver.next(motion)
        self.last_frame_registers = fr
        bw = self.step_raw(frame.gray, fr)
        mask = two_1d_median(bw, self.params.median_window)
        boxes = find_objects(mask, self.params.min_area_px)
        fg = int(np.count_nonzero(mask))
        return Detections(mask, boxes, DetectorStats(fg, len(boxes), time.perf_counter() - t0))


def make_fixed_carry(**params) -> FixedPointGmmDetector:
    """``fixed`` in the sw-carry scheme (interpolator bypassed, integer shifts, remainder carried)."""
    return FixedPointGmmDetector(mode="carry", **params)
