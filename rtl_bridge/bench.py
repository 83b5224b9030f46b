"""RTL benchmark for ``uavtb bench``: frames/s of the verilated core through the bridge at 640x480 and its ratio to
OpenCV MOG2 ``apply()`` on the same frames in the same run, simulated cycles/s, cycles per frame and per pixel at
640x480 and 1280x720, and the frame rate those cycles give at the place-and-route Fmax of the 640x480 core
(read from ``results/synth.json``, written by ``uavtb synth --pnr --json results/synth.json``; absent: not
reported) and at 170 MHz (the paper's clock, for comparison with its 30 fps).

The ratio to MOG2 is interleaved, because the machine's load changes within a run: after each bridge frame MOG2
runs once over all the frames, the ratio of that frame's rate to that pass's rate is one sample, and the table
gives the median sample. MOG2 runs with OpenCV's default threads (``fps_640x480_vs_mog2``, as the issue measured
it) and single-threaded (``fps_640x480_vs_mog2_1thread``, the reference of the detector section,
detector/bench.py); the bridge's simulation is single-threaded. Simulated cycles per CPU second (the bridge's thread's CPU time, ``time.thread_time``;
the harness runs the frame in the calling thread with the GIL released) are reported beside the wall-clock
cycles/s: they show how much of a slow figure is the machine's load rather than the simulation.
The memory port (rtl/README.md, "Memory port"): clocks per pixel of the same scene at 640x480 with the harness's
memory model at read latency 1 without stalls, at latency MEM_LATENCY without stalls and with stalls of probability
MEM_STALL per cycle on each channel (read request, read response, write), and the ratio with to without stalls.
``run_benchmarks(quick)`` → {"json": {"rtl": {...}}, "table": markdown} (``report`` of the two sizes' measurements)."""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import numpy as np

from detector.types import FrameMotion

SYNTH_REPORT = Path("results") / "synth.json"

PAPER_CLOCK_HZ = 170e6
PAPER_CYCLES_PER_PIXEL = 6.0


MOTION = FrameMotion(1.0, -0.5)  # background shift per frame, pixels (sub-pixel in y)
MEM_LATENCY = 8   # read latency of the memory-port measurement, cycles
MEM_STALL = 0.1   # its stall probability per cycle and channel


