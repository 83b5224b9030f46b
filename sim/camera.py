"""The ego camera: renders the MuJoCo scene through the camera model and attaches pixel-exact ground truth.

One :class:`EgoCamera` per simulation owns one :class:`sim.gl.OffscreenRenderer` (GL context + ``MjrContext``;
``close()`` is idempotent). Per :meth:`EgoCamera.capture`:

* **Pose.** ``CameraPose(position_m, rotation_world_from_cam)`` with OpenCV camera axes (x right, y down, z along
  the optical axis). MuJoCo cameras have x right, y up and look along -z, so
  ``R_world_from_cv = cam_xmat @ diag(1, -1, -1)``.
* **Intrinsics.** From the MuJoCo camera's vertical field of view ``fovy`` and the image size: square pixels
  (``mjr_render`` derives the frustum's width from the viewport aspect), ``f_y = (H/2) / tan(fovy/2)``,
  ``f_x = f_y``, principal point ``((W-1)/2, (H-1)/2)`` (pixel (0, 0) is the centre of the top-left pixel).
  tests/test_camera.py checks this against where MuJoCo actually draws a point.
* **True background motion.** The principal ray of the previous capture, a point at infinity, is expressed in the
  current camera frame (rotation only) and projected: ``dx_px = u - c_x``, ``dy_px = v - c_y``. A static point at
  (u, v) in the previous frame is at (u + dx, v + dy) now (docs/algorithm.md); yawing left gives dx > 0. Zero for
  the first capture and after :meth:`EgoCamera.reset_motion`.
* **Images.** RGB rendered at ``supersample`` × the frame size (shadows and MSAA only if ``CameraConfig`` asks),
  with its depth buffer when ``CameraConfig.edge_antialiasing`` is on (the default, unless MSAA is): then
  :class:`sim.edge_aa.EdgeAntialiaser` re-mixes the pixels along the geometric edges, and
  :class:`sim.camera_model.CameraModel` applies supersample averaging, PSF, optional motion blur, noise, gain and
  8-bit quantisation; gray = luma of that RGB.
* **Instance ids.** A segmentation pass (MuJoCo ``mjRND_SEGMENT`` colours) at the frame's own resolution, so the
  mask has the final image's geometry (pixel (u, v) is the ray through that pixel's centre). To keep it cheap only
  windows around the intruders are rendered: each intruder's geoms' bounding spheres are projected to a
  conservative pixel rectangle, and the camera frustum is narrowed to exactly those pixels (a pixel-exact crop of
  the full render, occluders included). Pixels outside every window cannot show an intruder and are 0.
* **Ground truth per visible intruder** (``visible_px`` > 0): box = inclusive bounds of its mask pixels, ``area_px``
  = ``visible_px`` = their count, ``range_m`` = distance camera → intruder root body, ``center_px`` = the root
  body's position projected with ``CameraPose.project`` (NaN when it is behind the camera).

**Physics-only frames** (``EgoCamera(..., render=False)``: no renderer and no GL context is ever created; or
``capture(render=False)``): ``gray`` is an empty (0, 0) array, ``rgb`` and ``instance_ids`` are None, and the
ground truth comes from geometry alone (:func:`project_bounding_spheres`): each intruder geom's bounding sphere
(``geom_rbound``) is projected exactly (the tangent planes through the camera centre give the sphere's image
extent in u and in v), the box is the pixels whose centres lie in the union of those extents (for an object
narrower than a pixel: the pixel nearest its centre), clipped to the image; ``visible_px`` = ``area_px`` = the
number of pixel centres inside the union of the spheres' projected ellipses (axis-aligned ellipses inscribed in
each sphere's extent, semi-axes of at least half a pixel; counted on a grid of at most ``VISIBLE_GRID_PX`` points
per object, each point weighted by the pixels it stands for, so the count of a large object is an estimate to a
few per cent). An object is listed when ``visible_px`` > 0, as a rendered one is when its mask has a pixel. Occlusion by terrain, structures or other intruders is ignored, and the bounding spheres over-cover thin
parts (arms, blades, wings count as their bounding discs), so boxes are upper bounds of the rendered ones.
``range_m`` and ``center_px`` are as for rendered frames.
"""

from __future__ import annotations

import sim.gl  # noqa: F401  (first: sets MUJOCO_GL before mujoco is imported, see sim/gl.py)

