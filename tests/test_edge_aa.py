"""Analytic edge anti-aliasing (sim/edge_aa.py): straddling pixels get their area share, hidden edges are left
alone, the outline geometry is right, and a world with trees, buildings and poles stops shimmering."""

from __future__ import annotations

import sim.gl  # noqa: F401  (first: sets MUJOCO_GL before mujoco is imported)

# isort: split
import dataclasses
import math

import mujoco
import numpy as np
import pytest
from test_camera_model import flicker_stats  # pytest puts tests/ on sys.path

from scenarios.schema import CameraConfig, CameraModelConfig
from sim.camera import EgoCamera, fovy_from_hfov
from sim.edge_aa import APPROXIMATE_OUTLINE, EDGE, EdgeAntialiaser
from sim.render_bench import BODY_FROM_MJCAM, mat_to_quat, yaw_pitch_quat

#: Noise-free, no PSF: the camera model passes the anti-aliased render through unchanged.
CLEAN = CameraModelConfig(psf_sigma_px=0.0, read_noise_dn=0.0, full_well_e=float("inf"))
BRIGHT, DARK = 0.6, 0.15  # self-lit grey levels (rgba)


def _plates_scene(camera: CameraConfig, *, occluder: bool) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A camera at the origin looking along +x (mocap body "ego"); a dark wall at x = 60 m; a bright plate at
    x = 30 m whose left edge is the vertical line y = -1 m (it spans y in [-11, -1], z in [-5, 5]); with
    ``occluder`` a mid-grey plate at x = 20 m covering that edge for z in [-2, 2]. Unlit, self-lit colours."""
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = camera.width_px, camera.height_px
    spec.visual.headlight.active = 0
    spec.stat.extent = 100.0
    spec.visual.map.znear, spec.visual.map.zfar = 0.002, 20.0
    spec.add_material(name="lit", emission=1.0, specular=0.0, shininess=0.0)
    wb = spec.worldbody
    wb.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 80, 80], pos=[60, 0, 0], rgba=[DARK] * 3 + [1],
                material="lit")  # fmt: skip
    wb.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 5, 5], pos=[30, -6, 0], rgba=[BRIGHT] * 3 + [1],
                material="lit")  # fmt: skip
    if occluder:
        wb.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 1.5, 2], pos=[20, -0.5, 0],
                    rgba=[0.5, 0.5, 0.5, 1], material="lit")  # fmt: skip
    ego = wb.add_body(name="ego", mocap=True)
    ego.add_camera(name="ego_cam", fovy=fovy_from_hfov(camera.width_px, camera.height_px, camera.hfov_deg),
                   quat=mat_to_quat(BODY_FROM_MJCAM).tolist())  # fmt: skip
    model = spec.compile()
    return model, mujoco.MjData(model)


def _capture_rgb(camera: EgoCamera, data: mujoco.MjData, yaw_rad: float) -> np.ndarray:
    data.mocap_quat[0] = yaw_pitch_quat(yaw_rad)
    mujoco.mj_forward(camera.model, data)
    return camera.capture(0, 0.0).rgb[..., 1].astype(float)


@pytest.mark.render
@pytest.mark.parametrize("supersample", [1, 2])
def test_straddling_pixels_take_their_area_share(supersample):
    """The bright plate's vertical edge is stepped across a pixel in eighths: with edge anti-aliasing each pixel
    of a row is DARK + coverage × (BRIGHT - DARK), coverage = the pixel's area right of the edge (box filter);
    without it the pixel the edge passes through is all one or the other (errors up to half the contrast). With
    ``supersample`` 2 the re-mix works on the 2× render, and the 2×2 average keeps the coverage exact."""
    cfg = CameraConfig(width_px=160, height_px=120, hfov_deg=60.0,
                       model=dataclasses.replace(CLEAN, supersample=supersample))  # fmt: skip
    model, data = _plates_scene(cfg, occluder=False)
    on = EgoCamera(model, data, "ego_cam", cfg, {}, np.random.default_rng(0))
    off = EgoCamera(model, data, "ego_cam", dataclasses.replace(cfg, edge_antialiasing=False), {},
                    np.random.default_rng(0))  # fmt: skip
    k = on.intrinsics
    errors = {"on": [], "off": []}
    try:
        first = _capture_rgb(off, data, math.atan2(-1.0, 30.0) + math.atan((100.0 - k.cx_px) / k.fx_px))
        lo, hi = first[int(k.cy_px), 80], first[int(k.cy_px), 110]  # the wall's and the plate's own grey
        assert 20.0 < lo < hi - 60.0 and hi < 250.0, (lo, hi)  # flat, unsaturated, well apart
        for step in range(9):
            # yaw so that the edge (30, -1, z) projects to u_e = 100.3 + step / 8 on the principal row
            u_e = 100.3 + step / 8.0
            yaw = math.atan2(-1.0, 30.0) + math.atan((u_e - k.cx_px) / k.fx_px)
            for name, cam in (("on", on), ("off", off)):
                row = _capture_rgb(cam, data, yaw)[int(k.cy_px)]
                xs = np.arange(math.floor(u_e) - 3, math.floor(u_e) + 5)
                cover = np.clip(xs + 0.5 - u_e, 0.0, 1.0)
                errors[name].append(np.abs(row[xs] - (lo + cover * (hi - lo))).max())
    finally:
        on.close()
        off.close()
    assert max(errors["on"]) <= 2.0, errors["on"]  # rounding of the mix and of the 8-bit render
    assert max(errors["off"]) > (0.3 if supersample == 1 else 0.15) * (hi - lo), errors["off"]  # visibly wrong


@pytest.mark.render
def test_hidden_edges_are_left_alone():
    """Where a nearer plate hides the bright plate's edge, the pixels are the raster's own; where the edge shows
    (above and below the occluder) they are re-mixed."""
    cfg = CameraConfig(width_px=160, height_px=120, hfov_deg=60.0, model=CLEAN)
    model, data = _plates_scene(cfg, occluder=True)
    on = EgoCamera(model, data, "ego_cam", cfg, {}, np.random.default_rng(0))
    off = EgoCamera(model, data, "ego_cam", dataclasses.replace(cfg, edge_antialiasing=False), {},
                    np.random.default_rng(0))  # fmt: skip
    try:
        k = on.intrinsics
        yaw = math.atan2(-1.0, 30.0) + math.atan((100.4 - k.cx_px) / k.fx_px)  # edge at u = 100.4
        img_on, img_off = _capture_rgb(on, data, yaw), _capture_rgb(off, data, yaw)
    finally:
        on.close()
        off.close()
    # the occluder (x = 20 m, z in [-2, 2] m) spans rows cy ± 2/20 fy; its own edges are far from column 100
    half_rows = int(2.0 / 20.0 * k.fy_px) - 3
    cy = int(k.cy_px)
    hidden = (slice(cy - half_rows, cy + half_rows + 1), slice(96, 106))
    np.testing.assert_array_equal(img_on[hidden], img_off[hidden])
    shown = (slice(cy - half_rows - 20, cy - half_rows - 8), slice(96, 106))
    assert np.abs(img_on[shown] - img_off[shown]).max() > 20.0  # the visible part of the same edge is re-mixed


def _model(xml_body: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(f"<mujoco><worldbody>{xml_body}</worldbody></mujoco>")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _segments_world(aa: EdgeAntialiaser, data: mujoco.MjData, cam_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outline segments in world axes, for a camera at ``cam_m`` looking at the world origin (no side culling)."""
    z = -cam_m / np.linalg.norm(cam_m)
    x = np.cross(z, [0.3, 0.5, 0.8])
    x /= np.linalg.norm(x)
    rot = np.stack([x, np.cross(z, x), z], axis=1)  # world←camera, columns = camera axes
    segs, kinds = aa.outline_segments(data, cam_m, rot)
    return segs @ rot.T + cam_m, kinds.copy()


