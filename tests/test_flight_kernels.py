"""The compiled tick chain (sim/_flight_kernels.py): what it replaced must still hold — the per-frame batched
noise draws give the per-step models' streams, the scalar geometry agrees with detector.geometry, and the broad
phase never misses a contact MuJoCo reports (so crashes are found as before)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from detector.geometry import quat_wxyz_from_matrix
from scenarios.schema import EgoConfig, Scenario, StructuresConfig, VelocitySetpoint, WindConfig, WorldConfig
from sim import _flight_kernels as K
from sim.simulation import Simulation, _generator
from sim.wind import Wind


def _scenario(world: WorldConfig, duration_s: float = 2.0) -> Scenario:
    return Scenario(name="kernel_test", duration_s=duration_s, seed=5, world=world,
                    ego=EgoConfig(start_position_m=(0.0, 0.0, 30.0), path=(VelocitySetpoint(0.0, (6.0, 0.0, 0.0)),)))


def test_scalar_matrix_to_quaternion_agrees_with_detector_geometry():
    rng = np.random.default_rng(1)
    for _ in range(500):
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        w, x, y, z = q
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(K.quat_from_matrix(r), quat_wxyz_from_matrix(r), rtol=0, atol=4e-16)


@pytest.mark.parametrize("gust_std, torque_std", [(1.0, 0.02), (0.0, 0.02), (1.5, 0.0)])
def test_wind_inside_the_loop_follows_the_per_step_model_and_its_stream(gust_std, torque_std):
    """Each frame's wind deviates are drawn in one call; the processes must end where Wind.step, drawing step by
    step from the same seeded stream, takes them (to rounding: the loop's arithmetic is the same)."""
    wind = WindConfig(gust_std_mps=gust_std, torque_std_nm=torque_std)
    sc = _scenario(WorldConfig(texture_px=128, wind=wind))
    with Simulation(sc, render=False) as sim:
        for _ in range(20):
            sim.step_frame()
        reference = Wind(wind, 1.0 / sc.timing.control_hz, _generator(sim.world.streams.wind))
        last_tick = sim.frame_index * round(sc.timing.physics_hz / sc.ego.camera.rate_hz)
        for _ in range(last_tick // round(sc.timing.physics_hz / sc.timing.control_hz)):  # control ticks i > 0
            reference.step()
        np.testing.assert_allclose(sim._wind.gust.value, reference.gust.value, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sim._wind.torque.value, reference.torque.value, rtol=0, atol=1e-12)
        assert np.any(sim._wind.gust.value != 0) == (gust_std > 0)


def test_broad_phase_never_misses_a_contact_mujoco_reports():
    """Teleport the ego's body next to the ground and every structure, at random offsets: wherever mj_forward
    finds a contact of the ego's box, the kernel's broad phase must say it may touch (it may say so more often)."""
    sc = _scenario(WorldConfig(texture_px=128, structures=StructuresConfig(trees=3, buildings=3, poles=3,
                                                                            area_m=120.0)))
    with Simulation(sc, render=False) as sim:
        m, d = sim.model, sim.data
        rng = np.random.default_rng(2)
        targets = [np.zeros(3)] + [m.geom_pos[g].copy() for g in sim._cand if not sim._cand_plane[sim._cand == g][0]]
        assert len(targets) > 3  # structures were placed
        touching = 0
        for _ in range(600):
            base = targets[rng.integers(len(targets))]
            d.qpos[sim._qadr:sim._qadr + 3] = base + rng.uniform(-3.0, 3.0, 3) * [1, 1, 0.5] + [0, 0, 0.3]
            d.qpos[sim._qadr + 3:sim._qadr + 7] = rng.standard_normal(4)
            d.qpos[sim._qadr + 3:sim._qadr + 7] /= np.linalg.norm(d.qpos[sim._qadr + 3:sim._qadr + 7])
            mujoco.mj_forward(m, d)
            ego_contact = any(sim._ego_geom in (c.geom1, c.geom2) for c in d.contact[: d.ncon])
            may = K._may_touch(d.qpos, sim._qadr, d.geom_xpos, d.geom_xmat, sim._ego_geom, sim._cand,
                               sim._cand_plane, sim._cand_reach, 0.0)
            touching += ego_contact
            assert may or not ego_contact
        assert touching > 20  # the sample did hit things


def test_imu_block_gives_the_samples_of_row_by_row_sampling():
    from scenarios.schema import ImuConfig
    from sim.imu import ImuModel

    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.001, 0.003, 40))
    gyro, accel = rng.standard_normal((40, 3)), rng.standard_normal((40, 3)) + [0, 0, 9.81]
    a = ImuModel(ImuConfig(), np.random.default_rng(9))
    b = ImuModel(ImuConfig(), np.random.default_rng(9))
    rows = [a.sample(t[i], gyro[i], accel[i]) for i in range(20)] + list(a.sample_block(t[20:], gyro[20:], accel[20:]))
    ref = [b.sample(t[i], gyro[i], accel[i]) for i in range(40)]
    for x, y in zip(rows, ref, strict=True):
        assert x.t_s == y.t_s
        np.testing.assert_array_equal(x.gyro_radps, y.gyro_radps)
        np.testing.assert_array_equal(x.accel_mps2, y.accel_mps2)
    with pytest.raises(ValueError, match="non-decreasing"):
        a.sample_block(t[:3], gyro[:3], accel[:3])  # before the last reading
