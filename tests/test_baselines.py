"""Baselines: MOG2 (no compensation), HOMO (homography-warped GMM) and the oracle."""

from __future__ import annotations

import numpy as np
import pytest

from detector.base import make_detector
from detector.baselines import HomographyGmmDetector, Mog2Detector, OracleDetector, Registration
from detector.evaluation import SyntheticConfig, evaluate_sequences, sequence_from_frames, synthetic_sequence
from detector.types import Box, CameraFrame, CameraIntrinsics, FrameMotion, GroundTruthObject, IntruderKind


def test_registry_builds_baselines():
    assert isinstance(make_detector("mog2"), Mog2Detector)
    assert isinstance(make_detector("homo"), HomographyGmmDetector)
    assert isinstance(make_detector("oracle"), OracleDetector)


def test_homography_recovers_translation_and_homo_beats_mog2_on_moving_camera():
    frames = synthetic_sequence(SyntheticConfig(n_frames=40, seed=8))
    det = HomographyGmmDetector()
    for f in frames[:6]:
        det.process(f, None)
        if f.index > 0:
            # the homography maps previous → current pixels: its translation is the background motion
            h = det.last_homography / det.last_homography[2, 2]
            assert h[0, 2] == pytest.approx(f.true_motion.dx_px, abs=0.15)
            assert h[1, 2] == pytest.approx(f.true_motion.dy_px, abs=0.15)
    ev = evaluate_sequences([sequence_from_frames("syn", frames, [f.true_motion for f in frames])],
                            ["homo", "mog2", "gmm"], warmup_frames=10)
    f = {n: ev.pooled(n).f_measure for n in ev.detectors}
    assert f["homo"] > 0.6 and f["homo"] > 2 * f["mog2"] and f["homo"] > 3 * f["gmm"], f


@pytest.mark.slow
def test_homo_imu_warps_by_the_motion_argument():
    """``homo-imu`` takes each frame's homography from the motion (inverted: previous → current), tracks no
    features, falls back to the identity without a motion, and on the rotating camera with the true motions scores
    as well as ``sw-carry`` and better than the paper's single shift (``sw``), which the roll defeats."""
    det = make_detector("homo-imu")
    assert isinstance(det, HomographyGmmDetector) and det.registration is Registration.MOTION
    assert det.name == "homo-imu" and make_detector("homo").name == "homo"
    frames = synthetic_sequence(SyntheticConfig(n_frames=40, seed=4, roll_deg_per_frame=0.3))
    for f in frames[:4]:
        det.process(f, f.true_motion)
        if f.index > 0:
            np.testing.assert_allclose(det.last_homography @ f.true_motion.homography(), np.eye(3), atol=1e-9)
    assert det.fallback_frames == 0
    det.process(frames[4], None)
    assert det.fallback_frames == 1 and np.array_equal(det.last_homography, np.eye(3))
    ev = evaluate_sequences([sequence_from_frames("rot", frames, [f.true_motion for f in frames])],
                            ["homo-imu", "sw-carry", "sw"], warmup_frames=10)
    f = {n: ev.pooled(n).f_measure for n in ev.detectors}
    assert f["homo-imu"] >= 0.6 and f["homo-imu"] >= 0.95 * f["sw-carry"], f
    assert ev.pooled("homo-imu").precision > ev.pooled("sw").precision, f
    with pytest.raises(ValueError, match="registration: expected one of"):
        HomographyGmmDetector(registration="lidar")


def test_sw_warp_is_homo_imu_with_the_gradient_rule():
    """``sw-warp``: homo-imu's warped model with sw-subpix's decision rule. Without ``registration_px`` it is
    homo-imu, mask for mask; with it, on the rotating camera (true motions) it keeps homo-imu's recall and has
    well under its false-positive pixels (the test fails if the rule is not applied: 237 pixels against 61 at
    registration_px 1.25)."""
    from detector.baselines import SW_WARP_REGISTRATION_PX

    det = make_detector("sw-warp")
    assert det.name == "sw-warp" and det.registration is Registration.MOTION
    assert det.registration_px == SW_WARP_REGISTRATION_PX
    frames = synthetic_sequence(SyntheticConfig(n_frames=40, seed=4, roll_deg_per_frame=0.3))
    plain, imu = make_detector("sw-warp", registration_px=None), make_detector("homo-imu")
    for f in frames[:8]:
        assert np.array_equal(plain.process(f, f.true_motion).mask, imu.process(f, f.true_motion).mask)
    ev = evaluate_sequences([sequence_from_frames("rot", frames, [f.true_motion for f in frames])],
                            ["homo-imu", "sw-warp"], warmup_frames=10)
    warp, ref = ev.pooled("sw-warp").pixels, ev.pooled("homo-imu").pixels
    assert warp.tp >= 0.99 * ref.tp and warp.fp < 0.4 * ref.fp, (warp, ref)
    with pytest.raises(ValueError, match="registration_px: expected None or a finite value >= 0"):
        make_detector("sw-warp", registration_px=-1.0)


