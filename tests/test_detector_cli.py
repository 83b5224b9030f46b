"""``uavtb detect`` / ``uavtb eval`` on a small recording written with detector.recording's writer."""

from __future__ import annotations

import json

import numpy as np
import pytest

from detector.evaluation import SyntheticConfig, synthetic_sequence
from detector.recording import RecordingWriter
from detector.types import ImuSample
from sim.cli import main

G = 9.80665


def _write_recording(path, moving: bool, n_frames: int = 24):
    cfg = SyntheticConfig(width_px=96, height_px=72, n_frames=n_frames, objects=2, object_size_px=7, seed=3)
    if not moving:
        cfg = SyntheticConfig(width_px=96, height_px=72, n_frames=n_frames, objects=2, object_size_px=7, seed=3,
                              amp_x_px=0.0, amp_y_px=0.0, drift_x_px=0.0, drift_y_px=0.0)
    frames = synthetic_sequence(cfg)
    with RecordingWriter(path, frames[0].intrinsics, camera_rate_hz=30.0, imu_rate_hz=500.0,
                         scenario_name="synthetic_moving" if moving else "synthetic_static") as w:
        t_imu = 0.0
        for f in frames:
            imu = []
            while t_imu <= f.t_s + 1e-12:  # a level vehicle at rest: zero rates, gravity on +z
                imu.append(ImuSample(t_imu, np.zeros(3), np.array([0.0, 0.0, G])))
                t_imu += 1.0 / 500.0
            w.write_frame(f, imu)
    return path


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    base = tmp_path_factory.mktemp("recs")
    return _write_recording(base / "moving", True), _write_recording(base / "static", False)


def test_eval_prints_tables_and_writes_json(recordings, tmp_path, capsys):
    moving, static = recordings
    out_json = tmp_path / "eval.json"
    code = main(["eval", str(moving), str(static), "--detectors", "sw,sw-carry,gmm,mog2,homo,oracle",
                 "--motion", "truth", "--warmup", "5", "--json", str(out_json)])
    assert code == 0
    text = capsys.readouterr().out
    assert "### synthetic_moving" in text and "### synthetic_static" in text and "### pooled" in text
    assert "oracle (ORACLE: ground truth)" in text
    data = json.loads(out_json.read_text())
    for name in ("sw", "sw-carry", "gmm", "mog2", "homo", "oracle"):
        d = data["detectors"][name]
        assert {"precision", "recall", "f_measure", "ego_motion_rms_px", "fps"} <= set(d)
        assert 0.0 <= d["f_measure"] <= 1.0 and d["fps"] > 0
    assert data["detectors"]["oracle"]["oracle"] is True
    assert set(data["recordings"]) == {"synthetic_moving", "synthetic_static"}
    # the IMU says "no rotation" while the synthetic background moves: the estimator's error is the true motion
    assert data["ego_motion"]["recordings"]["synthetic_moving"]["rms_px"] > 1.0
    assert data["ego_motion"]["recordings"]["synthetic_static"]["rms_px"] < 0.05
    assert data["recordings"]["synthetic_moving"]["sw-carry"]["f_measure"] > data["recordings"][
        "synthetic_moving"]["gmm"]["f_measure"]


def test_detect_writes_masks_boxes_and_video(recordings, tmp_path, capsys):
    _moving, static = recordings
    out = tmp_path / "det"
    assert main(["detect", str(static), "--detector", "sw", "--out", str(out)]) == 0
    masks = sorted((out / "masks").glob("*.png"))
    assert len(masks) == 24
    rows = (out / "boxes.csv").read_text().splitlines()
    assert rows[0] == "frame,t_s,x0,y0,x1,y1,area_px" and len(rows) > 10
    assert (out / "detections.mp4").stat().st_size > 1000
    assert "sw on synthetic_static" in capsys.readouterr().out


def test_unknown_detector_is_rejected(recordings, capsys):
    with pytest.raises(SystemExit) as e:
        main(["eval", str(recordings[0]), "--detectors", "sw,nope"])
    assert e.value.code == 2
    assert "expected a comma-separated list" in capsys.readouterr().err


@pytest.mark.parametrize("breakage", ["no_meta", "bad_imu", "missing_frame"])
def test_malformed_recording_gives_one_clear_message(recordings, tmp_path, capsys, breakage):
    import shutil

    rec = tmp_path / "broken"
    shutil.copytree(recordings[1], rec)
    if breakage == "no_meta":
        (rec / "meta.json").unlink()
    elif breakage == "bad_imu":
        (rec / "imu.csv").write_text("t_s,gyro_x_radps\n0.0,abc\n")
    else:
        (rec / "frames" / "000003.png").unlink()
    code = main(["eval", str(rec), "--detectors", "sw"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("uavtb: error: ") and len(err.strip().splitlines()) == 1, err
    assert str(rec) in err
