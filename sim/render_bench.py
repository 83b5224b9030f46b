"""A small stand-alone camera scene and the render benchmark (``uavtb bench`` calls :func:`benchmark_render`).

:func:`build_camera_scene` builds, with ``mujoco.MjSpec``, what the camera tests and the benchmark need and nothing
more: a ground plane with sim/world.py's seeded farmland texture, a gradient sky, a few high-contrast boxes and
poles, mocap intruders ("intruder_<id>", UAV-like: a hub, arms in a child body, rotor discs) and a mocap ego body
"ego" carrying the camera "ego_cam" that looks along the body's +x axis (body z up). Mocap bodies let a test put
the camera and the intruders anywhere with ``data.mocap_pos`` / ``data.mocap_quat`` and ``mujoco.mj_forward``.
"""

from __future__ import annotations

import sim.gl  # noqa: F401  (first: sets MUJOCO_GL before mujoco is imported, see sim/gl.py)

# isort: split
import dataclasses
import functools
import statistics
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from detector.types import IntruderKind
from scenarios.schema import CameraConfig
from sim.camera import EgoCamera, fovy_from_hfov
from sim.world import GROUND_M_PER_PX, ground_texture

#: body_from_cam for a MuJoCo camera (x right, y up, looking along -z) looking along body +x with body z up.
BODY_FROM_MJCAM = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def mat_to_quat(mat: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix → MuJoCo quaternion (w, x, y, z)."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(mat, float).reshape(-1))
    return quat


def yaw_pitch_quat(yaw_rad: float, pitch_rad: float = 0.0) -> np.ndarray:
    """Quaternion (w, x, y, z) of a body yawed by ``yaw_rad`` about world z, then pitched nose-up by ``pitch_rad``.

    Pitch nose-up is a negative rotation about the body's y (left) axis.
    """
    cz, sz = np.cos(yaw_rad), np.sin(yaw_rad)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    cp, sp = np.cos(-pitch_rad), np.sin(-pitch_rad)
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return mat_to_quat(rz @ ry)


@functools.lru_cache(maxsize=4)
def _ground_texture_bytes(size_px: int, seed: int) -> bytes:
    """sim/world.py's farmland texture for ``seed``, as the RGB bytes MuJoCo takes (cached: tests build many scenes)."""
    return ground_texture(np.random.default_rng(seed), size_px).tobytes()


@dataclass
class CameraScene:
    """A compiled scene and what EgoCamera needs from it."""

    model: mujoco.MjModel
    data: mujoco.MjData
    camera_name: str
    object_ids_by_body: dict[int, tuple[int, IntruderKind]]
    intruder_mocap: dict[int, int] = field(default_factory=dict)  # object id → mocap index
    ego_mocap: int = 0  # mocap index of the ego, or -1 when the ego has a free joint (``ego_free_joint``)
    ego_qpos_adr: int = -1

    def set_ego(self, position_m, yaw_rad: float = 0.0, pitch_rad: float = 0.0, body_rates_radps=None) -> None:
        """Place the ego (m, rad). ``body_rates_radps`` (3,) sets its angular velocity (free-joint ego only)."""
        quat = yaw_pitch_quat(yaw_rad, pitch_rad)
        if self.ego_qpos_adr >= 0:
            self.data.qpos[self.ego_qpos_adr : self.ego_qpos_adr + 3] = position_m
            self.data.qpos[self.ego_qpos_adr + 3 : self.ego_qpos_adr + 7] = quat
            if body_rates_radps is not None:
                self.data.qvel[3:6] = body_rates_radps  # the ego's free joint is the model's only joint
        else:
            if body_rates_radps is not None:
                raise ValueError("CameraScene.set_ego: body_rates_radps needs build_camera_scene(ego_free_joint=True)")
            self.data.mocap_pos[self.ego_mocap] = position_m
            self.data.mocap_quat[self.ego_mocap] = quat
        mujoco.mj_forward(self.model, self.data)

    def set_intruder(self, object_id: int, position_m) -> None:
        self.data.mocap_pos[self.intruder_mocap[object_id]] = position_m
        mujoco.mj_forward(self.model, self.data)


def build_camera_scene(
    camera: CameraConfig | None = None,
    *,
    intruders: dict[int, tuple[float, float, float]] | None = None,
    texture_px: int = 1024,
    seed: int = 0,
    ground: bool = True,
    structures: bool = True,
    intruder_shape: str = "uav",
    sphere_radius_m: float = 0.3,
    ego_free_joint: bool = False,
) -> CameraScene:
    """Build the camera test/benchmark scene (see the module docstring).

    camera: resolution and hfov for the camera's fovy (default CameraConfig()). intruders: object id → world
    position (m) of a 0.5 m UAV-like intruder (``intruder_shape`` "uav") or of a sphere of ``sphere_radius_m``
    ("sphere", centred on the root body: for projection tests); default one UAV 40 m ahead. ``ground`` and
    ``structures`` False leave only the sky. The ego starts at (0, 0, 20) m, yaw 0; it is a mocap body, or with
    ``ego_free_joint`` a free body (no gravity) whose angular velocity can be set (for motion blur).
    """
    if intruder_shape not in ("uav", "sphere"):
        raise ValueError(f"build_camera_scene: intruder_shape expected 'uav' or 'sphere', found {intruder_shape!r}")
    cfg = camera or CameraConfig()
    if intruders is None:
        intruders = {1: (40.0, 2.0, 21.0)}
    spec = mujoco.MjSpec()
    spec.modelname = "camera_scene"
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    # Clip planes are fractions of stat.extent: fix it so they do not depend on the ground's size.
    spec.stat.extent = 100.0
    spec.visual.map.znear = 0.002  # 0.2 m
    spec.visual.map.zfar = 20.0  # 2 km
    spec.add_texture(
        name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        width=256, height=256, rgb1=[0.55, 0.7, 0.95], rgb2=[0.95, 0.95, 1.0],
    )  # fmt: skip
    spec.add_material(name="matte", specular=0.0, shininess=0.0)
    spec.add_material(name="self_lit_red", rgba=[1.0, 0.0, 0.0, 1.0], emission=1.0, specular=0.0, shininess=0.0)
    wb = spec.worldbody
    wb.add_light(pos=[0, 0, 100], dir=[0.3, 0.2, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                 diffuse=[0.8, 0.8, 0.8], ambient=[0.35, 0.35, 0.35])  # fmt: skip
    if ground:
        tex = spec.add_texture(name="ground", type=mujoco.mjtTexture.mjTEXTURE_2D, width=texture_px,
                               height=texture_px, nchannel=3)  # fmt: skip
        tex.data = _ground_texture_bytes(texture_px, seed)
        # Matte, like real ground (and sim/world.py's): no view-dependent highlight on the background. One tile
        # spans texture_px texels at the world's GROUND_M_PER_PX, as in sim/world.py.
        mat = spec.add_material(name="ground", specular=0.0, shininess=0.0)
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "ground"
        mat.texuniform = True
        mat.texrepeat = [1.0 / (texture_px * GROUND_M_PER_PX)] * 2  # with texuniform: repetitions per metre
        # size[2] is the rendering grid spacing: a fine grid costs several ms per frame on llvmpipe.
        wb.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[400, 400, 20], material="ground")
    if structures:
        rng = np.random.default_rng(seed + 1)
        for i in range(8):
            x, y = 60.0 + 25.0 * i, float(rng.uniform(-40, 40))
            dark = i % 2 == 0
            rgba = [0.1, 0.1, 0.12, 1] if dark else [0.95, 0.92, 0.85, 1]
            wb.add_geom(name=f"building_{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[4, 4, 6 + 4 * (i % 3)],
                        pos=[x, y, 6 + 4 * (i % 3)], rgba=rgba, material="matte")  # fmt: skip
            wb.add_geom(name=f"pole_{i}", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.3, 12],
                        pos=[x - 10, -y, 12], rgba=[0.05, 0.05, 0.05, 1], material="matte")  # fmt: skip
    if ego_free_joint:
        spec.option.gravity = [0.0, 0.0, 0.0]
        ego = wb.add_body(name="ego", pos=[0, 0, 20])
        ego.add_freejoint()
        ego.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0, 0], group=3, mass=1.0)  # group 3: not drawn
    else:
        ego = wb.add_body(name="ego", mocap=True, pos=[0, 0, 20])
    fovy = fovy_from_hfov(cfg.width_px, cfg.height_px, cfg.hfov_deg)
    ego.add_camera(name="ego_cam", fovy=fovy, quat=mat_to_quat(BODY_FROM_MJCAM).tolist())
    ego.add_site(name="imu", size=[0.01, 0.01, 0.01])
    for oid, pos in intruders.items():
        body = wb.add_body(name=f"intruder_{oid}", mocap=True, pos=list(pos))
        if intruder_shape == "sphere":
            # pure, self-lit red: uniform in the image (no shading), so its intensity centroid is its geometric one
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[sphere_radius_m, 0, 0], material="self_lit_red")
            continue
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.08, 0.08, 0.04], rgba=[0.15, 0.15, 0.15, 1])
        arms = body.add_body(name=f"intruder_{oid}_arms")
        for ang in (45, 135):
            q = [np.cos(np.radians(ang) / 2), 0, 0, np.sin(np.radians(ang) / 2)]
            arms.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.18, 0.012, 0.012], quat=q, rgba=[0.2, 0.2, 0.2, 1])
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            arms.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.06, 0.004],
                          pos=[0.125 * sx, 0.125 * sy, 0.02], rgba=[0.6, 0.1, 0.1, 1])  # fmt: skip
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    ids: dict[int, tuple[int, IntruderKind]] = {}
    mocap: dict[int, int] = {}
    for oid in intruders:
        root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"intruder_{oid}")
        mocap[oid] = int(model.body_mocapid[root])
        for b in range(model.nbody):
            a = b
            while a > 0 and a != root:
                a = int(model.body_parentid[a])
            if a == root:
                ids[b] = (oid, IntruderKind.UAV)
    ego_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "ego")
    qpos_adr = int(model.jnt_qposadr[model.body_jntadr[ego_id]]) if ego_free_joint else -1
    return CameraScene(model, data, "ego_cam", ids, mocap, int(model.body_mocapid[ego_id]), qpos_adr)


