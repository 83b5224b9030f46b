"""Camera (sensor) model applied to every rendered frame: what a detector sees instead of rasteriser output.

Pipeline, in this order, for an (H, W, 3) RGB frame (``CameraModelConfig`` field names in backticks):

1. **Anti-aliasing** (before this model; ``CameraConfig`` fields). The rasteriser samples each pixel at one point,
   so a geometric edge (a building, a pole, the ground's far edge) jumps by whole pixels while the camera turns by
   fractions of one, and every such edge flickers; textures are already filtered (mipmaps) and do not. A wider PSF
   lowers the size of each jump but not the share of edge pixels whose jump crosses the detector's threshold T (a
   1-px step of an edge of contrast C changes a pixel by C · erf(0.5 / (σ√2)): 0.59 C at σ 0.6, 0.38 C at σ 1.0,
   still above 35 DN for ~200 DN edges). The default, ``CameraConfig.edge_antialiasing`` (sim/edge_aa.py),
   computes each geometric edge's sub-pixel position from the scene's geometry and gives the straddling pixels
   their area share: it leaves mostly poles and slivers narrower than a pixel, which the raster shows or drops
   whole. 4× MSAA (``CameraConfig.multisample``, which turns edge anti-aliasing off) also resolves those, at a
   higher cost on llvmpipe (per-sample depth and colour work plus a resolve; the sample count cannot be lowered
   below 4 there): the setting for thin-structure studies, or on a GPU. ``supersample`` = N > 1 renders at
   (N·H, N·W) and averages each N×N block (``cv2.resize(..., INTER_AREA)``, the exact box filter); edge
   anti-aliasing then works at the render's size, where the thin poles are N times as wide. The flicker and the
   frame rate of each setting are tabled in docs/rendering.md.
2. **Lens blur (PSF).** A Gaussian point-spread function of standard deviation ``psf_sigma_px`` (pixels), separable,
   ``cv2.GaussianBlur`` with reflected borders. Real lenses + sensors resolve about 0.5–1 px; the PSF also turns the
   residual aliasing steps of step 1 into ramps.
3. **Motion blur** (``motion_blur``; off by default). The image of the background moves by
   ``blur_px = (dx, dy)`` pixels during the exposure ``exposure_s`` (the camera computes it from its angular rate:
   ``(dx, dy) = exposure_s · (-f_x ω_y, f_y ω_x)`` with ω in OpenCV camera axes, i.e. the image velocity of the
   principal point under a pure rotation). The frame is convolved with a line kernel of that length and direction,
   centred (the exposure is centred on the frame time). Spatially invariant: roll (rotation about the optical axis),
   translation parallax and the intruders' own motion are not blurred. A line shorter than 0.25 px is skipped.
4. **Sensor noise, gain and quantisation.** Let ``s`` be the blurred signal in 8-bit digital numbers (DN) at gain 1,
   with 255 DN = full well (the rendered brightness is taken as a correctly exposed image: ``exposure_s`` sets only
   the motion-blur integration time, as an auto-exposure camera holds brightness). Electrons ``e = s · FW / 255``
   with ``FW = full_well_e``. Photon shot noise has variance ``e`` electrons², i.e. ``s · 255 / FW`` DN²; read noise
   ``read_noise_dn`` (DN, std) adds in quadrature; the digital ``gain`` g scales signal and noise:

       out = clip(round(g · (s + sqrt(s · 255 / FW + read_noise_dn²) · n)), 0, 255),   n ~ N(0, 1) per pixel and channel

   (the Gaussian limit of Poisson shot noise, exact enough above a few electrons). ``full_well_e = inf`` and
   ``read_noise_dn = 0`` give a noise-free camera.

Gray = luma of the final RGB (``cv2.cvtColor(rgb, COLOR_RGB2GRAY)``: 0.299 R + 0.587 G + 0.114 B), done by the caller.

Random numbers: per frame one 63-bit seed is drawn from the camera's ``numpy.random.Generator``; the noise of that
frame comes from a counter-based stream keyed by that seed: 64-bit word j of the frame is the splitmix64 finaliser of
``seed + (j + 1) · 0x9E3779B97F4A7C15``, and each word gives four 14-bit indices (one per 16-bit quarter) into an
inverse-CDF table of the standard normal (2^14 levels, truncated at ±3.8σ, rescaled to unit variance). Every frame
and every value gets fresh deviates, no noise bank is reused: frame seeds s1, s2 give overlapping word sequences
only if (s2 - s1) times the inverse of that odd constant mod 2^64 is within one frame's word count (230 400 at
640×480) of 0, probability ~2^-45 per pair of frames. Being counter-based, the words of a row are computed in one
vectorised loop rather than a serial generator chain (timings: docs/rendering.md). Bit-identical for the same seed:
same seed + same input ⇒ same output.

Speed: everything after the render is one pass of OpenCV (resize, blur) plus one numba kernel (noise, gain,
quantisation and the GL bottom-up row flip, fused), all single-threaded, on reused buffers.
"""

