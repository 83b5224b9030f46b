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
from sim.models import AIR_DENSITY_KGPM3, GRAVITY_MPS2, QuadrotorParams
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
    # Scalar arithmetic in exactly numpy's order (np.cross: a1·b2 − a2·b1, ...; norms from ndarray.dot), ~10× less
    # overhead than np.cross on 3-vectors; the same bits.
    f = np.asarray(thrust_dir, float)
    n = math.sqrt(f.dot(f))
    z0, z1, z2 = float(f[0]) / n, float(f[1]) / n, float(f[2]) / n
    c0, c1, c2 = math.cos(yaw_rad), math.sin(yaw_rad), 0.0
    y = np.array([z1 * c2 - z2 * c1, z2 * c0 - z0 * c2, z0 * c1 - z1 * c0])
    ny = math.sqrt(y.dot(y))
    y0, y1, y2 = float(y[0]) / ny, float(y[1]) / ny, float(y[2]) / ny
    x0, x1, x2 = y1 * z2 - y2 * z1, y2 * z0 - y0 * z2, y0 * z1 - y1 * z0
    return np.array([[x0, y0, z0], [x1, y1, z1], [x2, y2, z2]])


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
        rp_arr = self._inv @ np.array([0.0, torque_nm[0], torque_nm[1], 0.0])
        yaw = (self._inv @ np.array([0.0, 0.0, 0.0, torque_nm[2]])).tolist()
        rp = rp_arr.tolist()  # scalars from here on: the same IEEE operations as the array code, less overhead
        span = max(rp) - min(rp)
        if span > tmax:  # roll/pitch alone saturate: keep their ratio, shrink them to fit
            scale = tmax / span
            rp = [x * scale for x in rp]
        # Collective: as asked, shifted only as far as needed to keep the roll/pitch differential inside the range.
        base = float(min(max(thrust_n / 4.0, -min(rp)), tmax - max(rp)))
        t = [base + x for x in rp]
        # Yaw: the largest fraction of the demand that fits.
        k = 1.0
        for ti, yi in zip(t, yaw, strict=True):
            if yi > 1e-12:
                k = min(k, (tmax - ti) / yi)
            elif yi < -1e-12:
                k = min(k, -ti / yi)
        k = max(k, 0.0)
        out = []
        for ti, yi in zip(t, yaw, strict=True):  # np.clip(t + k·yaw, 0, tmax)
            x = ti + k * yi
            x = 0.0 if 0.0 > x else x
            out.append(tmax if tmax < x else x)
        return np.array(out)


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
        # Scalar arithmetic throughout, each operation in the order of the equivalent numpy array expression (so
        # the results are bit-identical to it); the 3-vector norms and the final projection stay ndarray.dot /
        # matmul calls, whose summation order is BLAS's.
        g = self.gains
        v = np.asarray(velocity_mps, float)
        v0, v1, v2 = float(v[0]), float(v[1]), float(v[2])
        cv = command.velocity_mps
        # --- velocity loop
        e0, e1, e2 = float(cv[0]) - v0, float(cv[1]) - v1, float(cv[2]) - v2
        # Conditional integration: only near the set-point (large errors are the proportional term's job, and
        # integrating them winds the integrator up during every acceleration, which then overshoots).
        win, ki, dt = g.velocity_i_window_mps, g.velocity_i, self.dt_s
        i0 = ki * e0 * dt if abs(e0) < win else 0.0
        i1 = ki * e1 * dt if abs(e1) < win else 0.0
        i2 = ki * e2 * dt if abs(e2) < win else 0.0
        lim = g.velocity_i_limit_mps2
        vi = self._vel_integral
        # np.clip(x, lo, hi) = min(max(x, lo), hi), written out as conditionals (same choice on ties)
        s0, s1, s2 = float(vi[0]) + i0, float(vi[1]) + i1, float(vi[2]) + i2
        s0 = -lim if -lim > s0 else (lim if lim < s0 else s0)
        s1 = -lim if -lim > s1 else (lim if lim < s1 else s1)
        s2 = -lim if -lim > s2 else (lim if lim < s2 else s2)
        kp = g.velocity_p
        a0, a1, a2 = kp * e0 + s0, kp * e1 + s1, kp * e2 + s2
        if accel_feedforward_mps2 is not None:
            ff = accel_feedforward_mps2
            a0, a1, a2 = a0 + float(ff[0]), a1 + float(ff[1]), a2 + float(ff[2])
        mva = g.max_vertical_accel_mps2
        a2 = -mva if -mva > a2 else (mva if mva < a2 else a2)
        # thrust_vector_n: m·(a + g ẑ) − drag(v), drag = −(½ρ·CdA·|v| + k_lin)·v
        p = self.params
        c_drag = -(0.5 * AIR_DENSITY_KGPM3 * p.drag_area_m2 * math.sqrt(v.dot(v)) + p.linear_drag_n_per_mps)
        m = self.mass_kg
        f0 = m * (a0 + 0.0) - c_drag * v0
        f1 = m * (a1 + 0.0) - c_drag * v1
        f2 = m * (a2 + GRAVITY_MPS2) - c_drag * v2
        # Tilt limit: shrink the horizontal thrust (keep the vertical) so the thrust stays within max_tilt of up.
        f2 = max(f2, 0.2 * self.mass_kg * GRAVITY_MPS2)
        h = math.hypot(f0, f1)
        h_max = f2 * math.tan(math.radians(g.max_tilt_deg))
        if h > h_max:
            scale = h_max / h
            f0, f1 = f0 * scale, f1 * scale
            # Anti-windup: do not integrate while saturated in tilt.
            s0, s1 = s0 - i0, s1 - i1
        self._vel_integral = np.array([s0, s1, s2])
        f = np.array([f0, f1, f2])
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
        k2 = 2.0 * sgn
        krp, ky = g.attitude_p_roll_pitch, g.attitude_p_yaw
        yr = command.yaw_rate_radps
        # + R^T (0, 0, yaw rate): the yaw-rate feed-forward in body axes (as r.T @ (0, 0, ω): zeros included)
        rate0 = k2 * float(q_err[1]) * krp + ((float(r[0, 0]) * 0.0 + float(r[1, 0]) * 0.0) + float(r[2, 0]) * yr)
        rate1 = k2 * float(q_err[2]) * krp + ((float(r[0, 1]) * 0.0 + float(r[1, 1]) * 0.0) + float(r[2, 1]) * yr)
        rate2 = k2 * float(q_err[3]) * ky + ((float(r[0, 2]) * 0.0 + float(r[1, 2]) * 0.0) + float(r[2, 2]) * yr)
        lim_rp, lim_y = math.radians(g.max_rate_roll_pitch_dps), math.radians(g.max_rate_yaw_dps)
        rate0 = -lim_rp if -lim_rp > rate0 else (lim_rp if lim_rp < rate0 else rate0)
        rate1 = -lim_rp if -lim_rp > rate1 else (lim_rp if lim_rp < rate1 else rate1)
        rate2 = -lim_y if -lim_y > rate2 else (lim_y if lim_y < rate2 else rate2)
        # --- rate loop: τ = J·K_rate·(ω* − ω) + ω × Jω
        w = body_rates_radps
        w0, w1, w2 = float(w[0]), float(w[1]), float(w[2])
        j0, j1, j2 = (float(x) for x in self.inertia_kgm2)
        kr, kry = g.rate_p_roll_pitch, g.rate_p_yaw
        jw0, jw1, jw2 = j0 * w0, j1 * w1, j2 * w2
        torque = (j0 * (kr * (rate0 - w0)) + (w1 * jw2 - w2 * jw1),
                  j1 * (kr * (rate1 - w1)) + (w2 * jw0 - w0 * jw2),
                  j2 * (kry * (rate2 - w2)) + (w0 * jw1 - w1 * jw0))
        # --- mixer: collective = thrust vector projected on the current body z (tilt-compensated)
        thrust = float(max(f @ r[:, 2], 0.0))
        self.last_attitude_setpoint = q_des
        self.last_rate_setpoint_radps = np.array([rate0, rate1, rate2])
        return self.mixer.mix(thrust, torque)
