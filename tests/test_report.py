"""The run report (sim/loop/report.py): annotated video, side-by-side video, plots and the summary table, on
LoopFrames built by hand (no simulation, no rendering)."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from detector.types import (
    Box,
    CameraFrame,
    CameraIntrinsics,
    CameraPose,
    Detections,
    GroundTruthObject,
    IntruderKind,
)
from sim.export import _KIND_COLOUR_BGR, annotate
from sim.loop import report
from sim.loop.types import Alert, EgoEstimate, LoopFrame, Track, TrackStatus
from sim.types import EgoState, IntruderState, MissionReference, SimStep, VelocityCommand

W, H = 320, 240
FPS = 10.0
K = CameraIntrinsics.from_hfov(W, H, 60.0)
# the camera looks along world +x (OpenCV axes: x right = world -y, y down = world -z, z forward = world +x)
R_WORLD_FROM_CAM = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
BOX = Box(180, 120, 209, 139, 600)  # the true box of the annotation test; clear of the text panel and mask inset


def _ego_at(t_s: float) -> np.ndarray:
    return np.array([10.0 * t_s, 0.0, 50.0])  # 10 m/s along +x at 50 m


def _intruder_at(t_s: float) -> np.ndarray:
    return np.array([30.0 - 10.0 * t_s, 5.0, 52.0])  # head-on, 5 m to the left, 2 m above: CPA at t = 1.5 s


def _track(track_id: int, t_s: float, box: Box | None, status=TrackStatus.CONFIRMED, tau_s=2.0) -> Track:
    return Track(track_id=track_id, t_s=t_s, status=status, azimuth_rad=0.0, elevation_rad=0.0,
                 azimuth_rate_radps=0.0, elevation_rate_radps=0.0, angular_size_rad=0.01,
                 angular_size_rate_radps=0.005, tau_s=tau_s, age_frames=5, hits=5, consecutive_misses=0,
                 confidence=1.0, box=box)


def make_frame(i: int, *, rgb: bool = True, box: Box = BOX, detections=(), tracks=(), alert=None,
               applied=None, mask=None, ego_fn=_ego_at, intruder_fn=_intruder_at) -> LoopFrame:
    """One LoopFrame at frame ``i`` (10 fps): the ego and one UAV intruder (id 1) on straight lines, the UAV's
    true box ``box`` (None: not in view), a sky gradient image (or none: physics-only)."""
    t = i / FPS
    ego_p, int_p = ego_fn(t), intruder_fn(t)
    objects = () if box is None else (
        GroundTruthObject(1, IntruderKind.UAV, box, float(np.linalg.norm(int_p - ego_p)),
                          ((box.x0 + box.x1) / 2, (box.y0 + box.y1) / 2), box.area_px),)
    if rgb:
        img = np.zeros((H, W, 3), np.uint8)
        img[:] = np.linspace(120, 220, H, dtype=np.uint8)[:, None, None]
        gray = img[:, :, 0].copy()
    else:
        img, gray = None, np.empty((0, 0), np.uint8)
    cam = CameraFrame(index=i, t_s=t, gray=gray, rgb=img, objects=objects, intrinsics=K,
                      pose=CameraPose(ego_p, R_WORLD_FROM_CAM))
    q = np.array([1.0, 0.0, 0.0, 0.0])
    ego = EgoState(t, ego_p, np.array([10.0, 0.0, 0.0]), q, np.zeros(3))
    step = SimStep(frame=cam, imu=(), ego=ego,
                   intruders=(IntruderState(1, IntruderKind.UAV, int_p, np.array([-10.0, 0.0, 0.0])),))
    det = Detections(mask=np.zeros((H, W), bool) if mask is None else mask, boxes=tuple(detections))
    return LoopFrame(step=step, motion=None, detections=det, tracks=tuple(tracks),
                     ego_estimate=EgoEstimate(t, ego_p, ego.velocity_mps, q),
                     mission=MissionReference(t, np.array([10.0 * t, 0.0, 50.0]), np.array([10.0, 0.0, 0.0]), 0.0),
                     decision=applied, applied=applied, alert=alert)


def make_trace(n: int = 30, **kwargs) -> list[LoopFrame]:
    """A run of ``n`` frames: detected from frame 5, a tentative track from 8, confirmed from 10, coasting (no box)
    at 20, alerted on its track from 12, an avoidance command from 14."""
    out = []
    for i in range(n):
        det = (BOX,) if i >= 5 and i != 20 else ()
        tracks = ()
        if i >= 8:
            status = TrackStatus.TENTATIVE if i < 10 else TrackStatus.COASTING if i == 20 else TrackStatus.CONFIRMED
            tracks = (_track(3, i / FPS, None if i == 20 else BOX, status),)
        alert = Alert(i / FPS, track_ids=(3,)) if i >= 12 else None
        cmd = VelocityCommand([8.0, -2.0, 3.0], 0.2) if i >= 14 else None
        out.append(make_frame(i, detections=det, tracks=tracks, alert=alert, applied=cmd, **kwargs))
    return out


def _read_back(path):
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    return frames


# ---------------------------------------------------------------------------------------------------- drawing


def test_annotation_draws_each_outline_where_its_box_is():
    det = Box(BOX.x0, BOX.y0, BOX.x1, BOX.y1)
    f = make_frame(3, detections=(det,), tracks=(_track(3, 0.3, det),), alert=Alert(0.3, track_ids=(3,)))
    img = report.annotate_loop_frame(f)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    row = (BOX.y0 + BOX.y1) // 2  # the middle of the left edges (labels sit above and below the boxes)
    np.testing.assert_array_equal(img[row, BOX.x0 - 1], _KIND_COLOUR_BGR[IntruderKind.UAV])
    np.testing.assert_array_equal(img[row, BOX.x0 - report.DETECTION_MARGIN_PX], report.DETECTION_BGR)
    np.testing.assert_array_equal(img[row, BOX.x0 - report.TRACK_MARGIN_PX], report.TRACK_BGR)
    np.testing.assert_array_equal(img[row, BOX.x0 - report.THREAT_MARGIN_PX], report.THREAT_BGR)
    # and on the right edges
    np.testing.assert_array_equal(img[row, BOX.x1 + report.DETECTION_MARGIN_PX], report.DETECTION_BGR)
    np.testing.assert_array_equal(img[row, BOX.x1 + report.THREAT_MARGIN_PX], report.THREAT_BGR)
    # inside the box the image is untouched
    np.testing.assert_array_equal(img[row, (BOX.x0 + BOX.x1) // 2], f.step.frame.rgb[row, (BOX.x0 + BOX.x1) // 2, ::-1])


def test_no_threat_outline_without_an_alert_and_an_oracle_alert_outlines_the_intruder():
    f = make_frame(3, detections=(BOX,), tracks=(_track(3, 0.3, BOX),))
    row = (BOX.y0 + BOX.y1) // 2
    img = report.annotate_loop_frame(f)
    assert tuple(img[row, BOX.x0 - report.THREAT_MARGIN_PX]) != report.THREAT_BGR
    oracle = make_frame(3, alert=Alert(0.3, object_ids=(1,)))
    img = report.annotate_loop_frame(oracle)
    np.testing.assert_array_equal(img[row, BOX.x0 - report.THREAT_MARGIN_PX], report.THREAT_BGR)


def test_tentative_track_is_dashed_and_confirmed_solid():
    row_range = range(BOX.y0 - 2, BOX.y1 + 3)
    col = BOX.x0 - report.TRACK_MARGIN_PX
    solid = report.annotate_loop_frame(make_frame(3, tracks=(_track(3, 0.3, BOX),)))
    dashed = report.annotate_loop_frame(make_frame(3, tracks=(_track(3, 0.3, BOX, TrackStatus.TENTATIVE),)))
    on = [np.array_equal(solid[r, col], report.TRACK_BGR) for r in row_range]
    on_dashed = [np.array_equal(dashed[r, col], report.TRACK_BGR) for r in row_range]
    assert all(on)
    assert 0.3 < np.mean(on_dashed) < 0.7


def test_mask_inset_shows_the_mask_at_the_bottom_right():
    mask = np.zeros((H, W), bool)
    mask[:, : W // 2] = True  # left half foreground
    img = report.annotate_loop_frame(make_frame(0, mask=mask))
    iw = round(W * report.MASK_INSET_FRACTION)
    ih = round(H * iw / W)
    x0, y0 = W - iw - 6, H - ih - 6
    inset = img[y0 + 2:y0 + ih // 2, x0 + 2:x0 + iw - 2, 0]  # the upper half (the "mask" label is at the bottom)
    assert np.all(inset[:, : iw // 2 - 4] == 255) and np.all(inset[:, iw // 2 + 2:] == 0)
    # a mask of another shape (a trace's emptied mask) draws no inset
    plain = report.annotate_loop_frame(dataclasses.replace(make_frame(0, mask=mask), detections=Detections(
        np.zeros((0, 0), bool), ())))
    assert not np.all(plain[y0 + 2:y0 + ih // 2, x0 + 2:x0 + iw // 2 - 4, 0] == 255)


def test_physics_only_frame_is_drawn_on_a_sky_canvas_of_the_intrinsics_size():
    img = report.annotate_loop_frame(make_frame(0, rgb=False, detections=(BOX,)))
    assert img.shape == (K.height_px, K.width_px, 3)
    np.testing.assert_array_equal(img[H // 2, 100], report.SKY_GREY_BGR)
    np.testing.assert_array_equal(img[(BOX.y0 + BOX.y1) // 2, BOX.x0 - report.DETECTION_MARGIN_PX],
                                  report.DETECTION_BGR)


def test_nearest_separation_is_centre_to_centre_from_true_positions():
    f = make_frame(0)
    oid, d = report.nearest_separation(f)
    assert oid == 1 and d == pytest.approx(math.sqrt(30.0**2 + 5.0**2 + 2.0**2))


# ------------------------------------------------------------------------------------------------------ video


def test_video_has_one_frame_per_call_at_the_image_size(tmp_path):
    path = tmp_path / "run.mp4"
    trace = make_trace(12)
    with report.AnnotatedVideoWriter(path, FPS, title="equipped") as writer:
        for f in trace:
            writer(f)
    assert writer.n_frames == 12
    frames = _read_back(path)
    assert len(frames) == 12 and frames[0].shape == (H, W, 3)
    assert writer.close() == 12  # idempotent


def test_physics_only_run_still_gets_a_video(tmp_path):
    path = tmp_path / "physics.mp4"
    with report.AnnotatedVideoWriter(path, FPS) as writer:
        for f in make_trace(6, rgb=False):
            writer(f)
    frames = _read_back(path)
    assert len(frames) == 6 and frames[0].shape == (K.height_px, K.width_px, 3)


def test_video_errors_name_the_problem(tmp_path):
    with pytest.raises(report.ReportError, match="fps"):
        report.AnnotatedVideoWriter(tmp_path / "x.mp4", 0.0)
    with pytest.raises(report.VideoWriteError, match="no(ne)?"):
        report.AnnotatedVideoWriter(tmp_path / "empty.mp4", FPS).close()
    writer = report.AnnotatedVideoWriter(tmp_path / "sizes.mp4", FPS)
    writer(make_frame(0))
    small = make_frame(1, rgb=False)
    cam = dataclasses.replace(small.step.frame, intrinsics=CameraIntrinsics.from_hfov(160, 120, 60.0))
    small = dataclasses.replace(small, step=dataclasses.replace(small.step, frame=cam))
    with pytest.raises(report.VideoWriteError, match="160x120"):
        writer(small)
    writer.close()


def test_side_by_side_is_both_widths_and_the_longer_run(tmp_path):
    left, right, out = tmp_path / "a.mp4", tmp_path / "b.mp4", tmp_path / "ab.mp4"
    for path, n in ((left, 10), (right, 6)):
        with report.AnnotatedVideoWriter(path, FPS) as w:
            for f in make_trace(n):
                w(f)
    assert report.side_by_side(left, right, out) == 10
    frames = _read_back(out)
    assert len(frames) == 10
    assert frames[0].shape == (H + report.BANNER_PX, 2 * W, 3)
    # the right half is padded with its last frame
    r6, r9 = frames[6][report.BANNER_PX:, W:].astype(int), frames[9][report.BANNER_PX:, W:].astype(int)
    assert np.abs(r6 - r9).mean() < 2.0


# ------------------------------------------------------------------------------------------------------ geometry


def test_separation_series_finds_the_closest_approach_of_two_straight_lines():
    s = report.separation_series(make_trace(30))[1]
    assert s.t_s[s.closest] == pytest.approx(1.5)
    assert s.distance_m[s.closest] == pytest.approx(math.hypot(5.0, 2.0))
    assert s.horizontal_m[s.closest] == pytest.approx(5.0) and s.vertical_m[s.closest] == pytest.approx(2.0)
    inside = s.inside(15.0, 5.0)  # NMAC-sized: |dx| < sqrt(15^2 - 5^2) = 14.14 m, i.e. |30 - 20 t| < 14.14
    t_in = s.t_s[inside]
    assert t_in.min() == pytest.approx(0.8) and t_in.max() == pytest.approx(2.2)


def test_timeline_counts_detections_tracks_and_alerts_on_the_intruder():
    trace = make_trace(30)
    trace[25] = make_frame(25, box=None)  # out of view, nothing seen
    trace[26] = make_frame(26, detections=(Box(10, 10, 15, 15),))  # a detection elsewhere is not on the intruder
    tl = report.intruder_timelines(trace)[1]
    frames = np.arange(30)
    np.testing.assert_array_equal(tl.in_view, frames != 25)
    np.testing.assert_array_equal(tl.detected, (frames >= 5) & ~np.isin(frames, (20, 25, 26)))
    # tentative (8, 9) is not tracked; coasting (20) stays on the intruder it was last on
    np.testing.assert_array_equal(tl.tracked, (frames >= 10) & ~np.isin(frames, (25, 26)))
    np.testing.assert_array_equal(tl.alerted, (frames >= 12) & ~np.isin(frames, (25, 26)))
    assert tl.t_closest_s == pytest.approx(1.5)


def test_along_track_projects_onto_the_mission_polyline():
    mission = np.array([[0.0, 0.0, 50.0], [100.0, 0.0, 50.0], [100.0, 100.0, 50.0]])
    pts = np.array([[50.0, 3.0, 0.0], [103.0, 40.0, 10.0], [-5.0, 0.0, 0.0]])
    np.testing.assert_allclose(report.along_track_m(pts, mission), [50.0, 140.0, 0.0])
    hover = np.array([[1.0, 2.0, 3.0]] * 4)
    np.testing.assert_allclose(report.along_track_m(pts, hover), [49.0, 102.0, -6.0])


# ------------------------------------------------------------------------------------------------------ plots


def _png_ok(path) -> bool:
    img = cv2.imread(str(path))
    return img is not None and img.shape[0] > 100 and img.shape[1] > 100 and img.std() > 5


@pytest.mark.slow
def test_each_plot_writes_a_png(tmp_path):
    unequipped = [f.without_images() for f in make_trace(30)]
    equipped = [f.without_images() for f in make_trace(30, ego_fn=lambda t: _ego_at(t) + [0, -8 * t, 3 * t])]
    traces = {"unequipped": unequipped, "equipped": equipped}
    bands = [("nmac", 15.0, 5.0), ("well_clear", 50.0, 15.0)]
    assert _png_ok(report.plot_separation(traces, bands, tmp_path / "separation.png"))
    assert _png_ok(report.plot_timeline(equipped, tmp_path / "timeline.png"))
    assert _png_ok(report.plot_paths(traces, tmp_path / "paths.png"))
    # a run with no intruder (false alerts only) still gets its plots
    empty = [dataclasses.replace(f, step=dataclasses.replace(f.step, intruders=(), frame=dataclasses.replace(
        f.step.frame, objects=()))) for f in unequipped]
    assert report.intruder_timelines(empty) == {}
    assert _png_ok(report.plot_separation({"equipped": empty}, bands, tmp_path / "separation_empty.png"))
    assert _png_ok(report.plot_timeline(empty, tmp_path / "timeline_empty.png"))
    assert _png_ok(report.plot_paths({"equipped": empty}, tmp_path / "paths_empty.png"))


def test_plots_reject_an_empty_trace(tmp_path):
    with pytest.raises(report.ReportError, match="empty trace"):
        report.plot_timeline([], tmp_path / "t.png")
    with pytest.raises(report.ReportError, match="labelled trace"):
        report.plot_paths({}, tmp_path / "p.png")
    with pytest.raises(report.ReportError, match="bands"):
        report.plot_separation({"a": make_trace(2)}, [("nmac", -1.0, 5.0)], tmp_path / "s.png")


# ------------------------------------------------------------------------------------------------------ table


def test_summary_table_aligns_columns():
    rows = [
        {"scenario": "head_on_uav", "outcome": TrackStatus.CONFIRMED, "min_sep_m": 3.14159, "frames": 900},
        {"scenario": "crossing", "outcome": TrackStatus.TENTATIVE, "min_sep_m": math.inf, "frames": 12,
         "alert": True},
        {"scenario": "x", "min_sep_m": None, "frames": 7},
    ]
    text = report.summary_table(rows, ["scenario", ("outcome", "result"), ("min_sep_m", "min sep (m)", ".1f"),
                                       "frames", "alert"])
    lines = text.splitlines()
    assert lines[0].split() == ["scenario", "result", "min", "sep", "(m)", "frames", "alert"]
    assert set(lines[1].replace(" ", "")) == {"-"}
    assert lines[2].split() == ["head_on_uav", "confirmed", "3.1", "900", "-"]
    assert lines[3].split() == ["crossing", "tentative", "inf", "12", "yes"]
    assert lines[4].split() == ["x", "-", "-", "7", "-"]
    # numbers right-aligned: the last digits of the numeric columns line up with their headers' ends
    end = lines[0].index("min sep (m)") + len("min sep (m)")
    assert all(line[end - 1] in "1f-" for line in lines[2:])
    end = lines[0].index("frames") + len("frames")
    assert [line[end - 1] for line in lines[2:]] == ["0", "2", "7"]
    # text left-aligned: every row's cell starts at the header's column
    start = lines[0].index("result")
    assert [line[start:].split()[0] for line in lines[2:]] == ["confirmed", "tentative", "-"]
    with pytest.raises(report.ReportError, match="columns"):
        report.summary_table(rows, [("a", 1)])


def test_truth_labels_move_clear_of_the_outlines():
    cam = make_frame(0).step.frame
    colour = np.array(_KIND_COLOUR_BGR[IntruderKind.UAV])

    def label_rows(img):
        band = img[BOX.y0 - 30:BOX.y0 - 2, BOX.x0:BOX.x1 + 40]
        return np.flatnonzero(np.all(band == colour, axis=2).any(axis=1)) + BOX.y0 - 30

    rows = label_rows(annotate(cam))
    moved = label_rows(annotate(cam, label_offset_px=report.THREAT_MARGIN_PX + 1))
    assert rows.size and moved.size
    assert rows.max() > BOX.y0 - report.THREAT_MARGIN_PX - 2  # by default the label sits where the outlines go
    assert moved.max() < BOX.y0 - report.THREAT_MARGIN_PX - 1  # moved: above the outermost outline


def test_an_error_inside_the_with_block_is_not_masked_by_the_video(tmp_path):
    with pytest.raises(KeyError, match="runner failed"):
        with report.AnnotatedVideoWriter(tmp_path / "x.mp4", FPS) as writer:
            raise KeyError("runner failed")  # before any frame: close() would raise VideoWriteError
    assert writer.n_frames == 0
