"""The float GMM detectors: input validation, initial model, median kernel, the paper's claim on synthetic data, speed."""

from __future__ import annotations

import numpy as np
import pytest

from detector import _kernels
from detector.base import make_detector
from detector.evaluation import SyntheticConfig, evaluate_sequences, sequence_from_frames, synthetic_sequence
from detector.gmm import CompensationMode, ModifiedGmmDetector, carry_round
from detector.params import GmmParams
from detector.postprocess import median_1d, two_1d_median
from detector.types import CameraFrame, FrameMotion

DETECTORS = ["sw", "sw-carry", "sw-subpix", "gmm"]


@pytest.mark.parametrize("name", DETECTORS)
def test_bad_frame_and_motion_raise_value_error_naming_expected_and_found(name):
    det = make_detector(name)
    with pytest.raises(ValueError, match=r"expected a \(H, W\) uint8.*found shape \(8, 8, 3\)"):
        det.process(np.zeros((8, 8, 3), np.uint8), None)
    with pytest.raises(ValueError, match="found shape.*float32"):
        det.process(np.zeros((8, 8), np.float32), None)
    det.process(np.zeros((8, 8), np.uint8), None)
    with pytest.raises(ValueError, match=r"expected shape \(8, 8\).*found \(9, 8\)"):
        det.process(np.zeros((9, 8), np.uint8), None)
    with pytest.raises(ValueError, match="motion: expected FrameMotion"):
        det.process(np.zeros((8, 8), np.uint8), (1.0, 2.0))
    with pytest.raises(ValueError, match="finite"):
        FrameMotion(float("nan"), 0.0)


def test_bad_parameters_and_mode():
    with pytest.raises(ValueError, match="unknown parameter"):
        make_detector("sw", alpha=0.1)
    with pytest.raises(ValueError, match="mode: expected one of"):
        ModifiedGmmDetector(mode="bilinear")
    with pytest.raises(ValueError, match="median_window odd"):
        make_detector("sw", median_window=4)


def test_initial_model_and_static_scene_is_quiet():
    det = make_detector("sw")
    rng = np.random.default_rng(0)
    base = rng.integers(0, 256, (30, 40)).astype(np.uint8)
    assert not det.process(base, None).mask.any()
    assert not det.raw_foreground().any()  # the first frame writes no BW (the buffer starts zeroed)
    # the initial model (before the second frame) is w = (1, 0, 0), m = X, s² = s0²
    w, m, v = det.model()
    assert np.all(w[..., 0] == 1) and np.all(w[..., 1:] == 0)
    assert np.all(m == base[..., None]) and np.all(v == det.params.s0_sq)
    for _ in range(5):
        noisy = np.clip(base + rng.normal(0, 2, base.shape), 0, 255).astype(np.uint8)
        assert not det.process(CameraFrame(0, 0.0, noisy), FrameMotion(0.0, 0.0)).mask.any()
    w, _m, _v = det.model()
    np.testing.assert_allclose(w.sum(axis=2), 1.0, atol=1e-5)  # the weight normaliser


def test_object_is_detected_and_boxed():
    det = make_detector("sw")
    bg = np.full((60, 80), 100, np.uint8)
    for _ in range(3):
        det.process(bg, None)
    img = bg.copy()
    img[20:30, 40:52] = 200
    out = det.process(img, FrameMotion(0.0, 0.0))
    assert len(out.boxes) == 1
    b = out.boxes[0]
    assert (b.x0, b.y0, b.x1, b.y1) == (40, 20, 51, 29)  # the default 3-tap medians keep a 10×12 block's corners
    assert out.stats.foreground_px == int(out.mask.sum()) > 0


def test_carry_round_half_up():
    assert [carry_round(x) for x in (-1.5, -0.5, -0.49, 0.49, 0.5, 1.5)] == [-1, 0, 0, 0, 1, 2]


@pytest.mark.parametrize("window", [1, 3, 5, 7])
def test_median_kernel_equals_numpy_definition(window):
    rng = np.random.default_rng(window)
    bw = rng.random((37, 53)) < 0.45
    ref = median_1d(median_1d(bw, window, axis=1), window, axis=0)
    np.testing.assert_array_equal(two_1d_median(bw, window), ref)
    if window > 1:
        np.testing.assert_array_equal(_kernels.two_1d_median_u8(bw.astype(np.uint8), window), ref)


def _pooled_f(frames, names):
    ev = evaluate_sequences([sequence_from_frames("syn", frames, [f.true_motion for f in frames])], names,
                            warmup_frames=10)
    return {n: ev.pooled(n).f_measure for n in names}


def test_paper_claim_on_synthetic_moving_camera():
    """Compensation turns a useless GMM into a working detector: sw F >= 3 × gmm on a textured background moved by
    smooth IMU-like sub-pixel motion (the paper: 0.644 against 0.164); sw-carry >= 0.6 as well."""
    frames = synthetic_sequence(SyntheticConfig(n_frames=60, seed=4))
    f = _pooled_f(frames, DETECTORS)
    assert f["sw"] >= 3 * f["gmm"], f
    assert f["sw-carry"] >= 0.6 and f["sw"] >= 0.6, f
    assert f["sw-carry"] >= 0.98 * f["sw"], f


