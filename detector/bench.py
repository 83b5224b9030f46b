"""Detector speed for ``uavtb bench`` (sim/bench.py merges ``run_benchmarks(quick)`` into its report).

Frames/s of the full ``sw`` and ``sw-carry`` pipelines (compensation + GMM + median filters + object finder) and
of OpenCV's MOG2 ``apply()`` alone, all single-threaded (``cv2.setNumThreads(1)``; the numba kernels are serial),
on the same frames (a synthetic textured background moved by smooth sub-pixel motion, with small moving objects),
at 640×480 and 1280×720. Each round times every detector once on all frames in turn; the reported figures are
medians over rounds, and the ratios are medians of the same-round ratios (the machine is shared: rounds differ
more than detectors within a round).

Two sequences: ``shift`` (the image translates: the paper's model of ego-motion, and the headline
``detector_fps``) and ``rotate`` (the camera yaws and pitches by the same shifts and rolls 0.3° per frame, as the
library's quadrotor does; ``detector_fps_rotating``). On ``rotate`` sw-carry resamples along the homography and sw,
which only shifts, leaves false foreground at the image's edges for the post-processing to chew on.

The ego-motion estimator's cost per camera frame (``egomotion_ms_per_frame``): a synthetic 500 Hz IMU stream (smooth
rotation, white noise, a 2 s still segment first so that the zero-rate update runs as in a flight) fed frame by
frame at 30 fps (``add_imu_batch`` with each frame's ~17 samples, then ``motion_at_frame``), for
``EgoMotionEstimator`` (numba) and its reference ``FilterpyEgoMotionEstimator`` (filterpy) in the same rounds;
medians over rounds and the median of the same-round ratios. Compilation is excluded (one untimed frame first).
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from detector.base import make_detector
from detector.evaluation import SyntheticConfig, synthetic_sequence

SIZES = ((640, 480), (1280, 720))
TIMED = ("sw", "sw-carry", "mog2")
SEQUENCES = (("shift", 0.0), ("rotate", 0.3))  # (name, roll °/frame)


def _time_detector(name: str, frames, motions) -> float:
    """Frames/s of ``process`` over frames[1:] (frame 0 initialises the model and is not timed)."""
    det = make_detector(name)
    det.process(frames[0], motions[0])
    t0 = time.perf_counter()
    for fr, mo in zip(frames[1:], motions[1:], strict=True):
        det.process(fr, mo)
    return (len(frames) - 1) / (time.perf_counter() - t0)


def _time_mog2_apply(frames) -> float:
    """OpenCV MOG2 ``apply()`` alone (no post-processing), frames/s."""
    mog = cv2.createBackgroundSubtractorMOG2(detectShadows=False)
    mog.apply(frames[0])
    t0 = time.perf_counter()
    for fr in frames[1:]:
        mog.apply(fr)
    return (len(frames) - 1) / (time.perf_counter() - t0)


EGOMOTION_IMU_HZ, EGOMOTION_CAM_HZ = 500.0, 30.0


def _egomotion_stream(seconds: float, seed: int = 5) -> list[tuple[float, list]]:
    """(frame t_s, IMU samples since the previous frame) pairs of a synthetic flight: 2 s still, then smooth body
    rates up to ~0.3 rad/s; gyro white noise and bias as the default ImuConfig, accelerometer reading gravity."""
    from detector.types import ImuSample

    rng = np.random.default_rng(seed)
    t = np.arange(-2.0, seconds, 1.0 / EGOMOTION_IMU_HZ)
    moving = (t >= 0).astype(float)[:, None]
    rates = moving * np.stack([0.1 * np.sin(4.4 * t), 0.15 * np.sin(2.5 * t + 1.0), 0.3 * np.sin(1.6 * t)], axis=1)
    gyro = rates + rng.normal(0, 0.005, 3) + rng.normal(0, 1.7e-4 * np.sqrt(EGOMOTION_IMU_HZ), rates.shape)
    accel = np.array([0.0, 0.0, 9.80665]) + rng.normal(0, 2e-3 * np.sqrt(EGOMOTION_IMU_HZ), rates.shape)
    samples = [ImuSample(float(ts), g, a) for ts, g, a in zip(t, gyro, accel, strict=True)]
    frame_t = np.arange(0.0, seconds, 1.0 / EGOMOTION_CAM_HZ)
    ends = np.searchsorted(t, frame_t + 1e-12, side="right")
    return [(float(ft), samples[a:b]) for ft, a, b in zip(frame_t, np.concatenate(([0], ends[:-1])), ends,
                                                          strict=True)]


def _time_egomotion(cls, stream) -> float:
    """ms per frame of ``add_imu_batch`` + ``motion_at_frame`` over stream[1:] (frame 0, with the still segment,
    is fed untimed first: it also compiles the kernel on first use)."""
    from detector.types import CameraIntrinsics

    est = cls(CameraIntrinsics.from_hfov(640, 480, 70.0))
    est.add_imu_batch(stream[0][1])
    est.motion_at_frame(stream[0][0])
    t0 = time.perf_counter()
    for t_s, chunk in stream[1:]:
        est.add_imu_batch(chunk)
        est.motion_at_frame(t_s)
    return (time.perf_counter() - t0) * 1e3 / (len(stream) - 1)


def _measure_egomotion(seconds: float, rounds: int) -> dict:
    """{"ms_per_frame": {name: ms}, "ratio_vs_filterpy": x} (the numba path's speed over the reference's)."""
    from detector.egomotion import EgoMotionEstimator, FilterpyEgoMotionEstimator

    stream = _egomotion_stream(seconds)
    runs: dict[str, list[float]] = {"EgoMotionEstimator": [], "FilterpyEgoMotionEstimator": []}
    for _ in range(rounds):
        runs["FilterpyEgoMotionEstimator"].append(_time_egomotion(FilterpyEgoMotionEstimator, stream))
        runs["EgoMotionEstimator"].append(_time_egomotion(EgoMotionEstimator, stream))
    ratio = np.array(runs["FilterpyEgoMotionEstimator"]) / np.array(runs["EgoMotionEstimator"])
    return {"ms_per_frame": {n: float(np.median(v)) for n, v in runs.items()},
            "speedup_vs_filterpy": float(np.median(ratio))}


def model_bytes_per_px() -> dict[str, int]:
    """Model state per pixel (each detector's ``model_bytes_per_px``). sw / gmm: w, m, s² per Gaussian, float32;
    sw-carry also its two float32 remainders (the double buffer doubles it while a frame is processed). mog2:
    OpenCV's gray layout, 5 Gaussians × (weight, mean, variance) float32 plus one byte of mode count (its
    defaults)."""
    from detector.gmm import make_plain_gmm, make_sw, make_sw_carry

    return {"sw": make_sw().model_bytes_per_px, "sw-carry": make_sw_carry().model_bytes_per_px,
            "gmm": make_plain_gmm().model_bytes_per_px, "mog2": 5 * 3 * 4 + 1}


def _measure(n_frames: int, rounds: int, roll_deg_per_frame: float) -> tuple[dict, dict]:
    """fps[name][size] and ratios[name][size] (vs MOG2, same-round) on one synthetic sequence at each size."""
    fps: dict[str, dict[str, float]] = {n: {} for n in TIMED}
    ratios: dict[str, dict[str, float]] = {n: {} for n in TIMED if n != "mog2"}
    for w, h in SIZES:
        key = f"{w}x{h}"
        seq = synthetic_sequence(SyntheticConfig(width_px=w, height_px=h, n_frames=n_frames, seed=11,
                                                 roll_deg_per_frame=roll_deg_per_frame))
        frames = [f.gray for f in seq]
        motions = [f.true_motion for f in seq]
        runs: dict[str, list[float]] = {n: [] for n in TIMED}
        for _ in range(rounds):
            runs["mog2"].append(_time_mog2_apply(frames))
            runs["sw"].append(_time_detector("sw", frames, motions))
            runs["sw-carry"].append(_time_detector("sw-carry", frames, motions))
        for n in TIMED:
            fps[n][key] = float(np.median(runs[n]))
        for n in ratios:
            ratios[n][key] = float(np.median(np.array(runs[n]) / np.array(runs["mog2"])))
    return fps, ratios


def run_benchmarks(quick: bool = False) -> dict:
    """``{"json": {"detector_fps": {...}, "detector_fps_ratio_vs_mog2": {...}, "detector_fps_rotating": {...},
    "detector_fps_rotating_ratio_vs_mog2": {...}, "model_bytes_per_px": {...}, "egomotion_ms_per_frame": {...},
    "egomotion_speedup_vs_filterpy": x}, "table": markdown}``."""
    prev_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        n_frames, rounds = (12, 3) if quick else (40, 5)
        measured = {name: _measure(n_frames, rounds, roll) for name, roll in SEQUENCES}
        ego = _measure_egomotion(2.0 if quick else 6.0, rounds)
    finally:
        cv2.setNumThreads(prev_threads)
    bpp = model_bytes_per_px()
    lines = ["| sequence | detector | " + " | ".join(f"{w}×{h} frames/s (× MOG2)" for w, h in SIZES)
             + " | model bytes/px |", "|---|---|" + "---|" * len(SIZES) + "---|"]
    for seq_name, (fps, ratios) in measured.items():
        for n in TIMED:
            cells = []
            for w, h in SIZES:
                key = f"{w}x{h}"
                r = ratios.get(n, {}).get(key, 1.0)
                cells.append(f"{fps[n][key]:.1f} (×{r:.2f})")
            label = "mog2 (OpenCV apply() alone)" if n == "mog2" else f"{n} (full pipeline)"
            lines.append(f"| {seq_name} | {label} | " + " | ".join(cells) + f" | {bpp[n]} |")
    table = ("Detectors, single thread, same synthetic frames per sequence (shift: the image translates; rotate: "
             "the camera also rolls 0.3°/frame); medians of "
             f"{rounds} rounds of {n_frames - 1} frames; ratios are medians of same-round ratios.\n\n"
             + "\n".join(lines) + "\n")
    ego_ms = ego["ms_per_frame"]
    table += ("\nEgo-motion estimator, one thread, 500 Hz IMU fed per 30 fps frame (add_imu_batch + motion_at_frame); "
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
