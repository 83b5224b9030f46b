"""Camera model: noise statistics, PSF, motion blur, determinism, and the edge-shimmer test (anti-aliasing)."""

from __future__ import annotations

import sim.gl  # noqa: F401  (first: sets MUJOCO_GL before mujoco is imported)

# isort: split
import dataclasses
import math

import cv2
import numpy as np
import pytest

from detector.params import GmmParams
from scenarios.schema import CameraConfig, CameraModelConfig
from sim.camera_model import CameraModel, _normal_table, motion_blur_kernel, to_gray

NOISE_FREE = dict(read_noise_dn=0.0, full_well_e=float("inf"))


def _flat(level: int, w: int = 320, h: int = 240) -> np.ndarray:
    return np.full((h, w, 3), level, np.uint8)


def test_normal_table_is_standard():
    table = _normal_table()
    assert table.dtype == np.float32 and table.size == 2**14
    assert abs(float(table.mean())) < 1e-6 and float(table.std()) == pytest.approx(1.0, abs=1e-6)
    assert np.all(np.diff(table) > 0) and 3.5 < float(table.max()) < 4.2


@pytest.mark.parametrize("level", [0, 20, 128, 240])
def test_noise_statistics(level):
    """Mean = gain · s; std = gain · sqrt(s · 255 / FW + read²) (with 1/12 DN² of quantisation) within 3 %."""
    cfg = CameraModelConfig(psf_sigma_px=0.0, read_noise_dn=2.0, full_well_e=4000.0, gain=1.0)
    model = CameraModel(cfg, 320, 240, np.random.default_rng(3))
    out = np.stack([model.apply(_flat(level)) for _ in range(4)]).astype(np.float64)
    expected_std = math.sqrt(model.noise_std_dn(level) ** 2 + 1.0 / 12.0)
    if level == 0:  # clipped at 0: only the positive half survives; check the mean of the half-normal instead
        assert out.mean() == pytest.approx(model.noise_std_dn(0) / math.sqrt(2 * math.pi), rel=0.1)
        return
    assert out.mean() == pytest.approx(level, abs=0.05)
    assert out.std() == pytest.approx(expected_std, rel=0.03)
    # independent across pixels, channels and frames: neighbouring samples uncorrelated
    centred = out - out.mean()
    for a, b in [(centred[:, :, :-1], centred[:, :, 1:]), (centred[..., 0], centred[..., 1]), (centred[0], centred[1])]:
        assert abs(float((a * b).mean()) / float(centred.var())) < 0.02


def test_gain_scales_signal_and_noise():
    cfg = CameraModelConfig(psf_sigma_px=0.0, read_noise_dn=1.0, full_well_e=6000.0, gain=1.5)
    model = CameraModel(cfg, 320, 240, np.random.default_rng(0))
    out = model.apply(_flat(100)).astype(np.float64)
    assert out.mean() == pytest.approx(150.0, abs=0.1)
    assert out.std() == pytest.approx(math.sqrt(model.noise_std_dn(100) ** 2 + 1 / 12), rel=0.03)
    assert model.noise_std_dn(100) == pytest.approx(1.5 * math.sqrt(100 * 255 / 6000 + 1.0), rel=1e-12)
    saturated = model.apply(_flat(250))
    assert saturated.max() == 255 and np.mean(saturated == 255) > 0.9


def test_same_seed_same_noise():
    cfg = CameraModelConfig()
    frames = []
    for seed in (11, 11, 12):
        model = CameraModel(cfg, 160, 120, np.random.default_rng(seed))
        frames.append([model.apply(_flat(90, 160, 120)) for _ in range(2)])
    np.testing.assert_array_equal(frames[0][0], frames[1][0])
    np.testing.assert_array_equal(frames[0][1], frames[1][1])
    assert not np.array_equal(frames[0][0], frames[0][1])
    assert not np.array_equal(frames[0][0], frames[2][0])


def test_psf_width():
    """An impulse spreads with the configured standard deviation (second moment, within 5 %)."""
    for sigma in (0.6, 1.0):
        model = CameraModel(CameraModelConfig(psf_sigma_px=sigma, **NOISE_FREE), 64, 64, np.random.default_rng(0))
        img = np.zeros((64, 64, 3), np.uint8)
        img[32, 32] = 255
        out = model.apply(img)[..., 0].astype(np.float64)
        x = np.arange(64) - 32.0
        profile = out.sum(axis=0)
        measured = math.sqrt((profile * x**2).sum() / profile.sum())
        assert measured == pytest.approx(sigma, rel=0.05), (sigma, measured)


