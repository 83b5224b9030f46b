"""What the simulator offers a closed loop: reset, physics-only frames, camera mounting and lines of sight, the
command envelope and the rejoin of the mission path, crashes, intruder facts and the --seed wording."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from detector.types import IntruderKind
from scenarios.schema import (
    BirdSpecies,
    CameraConfig,
    EgoConfig,
    EncounterKind,
    EncounterSpec,
    IntruderSpec,
    Scenario,
    StructuresConfig,
    TrajectorySpec,
    TrajectoryType,
    VelocitySetpoint,
    WanderSpec,
    WorldConfig,
)
from sim.models import BIRDS
from sim.simulation import REJOIN_TIME_10M_S, Simulation
from sim.trajectories import NominalPath
from sim.types import VelocityCommand

ROOT = Path(__file__).resolve().parents[1]
SMALL = CameraConfig(width_px=96, height_px=72, hfov_deg=70.0)
TURNING = (VelocitySetpoint(0.0, (6.0, 0.0, 0.0), 8.0),)


def _scenario(*, intruders=(), path=TURNING, duration_s=2.0, seed=3,
              camera=SMALL, start=(0.0, 0.0, 30.0), world=None) -> Scenario:
    return Scenario(name="loop_sim_test", duration_s=duration_s, seed=seed,
                    world=world or WorldConfig(texture_px=128),
                    ego=EgoConfig(start_position_m=start, path=tuple(path), camera=camera), intruders=intruders)


def _flock_and_uav():
    flock = IntruderSpec(kind="bird", name="crows", species=BirdSpecies.CROW, count=3, trajectory=TrajectorySpec(
        TrajectoryType.WANDER, wander=WanderSpec((30.0, 2.0, 31.0), radius_m=6.0)))
    uav = IntruderSpec(kind="uav", size_m=0.8, trajectory=TrajectorySpec(TrajectoryType.ENCOUNTER,
                       encounter=EncounterSpec(EncounterKind.HEAD_ON, 8.0, 3.0, miss_distance_m=4.0)))
    return (flock, uav)


def _record(sim: Simulation, n: int, command=None) -> list:
    return [sim.step_frame(command) for _ in range(n)]


def _assert_same_steps(a, b, *, images: bool) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.frame.index == y.frame.index and x.frame.t_s == y.frame.t_s
        for f in ("position_m", "velocity_mps", "quat_wxyz", "body_rates_radps"):
            np.testing.assert_array_equal(getattr(x.ego, f), getattr(y.ego, f))
        assert [s.t_s for s in x.imu] == [s.t_s for s in y.imu]
        np.testing.assert_array_equal([s.gyro_radps for s in x.imu], [s.gyro_radps for s in y.imu])
        np.testing.assert_array_equal([s.accel_mps2 for s in x.imu], [s.accel_mps2 for s in y.imu])
        np.testing.assert_array_equal([i.position_m for i in x.intruders], [i.position_m for i in y.intruders])
        assert x.frame.objects == y.frame.objects
        assert x.frame.true_motion == y.frame.true_motion
        assert x.crash == y.crash
        if images:
            assert x.frame.gray.tobytes() == y.frame.gray.tobytes()
            np.testing.assert_array_equal(x.frame.instance_ids, y.frame.instance_ids)


# ------------------------------------------------------------------------------------------------ reset
def test_reset_to_a_seed_equals_a_fresh_simulation_physics_only():
    sc = _scenario(intruders=_flock_and_uav())
    n = 12
    with Simulation(sc, seed=5, render=False) as fresh:
        want = _record(fresh, n)
    with Simulation(sc, seed=8, render=False) as sim:
        other = _record(sim, n + 5, VelocityCommand([3.0, 2.0, 1.0], 0.3))  # another seed, commanded
        model = sim.model
        sim.reset(seed=5)
        assert sim.model is model and sim.seed == 5 and sim.frame_index == -1
        got = _record(sim, n)
        assert got[0].frame.index == 0 and got[0].frame.t_s == 0.0 and got[0].imu[0].t_s < 0.0  # pre-flight
        _assert_same_steps(want, got, images=False)
        assert not np.array_equal([i.position_m for i in other[5].intruders], [i.position_m for i in got[5].intruders])
        sim.reset()  # None: the same run seed again
        _assert_same_steps(want, _record(sim, n), images=False)


def test_no_imu_flies_the_same_states_bit_for_bit():
    # imu=False makes no IMU readings (and lets MuJoCo skip its sensors): everything else is the same run,
    # commanded and on the mission path, intruders, ground truth and set-points included
    sc = _scenario(intruders=_flock_and_uav())
    with Simulation(sc, seed=5, render=False) as with_imu, Simulation(sc, seed=5, render=False, imu=False) as no_imu:
        for k in range(40):
            command = VelocityCommand([3.0, 2.0, 1.0], 0.3) if 10 <= k < 25 else None
            a, b = with_imu.step_frame(command), no_imu.step_frame(command)
            assert a.imu and not b.imu
            _assert_same_steps([dataclasses.replace(a, imu=())], [b], images=False)
            np.testing.assert_array_equal(with_imu.frame_setpoints_mps, no_imu.frame_setpoints_mps)


@pytest.mark.render
def test_reset_to_a_seed_equals_a_fresh_simulation_rendered():
    sc = _scenario(intruders=_flock_and_uav())
    n = 6
    with Simulation(sc, seed=5) as fresh:
        want = _record(fresh, n)
    assert any(s.frame.objects for s in want)  # the comparison covers rendered intruders
    with Simulation(sc, seed=8) as sim:
        renderer = sim._camera._renderer
        _record(sim, 4)
        sim.reset(seed=5)
        assert sim._camera._renderer is renderer and not renderer.closed  # the same GL context
        _assert_same_steps(want, _record(sim, n), images=True)


def test_reset_rejects_a_bad_seed_and_a_closed_simulation():
    sim = Simulation(_scenario(), render=False)
    with pytest.raises(ValueError, match="seed"):
        sim.reset(seed=-1)
    sim.close()
    with pytest.raises(RuntimeError, match="closed"):
        sim.reset()


def test_run_seed_changes_noise_and_wandering_never_the_world():
    world = WorldConfig(texture_px=128, structures=StructuresConfig(trees=3, buildings=2, area_m=200.0))
    sc = _scenario(intruders=_flock_and_uav(), world=world)
    a, b = Simulation(sc, seed=1, render=False), Simulation(sc, seed=2, render=False)
    try:
        assert a.world_seed == b.world_seed == sc.seed and (a.seed, b.seed) == (1, 2)
        np.testing.assert_array_equal(a.model.tex_data, b.model.tex_data)  # ground texture and sky
        np.testing.assert_array_equal(a.model.geom_pos, b.model.geom_pos)  # structures
        sa, sb = a.step_frame(), b.step_frame()
        assert not np.array_equal(sa.imu[-1].gyro_radps, sb.imu[-1].gyro_radps)
        assert not np.array_equal(sa.intruders[0].position_m, sb.intruders[0].position_m)
    finally:
        a.close()
        b.close()
    c = Simulation(dataclasses.replace(sc, world=dataclasses.replace(world, seed=99)), seed=1, render=False)
    try:
        assert c.world_seed == 99
        assert not np.array_equal(c.model.geom_pos, a.model.geom_pos)
    finally:
        c.close()


# ------------------------------------------------------------------------------------------------ physics-only
def test_physics_only_asks_for_no_gl_context(monkeypatch):
    import sim.camera
    import sim.gl

    def refuse(*args, **kwargs):
        raise AssertionError("render=False created a renderer")

    monkeypatch.setattr(sim.gl.OffscreenRenderer, "__init__", refuse)
    monkeypatch.setattr(sim.gl, "create_context", refuse)
    with Simulation(_scenario(intruders=_flock_and_uav()), render=False) as s:
        assert s._camera._renderer is None
        steps = _record(s, 10)
    frame = steps[-1].frame
    assert frame.gray.shape == (0, 0) and frame.rgb is None and frame.instance_ids is None
    assert frame.objects and {o.kind for o in frame.objects} == {IntruderKind.BIRD, IntruderKind.UAV}
    for o in frame.objects:
        assert o.visible_px > 0 and o.box.area_px == o.visible_px
        assert o.visible_px <= o.box.width_px * o.box.height_px
        assert o.box.x0 - 1 <= o.center_px[0] <= o.box.x1 + 1 and o.box.y0 - 1 <= o.center_px[1] <= o.box.y1 + 1


@pytest.mark.render
def test_physics_only_world_has_flat_textures_and_flies_the_rendered_states():
    """``render=False`` compiles the world with flat 8 x 8 px textures (generating the ground and sky costs about
    0.8 s per world); the physics is the same: ego, IMU, intruders and crash state equal the rendered run's bit
    for bit (the boxes differ by construction: geometry against the rendered mask)."""
    sc = _scenario(intruders=_flock_and_uav())
    with Simulation(sc, seed=5) as rendered, Simulation(sc, seed=5, render=False) as physics:
        assert list(physics.model.tex_width) == [8, 8]
        assert min(rendered.model.tex_width) >= 64
        for k in range(8):
            command = VelocityCommand([3.0, 2.0, 1.0], 0.3) if k >= 3 else None
            a, b = rendered.step_frame(command), physics.step_frame(command)
            _assert_same_steps([dataclasses.replace(a, frame=dataclasses.replace(a.frame, objects=b.frame.objects))],
                               [b], images=False)


@pytest.mark.render
def test_physics_only_boxes_bound_the_rendered_ones_tightly():
    """Geometric boxes (bounding spheres, no margin) contain the rendered mask's box and are not much larger."""
    sc = _scenario(intruders=_flock_and_uav(), camera=CameraConfig(width_px=320, height_px=240, hfov_deg=70.0))
    with Simulation(sc, seed=4) as rendered, Simulation(sc, seed=4, render=False) as geometric:
        pairs = 0
        for _ in range(72):  # the UAV closes from 40 m to 6 m
            r, g = rendered.step_frame(), geometric.step_frame()
            by_id = {o.object_id: o for o in g.frame.objects}
            for o in r.frame.objects:
                assert o.object_id in by_id, "every rendered intruder is in the physics-only frame"
                gb, rb = by_id[o.object_id].box, o.box
                assert gb.x0 <= rb.x0 and gb.y0 <= rb.y0 and gb.x1 >= rb.x1 and gb.y1 >= rb.y1, (gb, rb)
                if rb.width_px * rb.height_px >= 16:
                    # spheres inflate flat parts most: a level UAV seen edge-on is ~3x too tall
                    assert gb.iou(rb) > 0.1, (gb, rb)
                    assert by_id[o.object_id].visible_px >= o.visible_px
                    pairs += 1
        assert pairs >= 10


