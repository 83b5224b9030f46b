"""Detector speed for ``uavtb bench`` (sim/bench.py merges ``run_benchmarks(quick)`` into its report).

Frames/s of the full pipelines as a flight runs them, all single-threaded (``cv2.setNumThreads(1)``; the numba
kernels are serial), on the same frames, at 640×480 and 1280×720:

* the motion-using detectors (``IMU_PIPELINES``: ``sw``, ``sw-carry``, ``sw-subpix``, ``homo-imu`` and ``sw-warp``)
  with the ego-motion estimator on the sequence's IMU samples: per frame ``EgoMotionEstimator.add_imu_batch`` (that frame's
  samples), ``motion_at_frame(t_s)`` and ``process(frame, motion)`` with the estimated motion, never the true one
  (compensation + GMM + median filters + object finder);
* ``homo``: the same GMM compensated by a feature-track homography it computes from the images themselves;
* OpenCV's MOG2 ``apply()`` alone (no compensation, no post-processing): the reference.

Each round times every detector once on all frames in turn (frame 0, with the IMU's still pre-flight segment,
initialises the model and is not timed: it also compiles the kernels on first use); the reported figures are
medians over rounds, and the ratios are medians of the same-round ratios against MOG2 (the machine is shared:
rounds differ more than detectors within a round).

Two sequences (``synthetic_sequence`` with a rotating camera, 70° HFOV, and its ``synthetic_imu`` stream: 500 Hz
gyro with a turn-on bias and white noise, accelerometer reading gravity, 2 s still first): ``shift`` (the camera
yaws and pitches by the angles of smooth sub-pixel shifts at the principal point: the image translates, to first
order; the headline ``detector_fps``) and ``rotate`` (the same, and it rolls 0.3° per frame, as the library's
quadrotor does; ``detector_fps_rotating``). sw, which only shifts, leaves false foreground where the rotation's
flow differs from the principal point's shift (towards the edges, and much more so under roll) for the
post-processing to chew on; sw-carry resamples along the homography.

The ego-motion estimator's cost per camera frame alone (``egomotion_ms_per_frame``): the ``rotate`` sequence's
IMU stream at 640×480 (6 s; 1 s in quick mode) fed frame by frame (``add_imu_batch`` with each frame's ~17
samples, then ``motion_at_frame``), for ``EgoMotionEstimator`` (numba) and its reference
``FilterpyEgoMotionEstimator`` (filterpy) in the same rounds; medians over rounds and the median of the same-round
ratios. Compilation is excluded (one untimed frame first).
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from detector.base import make_detector
from detector.egomotion import EgoMotionEstimator, FilterpyEgoMotionEstimator
from detector.evaluation import SyntheticConfig, synthetic_imu, synthetic_sequence
from detector.types import CameraIntrinsics

SIZES = ((640, 480), (1280, 720))
# the detectors that take the estimated motion, timed as estimator + detector
IMU_PIPELINES = ("sw", "sw-carry", "sw-subpix", "homo-imu", "sw-warp")
TIMED = (*IMU_PIPELINES, "homo", "mog2")
SEQUENCES = (("shift", 0.0), ("rotate", 0.3))  # (name, roll °/frame)
EGOMOTION_SIZE = (640, 480)


def bench_config(width_px: int, height_px: int, n_frames: int, roll_deg_per_frame: float) -> SyntheticConfig:
    """The bench's synthetic sequence at one size: a rotating camera (``synthetic_imu`` gives its IMU)."""
    return SyntheticConfig(width_px=width_px, height_px=height_px, n_frames=n_frames, seed=11, rotating_camera=True,
                           roll_deg_per_frame=roll_deg_per_frame)


def _time_imu_pipeline(name: str, frames, stream, intrinsics: CameraIntrinsics) -> float:
    """Frames/s of estimator + detector over frames[1:]: per frame ``add_imu_batch`` (its samples),
    ``motion_at_frame`` and ``process`` with that motion. Frame 0 (with the pre-flight samples) is fed untimed."""
    det = make_detector(name)
    est = EgoMotionEstimator(intrinsics)
    t_first, first = stream[0]
    est.add_imu_batch(first)
    det.process(frames[0], est.motion_at_frame(t_first))
    t0 = time.perf_counter()
    for fr, (t_s, chunk) in zip(frames[1:], stream[1:], strict=True):
        est.add_imu_batch(chunk)
        det.process(fr, est.motion_at_frame(t_s))
    return (len(frames) - 1) / (time.perf_counter() - t0)


