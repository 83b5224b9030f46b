"""Recordings: a folder of camera frames, IMU samples and (for simulated flights) ground truth.

The format is documented for users in ``docs/recording-format.md`` (a real flight, video + IMU log, can be converted
into it). This module is pure numpy / OpenCV / csv / json: ``detector/`` never imports MuJoCo, so a recording can be
replayed through any detector on a machine without the simulator.

Layout (``NNNNNN`` = zero-padded frame index, 6 digits)::

    meta.json            intrinsics, resolution, camera-to-body mounting, rates, scenario, seed, versions
    frames.csv           index, t_s, camera pose (optional), true dx_px, dy_px (optional)
    frames/NNNNNN.png    8-bit RGB (or single-channel gray) camera frame
    gray/NNNNNN.png      optional: the detector's gray image when it is not the luma of the RGB frame
    imu.csv              t_s, gyro_{x,y,z}_radps, accel_{x,y,z}_mps2 (body frame: x fwd, y left, z up)
    masks/NNNNNN.png     optional: 16-bit instance ids (0 = background, k = intruder id k)
    objects.csv          optional: one row per visible ground-truth object per frame

Writing: ``RecordingWriter`` (a context manager). Reading: ``read_recording(path) -> Recording``, iterable frame by
frame with lazy PNG loading; each item carries the IMU samples since the previous frame.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from detector.errors import RecordingError
from detector.geometry import matrix_from_quat_wxyz, quat_wxyz_from_matrix
from detector.types import (
    Box,
    CameraFrame,
    CameraIntrinsics,
    CameraPose,
    FrameMotion,
    GroundTruthObject,
    ImuSample,
    IntruderKind,
)

FORMAT_NAME = "uavtb-recording"
FORMAT_VERSION = 1

IMU_COLUMNS = ("t_s", "gyro_x_radps", "gyro_y_radps", "gyro_z_radps", "accel_x_mps2", "accel_y_mps2", "accel_z_mps2")
FRAME_COLUMNS = (
    "index", "t_s",
    "cam_x_m", "cam_y_m", "cam_z_m",  # camera position, world frame
    "cam_qw", "cam_qx", "cam_qy", "cam_qz",  # rotation world <- camera (OpenCV camera axes), unit quaternion
    "dx_px", "dy_px",  # true background shift since the previous frame
)
FRAME_REQUIRED_COLUMNS = ("index", "t_s")
OBJECT_COLUMNS = (
    "frame", "id", "kind", "x0", "y0", "x1", "y1", "area_px", "range_m", "center_u_px", "center_v_px", "visible_px",
)

# Camera axes (x right, y down, z forward) expressed in the body frame (x fwd, y left, z up) for a camera looking
# straight ahead: the mounting of a forward camera with no tilt. Columns are the camera axes.
FORWARD_CAMERA_BODY_FROM_CAM = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


# how closely the shift implied by two recorded camera poses must match the recorded dx_px, dy_px for the reader to
# attach the poses' homography to the true motion (the writer's own round trip agrees to about 1e-9 px)
POSE_SHIFT_AGREEMENT_PX = 0.01


def frame_file_name(index: int) -> str:
    """``NNNNNN.png`` for a frame index (0 <= index < 10**6)."""
    if not 0 <= index < 1_000_000:
        raise ValueError(f"frame index: expected 0 <= index < 1000000, found {index}")
    return f"{index:06d}.png"


def luma(rgb: np.ndarray) -> np.ndarray:
    """Gray image from an (H, W, 3) uint8 RGB image: OpenCV's BT.601 luma, Y = 0.299 R + 0.587 G + 0.114 B
    (rounded), shape (H, W) uint8. This is the gray image a reader gets from an RGB frame."""
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)


def _num(x: float) -> str:
    """Shortest text that reads back as exactly the same float (repr round-trips)."""
    return repr(float(x))


# ---------------------------------------------------------------------------------------------------------- writer
class RecordingWriter:
    """Writes a recording folder frame by frame.

    Parameters
    ----------
    out_dir: the recording folder (created; existing recording files in it are overwritten).
    intrinsics: pinhole intrinsics of the frames.
    rotation_body_from_cam: (3, 3) rotation taking camera-frame vectors (OpenCV axes) to the body/IMU frame
        (x fwd, y left, z up): the camera-to-IMU mounting the ego-motion estimator needs to turn gyro rates into
        pixel motion.
    camera_rate_hz, imu_rate_hz: nominal rates (the time stamps are authoritative).
    scenario: the fully resolved scenario as a JSON-able dict (or None for a real flight); ``scenario_name``, ``seed``.
    versions: package name -> version string, stored as provenance.
    extra_meta: further JSON-able entries for meta.json (must not shadow the standard keys).

    ``meta.json`` is written by ``close()`` (with the frame count), so a folder without it is an unfinished recording.
    """

    def __init__(
        self,
        out_dir: str | Path,
        intrinsics: CameraIntrinsics,
        rotation_body_from_cam: np.ndarray = FORWARD_CAMERA_BODY_FROM_CAM,
        *,
        camera_rate_hz: float | None = None,
        imu_rate_hz: float | None = None,
        scenario: dict | None = None,
        scenario_name: str = "",
        seed: int | None = None,
        versions: dict[str, str] | None = None,
        extra_meta: dict | None = None,
    ):
        r = np.asarray(rotation_body_from_cam, dtype=float)
        if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
            raise ValueError(f"rotation_body_from_cam: expected a 3x3 rotation matrix, found {r.tolist()}")
        self.out_dir = Path(out_dir)
        self.intrinsics = intrinsics
        self._meta = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "resolution": {"width_px": intrinsics.width_px, "height_px": intrinsics.height_px},
            "intrinsics": {
                "width_px": intrinsics.width_px, "height_px": intrinsics.height_px,
                "fx_px": float(intrinsics.fx_px), "fy_px": float(intrinsics.fy_px),
                "cx_px": float(intrinsics.cx_px), "cy_px": float(intrinsics.cy_px),
            },
            "rotation_body_from_cam": r.tolist(),
            "camera_rate_hz": camera_rate_hz,
            "imu_rate_hz": imu_rate_hz,
            "scenario_name": scenario_name,
            "scenario": scenario,
            "seed": seed,
            "versions": dict(versions or {}),
        }
        for key in extra_meta or {}:
            if key in self._meta:
                raise ValueError(f"extra_meta: key {key!r} shadows a standard meta.json key")
        self._meta.update(extra_meta or {})
        for sub in ("frames", "gray", "masks"):
            d = self.out_dir / sub
            if d.is_dir():  # stale files from an earlier, longer recording would be read back as frames
                for p in d.glob("*.png"):
                    p.unlink()
        (self.out_dir / "frames").mkdir(parents=True, exist_ok=True)
        for stale in ("meta.json", "objects.csv"):
            (self.out_dir / stale).unlink(missing_ok=True)
        self._frames_f = open(self.out_dir / "frames.csv", "w", newline="")
        self._imu_f = open(self.out_dir / "imu.csv", "w", newline="")
        self._objects_f = None
        self._frames_csv = csv.writer(self._frames_f, lineterminator="\n")
        self._imu_csv = csv.writer(self._imu_f, lineterminator="\n")
        self._objects_csv = None
        self._frames_csv.writerow(FRAME_COLUMNS)
        self._imu_csv.writerow(IMU_COLUMNS)
        self._n_frames = 0
        self._last_t_s = -math.inf
        self._last_imu_t_s = -math.inf
        self._has_masks = False
        self._has_objects = False
        self._has_true_motion = False
        self._has_pose = False
        self._has_gray = False
        self._closed = False

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def n_frames(self) -> int:
        return self._n_frames

    def write_imu(self, samples: Sequence[ImuSample]) -> None:
        """Append IMU samples (strictly increasing time stamps, on the camera's clock)."""
        for s in samples:
            if not s.t_s > self._last_imu_t_s:
                raise ValueError(f"IMU sample: expected t_s > {self._last_imu_t_s}, found {s.t_s}")
            self._last_imu_t_s = s.t_s
            g = np.asarray(s.gyro_radps, dtype=float)
            a = np.asarray(s.accel_mps2, dtype=float)
            self._imu_csv.writerow([_num(s.t_s), *map(_num, g), *map(_num, a)])

    def write_frame(self, frame: CameraFrame, imu: Sequence[ImuSample] = ()) -> None:
        """Append one frame and the IMU samples that arrived since the previous frame (written first).

        Frame indices must be 0, 1, 2, ... in order. ``frame.rgb`` (H, W, 3) uint8 is stored when present, else
        ``frame.gray``; the gray image is stored separately only when it is not the luma of the RGB image, so the
        reader always gives back exactly the gray image the detector saw.
        """
        if self._closed:
            raise ValueError("RecordingWriter: write_frame after close()")
        if frame.index != self._n_frames:
            raise ValueError(f"frame index: expected {self._n_frames} (consecutive from 0), found {frame.index}")
        if not frame.t_s > self._last_t_s:
            raise ValueError(f"frame {frame.index} t_s: expected > {self._last_t_s}, found {frame.t_s}")
        h, w = self.intrinsics.height_px, self.intrinsics.width_px
        self.write_imu(imu)
        name = frame_file_name(frame.index)
        gray = frame.gray
        if gray is None or gray.shape != (h, w) or gray.dtype != np.uint8:
            raise ValueError(
                f"frame {frame.index} gray: expected ({h}, {w}) uint8, found "
                f"{None if gray is None else (gray.shape, gray.dtype)} (was the simulation built with render=False?)"
            )
        if frame.rgb is not None:
            if frame.rgb.shape != (h, w, 3) or frame.rgb.dtype != np.uint8:
                raise ValueError(f"frame {frame.index} rgb: expected ({h}, {w}, 3) uint8, found "
                                 f"{frame.rgb.shape} {frame.rgb.dtype}")
            _imwrite(self.out_dir / "frames" / name, cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR))
            if self._has_gray or not np.array_equal(luma(frame.rgb), gray):
                if not self._has_gray:
                    (self.out_dir / "gray").mkdir(exist_ok=True)
                    # earlier frames were luma-exact; store them too so the gray/ folder is complete
                    for i in range(self._n_frames):
                        rgb_i = cv2.cvtColor(cv2.imread(str(self.out_dir / "frames" / frame_file_name(i))),
                                             cv2.COLOR_BGR2RGB)
                        _imwrite(self.out_dir / "gray" / frame_file_name(i), luma(rgb_i))
                    self._has_gray = True
                _imwrite(self.out_dir / "gray" / name, gray)
        else:
            _imwrite(self.out_dir / "frames" / name, gray)
        if frame.instance_ids is not None:
            ids = np.asarray(frame.instance_ids)
            if ids.shape != (h, w) or ids.min(initial=0) < 0 or ids.max(initial=0) > 65535:
                raise ValueError(f"frame {frame.index} instance_ids: expected ({h}, {w}) ids in 0..65535, found "
                                 f"shape {ids.shape} range {ids.min(initial=0)}..{ids.max(initial=0)}")
            if not self._has_masks:
                (self.out_dir / "masks").mkdir(exist_ok=True)
                self._has_masks = True
            _imwrite(self.out_dir / "masks" / name, ids.astype(np.uint16))
        row = [str(frame.index), _num(frame.t_s)]
        if frame.pose is not None:
            q = quat_wxyz_from_matrix(frame.pose.rotation_world_from_cam)
            row += [*map(_num, frame.pose.position_m), *map(_num, q)]
            self._has_pose = True
        else:
            row += [""] * 7
        if frame.true_motion is not None:
            row += [_num(frame.true_motion.dx_px), _num(frame.true_motion.dy_px)]
            self._has_true_motion = True
        else:
            row += ["", ""]
        self._frames_csv.writerow(row)
        if frame.instance_ids is not None or frame.objects:
            self._write_objects(frame)
        self._n_frames += 1
        self._last_t_s = frame.t_s

    def _write_objects(self, frame: CameraFrame) -> None:
        if self._objects_csv is None:
            self._objects_f = open(self.out_dir / "objects.csv", "w", newline="")
            self._objects_csv = csv.writer(self._objects_f, lineterminator="\n")
            self._objects_csv.writerow(OBJECT_COLUMNS)
            self._has_objects = True
        for o in frame.objects:
            b = o.box
            self._objects_csv.writerow([
                frame.index, o.object_id, o.kind.value, b.x0, b.y0, b.x1, b.y1, b.area_px, _num(o.range_m),
                _num(o.center_px[0]), _num(o.center_px[1]), o.visible_px,
            ])

    def close(self) -> None:
        """Flush the CSV files and write meta.json. Idempotent."""
        if self._closed:
            return
        self._closed = True
        for f in (self._frames_f, self._imu_f, self._objects_f):
            if f is not None:
                f.close()
        meta = dict(self._meta)
        meta.update({
            "n_frames": self._n_frames,
            "has_masks": self._has_masks,
            "has_objects": self._has_objects,
            "has_true_motion": self._has_true_motion,
            "has_pose": self._has_pose,
            "has_gray": self._has_gray,
        })
        (self.out_dir / "meta.json").write_text(json.dumps(meta, indent=2, sort_keys=False) + "\n")


