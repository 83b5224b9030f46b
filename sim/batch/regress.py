"""``uavtb regress``: fly a suite, judge every run by the suite's criteria and, with a baseline, its tolerances
(docs/batch.md, "Regression suites").

Verdict of a run (``RunVerdict.status``): ``error`` (the run raised: its traceback is in the store and in
``runs/<run_id>/traceback.txt``), ``fail`` (a criterion failed, a metric regressed beyond its tolerance, or the
baseline's result for the run is not comparable: it flew another encounter, see ``sim.batch.suite``), else ``pass``.
A run the baseline does not hold is judged by the criteria alone ("new").

Baseline file (JSON, ``--update-baseline`` writes it): ``{"schema": "uavtb.batch.baseline/1", "suite": NAME,
"runs": {run_id: {"identity": {...}, "recorded": {...}, "metrics": {flat metrics}}}}``: ``identity`` the fields
that must match (``IDENTITY_FIELDS`` and the suite's ``comparable_on``), ``recorded`` the rest of the run's
``RunInfo`` (detector and policy parameters, package version, git revision), shown beside a regression.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from sim.batch.metrics import flat_metrics, format_value, value_from_json, value_to_json
from sim.batch.store import STORE_NAME, ResultStore, TaskResult
from sim.batch.suite import IDENTITY_FIELDS, OPTIONAL_IDENTITY_FIELDS, RunSpec, Suite, load_suite, with_policy
from sim.loop.daa import RunMetrics

BASELINE_SCHEMA = "uavtb.batch.baseline/1"


@dataclass(frozen=True)
class Regression:
    metric: str
    baseline: object
    current: object
    tolerance: str


@dataclass(frozen=True)
class RunVerdict:
    """One run's verdict (module docstring). ``comparison``: "comparable", "new" (no baseline entry), "not
    comparable" (``not_comparable`` names the fields that differ) or "" (no baseline given). ``changed``: recorded
    fields that differ from the baseline's (name → (baseline, current))."""

    spec: RunSpec
    status: str
    metrics: dict = field(default_factory=dict)
    failed_criteria: tuple[tuple[str, object], ...] = ()
    regressions: tuple[Regression, ...] = ()
    comparison: str = ""
    not_comparable: tuple[str, ...] = ()
    changed: dict = field(default_factory=dict)
    error: str = ""
    wall_s: float = 0.0
    run_dir: str = ""
    files: tuple[str, ...] = ()

    @property
    def run_id(self) -> str:
        return self.spec.run_id

    def reasons(self) -> list[str]:
        """One line per failing criterion, regression or comparability problem."""
        out = [f"criterion failed: {text} (found {format_value(v)})" for text, v in self.failed_criteria]
        out += [f"regressed: {r.metric} {format_value(r.baseline)} -> {format_value(r.current)} ({r.tolerance})"
                for r in self.regressions]
        if self.not_comparable:
            out.append(f"not comparable with the baseline: {', '.join(self.not_comparable)} differ")
        return out


def identity_of(metrics_json: dict, extra: tuple[str, ...]) -> tuple[dict, dict]:
    """(identity, recorded) of a run from its metrics JSON (module docstring)."""
    run = metrics_json["run"]
    identity = {k: run[k] for k in IDENTITY_FIELDS if k != "daa_config"}
    identity["daa_config"] = metrics_json["config"]
    for k in extra:
        identity[k] = run[k]
    recorded = {k: run[k] for k in OPTIONAL_IDENTITY_FIELDS if k not in extra}
    return identity, recorded


def load_baseline(path: Path) -> dict:
    """The ``runs`` of a baseline file; BatchInputError naming the file when it is malformed."""
    from sim.batch.cli import BatchInputError

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BatchInputError(f"--baseline {path}: expected a baseline JSON file (write one with "
                              f"--update-baseline), found no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise BatchInputError(f"--baseline {path}: expected a baseline JSON file, found {' '.join(str(e).split())}"
                              ) from None
    if not isinstance(data, dict) or data.get("schema") != BASELINE_SCHEMA or not isinstance(data.get("runs"), dict):
        found = data.get("schema") if isinstance(data, dict) else type(data).__name__
        raise BatchInputError(f"--baseline {path}: expected schema {BASELINE_SCHEMA!r} with a 'runs' mapping, "
                              f"found {found!r}")
    return data["runs"]