def test_flip_rows_and_supersample():
    """GL images are bottom-up; supersampling is the exact N×N box average."""
    cfg = CameraModelConfig(psf_sigma_px=0.0, supersample=2, **NOISE_FREE)
    model = CameraModel(cfg, 4, 3, np.random.default_rng(0))
    assert model.render_size_px == (8, 6)
    rendered = np.arange(6 * 8 * 3, dtype=np.uint8).reshape(6, 8, 3) * 2
    expected = rendered.reshape(3, 2, 4, 2, 3).astype(np.float64).mean(axis=(1, 3))
    np.testing.assert_array_equal(model.apply(rendered), np.round(expected).astype(np.uint8))
    np.testing.assert_array_equal(model.apply(rendered[::-1].copy(), flip_rows=True), np.round(expected))
    with pytest.raises(ValueError, match=r"expected a \(6, 8, 3\) uint8 image, found \(3, 4, 3\)"):
        model.apply(np.zeros((3, 4, 3), np.uint8))


def test_motion_blur():
    k = motion_blur_kernel((6.0, 0.0))
    assert k.sum() == pytest.approx(1.0, abs=1e-6)
    cols = np.nonzero(k.sum(axis=0) > 1e-6)[0]
    assert cols.max() - cols.min() in (6, 7)  # a 6 px line, bilinearly splatted
    assert np.count_nonzero(k.sum(axis=1) > 1e-6) == 1  # horizontal: one row
    cfg = CameraModelConfig(psf_sigma_px=0.0, motion_blur=True, **NOISE_FREE)
    model = CameraModel(cfg, 64, 64, np.random.default_rng(0))
    img = np.zeros((64, 64, 3), np.uint8)
    img[20, 30] = 255
    out = model.apply(img, blur_px=(0.0, 8.0))[..., 0]  # vertical motion, top-down axes
    rows, cols = np.nonzero(out)
    assert set(cols) == {30} and rows.min() >= 15 and rows.max() <= 25 and rows.max() - rows.min() >= 7
    # the same in GL (bottom-up) input: the kernel is flipped with the image
    out_gl = model.apply(img[::-1].copy(), flip_rows=True, blur_px=(0.0, 8.0))[..., 0]
    np.testing.assert_array_equal(out, out_gl)
    # below MIN_MOTION_BLUR_PX nothing happens
    np.testing.assert_array_equal(model.apply(img, blur_px=(0.1, 0.0)), img)


def test_config_errors():
    for field, value in [("psf_sigma_px", -1.0), ("read_noise_dn", -0.1), ("full_well_e", 0.0), ("gain", 0.0),
                         ("supersample", 0), ("exposure_s", -1e-3)]:  # fmt: skip
        cfg = dataclasses.replace(CameraModelConfig(), **{field: value})
        with pytest.raises(ValueError, match=f"CameraModelConfig.{field}: expected"):
            CameraModel(cfg, 32, 32, np.random.default_rng(0))


def test_gray_is_luma():
    rgb = np.random.default_rng(0).integers(0, 256, (10, 12, 3), dtype=np.uint8)
    expected = np.round(rgb @ np.array([0.299, 0.587, 0.114])).astype(np.int64)
    assert np.abs(to_gray(rgb).astype(np.int64) - expected).max() <= 1


# ---------------------------------------------------------------------------------------------------------- shimmer
SHIMMER_STEPS = 12
SHIMMER_STEP_PX = (0.13, 0.07)  # sub-pixel yaw and pitch steps per frame (image motion at the principal point)


def shimmer_metrics(camera: CameraConfig, *, steps: int = SHIMMER_STEPS) -> dict[str, float]:
    """Edge flicker of a static textured scene under sub-pixel camera rotation.

    Each frame is compared with the previous one warped by the exact rotation homography K R_cur^T R_prev K^-1
    (cubic interpolation), i.e. after compensating the known motion. At edge pixels (Sobel magnitude > 200 DN,
    border excluded) it returns the 99th percentile of |difference| (DN) and the fraction of edge pixels whose
    difference exceeds the detector's foreground threshold (GmmParams().t, 35 DN): pixels a motion-compensated
    background subtractor would report as moving. Noise-free camera model, so only rendering differences remain.
    """
    from sim.camera import EgoCamera
    from sim.render_bench import build_camera_scene

    scene = build_camera_scene(camera, intruders={})
    cam = EgoCamera(scene.model, scene.data, scene.camera_name, camera, {}, np.random.default_rng(0))
    k = cam.intrinsics.matrix()
    frames, rotations = [], []
    try:
        for i in range(steps):
            yaw = i * SHIMMER_STEP_PX[0] / cam.intrinsics.fx_px
            pitch = math.radians(-4.0) + i * SHIMMER_STEP_PX[1] / cam.intrinsics.fy_px
            scene.set_ego((0.0, 0.0, 20.0), yaw, pitch)
            frame = cam.capture(i, i / 30.0)
            frames.append(frame.gray.astype(np.float32))
            rotations.append(frame.pose.rotation_world_from_cam)
    finally:
        cam.close()
    return flicker_stats(frames, rotations, k)


