"""Wind and turbulence (sim/wind.py): stationary statistics, determinism, and its effect on the flying ego."""

import dataclasses
import math

import numpy as np
import pytest

from scenarios.schema import EgoConfig, Scenario, VelocitySetpoint, WindConfig, WorldConfig
from sim.wind import GaussMarkov3, Wind


def test_gauss_markov_keeps_std_and_correlation_time():
    dt_s, tau_s, std = 0.004, 0.3, 0.02
    gm = GaussMarkov3(std, tau_s, dt_s, np.random.default_rng(1))
    x = np.array([gm.step().copy() for _ in range(100_000)])
    assert x.std(axis=0) == pytest.approx([std] * 3, rel=0.1)
    lag = int(round(tau_s / dt_s))
    a = x[:, 0] - x[:, 0].mean()
    rho = float(np.dot(a[:-lag], a[lag:]) / np.dot(a, a))
    assert rho == pytest.approx(math.exp(-1.0), abs=0.1)  # autocorrelation e^-1 at one time constant


def test_still_air_is_still_and_seeded_wind_repeats():
    still = Wind(WindConfig(), 0.004, np.random.default_rng(0))
    still.step()
    assert still.still and not np.any(still.air_velocity_mps) and not np.any(still.torque_body_nm)
    cfg = WindConfig(mean_mps=(2.0, 0.0, 0.0), gust_std_mps=0.8, torque_std_nm=0.01)
    a, b = (Wind(cfg, 0.004, np.random.default_rng(5)) for _ in range(2))
    for _ in range(50):
        a.step()
        b.step()
    np.testing.assert_array_equal(a.air_velocity_mps, b.air_velocity_mps)
    np.testing.assert_array_equal(a.torque_body_nm, b.torque_body_nm)


LIBRARY_WIND = WindConfig(gust_std_mps=0.8, torque_std_nm=0.01)  # "light turbulence" of the library (README)


def _cruise_rates_deg(wind: WindConfig, seconds: float = 8.0) -> np.ndarray:
    """True body rates (deg/s, (frames, 3)) of the ego cruising at the library's 6 m/s in ``wind``."""
    from sim.simulation import Simulation

    sc = Scenario(name="wind_probe", duration_s=seconds, seed=3,
                  ego=EgoConfig(path=(VelocitySetpoint(0.0, (6.0, 0.0, 0.0)),)),
                  world=dataclasses.replace(WorldConfig(texture_px=256), wind=wind))
    with Simulation(sc, render=False) as sim:
        rates = [sim.step_frame().ego.body_rates_radps for _ in range(sim.n_frames)]
    return np.degrees(np.array(rates))


def test_turbulence_makes_the_camera_jitter_as_documented():
    """The library's light turbulence jitters the camera by 2–3 °/s RMS (README "Scenarios"), on every axis.
    Measured over seeds 0–7 of this 8 s cruise: 2.19–3.05 °/s RMS (norm of the three axes), 0.81–2.45 per axis."""
    calm = _cruise_rates_deg(WindConfig())
    assert np.abs(calm).max() < 0.05  # trimmed flight in still air does not rotate
    gusty = _cruise_rates_deg(LIBRARY_WIND)
    rms_axes = np.sqrt((gusty**2).mean(axis=0))
    rms = float(np.sqrt((gusty**2).sum(axis=1).mean()))
    assert 1.8 < rms < 3.5, rms
    assert (rms_axes > 0.5).all() and (rms_axes < 3.0).all(), rms_axes  # roll too, which no image shift follows
