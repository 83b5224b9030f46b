"""Build the MuJoCo world of a scenario with ``mujoco.MjSpec``: terrain, sky, structures, ego quadrotor, intruders.

Names other modules rely on (docs/contracts/sim_api.md): body ``ego`` with camera ``ego_cam``, site ``imu`` and the
sensors ``imu_gyro`` / ``imu_accel``; actuators ``motor_0..3`` (thrust, N, motor order of
``QuadrotorParams.rotor_positions_m``); intruder root bodies ``intruder_<id>`` (id >= 1, declaration order, flock
members consecutive) with their parts as child bodies.

Rendering choices, and why:
* The ego's own geoms are in geom group 3, which MuJoCo's default ``mjvOption`` does not draw: the forward camera
  must not see its own airframe (a real one is mounted with the props out of view).
* Shadows and multisampling are off unless the scenario's camera asks for them: on Mesa's software EGL they cost
  several times the frame rate (README, "Why EGL"); edge anti-aliasing (sim/edge_aa.py, on by default) gives the
  edges their sub-pixel positions instead.
* The ground texture is generated in numpy (periodic by construction, so its repetition over the ground plane has no
  seams) at ``GROUND_M_PER_PX`` metres per texel: finer than the ground footprint of an image pixel wherever the
  library's cameras see the ground (120 m above it, 640 px across 60°: at least 0.22 m per pixel, straight down).
* Nothing collides with the intruders (contype = conaffinity = 0): the closed loop measures separation geometrically,
  and a contact would let a kinematic intruder kick the ego.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import cv2
import mujoco
import numpy as np

from detector.errors import ScenarioError
from detector.geometry import fovy_from_hfov
from detector.types import IntruderKind
from scenarios.schema import CameraConfig, IntruderSpec, Scenario, StructuresConfig, check_rates
from sim.models import QUADROTOR, UAV_INTRUDER, bird_params
from sim.trajectories import IntruderMember, NominalPath, build_trajectories

GROUND_M_PER_PX = 0.10  # ground texture resolution, metres per texel
SKY_FACE_PX = 256  # skybox face resolution
EGO_GEOM_GROUP = 3  # hidden by MuJoCo's default visual options (groups 0–2 are drawn)
STRUCTURE_CLEARANCE_M = 25.0  # no structure within this horizontal distance of the ego's nominal path
MAP_EXTENT_M = 100.0  # model.stat.extent: the unit of znear/zfar below
ZNEAR_M, ZFAR_M = 0.05, 4000.0


# --------------------------------------------------------------------------------------------------------------
# Seeds
# --------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SeedStreams:
    """Independent random streams (numpy ``SeedSequence.spawn``) from two seeds.

    ``SeedSequence(seed).spawn(7)`` gives, in this order: texture, sky, structures, intruders (spawned once more per
    ``IntruderSpec``), imu, camera, wind. The **world seed** supplies the first three (ground texture, sky, static
    structures: what the compiled MuJoCo world is made of); the **run seed** supplies the last four at the same
    spawn positions (each intruder's wandering, flock offsets and wing-beat / rotor phases and tone, IMU noise,
    camera noise, wind). With world seed == run seed the streams are exactly ``from_seed(seed)``'s. Adding a stream
    at the end never changes the draws of the existing ones.
    """

    texture: np.random.SeedSequence
    sky: np.random.SeedSequence
    structures: np.random.SeedSequence
    intruders: tuple[np.random.SeedSequence, ...]  # one per IntruderSpec, declaration order
    imu: np.random.SeedSequence
    camera: np.random.SeedSequence
    wind: np.random.SeedSequence

    @staticmethod
    def from_seed(seed: int, n_intruders: int) -> SeedStreams:
        texture, sky, structures, intruders, imu, camera, wind = np.random.SeedSequence(int(seed)).spawn(7)
        return SeedStreams(texture, sky, structures, tuple(intruders.spawn(n_intruders)), imu, camera, wind)

    @staticmethod
    def from_seeds(world_seed: int, run_seed: int, n_intruders: int) -> SeedStreams:
        """World streams (texture, sky, structures) from ``world_seed``, run streams (intruders, imu, camera,
        wind) from ``run_seed``."""
        world = SeedStreams.from_seed(world_seed, n_intruders)
        run = world if int(run_seed) == int(world_seed) else SeedStreams.from_seed(run_seed, n_intruders)
        return SeedStreams(world.texture, world.sky, world.structures, run.intruders, run.imu, run.camera, run.wind)


def _rng(ss: np.random.SeedSequence) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(ss))


# --------------------------------------------------------------------------------------------------------------
# Procedural textures
# --------------------------------------------------------------------------------------------------------------
def periodic_noise(rng: np.random.Generator, size_px: int, wavelength_px: float, *, octaves: int = 1,
                   persistence: float = 0.5) -> np.ndarray:
    """Band-limited periodic noise, (size_px, size_px) float32 of zero mean and unit std.

    Built in the Fourier domain (white noise × a log-normal ring around 1/wavelength per octave), so it tiles without
    seams. Octave k has wavelength ``wavelength_px / 2**k`` and relative amplitude ``persistence**k``.
    """
    out = noise_bands(rng, size_px, [(wavelength_px / 2.0**k, persistence**k) for k in range(octaves)])
    return out / max(float(out.std()), 1e-12)


def noise_bands(rng: np.random.Generator, size_px: int, bands: list[tuple[float, float]]) -> np.ndarray:
    """Sum of periodic noise bands ``(wavelength_px, std)``, (size_px, size_px) float32, from one FFT pair.

    Each band's filter is normalised to unit energy, so band k contributes a std of about ``bands[k][1]``
    (disjoint bands of white noise are independent); the sum is returned with zero mean and std = √Σ std².
    """
    n = int(size_px)
    spec = np.fft.rfft2(rng.standard_normal((n, n), dtype=np.float32))
    fy = np.fft.fftfreq(n).astype(np.float32)[:, None]
    fx = np.fft.rfftfreq(n).astype(np.float32)[None, :]
    logf = np.log(np.maximum(np.sqrt(fx * fx + fy * fy), 1e-9))
    weight = np.full(fx.shape, 2.0, np.float32)  # rfft keeps half the spectrum: interior columns count twice
    weight[:, 0] = 1.0
    if n % 2 == 0:
        weight[:, -1] = 1.0
    gain = np.zeros(logf.shape, np.float32)
    for wavelength_px, std in bands:
        ring = np.exp(-0.5 * ((logf - np.log(1.0 / wavelength_px)) / 0.5) ** 2).astype(np.float32)
        energy = float(np.sum(weight * ring * ring))
        gain += (std * n / np.sqrt(max(energy, 1e-12))) * ring
    out = np.fft.irfft2(spec * gain, s=(n, n)).astype(np.float32)
    out -= out.mean()
    return out


def _periodic_noise_1d(rng: np.random.Generator, n: int, wavelength_px: float) -> np.ndarray:
    """1-D periodic low-pass noise of length ``n``, zero mean, unit std (float32)."""
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n)
    out = np.fft.irfft(spec * np.exp(-0.5 * (f * wavelength_px) ** 2), n=n)
    out -= out.mean()
    return (out / max(float(out.std()), 1e-12)).astype(np.float32)


_FIELD_PALETTE = np.array(
    [
        (0.36, 0.50, 0.20),  # pasture
        (0.45, 0.58, 0.25),  # young crop
        (0.30, 0.42, 0.17),  # dark grass
        (0.70, 0.64, 0.36),  # ripe wheat
        (0.78, 0.72, 0.45),  # stubble
        (0.48, 0.38, 0.26),  # ploughed soil
        (0.56, 0.46, 0.32),  # dry soil
        (0.58, 0.62, 0.30),  # rapeseed / hay
        (0.24, 0.33, 0.16),  # woodland
    ],
    dtype=np.float32,
)


@functools.lru_cache(maxsize=4)
def _ground_texture_cached(entropy: int, spawn_key: tuple[int, ...], size_px: int) -> bytes:
    rng = _rng(np.random.SeedSequence(entropy, spawn_key=spawn_key))
    return ground_texture(rng, size_px).tobytes()


def ground_texture(rng: np.random.Generator, size_px: int) -> np.ndarray:
    """Farmland seen from above, (size_px, size_px, 3) uint8 RGB, periodic (tiles seamlessly).

    Layers: fields (a warped periodic Voronoi partition, ≈ 60 m cells, one crop colour each with ploughing stripes of
    random direction and 1–3 m pitch), hedgerows along field borders, a grid of roads and farm tracks, scattered trees
    and bushes, and brightness noise at 40 m, 8 m, 1.5 m and 0.4 m scales plus texel grain.
    """
    n = int(size_px)
    m_per_px = GROUND_M_PER_PX
    tile_m = n * m_per_px
    # Fields: Voronoi cells on a torus, computed at 1/4 resolution, upsampled (labels, nearest) and median-filtered
    # so that the borders are not staircases.
    low = max(n // 4, 16)
    n_cells = min(max(int(round((tile_m / 60.0) ** 2)), 4), 255)
    seeds = rng.uniform(0, 1, (n_cells, 2)).astype(np.float32)
    yy, xx = np.meshgrid((np.arange(low) + 0.5) / low, (np.arange(low) + 0.5) / low, indexing="ij")
    # Domain warp: borders meander on a ~100 m scale by ~6 m (std), in tile units.
    warp_px = min(max(100.0 * low / tile_m, 4.0), low / 2.0)
    wx = periodic_noise(rng, low, warp_px) * (6.0 / tile_m)
    wy = periodic_noise(rng, low, warp_px) * (6.0 / tile_m)
    px, py = (xx + wx) % 1.0, (yy + wy) % 1.0
    best = np.full((low, low), np.inf, np.float32)
    label_low = np.zeros((low, low), np.int32)
    for i, (sx, sy) in enumerate(seeds):
        dx = np.abs(px - sx)
        dy = np.abs(py - sy)
        d = np.minimum(dx, 1 - dx) ** 2 + np.minimum(dy, 1 - dy) ** 2
        closer = d < best
        best[closer] = d[closer]
        label_low[closer] = i
    label = cv2.resize(label_low.astype(np.uint8), (n, n), interpolation=cv2.INTER_NEAREST)
    label = cv2.medianBlur(np.pad(label, 3, mode="wrap"), 7)[3:-3, 3:-3].astype(np.int32)  # wrap: stays periodic

    field_colour = _FIELD_PALETTE[rng.integers(0, len(_FIELD_PALETTE), n_cells)]
    field_colour *= rng.uniform(0.85, 1.15, (n_cells, 1)).astype(np.float32)
    img = field_colour[label]  # (n, n, 3)

    # Ploughing / crop-row stripes: per field a direction and a 1–3 m pitch. The wave vector is rounded to whole
    # waves per tile so that the stripes, too, are periodic over the tile.
    xx_px = np.arange(n, dtype=np.float32)[None, :]
    yy_px = np.arange(n, dtype=np.float32)[:, None]
    theta = rng.uniform(0, np.pi, n_cells)
    waves = tile_m / rng.uniform(1.0, 3.0, n_cells)
    kx = np.round(waves * np.cos(theta)).astype(np.float32)
    ky = np.round(waves * np.sin(theta)).astype(np.float32)
    strength = rng.uniform(0.03, 0.14, n_cells).astype(np.float32)
    strength[rng.uniform(size=n_cells) < 0.25] = 0.0  # some fields unploughed (pasture)
    stripe = strength[label] * np.sin((2 * np.pi / n) * (kx[label] * xx_px + ky[label] * yy_px))

    # Hedgerows: dark green, ≈ 1.2 m wide, along the borders of some fields.
    edge = (label != np.roll(label, 1, axis=0)) | (label != np.roll(label, 1, axis=1))
    hedge = rng.uniform(size=n_cells) < 0.6
    edge &= hedge[label]
    k = max(int(round(1.2 / m_per_px)), 1) | 1
    pad = k // 2 + 1
    border = cv2.dilate(np.pad(edge.astype(np.uint8), pad, mode="wrap"),
                        cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))[pad:-pad, pad:-pad].astype(bool)
    hedge_col = np.array([0.17, 0.25, 0.10], np.float32)
    img[border] = hedge_col * rng.uniform(0.8, 1.2, (int(border.sum()), 1)).astype(np.float32)

    # Noise at several scales (multiplicative brightness), periodic.
    bands = [(w_m / m_per_px, amp) for w_m, amp in ((40.0, 0.10), (8.0, 0.08), (1.5, 0.07), (0.4, 0.06))]
    lum = (1.0 + stripe) * (1.0 + noise_bands(rng, n, [b for b in bands if b[0] >= 2.0]))
    # Texel-level grain (grass tufts, clods): white, so it is periodic too.
    lum *= 1.0 + 0.05 * rng.standard_normal((n, n), dtype=np.float32)
    img *= lum[..., None]  # one pass over the RGB image for all the brightness layers

    # Scattered trees and bushes (dark round blobs), wrapped around the tile edges.
    canvas = np.ascontiguousarray(img)
    n_trees = int(tile_m * tile_m / 400.0)
    for _ in range(n_trees):
        cx, cy = rng.uniform(0, n, 2)
        r_px = max(int(rng.uniform(1.5, 4.0) / m_per_px), 1)
        col = np.array([0.13, 0.22, 0.09]) * rng.uniform(0.7, 1.3)
        lit = tuple(float(c) for c in col * 1.45)
        dark = tuple(float(c) for c in col)
        r_lit = max(int(r_px * 0.6), 1)
        off = int(round(r_px * 0.25))  # lighter, off-centre crown top: the sun-lit side
        for ox in (-n, 0, n):
            for oy in (-n, 0, n):
                x, y = int(cx + ox), int(cy + oy)
                if -r_px <= x < n + r_px and -r_px <= y < n + r_px:
                    cv2.circle(canvas, (x, y), r_px, dark, -1, lineType=cv2.LINE_AA)
                    cv2.circle(canvas, (x - off, y - off), r_lit, lit, -1, lineType=cv2.LINE_AA)

    # Roads: axis-aligned (periodic by construction) asphalt roads and dirt tracks with lighter shoulders.
    shoulder_rgb = np.array([0.62, 0.60, 0.52], np.float32)

    def road(horizontal: bool, width_m: float, colour: tuple[float, float, float]) -> None:
        half = max(width_m / m_per_px / 2.0, 1.0)
        # Keep roads and their shoulders off the tile's edge: a road along the seam would be cut by it.
        at_px = rng.uniform(half + 4, n - half - 4)
        lo, hi = int(at_px - half), int(at_px + half) + 1
        idx = np.arange(lo, hi) % n
        shoulder = np.concatenate([np.arange(lo - 2, lo), np.arange(hi, hi + 2)]) % n
        # Surface wear varies along the road (so motion along it is visible too).
        tone = 1.0 + 0.06 * _periodic_noise_1d(rng, n, 12.0 / m_per_px)
        surface = np.array(colour, np.float32)[None, :] * tone[:, None]  # (n, 3) along the road
        view = canvas if horizontal else canvas.transpose(1, 0, 2)  # rows of `view` run across the road
        view[idx, :, :] = surface[None, :, :]
        view[shoulder, :, :] = view[shoulder, :, :] * 0.4 + 0.6 * shoulder_rgb

    n_roads = max(int(tile_m / 250.0), 1)
    for horizontal in (True, False):
        for _ in range(n_roads):
            road(horizontal, rng.uniform(5.0, 7.0), (0.33, 0.33, 0.34))
        for _ in range(n_roads + 1):
            road(horizontal, rng.uniform(2.5, 3.5), (0.55, 0.47, 0.36))
    return np.clip(canvas * 255.0, 0, 255).astype(np.uint8)


def _cube_face_directions(face_px: int) -> np.ndarray:
    """Unit view directions (world, z up) of every texel of a MuJoCo skybox, (6·face_px, face_px, 3).

    MuJoCo stores cube faces in OpenGL order (+X, −X, +Y, −Y, +Z, −Z) and draws the skybox rotated so that GL's +Y is
    the world's +Z: world = (gx, −gz, gy). Checked by rendering a direction-coded sky (tests/test_world.py).
    """
    s = (np.arange(face_px) + 0.5) / face_px * 2 - 1
    sc, tc = np.meshgrid(s, s)
    one = np.ones_like(sc)
    faces = [(one, -tc, -sc), (-one, -tc, sc), (sc, one, tc), (sc, -one, -tc), (sc, -tc, one), (-sc, -tc, -one)]
    out = []
    for gx, gy, gz in faces:
        d = np.stack([gx, -gz, gy], -1)
        out.append(d / np.linalg.norm(d, axis=-1, keepdims=True))
    return np.concatenate(out, 0).astype(np.float32)


HORIZON_RGB = np.array([0.80, 0.86, 0.92], np.float32)
ZENITH_RGB = np.array([0.26, 0.46, 0.80], np.float32)
DISTANT_GROUND_RGB = np.array([0.52, 0.58, 0.50], np.float32)


def sky_texture(rng: np.random.Generator, face_px: int, clouds: bool) -> np.ndarray:
    """Skybox texture, (6·face_px, face_px, 3) uint8: zenith-to-horizon gradient, hazy distant ground below the
    horizon, and (``clouds``) cumulus-like clouds projected from a flat cloud layer, thinning towards the horizon."""
    d = _cube_face_directions(face_px)
    el = d[..., 2]
    t = np.clip(el, 0, 1) ** 0.55
    img = HORIZON_RGB * (1 - t[..., None]) + ZENITH_RGB * t[..., None]
    below = el < 0
    g = np.clip(-el * 8, 0, 1)[..., None]
    img = np.where(below[..., None], HORIZON_RGB * (1 - g) + DISTANT_GROUND_RGB * g, img)
    if clouds:
        n = 512
        base = periodic_noise(rng, n, 160.0, octaves=4, persistence=0.5)
        # Cloud layer at unit height: a direction (x, y, z) hits it at (x/z, y/z); 0.6 layer units per noise tile.
        z = np.maximum(el, 1e-3)
        u = (d[..., 0] / z * (n / 2.5)) % n
        v = (d[..., 1] / z * (n / 2.5)) % n
        cov = cv2.remap(base, u.astype(np.float32), v.astype(np.float32), cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_WRAP)
        alpha = np.clip((cov - 0.6) / 0.9, 0, 1) * np.clip((el - 0.03) / 0.25, 0, 1)
        shade = 0.92 + 0.08 * np.clip(1.5 - cov, -1, 1)
        cloud_rgb = np.stack([shade, shade, shade * 1.02], -1)
        img = img * (1 - alpha[..., None]) + cloud_rgb * alpha[..., None]
    return np.clip(img * 255, 0, 255).astype(np.uint8)


@functools.lru_cache(maxsize=4)
def _sky_texture_cached(entropy: int, spawn_key: tuple[int, ...], face_px: int, clouds: bool) -> bytes:
    return sky_texture(_rng(np.random.SeedSequence(entropy, spawn_key=spawn_key)), face_px, clouds).tobytes()


# --------------------------------------------------------------------------------------------------------------
# World description returned to the simulation
# --------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PartMotion:
    """Kinematic motion of the intruders' hinge joints (rotors, wings), one entry per joint, all (n,) arrays:
    ``angle(t) = offset + amplitude·sin(omega·t + phase) + rate·t`` (rad; rad/s for ``omega`` and ``rate``)."""

    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    offset_rad: np.ndarray
    amplitude_rad: np.ndarray
    omega_radps: np.ndarray
    phase_rad: np.ndarray
    rate_radps: np.ndarray

    @functools.cached_property
    def _rate_amplitude(self) -> np.ndarray:
        """amplitude · omega (rad/s, (n,)): the first product of the rate, the same for every t."""
        return self.amplitude_rad * self.omega_radps

    def apply(self, qpos: np.ndarray, qvel: np.ndarray, t_s: float) -> None:
        """Write the joint angles and rates at ``t_s`` into ``qpos``/``qvel`` (MjData arrays, in place)."""
        if len(self.qpos_adr) == 0:
            return
        arg = self.omega_radps * t_s + self.phase_rad
        spin = np.mod(self.rate_radps * t_s, 2 * np.pi)  # keep spinning rotors' angles small for precision
        qpos[self.qpos_adr] = self.offset_rad + self.amplitude_rad * np.sin(arg) + spin
        qvel[self.dof_adr] = self._rate_amplitude * np.cos(arg) + self.rate_radps


@dataclass(frozen=True)
class IntruderBody:
    """A built intruder: its member (id, spec, trajectory), root body id and mocap index."""

    member: IntruderMember
    kind: IntruderKind
    body_id: int
    mocap_id: int


@dataclass(frozen=True)
class World:
    """A compiled scenario world. ``model`` is the MjModel; the rest index into it. ``seed`` is the run seed the
    intruders were drawn with, ``world_seed`` the one of texture, sky and structures (``SeedStreams``)."""

    scenario: Scenario
    seed: int
    streams: SeedStreams
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    nominal: NominalPath
    ego_body_id: int
    ego_qpos_adr: int  # free joint: qpos[adr:adr+3] position, [adr+3:adr+7] quaternion
    ego_dof_adr: int  # qvel[adr:adr+3] world linear velocity, [adr+3:adr+6] body angular velocity
    actuator_ids: tuple[int, ...]
    intruders: tuple[IntruderBody, ...]
    parts: PartMotion
    object_ids_by_body: dict[int, tuple[int, IntruderKind]] = field(default_factory=dict)
    world_seed: int = 0  # texture, sky, structures; ``seed`` is the run seed (SeedStreams)
    ego_collision_geom_id: int = -1  # the ego's one colliding geom (ground and structures; never intruders)


# --------------------------------------------------------------------------------------------------------------
# Builders
# --------------------------------------------------------------------------------------------------------------
_G = mujoco.mjtGeom


def camera_quat_in_body(tilt_deg: float) -> np.ndarray:
    """Orientation (w, x, y, z) of the camera in the body frame.

    A MuJoCo camera looks along its −z with +y up and +x right. We want the optical axis along body +x pitched up by
    ``tilt_deg``, image right = body −y, image up = the body's up direction tilted back by the same angle.
    """
    t = math.radians(tilt_deg)
    x_cam = np.array([0.0, -1.0, 0.0])
    z_cam = -np.array([math.cos(t), 0.0, math.sin(t)])
    y_cam = np.cross(z_cam, x_cam)
    rot = np.column_stack([x_cam, y_cam, z_cam])
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, rot.reshape(-1))
    return q


def _add_visual_settings(spec: mujoco.MjSpec, cam: CameraConfig) -> None:
    vis = spec.visual
    vis.quality.shadowsize = 4096 if cam.shadows else 0
    vis.quality.offsamples = 4 if cam.multisample else 0
    ss = max(int(cam.model.supersample), 1)
    vis.global_.offwidth = int(cam.width_px) * ss
    vis.global_.offheight = int(cam.height_px) * ss
    spec.stat.extent = MAP_EXTENT_M
    spec.stat.center = [0.0, 0.0, 0.0]
    vis.map.znear = ZNEAR_M / MAP_EXTENT_M
    vis.map.zfar = ZFAR_M / MAP_EXTENT_M
    vis.map.haze = 0.3
    vis.rgba.haze = list(HORIZON_RGB) + [1.0]
    # The headlight follows the camera; keep it dim so the sun gives the scene its shading.
    vis.headlight.ambient = [0.25, 0.25, 0.25]
    vis.headlight.diffuse = [0.15, 0.15, 0.15]
    vis.headlight.specular = [0.0, 0.0, 0.0]


def _flat_texture(width_px: int, height_px: int) -> bytes:
    """A uniform mid-grey RGB texture: the stand-in for a world that is never rendered."""
    return np.full((height_px, width_px, 3), 128, np.uint8).tobytes()


def _add_terrain(spec: mujoco.MjSpec, scenario: Scenario, streams: SeedStreams, textures: bool) -> None:
    wc = scenario.world
    n_px = int(wc.texture_px)
    if n_px < 64:
        raise ScenarioError(scenario.source or f"<scenario {scenario.name}>", "world.texture_px", "an integer >= 64",
                            scenario.world.texture_px)
    tex_px = n_px if textures else 8
    tex = spec.add_texture(name="ground", type=mujoco.mjtTexture.mjTEXTURE_2D, width=tex_px, height=tex_px,
                           nchannel=3)
    tex.data = (_ground_texture_cached(streams.texture.entropy, tuple(streams.texture.spawn_key), n_px) if textures
                else _flat_texture(tex_px, tex_px))
    mat = spec.add_material(name="ground")
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "ground"
    mat.texuniform = True
    tile_m = n_px * GROUND_M_PER_PX
    mat.texrepeat = [1.0 / tile_m, 1.0 / tile_m]  # with texuniform: repetitions per metre
    mat.specular = 0.0
    mat.shininess = 0.0
    mat.reflectance = 0.0
    half = float(wc.ground_size_m) / 2
    spec.worldbody.add_geom(name="ground", type=_G.mjGEOM_PLANE, size=[half, half, half / 4], material="ground",
                            contype=1, conaffinity=1, condim=3)

    face_px = SKY_FACE_PX if textures else 8
    sky = spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, width=face_px,
                           height=6 * face_px, nchannel=3)
    sky.data = (_sky_texture_cached(streams.sky.entropy, tuple(streams.sky.spawn_key), SKY_FACE_PX, bool(wc.clouds))
                if textures else _flat_texture(face_px, 6 * face_px))

    # The sun: a directional light from the south-west, 50° up; shadows only if asked for.
    el, az = math.radians(50), math.radians(225)
    direction = -np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    spec.worldbody.add_light(name="sun", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, dir=direction.tolist(),
                             pos=[0, 0, 500], diffuse=[0.75, 0.73, 0.68], ambient=[0.32, 0.33, 0.36],
                             specular=[0.1, 0.1, 0.1], castshadow=bool(scenario.ego.camera.shadows))


def _nominal_samples(nominal: NominalPath, duration_s: float) -> np.ndarray:
    ts = np.linspace(0.0, max(duration_s, 0.0), max(int(duration_s * 2) + 2, 2))
    return np.array([nominal.state(float(t))[0] for t in ts])


def _add_structures(spec: mujoco.MjSpec, sc: StructuresConfig, rng: np.random.Generator, path_m: np.ndarray,
                    ground_half_m: float) -> int:
    """Trees, buildings and poles at seeded positions in the ``area_m`` square around the ego's nominal path, at
    least ``STRUCTURE_CLEARANCE_M`` horizontally from it. Returns how many were placed."""
    centre = 0.5 * (path_m[:, :2].min(0) + path_m[:, :2].max(0))
    half = min(sc.area_m / 2, ground_half_m - 20.0)

    def place() -> np.ndarray | None:
        for _ in range(60):
            p = centre + rng.uniform(-half, half, 2)
            if np.min(np.hypot(*(path_m[:, :2] - p).T)) >= STRUCTURE_CLEARANCE_M:
                return p
        return None

    wb = spec.worldbody
    placed = 0
    for i in range(int(sc.trees)):
        p = place()
        if p is None:
            continue
        h = rng.uniform(6.0, 16.0)
        r_crown = h * rng.uniform(0.22, 0.32)
        trunk_h = h - 1.6 * r_crown
        green = np.array([0.16, 0.28, 0.11]) * rng.uniform(0.75, 1.25)
        wb.add_geom(name=f"tree_{i}_trunk", type=_G.mjGEOM_CYLINDER, size=[0.12 + 0.02 * h, trunk_h / 2, 0],
                    pos=[p[0], p[1], trunk_h / 2], rgba=[0.33, 0.24, 0.16, 1])
        wb.add_geom(name=f"tree_{i}_crown", type=_G.mjGEOM_ELLIPSOID, size=[r_crown, r_crown, 1.1 * r_crown],
                    pos=[p[0], p[1], trunk_h + r_crown * 0.9], rgba=list(green) + [1])
        placed += 1
    for i in range(int(sc.buildings)):
        p = place()
        if p is None:
            continue
        sx, sy, h = rng.uniform(4.0, 12.0), rng.uniform(4.0, 10.0), rng.uniform(4.0, 18.0)
        yaw = rng.uniform(0, np.pi)
        q = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
        wall = np.array([0.78, 0.74, 0.66]) * rng.uniform(0.7, 1.1)
        roof = np.array([0.45, 0.22, 0.18]) * rng.uniform(0.7, 1.2)
        wb.add_geom(name=f"building_{i}", type=_G.mjGEOM_BOX, size=[sx, sy, h / 2], pos=[p[0], p[1], h / 2],
                    quat=q, rgba=list(wall) + [1])
        wb.add_geom(name=f"building_{i}_roof", type=_G.mjGEOM_BOX, size=[sx + 0.3, sy + 0.3, 0.3],
                    pos=[p[0], p[1], h + 0.3], quat=q, rgba=list(roof) + [1])
        placed += 1
    for i in range(int(sc.poles)):
        p = place()
        if p is None:
            continue
        h = rng.uniform(8.0, 14.0)
        wb.add_geom(name=f"pole_{i}", type=_G.mjGEOM_CYLINDER, size=[0.14, h / 2, 0], pos=[p[0], p[1], h / 2],
                    rgba=[0.42, 0.36, 0.30, 1])
        wb.add_geom(name=f"pole_{i}_bar", type=_G.mjGEOM_BOX, size=[0.08, 1.0, 0.06], pos=[p[0], p[1], h - 0.5],
                    rgba=[0.35, 0.30, 0.25, 1])
        placed += 1
    return placed


def _add_ego(spec: mujoco.MjSpec, scenario: Scenario) -> None:
    ego = scenario.ego
    q = QUADROTOR
    if not 0.2 <= ego.mass_kg <= 10.0:
        raise ScenarioError(scenario.source or f"<scenario {scenario.name}>", "ego.mass_kg",
                            "a take-off mass of 0.2..10 kg (the airframe model is a 450 mm class quadrotor)",
                            ego.mass_kg)
    yaw = math.radians(ego.start_yaw_deg)
    body = spec.worldbody.add_body(name="ego", pos=list(ego.start_position_m),
                                   quat=[math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    body.add_freejoint(name="ego_free")
    body.explicitinertial = True
    body.mass = float(ego.mass_kg)
    body.inertia = list(q.inertia_kgm2(ego.mass_kg))
    body.ipos = [0, 0, 0]
    hx, hy, hz = q.body_half_extent_m
    common = dict(group=EGO_GEOM_GROUP, density=0.0, contype=0, conaffinity=0)
    # One collision box around the whole airframe (with the ground and structures); the rest is visual only.
    span = q.arm_length_m / math.sqrt(2) + q.rotor_radius_m
    body.add_geom(name="ego_collision", type=_G.mjGEOM_BOX, size=[span, span, hz], group=EGO_GEOM_GROUP,
                  density=0.0, contype=1, conaffinity=1, rgba=[0, 0, 0, 0])
    body.add_geom(name="ego_body", type=_G.mjGEOM_BOX, size=[hx, hy, hz], rgba=[0.2, 0.2, 0.22, 1], **common)
    thrust_max = q.max_thrust_per_motor_n(ego.mass_kg)
    c = q.yaw_torque_per_thrust_m
    for i, ((x, y), spin) in enumerate(zip(q.rotor_positions_m(), q.rotor_spin_signs(), strict=True)):
        body.add_geom(name=f"ego_arm_{i}", type=_G.mjGEOM_CAPSULE, size=[0.012, 0, 0],
                      fromto=[0, 0, 0, x, y, 0], rgba=[0.1, 0.1, 0.1, 1], **common)
        body.add_geom(name=f"ego_prop_{i}", type=_G.mjGEOM_CYLINDER, size=[q.rotor_radius_m, 0.004, 0],
                      pos=[x, y, 0.03], rgba=[0.3, 0.3, 0.3, 0.4], **common)
        body.add_site(name=f"rotor_{i}", pos=[x, y, 0.03])
        # Thrust along the rotor site's +z and the rotor's reaction torque about it: a CCW rotor (spin +1)
        # pushes the airframe clockwise, so its torque is -c·T.
        act = spec.add_actuator(name=f"motor_{i}", target=f"rotor_{i}", trntype=mujoco.mjtTrn.mjTRN_SITE)
        act.gear = [0, 0, 1, 0, 0, -spin * c]
        act.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
        act.dynprm = [q.motor_time_constant_s] + [0.0] * 9
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm = [1.0] + [0.0] * 9
        act.biastype = mujoco.mjtBias.mjBIAS_NONE
        act.ctrllimited = True
        act.ctrlrange = [0.0, thrust_max]
        act.actlimited = True
        act.actrange = [0.0, thrust_max]
    # The IMU sits at the centre of mass, aligned with the body (no lever-arm accelerations).
    body.add_site(name="imu", pos=[0, 0, 0])
    spec.add_sensor(name="imu_gyro", type=mujoco.mjtSensor.mjSENS_GYRO, objtype=mujoco.mjtObj.mjOBJ_SITE,
                    objname="imu")
    spec.add_sensor(name="imu_accel", type=mujoco.mjtSensor.mjSENS_ACCELEROMETER, objtype=mujoco.mjtObj.mjOBJ_SITE,
                    objname="imu")
    cam = ego.camera
    body.add_camera(name="ego_cam", pos=[hx + 0.02, 0, 0], quat=list(camera_quat_in_body(cam.tilt_deg)),
                    fovy=fovy_from_hfov(cam.width_px, cam.height_px, cam.hfov_deg))


_NOCOLLIDE = dict(contype=0, conaffinity=0, density=0.0)


def _part_body(parent: mujoco.MjsBody, name: str, pos: list[float], axis: list[float], mass_kg: float,
               inertia: list[float]) -> mujoco.MjsBody:
    """A kinematically driven child body on a hinge (angles written each step by PartMotion). Gravity compensated
    so that between writes nothing drives the joint."""
    b = parent.add_body(name=name, pos=pos)
    b.explicitinertial = True
    b.mass = mass_kg
    b.inertia = inertia
    b.gravcomp = 1.0
    b.add_joint(name=f"{name}_hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, armature=1e-4)
    return b


@dataclass(frozen=True)
class IntruderLook:
    """What the run seed draws for one intruder body's appearance and part motion (``_draw_look``, in this order):
    UAV: per rotor a speed factor and a start angle; bird: a colour tone, a wing-beat frequency factor and phase."""

    tone: float = 1.0
    rotor_speed_factor: tuple[float, ...] = ()
    rotor_angle_rad: tuple[float, ...] = ()
    flap_hz_factor: float = 1.0
    flap_phase_rad: float = 0.0


def _draw_look(kind: IntruderKind, rng: np.random.Generator) -> IntruderLook:
    if kind is IntruderKind.UAV:
        speed, angle = [], []
        for _ in range(4):
            speed.append(float(rng.uniform(0.95, 1.05)))
            angle.append(float(rng.uniform(0, np.pi)))
        return IntruderLook(rotor_speed_factor=tuple(speed), rotor_angle_rad=tuple(angle))
    tone = float(rng.uniform(0.9, 1.1))
    flap = float(rng.uniform(0.95, 1.05))
    return IntruderLook(tone=tone, flap_hz_factor=flap, flap_phase_rad=float(rng.uniform(0, 2 * np.pi)))


UAV_ROTOR_XY_SPIN = ((1, -1, 1), (-1, 1, 1), (1, 1, -1), (-1, -1, -1))  # (sign x, sign y, spin) per rotor


def _uav_motions(object_id: int, look: IntruderLook) -> list[tuple[str, float, float, float, float, float]]:
    out = []
    for k, (_, _, spin) in enumerate(UAV_ROTOR_XY_SPIN):
        omega = 2 * np.pi * UAV_INTRUDER.rotor_speed_hz * look.rotor_speed_factor[k] * spin
        out.append((f"intruder_{object_id}_rotor_{k}_hinge", look.rotor_angle_rad[k], 0.0, 0.0, 0.0, omega))
    return out


def _bird_colours(ispec: IntruderSpec, look: IntruderLook) -> tuple[list[float], list[float]]:
    """(body rgba, wing rgba) of a bird with ``look.tone``."""
    bp = bird_params(ispec.species)
    body = list(np.clip(np.array(bp.body_rgba[:3]) * look.tone, 0, 1)) + [1.0]
    wing = list(np.clip(np.array(bp.wing_rgba[:3]) * look.tone, 0, 1)) + [1.0]
    return body, wing


BIRD_BODY_GEOMS = ("torso", "head")  # coloured with the body rgba; tail and wings with the wing rgba
BIRD_WING_GEOMS = ("tail", "wing_left_geom", "wing_right_geom")


def _bird_motions(object_id: int, ispec: IntruderSpec,
                  look: IntruderLook) -> list[tuple[str, float, float, float, float, float]]:
    bp = bird_params(ispec.species)
    flap_hz = bp.flap_hz * look.flap_hz_factor
    amp = math.radians(bp.flap_amplitude_deg)
    bias = math.radians(10.0)  # mean dihedral: wings slightly raised over the stroke
    return [(f"intruder_{object_id}_wing_{side}_hinge", bias, amp, 2 * np.pi * flap_hz, look.flap_phase_rad, 0.0)
            for side in ("left", "right")]


def _add_uav_intruder(spec: mujoco.MjSpec, object_id: int, ispec: IntruderSpec) -> mujoco.MjsBody:
    u = UAV_INTRUDER
    size = float(ispec.size_m)
    root = spec.worldbody.add_body(name=f"intruder_{object_id}", mocap=True, pos=[0, 0, -100])
    hx, hy, hz = (size * f for f in u.body_half_extent_per_size)
    root.add_geom(name=f"intruder_{object_id}_body", type=_G.mjGEOM_BOX, size=[hx, hy, hz],
                  rgba=list(u.body_rgba), **_NOCOLLIDE)
    arm = u.arm_length_m(size)
    r = u.rotor_radius_per_size * size
    a = arm / math.sqrt(2)
    for k, (sx, sy, _) in enumerate(UAV_ROTOR_XY_SPIN):
        x, y = sx * a, sy * a
        rgba = u.front_arm_rgba if x > 0 else u.arm_rgba
        root.add_geom(name=f"intruder_{object_id}_arm_{k}", type=_G.mjGEOM_CAPSULE, size=[0.04 * size, 0, 0],
                      fromto=[0, 0, 0, x, y, 0], rgba=list(rgba), **_NOCOLLIDE)
        root.add_geom(name=f"intruder_{object_id}_motor_{k}", type=_G.mjGEOM_CYLINDER,
                      size=[0.05 * size, 0.04 * size, 0], pos=[x, y, 0.02 * size], rgba=list(u.arm_rgba),
                      **_NOCOLLIDE)
        rotor = _part_body(root, f"intruder_{object_id}_rotor_{k}", [x, y, 0.07 * size], [0, 0, 1], 0.005,
                           [1e-5, 1e-5, 2e-5])
        rotor.add_geom(name=f"intruder_{object_id}_blade_{k}", type=_G.mjGEOM_BOX,
                       size=[r, u.blade_chord_per_radius * r / 2, 0.004 * size], rgba=list(u.blade_rgba),
                       **_NOCOLLIDE)
    return root


def _add_bird_intruder(spec: mujoco.MjSpec, object_id: int, ispec: IntruderSpec,
                       look: IntruderLook) -> mujoco.MjsBody:
    bp = bird_params(ispec.species)
    L = bp.body_length_m
    root = spec.worldbody.add_body(name=f"intruder_{object_id}", mocap=True, pos=[0, 0, -100])
    body_rgba, wing_rgba = _bird_colours(ispec, look)
    half_w = 0.11 * L
    root.add_geom(name=f"intruder_{object_id}_torso", type=_G.mjGEOM_ELLIPSOID, size=[0.3 * L, half_w, 0.1 * L],
                  rgba=body_rgba, **_NOCOLLIDE)
    root.add_geom(name=f"intruder_{object_id}_head", type=_G.mjGEOM_SPHERE, size=[0.08 * L, 0, 0],
                  pos=[0.32 * L, 0, 0.04 * L], rgba=body_rgba, **_NOCOLLIDE)
    root.add_geom(name=f"intruder_{object_id}_beak", type=_G.mjGEOM_CAPSULE, size=[0.015 * L, 0, 0],
                  fromto=[0.38 * L, 0, 0.04 * L, 0.46 * L, 0, 0.03 * L], rgba=[0.85, 0.65, 0.2, 1], **_NOCOLLIDE)
    root.add_geom(name=f"intruder_{object_id}_tail", type=_G.mjGEOM_BOX, size=[0.12 * L, 0.09 * L, 0.01 * L],
                  pos=[-0.36 * L, 0, 0.0], rgba=wing_rgba, **_NOCOLLIDE)
    half_span = bp.wingspan_m / 2 - half_w
    chord = bp.chord_m
    for side, sgn in (("left", 1.0), ("right", -1.0)):
        # Right wing's hinge axis is −x, so the same angle raises both wings symmetrically.
        wing = _part_body(root, f"intruder_{object_id}_wing_{side}", [0.05 * L, sgn * half_w, 0.03 * L],
                          [sgn, 0, 0], 0.01, [1e-5, 1e-5, 1e-5])
        wing.add_geom(name=f"intruder_{object_id}_wing_{side}_geom", type=_G.mjGEOM_BOX,
                      size=[chord / 2, half_span / 2, max(0.01 * chord, 0.002)],
                      pos=[0, sgn * half_span / 2, 0], rgba=wing_rgba, **_NOCOLLIDE)
    return root


def intruder_radius_m(kind: IntruderKind, ispec: IntruderSpec) -> float:
    """Radius of an intruder's bounding sphere for separation (m): a UAV's rotor-tip diagonal / 2, a bird's
    wingspan / 2."""
    if kind is IntruderKind.UAV:
        return float(ispec.size_m) / 2.0
    return bird_params(ispec.species).wingspan_m / 2.0


def _draw_intruders(scenario: Scenario, nominal: NominalPath, streams: SeedStreams,
                    source: str) -> list[tuple[IntruderMember, IntruderKind, IntruderLook]]:
    """Every intruder body in object-id order with its trajectory and look, from the run streams. Per
    ``IntruderSpec`` its own generator is drawn in this order: the trajectory (wandering, flock offsets), then each
    member's look."""
    out: list[tuple[IntruderMember, IntruderKind, IntruderLook]] = []
    next_id = 1
    for i, ispec in enumerate(scenario.intruders):
        key = f"intruders[{i}]"
        try:
            kind = IntruderKind(ispec.kind)
        except ValueError:
            raise ScenarioError(source, f"{key}.kind", "'uav' or 'bird'", ispec.kind) from None
        if kind is IntruderKind.UAV and not ispec.size_m > 0:
            raise ScenarioError(source, f"{key}.size_m", "a rotor-tip diagonal > 0 m", ispec.size_m)
        rng = _rng(streams.intruders[i])
        trajs = build_trajectories(ispec, nominal, rng, scenario.duration_s, source=source, key=key)
        for m, traj in enumerate(trajs):
            look = _draw_look(kind, rng)
            out.append((IntruderMember(next_id, ispec, traj, m, spec_index=i), kind, look))
            next_id += 1
    return out


