"""The bearing tracker (sim/loop/tracker.py) on synthetic boxes: objects on known world bearings projected through a
known camera, so the true bearing, angular size and time to contact of every frame are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from detector.geometry import matrix_from_quat_wxyz
from detector.types import Box, CameraIntrinsics
from sim.loop.tracker import Tracker, TrackerConfig
from sim.loop.types import TrackStatus

INTR = CameraIntrinsics.from_hfov(640, 480, 60.0)
# body x forward, y left, z up → camera (OpenCV) x right, y down, z forward
R_CAM_FROM_BODY = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
DT = 1.0 / 30.0


def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll) (body → world, ZYX)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def box_for(az: float, el: float, quat: np.ndarray, side_px: float = 6.0) -> Box:
    """The box (side ``side_px``, rounded to whole pixels) of an object on the world bearing (az, el)."""
    los = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    v_cam = R_CAM_FROM_BODY @ matrix_from_quat_wxyz(quat).T @ los
    assert v_cam[2] > 0, "object behind the camera"
    u = INTR.fx_px * v_cam[0] / v_cam[2] + INTR.cx_px
    v = INTR.fy_px * v_cam[1] / v_cam[2] + INTR.cy_px
    h = side_px / 2.0
    return Box(round(u - h + 0.5), round(v - h + 0.5), round(u + h - 0.5), round(v + h - 0.5))


def box_center(b: Box) -> tuple[float, float]:
    return 0.5 * (b.x0 + b.x1), 0.5 * (b.y0 + b.y1)


def tracker(**cfg) -> Tracker:
    return Tracker(INTR, R_CAM_FROM_BODY, DT, TrackerConfig(**cfg))


def test_bearing_stays_put_while_the_camera_rotates():
    trk = tracker()
    az_true, el_true = 0.3, 0.05
    centres, tracks = [], ()
    for k in range(90):
        t = k * DT
        quat = quat_from_euler(0.1 * math.sin(2.0 * t), 0.08 * math.sin(3.0 * t), 0.05 + 0.16 * t)
        b = box_for(az_true, el_true, quat)
        centres.append(box_center(b))
        tracks = trk.update(t, [b], quat)
        assert len(tracks) == 1 and tracks[0].track_id == 1
    us = np.array(centres)
    assert np.ptp(us[:, 0]) > 100  # the image position sweeps across the frame...
    tr = tracks[0]
    assert tr.status is TrackStatus.CONFIRMED
    # ...while the stabilised bearing stays within the box-centre quantisation (0.5 px = 0.9 mrad) of the truth
    assert abs(tr.azimuth_rad - az_true) < 2e-3
    assert abs(tr.elevation_rad - el_true) < 2e-3
    assert abs(tr.azimuth_rate_radps) < 0.02 and abs(tr.elevation_rate_radps) < 0.02


def test_the_measured_bearing_is_the_true_one_anywhere_in_the_image():
    trk = tracker()
    quat = quat_from_euler(0.2, -0.1, 2.0)
    for az, el in [(2.0, 0.0), (2.3, 0.2), (1.7, -0.25), (2.1, 0.3)]:
        m = trk.measure(box_for(az, el, quat, side_px=1.0), quat)  # one pixel: its centre is within 0.5 px
        assert abs(math.remainder(m.azimuth_rad - az, 2 * math.pi)) < 1.5e-3
        assert abs(m.elevation_rad - el) < 1.5e-3


def test_azimuth_wraps_around_pi():
    trk = tracker()
    quat = quat_from_euler(0.0, 0.0, math.pi)  # looking along world -x
    for k in range(60):
        az = 3.0 + 0.006 * k  # crosses +π into -π
        tracks = trk.update(k * DT, [box_for(az, 0.0, quat)], quat)
        assert [t.track_id for t in tracks] == [1]
    tr = tracks[0]
    assert abs(math.remainder(tr.azimuth_rad - (3.0 + 0.006 * 59), 2 * math.pi)) < 2e-3
    assert tr.azimuth_rad < 0  # wrapped into [-π, π)
    assert tr.azimuth_rate_radps == pytest.approx(0.006 / DT, rel=0.1)


def test_ids_survive_two_objects_crossing():
    trk = tracker()
    quat = quat_from_euler(0.0, 0.0, 0.0)
    n = 120
    owner: dict[int, str] = {}
    merged_frames = 0
    for k in range(n):
        s = k / (n - 1)
        a = (-0.2 + 0.4 * s, -0.05 + 0.1 * s)  # A: left to right, rising
        b = (0.2 - 0.4 * s, 0.05 - 0.1 * s)  # B: right to left, falling: both through (0, 0) at s = 0.5
        ba, bb = box_for(*a, quat), box_for(*b, quat)
        if ba.overlaps(bb):  # a detector sees one blob where the two overlap
            boxes = [Box(min(ba.x0, bb.x0), min(ba.y0, bb.y0), max(ba.x1, bb.x1), max(ba.y1, bb.y1))]
            merged_frames += 1
        else:
            boxes = [ba, bb]
        tracks = trk.update(k * DT, boxes, quat)
        for tr in tracks:
            if tr.box is not None and len(boxes) == 2 and tr.confirmed:
                name = "A" if tr.box == ba else "B"
                assert owner.setdefault(tr.track_id, name) == name, f"track {tr.track_id} switched objects"
    assert merged_frames >= 2
    assert sorted(owner.values()) == ["A", "B"]
    assert len(owner) == 2  # two ids in all, each on one object from start to end


def test_m_of_n_confirmation():
    box = Box(300, 200, 305, 205)
    quat = quat_from_euler(0, 0, 0)
    # the default: confirmed at the 5th hit in a row
    trk = Tracker(INTR, R_CAM_FROM_BODY, DT)
    status = [trk.update(k * DT, [box], quat)[0].status for k in range(5)]
    assert status == [TrackStatus.TENTATIVE] * 4 + [TrackStatus.CONFIRMED]
    # 3 of 5, hit every frame: tentative, tentative, confirmed at the 3rd hit
    trk = tracker(m_hits=3, n_window=5)
    status = [trk.update(k * DT, [box], quat)[0].status for k in range(3)]
    assert status == [TrackStatus.TENTATIVE, TrackStatus.TENTATIVE, TrackStatus.CONFIRMED]
    # hit, miss, hit, miss, hit: 3 of 5, confirmed at the 5th frame, never before
    trk = tracker(m_hits=3, n_window=5)
    pattern = [True, False, True, False, True]
    seen = []
    for k, hit in enumerate(pattern):
        tracks = trk.update(k * DT, [box] if hit else [], quat)
        assert len(tracks) == 1
        seen.append(tracks[0].status)
    assert seen == [TrackStatus.TENTATIVE] * 4 + [TrackStatus.CONFIRMED]
    assert tracks[0].confidence == pytest.approx(3 / 5)
    # hit, miss, miss, miss: 3 hits in 5 frames are out of reach after the 4th frame: deleted
    trk = tracker(m_hits=3, n_window=5)
    counts = [len(trk.update(k * DT, [box] if k == 0 else [], quat)) for k in range(4)]
    assert counts == [1, 1, 1, 0]


def test_a_confirmed_track_coasts_then_is_deleted_after_k_misses():
    box = Box(300, 200, 305, 205)
    quat = quat_from_euler(0, 0, 0)
    trk = tracker(max_misses=15)
    for k in range(10):
        trk.update(k * DT, [box], quat)
    for miss in range(1, 16):
        tracks = trk.update((10 + miss) * DT, [], quat)
        if miss < 15:
            assert len(tracks) == 1 and tracks[0].status is TrackStatus.COASTING
            assert tracks[0].consecutive_misses == miss and tracks[0].box is None
        else:
            assert tracks == ()
    # the id counter keeps going: a new object gets a new id
    assert trk.update(30 * DT, [box], quat)[0].track_id == 2
    trk.reset()
    assert trk.update(0.0, [box], quat)[0].track_id == 1


def clipped_box(az: float, el: float, quat: np.ndarray, side_px: float) -> Box | None:
    """``box_for`` clipped to the image, as a detector sees an object at the border; None once it is outside."""
    b = box_for(az, el, quat, side_px)
    x0, y0, x1, y1 = max(b.x0, 0), max(b.y0, 0), min(b.x1, INTR.width_px - 1), min(b.y1, INTR.height_px - 1)
    return Box(x0, y0, x1, y1) if x0 <= x1 and y0 <= y1 else None


def test_a_track_survives_the_camera_yawing_it_out_of_the_image_and_back():
    """The ego yaws so that an object on a fixed bearing slides out across the left border (its box clipped
    smaller and smaller), stays out of the image for ~1 s (30 frames: twice the in-view miss limit) and comes
    back: one id throughout, its bearing right when it returns."""
    trk = tracker()
    az_true, el_true = 0.0, 0.02
    ids, n_clipped, n_out = set(), 0, 0
    for k in range(150):
        t = k * DT
        yaw = -0.75 * math.sin(math.pi * t / 5.0)  # to -0.75 rad at t = 2.5 s: the object 0.75 rad off axis
        quat = quat_from_euler(0.0, 0.0, yaw)
        b = clipped_box(az_true, el_true, quat, side_px=16.0)
        if b is None:
            n_out += 1
        elif b.width_px < 16:
            n_clipped += 1
        tracks = trk.update(t, [] if b is None else [b], quat)
        ids |= {tr.track_id for tr in tracks}
        assert len(tracks) == 1, f"frame {k}: {len(tracks)} tracks"
    assert n_out >= 30 and n_clipped >= 4
    assert ids == {1}
    assert tracks[0].status is TrackStatus.CONFIRMED
    assert abs(tracks[0].azimuth_rad - az_true) < 2e-3


def test_a_box_clipped_by_the_border_updates_the_bearing_not_the_size():
    """A 20 px object near the left border; the camera turns so that only 5 px of it remain in the image: the
    clipped boxes stay on the same track (a size 4x smaller is not a new object) and its size is not pulled
    down."""
    trk = tracker()
    quat = quat_from_euler(0, 0, 0)
    full = Box(2, 230, 21, 249)
    for k in range(10):
        tracks = trk.update(k * DT, [full], quat)
    size_before = tracks[0].angular_size_rad
    for k in range(10, 16):
        tracks = trk.update(k * DT, [Box(0, 230, 4, 249)], quat)
        assert [t.track_id for t in tracks] == [1] and tracks[0].box is not None
    assert trk.measure(Box(0, 230, 4, 249), quat).clipped and not trk.measure(full, quat).clipped
    assert tracks[0].angular_size_rad == pytest.approx(size_before, rel=0.1)


def test_coasting_out_of_the_image_ends_after_max_coast_frames():
    trk = tracker(max_coast_frames=40)
    quat = quat_from_euler(0, 0, 0)
    for k in range(10):
        trk.update(k * DT, [box_for(0.0, 0.0, quat)], quat)
    away = quat_from_euler(0, 0, 1.5)  # the object is now behind the image's left edge
    counts = [len(trk.update((10 + m) * DT, [], away)) for m in range(1, 41)]
    assert counts == [1] * 39 + [0]


def test_time_to_contact_on_a_closing_object():
    """θ = D / r with r = V (t_c - t): τ should follow t_c - t. The box side is rounded to whole pixels, so the
    size is known to a pixel: τ within 15 % once the box has 6 px or more, within 5 % from 9 px."""
    trk = tracker()
    quat = quat_from_euler(0.0, 0.02, 0.5)
    d_m, v_mps, t_c = 1.0, 15.0, 10.0  # from 150 m (a 3 px box) to 15 m (26 px)
    errors: dict[int, list[float]] = {}
    for k in range(271):
        t = k * DT
        theta = d_m / (v_mps * (t_c - t))
        side = max(1, round(INTR.fx_px * theta / math.sqrt(2)))
        tracks = trk.update(t, [box_for(0.5, 0.0, quat, side_px=side)], quat)
        assert len(tracks) == 1
        errors.setdefault(side, []).append(abs(tracks[0].tau_s - (t_c - t)) / (t_c - t))
    assert max(e for side, es in errors.items() if side >= 6 for e in es) < 0.15
    assert max(e for side, es in errors.items() if side >= 9 for e in es) < 0.05
    assert sum(len(es) for side, es in errors.items() if side >= 9) > 60


def test_clutter_never_confirms():
    """Three random boxes (2-8 px) a frame for 20 s at 30 Hz, two seeds: many tentative tracks, none confirmed
    at the default 5 of 8. The same clutter at the looser 3 of 5 confirms some (the test can fail)."""
    quat = quat_from_euler(0, 0, 0)

    def confirmed_ids(seed: int, **cfg) -> set[int]:
        rng = np.random.default_rng(seed)
        trk = tracker(**cfg)
        ids, tentative = set(), set()
        for k in range(600):
            boxes = []
            for _ in range(3):
                x, y = int(rng.integers(0, 630)), int(rng.integers(0, 470))
                s = int(rng.integers(1, 8))
                boxes.append(Box(x, y, x + s, y + s))
            for t in trk.update(k * DT, boxes, quat):
                (ids if t.confirmed else tentative).add(t.track_id)
        assert len(tentative) > 1000
        return ids

    for seed in range(2):
        assert confirmed_ids(seed) == set(), f"seed {seed}: clutter confirmed"
    assert confirmed_ids(0, m_hits=3, n_window=5)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="rotation_cam_from_body"):
        Tracker(INTR, np.eye(3) * 2, DT)
    with pytest.raises(ValueError, match="frame_period_s"):
        Tracker(INTR, R_CAM_FROM_BODY, 0.0)
    with pytest.raises(ValueError, match="m_hits"):
        TrackerConfig(m_hits=6, n_window=5)
    trk = tracker()
    trk.update(1.0, [], np.array([1.0, 0, 0, 0]))
    with pytest.raises(ValueError, match="t_s"):
        trk.update(1.0, [], np.array([1.0, 0, 0, 0]))
    with pytest.raises(ValueError, match="attitude_quat_wxyz"):
        trk.update(2.0, [], np.zeros(4))
