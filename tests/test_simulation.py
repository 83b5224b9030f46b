"""The Simulation facade: IMU truth and noise at hover, gyro vs true yaw, encounter CPA, determinism, timing."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from detector.types import IntruderKind
from scenarios.schema import (
    BirdSpecies,
    CameraConfig,
    EgoConfig,
    EncounterKind,
    EncounterSpec,
    ImuConfig,
    IntruderSpec,
    Scenario,
    Timing,
    TrajectorySpec,
    TrajectoryType,
    VelocitySetpoint,
    WanderSpec,
    WorldConfig,
)
from sim.controller import quat_mul, quat_to_matrix
from sim.models import GRAVITY_MPS2
from sim.simulation import Simulation
from sim.trajectories import NominalPath

NO_NOISE = ImuConfig(gyro_noise_density_radps_rthz=0.0, gyro_bias_rw_radps2_rthz=0.0, gyro_turn_on_bias_radps=0.0,
                     accel_noise_density_mps2_rthz=0.0, accel_bias_rw_mps3_rthz=0.0, accel_turn_on_bias_mps2=0.0)
WORLD = WorldConfig(texture_px=128)


def _scenario(path, duration_s, *, imu=None, intruders=(), seed=3, camera=None) -> Scenario:
    return Scenario(name="sim_test", duration_s=duration_s, seed=seed, world=WORLD, intruders=intruders,
                    ego=EgoConfig(path=tuple(path), imu=imu or ImuConfig(), camera=camera or CameraConfig()))


def _run(sc: Scenario, *, render=False, seed=None):
    with Simulation(sc, render=render, seed=seed) as sim:
        return [sim.step_frame() for _ in range(sim.n_frames)], sim


HOVER = (VelocitySetpoint(0.0, (0.0, 0.0, 0.0)),)


@pytest.mark.parametrize("noisy", [False, True])
def test_hover_accelerometer_reads_plus_g_along_body_z(noisy):
    imu_cfg = ImuConfig() if noisy else NO_NOISE
    steps, _ = _run(_scenario(HOVER, 2.0, imu=imu_cfg))
    accel = np.array([s.accel_mps2 for st in steps for s in st.imu])
    mean = accel.mean(axis=0)
    if not noisy:
        np.testing.assert_allclose(accel, np.tile([0.0, 0.0, GRAVITY_MPS2], (len(accel), 1)), atol=1e-6)
        return
    # within the noise model: turn-on bias (σ_on), white noise averaged over n samples, bias walk over 2 s
    n = len(accel)
    sigma_white = imu_cfg.accel_noise_density_mps2_rthz * math.sqrt(imu_cfg.rate_hz)
    tol = 4 * (imu_cfg.accel_turn_on_bias_mps2 + sigma_white / math.sqrt(n) + imu_cfg.accel_bias_rw_mps3_rthz * 2)
    np.testing.assert_allclose(mean, [0.0, 0.0, GRAVITY_MPS2], atol=tol)
    assert accel.std(axis=0).min() == pytest.approx(sigma_white, rel=0.2)  # and it really is noisy


def _yaw_of(q: np.ndarray) -> float:
    r = quat_to_matrix(q)
    return math.atan2(r[1, 0], r[0, 0])


@pytest.mark.parametrize("imu_cfg, rel_tol", [(NO_NOISE, 1e-3), (ImuConfig(), 1e-2)])
def test_gyro_integrated_over_a_yaw_turn_matches_true_yaw_change(imu_cfg, rel_tol):
    # hover, then a 90 deg/s turn for 4 s (one full turn), then hover
    path = (VelocitySetpoint(0.0, (0.0, 0.0, 0.0)), VelocitySetpoint(0.5, (0.0, 0.0, 0.0), 90.0),
            VelocitySetpoint(4.5, (0.0, 0.0, 0.0)))
    steps, sim = _run(_scenario(path, 5.5, imu=imu_cfg))
    dt = 1.0 / imu_cfg.rate_hz
    q = steps[0].ego.quat_wxyz.copy()
    yaw_imu, yaw_true = [_yaw_of(q)], [_yaw_of(steps[0].ego.quat_wxyz)]
    for st in steps[1:]:
        for s in st.imu:  # each sample's rate held over the interval that ends at it (rectangle rule)
            w = s.gyro_radps
            angle = np.linalg.norm(w) * dt
            axis = w / max(np.linalg.norm(w), 1e-15)
            q = quat_mul(q, np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis]))
        yaw_imu.append(_yaw_of(q))
        yaw_true.append(_yaw_of(st.ego.quat_wxyz))
    true_change = np.unwrap(yaw_true)[-1] - yaw_true[0]
    imu_change = np.unwrap(yaw_imu)[-1] - yaw_imu[0]
    assert math.degrees(true_change) == pytest.approx(360.0, abs=3.0)  # the scripted turn happened
    assert imu_change == pytest.approx(true_change, rel=rel_tol)


def _closest_approach(times: np.ndarray, dist: np.ndarray) -> tuple[float, float]:
    """Time and distance of the minimum of d(t), refined by a parabola through d² at the three nearest frames."""
    k = int(np.clip(np.argmin(dist), 1, len(dist) - 2))
    a, b, c = np.polyfit(times[k - 1:k + 2], dist[k - 1:k + 2] ** 2, 2)
    t_min = -b / (2 * a)
    return float(t_min), float(math.sqrt(max(c - b * b / (4 * a), 0.0)))


ACCELERATING = (VelocitySetpoint(0.0, (0.0, 0.0, 0.0)), VelocitySetpoint(0.5, (8.0, 0.0, 0.0)))  # starts hovering


@pytest.mark.parametrize("kind, speed, miss, vert, path", [
    (EncounterKind.HEAD_ON, 10.0, 5.0, 0.0, None),
    (EncounterKind.CROSSING, 6.0, -8.0, -2.0, None),
    (EncounterKind.CONVERGING, 9.0, 3.0, 1.5, None),
    (EncounterKind.OVERTAKING, 14.0, 4.0, 0.0, None),
    (EncounterKind.HEAD_ON, 8.0, 4.0, 1.0, ACCELERATING),  # the ego must first catch up with its nominal path
])
def test_straight_encounter_reaches_prescribed_cpa_in_the_sim(kind, speed, miss, vert, path):
    t_cpa = 5.0
    intruder = IntruderSpec(kind="uav", trajectory=TrajectorySpec(TrajectoryType.ENCOUNTER, encounter=EncounterSpec(
        kind, speed, t_cpa, miss_distance_m=miss, vertical_offset_m=vert)))
    sc = _scenario(path or (VelocitySetpoint(0.0, (8.0, 0.0, 0.0)),), 7.0, intruders=(intruder,))
    times, dist = [], []
    with Simulation(sc, render=False) as sim:
        body = sim.world.intruders[0].body_id
        ego = sim.world.ego_body_id
        for _ in range(sim.n_frames):
            st = sim.step_frame()
            # the bodies' actual positions in the MuJoCo data at the frame time
            times.append(st.frame.t_s)
            dist.append(np.linalg.norm(sim.data.xpos[body] - sim.data.xpos[ego]))
    t_min, d_min = _closest_approach(np.array(times), np.array(dist))
    assert t_min == pytest.approx(t_cpa, abs=0.1)
    assert d_min == pytest.approx(math.hypot(miss, vert), abs=0.2)


@pytest.mark.render
def test_same_seed_same_states_and_images_other_seed_other_noise():
    flock = IntruderSpec(kind="bird", species=BirdSpecies.CROW, count=3, trajectory=TrajectorySpec(
        TrajectoryType.WANDER, wander=WanderSpec((40.0, 0.0, 31.0), radius_m=8.0)))
    sc = _scenario((VelocitySetpoint(0.0, (5.0, 0.0, 0.0), 10.0),), 0.5, intruders=(flock,),
                   camera=CameraConfig(width_px=96, height_px=72))
    a, _ = _run(sc, render=True)
    b, _ = _run(sc, render=True)
    c, _ = _run(sc, render=True, seed=4)
    for x, y in zip(a, b, strict=True):
        for f in ("position_m", "velocity_mps", "quat_wxyz", "body_rates_radps"):
            np.testing.assert_array_equal(getattr(x.ego, f), getattr(y.ego, f))
        np.testing.assert_array_equal([s.gyro_radps for s in x.imu], [s.gyro_radps for s in y.imu])
        np.testing.assert_array_equal([s.accel_mps2 for s in x.imu], [s.accel_mps2 for s in y.imu])
        np.testing.assert_array_equal([i.position_m for i in x.intruders], [i.position_m for i in y.intruders])
        np.testing.assert_array_equal(x.frame.gray, y.frame.gray)
    assert a[-1].frame.gray.shape == (72, 96)
    assert not np.array_equal([s.gyro_radps for s in a[-1].imu], [s.gyro_radps for s in c[-1].imu])
    assert not np.array_equal([i.position_m for i in a[-1].intruders], [i.position_m for i in c[-1].intruders])


def test_frames_carry_the_imu_samples_since_the_previous_frame():
    sc = _scenario(HOVER, 1.0)
    steps, sim = _run(sc)
    assert sim.n_frames == 31 and len(steps) == 31
    # frame 0 brings the pre-flight readings (the vehicle at rest before t = 0, ego.imu.preflight_s) and t = 0
    rate = sc.ego.imu.rate_hz
    n_pre = int(round(sc.ego.imu.preflight_s * rate))
    assert n_pre == 1000 and steps[0].frame.t_s == 0.0
    np.testing.assert_allclose([s.t_s for s in steps[0].imu], np.arange(-n_pre, 1) / rate, atol=1e-12)
    per_frame = sc.ego.imu.rate_hz / sc.ego.camera.rate_hz  # 16.67: frames alternate 16 and 17 samples
    for prev, st in zip(steps, steps[1:], strict=False):
        ts = [s.t_s for s in st.imu]
        assert math.floor(per_frame) <= len(ts) <= math.ceil(per_frame)
        assert all(prev.frame.t_s < t <= st.frame.t_s + 1e-12 for t in ts) and ts == sorted(ts)
        assert st.ego.t_s == st.frame.t_s
    # together: every IMU tick exactly once, on the physics clock
    all_t = np.array([s.t_s for st in steps for s in st.imu if s.t_s >= 0.0])
    np.testing.assert_allclose(all_t, np.arange(len(all_t)) / sc.ego.imu.rate_hz, atol=1e-12)
    assert len(all_t) == sc.ego.imu.rate_hz * sc.duration_s + 1
    assert steps[-1].frame.t_s == pytest.approx(1.0)


def test_intruders_are_where_their_state_says_at_the_frame_time():
    uav = IntruderSpec(kind="uav", trajectory=TrajectorySpec(TrajectoryType.ENCOUNTER, encounter=EncounterSpec(
        EncounterKind.CROSSING, 7.0, 2.0, 10.0)))
    birds = IntruderSpec(kind="bird", count=2, trajectory=TrajectorySpec(TrajectoryType.WANDER,
                                                                          wander=WanderSpec((30.0, 5.0, 30.0))))
    sc = _scenario((VelocitySetpoint(0.0, (6.0, 0.0, 0.0)),), 1.0, intruders=(uav, birds))
    with Simulation(sc, render=False) as sim:
        for _ in range(5):
            st = sim.step_frame()
        assert [i.object_id for i in st.intruders] == [1, 2, 3]
        assert [i.kind for i in st.intruders] == [IntruderKind.UAV, IntruderKind.BIRD, IntruderKind.BIRD]
        for body, state in zip(sim.world.intruders, st.intruders, strict=True):
            np.testing.assert_allclose(sim.data.xpos[body.body_id], state.position_m, atol=1e-9)
            heading = sim.data.xmat[body.body_id].reshape(3, 3)[:, 0]
            np.testing.assert_allclose(heading, state.velocity_mps / np.linalg.norm(state.velocity_mps), atol=1e-9)
        # the ego starts trimmed on its nominal path and stays on it
        nominal, _ = NominalPath(sc.ego).state(st.frame.t_s)
        assert np.linalg.norm(st.ego.position_m - nominal) < 0.05


def test_rates_that_do_not_divide_and_bad_commands_are_rejected():
    sc = _scenario(HOVER, 1.0)
    with pytest.raises(ValueError, match=r"ego\.imu\.rate_hz.*physics_hz = 1000"):
        Simulation(dataclasses.replace(sc, timing=Timing(physics_hz=1000.0, control_hz=250.0),
                                       ego=dataclasses.replace(sc.ego, imu=ImuConfig(rate_hz=300.0),
                                                               camera=CameraConfig(rate_hz=25.0))), render=False)
    sim = Simulation(sc, render=False)
    with pytest.raises(TypeError, match="VelocityCommand"):
        sim.step_frame((1.0, 0.0, 0.0))  # type: ignore[arg-type]
    sim.close()
    sim.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        sim.step_frame()


def test_preflight_readings_are_a_vehicle_at_rest_in_its_initial_attitude():
    """Before t = 0 the gyro reads only noise (biases off here) and the accelerometer gravity's reaction in the
    initial attitude; ego.imu.preflight_s = 0 leaves them out."""
    imu = ImuConfig(gyro_turn_on_bias_radps=0.0, gyro_bias_rw_radps2_rthz=0.0, accel_turn_on_bias_mps2=0.0,
                    accel_bias_rw_mps3_rthz=0.0)
    sc = _scenario((VelocitySetpoint(0.0, (6.0, 0.0, 0.0)),), 0.2, imu=imu)
    with Simulation(sc, render=False) as sim:
        first = sim.step_frame()
    pre = [s for s in first.imu if s.t_s < 0.0]
    assert len(pre) == 1000
    gyro = np.array([s.gyro_radps for s in pre])
    accel = np.array([s.accel_mps2 for s in pre])
    std = imu.gyro_noise_density_radps_rthz * math.sqrt(imu.rate_hz)
    assert np.all(np.abs(gyro.mean(axis=0)) < 5 * std / math.sqrt(len(pre)))
    assert np.all(np.abs(gyro.std(axis=0) / std - 1.0) < 0.15)
    gravity_body = first.ego.rotation_world_from_body().T @ np.array([0.0, 0.0, GRAVITY_MPS2])
    assert gravity_body[0] < -0.1  # trimmed for 6 m/s: pitched nose down, so gravity shows on body x
    accel_std = imu.accel_noise_density_mps2_rthz * math.sqrt(imu.rate_hz)
    np.testing.assert_allclose(accel.mean(axis=0), gravity_body, atol=5 * accel_std / math.sqrt(len(pre)))
    no_pre = dataclasses.replace(imu, preflight_s=0.0)
    with Simulation(_scenario((VelocitySetpoint(0.0, (6.0, 0.0, 0.0)),), 0.2, imu=no_pre), render=False) as sim:
        assert [s.t_s for s in sim.step_frame().imu] == [0.0]
