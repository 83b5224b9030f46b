"""World builder: names of the contract, physical parameters, textures, camera geometry, structures, rates."""

# ruff: noqa: I001  (sim.gl must pick the headless GL backend before mujoco is first imported)
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import sim.gl  # noqa: F401
import mujoco

from detector.types import CameraIntrinsics, IntruderKind
from scenarios.schema import (
    BirdSpecies,
    CameraConfig,
    CameraModelConfig,
    EgoConfig,
    EncounterKind,
    EncounterSpec,
    IntruderSpec,
    Scenario,
    StructuresConfig,
    Timing,
    TrajectorySpec,
    TrajectoryType,
    VelocitySetpoint,
    WanderSpec,
    WorldConfig,
)
from sim.models import BIRDS, QUADROTOR, UAV_INTRUDER
from sim.world import (
    STRUCTURE_CLEARANCE_M,
    SeedStreams,
    _cube_face_directions,
    build_world,
    check_rates,
    ground_texture,
    intruder_radius_m,
    sky_texture,
)

SMALL_WORLD = WorldConfig(texture_px=256)


def _encounter(kind=EncounterKind.HEAD_ON, t_cpa_s=4.0) -> TrajectorySpec:
    return TrajectorySpec(TrajectoryType.ENCOUNTER, encounter=EncounterSpec(kind, 10.0, t_cpa_s, 5.0))


def _scenario(**kw) -> Scenario:
    base = dict(name="world_test", duration_s=6.0, seed=11, world=SMALL_WORLD)
    base.update(kw)
    return Scenario(**base)


def test_contract_names_and_ego_physics():
    sc = _scenario(ego=EgoConfig(mass_kg=1.8))
    w = build_world(sc)
    m = w.model
    ego = m.body("ego")
    assert m.body_mass[ego.id] == pytest.approx(1.8)
    np.testing.assert_allclose(m.body_inertia[ego.id], QUADROTOR.inertia_kgm2(1.8))
    assert m.cam_bodyid[m.camera("ego_cam").id] == ego.id
    assert m.site_bodyid[m.site("imu").id] == ego.id
    assert m.sensor("imu_gyro").type[0] == mujoco.mjtSensor.mjSENS_GYRO
    assert m.sensor("imu_accel").type[0] == mujoco.mjtSensor.mjSENS_ACCELEROMETER
    assert m.sensor("imu_gyro").objid[0] == m.site("imu").id
    # four site thrusters with reaction torques that cancel pairwise, saturating at thrust_to_weight
    gears = np.array([m.actuator(f"motor_{i}").gear for i in range(4)])
    np.testing.assert_allclose(gears[:, 2], 1.0)
    assert np.sum(gears[:, 5]) == pytest.approx(0.0) and np.all(np.abs(gears[:, 5]) > 0)
    tmax = m.actuator_ctrlrange[[m.actuator(f"motor_{i}").id for i in range(4)], 1]
    np.testing.assert_allclose(tmax.sum(), QUADROTOR.thrust_to_weight * 1.8 * 9.81)
    assert m.opt.timestep == pytest.approx(1 / 1500.0)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER


def test_visual_settings_follow_the_camera_config():
    w = build_world(_scenario())
    assert w.model.vis.quality.shadowsize == 0 and w.model.vis.quality.offsamples == 0
    assert (w.model.vis.global_.offwidth, w.model.vis.global_.offheight) == (640, 480)
    cam = CameraConfig(width_px=320, height_px=240, shadows=True, multisample=True,
                       model=CameraModelConfig(supersample=3))
    w = build_world(_scenario(ego=EgoConfig(camera=cam)))
    assert w.model.vis.quality.shadowsize > 0 and w.model.vis.quality.offsamples > 0
    assert (w.model.vis.global_.offwidth, w.model.vis.global_.offheight) == (960, 720)


@pytest.mark.parametrize("tilt_deg", [0.0, -20.0, 15.0])
def test_camera_looks_forward_with_tilt_and_hfov(tilt_deg):
    cam = CameraConfig(width_px=640, height_px=480, hfov_deg=70.0, tilt_deg=tilt_deg)
    w = build_world(_scenario(ego=EgoConfig(start_yaw_deg=30.0, camera=cam)))
    d = mujoco.MjData(w.model)
    mujoco.mj_forward(w.model, d)
    cid = w.model.camera("ego_cam").id
    r = d.cam_xmat[cid].reshape(3, 3)
    look = -r[:, 2]  # MuJoCo cameras look along -z
    yaw, tilt = math.radians(30.0), math.radians(tilt_deg)
    np.testing.assert_allclose(look, [math.cos(tilt) * math.cos(yaw), math.cos(tilt) * math.sin(yaw),
                                      math.sin(tilt)], atol=1e-9)
    assert r[2, 1] > 0.5  # image up (+y) points up: the image is upright
    assert r[:, 0] @ np.array([-math.sin(yaw), math.cos(yaw), 0.0]) == pytest.approx(-1.0)  # image right = -y
    fy = CameraIntrinsics.from_hfov(640, 480, 70.0).fy_px
    assert w.model.cam_fovy[cid] == pytest.approx(math.degrees(2 * math.atan(240 / fy)))


