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
so a seed fixes every reading.
"""

from __future__ import annotations

import math

import numpy as np

from detector.types import ImuSample
from scenarios.schema import ImuConfig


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
        self._gyro_bias = config.gyro_turn_on_bias_radps * turn_on[:3]
        self._accel_bias = config.accel_turn_on_bias_mps2 * turn_on[3:]
        self._t_prev_s: float | None = None

    @property
    def gyro_bias_radps(self) -> np.ndarray:
        """Current gyro bias (rad/s, (3,), a copy)."""
        return self._gyro_bias.copy()

    @property
    def accel_bias_mps2(self) -> np.ndarray:
        """Current accelerometer bias (m/s², (3,), a copy)."""
        return self._accel_bias.copy()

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
        dt = 0.0 if self._t_prev_s is None else t - self._t_prev_s
        if dt < 0.0:
            raise ValueError(f"ImuModel.sample: expected t_s >= the previous {self._t_prev_s!r} s, found {t!r}")
        self._t_prev_s = t
        n = self._rng.standard_normal(12)
        sqrt_dt = math.sqrt(dt)
        self._gyro_bias = self._gyro_bias + self.config.gyro_bias_rw_radps2_rthz * sqrt_dt * n[0:3]
        self._accel_bias = self._accel_bias + self.config.accel_bias_rw_mps3_rthz * sqrt_dt * n[3:6]
        return ImuSample(
            t_s=t,
            gyro_radps=gyro + self._gyro_bias + self.gyro_white_std_radps * n[6:9],
            accel_mps2=accel + self._accel_bias + self.accel_white_std_mps2 * n[9:12],
        )
