"""Speed measures of the render path that must not change a pixel: the skybox sampled without mipmaps where it
is magnified everywhere (sim/gl.py), and the counter-based sensor noise (sim/camera_model.py)."""

from __future__ import annotations

import sim.gl  # noqa: F401  (first: sets MUJOCO_GL before mujoco is imported)

# isort: split
import numpy as np
import pytest

from scenarios.schema import CameraConfig, CameraModelConfig
from sim.camera_model import CameraModel


@pytest.mark.render
def test_skybox_without_mipmaps_gives_identical_pixels():
    import mujoco
    from OpenGL import GL

    from sim.camera import EgoCamera
    from sim.render_bench import build_camera_scene

    cfg = CameraConfig()  # 640x480, 70° HFOV: fx 457 px >= 1.5 x the 256-texel sky face
    scene = build_camera_scene(cfg, intruders={1: (40.0, 2.0, 21.0)})
    cam = EgoCamera(scene.model, scene.data, scene.camera_name, cfg, scene.object_ids_by_body,
                    np.random.default_rng(0))  # fmt: skip
    renderer = cam._renderer
    try:
        assert renderer.skybox_linear == (0,)  # the scene's only skybox is texture 0
        frames = {}
        for pitch_deg in (-4.0, 12.0, 30.0):  # more and more sky in view
            scene.set_ego((0.0, 0.0, 20.0), 0.3, np.radians(pitch_deg))
            renderer.update_scene(scene.data, cam.camera_id)
            for name, min_filter in (("linear", GL.GL_LINEAR), ("trilinear", GL.GL_LINEAR_MIPMAP_LINEAR)):
                renderer._gl.make_current()
                GL.glBindTexture(GL.GL_TEXTURE_CUBE_MAP, int(renderer._con.texture[0]))
                GL.glTexParameteri(GL.GL_TEXTURE_CUBE_MAP, GL.GL_TEXTURE_MIN_FILTER, min_filter)
                frames[name] = renderer.render_rgb(np.empty((480, 640, 3), np.uint8)).copy()
            np.testing.assert_array_equal(frames["linear"], frames["trilinear"])
            assert frames["linear"].std() > 5  # something was drawn
        assert int(scene.model.tex_type[0]) == int(mujoco.mjtTexture.mjTEXTURE_SKYBOX)
    finally:
        cam.close()
    # a small image minifies the sky somewhere: MuJoCo's mipmapped filter stays
    small = CameraConfig(width_px=160, height_px=120)
    scene = build_camera_scene(small, intruders={})
    with EgoCamera(scene.model, scene.data, scene.camera_name, small, {}, np.random.default_rng(0)) as cam_small:
        assert cam_small._renderer.skybox_linear == ()


def test_sensor_noise_is_fresh_every_frame():
    """Counter-based noise: frames of one camera, and rows and channels of one frame, share no deviates."""
    model = CameraModel(CameraModelConfig(psf_sigma_px=0.0), 64, 48, np.random.default_rng(7))
    flat = np.full((48, 64, 3), 100, np.uint8)
    frames = np.stack([model.apply(flat).astype(np.int16) - 100 for _ in range(6)])
    for a in range(len(frames)):
        for b in range(a + 1, len(frames)):
            assert not np.array_equal(frames[a], frames[b])
            assert not np.array_equal(np.roll(frames[a].ravel(), 1), frames[b].ravel())
    rows = frames[0].reshape(48, -1)
    assert len({r.tobytes() for r in rows}) == 48
    # same seed, same frames
    again = CameraModel(CameraModelConfig(psf_sigma_px=0.0), 64, 48, np.random.default_rng(7))
    np.testing.assert_array_equal(again.apply(flat).astype(np.int16) - 100, frames[0])