def _frames(h: int, w: int, n: int, seed: int = 0) -> list[np.ndarray]:
    """A textured background moving by MOTION per frame (bilinear re-sampling) with one bright moving square."""
    import cv2

    rng = np.random.default_rng(seed)
    tex = cv2.GaussianBlur(rng.random((h + 96, w + 96)).astype(np.float32), (0, 0), 2.0)
    tex = cv2.normalize(tex, None, 20, 235, cv2.NORM_MINMAX)
    out = []
    ox, oy = 48.0, 48.0
    for i in range(n):
        m = np.float32([[1, 0, ox], [0, 1, oy]])
        g = cv2.warpAffine(tex, m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP).astype(np.uint8)
        x0 = (w // 4 + 5 * i) % (w - 16)
        g[h // 3:h // 3 + 16, x0:x0 + 16] = 250
        out.append(g)
        ox -= MOTION.dx_px
        oy -= MOTION.dy_px
    return out


def _measure(h: int, w: int, n: int) -> dict:
    import cv2

    from detector.bench import _time_mog2_apply
    from rtl_bridge.detector import RtlDetector

    det = RtlDetector()
    frames = _frames(h, w, n + 1)
    t_build = time.perf_counter()
    det.process(frames[0], None)  # builds (or loads) the core; init frame
    t_build = time.perf_counter() - t_build
    cycles, wall, cpu = [], [], []
    mog2: dict[str, list[float]] = {"threads": [], "1thread": []}
    ratios: dict[str, list[float]] = {"threads": [], "1thread": []}
    for g in frames[1:]:
        t0, c0 = time.perf_counter(), time.thread_time()
        d = det.process(g, MOTION)
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - t0)
        cycles.append(d.stats.cycles)
        # right after the frame, so that both see the same load
        mog2["threads"].append(_time_mog2_apply(frames))
        prev_threads = cv2.getNumThreads()
        cv2.setNumThreads(1)
        try:
            mog2["1thread"].append(_time_mog2_apply(frames))
        finally:
            cv2.setNumThreads(prev_threads)
        for key in ratios:
            ratios[key].append(1.0 / wall[-1] / mog2[key][-1])
    det.close()
    cyc = float(np.mean(cycles))
    return {"cycles_per_frame": cyc, "cycles_per_pixel": cyc / (w * h), "fps": 1.0 / float(np.median(wall)),
            "sim_cycles_per_s": float(np.sum(cycles) / np.sum(wall)),
            "sim_cycles_per_cpu_s": float(np.sum(cycles) / np.sum(cpu)), "first_frame_s": t_build, "frames": n,
            "fps_at_170mhz": PAPER_CLOCK_HZ / cyc, "mog2_fps": statistics.median(mog2["threads"]),
            "ratio_to_mog2": statistics.median(ratios["threads"]), "mog2_threads": cv2.getNumThreads(),
            "mog2_fps_1thread": statistics.median(mog2["1thread"]),
            "ratio_to_mog2_1thread": statistics.median(ratios["1thread"])}


def _measure_memory(h: int, w: int, n: int, latency: int = MEM_LATENCY, stall: float = MEM_STALL) -> dict:
    """Clocks per pixel of ``n`` frames of the bench's scene (after the init frame) with the memory model at
    latency 1 without stalls, at ``latency`` without stalls and at ``latency`` with ``stall``; the three runs'
    masks and boxes must agree (the port is bit-exact under stalls), else RuntimeError."""
    from rtl_bridge.detector import RtlDetector

    frames = _frames(h, w, n + 1)
    runs = {"latency1": {"mem_latency": 1}, "latency": {"mem_latency": latency},
            "stall": {"mem_latency": latency, "mem_stall": stall, "mem_seed": 1}}
    cycles: dict[str, list[int]] = {}
    results: dict[str, list] = {}
    waits = {}
    for key, kw in runs.items():
        det = RtlDetector(**kw)
        try:
            det.process(frames[0], None)
            cycles[key], results[key], st = [], [], []
            for g in frames[1:]:
                d = det.process(g, MOTION)
                cycles[key].append(d.stats.cycles)
                results[key].append((d.mask.tobytes(), d.boxes))
                st.append(det.mem_stats())
            waits[key] = {k: int(sum(s[k] for s in st)) for k in ("ar_stall_cycles", "r_withheld_cycles",
                                                                  "w_stall_cycles")}
        finally:
            det.close()
    if not results["latency1"] == results["latency"] == results["stall"]:
        raise RuntimeError("rtl bench: the memory model's latency or stalls changed the results")
    cpp = {k: float(np.mean(v)) / (w * h) for k, v in cycles.items()}
    return {"mem_latency": latency, "mem_stall": stall, "frames": n,
            "cycles_per_pixel_latency1": cpp["latency1"], "cycles_per_pixel_latency": cpp["latency"],
            "cycles_per_pixel_stall": cpp["stall"], "stall_ratio": cpp["stall"] / cpp["latency"],
            "stall_waits": waits["stall"]}


def measured_fmax_mhz(path: Path = SYNTH_REPORT, width: int = 640, height: int = 480) -> float | None:
    """The median place-and-route Fmax of the ``width`` x ``height`` core from a ``uavtb synth --pnr`` report, or
    None when there is none (or it describes another frame size)."""
    try:
        rep = json.loads(path.read_text())
        pnr = rep["pnr"]
        if (pnr["params"]["width"], pnr["params"]["height"]) != (width, height):
            return None
        return float(pnr["fmax_mhz"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def run_benchmarks(quick: bool) -> dict:
    return report(_measure(480, 640, 5 if quick else 20), _measure(720, 1280, 2 if quick else 5),
                  _measure_memory(480, 640, 2 if quick else 5))


def report(vga: dict, hd: dict, mem: dict | None = None) -> dict:
    """{"json": {"rtl": {...}}, "table": markdown} from the ``_measure`` results of the 640x480 (``vga``) and the
    1280x720 (``hd``) core, and the ``_measure_memory`` result (``mem``, 640x480; None: no memory-port rows)."""
    j = {"rtl": {
        "cycles_per_pixel": vga["cycles_per_pixel"],
        "fps_640x480": vga["fps"],
        "sim_cycles_per_s": vga["sim_cycles_per_s"],
        "sim_cycles_per_cpu_s": vga["sim_cycles_per_cpu_s"],
        "cycles_per_frame_640x480": vga["cycles_per_frame"],
        "cycles_per_frame_1280x720": hd["cycles_per_frame"],
        "cycles_per_pixel_1280x720": hd["cycles_per_pixel"],
        "fps_at_170mhz_640x480": vga["fps_at_170mhz"],
        "fps_at_170mhz_1280x720": hd["fps_at_170mhz"],
        "paper_cycles_per_pixel": PAPER_CYCLES_PER_PIXEL,
        "paper_fps_at_170mhz_1280x720": PAPER_CLOCK_HZ / (PAPER_CYCLES_PER_PIXEL * 1280 * 720),
        "fps_1280x720": hd["fps"],
    }}
    fmax = measured_fmax_mhz()
    j["rtl"].update({"fps_640x480_vs_mog2": vga["ratio_to_mog2"], "mog2_fps_640x480": vga["mog2_fps"],
                     "mog2_threads": vga["mog2_threads"], "fps_640x480_vs_mog2_1thread": vga["ratio_to_mog2_1thread"],
                     "mog2_fps_640x480_1thread": vga["mog2_fps_1thread"],
                     "fmax_mhz_640x480_pnr": fmax,
                     "fps_at_fmax_640x480": None if fmax is None else fmax * 1e6 / vga["cycles_per_frame"]})
    r = j["rtl"]
    at_fmax = ("run `uavtb synth --pnr --json results/synth.json`" if fmax is None else
               f"{r['fps_at_fmax_640x480']:.0f} (Fmax {fmax:.1f} MHz, LFE5U-85F, place and route)")
    table = "\n".join([
        "| RTL core (verilated) | 640x480 | 1280x720 |",
        "|---|---:|---:|",
        f"| cycles per frame | {r['cycles_per_frame_640x480']:.0f} | {r['cycles_per_frame_1280x720']:.0f} |",
        f"| cycles per pixel (paper: 6) | {r['cycles_per_pixel']:.4f} | {r['cycles_per_pixel_1280x720']:.4f} |",
        f"| equivalent fps at 170 MHz (paper: 30 at 720p) | {r['fps_at_170mhz_640x480']:.0f} | "
        f"{r['fps_at_170mhz_1280x720']:.0f} |",
        f"| frames/s at the measured Fmax | {at_fmax} | |",
        f"| bridge frames/s (simulation) | {r['fps_640x480']:.1f} | {r['fps_1280x720']:.1f} |",
        f"| bridge vs OpenCV MOG2 apply(), {r['mog2_threads']} threads (same frames, interleaved, median) | "
        f"{r['fps_640x480_vs_mog2']:.3f}x (MOG2 {r['mog2_fps_640x480']:.0f} frames/s) | |",
        f"| bridge vs OpenCV MOG2 apply(), 1 thread (the detector section's reference) | "
        f"{r['fps_640x480_vs_mog2_1thread']:.3f}x (MOG2 {r['mog2_fps_640x480_1thread']:.0f} frames/s) | |",
        f"| simulated cycles/s | {r['sim_cycles_per_s'] / 1e6:.2f} M | {hd['sim_cycles_per_s'] / 1e6:.2f} M |",
        f"| simulated cycles per CPU second of the simulating thread | {r['sim_cycles_per_cpu_s'] / 1e6:.2f} M | "
        f"{hd['sim_cycles_per_cpu_s'] / 1e6:.2f} M |",
    ])
    if mem is not None:
        j["rtl"].update({"mem_latency": mem["mem_latency"], "mem_stall": mem["mem_stall"],
                         "mem_cycles_per_pixel_latency1": mem["cycles_per_pixel_latency1"],
                         "mem_cycles_per_pixel_no_stall": mem["cycles_per_pixel_latency"],
                         "mem_cycles_per_pixel_stall": mem["cycles_per_pixel_stall"],
                         "mem_stall_ratio": mem["stall_ratio"]})
        lat, p = mem["mem_latency"], mem["mem_stall"]
        table += "\n" + "\n".join([
            f"| memory port: clocks per pixel, read latency 1, no stalls | {mem['cycles_per_pixel_latency1']:.4f} | |",
            f"| memory port: clocks per pixel, read latency {lat}, no stalls | {mem['cycles_per_pixel_latency']:.4f} | |",
            f"| memory port: clocks per pixel, read latency {lat}, stalls p = {p:g} per cycle and channel (ratio to "
            f"no stalls) | {mem['cycles_per_pixel_stall']:.4f} ({mem['stall_ratio']:.3f}x) | |",
        ])
    return {"json": j, "table": table}


if __name__ == "__main__":
    import json
    import sys

    res = run_benchmarks("--quick" in sys.argv)
    print(res["table"])
    print(json.dumps(res["json"], indent=2))
