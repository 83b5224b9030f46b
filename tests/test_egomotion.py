"""EgoMotionEstimator on synthetic IMU streams from a known rotation trajectory with the scenario IMU noise model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from detector.egomotion import (
    FORWARD_CAMERA_CAM_FROM_BODY,
    EgoMotionConfig,
    EgoMotionEstimator,
    _so3_exp,
    estimate_motions,
    motion_from_rotation,
)
from detector.types import CameraIntrinsics, ImuSample
from scenarios.schema import ImuConfig

G = 9.80665
INTR = CameraIntrinsics.from_hfov(640, 480, 70.0)


def _rates(t: np.ndarray) -> np.ndarray:
    """Smooth body rates (N, 3), rad/s: a yaw sweep with pitch and roll wobble (IMU-like, up to ~0.6 rad/s)."""
    return np.stack([0.15 * np.sin(2 * np.pi * 0.7 * t), 0.25 * np.sin(2 * np.pi * 0.4 * t + 1.0),
                     0.5 * np.sin(2 * np.pi * 0.25 * t) + 0.1], axis=1)


def _synthetic_flight(seconds: float, imu_hz: float, cam_hz: float, seed: int, cfg: ImuConfig | None = None,
                      jitter_s: float = 0.0, rate_scale: float = 1.0):
    """True orientation on a 10 kHz grid; IMU samples at ``imu_hz`` with white noise, turn-on bias and bias random
    walk; frame times at ``cam_hz`` (optionally jittered); true FrameMotion per frame from the true orientations."""
    cfg = cfg or ImuConfig()
    rng = np.random.default_rng(seed)
    fine_dt = 1e-4
    n = int(seconds / fine_dt) + 1
    t = np.arange(n) * fine_dt
    w = _rates(t) * rate_scale
    rots = np.empty((n, 3, 3))
    rots[0] = np.eye(3)  # world ← body, level start
    for i in range(1, n):
        rots[i] = rots[i - 1] @ _so3_exp(0.5 * (w[i - 1] + w[i]) * fine_dt)
    imu_idx = np.round(np.arange(0, seconds, 1.0 / imu_hz) / fine_dt).astype(int)
    bias = rng.normal(0, cfg.gyro_turn_on_bias_radps, 3)
    abias = rng.normal(0, cfg.accel_turn_on_bias_mps2, 3)
    sig_g = cfg.gyro_noise_density_radps_rthz * math.sqrt(imu_hz)
    sig_a = cfg.accel_noise_density_mps2_rthz * math.sqrt(imu_hz)
    samples = []
    for i in imu_idx:
        bias = bias + rng.normal(0, cfg.gyro_bias_rw_radps2_rthz / math.sqrt(imu_hz), 3)
        f = rots[i].T @ np.array([0.0, 0.0, G])
        samples.append(ImuSample(float(t[i]), w[i] + bias + rng.normal(0, sig_g, 3),
                                 f + abias + rng.normal(0, sig_a, 3)))
    frame_t = np.arange(0, seconds - 0.05, 1.0 / cam_hz)
    if jitter_s:
        frame_t = frame_t + rng.uniform(-jitter_s, jitter_s, frame_t.size) * (np.arange(frame_t.size) > 0)
    frame_idx = np.round(frame_t / fine_dt).astype(int)
    true = [(0.0, 0.0)]
    for a, b in zip(frame_idx[:-1], frame_idx[1:], strict=True):
        m = motion_from_rotation(rots[a].T @ rots[b], INTR, FORWARD_CAMERA_CAM_FROM_BODY)
        true.append((m.dx_px, m.dy_px))
    pairs = []
    j = 0
    for fi in frame_idx:
        chunk = []
        while j < len(samples) and samples[j].t_s <= t[fi] + 1e-12:
            chunk.append(samples[j])
            j += 1
        pairs.append((float(t[fi]), chunk))
    return pairs, np.array(true)


def _rms(est, true):
    e = np.array([(m.dx_px, m.dy_px) for m in est]) - true
    return float(np.sqrt(np.mean(e[:, 0] ** 2))), float(np.sqrt(np.mean(e[:, 1] ** 2)))


def test_sign_convention_yaw_left_moves_background_right():
    # a camera yawing left (positive rate about body z up) moves the background right: dx > 0 (docs/algorithm.md)
    m = motion_from_rotation(_so3_exp(np.array([0.0, 0.0, 0.01])), INTR, FORWARD_CAMERA_CAM_FROM_BODY)
    assert m.dx_px == pytest.approx(INTR.fx_px * math.tan(0.01), rel=1e-9) and abs(m.dy_px) < 1e-9
    # nose up (negative pitch rate about body y left, in FLU) moves the background down: dy > 0
    m = motion_from_rotation(_so3_exp(np.array([0.0, -0.01, 0.0])), INTR, FORWARD_CAMERA_CAM_FROM_BODY)
    assert m.dy_px == pytest.approx(INTR.fy_px * math.tan(0.01), rel=1e-9) and abs(m.dx_px) < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("imu_hz,cam_hz,jitter_s", [(500.0, 30.0, 0.0), (400.0, 29.97, 0.003), (1000.0, 24.0, 0.0)])
def test_rms_error_below_half_pixel_with_default_noise(imu_hz, cam_hz, jitter_s):
    pairs, true = _synthetic_flight(8.0, imu_hz, cam_hz, seed=3, jitter_s=jitter_s)
    est = estimate_motions(pairs, INTR)
    rx, ry = _rms(est, true)
    assert rx <= 0.5 and ry <= 0.5, (rx, ry)
    # and the motion is not trivially small: the error is < 5 % of the motion itself
    assert rx < 0.05 * float(np.sqrt(np.mean(true[:, 0] ** 2)))


def test_partial_interval_is_integrated_not_dropped():
    # 500 Hz IMU, 30 Hz camera: every frame splits an IMU interval. Without the partial interval the rotation of
    # ~1/3 of an IMU period per frame would be lost or doubled (~0.1 px at these rates), far above the error here.
    cfg = ImuConfig(gyro_noise_density_radps_rthz=1e-9, gyro_bias_rw_radps2_rthz=1e-12, gyro_turn_on_bias_radps=0.0,
                    accel_noise_density_mps2_rthz=1e-9, accel_turn_on_bias_mps2=0.0)
    pairs, true = _synthetic_flight(3.0, 500.0, 30.0, seed=1, cfg=cfg)
    # the zero-rate update off: this trajectory's rate passes through zero, which it would take for bias
    rx, ry = _rms(estimate_motions(pairs, INTR, config=EgoMotionConfig(zero_rate_gate_radps=None)), true)
    assert rx < 0.01 and ry < 0.01, (rx, ry)


@pytest.mark.slow
def test_tilt_ekf_estimates_roll_pitch_gyro_bias():
    # a gently manoeuvring vehicle (rates <= 0.06 rad/s): the accelerometer is used only while hardly rotating
    cfg = ImuConfig(gyro_turn_on_bias_radps=0.0)
    pairs, _true = _synthetic_flight(10.0, 500.0, 30.0, seed=5, cfg=cfg, rate_scale=0.1)
    # add a large known bias on x and y (0.05 rad/s, 10× the default turn-on bias)
    est = EgoMotionEstimator(INTR)
    for _t, chunk in pairs:
        for s in chunk:
            est.add_imu(ImuSample(s.t_s, s.gyro_radps + np.array([0.05, -0.05, 0.0]), s.accel_mps2))
    b = est.gyro_bias_radps
    # converging (the large accelerometer noise, chosen for manoeuvring flight, makes it take ~10 s)
    assert abs(b[0] - 0.05) < 0.02 and abs(b[1] + 0.05) < 0.02, b


def test_zero_rate_update_estimates_yaw_bias_in_hover():
    """The yaw bias is invisible to the accelerometer; a hovering vehicle's gyro reads it (ZARU). Left in, a
    0.01 rad/s bias would drift the model by 0.15 px per frame, 4.6 px per second."""
    cfg = ImuConfig(gyro_turn_on_bias_radps=0.0)
    pairs, true = _synthetic_flight(4.0, 500.0, 30.0, seed=6, cfg=cfg, rate_scale=0.0)
    bias = np.array([0.004, -0.006, 0.01])
    biased = [(t, [ImuSample(s.t_s, s.gyro_radps + bias, s.accel_mps2) for s in chunk]) for t, chunk in pairs]
    est = EgoMotionEstimator(INTR)
    out = []
    for t, chunk in biased:
        est.add_imu_samples(chunk)
        out.append(est.motion_at_frame(t))
    np.testing.assert_allclose(est.gyro_bias_radps, bias, atol=1.5e-3)
    drift = np.abs(np.sum([(m.dx_px, m.dy_px) for m in out], axis=0))
    off = estimate_motions(biased, INTR, config=EgoMotionConfig(zero_rate_gate_radps=None))
    drift_off = np.abs(np.sum([(m.dx_px, m.dy_px) for m in off], axis=0))
    assert drift[0] < 0.2 * drift_off[0] and drift_off[0] > 5.0, (drift, drift_off)


def test_bad_imu_input_raises():
    est = EgoMotionEstimator(INTR)
    est.add_imu(ImuSample(0.0, np.zeros(3), np.array([0, 0, G])))
    with pytest.raises(ValueError, match="increasing"):
        est.add_imu(ImuSample(0.0, np.zeros(3), np.array([0, 0, G])))
    with pytest.raises(ValueError, match="finite"):
        est.add_imu(ImuSample(0.01, np.array([np.nan, 0, 0]), np.array([0, 0, G])))
    with pytest.raises(ValueError, match="rotation"):
        EgoMotionEstimator(INTR, np.eye(3) * 2)
