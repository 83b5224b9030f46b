"""ImuModel: white-noise level, bias random walk growth, turn-on bias, determinism, input checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from detector.types import ImuSample
from scenarios.schema import ImuConfig
from sim.imu import ImuModel

RATE_HZ = 500.0
ONLY_WHITE = ImuConfig(rate_hz=RATE_HZ, gyro_bias_rw_radps2_rthz=0.0, gyro_turn_on_bias_radps=0.0,
                       accel_bias_rw_mps3_rthz=0.0, accel_turn_on_bias_mps2=0.0)  # fmt: skip
ONLY_WALK = dataclasses.replace(ONLY_WHITE, gyro_noise_density_radps_rthz=0.0, accel_noise_density_mps2_rthz=0.0,
                                gyro_bias_rw_radps2_rthz=2.0e-4, accel_bias_rw_mps3_rthz=3.0e-3)  # fmt: skip
GRAVITY = np.array([0.0, 0.0, 9.81])
ZERO3 = np.zeros(3)


def _run(config: ImuConfig, n: int, seed: int = 0, true_gyro=ZERO3, true_accel=GRAVITY):
    imu = ImuModel(config, np.random.default_rng(seed))
    samples = [imu.sample(i / config.rate_hz, true_gyro, true_accel) for i in range(n)]
    gyro = np.array([s.gyro_radps for s in samples])
    accel = np.array([s.accel_mps2 for s in samples])
    return samples, gyro, accel


def _allan_deviation(x: np.ndarray, m: int) -> np.ndarray:
    """Overlapping Allan deviation per axis of samples x (n, 3) for clusters of m samples."""
    c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), x]), axis=0)
    means = (c[m:] - c[:-m]) / m
    d = means[m:] - means[:-m]
    return np.sqrt(0.5 * np.mean(d**2, axis=0))


def test_white_noise_level():
    """Per-sample std = density × √rate (within 3 %), zero mean, and the Allan deviation at τ falls as N / √τ."""
    n = 30000
    _, gyro, accel = _run(ONLY_WHITE, n)
    gyro_std = ONLY_WHITE.gyro_noise_density_radps_rthz * math.sqrt(RATE_HZ)
    accel_std = ONLY_WHITE.accel_noise_density_mps2_rthz * math.sqrt(RATE_HZ)
    np.testing.assert_allclose(gyro.std(axis=0), gyro_std, rtol=0.03)
    np.testing.assert_allclose((accel - GRAVITY).std(axis=0), accel_std, rtol=0.03)
    assert np.all(np.abs(gyro.mean(axis=0)) < 4 * gyro_std / math.sqrt(n))
    for tau_s in (0.1, 1.0):
        m = int(tau_s * RATE_HZ)
        adev = _allan_deviation(gyro, m)
        np.testing.assert_allclose(adev, ONLY_WHITE.gyro_noise_density_radps_rthz / math.sqrt(tau_s), rtol=0.12)


def test_bias_random_walk_growth():
    """Bias increments over τ have std σ_rw √τ: a random walk (variance ∝ τ), checked at 0.1 s and 1 s."""
    n = 60000  # 120 s
    _, gyro, accel = _run(ONLY_WALK, n, seed=1)
    for x, density in ((gyro, ONLY_WALK.gyro_bias_rw_radps2_rthz), (accel - GRAVITY, ONLY_WALK.accel_bias_rw_mps3_rthz)):
        stds = {}
        for tau_s in (0.1, 1.0):
            lag = int(tau_s * RATE_HZ)
            increments = (x[lag:] - x[:-lag]).reshape(-1)
            stds[tau_s] = increments.std()
            assert stds[tau_s] == pytest.approx(density * math.sqrt(tau_s), rel=0.12), (tau_s, stds[tau_s])
        # growth ∝ √τ (a constant bias or white noise would not grow; a ramp would grow ∝ τ)
        assert stds[1.0] / stds[0.1] == pytest.approx(math.sqrt(10.0), rel=0.15)


def test_turn_on_bias_across_runs():
    cfg = dataclasses.replace(ONLY_WHITE, gyro_noise_density_radps_rthz=0.0, accel_noise_density_mps2_rthz=0.0,
                              gyro_turn_on_bias_radps=0.005, accel_turn_on_bias_mps2=0.05)  # fmt: skip
    gyro0, accel0 = [], []
    for seed in range(400):
        imu = ImuModel(cfg, np.random.default_rng(seed))
        first = imu.sample(0.0, np.zeros(3), GRAVITY)
        later = imu.sample(1.0, np.zeros(3), GRAVITY)
        np.testing.assert_array_equal(first.gyro_radps, later.gyro_radps)  # constant within a run (no walk)
        gyro0.append(first.gyro_radps)
        accel0.append(first.accel_mps2 - GRAVITY)
    assert np.std(gyro0) == pytest.approx(0.005, rel=0.1)
    assert np.std(accel0) == pytest.approx(0.05, rel=0.1)


def test_true_values_pass_through():
    """The defaults are small against a 1 rad/s turn and gravity: readings track the truth."""
    _, gyro, accel = _run(ImuConfig(), 2000, true_gyro=np.array([0.0, 0.0, 1.0]))
    assert np.abs(gyro.mean(axis=0) - [0, 0, 1.0]).max() < 0.03
    assert np.abs(accel.mean(axis=0) - GRAVITY).max() < 0.25


def test_same_seed_same_samples():
    a, _, _ = _run(ImuConfig(), 200, seed=7)
    b, _, _ = _run(ImuConfig(), 200, seed=7)
    c, _, _ = _run(ImuConfig(), 200, seed=8)
    assert all(isinstance(s, ImuSample) for s in a)
    for x, y in zip(a, b, strict=True):
        assert x.t_s == y.t_s
        np.testing.assert_array_equal(x.gyro_radps, y.gyro_radps)
        np.testing.assert_array_equal(x.accel_mps2, y.accel_mps2)
    assert not np.array_equal(a[5].gyro_radps, c[5].gyro_radps)


def test_input_errors():
    with pytest.raises(ValueError, match="ImuConfig.gyro_noise_density_radps_rthz: expected >= 0, found -1.0"):
        ImuModel(dataclasses.replace(ImuConfig(), gyro_noise_density_radps_rthz=-1.0), np.random.default_rng(0))
    with pytest.raises(ValueError, match="ImuConfig.rate_hz: expected > 0"):
        ImuModel(dataclasses.replace(ImuConfig(), rate_hz=0.0), np.random.default_rng(0))
    imu = ImuModel(ImuConfig(), np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"shape \(3,\).*found \(2,\)"):
        imu.sample(0.0, np.zeros(2), GRAVITY)
    imu.sample(1.0, np.zeros(3), GRAVITY)
    with pytest.raises(ValueError, match="expected t_s >= the previous 1.0 s, found 0.5"):
        imu.sample(0.5, np.zeros(3), GRAVITY)
