"""Wind and turbulence on the ego: gusts in the air velocity and turbulence moments on the body.

Each component is mean + a first-order Gauss-Markov process x (the low-order form of the Dryden turbulence
spectrum), advanced with its exact discretisation so the statistics do not depend on the step:

    x[k+1] = a · x[k] + sqrt(1 - a²) · σ · n[k],   a = exp(-Δt / τ),   n ~ N(0, 1)

which keeps Var(x) = σ² and the autocorrelation exp(-|t| / τ) at any Δt. The process starts in its stationary
distribution (x[0] ~ N(0, σ²)), so a run has no start-up transient. Draws come from the scenario seed's "wind"
stream (sim.world.SeedStreams). The simulator advances the same processes inside its compiled tick loop
(``sim._flight_kernels.run_ticks``, on ``value`` in place), with each frame's deviates drawn in one call in the order
``step`` draws them (gusts, then torque, per step).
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
        self.a = math.exp(-dt_s / tau_s)  #: x[k+1] = a·x[k] + b·n[k]
        self.b = math.sqrt(1.0 - self.a * self.a) * std
        self._rng = rng
        self.value = rng.standard_normal(3) * std if std > 0 else np.zeros(3)

    @property
    def draws(self) -> bool:
        """Whether a step draws deviates (3 standard normals); a process of std 0 stays at 0 and draws none."""
        return self.b > 0

    def step(self) -> np.ndarray:
        """Advance by one Δt in place; returns the value, shape (3,)."""
        if self.b > 0:
            self.value[:] = self.a * self.value + self.b * self._rng.standard_normal(3)
        return self.value


class Wind:
    """Air velocity (world frame, m/s) and turbulence torque (body frame, N·m), advanced every ``dt_s``."""

    def __init__(self, config: WindConfig, dt_s: float, rng: np.random.Generator):
        self.config = config
        self.mean_mps = np.asarray(config.mean_mps, dtype=float)
        self.rng = rng
        self.gust = GaussMarkov3(config.gust_std_mps, config.gust_time_constant_s, dt_s, rng)
        self.torque = GaussMarkov3(config.torque_std_nm, config.torque_time_constant_s, dt_s, rng)

    @property
    def still(self) -> bool:
        c = self.config
        return c.gust_std_mps == 0 and c.torque_std_nm == 0 and not np.any(self.mean_mps)

    @property
    def air_velocity_mps(self) -> np.ndarray:
        return self.mean_mps + self.gust.value

    @property
    def torque_body_nm(self) -> np.ndarray:
        return self.torque.value

    @property
    def draws_per_step(self) -> int:
        """Standard normals one ``step`` takes from the generator: 3 per process with a non-zero std."""
        return 3 * int(self.gust.draws) + 3 * int(self.torque.draws)

    def step(self) -> None:
        self.gust.step()
        self.torque.step()