def test_intruder_ids_bodies_and_no_collisions():
    flock = IntruderSpec(kind="bird", species=BirdSpecies.GULL, count=3, trajectory=TrajectorySpec(
        TrajectoryType.WANDER, wander=WanderSpec((80.0, 0.0, 32.0))))
    sc = _scenario(intruders=(IntruderSpec(kind="uav", trajectory=_encounter()), flock,
                              IntruderSpec(kind="uav", size_m=0.8, trajectory=_encounter(EncounterKind.CROSSING))))
    w = build_world(sc)
    m = w.model
    assert [b.member.object_id for b in w.intruders] == [1, 2, 3, 4, 5]
    assert [b.kind for b in w.intruders] == [IntruderKind.UAV] + [IntruderKind.BIRD] * 3 + [IntruderKind.UAV]
    for b in w.intruders:
        assert m.body(f"intruder_{b.member.object_id}").id == b.body_id and b.mocap_id >= 0
    # every part body maps to its intruder; the ego and world do not
    for bid in range(m.nbody):
        root = m.body_rootid[bid]
        name = m.body(int(root)).name
        if name.startswith("intruder_"):
            assert w.object_ids_by_body[bid][0] == int(name.split("_")[1])
        else:
            assert bid not in w.object_ids_by_body
    assert len({bid for bid, (oid, _) in w.object_ids_by_body.items() if oid == 1}) == 5  # frame + 4 rotors
    intruder_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in w.object_ids_by_body]
    assert intruder_geoms and all(m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0 for g in intruder_geoms)
    # the ego's geoms are hidden from the default visual groups (its camera must not see its own airframe)
    ego_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == w.ego_body_id]
    assert all(m.geom_group[g] >= 3 for g in ego_geoms)


def test_wings_and_rotors_move_at_their_physical_rates():
    birds = tuple(IntruderSpec(kind="bird", species=s, trajectory=TrajectorySpec(
        TrajectoryType.WANDER, wander=WanderSpec((60.0, 0.0, 30.0)))) for s in BirdSpecies)
    w = build_world(_scenario(intruders=birds + (IntruderSpec(kind="uav", trajectory=_encounter()),)))
    m, parts = w.model, w.parts
    for k, species in enumerate(BirdSpecies):
        oid = k + 1
        for side in ("left", "right"):
            j = m.joint(f"intruder_{oid}_wing_{side}_hinge").id
            i = int(np.nonzero(parts.qpos_adr == m.jnt_qposadr[j])[0][0])
            assert parts.omega_radps[i] / (2 * math.pi) == pytest.approx(BIRDS[species].flap_hz, rel=0.06)
            assert parts.amplitude_rad[i] == pytest.approx(math.radians(BIRDS[species].flap_amplitude_deg))
        span = 2 * (m.geom(f"intruder_{oid}_wing_left_geom").size[1] * 2) + 2 * 0.11 * BIRDS[species].body_length_m
        assert span == pytest.approx(BIRDS[species].wingspan_m, rel=1e-6)
    rotor_rates = [parts.rate_radps[int(np.nonzero(parts.qpos_adr == m.jnt_qposadr[m.joint(
        f"intruder_6_rotor_{k}_hinge").id])[0][0])] for k in range(4)]
    np.testing.assert_allclose(np.abs(rotor_rates) / (2 * math.pi), UAV_INTRUDER.rotor_speed_hz, rtol=0.06)
    assert sum(np.sign(rotor_rates)) == 0  # two spin each way
    # both wings of a bird are raised together (mirror-symmetric flapping)
    d = mujoco.MjData(m)
    parts.apply(d.qpos, d.qvel, 0.123)
    mujoco.mj_kinematics(m, d)
    zl = d.geom_xpos[m.geom("intruder_1_wing_left_geom").id][2]
    zr = d.geom_xpos[m.geom("intruder_1_wing_right_geom").id][2]
    assert zl == pytest.approx(zr, abs=1e-9)


