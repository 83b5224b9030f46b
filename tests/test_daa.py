"""DAA scoring (sim/loop/daa.py) on hand-made runs with known answers: LoopFrames built by a small factory from
straight-line trajectories, so every separation, volume entry and first event is known in closed form."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from detector.types import Box, CameraFrame, Detections, GroundTruthObject, IntruderKind
from sim.loop.daa import (
    VOLUME_PROFILES,
    AlertKind,
    DaaConfig,
    DaaMonitor,
    MissReason,
    Outcome,
    RunInfo,
    RunMetrics,
    segment_closest_approach,
)
from sim.loop.types import Alert, EgoEstimate, LoopFrame, Track, TrackStatus
from sim.types import Crash, EgoState, IntruderInfo, IntruderState, MissionReference, SimStep, VelocityCommand

EGO_R = 0.4
INTRUDER_R = 0.6
RUN = RunInfo(scenario="hand_made", scenario_hash="0" * 16, run_seed=1, world_seed=2, detector="oracle",
              policy="none", latency_frames=0, package_version="0.1.0", git_revision="test",
              detector_params={"a": 1.5}, policy_params={})


def make_frame(index: int, t_s: float, ego_p, intruders=(), *, ego_v=(10.0, 0.0, 0.0), mission_p=None,
               objects=(), boxes=(), tracks=(), alert=None, applied=None, crash=None) -> LoopFrame:
    """One LoopFrame. ``intruders``: (object id, position, velocity) per intruder; ``objects``: (object id, box,
    range) of the ground truth; ``boxes``: the detector's boxes."""
    ego = EgoState(t_s, np.array(ego_p, float), np.array(ego_v, float), np.array([1.0, 0, 0, 0]), np.zeros(3))
    states = tuple(IntruderState(oid, IntruderKind.UAV, np.array(p, float), np.array(v, float))
                   for oid, p, v in intruders)
    gt = tuple(GroundTruthObject(oid, IntruderKind.UAV, box, rng, (0.5 * (box.x0 + box.x1), 0.5 * (box.y0 + box.y1)),
                                 box.width_px * box.height_px) for oid, box, rng in objects)
    cam = CameraFrame(index=index, t_s=t_s, gray=np.empty((0, 0), np.uint8), objects=gt)
    mission_p = ego_p if mission_p is None else mission_p
    mission = MissionReference(t_s, np.array(mission_p, float), np.array([10.0, 0, 0]), 0.0)
    return LoopFrame(
        step=SimStep(cam, (), ego, states, crash),
        motion=None,
        detections=Detections(np.zeros((0, 0), bool), tuple(boxes)),
        tracks=tuple(tracks),
        ego_estimate=EgoEstimate(t_s, ego.position_m, ego.velocity_mps, ego.quat_wxyz),
        mission=mission,
        decision=applied,
        applied=applied,
        alert=alert,
    )


def make_track(track_id: int, t_s: float, box: Box | None, status=TrackStatus.CONFIRMED) -> Track:
    return Track(track_id, t_s, status, 0.0, 0.0, 0.0, 0.0, 0.01, 0.0, math.inf, 10, 10, 0, 1.0, box)


def info(oid: int = 1, radius_m: float = INTRUDER_R) -> IntruderInfo:
    return IntruderInfo(oid, IntruderKind.UAV, f"intruder{oid}", radius_m)


def head_on(h_offset_m: float, v_offset_m: float, dt: float = 0.3, duration_s: float = 20.0,
            **frame_kw) -> list[LoopFrame]:
    """Ego along +x at 10 m/s from the origin at 100 m; one intruder along -x at 10 m/s from x = 200 m, offset by
    ``h_offset_m`` in y and ``v_offset_m`` in z: closest approach at t = 10 s (between two samples at dt = 0.3 s)
    with exactly those miss distances."""
    frames = []
    for k in range(int(duration_s / dt) + 1):
        t = k * dt
        ego = (10.0 * t, 0.0, 100.0)
        intr = (200.0 - 10.0 * t, h_offset_m, 100.0 + v_offset_m)
        frames.append(make_frame(k, t, ego, [(1, intr, (-10.0, 0, 0))], **frame_kw))
    return frames


def score(frames, intruders=None, period_s=0.3, config=None) -> RunMetrics:
    mon = DaaMonitor((info(),) if intruders is None else intruders, EGO_R, period_s, config)
    for f in frames:
        mon.update(f)
    return mon.result(RUN)