def benchmark_render(
    width_px: int,
    height_px: int,
    frames: int = 60,
    *,
    repeats: int = 5,
    camera_config: CameraConfig | None = None,
    scene: CameraScene | None = None,
    seed: int = 0,
    clock: str = "wall",
) -> float:
    """Median (over ``repeats`` runs of ``frames`` frames) frames/s of ``EgoCamera.capture`` at W × H.

    Everything a detector frame costs is timed: RGB render, camera model (defaults: ``CameraConfig().model``),
    gray conversion, the segmentation pass and ground truth. The camera yaws 0.2° per frame past a visible
    intruder (so the segmentation window and the true motion are never trivial). ``camera_config`` overrides
    the defaults (its size is replaced by the arguments); ``scene`` renders another scene (e.g. a world's).
    One warm-up frame per run (numba compilation, texture upload) is not timed. ``clock`` "wall" gives frames
    per wall-clock second; "cpu" frames per CPU-second of this process (all its threads, llvmpipe's included):
    the rate on one dedicated core, much less disturbed by other load on a shared machine.
    """
    return benchmark_render_interleaved(width_px, height_px, [camera_config or CameraConfig()], frames,
                                        repeats=repeats, scene=scene, seed=seed, clock=clock)[0]


def benchmark_render_interleaved(
    width_px: int,
    height_px: int,
    camera_configs: list[CameraConfig],
    frames: int = 60,
    *,
    repeats: int = 5,
    scene: CameraScene | None = None,
    seed: int = 0,
    clock: str = "wall",
) -> list[float]:
    """:func:`benchmark_render` for several camera settings at once, one camera each, their runs interleaved
    (run 1 of every setting, then run 2, ...) so that a change of the machine's speed during the measurement hits
    all of them alike: the way to compare settings on a shared machine. Returns the median frames/s per setting,
    in the order given. The settings must share the field of view (one scene serves them all)."""
    timers = {"wall": time.perf_counter, "cpu": time.process_time}
    if clock not in timers:
        raise ValueError(f"benchmark_render: clock expected 'wall' or 'cpu', found {clock!r}")
    timer = timers[clock]
    if frames < 1 or repeats < 1:
        raise ValueError(f"benchmark_render: expected frames >= 1 and repeats >= 1, found {frames}, {repeats}")
    if not camera_configs or len({c.hfov_deg for c in camera_configs}) != 1:
        raise ValueError(f"benchmark_render_interleaved: expected camera settings with one hfov_deg, found "
                         f"{[c.hfov_deg for c in camera_configs]}")  # fmt: skip
    n_frames = frames
    cfgs = [dataclasses.replace(c, width_px=width_px, height_px=height_px) for c in camera_configs]
    own_scene = scene is None
    if own_scene:
        scene = build_camera_scene(cfgs[0], intruders={1: (40.0, 2.0, 21.0), 2: (25.0, -3.0, 19.0)})
    assert scene is not None
    fps: list[list[float]] = [[] for _ in cfgs]
    cameras: list[EgoCamera] = []
    try:
        for cfg in cfgs:
            cameras.append(EgoCamera(scene.model, scene.data, scene.camera_name, cfg, scene.object_ids_by_body,
                                     np.random.default_rng(seed)))  # fmt: skip
        for _ in range(repeats):
            for k, camera in enumerate(cameras):
                if own_scene:
                    scene.set_ego((0.0, 0.0, 20.0), 0.0)
                camera.reset_motion()
                camera.capture(0, 0.0)
                elapsed = 0.0
                for i in range(n_frames):
                    if own_scene:
                        scene.set_ego((0.0, 0.0, 20.0), np.radians(0.2 * (i + 1) - 0.2 * n_frames / 2))
                    t0 = timer()
                    camera.capture(i + 1, (i + 1) / cfgs[k].rate_hz)
                    elapsed += timer() - t0
                fps[k].append(n_frames / elapsed)
    finally:
        for camera in cameras:
            camera.close()
    return [float(statistics.median(f)) for f in fps]
