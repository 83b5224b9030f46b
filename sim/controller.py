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

The arithmetic runs in numba (``sim._flight_kernels``: ``controller_update``, ``mix_into``), the same code the
simulator's compiled tick loop calls, so a controller stepped from Python and one inside the loop agree bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detector.geometry import matrix_from_quat_wxyz, quat_wxyz_from_matrix
from sim import _flight_kernels as K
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
    """Hamilton product of (w, x, y, z) quaternions, (4,)."""
    return np.array(K.qmul(float(a[0]), float(a[1]), float(a[2]), float(a[3]),
                           float(b[0]), float(b[1]), float(b[2]), float(b[3])))


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3×3) of a unit (w, x, y, z) quaternion (MuJoCo keeps the ego's at unit norm)."""
    return matrix_from_quat_wxyz(q, normalise=False)


def attitude_from_thrust(thrust_dir: np.ndarray, yaw_rad: float) -> np.ndarray:
    """Rotation (3×3, body→world) whose body z is ``thrust_dir`` and whose heading is ``yaw_rad`` (body x in the
    vertical plane of the yaw direction)."""
    f = np.asarray(thrust_dir, float)
    r = np.empty((3, 3))
    K.attitude_from_thrust_into(float(f[0]), float(f[1]), float(f[2]), float(yaw_rad), r)
    return r


def wrap_pi(a: float) -> float:
    """Angle wrapped to [-π, π)."""
    return float(K.wrap_pi(float(a)))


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
        self._inv_flat = np.ascontiguousarray(self._inv).reshape(16)
        self.thrust_max_n = float(thrust_max_n)

    def mix(self, thrust_n: float, torque_nm: np.ndarray) -> np.ndarray:
        """Motor thrusts (4,), each in [0, thrust_max_n]."""
        out = np.empty(4)
        K.mix_into(self._inv_flat, self.thrust_max_n, float(thrust_n), float(torque_nm[0]), float(torque_nm[1]),
                   float(torque_nm[2]), out)
        return out


def controller_consts(params: QuadrotorParams, mass_kg: float, dt_s: float, gains: ControllerGains,
                      mixer: Mixer) -> np.ndarray:
    """The constants of ``sim._flight_kernels.controller_update`` (its ``C_*`` layout), (CONTROLLER_CONSTS,)."""
    c = np.zeros(K.CONTROLLER_CONSTS)
    g = gains
    c[K.C_VEL_P], c[K.C_VEL_I] = g.velocity_p, g.velocity_i
    c[K.C_I_LIMIT], c[K.C_I_WINDOW] = g.velocity_i_limit_mps2, g.velocity_i_window_mps
    c[K.C_ATT_RP], c[K.C_ATT_YAW] = g.attitude_p_roll_pitch, g.attitude_p_yaw
    c[K.C_RATE_RP], c[K.C_RATE_YAW] = g.rate_p_roll_pitch, g.rate_p_yaw
    c[K.C_TAN_TILT] = math.tan(math.radians(g.max_tilt_deg))
    c[K.C_MAX_VERT] = g.max_vertical_accel_mps2
    c[K.C_LIM_RP], c[K.C_LIM_YAW] = math.radians(g.max_rate_roll_pitch_dps), math.radians(g.max_rate_yaw_dps)
    c[K.C_MASS] = mass_kg
    c[K.C_J0:K.C_J2 + 1] = params.inertia_kgm2(mass_kg)
    c[K.C_DT] = dt_s
    c[K.C_DRAG_QUAD] = 0.5 * AIR_DENSITY_KGPM3 * params.drag_area_m2
    c[K.C_DRAG_LIN] = params.linear_drag_n_per_mps
    c[K.C_GRAVITY] = GRAVITY_MPS2
    c[K.C_MIN_THRUST] = 0.2 * mass_kg * GRAVITY_MPS2
    c[K.C_TMAX] = mixer.thrust_max_n
    c[K.C_INV:K.C_INV + 16] = mixer._inv_flat
    return c


class QuadrotorController:
    """The cascade. Call ``update`` at ``control_hz``; it returns the four motor thrust commands (N).

    State in: position is unused (velocity mode); velocity (m/s, world, (3,)); attitude quaternion (w, x, y, z);
    body rates (rad/s, body frame, (3,)). The controller's state lives in ``state`` ((CONTROLLER_STATE,), the
    layout of ``sim._flight_kernels``), which the simulator's compiled loop updates in place.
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
        self.consts = controller_consts(params, self.mass_kg, self.dt_s, self.gains, self.mixer)
        self.state = np.zeros(K.CONTROLLER_STATE)
        self._r_des = np.empty((3, 3))
        self._out = np.empty(4)
        self.reset(yaw_rad)

    def reset(self, yaw_rad: float = 0.0) -> None:
        """Zero the integrators and set the yaw set-point."""
        self.state[:] = 0.0
        self.state[K.S_YAW] = float(yaw_rad)
        self.state[K.S_QDES] = 1.0

    @property
    def yaw_setpoint_rad(self) -> float:
        """The yaw set-point (rad, unwrapped) of the last control period."""
        return float(self.state[K.S_YAW])

    @yaw_setpoint_rad.setter
    def yaw_setpoint_rad(self, value: float) -> None:
        self.state[K.S_YAW] = float(value)

    @property
    def last_attitude_setpoint(self) -> np.ndarray:
        """The attitude set-point (w, x, y, z) of the last control period (a copy)."""
        return self.state[K.S_QDES:K.S_QDES + 4].copy()

    @property
    def last_rate_setpoint_radps(self) -> np.ndarray:
        """The body-rate set-point (rad/s, (3,)) of the last control period (a copy)."""
        return self.state[K.S_RATE:K.S_RATE + 3].copy()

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
        v = np.asarray(velocity_mps, float)
        cv = command.velocity_mps
        ff = (0.0, 0.0, 0.0) if accel_feedforward_mps2 is None else accel_feedforward_mps2
        yaw_sp = math.nan if yaw_setpoint_rad is None else float(yaw_setpoint_rad)
        K.controller_update(self.consts, self.state, float(v[0]), float(v[1]), float(v[2]),
                            np.asarray(quat_wxyz, float), np.asarray(body_rates_radps, float),
                            float(cv[0]), float(cv[1]), float(cv[2]), float(command.yaw_rate_radps), yaw_sp,
                            float(ff[0]), float(ff[1]), float(ff[2]), self._r_des, self._out)
        return self._out.copy()
