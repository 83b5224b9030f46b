"""Cascaded quadrotor flight controller: velocity → attitude → body rate → motor mixing.

Tracks a world-frame velocity and yaw-rate set-point (``VelocityCommand``), as a PX4-style multicopter controller in
velocity mode does. Each loop is a proportional (velocity: PI) controller whose bandwidth is a few times below the
next inner one (velocity ≈ 2 rad/s, attitude ≈ 7 rad/s, rate ≈ 20 rad/s, motors 1/0.03 s ≈ 33 rad/s), so the
cascade is stable with the 30 ms motor lag and one control period of delay.

* Velocity loop: desired acceleration ``a = Kv·(v* − v) + Ki·∫(v* − v)``, plus a feed-forward that cancels the
  airframe drag at the current velocity; the horizontal part is limited so the tilt stays under ``max_tilt_deg``
  and the vertical part to ``±max_vertical_accel_mps2``. The thrust vector ``f = m·(a + g·ẑ) − drag`` fixes the
  desired body z axis (this is why the vehicle pitches nose-down to accelerate forward and leans into drag).
* Attitude loop: desired rotation from the body z axis and the yaw set-point (integrated from the commanded yaw rate,
  or given); body-rate set-point from the quaternion error, ``ω* = 2·K_att·sign(q_e.w)·q_e.xyz`` + yaw-rate
  feed-forward, clamped to the vehicle's rate limits.
* Rate loop: ``τ = J·K_rate·(ω* − ω) + ω × Jω``.
* Mixer: thrust and torques to the four motor thrusts (N) with saturation handled in priority order roll/pitch,
  then collective thrust, then yaw (as PX4's airmode-less mixer does): a saturating yaw demand is given up first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detector.geometry import matrix_from_quat_wxyz, quat_wxyz_from_matrix
from sim.models import GRAVITY_MPS2, QuadrotorParams
from sim.types import VelocityCommand


@dataclass(frozen=True)
class ControllerGains:
    """Loop gains (1/s unless stated) and limits of the cascade."""

    velocity_p: float = 2.0
    velocity_i: float = 1.0
    velocity_i_limit_mps2: float = 2.0  # clamp on the integral term's acceleration
    velocity_i_window_mps: float = 1.0  # integrate the velocity error only where |error| is below this
    attitude_p_roll_pitch: float = 7.0
    attitude_p_yaw: float = 3.0
    rate_p_roll_pitch: float = 20.0
    rate_p_yaw: float = 8.0
    max_tilt_deg: float = 35.0
    max_vertical_accel_mps2: float = 4.0
    max_rate_roll_pitch_dps: float = 220.0
    max_rate_yaw_dps: float = 120.0


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (w, x, y, z) quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3×3) of a unit (w, x, y, z) quaternion (MuJoCo keeps the ego's at unit norm)."""
    return matrix_from_quat_wxyz(q, normalise=False)


def attitude_from_thrust(thrust_dir: np.ndarray, yaw_rad: float) -> np.ndarray:
    """Rotation (3×3, body→world) whose body z is ``thrust_dir`` and whose heading is ``yaw_rad`` (body x in the
    vertical plane of the yaw direction)."""
    z_b = np.asarray(thrust_dir, float) / np.linalg.norm(thrust_dir)
    x_c = np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
    y_b = np.cross(z_b, x_c)
    y_b /= np.linalg.norm(y_b)
    x_b = np.cross(y_b, z_b)
    return np.column_stack([x_b, y_b, z_b])


