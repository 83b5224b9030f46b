"""``uavtb bench``: how fast the testbed runs on this machine.

Measured here (medians of several timed runs, each after a warm-up):

* ``physics_steps_per_s``: ``mujoco.mj_step`` on a library world (ego, intruders, terrain), no rendering;
  reference: the scenario's physics rate (real time).
* ``render_fps`` at 320×240, 640×480 and 1280×720: one detector-camera frame with the default camera settings
  (shadows and multisampling off, the camera model applied), through ``sim.render_bench.benchmark_render``; reference: the
  60 frames/s target (twice the 30 Hz camera rate). Wall-clock (``render_fps``, llvmpipe on every core) and on one core
  (``render_fps_one_core``: llvmpipe rasterising in the calling thread, frames per CPU-second); and the cost of
  edge anti-aliasing: one-core 640×480 with and without it, their runs interleaved in one process
  (``edge_aa_cost_one_core``), so that the machine's changing speed hits both alike.
* ``world_step_fps`` at 640×480: ``Simulation.step_frame`` on its scripted path, i.e. physics + controller + IMU +
  render + camera model + ground truth per camera frame; reference: the camera rate (real time).

Then the sections of the other packages: ``detector.bench.run_benchmarks(quick)``,
``rtl_bridge.bench.run_benchmarks(quick)``, ``sim.loop.bench.run_benchmarks(quick)`` (the closed loop),
``sim.envs.bench.run_benchmarks(quick)`` (the Gymnasium env's steps/s) and ``sim.batch.bench.run_benchmarks(quick)``
(the batch runner) each return ``{"json": {...}, "table": "markdown"}``; their JSON keys
(``detector_fps``, ``rtl``, ...) are merged into the top level of the bench JSON. A section that cannot be imported
or raises is marked failed (``sections``), the others' figures are still written, and ``uavtb bench`` exits 1.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

RENDER_RESOLUTIONS = ((320, 240), (640, 480), (1280, 720))
RENDER_TARGET_FPS = 60.0
BENCH_SCENARIO = "crossing_uav"
HOSTED_BENCH_MODULES = (("detector", "detector.bench"), ("rtl", "rtl_bridge.bench"), ("loop", "sim.loop.bench"),
                        ("env", "sim.envs.bench"), ("batch", "sim.batch.bench"))


@dataclass(frozen=True)
class Plan:
    """How much to measure: ``runs`` timed repetitions (the median is reported), each of ``*_per_run`` units."""

    runs: int
    physics_steps_per_run: int
    render_frames_per_run: int
    world_frames_per_run: int

    @staticmethod
    def for_mode(quick: bool) -> Plan:
        return Plan(3, 500, 10, 8) if quick else Plan(5, 3000, 60, 45)


@dataclass(frozen=True)
class Row:
    """One line of the table: a measured rate, its reference and their ratio (value / reference)."""

    section: str
    quantity: str
    value: float
    unit: str
    reference: float | None
    reference_label: str

    def markdown(self) -> str:
        ratio = f"{self.value / self.reference:.2f}" if self.reference else "–"
        ref = f"{self.reference:,.0f} ({self.reference_label})" if self.reference else self.reference_label
        return f"| {self.section} | {self.quantity} | {self.value:,.1f} {self.unit} | {ref} | {ratio} |"


def median_rate(fn: Callable[[], int], runs: int) -> tuple[float, list[float]]:
    """Call ``fn`` (which does some work and returns how many units it did) once to warm up, then ``runs`` times
    timed; returns (median units/s, every run's units/s)."""
    fn()
    rates = []
    for _ in range(runs):
        t0 = time.perf_counter()
        n = fn()
        dt = time.perf_counter() - t0
        rates.append(n / dt)
    return statistics.median(rates), rates


def _scenario(width_px: int = 640, height_px: int = 480):
    from scenarios.loader import load_scenario

    sc = load_scenario(BENCH_SCENARIO)
    cam = dataclasses.replace(sc.ego.camera, width_px=width_px, height_px=height_px)
    return dataclasses.replace(sc, ego=dataclasses.replace(sc.ego, camera=cam), duration_s=600.0)


def bench_physics(plan: Plan) -> tuple[float, list[float], float]:
    """mj_step rate on the bench scenario's world; returns (median steps/s, runs, physics_hz of the scenario)."""
    import mujoco

    from sim.simulation import Simulation

    sc = _scenario()
    with Simulation(sc, render=False) as sim:
        sim.step_frame()  # frame 0: the controller and intruders are initialised
        model, data = sim.model, sim.data

        def run() -> int:
            for _ in range(plan.physics_steps_per_run):
                mujoco.mj_step(model, data)
            return plan.physics_steps_per_run

        med, runs = median_rate(run, plan.runs)
    return med, runs, sc.timing.physics_hz


def _one_core(code: str, what: str) -> str:
    """Run ``code`` in a child Python with ``LP_NUM_THREADS=0`` (Mesa then rasterises in the calling thread; it
    reads the variable once, when the driver loads, hence the separate process); return its last stdout line."""
    env = dict(os.environ, LP_NUM_THREADS="0")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"one-core render benchmark ({what}) failed: {proc.stderr.strip()}")
    return proc.stdout.strip().splitlines()[-1]