from __future__ import annotations

import functools
import math
from statistics import NormalDist

import cv2
import numba
import numpy as np

from scenarios.schema import CameraModelConfig, check_fields

#: Bits per normal deviate (an index into the inverse-CDF table; four deviates per 64-bit random word).
NORMAL_TABLE_BITS = 14
#: Motion-blur lines shorter than this (pixels) are not applied: below the PSF, invisible.
MIN_MOTION_BLUR_PX = 0.25


@functools.cache
def _normal_table(bits: int = NORMAL_TABLE_BITS) -> np.ndarray:
    """Inverse CDF of N(0, 1) at the 2**bits cell midpoints, rescaled to unit variance; float32 (2**bits,),
    read-only (computed once per process: every camera, and every ``reset``, shares it)."""
    n = 1 << bits
    dist = NormalDist()
    table = np.array([dist.inv_cdf((i + 0.5) / n) for i in range(n)], dtype=np.float64)
    table /= table.std()  # the truncated, discretised table has variance slightly below 1
    out = table.astype(np.float32)
    out.setflags(write=False)
    return out


#: splitmix64 constants (Steele, Lea & Flood 2014; the finaliser of Java's SplittableRandom).
_GOLDEN_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@numba.njit(cache=True, nogil=True)
def _sensor_kernel(src, flip_rows, mean_lut, sigma_lut, normal_table, seed, out, words):  # pragma: no cover - numba
    """out[y, x, c] = clip(round(mean_lut[s] + sigma_lut[s] * n), 0, 255) with s = src[y', x, c].

    src, out: (H, W, 3) uint8, C-contiguous; y' = H-1-y when flip_rows (GL images are bottom-up). words: uint64
    scratch of ceil(3W / 4) words. n: the normal deviate ``normal_table[i & (2**14 - 1)]`` for the i-th 16-bit
    quarter of the frame's random words; word j (counted over the whole frame, row-major) is the splitmix64
    finaliser of ``seed + (j + 1) * golden_gamma``: counter-based, so the words of a row are computed in one
    vectorised loop (no serial state), and branch-free clipping keeps the per-value loop short.
    """
    h = src.shape[0]
    n_row = src.shape[1] * src.shape[2]
    src2 = src.reshape(h, n_row)
    out2 = out.reshape(h, n_row)
    n_words = words.shape[0]
    quarters = words.view(np.uint16)  # little-endian: quarter 4j + k = bits 16k..16k+15 of word j
    key = np.uint64(seed)
    s30, s27, s31 = np.uint64(30), np.uint64(27), np.uint64(31)
    mask = np.uint16((1 << NORMAL_TABLE_BITS) - 1)
    lo, hi, half = np.float32(0.0), np.float32(255.0), np.float32(0.5)
    for y in range(h):
        first = np.uint64(y * n_words + 1)
        for j in range(n_words):
            z = key + (first + np.uint64(j)) * _GOLDEN_GAMMA
            z = (z ^ (z >> s30)) * _MIX1
            z = (z ^ (z >> s27)) * _MIX2
            words[j] = z ^ (z >> s31)
        row_in = src2[h - 1 - y] if flip_rows else src2[y]
        row_out = out2[y]
        for i in range(n_row):
            a = row_in[i]
            v = mean_lut[a] + sigma_lut[a] * normal_table[quarters[i] & mask]
            # clip, then round half up: the same as clip(round(v)) for v in [0, 255]
            row_out[i] = np.uint8(np.int32(min(max(v, lo), hi) + half))


@numba.njit(cache=True, nogil=True)
def _flip_copy_kernel(src, flip_rows, out):  # pragma: no cover - numba
    """Noise-free, gain-1 path: copy with the optional row flip."""
    h = src.shape[0]
    for y in range(h):
        out[y] = src[h - 1 - y] if flip_rows else src[y]


def motion_blur_kernel(blur_px: tuple[float, float]) -> np.ndarray:
    """Normalised float32 line kernel for an image displacement ``blur_px = (dx, dy)`` (pixels) during the exposure.

    The segment from -blur/2 to +blur/2 is sampled at 8 points per pixel of length and each sample is splatted
    bilinearly, so sub-pixel lengths and any direction are represented. Shape (k, k), k odd.
    """
    dx, dy = float(blur_px[0]), float(blur_px[1])
    length = math.hypot(dx, dy)
    half = int(math.ceil(length / 2.0)) + 1
    k = 2 * half + 1
    kernel = np.zeros((k, k), np.float64)
    n = max(2, int(math.ceil(length * 8)))
    for t in np.linspace(-0.5, 0.5, n):
        x, y = half + t * dx, half + t * dy
        x0, y0 = int(math.floor(x)), int(math.floor(y))
        fx, fy = x - x0, y - y0
        kernel[y0, x0] += (1 - fx) * (1 - fy)
        kernel[y0, x0 + 1] += fx * (1 - fy)
        kernel[y0 + 1, x0] += (1 - fx) * fy
        kernel[y0 + 1, x0 + 1] += fx * fy
    return (kernel / kernel.sum()).astype(np.float32)