# ------------------------------------------------------------------------------------------- closest approach
def test_segment_closest_approach_of_two_straight_lines():
    s, d = segment_closest_approach(np.array([-3.0, 4.0, 0.0]), np.array([3.0, 4.0, 0.0]))
    assert s == pytest.approx(0.5) and d == pytest.approx(4.0)
    s, d = segment_closest_approach(np.array([5.0, 0.0, 0.0]), np.array([2.0, 0.0, 0.0]))  # still closing
    assert s == 1.0 and d == pytest.approx(2.0)


def test_closest_approach_does_not_depend_on_the_frame_rate():
    """Ego and intruder on two straight lines at an angle: the exact closest approach (closed form) is found
    whatever the frame period, while the nearest sample alone misses it."""
    p_e0, v_e = np.array([0.0, 0.0, 100.0]), np.array([10.0, 0.0, 0.5])
    p_i0, v_i = np.array([150.0, -120.0, 95.0]), np.array([-4.0, 9.0, 0.0])
    d0, dv = p_i0 - p_e0, v_i - v_e
    t_star = -float(d0 @ dv) / float(dv @ dv)
    d_star = d0 + t_star * dv
    for dt in (0.1, 0.37, 1.3):
        frames, samples = [], []
        for k in range(int(25 / dt) + 1):
            t = k * dt
            pe, pi = p_e0 + v_e * t, p_i0 + v_i * t
            samples.append(float(np.linalg.norm(pi - pe)))
            frames.append(make_frame(k, t, pe, [(1, pi, v_i)], ego_v=v_e))
        m = score(frames, period_s=dt).intruders[0]
        assert m.min_separation_m == pytest.approx(float(np.linalg.norm(d_star)), abs=1e-9)
        assert m.t_cpa_s == pytest.approx(t_star, abs=1e-9)
        assert m.horizontal_miss_m == pytest.approx(float(np.hypot(*d_star[:2])), abs=1e-9)
        assert m.vertical_miss_m == pytest.approx(abs(float(d_star[2])), abs=1e-9)
        assert m.min_surface_separation_m == pytest.approx(float(np.linalg.norm(d_star)) - EGO_R - INTRUDER_R)
        if dt > 1:
            assert min(samples) - m.min_separation_m > 0.05  # the refinement matters at a coarse frame rate


# ------------------------------------------------------------------------------------------- volumes, outcomes
@pytest.mark.parametrize("name", ["nmac", "well_clear", "manned_nmac", "suas_well_clear"])
def test_a_miss_just_inside_and_just_outside_each_cylinder(name):
    p = VOLUME_PROFILES[name]
    eps = 0.01
    for h, v, inside in [(p.horizontal_m - eps, 0.0, True), (p.horizontal_m + eps, 0.0, False),
                         (p.horizontal_m, 0.0, False),  # on the boundary: outside
                         (0.0, p.vertical_m - eps, True), (0.0, p.vertical_m + eps, False),
                         (p.horizontal_m - eps, p.vertical_m - eps, True),
                         (p.horizontal_m - eps, p.vertical_m + eps, False)]:
        m = score(head_on(h, v)).intruders[0]
        entry = {e.profile: e for e in m.volumes}[name]
        assert entry.entered is inside, (h, v)
        if inside:
            # the path crosses the cylinder edge at |x| = sqrt(H^2 - h^2) (or at the CPA for a vertical graze)
            half_chord = math.sqrt(max(p.horizontal_m ** 2 - h ** 2, 0.0)) if h else p.horizontal_m
            # (the reference volumes are wider than the 200 m start: entered at t = 0)
            assert entry.first_entry_t_s == pytest.approx(max(10.0 - half_chord / 20.0, 0.0), abs=1e-6)


def test_a_miss_just_inside_and_just_outside_the_collision_spheres():
    r = EGO_R + INTRUDER_R
    assert score(head_on(r - 0.01, 0.0)).outcome is Outcome.COLLISION
    m = score(head_on(r + 0.01, 0.0))
    assert m.outcome is Outcome.NMAC and not m.intruders[0].collision
    assert m.intruders[0].min_surface_separation_m == pytest.approx(0.01, abs=1e-9)