def test_box_outline_has_only_the_edges_of_faces_seen():
    model, data = _model('<geom type="box" size="1 2 3" pos="0 0 0"/>')
    aa = EdgeAntialiaser(model, np.ones(6, np.uint8))
    # in front of the +x face, within its y/z extent: only that face is seen, so only its 4 edges
    segs, kinds = _segments_world(aa, data, np.array([10.0, 0.5, 0.5]))
    assert segs.shape == (4, 2, 3) and np.all(kinds == EDGE)
    np.testing.assert_allclose(segs[..., 0], 1.0)
    # off a corner: three faces seen, 9 of the 12 edges (the 3 at the far corner are hidden)
    segs, kinds = _segments_world(aa, data, np.array([10.0, 10.0, 10.0]))
    assert segs.shape[0] == 9 and np.all(kinds == EDGE)
    far = np.array([-1.0, -2.0, -3.0])
    assert not np.any(np.all(np.isclose(segs, far), axis=-1))


def test_edges_enclosed_by_another_static_box_are_dropped():
    """A building's top edges lie inside its roof slab: never visible, so they are not re-mixed."""
    model, data = _model('<geom type="box" size="2 2 2" pos="0 0 2"/>'
                         '<geom type="box" size="2.3 2.3 0.3" pos="0 0 4.3"/>')  # fmt: skip
    aa = EdgeAntialiaser(model, np.ones(6, np.uint8))
    segs, _ = _segments_world(aa, data, np.array([20.0, 15.0, 12.0]))
    building_top = np.all(np.isclose(segs[..., 2], 4.0), axis=1) & np.all(np.abs(segs[..., :2]) <= 2.0 + 1e-9, axis=(1, 2))
    assert not building_top.any()
    assert np.any(np.all(np.isclose(segs[..., 2], 4.6), axis=1))  # the roof's own top edges are there


