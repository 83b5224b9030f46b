"""What a batch worker does for one task (``sim.batch.executor.Task.fn`` names these): fly one suite run, or one
sweep encounter unequipped and equipped. Everything here runs inside the worker process; it builds its own
``LoopRunner`` (Simulation, GL context) and returns a JSON-ready dict."""

from __future__ import annotations

import json
from pathlib import Path

from sim.batch import faults  # noqa: F401  (registers the fault-injection detector in every worker)


def fly_suite_run(spec: dict, run_dir: str, plots: bool, video: bool) -> dict:
    """Fly the suite run ``spec`` (``RunSpec.to_json``); with ``plots`` through ``sim.loop.cli.fly_and_report``
    (metrics.json, separation/timeline/paths plots and, with ``video`` on a rendered run, the MP4 in ``run_dir``),
    else only metrics.json. Returns {"metrics": RunMetrics.to_json(), "realtime_factor", "files": [names]}."""
    from sim.batch.suite import RunSpec
    from sim.loop.runner import LoopConfig, run_scenario

    rs = RunSpec.from_json(spec)
    scenario = rs.load_scenario()
    out = Path(run_dir)
    out.mkdir(parents=True, exist_ok=True)
    config = LoopConfig(detector=rs.detector, detector_params=dict(rs.detector_params), policy=rs.policy,
                        policy_params=dict(rs.policy_params), latency_frames=rs.latency_frames, render=rs.render)
    if plots:
        from sim.loop.cli import fly_and_report

        results = fly_and_report(scenario, out, detector=rs.detector, detector_params=config.detector_params,
                                 policy=rs.policy, policy_params=config.policy_params, seed=rs.seed, seconds=None,
                                 latency_frames=rs.latency_frames, also_unequipped=False,
                                 video=video and config.renders, progress=False, render=rs.render)
        result = next(iter(results.values()))
    else:
        result = run_scenario(scenario, config, seed=rs.seed)
        (out / "metrics.json").write_text(json.dumps(result.metrics.to_json(), indent=2, sort_keys=True) + "\n")
    return {"metrics": result.metrics.to_json(), "realtime_factor": result.timing.realtime_factor,
            "files": sorted(p.name for p in out.iterdir() if p.is_file())}


def fly_encounter(scenario: dict, seed: int, detector: str, policy: str, detector_params: dict | None = None,
                  policy_params: dict | None = None) -> dict:
    """Fly one sweep encounter (``scenario_to_dict`` of it) twice on run seed ``seed``: equipped (``detector`` +
    ``policy``) and unequipped (policy ``none``). The unequipped run is flown physics-only with the ``oracle``
    detector: with the policy ``none`` nothing it detects acts on the flight, and the simulator's physics and
    noise streams do not depend on rendering (tests/test_sweep.py checks that the unequipped outcome and separation
    are the same rendered). Returns {"equipped": metrics JSON, "unequipped": metrics JSON, "realtime_factor"}."""
    from scenarios.loader import scenario_from_dict
    from sim.loop.runner import LoopConfig, run_scenario

    sc = scenario_from_dict(scenario, f"encounter {scenario.get('name')}")
    eq = run_scenario(sc, LoopConfig(detector=detector, detector_params=dict(detector_params or {}), policy=policy,
                                     policy_params=dict(policy_params or {})), seed=seed)
    un = run_scenario(sc, LoopConfig(detector="oracle", policy="none", render=False), seed=seed)
    return {"equipped": eq.metrics.to_json(), "unequipped": un.metrics.to_json(),
            "realtime_factor": eq.timing.realtime_factor}
