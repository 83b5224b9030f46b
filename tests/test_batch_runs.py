"""Batch runs that fly (slow): a planted regression, an injected crash, kill -9 and --resume, the Ray and process
backends on the smoke suite, and the sweep's unequipped shortcut (docs/batch.md)."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from sim.batch.suite import load_suite
from sim.cli import main

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[1]


def _suite(tmp_path: Path, name: str, body: str) -> Path:
    p = tmp_path / f"{name}.yaml"
    p.write_text(textwrap.dedent(body))
    return p


def _rows(store: Path) -> list[tuple]:
    with sqlite3.connect(store) as db:
        return db.execute("SELECT task_id, status, result_json, finished_at FROM results ORDER BY task_id").fetchall()


def _committed_so_far(store: Path) -> int:
    """Rows in a store that a running batch is writing: 0 while it does not exist or has no results table yet."""
    try:
        return len(_rows(store)) if store.exists() else 0
    except sqlite3.OperationalError:  # created, its tables not yet
        return 0


def test_planted_regression_is_named_and_a_junit_failure(tmp_path, capsys):
    """Baseline with the oracle's default boxes, then the same suite with the oracle's min_area_px raised (boxes
    only once the intruder is large): exit 1, the scenario and the metric named, a JUnit failure."""
    body = """\
        schema_version: 1
        name: planted
        runs:
          - scenario: cc_crossing_uav
            detector: oracle
            render: false
            detector_params: {{min_area_px: {area}}}
        tolerances:
          min_separation_m: {{abs: 2.0}}
          first_alert_time_to_cpa_s: {{abs: 0.5}}
        report: {{plots: false}}
        """
    base = tmp_path / "baseline.json"
    suite = _suite(tmp_path, "before", body.format(area=1))
    assert main(["regress", str(suite), "--baseline", str(base), "--update-baseline", "--report",
                 str(tmp_path / "r1"), "--no-progress"]) == 0
    recorded = json.loads(base.read_text())["runs"]["cc_crossing_uav.oracle.baseline.s22"]
    assert recorded["recorded"]["detector_params"] == {"min_area_px": 1}
    capsys.readouterr()
    suite = _suite(tmp_path, "after", body.format(area=1000))
    junit = tmp_path / "junit.xml"
    assert main(["regress", str(suite), "--baseline", str(base), "--junit", str(junit), "--report",
                 str(tmp_path / "r2"), "--no-progress"]) == 1
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if "regressed: min_separation_m" in ln)
    assert line.startswith("FAIL cc_crossing_uav.oracle.baseline.s22 (cc_crossing_uav): regressed: min_separation_m")
    base_sep = recorded["metrics"]["min_separation_m"]
    assert f"{base_sep:.2f} -> " in line
    cases = ET.parse(junit).getroot().findall("./testsuite/testcase")
    assert len(cases) == 1 and cases[0].get("name") == "cc_crossing_uav.oracle.baseline.s22"
    failure = cases[0].find("failure")
    assert failure is not None and failure.get("type") == "regression" and "min_separation_m" in failure.get("message")
    assert cases[0].find("error") is None
    props = {p.get("name"): p.get("value") for p in cases[0].iter("property")}
    assert props["scenario"] == "cc_crossing_uav" and float(props["metric.min_separation_m"]) < base_sep - 2.0
    summary = (tmp_path / "r2" / "summary.md").read_text()
    assert "| min_separation_m |" in summary and "detector_params" in summary  # what changed is shown

    # The same run on an edited scenario file is not comparable: neither a pass nor a regression.
    sc = tmp_path / "cc_crossing_uav.yaml"
    sc.write_text((REPO / "scenarios/library/cc_crossing_uav.yaml").read_text().replace("gust_std_mps: 0.8",
                                                                                       "gust_std_mps: 0.9"))
    edited = _suite(tmp_path, "edited", body.format(area=1).replace("scenario: cc_crossing_uav",
                                                                    "scenario: cc_crossing_uav.yaml"))
    capsys.readouterr()
    assert main(["regress", str(edited), "--baseline", str(base), "--report", str(tmp_path / "r3"),
                 "--no-progress"]) == 1
    assert "not comparable with the baseline: scenario_hash differ" in capsys.readouterr().out


def test_a_crashing_run_is_an_error_row_and_the_others_finish(tmp_path, capsys):
    suite = _suite(tmp_path, "crash", """\
        schema_version: 1
        name: crash
        defaults: {render: false, overrides: {duration_s: 2.0}}
        runs:
          - {scenario: cc_crossing_uav, detector: oracle}
          - {scenario: cc_crossing_uav, detector: fault, detector_params: {fail_at_frame: 40}, label: faulty}
          - {scenario: cc_head_on_uav, detector: oracle}
        report: {plots: false}
        """)
    junit = tmp_path / "junit.xml"
    report = tmp_path / "r"
    assert main(["regress", str(suite), "--workers", "2", "--junit", str(junit), "--report", str(report),
                 "--no-progress"]) == 1
    out = capsys.readouterr().out
    assert "ERROR faulty.cc_crossing_uav" in out and "InjectedFault: fault: injected failure at frame 40" in out
    rows = _rows(report / "results.sqlite")
    assert sorted(r[1] for r in rows) == ["error", "ok", "ok"]
    faulty = next(d for d in (report / "runs").iterdir() if d.name.startswith("faulty."))
    assert "InjectedFault" in (faulty / "traceback.txt").read_text()
    suite_el = ET.parse(junit).getroot().find("testsuite")
    assert suite_el.get("errors") == "1" and suite_el.get("failures") == "0"
    errors = [tc for tc in suite_el.findall("testcase") if tc.find("error") is not None]
    assert [tc.get("name") for tc in errors] == [faulty.name]
    for d in (report / "runs").iterdir():
        if d != faulty:
            assert json.loads((d / "metrics.json").read_text())["n_frames"] == 61  # frames 0..60 of 2 s at 30 Hz


def test_kill_9_then_resume_flies_every_run_exactly_once(tmp_path):
    suite = _suite(tmp_path, "resume", """\
        schema_version: 1
        name: resume
        defaults: {detector: oracle, render: false, overrides: {duration_s: 20.0}}
        runs:
          - scenarios: [cc_crossing_uav, cc_head_on_uav, cc_converging_uav]
            seeds: [1, 2]
        report: {plots: false}
        """)
    report = tmp_path / "r"
    store = report / "results.sqlite"
    cmd = [sys.executable, "-m", "sim.cli", "regress", str(suite), "--report", str(report), "--no-progress"]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        # physics-only runs fly at tens of times real time: 20 s runs take a few tenths of a second each, so the
        # store is polled often enough to kill the suite between its second and its last run
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and proc.poll() is None:
            if _committed_so_far(store) >= 2:
                break
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the command and its worker, mid-suite
        proc.wait()
    before = _rows(store)
    assert 2 <= len(before) < 6, f"killed after {len(before)} of 6 runs"
    done = subprocess.run(cmd + ["--resume"], cwd=REPO, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    after = _rows(store)
    ids = [r[0] for r in after]
    assert sorted(ids) == sorted(r.run_id for r in load_suite(str(suite)).runs) and len(set(ids)) == 6
    assert all(r in after for r in before)  # the committed results are kept as they were, not flown again
    assert "6 runs, 6 passed" in done.stdout


def test_process_and_ray_backends_give_identical_metrics_on_the_smoke_suite(tmp_path):
    pytest.importorskip("ray")
    reports = {}
    for backend in ("process", "ray"):
        reports[backend] = tmp_path / backend
        assert main(["regress", "smoke", "--workers", "2", "--backend", backend, "--report", str(reports[backend]),
                     "--no-progress"]) == 0
    runs = [r.run_id for r in load_suite("smoke").runs]
    for rid in runs:
        a, b = (json.loads((reports[k] / "runs" / rid / "metrics.json").read_text()) for k in ("process", "ray"))
        assert a == b, rid
    assert {r[0] for r in _rows(reports["ray"] / "results.sqlite")} == set(runs)


@pytest.mark.render
def test_the_unequipped_run_is_the_same_rendered_or_physics_only():
    """The sweep flies the unequipped twin physics-only with the oracle (sim/batch/work.py): with the policy none the
    flight and the separation do not depend on rendering or the detector."""
    from sim.batch.sweep import load_sweep
    from sim.loop.runner import LoopConfig, run_scenario

    enc = load_sweep("cc_encounters").encounter(1)
    sc = dataclasses.replace(enc.scenario, duration_s=4.0)
    rendered = run_scenario(sc, LoopConfig(detector="sw-carry", policy="none"), seed=enc.seed).metrics
    physics = run_scenario(sc, LoopConfig(detector="oracle", policy="none", render=False), seed=enc.seed).metrics
    assert rendered.outcome == physics.outcome and rendered.ego == physics.ego
    for a, b in zip(rendered.intruders, physics.intruders, strict=True):
        assert (a.min_separation_m, a.t_cpa_s, a.volumes, a.nmac) == (b.min_separation_m, b.t_cpa_s, b.volumes, b.nmac)


@pytest.mark.slow
def test_a_small_sweep_reports_the_counts_it_flew_and_resumes_without_reflying(tmp_path, capsys):
    """`uavtb sweep` end to end (oracle boxes, physics-only): sweep.json's NMAC counts are those of encounters.csv,
    the Markdown and HTML pages carry the risk ratio and the histogram, and `--resume` flies nothing again."""
    import csv

    out = tmp_path / "sweep"
    argv = ["sweep", "cc_encounters", "--n", "3", "--detector", "oracle", "--policy", "baseline", "--report", str(out),
            "--no-progress"]
    assert main(argv) == 0
    summary = json.loads((out / "sweep.json").read_text())
    rows = list(csv.DictReader((out / "encounters.csv").open()))
    assert [int(r["index"]) for r in rows] == [0, 1, 2] and summary["n_flown"] == 3 and summary["n_errors"] == 0
    rr = summary["risk_ratio"]
    assert rr["equipped"] == sum(r["equipped_outcome"] in ("nmac", "collision") for r in rows)
    assert rr["unequipped"] == sum(r["unequipped_outcome"] in ("nmac", "collision") for r in rows)
    lo, hi = rr["exact_95"]
    assert lo <= rr["ratio"] <= hi
    page = (out / "index.html").read_text()
    assert "risk ratio" in page and "<img" in page and "min_separation.png" in page
    assert "risk ratio" in (out / "summary.md").read_text()
    before = _rows(out / "results.sqlite")
    assert main([*argv, "--resume"]) == 0
    assert _rows(out / "results.sqlite") == before
    assert json.loads((out / "sweep.json").read_text())["risk_ratio"] == rr


def test_regress_policy_flag_flies_every_run_with_that_policy(tmp_path, capsys):
    """``uavtb regress SUITE --policy NAME``: the suite's runs flown by another policy (its id in the run ids, the
    suite's policy parameters dropped), judged by the suite's criteria (the unequipped ego fails them on a collision
    course: exit 1); an unknown policy is a user error (exit 2) naming --policy."""
    suite = _suite(tmp_path, "one", """\
        schema_version: 1
        name: one
        runs:
          - scenario: cc_crossing_uav
            detector: oracle
            render: false
            policies: [baseline]
            policy_params: {tau_alert_s: 9.0}
          - scenario: cc_crossing_uav
            detector: oracle
            render: false
            policy: oracle
        criteria:
          - outcome in [clear, avoided, loss_of_well_clear]
        report: {plots: false}
        """)
    junit = tmp_path / "junit.xml"
    assert main(["regress", str(suite), "--policy", "none", "--junit", str(junit), "--report", str(tmp_path / "r"),
                 "--no-progress"]) == 1
    cases = ET.parse(junit).getroot().findall("./testsuite/testcase")
    assert [c.get("name") for c in cases] == ["cc_crossing_uav.oracle.none.s22"]
    assert cases[0].find("failure") is not None
    capsys.readouterr()
    assert main(["regress", str(suite), "--policy", "nonesuch", "--report", str(tmp_path / "r2"),
                 "--no-progress"]) == 2
    assert "--policy: expected a policy" in capsys.readouterr().err


def test_with_policy_names_a_model_path_by_its_folder(tmp_path):
    from sim.batch.suite import suite_from_dict, with_policy

    suite = suite_from_dict({"schema_version": 1, "name": "s", "runs": [
        {"scenario": "cc_crossing_uav", "detector": "oracle", "policies": ["baseline", "oracle"]}]})
    model = tmp_path / "models" / "ppo_avoid"
    flown = with_policy(suite, str(model))
    assert [r.run_id for r in flown.runs] == ["cc_crossing_uav.oracle.ppo_avoid.s22"]
    assert flown.runs[0].policy == str(model.resolve()) and flown.runs[0].policy_params == {}
    assert flown.content_hash != suite.content_hash
    assert with_policy(suite, str(model / "policy.json")).runs[0].run_id == "cc_crossing_uav.oracle.ppo_avoid.s22"