def test_outcome_of_each_case():
    assert score(head_on(0.5, 0.0)).outcome is Outcome.COLLISION
    assert score(head_on(14.9, 0.0)).outcome is Outcome.NMAC
    assert score(head_on(0.0, 4.9)).outcome is Outcome.NMAC
    assert score(head_on(15.1, 0.0)).outcome is Outcome.LOSS_OF_WELL_CLEAR
    assert score(head_on(30.0, 14.9)).outcome is Outcome.LOSS_OF_WELL_CLEAR
    assert score(head_on(50.1, 0.0)).outcome is Outcome.CLEAR
    assert score(head_on(0.0, 15.1)).outcome is Outcome.CLEAR
    # the run crashed (ground contact): the worst outcome, even with a collision
    frames = head_on(0.5, 0.0)
    frames[40] = make_frame(40, frames[40].t_s, frames[40].step.ego.position_m,
                            [(1, frames[40].step.intruders[0].position_m, (-10.0, 0, 0))],
                            crash=Crash(frames[40].t_s, "ground"))
    m = score(frames)
    assert m.outcome is Outcome.CRASHED and m.ego.crash == Crash(pytest.approx(12.0), "ground")
    # a selectable profile: the manned NMAC makes a 100 m miss an NMAC
    assert score(head_on(100.0, 0.0), config=DaaConfig(nmac_profile="manned_nmac")).outcome is Outcome.NMAC


def test_avoided_when_the_mission_path_collides_and_the_flown_path_stays_well_clear():
    """The unequipped ego (mission path) would collide; the flown ego climbs 20 m (outside the 15 m well-clear
    half-height) between t = 6 s and t = 14 s, then rejoins."""
    dt = 0.25
    frames = []
    for k in range(int(24 / dt) + 1):
        t = k * dt
        mission = (10.0 * t, 0.0, 100.0)
        climb = 20.0 * min(max((t - 4.0) / 2.0, 0.0), 1.0) * min(max((16.0 - t) / 2.0, 0.0), 1.0)
        ego = (10.0 * t, 0.0, 100.0 + climb)
        applied = VelocityCommand(np.array([10.0, 0.0, 0.0])) if 4.0 <= t <= 14.0 else None
        frames.append(make_frame(k, t, ego, [(1, (200.0 - 10.0 * t, 0.0, 100.0), (-10.0, 0, 0))],
                                 mission_p=mission, applied=applied))
    m = score(frames, period_s=dt)
    im = m.intruders[0]
    assert im.on_collision_course and not im.loss_of_well_clear
    assert im.mission_min_separation_m == pytest.approx(0.0, abs=1e-9)
    assert im.min_separation_m == pytest.approx(20.0, abs=1e-9)
    assert m.outcome is Outcome.AVOIDED
    assert m.ego.max_deviation_m == pytest.approx(20.0) and m.ego.max_vertical_deviation_m == pytest.approx(20.0)
    assert m.ego.max_horizontal_deviation_m == pytest.approx(0.0)
    # each 2-s ramp flies 20 m up over 20 m along: 2 (sqrt(20² + 20²) - 20) m more than the path
    assert m.ego.extra_distance_m == pytest.approx(2 * (math.sqrt(800.0) - 20.0), abs=1e-9)
    # the last applied command at t = 14 s; the descent is within 2 m of the path from t = 15.9 s, first seen
    # by the 0.25-s samples at t = 16.0 s (t = 15.75 s: 2.5 m)
    assert m.ego.time_to_rejoin_s == pytest.approx(2.0)
    assert m.ego.avoidance_frames == 41
    # the same run, unequipped, ends in a collision
    unequipped = score([make_frame(f.step.frame.index, f.t_s, f.mission.position_m,
                                   [(1, f.step.intruders[0].position_m, (-10.0, 0, 0))]) for f in frames],
                       period_s=dt)
    assert unequipped.outcome is Outcome.COLLISION and unequipped.ego.time_to_rejoin_s is None


# ------------------------------------------------------------------------------------------- missed, false alerts
def test_an_intruder_never_in_view_is_missed_not_a_false_alert():
    frames = head_on(100.0, 0.0, duration_s=6.0)  # never in frame.objects, no detections, no alerts
    m = score(frames)
    assert [(x.object_id, x.reason) for x in m.missed] == [(1, MissReason.NEVER_IN_VIEW)]
    assert m.n_missed == 0  # not "in view and in range, never tracked"
    assert m.alerts.episodes == () and m.alerts.false_alerts_per_hour == 0.0
    assert m.outcome is Outcome.CLEAR