def bench_render(plan: Plan, width_px: int, height_px: int) -> tuple[float, float]:
    """Frames/s of one detector-camera frame (RGB render + camera model + gray + segmentation + ground truth) at the
    given size with the default camera settings, on the stand-alone textured scene of ``sim.render_bench``.

    Returns (wall-clock frames/s in this process, frames/s on one core). llvmpipe rasterises on every core, so the
    wall-clock figure uses the whole machine. The one-core figure comes from a child process with
    ``LP_NUM_THREADS=0``, timed per CPU-second so that other load on a shared machine does not count.
    """
    from sim.render_bench import benchmark_render

    wall = benchmark_render(width_px, height_px, plan.render_frames_per_run, repeats=plan.runs, clock="wall")
    code = ("from sim.render_bench import benchmark_render; "
            f"print(benchmark_render({width_px}, {height_px}, {plan.render_frames_per_run}, repeats={plan.runs}, "
            "clock='cpu'))")
    return float(wall), float(_one_core(code, f"{width_px}x{height_px}"))


def bench_edge_aa_cost(plan: Plan, width_px: int = 640, height_px: int = 480) -> tuple[float, float]:
    """One-core frames/s of the default detector camera and of the same without edge anti-aliasing, their runs
    interleaved in one child process (``sim.render_bench.benchmark_render_interleaved``): (with, without)."""
    code = ("from scenarios.schema import CameraConfig; "
            "from sim.render_bench import benchmark_render_interleaved as b; "
            f"print(*b({width_px}, {height_px}, [CameraConfig(), CameraConfig(edge_antialiasing=False)], "
            f"{plan.render_frames_per_run}, repeats={plan.runs}, clock='cpu'))")
    with_aa, without = _one_core(code, f"edge anti-aliasing cost {width_px}x{height_px}").split()
    return float(with_aa), float(without)


def bench_world_step(plan: Plan) -> tuple[float, list[float], float]:
    """Simulation.step_frame rate at 640×480 with rendering; returns (median frames/s, runs, camera rate)."""
    from sim.simulation import Simulation

    sc = _scenario(640, 480)
    with Simulation(sc, render=True) as sim:
        sim.step_frame()

        def run() -> int:
            for _ in range(plan.world_frames_per_run):
                sim.step_frame()
            return plan.world_frames_per_run

        med, runs = median_rate(run, plan.runs)
    return med, runs, sc.ego.camera.rate_hz


def machine_info() -> dict:
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "mujoco_gl": os.environ.get("MUJOCO_GL", "(unset: sim.gl picks)"),
    }