@pytest.mark.parametrize("cam", [(12.0, -3.0, 5.0), (0.5, 0.4, 9.0), (-6.0, 8.0, -2.0)])
def test_curved_outlines_are_tangent_to_the_surface(cam):
    """Every outline point of an ellipsoid and the generators of a cylinder lie on the surface, and the ray from the
    camera touches the surface there (normal ⟂ ray)."""
    model, data = _model('<geom type="ellipsoid" size="1 2 3" pos="1 2 3" euler="20 30 40"/>'
                         '<geom type="cylinder" size="0.5 2" pos="-2 1 0" euler="10 0 25"/>')  # fmt: skip
    aa = EdgeAntialiaser(model, np.ones(6, np.uint8))
    cam_m = np.asarray(cam)
    segs, kinds = _segments_world(aa, data, cam_m)
    approx = kinds == APPROXIMATE_OUTLINE
    # ellipsoid: local p' = R^T (p - c) / semi on the unit sphere, normal ∝ p' / semi
    rot = data.geom_xmat[0].reshape(3, 3)
    pts = segs[approx].reshape(-1, 3)
    assert pts.shape[0] > 0
    local = (pts - data.geom_xpos[0]) @ rot / model.geom_size[0]
    np.testing.assert_allclose(np.linalg.norm(local, axis=1), 1.0, atol=1e-9)
    normal = (local / model.geom_size[0]) @ rot.T
    ray = pts - cam_m
    cosine = np.sum(normal * ray, axis=1) / np.linalg.norm(normal, axis=1) / np.linalg.norm(ray, axis=1)
    np.testing.assert_allclose(cosine, 0.0, atol=1e-9)
    # cylinder generators: the segments of length 2 × half height along the axis
    rot = data.geom_xmat[1].reshape(3, 3)
    local = (segs[~approx] - data.geom_xpos[1]) @ rot  # (N, 2, 3)
    gens = local[np.isclose(np.abs(local[:, 1, 2] - local[:, 0, 2]), 4.0)]
    assert gens.shape[0] == 2
    np.testing.assert_allclose(np.hypot(gens[..., 0], gens[..., 1]), 0.5, atol=1e-9)
    cam_local = (cam_m - data.geom_xpos[1]) @ rot
    radial = gens[:, 0, :2]
    to_cam = cam_local[:2] - radial
    np.testing.assert_allclose(np.sum(radial * to_cam, axis=1), 0.0, atol=1e-9)


