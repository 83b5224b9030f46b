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
    "detector_fps_rotating_ratio_vs_mog2": {...}, "model_bytes_per_px": {...}}, "table": markdown}``."""
    prev_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        n_frames, rounds = (12, 3) if quick else (40, 5)
        measured = {name: _measure(n_frames, rounds, roll) for name, roll in SEQUENCES}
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
    (fps, ratios), (fps_rot, ratios_rot) = measured["shift"], measured["rotate"]
    return {"json": {"detector_fps": fps, "detector_fps_ratio_vs_mog2": ratios, "detector_fps_rotating": fps_rot,
                     "detector_fps_rotating_ratio_vs_mog2": ratios_rot, "model_bytes_per_px": bpp},
            "table": table}


if __name__ == "__main__":
    print(run_benchmarks(quick=False)["table"])
