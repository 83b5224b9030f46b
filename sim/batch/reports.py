"""Reports of a regression suite (docs/batch.md, "Reports"): JUnit XML (one testcase per run, its metrics as
properties; a failed criterion, a regression or a non-comparable baseline is a ``failure``, a crashed run an
``error``), a results CSV (one row per run), and in the report folder ``summary.md`` and ``index.html``: every run
with its verdict, each failing criterion and regressed metric with the baseline and current values, the run's
plots (``runs/<run_id>/*.png``, written by ``sim.loop.cli.fly_and_report``) and links to its video and metrics."""

from __future__ import annotations

import csv
import html
import xml.etree.ElementTree as ET
from pathlib import Path

from sim.batch.metrics import METRICS, format_value
from sim.batch.regress import RunVerdict
from sim.batch.suite import Suite

CSV_METRICS = tuple(METRICS)


def write_junit(suite: Suite, verdicts: list[RunVerdict], path: Path, wall_s: float) -> None:
    root = ET.Element("testsuites")
    ts = ET.SubElement(root, "testsuite", name=f"uavtb.regress.{suite.name}", tests=str(len(verdicts)),
                       failures=str(sum(v.status == "fail" for v in verdicts)),
                       errors=str(sum(v.status == "error" for v in verdicts)), skipped="0", time=f"{wall_s:.3f}")
    for v in verdicts:
        tc = ET.SubElement(ts, "testcase", classname=f"uavtb.regress.{suite.name}", name=v.run_id,
                           time=f"{v.wall_s:.3f}")
        props = ET.SubElement(tc, "properties")
        for key, value in (("scenario", v.spec.scenario), ("detector", v.spec.detector), ("policy", v.spec.policy),
                           ("seed", v.spec.seed), ("comparison", v.comparison)):
            ET.SubElement(props, "property", name=key, value=str(value))
        for name, value in v.metrics.items():
            ET.SubElement(props, "property", name=f"metric.{name}", value=format_value(value))
        if v.status == "fail":
            reasons = v.reasons()
            kind = ("regression" if v.regressions else "criterion" if v.failed_criteria else "not-comparable")
            el = ET.SubElement(tc, "failure", message="; ".join(reasons), type=kind)
            el.text = "\n".join(reasons)
        elif v.status == "error":
            last = [x for x in v.error.strip().splitlines() if x.strip()]
            el = ET.SubElement(tc, "error", message=last[-1].strip() if last else "error", type="RunError")
            el.text = v.error
    ET.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)


def write_csv(verdicts: list[RunVerdict], path: Path) -> None:
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["run_id", "scenario", "detector", "policy", "seed", "status", "comparison", *CSV_METRICS,
                    "reasons", "error"])
        for v in verdicts:
            last = [x for x in v.error.strip().splitlines() if x.strip()]
            w.writerow([v.run_id, v.spec.scenario, v.spec.detector, v.spec.policy, v.spec.seed, v.status,
                        v.comparison, *("" if m not in v.metrics else format_value(v.metrics[m]) for m in CSV_METRICS),
                        " | ".join(v.reasons()), last[-1].strip() if last else ""])


_SHOWN = ("outcome", "min_separation_m", "first_detection_time_to_cpa_s", "first_alert_time_to_cpa_s",
          "false_alerts")


def _rel(v: RunVerdict, out: Path, name: str) -> str:
    return (Path(v.run_dir) / name).relative_to(out).as_posix() if Path(v.run_dir).is_relative_to(out) else \
        str(Path(v.run_dir) / name)


