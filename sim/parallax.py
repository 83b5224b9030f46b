"""Translation parallax of a recording's static background: the image motion that a rotation compensation (a
perfect gyro, or the rotation homography H = K R K⁻¹) cannot remove, and how much of it a homography still leaves.

For a static point seen at pixel x with depth Z (along the optical axis) in a source frame s and a target frame t,
with camera poses (c_s, R_s) and (c_t, R_t) (``CameraPose``: position, rotation world←camera):

* true position in t:   x_t = π(K R_tᵀ (c_s + Z R_s K⁻¹ x − c_t))
* rotation position:    x_r = π(K R_tᵀ R_s K⁻¹ x)            (independent of Z: what the rotation explains)
* parallax:             x_t − x_r                             (what the camera's translation adds, ∝ 1/Z)

Points on one plane move by one homography whatever the translation; trees and buildings off the ground plane do
not. ``measure_recording`` renders the depth of each source frame at its recorded pose (``DepthRenderer``: the
recording's scenario rebuilt, intruders removed, MuJoCo's depth render), leaves out intruder pixels (the recorded
masks, dilated) and the sky (depth beyond ``SKY_DEPTH_M``), and summarises over the background pixels of every
frame pair: the true flow, the rotation flow, what one best image shift leaves (the paper's compensation), the
parallax, the parallax less its median (a rotation compensation plus one best shift), and the residual of a
homography fitted to the true correspondences by least squares, each on the ground plane and off it, and what the
ground plane's own homography leaves on the structures. ``uavtb
parallax`` prints it (README "Scenarios").
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from detector.errors import RecordingError
from detector.progress import progress_bar
from detector.recording import read_recording
from detector.types import CameraIntrinsics, CameraPose

#: Depths beyond this are the skybox (the ground plane ends at most 10 km out but the library's at 1 km; the far
#: clipping plane is 4 km): no parallax, left out of the background statistics and counted as sky.
SKY_DEPTH_M = 3000.0
#: A pixel whose depth is within this fraction of the ground plane's depth along its ray sees the ground plane.
GROUND_TOLERANCE = 0.02
MASK_DILATE_PX = 5  # intruder masks grown by this much (the anti-aliased rim and the PSF)
N_BANDS = 4  # image row bands of the per-band figures (parallax grows towards the bottom of a forward view)


@dataclass(frozen=True)
class BackgroundFlow:
    """Where the static points seen at ``points_px`` (2, N) in a source frame are in a target frame: ``true_px``
    (2, N), and ``rotation_px`` (2, N), where the camera's rotation alone would put them. Pixels, OpenCV axes."""

    points_px: np.ndarray
    true_px: np.ndarray
    rotation_px: np.ndarray

    @property
    def parallax_px(self) -> np.ndarray:
        """(2, N) image motion of the camera's translation: true − rotation."""
        return self.true_px - self.rotation_px


