"""Whole-frame equivalence through the bridge: ``rtl`` (the verilated core) and ``fixed`` (the golden model) give
identical masks and boxes, in both interpolator modes, on random frames and random sub-pixel motion."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from detector.base import make_detector
from detector.fixed_point import FixedPointGmmDetector
from detector.postprocess import find_objects
from detector.types import FrameMotion

pytestmark = pytest.mark.rtl


def random_stream(n: int, h: int, w: int, seed: int):
    """Frames (uint8 (h, w)) and motions: a textured scene with moving blobs, random dx, dy in [-8, 8] px
    (fractional, negative), occasional shifts past the frame edges, all-black, all-white and noise frames."""
    rng = np.random.default_rng(seed)
    tex = cv2.GaussianBlur(rng.random((h + 64, w + 64)).astype(np.float32), (0, 0), 1.5)
    tex = cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    ox = oy = 32.0
    out = []
    for i in range(n):
        kind = int(rng.integers(0, 12))
        dx, dy = (float(rng.uniform(-8, 8)), float(rng.uniform(-8, 8))) if i else (0.0, 0.0)
        if kind == 11 and i:  # past the frame edges: everything is fill
            dx, dy = float(rng.choice([-1, 1]) * rng.uniform(w, w + 20)), float(rng.uniform(-h - 9, h + 9))
        ox = min(max(ox - dx, 0.0), 63.0)
        oy = min(max(oy - dy, 0.0), 63.0)
        g = tex[int(oy):int(oy) + h, int(ox):int(ox) + w].copy()
        if kind == 0:
            g = rng.integers(0, 256, (h, w), dtype=np.uint8)
        elif kind == 1:
            g[:] = 0
        elif kind == 2:
            g[:] = 255
        else:
            for _ in range(int(rng.integers(0, 4))):
                y, x = int(rng.integers(0, h - 4)), int(rng.integers(0, w - 4))
                g[y:y + int(rng.integers(2, 12)), x:x + int(rng.integers(2, 12))] = int(rng.integers(0, 256))
        out.append((g, FrameMotion(dx, dy)))
    return out


@pytest.mark.parametrize("mode", ["interpolate", "carry"])
def test_bit_exact_200_random_frames(mode):
    from rtl_bridge.detector import RtlDetector

    fixed = FixedPointGmmDetector(mode=mode)
    rtl = RtlDetector(mode=mode)
    differing_px = differing_boxes = 0
    n_boxes = n_fg = 0
    try:
        for g, m in random_stream(200, 48, 64, seed=7 if mode == "interpolate" else 8):
            a = fixed.process(g, m)
            b = rtl.process(g, m)
            differing_px += int(np.count_nonzero(a.mask != b.mask))
            differing_boxes += len(set(a.boxes) ^ set(b.boxes))
            assert a.boxes == b.boxes
            assert b.boxes == find_objects(b.mask, rtl.params.min_area_px)  # the hardware finder is exact
            n_boxes += len(a.boxes)
            n_fg += a.stats.foreground_px
            assert b.stats.cycles is not None and b.stats.cycles > 48 * 64
    finally:
        rtl.close()
    assert differing_px == 0 and differing_boxes == 0
    assert n_boxes > 100 and n_fg > 10_000  # the stream exercises the object finder


def test_bit_exact_vga_and_throughput():
    """A few 640x480 frames: identical results, and about one clock per pixel (<= 1.1 cycles/pixel)."""
    from rtl_bridge.detector import RtlDetector

    stream = random_stream(4, 480, 640, seed=9)
    stream[1] = (stream[1][0], FrameMotion(2.3, -1.7))
    fixed = make_detector("fixed")
    rtl = make_detector("rtl")
    try:
        for i, (g, m) in enumerate(stream):
            a = fixed.process(g, m)
            b = rtl.process(g, m)
            assert np.array_equal(a.mask, b.mask), i
            assert a.boxes == b.boxes, i
            if i == 0:
                assert b.stats.cycles / (480 * 640) <= 1.1
    finally:
        rtl.close()
    assert isinstance(rtl, RtlDetector)


def test_rtl_rejects_wrong_shape_and_closes():
    from rtl_bridge.detector import RtlDetector

    rtl = RtlDetector()
    rtl.process(np.zeros((48, 64), np.uint8), None)
    with pytest.raises(ValueError, match="expected shape"):
        rtl.process(np.zeros((48, 63), np.uint8), None)
    rtl.close()
    rtl.close()  # idempotent


def _shapes(h: int, w: int) -> dict[str, np.ndarray]:
    yy, xx = np.mgrid[0:h, 0:w]
    r = np.hypot(yy - h / 2, xx - w / 2)
    ang = np.arctan2(yy - h / 2, xx - w / 2)
    rng = np.random.default_rng(4)
    comb = np.zeros((h, w), bool)
    comb[h - 8:h - 3, 2:w - 2] = True
    for x in range(3, w - 3, 8):
        comb[3:h - 3, x:x + 4] = True
    w_shape = np.zeros((h, w), bool)  # merges that only meet at the bottom, plus a diagonal staircase
    for i in range(0, w - 6, 6):
        w_shape[5 + (i // 6) % 3:h - 5, i:i + 3] = True
    w_shape[h - 8:h - 5, :] = True
    return {
        "rings": (np.sin(r / 2.2) > 0.2),
        "spiral": (np.sin(ang * 3 + r / 2.0) > 0.0) & (r > 4),
        "comb": comb,
        "w_shape": w_shape,
        "noise50": rng.random((h, w)) < 0.5,
        "noise65": rng.random((h, w)) < 0.65,
        "blocks": ((yy // 3 + xx // 3) % 2 == 0),
        "diagonals": ((xx + yy) % 7 < 3) | ((xx - yy) % 11 < 3),
        "full": np.ones((h, w), bool),
    }


def test_boundary_finder_on_hard_shapes():
    """Connected-component corner cases (rings, spirals, combs, staircases, noise): the core's boxes equal
    find_objects on its own mask, and equal the fixed model's."""
    from rtl_bridge.detector import RtlDetector

    h, w = 48, 64
    fixed = FixedPointGmmDetector()
    rtl = RtlDetector()
    try:
        for name, pat in _shapes(h, w).items():
            fixed.reset()
            rtl.reset()
            black = np.zeros((h, w), np.uint8)
            fixed.process(black, None)
            rtl.process(black, None)
            g = (pat * 255).astype(np.uint8)
            a, b = fixed.process(g, FrameMotion(0, 0)), rtl.process(g, FrameMotion(0, 0))
            assert np.array_equal(a.mask, b.mask), name
            assert b.boxes == find_objects(b.mask, rtl.params.min_area_px) == a.boxes, name
            assert b.boxes or not b.mask.any(), name
    finally:
        rtl.close()



