"""Score policies on the collision-course scenarios (``cc_*``) as ``uavtb run`` does, one world per scenario, and
print one table row per scenario and policy (the stand-in for ``uavtb regress`` until it lands).

    python examples/score_cc.py --detector sw-carry --policies baseline,results/rl/ppo_avoid --out results/rl/score

Each run is ``LoopRunner.run(make_policy(name))`` on the scenario's own seed (``uavtb run SCENARIO --detector D
--policy P`` flies the same run); its ``metrics.json`` goes to ``OUT/<scenario>/<policy>/``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import sim  # noqa: F401
from scenarios.loader import library_names, load_scenario
from sim.loop.policies import make_policy
from sim.loop.report import summary_table
from sim.loop.runner import LoopConfig, LoopRunner

COLUMNS = (("scenario", "scenario"), ("policy", "policy"), ("outcome", "outcome"),
           ("min_sep_m", "min sep m", ".1f"), ("h_miss_m", "h miss m", ".1f"), ("v_miss_m", "v miss m", ".1f"),
           ("path_dev_m", "max path deviation m", ".1f"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--detector", default="sw-carry")
    ap.add_argument("--policies", default="none,baseline")
    ap.add_argument("--scenarios", default=",".join(n for n in library_names() if n.startswith("cc_")))
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    rows = []
    for name in args.scenarios.split(","):
        scenario = load_scenario(name)
        with LoopRunner(scenario, LoopConfig(detector=args.detector, policy="none")) as runner:
            for policy_name in args.policies.split(","):
                result = runner.run(make_policy(policy_name))
                m = result.metrics
                label = Path(policy_name).name if "/" in policy_name else policy_name
                run_dir = args.out / name / label
                run_dir.mkdir(parents=True, exist_ok=True)
                (run_dir / "metrics.json").write_text(json.dumps(m.to_json(), indent=2, sort_keys=True) + "\n")
                worst = min(m.intruders, key=lambda i: i.min_separation_m)
                rows.append({"scenario": name, "policy": label, "outcome": m.outcome.value,
                             "min_sep_m": worst.min_separation_m, "h_miss_m": worst.horizontal_miss_m,
                             "v_miss_m": worst.vertical_miss_m,
                             "path_dev_m": m.ego.max_deviation_m})
                print(summary_table(rows[-1:], COLUMNS).splitlines()[-1], flush=True)
    print(summary_table(rows, COLUMNS))
    (args.out / "table.json").write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