def _part_motion(model: mujoco.MjModel, motions: list[tuple[str, float, float, float, float, float]]) -> PartMotion:
    j_ids = [model.joint(m[0]).id for m in motions]
    return PartMotion(
        qpos_adr=np.array([model.jnt_qposadr[j] for j in j_ids], dtype=np.int64),
        dof_adr=np.array([model.jnt_dofadr[j] for j in j_ids], dtype=np.int64),
        offset_rad=np.array([m[1] for m in motions], float),
        amplitude_rad=np.array([m[2] for m in motions], float),
        omega_radps=np.array([m[3] for m in motions], float),
        phase_rad=np.array([m[4] for m in motions], float),
        rate_radps=np.array([m[5] for m in motions], float),
    )


def _motions(drawn: list[tuple[IntruderMember, IntruderKind, IntruderLook]]) -> list:
    motions: list[tuple[str, float, float, float, float, float]] = []
    for member, kind, look in drawn:
        if kind is IntruderKind.UAV:
            motions += _uav_motions(member.object_id, look)
        else:
            motions += _bird_motions(member.object_id, member.spec, look)
    return motions


def reseed_world(world: World, run_seed: int) -> World:
    """``world`` flown with another run seed, without recompiling: the intruders' trajectories (wandering, flock
    offsets), rotor / wing-beat phases and bird tones are drawn again from ``run_seed``'s streams and written into
    the model (``geom_rgba``) and the part motion; texture, sky and structures stay. The returned World shares
    ``model`` and ``spec`` with ``world`` (the model is changed in place)."""
    scenario = world.scenario
    source = scenario.source or f"<scenario {scenario.name}>"
    streams = SeedStreams.from_seeds(world.world_seed, run_seed, len(scenario.intruders))
    drawn = _draw_intruders(scenario, world.nominal, streams, source)
    model = world.model
    bodies = []
    for (member, kind, look), old in zip(drawn, world.intruders, strict=True):
        bodies.append(IntruderBody(member, kind, old.body_id, old.mocap_id))
        if kind is IntruderKind.BIRD:
            body_rgba, wing_rgba = _bird_colours(member.spec, look)
            for names, rgba in ((BIRD_BODY_GEOMS, body_rgba), (BIRD_WING_GEOMS, wing_rgba)):
                for n in names:
                    model.geom_rgba[model.geom(f"intruder_{member.object_id}_{n}").id] = rgba
    return dataclasses.replace(world, seed=int(run_seed), streams=streams, intruders=tuple(bodies),
                               parts=_part_motion(model, _motions(drawn)))


