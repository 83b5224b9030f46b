"""EgoCamera: intrinsics against MuJoCo's projection, ground truth from the segmentation pass, true motion."""

from __future__ import annotations

import sim.gl  # noqa: F401  (first: sets MUJOCO_GL before mujoco is imported)

# isort: split
import math

import cv2
import numpy as np
import pytest

from detector.errors import RenderBackendError
from detector.types import CameraPose, IntruderKind
from scenarios.schema import CameraConfig, CameraModelConfig
from sim.camera import EgoCamera, fovy_from_hfov, intrinsics_from_fovy, true_motion
from sim.camera_model import motion_blur_kernel
from sim.render_bench import build_camera_scene

NOISE_FREE = CameraModelConfig(read_noise_dn=0.0, full_well_e=float("inf"))


def _camera(scene, cfg, seed=0):
    return EgoCamera(scene.model, scene.data, scene.camera_name, cfg, scene.object_ids_by_body,
                     np.random.default_rng(seed))  # fmt: skip


def _full_mask(cam: EgoCamera) -> np.ndarray:
    """Segmentation of the whole frame (no windows), for checking the windowed pass."""
    w, h = cam.intrinsics.width_px, cam.intrinsics.height_px
    cam._renderer.update_scene(cam.data, cam.camera_id)
    ids, _ = cam._segment([(1, [0, 0, w - 1, h - 1])])
    return ids


def test_intrinsics_formula():
    k = intrinsics_from_fovy(640, 480, fovy_from_hfov(640, 480, 70.0))
    assert k.cx_px == 319.5 and k.cy_px == 239.5
    assert k.fx_px == pytest.approx(320.0 / math.tan(math.radians(35.0)), rel=1e-12)
    assert k.fy_px == pytest.approx(k.fx_px, rel=1e-12)


def _sphere_mask(frame, centre_m, radius_m) -> np.ndarray:
    """Pixels whose centre ray (through the intrinsics and pose) hits the sphere: the ideal mask."""
    k = frame.intrinsics
    u, v = np.meshgrid(np.arange(k.width_px, dtype=float), np.arange(k.height_px, dtype=float))
    rays_cam = np.stack([(u - k.cx_px) / k.fx_px, (v - k.cy_px) / k.fy_px, np.ones_like(u)], axis=-1)
    rays = rays_cam @ frame.pose.rotation_world_from_cam.T
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    to_centre = np.asarray(centre_m) - frame.pose.position_m
    along = rays @ to_centre
    miss_sq = to_centre @ to_centre - along**2
    return (along > 0) & (miss_sq <= radius_m**2)


@pytest.mark.render
def test_intrinsics_match_mujoco_projection():
    """Where MuJoCo draws a sphere = where the intrinsics and pose say it is: mask centroids agree to < 0.1 px.

    (The ideal mask is computed by ray casting, so the perspective elongation of off-axis spheres is in both.)
    """
    radius = 0.25
    cfg = CameraConfig(width_px=320, height_px=240, hfov_deg=70.0, model=NOISE_FREE)
    scene = build_camera_scene(cfg, intruders={1: (8.0, 0.0, 20.0)}, ground=False, structures=False,
                               intruder_shape="sphere", sphere_radius_m=radius)  # fmt: skip
    with _camera(scene, cfg) as cam:
        errors = []
        # centre, off-axis in both directions and near a corner (perspective is strongest there)
        for pos in [(8.0, 0.0, 20.0), (8.0, 2.1, 20.7), (8.0, -3.6, 18.9), (6.0, 3.4, 22.1)]:
            scene.set_intruder(1, pos)
            frame = cam.capture(0, 0.0)
            rows, cols = np.nonzero(frame.instance_ids == 1)
            assert rows.size > 50, f"sphere at {pos} expected visible, found {rows.size} px"
            ideal_rows, ideal_cols = np.nonzero(_sphere_mask(frame, pos, radius))
            errors.append(math.hypot(cols.mean() - ideal_cols.mean(), rows.mean() - ideal_rows.mean()))
            # the sphere is a tessellated mesh: its outline may differ from the ideal by about one pixel ring
            assert abs(rows.size - ideal_rows.size) < 0.1 * ideal_rows.size
    assert max(errors) < 0.1, f"mask centroid vs ray-cast centroid: {errors} px"


