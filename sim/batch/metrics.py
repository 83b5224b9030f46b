"""The named scalar metrics of one run that suites judge and compare (docs/batch.md, "Metrics").

``METRICS``: name → ``Metric``. The names are those of ``sim.loop.daa.RunMetrics``: its own scalar fields
(``n_missed``, ``n_frames``, ``duration_s``), its ego and detection figures under their attribute paths
(``ego.max_deviation_m``, ``detection.recall``), and per-run reductions over its intruders named after the
``IntruderMetrics`` field they reduce (``min_separation_m``: the smallest over the intruders). ``flat_metrics``
evaluates them all on a ``RunMetrics``:

* a value of ``None`` means "never" (an intruder on a collision course never alerted: ``first_alert_time_to_cpa_s``
  is None); a numeric criterion on it fails;
* a metric that does not apply to the run (timeliness without an intruder on a collision course, separation without
  intruders) is absent from the dict; criteria on it are skipped ("n/a").

The timeliness metrics are times to the *mission path's* closest approach (``TimelinessEvent.time_to_mission_cpa_s``,
the encounter as it would have been flown unequipped, as ``uavtb run``'s summary prints them), the worst (smallest)
over the intruders on a collision course.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from sim.loop.daa import Outcome, RunMetrics

_ABSENT = object()  # a metric that does not apply to a run


@dataclass(frozen=True)
class Metric:
    """One named metric: ``better`` is "higher", "lower" or None (no direction: any change beyond the tolerance is a
    regression); ``kind`` "number" or "outcome" (an ``Outcome`` value, ordered by severity)."""

    name: str
    unit: str
    better: str | None
    help: str
    get: Callable[[RunMetrics], object]
    kind: str = "number"


def _closest(m: RunMetrics):
    return min(m.intruders, key=lambda i: i.min_separation_m) if m.intruders else None


def _intruder_min(field: str) -> Callable[[RunMetrics], object]:
    def get(m: RunMetrics) -> object:
        return min((getattr(i, field) for i in m.intruders), default=_ABSENT)
    return get


def _closest_field(field: str) -> Callable[[RunMetrics], object]:
    def get(m: RunMetrics) -> object:
        c = _closest(m)
        return _ABSENT if c is None else getattr(c, field)
    return get


def _first_event(event: str, attr: str) -> Callable[[RunMetrics], object]:
    """Worst (smallest) ``attr`` of the first ``event`` over the intruders on a collision course; None if one of
    them never had it; absent without such intruders."""
    def get(m: RunMetrics) -> object:
        values = []
        for i in m.intruders:
            if not i.on_collision_course:
                continue
            e = getattr(i, event)
            if e is None:
                return None
            values.append(getattr(e, attr))
        return min(values) if values else _ABSENT
    return get


def _intruder_sum(field: str) -> Callable[[RunMetrics], object]:
    return lambda m: sum(getattr(i, field) for i in m.intruders)


def _attr(path: str) -> Callable[[RunMetrics], object]:
    def get(m: RunMetrics) -> object:
        v: object = m
        for part in path.split("."):
            v = getattr(v, part)
        return v
    return get


METRICS: dict[str, Metric] = {x.name: x for x in (
    Metric("outcome", "", "lower", "the run's outcome (clear, avoided, loss_of_well_clear, nmac, collision, "
           "crashed; ordered by severity)", lambda m: m.outcome.value, kind="outcome"),
    Metric("min_separation_m", "m", "higher", "smallest 3-D centre separation over the intruders",
           _intruder_min("min_separation_m")),
    Metric("min_surface_separation_m", "m", "higher", "smallest bounding-sphere surface separation",
           _intruder_min("min_surface_separation_m")),
    Metric("horizontal_miss_m", "m", "higher", "horizontal separation at the closest intruder's closest approach",
           _closest_field("horizontal_miss_m")),
    Metric("vertical_miss_m", "m", "higher", "vertical separation at the closest intruder's closest approach",
           _closest_field("vertical_miss_m")),
    Metric("mission_min_separation_m", "m", None, "smallest separation of the mission path (the unequipped "
           "encounter)", _intruder_min("mission_min_separation_m")),
    Metric("first_detection_time_to_cpa_s", "s", "higher", "time to the mission path's closest approach at the "
           "first detection (worst intruder on a collision course; None: never)",
           _first_event("first_detection", "time_to_mission_cpa_s")),
    Metric("first_track_time_to_cpa_s", "s", "higher", "the same at the first confirmed track",
           _first_event("first_confirmed_track", "time_to_mission_cpa_s")),
    Metric("first_alert_time_to_cpa_s", "s", "higher", "the same at the first alert",
           _first_event("first_alert", "time_to_mission_cpa_s")),
    Metric("first_alert_range_m", "m", "higher", "true range at the first alert (worst intruder on a collision "
           "course; None: never)", _first_event("first_alert", "range_m")),
    Metric("n_missed", "", "lower", "intruders in view and in range never tracked", _attr("n_missed")),
    Metric("true_alerts", "", None, "alert episodes on a threat", _attr("alerts.true_alerts")),
    Metric("false_alerts", "", "lower", "false alert episodes (on a non-threat or on nothing)",
           lambda m: m.alerts.false_alerts_non_threat + m.alerts.false_alerts_nothing),
    Metric("false_alerts_per_hour", "1/h", "lower", "false alert episodes per hour of flight",
           _attr("alerts.false_alerts_per_hour")),
    Metric("id_switches", "", "lower", "track id switches, summed over the intruders", _intruder_sum("id_switches")),
    Metric("track_fragments", "", "lower", "distinct track ids, summed over the intruders",
           _intruder_sum("track_fragments")),
    Metric("ego.max_deviation_m", "m", "lower", "largest 3-D deviation from the mission path",
           _attr("ego.max_deviation_m")),
    Metric("ego.extra_distance_m", "m", "lower", "distance flown beyond the mission path's",
           _attr("ego.extra_distance_m")),
    Metric("ego.avoidance_frames", "", None, "frames with an avoidance command applied", _attr("ego.avoidance_frames")),
    Metric("ego.time_to_rejoin_s", "s", "lower", "time to rejoin the mission path (None: no avoidance; inf: not "
           "rejoined)", _attr("ego.time_to_rejoin_s")),
    Metric("ego.peak_accel_mps2", "m/s²", "lower", "peak acceleration", _attr("ego.peak_accel_mps2")),
    Metric("detection.precision", "", "higher", "pixel precision (rendered frames)", _attr("detection.precision")),
    Metric("detection.recall", "", "higher", "pixel recall (rendered frames)", _attr("detection.recall")),
    Metric("detection.object_detection_rate", "", "higher", "object-frames with an overlapping detection",
           _attr("detection.object_detection_rate")),
    Metric("detection.false_alarms_per_frame", "", "lower", "false-alarm boxes per scored frame",
           _attr("detection.false_alarms_per_frame")),
    Metric("n_frames", "", None, "camera frames flown", _attr("n_frames")),
    Metric("duration_s", "s", None, "flown duration", _attr("duration_s")),
)}


def flat_metrics(m: RunMetrics) -> dict[str, object]:
    """{name: value} of every metric that applies to ``m`` (module docstring): floats, ints, an outcome's value,
    or None ("never")."""
    out: dict[str, object] = {}
    for name, metric in METRICS.items():
        v = metric.get(m)
        if v is _ABSENT:
            continue
        out[name] = v if v is None or isinstance(v, str) else (int(v) if isinstance(v, int) else float(v))
    return out


def severity(outcome_value: str) -> int:
    """0 (clear) .. 5 (crashed) of an ``Outcome`` value."""
    return Outcome(outcome_value).severity


def value_to_json(v: object) -> object:
    """A metric value as JSON (non-finite floats as the strings "inf", "-inf", "nan", as metrics.json writes them)."""
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def value_from_json(v: object) -> object:
    if v in ("inf", "-inf", "nan"):
        return float(v)
    return v


def format_value(v: object) -> str:
    """A metric value for tables: "never" for None, 3 significant decimals for floats."""
    if v is None:
        return "never"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1e-3 and v != 0 else f"{v:.2f}" if math.isfinite(v) else str(v)
    return str(v)