def write_markdown(suite: Suite, verdicts: list[RunVerdict], out: Path, wall_s: float,
                   baseline: Path | None) -> Path:
    n = {s: sum(v.status == s for v in verdicts) for s in ("pass", "fail", "error")}
    lines = [f"# Suite {suite.name}", "", suite.description, "",
             f"{len(verdicts)} runs: {n['pass']} passed, {n['fail']} failed, {n['error']} errors "
             f"({wall_s:.1f} s). Baseline: {baseline if baseline else 'none'}.", "",
             "Criteria: " + ("; ".join(f"`{c.text}`" for c in suite.criteria) or "none"), "",
             "| run | status | " + " | ".join(_SHOWN) + " |", "|---|---|" + "---|" * len(_SHOWN)]
    for v in verdicts:
        lines.append(f"| [{v.run_id}](#{v.run_id.replace('.', '').replace('+', '')}) | {v.status} | "
                     + " | ".join(format_value(v.metrics[m]) if m in v.metrics else "–" for m in _SHOWN) + " |")
    for v in verdicts:
        lines += ["", f"## {v.run_id}", "",
                  f"{v.spec.scenario} · {v.spec.detector} · {v.spec.policy} · seed {v.spec.seed} · **{v.status}**"
                  + (f" · baseline: {v.comparison}" if v.comparison else "")]
        if v.status == "fail":
            lines += [""] + [f"- {r}" for r in v.reasons()]
            if v.regressions:
                lines += ["", "| metric | baseline | current | tolerance |", "|---|---|---|---|"]
                lines += [f"| {r.metric} | {format_value(r.baseline)} | {format_value(r.current)} | {r.tolerance} |"
                          for r in v.regressions]
        if v.changed:
            lines += ["", "Changed since the baseline: " + "; ".join(f"{k}: {b} → {c}" for k, (b, c) in v.changed.items())]
        if v.status == "error":
            lines += ["", f"Traceback: [{_rel(v, out, 'traceback.txt')}]({_rel(v, out, 'traceback.txt')})", "",
                      "```", *v.error.strip().splitlines()[-6:], "```"]
        pngs = [f for f in v.files if f.endswith(".png")]
        lines += [""] + [f"![{f}]({_rel(v, out, f)})" for f in pngs]
        links = [f"[{f}]({_rel(v, out, f)})" for f in v.files if f.endswith((".mp4", ".json"))]
        if links:
            lines += ["", "Files: " + ", ".join(links)]
    path = out / "summary.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def write_html(suite: Suite, verdicts: list[RunVerdict], out: Path, wall_s: float, baseline: Path | None) -> Path:
    e = html.escape
    n = {s: sum(v.status == s for v in verdicts) for s in ("pass", "fail", "error")}
    colour = {"pass": "#d8f5d8", "fail": "#f8d8d8", "error": "#f8e8c0"}
    rows = "".join(
        f"<tr style='background:{colour[v.status]}'><td><a href='#{e(v.run_id)}'>{e(v.run_id)}</a></td>"
        f"<td>{v.status}</td>" + "".join(f"<td>{e(format_value(v.metrics[m])) if m in v.metrics else '–'}</td>"
                                         for m in _SHOWN) + "</tr>" for v in verdicts)
    sections = []
    for v in verdicts:
        body = [f"<h2 id='{e(v.run_id)}'>{e(v.run_id)}: {v.status}</h2>",
                f"<p>{e(v.spec.scenario)} · {e(v.spec.detector)} · {e(v.spec.policy)} · seed {v.spec.seed}"
                + (f" · baseline: {e(v.comparison)}" if v.comparison else "") + "</p>"]
        if v.reasons():
            body.append("<ul>" + "".join(f"<li>{e(r)}</li>" for r in v.reasons()) + "</ul>")
        if v.regressions:
            body.append("<table border='1'><tr><th>metric</th><th>baseline</th><th>current</th><th>tolerance</th>"
                        "</tr>" + "".join(f"<tr><td>{e(r.metric)}</td><td>{e(format_value(r.baseline))}</td>"
                                          f"<td>{e(format_value(r.current))}</td><td>{e(r.tolerance)}</td></tr>"
                                          for r in v.regressions) + "</table>")
        if v.changed:
            body.append("<p>Changed since the baseline: " + e("; ".join(f"{k}: {b} → {c}"
                                                                      for k, (b, c) in v.changed.items())) + "</p>")
        if v.status == "error":
            body.append(f"<p><a href='{e(_rel(v, out, 'traceback.txt'))}'>traceback</a></p><pre>"
                        + e("\n".join(v.error.strip().splitlines()[-8:])) + "</pre>")
        body += [f"<img src='{e(_rel(v, out, f))}' alt='{e(f)}' style='max-width:32%'>" for f in v.files
                 if f.endswith(".png")]
        links = [f"<a href='{e(_rel(v, out, f))}'>{e(f)}</a>" for f in v.files if f.endswith((".mp4", ".json"))]
        if links:
            body.append("<p>" + " · ".join(links) + "</p>")
        sections.append("\n".join(body))
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>uavtb regress {e(suite.name)}</title></head>"
            f"<body><h1>Suite {e(suite.name)}</h1><p>{e(suite.description)}</p>"
            f"<p>{len(verdicts)} runs: {n['pass']} passed, {n['fail']} failed, {n['error']} errors ({wall_s:.1f} s). "
            f"Baseline: {e(str(baseline) if baseline else 'none')}.</p>"
            f"<p>Criteria: {e('; '.join(c.text for c in suite.criteria) or 'none')}</p>"
            f"<table border='1'><tr><th>run</th><th>status</th>{''.join(f'<th>{e(m)}</th>' for m in _SHOWN)}</tr>"
            f"{rows}</table>{''.join(sections)}<p><a href='results.csv'>results.csv</a> · "
            f"<a href='summary.md'>summary.md</a></p></body></html>\n")
    path = out / "index.html"
    path.write_text(page, encoding="utf-8")
    return path


def write_suite_reports(suite: Suite, verdicts: list[RunVerdict], out: Path, *, junit: Path | None, wall_s: float,
                        baseline: Path | None) -> list[Path]:
    """Write every report; returns their paths (JUnit only when ``junit`` is given)."""
    out.mkdir(parents=True, exist_ok=True)
    files = [write_html(suite, verdicts, out, wall_s, baseline), write_markdown(suite, verdicts, out, wall_s,
                                                                                 baseline)]
    write_csv(verdicts, out / "results.csv")
    files.append(out / "results.csv")
    if junit is not None:
        write_junit(suite, verdicts, junit, wall_s)
        files.append(junit)
    return files
