"""Fly several detectors through the same closed loop on the same (scenario, seed) pairs and compare them.

``compare_cases(cases, config, out)`` flies, for every (scenario, seed) in ``cases`` and every detector in
``config.detectors``, one closed-loop run (``sim.loop.runner.LoopRunner``, the policy ``config.policy``), each
with its own command delay (``Latency``), and records per frame the detector's mask (bit-packed), boxes, cycle
count (RTL), the decision, and a hash and a raw copy of the gray image it was fed. Then, per pair of detectors:

* ``PairDiff``: differing mask pixels, mask IoU and box differences per frame; the first frame whose masks, boxes,
  decisions (the loops' *divergence*: a different command) and input images differ. Before the divergence both
  loops fly the same states, so both detectors see the same images (checked by hash, ``same_input``); after it
  the images differ and a mask difference mixes the detectors with the flights.
* ``Attribution`` (float vs fixed point in the same compensation scheme, e.g. ``sw-carry`` vs ``fixed-carry``):
  the float detector's own frames and motion estimates replayed open loop through the fixed model and through the
  float model with one input at a time as the core has it: the parameters (α_w, w0 in Q1.15, T in Q8.8, D² in
  Q4.4, s0², min_var in Q12.4: ``detector.fixed_point.CoreRegisters``); the motion reduced to the global shift
  (dx, dy) (``sw-carry`` compensates per pixel along the whole rotation's homography, the core by one global
  shift; ``sw`` uses the shift alone already); that shift in 1/256 px (the dx, dy registers, Q15.8, which fix the
  interpolation weights f in Q.8 and, in the carry scheme, the carried remainder); and all of these at once. What
  the float model with all of them still differs from the fixed model by is the integer state arithmetic (the
  word widths of w, m, s² and the rounding of each product).

Latency (``LatencyMode.MODEL``): the RTL core's latency is its cycles per frame (the pixel stream, the pipeline
depth and the boundary finder's tail: everything from the frame's first pixel to its last box) at
``clock_mhz``, measured on the scenario's frame size by streaming ``calibration_frames`` synthetic frames
through the core before the run; the fixed-point models take the latency of the core they model (the same
calibration); other detectors take their median processing time per frame on this machine (the same synthetic
frames). ``config.latency_s`` overrides any of these ("configured"). The loop applies it at frame resolution
(``LoopConfig.latency_s``: rounded half up to whole frames); each run's cycles are reported beside, with the delay
they imply.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import itertools
import json
import math
import shutil
import statistics
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from detector.base import detector_names, make_detector
from detector.fixed_point import CoreRegisters, quantise_motion
from detector.params import GmmParams
from detector.types import Box, FrameMotion
from scenarios.schema import Scenario
from sim.loop.daa import RunMetrics
from sim.loop.runner import LoopConfig, LoopRunner, RunTiming
from sim.loop.types import LoopFrame
from sim.types import VelocityCommand

#: Compensation scheme of the detectors that share the core's arithmetic: the RTL, its fixed-point golden model and
#: the float model of the same scheme.
RTL_MODE = {"rtl": "interpolate", "rtl-carry": "carry"}
FIXED_MODE = {"fixed": "interpolate", "fixed-carry": "carry"}
FLOAT_MODE = {"sw": "interpolate", "sw-carry": "carry"}
_RTL_OF_MODE = {mode: name for name, mode in RTL_MODE.items()}
MOTION_Q = 256  # dx, dy registers: 1/256 px (Q15.8)


class LatencyMode(enum.Enum):
    """``none``: no command delay (the loop of ``uavtb run``); ``model``: each detector's latency (module
    docstring)."""

    NONE = "none"
    MODEL = "model"


class PairKind(enum.Enum):
    """What a pair of detectors is expected to show: ``bit_exact`` (the RTL and its fixed-point golden model, same
    scheme: identical masks, boxes and metrics), ``quantisation`` (a float model and the fixed-point model of the
    same scheme: differences from fixed-point arithmetic, attributed), ``other``."""

    BIT_EXACT = "bit_exact"
    QUANTISATION = "quantisation"
    OTHER = "other"


def pair_kind(a: str, b: str) -> PairKind:
    modes = {a: None, b: None}
    for name in (a, b):
        modes[name] = RTL_MODE.get(name) or FIXED_MODE.get(name) or FLOAT_MODE.get(name)
    if modes[a] is None or modes[a] != modes[b]:
        return PairKind.OTHER
    groups = {("rtl" if n in RTL_MODE else "fixed" if n in FIXED_MODE else "float") for n in (a, b)}
    if groups == {"rtl", "fixed"}:
        return PairKind.BIT_EXACT
    if "float" in groups and len(groups) == 2:
        return PairKind.QUANTISATION
    return PairKind.OTHER


@dataclass(frozen=True)
class CompareConfig:
    """What ``compare_cases`` flies besides the cases.

    ``detectors``: registered detector names, at least two, no repeats. ``detector_params``: per detector name,
    its keyword parameters. ``rtl_defines``: Verilog defines of every RTL detector's build
    (``rtl_bridge.build.CoreConfig.defines``: a variant under test). ``trace_frames``: (first, last) frame
    indices, inclusive, recorded by every RTL detector as a waveform (``trace_format`` "vcd" or "fst"; a separate
    cached build). ``latency``/``latency_s``/``clock_mhz``/``calibration_frames``: the command delay (module
    docstring). ``seconds``: fly only the first S seconds. ``attribution``: replay float/fixed pairs (module
    docstring). ``images``: save the frames around each pair's divergence. ``keep_frames``: keep the raw gray
    frames of every run (``_frames/``) after the comparison.
    """

    detectors: tuple[str, ...]
    policy: str = "baseline"
    detector_params: Mapping[str, Mapping[str, object]] = field(default_factory=dict)
    clock_mhz: float = 170.0
    latency: LatencyMode = LatencyMode.MODEL
    latency_s: Mapping[str, float] = field(default_factory=dict)
    rtl_defines: tuple[str, ...] = ()
    trace_frames: tuple[int, int] | None = None
    trace_format: str = "vcd"
    seconds: float | None = None
    attribution: bool = True
    images: bool = True
    keep_frames: bool = False
    calibration_frames: int = 6

    def __post_init__(self) -> None:
        known = detector_names()
        dets = tuple(self.detectors)
        object.__setattr__(self, "detectors", dets)
        if len(dets) < 2 or len(set(dets)) != len(dets):
            raise ValueError(f"detectors: expected at least two different detector names, found {list(dets)}")
        for d in dets:
            if d not in known:
                raise ValueError(f"detectors: unknown detector {d!r}; expected names from {known}")
            if d == "oracle":
                raise ValueError("detectors: expected image detectors, found 'oracle' (it has no mask to compare)")
        for d, v in self.latency_s.items():
            if d not in dets:
                raise ValueError(f"latency_s: expected names among the detectors {list(dets)}, found {d!r}")
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 10.0):
                raise ValueError(f"latency_s: {d}: expected a latency in 0..10 s, found {v!r}")
        if not (isinstance(self.clock_mhz, (int, float)) and math.isfinite(self.clock_mhz) and self.clock_mhz > 0):
            raise ValueError(f"clock_mhz: expected a clock > 0 MHz, found {self.clock_mhz!r}")
        if self.trace_frames is not None:
            a, b = self.trace_frames
            if not (0 <= a <= b):
                raise ValueError(f"trace_frames: expected A:B with 0 <= A <= B, found {a}:{b}")
        if self.trace_format not in ("vcd", "fst"):
            raise ValueError(f"trace_format: expected vcd or fst, found {self.trace_format!r}")
        if not isinstance(self.latency, LatencyMode):
            object.__setattr__(self, "latency", LatencyMode(self.latency))
        if not (isinstance(self.calibration_frames, int) and self.calibration_frames >= 3):
            raise ValueError(f"calibration_frames: expected an integer >= 3, found {self.calibration_frames!r}")

    def params_of(self, detector: str) -> dict[str, object]:
        return dict(self.detector_params.get(detector, {}))


@dataclass(frozen=True)
class Latency:
    """A detector's command delay: ``latency_s`` (s), where it comes from (``source``: "none", "cycles",
    "measured" or "configured", ``detail`` in words) and the whole frames the loop flies it as."""

    detector: str
    latency_s: float
    source: str
    detail: str
    delay_frames: int


# ------------------------------------------------------------------------------------------------ latency
def calibration_frames(shape: tuple[int, int], n: int) -> list[tuple[np.ndarray, FrameMotion]]:
    """``n`` synthetic gray frames (H, W) uint8 with their motion: a smooth gradient with seeded noise, shifting
    1 px right per frame, and a 12 × 12 px bright square moving against it (one object to find)."""
    h, w = shape
    rng = np.random.default_rng(7)
    yy, xx = np.mgrid[0:h, 0:w + n]
    base = 60.0 + 100.0 * (xx / max(w + n, 1)) + 40.0 * (yy / max(h, 1))
    frames = []
    for i in range(n):
        g = base[:, n - i:n - i + w] + rng.normal(0.0, 2.0, (h, w))
        y0, x0 = (h // 2 + 2 * i) % max(h - 12, 1), (w // 3 + 3 * i) % max(w - 12, 1)
        g[y0:y0 + 12, x0:x0 + 12] = 240.0
        frames.append((np.clip(g, 0, 255).astype(np.uint8), FrameMotion(1.0, 0.0)))
    return frames


_CYCLES_CACHE: dict[tuple, int] = {}


def rtl_cycles_per_frame(mode: str, params: Mapping[str, object], shape: tuple[int, int],
                         defines: tuple[str, ...], n: int) -> int:
    """The RTL core's largest cycle count over ``n`` synthetic frames (``calibration_frames``) of ``shape`` after
    the init frame, in the scheme ``mode``; builds the core if the cache lacks it. Cached per process."""
    key = (mode, tuple(sorted((k, repr(v)) for k, v in params.items())), shape, defines, n)
    if key not in _CYCLES_CACHE:
        from rtl_bridge.detector import RtlDetector

        det = RtlDetector(mode=mode, defines=defines, **{k: v for k, v in params.items()
                                                          if k not in ("trace_frames", "trace_dir", "trace_format")})
        try:
            cycles = [det.process(g, m).stats.cycles for g, m in calibration_frames(shape, n)]
        finally:
            det.close()
        _CYCLES_CACHE[key] = int(max(cycles[1:]))
    return _CYCLES_CACHE[key]


def measured_frame_time_s(detector: str, params: Mapping[str, object], shape: tuple[int, int], n: int) -> float:
    """Median processing time per frame (s, wall clock, this machine) of ``detector`` over the synthetic frames
    after the first two (the init frame and numba's first call)."""
    det = make_detector(detector, **dict(params))
    try:
        times = []
        for g, m in calibration_frames(shape, n):
            t0 = time.perf_counter()
            det.process(g, m)
            times.append(time.perf_counter() - t0)
    finally:
        closer = getattr(det, "close", None)
        if callable(closer):
            closer()
    return float(statistics.median(times[2:]))


def resolve_latency(detector: str, config: CompareConfig, scenario: Scenario) -> Latency:
    """The command delay ``detector`` flies with on ``scenario`` (module docstring)."""
    cam = scenario.ego.camera
    period_s = 1.0 / cam.rate_hz
    shape = (cam.height_px, cam.width_px)

    def done(latency_s: float, source: str, detail: str) -> Latency:
        frames = LoopConfig(latency_s=latency_s).delay_frames(period_s)
        return Latency(detector, float(latency_s), source, detail, frames)

    if detector in config.latency_s:
        return done(float(config.latency_s[detector]), "configured", "--latency-s")
    if config.latency is LatencyMode.NONE:
        return done(0.0, "none", "no command delay (--latency none)")
    mode = RTL_MODE.get(detector) or FIXED_MODE.get(detector)
    if mode is not None:
        params = {k: v for k, v in config.params_of(detector).items() if k != "defines"}
        defines = tuple(config.rtl_defines) if detector in RTL_MODE else ()
        cycles = rtl_cycles_per_frame(mode, params, shape, defines, config.calibration_frames)
        latency_s = cycles / (config.clock_mhz * 1e6)
        whose = "its" if detector in RTL_MODE else f"the core it models ({_RTL_OF_MODE[mode]})"
        return done(latency_s, "cycles", f"{whose} {cycles} cycles per {shape[1]}x{shape[0]} frame at "
                                         f"{config.clock_mhz:g} MHz")
    t_s = measured_frame_time_s(detector, config.params_of(detector), shape, config.calibration_frames)
    return done(t_s, "measured", f"median processing time per {shape[1]}x{shape[0]} frame on this machine")


# ------------------------------------------------------------------------------------------------ recording
class FrameRecorder:
    """A ``LoopRunner`` frame callback: keeps each frame's mask (bit-packed), boxes, cycle count and decision
    inputs, a BLAKE2 hash of the gray image, and appends the raw gray image (H·W bytes) to ``frames_path``."""

    def __init__(self, frames_path: Path):
        self.frames_path = frames_path
        frames_path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(frames_path, "wb")
        self.masks: list[np.ndarray] = []
        self.hashes: list[bytes] = []
        self.cycles: list[int] = []
        self.shape: tuple[int, int] | None = None

    def __call__(self, frame: LoopFrame) -> None:
        gray = np.ascontiguousarray(frame.step.frame.gray)
        self.shape = gray.shape
        self._file.write(gray.tobytes())
        self.hashes.append(hashlib.blake2b(gray.tobytes(), digest_size=16).digest())
        self.masks.append(np.packbits(np.asarray(frame.detections.mask, bool)))
        self.cycles.append(int(frame.detections.stats.cycles or 0))

    def close(self) -> None:
        self._file.close()


@dataclass(frozen=True)
class RunRecord:
    """One detector's closed-loop run of a case. ``masks``: (n, ceil(H·W/8)) uint8, bit-packed. ``hashes``: per
    frame, the gray image's hash. ``cycles``: (n,) int64, the RTL's clocks per frame (0 for software).
    ``frames_path``: raw gray frames (n · H · W bytes), removed after the comparison unless kept."""

    detector: str
    metrics: RunMetrics
    timing: RunTiming
    latency: Latency
    trace: tuple[LoopFrame, ...]
    shape: tuple[int, int]
    masks: np.ndarray
    hashes: tuple[bytes, ...]
    cycles: np.ndarray
    frames_path: Path
    trace_files: tuple[Path, ...] = ()

    @property
    def n_frames(self) -> int:
        return len(self.trace)

    def mask(self, i: int) -> np.ndarray:
        """Frame ``i``'s mask, (H, W) bool."""
        h, w = self.shape
        return np.unpackbits(self.masks[i], count=h * w).reshape(h, w).astype(bool)

    def gray(self, i: int) -> np.ndarray:
        """Frame ``i``'s gray image, (H, W) uint8 (read from ``frames_path``)."""
        h, w = self.shape
        with open(self.frames_path, "rb") as f:
            f.seek(i * h * w)
            return np.frombuffer(f.read(h * w), np.uint8).reshape(h, w).copy()

    @property
    def loop_fps(self) -> float:
        """Closed-loop frames per wall second (simulator, detector, tracker, policy, monitor)."""
        return self.n_frames / self.timing.wall_s if self.timing.wall_s > 0 else math.inf

    @property
    def detector_fps(self) -> float:
        """Frames per second of the detector's own processing (through the bridge for the RTL)."""
        return self.n_frames / self.timing.detector_s if self.timing.detector_s > 0 else math.inf

    def cycles_stats(self) -> tuple[int, int] | None:
        """(median, max) cycles per frame after the init frame, None for software."""
        c = self.cycles[1:]
        if c.size == 0 or not c.any():
            return None
        return int(np.median(c)), int(c.max())


def _same_command(a: VelocityCommand | None, b: VelocityCommand | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return bool(np.array_equal(a.velocity_mps, b.velocity_mps) and a.yaw_rate_radps == b.yaw_rate_radps)


def _metrics_core(m: RunMetrics) -> dict:
    """The metrics without what names the run (detector and its parameters, latency, code version)."""
    d = m.to_json()
    d.pop("run", None)
    return d


# ------------------------------------------------------------------------------------------------ pair diffs
@dataclass(frozen=True)
class PairDiff:
    """Two detectors' runs of one case, frame by frame (over the frames both flew).

    ``diff_px`` (n,): mask pixels set in one mask only; ``iou`` (n,): |A∧B| / |A∨B| (1 when both are empty);
    ``box_diff`` (n,): boxes in one list and not the other; ``same_input`` (n,) bool: both were fed the same
    gray image. ``first_*``: the first frame index where that differs, None if never. ``divergence``: the first
    frame whose decisions differ. ``box_offset_px``: over frames with the same input and differing boxes, the
    mean distance between the centres of each box of A and the nearest box of B (px; None if none).
    ``metrics_identical``: the DAA and detection metrics are identical (RunMetrics without the run's names).
    """

    a: str
    b: str
    kind: PairKind
    diff_px: np.ndarray
    iou: np.ndarray
    box_diff: np.ndarray
    same_input: np.ndarray
    first_mask_diff: int | None
    first_box_diff: int | None
    first_input_diff: int | None
    divergence: int | None
    box_offset_px: float | None
    metrics_identical: bool
    outcome_a: str
    outcome_b: str

    @property
    def n_frames(self) -> int:
        return int(self.diff_px.size)

    @property
    def same_input_frames(self) -> int:
        return int(self.same_input.sum())

    @property
    def diff_px_same_input(self) -> int:
        """Differing pixels summed over the frames with the same input."""
        return int(self.diff_px[self.same_input].sum())

    @property
    def frames_differing_same_input(self) -> int:
        return int(np.count_nonzero(self.diff_px[self.same_input]))

    @property
    def mean_iou_same_input(self) -> float:
        return float(self.iou[self.same_input].mean()) if self.same_input.any() else math.nan

    @property
    def min_iou_same_input(self) -> float:
        return float(self.iou[self.same_input].min()) if self.same_input.any() else math.nan

    @property
    def identical(self) -> bool:
        """No differing pixel, box or decision over every frame, the same input throughout, identical metrics."""
        return (self.first_mask_diff is None and self.first_box_diff is None and self.divergence is None
                and self.first_input_diff is None and self.metrics_identical)

    def to_json(self) -> dict:
        return {
            "a": self.a, "b": self.b, "kind": self.kind.value, "frames": self.n_frames,
            "same_input_frames": self.same_input_frames, "diff_px_same_input": self.diff_px_same_input,
            "diff_px_all": int(self.diff_px.sum()), "frames_differing_same_input": self.frames_differing_same_input,
            "mean_iou_same_input": _num(self.mean_iou_same_input), "min_iou_same_input": _num(self.min_iou_same_input),
            "first_mask_diff": self.first_mask_diff, "first_box_diff": self.first_box_diff,
            "first_input_diff": self.first_input_diff, "divergence": self.divergence,
            "box_offset_px": _num(self.box_offset_px), "metrics_identical": self.metrics_identical,
            "identical": self.identical, "outcome_a": self.outcome_a, "outcome_b": self.outcome_b,
            "diff_px": self.diff_px.tolist(), "iou": [round(float(x), 6) for x in self.iou],
        }  # fmt: skip


def _num(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def mask_diff(a: np.ndarray, b: np.ndarray) -> tuple[int, float]:
    """(differing pixels, IoU) of two bit-packed masks of the same length (IoU 1 when both are empty)."""
    x = np.unpackbits(np.bitwise_xor(a, b)).sum(dtype=np.int64)
    union = np.unpackbits(np.bitwise_or(a, b)).sum(dtype=np.int64)
    inter = union - x
    return int(x), (float(inter) / float(union) if union else 1.0)


def _box_centre(b: Box) -> tuple[float, float]:
    return (b.x0 + b.x1) / 2.0, (b.y0 + b.y1) / 2.0


def _first(flags: np.ndarray) -> int | None:
    idx = np.flatnonzero(flags)
    return int(idx[0]) if idx.size else None


def pair_diff(ra: RunRecord, rb: RunRecord) -> PairDiff:
    """Compare two runs of one case frame by frame (``PairDiff``)."""
    n = min(ra.n_frames, rb.n_frames)
    diff = np.zeros(n, np.int64)
    iou = np.ones(n)
    box_diff = np.zeros(n, np.int64)
    same_input = np.zeros(n, bool)
    decision_diff = np.zeros(n, bool)
    offsets: list[float] = []
    for i in range(n):
        diff[i], iou[i] = mask_diff(ra.masks[i], rb.masks[i])
        ba, bb = ra.trace[i].detections.boxes, rb.trace[i].detections.boxes
        box_diff[i] = len(set(ba) ^ set(bb))
        same_input[i] = ra.hashes[i] == rb.hashes[i]
        decision_diff[i] = not _same_command(ra.trace[i].decision, rb.trace[i].decision)
        if box_diff[i] and same_input[i] and ba and bb:
            cb = np.array([_box_centre(b) for b in bb])
            for b in ba:
                offsets.append(float(np.min(np.hypot(*(cb - np.array(_box_centre(b))).T))))
    return PairDiff(
        a=ra.detector, b=rb.detector, kind=pair_kind(ra.detector, rb.detector), diff_px=diff, iou=iou,
        box_diff=box_diff, same_input=same_input, first_mask_diff=_first(diff > 0), first_box_diff=_first(box_diff > 0),
        first_input_diff=_first(~same_input), divergence=_first(decision_diff),
        box_offset_px=float(np.mean(offsets)) if offsets else None,
        metrics_identical=ra.n_frames == rb.n_frames and _metrics_core(ra.metrics) == _metrics_core(rb.metrics),
        outcome_a=ra.metrics.outcome.value, outcome_b=rb.metrics.outcome.value,
    )  # fmt: skip


# ------------------------------------------------------------------------------------------------ attribution
@dataclass(frozen=True)
class AttributionStep:
    """One replay of the float run's frames: the float model with ``quantised`` quantities as the core has them
    (or the fixed model itself), scored against the float run's masks and against the fixed model's replay.
    ``diff_px_*``: differing mask pixels summed over the frames; ``mean_iou_*``: mean mask IoU per frame."""

    label: str
    quantised: str
    diff_px_vs_float: int
    mean_iou_vs_float: float
    diff_px_vs_fixed: int
    mean_iou_vs_fixed: float


@dataclass(frozen=True)
class Attribution:
    """Where a float/fixed pair's differences come from (module docstring): ``steps`` on the float run's
    ``frames`` frames. ``registers``: each quantised parameter as (float value, value of its register)."""

    float_detector: str
    fixed_detector: str
    frames: int
    steps: tuple[AttributionStep, ...]
    registers: Mapping[str, tuple[float, float]]

    def to_json(self) -> dict:
        return {"float": self.float_detector, "fixed": self.fixed_detector, "frames": self.frames,
                "registers": {k: list(v) for k, v in self.registers.items()},
                "steps": [dataclasses.asdict(s) for s in self.steps]}


def quantised_params(params: GmmParams) -> tuple[GmmParams, dict[str, tuple[float, float]]]:
    """``params`` with every register quantity replaced by the value its register holds (CoreRegisters), and the
    table {name: (float value, register value)}."""
    r = CoreRegisters.from_params(params)
    q = dataclasses.replace(params, alpha_w=r.alpha_w_q15 / 32768, w0=r.w0_q15 / 32768, s0_sq=r.s0_q4 / 16,
                            min_var=r.min_var_q4 / 16, d=math.sqrt(r.d2_q4 / 16), t=r.t_q8 / 256)
    table = {name: (float(getattr(params, name)), float(getattr(q, name)))
             for name in ("alpha_w", "w0", "t", "d", "s0_sq", "min_var")}
    return q, table


def core_motion(motion: FrameMotion | None, quantise: bool) -> FrameMotion | None:
    """The motion as the core receives it: the global shift (dx, dy) alone (no homography: the core has no
    per-pixel compensation), with ``quantise`` in 1/256 px as its dx, dy registers hold it (round half up)."""
    if motion is None:
        return None
    dx, dy = motion.dx_px, motion.dy_px
    if quantise:
        dx, dy = quantise_motion(dx) / MOTION_Q, quantise_motion(dy) / MOTION_Q
    return FrameMotion(dx, dy)


def attribute(float_run: RunRecord, fixed_detector: str, float_params: Mapping[str, object],
              fixed_params: Mapping[str, object], progress: Callable[[int], None] | None = None) -> Attribution:
    """Replay ``float_run``'s frames and motion estimates open loop (``Attribution``): the fixed model, then the
    float model with the parameters quantised, with the motion reduced to the global shift, with the shift in
    1/256 px, and with all of these. ``progress(replayed frames)`` after each frame (5 × frames in all)."""
    gp = GmmParams.from_kwargs(**dict(float_params))
    qp, table = quantised_params(gp)
    n = float_run.n_frames
    motions = [f.motion for f in float_run.trace]
    as_flown = dict(float_params)
    variants = [
        ("float, parameters quantised", "α_w, w0, T, D², s0², min_var as their registers hold them",
         dataclasses.asdict(qp), lambda m: m),
        ("float, global shift only", "motion: the global (dx, dy) alone, no per-pixel homography (the core's input)",
         as_flown, lambda m: core_motion(m, False)),
        ("float, global shift in 1/256 px", "motion: (dx, dy) in 1/256 px (the interpolation weights f in Q.8, the "
         "carried remainder in Q.8)", as_flown, lambda m: core_motion(m, True)),
        ("float, all of the above", "parameters and motion as the core has them", dataclasses.asdict(qp),
         lambda m: core_motion(m, True)),
    ]
    fixed = make_detector(fixed_detector, **dict(fixed_params))
    fixed_masks = []
    fx_diff, fx_iou = 0, []
    done = 0
    for i in range(n):
        m = np.packbits(fixed.process(float_run.gray(i), motions[i]).mask)
        fixed_masks.append(m)
        d, u = mask_diff(m, float_run.masks[i])
        fx_diff += d
        fx_iou.append(u)
        done += 1
        if progress:
            progress(done)
    steps = [AttributionStep("float (as flown)", "nothing", 0, 1.0, fx_diff, float(np.mean(fx_iou)))]
    for label, what, params, motion_of in variants:
        det = make_detector(float_run.detector, **params)
        dv = df = 0
        iv, ifx = [], []
        for i in range(n):
            m = np.packbits(det.process(float_run.gray(i), motion_of(motions[i])).mask)
            d, u = mask_diff(m, float_run.masks[i])
            dv += d
            iv.append(u)
            d, u = mask_diff(m, fixed_masks[i])
            df += d
            ifx.append(u)
            done += 1
            if progress:
                progress(done)
        steps.append(AttributionStep(label, what, dv, float(np.mean(iv)), df, float(np.mean(ifx))))
    steps.append(AttributionStep(f"{fixed_detector} (fixed point)", "everything: the above and the state words "
                                 "(w Q1.15, m Q8.8, s² Q12.4) with each product's rounding", fx_diff,
                                 float(np.mean(fx_iou)), 0, 1.0))
    return Attribution(float_run.detector, fixed_detector, n, tuple(steps), table)


# ------------------------------------------------------------------------------------------------ cases
@dataclass(frozen=True)
class CaseResult:
    """One (scenario, seed): every detector's run, every pair's diff, the float/fixed attributions, the images
    saved around divergences, the RTL waveforms. ``out``: the case's folder."""

    scenario: Scenario
    seed: int
    out: Path
    runs: Mapping[str, RunRecord]
    pairs: tuple[PairDiff, ...]
    attributions: tuple[Attribution, ...]
    images: Mapping[str, tuple[Path, ...]]

    @property
    def name(self) -> str:
        return f"{self.scenario.name}_seed{self.seed}"


def case_dir_name(scenario: Scenario, seed: int) -> str:
    return f"{scenario.name}_seed{seed}"


def _detector_params(detector: str, config: CompareConfig, case_out: Path) -> dict[str, object]:
    params = config.params_of(detector)
    if detector in RTL_MODE:
        if config.rtl_defines:
            params["defines"] = tuple(config.rtl_defines)
        if config.trace_frames is not None:
            a, b = config.trace_frames
            params.update(trace_frames=tuple(range(a, b + 1)), trace_dir=str(case_out / "traces"),
                          trace_format=config.trace_format)
    return params


def fly(scenario: Scenario, seed: int | None, detector: str, config: CompareConfig, case_out: Path,
        progress: bool = True) -> RunRecord:
    """One detector's closed-loop run of the case, recorded (``RunRecord``); writes ``<detector>/metrics.json``."""
    from detector.progress import progress_bar
    from sim.loop.policies import make_policy

    latency = resolve_latency(detector, config, scenario)
    params = _detector_params(detector, config, case_out)
    loop_config = LoopConfig(detector=detector, detector_params=params, policy=config.policy,
                             latency_s=latency.latency_s)
    recorder = FrameRecorder(case_out / "_frames" / f"{detector}.u8")
    try:
        with LoopRunner(scenario, loop_config, seconds=config.seconds, seed=seed,
                        frame_callbacks=(recorder,)) as runner:
            with progress_bar(runner.n_frames, f"{scenario.name} {detector}", enabled=progress) as bar:
                result = runner.run(make_policy(config.policy), progress=lambda done: bar.update(done - bar.n))
            trace_files = tuple(Path(p) for p in getattr(runner.detector, "trace_files", ()))
    finally:
        recorder.close()
    run_dir = case_out / detector
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "metrics.json").write_text(json.dumps(result.metrics.to_json(), indent=2, sort_keys=True) + "\n")
    assert recorder.shape is not None
    return RunRecord(detector, result.metrics, result.timing, latency, result.trace, recorder.shape,
                     np.stack(recorder.masks), tuple(recorder.hashes), np.asarray(recorder.cycles, np.int64),
                     recorder.frames_path, trace_files)


def compare_case(scenario: Scenario, seed: int | None, config: CompareConfig, out: Path,
                 progress: bool = True) -> CaseResult:
    """Fly every detector of ``config`` on (scenario, seed), compare every pair, attribute the float/fixed pairs,
    save the frames around each divergence; the case's files go to ``out / case_dir_name(...)``."""
    from detector.progress import progress_bar
    from sim.compare.report import save_pair_images

    seed = int(scenario.seed if seed is None else seed)
    case_out = out / case_dir_name(scenario, seed)
    case_out.mkdir(parents=True, exist_ok=True)
    runs = {d: fly(scenario, seed, d, config, case_out, progress) for d in config.detectors}
    pairs = tuple(pair_diff(runs[a], runs[b]) for a, b in itertools.combinations(config.detectors, 2))
    attributions = []
    if config.attribution:
        for p in pairs:
            if p.kind is PairKind.QUANTISATION:
                flt, fix = (p.a, p.b) if p.a in FLOAT_MODE else (p.b, p.a)
                n = runs[flt].n_frames
                with progress_bar(5 * n, f"{scenario.name} attribution {flt}/{fix}", enabled=progress) as bar:
                    attributions.append(attribute(runs[flt], fix, config.params_of(flt), config.params_of(fix),
                                                  progress=lambda done, bar=bar: bar.update(done - bar.n)))
    images = {}
    if config.images:
        for p in pairs:
            saved = save_pair_images(p, runs[p.a], runs[p.b], case_out / "frames")
            if saved:
                images[f"{p.a} vs {p.b}"] = saved
    if not config.keep_frames:
        shutil.rmtree(case_out / "_frames", ignore_errors=True)
    return CaseResult(scenario, seed, case_out, runs, pairs, tuple(attributions), images)


def compare_cases(cases: Sequence[tuple[Scenario, int | None]], config: CompareConfig, out: Path, *,
                  progress: bool = True, on_case: Callable[[CaseResult], None] | None = None) -> list[CaseResult]:
    """``compare_case`` for every (scenario, seed) in ``cases`` (seed None: the scenario's own), in order;
    ``on_case(result)`` after each (the suite lines, the report so far)."""
    results = []
    for scenario, seed in cases:
        result = compare_case(scenario, seed, config, out, progress)
        results.append(result)
        if on_case is not None:
            on_case(result)
    return results