def _imwrite(path: Path, image: np.ndarray) -> None:
    # PNG compression level 1: several times faster than the default 3 and nearly as small for camera images
    if not cv2.imwrite(str(path), image, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
        raise RecordingError(f"{path}: could not write the PNG file")


# ---------------------------------------------------------------------------------------------------------- reader
@dataclass(frozen=True)
class RecordedFrame:
    """One step of a recording: the frame and the IMU samples with previous frame t_s < t_s <= this frame's t_s
    (for frame 0: every sample with t_s <= its t_s)."""

    frame: CameraFrame
    imu: tuple[ImuSample, ...]


@dataclass(frozen=True)
class ImuLog:
    """All IMU samples as arrays: ``t_s`` (N,), ``gyro_radps`` (N, 3), ``accel_mps2`` (N, 3), body frame."""

    t_s: np.ndarray
    gyro_radps: np.ndarray
    accel_mps2: np.ndarray

    def __len__(self) -> int:
        return len(self.t_s)

    def samples(self, start: int = 0, stop: int | None = None) -> tuple[ImuSample, ...]:
        """ImuSample objects for rows start..stop-1."""
        stop = len(self.t_s) if stop is None else stop
        return tuple(ImuSample(float(self.t_s[i]), self.gyro_radps[i].copy(), self.accel_mps2[i].copy())
                     for i in range(start, stop))


class Recording:
    """A recording folder opened for reading (use ``read_recording``). CSV files and meta.json are read and checked
    when it is opened; PNG images are read lazily, one frame at a time.

    Attributes: ``path``, ``meta`` (dict), ``intrinsics``, ``rotation_body_from_cam`` (3, 3), ``frame_times_s``
    (n_frames,), ``imu`` (ImuLog), ``has_masks``, ``has_objects``, ``has_true_motion``, ``scenario_name``, ``seed``.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_dir():
            raise RecordingError(f"{self.path}: expected a recording folder, found "
                                 f"{'a file' if self.path.exists() else 'nothing'}")
        self.meta = self._read_meta()
        self.intrinsics = self._parse_intrinsics()
        self.rotation_body_from_cam = self._parse_rotation()
        self._frame_rows = self._read_frames_csv()
        self.frame_times_s = np.array([r["t_s"] for r in self._frame_rows], dtype=float)
        self.imu = self._read_imu()
        self.has_masks = (self.path / "masks").is_dir()
        self.has_gray = (self.path / "gray").is_dir()
        self._objects = self._read_objects()
        self.has_objects = self._objects is not None
        self.has_true_motion = any(r["motion"] is not None for r in self._frame_rows)
        self.scenario_name = str(self.meta.get("scenario_name") or "")
        self.seed = self.meta.get("seed")
        # IMU rows belonging to each frame: (prev t, t]; frame 0 takes everything up to its time stamp
        ends = np.searchsorted(self.imu.t_s, self.frame_times_s, side="right")
        self._imu_bounds = [(0 if i == 0 else int(ends[i - 1]), int(ends[i])) for i in range(len(ends))]

    # -- parsing -----------------------------------------------------------------------------------------------
    def _read_meta(self) -> dict:
        p = self.path / "meta.json"
        if not p.is_file():
            raise RecordingError(f"{p}: expected the recording's meta.json (intrinsics, resolution, mounting), "
                                 f"found no such file")
        try:
            meta = json.loads(p.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise RecordingError(f"{p}: expected valid JSON, found a syntax error: {e}") from None
        if not isinstance(meta, dict):
            raise RecordingError(f"{p}: expected a JSON object, found {type(meta).__name__}")
        fmt = meta.get("format_version")
        if fmt != FORMAT_VERSION:
            raise RecordingError(f"{p}: format_version: expected {FORMAT_VERSION}, found {fmt!r}")
        return meta

    def _parse_intrinsics(self) -> CameraIntrinsics:
        p = self.path / "meta.json"
        k = self.meta.get("intrinsics")
        keys = ("width_px", "height_px", "fx_px", "fy_px", "cx_px", "cy_px")
        if not isinstance(k, dict) or any(key not in k for key in keys):
            raise RecordingError(f"{p}: intrinsics: expected an object with {', '.join(keys)}, found {k!r}")
        try:
            w, h = int(k["width_px"]), int(k["height_px"])
            vals = [float(k[key]) for key in keys[2:]]
        except (TypeError, ValueError):
            raise RecordingError(f"{p}: intrinsics: expected numbers for {', '.join(keys)}, found {k!r}") from None
        if w <= 0 or h <= 0 or not all(math.isfinite(v) for v in vals) or vals[0] <= 0 or vals[1] <= 0:
            raise RecordingError(f"{p}: intrinsics: expected positive size and focal lengths, found {k!r}")
        return CameraIntrinsics(w, h, *vals)

    def _parse_rotation(self) -> np.ndarray:
        p = self.path / "meta.json"
        raw = self.meta.get("rotation_body_from_cam")
        try:
            r = np.array(raw, dtype=float)
        except (TypeError, ValueError):
            r = np.zeros(0)
        if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-4) or np.linalg.det(r) < 0:
            raise RecordingError(f"{p}: rotation_body_from_cam: expected a 3x3 rotation matrix (camera axes in "
                                 f"the body frame), found {raw!r}")
        return r

    def _read_csv(self, name: str, required: Sequence[str], *, optional_file: bool = False) -> list[dict] | None:
        p = self.path / name
        if not p.is_file():
            if optional_file:
                return None
            raise RecordingError(f"{p}: expected a CSV file with columns {', '.join(required)}, found no such file")
        with open(p, newline="") as f:
            reader = csv.DictReader(f)
            header = reader.fieldnames or []
            missing = [c for c in required if c not in header]
            if missing:
                raise RecordingError(f"{p}: expected columns {', '.join(required)}, found header {header} "
                                     f"(missing {', '.join(missing)})")
            return list(reader)

    def _read_frames_csv(self) -> list[dict]:
        p = self.path / "frames.csv"
        rows = self._read_csv("frames.csv", FRAME_REQUIRED_COLUMNS)
        out = []
        last_t = -math.inf
        for line, row in enumerate(rows, start=2):
            try:
                index = int(row["index"])
                t_s = float(row["t_s"])
                pose = None
                if all(row.get(c) not in (None, "") for c in FRAME_COLUMNS[2:9]):
                    pos = np.array([float(row[c]) for c in FRAME_COLUMNS[2:5]])
                    rot = matrix_from_quat_wxyz([float(row[c]) for c in FRAME_COLUMNS[5:9]])
                    pose = CameraPose(pos, rot)
                motion = None
                if row.get("dx_px") not in (None, "") and row.get("dy_px") not in (None, ""):
                    motion = FrameMotion(float(row["dx_px"]), float(row["dy_px"]))
            except (TypeError, ValueError) as e:
                raise RecordingError(f"{p}: line {line}: expected numbers, found {dict(row)!r} ({e})") from None
            if index != len(out):
                raise RecordingError(f"{p}: line {line}: index: expected {len(out)} (consecutive from 0), "
                                     f"found {index}")
            if not t_s > last_t:
                raise RecordingError(f"{p}: line {line}: t_s: expected increasing time stamps (> {last_t}), "
                                     f"found {t_s}")
            last_t = t_s
            out.append({"index": index, "t_s": t_s, "pose": pose, "motion": motion})
        if not out:
            raise RecordingError(f"{p}: expected at least one frame row, found none")
        # with both camera poses recorded, the true motion also carries the rotation's per-pixel homography
        # (FrameMotion.homography_prev_from_cur) for detectors that compensate per pixel; only where the poses
        # agree with the recorded shift (a converted flight may take its poses and its shifts from different
        # sources, and then the recorded shift is what the user gave as the truth)
        for prev, row in zip(out, out[1:], strict=False):
            if row["motion"] is not None and prev["pose"] is not None and row["pose"] is not None:
                rot = prev["pose"].rotation_world_from_cam.T @ row["pose"].rotation_world_from_cam
                try:
                    from_poses = FrameMotion.from_rotation(rot, self.intrinsics)
                except ValueError:
                    continue
                dx, dy = row["motion"].dx_px, row["motion"].dy_px
                if math.hypot(from_poses.dx_px - dx, from_poses.dy_px - dy) <= POSE_SHIFT_AGREEMENT_PX:
                    row["motion"] = FrameMotion(dx, dy, from_poses.homography_prev_from_cur)
        n_meta = self.meta.get("n_frames")
        if n_meta is not None and n_meta != len(out):
            raise RecordingError(f"{p}: expected {n_meta} frame rows (meta.json n_frames), found {len(out)}")
        return out

    def _read_imu(self) -> ImuLog:
        p = self.path / "imu.csv"
        rows = self._read_csv("imu.csv", IMU_COLUMNS)
        try:
            data = np.array([[float(r[c]) for c in IMU_COLUMNS] for r in rows], dtype=float).reshape(-1, 7)
        except (TypeError, ValueError) as e:
            raise RecordingError(f"{p}: expected numeric columns {', '.join(IMU_COLUMNS)}, found a bad value "
                                 f"({e})") from None
        if not np.all(np.isfinite(data)):
            bad = int(np.argwhere(~np.isfinite(data))[0, 0]) + 2
            raise RecordingError(f"{p}: line {bad}: expected finite numbers, found {rows[bad - 2]!r}")
        if len(data) > 1 and not np.all(np.diff(data[:, 0]) > 0):
            bad = int(np.argmax(np.diff(data[:, 0]) <= 0)) + 3
            raise RecordingError(f"{p}: line {bad}: t_s: expected strictly increasing time stamps, found "
                                 f"{data[bad - 2, 0]} after {data[bad - 3, 0]}")
        return ImuLog(data[:, 0].copy(), data[:, 1:4].copy(), data[:, 4:7].copy())

    def _read_objects(self) -> dict[int, list[GroundTruthObject]] | None:
        p = self.path / "objects.csv"
        # only the box is required: hand-labelled real footage may lack range, area and centre (empty -> nan/box)
        rows = self._read_csv("objects.csv", OBJECT_COLUMNS[:7], optional_file=True)
        if rows is None:
            return None
        by_frame: dict[int, list[GroundTruthObject]] = {}
        for line, r in enumerate(rows, start=2):
            try:
                x0, y0, x1, y1 = (int(r[c]) for c in ("x0", "y0", "x1", "y1"))
                area = int(r.get("area_px") or (x1 - x0 + 1) * (y1 - y0 + 1))
                box = Box(x0, y0, x1, y1, area)
                obj = GroundTruthObject(
                    object_id=int(r["id"]),
                    kind=IntruderKind(r["kind"]),
                    box=box,
                    range_m=float(r.get("range_m") or "nan"),
                    center_px=(float(r.get("center_u_px") or "nan"), float(r.get("center_v_px") or "nan")),
                    visible_px=int(r.get("visible_px") or box.area_px),
                )
                frame = int(r["frame"])
            except (TypeError, ValueError) as e:
                raise RecordingError(f"{p}: line {line}: expected frame, id (int), kind (uav|bird), box (int), "
                                     f"range_m (float), found {dict(r)!r} ({e})") from None
            if not 0 <= frame < len(self._frame_rows):
                raise RecordingError(f"{p}: line {line}: frame: expected 0..{len(self._frame_rows) - 1}, "
                                     f"found {frame}")
            by_frame.setdefault(frame, []).append(obj)
        return by_frame

    # -- access ------------------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._frame_rows)

    @property
    def n_frames(self) -> int:
        return len(self._frame_rows)

    def _load_png(self, sub: str, index: int, flags: int) -> np.ndarray:
        p = self.path / sub / frame_file_name(index)
        if not p.is_file():
            raise RecordingError(f"{p}: expected the PNG of frame {index} (frames.csv lists it), found no such file")
        img = cv2.imread(str(p), flags)
        if img is None:
            raise RecordingError(f"{p}: expected a readable PNG image, found an unreadable file")
        return img

    def imu_between(self, index: int) -> tuple[ImuSample, ...]:
        """The IMU samples of frame ``index``: previous frame t_s < t_s <= this frame's t_s."""
        start, stop = self._imu_bounds[index]
        return self.imu.samples(start, stop)

    def frame(self, index: int, *, load_images: bool = True) -> CameraFrame:
        """Frame ``index`` (0-based) as a CameraFrame: gray (H, W) uint8, rgb (H, W, 3) uint8 or None,
        instance_ids (H, W) int32 or None, objects, intrinsics, pose and true_motion where recorded."""
        if not 0 <= index < len(self._frame_rows):
            raise IndexError(f"frame index: expected 0..{len(self._frame_rows) - 1}, found {index}")
        row = self._frame_rows[index]
        h, w = self.intrinsics.height_px, self.intrinsics.width_px
        gray = rgb = ids = None
        if load_images:
            img = self._load_png("frames", index, cv2.IMREAD_UNCHANGED)
            if img.dtype != np.uint8 or img.shape[:2] != (h, w) or img.ndim not in (2, 3):
                raise RecordingError(f"{self.path / 'frames' / frame_file_name(index)}: expected an 8-bit "
                                     f"{w}x{h} image (meta.json intrinsics), found shape {img.shape} {img.dtype}")
            if img.ndim == 3:
                rgb = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB if img.shape[2] == 4 else cv2.COLOR_BGR2RGB)
                gray = (self._load_png("gray", index, cv2.IMREAD_GRAYSCALE) if self.has_gray else luma(rgb))
            else:
                gray = img
            if self.has_masks:
                m = self._load_png("masks", index, cv2.IMREAD_UNCHANGED)
                if m.shape != (h, w) or m.dtype not in (np.uint8, np.uint16):
                    raise RecordingError(f"{self.path / 'masks' / frame_file_name(index)}: expected a {w}x{h} "
                                         f"single-channel 8/16-bit PNG, found shape {m.shape} {m.dtype}")
                ids = m.astype(np.int32)
        else:
            gray = np.zeros((0, 0), np.uint8)
        objects = tuple(self._objects.get(index, ())) if self._objects is not None else ()
        return CameraFrame(
            index=index, t_s=row["t_s"], gray=gray, rgb=rgb, instance_ids=ids, objects=objects,
            intrinsics=self.intrinsics, pose=row["pose"], true_motion=row["motion"],
        )

    def __getitem__(self, index: int) -> RecordedFrame:
        if index < 0:
            index += len(self)
        return RecordedFrame(self.frame(index), self.imu_between(index))

    def __iter__(self) -> Iterator[RecordedFrame]:
        for i in range(len(self)):
            yield self[i]

    def iter_frames(self, *, load_images: bool = True) -> Iterator[RecordedFrame]:
        """Like iteration, optionally without reading any PNG (ground truth and IMU only)."""
        for i in range(len(self)):
            yield RecordedFrame(self.frame(i, load_images=load_images), self.imu_between(i))


def read_recording(path: str | Path) -> Recording:
    """Open a recording folder; raises RecordingError naming the file, the expected and the found content."""
    return Recording(path)
