"""The batch runner's section of ``uavtb bench``: ``batch_smoke_wall_s`` → ``{"1": s, "2": s}``, the wall-clock
time of the ``smoke`` suite (``uavtb regress smoke``: three physics-only collision courses with plots) on one and on
two ``process`` workers, and ``batch_smoke_speedup`` (one worker's time / two workers'); reference: 1.7, the
speed-up the parallel executor is meant to reach on two cores.

Each timing is a fresh batch (a new results store in a temporary folder, new spawn workers, so the workers' start-up
counts, as it does for a user); the 1- and 2-worker batches alternate so that the machine's changing load hits both
alike, and the medians are reported. Wall-clock, not CPU time: the speed-up of parallel workers is the point. On a
shared machine other load lowers it; the figure is what this machine gave at the time.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

SUITE = "smoke"
TARGET_SPEEDUP = 1.7


def time_suite(workers: int, suite_name: str = SUITE) -> float:
    """Wall-clock seconds of one fresh batch of the suite on ``workers`` process workers."""
    from sim.batch.executor import Task, execute
    from sim.batch.store import STORE_NAME, ResultStore
    from sim.batch.suite import load_suite

    suite = load_suite(suite_name)
    with tempfile.TemporaryDirectory(prefix="uavtb-bench-batch-") as tmp:
        out = Path(tmp)
        tasks = [Task(s.run_id, i, "sim.batch.work:fly_suite_run",
                      {"spec": s.to_json(), "run_dir": str(out / "runs" / s.run_id), "plots": suite.plots,
                       "video": suite.video}) for i, s in enumerate(suite.runs)]
        t0 = time.perf_counter()
        with ResultStore(out / STORE_NAME, kind="bench", name=suite.name, content_hash="bench",
                         resume=False) as store:
            execute(tasks, store, workers=workers, progress=False)
            errors = [r.task_id for r in store.results() if r.status != "ok"]
        wall = time.perf_counter() - t0
    if errors:
        raise RuntimeError(f"suite {suite_name}: runs failed: {errors}")
    return wall


def run_benchmarks(quick: bool) -> dict:
    """``{"json": {"batch_smoke_wall_s": ..., "batch_smoke_speedup": ..., "batch_smoke_runs": ...}, "table": md}``."""
    runs = 1 if quick else 3
    walls: dict[str, list[float]] = {"1": [], "2": []}
    for _ in range(runs):
        for workers in (1, 2):
            walls[str(workers)].append(time_suite(workers))
    med = {k: statistics.median(v) for k, v in walls.items()}
    speedup = med["1"] / med["2"]
    table = "\n".join([
        f"### Batch runner (suite {SUITE}, process workers, wall clock, median of {runs})", "",
        "| workers | suite wall-clock | speed-up over 1 worker | reference | ratio |", "|---|---|---|---|---|",
        f"| 1 | {med['1']:.1f} s | 1.00 | – | – |",
        f"| 2 | {med['2']:.1f} s | {speedup:.2f} | {TARGET_SPEEDUP} (target) | {speedup / TARGET_SPEEDUP:.2f} |",
    ])
    return {"json": {"batch_smoke_wall_s": med, "batch_smoke_speedup": speedup, "batch_smoke_runs": walls},
            "table": table}