@pytest.mark.render
def test_supersampled_image_keeps_geometry():
    """With supersample = 2 the RGB image has the same geometry as at 1× and as the mask (the N×N blocks are
    centred on the 1× pixels): the sphere's intensity centroid moves by < 0.08 px."""
    centroids = []
    for ss in (1, 2):
        model = CameraModelConfig(supersample=ss, psf_sigma_px=0.0, read_noise_dn=0.0, full_well_e=float("inf"))
        cfg = CameraConfig(width_px=320, height_px=240, model=model)
        scene = build_camera_scene(cfg, intruders={1: (8.0, 1.3, 20.6)}, ground=False, structures=False,
                                   intruder_shape="sphere", sphere_radius_m=0.25)  # fmt: skip
        with _camera(scene, cfg) as cam:
            frame = cam.capture(0, 0.0)
        # red sphere on a blue-white sky: weight = how much redder than the sky a pixel is
        rgb = frame.rgb.astype(np.float64)
        weight = np.clip(rgb[..., 0] - rgb[..., 2], 0, None)
        rows, cols = np.mgrid[: weight.shape[0], : weight.shape[1]]
        centroids.append(((weight * cols).sum() / weight.sum(), (weight * rows).sum() / weight.sum()))
        mask_rows, mask_cols = np.nonzero(frame.instance_ids == 1)
        assert math.hypot(centroids[-1][0] - mask_cols.mean(), centroids[-1][1] - mask_rows.mean()) < 0.1
    # a misaligned block average would move it by half a render pixel (0.25 px)
    assert math.hypot(centroids[0][0] - centroids[1][0], centroids[0][1] - centroids[1][1]) < 0.08, centroids


@pytest.mark.render
def test_pose_axes_are_opencv():
    cfg = CameraConfig(width_px=160, height_px=120, model=NOISE_FREE)
    scene = build_camera_scene(cfg, intruders={}, ground=False, structures=False)
    scene.set_ego((1.0, 2.0, 3.0), yaw_rad=math.radians(90.0))
    with _camera(scene, cfg) as cam:
        pose = cam.pose()
    r = pose.rotation_world_from_cam
    # yawed 90° left: optical axis (z) along world +y, image x (right) along world +x, image y (down) along -z
    np.testing.assert_allclose(r[:, 2], [0, 1, 0], atol=1e-9)
    np.testing.assert_allclose(r[:, 0], [1, 0, 0], atol=1e-9)
    np.testing.assert_allclose(r[:, 1], [0, 0, -1], atol=1e-9)
    np.testing.assert_allclose(pose.position_m, [1, 2, 3], atol=1e-12)


@pytest.mark.render
def test_ground_truth_boxes_from_mask():
    """Box = mask bounds, area = visible = mask count, the projected centre inside the box, range exact."""
    cfg = CameraConfig(model=NOISE_FREE)
    positions = {1: (30.0, 3.0, 21.0), 2: (12.0, -2.5, 19.5), 3: (60.0, -20.0, 24.0)}
    scene = build_camera_scene(cfg, intruders=positions)
    with _camera(scene, cfg) as cam:
        frame = cam.capture(3, 0.1)
        ids = frame.instance_ids
        assert ids.shape == (480, 640) and ids.dtype == np.int32
        assert set(np.unique(ids)) <= {0, 1, 2, 3}
        assert [o.object_id for o in frame.objects] == [1, 2, 3]
        for obj in frame.objects:
            rows, cols = np.nonzero(ids == obj.object_id)
            assert obj.kind is IntruderKind.UAV
            assert (obj.box.x0, obj.box.y0, obj.box.x1, obj.box.y1) == (cols.min(), rows.min(), cols.max(), rows.max())
            assert obj.box.area_px == obj.visible_px == rows.size
            u, v = obj.center_px
            # box bounds are pixel centres; pixel i covers [i - 0.5, i + 0.5]
            assert obj.box.x0 - 0.5 <= u <= obj.box.x1 + 0.5 and obj.box.y0 - 0.5 <= v <= obj.box.y1 + 0.5, (obj, u, v)
            expected_range = np.linalg.norm(np.array(positions[obj.object_id]) - frame.pose.position_m)
            assert obj.range_m == pytest.approx(expected_range, rel=1e-9)
        # the windowed segmentation equals a full-frame segmentation pass
        np.testing.assert_array_equal(ids, _full_mask(cam))


