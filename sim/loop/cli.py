"""``uavtb run``: one scenario flown in the closed loop and scored for detect-and-avoid (docs/loop.md).

``uavtb run SCENARIO --detector NAME --policy none|baseline|oracle|PATH --out DIR [--seed N] [--seconds S]
[--latency-frames K] [--also-unequipped] [--no-video] [--no-progress]`` writes into DIR:

* ``metrics.json``: the run's ``RunMetrics`` (``sim.loop.daa``), with ``--also-unequipped`` also
  ``unequipped/metrics.json`` (the same scenario and seed flown with the policy ``none``);
* ``<scenario>.mp4``: the annotated camera video (``sim.loop.report.AnnotatedVideoWriter``), with
  ``--also-unequipped`` also ``unequipped/<scenario>.mp4`` and ``<scenario>_side_by_side.mp4``;
* ``separation.png``, ``timeline.png``, ``paths.png``: the plots of ``sim.loop.report``;

and prints a summary table (one row per run and intruder). Exit code 0 when the runs completed, whatever their
outcome (``uavtb regress`` judges outcomes), 2 on bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from detector.base import detector_names
from detector.cli import non_negative_int
from detector.errors import UavtbError


class LoopInputError(UavtbError, ValueError):
    """A closed-loop argument is out of range or unknown: names it, the expected and the found value."""


def detector_name(text: str) -> str:
    known = detector_names()
    if text not in known:
        raise argparse.ArgumentTypeError(f"expected one of {', '.join(known)}, found {text!r}")
    return text


def _policy_name(text: str) -> str:
    """A registered policy name, or the path of a saved model (its ``policy.json`` must exist; the model itself is
    loaded, and checked, when the run starts)."""
    from sim.loop.policies import is_model_path, policy_names

    if is_model_path(text):
        from sim.envs.learned import LearnedPolicyError, policy_file

        try:
            policy_file(text)
        except LearnedPolicyError as e:
            raise argparse.ArgumentTypeError(str(e).removeprefix("policy: ")) from None
        return text
    if text not in policy_names():
        raise argparse.ArgumentTypeError(f"expected one of {', '.join(policy_names())} or a path to a saved model, "
                                         f"found {text!r}")
    return text


def add_commands(sub) -> None:
    """Add ``run`` to the ``uavtb`` subcommands."""
    from sim.cli import _positive_float

    p = sub.add_parser("run", help="fly a scenario in the closed loop (detector, tracker, policy) and score it for "
                                   "detect-and-avoid")
    p.add_argument("scenario", metavar="SCENARIO", help="library scenario name (see `uavtb scenarios`) or YAML path")
    p.add_argument("--detector", type=detector_name, default="sw-carry", metavar="NAME",
                   help=f"detector ({', '.join(detector_names())}; default sw-carry)")
    p.add_argument("--policy", type=_policy_name, default="baseline", metavar="NAME",
                   help="avoidance policy: none (unequipped), baseline, oracle (true states; an upper bound), "
                        "or the path of a model trained in uavtb/Avoid-v0 (docs/env.md) (default baseline)")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument("--seed", type=non_negative_int, default=None, metavar="N",
                   help="run seed (default: the scenario's seed)")
    p.add_argument("--seconds", type=_positive_float, default=None, metavar="S",
                   help="fly only the first S seconds (default: the scenario's duration_s)")
    p.add_argument("--latency-frames", type=non_negative_int, default=0, metavar="K",
                   help="frames between a decision and the interval it is flown in (default 0)")
    p.add_argument("--also-unequipped", action="store_true",
                   help="also fly the same scenario and seed with the policy none, for comparison")
    p.add_argument("--no-video", action="store_true", help="write no MP4 (faster)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)


def cmd_run(args: argparse.Namespace) -> int:
    from scenarios.loader import load_scenario

    scenario = load_scenario(args.scenario)
    out = Path(args.out)
    runs = fly_and_report(scenario, out, detector=args.detector, policy=args.policy, seed=args.seed,
                          seconds=args.seconds, latency_frames=args.latency_frames,
                          also_unequipped=args.also_unequipped, video=not args.no_video,
                          progress=not args.no_progress)
    from sim.loop.report import summary_table

    print(summary_table(summary_rows(runs), SUMMARY_COLUMNS))
    print(f"uavtb run: wrote {out / 'metrics.json'} and the plots in {out}")
    return 0


def fly_and_report(scenario, out: Path, *, detector: str, policy: str, seed: int | None, seconds: float | None,
                   latency_frames: int, also_unequipped: bool, video: bool, progress: bool,
                   detector_params: dict | None = None, policy_params: dict | None = None,
                   render: bool | None = None) -> dict:
    """Fly the run (and its unequipped twin when asked) and write metrics, videos and plots under ``out``.
    Returns {label: RunResult}, labels "equipped" (or the policy's name when it is ``none``) and "unequipped".
    ``detector_params`` / ``policy_params`` / ``render``: as ``LoopConfig``'s (the batch runner's suites set them)."""
    from detector.progress import progress_bar
    from sim.loop.daa import VOLUME_PROFILES
    from sim.loop.policies import make_policy
    from sim.loop.report import AnnotatedVideoWriter, plot_paths, plot_separation, plot_timeline, side_by_side
    from sim.loop.runner import LoopConfig, LoopRunner

    out.mkdir(parents=True, exist_ok=True)
    plans = [("equipped" if policy != "none" else "unequipped", policy, out)]
    if also_unequipped and policy != "none":
        plans.append(("unequipped", "none", out / "unequipped"))
    results = {}
    videos = {}
    config = LoopConfig(detector=detector, detector_params=dict(detector_params or {}), policy=policy,
                        policy_params=dict(policy_params or {}), latency_frames=latency_frames, render=render)
    with LoopRunner(scenario, config, seconds=seconds, seed=seed) as runner:  # one world for both runs
        for label, policy_name, run_dir in plans:
            run_dir.mkdir(parents=True, exist_ok=True)
            with contextlib.ExitStack() as stack:
                runner.frame_callbacks = ()
                if video:
                    videos[label] = run_dir / f"{scenario.name}.mp4"
                    runner.frame_callbacks = (stack.enter_context(AnnotatedVideoWriter(
                        videos[label], scenario.ego.camera.rate_hz, title=f"{label}: {detector} / {policy_name}")),)
                bar = stack.enter_context(progress_bar(runner.n_frames, f"{scenario.name} {label}", enabled=progress))
                made = make_policy(policy_name, config.policy_params if policy_name == policy else None)
                result = runner.run(made, progress=lambda done, bar=bar: bar.update(done - bar.n))
            (run_dir / "metrics.json").write_text(json.dumps(result.metrics.to_json(), indent=2, sort_keys=True)
                                                  + "\n")
            results[label] = result
    traces = {label: r.trace for label, r in results.items()}
    daa = next(iter(results.values())).metrics.config
    bands = [(VOLUME_PROFILES[name].name, VOLUME_PROFILES[name].horizontal_m, VOLUME_PROFILES[name].vertical_m)
             for name in (daa.nmac_profile, daa.well_clear_profile)]
    plot_separation(traces, bands, out / "separation.png")
    plot_timeline(results[plans[0][0]].trace, out / "timeline.png")
    plot_paths(traces, out / "paths.png")
    if video and len(videos) == 2:
        side_by_side(videos["unequipped"], videos["equipped"], out / f"{scenario.name}_side_by_side.mp4")
    print(f"uavtb run: {scenario.name}: "
          + ", ".join(f"{label} {r.timing.realtime_factor:.2f}x real time" for label, r in results.items()),
          file=sys.stderr)
    return results


#: The printed summary: one row per run and intruder (a run without intruders gets one row with its outcome).
SUMMARY_COLUMNS = (
    ("run", "run"), ("detector", "detector"), ("policy", "policy"), ("outcome", "outcome"),
    ("intruder", "intruder"), ("min_sep_m", "min sep m", ".1f"), ("h_miss_m", "h miss m", ".1f"),
    ("v_miss_m", "v miss m", ".1f"), ("t_cpa_s", "t cpa s", ".2f"),
    ("detect_ttc_s", "1st detection: s to cpa", ".2f"), ("alert_ttc_s", "1st alert: s to cpa", ".2f"),
    ("alert_range_m", "1st alert range m", ".1f"), ("false_alerts", "false alerts"),
)


def summary_rows(results: dict) -> list[dict[str, object]]:
    """Rows of ``SUMMARY_COLUMNS`` from {label: RunResult}. The times to closest approach at first detection and
    first alert are those of the mission path's closest approach (the encounter as it would have been flown
    unequipped), so equipped and unequipped runs compare on one time line."""
    rows = []
    for label, result in results.items():
        m = result.metrics
        false_alerts = m.alerts.false_alerts_non_threat + m.alerts.false_alerts_nothing
        base = {"run": label, "detector": m.run.detector, "policy": m.run.policy, "outcome": m.outcome.value,
                "false_alerts": false_alerts}
        if not m.intruders:
            rows.append(base)
        for i in m.intruders:
            rows.append(dict(
                base, intruder=f"{i.kind.value}#{i.object_id} {i.name}".strip(), min_sep_m=i.min_separation_m,
                h_miss_m=i.horizontal_miss_m, v_miss_m=i.vertical_miss_m, t_cpa_s=i.t_cpa_s,
                detect_ttc_s=None if i.first_detection is None else i.first_detection.time_to_mission_cpa_s,
                alert_ttc_s=None if i.first_alert is None else i.first_alert.time_to_mission_cpa_s,
                alert_range_m=None if i.first_alert is None else i.first_alert.range_m,
            ))  # fmt: skip
    return rows