def judge(suite: Suite, spec: RunSpec, r: TaskResult | None, baseline: dict | None, run_dir: Path) -> RunVerdict:
    if r is None:
        return RunVerdict(spec, "error", error="no result (the batch was interrupted; --resume completes it)",
                          run_dir=str(run_dir))
    if r.status != "ok" or r.result is None:
        return RunVerdict(spec, "error", error=r.error, wall_s=r.wall_s, run_dir=str(run_dir),
                          files=tuple(sorted(p.name for p in run_dir.glob("*") if p.is_file())))
    mj = r.result["metrics"]
    flat = flat_metrics(RunMetrics.from_json(mj))
    failed = tuple((c.text, flat.get(c.metric)) for c in suite.criteria if c.check(flat) is False)
    regressions: list[Regression] = []
    comparison, not_comparable, changed = "", (), {}
    if baseline is not None:
        entry = baseline.get(spec.run_id)
        if entry is None:
            comparison = "new"
        else:
            identity, recorded = identity_of(mj, suite.comparable_on)
            base_id = entry.get("identity", {})
            not_comparable = tuple(k for k in identity if base_id.get(k) != identity[k])
            changed = {k: (entry.get("recorded", {}).get(k), v) for k, v in recorded.items()
                       if entry.get("recorded", {}).get(k) != v}
            if not_comparable:
                comparison = "not comparable"
            else:
                comparison = "comparable"
                base_metrics = {k: value_from_json(v) for k, v in entry.get("metrics", {}).items()}
                for tol in suite.tolerances:
                    if tol.metric in base_metrics and tol.metric in flat and \
                            tol.regressed(base_metrics[tol.metric], flat[tol.metric]):
                        words = [f"abs {tol.abs_:g}"] if tol.abs_ else []
                        words += [f"rel {tol.rel:g}"] if tol.rel else []
                        text = f"tolerance {' / '.join(words) or '0'}, better {tol.better or 'unchanged'}"
                        regressions.append(Regression(tol.metric, base_metrics[tol.metric], flat[tol.metric], text))
    status = "fail" if failed or regressions or not_comparable else "pass"
    return RunVerdict(spec, status, flat, failed, tuple(regressions), comparison, not_comparable, changed,
                      wall_s=r.wall_s, run_dir=str(run_dir), files=tuple(r.result.get("files", ())))


def baseline_json(suite: Suite, results: dict[str, TaskResult], old: dict | None) -> dict:
    runs = dict(old or {})
    for spec in suite.runs:
        r = results.get(spec.run_id)
        if r is None or r.status != "ok" or r.result is None:
            continue
        mj = r.result["metrics"]
        identity, recorded = identity_of(mj, suite.comparable_on)
        flat = flat_metrics(RunMetrics.from_json(mj))
        runs[spec.run_id] = {"identity": identity, "recorded": recorded,
                             "metrics": {k: value_to_json(v) for k, v in flat.items()}}
    return {"schema": BASELINE_SCHEMA, "suite": suite.name, "runs": runs}


def run_regress(args: argparse.Namespace) -> int:
    from detector.progress import progress_enabled
    from sim.batch.cli import BatchInputError
    from sim.batch.executor import Task, execute, shutdown_ray
    from sim.batch.reports import write_suite_reports

    suite = load_suite(args.suite)
    if args.policy is not None:
        from sim.batch.cli import _check_policy

        _check_policy(args.policy)
        suite = with_policy(suite, args.policy)
    if args.update_baseline and args.baseline is None:
        raise BatchInputError("--update-baseline: expected --baseline FILE to write, found none")
    baseline = None
    if args.baseline is not None and not args.update_baseline:
        baseline = load_baseline(args.baseline)
    elif args.update_baseline and args.baseline.exists():
        baseline = load_baseline(args.baseline)  # kept for the runs that fail now
    out = args.report or Path("results") / "regress" / suite.name
    tasks = [Task(spec.run_id, i, "sim.batch.work:fly_suite_run",
                  {"spec": spec.to_json(), "run_dir": str(out / "runs" / spec.run_id), "plots": suite.plots,
                   "video": suite.video})
             for i, spec in enumerate(suite.runs)]
    t0 = time.perf_counter()

    def save_traceback(r: TaskResult) -> None:
        if r.status == "error":
            d = out / "runs" / r.task_id
            d.mkdir(parents=True, exist_ok=True)
            (d / "traceback.txt").write_text(r.error)

    with ResultStore(out / STORE_NAME, kind="regress", name=suite.name, content_hash=suite.content_hash,
                     resume=args.resume) as store:
        try:
            with progress_enabled(not args.no_progress):
                execute(tasks, store, workers=args.workers, backend=args.backend, desc=f"suite {suite.name}",
                        progress=not args.no_progress, on_result=save_traceback)
        finally:
            shutdown_ray()
        results = {r.task_id: r for r in store.results()}
    wall = time.perf_counter() - t0
    verdicts = [judge(suite, spec, results.get(spec.run_id), None if args.update_baseline else baseline,
                      out / "runs" / spec.run_id) for spec in suite.runs]
    if args.update_baseline:
        args.baseline.parent.mkdir(parents=True, exist_ok=True)
        args.baseline.write_text(json.dumps(baseline_json(suite, results, baseline), indent=2, sort_keys=True)
                                 + "\n")
    files = write_suite_reports(suite, verdicts, out, junit=args.junit, wall_s=wall,
                                baseline=None if args.update_baseline else args.baseline)
    n = {s: sum(v.status == s for v in verdicts) for s in ("pass", "fail", "error")}
    for v in verdicts:
        if v.status == "pass":
            continue
        what = v.reasons() if v.status == "fail" else [f"error: {_last_line(v.error)} "
                                                       f"(traceback: {Path(v.run_dir) / 'traceback.txt'})"]
        for line in what:
            print(f"{v.status.upper()} {v.run_id} ({v.spec.scenario}): {line}")
    print(f"uavtb regress: suite {suite.name}: {len(verdicts)} runs, {n['pass']} passed, {n['fail']} failed, "
          f"{n['error']} errors in {wall:.1f} s; reports: {', '.join(str(f) for f in files)}")
    if args.update_baseline:
        print(f"uavtb regress: wrote the baseline {args.baseline}", file=sys.stderr)
    return 0 if n["fail"] == 0 and n["error"] == 0 else 1


def _last_line(text: str) -> str:
    lines = [x for x in text.strip().splitlines() if x.strip()]
    return lines[-1].strip() if lines else "error"

