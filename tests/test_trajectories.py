"""Ego nominal path and intruder trajectories: pure geometry, no MuJoCo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from detector.errors import ScenarioError
from scenarios.schema import (
    EgoConfig,
    EncounterKind,
    EncounterSpec,
    IntruderSpec,
    TrajectorySpec,
    TrajectoryType,
    VelocitySetpoint,
    WanderSpec,
    Waypoint,
)
from sim.controller import quat_to_matrix
from sim.trajectories import (
    DEFAULT_ENCOUNTER_ANGLE_DEG,
    EncounterTrajectory,
    NominalPath,
    WaypointTrajectory,
    build_trajectories,
    heading_quat_wxyz,
    wander_trajectory,
)


def _ego(*setpoints: VelocitySetpoint, start=(10.0, -5.0, 30.0), yaw_deg=0.0) -> EgoConfig:
    return EgoConfig(start_position_m=start, start_yaw_deg=yaw_deg, path=tuple(setpoints))


def test_nominal_path_integrates_setpoints_exactly():
    path = NominalPath(_ego(VelocitySetpoint(1.0, (4.0, 0.0, 0.0), 10.0), VelocitySetpoint(3.0, (0.0, 2.0, -1.0))))
    # hover before the first set-point, then 4 m/s for 2 s (8 m), then (0, 2, -1) m/s
    p, v = path.state(0.5)
    np.testing.assert_allclose(p, [10.0, -5.0, 30.0])
    np.testing.assert_allclose(v, 0.0)
    p, v = path.state(2.0)
    np.testing.assert_allclose(p, [14.0, -5.0, 30.0])
    p, v = path.state(4.5)
    np.testing.assert_allclose(p, [18.0, -2.0, 28.5])
    np.testing.assert_allclose(v, [0.0, 2.0, -1.0])
    yaw, rate = path.yaw(2.5)
    assert yaw == pytest.approx(math.radians(15.0)) and rate == pytest.approx(math.radians(10.0))
    assert path.yaw(10.0)[0] == pytest.approx(math.radians(20.0))  # yaw rate held 1..3 s only


def test_nominal_path_rejects_unordered_times():
    with pytest.raises(ScenarioError, match="ego.path"):
        NominalPath(_ego(VelocitySetpoint(2.0, (1, 0, 0)), VelocitySetpoint(1.0, (2, 0, 0))), "x.yaml")


@pytest.mark.parametrize("kind", list(EncounterKind))
@pytest.mark.parametrize("miss_m, vert_m", [(0.0, 0.0), (6.0, 0.0), (-4.0, 2.5)])
def test_encounter_reaches_prescribed_cpa_against_nominal_path(kind, miss_m, vert_m):
    nominal = NominalPath(_ego(VelocitySetpoint(0.0, (6.0, 3.0, 0.0)), yaw_deg=20.0))
    speed = 12.0 if kind is EncounterKind.OVERTAKING else 9.0
    spec = EncounterSpec(kind, speed, t_cpa_s=7.0, miss_distance_m=miss_m, vertical_offset_m=vert_m)
    traj = EncounterTrajectory(spec, nominal)
    ts = np.linspace(0.0, 14.0, 14001)
    d = np.array([np.linalg.norm(traj.state(t)[0] - nominal.state(t)[0]) for t in ts])
    assert ts[np.argmin(d)] == pytest.approx(7.0, abs=1e-3)
    assert d.min() == pytest.approx(math.hypot(miss_m, vert_m), abs=1e-6)
    # course relative to the ego's: the kind's default angle, counter-clockwise
    _, v_e = nominal.state(7.0)
    _, v_i = traj.state(7.0)
    rel_deg = math.degrees(math.atan2(v_i[1], v_i[0]) - math.atan2(v_e[1], v_e[0]))
    assert (rel_deg - DEFAULT_ENCOUNTER_ANGLE_DEG[kind] + 180) % 360 - 180 == pytest.approx(0.0, abs=1e-9)
    assert np.linalg.norm(v_i) == pytest.approx(speed)
    # the vertical offset is up, the miss is horizontal
    p_i, _ = traj.state(7.0)
    assert p_i[2] - nominal.state(7.0)[0][2] == pytest.approx(vert_m)


def test_encounter_positive_miss_passes_left_of_relative_velocity():
    nominal = NominalPath(_ego(VelocitySetpoint(0.0, (8.0, 0.0, 0.0))))
    traj = EncounterTrajectory(EncounterSpec(EncounterKind.HEAD_ON, 8.0, 5.0, miss_distance_m=5.0), nominal)
    # head-on: relative velocity is -x; its left is -y, so the intruder passes on the ego's right
    assert (traj.state(5.0)[0] - nominal.state(5.0)[0])[1] == pytest.approx(-5.0)


def test_encounter_with_zero_relative_velocity_is_a_scenario_error():
    nominal = NominalPath(_ego(VelocitySetpoint(0.0, (8.0, 0.0, 0.0))))
    with pytest.raises(ScenarioError, match="relative speed"):
        EncounterTrajectory(EncounterSpec(EncounterKind.OVERTAKING, 8.0, 5.0), nominal, source="s.yaml",
                            key="intruders[0].trajectory.encounter")


def test_waypoints_interpolate_and_hold():
    traj = WaypointTrajectory((Waypoint(1.0, (0, 0, 10)), Waypoint(3.0, (10, 0, 12)), Waypoint(4.0, (10, 5, 12))))
    np.testing.assert_allclose(traj.state(0.0)[0], [0, 0, 10])
    np.testing.assert_allclose(traj.state(0.0)[1], 0.0)
    np.testing.assert_allclose(traj.state(2.0)[0], [5, 0, 11])
    np.testing.assert_allclose(traj.state(2.0)[1], [5, 0, 1])
    np.testing.assert_allclose(traj.state(3.5)[0], [10, 2.5, 12])
    np.testing.assert_allclose(traj.state(9.0)[0], [10, 5, 12])
    np.testing.assert_allclose(traj.state(9.0)[1], 0.0)


def test_wander_is_seeded_smooth_and_stays_near_its_centre():
    spec = WanderSpec(center_m=(50.0, 20.0, 35.0), radius_m=15.0, speed_mps=8.0)
    a = wander_trajectory(spec, np.random.default_rng(3), 60.0)
    b = wander_trajectory(spec, np.random.default_rng(3), 60.0)
    c = wander_trajectory(spec, np.random.default_rng(4), 60.0)
    ts = np.arange(0.0, 60.0, 0.1)
    pa = np.array([a.state(t)[0] for t in ts])
    np.testing.assert_array_equal(pa, np.array([b.state(t)[0] for t in ts]))
    assert np.abs(pa - np.array([c.state(t)[0] for t in ts])).max() > 1.0
    horiz = np.hypot(pa[:, 0] - 50.0, pa[:, 1] - 20.0)
    assert horiz.max() < 1.5 * spec.radius_m
    assert np.abs(pa[:, 2] - 35.0).max() < spec.radius_m
    va = np.array([a.state(t)[1] for t in ts])
    np.testing.assert_allclose(np.hypot(va[:, 0], va[:, 1]), spec.speed_mps, rtol=1e-6)
    heading = np.unwrap(np.arctan2(va[:, 1], va[:, 0]))
    assert np.abs(np.diff(heading)).max() < 0.5  # < 5 rad/s turn rate over 0.1 s: no jumps


def test_flock_members_are_spread_and_individual():
    nominal = NominalPath(_ego(VelocitySetpoint(0.0, (5.0, 0.0, 0.0))))
    spec = IntruderSpec(kind="bird", count=6, spread_m=4.0, trajectory=TrajectorySpec(
        TrajectoryType.WAYPOINTS, waypoints=(Waypoint(0.0, (40, 0, 30)), Waypoint(10.0, (40, 60, 30)))))
    members = build_trajectories(spec, nominal, np.random.default_rng(0), 10.0)
    assert len(members) == 6
    pos = np.array([m.state(5.0)[0] for m in members])
    leader = pos[0]
    dist = np.linalg.norm(pos[1:] - leader, axis=1)
    assert np.all(dist < 4.0 * 1.3) and len(np.unique(np.round(pos, 6), axis=0)) == 6
    # they fly with the flock, not rigidly: relative positions change over time
    rel0 = np.array([m.state(0.0)[0] for m in members]) - np.array(members[0].state(0.0)[0])
    rel5 = pos - leader
    assert np.abs(rel5 - rel0).max() > 0.05


@pytest.mark.parametrize("v", [(3.0, 0.0, 0.0), (0.0, -2.0, 1.0), (-4.0, 4.0, -2.0)])
def test_heading_quat_points_body_x_along_velocity(v):
    q, _ = heading_quat_wxyz(np.array(v), 0.0)
    x_body = quat_to_matrix(q)[:, 0]
    np.testing.assert_allclose(x_body, np.array(v) / np.linalg.norm(v), atol=1e-12)
    assert quat_to_matrix(q)[2, 1] == pytest.approx(0.0, abs=1e-12)  # no roll: body y stays horizontal


def test_wander_is_defined_long_after_its_horizon_whatever_is_asked_first():
    """Birds keep wandering at 10 × the horizon (they froze 1 s after it before), continuously across the horizon,
    and the continuation is the same function of the seed whichever times are asked for first."""
    spec = WanderSpec(center_m=(0.0, 0.0, 30.0), radius_m=20.0, speed_mps=8.0)
    horizon = 5.0
    a = wander_trajectory(spec, np.random.default_rng(11), horizon)
    b = wander_trajectory(spec, np.random.default_rng(11), horizon)
    late = 10 * horizon
    pb_late, vb_late = b.state(late)  # b: the far future first
    ts = np.arange(0.0, late + 1e-9, 0.01)
    pa = np.array([a.state(t)[0] for t in ts])
    va = np.array([a.state(t)[1] for t in ts])
    np.testing.assert_array_equal(pa[-1], pb_late)
    np.testing.assert_array_equal(va[-1], vb_late)
    np.testing.assert_array_equal(np.array([b.state(t)[0] for t in ts]), pa)
    np.testing.assert_allclose(np.hypot(va[:, 0], va[:, 1]), spec.speed_mps, rtol=1e-6)  # never at rest
    step = np.linalg.norm(np.diff(pa, axis=0), axis=1)
    assert step.max() < 1.5 * spec.speed_mps * 0.01  # continuous, also across the horizon + 1 s
    late_part = pa[ts > horizon + 2.0]
    assert np.hypot(late_part[:, 0], late_part[:, 1]).max() < 1.5 * spec.radius_m  # still homing to the centre
    assert np.ptp(late_part[:, 0]) > spec.radius_m / 2  # and really moving about


def test_wander_within_its_horizon_does_not_depend_on_the_continuation():
    spec = WanderSpec(center_m=(5.0, 0.0, 20.0), radius_m=10.0, speed_mps=6.0)
    short = wander_trajectory(spec, np.random.default_rng(2), 3.0)
    short.state(40.0)  # generating the continuation changes nothing before the horizon
    fresh = wander_trajectory(spec, np.random.default_rng(2), 3.0)
    for t in np.arange(0.0, 4.0, 0.013):
        np.testing.assert_array_equal(short.state(t)[0], fresh.state(t)[0])