# isort: split
import math

import mujoco
import numba
import numpy as np

from detector.geometry import fovy_from_hfov, hfov_from_fovy, matrix_from_quat_wxyz
from detector.types import (
    ZERO_MOTION,
    Box,
    CameraFrame,
    CameraIntrinsics,
    CameraPose,
    FrameMotion,
    GroundTruthObject,
    IntruderKind,
)
from scenarios.schema import CameraConfig
from sim.camera_model import CameraModel, to_gray
from sim.edge_aa import EdgeAntialiaser
from sim.gl import OffscreenRenderer, PixelRect

#: MuJoCo camera axes (x right, y up, looking along -z) → OpenCV camera axes (x right, y down, z forward).
MJ_TO_CV = np.diag([1.0, -1.0, -1.0])
#: Pixels added around each intruder's projected bounds before the segmentation pass (rounding, rasterisation).
WINDOW_MARGIN_PX = 2
#: Extra pixels the segmentation pass may render to save one render pass when merging two windows.
WINDOW_MERGE_SLACK_PX = 16384
#: Tolerance on CameraConfig.hfov_deg against the MuJoCo camera's fovy.
HFOV_TOLERANCE_DEG = 0.05
#: Physics-only frames: at most this many grid points per object when counting its projected area.
VISIBLE_GRID_PX = 1024


def project_bounding_spheres(
    centres_cam_m: np.ndarray, radii_m: np.ndarray, intrinsics: CameraIntrinsics, znear_m: float
) -> tuple[Box, int] | None:
    """Ground-truth box and projected area of one object made of spheres, without rendering.

    ``centres_cam_m`` (n, 3): sphere centres in the camera frame (OpenCV axes, m); ``radii_m`` (n,). Returns
    (box, visible_px) or None when no pixel centre of the image lies in the union of the projections (behind the
    camera, outside the image, or too small to cover a pixel centre; see the module docstring). A sphere that
    reaches the near plane ``znear_m`` covers the whole image.
    """
    w, h = intrinsics.width_px, intrinsics.height_px
    c = np.ascontiguousarray(centres_cam_m, dtype=np.float64).reshape(-1, 3)
    r = np.ascontiguousarray(radii_m, dtype=np.float64).reshape(-1)
    found, x0, y0, x1, y1, visible = _project_spheres(c, r, intrinsics.fx_px, intrinsics.fy_px, intrinsics.cx_px,
                                                      intrinsics.cy_px, w, h, znear_m, VISIBLE_GRID_PX)
    if not found:
        return None
    return Box(int(x0), int(y0), int(x1), int(y1), int(visible)), int(visible)