def _dehomogenise(p: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return p[:2] / p[2]


def background_flow(points_px: np.ndarray, depth_m: np.ndarray, intrinsics: CameraIntrinsics, src: CameraPose,
                    dst: CameraPose) -> BackgroundFlow:
    """The flow of static points at ``points_px`` (2, N) with z-depths ``depth_m`` (N,) (along the optical axis,
    m) from pose ``src`` to pose ``dst``. A point behind the target camera gets NaN."""
    k = intrinsics.matrix()
    k_inv = np.linalg.inv(k)
    x_h = np.vstack([np.asarray(points_px, float), np.ones(np.shape(points_px)[1])])
    rays = k_inv @ x_h  # z = 1: scaled by the z-depth they reach the point
    world = src.position_m[:, None] + src.rotation_world_from_cam @ (rays * np.asarray(depth_m, float)[None, :])
    cam_t = dst.rotation_world_from_cam.T @ (world - dst.position_m[:, None])
    true = _dehomogenise(k @ cam_t)
    true[:, cam_t[2] <= 1e-9] = np.nan
    h_rot = k @ dst.rotation_world_from_cam.T @ src.rotation_world_from_cam @ k_inv
    return BackgroundFlow(x_h[:2], true, _dehomogenise(h_rot @ x_h))


def ground_plane_depth_m(points_px: np.ndarray, intrinsics: CameraIntrinsics, pose: CameraPose) -> np.ndarray:
    """(N,) z-depth at which the rays through ``points_px`` (2, N) meet the ground plane z = 0; inf for rays that
    do not go down."""
    k_inv = np.linalg.inv(intrinsics.matrix())
    rays = k_inv @ np.vstack([np.asarray(points_px, float), np.ones(np.shape(points_px)[1])])
    down = -(pose.rotation_world_from_cam @ rays)[2]  # world z drop per metre of z-depth
    with np.errstate(divide="ignore"):
        return np.where(down > 1e-12, pose.position_m[2] / down, np.inf)


def homography_residual_px(src_px: np.ndarray, dst_px: np.ndarray, fit_on: np.ndarray | None = None) -> np.ndarray:
    """(N,) distance of each ``dst_px`` (2, N) from the image of ``src_px`` (2, N) under the homography fitted by
    least squares (cv2.findHomography, method 0) to the correspondences selected by ``fit_on`` ((N,) bool; None:
    all of them); NaN everywhere when fewer than 4 are selected or none fits."""
    src = np.ascontiguousarray(src_px.T, np.float64)
    dst = np.ascontiguousarray(dst_px.T, np.float64)
    sel = np.ones(src.shape[0], bool) if fit_on is None else np.asarray(fit_on, bool)
    hmat = cv2.findHomography(src[sel], dst[sel], 0)[0] if np.count_nonzero(sel) >= 4 else None
    if hmat is None:
        return np.full(src.shape[0], np.nan)
    proj = cv2.perspectiveTransform(src[None], hmat)[0]
    return np.hypot(*(proj - dst).T)


class DepthRenderer:
    """Z-depth images (H, W) float64, m, of a scenario's static world (terrain, structures; no intruders) seen from
    given camera poses, through the scenario's own camera (``ego_cam``: the same intrinsics and clipping planes)."""

    def __init__(self, scenario):
        import mujoco

        from sim.world import build_world

        self._mj = mujoco
        self.world = build_world(scenario)
        self.model = self.world.model
        self.data = mujoco.MjData(self.model)
        self._cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, "ego_cam")
        cam = scenario.ego.camera
        self._renderer = mujoco.Renderer(self.model, int(cam.height_px), int(cam.width_px))
        self._renderer.enable_depth_rendering()
        # Intruders far below the ground; the ego at the origin and unrotated, so that the camera's pose relative
        # to its body (model.cam_pos / cam_quat) is its world pose. The ego's own geoms are never drawn (group 3).
        self.data.mocap_pos[:] = [0.0, 0.0, -1000.0]
        adr = self.world.ego_qpos_adr
        self.data.qpos[adr:adr + 7] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]

    def depth(self, pose: CameraPose) -> np.ndarray:
        """(H, W) z-depth, m, at ``pose`` (OpenCV camera axes); the skybox reads the far plane (4 km)."""
        mj = self._mj
        r_mujoco = pose.rotation_world_from_cam @ np.diag([1.0, -1.0, -1.0])  # MuJoCo cameras look along -z, y up
        q = np.zeros(4)
        mj.mju_mat2Quat(q, np.ascontiguousarray(r_mujoco).reshape(-1))
        self.model.cam_pos[self._cam_id] = pose.position_m
        self.model.cam_quat[self._cam_id] = q
        mj.mj_forward(self.model, self.data)
        self._renderer.update_scene(self.data, camera="ego_cam")
        return self._renderer.render().astype(np.float64)

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> DepthRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class Spread:
    """Distribution of a per-pixel magnitude, px: median, 90th and 99th percentile, the fraction above 0.5 and
    1 px, over ``n`` pixels (NaN figures when ``n`` is 0)."""

    n: int
    p50_px: float
    p90_px: float
    p99_px: float
    above_half_px: float
    above_1_px: float

    @staticmethod
    def of(values_px: np.ndarray) -> Spread:
        a = np.asarray(values_px, float)
        a = a[np.isfinite(a)]
        if a.size == 0:
            return Spread(0, math.nan, math.nan, math.nan, math.nan, math.nan)
        p50, p90, p99 = np.percentile(a, [50, 90, 99])
        return Spread(int(a.size), float(p50), float(p90), float(p99), float((a > 0.5).mean()),
                      float((a > 1.0).mean()))