def test_rotating_synthetic_sequence_motion_maps_the_frames():
    """The rotating-camera synthetic sequence (the bench's ``rotate``): each frame's true homography maps it onto
    the previous frame, cur(p) = prev(H·p), to interpolation error; its (dx, dy) alone does not (the roll)."""
    import cv2

    frames = synthetic_sequence(SyntheticConfig(n_frames=6, width_px=320, height_px=240, objects=0, noise_dn=0.0,
                                                roll_deg_per_frame=0.5, seed=3))
    assert min(int(f.gray.min()) for f in frames) >= 40  # the texture (40..200) covers every corner of every frame
    for prev, cur in zip(frames[:-1], frames[1:], strict=True):
        mo = cur.true_motion
        assert mo.homography_prev_from_cur is not None
        warped = cv2.warpPerspective(prev.gray.astype(np.float32), mo.homography(), (320, 240),
                                     flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
        shift_only = cv2.warpPerspective(prev.gray.astype(np.float32), FrameMotion(mo.dx_px, mo.dy_px).homography(),
                                         (320, 240), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
        inner = (slice(12, -12), slice(12, -12))
        err = np.abs(warped - cur.gray)[inner].mean()
        assert err < 1.0, err
        assert np.abs(shift_only - cur.gray)[inner].mean() > 3 * err


def test_sw_carry_on_the_rotating_synthetic_sequence():
    """On the rotating camera sw-carry (per pixel along the homography) keeps its detections and sw (one shift per
    frame) loses precision to the roll at the image's edges."""
    frames = synthetic_sequence(SyntheticConfig(n_frames=40, seed=4, roll_deg_per_frame=0.3))
    ev = evaluate_sequences([sequence_from_frames("rot", frames, [f.true_motion for f in frames])],
                            ["sw", "sw-carry"], warmup_frames=10)
    carry, sw = ev.pooled("sw-carry"), ev.pooled("sw")
    assert carry.f_measure >= 0.6, carry
    assert carry.precision > sw.precision, (carry, sw)


def test_static_camera_sw_within_ten_percent_of_gmm():
    frames = synthetic_sequence(SyntheticConfig(n_frames=50, amp_x_px=0.0, amp_y_px=0.0, drift_x_px=0.0,
                                                drift_y_px=0.0, seed=5))
    # with small motion-estimate noise, as an IMU gives on a hovering vehicle (~0.05 px)
    rng = np.random.default_rng(0)
    noisy = [FrameMotion(*rng.normal(0, 0.05, 2)) for _ in frames]
    ev = evaluate_sequences([sequence_from_frames("static", frames, noisy)], DETECTORS, warmup_frames=10)
    f = {n: ev.pooled(n).f_measure for n in DETECTORS}
    assert f["gmm"] > 0.5, f
    assert abs(f["sw"] - f["gmm"]) <= 0.1 * f["gmm"], f
    assert abs(f["sw-carry"] - f["gmm"]) <= 0.1 * f["gmm"], f


def test_generic_k_path_runs_and_detects():
    frames = synthetic_sequence(SyntheticConfig(n_frames=30, width_px=160, height_px=120, seed=6))
    for k in (2, 4):
        ev = evaluate_sequences([sequence_from_frames("k", frames, [f.true_motion for f in frames])],
                                ["sw", "sw-carry"], warmup_frames=8, detector_params={"sw": {"k": k},
                                                                                      "sw-carry": {"k": k}})
        assert ev.pooled("sw").f_measure > 0.6 and ev.pooled("sw-carry").f_measure > 0.6


def test_modes_are_enum():
    assert make_detector("sw").mode is CompensationMode.INTERPOLATE
    assert make_detector("sw-carry").mode is CompensationMode.CARRY
    assert make_detector("gmm").mode is CompensationMode.NONE
    assert make_detector("sw-subpix").mode is CompensationMode.SUBPIX
    assert make_detector("sw", params=GmmParams(k=2)).params.k == 2


def _check_bench_output(out: dict, sizes: tuple[tuple[int, int], ...]) -> None:
    """Every detector of the bench on every sequence and size, in the JSON and as a table row with a cell per size."""
    from detector.base import detector_names
    from detector.bench import IMU_PIPELINES, TIMED

    assert IMU_PIPELINES[:2] == ("sw", "sw-carry") and ("sw-subpix" in IMU_PIPELINES) == (
        "sw-subpix" in detector_names())
    keys = {f"{w}x{h}" for w, h in sizes}
    for fps_key, seq in (("detector_fps", "shift"), ("detector_fps_rotating", "rotate")):
        fps = out["json"][fps_key]
        assert set(fps) == set(TIMED) and {"homo", "mog2"} <= set(fps)
        assert all(set(fps[n]) == keys and all(v > 0 for v in fps[n].values()) for n in fps)
        ratios = out["json"][f"{fps_key}_ratio_vs_mog2"]
        assert set(ratios) == set(TIMED) - {"mog2"} and all(set(ratios[n]) == keys for n in ratios)
        for n in TIMED:
            rows = [ln for ln in out["table"].splitlines() if ln.startswith(f"| {seq} | {n} (")]
            assert len(rows) == 1 and rows[0].count("(×") == len(sizes), (seq, n, rows)
    assert out["json"]["model_bytes_per_px"]["sw"] == 36
    assert "IMU estimator + full pipeline" in out["table"] and "×MOG2" not in out["table"]
    assert all(f"{w}×{h} frames/s" in out["table"] for w, h in sizes)
    assert out["json"]["egomotion_ms_per_frame"]["EgoMotionEstimator"] > 0


def test_bench_quick_mode_has_a_row_per_detector_sequence_and_size():
    """The quick bench's rows and keys on small frames (the table's layout does not depend on the size)."""
    from detector.bench import run_benchmarks

    sizes = ((96, 72), (160, 120))
    _check_bench_output(run_benchmarks(quick=True, sizes=sizes), sizes)


@pytest.mark.slow
def test_bench_reports_fps_ratios_and_model_bytes():
    from detector.bench import SIZES, run_benchmarks

    _check_bench_output(run_benchmarks(quick=True), SIZES)
