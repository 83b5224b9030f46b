"""Batch runs without flying (docs/batch.md): suite and sweep files (library ones load, bad ones are one line and
exit 2), criteria and tolerances, the encounter sampler's determinism, the risk-ratio statistics, the results store
and the process executor on plain functions. The flights are in tests/test_batch_runs.py (slow)."""

from __future__ import annotations

import json
import math
import sqlite3
import textwrap

import numpy as np
import pytest
from scipy import stats

from detector.errors import ScenarioError
from scenarios.loader import load_scenario
from sim.batch.executor import Task, execute
from sim.batch.store import ResultStore, StoreError, TaskResult
from sim.batch.suite import Criterion, Tolerance, load_suite, parse_criterion
from sim.batch.sweep import load_sweep, ratio_estimate
from sim.cli import main
from sim.loop.runner import scenario_hash


def _write(tmp_path, name: str, text: str):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def _one_error_line(capsys) -> str:
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1, err
    return err[0]


# ------------------------------------------------------------------------------------------------ suites
def test_library_suites_load_with_the_documented_runs():
    smoke = load_suite("smoke")
    assert smoke.name == "smoke" and len(smoke.runs) == 4
    assert {r.detector for r in smoke.runs} == {"oracle"} and {r.render for r in smoke.runs} == {False}
    assert all(r.scenario.startswith("cc_") for r in smoke.runs)
    default = load_suite("default")
    cc = sorted(n for n in __import__("scenarios.loader", fromlist=["x"]).library_names() if n.startswith("cc_"))
    assert sorted({r.scenario for r in default.runs}) == cc
    assert {(r.detector, r.policy) for r in default.runs} == {("sw-carry", "baseline"), ("oracle", "baseline")}
    assert len({r.run_id for r in default.runs}) == len(default.runs) == 2 * len(cc)
    # the seeds are the scenarios' own
    assert all(r.seed == load_scenario(r.scenario).seed for r in default.runs)


def test_run_spec_applies_overrides_and_its_id_ignores_parameters(tmp_path):
    p = _write(tmp_path, "s.yaml", """\
        schema_version: 1
        runs:
          - scenario: cc_crossing_uav
            detector: oracle
            detector_params: {min_area_px: 5}
            seeds: [3, 4]
            overrides: {duration_s: 2.5, ego.camera.width_px: 320, "intruders[0].size_m": 0.9}
        """)
    suite = load_suite(str(p))
    assert suite.name == "s" and [r.seed for r in suite.runs] == [3, 4]
    sc = suite.runs[0].load_scenario()
    assert sc.duration_s == 2.5 and sc.ego.camera.width_px == 320 and sc.intruders[0].size_m == 0.9
    assert scenario_hash(sc) != scenario_hash(load_scenario("cc_crossing_uav"))
    import dataclasses

    other = dataclasses.replace(suite.runs[0], detector_params={"min_area_px": 500})
    assert other.run_id == suite.runs[0].run_id  # a parameter change is compared with its baseline
    assert dataclasses.replace(suite.runs[0], overrides={"duration_s": 3.0}).run_id != suite.runs[0].run_id


@pytest.mark.parametrize("body, where, expected", [
    ("criteria: ['min_sepration_m >= 15']", "criteria[0]", "did you mean 'min_separation_m'"),
    ("criteria: ['min_separation_m => 15']", "criteria[0]", "OP one of"),
    ("criteria: ['outcome in [clear, avoidd]']", "criteria[0]", "an outcome"),
    ("criteria: ['min_separation_m >= fifteen']", "criteria[0]", "a number for min_separation_m"),
    ("tolerances: {min_separation_m: {abs: -1}}", "tolerances.min_separation_m.abs", "a number >= 0"),
    ("tolerances: {min_separation_m: {better: up}}", "tolerances.min_separation_m.better", "higher, lower"),
    ("tolerances: {nmac_rate: {abs: 1}}", "tolerances.nmac_rate", "a metric of"),
])
def test_bad_criteria_and_tolerances_are_one_line_and_exit_2(tmp_path, capsys, body, where, expected):
    p = _write(tmp_path, "bad.yaml", f"schema_version: 1\nruns: [{{scenario: cc_crossing_uav, detector: oracle}}]\n"
                                     f"{body}\n")
    assert main(["regress", str(p), "--report", str(tmp_path / "r"), "--no-progress"]) == 2
    line = _one_error_line(capsys)
    assert line.startswith(f"uavtb: error: {p}: {where}: expected ") and expected in line, line
    assert not (tmp_path / "r").exists()  # nothing flown, nothing written