def validate_config(config: CameraModelConfig, source: str = "CameraModel") -> None:
    """Raise ScenarioError (a ValueError) naming ``source``, the field (``CameraModelConfig.<name>``), the expected
    and the found value for a config out of the schema's ranges (``scenarios.schema.RULES``, which the loader
    applies too; ``full_well_e`` may be inf: no shot noise)."""
    check_fields(config, source, prefix="CameraModelConfig.")


class CameraModel:
    """Seeded sensor model for ``width_px`` × ``height_px`` frames (see the module docstring for the equations).

    ``rng`` is the camera's ``numpy.random.Generator`` (one draw per frame). Buffers are reused between frames:
    the array :meth:`apply` returns is new each call only when ``out`` is None.
    """

    def __init__(self, config: CameraModelConfig, width_px: int, height_px: int, rng: np.random.Generator):
        validate_config(config)
        if width_px < 1 or height_px < 1:
            raise ValueError(f"CameraModel: expected a positive frame size, found {width_px}x{height_px}")
        self.config = config
        self.width_px = int(width_px)
        self.height_px = int(height_px)
        self.supersample = int(config.supersample)
        self._rng = rng
        levels = np.arange(256, dtype=np.float64)
        shot_var_dn2 = levels * 255.0 / config.full_well_e  # 0 for an infinite full well
        self.mean_lut = (config.gain * levels).astype(np.float32)
        self.sigma_lut = (config.gain * np.sqrt(shot_var_dn2 + config.read_noise_dn**2)).astype(np.float32)
        self.noise_free = bool(np.all(self.sigma_lut == 0.0)) and config.gain == 1.0
        self._normal_table = _normal_table()
        shape = (self.height_px, self.width_px, 3)
        self._small = np.empty(shape, np.uint8)
        self._blurred = np.empty(shape, np.uint8)
        self._blurred2 = np.empty(shape, np.uint8)
        self._words = np.empty(-(-3 * self.width_px // 4), np.uint64)  # random words of one row

    @property
    def render_size_px(self) -> tuple[int, int]:
        """(width, height) the scene must be rendered at: the frame size times ``supersample``."""
        return self.width_px * self.supersample, self.height_px * self.supersample

    def apply(
        self,
        rendered: np.ndarray,
        *,
        flip_rows: bool = False,
        blur_px: tuple[float, float] = (0.0, 0.0),
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Turn a rendered RGB frame into a camera frame.

        rendered: (N·H, N·W, 3) uint8 (N = ``supersample``), rows top-down, or bottom-up with ``flip_rows`` (as
        ``mjr_readPixels`` returns them; the flip is fused into the last pass). blur_px: background image motion
        during the exposure, pixels, in top-down image axes (used only when ``motion_blur`` is on).
        Returns (H, W, 3) uint8, top-down.
        """
        want = (self.height_px * self.supersample, self.width_px * self.supersample, 3)
        if rendered.shape != want or rendered.dtype != np.uint8:
            raise ValueError(
                f"CameraModel.apply: expected a {want} uint8 image, found {rendered.shape} {rendered.dtype}"
            )
        if out is None:
            out = np.empty((self.height_px, self.width_px, 3), np.uint8)
        img = rendered
        if self.supersample > 1:
            cv2.resize(img, (self.width_px, self.height_px), dst=self._small, interpolation=cv2.INTER_AREA)
            img = self._small
        if self.config.psf_sigma_px > 0.0:
            cv2.GaussianBlur(img, (0, 0), self.config.psf_sigma_px, dst=self._blurred, borderType=cv2.BORDER_REFLECT_101)
            img = self._blurred
        if self.config.motion_blur:
            dx, dy = float(blur_px[0]), float(blur_px[1])
            if math.hypot(dx, dy) >= MIN_MOTION_BLUR_PX:
                if flip_rows:
                    dy = -dy  # the image is still bottom-up here
                dst = self._blurred2 if img is self._blurred else self._blurred
                cv2.filter2D(img, -1, motion_blur_kernel((dx, dy)), dst=dst, borderType=cv2.BORDER_REFLECT_101)
                img = dst
        seed = int(self._rng.integers(1, 2**63 - 1))  # drawn every frame, so the stream does not depend on config
        if self.noise_free:
            _flip_copy_kernel(img, flip_rows, out)
        else:
            _sensor_kernel(img, flip_rows, self.mean_lut, self.sigma_lut, self._normal_table, seed, out, self._words)
        return out

    def noise_std_dn(self, signal_dn: float) -> float:
        """Output noise standard deviation (DN) for a noise-free input level ``signal_dn`` (0..255, gain 1)."""
        s = float(signal_dn)
        return self.config.gain * math.sqrt(s * 255.0 / self.config.full_well_e + self.config.read_noise_dn**2)


def to_gray(rgb: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Luma of an (H, W, 3) uint8 RGB image: (H, W) uint8 (ITU-R BT.601 weights, as OpenCV)."""
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY, dst=out)
