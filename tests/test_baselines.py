"""Baselines: MOG2 (no compensation), HOMO (homography-warped GMM) and the oracle."""

from __future__ import annotations

import numpy as np
import pytest

from detector.base import make_detector
from detector.baselines import HomographyGmmDetector, Mog2Detector, OracleDetector
from detector.evaluation import SyntheticConfig, evaluate_sequences, sequence_from_frames, synthetic_sequence
from detector.types import FrameMotion


def test_registry_builds_baselines():
    assert isinstance(make_detector("mog2"), Mog2Detector)
    assert isinstance(make_detector("homo"), HomographyGmmDetector)
    assert isinstance(make_detector("oracle"), OracleDetector)


def test_homography_recovers_translation_and_homo_beats_mog2_on_moving_camera():
    frames = synthetic_sequence(SyntheticConfig(n_frames=40, seed=8))
    det = HomographyGmmDetector()
    for f in frames[:6]:
        det.process(f, None)
        if f.index > 0:
            # the homography maps previous → current pixels: its translation is the background motion
            h = det.last_homography / det.last_homography[2, 2]
            assert h[0, 2] == pytest.approx(f.true_motion.dx_px, abs=0.15)
            assert h[1, 2] == pytest.approx(f.true_motion.dy_px, abs=0.15)
    ev = evaluate_sequences([sequence_from_frames("syn", frames, [f.true_motion for f in frames])],
                            ["homo", "mog2", "gmm"], warmup_frames=10)
    f = {n: ev.pooled(n).f_measure for n in ev.detectors}
    assert f["homo"] > 0.6 and f["homo"] > 2 * f["mog2"] and f["homo"] > 3 * f["gmm"], f


def test_mog2_detects_on_static_camera_and_validates_input():
    frames = synthetic_sequence(SyntheticConfig(n_frames=40, amp_x_px=0, amp_y_px=0, drift_x_px=0, drift_y_px=0,
                                                seed=9))
    ev = evaluate_sequences([sequence_from_frames("s", frames, [FrameMotion(0, 0)] * len(frames))], ["mog2"],
                            warmup_frames=10)
    assert ev.pooled("mog2").f_measure > 0.6
    det = Mog2Detector()
    with pytest.raises(ValueError, match="uint8"):
        det.process(np.zeros((4, 4), np.int16), None)
    with pytest.raises(ValueError, match="expected history"):
        Mog2Detector(history=0)


def test_oracle_returns_ground_truth_and_refuses_bare_images():
    frames = synthetic_sequence(SyntheticConfig(n_frames=6, seed=1))
    det = OracleDetector()
    out = det.process(frames[5], None)
    np.testing.assert_array_equal(out.mask, frames[5].instance_ids > 0)
    assert sorted(out.boxes, key=lambda b: (b.x0, b.y0)) == sorted((o.box for o in frames[5].objects),
                                                                    key=lambda b: (b.x0, b.y0))
    with pytest.raises(ValueError, match="expected ground truth"):
        det.process(frames[5].gray, None)