def test_input_gaps_do_not_change_results():
    """pix_valid held low on 30 % of the cycles: the valid/ready handshake keeps the results bit-exact."""
    from rtl_bridge.detector import RtlDetector

    fixed = FixedPointGmmDetector()
    steady = RtlDetector()
    gappy = RtlDetector(input_gap_rate=0.3)
    try:
        for g, m in random_stream(25, 48, 64, seed=21):
            a, b, c = fixed.process(g, m), steady.process(g, m), gappy.process(g, m)
            assert np.array_equal(a.mask, c.mask) and a.boxes == c.boxes
            assert c.stats.cycles > b.stats.cycles * 1.2
    finally:
        steady.close()
        gappy.close()


def test_other_core_parameters_k4_median7():
    """K = 4 Gaussians and a 7-wide median (another build of the same sources): still bit-exact."""
    from rtl_bridge.detector import RtlDetector

    fixed = FixedPointGmmDetector(k=4, median_window=7)
    rtl = RtlDetector(k=4, median_window=7)
    n_fg = 0
    try:
        for g, m in random_stream(30, 24, 40, seed=5):
            a, b = fixed.process(g, m), rtl.process(g, m)
            assert np.array_equal(a.mask, b.mask) and a.boxes == b.boxes
            n_fg += a.stats.foreground_px
    finally:
        rtl.close()
    assert n_fg > 1000


def test_densest_separate_regions_fit_the_tables():
    """3x3 squares at a pitch of 6 survive the medians as separate regions (W·H/36 of them): the default
    label tables hold them, and every box is found."""
    from rtl_bridge.detector import RtlDetector

    h, w = 48, 64
    yy, xx = np.mgrid[0:h, 0:w]
    pat = ((yy % 6) < 3) & ((xx % 6) < 3)
    fixed = FixedPointGmmDetector()
    rtl = RtlDetector()
    try:
        black = np.zeros((h, w), np.uint8)
        fixed.process(black, None)
        rtl.process(black, None)
        g = (pat * 255).astype(np.uint8)
        a, b = fixed.process(g, FrameMotion(0, 0)), rtl.process(g, FrameMotion(0, 0))
    finally:
        rtl.close()
    assert b.boxes == a.boxes and len(b.boxes) == int(np.ceil(h / 6) * np.ceil(w / 6))
