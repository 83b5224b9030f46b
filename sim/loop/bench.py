"""The closed loop's section of ``uavtb bench``: ``closed_loop_realtime_factor`` → ``{detector: {"640x480": x}}``,
simulated seconds per CPU-second of one core, for ``oracle`` without rendering, ``sw-carry`` and ``rtl``
(rendering at 640×480), with the ``baseline`` policy on ``BENCH_SCENARIO``.

Each detector runs in a child process with ``LP_NUM_THREADS=0`` (llvmpipe rasterises in the calling thread, so the
process uses one core) and is timed by its CPU time (``time.process_time``), so that other load on a shared
machine does not count; one warm-up run (kernel compilation, the RTL build) comes before the timed ones, and the
median of the timed runs is reported. Reference: 1.0, real time.

After the timed runs, one more run is flown with each stage of the loop wrapped in a CPU-time counter
(``closed_loop_breakdown_ms`` → ``{detector: {stage: ms per frame}}``): where a frame's time goes. The counters
cost about a microsecond a call, so this run is not one of the timed ones. Stages: ``simulation`` (physics, control,
IMU: ``Simulation.step_frame`` without the camera), ``camera`` (render, sensor model and ground truth, or the
geometric ground truth), ``ego_motion``, ``detector``, ``tracker``, ``policy``, ``scoring`` (the DAA monitor and
the trace) and ``loop`` (the rest: attitude noise, observations, the command queue).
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
# one more run with CPU-time counters around each stage (not timed: the wrappers cost ~1 us a call)
spent = {{}}
def count(obj, name, stage):
    inner = getattr(obj, name)
    def wrapped(*a, **k):
        c0 = time.process_time()
        try:
            return inner(*a, **k)
        finally:
            spent[stage] = spent.get(stage, 0.0) + time.process_time() - c0
    setattr(obj, name, wrapped)
with LoopRunner(scenario, LoopConfig(detector=detector, policy="baseline"), seconds=seconds) as runner:
    runner.run(policy)
    count(runner.sim._camera, "capture", "camera")
    count(runner.sim, "step_frame", "step_frame")
    count(runner._estimator, "add_imu_batch", "ego_motion")
    count(runner._estimator, "motion_at_frame", "ego_motion")
    count(runner.detector, "process", "detector")
    count(runner._tracker, "update", "tracker")
    count(policy, "act", "policy")
    count(runner, "_complete", "scoring")
    c0 = time.process_time()
    result = runner.run(policy)
    total = time.process_time() - c0
n = len(result.trace)
spent["simulation"] = spent.pop("step_frame", 0.0) - spent.get("camera", 0.0)
spent["loop"] = total - sum(spent.values())
breakdown = {{k: 1e3 * spent.get(k, 0.0) / n for k in ("simulation", "camera", "ego_motion", "detector", "tracker",
                                                       "policy", "scoring", "loop")}}
print(json.dumps({{"one_core": factors, "wall": walls, "breakdown_ms": breakdown}}))
"""


def bench_closed_loop(detector: str, seconds: float, runs: int) -> dict:
    """One detector's closed-loop real-time factors, {"one_core": [...], "wall": [...]} per timed run, and
    "breakdown_ms": {stage: CPU ms per frame} of one counted run (module docstring)."""
    env = dict(os.environ, LP_NUM_THREADS="0", NUMBA_NUM_THREADS="1")
    code = _CHILD.format(scenario=BENCH_SCENARIO)
    proc = subprocess.run([sys.executable, "-c", code, detector, str(seconds), str(runs)], env=env,
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["(no output)"]
        raise RuntimeError(f"closed-loop benchmark of {detector} failed: {tail[0]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_benchmarks(quick: bool) -> dict:
    """``{"json": {"closed_loop_realtime_factor": ..., "closed_loop_runs": ..., "closed_loop_breakdown_ms": ...},
    "table": markdown}``."""
    seconds, runs = (2.0, 2) if quick else (5.0, 3)
    factors: dict[str, dict[str, float]] = {}
    all_runs: dict[str, dict] = {}
    breakdowns: dict[str, dict[str, float]] = {}
    lines = [f"### Closed loop ({BENCH_SCENARIO}, baseline policy, {seconds:g} s per run, median of {runs})", "",
             "| detector | rendering | real-time factor, one core | wall-clock | reference | ratio |",
             "|---|---|---|---|---|---|"]
    for det in DETECTORS:
        measured = bench_closed_loop(det, seconds, runs)
        one_core = statistics.median(measured["one_core"])
        wall = statistics.median(measured["wall"])
        factors[det] = {"640x480": one_core}
        breakdowns[det] = measured.pop("breakdown_ms")
        all_runs[det] = measured
        rendering = "none (geometry ground truth)" if det == "oracle" else "640x480"
        lines.append(f"| {det} | {rendering} | {one_core:.2f}x | {wall:.2f}x | 1.0 (real time) | {one_core:.2f} |")
    stages = list(next(iter(breakdowns.values())))
    lines += ["", "CPU ms per frame by stage (one counted run per detector; 33.3 ms = real time):", "",
              "| detector | " + " | ".join(stages) + " |", "|---|" + "---|" * len(stages)]
    for det, b in breakdowns.items():
        lines.append(f"| {det} | " + " | ".join(f"{b[k]:.2f}" for k in stages) + " |")
    return {"json": {"closed_loop_realtime_factor": factors, "closed_loop_runs": all_runs,
                     "closed_loop_breakdown_ms": breakdowns},
            "table": "\n".join(lines)}