def wrap_pi(a: float) -> float:
    """Angle wrapped to [-π, π)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


class Mixer:
    """Body thrust and torques → four motor thrusts (N), with saturation priorities (module docstring)."""

    def __init__(self, params: QuadrotorParams, thrust_max_n: float):
        pos = params.rotor_positions_m()
        spin = params.rotor_spin_signs()
        c = params.yaw_torque_per_thrust_m
        # Rows: total thrust, torque x, torque y, torque z; a thrust T at (x, y) along +z gives torque (y·T, −x·T).
        self.allocation = np.array([
            [1.0] * 4,
            [y for _, y in pos],
            [-x for x, _ in pos],
            [-s * c for s in spin],
        ])
        self._inv = np.linalg.inv(self.allocation)
        self.thrust_max_n = float(thrust_max_n)

    def mix(self, thrust_n: float, torque_nm: np.ndarray) -> np.ndarray:
        """Motor thrusts (4,), each in [0, thrust_max_n]."""
        tmax = self.thrust_max_n
        rp = self._inv @ np.array([0.0, torque_nm[0], torque_nm[1], 0.0])
        yaw = self._inv @ np.array([0.0, 0.0, 0.0, torque_nm[2]])
        span = rp.max() - rp.min()
        if span > tmax:  # roll/pitch alone saturate: keep their ratio, shrink them to fit
            rp *= tmax / span
        # Collective: as asked, shifted only as far as needed to keep the roll/pitch differential inside the range.
        base = float(np.clip(thrust_n / 4.0, -rp.min(), tmax - rp.max()))
        t = base + rp
        # Yaw: the largest fraction of the demand that fits.
        k = 1.0
        for ti, yi in zip(t, yaw, strict=True):
            if yi > 1e-12:
                k = min(k, (tmax - ti) / yi)
            elif yi < -1e-12:
                k = min(k, -ti / yi)
        t = t + max(k, 0.0) * yaw
        return np.clip(t, 0.0, tmax)


class QuadrotorController:
    """The cascade. Call ``update`` at ``control_hz``; it returns the four motor thrust commands (N).

    State in: position is unused (velocity mode); velocity (m/s, world, (3,)); attitude quaternion (w, x, y, z);
    body rates (rad/s, body frame, (3,)).
    """

    def __init__(self, params: QuadrotorParams, mass_kg: float, control_hz: float, *, yaw_rad: float = 0.0,
                 gains: ControllerGains | None = None):
        if not control_hz > 0:
            raise ValueError(f"QuadrotorController: control_hz: expected > 0, found {control_hz!r}")
        self.params = params
        self.mass_kg = float(mass_kg)
        self.inertia_kgm2 = np.array(params.inertia_kgm2(mass_kg))
        self.dt_s = 1.0 / float(control_hz)
        self.gains = gains or ControllerGains()
        self.mixer = Mixer(params, params.max_thrust_per_motor_n(mass_kg))
        self.reset(yaw_rad)

    def reset(self, yaw_rad: float = 0.0) -> None:
        """Zero the integrators and set the yaw set-point."""
        self.yaw_setpoint_rad = float(yaw_rad)
        self._vel_integral = np.zeros(3)
        self.last_attitude_setpoint = np.array([1.0, 0.0, 0.0, 0.0])
        self.last_rate_setpoint_radps = np.zeros(3)

    def thrust_vector_n(self, velocity_mps: np.ndarray, accel_mps2: np.ndarray) -> np.ndarray:
        """Thrust (N, world, (3,)) for acceleration ``accel_mps2`` at ``velocity_mps``, cancelling drag."""
        return self.mass_kg * (np.asarray(accel_mps2, float) + np.array([0, 0, GRAVITY_MPS2])) \
            - self.params.drag_force_n(velocity_mps)

    def trim(self, velocity_mps: np.ndarray, yaw_rad: float) -> tuple[np.ndarray, np.ndarray]:
        """Steady flight at constant ``velocity_mps``: attitude quaternion (w, x, y, z) and motor thrusts (4,) N."""
        f = self.thrust_vector_n(velocity_mps, np.zeros(3))
        q = quat_wxyz_from_matrix(attitude_from_thrust(f, yaw_rad))
        return q, self.mixer.mix(float(np.linalg.norm(f)), np.zeros(3))

    def update(self, velocity_mps: np.ndarray, quat_wxyz: np.ndarray, body_rates_radps: np.ndarray,
               command: VelocityCommand, *, yaw_setpoint_rad: float | None = None,
               accel_feedforward_mps2: np.ndarray | None = None) -> np.ndarray:
        """One control period: motor thrust commands (4,) N. ``yaw_setpoint_rad`` overrides the internally
        integrated yaw set-point (the scripted path gives its exact nominal yaw); ``accel_feedforward_mps2``
        (world, (3,)) is added to the velocity loop's acceleration demand (a path follower's reference
        acceleration)."""
        g = self.gains
        v = np.asarray(velocity_mps, float)
        # --- velocity loop
        err = command.velocity_mps - v
        # Conditional integration: only near the set-point (large errors are the proportional term's job, and
        # integrating them winds the integrator up during every acceleration, which then overshoots).
        increment = np.where(np.abs(err) < g.velocity_i_window_mps, g.velocity_i * err * self.dt_s, 0.0)
        self._vel_integral += increment
        np.clip(self._vel_integral, -g.velocity_i_limit_mps2, g.velocity_i_limit_mps2, out=self._vel_integral)
        a = g.velocity_p * err + self._vel_integral
        if accel_feedforward_mps2 is not None:
            a = a + np.asarray(accel_feedforward_mps2, float)
        a[2] = float(np.clip(a[2], -g.max_vertical_accel_mps2, g.max_vertical_accel_mps2))
        f = self.thrust_vector_n(v, a)
        # Tilt limit: shrink the horizontal thrust (keep the vertical) so the thrust stays within max_tilt of up.
        f[2] = max(f[2], 0.2 * self.mass_kg * GRAVITY_MPS2)
        h = math.hypot(f[0], f[1])
        h_max = f[2] * math.tan(math.radians(g.max_tilt_deg))
        if h > h_max:
            f[:2] *= h_max / h
            # Anti-windup: do not integrate while saturated in tilt.
            self._vel_integral[:2] -= increment[:2]
        # --- attitude loop
        if yaw_setpoint_rad is None:
            self.yaw_setpoint_rad += command.yaw_rate_radps * self.dt_s
        else:
            self.yaw_setpoint_rad = float(yaw_setpoint_rad)
        r_des = attitude_from_thrust(f, self.yaw_setpoint_rad)
        q_des = quat_wxyz_from_matrix(r_des)
        q = np.asarray(quat_wxyz, float)
        q_conj = np.array([q[0], -q[1], -q[2], -q[3]])
        q_err = quat_mul(q_conj, q_des)  # rotation from the current to the desired attitude, body frame
        sgn = 1.0 if q_err[0] >= 0 else -1.0
        r = quat_to_matrix(q)
        rate_sp = 2.0 * sgn * q_err[1:] * np.array([g.attitude_p_roll_pitch, g.attitude_p_roll_pitch,
                                                      g.attitude_p_yaw])
        rate_sp += r.T @ np.array([0.0, 0.0, command.yaw_rate_radps])
        lim_rp, lim_y = math.radians(g.max_rate_roll_pitch_dps), math.radians(g.max_rate_yaw_dps)
        rate_sp = np.clip(rate_sp, [-lim_rp, -lim_rp, -lim_y], [lim_rp, lim_rp, lim_y])
        # --- rate loop
        w = np.asarray(body_rates_radps, float)
        j = self.inertia_kgm2
        kp = np.array([g.rate_p_roll_pitch, g.rate_p_roll_pitch, g.rate_p_yaw])
        torque = j * (kp * (rate_sp - w)) + np.cross(w, j * w)
        # --- mixer: collective = thrust vector projected on the current body z (tilt-compensated)
        thrust = float(max(f @ r[:, 2], 0.0))
        self.last_attitude_setpoint = q_des
        self.last_rate_setpoint_radps = rate_sp
        return self.mixer.mix(thrust, torque)
