"""The avoidance policies' decisions on hand-made observations (no simulator): the escape rule's directions, the
hold after a threat, the baseline's threat test and the oracle's closest-approach test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from detector.types import CameraIntrinsics
from sim.loop.policies import (
    BaselineConfig,
    BaselinePolicy,
    NonePolicy,
    OraclePolicy,
    make_policy,
    policy_names,
)
from sim.loop.types import EgoEstimate, PolicyObservation, Track, TrackStatus
from sim.types import CommandEnvelope, EgoState, IntruderKind, IntruderState, MissionReference

ENVELOPE = CommandEnvelope()
INTRINSICS = CameraIntrinsics.from_hfov(640, 480, 60.0)


def observation(t_s=1.0, tracks=(), truth=None, mission_velocity=(6.0, 0.0, 0.0)):
    ego = EgoState(t_s, np.array([0.0, 0.0, 100.0]), np.array(mission_velocity, float), np.array([1.0, 0, 0, 0]),
                   np.zeros(3))
    return PolicyObservation(
        t_s=t_s, frame_index=int(t_s * 30), ego=EgoEstimate(t_s, ego.position_m, ego.velocity_mps, ego.quat_wxyz),
        mission=MissionReference(t_s, ego.position_m, np.array(mission_velocity, float), 0.0), tracks=tuple(tracks),
        envelope=ENVELOPE, intrinsics=INTRINSICS, rotation_cam_from_body=np.eye(3), truth=truth,
        true_ego=ego if truth is not None else None,
    )  # fmt: skip


def track(az_deg=10.0, el_deg=2.0, size=0.02, size_rate=0.004, az_rate=0.0, status=TrackStatus.CONFIRMED, tid=1):
    tau = size / size_rate if size_rate > 0 else math.inf
    return Track(tid, 1.0, status, math.radians(az_deg), math.radians(el_deg), az_rate, 0.0, size, size_rate, tau,
                 20, 20, 0, 1.0)


def test_registry_and_unknown_names():
    assert policy_names() == ["baseline", "none", "oracle"]
    with pytest.raises(ValueError, match="unknown policy 'bogus'"):
        make_policy("bogus")
    with pytest.raises(ValueError, match="unknown parameter"):
        make_policy("baseline", {"tau": 3})
    p = make_policy("baseline", {"tau_alert_s": 3.0, "escape": {"hold_s": 0.5}})
    assert p.config.tau_alert_s == 3.0 and p.config.escape.hold_s == 0.5
    with pytest.raises(ValueError, match="tau_alert_s: expected a finite number > 0"):
        BaselineConfig(tau_alert_s=-1.0)


def test_none_policy_flies_the_mission_and_never_alerts():
    p = NonePolicy()
    assert p.act(observation(tracks=[track()])) is None and p.alert is None


def test_baseline_turns_away_and_descends_from_a_threat_left_and_above():
    p = BaselinePolicy()
    cmd = p.act(observation(tracks=[track(az_deg=10.0, el_deg=2.0)]))
    assert p.alert is not None and p.alert.track_ids == (1,)
    v = cmd.velocity_mps
    assert v[1] < 0, "a threat left of the course: turn right (towards -y)"
    assert v[2] == pytest.approx(-ENVELOPE.max_descent_rate_mps), "a threat above: descend"
    assert math.degrees(math.atan2(v[1], v[0])) == pytest.approx(-60.0)
    # the camera turns towards the threat (10 deg left of the heading): 1.5/s x 10 deg
    assert cmd.yaw_rate_radps == pytest.approx(p.config.escape.yaw_gain_per_s * math.radians(10.0))


def test_baseline_threat_right_and_below_turns_left_and_climbs():
    cmd = BaselinePolicy().act(observation(tracks=[track(az_deg=-10.0, el_deg=-3.0)]))
    assert cmd.velocity_mps[1] > 0 and cmd.velocity_mps[2] == pytest.approx(ENVELOPE.max_climb_rate_mps)


def test_head_on_threat_is_passed_on_the_right():
    cmd = BaselinePolicy().act(observation(tracks=[track(az_deg=2.0)]))
    assert cmd.velocity_mps[1] < 0
    cmd = BaselinePolicy().act(observation(tracks=[track(az_deg=-2.0)]))
    assert cmd.velocity_mps[1] < 0


def test_baseline_ignores_tentative_shrinking_distant_and_passing_tracks():
    p = BaselinePolicy()
    assert p.act(observation(tracks=[track(status=TrackStatus.TENTATIVE)])) is None
    assert p.act(observation(tracks=[track(size_rate=-0.001)])) is None  # receding
    assert p.act(observation(tracks=[track(size=0.02, size_rate=0.001)])) is None  # τ = 20 s > 8 s
    # λ̇ = 0.2 rad/s, τ = 5 s, θ = 0.02 rad: predicted miss 0.2·5·1/0.02 = 50 m > 20 m
    passing = track(el_deg=0.0, az_rate=0.2)
    assert p.predicted_miss_m(passing) == pytest.approx(50.0)
    assert p.act(observation(tracks=[passing])) is None and p.alert is None


def test_the_manoeuvre_is_held_past_the_expected_closest_approach_then_the_mission_resumes():
    p = BaselinePolicy()
    hold = p.config.escape.hold_s
    threat = track()  # τ = 5 s: closest approach expected at t = 6 s
    first = p.act(observation(t_s=1.0, tracks=[threat]))
    held = p.act(observation(t_s=1.0 + threat.tau_s + hold - 0.01))  # the track was lost meanwhile
    assert held is not None and np.array_equal(held.velocity_mps, first.velocity_mps)
    assert held.yaw_rate_radps == 0.0, "with the threat unseen the heading is steady"
    assert p.alert is None, "holding is not alerting"
    assert p.act(observation(t_s=1.0 + threat.tau_s + hold + 0.05)) is None


def _intruder(p, v, oid=1):
    return IntruderState(oid, IntruderKind.UAV, np.array(p, float), np.array(v, float))


def test_oracle_policy_reacts_to_a_collision_course_only():
    p = OraclePolicy()
    ego_p = np.array([0.0, 0.0, 100.0])
    # head-on at 40 m, closing 10 m/s, 1 m above: closest approach in 4 s inside 20 m x 8 m
    threat = _intruder(ego_p + [40.0, 0.0, 1.0], [-4.0, 0.0, 0.0])
    cmd = p.act(observation(truth=(threat,)))
    assert p.alert is not None and p.alert.object_ids == (1,)
    assert cmd.velocity_mps[1] < 0 and cmd.velocity_mps[2] < 0
    # the same intruder passing 40 m to the side is no threat
    p.reset()
    assert p.act(observation(truth=(_intruder(ego_p + [40.0, 40.0, 1.0], [-4.0, 0.0, 0.0]),))) is None
    # nor one whose closest approach is beyond the horizon (80 m at 10 m/s = 8 s + a little)
    assert p.act(observation(truth=(_intruder(ego_p + [85.0, 0.0, 1.0], [-4.0, 0.0, 0.0]),))) is None


def test_oracle_policy_needs_the_truth():
    with pytest.raises(ValueError, match="expected the true states"):
        OraclePolicy().act(observation())
