"""Scoring: pooled pixel precision / recall / F (eqs. 18–20), object-level detection, false alarms, motion RMS."""

from __future__ import annotations

import math

import numpy as np
import pytest

from detector.scoring import DetectionScorer, PixelScore, motion_error, pool_scores
from detector.types import Box, CameraFrame, Detections, FrameMotion, GroundTruthObject, IntruderKind


def _frame(index, ids, objects=()):
    return CameraFrame(index=index, t_s=index / 30, gray=np.zeros(ids.shape, np.uint8), instance_ids=ids,
                       objects=tuple(objects))


def _obj(oid, box, rng=100.0):
    return GroundTruthObject(oid, IntruderKind.UAV, box, rng, ((box.x0 + box.x1) / 2, (box.y0 + box.y1) / 2),
                             box.area_px)


def test_pixel_scores_eqs_18_to_20():
    s = PixelScore(tp=30, fp=10, fn=20)
    assert s.precision == pytest.approx(0.75) and s.recall == pytest.approx(0.6)
    assert s.f_measure == pytest.approx(2 * 0.75 * 0.6 / 1.35)
    assert PixelScore(0, 0, 5).f_measure == 0.0


def test_scorer_pools_counts_after_warmup_and_scores_objects():
    ids = np.zeros((20, 20), np.int32)
    ids[2:6, 2:6] = 1  # 16 px object 1
    gt = [_obj(1, Box(2, 2, 5, 5, 16), rng=80.0), _obj(2, Box(14, 14, 15, 15, 4), rng=120.0)]
    ids[14:16, 14:16] = 2
    sc = DetectionScorer(warmup_frames=2)
    empty = Detections(np.zeros((20, 20), bool), ())
    mask = np.zeros((20, 20), bool)
    mask[3:7, 3:7] = True  # 9 TP, 7 FP for object 1
    mask[10, 0:3] = True  # 3 FP
    det = Detections(mask, (Box(3, 3, 6, 6, 16), Box(0, 10, 2, 10, 3)))
    sc.add(_frame(0, ids, gt), det)  # warm-up: ignored
    sc.add(_frame(1, ids, gt), det)  # warm-up: ignored
    sc.add(_frame(2, ids, gt), empty)
    sc.add(_frame(3, ids, gt), det)
    sc.add(_frame(4, ids, gt), det)
    r = sc.result()
    assert r.frames_scored == 3
    assert (r.pixels.tp, r.pixels.fp, r.pixels.fn) == (18, 20, 3 * 20 - 18)
    assert r.object_frames_visible == 6 and r.object_frames_detected == 2
    assert r.object_detection_rate == pytest.approx(2 / 6)
    assert r.false_alarm_boxes == 2 and r.false_alarms_per_frame == pytest.approx(2 / 3)
    o1, o2 = r.objects
    assert (o1.object_id, o1.first_detection_frame, o1.first_detection_range_m, o1.frames_detected) == (1, 3, 80.0, 2)
    assert o2.first_detection_frame == -1 and math.isnan(o2.first_detection_range_m)
    pooled = pool_scores([r, r])
    assert pooled.pixels.tp == 36 and pooled.frames_scored == 6 and pooled.f_measure == pytest.approx(r.f_measure)


def test_motion_rms_skips_first_frame():
    est = [FrameMotion(5, 5), FrameMotion(1.0, 2.0), FrameMotion(-1.0, 0.0)]
    true = [FrameMotion(0, 0), FrameMotion(1.5, 2.0), FrameMotion(-1.0, 1.0)]
    e = motion_error(est, true)
    assert e.frames == 2
    assert e.rms_dx_px == pytest.approx(math.sqrt(0.25 / 2)) and e.rms_dy_px == pytest.approx(math.sqrt(1 / 2))
    assert e.rms_px == pytest.approx(math.sqrt(1.25 / 2))


def test_scores_are_frozen():
    s = PixelScore(1, 2, 3)
    with pytest.raises(AttributeError):
        s.tp = 5


def test_agreement_compares_masks_and_boxes_frame_by_frame():
    from detector.evaluation import (
        MotionSource,
        SyntheticConfig,
        evaluate_sequences,
        sequence_from_frames,
        synthetic_sequence,
    )

    static = synthetic_sequence(SyntheticConfig(width_px=96, height_px=72, n_frames=12, amp_x_px=0.0, amp_y_px=0.0,
                                                drift_x_px=0.0, drift_y_px=0.0, seed=2))
    moving = synthetic_sequence(SyntheticConfig(width_px=96, height_px=72, n_frames=12, seed=2))
    zero = [FrameMotion(0.0, 0.0)] * 12
    # sw-carry with zero motion never shifts: identical to gmm, every frame
    ev = evaluate_sequences([sequence_from_frames("s", static, zero)], ["gmm", "sw-carry"], warmup_frames=2,
                            pairs=[("gmm", "sw-carry")])
    a = ev.agreement["gmm~sw-carry"]
    assert (a.differing_pixels, a.differing_boxes, a.frames, a.frames_identical) == (0, 0, 12, 12)
    ev = evaluate_sequences([sequence_from_frames("m", moving, [f.true_motion for f in moving])],
                            ["gmm", "sw-carry"], MotionSource.TRUTH, warmup_frames=2, pairs=[("gmm", "sw-carry")])
    a = ev.agreement["gmm~sw-carry"]
    assert a.differing_pixels > 100 and a.frames_identical < 12
    with pytest.raises(ValueError, match="expected both among"):
        evaluate_sequences([sequence_from_frames("s", static, zero)], ["gmm"], pairs=[("gmm", "rtl")])
