"""Ego nominal path and intruder trajectories (kinematic: each is a function of time).

Every trajectory answers ``state(t_s) -> (position_m (3,), velocity_mps (3,))`` in the world frame (z up, m).
Intruders are flown kinematically by the simulation from these functions; the ego is flown by its controller and
only *follows* its nominal path (``NominalPath``), which is also what encounters are defined against.

Encounter geometry (``EncounterTrajectory``): let ``p_e``, ``v_e`` be the ego's nominal position and velocity at
``t_cpa_s`` and ψ_e its nominal course (direction of the horizontal part of ``v_e``; the nominal yaw when hovering).
The intruder flies level at ``speed_mps`` on course ψ_e + ``angle_deg`` (counter-clockwise positive, seen from
above), so its velocity ``v_i`` is constant. With ``v_r = v_i - v_e`` horizontal and ``n = ẑ × v_r/|v_r|`` (the
horizontal unit normal to the left of the relative velocity), the intruder is at
``p_e + miss_distance_m·n + vertical_offset_m·ẑ`` at ``t_cpa_s``. If the ego flies its nominal path at constant
velocity around the encounter, the relative position is ``miss·n + vert·ẑ + v_r·(t - t_cpa)``, whose norm is smallest
exactly at ``t_cpa_s``, so the prescribed time and distance (√(miss² + vert²)) are those of closest approach.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from detector.errors import ScenarioError
from scenarios.schema import (
    EgoConfig,
    EncounterKind,
    EncounterSpec,
    IntruderSpec,
    TrajectorySpec,
    TrajectoryType,
    WanderSpec,
    Waypoint,
)

# Default angle (deg) of the intruder's course relative to the ego's, per encounter kind (schema docstring).
DEFAULT_ENCOUNTER_ANGLE_DEG = {
    EncounterKind.HEAD_ON: 180.0,
    EncounterKind.OVERTAKING: 0.0,
    EncounterKind.CROSSING: 90.0,
    EncounterKind.CONVERGING: 45.0,
}


class Trajectory(Protocol):
    """A kinematic trajectory: world position (m, (3,)) and velocity (m/s, (3,)) at time ``t_s``."""

    def state(self, t_s: float) -> tuple[np.ndarray, np.ndarray]: ...


class NominalPath:
    """The ego's scripted path: its velocity set-points (held from each ``t_s`` to the next) integrated exactly
    from the start pose. Before the first set-point the nominal ego hovers at the start position.

    ``source`` names the scenario file for error messages.
    """

    def __init__(self, ego: EgoConfig, source: str = "<scenario>"):
        times = [float(sp.t_s) for sp in ego.path]
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ScenarioError(source, "ego.path[*].t_s", "strictly increasing times", times)
        if any(t < 0 for t in times):
            raise ScenarioError(source, "ego.path[*].t_s", "times >= 0", times)
        self._start_m = np.array(ego.start_position_m, float)
        self._start_yaw_rad = math.radians(ego.start_yaw_deg)
        # Segment k covers [t_k, t_{k+1}); a leading hover segment from t=0 if the first set-point is later.
        t0 = [0.0] if not times or times[0] > 0 else []
        v0 = [np.zeros(3)] if t0 else []
        r0 = [0.0] if t0 else []
        self._t_s = np.array(t0 + times)
        self._v_mps = np.array(v0 + [np.array(sp.velocity_mps, float) for sp in ego.path]).reshape(-1, 3)
        self._yaw_rate_radps = np.array(r0 + [math.radians(sp.yaw_rate_dps) for sp in ego.path])
        # Position and yaw at the start of each segment (exact integration of piecewise-constant rates).
        dt = np.diff(self._t_s)
        self._p_m = self._start_m + np.vstack([np.zeros(3), np.cumsum(self._v_mps[:-1] * dt[:, None], axis=0)])
        self._yaw_rad = self._start_yaw_rad + np.concatenate([[0.0], np.cumsum(self._yaw_rate_radps[:-1] * dt)])
        self._t_list = self._t_s.tolist()
        self._yaw_list = self._yaw_rad.tolist()
        self._yaw_rate_list = self._yaw_rate_radps.tolist()

    def _segment(self, t_s: float) -> int:
        # bisect on a list: np.searchsorted(side="right") on the same floats, without numpy's call overhead
        return max(bisect.bisect_right(self._t_list, t_s) - 1, 0)

    def segment_index(self, t_s: float) -> int:
        """Index of the set-point segment in force at ``t_s`` (0 = the first, or the leading hover)."""
        return self._segment(t_s)

    def state(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Nominal position (m) and velocity (m/s) at ``t_s`` (t_s >= 0)."""
        k = self._segment(t_s)
        tau = max(t_s - self._t_list[k], 0.0)
        return self._p_m[k] + self._v_mps[k] * tau, self._v_mps[k].copy()

    def yaw(self, t_s: float) -> tuple[float, float]:
        """Nominal yaw (rad, unwrapped) and yaw rate (rad/s) at ``t_s``."""
        k = self._segment(t_s)
        tau = max(t_s - self._t_list[k], 0.0)
        return self._yaw_list[k] + self._yaw_rate_list[k] * tau, self._yaw_rate_list[k]

    def course_rad(self, t_s: float) -> float:
        """Direction of the nominal horizontal velocity at ``t_s`` (rad); the nominal yaw when hovering."""
        _, v = self.state(t_s)
        if math.hypot(v[0], v[1]) < 1e-6:
            return self.yaw(t_s)[0]
        return math.atan2(v[1], v[0])