@pytest.mark.parametrize("run, where, expected", [
    ("{scenario: cc_nope_uav}", "runs[0].scenario", "a library scenario"),
    ("{scenarios: [cc_crossing_uav, missing/file.yaml]}", "runs[0].scenarios[1]", "no such file"),
    ("{scenario: cc_crossing_uav, detector: sw-cary}", "runs[0].detector", "one of"),
    ("{scenario: cc_crossing_uav, policy: basline}", "runs[0].policy", "make_policy"),
    ("{scenario: cc_crossing_uav, policy: baseline, policy_params: {tau_alert: 3}}", "runs[0].policy",
     "unknown parameter"),
    ("{scenario: cc_crossing_uav, detector: oracle, detector_params: {min_area: 3}}", "runs[0].detector_params",
     "min_area"),
    ("{scenario: cc_crossing_uav, overrides: {ego.camera.width_pix: 3}}", "runs[0].overrides", "no 'width_pix'"),
    ("{scenario: cc_crossing_uav, overrides: {duration_s: -1}}", "runs[0].overrides", "a duration"),
    ("{scenario: cc_crossing_uav, seeds: [-1]}", "runs[0].seeds[0]", "a seed"),
    ("{scenario: cc_crossing_uav, detectr: oracle}", "runs[0].detectr", "did you mean 'detector'"),
])
def test_bad_runs_are_one_line_and_exit_2(tmp_path, capsys, run, where, expected):
    p = _write(tmp_path, "bad.yaml", f"schema_version: 1\nruns: [{run}]\n")
    assert main(["regress", str(p), "--report", str(tmp_path / "r"), "--no-progress"]) == 2
    line = _one_error_line(capsys)
    assert line.startswith(f"uavtb: error: {p}: {where}") and expected in line, line


def test_suite_file_errors_name_the_file(tmp_path, capsys):
    assert main(["regress", "smok", "--no-progress"]) == 2
    line = _one_error_line(capsys)
    assert "smok: (file): expected a library suite (default, smoke)" in line and "did you mean 'smoke'" in line
    p = _write(tmp_path, "v.yaml", "runs: [{scenario: cc_crossing_uav}]\n")
    assert main(["regress", str(p), "--no-progress"]) == 2
    assert "schema_version: expected schema_version: 1 (required)" in _one_error_line(capsys)
    p = _write(tmp_path, "dup.yaml", "schema_version: 1\nruns: [{scenario: cc_crossing_uav}, "
                                     "{scenario: cc_crossing_uav, detector_params: {}}]\n")
    assert main(["regress", str(p), "--no-progress"]) == 2
    assert "runs[1]: expected runs with distinct ids" in _one_error_line(capsys)
    p = _write(tmp_path, "ok.yaml", "schema_version: 1\nruns: [{scenario: cc_crossing_uav, detector: oracle}]\n")
    assert main(["regress", str(p), "--update-baseline", "--no-progress"]) == 2
    assert "--update-baseline: expected --baseline FILE" in _one_error_line(capsys)
    (tmp_path / "b.json").write_text("{\"schema\": \"other\"}")
    assert main(["regress", str(p), "--baseline", str(tmp_path / "b.json"), "--no-progress"]) == 2
    assert "expected schema 'uavtb.batch.baseline/1'" in _one_error_line(capsys)