def test_geometric_truth_matches_a_straight_projection():
    """A head-on UAV at known range: its box is centred on the projected centre with the angular size of its
    bounding spheres."""
    sc = _scenario(intruders=(_flock_and_uav()[1],), path=(VelocitySetpoint(0.0, (6.0, 0.0, 0.0)),))
    with Simulation(sc, render=False) as s:
        st = s.step_frame()
        (obj,) = st.frame.objects
        u, v, depth = st.frame.pose.project(s.intrinsics, st.intruders[0].position_m)
        assert obj.center_px == pytest.approx((u, v))
        assert obj.range_m == pytest.approx(np.linalg.norm(st.intruders[0].position_m - st.frame.pose.position_m))
        width = obj.box.width_px
        # the spheres of the 0.8 m UAV reach out to the rotor tips and a bit beyond: 0.8 .. 1.6 m across
        f = s.intrinsics.fx_px
        assert 0.8 * f / depth - 2 <= width <= 1.6 * f / depth + 2


# ------------------------------------------------------------------------------------------------ camera mount
def test_line_of_sight_through_an_intruders_pixel_points_at_it():
    sc = _scenario(intruders=_flock_and_uav(), camera=CameraConfig(width_px=320, height_px=240, tilt_deg=15.0))
    with Simulation(sc, render=False) as s:
        r = s.rotation_cam_from_body
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(r[2], [math.cos(math.radians(15)), 0.0, math.sin(math.radians(15))], atol=1e-9)
        np.testing.assert_allclose(r[0], [0.0, -1.0, 0.0], atol=1e-9)  # image right = body right (-y)
        checked = 0
        for _ in range(15):
            st = s.step_frame()
            for o in st.frame.objects:
                truth = next(i for i in st.intruders if i.object_id == o.object_id).position_m
                want = truth - st.frame.pose.position_m
                los = s.line_of_sight_world(*o.center_px, st.ego.quat_wxyz)
                assert np.linalg.norm(los) == pytest.approx(1.0)
                angle = math.atan2(np.linalg.norm(np.cross(los, want)), los @ want)
                assert angle < 1e-9  # rad
                checked += 1
        assert checked >= 15