def test_apply_rejects_mismatched_buffers():
    model, data = _model('<geom type="box" size="1 1 1"/>')
    aa = EdgeAntialiaser(model, np.ones(6, np.uint8))
    raw = np.zeros((10, 12, 3), np.uint8)
    with pytest.raises(ValueError, match=r"expected raw, out \(H, W, 3\) and depth \(H, W\), found"):
        aa.apply(raw, np.zeros((10, 11), np.float32), np.zeros_like(raw), data, np.zeros(3), np.eye(3),
                 10.0, 10.0, 5.5, 4.5)  # fmt: skip
    with pytest.raises(ValueError, match="out must be another buffer"):
        aa.apply(raw, np.zeros((10, 12), np.float32), raw, data, np.zeros(3), np.eye(3), 10.0, 10.0, 5.5, 4.5)


def _world_shimmer(edge_antialiasing: bool) -> dict[str, float]:
    """The shimmer measure of tests/test_camera_model.py (``flicker_stats``) on a scenario world with trees (ellipsoid crowns),
    buildings with roofs and poles, seen from 25 m: 12 frames of 0.13 px / 0.07 px rotation steps."""
    from scenarios.loader import load_scenario
    from scenarios.schema import StructuresConfig
    from sim.simulation import Simulation

    sc = load_scenario("crossing_uav")
    cam_cfg = dataclasses.replace(
        sc.ego.camera, tilt_deg=0.0, edge_antialiasing=edge_antialiasing,
        model=dataclasses.replace(sc.ego.camera.model, read_noise_dn=0.0, full_well_e=float("inf")),
    )  # fmt: skip
    sc = dataclasses.replace(
        sc, intruders=(), ego=dataclasses.replace(sc.ego, camera=cam_cfg, start_position_m=(0.0, 0.0, 25.0)),
        world=dataclasses.replace(sc.world, structures=StructuresConfig(trees=60, buildings=25, poles=25,
                                                                        area_m=300.0)),
    )  # fmt: skip
    frames, rotations = [], []
    with Simulation(sc) as sim:
        cam, adr = sim._camera, sim._qadr
        for i in range(12):
            sim.data.qpos[adr : adr + 3] = (-150.0, 0.0, 25.0)
            sim.data.qpos[adr + 3 : adr + 7] = yaw_pitch_quat(
                i * 0.13 / cam.intrinsics.fx_px, math.radians(-5.0) - i * 0.07 / cam.intrinsics.fy_px
            )
            mujoco.mj_forward(sim.model, sim.data)
            frame = cam.capture(i, i / 30.0)
            frames.append(frame.gray.astype(np.float32))
            rotations.append(frame.pose.rotation_world_from_cam)
        k = cam.intrinsics.matrix()
    return flicker_stats(frames, rotations, k)


@pytest.mark.render
@pytest.mark.slow
def test_world_with_structures_does_not_shimmer():
    """The scenario world's own structures (ellipsoid tree crowns, roofed buildings, poles): with the default
    edge anti-aliasing far fewer edge pixels cross the detector threshold than with the PSF alone."""
    psf_only = _world_shimmer(False)
    default = _world_shimmer(True)
    print(f"world shimmer psf only {psf_only}\nworld shimmer default {default}")
    assert psf_only["edge_px"] > 3000, psf_only
    assert default["over_t"] < 0.2 * psf_only["over_t"], (default, psf_only)
    assert default["p99_dn"] < 0.6 * psf_only["p99_dn"], (default, psf_only)
