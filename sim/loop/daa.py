"""Detect-and-avoid scoring of one closed-loop run (docs/loop.md, "DAA scoring").

``DaaMonitor`` sees every ``LoopFrame`` of a run (``update``) and returns a frozen ``RunMetrics`` (``result``).
Separation, volumes and the outcome come from the true states (``frame.step.ego``, ``frame.step.intruders``),
never from what the detector saw; the detector's boxes, the tracks and the alerts are scored against the ground
truth boxes of the frame (``frame.step.frame.objects``).

Definitions (each is tested in tests/test_daa.py):

* Separation: between centres (3-D, horizontal = in the world x-y plane, vertical = |Δz|); surface separation =
  centre separation − ego radius − intruder radius (bounding spheres). Between two frames the relative position
  is taken to move on the straight line between its two samples (exact for two straight, constant-speed paths),
  so the closest approach and every volume entry are solved on each segment in closed form and do not depend on
  the frame rate.
* Volumes (``VOLUME_PROFILES``): a volume is entered when, at the same instant, the horizontal separation is below
  ``horizontal_m`` and the vertical below ``vertical_m`` (strictly: a miss exactly on the boundary is outside);
  ``collision`` is entered when the centre separation is below the sum of the two bounding-sphere radii.
* On a collision course: the intruder's path relative to the ego's *mission path* (``frame.mission.position_m``,
  where the unequipped ego would be) enters the well-clear volume.
* Attribution: a detection or track box belongs to the intruder whose true box it overlaps with the largest IoU
  (ties: the lower object id); a coasting track (no box) keeps the intruder of its last box. An alert names its
  intruders directly (``Alert.object_ids``) or through its tracks (``Alert.track_ids``).
* Alerts are counted in episodes: an episode starts at a rising edge of ``frame.alert`` (None → an alert) and lasts
  while the alert stands. An episode that named no intruder is a false alert on nothing; one whose intruders were
  all off a collision course is a false alert on an intruder; the rest are true alerts. Rates per hour of flight
  (``n_frames`` × camera period).
* Missed intruders: every intruder that was never on a confirmed track, with the reason: ``never_in_view`` (in no
  frame's ground truth), ``never_in_range`` (in view, but never "in range": its true box's larger side was never
  ``DaaConfig.min_box_side_px`` or more at a range of at most ``DaaConfig.max_range_m``), ``not_tracked`` (in view
  and in range, never tracked: the detect-and-avoid miss proper, counted in ``RunMetrics.n_missed``).
* Outcome: the most severe of ``crashed`` (ground or structure contact), ``collision``, ``nmac``,
  ``loss_of_well_clear`` over the intruders; else ``avoided`` if some intruder was on a collision course, else
  ``clear``.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from detector.scoring import DetectionScore, DetectionScorer
from detector.types import Box, GroundTruthObject, IntruderKind
from sim.loop.types import LoopFrame, Track
from sim.types import Crash, IntruderInfo

FT_M = 0.3048  # international foot
METRICS_SCHEMA = "uavtb.daa.run_metrics/1"


# --------------------------------------------------------------------------------------------- outcome, volumes
class Outcome(enum.Enum):
    """The outcome of one run, in increasing severity (``severity``)."""

    CLEAR = "clear"
    AVOIDED = "avoided"
    LOSS_OF_WELL_CLEAR = "loss_of_well_clear"
    NMAC = "nmac"
    COLLISION = "collision"
    CRASHED = "crashed"

    @property
    def severity(self) -> int:
        """0 (clear) .. 5 (crashed)."""
        return _SEVERITY[self]

    def exit_code(self, fail_at: Outcome | None = None) -> int:
        """0 if this outcome is less severe than ``fail_at`` (default: loss of well clear), else 1. (The CLI keeps
        2 for bad input.)"""
        threshold = Outcome.LOSS_OF_WELL_CLEAR if fail_at is None else fail_at
        return 0 if self.severity < threshold.severity else 1

    @staticmethod
    def worst(outcomes: Sequence[Outcome]) -> Outcome:
        """The most severe of ``outcomes`` (CLEAR if empty)."""
        return max(outcomes, key=lambda o: o.severity, default=Outcome.CLEAR)


_SEVERITY = {o: i for i, o in enumerate(Outcome)}


@dataclass(frozen=True)
class VolumeProfile:
    """A named protection volume: a cylinder of ``horizontal_m`` radius and ``vertical_m`` half-height about the
    ego's centre, or (``spheres``) the two bounding spheres touching, grown by ``horizontal_m``. ``source``: where
    the figures come from."""

    name: str
    horizontal_m: float
    vertical_m: float
    source: str
    spheres: bool = False


VOLUME_PROFILES: dict[str, VolumeProfile] = {p.name: p for p in (
    # Physical contact of the two bounding spheres (IntruderInfo.radius_m + the ego's radius).
    VolumeProfile("collision", 0.0, 0.0, "bounding spheres touch: centre separation below the sum of the radii",
                  spheres=True),
    # Testbed default for small UAS; 50 ft x 15 ft (15.2 m x 4.6 m) is the figure quoted for UA-UA near mid-air
    # collisions in the small-UAS DAA literature. Unverified: no standard is known to fix it.
    VolumeProfile("nmac", 15.0, 5.0, "testbed default for small UAS, ~ the 50 ft x 15 ft UA-UA NMAC figure "
                  "quoted in the small-UAS DAA literature (unverified)"),
    # Testbed default, a choice of this testbed: ~3x the NMAC, ~5 s at the closing speeds of the library's
    # encounters (10-20 m/s). No standard small-UAS-to-small-UAS well clear exists.
    VolumeProfile("well_clear", 50.0, 15.0, "testbed default small-UAS well clear (a choice of this testbed, "
                  "no standard)"),
    # Manned aviation's NMAC: 500 ft horizontal, 100 ft vertical (RTCA DO-365, the DAA MOPS; ACAS X).
    VolumeProfile("manned_nmac", 500 * FT_M, 100 * FT_M, "manned NMAC, 500 ft x 100 ft (RTCA DO-365); reference"),
    # Small-UAS well clear, 2000 ft horizontal, 250 ft vertical, as proposed for small UAS against manned aircraft
    # (Weinert et al., well-clear recommendation for small UAS, 2018).
    VolumeProfile("suas_well_clear", 2000 * FT_M, 250 * FT_M, "small-UAS well clear against manned aircraft, "
                  "2000 ft x 250 ft (Weinert et al. 2018); reference"),
)}


@dataclass(frozen=True)
class DaaConfig:
    """What a run is scored against.

    ``nmac_profile`` / ``well_clear_profile``: names in ``VOLUME_PROFILES`` used for the NMAC and loss-of-well-
    clear outcomes and for "on a collision course" (the well-clear one). ``min_box_side_px`` (4) and
    ``max_range_m`` (inf): "in range" for missed intruders: the true box's larger side is at least this many
    pixels (the detectors' 3-px median filters keep objects of 2 px and more; 4 px leaves a pixel of
    segmentation margin) and the true range at most this. (In physics-only frames the true boxes are the
    projected bounding spheres of the intruder's geoms, larger than the rendered object's pixels.) ``rejoin_tolerance_m`` (2.0):
    back on the mission path once within this of the mission reference (3-D), about the path-following error of
    the controller in light turbulence. ``detection_warmup_frames`` (10): frames not scored for detection, as
    ``uavtb eval`` (the GMM is still learning the background).
    """

    nmac_profile: str = "nmac"
    well_clear_profile: str = "well_clear"
    min_box_side_px: int = 4
    max_range_m: float = math.inf
    rejoin_tolerance_m: float = 2.0
    detection_warmup_frames: int = 10

    def __post_init__(self) -> None:
        for key in ("nmac_profile", "well_clear_profile"):
            name = getattr(self, key)
            if name not in VOLUME_PROFILES:
                raise ValueError(f"DaaConfig.{key}: expected one of {sorted(VOLUME_PROFILES)}, found {name!r}")
        if not (isinstance(self.min_box_side_px, int) and self.min_box_side_px >= 1):
            raise ValueError(f"DaaConfig.min_box_side_px: expected an integer >= 1, found {self.min_box_side_px!r}")
        if not (self.max_range_m > 0):
            raise ValueError(f"DaaConfig.max_range_m: expected a positive range (m), found {self.max_range_m!r}")
        if not (math.isfinite(self.rejoin_tolerance_m) and self.rejoin_tolerance_m > 0):
            raise ValueError(f"DaaConfig.rejoin_tolerance_m: expected a positive distance (m), found "
                             f"{self.rejoin_tolerance_m!r}")
        if not (isinstance(self.detection_warmup_frames, int) and self.detection_warmup_frames >= 0):
            raise ValueError(f"DaaConfig.detection_warmup_frames: expected an integer >= 0, found "
                             f"{self.detection_warmup_frames!r}")


# --------------------------------------------------------------------------------------------- result types
class MissReason(enum.Enum):
    """Why an intruder was never on a confirmed track (module docstring)."""

    NEVER_IN_VIEW = "never_in_view"
    NEVER_IN_RANGE = "never_in_range"
    NOT_TRACKED = "not_tracked"


class AlertKind(enum.Enum):
    """An alert episode's verdict: on a threat, on an intruder off a collision course, or on nothing."""

    TRUE = "true"
    NON_THREAT = "non_threat"
    NOTHING = "nothing"


