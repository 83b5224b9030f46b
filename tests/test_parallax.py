"""The parallax measurement (sim/parallax.py): the flow decomposition against closed forms, the plane/off-plane
behaviour of a homography, and on a short simulated recording the rendered depth against the ground plane and the
true flow against the frames themselves."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from detector.errors import RecordingError
from detector.recording import read_recording
from detector.types import CameraIntrinsics, CameraPose
from sim.parallax import background_flow, ground_plane_depth_m, homography_residual_px

K = CameraIntrinsics(640, 480, 554.26, 554.26, 319.5, 239.5)


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], float)


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], float)


#: A camera 30 m above the ground looking 20 deg below the horizon along world +x (OpenCV axes: x right, y down).
LEVEL = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)  # world <- cam for a level forward camera
DOWN = LEVEL @ _rot_x(-math.radians(20))
POSE = CameraPose(np.array([0.0, 0.0, 30.0]), DOWN)


def _grid(step: int = 40) -> np.ndarray:
    vv, uu = np.mgrid[20:480:step, 20:640:step]
    return np.vstack([uu.ravel(), vv.ravel()]).astype(float)


def test_pure_rotation_leaves_no_parallax():
    pts = _grid()
    depth = np.random.default_rng(0).uniform(5.0, 500.0, pts.shape[1])
    turned = CameraPose(POSE.position_m, DOWN @ _rot_y(0.03) @ _rot_x(-0.01))
    flow = background_flow(pts, depth, K, POSE, turned)
    assert np.max(np.abs(flow.parallax_px)) < 1e-9
    assert np.median(np.hypot(*(flow.true_px - pts))) > 10.0  # the rotation did move the image


def test_sideways_translation_moves_each_point_by_f_times_baseline_over_depth():
    pts = _grid()
    depth = np.random.default_rng(1).uniform(5.0, 500.0, pts.shape[1])
    baseline_m = 0.3  # along the camera's +x (image right): static points move left by f·b/Z
    moved = CameraPose(POSE.position_m + DOWN @ np.array([baseline_m, 0.0, 0.0]), DOWN)
    par = background_flow(pts, depth, K, POSE, moved).parallax_px
    np.testing.assert_allclose(par[0], -K.fx_px * baseline_m / depth, rtol=1e-9)
    np.testing.assert_allclose(par[1], 0.0, atol=1e-9)


def test_a_homography_removes_the_ground_plane_but_not_a_tree_off_it():
    pts = _grid(20)
    z_ground = ground_plane_depth_m(pts, K, POSE)
    sees_ground = np.isfinite(z_ground)
    assert sees_ground.mean() > 0.7  # 20 deg down: the horizon is above the centre
    pts, z_ground = pts[:, sees_ground], z_ground[sees_ground]
    # the ray's world point is on z = 0
    world = POSE.position_m[:, None] + DOWN @ (np.linalg.inv(K.matrix()) @ np.vstack([pts, np.ones(pts.shape[1])])
                                               * z_ground)
    np.testing.assert_allclose(world[2], 0.0, atol=1e-9)
    # forward flight 0.2 m per frame with a small pitch change
    nxt = CameraPose(POSE.position_m + np.array([0.2, 0.0, 0.0]), DOWN @ _rot_x(0.002))
    flow = background_flow(pts, z_ground, K, POSE, nxt)
    assert np.percentile(np.hypot(*flow.parallax_px), 90) > 0.2  # a parallax no rotation explains...
    assert np.max(homography_residual_px(flow.points_px, flow.true_px)) < 1e-3  # ...that a homography removes
    # a tree crown 10 m above the ground in front of part of the view: off the plane
    tree = (pts[0] > 200) & (pts[0] < 440) & (pts[1] > 300)
    depth = np.where(tree, z_ground * 0.6, z_ground)
    flow = background_flow(pts, depth, K, POSE, nxt)
    plane_fit = homography_residual_px(flow.points_px, flow.true_px, fit_on=~tree)
    assert np.max(plane_fit[~tree]) < 1e-3
    assert np.median(plane_fit[tree]) > 0.1


def test_too_few_correspondences_give_nan():
    pts = _grid()[:, :3]
    assert np.all(np.isnan(homography_residual_px(pts, pts + 1.0)))


@pytest.mark.render
@pytest.mark.slow
def test_measured_on_a_recording_the_depth_and_the_flow_are_the_frames(tmp_path, capsys):
    """A 0.4 s export of terrain_crossing_uav (a camera looking down at farmland, no structures), measured by
    `uavtb parallax`: the rendered depth is the ground plane's wherever the ground is seen, the parallax grows
    towards the bottom of the frame, a homography removes it, and the true flow predicts the next frame better than
    the rotation alone."""
    from scenarios.loader import load_scenario
    from sim.cli import main
    from sim.export import export_recording
    from sim.parallax import DepthRenderer

    out = tmp_path / "rec"
    export_recording(load_scenario("terrain_crossing_uav"), out, seconds=0.4, progress=False)
    figures = tmp_path / "parallax.json"
    assert main(["parallax", str(out), "--stride", "8", "--json", str(figures), "--no-progress"]) == 0
    assert "| parallax (left by the rotation) |" in capsys.readouterr().out
    (report,) = json.loads(figures.read_text())
    assert report["pairs"] == 12 and report["off_plane_fraction"] < 0.01  # depth = the ground plane's
    assert report["parallax_off_plane"]["p50_px"] is None  # nothing off the plane: no figure (strict JSON)
    assert 0.1 < report["sky_fraction"] < 0.4
    bands = report["parallax_by_band"]
    assert report["parallax"]["p50_px"] > 0.2 and bands[3]["p50_px"] > 2 * bands[1]["p50_px"]
    assert report["homography_residual"]["p99_px"] < 0.01

    rec = read_recording(out)
    f0, f1 = rec.frame(5), rec.frame(6)
    vv, uu = np.mgrid[8:480:8, 8:640:8]
    pts = np.vstack([uu.ravel(), vv.ravel()]).astype(float)
    with DepthRenderer(load_scenario("terrain_crossing_uav")) as renderer:
        depth = renderer.depth(f0.pose)[vv, uu].ravel()
    ground = depth < 900.0
    flow = background_flow(pts[:, ground], depth[ground], rec.intrinsics, f0.pose, f1.pose)
    g0, g1 = f0.gray.astype(np.float32), f1.gray.astype(np.float32)
    ref = g0[vv, uu].ravel()[ground]

    def error(at_px: np.ndarray) -> float:
        x, y = (a.astype(np.float32).reshape(1, -1) for a in at_px)
        return float(np.mean(np.abs(cv2.remap(g1, x, y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).ravel()
                                    - ref)))

    assert error(flow.true_px) < 0.85 * error(flow.rotation_px)


def test_a_missing_recording_is_one_clear_error(tmp_path):
    from sim.parallax import measure_recording

    with pytest.raises(RecordingError, match="expected a recording folder"):
        measure_recording(tmp_path / "nothing")
