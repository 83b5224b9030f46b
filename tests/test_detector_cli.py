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


def _write_recording(path, moving: bool, n_frames: int = 24, seed: int = 3, scenario_name: str | None = None):
    cfg = SyntheticConfig(width_px=96, height_px=72, n_frames=n_frames, objects=2, object_size_px=7, seed=seed)
    if not moving:
        cfg = SyntheticConfig(width_px=96, height_px=72, n_frames=n_frames, objects=2, object_size_px=7, seed=seed,
                              amp_x_px=0.0, amp_y_px=0.0, drift_x_px=0.0, drift_y_px=0.0)
    frames = synthetic_sequence(cfg)
    name = scenario_name or ("synthetic_moving" if moving else "synthetic_static")
    with RecordingWriter(path, frames[0].intrinsics, camera_rate_hz=30.0, imu_rate_hz=500.0,
                         scenario_name=name, seed=seed) as w:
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
    assert f"### {moving} (scenario synthetic_moving, seed 3" in text and f"### {static} (scenario synthetic_static"\
        in text and "### pooled" in text
    assert "oracle (ORACLE: ground truth)" in text
    data = json.loads(out_json.read_text())
    for name in ("sw", "sw-carry", "gmm", "mog2", "homo", "oracle"):
        d = data["detectors"][name]
        assert {"precision", "recall", "f_measure", "ego_motion_rms_px", "fps"} <= set(d)
        assert 0.0 <= d["f_measure"] <= 1.0 and d["fps"] > 0
    assert data["detectors"]["oracle"]["oracle"] is True
    assert set(data["recordings"]) == {str(moving), str(static)}
    assert data["sources"][str(moving)] == {"scenario_name": "synthetic_moving", "seed": 3}
    # the IMU says "no rotation" while the synthetic background moves: the estimator's error is the true motion
    assert data["ego_motion"]["recordings"][str(moving)]["rms_px"] > 1.0
    assert data["ego_motion"]["recordings"][str(static)]["rms_px"] < 0.05
    assert data["recordings"][str(moving)]["sw-carry"]["f_measure"] > data["recordings"][
        str(moving)]["gmm"]["f_measure"]