def test_missed_in_view_and_in_range_and_too_small():
    big, tiny = Box(100, 100, 109, 107), Box(300, 200, 301, 201)
    frames = []
    for k in range(20):
        t = 0.1 * k
        frames.append(make_frame(k, t, (t, 0, 100), [(1, (300, 50, 100), (0, 0, 0)), (2, (600, -50, 100), (0, 0, 0))],
                                 objects=[(1, big, 300.0), (2, tiny, 600.0)]))
    m = score(frames, intruders=(info(1), info(2)), period_s=0.1)
    assert {x.object_id: x.reason for x in m.missed} == {1: MissReason.NOT_TRACKED, 2: MissReason.NEVER_IN_RANGE}
    assert m.n_missed == 1
    assert [x.frames_in_view for x in m.intruders] == [20, 20]
    assert [x.frames_in_range for x in m.intruders] == [20, 0]
    # a range limit makes intruder 1 out of range too
    m = score(frames, intruders=(info(1), info(2)), period_s=0.1, config=DaaConfig(max_range_m=200.0))
    assert m.n_missed == 0


def test_a_false_alert_on_a_detection_with_no_intruder():
    """30 s of flight, no intruder; a detection box for frames 10-29 tracked as track 7, alerting from frame 20
    to 24: one alert episode, on nothing: 120 false alerts per hour."""
    dt = 0.1
    clutter = Box(50, 60, 55, 64)
    frames = []
    for k in range(300):
        t = k * dt
        boxes = [clutter] if 10 <= k < 30 else []
        tracks = [make_track(7, t, clutter)] if 14 <= k < 30 else []
        alert = Alert(t, track_ids=(7,)) if 20 <= k < 25 else None
        frames.append(make_frame(k, t, (10 * t, 0, 100), boxes=boxes, tracks=tracks, alert=alert))
    m = score(frames, intruders=(), period_s=dt)
    assert m.outcome is Outcome.CLEAR and m.intruders == () and m.missed == ()
    a = m.alerts
    assert len(a.episodes) == 1 and a.episodes[0].kind is AlertKind.NOTHING
    assert (a.episodes[0].start_frame, a.episodes[0].end_frame) == (20, 24)
    assert a.false_alerts_nothing == 1 and a.true_alerts == 0 and a.false_alerts_non_threat == 0
    assert a.false_alerts_per_hour == pytest.approx(120.0)
    assert m.duration_s == pytest.approx(30.0)


def test_true_and_non_threat_alerts_and_timeliness():
    """Intruder 1 head-on (collision course), intruder 2 passing 200 m to the side; two alert episodes, one on
    each. The first detection, confirmed track and alert of intruder 1 come at known frames."""
    dt = 0.5
    b1, b2 = Box(300, 200, 310, 208), Box(500, 100, 504, 104)
    frames = []
    for k in range(41):
        t = k * dt
        ego = (10.0 * t, 0.0, 100.0)
        p1, p2 = (200.0 - 10.0 * t, 0.0, 100.0), (200.0 - 10.0 * t, 200.0, 100.0)
        objects = [(1, b1, 0.0), (2, b2, 0.0)] if k <= 18 else []
        boxes = [b1] if 4 <= k <= 18 else []
        tracks = [make_track(3, t, b1, TrackStatus.TENTATIVE if k < 6 else TrackStatus.CONFIRMED)] \
            if 4 <= k <= 18 else []
        tracks += [make_track(4, t, b2)] if 2 <= k <= 5 else []
        alert = (Alert(t, track_ids=(4,)) if k == 5 else
                 Alert(t, track_ids=(3,)) if 8 <= k <= 12 else None)
        frames.append(make_frame(k, t, ego, [(1, p1, (-10, 0, 0)), (2, p2, (-10, 0, 0))], objects=objects,
                                 boxes=boxes, tracks=tracks, alert=alert))
    m = score(frames, intruders=(info(1), info(2)), period_s=dt)
    i1, i2 = m.intruders
    assert i1.on_collision_course and not i2.on_collision_course
    assert m.outcome is Outcome.COLLISION
    assert [e.kind for e in m.alerts.episodes] == [AlertKind.NON_THREAT, AlertKind.TRUE]
    assert m.alerts.false_alerts_non_threat == 1 and m.alerts.true_alerts == 1
    assert m.alerts.false_alerts_per_hour == pytest.approx(1 / (41 * dt / 3600))
    fd, ft, fa = i1.first_detection, i1.first_confirmed_track, i1.first_alert
    assert (fd.frame_index, ft.frame_index, fa.frame_index) == (4, 6, 8)
    assert fd.range_m == pytest.approx(200.0 - 20.0 * 2.0)  # closing at 20 m/s from 200 m, t = 2 s
    assert fd.time_to_cpa_s == pytest.approx(8.0) and fa.time_to_cpa_s == pytest.approx(6.0)
    assert fa.time_to_mission_cpa_s == pytest.approx(6.0)
    # NMAC (15 m) entered 0.75 s before the closest approach: lead time 6 - 0.75 s
    assert i1.alert_lead_before_nmac_s == pytest.approx(6.0 - 15.0 / 20.0)
    assert i1.alert_lead_before_cpa_s == pytest.approx(6.0)
    assert i2.first_alert.frame_index == 5 and i2.first_detection is None
    assert m.missed == ()


