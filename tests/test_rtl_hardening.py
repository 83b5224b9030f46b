"""The RTL core beyond masks and boxes on ordinary frames: clocks per pixel on frames full of foreground objects
(the boundary finder's worst case), the GMM memory word by word against the fixed-point model, random power-up
state, the protocol-error and label-overflow paths, and property-based random stimulus (hypothesis) over frame
sizes, motions and parameters. Every test reuses a small cached build (64 × 48 default, 24 × 40 K=4 N=7 of
test_rtl_equivalence) except the overflow test's small-table build."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_rtl_equivalence import _shapes, random_stream  # pytest puts tests/ on sys.path

from detector.fixed_point import CoreRegisters, FixedPointGmmDetector, MotionDriver
from detector.params import GmmParams
from detector.postprocess import find_objects
from detector.types import FrameMotion
from rtl_bridge.build import CoreConfig, default_table_bits

pytestmark = pytest.mark.rtl

H, W = 48, 64


def _worst_case_frames(h: int, w: int) -> dict[str, np.ndarray]:
    """Frames full of foreground objects: the hard shapes plus 3 × 3 squares at a pitch of 6 (the densest separate
    regions that survive the medians), as 0/255 images."""
    pats = dict(_shapes(h, w))
    yy, xx = np.mgrid[0:h, 0:w]
    pats["squares3"] = ((yy % 6) < 3) & ((xx % 6) < 3)
    pats["squares2"] = ((yy % 4) < 2) & ((xx % 4) < 2)
    return {k: (v * 255).astype(np.uint8) for k, v in pats.items()}


def scan_cycles(w: int, h: int, n: int) -> int:
    """Clocks of the scan of one frame at one pixel per clock (rtl/README.md, Throughput)."""
    return (w + 1 + n // 2) * (h + 1 + n // 2)


def test_cycles_per_pixel_on_frames_full_of_objects():
    """After a black init frame, each worst-case frame costs the scan, the pipeline latency (under 100 clocks; the
    init frame has no foreground) and the boundary finder's end-of-frame pass: at 64 × 48 at most 1.9 clocks per
    pixel (rtl/README.md, Throughput; the frame border alone is 1.07 at this size), never a second pass."""
    from rtl_bridge.detector import RtlDetector

    fixed = FixedPointGmmDetector()
    rtl = RtlDetector()
    scan = scan_cycles(W, H, rtl.params.median_window)
    per_px, init_extra = {}, []
    try:
        for name, g in _worst_case_frames(H, W).items():
            fixed.reset()
            rtl.reset()
            black = np.zeros((H, W), np.uint8)
            fixed.process(black, None)
            b0 = rtl.process(black, None)
            a, b = fixed.process(g, FrameMotion(0, 0)), rtl.process(g, FrameMotion(0, 0))
            assert np.array_equal(a.mask, b.mask) and a.boxes == b.boxes, name
            init_extra.append(b0.stats.cycles - scan)
            assert b.stats.cycles >= scan, name
            per_px[name] = round(b.stats.cycles / (H * W), 4)
    finally:
        rtl.close()
    print("clocks per pixel:", per_px, "init frame latency:", init_extra)
    assert max(init_extra) < 100, init_extra
    assert max(per_px.values()) <= 1.9, per_px
    assert max(per_px.values()) > scan / (H * W) + 0.1, per_px  # the end-of-frame pass shows on these frames


def test_gmm_memory_matches_the_fixed_point_model_word_by_word():
    """After every one of 40 random frames (both interpolator modes' motions, fills past the edges), the model the
    core wrote to the external memory equals the fixed-point model's (w, m, s²) word for word."""
    from rtl_bridge.detector import RtlDetector

    for mode, seed in (("interpolate", 31), ("carry", 32)):
        fixed = FixedPointGmmDetector(mode=mode)
        rtl = RtlDetector(mode=mode)
        try:
            for i, (g, m) in enumerate(random_stream(40, H, W, seed=seed)):
                fixed.process(g, m)
                rtl.process(g, m)
                for name, a, b in zip(("w", "m", "s2"), fixed.model(), rtl.model(), strict=True):
                    assert a.shape == b.shape == (H, W, 3)
                    bad = np.argwhere(a != b)
                    assert bad.size == 0, (mode, i, name, bad[:5].tolist())
        finally:
            rtl.close()


def _run_core(core, driver: MotionDriver, g: np.ndarray, m: FrameMotion | None):
    fr = driver.next(m if m is not None else FrameMotion(0.0, 0.0))
    return core.run(g, fr)


@pytest.mark.parametrize("power_up_seed", [0x1234567, 0xCAFEF00D])
def test_random_power_up_state_matches_after_reset(power_up_seed):
    """Every register and memory of the core and the external memory start at seeded random values (verilated
    with --x-initial unique); after the harness's reset the results and the model are still bit-exact."""
    from rtl_bridge.detector import RtlCore

    p = GmmParams()
    tb = default_table_bits(W, H)
    cfg = CoreConfig(W, H, k=p.k, median_window=p.median_window, label_bits=tb, edge_bits=tb)
    fixed = FixedPointGmmDetector(p)
    driver = MotionDriver("interpolate")
    with RtlCore(cfg, CoreRegisters.from_params(p), power_up_seed=power_up_seed) as core:
        for i, (g, m) in enumerate(random_stream(15, H, W, seed=power_up_seed & 0xFF)):
            a = fixed.process(g, m if i else None)
            mask, boxes, _cycles = _run_core(core, driver, g, m if i else None)
            assert np.array_equal(a.mask, mask) and a.boxes == boxes, i
            for x, y in zip(fixed.model(), core.model(), strict=True):
                assert np.array_equal(x, y), i


def test_protocol_error_is_flagged_and_the_next_frame_is_clean():
    """An end-of-line flag one pixel early sets proto_err (the bridge raises); the next frame starts clean."""
    from rtl_bridge.detector import RtlDetector

    rtl = RtlDetector()
    try:
        g = random_stream(3, H, W, seed=3)
        rtl.process(g[0][0], None)
        for row in (0, 17, H - 1):
            rtl._core.inject_eol_fault(row)
            with pytest.raises(RuntimeError, match="protocol error"):
                rtl.process(g[1][0], FrameMotion(0, 0))
            d = rtl.process(g[2][0], FrameMotion(0, 0))  # no fault injected: no error
            assert d.mask.shape == (H, W)
    finally:
        rtl.close()


def test_label_overflow_is_flagged_and_recovers():
    """A core with 31 labels (label_bits = 5): the 88 separate 3 × 3 squares overflow the table and the bridge
    raises; a frame with few objects afterwards is exact again."""
    from rtl_bridge.detector import RtlDetector

    yy, xx = np.mgrid[0:H, 0:W]
    squares = ((((yy % 6) < 3) & ((xx % 6) < 3)) * 255).astype(np.uint8)
    few = np.zeros((H, W), np.uint8)
    few[10:16, 10:20] = 255
    few[30:40, 40:44] = 255
    fixed = FixedPointGmmDetector()
    rtl = RtlDetector(label_bits=5, edge_bits=5)
    try:
        black = np.zeros((H, W), np.uint8)
        fixed.process(black, None)
        rtl.process(black, None)
        with pytest.raises(RuntimeError, match="ran out of labels"):
            rtl.process(squares, FrameMotion(0, 0))
        fixed.process(squares, FrameMotion(0, 0))
        a, b = fixed.process(few, FrameMotion(0, 0)), rtl.process(few, FrameMotion(0, 0))
        assert b.boxes == a.boxes == find_objects(b.mask, rtl.params.min_area_px) and len(b.boxes) >= 1
    finally:
        rtl.close()


# the builds other tests make anyway: (h, w, k, median window)
_SIZES = [(48, 64, 3, 3), (24, 40, 4, 7)]


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(size=st.sampled_from(_SIZES), mode=st.sampled_from(["interpolate", "carry"]),
       seed=st.integers(0, 2**16), n=st.integers(2, 8),
       motion=st.lists(st.tuples(st.floats(-12, 12), st.floats(-12, 12)), min_size=8, max_size=8),
       alpha_w=st.floats(0.005, 0.5), t=st.floats(5, 80), d=st.floats(1.0, 4.0), w0=st.floats(0.01, 0.5),
       s0_sq=st.floats(20, 1500), min_area=st.integers(1, 12))
def test_property_random_stimulus(size, mode, seed, n, motion, alpha_w, t, d, w0, s0_sq, min_area):
    """Random frames, random (also large) motions, random register values: masks, boxes and the model agree."""
    from rtl_bridge.detector import RtlDetector

    h, w, k, nw = size
    p = GmmParams(k=k, median_window=nw, alpha_w=alpha_w, t=t, d=d, w0=w0, s0_sq=s0_sq, min_area_px=min_area)
    fixed = FixedPointGmmDetector(p, mode=mode)
    rtl = RtlDetector(p, mode=mode)
    try:
        for i, (g, _m) in enumerate(random_stream(n, h, w, seed=seed)):
            m = FrameMotion(*motion[i]) if i else None
            a, b = fixed.process(g, m), rtl.process(g, m)
            assert np.array_equal(a.mask, b.mask) and a.boxes == b.boxes, i
        for x, y in zip(fixed.model(), rtl.model(), strict=True):
            assert np.array_equal(x, y)
    finally:
        rtl.close()