def test_detect_writes_masks_boxes_and_video(recordings, tmp_path, capsys):
    _moving, static = recordings
    out = tmp_path / "det"
    assert main(["detect", str(static), "--detector", "sw", "--out", str(out)]) == 0
    masks = sorted((out / "masks").glob("*.png"))
    assert len(masks) == 24
    rows = (out / "boxes.csv").read_text().splitlines()
    assert rows[0] == "frame,t_s,x0,y0,x1,y1,area_px" and len(rows) > 10
    assert (out / "detections.mp4").stat().st_size > 1000
    assert f"sw on {static} (scenario synthetic_static, seed 3)" in capsys.readouterr().out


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
    code = main(["eval", str(rec), "--detectors", "sw", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("uavtb: error: ") and len(err.strip().splitlines()) == 1, err
    assert str(rec) in err


# ------------------------------------------------------------------------------------------------ issue 10
def test_two_recordings_of_one_scenario_stay_apart_and_pool(tmp_path, capsys):
    """Results are keyed by the recording's path: two seeds of one scenario are two rows, both pooled."""
    a = _write_recording(tmp_path / "seed3", True, seed=3, scenario_name="same_scenario")
    b = _write_recording(tmp_path / "seed4", True, seed=4, scenario_name="same_scenario")
    out_json = tmp_path / "eval.json"
    assert main(["eval", str(a), str(b), "--detectors", "gmm", "--motion", "truth", "--warmup", "5",
                 "--json", str(out_json), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert f"### {a} (scenario same_scenario, seed 3" in text and f"### {b} (scenario same_scenario, seed 4" in text
    data = json.loads(out_json.read_text())
    assert set(data["recordings"]) == {str(a), str(b)}
    assert data["sources"] == {str(a): {"scenario_name": "same_scenario", "seed": 3},
                               str(b): {"scenario_name": "same_scenario", "seed": 4}}
    per = [data["recordings"][str(p)]["gmm"] for p in (a, b)]
    pooled = data["detectors"]["gmm"]
    assert per[0]["tp"] != per[1]["tp"] or per[0]["fp"] != per[1]["fp"]  # other seeds, other frames
    for k in ("tp", "fp", "fn", "frames_scored"):
        assert pooled[k] == per[0][k] + per[1][k], k


def test_the_same_recording_twice_is_one_clear_error(recordings, capsys):
    code = main(["eval", str(recordings[0]), str(recordings[0]), "--detectors", "gmm", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert f"{recordings[0]}: expected each recording once, found it 2 times" in err


@pytest.mark.parametrize("where", ["itself", "inside"])
def test_detect_refuses_an_output_folder_in_the_recording(recordings, tmp_path, capsys, where):
    import shutil

    rec = tmp_path / "rec"
    shutil.copytree(recordings[1], rec)
    before = {p.name: p.read_bytes() for p in (rec / "masks").iterdir()}
    out = rec if where == "itself" else rec / "det"
    code = main(["detect", str(rec), "--detector", "sw", "--out", str(out), "--no-video", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"uavtb: error: --out {out}: expected a folder outside the recording {rec}")
    assert {p.name: p.read_bytes() for p in (rec / "masks").iterdir()} == before  # ground truth untouched
    assert not (rec / "boxes.csv").exists() and not (rec / "det").exists()


def test_frames_per_second_exclude_the_warm_up():
    """The frames/s figure is the steady state: ``process`` time of the warm-up frames (model initialisation,
    first-use compilation) is not counted. A clock on which the first frame takes 1000 s and every later one 1 s
    must give exactly 1 frame/s per sequence and pooled."""
    from detector.evaluation import evaluate_sequences, markdown_report, sequence_from_frames

    frames = synthetic_sequence(SyntheticConfig(width_px=48, height_px=40, n_frames=8, objects=1, seed=5))
    motions = [f.true_motion for f in frames]
    ticks = iter([0.0, 1000.0] + [1000.0 + k for k in range(1, 64)])  # start/stop pairs: 1000 s, then 1 s each
    stamps: list[float] = []

    def clock() -> float:
        stamps.append(next(ticks))
        return stamps[-1]

    ev = evaluate_sequences([sequence_from_frames("a", frames, motions), sequence_from_frames("b", frames, motions)],
                            ["gmm"], warmup_frames=3, clock=clock, progress=False)
    # ticks: frame 0 of "a" takes 1000 s; from then on each start/stop pair is 1 s apart
    assert len(stamps) == 2 * 16
    for seq in ("a", "b"):
        run = ev.runs[seq]["gmm"]
        assert (run.frames, run.timed_frames) == (8, 5)
        assert run.fps == 1.0
    assert ev.pooled_fps("gmm") == 1.0
    assert "frames/s: steady state" in markdown_report(ev) and "frames/s (steady state)" in markdown_report(ev)


def test_eval_and_detect_show_a_progress_bar_unless_no_progress(recordings, tmp_path, capsys):
    moving, static = recordings
    assert main(["eval", str(static), "--detectors", "gmm", "--motion", "truth"]) == 0
    err = capsys.readouterr().err
    assert str(static) in err and "frame" in err  # the bar, named by the recording
    assert main(["eval", str(static), "--detectors", "gmm", "--motion", "truth", "--no-progress"]) == 0
    assert capsys.readouterr().err == ""
    assert main(["detect", str(static), "--detector", "gmm", "--out", str(tmp_path / "d"), "--no-video"]) == 0
    err = capsys.readouterr().err
    assert str(static) in err and "frame" in err
    assert main(["detect", str(static), "--detector", "gmm", "--out", str(tmp_path / "d"), "--no-video",
                 "--no-progress"]) == 0
    assert capsys.readouterr().err == ""
