"""MEMS IMU noise model: gyroscope and accelerometer, seeded, returning ``detector.types.ImuSample``.

For each of the two sensors (3 axes each, independent) the reading at sample k is

    y_k = x_k + b_k + σ_w · n_k,            n_k ~ N(0, I₃)              (white noise)
    b_k = b_{k-1} + σ_rw · √Δt_k · m_k,     m_k ~ N(0, I₃)              (bias random walk)
    b_0 = σ_on · o,                         o ~ N(0, I₃), drawn once    (turn-on bias)

with x the true value (``true_gyro_radps`` body rates in rad/s; ``true_accel_mps2`` specific force in m/s², both in the
body frame x forward, y left, z up: at rest the accelerometer reads about +9.81 m/s² on +z), Δt_k = t_k - t_{k-1}
(0 for the first sample, so the walk starts at the first reading), and, from ``ImuConfig``:

* σ_w = noise density × √f_s: the discrete-time equivalent of continuous white noise of density N (units/√Hz)
  sampled at f_s = ``rate_hz`` (σ_d = N / √Δt, the convention of Kalibr's IMU noise model). Gyro:
  ``gyro_noise_density_radps_rthz`` (rad/s/√Hz); accelerometer: ``accel_noise_density_mps2_rthz`` (m/s²/√Hz).
  N is the Allan deviation at τ = 1 s ("angle / velocity random walk", ARW / VRW).
* σ_rw: the bias random-walk density, ``gyro_bias_rw_radps2_rthz`` (rad/s²/√Hz) and ``accel_bias_rw_mps3_rthz``
  (m/s³/√Hz): the bias changes by σ_rw · √τ (std) over τ seconds ("rate random walk"; the Allan variance rises as
  σ_rw² · τ / 3).
* σ_on: ``gyro_turn_on_bias_radps`` and ``accel_turn_on_bias_mps2``, the run-to-run bias (std).

The default ImuConfig is a consumer 6-axis part (ICM-20602 class). Scale-factor error, axis misalignment,
g-sensitivity and temperature drift are not modelled.

Random numbers: the turn-on biases take 6 standard normals at construction; each :meth:`ImuModel.sample` takes 12
(gyro walk, accel walk, gyro white, accel white, 3 each, in that order) from the given ``numpy.random.Generator``,
so a seed fixes every reading. The simulator draws a whole camera frame's deviates in one call (the same stream) and
runs the same arithmetic (``sim._flight_kernels.imu_sample_into``) inside its compiled tick loop, on ``state``.
"""

from __future__ import annotations

import math

import numpy as np

from detector.types import ImuSample
from scenarios.schema import ImuConfig
from sim import _flight_kernels as K


