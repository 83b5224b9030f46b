"""The figures and report of a flown sweep (docs/batch.md, "Sweeps"): ``summarize`` turns the stored encounter
results into ``SweepSummary`` (risk ratio with its exact and bootstrap 95 % intervals, loss-of-well-clear ratio,
induced NMACs, detection and alert shares, min-separation distribution), ``write_sweep_report`` writes
``sweep.json``, ``encounters.csv``, ``min_separation.png``, ``summary.md`` and ``index.html`` into the report
folder.

Per encounter, from the ``RunMetrics`` of its two runs: NMAC = some intruder entered the NMAC volume (or
collided: ``IntruderMetrics.nmac or collision``); loss of well clear = ``loss_of_well_clear``; detected = the
equipped run's first detection of the intruder happened; alerted in time = its first alert came at least
``alert_in_time_s`` before the mission path's closest approach; first alert false = the equipped run's first alert
episode was on nothing or on a non-threat (its escape started on clutter, whatever it did for the encounter).
"""

from __future__ import annotations

import csv
import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.batch.metrics import flat_metrics, format_value
from sim.batch.store import TaskResult
from sim.batch.sweep import RatioEstimate, Sweep, ratio_estimate
from sim.loop.daa import AlertKind, RunMetrics
from sim.loop.report import html_page_from_markdown


@dataclass(frozen=True)
class EncounterRow:
    index: int
    params: dict
    seed: int
    status: str
    equipped: dict | None  # flat metrics
    unequipped: dict | None
    nmac_equipped: bool
    nmac_unequipped: bool
    lowc_equipped: bool
    lowc_unequipped: bool
    detected: bool
    alerted_in_time: bool
    first_alert_false: bool = False
    error: str = ""


@dataclass(frozen=True)
class SweepSummary:
    name: str
    detector: str
    policy: str
    n: int
    n_flown: int
    n_errors: int
    risk_ratio: RatioEstimate
    lowc_ratio: RatioEstimate
    induced_nmacs: int
    resolved_nmacs: int
    detected_share: float
    alerted_in_time_share: float
    first_alert_false_share: float
    alert_in_time_s: float
    min_separation_m_equipped: tuple[float, ...]
    min_separation_m_unequipped: tuple[float, ...]
    wall_s_total: float
    comparable: dict


def _events(m: RunMetrics) -> tuple[bool, bool]:
    return (any(i.nmac or i.collision for i in m.intruders), any(i.loss_of_well_clear for i in m.intruders))


def encounter_rows(sweep: Sweep, n: int, results: list[TaskResult]) -> list[EncounterRow]:
    by_pos = {r.position: r for r in results}
    rows = []
    for i in range(n):
        r = by_pos.get(i)
        if r is None:
            continue
        enc = sweep.encounter(i)
        if r.status != "ok" or r.result is None:
            rows.append(EncounterRow(i, enc.params, enc.seed, "error", None, None, False, False, False, False, False,
                                     False, False, r.error.strip().splitlines()[-1] if r.error.strip() else "error"))
            continue
        eq = RunMetrics.from_json(r.result["equipped"])
        un = RunMetrics.from_json(r.result["unequipped"])
        (ne, le), (nu, lu) = _events(eq), _events(un)
        detected = any(i_.first_detection is not None for i_ in eq.intruders)
        in_time = all(i_.first_alert is not None
                      and i_.first_alert.time_to_mission_cpa_s >= sweep.alert_in_time_s
                      for i_ in eq.intruders) and bool(eq.intruders)
        episodes = eq.alerts.episodes
        first_false = bool(episodes) and episodes[0].kind is not AlertKind.TRUE
        rows.append(EncounterRow(i, enc.params, enc.seed, "ok", flat_metrics(eq), flat_metrics(un), ne, nu, le, lu,
                                 detected, in_time, first_false))
    return rows


def summarize(sweep: Sweep, n: int, results: list[TaskResult], detector: str, policy: str) -> SweepSummary:
    rows = encounter_rows(sweep, n, results)
    ok = [r for r in rows if r.status == "ok"]
    rr = ratio_estimate([r.nmac_equipped for r in ok], [r.nmac_unequipped for r in ok], seed=sweep.root_seed)
    lowc = ratio_estimate([r.lowc_equipped for r in ok], [r.lowc_unequipped for r in ok], seed=sweep.root_seed + 1)
    comparable = {}
    for r in results:
        if r.status == "ok" and r.result is not None:
            run = r.result["equipped"]["run"]
            comparable = {k: run[k] for k in ("detector", "detector_params", "policy", "policy_params",
                                                "package_version", "git_revision")}
            break
    return SweepSummary(
        name=sweep.name, detector=detector, policy=policy, n=n, n_flown=len(ok), n_errors=len(rows) - len(ok),
        risk_ratio=rr, lowc_ratio=lowc,
        induced_nmacs=sum(r.nmac_equipped and not r.nmac_unequipped for r in ok),
        resolved_nmacs=sum(r.nmac_unequipped and not r.nmac_equipped for r in ok),
        detected_share=float(np.mean([r.detected for r in ok])) if ok else float("nan"),
        alerted_in_time_share=float(np.mean([r.alerted_in_time for r in ok])) if ok else float("nan"),
        first_alert_false_share=float(np.mean([r.first_alert_false for r in ok])) if ok else float("nan"),
        alert_in_time_s=sweep.alert_in_time_s,
        min_separation_m_equipped=tuple(r.equipped.get("min_separation_m", float("nan")) for r in ok),
        min_separation_m_unequipped=tuple(r.unequipped.get("min_separation_m", float("nan")) for r in ok),
        wall_s_total=float(sum(r.wall_s for r in results if r.position < n)), comparable=comparable,
    )  # fmt: skip