def run_all(*, json_path: str | Path | None = None, quick: bool = False, progress: bool = True,
            out=None) -> dict:
    """Measure everything, print the Markdown table to ``out`` (default: stdout), write the JSON to ``json_path``;
    returns the JSON dict."""
    out = sys.stdout if out is None else out
    plan = Plan.for_mode(quick)

    def say(msg: str) -> None:
        if progress:
            print(f"bench: {msg}", file=sys.stderr, flush=True)

    rows: list[Row] = []
    result: dict = {"quick": quick, "machine": machine_info(), "runs": {}, "sections": {}}

    say("physics")
    steps, runs, physics_hz = bench_physics(plan)
    result["physics_steps_per_s"] = steps
    result["runs"]["physics_steps_per_s"] = runs
    rows.append(Row("sim", "physics (mj_step)", steps, "steps/s", physics_hz, "real time at physics_hz"))

    result["render_fps"] = {}
    result["render_fps_one_core"] = {}
    for w, h in RENDER_RESOLUTIONS:
        say(f"render {w}x{h}")
        wall_fps, cpu_fps = bench_render(plan, w, h)
        key = f"{w}x{h}"
        result["render_fps"][key] = wall_fps
        result["render_fps_one_core"][key] = cpu_fps
        rows.append(Row("sim", f"render + camera model {key}", wall_fps, "frames/s", RENDER_TARGET_FPS, "target"))
        rows.append(Row("sim", f"render + camera model {key}, one core", cpu_fps, "frames/s",
                        RENDER_TARGET_FPS, "target"))
    say("edge anti-aliasing cost 640x480, one core")
    cpu_on, cpu_off = bench_edge_aa_cost(plan)
    result["edge_aa_cost_one_core"] = {"640x480": {"with": cpu_on, "without": cpu_off}}
    rows.append(Row("sim", "render + camera model 640x480, one core, runs interleaved: with edge anti-aliasing",
                    cpu_on, "frames/s", cpu_off, "without it"))
    result["sections"]["render"] = "measured"

    say("world step 640x480")
    fps, runs, cam_hz = bench_world_step(plan)
    result["world_step_fps"] = {"640x480": fps}
    result["runs"]["world_step_fps"] = {"640x480": runs}
    rows.append(Row("sim", "world step (physics+IMU+render) 640x480", fps, "frames/s", cam_hz,
                    "real time at the camera rate"))
    result["sections"]["sim"] = "measured"

    extra_tables = []
    for section, module_name in HOSTED_BENCH_MODULES:
        say(section)
        try:
            part = importlib.import_module(module_name).run_benchmarks(quick)
        except Exception as e:  # noqa: BLE001 - keep the other sections' figures; the failure is reported and
            # makes `uavtb bench` exit non-zero (see cmd_bench), it is not hidden
            result["sections"][section] = f"failed: {type(e).__name__}: {e}"
            continue
        clash = set(part["json"]) & set(result)
        if clash:
            raise RuntimeError(f"{module_name}.run_benchmarks: JSON keys {sorted(clash)} clash with the bench's own")
        result.update(part["json"])
        extra_tables.append(part["table"].rstrip())
        result["sections"][section] = "measured"

    lines = [
        f"## uavtb bench{' (quick)' if quick else ''}: medians of {plan.runs} runs",
        "",
        "| section | measurement | median | reference | ratio |",
        "|---|---|---|---|---|",
        *(r.markdown() for r in rows),
        "",
    ]
    for t in extra_tables:
        lines += [t, ""]
    failed = {k: v.removeprefix("failed: ") for k, v in result["sections"].items() if v.startswith("failed")}
    if failed:
        lines.append("Sections FAILED: " + "; ".join(f"{k} ({why})" for k, why in failed.items()))
    print("\n".join(lines), file=out, flush=True)
    if json_path is not None:
        p = Path(json_path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {p}", file=out)
    return result