def _time_detector(name: str, frames) -> float:
    """Frames/s of ``process(frame, None)`` over frames[1:] (a detector that finds the motion itself, or none;
    frame 0 initialises the model and is not timed)."""
    det = make_detector(name)
    det.process(frames[0], None)
    t0 = time.perf_counter()
    for fr in frames[1:]:
        det.process(fr, None)
    return (len(frames) - 1) / (time.perf_counter() - t0)


def _time_mog2_apply(frames) -> float:
    """OpenCV MOG2 ``apply()`` alone (no post-processing), frames/s."""
    mog = cv2.createBackgroundSubtractorMOG2(detectShadows=False)
    mog.apply(frames[0])
    t0 = time.perf_counter()
    for fr in frames[1:]:
        mog.apply(fr)
    return (len(frames) - 1) / (time.perf_counter() - t0)


def _time_egomotion(cls, stream, intrinsics: CameraIntrinsics) -> float:
    """ms per frame of ``add_imu_batch`` + ``motion_at_frame`` over stream[1:] (frame 0, with the still segment,
    is fed untimed first: it also compiles the kernel on first use)."""
    est = cls(intrinsics)
    est.add_imu_batch(stream[0][1])
    est.motion_at_frame(stream[0][0])
    t0 = time.perf_counter()
    for t_s, chunk in stream[1:]:
        est.add_imu_batch(chunk)
        est.motion_at_frame(t_s)
    return (time.perf_counter() - t0) * 1e3 / (len(stream) - 1)


def _measure_egomotion(seconds: float, rounds: int) -> dict:
    """{"ms_per_frame": {name: ms}, "speedup_vs_filterpy": x} (the numba path's speed over the reference's)."""
    w, h = EGOMOTION_SIZE
    cfg = bench_config(w, h, int(round(seconds * 30.0)), SEQUENCES[1][1])
    stream = synthetic_imu(cfg)
    intr = CameraIntrinsics.from_hfov(w, h, 70.0)
    runs: dict[str, list[float]] = {"EgoMotionEstimator": [], "FilterpyEgoMotionEstimator": []}
    for _ in range(rounds):
        runs["FilterpyEgoMotionEstimator"].append(_time_egomotion(FilterpyEgoMotionEstimator, stream, intr))
        runs["EgoMotionEstimator"].append(_time_egomotion(EgoMotionEstimator, stream, intr))
    ratio = np.array(runs["FilterpyEgoMotionEstimator"]) / np.array(runs["EgoMotionEstimator"])
    return {"ms_per_frame": {n: float(np.median(v)) for n, v in runs.items()},
            "speedup_vs_filterpy": float(np.median(ratio))}


def model_bytes_per_px() -> dict[str, int | None]:
    """Model state per pixel: each GMM detector's ``model_bytes_per_px`` (w, m, s² per Gaussian, float32; sw-carry
    also its two float32 remainders; the double buffer doubles it while a frame is processed; None where a
    detector does not say), gmm's; homo: the same GMM's plus the previous gray frame it tracks from (1 byte);
    homo-imu and sw-warp: the GMM's alone; mog2:
    OpenCV's gray layout, 5 Gaussians × (weight, mean, variance) float32 plus one byte of mode count (its
    defaults)."""
    from detector.gmm import make_plain_gmm

    out = {n: getattr(make_detector(n), "model_bytes_per_px", None) for n in IMU_PIPELINES}
    gmm = make_plain_gmm().model_bytes_per_px
    return {**out, "gmm": gmm, "homo": gmm + 1, "homo-imu": gmm, "sw-warp": gmm, "mog2": 5 * 3 * 4 + 1}


def _measure(n_frames: int, rounds: int, roll_deg_per_frame: float,
             sizes: tuple[tuple[int, int], ...] = SIZES) -> tuple[dict, dict]:
    """fps[name][size] and ratios[name][size] (vs MOG2, same-round) on one synthetic sequence at each size."""
    fps: dict[str, dict[str, float]] = {n: {} for n in TIMED}
    ratios: dict[str, dict[str, float]] = {n: {} for n in TIMED if n != "mog2"}
    for w, h in sizes:
        key = f"{w}x{h}"
        cfg = bench_config(w, h, n_frames, roll_deg_per_frame)
        seq = synthetic_sequence(cfg)
        stream = synthetic_imu(cfg)
        frames = [f.gray for f in seq]
        intr = seq[0].intrinsics
        runs: dict[str, list[float]] = {n: [] for n in TIMED}
        for _ in range(rounds):
            runs["mog2"].append(_time_mog2_apply(frames))
            for n in IMU_PIPELINES:
                runs[n].append(_time_imu_pipeline(n, frames, stream, intr))
            runs["homo"].append(_time_detector("homo", frames))
        for n in TIMED:
            fps[n][key] = float(np.median(runs[n]))
        for n in ratios:
            ratios[n][key] = float(np.median(np.array(runs[n]) / np.array(runs["mog2"])))
    return fps, ratios