def flicker_stats(frames: list[np.ndarray], rotations: list[np.ndarray], k: np.ndarray) -> dict[str, float]:
    """The measure of :func:`shimmer_metrics` on captured gray frames (float32 (H, W)), their camera rotations
    (world←camera, OpenCV axes) and the intrinsic matrix K: p99 of |difference| at edge pixels (DN), the fraction
    over the detector threshold, and the edge pixels per frame pair."""
    h, w = frames[0].shape
    border = 6
    inner = (slice(border, h - border), slice(border, w - border))
    diffs, edges = [], []
    for prev, cur, r_prev, r_cur in zip(frames[:-1], frames[1:], rotations[:-1], rotations[1:], strict=True):
        homography = k @ r_cur.T @ r_prev @ np.linalg.inv(k)
        warped = cv2.warpPerspective(prev, homography, (w, h), flags=cv2.INTER_CUBIC)
        gradient = np.hypot(cv2.Sobel(warped, cv2.CV_32F, 1, 0), cv2.Sobel(warped, cv2.CV_32F, 0, 1))
        edge = gradient[inner] > 200.0
        diffs.append(np.abs(warped - cur)[inner][edge])
        edges.append(int(edge.sum()))
    d = np.concatenate(diffs)
    threshold = GmmParams().t
    return {"p99_dn": float(np.percentile(d, 99)), "over_t": float(np.mean(d > threshold)),
            "edge_px": float(np.mean(edges))}  # fmt: skip


def _shimmer_camera(*, width_px: int = 640, height_px: int = 480, **overrides) -> CameraConfig:
    """The default detector camera, noise-free; ``multisample`` / ``edge_antialiasing`` go to CameraConfig, the
    other overrides to its CameraModelConfig."""
    camera_fields = {k: overrides.pop(k) for k in ("multisample", "edge_antialiasing") if k in overrides}
    model = dataclasses.replace(CameraModelConfig(), **NOISE_FREE, **overrides)
    return dataclasses.replace(CameraConfig(), width_px=width_px, height_px=height_px, model=model, **camera_fields)


@pytest.mark.render
def test_edges_do_not_shimmer():
    """Anti-aliasing: the default camera (analytic edge anti-aliasing + PSF) flickers at edges a small fraction of
    what raw rasterisation or the PSF alone do, on the structured scene (boxes, poles, the ground's far edge).

    Raw rasterisation (no PSF, no anti-aliasing) moves each edge by whole pixels, so under 0.13 px steps an edge
    pixel jumps by the full edge contrast. A Gaussian PSF of σ = 0.6 px cannot restore the lost sub-pixel
    position: it only cuts the jump to erf(0.5 / (σ√2)) ≈ 0.59 of the contrast, and most jumps still cross the
    detector's threshold. Edge anti-aliasing gives each straddling pixel its area share (sim/edge_aa.py); 4×
    MSAA (the costly option) samples coverage at 4 points. What edge anti-aliasing leaves is mostly poles and
    slivers narrower than about a pixel, which the raster shows or drops whole.
    """
    raw = shimmer_metrics(_shimmer_camera(psf_sigma_px=0.0, supersample=1, edge_antialiasing=False))
    psf_only = shimmer_metrics(_shimmer_camera(edge_antialiasing=False))
    default = shimmer_metrics(_shimmer_camera())
    msaa = shimmer_metrics(_shimmer_camera(multisample=True))
    print(f"shimmer raw {raw}\nshimmer psf only {psf_only}\nshimmer default {default}\nshimmer msaa {msaa}")
    assert raw["edge_px"] > 2000, raw  # the scene really has edges
    # the PSF alone: smaller jumps, but about as many pixels crossing the threshold
    assert psf_only["p99_dn"] < 0.8 * raw["p99_dn"], (psf_only, raw)
    assert psf_only["over_t"] > 0.5 * raw["over_t"], (psf_only, raw)
    # the default: jumps a fraction of raw's, few pixels over the threshold
    assert default["p99_dn"] < 0.35 * raw["p99_dn"], (default, raw)
    assert default["over_t"] < 0.2 * psf_only["over_t"], (default, psf_only)
    assert default["over_t"] < 0.01, default
    # 4× MSAA + PSF: flicker a fraction of raw's
    assert msaa["p99_dn"] < 0.35 * raw["p99_dn"], (msaa, raw)
    assert msaa["over_t"] < 0.2 * psf_only["over_t"], (msaa, psf_only)
