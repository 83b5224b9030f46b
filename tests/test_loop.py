"""The closed loop end to end on physics-only runs (oracle detector: geometric ground truth, no renderer): the
unequipped ego meets the collision course, the equipped one avoids it, runs are deterministic and resettable, the
latency queue delays decisions by exactly K frames, and a scenario without intruders scores false alerts only."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from scenarios.loader import load_scenario
from sim.loop.daa import Outcome
from sim.loop.policies import make_policy
from sim.loop.runner import LoopConfig, LoopRunner, run_scenario, scenario_hash

ORACLE_BASELINE = LoopConfig(detector="oracle", policy="baseline")


def _dumps(metrics) -> str:
    return json.dumps(metrics.to_json(), sort_keys=True)


@pytest.fixture(scope="module")
def crossing():
    return load_scenario("cc_crossing_uav")


def test_unequipped_ego_ends_in_nmac_or_collision(crossing):
    result = run_scenario(crossing, LoopConfig(detector="oracle", policy="none"))
    assert result.metrics.outcome in (Outcome.NMAC, Outcome.COLLISION)
    assert all(f.decision is None and f.applied is None for f in result.trace)
    assert len(result.trace) == round(crossing.duration_s * crossing.ego.camera.rate_hz) + 1


def test_baseline_on_oracle_tracks_avoids_the_collision_course(crossing):
    result = run_scenario(crossing, ORACLE_BASELINE)
    assert result.metrics.outcome not in (Outcome.NMAC, Outcome.COLLISION, Outcome.CRASHED), result.metrics.outcome
    assert any(f.alert is not None for f in result.trace), "the policy alerted"
    assert any(f.applied is not None for f in result.trace), "and the ego manoeuvred"


def test_oracle_policy_avoids_and_is_privileged(crossing):
    result = run_scenario(crossing, LoopConfig(detector="oracle", policy="oracle"))
    assert result.metrics.outcome not in (Outcome.NMAC, Outcome.COLLISION, Outcome.CRASHED)
    assert result.metrics.run.policy == "oracle"


def test_same_scenario_and_seed_give_identical_metrics_and_reset_reproduces(crossing):
    short = dataclasses.replace(crossing, duration_s=6.0)
    a = run_scenario(short, ORACLE_BASELINE, seed=3)
    b = run_scenario(short, ORACLE_BASELINE, seed=3)
    assert _dumps(a.metrics) == _dumps(b.metrics)
    policy = make_policy("baseline")
    with LoopRunner(short, ORACLE_BASELINE, seed=5) as runner:
        other = runner.run(policy)  # another seed first, then reset to 3 on the same runner
        again = runner.run(policy, seed=3)
    assert _dumps(again.metrics) == _dumps(a.metrics)
    assert other.metrics.run.run_seed == 5 and again.metrics.run.run_seed == 3
    assert [f.step.ego.position_m.tolist() for f in again.trace] == [f.step.ego.position_m.tolist() for f in a.trace]


def test_run_info_records_what_makes_runs_comparable(crossing):
    result = run_scenario(dataclasses.replace(crossing, duration_s=1.0), ORACLE_BASELINE, seed=4)
    info = result.metrics.run
    assert info.scenario == "cc_crossing_uav" and info.scenario_hash == scenario_hash(
        dataclasses.replace(crossing, duration_s=1.0))
    assert info.run_seed == 4 and info.detector == "oracle" and info.policy == "baseline"
    assert info.policy_params["tau_alert_s"] == make_policy("baseline").config.tau_alert_s
    assert scenario_hash(crossing) != scenario_hash(dataclasses.replace(crossing, seed=99))


@pytest.mark.parametrize("latency", [0, 3])
def test_latency_delays_each_decision_by_k_frames(crossing, latency):
    config = dataclasses.replace(ORACLE_BASELINE, latency_frames=latency)
    trace = run_scenario(crossing, config).trace
    decisions = [f.decision for f in trace]
    for n, frame in enumerate(trace):
        expected = decisions[n - 1 - latency] if n - 1 - latency >= 0 else None
        if expected is None:
            assert frame.applied is None, n
        else:
            assert frame.applied is not None and np.array_equal(frame.applied.velocity_mps, expected.velocity_mps), n


def test_stepwise_api_matches_run_and_refuses_steps_after_the_end(crossing):
    short = dataclasses.replace(crossing, duration_s=1.0)
    with LoopRunner(short, ORACLE_BASELINE) as runner:
        obs = runner.reset()
        assert obs.frame_index == 0 and obs.truth is None, "only privileged policies see the truth"
        n = 0
        while obs is not None:
            obs = runner.step(None)
            n += 1
        assert runner.done and n == runner.n_frames
        with pytest.raises(RuntimeError, match="the run has ended"):
            runner.step(None)
        assert runner.metrics().n_frames == runner.n_frames


def test_bad_loop_config_is_refused():
    with pytest.raises(ValueError, match="latency_frames: expected an integer"):
        LoopConfig(latency_frames=-1)


def test_a_scenario_without_intruders_flies_clear_and_scores_only_false_alerts(crossing):
    empty = dataclasses.replace(crossing, intruders=(), duration_s=3.0)
    result = run_scenario(empty, ORACLE_BASELINE)
    m = result.metrics
    assert m.outcome is Outcome.CLEAR and m.intruders == () and m.missed == ()
    assert m.alerts.true_alerts == 0 and m.alerts.false_alerts_non_threat == 0
    assert m.alerts.false_alerts_nothing == sum(1 for e in m.alerts.episodes)
    assert m.ego.avoidance_frames == 0 and m.ego.max_deviation_m < 1.0


def test_run_command_writes_metrics_plots_and_videos(tmp_path, capsys):
    from sim.cli import main

    out = tmp_path / "run"
    code = main(["run", "cc_crossing_uav", "--detector", "oracle", "--policy", "baseline", "--out", str(out),
                 "--seconds", "2", "--seed", "1", "--also-unequipped", "--no-progress"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "equipped" in printed and "unequipped" in printed and "outcome" in printed
    for name in ("metrics.json", "unequipped/metrics.json", "separation.png", "timeline.png", "paths.png",
                 "cc_crossing_uav.mp4", "unequipped/cc_crossing_uav.mp4", "cc_crossing_uav_side_by_side.mp4"):
        assert (out / name).stat().st_size > 0, name
    equipped = json.loads((out / "metrics.json").read_text())
    assert equipped["run"]["policy"] == "baseline" and equipped["run"]["run_seed"] == 1
    assert json.loads((out / "unequipped/metrics.json").read_text())["run"]["policy"] == "none"


@pytest.mark.parametrize("argv, message", [
    (["--detector", "bogus"], "argument --detector: expected one of"),
    (["--policy", "bogus"], "argument --policy: expected one of"),
    (["--latency-frames", "-1"], "argument --latency-frames"),
])
def test_run_command_refuses_bad_input_with_exit_code_2(tmp_path, capsys, argv, message):
    from sim.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["run", "cc_crossing_uav", "--out", str(tmp_path), *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("uavtb run: error:"), err


@pytest.mark.slow
@pytest.mark.render
def test_sw_carry_and_baseline_avoid_the_collision_course_that_the_unequipped_ego_flies_into(crossing):
    """The real detector in the loop (rendered frames, IMU ego-motion): README "Closed loop" claims this for every
    collision-course scenario; the test flies one of them both ways."""
    equipped = run_scenario(crossing, LoopConfig(detector="sw-carry", policy="baseline")).metrics
    unequipped = run_scenario(crossing, LoopConfig(detector="sw-carry", policy="none")).metrics
    assert unequipped.outcome in (Outcome.NMAC, Outcome.COLLISION)
    assert equipped.outcome not in (Outcome.NMAC, Outcome.COLLISION, Outcome.CRASHED), equipped.outcome
    threat = equipped.intruders[0]
    assert threat.first_alert is not None and threat.first_alert.time_to_mission_cpa_s > 3.0
    assert equipped.detection.frames_scored > 0, "rendered frames are scored for detection"
