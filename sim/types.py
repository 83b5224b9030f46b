"""Types the simulator hands across layers (see docs/contracts/sim_api.md). Frozen dataclasses, units in names.

World frame: z up, metres (MuJoCo's). Body frame: x forward, y left, z up. Quaternions are (w, x, y, z),
rotating body vectors into the world frame (MuJoCo's convention).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detector.geometry import matrix_from_quat_wxyz
from detector.types import CameraFrame, ImuSample, IntruderKind


def copy_with(obj, **fields):
    """A shallow copy of the (frozen, non-slotted) dataclass instance ``obj`` with ``fields`` replaced, without
    calling its ``__init__``: for values that passed its validation already."""
    new = object.__new__(type(obj))
    new.__dict__.update(obj.__dict__)
    new.__dict__.update(fields)
    return new


def _vec(name: str, value: object, n: int) -> np.ndarray:
    """A read-only float64 copy of ``value`` with shape (n,), or ValueError naming the field."""
    arr = np.array(value, dtype=float).reshape(-1)
    # math.isfinite over the few values: np.isfinite's verdict, without np.all's per-call cost (several µs)
    if arr.shape != (n,) or not all(map(math.isfinite, arr.tolist())):
        raise ValueError(f"{name}: expected {n} finite numbers, found {value!r}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class VelocityCommand:
    """Set-point for the ego's controller: world-frame velocity (m/s, shape (3,)) and yaw rate (rad/s)."""

    velocity_mps: np.ndarray
    yaw_rate_radps: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity_mps", _vec("VelocityCommand.velocity_mps", self.velocity_mps, 3))
        if not np.isfinite(self.yaw_rate_radps):
            raise ValueError(f"VelocityCommand.yaw_rate_radps: expected a finite number, found {self.yaw_rate_radps!r}")
        object.__setattr__(self, "yaw_rate_radps", float(self.yaw_rate_radps))


@dataclass(frozen=True)
class EgoState:
    """True ego state at ``t_s``: position (m, world), velocity (m/s, world), attitude quaternion (w, x, y, z,
    body→world) and body rates (rad/s, body frame), each a (3,) or (4,) float array."""

    t_s: float
    position_m: np.ndarray
    velocity_mps: np.ndarray
    quat_wxyz: np.ndarray
    body_rates_radps: np.ndarray

    def rotation_world_from_body(self) -> np.ndarray:
        """3×3 rotation matrix mapping body-frame vectors to the world frame."""
        return matrix_from_quat_wxyz(self.quat_wxyz, normalise=False)

    def euler_rpy_rad(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) in radians, ZYX convention. Positive pitch is nose *down* (rotation about body +y,
        which with y left tilts +x towards -z)."""
        r = self.rotation_world_from_body()
        yaw = float(np.arctan2(r[1, 0], r[0, 0]))
        pitch = float(np.arcsin(np.clip(-r[2, 0], -1.0, 1.0)))
        roll = float(np.arctan2(r[2, 1], r[2, 2]))
        return roll, pitch, yaw


@dataclass(frozen=True)
class IntruderState:
    """True state of one intruder at the step time: id (as in the instance mask), kind, position (m) and
    velocity (m/s), both (3,) world frame."""

    object_id: int
    kind: IntruderKind
    position_m: np.ndarray
    velocity_mps: np.ndarray


@dataclass(frozen=True)
class MissionReference:
    """The ego's mission path at ``t_s`` (the scenario's nominal path): position (m), velocity (m/s), world (3,),
    heading (rad, from world +x towards +y)."""

    t_s: float
    position_m: np.ndarray
    velocity_mps: np.ndarray
    yaw_rad: float


@dataclass(frozen=True)
class CommandEnvelope:
    """The limits within which the ego flies a ``VelocityCommand`` (``Simulation.envelope``): horizontal speed
    (m/s), climb and descent rates (m/s, both positive numbers), yaw rate (rad/s) and the rate at which the
    velocity set-point may change (m/s², the acceleration the controller is asked for). Commands outside are
    clipped (``clip``), not rejected.

    The defaults are what the simulated 450 mm quadrotor (sim/models.py, sim/controller.py: 35° tilt limit,
    thrust-to-weight 2.2, ±4 m/s² vertical) flies with margin: at 12 m/s drag takes 3.7 m/s² of the ≈ 6.9 m/s²
    of horizontal acceleration the tilt limit leaves, so a 4 m/s² turn still fits (≈ 29° of tilt); from hover,
    12 m/s forward, 4 m/s climb, 3 m/s descent, 12 m/s with 4 m/s climb and a 12 → −12 m/s reversal are each
    tracked within 0.51 m/s of the slewed set-point and reached to 0.02 m/s; a 90 °/s yaw command turns at
    90.0 °/s (the rate loop allows 120 °/s). The speed and vertical limits are PX4's multicopter defaults in
    spirit (horizontal 12 m/s); the descent is kept below the climb because real rotors lose lift in their own
    downwash, which the model does not simulate.
    """

    max_horizontal_speed_mps: float = 12.0
    max_climb_rate_mps: float = 4.0
    max_descent_rate_mps: float = 3.0
    max_yaw_rate_radps: float = 1.5707963267948966  # 90 °/s
    max_accel_mps2: float = 4.0

    def clip(self, command: VelocityCommand) -> VelocityCommand:
        """``command`` with its horizontal speed, vertical rate and yaw rate clipped to the envelope (the
        acceleration limit applies over time, in the simulator)."""
        v = np.array(command.velocity_mps, dtype=float)
        h = float(np.hypot(v[0], v[1]))
        if h > self.max_horizontal_speed_mps:
            v[:2] *= self.max_horizontal_speed_mps / h
        v[2] = min(max(v[2], -self.max_descent_rate_mps), self.max_climb_rate_mps)
        r = min(max(command.yaw_rate_radps, -self.max_yaw_rate_radps), self.max_yaw_rate_radps)
        # what VelocityCommand(v, r) holds, without re-checking: v is a fresh float64 (3,) copy of a checked
        # command's finite values, scaled down or clipped, and r a finite rate clipped to finite limits
        v.setflags(write=False)
        return copy_with(command, velocity_mps=v, yaw_rate_radps=float(r))


@dataclass(frozen=True)
class IntruderInfo:
    """What is fixed about one intruder over a run: object id (as in the instance mask), kind, the scenario's
    name for it (flock members: ``name#k``) and the radius of its bounding sphere (m), used for separation."""

    object_id: int
    kind: IntruderKind
    name: str
    radius_m: float


@dataclass(frozen=True)
class Crash:
    """The ego touched the ground or a structure at ``t_s``: what it hit (a MuJoCo geom name or kind)."""

    t_s: float
    what: str


@dataclass(frozen=True)
class SimStep:
    """What one ``Simulation.step_frame`` returns.

    ``imu``: the IMU samples with ``frame_{n-1}.t_s < t_s <= frame_n.t_s`` in time order; frame 0 gets every
    sample with ``t_s <= 0``: the pre-flight block (``ego.imu.preflight_s`` seconds at rest, ``t_s < 0``; none
    when it is 0) and the sample at t = 0. ``ego`` and ``intruders`` are the true states at ``frame.t_s``.
    """

    frame: CameraFrame
    imu: tuple[ImuSample, ...]
    ego: EgoState
    intruders: tuple[IntruderState, ...]
    crash: Crash | None = None