def scenario_world_seed(scenario: Scenario) -> int:
    """The world seed of ``scenario``: ``world.seed``, or the scenario's ``seed`` when that is unset."""
    ws = getattr(scenario.world, "seed", None)
    return int(scenario.seed if ws is None else ws)


def build_world(scenario: Scenario, seed: int | None = None, *, world_seed: int | None = None,
                textures: bool = True) -> World:
    """Compile ``scenario`` into a MuJoCo world.

    ``seed``: the run seed (default ``scenario.seed``): intruder trajectories (wandering, flock offsets) and looks,
    and the IMU, camera and wind streams the simulation takes from ``World.streams``. ``world_seed`` (default
    ``scenario_world_seed(scenario)``): ground texture, sky and structures (``SeedStreams``). ``textures=False``
    (a world that is never rendered: ``Simulation(render=False)``): flat 8 × 8 px ground and sky textures instead
    of the generated ones (about 0.8 s per world built); nothing else changes, the physics and
    the geometry are the same.

    Raises ScenarioError / ValueError naming the offending field for inconsistent inputs (rates that do not divide
    the physics rate, a degenerate encounter, ...).
    """
    seed = int(scenario.seed if seed is None else seed)
    world_seed = scenario_world_seed(scenario) if world_seed is None else int(world_seed)
    source = scenario.source or f"<scenario {scenario.name}>"
    check_rates(scenario)
    streams = SeedStreams.from_seeds(world_seed, seed, len(scenario.intruders))
    nominal = NominalPath(scenario.ego, source=source)

    spec = mujoco.MjSpec()
    spec.modelname = f"uavtb_{scenario.name}"
    spec.option.timestep = 1.0 / float(scenario.timing.physics_hz)
    # Euler is required for the mj_step1 / mj_step2 split the simulation uses (sensors and control at one time).
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    _add_visual_settings(spec, scenario.ego.camera)
    _add_terrain(spec, scenario, streams, textures)
    _add_structures(spec, scenario.world.structures, _rng(streams.structures), _nominal_samples(nominal,
                    scenario.duration_s), scenario.world.ground_size_m / 2)
    _add_ego(spec, scenario)

    drawn = _draw_intruders(scenario, nominal, streams, source)
    for member, kind, look in drawn:
        if kind is IntruderKind.UAV:
            _add_uav_intruder(spec, member.object_id, member.spec)
        else:
            _add_bird_intruder(spec, member.object_id, member.spec, look)

    model = spec.compile()

    ego_id = model.body("ego").id
    jnt = model.joint("ego_free")
    bodies = []
    by_body: dict[int, tuple[int, IntruderKind]] = {}
    for member, kind, _ in drawn:
        bid = model.body(f"intruder_{member.object_id}").id
        bodies.append(IntruderBody(member, kind, bid, int(model.body_mocapid[bid])))
    # Every descendant of an intruder root maps to its id (body_rootid is the world child it hangs from).
    root_to = {b.body_id: (b.member.object_id, b.kind) for b in bodies}
    for b in range(model.nbody):
        root = int(model.body_rootid[b])
        if root in root_to:
            by_body[b] = root_to[root]
    return World(
        scenario=scenario, seed=seed, streams=streams, spec=spec, model=model, nominal=nominal, ego_body_id=ego_id,
        ego_qpos_adr=int(jnt.qposadr[0]), ego_dof_adr=int(jnt.dofadr[0]),
        actuator_ids=tuple(model.actuator(f"motor_{i}").id for i in range(4)), intruders=tuple(bodies),
        parts=_part_motion(model, _motions(drawn)), object_ids_by_body=by_body, world_seed=world_seed,
        ego_collision_geom_id=int(model.geom("ego_collision").id),
    )