def _ratio_text(r: RatioEstimate) -> str:
    if r.ratio is None:
        return f"undefined ({r.equipped} equipped / {r.unequipped} unequipped events)"
    e, b = r.exact_95, r.bootstrap_95
    return (f"{r.ratio:.4f} ({r.equipped}/{r.unequipped}); 95 % exact (Clopper–Pearson) {e[0]:.4f}–{e[1]:.4f}; "
            f"bootstrap {b[0]:.4f}–{b[1]:.4f}")


def summary_lines(s: SweepSummary, wall_clock_s: float | None = None) -> list[str]:
    lines = [
        f"# Sweep {s.name}: {s.detector} + {s.policy}",
        "",
        f"- encounters: {s.n} ({s.n_flown} flown, {s.n_errors} errors)",
        f"- risk ratio RR = P(NMAC | equipped) / P(NMAC | unequipped): {_ratio_text(s.risk_ratio)}",
        f"- loss-of-well-clear ratio: {_ratio_text(s.lowc_ratio)}",
        f"- induced NMACs (NMAC only when equipped): {s.induced_nmacs}; resolved (NMAC only unequipped): "
        f"{s.resolved_nmacs}",
        f"- detected (equipped run): {100 * s.detected_share:.1f} %; alerted at least {s.alert_in_time_s:g} s "
        f"before the closest approach: {100 * s.alerted_in_time_share:.1f} %; first alert a false one (the escape "
        f"started on clutter): {100 * s.first_alert_false_share:.1f} %",
        f"- worker time: {s.wall_s_total:.0f} s" + (f"; wall clock of this invocation: {wall_clock_s:.0f} s"
                                                     if wall_clock_s is not None else ""),
        f"- code: {s.comparable.get('package_version', '?')} at {s.comparable.get('git_revision', '?')}",
        "",
        "![min separation](min_separation.png)",
    ]
    return lines


def plot_min_separation(s: SweepSummary, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    eq = np.asarray(s.min_separation_m_equipped, float)
    un = np.asarray(s.min_separation_m_unequipped, float)
    top = max(60.0, float(np.nanmax(np.concatenate([eq, un, [0.0]]))))
    bins = np.linspace(0.0, top, 41)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.hist(un, bins=bins, alpha=0.6, label=f"unequipped (policy none), n={len(un)}")
    ax.hist(eq, bins=bins, alpha=0.6, label=f"equipped ({s.detector} + {s.policy}), n={len(eq)}")
    ax.axvline(15.0, color="k", ls="--", lw=1, label="NMAC volume: 15 m horizontally (and 5 m vertically)")
    ax.set_xlabel("minimum separation (centres), m")
    ax.set_ylabel("encounters")
    ax.set_title(f"sweep {s.name}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_sweep_report(sweep: Sweep, n: int, results: list[TaskResult], detector: str, policy: str, out: Path,
                       wall_clock_s: float | None = None) -> SweepSummary:
    out.mkdir(parents=True, exist_ok=True)
    s = summarize(sweep, n, results, detector, policy)
    data = dataclasses.asdict(s)
    data["wall_clock_s"] = wall_clock_s
    (out / "sweep.json").write_text(json.dumps(data, indent=2, default=str) + "\n")
    rows = encounter_rows(sweep, n, results)
    cols = ["outcome", "min_separation_m", "first_detection_time_to_cpa_s", "first_alert_time_to_cpa_s"]
    with (out / "encounters.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "seed", "status", *sorted(sweep.encounter(0).params), *(f"equipped_{c}" for c in cols),
                    "unequipped_outcome", "unequipped_min_separation_m", "nmac_equipped", "nmac_unequipped",
                    "detected", "alerted_in_time", "first_alert_false", "error"])
        for r in rows:
            eq, un = r.equipped or {}, r.unequipped or {}
            w.writerow([r.index, r.seed, r.status, *(r.params[k] for k in sorted(r.params)),
                        *(eq.get(c, "") for c in cols), un.get("outcome", ""), un.get("min_separation_m", ""),
                        r.nmac_equipped, r.nmac_unequipped, r.detected, r.alerted_in_time, r.first_alert_false,
                        r.error])
    plot_min_separation(s, out / "min_separation.png")
    lines = summary_lines(s, wall_clock_s)
    worst = sorted((r for r in rows if r.status == "ok" and r.nmac_equipped),
                   key=lambda r: r.equipped.get("min_separation_m", 0.0))
    if worst:
        lines += ["", "## Equipped NMACs", "", "| encounter | kind | speed m/s | angle deg | min sep m | first alert "
                  "s to CPA |", "|---|---|---|---|---|---|"]
        for r in worst:
            p = r.params
            what = p["bird_species"] if p["intruder_kind"] == "bird" else f"uav {p['uav_size_m']:.2f} m"
            lines.append(f"| {r.index} | {what} | {p['intruder_speed_mps']:.1f} | {p['angle_deg']:.0f} | "
                         f"{format_value(r.equipped.get('min_separation_m'))} | "
                         f"{format_value(r.equipped.get('first_alert_time_to_cpa_s'))} |")
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    page = lines + ["", "![minimum separation](min_separation.png)", "",
                    "[encounters.csv](encounters.csv) · [summary.md](summary.md)"]
    (out / "index.html").write_text(html_page_from_markdown("\n".join(page) + "\n", lines[0].lstrip("# ")))
    return s