def test_criteria_and_tolerances_judge_as_documented():
    c = parse_criterion("outcome in [clear, avoided]", "s", "criteria[0]")
    assert c.check({"outcome": "avoided"}) is True and c.check({"outcome": "nmac"}) is False
    assert parse_criterion("outcome <= loss_of_well_clear", "s", "k").check({"outcome": "nmac"}) is False
    sep = parse_criterion("min_separation_m >= 15", "s", "k")
    assert sep.check({"min_separation_m": 15.0}) is True and sep.check({"min_separation_m": 14.9}) is False
    assert sep.check({}) is None  # does not apply (no intruder)
    alert = Criterion("first_alert_time_to_cpa_s", ">=", 3, "first_alert_time_to_cpa_s >= 3")
    assert alert.check({"first_alert_time_to_cpa_s": None}) is False  # never alerted
    t = Tolerance("min_separation_m", abs_=2.0, better="higher")
    assert not t.regressed(40.0, 38.5) and t.regressed(40.0, 37.9) and not t.regressed(40.0, 90.0)
    r = Tolerance("false_alerts", rel=0.5, better="lower")
    assert not r.regressed(4, 6) and r.regressed(4, 7) and not r.regressed(4, 0)
    both = Tolerance("ego.max_deviation_m", abs_=1.0, better=None)
    assert both.regressed(10.0, 8.9) and both.regressed(10.0, 11.1) and not both.regressed(10.0, 10.9)
    assert Tolerance("first_alert_time_to_cpa_s", better="higher").regressed(5.0, None)
    o = Tolerance("outcome")
    assert o.regressed("avoided", "nmac") and not o.regressed("nmac", "avoided")


# ------------------------------------------------------------------------------------------------ sweeps
def test_library_sweep_encounters_are_deterministic_valid_scenarios():
    a, b = load_sweep("cc_encounters"), load_sweep("cc_encounters")
    forward = [a.encounter(i) for i in range(40)]
    backward = [b.encounter(i) for i in reversed(range(40))][::-1]
    for x, y in zip(forward, backward, strict=True):
        assert x.seed == y.seed and x.params == y.params and x.scenario == y.scenario
        assert scenario_hash(x.scenario) == scenario_hash(y.scenario)
    assert len({scenario_hash(e.scenario) for e in forward}) == 40 and len({e.seed for e in forward}) == 40
    kinds = {e.params["intruder_kind"] for e in forward}
    assert kinds == {"uav", "bird"}
    for e in forward:
        p, sc = e.params, e.scenario
        assert 90 <= p["angle_deg"] <= 270 and 2 <= p["intruder_speed_mps"] <= 15 and 4 <= p["ego_speed_mps"] <= 8
        (intr,) = sc.intruders
        assert intr.kind == p["intruder_kind"] and intr.trajectory.encounter.speed_mps == p["intruder_speed_mps"]
        assert sc.duration_s == pytest.approx(p["t_cpa_s"] + a.after_cpa_s)
        assert sc.ego.camera.hfov_deg == 120.0 and sc.seed == e.seed


@pytest.mark.parametrize("params, where, expected", [
    ("miss_distance_m: {uniform: [5, 2]}", "parameters.miss_distance_m.uniform", "min <= max"),
    ("intruder_speed_mps: {uniform: [2, 90]}", "parameters.intruder_speed_mps.uniform[1]", "a speed in 0.1..60"),
    ("bird_species: {choice: [crow, eagle]}", "parameters.bird_species.choice[1]", "one of sparrow"),
    ("intruder_kind: {uniform: [0, 1]}", "parameters.intruder_kind", "a choice of uav, bird"),
    ("wind_mps: 3", "parameters.wind_mps", "a known key of the sweep parameters"),
    ("angle_deg: {normal: [180, 10]}", "parameters.angle_deg.normal", "a known key of a distribution"),
])
def test_bad_sweep_files_are_one_line_and_exit_2(tmp_path, capsys, params, where, expected):
    good = load_sweep("cc_encounters").source
    text = open(good).read()
    name = params.split(":")[0]
    lines = [ln for ln in text.splitlines() if not ln.strip().startswith(f"{name}:")]
    lines.append(f"  {params}")
    p = tmp_path / "bad.yaml"
    p.write_text("\n".join(lines) + "\n")
    assert main(["sweep", str(p), "--n", "3", "--report", str(tmp_path / "r"), "--no-progress"]) == 2
    line = _one_error_line(capsys)
    assert line.startswith(f"uavtb: error: {p}: {where}") and expected in line, line
    assert not (tmp_path / "r").exists()