def test_pixel_to_ray_cam_inverts_the_projection():
    from detector.types import CameraIntrinsics

    k = CameraIntrinsics(640, 480, 500.0, 520.0, 319.5, 239.5)
    np.testing.assert_allclose(k.pixel_to_ray_cam(319.5, 239.5), [0.0, 0.0, 1.0])
    rays = k.pixel_to_ray_cam(np.array([0.0, 100.0, 639.0]), np.array([0.0, 400.0, 479.0]))
    assert rays.shape == (3, 3)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=1), 1.0)
    uv = (k.matrix() @ rays.T).T
    np.testing.assert_allclose(uv[:, :2] / uv[:, 2:], [[0.0, 0.0], [100.0, 400.0], [639.0, 479.0]], atol=1e-9)


# ------------------------------------------------------------------------------------------------ commands
def _spy_setpoints(sim: Simulation) -> list[np.ndarray]:
    """Record the velocity set-point of every control tick (``Simulation.frame_setpoints_mps`` after each frame)."""
    seen: list[np.ndarray] = []
    step_frame = sim.step_frame

    def recording(*args, **kw):
        out = step_frame(*args, **kw)
        seen.extend(np.array(sim.frame_setpoints_mps))
        return out

    sim.step_frame = recording
    return seen


def test_commands_are_clipped_to_the_envelope_and_slewed():
    sc = _scenario(path=(VelocitySetpoint(0.0, (6.0, 0.0, 0.0)),), duration_s=6.0)
    with Simulation(sc, render=False) as s:
        env = s.envelope
        dt = 1.0 / sc.timing.control_hz
        seen = _spy_setpoints(s)
        s.step_frame()
        wild = VelocityCommand([0.0, 40.0, -20.0], 9.0)
        steps = _record(s, 120, wild)  # 4 s: 13.7 m/s of set-point change at 4 m/s²
        sps = np.array(seen)
        jumps = np.linalg.norm(np.diff(sps, axis=0), axis=1)
        assert jumps.max() <= env.max_accel_mps2 * dt * (1 + 1e-9)
        np.testing.assert_allclose(sps[-1], [0.0, env.max_horizontal_speed_mps, -env.max_descent_rate_mps],
                                   atol=1e-9)  # the clipped command, reached
        v = steps[-1].ego.velocity_mps
        assert math.hypot(v[0], v[1]) < env.max_horizontal_speed_mps + 0.5 and v[2] > -env.max_descent_rate_mps - 0.3
        assert abs(steps[-1].ego.body_rates_radps[2]) < env.max_yaw_rate_radps * 1.2
        assert steps[-1].crash is None