def test_mog2_detects_on_static_camera_and_validates_input():
    frames = synthetic_sequence(SyntheticConfig(n_frames=40, amp_x_px=0, amp_y_px=0, drift_x_px=0, drift_y_px=0,
                                                seed=9))
    ev = evaluate_sequences([sequence_from_frames("s", frames, [FrameMotion(0, 0)] * len(frames))], ["mog2"],
                            warmup_frames=10)
    assert ev.pooled("mog2").f_measure > 0.6
    det = Mog2Detector()
    with pytest.raises(ValueError, match="uint8"):
        det.process(np.zeros((4, 4), np.int16), None)
    with pytest.raises(ValueError, match="expected history"):
        Mog2Detector(history=0)


def test_oracle_returns_ground_truth_and_refuses_bare_images():
    frames = synthetic_sequence(SyntheticConfig(n_frames=6, seed=1))
    det = OracleDetector()
    out = det.process(frames[5], None)
    np.testing.assert_array_equal(out.mask, frames[5].instance_ids > 0)
    assert sorted(out.boxes, key=lambda b: (b.x0, b.y0)) == sorted((o.box for o in frames[5].objects),
                                                                    key=lambda b: (b.x0, b.y0))
    with pytest.raises(ValueError, match="expected ground truth"):
        det.process(frames[5].gray, None)


def test_oracle_on_physics_only_frames_fills_the_ground_truth_boxes():
    """Frames without images (Simulation(render=False)): boxes from frame.objects, mask = the filled boxes at the
    intrinsics' size; min_area_px still filters; a frame with neither ids nor intrinsics is refused."""
    intr = CameraIntrinsics.from_hfov(64, 48, 70.0)
    objects = (GroundTruthObject(1, IntruderKind.UAV, Box(10, 5, 14, 8, 20), 40.0, (12.0, 6.5), 20),
               GroundTruthObject(2, IntruderKind.BIRD, Box(30, 20, 30, 20, 1), 90.0, (30.0, 20.0), 1))
    frame = CameraFrame(index=3, t_s=0.1, gray=np.empty((0, 0), np.uint8), objects=objects, intrinsics=intr)
    out = OracleDetector().process(frame, None)
    assert out.mask.shape == (48, 64) and out.mask.dtype == bool
    assert out.boxes == (Box(10, 5, 14, 8, 20), Box(30, 20, 30, 20, 1))
    want = np.zeros((48, 64), bool)
    want[5:9, 10:15] = True
    want[20, 30] = True
    np.testing.assert_array_equal(out.mask, want)
    assert out.stats.foreground_px == 21 and out.stats.boxes == 2
    assert OracleDetector(min_area_px=2).process(frame, None).boxes == (Box(10, 5, 14, 8, 20),)
    with pytest.raises(ValueError, match="expected ground truth"):
        OracleDetector().process(CameraFrame(index=0, t_s=0.0, gray=np.empty((0, 0), np.uint8)), None)