@numba.njit(cache=True, nogil=True)
def _project_spheres(c, r, fx, fy, cx, cy, w, h, znear, grid_max):  # pragma: no cover - numba
    """Kernel of project_bounding_spheres: (found, x0, y0, x1, y1, visible_px)."""
    n = c.shape[0]
    u0 = np.empty(n)
    u1 = np.empty(n)
    v0 = np.empty(n)
    v1 = np.empty(n)
    m = 0
    for k in range(n):
        if c[k, 2] + r[k] <= znear:
            continue  # wholly behind the near plane
        if c[k, 2] - r[k] <= znear:
            return True, 0, 0, w - 1, h - 1, w * h  # crosses the near plane: its projection is unbounded
        # tangent planes through the camera's y (x) axis: the sphere spans atan2(x, z) ± asin(r / |(x, z)|)
        ax = math.atan2(c[k, 0], c[k, 2])
        bx = math.asin(min(r[k] / math.sqrt(c[k, 0] ** 2 + c[k, 2] ** 2), 1.0))
        ay = math.atan2(c[k, 1], c[k, 2])
        by = math.asin(min(r[k] / math.sqrt(c[k, 1] ** 2 + c[k, 2] ** 2), 1.0))
        u0[m] = cx + fx * math.tan(ax - bx)
        u1[m] = cx + fx * math.tan(ax + bx)
        v0[m] = cy + fy * math.tan(ay - by)
        v1[m] = cy + fy * math.tan(ay + by)
        m += 1
    if m == 0:
        return False, 0, 0, 0, 0, 0
    x0 = math.ceil(u0[:m].min())
    x1 = math.floor(u1[:m].max())
    y0 = math.ceil(v0[:m].min())
    y1 = math.floor(v1[:m].max())
    if x1 < x0 or y1 < y0:  # narrower than a pixel: the pixel nearest the centre of its largest sphere
        best, kb = -1.0, 0
        for k in range(m):
            size = (u1[k] - u0[k]) + (v1[k] - v0[k])
            if size > best:
                best, kb = size, k
        xc = math.floor(0.5 * (u0[kb] + u1[kb]) + 0.5)
        yc = math.floor(0.5 * (v0[kb] + v1[kb]) + 0.5)
        x0, x1, y0, y1 = min(x0, xc), max(x1, xc), min(y0, yc), max(y1, yc)
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w - 1), min(y1, h - 1)
    if x1 < x0 or y1 < y0:
        return False, 0, 0, 0, 0, 0
    nx, ny = x1 - x0 + 1, y1 - y0 + 1
    step = max(int(math.ceil(math.sqrt(nx * ny / grid_max))), 1)
    count = 0
    for y in range(y0, y1 + 1, step):
        for x in range(x0, x1 + 1, step):
            for k in range(m):
                # ellipse inscribed in the sphere's extent, semi-axes of at least half a pixel (sub-pixel parts
                # still cover the pixel centre they sit on)
                du = (x - 0.5 * (u0[k] + u1[k])) / max(0.5 * (u1[k] - u0[k]), 0.5)
                dv = (y - 0.5 * (v0[k] + v1[k])) / max(0.5 * (v1[k] - v0[k]), 0.5)
                if du * du + dv * dv <= 1.0:
                    count += 1
                    break
    if count == 0:
        return False, 0, 0, 0, 0, 0
    return True, x0, y0, x1, y1, min(count * step * step, nx * ny)


def intrinsics_from_fovy(width_px: int, height_px: int, fovy_deg: float) -> CameraIntrinsics:
    """Pinhole intrinsics of a MuJoCo camera with vertical field of view ``fovy_deg`` rendering W × H pixels."""
    if not (0.0 < fovy_deg < 180.0):
        raise ValueError(f"intrinsics_from_fovy: expected 0 < fovy_deg < 180, found {fovy_deg!r}")
    fy = (height_px / 2.0) / math.tan(math.radians(fovy_deg) / 2.0)
    return CameraIntrinsics(int(width_px), int(height_px), fy, fy, (width_px - 1) / 2.0, (height_px - 1) / 2.0)


def line_of_sight_world(intrinsics: CameraIntrinsics, rotation_cam_from_body: np.ndarray, quat_wxyz: np.ndarray,
                        u_px: float, v_px: float) -> np.ndarray:
    """Unit line of sight (3,), world frame, through pixel (u_px, v_px): ``R_world_from_body(quat_wxyz) @
    rotation_cam_from_body.T @ intrinsics.pixel_to_ray_cam(u_px, v_px)``. ``quat_wxyz``: body attitude (w, x, y,
    z, body→world); ``rotation_cam_from_body`` (3, 3): camera axes (OpenCV) as rows in body coordinates."""
    ray = matrix_from_quat_wxyz(quat_wxyz) @ (np.asarray(rotation_cam_from_body, float).T @ intrinsics.pixel_to_ray_cam(u_px, v_px))
    return ray / np.linalg.norm(ray)


def true_motion(
    rotation_prev_world_from_cam: np.ndarray, rotation_world_from_cam: np.ndarray, intrinsics: CameraIntrinsics
) -> FrameMotion:
    """Background motion from a camera rotation: the previous principal ray, projected into the current camera, and
    the rotation's homography (``FrameMotion.from_rotation``).

    Both rotations are world←camera, OpenCV axes, (3, 3). Raises ValueError if the camera turned by 90° or more
    (the previous optical axis is then behind the camera and no shift is defined).
    """
    try:
        return FrameMotion.from_rotation(rotation_prev_world_from_cam.T @ rotation_world_from_cam, intrinsics)
    except ValueError as e:
        raise ValueError(f"true_motion: {e} (call EgoCamera.reset_motion() after teleporting the camera)") from None


