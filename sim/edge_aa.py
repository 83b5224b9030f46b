"""Analytic anti-aliasing of geometric edges: a post-process on the rasterised frame, before the camera model.

Why: the rasteriser samples each pixel at its centre, so the outline of a building, a pole or the ground's far
edge jumps by a whole pixel when the camera turns by a fraction of one, and a background subtractor reports the
jump as motion (textures are mipmapped and do not jump). 4× MSAA fixes it at a large cost on llvmpipe. This
module fixes most of it for a small part of the frame time, in the spirit of geometric post-process anti-aliasing
(GPAA): the scene's geometry is known exactly, so each edge's sub-pixel position is computed instead of sampled,
and the pixels that straddle it are re-mixed by the area the edge really gives each.

Method, per frame (one numba kernel builds the segments, one re-mixes the pixels):

1. **Edges.** For every drawn geom (visible geom group, not fully transparent) of a handled type, inside the view
   frustum (bounding sphere), 3-D segments that contain its outline seen from the camera, in OpenCV camera axes:
   box: the edges of the faces that look at the camera (a back edge is hidden by the box itself), less the edges
   of a static box that lie inside another static box (a building's top edges under its roof slab: hidden, and
   too close to the roof's edge for the depth test); plane: the 4 edges of its rectangle; cylinder: the two
   silhouette generators (tangent to the side from the camera) and the rim segments next to a cap or side that
   looks at the camera, ``RIM_SEGMENTS`` per rim; sphere and ellipsoid: the silhouette (the circle of tangency
   after the geom's affine map to the unit sphere) as an ``OUTLINE_SEGMENTS``-gon. Capsules and meshes are not
   handled (the scenario worlds use them only on intruders' small parts).
2. **Projection.** Segments are clipped to z >= ``NEAR_CLIP_FACTOR`` × znear and projected with the intrinsics
   of the render (pixel (0, 0) is the centre of the top-left pixel).
3. **Re-mix.** A segment that runs more across than down is walked column by column (else row by row, the same
   transposed). At column x it crosses the image at v_e; pixel centres (x, a) and (x, a + 1), a = floor(v_e),
   lie on either side, at fraction f = v_e - a. The rasteriser gave each the colour of the side its centre is on;
   a box filter gives the pixel the edge passes through (a when f < 0.5, else a + 1) a share w = 0.5 - f
   (resp. f - 0.5) of the other side. So that pixel moves towards its neighbour by w:
   ``out[p] += w · (raw[q] - raw[p])``. As the edge slides over a pixel centre the raster colours swap and w
   reaches 0.5 from both sides, so the result is continuous in the edge's position. Updates add up, so both
   edges of a thin pole take their share of a pixel; but a pixel takes at most one share from each of its four
   neighbours, because the two edges of a face seen edge-on (a thin plate, a box top at the camera's height)
   project onto one line. **Approximate outlines** (spheres and ellipsoids that look at least
   ``APPROXIMATE_MIN_RADIUS_PX`` in radius) differ from the raster's, an inscribed polyhedron inside the true
   surface by up to about 1 % of the radius: using the raster's own two colours there would jump where the
   raster's outline crosses a centre. Both straddling pixels are instead rewritten from the analytic coverage and
   the colours one pixel further out on each side (a - 1 and a + 2).
4. **Visibility.** The edge's camera depth z_e at that column (1/z is linear along the projected segment) is
   compared with the depth buffer (read with the colour, standard OpenGL depth, linearised here): the edge is
   seen only if the nearer of the two pixels (of the four, for approximate outlines) is within
   ``DEPTH_TOLERANCE`` × z_e of it, that is on the edge's own surface. An edge behind a nearer object has both
   pixels nearer; a sliver narrower than a pixel has both farther; both are left alone.

Limits: objects and slivers narrower than about a pixel still appear and vanish with the raster (no pixel of
theirs to re-mix: most of the flicker left); where two edges meet (a corner) the mix is approximate. The flicker
left and the cost per frame are tabled in docs/rendering.md (tests/test_camera_model.py and tests/test_edge_aa.py
print the flicker).
"""

from __future__ import annotations

import sim.gl  # noqa: F401  (first: sets MUJOCO_GL before mujoco is imported, see sim/gl.py)

# isort: split
import math

import mujoco
import numba
import numpy as np