def test_sweep_with_a_missing_base_scenario_or_policy_exits_2(tmp_path, capsys):
    text = open(load_sweep("cc_encounters").source).read().replace("base_scenario: cc_crossing_uav",
                                                                   "base_scenario: cc_nowhere")
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    assert main(["sweep", str(p), "--n", "3", "--no-progress"]) == 2
    assert f"{p}: base_scenario: expected a library scenario" in _one_error_line(capsys)
    assert main(["sweep", "cc_encounters", "--n", "3", "--policy", "basline", "--no-progress"]) == 2
    assert "--policy: expected a policy" in _one_error_line(capsys)


def test_risk_ratio_intervals_match_clopper_pearson():
    n = 300
    u = np.zeros(n, bool)
    u[:250] = True
    e = np.zeros(n, bool)
    r = ratio_estimate(e, u, seed=1)
    assert r.ratio == 0.0 and r.equipped == 0 and r.unequipped == 250
    hi = stats.beta.ppf(0.975, 1, 250)  # the exact upper bound of pi = a / (a + b) for a = 0
    assert r.exact_95[0] == 0.0 and r.exact_95[1] == pytest.approx(hi / (1 - hi), rel=1e-9)
    assert r.exact_95[1] < 0.02 and r.bootstrap_95 == (0.0, 0.0)
    e[[0, 5, 260]] = True  # two resolved to NMAC anyway, one induced
    r = ratio_estimate(e, u, seed=1)
    lo, hi = stats.beta.ppf(0.025, 3, 251), stats.beta.ppf(0.975, 4, 250)  # x = 3 of k = 253
    assert r.ratio == pytest.approx(3 / 250)
    assert r.exact_95 == pytest.approx((lo / (1 - lo), hi / (1 - hi)), rel=1e-9)
    assert r.bootstrap_95[0] <= r.ratio <= r.bootstrap_95[1]
    assert ratio_estimate(e, np.zeros(n, bool)).ratio is None


# ------------------------------------------------------------------------------------------------ store, executor
def test_store_commits_each_result_once_and_guards_other_batches(tmp_path):
    path = tmp_path / "r" / "results.sqlite"
    with ResultStore(path, kind="regress", name="a", content_hash="h1", resume=False) as s:
        s.add(TaskResult("x", 0, "ok", {"v": 1}, "", 0.5))
        with pytest.raises(sqlite3.IntegrityError):
            s.add(TaskResult("x", 0, "ok", {"v": 2}, "", 0.5))
    with pytest.raises(StoreError, match="found 1 results of an earlier regress 'a'; pass --resume"):
        ResultStore(path, kind="regress", name="a", content_hash="h1", resume=False)
    with pytest.raises(StoreError, match="found those of another batch"):
        ResultStore(path, kind="regress", name="a", content_hash="h2", resume=True)
    with ResultStore(path, kind="regress", name="a", content_hash="h1", resume=True) as s:
        assert s.done_ids() == {"x"} and s.results()[0].result == {"v": 1}


def test_process_executor_runs_each_task_once_and_keeps_errors(tmp_path):
    """Real spawn workers on a plain library function: results arrive in the store, a raising task is an error
    row with its traceback, and a second pass (resume) runs nothing again."""
    tasks = [Task(f"t{i}", i, "json:loads", {"s": json.dumps({"i": i})}) for i in range(4)]
    tasks.append(Task("bad", 4, "json:loads", {"s": "{not json"}))
    seen = []
    with ResultStore(tmp_path / "s.sqlite", kind="t", name="t", content_hash="c", resume=False) as store:
        execute(tasks, store, workers=2, progress=False, on_result=seen.append)
        results = {r.task_id: r for r in store.results()}
    assert sorted(results) == ["bad", "t0", "t1", "t2", "t3"] and len(seen) == 5
    assert all(results[f"t{i}"].result == {"i": i} and results[f"t{i}"].status == "ok" for i in range(4))
    assert results["bad"].status == "error" and "JSONDecodeError" in results["bad"].error
    with ResultStore(tmp_path / "s.sqlite", kind="t", name="t", content_hash="c", resume=True) as store:
        again = []
        execute(tasks, store, workers=2, progress=False, on_result=again.append)
        assert again == [] and len(store.results()) == 5
    assert math.isfinite(results["t0"].wall_s)


def test_scenario_errors_stay_scenario_errors():
    with pytest.raises(ScenarioError):
        load_suite("/nonexistent/suite.yaml")