@numba.njit(cache=True, nogil=True)
def _decode_window(buf, lut, object_ids, x0, y0, ids, stats):  # pragma: no cover - numba
    """Decode a bottom-up (h, w, 3) segmentation window into ``ids`` and accumulate per-object pixel statistics.

    colour = segid + 1 (r + 256 g + 65536 b); lut[colour] = compact object index (0 = not an intruder);
    stats[k] = (count, x_min, y_min, x_max, y_max).
    """
    h, w = buf.shape[0], buf.shape[1]
    n = lut.shape[0]
    for yy in range(h):
        row = h - 1 - yy
        y = y0 + yy
        for xx in range(w):
            colour = np.int64(buf[row, xx, 0]) | (np.int64(buf[row, xx, 1]) << 8) | (np.int64(buf[row, xx, 2]) << 16)
            if colour == 0 or colour >= n:
                continue
            k = lut[colour]
            if k == 0:
                continue
            x = x0 + xx
            ids[y, x] = object_ids[k]
            stats[k, 0] += 1
            if x < stats[k, 1]:
                stats[k, 1] = x
            if y < stats[k, 2]:
                stats[k, 2] = y
            if x > stats[k, 3]:
                stats[k, 3] = x
            if y > stats[k, 4]:
                stats[k, 4] = y


def _merge_windows(rects: list[list[int]], slack_px: int = 0) -> list[list[int]]:
    """Merge inclusive rectangles [x0, y0, x1, y1] that overlap, or whose bounding rectangle has at most
    ``slack_px`` more pixels than the two together, until no pair qualifies. Overlapping windows must merge (each
    pixel is decoded once); the slack trades a few extra pixels for one render pass less (~0.5 ms each)."""

    def area(r: list[int]) -> int:
        return (r[2] - r[0] + 1) * (r[3] - r[1] + 1)

    rects = [r[:] for r in rects]
    merged = True
    while merged and len(rects) > 1:
        merged = False
        for i in range(len(rects)):
            for j in range(i + 1, len(rects)):
                a, b = rects[i], rects[j]
                union = [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])]
                overlap = not (a[2] < b[0] or b[2] < a[0] or a[3] < b[1] or b[3] < a[1])
                if overlap or area(union) - area(a) - area(b) <= slack_px:
                    rects[i] = union
                    del rects[j]
                    merged = True
                    break
            if merged:
                break
    return rects