def test_structures_are_seeded_and_keep_clear_of_the_path():
    sc = _scenario(world=dataclasses.replace(SMALL_WORLD, structures=StructuresConfig(trees=12, buildings=4,
                                                                                      poles=5, area_m=300.0)),
                   ego=EgoConfig(path=(VelocitySetpoint(0.0, (8.0, 0.0, 0.0)),)))

    def structure_xy(w):
        m = w.model
        names = [m.geom(g).name for g in range(m.ngeom)]
        keep = [g for g, n in enumerate(names) if n.startswith(("tree_", "building_", "pole_"))
                and n.endswith(("_trunk", "_bar")) or (n.startswith("building_") and not n.endswith("_roof"))]
        return np.array([m.geom_pos[g][:2] for g in keep])

    a, b = structure_xy(build_world(sc)), structure_xy(build_world(sc))
    c = structure_xy(build_world(sc, world_seed=12))
    run_seed_only = structure_xy(build_world(sc, seed=12))  # the run seed never moves a structure
    assert len(a) == 21
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, run_seed_only)
    assert not np.allclose(a, c)
    from_field = structure_xy(build_world(dataclasses.replace(sc, world=dataclasses.replace(sc.world, seed=12))))
    np.testing.assert_array_equal(c, from_field)
    path = np.array([[8.0 * t, 0.0] for t in np.linspace(0, sc.duration_s, 100)])
    dmin = np.min(np.linalg.norm(a[:, None, :] - path[None], axis=2), axis=1)
    assert dmin.min() >= STRUCTURE_CLEARANCE_M - 8.0 * sc.duration_s / 99


def test_ground_texture_is_seeded_periodic_and_multiscale():
    a = ground_texture(np.random.default_rng(5), 512)
    assert a.shape == (512, 512, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, ground_texture(np.random.default_rng(5), 512))
    assert np.mean(a != ground_texture(np.random.default_rng(6), 512)) > 0.5
    # periodic: averaged over seeds, the step across the tile seam is like any step between neighbouring
    # columns / rows. (Not equal: the inside of a road is perfectly smooth across it and no road lies on the seam,
    # so the inner steps come out ~1.3x smaller.) A crop, which is not periodic, has a seam ~7x the inner steps.
    def seam_ratio(g):
        seam = np.abs(g[:, 0] - g[:, -1]).mean() + np.abs(g[0] - g[-1]).mean()
        return seam / (np.abs(np.diff(g, axis=1)).mean() + np.abs(np.diff(g, axis=0)).mean())

    textures = [ground_texture(np.random.default_rng(seed), 256).astype(float).mean(axis=2) for seed in range(4)]
    assert np.mean([seam_ratio(g) for g in textures]) < 2.0
    assert np.mean([seam_ratio(g[:200, :200]) for g in textures]) > 3.0
    g = a.astype(float).mean(axis=2)
    # texture at several scales: contrast remains after removing the coarse structure, and there is coarse structure
    import cv2

    fine = g - cv2.GaussianBlur(g, (0, 0), 2.0)
    coarse = cv2.GaussianBlur(g, (0, 0), 20.0)
    assert fine.std() > 2.0 and coarse.std() > 5.0


@pytest.mark.render
def test_sky_faces_map_to_world_directions():
    """Render a sky whose colour encodes its direction and look at it in several directions."""
    face = 32
    d = _cube_face_directions(face)
    spec = mujoco.MjSpec()
    tex = spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, width=face, height=6 * face,
                           nchannel=3)
    tex.data = np.round((d + 1) / 2 * 255).astype(np.uint8).tobytes()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], pos=[0, 0, -50])
    spec.visual.headlight.ambient = [1, 1, 1]
    spec.visual.headlight.diffuse = [0, 0, 0]
    spec.visual.quality.offsamples = 0
    dirs = np.array([[1, 0, 0.2], [0, 1, -0.3], [-1, -0.5, 0.5], [0.3, -1, 0.1], [0.2, 0.1, 1.0]], float)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for i, v in enumerate(dirs):
        x = np.cross([0, 0, 1.0], -v)
        x /= np.linalg.norm(x)
        spec.worldbody.add_camera(name=f"c{i}", xyaxes=list(x) + list(np.cross(-v, x)), fovy=5.0)
    m = spec.compile()
    data = mujoco.MjData(m)
    mujoco.mj_forward(m, data)
    with mujoco.Renderer(m, 8, 8) as r:
        for i, v in enumerate(dirs):
            r.update_scene(data, f"c{i}")
            seen = r.render()[4, 4] / 255.0 * 2 - 1
            np.testing.assert_allclose(seen, v, atol=0.06)


def test_sky_has_gradient_and_clouds():
    clear = sky_texture(np.random.default_rng(0), 64, clouds=False).astype(float)
    cloudy = sky_texture(np.random.default_rng(0), 64, clouds=True).astype(float)
    d = _cube_face_directions(64)
    up, horizon = d[..., 2] > 0.9, np.abs(d[..., 2]) < 0.05
    assert clear[up][:, 2].mean() > clear[up][:, 0].mean() + 60  # deep blue zenith
    assert clear[horizon].mean() > clear[up].mean() + 40  # pale horizon
    upper = d[..., 2] > 0.3
    white = (cloudy[upper].min(axis=1) > 200)
    assert 0.03 < white.mean() < 0.7 and not (clear[upper].min(axis=1) > 200).any()