@dataclass(frozen=True)
class ParallaxReport:
    """``measure_recording``'s figures for one recording: the magnitudes (px per ``gap_frames`` frames) over the
    textured background pixels of ``pairs`` frame pairs, sampled every ``stride_px`` pixels.

    ``flow``: true image motion; ``rotation``: its rotation part; ``shift_residual``: true motion less its median
    (what one best image shift leaves); ``parallax``: true less rotation; ``rotation_shift_residual``: parallax
    less its median (rotation compensation plus one best shift); ``homography_residual``: what the least-squares
    homography of the true correspondences leaves. ``*_ground`` / ``*_off_plane``: on the ground plane and off it
    (structures); ``ground_homography_residual_off_plane``: what the homography of the ground plane (fitted to the
    ground pixels only, as a RANSAC fit to features on a mostly-ground view settles on) leaves on the structures;
    ``parallax_by_band``: the parallax per row band (top to bottom, rows given by ``band_rows``).
    ``sky_fraction``: of the non-intruder pixels, those that see the sky; ``off_plane_fraction``: of the
    background pixels, those that see structures."""

    recording: str
    scenario_name: str
    pairs: int
    gap_frames: int
    stride_px: int
    sky_fraction: float
    off_plane_fraction: float
    flow: Spread
    rotation: Spread
    shift_residual: Spread
    parallax: Spread
    rotation_shift_residual: Spread
    homography_residual: Spread
    parallax_ground: Spread
    parallax_off_plane: Spread
    homography_residual_ground: Spread
    homography_residual_off_plane: Spread
    ground_homography_residual_off_plane: Spread
    band_rows: tuple[tuple[int, int], ...]
    parallax_by_band: tuple[Spread, ...]

    def to_dict(self) -> dict:
        """The report as plain JSON types; figures of an empty selection (NaN) are None."""

        def clean(x):
            if isinstance(x, dict):
                return {k: clean(v) for k, v in x.items()}
            if isinstance(x, list | tuple):
                return [clean(v) for v in x]
            return None if isinstance(x, float) and math.isnan(x) else x

        return clean(dataclasses.asdict(self))