@dataclass(frozen=True)
class RunInfo:
    """What a run was (filled in by the runner): a run is a pure function of these."""

    scenario: str
    scenario_hash: str
    run_seed: int
    world_seed: int
    detector: str
    policy: str
    latency_frames: int
    package_version: str
    git_revision: str
    detector_params: dict[str, object] = field(default_factory=dict)
    policy_params: dict[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class TimelinessEvent:
    """A first event for one intruder: camera frame index and time (s), true centre range (m) then, and the time
    left (s) to the closest approach of the flown run and to that of the mission path (the unequipped encounter;
    negative once past)."""

    frame_index: int
    t_s: float
    range_m: float
    time_to_cpa_s: float
    time_to_mission_cpa_s: float


@dataclass(frozen=True)
class VolumeEntry:
    """Whether a run entered the named volume profile about one intruder, and when first (s; None: never)."""

    profile: str
    entered: bool
    first_entry_t_s: float | None


@dataclass(frozen=True)
class IntruderMetrics:
    """One intruder over the run (module docstring for the definitions). Distances in metres, times in seconds.

    Flown run: ``min_separation_m`` (centres) at ``t_cpa_s``, ``min_surface_separation_m``, the horizontal and
    vertical separation at that closest approach, ``volumes`` (every profile of ``VOLUME_PROFILES``). Mission path
    (the unequipped ego): the same closest approach figures, ``mission_volumes`` and ``on_collision_course``.
    Timeliness: first detection, first confirmed track, first alert (None: never); alert lead times: first alert
    to the flown run's NMAC entry (None without NMAC), to the flown closest approach and to the mission path's
    NMAC entry (None if it has none). Tracking: frames in view (in the ground truth), in range, with an
    overlapping detection, with an attributed confirmed track; the confirmed track ids attributed to it (in order
    of first attribution), ``id_switches`` (frames whose attributed track id differs from the previous attributed
    one) and ``track_fragments`` (the number of distinct ids).
    """

    object_id: int
    name: str
    kind: IntruderKind
    radius_m: float
    min_separation_m: float
    min_surface_separation_m: float
    t_cpa_s: float
    horizontal_miss_m: float
    vertical_miss_m: float
    collision: bool
    nmac: bool
    loss_of_well_clear: bool
    volumes: tuple[VolumeEntry, ...]
    mission_min_separation_m: float
    mission_t_cpa_s: float
    mission_horizontal_miss_m: float
    mission_vertical_miss_m: float
    mission_volumes: tuple[VolumeEntry, ...]
    on_collision_course: bool
    first_detection: TimelinessEvent | None
    first_confirmed_track: TimelinessEvent | None
    first_alert: TimelinessEvent | None
    alert_lead_before_nmac_s: float | None
    alert_lead_before_cpa_s: float | None
    alert_lead_before_mission_nmac_s: float | None
    frames_in_view: int
    frames_in_range: int
    frames_detected: int
    frames_tracked: int
    track_ids: tuple[int, ...]
    id_switches: int
    track_fragments: int


@dataclass(frozen=True)
class MissedIntruder:
    """An intruder never on a confirmed track, and why."""

    object_id: int
    name: str
    reason: MissReason


@dataclass(frozen=True)
class AlertEpisode:
    """One alert episode: first and last frame (index, time s) it stood, the intruders it named and its verdict."""

    start_frame: int
    start_t_s: float
    end_frame: int
    end_t_s: float
    object_ids: tuple[int, ...]
    kind: AlertKind


@dataclass(frozen=True)
class AlertMetrics:
    """Alert episodes and their counts; false-alert rates per hour of flight."""

    episodes: tuple[AlertEpisode, ...]
    true_alerts: int
    false_alerts_non_threat: int
    false_alerts_nothing: int
    false_alerts_per_hour: float
    false_alerts_non_threat_per_hour: float
    false_alerts_nothing_per_hour: float


@dataclass(frozen=True)
class EgoMetrics:
    """The ego's flight against its mission reference (same time): largest deviation (3-D, horizontal, vertical,
    m), distance flown and of the mission path (m) and the extra distance, frames with an avoidance command
    applied, time to rejoin (s, from the last frame with an applied command to the first frame from which the
    ego stays within ``DaaConfig.rejoin_tolerance_m``; None: no avoidance command; inf: not rejoined by the
    end), peak acceleration (m/s², from the true velocity differenced between camera frames) and the crash."""

    max_deviation_m: float
    max_horizontal_deviation_m: float
    max_vertical_deviation_m: float
    flown_distance_m: float
    mission_distance_m: float
    extra_distance_m: float
    avoidance_frames: int
    time_to_rejoin_s: float | None
    peak_accel_mps2: float
    crash: Crash | None


@dataclass(frozen=True)
class RunMetrics:
    """Everything scored for one run. ``n_missed``: intruders in view and in range never tracked (reason
    ``not_tracked``); ``missed`` lists every never-tracked intruder with its reason. ``detection``: what
    ``uavtb eval`` computes per frame (detector/scoring.py) over the frames with a ground-truth instance mask
    (rendered frames), after ``config.detection_warmup_frames``. ``duration_s``: ``n_frames`` × camera period.

    ``to_json`` / ``from_json``: a dict of JSON values, the same bytes for the same run under
    ``json.dumps(sort_keys=True)``. Enums are written as their values, tuples as lists, None as null, and the
    non-finite floats as the strings "inf", "-inf" and "nan". ``detection_summary`` (precision, recall, F,
    object detection rate, false alarms per frame) is written for readers and ignored when read back.
    """

    outcome: Outcome
    intruders: tuple[IntruderMetrics, ...]
    missed: tuple[MissedIntruder, ...]
    n_missed: int
    alerts: AlertMetrics
    ego: EgoMetrics
    detection: DetectionScore
    n_frames: int
    duration_s: float
    config: DaaConfig
    run: RunInfo

    def to_json(self) -> dict:
        """A JSON-ready dict (class docstring)."""
        out = _to_json(self, RunMetrics)
        out["schema"] = METRICS_SCHEMA
        d = self.detection
        out["detection_summary"] = _to_json({
            "precision": d.precision, "recall": d.recall, "f_measure": d.f_measure,
            "object_detection_rate": d.object_detection_rate, "false_alarms_per_frame": d.false_alarms_per_frame,
        }, dict[str, float])
        return out

    @staticmethod
    def from_json(data: dict) -> RunMetrics:
        """The ``RunMetrics`` that ``to_json`` wrote. ValueError naming the key on a malformed dict."""
        if not isinstance(data, dict) or data.get("schema") != METRICS_SCHEMA:
            found = data.get("schema") if isinstance(data, dict) else type(data).__name__
            raise ValueError(f"RunMetrics.from_json: schema: expected {METRICS_SCHEMA!r}, found {found!r}")
        body = {k: v for k, v in data.items() if k not in ("schema", "detection_summary")}
        return _from_json(body, RunMetrics, "metrics")


# --------------------------------------------------------------------------------------------- JSON codec
def _float_to_json(x: float) -> float | str:
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def _to_json(value: object, hint: object) -> object:
    """``value`` as JSON values, guided by its type ``hint`` (floats written as floats even when given ints)."""
    if value is None:
        return None
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        hints = typing.get_type_hints(type(value))
        return {f.name: _to_json(getattr(value, f.name), hints[f.name]) for f in dataclasses.fields(value)}
    if isinstance(value, enum.Enum):
        return value.value
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (types.UnionType, typing.Union):
        inner = [a for a in args if a is not type(None)]
        return _to_json(value, inner[0] if len(inner) == 1 else object)
    if isinstance(value, dict):
        vh = args[1] if origin is dict and len(args) == 2 else object
        return {str(k): _to_json(v, vh) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        eh = args[0] if origin is tuple and len(args) == 2 and args[1] is Ellipsis else object
        return [_to_json(v, eh) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if hint is float or isinstance(value, (float, np.floating)):
        return _float_to_json(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, str):
        return value
    raise TypeError(f"RunMetrics.to_json: cannot write {type(value).__name__} {value!r}")


def _from_json(value: object, hint: object, key: str) -> object:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (types.UnionType, typing.Union):
        if value is None:
            return None
        inner = [a for a in args if a is not type(None)]
        return _from_json(value, inner[0] if len(inner) == 1 else object, key)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ValueError(f"RunMetrics.from_json: {key}: expected an object, found {value!r}")
        hints = typing.get_type_hints(hint)
        kwargs = {}
        for f in dataclasses.fields(hint):
            if f.name not in value:
                raise ValueError(f"RunMetrics.from_json: {key}.{f.name}: expected a value, found none")
            kwargs[f.name] = _from_json(value[f.name], hints[f.name], f"{key}.{f.name}")
        return hint(**kwargs)
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        try:
            return hint(value)
        except ValueError:
            raise ValueError(f"RunMetrics.from_json: {key}: expected one of {[e.value for e in hint]}, "
                             f"found {value!r}") from None
    if origin is tuple:
        if not isinstance(value, list):
            raise ValueError(f"RunMetrics.from_json: {key}: expected a list, found {value!r}")
        return tuple(_from_json(v, args[0], f"{key}[{i}]") for i, v in enumerate(value))
    if origin is dict:
        if not isinstance(value, dict):
            raise ValueError(f"RunMetrics.from_json: {key}: expected an object, found {value!r}")
        return {k: _from_json(v, args[1], f"{key}.{k}") for k, v in value.items()}
    if hint is float:
        if isinstance(value, str) and value in ("inf", "-inf", "nan"):
            return float(value)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise ValueError(f"RunMetrics.from_json: {key}: expected a number, found {value!r}")
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ValueError(f"RunMetrics.from_json: {key}: expected an integer, found {value!r}")
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise ValueError(f"RunMetrics.from_json: {key}: expected true or false, found {value!r}")
    if hint is str:
        if isinstance(value, str):
            return value
        raise ValueError(f"RunMetrics.from_json: {key}: expected a string, found {value!r}")
    return value  # object: a JSON value kept as it is (run parameters)


# --------------------------------------------------------------------------------------------- geometry
def segment_closest_approach(d0: np.ndarray, d1: np.ndarray) -> tuple[float, float]:
    """Closest approach of a relative position moving on the straight line from ``d0`` to ``d1`` ((3,) m each):
    (s, distance) with s in [0, 1] the fraction of the segment."""
    d0 = np.asarray(d0, float)
    b = np.asarray(d1, float) - d0
    return _closest_from_dots(d0, b, float(d0 @ b), float(b @ b))


def _norm(v: np.ndarray) -> float:
    """The Euclidean norm of the 1-D float array ``v``: what ``np.linalg.norm`` computes for it
    (sqrt of ``v.dot(v)``; the same bits) without its per-call overhead."""
    return math.sqrt(float(v.dot(v)))


def _closest_from_dots(d0: np.ndarray, b: np.ndarray, d0b: float, bb: float) -> tuple[float, float]:
    """``segment_closest_approach`` given d0 · b and b · b."""
    s = 0.0 if bb <= 0.0 else min(max(-d0b / bb, 0.0), 1.0)
    return s, _norm(d0 + s * b)


def _open_interval_below(a0: float, a1: float, a2: float) -> tuple[float, float] | None:
    """The open interval of s where a2 s² + a1 s + a0 < 0 (a2 >= 0), or None."""
    if a2 <= 1e-18:
        if abs(a1) <= 1e-18:
            return (-math.inf, math.inf) if a0 < 0 else None
        root = -a0 / a1
        return (-math.inf, root) if a1 > 0 else (root, math.inf)
    disc = a1 * a1 - 4.0 * a2 * a0
    if disc <= 0:
        return None
    sq = math.sqrt(disc)
    return (-a1 - sq) / (2 * a2), (-a1 + sq) / (2 * a2)


def segment_volume_entry(d0: np.ndarray, d1: np.ndarray, profile: VolumeProfile, radii_m: float) -> float | None:
    """The first s in [0, 1] at which the relative position moving on the straight line from ``d0`` to ``d1``
    ((3,) m, intruder minus ego) is inside ``profile`` (``radii_m``: the sum of the two bounding-sphere radii,
    for sphere profiles), or None. Strict: a path that only touches the boundary does not enter."""
    d0 = np.asarray(d0, float)
    return _SegmentDots(d0, np.asarray(d1, float) - d0).volume_entry(profile, radii_m)


class _SegmentDots:
    """The dot products of one segment (start ``d0``, displacement ``b``, (3,) m each) that the volume tests
    use, each computed once however many profiles ask (the horizontal and vertical ones on first use)."""

    def __init__(self, d0: np.ndarray, b: np.ndarray, d0b: float | None = None, bb: float | None = None) -> None:
        self.d0, self.b = d0, b
        self.d0b = float(d0 @ b) if d0b is None else d0b
        self.bb = float(b @ b) if bb is None else bb
        self._d0d0: float | None = None
        self._split: tuple | None = None

    def volume_entry(self, profile: VolumeProfile, radii_m: float) -> float | None:
        """``segment_volume_entry`` of this segment."""
        d0, b = self.d0, self.b
        if profile.spheres:
            if self._d0d0 is None:
                self._d0d0 = float(d0 @ d0)
            r = radii_m + profile.horizontal_m
            iv = _open_interval_below(self._d0d0 - r * r, 2.0 * self.d0b, self.bb)
        else:
            if self._split is None:
                self._split = (float(d0[:2] @ d0[:2]), 2.0 * float(d0[:2] @ b[:2]), float(b[:2] @ b[:2]),
                               d0[2] ** 2, 2.0 * float(d0[2] * b[2]), float(b[2] ** 2))
            hh0, h1, h2, vv0, v1, v2 = self._split
            h, v = profile.horizontal_m, profile.vertical_m
            ih = _open_interval_below(hh0 - h * h, h1, h2)
            iz = _open_interval_below(vv0 - v * v, v1, v2)
            iv = None if ih is None or iz is None else (max(ih[0], iz[0]), min(ih[1], iz[1]))
        return _clip_interval(iv)


def _clip_interval(iv: tuple[float, float] | None) -> float | None:
    """The first s of the open interval ``iv`` inside [0, 1], or None."""
    if iv is None:
        return None
    lo, hi = max(iv[0], 0.0), min(iv[1], 1.0)
    return lo if lo < hi else None


class _Approach:
    """Closest approach and volume entries of one relative path, sampled frame by frame."""

    def __init__(self, radii_m: float) -> None:
        self.radii_m = radii_m
        self.prev: tuple[float, np.ndarray] | None = None
        self.min_m = math.inf
        self.t_cpa_s = math.nan
        self.at_cpa = np.full(3, np.nan)
        self.entry: dict[str, float | None] = dict.fromkeys(VOLUME_PROFILES)
        # the profiles not entered yet, each with the distance inside which any entry must lie (the sphere's
        # radius; the cylinder's corner, hypot(horizontal, vertical)), grown by a relative 1e-9 against rounding
        self._pending = [(name, profile, (radii_m + profile.horizontal_m if profile.spheres
                                          else math.hypot(profile.horizontal_m, profile.vertical_m)) * (1 + 1e-9))
                         for name, profile in VOLUME_PROFILES.items()]

    def add(self, t_s: float, rel: np.ndarray) -> None:
        """``rel``: (3,) float m, this frame's relative position (not modified later)."""
        t0, d0 = self.prev if self.prev is not None else (t_s, rel)
        # segment_closest_approach and segment_volume_entry of (d0, rel), sharing the segment's dot products
        b = rel - d0
        d0b, bb = float(d0 @ b), float(b @ b)
        s, dist = _closest_from_dots(d0, b, d0b, bb)
        if dist < self.min_m:
            self.min_m = dist
            self.t_cpa_s = t0 + s * (t_s - t0)
            self.at_cpa = d0 + s * (rel - d0)
        dots = None
        entered = False
        for name, profile, reach_m in self._pending:
            if dist > reach_m:
                continue  # the segment never comes this close: it cannot enter the volume (the test would say None)
            if dots is None:
                dots = _SegmentDots(d0, b, d0b, bb)
            se = dots.volume_entry(profile, self.radii_m)
            if se is not None:
                self.entry[name] = t0 + se * (t_s - t0)
                entered = True
        if entered:
            self._pending = [p for p in self._pending if self.entry[p[0]] is None]
        self.prev = (t_s, rel)

    def volumes(self) -> tuple[VolumeEntry, ...]:
        return tuple(VolumeEntry(n, t is not None, t) for n, t in self.entry.items())


@dataclass
class _IntruderTally:
    info: IntruderInfo
    flown: _Approach
    mission: _Approach
    first_detection: tuple[int, float, float] | None = None  # frame, t, range
    first_track: tuple[int, float, float] | None = None
    first_alert: tuple[int, float, float] | None = None
    in_view: int = 0
    in_range: int = 0
    detected: int = 0
    tracked: int = 0
    track_ids: list[int] = field(default_factory=list)
    last_track_id: int | None = None
    id_switches: int = 0


def box_owner(box: Box, objects: Sequence[GroundTruthObject]) -> int | None:
    """The object id of the true box ``box`` overlaps with the largest IoU (ties: the lower id), or None."""
    best: tuple[float, int] | None = None
    for o in objects:
        if box.overlaps(o.box):
            key = (-box.iou(o.box), o.object_id)
            if best is None or key < best:
                best = key
    return None if best is None else best[1]


# --------------------------------------------------------------------------------------------- the monitor
class DaaMonitor:
    """Scores one run, frame by frame (module docstring).

    ``intruders``: every intruder of the run (``Simulation.intruder_info()``); ``ego_radius_m``: the ego's
    bounding-sphere radius (m); ``camera_period_s``: seconds per camera frame; ``config``: ``DaaConfig()`` by
    default.
    """

    def __init__(self, intruders: Sequence[IntruderInfo], ego_radius_m: float, camera_period_s: float,
                 config: DaaConfig | None = None) -> None:
        if not (math.isfinite(ego_radius_m) and ego_radius_m >= 0):
            raise ValueError(f"DaaMonitor: ego_radius_m: expected a radius >= 0 (m), found {ego_radius_m!r}")
        if not (math.isfinite(camera_period_s) and camera_period_s > 0):
            raise ValueError(f"DaaMonitor: camera_period_s: expected a positive period (s), found "
                             f"{camera_period_s!r}")
        ids = [i.object_id for i in intruders]
        if len(set(ids)) != len(ids):
            raise ValueError(f"DaaMonitor: intruders: expected distinct object ids, found {ids}")
        self.config = config if config is not None else DaaConfig()
        self.ego_radius_m = float(ego_radius_m)
        self.camera_period_s = float(camera_period_s)
        self._tallies = {i.object_id: _IntruderTally(i, _Approach(ego_radius_m + i.radius_m),
                                                     _Approach(ego_radius_m + i.radius_m))
                         for i in sorted(intruders, key=lambda i: i.object_id)}
        self._scorer = DetectionScorer(self.config.detection_warmup_frames)
        self._track_owner: dict[int, int] = {}
        self._episodes: list[list] = []  # [start_frame, start_t, end_frame, end_t, set(object ids)]
        self._alert_on = False
        self._n_frames = 0
        self._last_t: float | None = None
        self._crash: Crash | None = None
        # ego
        self._prev_ego: tuple[float, np.ndarray, np.ndarray] | None = None  # t, position, velocity
        self._prev_mission: np.ndarray | None = None
        self._flown_m = 0.0
        self._mission_m = 0.0
        self._max_dev = [0.0, 0.0, 0.0]
        self._peak_accel = 0.0
        self._deviations: list[tuple[float, float]] = []  # t, 3-D deviation
        self._last_avoid_t: float | None = None
        self._avoid_frames = 0

    def update(self, frame: LoopFrame) -> None:
        """Score one frame (frames in time order)."""
        step = frame.step
        t = float(frame.t_s)
        if self._last_t is not None and t <= self._last_t:
            raise ValueError(f"DaaMonitor.update: frame {step.frame.index}: expected a time after "
                             f"{self._last_t!r} s, found {t!r}")
        self._last_t = t
        self._n_frames += 1
        index = step.frame.index
        ego_p = np.asarray(step.ego.position_m, float)
        mission_p = np.asarray(frame.mission.position_m, float)
        states = {s.object_id: s for s in step.intruders}
        if states.keys() != self._tallies.keys():
            raise ValueError(f"DaaMonitor.update: frame {index}: expected the intruders {sorted(self._tallies)}, "
                             f"found {sorted(states)}")
        ranges = {}
        for oid, tally in self._tallies.items():
            p = np.asarray(states[oid].position_m, float)
            rel = p - ego_p
            tally.flown.add(t, rel)
            tally.mission.add(t, p - mission_p)
            ranges[oid] = _norm(rel)
        if step.crash is not None and self._crash is None:
            self._crash = step.crash

        objects = step.frame.objects
        cfg = self.config
        for o in objects:
            tally = self._tallies.get(o.object_id)
            if tally is None:
                raise ValueError(f"DaaMonitor.update: frame {index}: ground truth names object {o.object_id}, "
                                 f"expected one of {sorted(self._tallies)}")
            tally.in_view += 1
            if max(o.box.width_px, o.box.height_px) >= cfg.min_box_side_px and ranges[o.object_id] <= cfg.max_range_m:
                tally.in_range += 1
        # detections
        self._scorer.add(step.frame, frame.detections)
        detected = {oid for b in frame.detections.boxes if (oid := box_owner(b, objects)) is not None}
        for oid in detected:
            tally = self._tallies[oid]
            tally.detected += 1
            if tally.first_detection is None:
                tally.first_detection = (index, t, ranges[oid])
        # tracks
        self._score_tracks(frame.tracks, objects, index, t, ranges)
        # alerts
        if frame.alert is not None:
            named = set(frame.alert.object_ids) & set(self._tallies)
            named |= {self._track_owner[i] for i in frame.alert.track_ids if i in self._track_owner}
            if not self._alert_on:
                self._episodes.append([index, t, index, t, set()])
            ep = self._episodes[-1]
            ep[2], ep[3] = index, t
            ep[4] |= named
            for oid in named:
                tally = self._tallies[oid]
                if tally.first_alert is None:
                    tally.first_alert = (index, t, ranges[oid])
        self._alert_on = frame.alert is not None
        self._score_ego(frame, t, ego_p, mission_p)

    def _score_tracks(self, tracks: Sequence[Track], objects: Sequence[GroundTruthObject], index: int, t: float,
                      ranges: dict[int, float]) -> None:
        best: dict[int, tuple[float, int]] = {}  # object id → (-IoU, track id) of its best confirmed track
        for tr in tracks:
            if tr.box is not None:
                oid = box_owner(tr.box, objects)
                if oid is None:
                    self._track_owner.pop(tr.track_id, None)
                    continue
                self._track_owner[tr.track_id] = oid
                if tr.confirmed:
                    key = (-tr.box.iou(next(o.box for o in objects if o.object_id == oid)), tr.track_id)
                    if oid not in best or key < best[oid]:
                        best[oid] = key
            oid = self._track_owner.get(tr.track_id)
            if tr.confirmed and oid is not None:
                tally = self._tallies[oid]
                if tally.first_track is None:
                    tally.first_track = (index, t, ranges[oid])
        for oid, (_, track_id) in best.items():
            tally = self._tallies[oid]
            tally.tracked += 1
            if track_id not in tally.track_ids:
                tally.track_ids.append(track_id)
            if tally.last_track_id is not None and track_id != tally.last_track_id:
                tally.id_switches += 1
            tally.last_track_id = track_id

    def _score_ego(self, frame: LoopFrame, t: float, ego_p: np.ndarray, mission_p: np.ndarray) -> None:
        ego_v = np.asarray(frame.step.ego.velocity_mps, float)
        if self._prev_ego is not None:
            t0, p0, v0 = self._prev_ego
            self._flown_m += _norm(ego_p - p0)
            self._peak_accel = max(self._peak_accel, _norm(ego_v - v0) / (t - t0))
        if self._prev_mission is not None:
            self._mission_m += _norm(mission_p - self._prev_mission)
        self._prev_ego = (t, ego_p, ego_v)
        self._prev_mission = mission_p
        dev = ego_p - mission_p
        d3, dh, dv = _norm(dev), float(np.hypot(dev[0], dev[1])), abs(float(dev[2]))
        self._max_dev = [max(self._max_dev[0], d3), max(self._max_dev[1], dh), max(self._max_dev[2], dv)]
        self._deviations.append((t, d3))
        if frame.applied is not None:
            self._last_avoid_t = t
            self._avoid_frames += 1

    # ------------------------------------------------------------------ result
    def result(self, run: RunInfo) -> RunMetrics:
        """The run's metrics so far (usually after its last frame)."""
        cfg = self.config
        nmac, wc = cfg.nmac_profile, cfg.well_clear_profile
        intruders = []
        missed = []
        outcomes = [Outcome.CRASHED] if self._crash is not None else []
        on_course: dict[int, bool] = {}
        for oid, tl in self._tallies.items():
            fl, mi = tl.flown, tl.mission
            on_course[oid] = mi.entry[wc] is not None
            collision = fl.entry["collision"] is not None
            is_nmac = fl.entry[nmac] is not None
            lowc = fl.entry[wc] is not None
            if collision:
                outcomes.append(Outcome.COLLISION)
            elif is_nmac:
                outcomes.append(Outcome.NMAC)
            elif lowc:
                outcomes.append(Outcome.LOSS_OF_WELL_CLEAR)
            elif on_course[oid]:
                outcomes.append(Outcome.AVOIDED)

            def event(e: tuple[int, float, float] | None, fl=fl, mi=mi) -> TimelinessEvent | None:
                if e is None:
                    return None
                return TimelinessEvent(e[0], e[1], e[2], fl.t_cpa_s - e[1], mi.t_cpa_s - e[1])

            alert_t = None if tl.first_alert is None else tl.first_alert[1]
            nmac_t, mission_nmac_t = fl.entry[nmac], mi.entry[nmac]
            intruders.append(IntruderMetrics(
                object_id=oid, name=tl.info.name, kind=tl.info.kind, radius_m=float(tl.info.radius_m),
                min_separation_m=fl.min_m, min_surface_separation_m=fl.min_m - fl.radii_m,
                t_cpa_s=fl.t_cpa_s, horizontal_miss_m=float(np.hypot(*fl.at_cpa[:2])),
                vertical_miss_m=abs(float(fl.at_cpa[2])), collision=collision, nmac=is_nmac,
                loss_of_well_clear=lowc, volumes=fl.volumes(),
                mission_min_separation_m=mi.min_m, mission_t_cpa_s=mi.t_cpa_s,
                mission_horizontal_miss_m=float(np.hypot(*mi.at_cpa[:2])),
                mission_vertical_miss_m=abs(float(mi.at_cpa[2])), mission_volumes=mi.volumes(),
                on_collision_course=on_course[oid],
                first_detection=event(tl.first_detection), first_confirmed_track=event(tl.first_track),
                first_alert=event(tl.first_alert),
                alert_lead_before_nmac_s=None if alert_t is None or nmac_t is None else nmac_t - alert_t,
                alert_lead_before_cpa_s=None if alert_t is None else fl.t_cpa_s - alert_t,
                alert_lead_before_mission_nmac_s=(None if alert_t is None or mission_nmac_t is None
                                                  else mission_nmac_t - alert_t),
                frames_in_view=tl.in_view, frames_in_range=tl.in_range, frames_detected=tl.detected,
                frames_tracked=tl.tracked, track_ids=tuple(tl.track_ids), id_switches=tl.id_switches,
                track_fragments=len(tl.track_ids),
            ))  # fmt: skip
            if tl.first_track is None:
                reason = (MissReason.NEVER_IN_VIEW if tl.in_view == 0 else
                          MissReason.NEVER_IN_RANGE if tl.in_range == 0 else MissReason.NOT_TRACKED)
                missed.append(MissedIntruder(oid, tl.info.name, reason))
        duration_s = self._n_frames * self.camera_period_s
        hours = duration_s / 3600.0
        episodes = []
        for start_f, start_t, end_f, end_t, named in self._episodes:
            kind = (AlertKind.NOTHING if not named else
                    AlertKind.TRUE if any(on_course[o] for o in named) else AlertKind.NON_THREAT)
            episodes.append(AlertEpisode(start_f, start_t, end_f, end_t, tuple(sorted(named)), kind))
        n_true = sum(e.kind is AlertKind.TRUE for e in episodes)
        n_non = sum(e.kind is AlertKind.NON_THREAT for e in episodes)
        n_nothing = sum(e.kind is AlertKind.NOTHING for e in episodes)

        def rate(n: int) -> float:
            return n / hours if hours > 0 else (0.0 if n == 0 else math.inf)

        alerts = AlertMetrics(tuple(episodes), n_true, n_non, n_nothing, rate(n_non + n_nothing), rate(n_non),
                              rate(n_nothing))
        ego = EgoMetrics(
            max_deviation_m=self._max_dev[0], max_horizontal_deviation_m=self._max_dev[1],
            max_vertical_deviation_m=self._max_dev[2], flown_distance_m=self._flown_m,
            mission_distance_m=self._mission_m, extra_distance_m=self._flown_m - self._mission_m,
            avoidance_frames=self._avoid_frames, time_to_rejoin_s=self._time_to_rejoin(),
            peak_accel_mps2=self._peak_accel, crash=self._crash,
        )  # fmt: skip
        return RunMetrics(
            outcome=Outcome.worst(outcomes), intruders=tuple(intruders), missed=tuple(missed),
            n_missed=sum(m.reason is MissReason.NOT_TRACKED for m in missed), alerts=alerts, ego=ego,
            detection=self._scorer.result(), n_frames=self._n_frames, duration_s=duration_s, config=cfg, run=run,
        )  # fmt: skip

    def _time_to_rejoin(self) -> float | None:
        if self._last_avoid_t is None:
            return None
        tol = self.config.rejoin_tolerance_m
        rejoined_t: float | None = None
        for t, d in self._deviations:
            if t < self._last_avoid_t:
                continue
            if d <= tol:
                if rejoined_t is None:
                    rejoined_t = t
            else:
                rejoined_t = None
        return math.inf if rejoined_t is None else rejoined_t - self._last_avoid_t