class ImuModel:
    """Gyro + accelerometer noise model (see the module docstring). Call :meth:`sample` at ``config.rate_hz``."""

    def __init__(self, config: ImuConfig, rng: np.random.Generator) -> None:
        fields = {
            "rate_hz": config.rate_hz,
            "gyro_noise_density_radps_rthz": config.gyro_noise_density_radps_rthz,
            "gyro_bias_rw_radps2_rthz": config.gyro_bias_rw_radps2_rthz,
            "gyro_turn_on_bias_radps": config.gyro_turn_on_bias_radps,
            "accel_noise_density_mps2_rthz": config.accel_noise_density_mps2_rthz,
            "accel_bias_rw_mps3_rthz": config.accel_bias_rw_mps3_rthz,
            "accel_turn_on_bias_mps2": config.accel_turn_on_bias_mps2,
        }
        for name, value in fields.items():
            positive = name == "rate_hz"
            ok = math.isfinite(value) and (value > 0 if positive else value >= 0)
            if not ok:
                raise ValueError(f"ImuConfig.{name}: expected {'> 0' if positive else '>= 0'}, found {value!r}")
        self.config = config
        self._rng = rng
        sqrt_rate = math.sqrt(config.rate_hz)
        #: discrete white-noise std per axis: gyro rad/s, accel m/s²
        self.gyro_white_std_radps = config.gyro_noise_density_radps_rthz * sqrt_rate
        self.accel_white_std_mps2 = config.accel_noise_density_mps2_rthz * sqrt_rate
        turn_on = rng.standard_normal(6)
        #: (4,): gyro bias walk density, accel bias walk density, gyro white std, accel white std
        self.consts = np.array([config.gyro_bias_rw_radps2_rthz, config.accel_bias_rw_mps3_rthz,
                                self.gyro_white_std_radps, self.accel_white_std_mps2])
        #: (7,): gyro bias (3), accel bias (3), time of the previous sample (NaN: none yet)
        self.state = np.empty(7)
        self.state[:3] = config.gyro_turn_on_bias_radps * turn_on[:3]
        self.state[3:6] = config.accel_turn_on_bias_mps2 * turn_on[3:]
        self.state[6] = math.nan
        self._out = np.empty(7)

    @property
    def rng(self) -> np.random.Generator:
        """The generator the readings draw from (12 standard normals per sample)."""
        return self._rng

    @property
    def gyro_bias_radps(self) -> np.ndarray:
        """Current gyro bias (rad/s, (3,), a copy)."""
        return self.state[:3].copy()

    @property
    def accel_bias_mps2(self) -> np.ndarray:
        """Current accelerometer bias (m/s², (3,), a copy)."""
        return self.state[3:6].copy()

    def sample(self, t_s: float, true_gyro_radps: np.ndarray, true_accel_mps2: np.ndarray) -> ImuSample:
        """One reading at time ``t_s`` (s, non-decreasing) of the true body rates (rad/s, (3,)) and specific force
        (m/s², (3,)). Returns an ImuSample with new arrays."""
        gyro = np.asarray(true_gyro_radps, dtype=float)
        accel = np.asarray(true_accel_mps2, dtype=float)
        if gyro.shape != (3,) or accel.shape != (3,):
            raise ValueError(
                f"ImuModel.sample: expected true_gyro_radps and true_accel_mps2 of shape (3,), "
                f"found {gyro.shape} and {accel.shape}"
            )
        t = float(t_s)
        t_prev = float(self.state[6])
        if t < t_prev:
            raise ValueError(f"ImuModel.sample: expected t_s >= the previous {t_prev!r} s, found {t!r}")
        out = self._out
        K.imu_sample_into(self.consts, self.state, t, float(gyro[0]), float(gyro[1]), float(gyro[2]),
                          float(accel[0]), float(accel[1]), float(accel[2]), self._rng.standard_normal(12), out)
        return ImuSample(t_s=t, gyro_radps=out[1:4].copy(), accel_mps2=out[4:7].copy())

    def sample_block(self, t_s: np.ndarray, true_gyro_radps: np.ndarray, true_accel_mps2: np.ndarray
                     ) -> tuple[ImuSample, ...]:
        """Readings at the times ``t_s`` (s, (n,), non-decreasing, not before the previous reading) of the true
        values (n, 3) each: the same samples, from the same draws, as ``sample`` called row by row (the n × 12
        deviates are drawn in one call)."""
        t = np.ascontiguousarray(t_s, dtype=float)
        gyro = np.ascontiguousarray(true_gyro_radps, dtype=float)
        accel = np.ascontiguousarray(true_accel_mps2, dtype=float)
        n = t.shape[0]
        if t.ndim != 1 or gyro.shape != (n, 3) or accel.shape != (n, 3):
            raise ValueError(f"ImuModel.sample_block: expected t_s (n,) and true values (n, 3), found {t.shape}, "
                             f"{gyro.shape} and {accel.shape}")
        if n and (np.any(np.diff(t) < 0) or t[0] < self.state[6]):
            raise ValueError(f"ImuModel.sample_block: expected non-decreasing t_s from {float(self.state[6])!r} s")
        out = np.empty((n, 7))
        K.imu_block_into(self.consts, self.state, t, gyro, accel, self._rng.standard_normal((n, 12)), out)
        return tuple(ImuSample(float(r[0]), r[1:4], r[4:7]) for r in out)