_LABELS = {"homo": "homo (own feature-track homography + full pipeline)", "mog2": "mog2 (OpenCV apply() alone)"}


def run_benchmarks(quick: bool = False, sizes: tuple[tuple[int, int], ...] = SIZES) -> dict:
    """``{"json": {"detector_fps": {...}, "detector_fps_ratio_vs_mog2": {...}, "detector_fps_rotating": {...},
    "detector_fps_rotating_ratio_vs_mog2": {...}, "model_bytes_per_px": {...}, "egomotion_ms_per_frame": {...},
    "egomotion_speedup_vs_filterpy": x}, "table": markdown}``: ``detector_fps[name]["WxH"]`` per detector of
    ``TIMED`` (the IMU pipelines, homo, mog2) on ``shift``, ``..._rotating`` on ``rotate``; the ratios (vs MOG2)
    for every detector but mog2. ``sizes``: (width_px, height_px) of the frames (the bench's are ``SIZES``)."""
    prev_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        n_frames, rounds = (12, 3) if quick else (40, 5)
        measured = {name: _measure(n_frames, rounds, roll, sizes) for name, roll in SEQUENCES}
        ego = _measure_egomotion(1.0 if quick else 6.0, rounds)
    finally:
        cv2.setNumThreads(prev_threads)
    bpp = model_bytes_per_px()
    lines = ["| sequence | detector | " + " | ".join(f"{w}×{h} frames/s (× MOG2)" for w, h in sizes)
             + " | model bytes/px |", "|---|---|" + "---|" * len(sizes) + "---|"]
    for seq_name, (fps, ratios) in measured.items():
        for n in TIMED:
            cells = []
            for w, h in sizes:
                key = f"{w}x{h}"
                r = ratios.get(n, {}).get(key, 1.0)
                cells.append(f"{fps[n][key]:.1f} (×{r:.2f})")
            label = _LABELS.get(n, f"{n} (IMU estimator + full pipeline)")
            nbytes = "–" if bpp.get(n) is None else str(bpp[n])
            lines.append(f"| {seq_name} | {label} | " + " | ".join(cells) + f" | {nbytes} |")
    table = ("Detectors, single thread, same synthetic frames per sequence (a rotating camera, 70° HFOV; shift: it "
             "yaws and pitches, the image translates to first order; rotate: it also rolls 0.3°/frame); the "
             "IMU pipelines are timed with the ego-motion estimator on the sequence's 500 Hz IMU samples "
             "(add_imu_batch + motion_at_frame + process, the estimated motion); medians of "
             f"{rounds} rounds of {n_frames - 1} frames; ratios are medians of same-round ratios.\n\n"
             + "\n".join(lines) + "\n")
    ego_ms = ego["ms_per_frame"]
    table += ("\nEgo-motion estimator alone, one thread, the rotate sequence's 500 Hz IMU fed per 30 fps frame "
              "(add_imu_batch + motion_at_frame); "
              f"medians of {rounds} rounds; the speed-up is the median of same-round ratios.\n\n"
              "| estimator | ms/frame | frames/s | × filterpy |\n|---|---|---|---|\n"
              + "".join(f"| {name} | {ms:.3f} | {1e3 / ms:.0f} | "
                        f"×{(ego['speedup_vs_filterpy'] if name == 'EgoMotionEstimator' else 1.0):.1f} |\n"
                        for name, ms in ego_ms.items()))
    (fps, ratios), (fps_rot, ratios_rot) = measured["shift"], measured["rotate"]
    return {"json": {"detector_fps": fps, "detector_fps_ratio_vs_mog2": ratios, "detector_fps_rotating": fps_rot,
                     "detector_fps_rotating_ratio_vs_mog2": ratios_rot, "model_bytes_per_px": bpp,
                     "egomotion_ms_per_frame": ego_ms, "egomotion_speedup_vs_filterpy": ego["speedup_vs_filterpy"]},
            "table": table}


if __name__ == "__main__":
    print(run_benchmarks(quick=False)["table"])
