"""Detection scoring: pooled pixel precision / recall / F-measure (eqs. 18–20), object-level detection, false alarms
and the ego-motion estimator's error.

* Pixels: TP, FP, FN of the detector's final mask against the ground-truth instance mask (instance id > 0), summed
  ("pooled") over every scored frame; frames before ``warmup_frames`` (the model is still learning) and frames
  without a ground-truth mask are not scored.
* Objects: a ground-truth object counts as detected in a frame when at least one detection box overlaps its box.
  Per object: frames visible, frames detected, the first frame it was detected in and its range then.
* False alarms: detection boxes that overlap no ground-truth box, per scored frame.
* Ego-motion: RMS over frames (after the first) of estimated minus true background shift, pixels, per axis and
  of the error vector's length.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from detector.types import CameraFrame, Detections, FrameMotion


def _ratio(num: float, den: float) -> float:
    return float(num / den) if den > 0 else 0.0


@dataclass(frozen=True)
class PixelScore:
    """Pooled pixel counts and eqs. 18–20. An empty denominator gives 0 (no detections: precision 0)."""

    tp: int
    fp: int
    fn: int

    @property
    def precision(self) -> float:
        return _ratio(self.tp, self.tp + self.fp)

    @property
    def recall(self) -> float:
        return _ratio(self.tp, self.tp + self.fn)

    @property
    def f_measure(self) -> float:
        p, r = self.precision, self.recall
        return _ratio(2 * p * r, p + r)

    def __add__(self, other: PixelScore) -> PixelScore:
        return PixelScore(self.tp + other.tp, self.fp + other.fp, self.fn + other.fn)


@dataclass(frozen=True)
class ObjectScore:
    """One ground-truth object over the scored frames. ``first_detection_frame`` = -1 (and range NaN) if never."""

    object_id: int
    frames_visible: int
    frames_detected: int
    first_detection_frame: int
    first_detection_range_m: float

    @property
    def detection_rate(self) -> float:
        return _ratio(self.frames_detected, self.frames_visible)


@dataclass(frozen=True)
class MotionError:
    """Ego-motion error over ``frames`` frames: RMS of dx and dy errors and of the error vector length, pixels."""

    frames: int
    sum_sq_dx_px2: float
    sum_sq_dy_px2: float

    @property
    def rms_dx_px(self) -> float:
        return math.sqrt(self.sum_sq_dx_px2 / self.frames) if self.frames else float("nan")

    @property
    def rms_dy_px(self) -> float:
        return math.sqrt(self.sum_sq_dy_px2 / self.frames) if self.frames else float("nan")

    @property
    def rms_px(self) -> float:
        return math.sqrt((self.sum_sq_dx_px2 + self.sum_sq_dy_px2) / self.frames) if self.frames else float("nan")

    def __add__(self, other: MotionError) -> MotionError:
        return MotionError(self.frames + other.frames, self.sum_sq_dx_px2 + other.sum_sq_dx_px2,
                           self.sum_sq_dy_px2 + other.sum_sq_dy_px2)


@dataclass(frozen=True)
class DetectionScore:
    """Everything scored for one detector on one sequence (or pooled over several with ``pool_scores``)."""

    pixels: PixelScore
    frames_scored: int
    object_frames_visible: int
    object_frames_detected: int
    false_alarm_boxes: int
    objects: tuple[ObjectScore, ...] = ()
    motion: MotionError | None = None

    @property
    def precision(self) -> float:
        return self.pixels.precision

    @property
    def recall(self) -> float:
        return self.pixels.recall

    @property
    def f_measure(self) -> float:
        return self.pixels.f_measure

    @property
    def object_detection_rate(self) -> float:
        """Object-frames with an overlapping detection box / object-frames visible."""
        return _ratio(self.object_frames_detected, self.object_frames_visible)

    @property
    def false_alarms_per_frame(self) -> float:
        return _ratio(self.false_alarm_boxes, self.frames_scored)

    @property
    def ego_motion_rms_px(self) -> float | None:
        return None if self.motion is None else self.motion.rms_px


def pool_scores(scores: Sequence[DetectionScore]) -> DetectionScore:
    """Pool several sequences: counts are summed (pooled, not averaged); objects are concatenated."""
    pix = PixelScore(0, 0, 0)
    motion = None
    for s in scores:
        pix = pix + s.pixels
        if s.motion is not None:
            motion = s.motion if motion is None else motion + s.motion
    return DetectionScore(
        pixels=pix,
        frames_scored=sum(s.frames_scored for s in scores),
        object_frames_visible=sum(s.object_frames_visible for s in scores),
        object_frames_detected=sum(s.object_frames_detected for s in scores),
        false_alarm_boxes=sum(s.false_alarm_boxes for s in scores),
        objects=tuple(o for s in scores for o in s.objects),
        motion=motion,
    )


@dataclass
class _ObjectTally:
    visible: int = 0
    detected: int = 0
    first_frame: int = -1
    first_range_m: float = float("nan")


@dataclass
class DetectionScorer:
    """Accumulates a DetectionScore frame by frame: ``add(frame, detections)``, ``add_motion(...)``, ``result()``.

    ``warmup_frames``: frames with index below this are not scored (pixels, objects, false alarms); the ego-motion
    error is scored on every frame after the first.
    """

    warmup_frames: int = 0
    _pix: list[int] = field(default_factory=lambda: [0, 0, 0])
    _frames: int = 0
    _obj_vis: int = 0
    _obj_det: int = 0
    _false_alarms: int = 0
    _objects: dict[int, _ObjectTally] = field(default_factory=dict)
    _motion_n: int = 0
    _motion_sx: float = 0.0
    _motion_sy: float = 0.0
    _n_seen: int = 0

    def add(self, frame: CameraFrame, detections: Detections) -> None:
        """Score one frame (skipped during warm-up or without ground truth)."""
        position = frame.index if frame.index >= 0 else self._n_seen
        self._n_seen += 1
        if position < self.warmup_frames or frame.instance_ids is None:
            return
        gt = np.asarray(frame.instance_ids) > 0
        mask = np.asarray(detections.mask, dtype=bool)
        if mask.shape != gt.shape:
            raise ValueError(f"scoring frame {frame.index}: expected a mask of shape {gt.shape}, found {mask.shape}")
        tp = int(np.count_nonzero(mask & gt))
        self._pix[0] += tp
        self._pix[1] += int(np.count_nonzero(mask)) - tp
        self._pix[2] += int(np.count_nonzero(gt)) - tp
        self._frames += 1
        for obj in frame.objects:
            tally = self._objects.setdefault(obj.object_id, _ObjectTally())
            tally.visible += 1
            self._obj_vis += 1
            if any(b.overlaps(obj.box) for b in detections.boxes):
                tally.detected += 1
                self._obj_det += 1
                if tally.first_frame < 0:
                    tally.first_frame = frame.index
                    tally.first_range_m = float(obj.range_m)
        self._false_alarms += sum(1 for b in detections.boxes if not any(b.overlaps(o.box) for o in frame.objects))

    def add_motion(self, estimated: FrameMotion, true: FrameMotion | None, first_frame: bool = False) -> None:
        """Score one frame's motion estimate against the true shift (skipped for the first frame or without truth)."""
        if first_frame or true is None:
            return
        self._motion_n += 1
        self._motion_sx += (estimated.dx_px - true.dx_px) ** 2
        self._motion_sy += (estimated.dy_px - true.dy_px) ** 2

    def result(self) -> DetectionScore:
        objects = tuple(ObjectScore(oid, t.visible, t.detected, t.first_frame, t.first_range_m)
                        for oid, t in sorted(self._objects.items()))
        motion = MotionError(self._motion_n, self._motion_sx, self._motion_sy) if self._motion_n else None
        return DetectionScore(PixelScore(*self._pix), self._frames, self._obj_vis, self._obj_det,
                              self._false_alarms, objects, motion)


def motion_error(estimated: Iterable[FrameMotion], true: Iterable[FrameMotion | None]) -> MotionError:
    """Ego-motion error of a whole sequence (the first frame, whose motion is zero by definition, is skipped)."""
    sx = sy = 0.0
    n = 0
    for i, (e, t) in enumerate(zip(estimated, true, strict=True)):
        if i == 0 or t is None:
            continue
        sx += (e.dx_px - t.dx_px) ** 2
        sy += (e.dy_px - t.dy_px) ** 2
        n += 1
    return MotionError(n, sx, sy)