class EncounterTrajectory:
    """Straight, constant-velocity intruder path defined relative to the ego's nominal path (module docstring)."""

    def __init__(self, spec: EncounterSpec, nominal: NominalPath, *, source: str = "<scenario>", key: str = ""):
        if not spec.speed_mps >= 0:
            raise ScenarioError(source, f"{key}.speed_mps", "a speed >= 0 m/s", spec.speed_mps)
        angle_deg = DEFAULT_ENCOUNTER_ANGLE_DEG[spec.kind] if spec.angle_deg is None else float(spec.angle_deg)
        self.t_cpa_s = float(spec.t_cpa_s)
        p_e, v_e = nominal.state(self.t_cpa_s)
        course = nominal.course_rad(self.t_cpa_s) + math.radians(angle_deg)
        self.velocity_mps = np.array([spec.speed_mps * math.cos(course), spec.speed_mps * math.sin(course), 0.0])
        v_rel = self.velocity_mps[:2] - v_e[:2]
        speed_rel = float(np.hypot(*v_rel))
        if speed_rel < 1e-3:
            raise ScenarioError(
                source,
                key,
                "an intruder velocity different from the ego's nominal velocity at t_cpa_s (else there is no "
                "closest approach)",
                f"relative speed {speed_rel:.4g} m/s (kind {spec.kind.value}, angle {angle_deg} deg, "
                f"speed {spec.speed_mps} m/s)",
            )
        normal = np.array([-v_rel[1], v_rel[0], 0.0]) / speed_rel  # ẑ × v̂_rel: left of the relative velocity
        self.position_at_cpa_m = p_e + spec.miss_distance_m * normal + np.array([0.0, 0.0, spec.vertical_offset_m])
        self.angle_deg = angle_deg

    def state(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        return self.position_at_cpa_m + self.velocity_mps * (t_s - self.t_cpa_s), self.velocity_mps.copy()


class WaypointTrajectory:
    """Timed positions, linearly interpolated; held at the first before it and at the last after it."""

    def __init__(self, waypoints: tuple[Waypoint, ...], *, source: str = "<scenario>", key: str = ""):
        if not waypoints:
            raise ScenarioError(source, f"{key}.waypoints", "at least one waypoint", waypoints)
        self._t_s = np.array([w.t_s for w in waypoints], float)
        if np.any(np.diff(self._t_s) <= 0):
            raise ScenarioError(source, f"{key}.waypoints[*].t_s", "strictly increasing times", self._t_s.tolist())
        self._p_m = np.array([w.position_m for w in waypoints], float).reshape(-1, 3)

    def state(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        if t_s <= self._t_s[0] or len(self._t_s) == 1:
            return self._p_m[0].copy(), np.zeros(3)
        if t_s >= self._t_s[-1]:
            return self._p_m[-1].copy(), np.zeros(3)
        k = int(np.searchsorted(self._t_s, t_s, side="right")) - 1
        dt = self._t_s[k + 1] - self._t_s[k]
        v = (self._p_m[k + 1] - self._p_m[k]) / dt
        return self._p_m[k] + v * (t_s - self._t_s[k]), v


class SampledTrajectory:
    """A trajectory tabulated at a fixed step and linearly interpolated; before its start it is at its first point
    (moving with the first segment's velocity), after its end it holds the last point (at rest)."""

    def __init__(self, t0_s: float, dt_s: float, positions_m: np.ndarray):
        self._t0_s = t0_s
        self._dt_s = dt_s
        self._p_m = np.asarray(positions_m, float)
        self._v_mps = np.vstack([np.diff(self._p_m, axis=0) / dt_s, np.zeros((1, 3))])

    def state(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        x = (t_s - self._t0_s) / self._dt_s
        n = len(self._p_m)
        if x <= 0:
            return self._p_m[0].copy(), self._v_mps[0].copy()
        if x >= n - 1:
            return self._p_m[-1].copy(), np.zeros(3)
        k = int(x)
        f = x - k
        return self._p_m[k] + f * (self._p_m[k + 1] - self._p_m[k]), self._v_mps[k].copy()


WANDER_TURN_TAU_S = 2.0  # correlation time of the turn rate (OU process)
WANDER_TURN_SIGMA_RADPS = 0.6  # stationary std of the turn rate
WANDER_Z_TAU_S = 5.0  # correlation time of the altitude offset
WANDER_CHUNK_S = 10.0  # the continuation is generated this many seconds at a time


class WanderTrajectory:
    """Seeded smooth random flight around ``spec.center_m`` within about ``spec.radius_m`` at ``spec.speed_mps``,
    defined for every t >= 0 (before 0: at its start point, moving with its first velocity).

    The turn rate is an Ornstein–Uhlenbeck process (correlation time ``WANDER_TURN_TAU_S``), so the heading wanders
    smoothly as a soaring or foraging bird's does; outside 70 % of the radius a proportional pull turns the heading
    back towards the centre. Altitude is a second OU process around the centre's height (±radius/4). The path is
    integrated at ``dt_s`` and linearly interpolated (velocity: the step's constant velocity).

    Random numbers: the start point, heading and the steps' noise up to ``horizon_s`` + 1 s come from ``rng`` (drawn
    at construction, in that order; nothing later). Beyond that horizon the same process continues with noise from
    an independent generator ``rng.bit_generator.jumped()`` (taken at construction without consuming any of
    ``rng``'s draws), generated ``WANDER_CHUNK_S`` at a time on demand, so the path is the same function of the
    seed whatever times are asked for first.
    """

    def __init__(self, spec: WanderSpec, rng: np.random.Generator, horizon_s: float, *, dt_s: float = 0.02):
        self.spec = spec
        self._dt_s = float(dt_s)
        n = int(math.ceil((horizon_s + 1.0) / dt_s)) + 1
        self._centre = np.array(spec.center_m, float)
        r0 = spec.radius_m * 0.5 * math.sqrt(rng.uniform())
        a0 = rng.uniform(0, 2 * math.pi)
        p = self._centre + np.array([r0 * math.cos(a0), r0 * math.sin(a0), 0.0])
        heading = rng.uniform(0, 2 * math.pi)
        self._z_sigma = max(spec.radius_m / 4.0, 0.0)
        # Exact OU discretisation: x_{k+1} = a·x_k + σ·sqrt(1 - a²)·N(0,1), stationary std σ.
        self._a_turn = math.exp(-dt_s / WANDER_TURN_TAU_S)
        self._a_z = math.exp(-dt_s / WANDER_Z_TAU_S)
        noise = rng.standard_normal((n, 2))
        self._continuation = np.random.Generator(rng.bit_generator.jumped())
        self._state = (p, heading, 0.0, 0.0)  # position, heading, turn rate, altitude offset
        self._p_m = self._integrate(noise)
        self._v_mps = np.diff(self._p_m, axis=0) / self._dt_s

    def _integrate(self, noise: np.ndarray) -> np.ndarray:
        """Rows of positions for each noise row, continuing from ``self._state`` (updated)."""
        spec, centre, dt_s = self.spec, self._centre, self._dt_s
        a_turn, a_z, z_sigma = self._a_turn, self._a_z, self._z_sigma
        p, heading, turn, dz = self._state
        out = np.empty((len(noise), 3))
        for k in range(len(noise)):
            out[k] = p
            turn = a_turn * turn + WANDER_TURN_SIGMA_RADPS * math.sqrt(1 - a_turn**2) * noise[k, 0]
            off = p[:2] - centre[:2]
            dist = float(np.hypot(*off))
            pull = 0.0
            if spec.radius_m > 0 and dist > 0.7 * spec.radius_m:
                home = math.atan2(-off[1], -off[0])
                err = math.atan2(math.sin(home - heading), math.cos(home - heading))
                pull = 1.5 * err * min((dist - 0.7 * spec.radius_m) / (0.3 * spec.radius_m), 1.0)
            heading += (turn + pull) * dt_s
            dz = a_z * dz + z_sigma * math.sqrt(1 - a_z**2) * noise[k, 1]
            vz = (centre[2] + dz - p[2]) / 2.0  # climb towards the wandering altitude with a 2 s time constant
            p = p + dt_s * np.array([spec.speed_mps * math.cos(heading), spec.speed_mps * math.sin(heading), vz])
        self._state = (p, heading, turn, dz)
        return out

    def _extend_to(self, k: int) -> None:
        """Generate rows until row ``k + 1`` exists (the segment from row k has a velocity)."""
        while len(self._p_m) < k + 2:
            m = int(math.ceil(WANDER_CHUNK_S / self._dt_s))
            rows = self._integrate(self._continuation.standard_normal((m, 2)))
            self._p_m = np.vstack([self._p_m, rows])
            self._v_mps = np.diff(self._p_m, axis=0) / self._dt_s

    def state(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        x = t_s / self._dt_s
        if x <= 0:
            return self._p_m[0].copy(), self._v_mps[0].copy()
        k = int(x)
        if k + 1 >= len(self._p_m):
            self._extend_to(k)
        f = x - k
        return self._p_m[k] + f * (self._p_m[k + 1] - self._p_m[k]), self._v_mps[k].copy()


def wander_trajectory(spec: WanderSpec, rng: np.random.Generator, duration_s: float,
                      *, dt_s: float = 0.02) -> WanderTrajectory:
    """A ``WanderTrajectory`` whose first ``duration_s`` + 1 s are drawn from ``rng`` (see the class)."""
    return WanderTrajectory(spec, rng, duration_s, dt_s=dt_s)


class OffsetTrajectory:
    """A flock member: the leader's trajectory plus a fixed offset and a slow individual bob (sinusoids)."""

    def __init__(self, base: Trajectory, offset_m: np.ndarray, bob_amplitude_m: np.ndarray,
                 bob_hz: np.ndarray, bob_phase_rad: np.ndarray):
        self._base = base
        self._offset_m = np.asarray(offset_m, float)
        self._amp = np.asarray(bob_amplitude_m, float)
        self._w = 2 * np.pi * np.asarray(bob_hz, float)
        self._phase = np.asarray(bob_phase_rad, float)

    def state(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        p, v = self._base.state(t_s)
        arg = self._w * t_s + self._phase
        return p + self._offset_m + self._amp * np.sin(arg), v + self._amp * self._w * np.cos(arg)


def build_trajectories(spec: IntruderSpec, nominal: NominalPath, rng: np.random.Generator, duration_s: float,
                       *, source: str = "<scenario>", key: str = "intruders[0]") -> list[Trajectory]:
    """One trajectory per member of intruder ``spec`` (``spec.count`` of them for a flock), in member order.

    ``rng`` is this intruder's own generator (drawn for wandering and the flock's offsets); ``key`` is the
    intruder's key path in the scenario, for error messages.
    """
    traj: TrajectorySpec = spec.trajectory
    tkey = f"{key}.trajectory"
    if traj.type is TrajectoryType.ENCOUNTER:
        if traj.encounter is None:
            raise ScenarioError(source, f"{tkey}.encounter", "an encounter block for type 'encounter'", None)
        base: Trajectory = EncounterTrajectory(traj.encounter, nominal, source=source, key=f"{tkey}.encounter")
    elif traj.type is TrajectoryType.WAYPOINTS:
        base = WaypointTrajectory(traj.waypoints, source=source, key=tkey)
    elif traj.type is TrajectoryType.WANDER:
        if traj.wander is None:
            raise ScenarioError(source, f"{tkey}.wander", "a wander block for type 'wander'", None)
        base = wander_trajectory(traj.wander, rng, duration_s)
    else:  # pragma: no cover - the enum is closed
        raise ScenarioError(source, f"{tkey}.type", "encounter, waypoints or wander", traj.type)
    if spec.count < 1:
        raise ScenarioError(source, f"{key}.count", "an integer >= 1", spec.count)
    if spec.count == 1:
        return [base]
    # Flock: the first member flies the trajectory itself; the others sit at seeded offsets inside a flattened
    # ball of radius spread_m (flocks are wider than tall) and bob slowly so they do not move rigidly.
    members: list[Trajectory] = [base]
    for _ in range(spec.count - 1):
        d = rng.standard_normal(3) * np.array([1.0, 1.0, 0.35])
        d *= spec.spread_m * rng.uniform() ** (1 / 3) / max(np.linalg.norm(d), 1e-9)
        amp = 0.08 * spec.spread_m * rng.uniform(0.5, 1.0, 3)
        members.append(OffsetTrajectory(base, d, amp, rng.uniform(0.15, 0.5, 3), rng.uniform(0, 2 * np.pi, 3)))
    return members


def heading_quat_wxyz(velocity_mps: np.ndarray, fallback_yaw_rad: float) -> tuple[np.ndarray, float]:
    """Orientation (w, x, y, z) whose body +x points along ``velocity_mps`` (yaw, then pitch; no roll) and the
    yaw used. Below 0.05 m/s the yaw is ``fallback_yaw_rad`` and the body is level."""
    v = np.asarray(velocity_mps, float)
    vh = math.hypot(v[0], v[1])
    if math.hypot(vh, v[2]) < 0.05:
        yaw, pitch = fallback_yaw_rad, 0.0
    else:
        yaw = math.atan2(v[1], v[0]) if vh > 1e-6 else fallback_yaw_rad
        pitch = -math.atan2(v[2], vh)  # positive pitch about +y is nose down
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    # q = q_z(yaw) ⊗ q_y(pitch)
    return np.array([cy * cp, -sy * sp, cy * sp, sy * cp]), yaw


@dataclass(frozen=True)
class IntruderMember:
    """One kinematic intruder body: its object id, the spec it came from and its trajectory."""

    object_id: int
    spec: IntruderSpec
    trajectory: Trajectory
    member_index: int  # 0 for the leader (or a single intruder), 1.. for the other flock members
    spec_index: int = 0  # index of ``spec`` in the scenario's intruders
