"""What ``uavtb compare`` writes: ``compare.md`` and ``compare.html`` (the same report: tables, plots and a summary
in plain words), ``compare.json`` (every figure, per frame where it is per frame), per case the plots
``diff_pixels.png``, ``separation.png`` and ``alerts.png``, and the frames around each pair's first divergence
(``frames/*.png``); the terminal's suite lines (``suite_lines``).

Figures are built with ``matplotlib.figure.Figure`` (no pyplot); images with OpenCV; the HTML is the Markdown
rendered by Python-Markdown (its ``tables`` extension) in a page with no external resources.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from matplotlib.figure import Figure

from sim.compare.core import (
    RTL_MODE,
    Attribution,
    CaseResult,
    CompareConfig,
    PairDiff,
    PairKind,
    RunRecord,
)
from sim.loop.daa import VOLUME_PROFILES
from sim.loop.report import html_page_from_markdown, plot_separation, summary_table

_STYLES = ("-", "--", "-.", ":")
_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray")


# ------------------------------------------------------------------------------------------------ images
def _panel(gray: np.ndarray, mask: np.ndarray, boxes, text: str) -> np.ndarray:
    img = cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)
    img[mask] = (0.45 * img[mask] + 0.55 * np.array([0, 0, 255])).astype(np.uint8)
    for b in boxes:
        cv2.rectangle(img, (b.x0 - 2, b.y0 - 2), (b.x1 + 2, b.y1 + 2), (0, 220, 0), 1)
    scale = max(1, int(math.ceil(320 / img.shape[1])))  # small test frames are blown up to be readable
    if scale > 1:
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    bar = np.full((22, img.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, text[:90], (4, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([bar, img])


def _command_words(frame) -> str:
    d = frame.decision
    if d is None:
        return "mission path"
    v = d.velocity_mps
    return f"cmd v=({v[0]:.1f},{v[1]:.1f},{v[2]:.1f}) m/s"


def save_pair_images(pair: PairDiff, ra: RunRecord, rb: RunRecord, out_dir: Path) -> tuple[Path, ...]:
    """PNGs of the frames before, at and after the pair's first mask difference and its first divergence (a
    different decision): per frame, A's and B's image with its mask (red) and boxes (green), and the pixels set in
    one mask only (white; the panel says so when the two were fed different images). Returns the paths (none when
    the two runs agree throughout)."""
    events = sorted({e for e in (pair.first_mask_diff, pair.divergence) if e is not None})
    frames = sorted({i for e in events for i in range(max(0, e - 1), min(pair.n_frames, e + 2))})
    if not frames:
        return ()
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in frames:
        ma, mb = ra.mask(i), rb.mask(i)
        fa, fb = ra.trace[i], rb.trace[i]
        xor = ma ^ mb
        diff = np.where(xor, 255, 40).astype(np.uint8)
        what = "same input" if pair.same_input[i] else "DIFFERENT inputs"
        row = np.hstack([
            _panel(ra.gray(i), ma, fa.detections.boxes, f"{ra.detector} #{i} t={fa.t_s:.2f}s {_command_words(fa)}"),
            _panel(rb.gray(i), mb, fb.detections.boxes, f"{rb.detector} #{i} t={fb.t_s:.2f}s {_command_words(fb)}"),
            _panel(diff, np.zeros_like(xor), (), f"{int(xor.sum())} px differ ({what})"),
        ])  # fmt: skip
        path = out_dir / f"{pair.a}_vs_{pair.b}_frame{i:05d}.png"
        cv2.imwrite(str(path), row)
        paths.append(path)
    return tuple(paths)


# ------------------------------------------------------------------------------------------------ plots
def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path


def plot_diff_pixels(case: CaseResult, path: Path) -> Path:
    """Differing mask pixels per frame for every pair (symlog scale), a dashed line at each pair's divergence;
    frames fed different images drawn lighter."""
    fig = Figure(figsize=(10, 4.5), layout="constrained")
    ax = fig.subplots()
    period_s = 1.0 / case.scenario.ego.camera.rate_hz
    for k, p in enumerate(case.pairs):
        c = _COLOURS[k % len(_COLOURS)]
        t = np.arange(p.n_frames) * period_s
        same = np.where(p.same_input, p.diff_px, np.nan)
        other = np.where(~p.same_input, p.diff_px, np.nan)
        ax.plot(t, same, color=c, lw=1.3, label=f"{p.a} vs {p.b} (total {p.diff_px_same_input} px, same input)")
        if np.isfinite(other).any():
            ax.plot(t, other, color=c, lw=1.0, alpha=0.35, label=f"{p.a} vs {p.b}, after the loops diverged")
        if p.divergence is not None:
            ax.axvline(p.divergence * period_s, color=c, ls="--", lw=1.0)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("differing mask pixels")
    ax.set_title(f"{case.name}: differing mask pixels per frame (dashed: the loops diverge)")
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_alerts(case: CaseResult, path: Path) -> Path:
    """Per detector, its alert episodes (bars, coloured by kind) and each intruder's first alert (▼) against
    time, with the intruders' closest approaches (dotted lines, from the first detector's run)."""
    fig = Figure(figsize=(10, 1.0 + 0.55 * len(case.runs)), layout="constrained")
    ax = fig.subplots()
    kinds = {"true": "tab:red", "non_threat": "tab:orange", "nothing": "tab:gray"}  # AlertKind values
    dets = list(case.runs)
    for row, det in enumerate(dets):
        m = case.runs[det].metrics
        for e in m.alerts.episodes:
            ax.broken_barh([(e.start_t_s, max(e.end_t_s - e.start_t_s, 1e-3))], (row - 0.3, 0.6),
                           color=kinds[e.kind.value])
        for i in m.intruders:
            if i.first_alert is not None:
                ax.plot(i.first_alert.t_s, row + 0.38, "v", color="black", ms=6)
    first = case.runs[dets[0]].metrics
    for i in first.intruders:
        ax.axvline(i.t_cpa_s, color="black", ls=":", lw=1.0)
    for name, c in kinds.items():
        ax.plot([], [], lw=6, color=c, label=f"alert: {name}")
    ax.plot([], [], "v", color="black", label="first alert per intruder")
    ax.set_yticks(range(len(dets)), dets)
    ax.set_ylim(-0.6, len(dets) - 0.2)
    ax.set_xlim(0.0, max(r.metrics.duration_s for r in case.runs.values()))
    ax.set_xlabel("t (s)")
    ax.set_title(f"{case.name}: alert timelines (dotted: closest approach, {dets[0]}'s run)")
    ax.legend(fontsize=7, loc="lower right", ncols=4)
    ax.grid(axis="x", alpha=0.3)
    return _save(fig, path)


def case_plots(case: CaseResult) -> dict[str, Path]:
    """The case's three plots (``diff_pixels.png``, ``separation.png`` overlaid for every detector,
    ``alerts.png``)."""
    daa = next(iter(case.runs.values())).metrics.config
    bands = [(VOLUME_PROFILES[n].name, VOLUME_PROFILES[n].horizontal_m, VOLUME_PROFILES[n].vertical_m)
             for n in (daa.nmac_profile, daa.well_clear_profile)]
    return {
        "diff_pixels": plot_diff_pixels(case, case.out / "diff_pixels.png"),
        "separation": plot_separation({d: r.trace for d, r in case.runs.items()}, bands, case.out / "separation.png"),
        "alerts": plot_alerts(case, case.out / "alerts.png"),
    }


# ------------------------------------------------------------------------------------------------ figures
def _fmt(x: object, spec: str = ".2f") -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return "-" if not math.isfinite(x) else format(x, spec)
    return str(x)


def _per_intruder(m, attr: str, spec: str = ".1f") -> str:
    vals = []
    for i in m.intruders:
        v = attr(i) if callable(attr) else getattr(i, attr)
        vals.append(_fmt(v, spec))
    return " / ".join(vals) if vals else "-"


def run_rows(case: CaseResult, config: CompareConfig) -> list[tuple[str, list[str]]]:
    """(quantity, value per detector) rows of the side-by-side table."""
    runs = list(case.runs.values())

    def row(label: str, fn) -> tuple[str, list[str]]:
        return label, [fn(r) for r in runs]

    def cycles(r: RunRecord, k: int) -> str:
        c = r.cycles_stats()
        return "-" if c is None else str(c[k])

    def cyc_latency(r: RunRecord) -> str:
        c = r.cycles_stats()
        if c is None:
            return "-"
        return f"{c[0] / (config.clock_mhz * 1e3):.3f} / {c[1] / (config.clock_mhz * 1e3):.3f}"

    return [
        row("outcome", lambda r: r.metrics.outcome.value),
        row("min separation m (per intruder)", lambda r: _per_intruder(r.metrics, "min_separation_m")),
        row("first alert: s to CPA (mission path)",
            lambda r: _per_intruder(r.metrics, lambda i: None if i.first_alert is None
                                    else i.first_alert.time_to_mission_cpa_s, ".2f")),
        row("alert lead before CPA s", lambda r: _per_intruder(r.metrics, "alert_lead_before_cpa_s", ".2f")),
        row("first detection: s to CPA (mission path)",
            lambda r: _per_intruder(r.metrics, lambda i: None if i.first_detection is None
                                    else i.first_detection.time_to_mission_cpa_s, ".2f")),
        row("false alerts", lambda r: str(r.metrics.alerts.false_alerts_non_threat
                                          + r.metrics.alerts.false_alerts_nothing)),
        row("detection F-measure", lambda r: _fmt(r.metrics.detection.f_measure, ".3f")),
        row("precision / recall", lambda r: f"{r.metrics.detection.precision:.3f} / "
                                            f"{r.metrics.detection.recall:.3f}"),
        row("object detection rate", lambda r: _fmt(r.metrics.detection.object_detection_rate, ".3f")),
        row("false-alarm boxes per frame", lambda r: _fmt(r.metrics.detection.false_alarms_per_frame, ".3f")),
        row("frames flown", lambda r: str(r.n_frames)),
        row("closed loop: frames/s (wall clock)", lambda r: _fmt(r.loop_fps, ".2f")),
        row("closed loop: real-time factor", lambda r: _fmt(r.timing.realtime_factor, ".3f")),
        row("detector: frames/s (through the bridge for the RTL)", lambda r: _fmt(r.detector_fps, ".2f")),
        row("RTL cycles per frame: median", lambda r: cycles(r, 0)),
        row("RTL cycles per frame: max", lambda r: cycles(r, 1)),
        row(f"RTL latency at {config.clock_mhz:g} MHz ms: median / max", cyc_latency),
        row("command delay applied: latency ms", lambda r: f"{r.latency.latency_s * 1e3:.3f}"),
        row("command delay: source", lambda r: f"{r.latency.source}: {r.latency.detail}"),
        row("command delay: whole frames flown", lambda r: str(r.latency.delay_frames)),
    ]  # fmt: skip


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    def esc(s: str) -> str:
        return str(s).replace("|", "\\|")
    lines = ["| " + " | ".join(esc(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(esc(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _t(case: CaseResult, frame: int | None) -> str:
    if frame is None:
        return "never"
    return f"{frame} ({frame / case.scenario.ego.camera.rate_hz:.2f} s)"


def pair_rows(case: CaseResult) -> list[list[str]]:
    rows = []
    for p in case.pairs:
        rows.append([
            f"{p.a} vs {p.b}", p.kind.value, str(p.n_frames), str(p.same_input_frames), str(p.diff_px_same_input),
            str(p.frames_differing_same_input), _fmt(p.mean_iou_same_input, ".4f"), _fmt(p.min_iou_same_input, ".4f"),
            _fmt(p.box_offset_px, ".2f"), _t(case, p.first_mask_diff), _t(case, p.first_box_diff),
            _t(case, p.divergence), _t(case, p.first_input_diff), "yes" if p.metrics_identical else "no",
            f"{p.outcome_a} / {p.outcome_b}",
        ])  # fmt: skip
    return rows


PAIR_HEADER = ("pair", "kind", "frames", "same-input frames", "differing px (same input)",
               "frames with differing masks (same input)", "mean mask IoU (same input)", "min mask IoU",
               "box centre offset px", "first mask difference", "first box difference", "loops diverge",
               "first different input", "metrics identical", "outcomes")


def attribution_rows(a: Attribution) -> list[list[str]]:
    return [[s.label, s.quantised, str(s.diff_px_vs_float), f"{s.mean_iou_vs_float:.4f}", str(s.diff_px_vs_fixed),
             f"{s.mean_iou_vs_fixed:.4f}"] for s in a.steps]


ATTRIBUTION_HEADER = ("replay", "quantised as in the core", "differing px vs float run", "mean IoU vs float run",
                      "differing px vs fixed replay", "mean IoU vs fixed replay")


# ------------------------------------------------------------------------------------------------ words
def _first_alert_frame(r: RunRecord) -> int | None:
    for i, f in enumerate(r.trace):
        if f.alert is not None:
            return i
    return None


def attribution_words(a: Attribution) -> str:
    """The attribution in a few sentences: how far each input, as the core has it, moves the float mask, and what
    is left for the integer arithmetic."""
    steps = {s.label: s for s in a.steps}
    total = a.steps[-1]
    params = steps.get("float, parameters quantised")
    shift = steps.get("float, global shift only")
    qshift = steps.get("float, global shift in 1/256 px")
    every = steps.get("float, all of the above")
    if not (params and shift and qshift and every):
        return ""
    parts = [("the parameter registers", params.diff_px_vs_float),
             ("the global shift in place of the per-pixel homography", shift.diff_px_vs_float),
             ("the shift in 1/256 px", qshift.diff_px_vs_float - shift.diff_px_vs_float),
             ("the integer state arithmetic", every.diff_px_vs_fixed)]
    main = max(parts, key=lambda x: abs(x[1]))
    return (f"Replayed open loop on {a.float_detector}'s {a.frames} frames, {a.fixed_detector} differs from "
            f"{a.float_detector} by {total.diff_px_vs_float} pixels (mean IoU {total.mean_iou_vs_float:.4f}). "
            f"The parameters as their registers hold them (α_w, w0, T, D², s0², min_var) move the float mask by "
            f"{params.diff_px_vs_float} pixels; the motion reduced to the core's global shift by "
            f"{shift.diff_px_vs_float}, and in 1/256 px by {qshift.diff_px_vs_float}; all of these together by "
            f"{every.diff_px_vs_float} (IoU {every.mean_iou_vs_float:.4f}), which leaves {every.diff_px_vs_fixed} "
            f"pixels (IoU {every.mean_iou_vs_fixed:.4f} to the fixed model) for the integer state arithmetic (w "
            f"Q1.15, m Q8.8, s² Q12.4 words and the rounding of each product). The largest share: {main[0]}.")


def pair_words(case: CaseResult, p: PairDiff, attributions: Sequence[Attribution]) -> str:
    ra, rb = case.runs[p.a], case.runs[p.b]
    if p.kind is PairKind.BIT_EXACT:
        if p.identical:
            return (f"**{p.a} and {p.b} are bit-identical**: 0 differing mask pixels and identical boxes over all "
                    f"{p.n_frames} frames, the same commands, identical metrics (outcome {p.outcome_a}).")
        k = p.first_mask_diff
        px = int(p.diff_px[k]) if k is not None else 0
        first = next(x for x in (k, p.first_box_diff, p.divergence, p.first_input_diff, 0) if x is not None)
        return (f"**{p.a} and {p.b} DIFFER** (they must be bit-identical: the RTL no longer matches its golden "
                f"model): first differing mask at frame {_t(case, k)} with {px} pixels, "
                f"{p.diff_px_same_input} pixels over {p.frames_differing_same_input} frames with the same input; "
                f"first box difference at frame {_t(case, p.first_box_diff)}; the loops diverge at frame "
                f"{_t(case, p.divergence)}; outcomes {p.outcome_a} / {p.outcome_b}. `--trace-frames {first}:{first}` "
                f"records the RTL's waveform of the first differing frame.")
    text = (f"**{p.a} vs {p.b}**: on the {p.same_input_frames} frames both were fed the same image, mean mask IoU "
            f"{p.mean_iou_same_input:.4f} (min {p.min_iou_same_input:.4f}), {p.diff_px_same_input} differing "
            f"pixels in {p.frames_differing_same_input} frames; first box difference at frame "
            f"{_t(case, p.first_box_diff)}. ")
    if p.divergence is None:
        text += "The loops never diverge (the same command every frame)"
    else:
        fa, fb = _first_alert_frame(ra), _first_alert_frame(rb)
        text += (f"The loops diverge at frame {_t(case, p.divergence)} ({p.a}: {_command_words(ra.trace[p.divergence])}, "
                 f"{p.b}: {_command_words(rb.trace[p.divergence])}; first alert {p.a} at frame {_t(case, fa)}, "
                 f"{p.b} at {_t(case, fb)})")
    text += (f"; outcomes {p.outcome_a} / {p.outcome_b}" + (" (the same)" if p.outcome_a == p.outcome_b
                                                            else " (**the outcome changes**)") + ".")
    if p.divergence is not None and (p.a in RTL_MODE or p.b in RTL_MODE):
        text += f" `--trace-frames {p.divergence}:{p.divergence}` records the RTL's waveform of that frame."
    if ra.latency.delay_frames != rb.latency.delay_frames:
        text += (f" The two also fly different command delays ({p.a} {ra.latency.delay_frames} frames, {p.b} "
                 f"{rb.latency.delay_frames}): part of a flight difference is the latency, not the masks.")
    for a in attributions:
        if {a.float_detector, a.fixed_detector} == {p.a, p.b}:
            text += " " + attribution_words(a)
    return text


# ------------------------------------------------------------------------------------------------ report
def suite_lines(case: CaseResult) -> list[str]:
    """One line per detector of the case: scenario, seed, detector, outcome, min separation, first alert's time
    to the (mission path's) closest approach; per intruder where there are several."""
    lines = []
    for det, r in case.runs.items():
        m = r.metrics
        alert = _per_intruder(m, lambda i: None if i.first_alert is None else i.first_alert.time_to_mission_cpa_s,
                              ".2f")
        lines.append(f"{case.scenario.name:<24} seed {case.seed:<5} {det:<12} {m.outcome.value:<20} "
                     f"min sep {_per_intruder(m, 'min_separation_m'):>12} m   first alert {alert:>12} s to cpa")
    return lines


def case_json(case: CaseResult, config: CompareConfig) -> dict:
    return {
        "scenario": case.scenario.name, "seed": case.seed,
        "runs": {d: {"outcome": r.metrics.outcome.value, "frames": r.n_frames, "loop_fps": r.loop_fps,
                     "detector_fps": r.detector_fps, "realtime_factor": r.timing.realtime_factor,
                     "cycles": r.cycles.tolist(), "cycles_median_max": r.cycles_stats(),
                     "latency_s": r.latency.latency_s, "latency_source": r.latency.source,
                     "latency_detail": r.latency.detail, "delay_frames": r.latency.delay_frames,
                     "metrics_file": str(Path(d) / "metrics.json"),
                     "trace_files": [str(p) for p in r.trace_files]} for d, r in case.runs.items()},
        "pairs": [p.to_json() for p in case.pairs],
        "attributions": [a.to_json() for a in case.attributions],
        "images": {k: [str(p) for p in v] for k, v in case.images.items()},
    }  # fmt: skip


def overall_words(cases: Sequence[CaseResult]) -> list[str]:
    """Bullets over every case: the bit-exact pairs, the outcomes that change."""
    out = []
    pairs: dict[tuple[str, str], list[tuple[CaseResult, PairDiff]]] = {}
    for c in cases:
        for p in c.pairs:
            pairs.setdefault((p.a, p.b), []).append((c, p))
    for (a, b), items in pairs.items():
        frames = sum(p.n_frames for _, p in items)
        if items[0][1].kind is PairKind.BIT_EXACT:
            bad = [(c, p) for c, p in items if not p.identical]
            if not bad:
                out.append(f"{a} vs {b}: identical in all {len(items)} cases ({frames} frames): 0 differing pixels, "
                           f"the same boxes, commands, metrics and outcomes.")
            else:
                c, p = bad[0]
                out.append(f"{a} vs {b}: DIFFER in {len(bad)} of {len(items)} cases; first in {c.name} at frame "
                           f"{_t(c, p.first_mask_diff)} with {int(p.diff_px[p.first_mask_diff or 0])} pixels.")
            continue
        ious = [p.mean_iou_same_input for _, p in items if p.same_input_frames]
        changed = [c.name for c, p in items if p.outcome_a != p.outcome_b]
        diverged = sum(p.divergence is not None for _, p in items)
        out.append(f"{a} vs {b}: mean mask IoU on same-input frames {np.mean(ious):.4f} (cases from "
                   f"{min(ious):.4f} to {max(ious):.4f}); the loops diverge in {diverged} of {len(items)} cases; "
                   + (f"the outcome changes in {', '.join(changed)}." if changed else "no outcome changes."))
    return out


def write_report(cases: Sequence[CaseResult], config: CompareConfig, out: Path, command: str = "") -> dict[str, Path]:
    """Write ``compare.md``, ``compare.html`` and ``compare.json`` into ``out`` (and each case's plots); returns
    their paths."""
    out.mkdir(parents=True, exist_ok=True)
    md = ["# Detector comparison in the closed loop", ""]
    if command:
        md += [f"Command: `{command}`", ""]
    md += [f"Detectors: {', '.join(config.detectors)}; policy `{config.policy}`; clock {config.clock_mhz:g} MHz; "
           f"latency mode `{config.latency.value}`"
           + (f"; RTL defines {', '.join(config.rtl_defines)}" if config.rtl_defines else "") + ".", "",
           "## Summary", ""]
    md += [f"* {line}" for line in overall_words(cases)] + [""]
    md += ["Command delay: each detector's latency is applied at frame resolution (rounded half up to whole "
           "camera periods); the tables give the latency, where it comes from and the frames flown.", ""]
    data = {"detectors": list(config.detectors), "policy": config.policy, "clock_mhz": config.clock_mhz,
            "latency": config.latency.value, "rtl_defines": list(config.rtl_defines), "cases": []}
    for case in cases:
        plots = case_plots(case)
        rel = {k: p.relative_to(out) for k, p in plots.items()}
        md += [f"## {case.scenario.name}, seed {case.seed}", ""]
        md += [f"* {pair_words(case, p, case.attributions)}" for p in case.pairs] + [""]
        md += ["### Side by side", "", _md_table(["", *case.runs], [[k, *v] for k, v in run_rows(case, config)]), ""]
        md += ["### Pairs, frame by frame", "", _md_table(PAIR_HEADER, pair_rows(case)), ""]
        for a in case.attributions:
            md += [f"### Where {a.float_detector} and {a.fixed_detector} differ ({a.frames} frames of "
                   f"{a.float_detector}'s run, replayed open loop)", "",
                   _md_table(ATTRIBUTION_HEADER, attribution_rows(a)), "",
                   "Registers: " + ", ".join(f"{k} {v[0]:g} → {v[1]:.6g}" for k, v in a.registers.items()), ""]
        md += [f"![differing pixels]({rel['diff_pixels'].as_posix()})", "",
               f"![separation]({rel['separation'].as_posix()})", "", f"![alerts]({rel['alerts'].as_posix()})", ""]
        for label, paths in case.images.items():
            md += [f"Frames around the first mask difference and the first divergence of {label}:", ""]
            md += [f"![{p.name}]({p.relative_to(out).as_posix()})" for p in paths] + [""]
        traces = [p for r in case.runs.values() for p in r.trace_files]
        if traces:
            md += ["RTL waveforms: " + ", ".join(f"`{p.relative_to(out).as_posix() if p.is_relative_to(out) else p}`"
                                                 for p in traces), ""]
        data["cases"].append(case_json(case, config))
    text = "\n".join(md)
    md_path, html_path, json_path = out / "compare.md", out / "compare.html", out / "compare.json"
    md_path.write_text(text)
    html_path.write_text(html_page_from_markdown(text, "uavtb compare"))
    json_path.write_text(json.dumps(data, indent=1, default=str) + "\n")
    return {"md": md_path, "html": html_path, "json": json_path}


def suite_table(cases: Sequence[CaseResult]) -> str:
    """The summary table of every case and detector (``sim.loop.report.summary_table``)."""
    rows = []
    for c in cases:
        for det, r in c.runs.items():
            m = r.metrics
            rows.append({"scenario": c.scenario.name, "seed": c.seed, "detector": det, "outcome": m.outcome.value,
                         "min_sep": _per_intruder(m, "min_separation_m"),
                         "alert": _per_intruder(m, lambda i: None if i.first_alert is None
                                                else i.first_alert.time_to_mission_cpa_s, ".2f")})
    cols = (("scenario", "scenario"), ("seed", "seed"), ("detector", "detector"), ("outcome", "outcome"),
            ("min_sep", "min sep m"), ("alert", "1st alert: s to cpa"))
    return summary_table(rows, cols)