def test_id_switches_and_fragments():
    box = Box(100, 100, 110, 110)
    frames = []
    for k in range(30):
        t = 0.1 * k
        tid = 1 if k < 10 else 2 if k < 20 else 1
        frames.append(make_frame(k, t, (t, 0, 100), [(1, (300, 0, 100), (0, 0, 0))], objects=[(1, box, 300.0)],
                                 tracks=[make_track(tid, t, box)]))
    im = score(frames, period_s=0.1).intruders[0]
    assert im.track_ids == (1, 2) and im.track_fragments == 2 and im.id_switches == 2
    assert im.frames_tracked == 30


# ------------------------------------------------------------------------------------------- JSON, contracts
def test_to_json_round_trips_and_is_deterministic():
    frames = head_on(10.0, 2.0, duration_s=12.0)
    a, b = score(frames), score(frames)
    ja = json.dumps(a.to_json(), sort_keys=True)
    assert ja == json.dumps(b.to_json(), sort_keys=True)
    back = RunMetrics.from_json(json.loads(ja))
    assert json.dumps(back.to_json(), sort_keys=True) == ja
    assert back == a
    d = json.loads(ja)
    assert d["outcome"] == "nmac" and d["run"]["detector_params"] == {"a": 1.5}
    # non-finite floats are strings: a run never alerting has no lead time (null) and τ-free figures stay finite
    assert d["intruders"][0]["first_alert"] is None
    m = score(head_on(100.0, 0.0, duration_s=3.0))  # ends before the rejoin test: no manoeuvre → null
    assert m.to_json()["ego"]["time_to_rejoin_s"] is None
    with pytest.raises(ValueError, match="schema"):
        RunMetrics.from_json({"outcome": "clear"})
    bad = json.loads(ja)
    bad["outcome"] = "fine"
    with pytest.raises(ValueError, match="metrics.outcome"):
        RunMetrics.from_json(bad)


def test_non_finite_floats_are_written_as_strings():
    frames = []
    for k in range(5):  # a manoeuvre that never rejoins: time to rejoin inf
        t = 0.1 * k
        frames.append(make_frame(k, t, (t, 10.0, 100), mission_p=(t, 0, 100),
                                 applied=VelocityCommand(np.zeros(3))))
    m = score(frames, intruders=(), period_s=0.1)
    assert m.ego.time_to_rejoin_s == math.inf
    j = m.to_json()
    assert j["ego"]["time_to_rejoin_s"] == "inf"
    assert RunMetrics.from_json(json.loads(json.dumps(j))).ego.time_to_rejoin_s == math.inf


def test_outcome_order_and_exit_codes():
    order = [Outcome.CLEAR, Outcome.AVOIDED, Outcome.LOSS_OF_WELL_CLEAR, Outcome.NMAC, Outcome.COLLISION,
             Outcome.CRASHED]
    assert [o.severity for o in order] == list(range(6))
    assert [o.exit_code() for o in order] == [0, 0, 1, 1, 1, 1]
    assert [o.exit_code(Outcome.NMAC) for o in order] == [0, 0, 0, 1, 1, 1]
    assert Outcome.worst([Outcome.NMAC, Outcome.AVOIDED]) is Outcome.NMAC


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="nmac_profile"):
        DaaConfig(nmac_profile="tiny")
    with pytest.raises(ValueError, match="camera_period_s"):
        DaaMonitor((), EGO_R, 0.0)
    mon = DaaMonitor((info(1),), EGO_R, 0.1)
    with pytest.raises(ValueError, match="intruders"):
        mon.update(make_frame(0, 0.0, (0, 0, 100)))