def measure_recording(path: str | Path, *, gap_frames: int = 1, step: int = 1, stride_px: int = 4,
                      max_pairs: int | None = None, progress: bool | None = False) -> ParallaxReport:
    """Parallax figures of the recording at ``path`` (a simulated one: it needs the camera poses, the masks and
    the scenario in meta.json), over the frame pairs (t − ``gap_frames``, t) for every ``step``-th t (at most
    ``max_pairs`` of them), on a grid of every ``stride_px``-th pixel; ``progress``: a progress bar (None: as the
    enclosing ``progress_enabled`` says). Raises RecordingError naming what is missing."""
    from scenarios.loader import scenario_from_dict

    rec = read_recording(path)
    if not rec.meta.get("scenario"):
        raise RecordingError(f"{rec.path / 'meta.json'}: expected the simulated scenario (key 'scenario') to render "
                             "the depth from, found none (a real flight has no depth to measure the parallax with)")
    if not rec.has_masks:
        raise RecordingError(f"{rec.path}: expected intruder masks (masks/) to leave the intruders out, found none")
    if gap_frames < 1 or step < 1 or stride_px < 1:
        raise ValueError(f"measure_recording: expected gap_frames, step, stride_px >= 1, found {gap_frames}, "
                         f"{step}, {stride_px}")
    scenario = scenario_from_dict(rec.meta["scenario"], str(rec.path / "meta.json"))
    intr = rec.intrinsics
    w, h = intr.width_px, intr.height_px
    vv, uu = np.mgrid[stride_px // 2:h:stride_px, stride_px // 2:w:stride_px]
    points = np.vstack([uu.ravel(), vv.ravel()]).astype(float)
    band = np.minimum(vv.ravel() * N_BANDS // h, N_BANDS - 1)
    grow = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * MASK_DILATE_PX + 1,) * 2)
    targets = list(range(gap_frames, len(rec), step))[:max_pairs]
    if not targets:
        raise RecordingError(f"{rec.path}: expected more than {gap_frames} frames to pair, found {len(rec)}")
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("flow", "rot", "shift", "par", "rotshift", "homo",
                                                           "plane", "ground", "band")}
    sky_px = 0
    with DepthRenderer(scenario) as renderer, progress_bar(len(targets), rec.path.name, enabled=progress,
                                                           unit="pair") as bar:
        for t in targets:
            src, dst = rec.frame(t - gap_frames), rec.frame(t, load_images=False)
            if src.pose is None or dst.pose is None:
                raise RecordingError(f"{rec.path / 'frames.csv'}: expected camera poses on frames {src.index} and "
                                     f"{dst.index}, found none")
            depth = renderer.depth(src.pose)[vv, uu].ravel()
            fg = src.instance_ids if src.instance_ids is not None else np.zeros((h, w), np.int32)
            fg = cv2.dilate((fg > 0).astype(np.uint8), grow)[vv, uu].ravel() > 0
            sky = depth > SKY_DEPTH_M
            keep = ~fg & ~sky
            sky_px += int(np.count_nonzero(sky & ~fg))
            z_ground = ground_plane_depth_m(points, intr, src.pose)
            flow = background_flow(points[:, keep], depth[keep], intr, src.pose, dst.pose)
            ok = np.all(np.isfinite(flow.true_px), axis=0)
            true, rot, x0 = flow.true_px[:, ok], flow.rotation_px[:, ok], flow.points_px[:, ok]
            motion, par = true - x0, true - rot
            parts["flow"].append(np.hypot(*motion))
            parts["rot"].append(np.hypot(*(rot - x0)))
            parts["shift"].append(np.hypot(*(motion - np.median(motion, axis=1, keepdims=True))))
            parts["par"].append(np.hypot(*par))
            parts["rotshift"].append(np.hypot(*(par - np.median(par, axis=1, keepdims=True))))
            on_ground = (np.abs(depth - z_ground) <= GROUND_TOLERANCE * z_ground)[keep][ok]
            parts["homo"].append(homography_residual_px(x0, true))
            parts["plane"].append(homography_residual_px(x0, true, fit_on=on_ground))
            parts["ground"].append(on_ground)
            parts["band"].append(band[keep][ok])
            bar.update(1)
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    ground = cat["ground"]
    n_bg = ground.size
    return ParallaxReport(
        recording=str(rec.path), scenario_name=rec.scenario_name, pairs=len(targets), gap_frames=gap_frames,
        stride_px=stride_px, sky_fraction=sky_px / max(sky_px + n_bg, 1),
        off_plane_fraction=float(np.count_nonzero(~ground)) / max(n_bg, 1),
        flow=Spread.of(cat["flow"]), rotation=Spread.of(cat["rot"]), shift_residual=Spread.of(cat["shift"]),
        parallax=Spread.of(cat["par"]), rotation_shift_residual=Spread.of(cat["rotshift"]),
        homography_residual=Spread.of(cat["homo"]), parallax_ground=Spread.of(cat["par"][ground]),
        parallax_off_plane=Spread.of(cat["par"][~ground]), homography_residual_ground=Spread.of(cat["homo"][ground]),
        homography_residual_off_plane=Spread.of(cat["homo"][~ground]),
        ground_homography_residual_off_plane=Spread.of(cat["plane"][~ground]),
        band_rows=tuple((b * h // N_BANDS, (b + 1) * h // N_BANDS - 1) for b in range(N_BANDS)),
        parallax_by_band=tuple(Spread.of(cat["par"][cat["band"] == b]) for b in range(N_BANDS)),
    )


_ROWS = (("flow", "true image motion"), ("rotation", "its rotation part"),
         ("shift_residual", "left by one best image shift"), ("parallax", "parallax (left by the rotation)"),
         ("rotation_shift_residual", "left by rotation + one shift"),
         ("homography_residual", "left by a least-squares homography"), ("parallax_ground", "parallax, ground"),
         ("parallax_off_plane", "parallax, structures"), ("homography_residual_ground", "homography, ground"),
         ("homography_residual_off_plane", "homography, structures"),
         ("ground_homography_residual_off_plane", "ground-plane homography, structures"))


def format_report(r: ParallaxReport) -> str:
    """A Markdown table of ``r`` (px per ``gap_frames`` frames)."""
    unit = "px/frame" if r.gap_frames == 1 else f"px per {r.gap_frames} frames"
    lines = [f"{r.scenario_name or r.recording}: {r.pairs} frame pairs, every {r.stride_px} px; sky "
             f"{100 * r.sky_fraction:.0f} % of the non-intruder pixels, structures {100 * r.off_plane_fraction:.0f} "
             f"% of the background ({unit})", "",
             "| background motion | median | p90 | p99 | > 0.5 px | > 1 px |", "|---|---|---|---|---|---|"]

    def row(label: str, s: Spread) -> str:
        if s.n == 0:
            return f"| {label} | – | – | – | – | – |"
        return (f"| {label} | {s.p50_px:.3f} | {s.p90_px:.3f} | {s.p99_px:.3f} | {100 * s.above_half_px:.1f} % | "
                f"{100 * s.above_1_px:.1f} % |")

    lines += [row(label, getattr(r, key)) for key, label in _ROWS]
    lines += [row(f"parallax, rows {a}–{b} ({s.n} px)", s)
              for (a, b), s in zip(r.band_rows, r.parallax_by_band, strict=True)]
    return "\n".join(lines)


def cmd_parallax(args) -> int:
    reports = []
    for path in args.recordings:
        r = measure_recording(path, gap_frames=args.gap, step=args.step, stride_px=args.stride,
                              progress=not args.no_progress)
        reports.append(r)
        print(format_report(r) + "\n")
    if args.json is not None:
        args.json.write_text(json.dumps([r.to_dict() for r in reports], indent=1, allow_nan=False) + "\n")
    return 0