class EgoCamera:
    """The ego camera of the contract (docs/contracts/sim_api.md); see the module docstring for what it computes.

    model, data: the world. camera_name: the MuJoCo camera ("ego_cam"). config: resolution, field of view (must
    agree with the camera's fovy), shadows/MSAA and the camera model. object_ids_by_body: MuJoCo body id (intruder
    root and every descendant) → (object id >= 1, kind). rng: seeds the sensor noise. render=False: physics-only
    frames (module docstring); no renderer is created, and ``capture`` always gives geometric ground truth.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        camera_name: str,
        config: CameraConfig,
        object_ids_by_body: dict[int, tuple[int, IntruderKind]],
        rng: np.random.Generator,
        *,
        render: bool = True,
    ) -> None:
        self.model = model
        self.data = data
        self.config = config
        cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name)
        if cam_id < 0:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
            raise ValueError(f"EgoCamera: expected a camera named {camera_name!r} in the model, found {names}")
        self.camera_id = cam_id
        # views of the camera's pose in MjData (its arrays are allocated once; mj_resetData keeps them)
        self._cam_xmat = data.cam_xmat[cam_id].reshape(3, 3)
        self._cam_xpos = data.cam_xpos[cam_id]
        if np.any(model.cam_sensorsize[cam_id] > 0):
            raise ValueError(
                f"EgoCamera: camera {camera_name!r} is defined by sensorsize/focal; expected a fovy camera "
                f"(sensorsize found {model.cam_sensorsize[cam_id].tolist()})"
            )
        w, h = int(config.width_px), int(config.height_px)
        if w < 2 or h < 2:
            raise ValueError(f"EgoCamera: expected an image of at least 2x2 pixels, found {w}x{h}")
        fovy = float(model.cam_fovy[cam_id])
        hfov = hfov_from_fovy(w, h, fovy)
        if abs(hfov - config.hfov_deg) > HFOV_TOLERANCE_DEG:
            raise ValueError(
                f"EgoCamera: camera {camera_name!r} has fovy {fovy:.4f}° = hfov {hfov:.4f}° at {w}x{h}; expected "
                f"CameraConfig.hfov_deg {config.hfov_deg!r} (set fovy = {fovy_from_hfov(w, h, config.hfov_deg):.6f})"
            )
        self.intrinsics = intrinsics_from_fovy(w, h, fovy)
        self.camera_model = CameraModel(config.model, w, h, rng)
        self._znear_m = float(model.vis.map.znear * model.stat.extent)

        # Intruders: compact index k = 1..M per object id (sorted); geom → k; root body per object.
        object_ids = sorted({oid for oid, _ in object_ids_by_body.values()})
        for oid in object_ids:
            if not isinstance(oid, (int, np.integer)) or oid < 1:
                raise ValueError(f"EgoCamera: object ids must be integers >= 1, found {oid!r}")
        index_of = {oid: k + 1 for k, oid in enumerate(object_ids)}
        self._object_ids = np.array([0, *object_ids], np.int32)
        self._kinds: list[IntruderKind | None] = [None] * (len(object_ids) + 1)
        body_of_k: list[list[int]] = [[] for _ in range(len(object_ids) + 1)]
        for body, (oid, kind) in object_ids_by_body.items():
            if not 0 <= body < model.nbody:
                raise ValueError(f"EgoCamera: object_ids_by_body has body id {body}, expected 0..{model.nbody - 1}")
            k = index_of[oid]
            self._kinds[k] = IntruderKind(kind)
            body_of_k[k].append(int(body))
        self._root_body = np.zeros(len(object_ids) + 1, np.int64)
        for k in range(1, len(object_ids) + 1):
            bodies = set(body_of_k[k])
            roots = [b for b in bodies if int(model.body_parentid[b]) not in bodies]
            if len(roots) != 1:
                raise ValueError(
                    f"EgoCamera: object {object_ids[k - 1]} expected one root body among {sorted(bodies)}, "
                    f"found {sorted(roots)}"
                )
            self._root_body[k] = roots[0]
        self._geom_object = np.zeros(model.ngeom, np.int32)
        for g in range(model.ngeom):
            entry = object_ids_by_body.get(int(model.geom_bodyid[g]))
            if entry is not None:
                self._geom_object[g] = index_of[entry[0]]
        self._object_geoms = [np.flatnonzero(self._geom_object == k) for k in range(len(object_ids) + 1)]
        # the geoms' bounding-sphere radii per object (model constants), C-contiguous for _project_spheres
        self._object_rbound = [np.ascontiguousarray(model.geom_rbound[g], dtype=np.float64)
                               for g in self._object_geoms]
        self._prev_rotation: np.ndarray | None = None
        # Camera axes (OpenCV) as rows in the coordinates of the body the camera is mounted on.
        q = model.cam_quat[cam_id]
        body_from_mj = np.empty(9)
        mujoco.mju_quat2Mat(body_from_mj, q)
        self.rotation_cam_from_body = (body_from_mj.reshape(3, 3) @ MJ_TO_CV).T
        self.rotation_cam_from_body.setflags(write=False)
        self.renders = bool(render)
        self._renderer: OffscreenRenderer | None = None
        self._closed = False
        self._edge_aa: EdgeAntialiaser | None = None
        if not self.renders:
            return
        # Last: a GL context is only created once every argument has been checked.
        rw, rh = self.camera_model.render_size_px
        self._renderer = OffscreenRenderer(
            model, max(rw, w), max(rh, h), multisample=config.multisample, shadows=config.shadows,
            min_focal_px=self.intrinsics.fx_px * self.camera_model.supersample,
        )  # fmt: skip
        self._raw = np.empty((rh, rw, 3), np.uint8)
        # Analytic edge anti-aliasing (sim/edge_aa.py): the render goes to _rendered (+ its depth), the re-mixed
        # image to _raw. MSAA already resolves coverage, so the two are not combined.
        if config.edge_antialiasing and not config.multisample:
            self._edge_aa = EdgeAntialiaser(model, self._renderer.option.geomgroup)
            self._rendered = np.empty_like(self._raw)
            self._depth = np.empty((rh, rw), np.float32)
            self._render_intrinsics = intrinsics_from_fovy(rw, rh, fovy)

    # ------------------------------------------------------------------ geometry
    def pose(self) -> CameraPose:
        """The camera's current pose (OpenCV axes) from ``data`` (valid after mj_forward / mj_step)."""
        rot = self._cam_xmat @ MJ_TO_CV
        return CameraPose(self._cam_xpos.copy(), rot)

    def angular_velocity_cam_radps(self) -> np.ndarray:
        """Camera angular velocity (rad/s, (3,)) in OpenCV camera axes."""
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_CAMERA, self.camera_id, vel, 1)
        return MJ_TO_CV @ vel[:3]

    def reset_motion(self) -> None:
        """Forget the previous capture's rotation: the next frame's true_motion is (0, 0)."""
        self._prev_rotation = None

    def reset(self, rng: np.random.Generator) -> None:
        """Start a new run on the same renderer: the sensor noise restarts from ``rng`` and the next frame's
        true_motion is (0, 0), as for a new camera."""
        self.camera_model = CameraModel(self.config.model, self.intrinsics.width_px, self.intrinsics.height_px, rng)
        self._prev_rotation = None

    def _geometric_objects(self, pose: CameraPose) -> tuple[GroundTruthObject, ...]:
        """Ground truth from geometry alone (module docstring, physics-only frames), object-id order."""
        out = []
        geom_xpos, position, rotation = self.data.geom_xpos, pose.position_m, pose.rotation_world_from_cam
        for k in range(1, len(self._object_ids)):
            geoms = self._object_geoms[k]
            if geoms.size == 0:
                continue
            centres = (geom_xpos[geoms] - position) @ rotation
            found = project_bounding_spheres(centres, self._object_rbound[k], self.intrinsics, self._znear_m)
            if found is not None:
                box, visible = found
                out.append(self._ground_truth(k, pose, box, visible))
        return tuple(out)

    def _object_windows(self, pose: CameraPose) -> list[tuple[int, list[int]]]:
        """Conservative inclusive pixel rectangles [x0, y0, x1, y1] of each intruder, clipped to the image."""
        w, h = self.intrinsics.width_px, self.intrinsics.height_px
        k_mat = self.intrinsics.matrix()
        full = [0, 0, w - 1, h - 1]
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        out = []
        for k in range(1, len(self._object_ids)):
            geoms = self._object_geoms[k]
            if geoms.size == 0:
                continue
            centres = (self.data.geom_xpos[geoms] - pose.position_m) @ pose.rotation_world_from_cam  # camera frame
            radii = self.model.geom_rbound[geoms]
            in_front = centres[:, 2] + radii > self._znear_m
            if not np.any(in_front):
                continue
            centres, radii = centres[in_front], radii[in_front]
            if np.any(centres[:, 2] - radii <= self._znear_m):
                rect = full  # a sphere crosses the near plane: its projection is unbounded
            else:
                pts = (centres[:, None, :] + radii[:, None, None] * corners[None]).reshape(-1, 3)
                uvw = pts @ k_mat.T
                u = uvw[:, 0] / uvw[:, 2]
                v = uvw[:, 1] / uvw[:, 2]
                rect = [
                    math.floor(u.min()) - WINDOW_MARGIN_PX,
                    math.floor(v.min()) - WINDOW_MARGIN_PX,
                    math.ceil(u.max()) + WINDOW_MARGIN_PX,
                    math.ceil(v.max()) + WINDOW_MARGIN_PX,
                ]
            rect = [max(rect[0], 0), max(rect[1], 0), min(rect[2], w - 1), min(rect[3], h - 1)]
            if rect[0] <= rect[2] and rect[1] <= rect[3]:
                out.append((k, rect))
        return out

    def _segment(self, windows: list[tuple[int, list[int]]]) -> tuple[np.ndarray, np.ndarray]:
        """Render the segmentation windows; return (ids (H, W) int32, stats (M+1, 5) int64)."""
        w, h = self.intrinsics.width_px, self.intrinsics.height_px
        ids = np.zeros((h, w), np.int32)
        stats = np.zeros((len(self._object_ids), 5), np.int64)
        stats[:, 1:3] = np.iinfo(np.int64).max
        stats[:, 3:5] = -1
        if not windows:
            return ids, stats
        scene = self._renderer.scene
        lut = np.zeros(scene.ngeom + 1, np.int32)
        geom_obj = mujoco.mjtObj.mjOBJ_GEOM
        for g in scene.geoms[: scene.ngeom]:
            if g.objtype == geom_obj and g.segid >= 0:
                lut[g.segid + 1] = self._geom_object[g.objid]
        for x0, y0, x1, y1 in _merge_windows([r for _, r in windows], WINDOW_MERGE_SLACK_PX):
            win = PixelRect(x0, y0, x1 - x0 + 1, y1 - y0 + 1)
            buf = np.empty((win.height, win.width, 3), np.uint8)
            self._renderer.render_segment_window(win, w, h, buf)
            _decode_window(buf, lut, self._object_ids, x0, y0, ids, stats)
        return ids, stats

    # ------------------------------------------------------------------ capture
    def capture(self, index: int, t_s: float, render: bool = True) -> CameraFrame:
        """Capture frame ``index`` at time ``t_s`` (s) from the current ``data`` (see module docstring).
        ``render=False``, or a camera built with ``render=False``: a physics-only frame."""
        if self._closed:
            raise RuntimeError("EgoCamera.capture: the camera is closed")
        pose = self.pose()
        motion = (
            ZERO_MOTION
            if self._prev_rotation is None
            else true_motion(self._prev_rotation, pose.rotation_world_from_cam, self.intrinsics)
        )
        self._prev_rotation = pose.rotation_world_from_cam.copy()
        if not render or self._renderer is None:
            return CameraFrame(
                index=index, t_s=float(t_s), gray=np.empty((0, 0), np.uint8), objects=self._geometric_objects(pose),
                intrinsics=self.intrinsics, pose=pose, true_motion=motion,
            )  # fmt: skip
        windows = self._object_windows(pose)
        self._renderer.update_scene(self.data, self.camera_id)
        if self._edge_aa is None:
            self._renderer.render_rgb(self._raw)
        else:
            self._renderer.render_rgb(self._rendered, self._depth)
            k = self._render_intrinsics
            self._edge_aa.apply(self._rendered, self._depth, self._raw, self.data, pose.position_m,
                                pose.rotation_world_from_cam, k.fx_px, k.fy_px, k.cx_px, k.cy_px)  # fmt: skip
        blur_px = (0.0, 0.0)
        if self.config.model.motion_blur:
            omega = self.angular_velocity_cam_radps()
            t_exp = self.config.model.exposure_s
            blur_px = (-self.intrinsics.fx_px * omega[1] * t_exp, self.intrinsics.fy_px * omega[0] * t_exp)
        rgb = self.camera_model.apply(self._raw, flip_rows=True, blur_px=blur_px)
        gray = to_gray(rgb)
        ids, stats = self._segment(windows)
        objects = []
        for k in range(1, len(self._object_ids)):
            count = int(stats[k, 0])
            if count > 0:
                box = Box(int(stats[k, 1]), int(stats[k, 2]), int(stats[k, 3]), int(stats[k, 4]), count)
                objects.append(self._ground_truth(k, pose, box, count))
        return CameraFrame(
            index=index, t_s=float(t_s), gray=gray, rgb=rgb, instance_ids=ids, objects=tuple(objects),
            intrinsics=self.intrinsics, pose=pose, true_motion=motion,
        )  # fmt: skip

    def _ground_truth(self, k: int, pose: CameraPose, box: Box, visible_px: int) -> GroundTruthObject:
        root = self.data.xpos[self._root_body[k]]
        u, v, _ = pose.project(self.intrinsics, root)
        d = root - pose.position_m
        kind = self._kinds[k]
        assert kind is not None
        return GroundTruthObject(
            object_id=int(self._object_ids[k]),
            kind=kind,
            box=box,
            range_m=math.sqrt(float(d.dot(d))),  # np.linalg.norm's formula for a vector, without its call cost
            center_px=(u, v),
            visible_px=int(visible_px),
        )

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Free the renderer (idempotent)."""
        self._closed = True
        if self._renderer is not None:
            self._renderer.close()

    def __enter__(self) -> EgoCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def benchmark_render(width_px: int, height_px: int, frames: int = 60, *, repeats: int = 5, **kwargs) -> float:
    """Median frames/s of a detector-camera frame at W × H; see :func:`sim.render_bench.benchmark_render`."""
    # lazy: sim.render_bench imports this module
    from sim.render_bench import benchmark_render as _benchmark_render

    return _benchmark_render(width_px, height_px, frames, repeats=repeats, **kwargs)
