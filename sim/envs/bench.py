"""The Gymnasium env's section of ``uavtb bench``: ``env_steps_per_s`` → ``{"oracle-tracks": x,
"sw-carry-tracks-640x480": y, "image-320x240": z}``, env steps per CPU-second of one core at one camera frame per
step, on ``BENCH_SCENARIO``.

Configurations (``CONFIGS``): ``oracle-tracks`` (the oracle detector, physics only, the ``tracks`` observation),
``sw-carry-tracks-640x480`` (``sw-carry`` on the rendered 640×480 camera, ``tracks``), ``image-320x240``
(``sw-carry`` on a 320×240 camera, the ``image`` observation with the mask channel). Each runs in a child process
with one thread (``LP_NUM_THREADS=0``: llvmpipe rasterises in the calling thread; ``NUMBA_NUM_THREADS=1``,
``OMP_NUM_THREADS=1``), timed by its CPU time. Reference, measured in the same child on the same world and
interleaved with the env's runs: the bare ``LoopRunner`` flying the same command frame by frame
(``env_loop_steps_per_s``), so the ratio is what the env's own work (observation, reward, action mapping) costs.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys

BENCH_SCENARIO = "cc_crossing_uav"
CONFIGS: dict[str, dict[str, object]] = {
    "oracle-tracks": {"detector": "oracle"},
    "sw-carry-tracks-640x480": {"detector": "sw-carry"},
    "image-320x240": {"detector": "sw-carry", "observation_mode": "image", "image_mask": True,
                      "camera_size": (320, 240)},
}
#: The issue's speed targets (env steps/s, one core), shown beside the figures.
TARGETS = {"oracle-tracks": 300.0, "image-320x240": 60.0}

_CHILD = r"""
import json, sys, time
import numpy as np
import sim
from sim.envs.avoid import AvoidEnv
from sim.envs.spaces import command_from_action
kwargs, steps, runs = json.loads(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
env = AvoidEnv({scenario!r}, **kwargs)
action = np.array([0.5, 0.0, 0.0, 0.0], np.float32)

def env_run():
    env.reset(seed=1)
    c0 = time.process_time()
    for _ in range(steps):
        *_, term, trunc, _ = env.step(action)
        if term or trunc:
            raise SystemExit("episode ended before the timed steps; use fewer")
    return steps / (time.process_time() - c0)

def loop_run():
    runner = env._runner
    runner.reset(1)
    frame = runner.current_frame
    command = command_from_action(action, frame.mission, frame.ego_estimate, runner.sim.envelope)
    c0 = time.process_time()
    for _ in range(steps):
        runner.step(command, None)
    return steps / (time.process_time() - c0)

env_run(); loop_run()  # warm-up: world, kernels, caches
env_rates, loop_rates = [], []
for _ in range(runs):
    env_rates.append(env_run())
    loop_rates.append(loop_run())
env.close()
print(json.dumps({{"env": env_rates, "loop": loop_rates}}))
"""


def bench_env(name: str, steps: int, runs: int) -> dict:
    """One configuration's rates: {"env": [...], "loop": [...]} steps per CPU-second, per timed run."""
    env = dict(os.environ, LP_NUM_THREADS="0", NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    code = _CHILD.format(scenario=BENCH_SCENARIO)
    proc = subprocess.run([sys.executable, "-c", code, json.dumps(CONFIGS[name]), str(steps), str(runs)], env=env,
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["(no output)"]
        raise RuntimeError(f"env benchmark of {name} failed: {tail[0]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_benchmarks(quick: bool) -> dict:
    """``{"json": {"env_steps_per_s": ..., "env_loop_steps_per_s": ..., "env_runs": ...}, "table": markdown}``."""
    steps, runs = (60, 2) if quick else (240, 3)
    env_rates: dict[str, float] = {}
    loop_rates: dict[str, float] = {}
    all_runs: dict[str, dict] = {}
    lines = [f"### Gymnasium env ({BENCH_SCENARIO}, one frame per step, {steps} steps per run, median of {runs}, "
             f"one core)", "",
             "| configuration | env steps/s | bare LoopRunner steps/s (reference) | ratio | target |",
             "|---|---|---|---|---|"]
    for name in CONFIGS:
        measured = bench_env(name, steps, runs)
        env_rates[name] = statistics.median(measured["env"])
        loop_rates[name] = statistics.median(measured["loop"])
        all_runs[name] = measured
        target = f"{TARGETS[name]:.0f}" if name in TARGETS else "-"
        lines.append(f"| {name} | {env_rates[name]:.1f} | {loop_rates[name]:.1f} | "
                     f"{env_rates[name] / loop_rates[name]:.2f} | {target} |")
    return {"json": {"env_steps_per_s": env_rates, "env_loop_steps_per_s": loop_rates, "env_runs": all_runs},
            "table": "\n".join(lines)}