def test_handing_back_rejoins_the_path_smoothly():
    """10 m sideways off the path, then None: the set-point never jumps by more than max_accel·dt and the ego is
    back within 0.5 m of its mission path within REJOIN_TIME_10M_S (the old hand-back snapped by 5 m/s)."""
    sc = _scenario(path=(VelocitySetpoint(0.0, (8.0, 0.0, 0.0)),), duration_s=20.0)
    with Simulation(sc, render=False) as s:
        env = s.envelope
        dt = 1.0 / sc.timing.control_hz
        s.step_frame()
        seen = _spy_setpoints(s)
        st = None
        for _ in range(300):
            st = s.step_frame(VelocityCommand([8.0, 4.0, 0.0]))
            if st.ego.position_m[1] >= 10.0:
                break
        assert st is not None and st.ego.position_m[1] >= 10.0
        t_back = st.frame.t_s
        n_before = len(seen)
        back_at = None
        for _ in range(int(10.0 / s.camera_period_s)):
            st = s.step_frame()
            ref = s.mission(st.frame.t_s)
            if back_at is None and np.linalg.norm(st.ego.position_m - ref.position_m) < 0.5:
                back_at = st.frame.t_s - t_back
        sps = np.array(seen)
        jumps = np.linalg.norm(np.diff(sps, axis=0), axis=1)
        assert jumps[n_before - 1:].max() <= env.max_accel_mps2 * dt * (1 + 1e-9)
        assert back_at is not None and back_at <= REJOIN_TIME_10M_S, back_at
        assert np.linalg.norm(st.ego.position_m - s.mission(st.frame.t_s).position_m) < 0.3  # and stays there


