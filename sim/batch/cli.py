"""``uavtb regress`` and ``uavtb sweep`` (docs/batch.md): batches of closed-loop runs on local processes or Ray.

``uavtb regress SUITE [--workers N] [--backend process|ray] [--baseline FILE] [--update-baseline] [--junit FILE]
[--report DIR] [--resume] [--no-progress]``: fly a suite's runs, judge them by its criteria and (with
``--baseline``) its tolerances; exit 0 when every run passed, 1 when a criterion failed, a metric regressed, a run
crashed (an error row) or a baseline result is not comparable, 2 on bad input.

``uavtb sweep SWEEP_FILE --n N [--detector NAME] [--policy NAME] [--workers N] [--backend process|ray]
[--report DIR] [--resume] [--no-progress]``: fly encounters 0..N-1 of a sweep unequipped and equipped and report
the risk ratio; exit 0 when every encounter was flown, 1 when some crashed, 2 on bad input.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from detector.cli import positive_int
from detector.errors import UavtbError
from detector.progress import add_progress_flag, progress_enabled


class BatchInputError(UavtbError, ValueError):
    """A batch argument is wrong: names it, the expected and the found value."""


def _add_batch_args(p: argparse.ArgumentParser) -> None:
    from sim.batch.executor import BACKENDS

    p.add_argument("--workers", type=positive_int, default=1, metavar="N", help="parallel workers (default 1)")
    p.add_argument("--backend", choices=BACKENDS, default="process",
                   help="process: local processes (spawn; default); ray: Ray tasks (RAY_ADDRESS for a cluster)")
    p.add_argument("--report", type=Path, default=None, metavar="DIR",
                   help="report folder, with the results store results.sqlite")
    p.add_argument("--resume", action="store_true",
                   help="complete the batch of the report folder's results store (runs already there are kept)")
    add_progress_flag(p)


def add_commands(sub) -> None:
    """Add ``regress`` and ``sweep`` to the ``uavtb`` subcommands."""
    from sim.loop.cli import detector_name

    p = sub.add_parser("regress", help="fly a scenario regression suite and judge it by its criteria and a "
                                       "baseline (JUnit, CSV, HTML and Markdown reports)")
    p.add_argument("suite", metavar="SUITE", help="library suite name (scenarios/suites: default, smoke) or YAML path")
    p.add_argument("--baseline", type=Path, default=None, metavar="FILE", help="baseline JSON to compare against")
    p.add_argument("--update-baseline", action="store_true",
                   help="write this run's results as the baseline FILE (instead of comparing)")
    p.add_argument("--junit", type=Path, default=None, metavar="FILE", help="also write JUnit XML")
    p.add_argument("--policy", default=None, metavar="NAME|PATH",
                   help="fly every run with this policy instead of the suite's: a registered name or a trained "
                        "model's folder (its own parameters; the suite's policy_params are dropped)")
    _add_batch_args(p)
    p.set_defaults(func=cmd_regress)

    p = sub.add_parser("sweep", help="fly a Monte Carlo encounter sweep unequipped and equipped; risk ratio")
    p.add_argument("sweep", metavar="SWEEP_FILE", help="library sweep name (scenarios/sweeps) or YAML path")
    p.add_argument("--n", type=positive_int, required=True, metavar="N", help="encounters 0..N-1")
    p.add_argument("--detector", type=detector_name, default="sw-carry", metavar="NAME",
                   help="detector of the equipped runs (default sw-carry)")
    p.add_argument("--policy", default="baseline", metavar="NAME",
                   help="policy of the equipped runs (default baseline; what sim.loop.policies.make_policy takes)")
    _add_batch_args(p)
    p.set_defaults(func=cmd_sweep)


def _check_policy(name: str) -> None:
    from sim.loop.policies import make_policy

    try:
        make_policy(name)
    except (ValueError, TypeError, OSError) as e:
        raise BatchInputError(f"--policy: expected a policy sim.loop.policies.make_policy builds, found {name!r} "
                              f"({' '.join(str(e).split())})") from None


# ------------------------------------------------------------------------------------------------ sweep
def cmd_sweep(args: argparse.Namespace) -> int:
    from scenarios.loader import scenario_to_dict
    from sim.batch.executor import Task, execute, shutdown_ray
    from sim.batch.store import STORE_NAME, ResultStore
    from sim.batch.sweep import load_sweep
    from sim.batch.sweep_report import summary_lines, write_sweep_report

    sweep = load_sweep(args.sweep)
    _check_policy(args.policy)
    if args.policy == "none":
        raise BatchInputError("--policy: expected the policy of the equipped runs (the unequipped ones fly 'none'), "
                              "found 'none'")
    out = args.report or Path("results") / "sweep" / f"{sweep.name}-{args.detector}-{args.policy}"
    content = f"{sweep.content_hash}:{args.detector}:{args.policy}"
    t0 = time.perf_counter()
    with ResultStore(out / STORE_NAME, kind="sweep", name=sweep.name, content_hash=content,
                     resume=args.resume) as store:
        tasks = []
        for i in range(args.n):
            enc = sweep.encounter(i)
            tasks.append(Task(f"enc{i:06d}", i, "sim.batch.work:fly_encounter",
                              {"scenario": scenario_to_dict(enc.scenario), "seed": enc.seed,
                               "detector": args.detector, "policy": args.policy}))
        try:
            with progress_enabled(not args.no_progress):
                execute(tasks, store, workers=args.workers, backend=args.backend, desc=f"sweep {sweep.name}",
                        progress=not args.no_progress)
        finally:
            shutdown_ray()
        results = store.results()
    wall = time.perf_counter() - t0
    summary = write_sweep_report(sweep, args.n, results, args.detector, args.policy, out, wall_clock_s=wall)
    print("\n".join(line for line in summary_lines(summary, wall) if line and not line.startswith("!")))
    print(f"uavtb sweep: wrote {out / 'summary.md'}, {out / 'index.html'}, {out / 'encounters.csv'}")
    return 1 if summary.n_errors else 0


# ------------------------------------------------------------------------------------------------ regress
def cmd_regress(args: argparse.Namespace) -> int:
    from sim.batch.regress import run_regress

    return run_regress(args)

