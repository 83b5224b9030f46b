"""Fly a scenario and write what the camera and IMU saw: a recording folder (``export``), an annotated MP4 with a
contact sheet (``render``), or both from one simulation run (``run_and_write``, used by ``uavtb demo``).

The recording format is ``detector/recording.py`` / ``docs/recording-format.md``. The simulation is
``sim.simulation.Simulation`` (contract: ``docs/contracts/sim_api.md``), flown on its scripted path.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import platform
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from detector.errors import UavtbError
from detector.geometry import matrix_from_quat_wxyz
from detector.progress import progress_bar
from detector.recording import RecordingWriter
from detector.types import CameraFrame, IntruderKind
from scenarios.loader import override_duration, scenario_to_dict
from scenarios.schema import Scenario

# BGR colours of the ground-truth boxes per intruder kind
_KIND_COLOUR_BGR = {IntruderKind.UAV: (40, 40, 255), IntruderKind.BIRD: (255, 200, 0)}
_VERSION_PACKAGES = ("uavtb", "mujoco", "numpy", "opencv-python-headless", "filterpy", "gymnasium", "pyyaml")


class VideoWriteError(UavtbError, RuntimeError):
    """The MP4 could not be written or does not read back."""


@dataclass(frozen=True)
class ExportResult:
    """What ``run_and_write`` wrote. Paths are None for outputs that were not asked for."""

    scenario_name: str
    seed: int
    n_frames: int
    duration_s: float
    recording_dir: Path | None
    video_path: Path | None
    contact_sheet_path: Path | None
    frames_with_objects: int  # frames in which at least one intruder is visible (ground truth)


def package_versions() -> dict[str, str]:
    """Versions of the packages that shape a recording (provenance for meta.json)."""
    out = {"python": platform.python_version()}
    for name in _VERSION_PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def rotation_body_from_cam(ego_quat_wxyz: np.ndarray, rotation_world_from_cam: np.ndarray) -> np.ndarray:
    """Camera-to-body mounting from the true poses of one instant: R_body←cam = R_world←bodyᵀ · R_world←cam,
    re-orthonormalised (SVD) so float noise does not leave a slightly non-rotation matrix in meta.json."""
    r = matrix_from_quat_wxyz(ego_quat_wxyz).T @ np.asarray(rotation_world_from_cam, float)
    u, _, vt = np.linalg.svd(r)
    r = u @ vt
    r = np.round(r, 12) + 0.0  # exact 0 and ±1 for the usual axis-aligned mounting (readable meta.json; +0.0: no -0)
    return r


def annotate(frame: CameraFrame, label_offset_px: int = 0) -> np.ndarray:
    """BGR image (H, W, 3) uint8 of the frame with its ground-truth boxes, labelled with kind, id and range.
    ``label_offset_px`` moves each label that many pixels further from its box (clear of outlines drawn around
    it, as in the closed loop's video)."""
    if frame.rgb is not None:
        img = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR)
    else:
        img = cv2.cvtColor(frame.gray, cv2.COLOR_GRAY2BGR)
    h, w = img.shape[:2]
    scale = max(0.35, w / 1600.0)
    for obj in frame.objects:
        b = obj.box
        colour = _KIND_COLOUR_BGR.get(obj.kind, (0, 255, 0))
        # a box of a few pixels is invisible in a video: draw at least a 12-px square around it
        pad_x = max(0, (12 - b.width_px) // 2)
        pad_y = max(0, (12 - b.height_px) // 2)
        cv2.rectangle(img, (b.x0 - pad_x - 1, b.y0 - pad_y - 1), (b.x1 + pad_x + 1, b.y1 + pad_y + 1), colour, 1)
        label = f"{obj.kind.value}#{obj.object_id} {obj.range_m:.0f} m"
        above = b.y0 - pad_y - 4 - label_offset_px
        ty = above if above > 10 else b.y1 + pad_y + 12 + label_offset_px
        cv2.putText(img, label, (max(0, b.x0 - pad_x), ty), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)
    cv2.putText(img, f"t={frame.t_s:5.2f} s  #{frame.index}", (6, h - 8), cv2.FONT_HERSHEY_SIMPLEX, scale,
                (255, 255, 255), 1, cv2.LINE_AA)
    return img


def contact_sheet(images_bgr: list[np.ndarray], columns: int = 4, tile_width_px: int = 320) -> np.ndarray:
    """Grid of BGR images (each scaled to ``tile_width_px`` wide), row-major, black padding. (H, W, 3) uint8."""
    if not images_bgr:
        raise ValueError("contact_sheet: expected at least one image, found none")
    h0, w0 = images_bgr[0].shape[:2]
    tile_h = round(h0 * tile_width_px / w0)
    tiles = [cv2.resize(im, (tile_width_px, tile_h), interpolation=cv2.INTER_AREA) for im in images_bgr]
    rows = -(-len(tiles) // columns)
    sheet = np.zeros((rows * tile_h, columns * tile_width_px, 3), np.uint8)
    for i, t in enumerate(tiles):
        r, c = divmod(i, columns)
        sheet[r * tile_h:(r + 1) * tile_h, c * tile_width_px:(c + 1) * tile_width_px] = t
    return sheet


def verify_video(path: Path) -> int:
    """Read an MP4 back with cv2.VideoCapture; returns the number of frames decoded. Raises VideoWriteError when
    the file does not open or holds no frame."""
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise VideoWriteError(f"{path}: expected a playable MP4, found a file OpenCV cannot open")
        n = 0
        while True:
            ok, _ = cap.read()
            if not ok:
                break
            n += 1
    finally:
        cap.release()
    if n == 0:
        raise VideoWriteError(f"{path}: expected at least one decodable frame, found none")
    return n


def open_mp4_writer(path: Path, fps: float, size_wh: tuple[int, int]) -> cv2.VideoWriter:
    """An OpenCV MP4 writer ('mp4v', the codec every OpenCV build here has) for BGR frames of ``size_wh`` =
    (width, height) pixels at ``fps`` frames per second. Raises VideoWriteError when none can be opened."""
    video = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), tuple(int(x) for x in size_wh))
    if not video.isOpened():
        raise VideoWriteError(f"{path}: expected an MP4 writer (OpenCV 'mp4v'), found none available")
    return video


def run_and_write(
    scenario: Scenario,
    *,
    recording_dir: str | Path | None = None,
    video_dir: str | Path | None = None,
    seconds: float | None = None,
    seed: int | None = None,
    progress: bool = True,
    sheet_tiles: int = 12,
) -> ExportResult:
    """Fly ``scenario`` (scripted path, optionally cut to ``seconds``, with ``seed`` instead of the scenario's) and
    write a recording to ``recording_dir`` and/or ``<video_dir>/<name>.mp4`` + ``<name>_contact.png``, from one
    simulation run. Returns an ExportResult with the paths and frame counts."""
    from sim.simulation import Simulation  # imported here: MuJoCo / GL start only when something is flown

    if recording_dir is None and video_dir is None:
        raise ValueError("run_and_write: expected recording_dir and/or video_dir, found neither")
    sc = override_duration(scenario, seconds)
    seed_used = sc.seed if seed is None else int(seed)
    sc = dataclasses.replace(sc, seed=seed_used)
    writer: RecordingWriter | None = None
    video: cv2.VideoWriter | None = None
    video_path = sheet_path = None
    rec_path = Path(recording_dir) if recording_dir is not None else None
    sheet_images: list[np.ndarray] = []
    frames_with_objects = 0
    n_written = 0
    with Simulation(sc, seed=seed_used, render=True) as sim:
        n = sim.n_frames
        sheet_at = set(np.linspace(0, n - 1, min(sheet_tiles, n)).round().astype(int).tolist())
        if video_dir is not None:
            vdir = Path(video_dir)
            vdir.mkdir(parents=True, exist_ok=True)
            video_path = vdir / f"{sc.name}.mp4"
            sheet_path = vdir / f"{sc.name}_contact.png"
            video = open_mp4_writer(video_path, float(sc.ego.camera.rate_hz),
                                    (sim.intrinsics.width_px, sim.intrinsics.height_px))
        try:
            with progress_bar(n, sc.name, enabled=progress) as bar:
                for _ in range(n):
                    step = sim.step_frame()
                    frame = step.frame
                    if frame.objects:
                        frames_with_objects += 1
                    if rec_path is not None:
                        if writer is None:
                            writer = RecordingWriter(
                                rec_path, sim.intrinsics,
                                rotation_body_from_cam(step.ego.quat_wxyz, frame.pose.rotation_world_from_cam),
                                camera_rate_hz=sc.ego.camera.rate_hz, imu_rate_hz=sc.ego.imu.rate_hz,
                                scenario=scenario_to_dict(sc), scenario_name=sc.name, seed=seed_used,
                                versions=package_versions(),
                                extra_meta={"scenario_source": sc.source, "physics_hz": sc.timing.physics_hz},
                            )
                        writer.write_frame(frame, step.imu)
                    if video is not None:
                        img = annotate(frame)
                        video.write(img)
                        if frame.index in sheet_at:
                            sheet_images.append(img)
                    n_written += 1
                    bar.update(1)
        finally:
            if writer is not None:
                writer.close()
            if video is not None:
                video.release()
    if video_path is not None:
        verify_video(video_path)
        if not cv2.imwrite(str(sheet_path), contact_sheet(sheet_images)):
            raise VideoWriteError(f"{sheet_path}: could not write the contact-sheet PNG")
    return ExportResult(sc.name, seed_used, n_written, sc.duration_s, rec_path, video_path, sheet_path,
                        frames_with_objects)


def export_recording(scenario: Scenario, out_dir: str | Path, *, seconds: float | None = None,
                     seed: int | None = None, progress: bool = True) -> ExportResult:
    """Write a recording of ``scenario`` to ``out_dir`` (see run_and_write)."""
    return run_and_write(scenario, recording_dir=out_dir, seconds=seconds, seed=seed, progress=progress)


def render_video(scenario: Scenario, out_dir: str | Path, *, seconds: float | None = None, seed: int | None = None,
                 progress: bool = True) -> ExportResult:
    """Write ``<out_dir>/<name>.mp4`` (ground-truth boxes drawn) and ``<name>_contact.png`` (see run_and_write)."""
    return run_and_write(scenario, video_dir=out_dir, seconds=seconds, seed=seed, progress=progress)
