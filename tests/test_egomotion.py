"""EgoMotionEstimator on synthetic IMU streams from a known rotation trajectory with the scenario IMU noise model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from detector.egomotion import (
    FORWARD_CAMERA_CAM_FROM_BODY,
    EgoMotionConfig,
    EgoMotionEstimator,
    FilterpyEgoMotionEstimator,
    _so3_exp,
    estimate_motions,
    motion_from_rotation,
)
from detector.types import CameraIntrinsics, ImuSample
from scenarios.schema import EgoConfig, ImuConfig, Scenario, VelocitySetpoint, WindConfig, WorldConfig
from sim.imu import ImuModel

G = 9.80665
INTR = CameraIntrinsics.from_hfov(640, 480, 70.0)


def _rates(t: np.ndarray) -> np.ndarray:
    """Smooth body rates (N, 3), rad/s: a yaw sweep with pitch and roll wobble (IMU-like, up to ~0.6 rad/s)."""
    return np.stack([0.15 * np.sin(2 * np.pi * 0.7 * t), 0.25 * np.sin(2 * np.pi * 0.4 * t + 1.0),
                     0.5 * np.sin(2 * np.pi * 0.25 * t) + 0.1], axis=1)


def _cumulative_product(incr: np.ndarray) -> np.ndarray:
    """Prefix products incr[0] @ incr[1] @ ... @ incr[i] of (N, 3, 3) matrices (a doubling scan: log2 N steps)."""
    out = incr.copy()
    step = 1
    while step < len(out):
        out[step:] = np.einsum("nij,njk->nik", out[:-step], out[step:])
        step *= 2
    return out


def _synthetic_flight(seconds: float, imu_hz: float, cam_hz: float, seed: int, cfg: ImuConfig | None = None,
                      jitter_s: float = 0.0, rate_scale: float = 1.0, preflight_s: float = 0.0):
    """True orientation on a 10 kHz grid; IMU samples at ``imu_hz`` from sim/imu.py's noise model (white noise,
    turn-on bias, bias random walk), after ``preflight_s`` of readings at rest in the level start attitude
    (delivered with frame 0, as the simulator does); frame times at ``cam_hz`` (optionally jittered); true
    FrameMotion per frame from the true orientations. Returns (pairs, true (F, 2) px, the IMU model)."""
    cfg = dataclasses.replace(cfg or ImuConfig(), rate_hz=imu_hz)
    rng = np.random.default_rng(seed)
    fine_dt = 1e-4
    n = int(seconds / fine_dt) + 1
    t = np.arange(n) * fine_dt
    w = _rates(t) * rate_scale
    incr = np.empty((n, 3, 3))
    incr[0] = np.eye(3)  # world ← body, level start
    incr[1:] = Rotation.from_rotvec(0.5 * (w[:-1] + w[1:]) * fine_dt).as_matrix()
    rots = _cumulative_product(incr)
    imu = ImuModel(cfg, rng)
    g_body = np.array([0.0, 0.0, G])
    samples = [imu.sample(-k / imu_hz, np.zeros(3), g_body) for k in range(round(preflight_s * imu_hz), 0, -1)]
    for i in np.round(np.arange(0, seconds, 1.0 / imu_hz) / fine_dt).astype(int):
        samples.append(imu.sample(float(t[i]), w[i], rots[i].T @ g_body))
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
    return pairs, np.array(true), imu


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


def _white_noise_floor_px(cam_hz: float, fx_px: float) -> float:
    """RMS per-frame shift error of a perfect filter: the gyro's white noise integrated over one frame interval,
    N·√(1/f_cam) rad, times f_x (small angles)."""
    return ImuConfig().gyro_noise_density_radps_rthz * math.sqrt(1.0 / cam_hz) * fx_px


@pytest.mark.slow
@pytest.mark.parametrize("imu_hz,cam_hz,jitter_s", [(500.0, 30.0, 0.0), (400.0, 29.97, 0.003), (1000.0, 24.0, 0.0)])
def test_rms_error_at_the_gyro_noise_floor_once_the_bias_is_learned(imu_hz, cam_hz, jitter_s):
    """With a pre-flight segment the per-frame error is the gyro's white noise (about 0.014 px here). Measured on
    these flights over seeds 0-4: 1.00-1.14 × the floor; without the pre-flight 1.2-15 × (the unlearned bias)."""
    pairs, true, _imu = _synthetic_flight(8.0, imu_hz, cam_hz, seed=3, jitter_s=jitter_s, preflight_s=2.0)
    rx, ry = _rms(estimate_motions(pairs, INTR), true)
    floor = _white_noise_floor_px(cam_hz, INTR.fx_px)
    assert rx <= 1.3 * floor and ry <= 1.3 * floor, (rx, ry, floor)
    assert float(np.sqrt(np.mean(true[:, 0] ** 2))) > 2.0  # and the camera really moves (up to 0.6 rad/s)


def test_partial_interval_is_integrated_not_dropped():
    # 500 Hz IMU, 30 Hz camera: every frame splits an IMU interval. Without the partial interval the rotation of
    # ~1/3 of an IMU period per frame would be lost or doubled (~0.1 px at these rates), far above the error here.
    cfg = ImuConfig(gyro_noise_density_radps_rthz=1e-9, gyro_bias_rw_radps2_rthz=1e-12, gyro_turn_on_bias_radps=0.0,
                    accel_noise_density_mps2_rthz=1e-9, accel_turn_on_bias_mps2=0.0)
    pairs, true, _imu = _synthetic_flight(3.0, 500.0, 30.0, seed=1, cfg=cfg)
    # the zero-rate update off: this trajectory's rate passes through zero, which it would take for bias
    rx, ry = _rms(estimate_motions(pairs, INTR, config=EgoMotionConfig(zero_rate_gate_radps=None)), true)
    assert rx < 0.01 and ry < 0.01, (rx, ry)


@pytest.mark.slow
def test_tilt_ekf_estimates_roll_pitch_gyro_bias():
    # a gently manoeuvring vehicle (rates <= 0.06 rad/s): the accelerometer is used only while hardly rotating
    cfg = ImuConfig(gyro_turn_on_bias_radps=0.0)
    pairs, _true, _imu = _synthetic_flight(10.0, 500.0, 30.0, seed=5, cfg=cfg, rate_scale=0.1)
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
    pairs, true, _imu = _synthetic_flight(4.0, 500.0, 30.0, seed=6, cfg=cfg, rate_scale=0.0)
    bias = np.array([0.004, -0.006, 0.01])
    biased = [(t, [ImuSample(s.t_s, s.gyro_radps + bias, s.accel_mps2) for s in chunk]) for t, chunk in pairs]
    est = EgoMotionEstimator(INTR)
    out = []
    for t, chunk in biased:
        est.add_imu_batch(chunk)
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
    # a batch is checked whole: a bad sample anywhere in it raises before any of it is used
    level = np.array([0, 0, G])
    with pytest.raises(ValueError, match=r"expected t_s > 0.002 \(increasing\), found 0.002"):
        est.add_imu_batch([ImuSample(0.002, np.zeros(3), level), ImuSample(0.002, np.zeros(3), level)])
    with pytest.raises(ValueError, match=r"at t_s=0.004: expected finite t_s, gyro_radps \(3,\)"):
        est.add_imu_batch([ImuSample(0.002, np.zeros(3), level), ImuSample(0.004, np.zeros(2), level)])
    est.add_imu_batch([ImuSample(0.002, np.zeros(3), level)])  # t = 0.002 was never taken
    with pytest.raises(ValueError, match="rotation"):
        EgoMotionEstimator(INTR, np.eye(3) * 2)


# -- simulated flights: the simulator's true motion, with sim/imu.py's noise model applied here (its bias known) --
_QUIET_IMU = ImuConfig(gyro_noise_density_radps_rthz=0.0, gyro_bias_rw_radps2_rthz=0.0, gyro_turn_on_bias_radps=0.0,
                       accel_noise_density_mps2_rthz=0.0, accel_bias_rw_mps3_rthz=0.0, accel_turn_on_bias_mps2=0.0,
                       preflight_s=0.0)
_TURBULENCE = WindConfig(gust_std_mps=0.8, torque_std_nm=0.01)  # the library's light turbulence


@pytest.fixture(scope="module")
def sim_flights():
    """3 s physics-only flights at 6 m/s in still air and in the library's turbulence, with a noise-free IMU:
    {name: (frame times (F,), true IMU samples per frame, true (dx, dy) per frame (F, 2), R_world_from_body at
    t = 0, intrinsics)}."""
    from sim.simulation import Simulation

    out = {}
    for name, wind in (("still", WindConfig()), ("turbulent", _TURBULENCE)):
        sc = Scenario(name=f"egomotion_{name}", duration_s=3.0, seed=3,
                      ego=EgoConfig(path=(VelocitySetpoint(0.0, (6.0, 0.0, 0.0)),), imu=_QUIET_IMU),
                      world=WorldConfig(texture_px=256, clouds=False, wind=wind))
        with Simulation(sc, render=False) as sim:
            steps = [sim.step_frame() for _ in range(sim.n_frames)]
            intr = sim.intrinsics
        out[name] = (np.array([st.frame.t_s for st in steps]), [st.imu for st in steps],
                     np.array([(st.frame.true_motion.dx_px, st.frame.true_motion.dy_px) for st in steps]),
                     steps[0].ego.rotation_world_from_body(), intr)
    return out


def _noisy(flight, seed: int, preflight_s: float):
    """The flight's true IMU samples read through sim/imu.py's model (default ImuConfig), after ``preflight_s`` of
    readings at rest in the initial attitude (as the simulator's ``ego.imu.preflight_s``). Returns (pairs, the
    true gyro bias at each frame's last sample (F, 3))."""
    times, imu_true, _true, r_wb0, _intr = flight
    model = ImuModel(ImuConfig(), np.random.default_rng(seed))
    rate = ImuConfig().rate_hz
    rest = r_wb0.T @ np.array([0.0, 0.0, G])
    pre = [model.sample(-k / rate, np.zeros(3), rest) for k in range(round(preflight_s * rate), 0, -1)]
    pairs, bias = [], []
    for i, (t_s, chunk) in enumerate(zip(times, imu_true, strict=True)):
        noisy = [model.sample(s.t_s, s.gyro_radps, s.accel_mps2) for s in chunk]
        pairs.append((float(t_s), (pre if i == 0 else []) + noisy))
        bias.append(model.gyro_bias_radps)
    return pairs, np.array(bias)


def _run(est, pairs):
    """Feed the pairs frame by frame: ((dx, dy) per frame (F, 2), bias estimate per frame (F, 3),
    attitude per frame (F, 3))."""
    motion, bias, att = [], [], []
    for t_s, chunk in pairs:
        est.add_imu_batch(chunk)
        m = est.motion_at_frame(t_s)
        motion.append((m.dx_px, m.dy_px))
        bias.append(est.gyro_bias_radps)
        att.append(est.attitude_rad)
    return np.array(motion), np.array(bias), np.array(att)


def _bias_error_ratio(est_bias: np.ndarray, true_bias: np.ndarray, turn_on: np.ndarray) -> np.ndarray:
    """|estimated - true bias| per frame over |turn-on bias| (1 = nothing learned)."""
    return np.linalg.norm(est_bias - true_bias, axis=1) / np.linalg.norm(turn_on)


def test_zero_rate_update_fires_in_still_flight_and_learns_the_bias(sim_flights):
    flight = sim_flights["still"]
    n_samples = sum(len(c) for c in flight[1])
    for seed in range(3):
        pairs, bias = _noisy(flight, seed, preflight_s=0.0)
        est = EgoMotionEstimator(flight[4])
        _m, b, _a = _run(est, pairs)
        assert est.zero_rate_updates > 0.8 * n_samples, (seed, est.zero_rate_updates, n_samples)
        # measured over seeds 0-3: 0.7-9 % of the turn-on bias left after 3 s
        assert _bias_error_ratio(b, bias, bias[0])[-1] < 0.2, seed


def test_zero_rate_update_is_not_fooled_by_turbulence(sim_flights):
    """In turbulence (jitter of 1-2 °/s RMS per axis) the gyro's rate crosses zero all the time but its spread
    over the window is far above the white noise: the ZARU never fires and the bias estimate keeps its prior (zero:
    the error stays the turn-on bias), where a test of the window's mean alone fires and takes the jitter for bias."""
    flight = sim_flights["turbulent"]
    for seed in range(3):
        pairs, bias = _noisy(flight, seed, preflight_s=0.0)
        est = EgoMotionEstimator(flight[4])
        _m, b, _a = _run(est, pairs)
        assert est.zero_rate_updates == 0, seed
        ratio = _bias_error_ratio(b, bias, bias[0])
        assert np.all((ratio > 0.8) & (ratio < 1.2)), seed  # measured over seeds 0-5: 0.88-1.11
        mean_only = EgoMotionEstimator(flight[4], config=EgoMotionConfig(zero_rate_std_factor=1e3))
        _m, b_mean_only, _a = _run(mean_only, pairs)
        assert mean_only.zero_rate_updates > 50, seed  # measured: 150-185 in 1500 samples
        assert _bias_error_ratio(b_mean_only, bias, bias[0]).max() > 2.0, seed  # measured: 2-9 × the turn-on bias


def test_preflight_segment_teaches_the_turn_on_bias(sim_flights):
    """2 s at rest before t = 0 (ego.imu.preflight_s): the bias is learned there and held through the turbulent
    flight, and the per-frame error is the gyro's white noise (without the pre-flight: 1.2-13.6 × that)."""
    flight = sim_flights["turbulent"]
    true_px = flight[2]
    floor = _white_noise_floor_px(30.0, flight[4].fx_px)
    for seed in range(3):
        pairs, bias = _noisy(flight, seed, preflight_s=2.0)
        m, b, _a = _run(EgoMotionEstimator(flight[4]), pairs)
        ratio = _bias_error_ratio(b, bias, bias[0])
        assert ratio[0] < 0.15 and ratio.max() < 0.2, (seed, ratio[0], ratio.max())  # measured: 0.8-8 %, <= 11 %
        rms = np.sqrt(np.mean((m[1:] - true_px[1:]) ** 2, axis=0))
        assert np.all(rms <= 1.3 * floor), (seed, rms, floor)  # measured: 0.84-1.14 × the floor


def test_fast_path_gives_the_filterpy_formulations_estimates(sim_flights):
    """The numba kernel against filterpy's ExtendedKalmanFilter on the same stream (turbulent flight with its
    pre-flight segment: the accelerometer and zero-rate updates both fire and both stay off at times)."""
    flight = sim_flights["turbulent"]
    pairs, _bias = _noisy(flight, 0, preflight_s=2.0)
    fast, ref = EgoMotionEstimator(flight[4]), FilterpyEgoMotionEstimator(flight[4])
    m_fast, b_fast, a_fast = _run(fast, pairs)
    m_ref, b_ref, a_ref = _run(ref, pairs)
    assert fast.zero_rate_updates == ref.zero_rate_updates
    assert 0 < ref.zero_rate_updates < sum(len(c) for _t, c in pairs)
    np.testing.assert_allclose(b_fast, b_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a_fast, a_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(m_fast, m_ref, rtol=0, atol=1e-9 * flight[4].fx_px)


def test_batch_equals_sample_by_sample_and_reset_forgets():
    pairs, _true, _imu = _synthetic_flight(1.0, 500.0, 30.0, seed=2, preflight_s=0.5)
    one = EgoMotionEstimator(INTR)
    by_sample = []
    for t_s, chunk in pairs:
        for s in chunk:
            one.add_imu(s)
        by_sample.append(one.motion_at_frame(t_s))
    batch = EgoMotionEstimator(INTR)
    first = _run(batch, pairs)
    assert [(m.dx_px, m.dy_px) for m in by_sample] == [tuple(x) for x in first[0]]
    batch.reset()
    again = _run(batch, pairs)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("roll_deg_per_frame", [0.0, 0.3])
def test_estimator_recovers_the_synthetic_sequences_motion_from_its_imu_stream(roll_deg_per_frame):
    """The bench's sequences (detector/bench.py): the IMU stream of ``synthetic_imu`` is the rotation the frames
    show. Measured at 640×480, seeds 0, 4, 11: shift RMS 0.021–0.022 px (of true shifts up to ~3 px per frame),
    largest per-axis error 0.042 px (about 0.03 px of it is the trapezoid's error where the rate steps at a frame
    time, measured without noise), the image corners through the estimated homography RMS 0.032–0.036 px off
    the true one's (the largest 0.12 px)."""
    from detector.evaluation import SyntheticConfig, synthetic_imu, synthetic_sequence

    cfg = SyntheticConfig(width_px=640, height_px=480, n_frames=40, seed=11, objects=0, rotating_camera=True,
                          roll_deg_per_frame=roll_deg_per_frame)
    frames = synthetic_sequence(cfg)
    stream = synthetic_imu(cfg)
    assert [t for t, _ in stream] == [f.t_s for f in frames]
    assert len(stream[0][1]) == 1001 and stream[0][1][0].t_s == pytest.approx(-2.0)  # the still pre-flight 2 s
    for (t_prev, _), (t_s, chunk) in zip(stream[:-1], stream[1:], strict=True):
        assert 16 <= len(chunk) <= 17 and all(t_prev < s.t_s <= t_s + 1e-9 for s in chunk)
    est = estimate_motions(stream, frames[0].intrinsics)
    err = np.array([[m.dx_px - f.true_motion.dx_px, m.dy_px - f.true_motion.dy_px]
                    for f, m in zip(frames[1:], est[1:], strict=True)])
    assert math.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.03 and np.abs(err).max() < 0.06
    corners = np.array([[0.0, 639.0, 0.0, 639.0], [0.0, 0.0, 479.0, 479.0], [1.0, 1.0, 1.0, 1.0]])
    off = []
    for f, m in zip(frames[1:], est[1:], strict=True):
        a, b = m.homography() @ corners, f.true_motion.homography() @ corners
        off.append(np.hypot(*(a[:2] / a[2] - b[:2] / b[2])))
    assert math.sqrt(np.mean(np.square(off))) < 0.06


def test_synthetic_imu_needs_a_rotating_camera():
    from detector.evaluation import SyntheticConfig, synthetic_imu

    with pytest.raises(ValueError, match="rotating camera"):
        synthetic_imu(SyntheticConfig(n_frames=4))