@pytest.mark.render
def test_occlusion_and_frame_edge():
    """An intruder behind a building is absent; one cut by the frame edge and one close (near-plane window) match
    the full-frame segmentation."""
    cfg = CameraConfig(model=NOISE_FREE)
    scene = build_camera_scene(cfg, intruders={1: (200.0, 0.0, 20.0), 2: (10.0, 7.0, 20.0), 3: (0.35, 0.0, 20.0)})
    m = scene.model
    bid = next(i for i in range(m.ngeom) if m.geom(i).name == "building_0")
    target = m.geom_pos[bid].copy()
    target[2] = 0.5 * m.geom_size[bid][2]  # low on the building
    eye = np.array([0.0, 0.0, 20.0])
    ray = target - eye
    scene.set_intruder(1, tuple(eye + ray * (1.0 + 10.0 / np.linalg.norm(ray))))  # 10 m straight behind it
    with _camera(scene, cfg) as cam:
        frame = cam.capture(0, 0.0)
        visible = {o.object_id: o for o in frame.objects}
        assert 1 not in visible
        assert 2 in visible and visible[2].box.x0 == 0  # cut by the left edge
        assert 3 in visible and visible[3].visible_px > 1000  # 0.35 m away: crosses the near-plane margin
        np.testing.assert_array_equal(frame.instance_ids, _full_mask(cam))


@pytest.mark.render
def test_multisampling_keeps_segmentation_exact():
    """With MSAA on, segmentation colours are not blended: the mask equals the one without MSAA."""
    masks = []
    for ms in (False, True):
        cfg = CameraConfig(multisample=ms, model=NOISE_FREE)
        scene = build_camera_scene(cfg, intruders={1: (8.0, 0.5, 20.2), 2: (30.0, -3.0, 21.0)})
        with _camera(scene, cfg) as cam:
            masks.append(cam.capture(0, 0.0).instance_ids)
    assert masks[0].any()
    np.testing.assert_array_equal(masks[0], masks[1])


@pytest.mark.render
def test_render_false_keeps_geometry():
    cfg = CameraConfig(model=NOISE_FREE)
    scene = build_camera_scene(cfg, intruders={1: (30.0, 3.0, 21.0), 2: (-30.0, 0.0, 20.0)})
    with _camera(scene, cfg) as cam:
        frame = cam.capture(0, 0.0, render=False)
        rendered = cam.capture(1, 0.0)
    assert frame.gray.shape == (0, 0) and frame.rgb is None and frame.instance_ids is None
    assert [o.object_id for o in frame.objects] == [1]  # 2 is behind the camera
    approx, exact = frame.objects[0].box, rendered.objects[0].box
    assert approx.x0 <= exact.x0 and approx.y0 <= exact.y0 and approx.x1 >= exact.x1 and approx.y1 >= exact.y1
    assert frame.objects[0].visible_px >= rendered.objects[0].visible_px > 0  # spheres bound the silhouette


@pytest.mark.render
def test_images_and_close():
    cfg = CameraConfig(width_px=320, height_px=240)
    scene = build_camera_scene(cfg)
    cam = _camera(scene, cfg)
    frame = cam.capture(0, 0.0)
    assert frame.rgb.shape == (240, 320, 3) and frame.rgb.dtype == np.uint8
    np.testing.assert_array_equal(frame.gray, cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY))
    # sky at the top is bright and blue-ish, ground at the bottom greener: the image is not upside down
    assert frame.rgb[:20, :, 2].mean() > frame.rgb[-20:, :, 2].mean() + 30
    second = cam.capture(1, 0.0)
    assert second.rgb is not frame.rgb and not np.shares_memory(second.rgb, frame.rgb)
    cam.close()
    cam.close()
    with pytest.raises(RuntimeError, match="closed"):
        cam.capture(2, 0.0)