def test_mission_is_the_nominal_path():
    path = (VelocitySetpoint(0.0, (4.0, 0.0, 0.0), 10.0), VelocitySetpoint(1.0, (0.0, 3.0, 1.0)))
    sc = _scenario(path=path)
    nominal = NominalPath(sc.ego)
    with Simulation(sc, render=False) as s:
        for t in (0.0, 0.5, 1.7):
            ref = s.mission(t)
            p, v = nominal.state(t)
            np.testing.assert_array_equal(ref.position_m, p)
            np.testing.assert_array_equal(ref.velocity_mps, v)
            assert ref.yaw_rad == nominal.yaw(t)[0] and ref.t_s == t


# ------------------------------------------------------------------------------------------------ crash
def test_flying_into_the_ground_is_a_crash_from_that_frame_on():
    sc = _scenario(path=(VelocitySetpoint(0.0, (0.0, 0.0, 0.0)),), start=(0.0, 0.0, 3.0), duration_s=4.0)
    with Simulation(sc, render=False) as s:
        steps = _record(s, 10)
        assert all(st.crash is None for st in steps)
        steps = _record(s, 90, VelocityCommand([0.0, 0.0, -3.0]))
    first = next(k for k, st in enumerate(steps) if st.crash is not None)
    crash = steps[first].crash
    assert crash.what == "ground" and all(st.crash == crash for st in steps[first:])
    assert steps[first - 1].frame.t_s < crash.t_s <= steps[first].frame.t_s
    assert steps[first].ego.position_m[2] < 0.2


def test_flying_into_a_building_is_a_crash():
    world = WorldConfig(texture_px=128, structures=StructuresConfig(buildings=1, area_m=70.0))
    sc = _scenario(path=(VelocitySetpoint(0.0, (0.0, 0.0, 0.0)),), start=(0.0, 0.0, 2.0), duration_s=20.0,
                   world=world)
    with Simulation(sc, render=False) as s:
        target = s.model.geom("building_0").pos
        s.step_frame()
        crash = None
        for _ in range(20 * 30):
            here = s.data.qpos[s.world.ego_qpos_adr:s.world.ego_qpos_adr + 3]
            d = target[:2] - here[:2]
            st = s.step_frame(VelocityCommand([*(4.0 * d / np.linalg.norm(d)), 0.0]))
            if st.crash is not None:
                crash = st.crash
                break
    assert crash is not None and crash.what == "building_0", crash


# ------------------------------------------------------------------------------------------------ facts
def test_intruder_info_names_kinds_and_radii():
    with Simulation(_scenario(intruders=_flock_and_uav()), render=False) as s:
        info = s.intruder_info()
        assert [i.object_id for i in info] == [1, 2, 3, 4]
        assert [i.name for i in info] == ["crows#0", "crows#1", "crows#2", "intruders[1]"]
        assert [i.kind for i in info] == [IntruderKind.BIRD] * 3 + [IntruderKind.UAV]
        assert info[0].radius_m == pytest.approx(BIRDS[BirdSpecies.CROW].wingspan_m / 2)
        assert info[3].radius_m == pytest.approx(0.4)
        assert s.ego_radius_m == pytest.approx(0.225 + 0.127)


def test_seed_help_says_the_same_sentence_in_the_cli_and_twice_in_the_readme():
    from sim.cli import SEED_HELP, build_parser

    def flat(text: str) -> str:
        return re.sub(r"\s+", " ", text)

    readme = flat((ROOT / "README.md").read_text(encoding="utf-8"))
    assert readme.count(SEED_HELP) >= 2  # the --seed paragraph and the schema table's `seed` row
    sub = build_parser()._subparsers._group_actions[0].choices["export"]
    seed_action = next(a for a in sub._actions if "--seed" in a.option_strings)
    assert SEED_HELP in seed_action.help