def test_rates_that_do_not_divide_physics_are_rejected():
    assert check_rates(_scenario()) == {"timing.control_hz": 6, "ego.imu.rate_hz": 3, "ego.camera.rate_hz": 50}
    with pytest.raises(ValueError, match=r"ego\.camera\.rate_hz.*1000"):
        build_world(_scenario(timing=Timing(physics_hz=1000.0, control_hz=250.0)))
    with pytest.raises(ValueError, match=r"timing\.control_hz.*found 400"):
        build_world(_scenario(timing=Timing(physics_hz=1500.0, control_hz=400.0)))


@pytest.mark.render
def test_forward_camera_sees_horizon_and_textured_ground():
    """From 30 m with the camera tilted down, the top of the image is sky, the bottom is ground with texture, and a
    1 m move of the camera visibly changes the image (ego-motion is observable)."""
    cam = CameraConfig(width_px=160, height_px=120, tilt_deg=-15.0)
    w = build_world(_scenario(ego=EgoConfig(camera=cam), world=WorldConfig(texture_px=1024)))
    m = w.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    with mujoco.Renderer(m, 120, 160) as r:
        r.update_scene(d, "ego_cam")
        a = r.render().astype(float)
        d.qpos[w.ego_qpos_adr] += 1.0
        mujoco.mj_forward(m, d)
        r.update_scene(d, "ego_cam")
        b = r.render().astype(float)
    top, bottom = a[:10].reshape(-1, 3), a[-40:].reshape(-1, 3)
    assert top[:, 2].mean() > top[:, 0].mean() + 20  # sky is blue
    assert bottom[:, 1].mean() > bottom[:, 2].mean()  # ground is green/brown, not blue
    assert bottom.mean(axis=1).std() > 8.0  # and textured
    assert np.abs(a[-60:] - b[-60:]).mean() > 3.0


def test_world_and_run_seeds_split_the_streams_at_the_same_spawn_positions():
    """World seed == run seed gives exactly today's single-seed streams; otherwise texture, sky and structures come
    from the world seed and intruders, IMU, camera and wind from the run seed."""
    def key(ss):
        return ss.entropy, tuple(ss.spawn_key)

    one, split = SeedStreams.from_seed(7, 2), SeedStreams.from_seeds(7, 7, 2)
    for f in ("texture", "sky", "structures", "imu", "camera", "wind"):
        assert key(getattr(one, f)) == key(getattr(split, f))
    assert [key(s) for s in one.intruders] == [key(s) for s in split.intruders]
    world, run, mixed = SeedStreams.from_seed(7, 1), SeedStreams.from_seed(9, 1), SeedStreams.from_seeds(7, 9, 1)
    for f in ("texture", "sky", "structures"):
        assert key(getattr(mixed, f)) == key(getattr(world, f))
    for f in ("imu", "camera", "wind"):
        assert key(getattr(mixed, f)) == key(getattr(run, f))
    assert key(mixed.intruders[0]) == key(run.intruders[0])


def test_only_the_ego_box_ground_and_structures_collide():
    sc = _scenario(world=dataclasses.replace(SMALL_WORLD, structures=StructuresConfig(trees=2, buildings=2, poles=2)),
                   intruders=(IntruderSpec(kind="uav", trajectory=_encounter()),
                              IntruderSpec(kind="bird", count=2, trajectory=TrajectorySpec(
                                  TrajectoryType.WANDER, wander=WanderSpec((30.0, 0.0, 30.0))))))
    w = build_world(sc)
    m = w.model
    colliding = {m.geom(g).name for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]}
    assert "ego_collision" in colliding and "ground" in colliding
    assert w.ego_collision_geom_id == m.geom("ego_collision").id
    others = colliding - {"ego_collision", "ground"}
    assert others and all(n.startswith(("tree_", "building_", "pole_")) for n in others), others
    for g in range(m.ngeom):  # intruders (every part) and the ego's visual geoms collide with nothing
        if m.geom(g).name.startswith(("intruder_", "ego_")) and m.geom(g).name != "ego_collision":
            assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0, m.geom(g).name


def test_intruder_radius_is_half_the_rotor_diagonal_or_the_wingspan():
    uav = IntruderSpec(kind="uav", size_m=1.2, trajectory=_encounter())
    bird = IntruderSpec(kind="bird", species=BirdSpecies.GULL, trajectory=_encounter())
    assert intruder_radius_m(IntruderKind.UAV, uav) == pytest.approx(0.6)
    assert intruder_radius_m(IntruderKind.BIRD, bird) == pytest.approx(BIRDS[BirdSpecies.GULL].wingspan_m / 2)
