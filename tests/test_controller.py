"""Cascaded quadrotor controller: mixer algebra and saturation, hover hold, 10 m/s forward flight, yaw tracking.

Closed-loop tests fly the real MuJoCo quadrotor through ``Simulation`` (render=False: physics only).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenarios.schema import EgoConfig, Scenario, VelocitySetpoint, WorldConfig
from sim.controller import Mixer
from sim.models import GRAVITY_MPS2, QUADROTOR
from sim.simulation import Simulation
from sim.types import VelocityCommand

MASS_KG = 1.5


def _hover_sim(mass_kg: float = MASS_KG) -> Simulation:
    sc = Scenario(name="ctrl", duration_s=30.0, seed=1, world=WorldConfig(texture_px=128),
                  ego=EgoConfig(mass_kg=mass_kg, path=(VelocitySetpoint(0.0, (0.0, 0.0, 0.0)),)))
    return Simulation(sc, render=False)


def _fly(sim: Simulation, command: VelocityCommand, seconds: float) -> list:
    steps = []
    for _ in range(int(round(seconds / sim.camera_period_s))):
        steps.append(sim.step_frame(command))
        tmax = sim.controller.mixer.thrust_max_n
        assert np.all(sim.data.ctrl >= 0.0) and np.all(sim.data.ctrl <= tmax + 1e-9)
    return steps


def test_mixer_reproduces_thrust_and_torques_when_unsaturated():
    mixer = Mixer(QUADROTOR, QUADROTOR.max_thrust_per_motor_n(MASS_KG))
    rng = np.random.default_rng(0)
    for _ in range(20):
        f = rng.uniform(8.0, 20.0)
        tau = rng.uniform(-0.3, 0.3, 3) * np.array([1, 1, 0.1])
        t = mixer.mix(f, tau)
        np.testing.assert_allclose(mixer.allocation @ t, [f, *tau], atol=1e-9)


def test_mixer_gives_up_yaw_before_roll_pitch_and_stays_in_range():
    tmax = QUADROTOR.max_thrust_per_motor_n(MASS_KG)
    mixer = Mixer(QUADROTOR, tmax)
    f = MASS_KG * GRAVITY_MPS2
    tau = np.array([0.8, -0.5, 0.5])  # roll/pitch feasible alone, the yaw demand is not on top of them
    t = mixer.mix(f, tau)
    assert np.all(t >= 0) and np.all(t <= tmax)
    out = mixer.allocation @ t
    np.testing.assert_allclose(out[1:3], tau[:2], rtol=1e-9)  # roll and pitch kept exactly
    assert 0 < out[3] < tau[2]  # yaw reduced, same sign
    t = mixer.mix(100.0, np.zeros(3))  # thrust saturates: all motors at the limit, no negative thrusts
    np.testing.assert_allclose(t, tmax)


def test_hover_is_held_after_a_disturbance():
    with _hover_sim() as sim:
        adr = sim.world.ego_dof_adr
        sim.data.qvel[adr:adr + 6] = [1.5, -1.0, 0.5, 1.0, -0.8, 0.6]  # push and spin the vehicle at t = 0
        z0 = float(sim.data.qpos[sim.world.ego_qpos_adr + 2])
        steps = _fly(sim, VelocityCommand(np.zeros(3)), 5.0)
    ego = steps[-1].ego
    roll, pitch, _ = ego.euler_rpy_rad()
    assert np.linalg.norm(ego.velocity_mps) < 0.05
    assert max(abs(roll), abs(pitch)) < math.radians(0.5)
    assert np.linalg.norm(ego.body_rates_radps) < 0.02
    assert abs(ego.position_m[2] - z0) < 1.0  # altitude held to within a metre through the disturbance
    disturbed = max(abs(s.ego.euler_rpy_rad()[0]) for s in steps[:10])
    assert disturbed > math.radians(2.0)  # the push really tilted it (else this test shows nothing)


@pytest.mark.slow
@pytest.mark.parametrize("mass_kg", [1.0, 2.0])
def test_forward_flight_at_10_mps_pitches_nose_down_and_tracks(mass_kg):
    with _hover_sim(mass_kg) as sim:
        _fly(sim, VelocityCommand(np.zeros(3)), 0.5)
        z0 = sim.step_frame(VelocityCommand(np.zeros(3))).ego.position_m[2]
        steps = _fly(sim, VelocityCommand(np.array([10.0, 0.0, 0.0])), 8.0)
    t = np.array([s.ego.t_s for s in steps]) - steps[0].ego.t_s
    speed = np.array([s.ego.velocity_mps[0] for s in steps])
    pitch = np.degrees([s.ego.euler_rpy_rad()[1] for s in steps])  # positive = nose down
    # accelerating: strongly nose down (towards the tilt limit), never beyond it
    assert pitch[t < 1.0].max() > 20.0
    assert pitch.max() < 35.0 + 2.0
    # settled: speed within 0.15 m/s, pitched forward by the drag-balancing angle
    settled = t > 5.0
    assert np.abs(speed[settled] - 10.0).max() < 0.15
    drag_n = -QUADROTOR.drag_force_n(np.array([10.0, 0.0, 0.0]))[0]
    trim_pitch_deg = math.degrees(math.atan2(drag_n, mass_kg * GRAVITY_MPS2))
    assert np.mean(pitch[settled]) == pytest.approx(trim_pitch_deg, abs=1.0)
    z = np.array([s.ego.position_m[2] for s in steps])
    assert np.abs(z - z0).max() < 1.0  # altitude held while pitching
    assert abs(steps[-1].ego.position_m[1]) < 0.2  # no sideways drift
    assert speed[t < 2.0].max() < 10.0 * 1.1  # overshoot under 10 %


def test_yaw_rate_command_is_tracked():
    with _hover_sim() as sim:
        steps = _fly(sim, VelocityCommand(np.zeros(3), math.radians(60.0)), 3.5)
    yaw = np.unwrap([s.ego.euler_rpy_rad()[2] for s in steps])
    t = np.array([s.ego.t_s for s in steps])
    late = t > 1.0
    rate = np.polyfit(t[late], yaw[late], 1)[0]
    assert math.degrees(rate) == pytest.approx(60.0, rel=0.01)
    assert np.linalg.norm(steps[-1].ego.velocity_mps) < 0.05  # turning on the spot, not drifting