@pytest.mark.render
def test_same_seed_same_frames():
    cfg = CameraConfig(width_px=320, height_px=240)
    scene = build_camera_scene(cfg)
    frames = []
    for seed in (5, 5, 6):
        with _camera(scene, cfg, seed) as cam:
            frames.append([cam.capture(i, 0.0).rgb for i in range(2)])
    np.testing.assert_array_equal(frames[0][0], frames[1][0])
    np.testing.assert_array_equal(frames[0][1], frames[1][1])
    assert not np.array_equal(frames[0][0], frames[0][1])  # fresh noise every frame
    assert not np.array_equal(frames[0][0], frames[2][0])


@pytest.mark.render
def test_configuration_errors():
    cfg = CameraConfig(width_px=320, height_px=240)
    scene = build_camera_scene(cfg)
    with pytest.raises(ValueError, match="camera named 'nose_cam'.*found \\['ego_cam'\\]"):
        EgoCamera(scene.model, scene.data, "nose_cam", cfg, scene.object_ids_by_body, np.random.default_rng(0))
    with pytest.raises(ValueError, match="hfov_deg 90.0"):
        _camera(scene, CameraConfig(width_px=320, height_px=240, hfov_deg=90.0))


@pytest.mark.render
def test_motion_blur_follows_angular_rate():
    """A yaw-left rate smears the image horizontally by f · ω · exposure; a pitch rate vertically."""
    exposure_s, rate = 0.02, 0.5  # 0.5 rad/s for 20 ms: 4.6 px at f = 457 px
    model_cfg = CameraModelConfig(motion_blur=True, exposure_s=exposure_s, read_noise_dn=0.0,
                                  full_well_e=float("inf"))  # fmt: skip
    cfg = CameraConfig(model=model_cfg)
    scene = build_camera_scene(cfg, intruders={}, ego_free_joint=True)
    with _camera(scene, cfg) as cam:
        scene.set_ego((0.0, 0.0, 20.0), 0.0, 0.0, body_rates_radps=[0.0, 0.0, rate])  # body z: yaw left
        omega = cam.angular_velocity_cam_radps()
        np.testing.assert_allclose(omega, [0.0, -rate, 0.0], atol=1e-9)  # about the camera's up (-y) axis
        smeared = cam.capture(0, 0.0).gray.astype(np.float64)
        scene.set_ego((0.0, 0.0, 20.0), 0.0, 0.0, body_rates_radps=[0.0, 0.0, 0.0])
        sharp = cam.capture(1, 0.0).gray.astype(np.float64)
    # smeared = sharp convolved with the line kernel of the expected length and direction (blur and PSF commute)
    expected_px = cam.intrinsics.fx_px * rate * exposure_s
    inner = (slice(10, -10), slice(10, -10))

    def error(blur_px):
        ref = cv2.filter2D(sharp, -1, motion_blur_kernel(blur_px).astype(np.float64), borderType=cv2.BORDER_REFLECT_101)
        return np.abs(ref - smeared)[inner].mean()

    right = error((expected_px, 0.0))
    assert right < 0.3, right  # rounding of the intermediate uint8 images only
    assert error((-expected_px, 0.0)) == pytest.approx(right, abs=0.05)  # a centred line is symmetric
    assert error((0.0, expected_px)) > 3 * right  # wrong direction
    assert error((0.5 * expected_px, 0.0)) > 2 * right  # wrong length


def test_merge_windows():
    from sim.camera import _merge_windows

    assert _merge_windows([[0, 0, 9, 9], [5, 5, 14, 14]]) == [[0, 0, 14, 14]]  # overlap: always merged
    assert sorted(_merge_windows([[0, 0, 9, 9], [20, 0, 29, 9]])) == [[0, 0, 9, 9], [20, 0, 29, 9]]
    assert _merge_windows([[0, 0, 9, 9], [20, 0, 29, 9]], slack_px=100) == [[0, 0, 29, 9]]  # 100 px gap filled
    assert len(_merge_windows([[0, 0, 9, 9], [20, 0, 29, 9]], slack_px=99)) == 2


