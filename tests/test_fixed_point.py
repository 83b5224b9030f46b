"""The fixed-point golden model (``fixed``): arithmetic building blocks, the motion driver, the compensation
convention, and its detection quality against the float detector on synthetic moving-camera scenes."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from detector.base import make_detector
from detector.fixed_point import (
    CoreRegisters,
    FixedPointGmmDetector,
    FrameRegisters,
    MotionDriver,
    decompose,
    quantise_motion,
)
from detector.params import GmmParams
from detector.types import FrameMotion


def _texture(h: int, w: int, seed: int, sigma: float = 2.5) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), sigma)
    return cv2.normalize(t, None, 20, 235, cv2.NORM_MINMAX).astype(np.float32)


def _view(tex: np.ndarray, ox: float, oy: float, h: int, w: int) -> np.ndarray:
    """Frame showing tex(u + ox, v + oy) (bilinear)."""
    m = np.float32([[1, 0, ox], [0, 1, oy]])
    return cv2.warpAffine(tex, m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)


def synthetic_scene(n: int, h: int, w: int, seed: int, speed: float = 1.5):
    """Moving-camera scene: frames (uint8), motions (FrameMotion), GT masks (bool). Two moving squares."""
    rng = np.random.default_rng(seed)
    tex = _texture(h + 200, w + 200, seed)
    ox, oy = 100.0, 100.0
    objs = [[rng.uniform(10, w - 30), rng.uniform(10, h - 30), rng.uniform(-2, 2), rng.uniform(-2, 2),
             rng.choice([10.0, 245.0]), int(rng.integers(8, 14))] for _ in range(2)]
    frames, motions, gts = [], [], []
    for i in range(n):
        vx, vy = (rng.uniform(-speed, speed), rng.uniform(-speed, speed)) if i else (0.0, 0.0)
        ox += vx
        oy += vy
        img = _view(tex, ox, oy, h, w)
        gt = np.zeros((h, w), bool)
        for o in objs:
            o[0] = min(max(o[0] + o[2], 0), w - o[5] - 1)
            o[1] = min(max(o[1] + o[3], 0), h - o[5] - 1)
            x, y, s = int(o[0]), int(o[1]), o[5]
            img[y:y + s, x:x + s] = o[4]
            gt[y:y + s, x:x + s] = True
        noise = rng.normal(0, 2.0, (h, w)).astype(np.float32)
        frames.append(np.clip(img + noise, 0, 255).astype(np.uint8))
        motions.append(FrameMotion(-vx, -vy))
        gts.append(gt)
    return frames, motions, gts


def pooled_f(det, frames, motions, gts, skip: int = 5) -> float:
    tp = fp = fn = 0
    for i, (g, m, gt) in enumerate(zip(frames, motions, gts, strict=True)):
        d = det.process(g, m)
        if i < skip:
            continue
        tp += int(np.count_nonzero(d.mask & gt))
        fp += int(np.count_nonzero(d.mask & ~gt))
        fn += int(np.count_nonzero(~d.mask & gt))
    p = tp / max(tp + fp, 1)
    r = tp / max(tp + fn, 1)
    return 2 * p * r / max(p + r, 1e-12)


def test_registry_builds_fixed():
    d = make_detector("fixed")
    assert isinstance(d, FixedPointGmmDetector) and d.name == "fixed"


@pytest.mark.parametrize("d_px", [0.0, 0.3, -0.3, 1.0, -1.0, 2.75, -2.75, 7.999, -8.0, 0.5, -0.5])
def test_decomposition_matches_eqs_10_11(d_px):
    """I = ceil(p), f = I - p for p = -d, on the Q.8 grid."""
    q = quantise_motion(d_px)
    i, f = decompose(q, bypass=False)
    p = -q / 256.0
    assert i == math.ceil(p)
    assert f / 256.0 == pytest.approx(i - p, abs=1e-12)
    assert 0 <= f < 256
    assert decompose(q, bypass=True) == (i, 0)


def test_register_quantisation():
    """Q.15 rates, Q.4 variances and D², Q.8 threshold, rounded to nearest (explicit values, not the defaults)."""
    p = GmmParams(alpha_w=0.02, w0=0.05, s0_sq=225.0, min_var=16.0, d=2.5, t=25.0)
    r = CoreRegisters.from_params(p)
    assert (r.alpha_w_q15, r.w0_q15, r.s0_q4, r.min_var_q4, r.d2_q4, r.t_q8) == (655, 1638, 3600, 256, 100, 6400)


def test_carry_driver_matches_float_rule():
    """sw-carry in Q.8: the applied shifts are floor(p_acc + 0.5), the remainder stays in [-0.5, 0.5)."""
    rng = np.random.default_rng(3)
    drv = MotionDriver("carry")
    assert drv.next(FrameMotion(0, 0)).init
    acc = 0.0
    applied = 0
    for _ in range(500):
        dx = float(rng.uniform(-3, 3))
        fr = drv.next(FrameMotion(dx, 0.0))
        assert fr.bypass and fr.dx_q8 % 256 == 0
        acc += -quantise_motion(dx) / 256.0
        n = -fr.dx_q8 // 256
        applied += n
        assert n == math.floor(acc - (applied - n) + 0.5)
        assert -0.5 <= acc - applied < 0.5
    assert abs(drv.carry_q8[0]) <= 128


def _installed(model: tuple[np.ndarray, np.ndarray, np.ndarray], **params) -> FixedPointGmmDetector:
    """A ``fixed`` detector whose current model is ``model`` (w, m, s²), each (H, W, K) uint16."""
    det = FixedPointGmmDetector(**params)
    h, w, _ = model[0].shape
    det._state = [a.copy() for a in model] + [np.empty_like(a) for a in model] + [np.zeros((h, w), np.uint8)]
    det._shape = (h, w)
    return det


def test_zero_motion_keeps_model_and_integer_shift_is_exact_copy():
    """The compensator alone, observed through an update that passes it through: with D = 0 (D² rounds to 0 in
    Q4.4) and every mean off the Q8.8 integer grid no Gaussian matches, so the two heavier Gaussians' (m, s²) leave
    the update exactly as the compensator handed them (eq. 7 replaces only the lightest). Zero motion hands over M
    itself; an integer background shift (dx, dy) = (3, -2) hands over M(u - 3, v + 2), a bit-exact copy, in both
    interpolate and bypass mode, with the uncovered band filled by (w0, X, s0²)."""
    rng = np.random.default_rng(0)
    h, w, k = 24, 32, 3
    wq = np.broadcast_to(np.array([20000, 8000, 4768], np.uint16), (h, w, k)).copy()  # lightest: k = 2
    mq = (rng.integers(0, 255, (h, w, k)) * 256 + rng.integers(1, 256, (h, w, k))).astype(np.uint16)
    vq = rng.integers(16, 4000, (h, w, k)).astype(np.uint16)
    g = rng.integers(0, 256, (h, w), dtype=np.uint8)
    params = dict(d=0.1)
    assert CoreRegisters.from_params(GmmParams(**params)).d2_q4 == 0

    det = _installed((wq, mq, vq), **params)
    det.step_raw(g, FrameRegisters(0, 0, False, False))
    _, m0, v0 = det.model()
    np.testing.assert_array_equal(m0[..., :2], mq[..., :2])  # zero motion keeps the model
    np.testing.assert_array_equal(v0[..., :2], vq[..., :2])
    np.testing.assert_array_equal(m0[..., 2], g.astype(np.uint16) << 8)  # the lightest replaced by X (eq. 7)

    for bypass in (True, False):
        det = _installed((wq, mq, vq), **params)
        det.step_raw(g, FrameRegisters(3 * 256, -2 * 256, bypass, False))
        _, ms, vs = det.model()
        # new (u, v) = old (u - 3, v + 2): rows 0..h-3 and columns 3..w-1 are covered by the old model
        np.testing.assert_array_equal(ms[:h - 2, 3:, :2], mq[2:, :w - 3, :2], err_msg=f"bypass={bypass}")
        np.testing.assert_array_equal(vs[:h - 2, 3:, :2], vq[2:, :w - 3, :2], err_msg=f"bypass={bypass}")
        band = np.ones((h, w), bool)
        band[:h - 2, 3:] = False
        # uncovered: every Gaussian is the fill (w0, X, s0²) with X read at S(u + 1, v + 1), clamped to the frame
        # (docs/algorithm.md); with D² = 0 it matches only where it equals the X at (u, v), and then its mean
        # stays: either way the two heavier keep the fill's mean
        rows = np.minimum(np.arange(h) + 1, h - 1)[:, None]
        cols = np.minimum(np.arange(w) + 1, w - 1)[None, :]
        fill_m = g[rows, cols].astype(np.uint16) << 8
        for kk in range(2):
            np.testing.assert_array_equal(ms[..., kk][band], fill_m[band], err_msg=f"bypass={bypass}")


def test_compensated_background_follows_the_texture():
    """A texture translated by a known sub-pixel (dx, dy) per frame: the compensated background matches the
    shifted scene; with the motion sign flipped it does not (proves the index and sign convention)."""
    h, w = 60, 80
    tex = _texture(h + 80, w + 80, 5)
    dx, dy = 0.6, -0.35  # background moves right and up
    errs = {}
    for sign in (+1, -1):
        det = FixedPointGmmDetector(alpha_w=0.05)
        ox, oy = 40.0, 40.0
        for i in range(25):
            if i:
                ox -= dx
                oy -= dy
            g = np.clip(_view(tex, ox, oy, h, w), 0, 255).astype(np.uint8)
            det.process(g, FrameMotion(sign * dx, sign * dy) if i else None)
        wq, mq, _ = det.model()
        bg = (wq.astype(np.int64) * mq).sum(axis=2) / 32768.0 / 256.0
        errs[sign] = float(np.abs(bg - g)[8:-8, 8:-8].mean())
    # the paper's per-frame interpolation low-passes the model (about 2 px of blur on this texture): a few gray
    # levels of error; the wrong sign leaves the model behind by 2 x (dx, dy) per frame
    assert errs[+1] < 6.0, errs
    assert errs[-1] > 3 * errs[+1], errs


@pytest.mark.parametrize("mode,float_name", [("interpolate", "sw"), ("carry", "sw-carry")])
def test_f_measure_close_to_float(mode, float_name):
    """Quantisation costs little: pooled F within 0.02 of the float detector of the same scheme."""
    frames, motions, gts = synthetic_scene(40, 120, 160, seed=11)
    f_fixed = pooled_f(FixedPointGmmDetector(mode=mode), frames, motions, gts)
    f_float = pooled_f(make_detector(float_name), frames, motions, gts)
    assert f_float > 0.3, (f_float, f_fixed)  # the scene is a real test (objects are found)
    assert abs(f_fixed - f_float) <= 0.02, (f_fixed, f_float)


def test_rejects_bad_input():
    det = FixedPointGmmDetector()
    det.process(np.zeros((8, 8), np.uint8), None)
    with pytest.raises(ValueError, match="expected shape"):
        det.process(np.zeros((9, 8), np.uint8), None)
    with pytest.raises(ValueError, match="mode"):
        FixedPointGmmDetector(mode="bogus")
