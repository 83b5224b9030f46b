"""Wind and turbulence on the ego: gusts in the air velocity and turbulence moments on the body.

Each component is mean + a first-order Gauss-Markov process x (the low-order form of the Dryden turbulence
spectrum), advanced with its exact discretisation so the statistics do not depend on the step:

    x[k+1] = a · x[k] + sqrt(1 - a²) · σ · n[k],   a = exp(-Δt / τ),   n ~ N(0, 1)

which keeps Var(x) = σ² and the autocorrelation exp(-|t| / τ) at any Δt. The process starts in its stationary
distribution (x[0] ~ N(0, σ²)), so a run has no start-up transient. Draws come from the scenario seed's "wind"
stream (sim.world.SeedStreams).
"""

from __future__ import annotations

import math

import numpy as np

from scenarios.schema import WindConfig


class GaussMarkov3:
    """Three independent first-order Gauss-Markov processes of std ``std`` and time constant ``tau_s``."""

    def __init__(self, std: float, tau_s: float, dt_s: float, rng: np.random.Generator):
        if tau_s <= 0 or dt_s <= 0 or std < 0:
            raise ValueError(f"GaussMarkov3: expected std >= 0, tau_s > 0, dt_s > 0, found {std}, {tau_s}, {dt_s}")
        self._a = math.exp(-dt_s / tau_s)
        self._b = math.sqrt(1.0 - self._a * self._a) * std
        self._rng = rng
        self.value = rng.standard_normal(3) * std if std > 0 else np.zeros(3)

    def step(self) -> np.ndarray:
        """Advance by one Δt; returns the new value, shape (3,)."""
        if self._b > 0:
            self.value = self._a * self.value + self._b * self._rng.standard_normal(3)
        return self.value


class Wind:
    """Air velocity (world frame, m/s) and turbulence torque (body frame, N·m), advanced every ``dt_s``."""

    def __init__(self, config: WindConfig, dt_s: float, rng: np.random.Generator):
        self.config = config
        self.mean_mps = np.asarray(config.mean_mps, dtype=float)
        self._gust = GaussMarkov3(config.gust_std_mps, config.gust_time_constant_s, dt_s, rng)
        self._torque = GaussMarkov3(config.torque_std_nm, config.torque_time_constant_s, dt_s, rng)

    @property
    def still(self) -> bool:
        c = self.config
        return c.gust_std_mps == 0 and c.torque_std_nm == 0 and not np.any(self.mean_mps)

    @property
    def air_velocity_mps(self) -> np.ndarray:
        return self.mean_mps + self._gust.value

    @property
    def torque_body_nm(self) -> np.ndarray:
        return self._torque.value

    def step(self) -> None:
        self._gust.step()
        self._torque.step()
