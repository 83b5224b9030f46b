"""The one executor behind ``uavtb regress`` and ``uavtb sweep`` (docs/batch.md, "Execution").

A batch is a list of ``Task`` (an id, its place in the batch, a worker function named ``"module:function"`` and its
JSON-ready keyword arguments). ``execute`` runs the tasks not yet in the ``ResultStore`` on ``workers`` parallel
workers and commits each ``TaskResult`` to the store in the parent as it arrives, under one progress bar over the
runs:

* ``process`` (default): ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start method. Every worker is
  a fresh interpreter: it imports the simulator and builds its own ``Simulation`` (and GL context) inside the task,
  never in the parent. With more than one worker, each is held to one core (``LP_NUM_THREADS=0``: llvmpipe
  rasterises in the calling thread; one numba and OpenMP thread).
* ``ray``: the same worker function as a Ray task (``num_cpus=1``). Without ``RAY_ADDRESS`` a local Ray instance of
  ``workers`` CPUs is started (no dashboard; workers at niceness 0 unless ``RAY_worker_niceness`` says otherwise,
not Ray's default 15); with it, the tasks go to that cluster (``ray start --head`` there,
  the package installed on every node). Ray is an optional extra (``pip install -e '.[ray]'``).

At most ``workers`` tasks are in flight, so a killed batch loses at most the runs in flight (none of the finished
ones: they are committed). A run that raises becomes an error row with its traceback; the others go on. A worker
process that dies (a segfault) breaks the pool: the pool is rebuilt and its in-flight runs are tried once more,
then recorded as errors.
"""

from __future__ import annotations

import importlib
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from detector.errors import DependencyMissing
from detector.progress import progress_bar
from sim.batch.store import ResultStore, TaskResult

BACKENDS = ("process", "ray")
REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Task:
    """One run of a batch: ``fn`` ("module:function") is called in a worker with ``kwargs`` and returns a JSON-ready
    dict."""

    task_id: str
    position: int
    fn: str
    kwargs: dict


def run_task(task: Task) -> TaskResult:
    """Run ``task`` here (in a worker): "ok" with the function's dict, or "error" with the traceback of whatever it
    raised."""
    t0 = time.perf_counter()
    try:
        module, _, name = task.fn.partition(":")
        result = getattr(importlib.import_module(module), name)(**task.kwargs)
        return TaskResult(task.task_id, task.position, "ok", result, "", time.perf_counter() - t0)
    except Exception:
        return TaskResult(task.task_id, task.position, "error", None, traceback.format_exc(),
                          time.perf_counter() - t0)


def _one_core_env() -> dict[str, str]:
    return {"LP_NUM_THREADS": "0", "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def _worker_init(env: dict[str, str], sys_path0: str) -> None:
    os.environ.update(env)
    if sys_path0 not in sys.path:  # the parent's code, not another installed copy
        sys.path.insert(0, sys_path0)


def execute(tasks: Iterable[Task], store: ResultStore, *, workers: int = 1, backend: str = "process",
            desc: str = "batch", progress: bool | None = None,
            on_result: Callable[[TaskResult], None] | None = None) -> None:
    """Run the ``tasks`` whose ids are not in ``store`` (module docstring), committing each result to ``store``
    and passing it to ``on_result``."""
    tasks = list(tasks)
    done = store.done_ids()
    todo = [t for t in tasks if t.task_id not in done]
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {', '.join(BACKENDS)}, found {backend!r}")
    with progress_bar(len(tasks), desc, enabled=progress, unit="run", initial=len(tasks) - len(todo)) as bar:
        def commit(r: TaskResult) -> None:
            store.add(r)
            bar.update(1)
            if on_result is not None:
                on_result(r)

        if not todo:
            return
        if backend == "process":
            _execute_processes(todo, workers, commit)
        else:
            _execute_ray(todo, workers, commit)


def _execute_processes(todo: list[Task], workers: int, commit: Callable[[TaskResult], None]) -> None:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    env = _one_core_env() if workers > 1 else {}
    ctx = multiprocessing.get_context("spawn")
    queue = list(reversed(todo))
    attempts: dict[str, int] = {}
    while queue:
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                                 initargs=(env, str(REPO_ROOT))) as pool:
            running = {}
            broken = False
            try:
                while queue or running:
                    while queue and len(running) < workers and not broken:
                        task = queue.pop()
                        attempts[task.task_id] = attempts.get(task.task_id, 0) + 1
                        running[pool.submit(run_task, task)] = task
                    finished, _ = wait(running, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        task = running.pop(fut)
                        try:
                            commit(fut.result())
                        except BrokenProcessPool:
                            broken = True
                            if attempts[task.task_id] < 2:
                                queue.append(task)
                            else:
                                commit(TaskResult(task.task_id, task.position, "error", None,
                                                  "the worker process died while flying this run (twice)", 0.0))
                    if broken and not running:
                        break
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise


def _execute_ray(todo: list[Task], workers: int, commit: Callable[[TaskResult], None]) -> None:
    try:
        import ray
    except ImportError:
        raise DependencyMissing("--backend ray: expected Ray to be installed, found no module 'ray'; install the "
                                "extra: pip install -e '.[ray]'") from None
    env = _one_core_env()
    if not ray.is_initialized():
        address = os.environ.get("RAY_ADDRESS")
        if address:
            ray.init(address=address, runtime_env={"env_vars": env}, log_to_driver=False)
        else:
            pythonpath = os.pathsep.join(p for p in (str(REPO_ROOT), os.environ.get("PYTHONPATH", "")) if p)
            # Ray starts its workers at niceness 15 (to keep its driver responsive); the batch's workers are the
            # work, and at 15 they starve on a loaded machine while process workers would not.
            os.environ.setdefault("RAY_worker_niceness", "0")
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False,
                     runtime_env={"env_vars": dict(env, PYTHONPATH=pythonpath)})
    remote = ray.remote(num_cpus=1, max_retries=0)(run_task)
    queue = list(reversed(todo))
    running: dict = {}
    while queue or running:
        while queue and len(running) < workers:
            task = queue.pop()
            running[remote.remote(task)] = task
        ready, _ = ray.wait(list(running), num_returns=1)
        for ref in ready:
            task = running.pop(ref)
            try:
                commit(ray.get(ref))
            except ray.exceptions.RayError as e:  # the worker died: the run is an error row
                commit(TaskResult(task.task_id, task.position, "error", None, f"Ray: {type(e).__name__}: {e}",
                                  0.0))


def shutdown_ray() -> None:
    """Stop the local Ray instance ``execute`` started, if any."""
    if "ray" in sys.modules:
        import ray

        if ray.is_initialized():
            ray.shutdown()