#: Polygon sides used for a cylinder's rims.
RIM_SEGMENTS = 32
#: Polygon sides used for a sphere's or ellipsoid's silhouette.
OUTLINE_SEGMENTS = 48
#: An edge is visible where the nearer of its two straddling pixels is within this fraction of the edge's depth.
#: Wide, because a face seen at a grazing angle (a box top just below the camera's height) changes depth by several
#: percent within the one pixel next to its edge (3 % missed such edges: 0.40 % instead of 0.31 % of the bench
#: scene's edge pixels over T). Taking a hidden edge for a visible one is mostly harmless: both straddling pixels
#: then show the occluder, so they have one colour to mix.
DEPTH_TOLERANCE = 0.10
#: Ellipsoids and spheres that look smaller than this radius (pixels) have their outline treated as exact: the
#: inscribed polyhedron is then within a few hundredths of a pixel of it, and the wider re-mix of approximate
#: outlines (which reads one pixel further out) would erase a small bird's body.
APPROXIMATE_MIN_RADIUS_PX = 4.0
#: Segments are clipped a little in front of the near clipping plane (avoids huge projected coordinates).
NEAR_CLIP_FACTOR = 1.5

_G = mujoco.mjtGeom
#: Geom kinds of the segment kernel.
_BOX, _PLANE, _CYLINDER, _ELLIPSOID = 0, 1, 2, 3
#: Segment kinds (``EdgeAntialiaser.outline_segments``): an exact edge of the rendered geometry (a box's or a
#: plane's edge, a cylinder's rim or silhouette generator), or an outline that only approximates the rendered one (a
#: sphere's or ellipsoid's silhouette; MuJoCo draws an inscribed polyhedron).
EDGE, APPROXIMATE_OUTLINE = 0, 1
_BOX_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)  # (8, 3)
#: The 12 edges of a box as pairs of corner indices into _BOX_SIGNS (corners differing in one sign).
_BOX_EDGES = np.array([(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1], np.int64)


class EdgeAntialiaser:
    """Finds the drawn geoms whose edges it handles (once per model) and re-mixes the pixels along their
    outlines each frame (see the module docstring).

    model: the world. geomgroup: the renderer's ``MjvOption.geomgroup`` (which geom groups are drawn).
    """

    def __init__(self, model: mujoco.MjModel, geomgroup: np.ndarray) -> None:
        self.model = model
        groups = np.clip(model.geom_group, 0, len(geomgroup) - 1)
        drawn = np.asarray(geomgroup, bool)[groups] & (model.geom_rgba[:, 3] > 0)
        has_mat = model.geom_matid >= 0
        if np.any(has_mat):
            drawn[has_mat] &= model.mat_rgba[model.geom_matid[has_mat], 3] > 0
        types, size = model.geom_type, model.geom_size
        kind = np.full(model.ngeom, -1, np.int64)
        kind[types == _G.mjGEOM_BOX] = _BOX
        kind[(types == _G.mjGEOM_PLANE) & (size[:, 0] > 0) & (size[:, 1] > 0)] = _PLANE  # infinite: no edges
        kind[types == _G.mjGEOM_CYLINDER] = _CYLINDER
        kind[(types == _G.mjGEOM_ELLIPSOID) | (types == _G.mjGEOM_SPHERE)] = _ELLIPSOID
        kind[~drawn] = -1
        self._geoms = np.flatnonzero(kind >= 0).astype(np.int64)
        self._kinds = kind[self._geoms]
        semi = size[self._geoms].astype(float)
        sphere = types[self._geoms] == _G.mjGEOM_SPHERE
        semi[sphere, 1:] = semi[sphere, :1]  # a sphere's size is its radius alone
        self._size = np.ascontiguousarray(semi)
        self._rbound = np.ascontiguousarray(model.geom_rbound[self._geoms], dtype=float)
        phi = 2.0 * math.pi * np.arange(RIM_SEGMENTS) / RIM_SEGMENTS
        self._rim = np.ascontiguousarray(np.stack([np.cos(phi), np.sin(phi)], axis=-1))  # (R, 2)
        phi = 2.0 * math.pi * np.arange(OUTLINE_SEGMENTS) / OUTLINE_SEGMENTS
        self._outline = np.ascontiguousarray(np.stack([np.cos(phi), np.sin(phi)], axis=-1))  # (O, 2)
        per_kind = np.array([len(_BOX_EDGES), 4, 2 * RIM_SEGMENTS + 2, OUTLINE_SEGMENTS])
        self._capacity = int(per_kind[self._kinds].sum()) if self._geoms.size else 0
        self._segs = np.empty((self._capacity, 6))
        self._edge_kind = np.empty(self._capacity, np.int8)
        self._taken = np.zeros((0, 0), np.uint8)  # per pixel: which neighbours it has taken a share from
        self._enclosed = self._enclosed_box_edges()
        self.znear_m = float(model.vis.map.znear * model.stat.extent)
        self.zfar_m = float(model.vis.map.zfar * model.stat.extent)

    @property
    def geom_count(self) -> int:
        """How many geoms have their edges anti-aliased."""
        return int(self._geoms.size)

    def _enclosed_box_edges(self) -> np.ndarray:
        """(handled geoms, 12) bool: edges of a static box that lie inside or on another static box (a building's
        top edges under its roof slab): never visible, and too close to a visible edge for the depth test."""
        model = self.model
        enclosed = np.zeros((self._geoms.size, len(_BOX_EDGES)), np.bool_)
        idx = np.flatnonzero((self._kinds == _BOX) & (model.geom_bodyid[self._geoms] == 0))  # world-body boxes
        if idx.size < 2:
            return enclosed
        g = self._geoms[idx]
        rot = np.zeros((g.size, 9))
        for n, gid in enumerate(g):  # world-body geoms: geom_pos / geom_quat are world poses
            mujoco.mju_quat2Mat(rot[n], model.geom_quat[gid])
        rot = rot.reshape(-1, 3, 3)
        size, centre = model.geom_size[g], model.geom_pos[g]
        corners = centre[:, None, :] + np.einsum("gij,gkj->gki", rot, _BOX_SIGNS[None] * size[:, None, :])
        ends = corners[:, _BOX_EDGES]  # (S, 12, 2, 3)
        t = np.array([0.1, 0.5, 0.9])[None, None, :, None]
        pts = ends[:, :, None, 0, :] * (1.0 - t) + ends[:, :, None, 1, :] * t  # (S, 12, 3, 3)
        tol = 1e-6 * (1.0 + np.abs(size).max())
        for h in range(g.size):
            local = np.einsum("ji,sepj->sepi", rot[h], pts - centre[h])
            inside = np.all(np.abs(local) <= size[h] + tol, axis=(2, 3))  # (S, 12)
            inside[h] = False  # a box's own edges are on its surface
            enclosed[idx] |= inside
        return enclosed

    def outline_segments(self, data: mujoco.MjData, camera_position_m: np.ndarray,
                         rotation_world_from_cam: np.ndarray, tan_half_x: float = math.inf,
                         tan_half_y: float = math.inf, focal_px: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
        """Segments containing every handled geom's outline seen from the camera, in OpenCV camera axes (m):
        (N, 2, 3), and their kinds (N,) int8: ``EDGE`` or ``APPROXIMATE_OUTLINE``.

        Geoms whose bounding sphere is outside the frustum of half-angle tangents ``tan_half_x`` (across) and
        ``tan_half_y`` (down) are skipped. Back edges of boxes, rim segments a cylinder hides and box edges
        enclosed by another static box are left out. ``focal_px``: the focal length, for the apparent radius below
        which an ellipsoid's outline counts as exact (``APPROXIMATE_MIN_RADIUS_PX``).
        """
        segs, kinds = self._segments(data, camera_position_m, rotation_world_from_cam, tan_half_x, tan_half_y,
                                     focal_px)  # fmt: skip
        return segs.reshape(-1, 2, 3).copy(), kinds.copy()

    def _segments(self, data, camera_position_m, rotation_world_from_cam, tan_half_x, tan_half_y, focal_px):
        """outline_segments into the reused buffers: views (N, 6) and (N,), valid until the next call."""
        n = _outline_segments(
            self._kinds, self._geoms, self._size, self._rbound, self._enclosed, data.geom_xpos, data.geom_xmat,
            np.asarray(camera_position_m, float), np.ascontiguousarray(rotation_world_from_cam, dtype=float),
            float(tan_half_x), float(tan_half_y), float(focal_px), self.znear_m, self._rim, self._outline,
            _BOX_SIGNS, _BOX_EDGES, self._segs, self._edge_kind,
        )  # fmt: skip
        return self._segs[:n], self._edge_kind[:n]

    def apply(self, raw: np.ndarray, depth: np.ndarray, out: np.ndarray, data: mujoco.MjData,
              camera_position_m: np.ndarray, rotation_world_from_cam: np.ndarray, fx_px: float, fy_px: float,
              cx_px: float, cy_px: float) -> int:
        """Write ``raw`` with its geometric edges re-mixed into ``out``; return at how many (segment, column or row)
        positions it re-mixed pixels.

        raw, out: (H, W, 3) uint8, GL row order (bottom-up), as rendered; out may not be raw. depth: (H, W)
        float32 window depth in [0, 1] from the same render (standard OpenGL perspective depth). The camera:
        position (m, world), rotation world←camera (OpenCV axes), intrinsics of an H × W image (pixels).
        """
        if raw.ndim != 3 or raw.shape[2] != 3 or raw.shape[:2] != depth.shape or raw.shape != out.shape:
            raise ValueError(f"EdgeAntialiaser.apply: expected raw, out (H, W, 3) and depth (H, W), found "
                             f"{raw.shape}, {out.shape}, {depth.shape}")  # fmt: skip
        if out is raw:
            raise ValueError("EdgeAntialiaser.apply: out must be another buffer than raw (raw is read throughout)")
        np.copyto(out, raw)
        h, w = depth.shape
        tan_x = max(cx_px + 0.5, w - 0.5 - cx_px) / fx_px
        tan_y = max(cy_px + 0.5, h - 0.5 - cy_px) / fy_px
        segs, kinds = self._segments(data, camera_position_m, rotation_world_from_cam, tan_x, tan_y, max(fx_px, fy_px))
        if segs.shape[0] == 0:
            return 0
        if self._taken.shape != depth.shape:
            self._taken = np.zeros(depth.shape, np.uint8)
        else:
            self._taken.fill(0)
        return _remix_edges(raw, depth, out, self._taken, segs, kinds, fx_px, fy_px, cx_px, cy_px,
                            self.znear_m, self.zfar_m, NEAR_CLIP_FACTOR * self.znear_m, DEPTH_TOLERANCE)


@numba.njit(cache=True, nogil=True, inline="always")
def _emit(out, kinds, n, ax, ay, az, bx, by, bz, cam, rot, kind):  # pragma: no cover - numba
    """Store world segment (a, b) in camera axes as row n of out (N, 6); return n + 1."""
    dx, dy, dz = ax - cam[0], ay - cam[1], az - cam[2]
    for k in range(3):  # camera = R^T (p - cam)
        out[n, k] = dx * rot[0, k] + dy * rot[1, k] + dz * rot[2, k]
    dx, dy, dz = bx - cam[0], by - cam[1], bz - cam[2]
    for k in range(3):
        out[n, 3 + k] = dx * rot[0, k] + dy * rot[1, k] + dz * rot[2, k]
    kinds[n] = kind
    return n + 1


@numba.njit(cache=True, nogil=True)
def _outline_segments(kinds, geoms, size, rbound, enclosed, xpos, xmat, cam, rot, tan_x, tan_y, focal, znear,
                      rim, outline, box_signs, box_edges, out, edge_kinds):  # pragma: no cover - numba
    """The segments of :meth:`EdgeAntialiaser.outline_segments` into out (capacity, 6); returns their count."""
    n = 0
    grow_x, grow_y = math.sqrt(1.0 + tan_x * tan_x), math.sqrt(1.0 + tan_y * tan_y)
    for k in range(geoms.shape[0]):
        g = geoms[k]
        kind = kinds[k]
        c0, c1, c2 = xpos[g, 0], xpos[g, 1], xpos[g, 2]
        m = xmat[g]  # row-major R world←geom
        if kind != _PLANE:  # frustum test of the bounding sphere (a plane's is infinite)
            d0, d1, d2 = c0 - cam[0], c1 - cam[1], c2 - cam[2]
            px = d0 * rot[0, 0] + d1 * rot[1, 0] + d2 * rot[2, 0]
            py = d0 * rot[0, 1] + d1 * rot[1, 1] + d2 * rot[2, 1]
            pz = d0 * rot[0, 2] + d1 * rot[1, 2] + d2 * rot[2, 2]
            r = rbound[k]
            if pz <= znear - r or abs(px) - tan_x * pz > r * grow_x or abs(py) - tan_y * pz > r * grow_y:
                continue
        # the camera in the geom's axes: R^T (cam - c)
        e0, e1, e2 = cam[0] - c0, cam[1] - c1, cam[2] - c2
        l0 = m[0] * e0 + m[3] * e1 + m[6] * e2
        l1 = m[1] * e0 + m[4] * e1 + m[7] * e2
        l2 = m[2] * e0 + m[5] * e1 + m[8] * e2
        s0, s1, s2 = size[k, 0], size[k, 1], size[k, 2]
        if kind == _BOX or kind == _PLANE:
            local = (l0, l1, l2)
            half = (s0, s1, s2 if kind == _BOX else 0.0)
            for e in range(box_edges.shape[0]):
                i, j = box_edges[e, 0], box_edges[e, 1]
                if kind == _PLANE:
                    # the rectangle's 4 edges: corners with z sign -1 (i, j even), z then set to 0 by half[2]
                    if (i & 1) or (j & 1):
                        continue
                else:
                    if enclosed[k, e]:
                        continue
                    seen = False
                    for a in range(3):  # the two faces (a, sign) that meet at this edge: seen if one faces us
                        if box_signs[i, a] == box_signs[j, a] and box_signs[i, a] * local[a] > half[a]:
                            seen = True
                    if not seen:
                        continue
                q = (box_signs[i, 0] * half[0], box_signs[i, 1] * half[1], box_signs[i, 2] * half[2])
                t = (box_signs[j, 0] * half[0], box_signs[j, 1] * half[1], box_signs[j, 2] * half[2])
                n = _emit(out, edge_kinds, n,
                          c0 + m[0] * q[0] + m[1] * q[1] + m[2] * q[2],
                          c1 + m[3] * q[0] + m[4] * q[1] + m[5] * q[2],
                          c2 + m[6] * q[0] + m[7] * q[1] + m[8] * q[2],
                          c0 + m[0] * t[0] + m[1] * t[1] + m[2] * t[2],
                          c1 + m[3] * t[0] + m[4] * t[1] + m[5] * t[2],
                          c2 + m[6] * t[0] + m[7] * t[1] + m[8] * t[2], cam, rot, EDGE)  # fmt: skip
        elif kind == _CYLINDER:
            radius, half_h = s0, s1
            n_rim = rim.shape[0]
            for sign in (-1.0, 1.0):
                # a rim segment is an outline where its cap or the side next to it faces the camera
                cap_facing = sign * l2 > half_h
                for j in range(n_rim):
                    j2 = (j + 1) % n_rim
                    side = (l0 * rim[j, 0] + l1 * rim[j, 1] > radius) or (l0 * rim[j2, 0] + l1 * rim[j2, 1] > radius)
                    if not (cap_facing or side):
                        continue
                    ax, ay, az = radius * rim[j, 0], radius * rim[j, 1], sign * half_h
                    bx, by = radius * rim[j2, 0], radius * rim[j2, 1]
                    n = _emit(out, edge_kinds, n,
                              c0 + m[0] * ax + m[1] * ay + m[2] * az, c1 + m[3] * ax + m[4] * ay + m[5] * az,
                              c2 + m[6] * ax + m[7] * ay + m[8] * az, c0 + m[0] * bx + m[1] * by + m[2] * az,
                              c1 + m[3] * bx + m[4] * by + m[5] * az, c2 + m[6] * bx + m[7] * by + m[8] * az,
                              cam, rot, EDGE)  # fmt: skip
            dist = math.sqrt(l0 * l0 + l1 * l1)
            if dist > radius * (1.0 + 1e-9):  # silhouette generators: tangent from the camera to the side
                u0, u1 = l0 / dist, l1 / dist
                cos_t = radius / dist
                sin_t = math.sqrt(1.0 - cos_t * cos_t)
                for s in (-1.0, 1.0):
                    fx = radius * (cos_t * u0 - s * sin_t * u1)
                    fy = radius * (cos_t * u1 + s * sin_t * u0)
                    n = _emit(out, edge_kinds, n,
                              c0 + m[0] * fx + m[1] * fy - m[2] * half_h, c1 + m[3] * fx + m[4] * fy - m[5] * half_h,
                              c2 + m[6] * fx + m[7] * fy - m[8] * half_h, c0 + m[0] * fx + m[1] * fy + m[2] * half_h,
                              c1 + m[3] * fx + m[4] * fy + m[5] * half_h, c2 + m[6] * fx + m[7] * fy + m[8] * half_h,
                              cam, rot, EDGE)  # fmt: skip
        else:  # ellipsoid: in unit-sphere space o' = diag(1/size) (camera in geom axes), the silhouette is the
            # circle of tangency: centre o'/|o'|², radius sqrt(1 - 1/|o'|²), in the plane normal to o'
            o0, o1, o2 = l0 / s0, l1 / s1, l2 / s2
            r2 = o0 * o0 + o1 * o1 + o2 * o2
            if r2 <= 1.0 + 1e-9:
                continue
            inv = 1.0 / math.sqrt(r2)
            n0, n1, n2 = o0 * inv, o1 * inv, o2 * inv
            if abs(n0) < 0.9:  # u = n x (1, 0, 0)
                u0, u1, u2 = 0.0, n2, -n1
            else:  # u = n x (0, 1, 0)
                u0, u1, u2 = -n2, 0.0, n0
            un = 1.0 / math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
            u0, u1, u2 = u0 * un, u1 * un, u2 * un
            v0, v1, v2 = n1 * u2 - n2 * u1, n2 * u0 - n0 * u2, n0 * u1 - n1 * u0
            rho = math.sqrt(1.0 - 1.0 / r2)
            # apparent radius: the largest semi-axis at the centre's distance (the camera is outside)
            distance = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
            big = focal * max(s0, max(s1, s2)) >= APPROXIMATE_MIN_RADIUS_PX * distance
            outline_kind = APPROXIMATE_OUTLINE if big else EDGE
            q0, q1, q2 = o0 / r2, o1 / r2, o2 / r2
            n_out = outline.shape[0]
            for j in range(n_out):
                j2 = (j + 1) % n_out
                ca, sa, cb, sb = outline[j, 0], outline[j, 1], outline[j2, 0], outline[j2, 1]
                ax = s0 * (q0 + rho * (ca * u0 + sa * v0))
                ay = s1 * (q1 + rho * (ca * u1 + sa * v1))
                az = s2 * (q2 + rho * (ca * u2 + sa * v2))
                bx = s0 * (q0 + rho * (cb * u0 + sb * v0))
                by = s1 * (q1 + rho * (cb * u1 + sb * v1))
                bz = s2 * (q2 + rho * (cb * u2 + sb * v2))
                n = _emit(out, edge_kinds, n,
                          c0 + m[0] * ax + m[1] * ay + m[2] * az, c1 + m[3] * ax + m[4] * ay + m[5] * az,
                          c2 + m[6] * ax + m[7] * ay + m[8] * az, c0 + m[0] * bx + m[1] * by + m[2] * bz,
                          c1 + m[3] * bx + m[4] * by + m[5] * bz, c2 + m[6] * bx + m[7] * by + m[8] * bz,
                          cam, rot, outline_kind)  # fmt: skip
    return n


@numba.njit(cache=True, nogil=True, inline="always")
def _linear_depth(d, near, far):  # pragma: no cover - numba
    """OpenGL window depth d in [0, 1] → distance along the optical axis (m)."""
    return 2.0 * near * far / ((far + near) - (2.0 * d - 1.0) * (far - near))


@numba.njit(cache=True, nogil=True)
def _remix_edges(raw, depth, out, taken, segs, kinds, fx, fy, cx, cy, near, far, z_clip, tol):  # pragma: no cover
    """The per-pixel work of :meth:`EdgeAntialiaser.apply`; segs: (N, 6) camera-frame endpoints (m); kinds: (N,)
    EDGE / APPROXIMATE_OUTLINE; taken: (H, W) uint8 scratch (module docstring, steps 3 and 4)."""
    h, w = raw.shape[0], raw.shape[1]
    changed = 0
    for s in range(segs.shape[0]):
        xa, ya, za, xb, yb, zb = segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3], segs[s, 4], segs[s, 5]
        if za < z_clip and zb < z_clip:
            continue
        if za < z_clip:  # clip A onto the plane z = z_clip
            t = (z_clip - za) / (zb - za)
            xa, ya, za = xa + t * (xb - xa), ya + t * (yb - ya), z_clip
        elif zb < z_clip:
            t = (z_clip - zb) / (za - zb)
            xb, yb, zb = xb + t * (xa - xb), yb + t * (ya - yb), z_clip
        ua, va = fx * xa / za + cx, fy * ya / za + cy
        ub, vb = fx * xb / zb + cx, fy * yb / zb + cy
        du, dv = ub - ua, vb - va
        across = abs(du) >= abs(dv)  # walk columns (else rows)
        length = du if across else dv
        if abs(length) < 1e-9:
            continue
        start = ua if across else va
        lo = max(math.ceil(min(ua, ub) if across else min(va, vb)), 0)
        hi = min(math.ceil(max(ua, ub) if across else max(va, vb)), w if across else h)  # half-open: shared ends
        n_other = h if across else w
        for i in range(lo, hi):
            t = (i - start) / length
            if t < 0.0 or t > 1.0:
                continue
            pos = (va + t * dv) if across else (ua + t * du)
            z_e = 1.0 / ((1.0 - t) / za + t / zb)
            a = math.floor(pos)
            if a < 0 or a + 1 >= n_other:
                continue
            frac = pos - a
            if across:  # pixel (x = i, v = a) and (i, a + 1); GL rows are bottom-up
                ya_row, yb_row, xa_col, xb_col = h - 1 - a, h - 2 - a, i, i
            else:  # pixel (u = a, v = i) and (a + 1, i)
                ya_row, yb_row, xa_col, xb_col = h - 1 - i, h - 1 - i, a, a + 1
            d_a = _linear_depth(depth[ya_row, xa_col], near, far)
            d_b = _linear_depth(depth[yb_row, xb_col], near, far)
            d_near = min(d_a, d_b)
            if kinds[s] == APPROXIMATE_OUTLINE:
                # Side colours from one pixel further out on each side (a - 1, a + 2), which the raster's
                # slightly different outline (a polyhedron inscribed in the surface: inside it by up to ~1 % of
                # the radius) does not reach; both straddling pixels are rewritten from the analytic coverage, so
                # the result does not jump where the raster's outline crosses a pixel centre. The raster may
                # leave both straddling pixels outside the object, so the depth test includes the outer two.
                if a - 1 < 0 or a + 2 >= n_other:
                    continue
                if across:
                    top_row, top_col, bot_row, bot_col = h - a, i, h - 3 - a, i
                else:
                    top_row, top_col, bot_row, bot_col = h - 1 - i, a - 1, h - 1 - i, a + 2
                d_near = min(d_near, _linear_depth(depth[top_row, top_col], near, far),
                             _linear_depth(depth[bot_row, bot_col], near, far))
                if abs(d_near - z_e) > tol * z_e:
                    continue
                cover_a = min(frac + 0.5, 1.0)  # share of pixel a on the low side of the edge
                cover_b = max(frac - 0.5, 0.0)  # share of pixel a + 1 on the low side
                for c in range(3):
                    lo_c = np.float64(raw[top_row, top_col, c])
                    hi_c = np.float64(raw[bot_row, bot_col, c])
                    out[ya_row, xa_col, c] = np.uint8(min(max(cover_a * lo_c + (1.0 - cover_a) * hi_c + 0.5, 0.0), 255.0))
                    out[yb_row, xb_col, c] = np.uint8(min(max(cover_b * lo_c + (1.0 - cover_b) * hi_c + 0.5, 0.0), 255.0))
                changed += 1
                continue
            if abs(d_near - z_e) > tol * z_e:
                continue
            # one share per pixel and neighbour: two edges of a face seen edge-on (a thin plate's front and back
            # edges, a box top at the camera's height) project onto one line and must not both move the pixel
            if frac < 0.5:  # the edge is in pixel a: it takes from its neighbour a + 1
                p_row, p_col, q_row, q_col, share = ya_row, xa_col, yb_row, xb_col, 0.5 - frac
                bit = 1 if across else 4
            else:  # in pixel a + 1: it takes from a
                p_row, p_col, q_row, q_col, share = yb_row, xb_col, ya_row, xa_col, frac - 0.5
                bit = 2 if across else 8
            if taken[p_row, p_col] & bit:
                continue
            taken[p_row, p_col] |= bit
            for c in range(3):
                val = np.float64(out[p_row, p_col, c]) + share * (
                    np.float64(raw[q_row, q_col, c]) - np.float64(raw[p_row, p_col, c])
                )
                out[p_row, p_col, c] = np.uint8(min(max(val + 0.5, 0.0), 255.0))
            changed += 1
    return changed
