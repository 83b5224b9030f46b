"""The closed loop's section of ``uavtb bench``: ``closed_loop_realtime_factor`` → ``{detector: {"640x480": x}}``,
simulated seconds per CPU-second of one core, for ``oracle`` without rendering, ``sw-carry`` and ``rtl``
(rendering at 640×480), with the ``baseline`` policy on ``BENCH_SCENARIO``.

Each detector runs in a child process with ``LP_NUM_THREADS=0`` (llvmpipe rasterises in the calling thread, so the
process uses one core) and is timed by its CPU time (``time.process_time``), so that other load on a shared
machine does not count; one warm-up run (kernel compilation, the RTL build) comes before the timed ones, and the
median of the timed runs is reported. Reference: 1.0, real time.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys

BENCH_SCENARIO = "cc_crossing_uav"
DETECTORS = ("oracle", "sw-carry", "rtl")

_CHILD = r"""
import json, sys, time
from scenarios.loader import load_scenario
from sim.loop.policies import make_policy
from sim.loop.runner import LoopConfig, LoopRunner
detector, seconds, runs = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
scenario = load_scenario({scenario!r})
policy = make_policy("baseline")
factors, walls = [], []
with LoopRunner(scenario, LoopConfig(detector=detector, policy="baseline"), seconds=seconds) as runner:
    runner.run(policy)  # warm-up: kernel compilation, the RTL build, caches
    for _ in range(runs):
        c0, w0 = time.process_time(), time.perf_counter()
        result = runner.run(policy)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        simulated = len(result.trace) * runner.sim.camera_period_s
        factors.append(simulated / cpu)
        walls.append(simulated / wall)
print(json.dumps({{"one_core": factors, "wall": walls}}))
"""


def bench_closed_loop(detector: str, seconds: float, runs: int) -> dict:
    """One detector's closed-loop real-time factors: {"one_core": [...], "wall": [...]} per timed run."""
    env = dict(os.environ, LP_NUM_THREADS="0", NUMBA_NUM_THREADS="1")
    code = _CHILD.format(scenario=BENCH_SCENARIO)
    proc = subprocess.run([sys.executable, "-c", code, detector, str(seconds), str(runs)], env=env,
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["(no output)"]
        raise RuntimeError(f"closed-loop benchmark of {detector} failed: {tail[0]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_benchmarks(quick: bool) -> dict:
    """``{"json": {"closed_loop_realtime_factor": ..., "closed_loop_runs": ...}, "table": markdown}``."""
    seconds, runs = (2.0, 2) if quick else (5.0, 3)
    factors: dict[str, dict[str, float]] = {}
    all_runs: dict[str, dict] = {}
    lines = [f"### Closed loop ({BENCH_SCENARIO}, baseline policy, {seconds:g} s per run, median of {runs})", "",
             "| detector | rendering | real-time factor, one core | wall-clock | reference | ratio |",
             "|---|---|---|---|---|---|"]
    for det in DETECTORS:
        measured = bench_closed_loop(det, seconds, runs)
        one_core = statistics.median(measured["one_core"])
        wall = statistics.median(measured["wall"])
        factors[det] = {"640x480": one_core}
        all_runs[det] = measured
        rendering = "none (geometry ground truth)" if det == "oracle" else "640x480"
        lines.append(f"| {det} | {rendering} | {one_core:.2f}x | {wall:.2f}x | 1.0 (real time) | {one_core:.2f} |")
    return {"json": {"closed_loop_realtime_factor": factors, "closed_loop_runs": all_runs},
            "table": "\n".join(lines)}