def test_true_motion_formula_sign():
    k = intrinsics_from_fovy(640, 480, fovy_from_hfov(640, 480, 70.0))
    base = CameraPose(np.zeros(3), np.eye(3)).rotation_world_from_cam
    a = math.radians(0.2)
    # rotating the camera about its own -y (up) axis by +a = yaw left: the background moves right
    yaw_left = base @ np.array([[math.cos(a), 0, -math.sin(a)], [0, 1, 0], [math.sin(a), 0, math.cos(a)]])
    m = true_motion(base, yaw_left, k)
    assert m.dx_px == pytest.approx(k.fx_px * math.tan(a), rel=1e-9) and abs(m.dy_px) < 1e-9
    with pytest.raises(ValueError, match="below 90"):
        true_motion(base, base @ np.diag([1.0, -1.0, -1.0]), k)


@pytest.mark.render
@pytest.mark.parametrize(
    ("yaw_deg", "pitch_deg"),
    [(0.35, 0.0), (-0.25, 0.0), (0.0, 0.3), (0.0, -0.2), (0.3, -0.25)],
)
def test_true_motion_matches_image_flow(yaw_deg, pitch_deg):
    """true_motion agrees with the measured shift of the rendered image (phase correlation, centre crop)."""
    cfg = CameraConfig(model=NOISE_FREE)
    # ground only: with the scene's poles and buildings in the crop, phase correlation was biased by up to 0.35 px
    # (the geometry itself follows true_motion to 0.02 px: see test_intrinsics_match_mujoco_projection)
    scene = build_camera_scene(cfg, intruders={}, structures=False)
    base_pitch = math.radians(-25.0)  # look down at the textured ground, so the image centre has texture
    scene.set_ego((0.0, 0.0, 20.0), 0.0, base_pitch)
    with _camera(scene, cfg) as cam:
        first = cam.capture(0, 0.0)
        scene.set_ego((0.0, 0.0, 20.0), math.radians(yaw_deg), base_pitch + math.radians(pitch_deg))
        second = cam.capture(1, 1 / 30)
    motion = second.true_motion
    if yaw_deg:
        assert math.copysign(1.0, motion.dx_px) == math.copysign(1.0, yaw_deg)  # yaw left → background right
    if pitch_deg:
        assert math.copysign(1.0, motion.dy_px) == math.copysign(1.0, pitch_deg)  # nose up → background down
    c = 96  # half-size of the centre crop: the rotation's image shift is uniform to ~1 % there
    crop = (slice(240 - c, 240 + c), slice(320 - c, 320 + c))
    a = first.gray[crop].astype(np.float64)
    b = second.gray[crop].astype(np.float64)
    window = cv2.createHanningWindow(a.shape[::-1], cv2.CV_64F)
    (dx, dy), _ = cv2.phaseCorrelate(a, b, window)
    assert abs(dx - motion.dx_px) < 0.2 and abs(dy - motion.dy_px) < 0.2, ((dx, dy), motion)


# ------------------------------------------------------------------------------------------------ GL backend (no GL)
def test_backend_is_chosen_before_mujoco():
    import os

    assert os.environ.get("MUJOCO_GL"), "sim.gl must set MUJOCO_GL"
    assert sim.gl.backend() in ("egl", "osmesa", "glfw", "glx", "cgl", "wgl", "default")
    ok, note = sim.gl._probe_osmesa()  # never raises, whether OSMesa is installed or not
    assert isinstance(ok, bool) and note.startswith("osmesa:")


def test_user_choice_is_respected(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "OSMesa")
    assert sim.gl._choose_backend() == ("osmesa", "environment")


def test_no_backend_names_the_fix(monkeypatch):
    class Broken:
        def __init__(self, *args):
            raise RuntimeError("Cannot initialize a EGL device display")

    monkeypatch.setattr(sim.gl.mujoco, "GLContext", Broken)
    with pytest.raises(RenderBackendError, match=r"MUJOCO_GL=.*found RuntimeError: Cannot initialize.*apt-get install"):
        sim.gl.create_context(64, 48)


@pytest.mark.render
def test_benchmark_render_runs():
    from sim.camera import benchmark_render

    fps = benchmark_render(160, 120, 3, repeats=2)
    assert math.isfinite(fps) and fps > 0
    assert benchmark_render(160, 120, 3, repeats=1, clock="cpu") > 0
    with pytest.raises(ValueError, match="clock expected 'wall' or 'cpu'"):
        benchmark_render(160, 120, 3, clock="gpu")
    with pytest.raises(ValueError, match="frames >= 1"):
        benchmark_render(160, 120, 0)
