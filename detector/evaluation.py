"""Running detectors over sequences and scoring them: recordings (detector/recording.py) or synthetic sequences.

``evaluate_sequences`` runs every named detector frame by frame over each sequence (each frame is read once and
given to all detectors), with the motion from the IMU EKF (``MotionSource.IMU``, the default) or the recorded true
shift (``MotionSource.TRUTH``, to tell estimator errors from detector errors), scores them (detector/scoring.py),
measures the steady-state frames/s of ``process`` alone (over the scored frames: the warm-up frames, in which the
model is initialised and the numba kernels are compiled on first use, are not timed), and optionally compares
pairs of detectors mask by mask and box by box (``fixed~rtl`` whenever both run). Results are keyed by the
sequence's name: a recording's path.

``synthetic_sequence`` makes a textured background translated by smooth IMU-like sub-pixel motion (or seen through a
rotating camera), with small moving objects and sensor noise, with exact ground truth: used by the unit tests and the
benchmark. ``synthetic_imu`` gives a rotating-camera sequence's IMU stream (gyro and accelerometer at
``imu_rate_hz`` from a still pre-flight segment on), consistent with the rotation the frames show.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from detector.base import make_detector
from detector.errors import RecordingError
from detector.progress import progress_bar
from detector.scoring import DetectionScore, DetectionScorer, MotionError, motion_error, pool_scores
from detector.types import (
    Box,
    CameraFrame,
    CameraIntrinsics,
    Detections,
    FrameMotion,
    GroundTruthObject,
    ImuSample,
    IntruderKind,
)

ORACLE_NAMES = frozenset({"oracle"})
# detectors that use the motion argument (the others ignore it: their ego-motion error is not theirs to report)
MOTION_USING = frozenset({"sw", "sw-carry", "sw-subpix", "homo-imu", "sw-warp", "fixed", "rtl"})


class MotionSource(enum.Enum):
    IMU = "imu"  # EgoMotionEstimator on the recording's IMU samples (what a flight has)
    TRUTH = "truth"  # the recorded true background shift (simulated recordings only)


def display_name(name: str) -> str:
    """Detector name as printed in reports: the oracle is always marked as such."""
    return f"{name} (ORACLE: ground truth)" if name in ORACLE_NAMES else name


# -------------------------------------------------------------------------------------------- synthetic sequences
@dataclass(frozen=True)
class SyntheticConfig:
    """A synthetic sequence: ``n_frames`` of ``width_px`` × ``height_px``; background motion per frame
    dx = amp_x·sin(2π t / period) + drift_x (pixels, t in frames; likewise y with a quarter-period phase); 0 for a
    static camera. ``objects`` square intruders of ``object_size_px`` moving ``object_speed_px`` per frame.
    ``texture_sigma_px``: blur of the noise texture (smaller = sharper background). ``rotating_camera`` (implied by
    ``roll_deg_per_frame`` != 0): a rotating camera instead of a translated image (``synthetic_sequence``).

    The IMU of a rotating camera (``synthetic_imu``): ``imu_rate_hz`` samples from ``imu_preflight_s`` of rest
    before frame 0 on; gyro white noise ``gyro_noise_density_radps_rthz`` and a constant turn-on bias drawn with
    std ``gyro_turn_on_bias_radps`` per axis, accelerometer white noise ``accel_noise_density_mps2_rthz`` (the
    defaults: scenarios' ``ImuConfig``)."""

    width_px: int = 320
    height_px: int = 240
    n_frames: int = 60
    amp_x_px: float = 2.5
    amp_y_px: float = 1.2
    drift_x_px: float = 0.4
    drift_y_px: float = -0.2
    period_frames: float = 40.0
    objects: int = 3
    object_size_px: int = 8
    object_speed_px: float = 1.5
    texture_sigma_px: float = 2.0
    noise_dn: float = 1.5
    first_object_frame: int = 3  # objects enter after the model is initialised (else they leave ghosts)
    seed: int = 0
    roll_deg_per_frame: float = 0.0
    rotating_camera: bool = False
    imu_rate_hz: float = 500.0
    imu_preflight_s: float = 2.0
    gyro_noise_density_radps_rthz: float = 1.7e-4
    gyro_turn_on_bias_radps: float = 0.005
    accel_noise_density_mps2_rthz: float = 2.0e-3

    @property
    def rotates(self) -> bool:
        """Whether the frames are seen through a rotating camera (else the image translates)."""
        return self.rotating_camera or self.roll_deg_per_frame != 0.0


SYNTHETIC_CAMERA_RATE_HZ = 30.0  # frame i is at t_s = i / 30
SYNTHETIC_HFOV_DEG = 70.0
# the synthetic camera's mounting for its IMU: a forward camera with no tilt (docs/recording-format.md), the
# estimator's default (detector.egomotion.FORWARD_CAMERA_CAM_FROM_BODY is its transpose)
SYNTHETIC_ROTATION_BODY_FROM_CAM = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def _background_path(cfg: SyntheticConfig) -> tuple[np.ndarray, np.ndarray, CameraIntrinsics,
                                                     list[np.ndarray] | None]:
    """(dx, dy (n_frames,) px per frame, intrinsics, rotations): the per-frame shifts of the config and, for a
    rotating camera, each frame's reference camera ← camera rotation (3, 3); a yaw by atan(c_x / f) moves the
    principal point's scene by the accumulated shift c_x (likewise pitch and c_y), plus the roll."""
    t = np.arange(cfg.n_frames, dtype=float)
    dx = cfg.amp_x_px * np.sin(2 * np.pi * t / cfg.period_frames) + cfg.drift_x_px
    dy = cfg.amp_y_px * np.sin(2 * np.pi * t / cfg.period_frames + np.pi / 2) + cfg.drift_y_px
    dx[0] = dy[0] = 0.0
    intr = CameraIntrinsics.from_hfov(cfg.width_px, cfg.height_px, SYNTHETIC_HFOV_DEG)
    if not cfg.rotates:
        return dx, dy, intr, None
    cx, cy = np.cumsum(dx), np.cumsum(dy)
    rotations = [_rotation_xyz(math.atan2(cy[i], intr.fy_px), math.atan2(-cx[i], intr.fx_px),
                               math.radians(cfg.roll_deg_per_frame * i)) for i in range(cfg.n_frames)]
    return dx, dy, intr, rotations


def synthetic_sequence(cfg: SyntheticConfig = SyntheticConfig()) -> list[CameraFrame]:
    """Frames (gray (H, W) uint8, instance_ids, objects, true_motion) of a translated texture with moving squares.

    A background point at texture position X is seen at X + c_t, c_t = Σ d (so the true motion of frame t is d_t,
    docs/algorithm.md's sign); frames are sampled from the texture by bilinear interpolation at the exact offset.

    With ``cfg.rotates`` (``rotating_camera``, or ``roll_deg_per_frame`` != 0) the camera rotates instead (70°
    HFOV, a far textured plane): yaw and pitch by the angles whose shifts at the principal point are about
    (d_x, d_y), plus the roll about the optical axis per frame; frames are the plane seen through the camera
    (bilinear), related by H = K R K⁻¹, and true_motion is ``FrameMotion.from_rotation`` with its homography, as
    the simulator's. ``synthetic_imu(cfg)`` gives the IMU stream of that rotation.
    """
    rng = np.random.default_rng(cfg.seed)
    h, w = cfg.height_px, cfg.width_px
    dx, dy, intr, rotations = _background_path(cfg)
    cx, cy = np.cumsum(dx), np.cumsum(dy)
    k_inv = np.linalg.inv(intr.matrix())
    if rotations is not None:
        # the texture must hold every frame's corners: their directions, projected about the texture's centre
        corners = k_inv @ np.array([[0.0, w, 0.0, w], [0.0, 0.0, h, h], [1.0, 1.0, 1.0, 1.0]])
        over = 0.0
        for rot in rotations:
            d = rot @ corners
            over = max(over, float(np.max(np.abs(intr.fx_px * d[0] / d[2]) - w / 2)),
                       float(np.max(np.abs(intr.fy_px * d[1] / d[2]) - h / 2)))
        margin = int(math.ceil(over)) + 8
    else:
        margin = int(math.ceil(max(np.abs(cx).max(), np.abs(cy).max()))) + 8
    th, tw = h + 2 * margin, w + 2 * margin
    tex = cv2.GaussianBlur(rng.normal(0.0, 1.0, (th, tw)).astype(np.float32), (0, 0), cfg.texture_sigma_px)
    tex += cv2.GaussianBlur(rng.normal(0.0, 1.0, (th, tw)).astype(np.float32), (0, 0), 4 * cfg.texture_sigma_px) * 2
    tex = cv2.normalize(tex, None, 40.0, 200.0, cv2.NORM_MINMAX)
    objs = []
    for i in range(cfg.objects):
        ang = rng.uniform(0, 2 * np.pi)
        objs.append((rng.uniform(0.2 * w, 0.8 * w), rng.uniform(0.2 * h, 0.8 * h),
                     cfg.object_speed_px * math.cos(ang), cfg.object_speed_px * math.sin(ang),
                     15.0 if i % 2 == 0 else 245.0))
    frames = []
    k_tex = np.array([[intr.fx_px, 0.0, tw / 2.0], [0.0, intr.fy_px, th / 2.0], [0.0, 0.0, 1.0]])
    for i in range(cfg.n_frames):
        if rotations is None:
            # image(u) = tex(u - c_t + margin): warpAffine with the inverse map
            m = np.float32([[1, 0, margin - cx[i]], [0, 1, margin - cy[i]]])
            img = cv2.warpAffine(tex, m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
            motion = FrameMotion(float(dx[i]), float(dy[i]))
        else:
            # image(u) = tex(K_tex R_t K⁻¹ u): the plane at infinity seen through the rotated camera
            img = cv2.warpPerspective(tex, k_tex @ rotations[i] @ k_inv, (w, h),
                                      flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
            motion = (FrameMotion(0.0, 0.0) if i == 0 else
                      FrameMotion.from_rotation(rotations[i - 1].T @ rotations[i], intr))
        ids = np.zeros((h, w), np.int32)
        gts = []
        for j, (x0, y0, vx, vy, val) in enumerate(objs if i >= cfg.first_object_frame else ()):
            # bounce inside the frame so every object stays visible
            px = x0 + vx * i
            py = y0 + vy * i
            span_x, span_y = w - cfg.object_size_px - 2, h - cfg.object_size_px - 2
            px = abs((px - 1) % (2 * span_x) - span_x) + 1
            py = abs((py - 1) % (2 * span_y) - span_y) + 1
            c0, r0 = int(round(px)), int(round(py))
            c1, r1 = c0 + cfg.object_size_px - 1, r0 + cfg.object_size_px - 1
            img[r0:r1 + 1, c0:c1 + 1] = val
            ids[r0:r1 + 1, c0:c1 + 1] = j + 1
            n = cfg.object_size_px**2
            gts.append(GroundTruthObject(j + 1, IntruderKind.UAV, Box(c0, r0, c1, r1, n), 50.0 + 10 * j,
                                         ((c0 + c1) / 2, (r0 + r1) / 2), n))
        img = img + rng.normal(0.0, cfg.noise_dn, img.shape)
        gray = np.clip(np.rint(img), 0, 255).astype(np.uint8)
        frames.append(CameraFrame(index=i, t_s=i / SYNTHETIC_CAMERA_RATE_HZ, gray=gray, instance_ids=ids, objects=tuple(gts),
                                  intrinsics=intr, true_motion=motion))
    return frames


def synthetic_imu(cfg: SyntheticConfig) -> list[tuple[float, tuple[ImuSample, ...]]]:
    """The IMU stream of a rotating-camera sequence (``cfg.rotates``): (frame t_s, the samples with t_s in
    (previous frame, this frame]) per frame, frame 0 with every sample up to t = 0 (the still pre-flight segment
    of ``imu_preflight_s``); the input of ``detector.egomotion.estimate_motions``. Raises ValueError for a
    translated image (no camera rotation shows a translation over the whole field of view).

    The camera turns at a constant rate between frames: over (t_{i-1}, t_i] the rotation vector of
    R_{i-1}ᵀ R_i (previous camera ← current camera, ``synthetic_sequence``'s rotations) divided by the frame
    interval, in camera axes; the body rate is that turned into body axes by ``SYNTHETIC_ROTATION_BODY_FROM_CAM``
    (a forward camera). Gyro: that rate + the turn-on bias + white noise; accelerometer: gravity (+z in a level
    body) in the body's current orientation (the reference camera is level) + white noise. The noise comes from
    its own generator of ``cfg.seed``: the frames are the same with or without the IMU."""
    from scipy.spatial.transform import Rotation, Slerp

    if not cfg.rotates:
        raise ValueError("synthetic_imu: expected a rotating camera (rotating_camera=True or roll_deg_per_frame "
                         "!= 0), found a translated image")
    if not (cfg.imu_rate_hz > 0 and cfg.imu_preflight_s >= 0):
        raise ValueError(f"synthetic_imu: expected imu_rate_hz > 0 and imu_preflight_s >= 0, found "
                         f"{cfg.imu_rate_hz} and {cfg.imu_preflight_s}")
    _dx, _dy, _intr, rotations = _background_path(cfg)
    frame_t = np.arange(cfg.n_frames) / SYNTHETIC_CAMERA_RATE_HZ
    dt_imu = 1.0 / cfg.imu_rate_hz
    t = np.arange(-round(cfg.imu_preflight_s * cfg.imu_rate_hz), int(frame_t[-1] * cfg.imu_rate_hz) + 1) * dt_imu
    # the camera's orientation at each sample: still before frame 0, then the constant rate of each frame interval
    # (Slerp over the frame knots is exactly that); the rate is the interval's rotation vector over its length
    key_rots = Rotation.from_matrix(np.stack(rotations))
    if cfg.n_frames > 1:
        cam_rot = Slerp(frame_t, key_rots)(np.clip(t, 0.0, frame_t[-1]))
        rates_cam = (key_rots[:-1].inv() * key_rots[1:]).as_rotvec() * SYNTHETIC_CAMERA_RATE_HZ  # (n - 1, 3)
        interval = np.searchsorted(frame_t, t, side="left") - 1  # sample in (t_{i-1}, t_i] → rate of interval i - 1
        rate_cam = np.where((interval >= 0)[:, None], rates_cam[np.clip(interval, 0, None)], 0.0)
    else:
        cam_rot = key_rots[np.zeros(t.size, dtype=int)]
        rate_cam = np.zeros((t.size, 3))
    r_bc = SYNTHETIC_ROTATION_BODY_FROM_CAM
    rate_body = rate_cam @ r_bc.T
    # world (= the reference body, level) ← body = (ref body ← ref cam)(ref cam ← cam)(cam ← body)
    world_from_body = r_bc @ cam_rot.as_matrix() @ r_bc.T
    accel = np.einsum("nji,j->ni", world_from_body, np.array([0.0, 0.0, 9.80665]))
    rng = np.random.default_rng([cfg.seed, 1])
    gyro = (rate_body + rng.normal(0.0, cfg.gyro_turn_on_bias_radps, 3)
            + rng.normal(0.0, cfg.gyro_noise_density_radps_rthz * math.sqrt(cfg.imu_rate_hz), rate_body.shape))
    accel = accel + rng.normal(0.0, cfg.accel_noise_density_mps2_rthz * math.sqrt(cfg.imu_rate_hz), accel.shape)
    samples = [ImuSample(float(ts), g, a) for ts, g, a in zip(t, gyro, accel, strict=True)]
    ends = np.searchsorted(t, frame_t + 1e-9, side="right")
    starts = np.concatenate(([0], ends[:-1]))
    return [(float(ft), tuple(samples[a:b])) for ft, a, b in zip(frame_t, starts, ends, strict=True)]


def _rotation_xyz(pitch_rad: float, yaw_rad: float, roll_rad: float) -> np.ndarray:
    """Reference camera ← camera rotation (OpenCV axes: x right, y down, z forward): roll about z, then pitch about
    x, then yaw about y. (3, 3) float64."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cyw, syw = math.cos(yaw_rad), math.sin(yaw_rad)
    rz = np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    ry = np.array([[cyw, 0.0, syw], [0.0, 1.0, 0.0], [-syw, 0.0, cyw]])
    return ry @ rx @ rz


# ------------------------------------------------------------------------------------------------- sequences
@dataclass(frozen=True)
class SourceInfo:
    """What a sequence was made from, where known: the scenario name ("" when unknown: a real flight, a synthetic
    sequence) and the seed it was flown with."""

    scenario_name: str = ""
    seed: int | None = None

    @property
    def description(self) -> str:
        """``scenario NAME, seed N`` (the parts known), or ""."""
        parts = ([f"scenario {self.scenario_name}"] if self.scenario_name else []) + (
            [f"seed {self.seed}"] if self.seed is not None else [])
        return ", ".join(parts)


@dataclass(frozen=True)
class FrameSource:
    """What the evaluator runs on: a name (the key of its results: a recording's path), a frame iterator factory,
    per-frame IMU-estimated motion (or None), and what it was made from (``info``)."""

    name: str
    n_frames: int
    frames: Callable[[], Iterator[CameraFrame]]  # a fresh iterator over the frames per call
    imu_motions: tuple[FrameMotion, ...] | None = None
    has_ground_truth: bool = True  # instance masks present (the oracle and the pixel scores need them)
    info: SourceInfo = SourceInfo()


def sequence_from_frames(name: str, frames: Sequence[CameraFrame],
                         imu_motions: Sequence[FrameMotion] | None = None) -> FrameSource:
    """Wrap in-memory frames (e.g. ``synthetic_sequence``) for ``evaluate_sequences``."""
    return FrameSource(name, len(frames), lambda: iter(frames), None if imu_motions is None else tuple(imu_motions))


def sequence_from_recording(path) -> FrameSource:
    """Open a recording (raises RecordingError when malformed) and run the IMU EKF over its IMU log. The source is
    named by the recording's path (two recordings of one scenario, e.g. with other seeds, stay apart)."""
    from detector.egomotion import estimate_recording_motions
    from detector.recording import read_recording

    rec = read_recording(path)
    motions = tuple(estimate_recording_motions(rec))

    def frames() -> Iterator[CameraFrame]:
        for i in range(rec.n_frames):
            yield rec.frame(i)

    return FrameSource(str(path), rec.n_frames, frames, motions, has_ground_truth=rec.has_masks,
                       info=SourceInfo(rec.scenario_name, rec.seed))


# ------------------------------------------------------------------------------------------------- evaluation
@dataclass(frozen=True)
class Agreement:
    """Frame-by-frame comparison of two detectors: pixels whose masks differ, frames whose box lists differ
    (``differing_boxes`` counts boxes in either list without an identical box in the other)."""

    differing_pixels: int
    differing_boxes: int
    frames: int
    frames_identical: int


@dataclass(frozen=True)
class DetectorRun:
    """One detector on one sequence: its score, the frames it processed, and its steady-state speed:
    ``timed_frames`` (the frames after the warm-up) took ``process_time_s`` of ``process`` in all."""

    detector: str
    score: DetectionScore
    frames: int
    timed_frames: int
    process_time_s: float

    @property
    def fps(self) -> float:
        """Steady-state frames/s (warm-up excluded); NaN when no frame was timed."""
        if self.timed_frames == 0:
            return float("nan")
        return self.timed_frames / self.process_time_s if self.process_time_s > 0 else float("inf")


@dataclass(frozen=True)
class Evaluation:
    """Runs per sequence and detector, pooled scores, ego-motion error per sequence, and pairwise agreement."""

    detectors: tuple[str, ...]
    motion_source: MotionSource
    warmup_frames: int
    runs: dict[str, dict[str, DetectorRun]] = field(default_factory=dict)  # sequence → detector → run
    sources: dict[str, SourceInfo] = field(default_factory=dict)  # sequence → what it was made from
    motion_errors: dict[str, MotionError | None] = field(default_factory=dict)  # sequence → estimator error
    agreement: dict[str, Agreement] = field(default_factory=dict)  # "a~b" → pooled agreement

    def pooled(self, detector: str) -> DetectionScore:
        return pool_scores([r[detector].score for r in self.runs.values()])

    def pooled_fps(self, detector: str) -> float:
        """Steady-state frames/s over every sequence's timed frames (warm-up excluded); NaN when none."""
        frames = sum(r[detector].timed_frames for r in self.runs.values())
        t = sum(r[detector].process_time_s for r in self.runs.values())
        if frames == 0:
            return float("nan")
        return frames / t if t > 0 else float("inf")

    def pooled_motion_error(self) -> MotionError | None:
        errs = [e for e in self.motion_errors.values() if e is not None and e.frames]
        if not errs:
            return None
        total = errs[0]
        for e in errs[1:]:
            total = total + e
        return total


def _boxes_differ(a: tuple[Box, ...], b: tuple[Box, ...]) -> int:
    sa, sb = set(a), set(b)
    return len(sa ^ sb)


def default_pairs(detectors: Sequence[str]) -> list[tuple[str, str]]:
    """Pairs compared by default: fixed~rtl when both run (the bit-exactness check of the RTL core)."""
    return [("fixed", "rtl")] if "fixed" in detectors and "rtl" in detectors else []


def evaluate_sequences(sequences: Sequence[FrameSource], detectors: Sequence[str],
                       motion_source: MotionSource = MotionSource.IMU, warmup_frames: int = 10,
                       pairs: Sequence[tuple[str, str]] | None = None, detector_params: dict | None = None,
                       on_frame=None, progress: bool | None = None,
                       clock: Callable[[], float] = time.perf_counter) -> Evaluation:
    """Run and score ``detectors`` (registry names) on every sequence (each name once: results are keyed by it).
    ``detector_params``: name → kwargs. ``on_frame(sequence, frame, {name: Detections})``: optional callback (e.g.
    for writing outputs). ``progress``: a bar over all frames on stderr (None: as detector.progress's setting).

    Scored and timed: the frames with index >= ``warmup_frames``; ``clock`` (seconds) times each ``process``."""
    names = [s.name for s in sequences]
    twice = [n for n in names if names.count(n) > 1]
    if twice:
        raise RecordingError(f"{twice[0]}: expected each recording once, found it {names.count(twice[0])} times")
    pairs = list(default_pairs(detectors) if pairs is None else pairs)
    for a, b in pairs:
        if a not in detectors or b not in detectors:
            raise ValueError(f"agreement pair {a}~{b}: expected both among the detectors {list(detectors)}")
    for seq in sequences:
        if not seq.has_ground_truth and ORACLE_NAMES & set(detectors):
            raise RecordingError(f"{seq.name}: the oracle needs ground-truth instance masks (masks/), found none "
                                 f"(a real flight has none: leave the oracle out)")
    ev = Evaluation(tuple(detectors), motion_source, warmup_frames)
    pooled_agree = {f"{a}~{b}": [0, 0, 0, 0] for a, b in pairs}
    first = sequences[0].name if sequences else ""
    with progress_bar(sum(s.n_frames for s in sequences), first, enabled=progress) as bar:
        for seq in sequences:
            if seq.name != first:
                bar.set_description(seq.name)
            _evaluate_one(ev, seq, detectors, motion_source, warmup_frames, pairs, pooled_agree,
                          detector_params, on_frame, clock, bar)
    for key, (dp, db, fr, same) in pooled_agree.items():
        ev.agreement[key] = Agreement(dp, db, fr, same)
    return ev


def _evaluate_one(ev: Evaluation, seq: FrameSource, detectors: Sequence[str], motion_source: MotionSource,
                  warmup_frames: int, pairs: list[tuple[str, str]], pooled_agree: dict[str, list[int]],
                  detector_params: dict | None, on_frame, clock: Callable[[], float], bar) -> None:
    """One sequence of ``evaluate_sequences``: fills ``ev.runs[seq.name]``, ``ev.motion_errors[seq.name]`` and
    adds to ``pooled_agree``; advances ``bar`` by one per frame."""
    dets = {n: make_detector(n, **(detector_params or {}).get(n, {})) for n in detectors}
    scorers = {n: DetectionScorer(warmup_frames) for n in detectors}
    times = dict.fromkeys(detectors, 0.0)
    true_motions: list[FrameMotion | None] = []
    n = timed = 0
    for i, frame in enumerate(seq.frames()):
        if motion_source is MotionSource.TRUTH:
            if frame.true_motion is None:
                raise RecordingError(f"{seq.name}: frame {frame.index}: --motion truth: expected a recorded "
                                     f"true shift (frames.csv dx_px, dy_px), found none")
            motion = frame.true_motion
        else:
            if seq.imu_motions is None:
                raise RecordingError(f"{seq.name}: --motion imu: expected an IMU log, found none")
            motion = seq.imu_motions[i]
        true_motions.append(frame.true_motion)
        out: dict[str, Detections] = {}
        steady = frame.index >= warmup_frames  # the warm-up: model initialisation, first-use compilation (not timed)
        for name, det in dets.items():
            t0 = clock()
            out[name] = det.process(frame, motion)
            dt = clock() - t0
            if steady:
                times[name] += dt
            scorers[name].add(frame, out[name])
        timed += int(steady)
        for a, b in pairs:
            acc = pooled_agree[f"{a}~{b}"]
            dp = int(np.count_nonzero(out[a].mask != out[b].mask))
            db = _boxes_differ(out[a].boxes, out[b].boxes)
            acc[0] += dp
            acc[1] += db
            acc[2] += 1
            acc[3] += int(dp == 0 and db == 0)
        if on_frame is not None:
            on_frame(seq, frame, out)
        n += 1
        bar.update(1)
    # the estimator's error (whatever motion the detectors were given): IMU estimate against the truth
    has_truth = any(m is not None for m in true_motions)
    merr = (motion_error(seq.imu_motions[:n], true_motions) if has_truth and seq.imu_motions is not None
            else None)
    ev.motion_errors[seq.name] = merr
    ev.sources[seq.name] = seq.info
    ev.runs[seq.name] = {}
    for name in detectors:
        score = scorers[name].result()
        if name in MOTION_USING and merr is not None:
            score = DetectionScore(score.pixels, score.frames_scored, score.object_frames_visible,
                                   score.object_frames_detected, score.false_alarm_boxes, score.objects, merr)
        ev.runs[seq.name][name] = DetectorRun(name, score, n, timed, times[name])


# --------------------------------------------------------------------------------------------------- reports
def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    return f"{x:.{digits}f}"


def _table(rows: dict[str, tuple[DetectionScore, float]]) -> str:
    head = ("| detector | precision | recall | F-measure | objects detected | false alarms/frame | "
            "ego-motion RMS (px) | frames/s (steady state) |\n|---|---|---|---|---|---|---|---|")
    lines = [head]
    for name, (s, fps) in rows.items():
        lines.append(f"| {display_name(name)} | {_fmt(s.precision)} | {_fmt(s.recall)} | {_fmt(s.f_measure)} | "
                     f"{_fmt(s.object_detection_rate)} | {_fmt(s.false_alarms_per_frame, 2)} | "
                     f"{_fmt(s.ego_motion_rms_px, 3)} | {_fmt(fps, 1)} |")
    return "\n".join(lines)


def markdown_report(ev: Evaluation) -> str:
    """A Markdown table per sequence (headed by its name, e.g. the recording's path, with its scenario and seed)
    and one pooled over all of them."""
    parts = [f"Motion: {ev.motion_source.value}; warm-up: {ev.warmup_frames} frames per recording, neither scored "
             f"nor timed; pixel scores pooled over the scored frames (eqs. 18–20); frames/s: steady state, "
             f"process() alone over the frames after the warm-up (model initialisation and the kernels' first-use "
             f"compilation excluded), single thread."]
    for seq, runs in ev.runs.items():
        me = ev.motion_errors.get(seq)
        about = ev.sources[seq].description if seq in ev.sources else ""
        extra = (f"ego-motion estimator RMS: dx {me.rms_dx_px:.3f} px, dy {me.rms_dy_px:.3f} px over "
                 f"{me.frames} frames" if me is not None and me.frames else "")
        notes = "; ".join(x for x in (about, extra) if x)
        parts.append(f"### {seq}{f' ({notes})' if notes else ''}\n\n"
                     + _table({n: (r.score, r.fps) for n, r in runs.items()}))
    if len(ev.runs) > 1:
        parts.append("### pooled\n\n" + _table({n: (ev.pooled(n), ev.pooled_fps(n)) for n in ev.detectors}))
    for key, a in ev.agreement.items():
        parts.append(f"### agreement {key}\n\n{a.frames} frames, {a.frames_identical} identical; differing pixels "
                     f"{a.differing_pixels}, differing boxes {a.differing_boxes}")
    return "\n\n".join(parts) + "\n"


def _score_json(s: DetectionScore, fps: float, name: str) -> dict:
    d = {
        "precision": s.precision, "recall": s.recall, "f_measure": s.f_measure,
        "tp": s.pixels.tp, "fp": s.pixels.fp, "fn": s.pixels.fn, "frames_scored": s.frames_scored,
        "object_detection_rate": s.object_detection_rate, "false_alarms_per_frame": s.false_alarms_per_frame,
        "ego_motion_rms_px": s.ego_motion_rms_px, "fps": fps if math.isfinite(fps) else None,
        "objects": [{"id": o.object_id, "frames_visible": o.frames_visible, "frames_detected": o.frames_detected,
                     "first_detection_frame": o.first_detection_frame,
                     "first_detection_range_m": None if math.isnan(o.first_detection_range_m)
                     else o.first_detection_range_m} for o in s.objects],
    }
    if name in ORACLE_NAMES:
        d["oracle"] = True
    return d


def json_report(ev: Evaluation) -> dict:
    """``{"detectors": {name: pooled}, "recordings": {seq: {name: ...}}, "ego_motion": .., "agreement": ..}``;
    ``fps`` is the steady-state rate (warm-up frames not timed; null when none was timed); ``sources``: seq →
    its scenario and seed."""
    me = ev.pooled_motion_error()
    out = {
        "motion": ev.motion_source.value,
        "warmup_frames": ev.warmup_frames,
        "fps_timing": "steady state: process() over the frames after the warm-up frames",
        "sources": {seq: {"scenario_name": i.scenario_name, "seed": i.seed} for seq, i in ev.sources.items()},
        "detectors": {n: _score_json(ev.pooled(n), ev.pooled_fps(n), n) for n in ev.detectors},
        "recordings": {seq: {n: _score_json(r.score, r.fps, n) for n, r in runs.items()}
                       for seq, runs in ev.runs.items()},
        "ego_motion": {
            "pooled": None if me is None else {"rms_px": me.rms_px, "rms_dx_px": me.rms_dx_px,
                                               "rms_dy_px": me.rms_dy_px, "frames": me.frames},
            "recordings": {seq: None if e is None else {"rms_px": e.rms_px, "rms_dx_px": e.rms_dx_px,
                                                        "rms_dy_px": e.rms_dy_px, "frames": e.frames}
                           for seq, e in ev.motion_errors.items()},
        },
    }
    if ev.agreement:
        out["agreement"] = {k: {"differing_pixels": a.differing_pixels, "differing_boxes": a.differing_boxes,
                                "frames": a.frames, "frames_identical": a.frames_identical}
                            for k, a in ev.agreement.items()}
    return out