def _random_model(h: int, w: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A K = 3 model (w, m, v) (H, W, 3) float32 that varies smoothly over the frame (so a 1e-4 px error in the
    sampling point moves a value by under 0.01), weights normalised per cell."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    phase = rng.uniform(0, 2 * np.pi, (3, 3))
    waves = [np.sin(xx / 7.0 + phase[k, 0]) * np.cos(yy / 5.0 + phase[k, 1]) for k in range(3)]
    wt = np.stack([1.2 + wv for wv in waves], axis=2)
    wt /= wt.sum(axis=2, keepdims=True)
    m = np.stack([120.0 + 60.0 * wv for wv in waves], axis=2)
    v = np.stack([40.0 + 20.0 * np.cos(xx / 9.0 + phase[k, 2]) for k in range(3)], axis=2)
    return wt.astype(np.float32), m.astype(np.float32), v.astype(np.float32)


def _step_warp(kernel, model, frame, hm, decide_before):
    """One call of a model-warp kernel (detector/_kernels.py) on ``model`` ((H, W, 3) arrays, given to the kernel
    as its (3, H, W) planes); returns (w2, m2, v2, background, bw), the model as planes."""
    w, m, v = (np.ascontiguousarray(np.moveaxis(a, 2, 0)) for a in model)
    w2, m2, v2 = (np.empty_like(w) for _ in range(3))
    background, bw = np.empty(frame.shape, np.float32), np.empty(frame.shape, np.uint8)
    kernel(w, m, v, w2, m2, v2, frame, background, bw, hm, 0.05, 9.0, 35.0, 0.05, 900.0, 4.0, 1.0, decide_before)
    return w2, m2, v2, background, bw


def test_model_warp_is_the_bilinear_of_the_previous_model():
    """The fused warp of homo/homo-imu/sw-warp: the background each pixel is compared with (before the update) is
    the bilinear interpolation of the previous model's w and m at the point the homography maps the pixel to
    (scipy's order-1 ``map_coordinates`` as the reference, within the float32 sampling point's error), and an
    uncovered pixel (its point outside the pixel centres) gets the fill, B = X. The K = 3 kernel and the generic-K
    one agree to float32 rounding, BW bit for bit."""
    from scipy.ndimage import map_coordinates

    from detector import _kernels

    h, w = 41, 57
    model = _random_model(h, w, seed=3)
    frame = np.random.default_rng(4).integers(0, 256, (h, w), dtype=np.uint8)
    th = np.deg2rad(2.0)  # previous pixel ← current pixel: a roll, a sub-pixel shift and a little perspective
    hm = np.array([[np.cos(th), -np.sin(th), 1.37], [np.sin(th), np.cos(th), -0.61], [2e-4, -1e-4, 1.0]])
    out3 = _step_warp(_kernels.step_warp3, model, frame, hm, True)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    q = hm @ np.stack([xx.ravel(), yy.ravel(), np.ones(h * w)])
    qx, qy = (q[0] / q[2]).reshape(h, w), (q[1] / q[2]).reshape(h, w)
    wt, mt = model[0].astype(np.float64), model[1].astype(np.float64)
    ws = np.stack([map_coordinates(wt[..., k], [qy, qx], order=1) for k in range(3)], axis=2)
    ms = np.stack([map_coordinates(mt[..., k], [qy, qx], order=1) for k in range(3)], axis=2)
    with np.errstate(invalid="ignore"):  # 0 / 0 outside the frame (map_coordinates' fill), not compared
        ref = (ws * ms).sum(axis=2) / ws.sum(axis=2)
    margin = 1e-3  # points this close to the edge of the pixel centres may fall either way in float32
    inside = (qx >= margin) & (qx <= w - 1 - margin) & (qy >= margin) & (qy <= h - 1 - margin)
    outside = (qx < -margin) | (qx > w - 1 + margin) | (qy < -margin) | (qy > h - 1 + margin)
    assert inside.sum() > 0.8 * h * w and outside.sum() > 50
    np.testing.assert_allclose(out3[3][inside], ref[inside], atol=0.01)
    np.testing.assert_array_equal(out3[3][outside], frame[outside].astype(np.float32))
    out_generic = _step_warp(_kernels.step_warp, model, frame, hm, True)
    for a, b in zip(out3[:4], out_generic[:4], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(out3[4], out_generic[4])


def test_model_warp_by_whole_pixels_moves_the_cells_exactly():
    """A whole-pixel translation moves the model cell by cell with no interpolation: the background is Σ w m of
    the shifted cells to float32 rounding (a blend of neighbours 0.01 px off would move it by ~1e-3 relative on
    this model), and the uncovered band (the two columns and the row the shift exposes) is the fill."""
    from detector import _kernels

    h, w = 30, 40
    model = _random_model(h, w, seed=5)
    frame = np.random.default_rng(6).integers(0, 256, (h, w), dtype=np.uint8)
    hm = np.array([[1.0, 0.0, 2.0], [0.0, 1.0, -1.0], [0.0, 0.0, 1.0]])  # (c, r) was at (c + 2, r - 1)
    background = _step_warp(_kernels.step_warp3, model, frame, hm, True)[3]
    wt, mt = (a.astype(np.float64)[0:h - 1, 2:w] for a in model[:2])
    expected = wt[..., 0] * mt[..., 0] + wt[..., 1] * mt[..., 1] + wt[..., 2] * mt[..., 2]
    np.testing.assert_allclose(background[1:, :w - 2], expected, rtol=1e-6)
    np.testing.assert_array_equal(background[0], frame[0].astype(np.float32))
    np.testing.assert_array_equal(background[:, w - 2:], frame[:, w - 2:].astype(np.float32))


def test_warped_detectors_refuse_frames_too_small_to_interpolate():
    with pytest.raises(ValueError, match=r"sw-warp: expected frames of at least 2 x 2 px .* found 5 x 1"):
        make_detector("sw-warp").process(np.zeros((1, 5), np.uint8), None)
