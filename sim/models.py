"""Physical constants of every modelled vehicle and animal, with units, in one place.

Nothing here imports MuJoCo: these are plain numbers that ``sim/world.py`` turns into bodies, geoms and actuators
and that ``sim/controller.py`` uses for its feed-forward and mixing. Sources are order-of-magnitude figures for the
classes named (450 mm quadrotor frames; ornithology handbooks for wingspans and flapping frequencies); each figure is
a plausible representative, not a measurement of one individual.

Body frame everywhere: x forward, y left, z up (see ``detector/types.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scenarios.schema import BirdSpecies

GRAVITY_MPS2 = 9.81
AIR_DENSITY_KGPM3 = 1.225  # sea level, 15 °C


@dataclass(frozen=True)
class QuadrotorParams:
    """Ego quadrotor, 450 mm X frame class (e.g. DJI F450 with 10-inch props), 1–2 kg take-off mass.

    The inertia is given for the reference mass and scales linearly with mass (same frame, heavier battery and
    payload near the centre would scale it less; linear is the conservative, slower-to-rotate choice).
    Rotor thrust ``T = kf·ω²`` and drag torque ``Q = km·ω²``, so the yaw reaction of a rotor is ``Q = (km/kf)·T``.
    """

    reference_mass_kg: float = 1.5
    reference_inertia_kgm2: tuple[float, float, float] = (0.029, 0.029, 0.055)  # Ixx, Iyy, Izz at reference mass
    arm_length_m: float = 0.225  # centre to rotor axis
    rotor_radius_m: float = 0.127  # 10-inch propeller
    thrust_coefficient_n_per_radps2: float = 1.1e-5  # kf
    torque_coefficient_nm_per_radps2: float = 1.8e-7  # km
    thrust_to_weight: float = 2.2  # all four motors at full throttle / weight at reference mass
    motor_time_constant_s: float = 0.03  # first-order lag from commanded to produced thrust
    # Airframe drag: F = -0.5·ρ·CdA·|v|·v - k_lin·v. CdA of a 450 frame with battery ≈ 0.05 m²; the linear term
    # stands for rotor induced (blade-flapping) drag, proportional to airspeed.
    drag_area_m2: float = 0.05
    linear_drag_n_per_mps: float = 0.10
    # Geometry used only for the visual and collision shapes (the inertia above is what the physics uses).
    body_half_extent_m: tuple[float, float, float] = (0.09, 0.06, 0.04)

    @property
    def yaw_torque_per_thrust_m(self) -> float:
        """km/kf: rotor reaction torque per newton of thrust (N·m/N = m)."""
        return self.torque_coefficient_nm_per_radps2 / self.thrust_coefficient_n_per_radps2

    def inertia_kgm2(self, mass_kg: float) -> tuple[float, float, float]:
        """Principal inertia (Ixx, Iyy, Izz) in kg·m² for take-off mass ``mass_kg``."""
        k = mass_kg / self.reference_mass_kg
        return tuple(k * i for i in self.reference_inertia_kgm2)  # type: ignore[return-value]

    def max_thrust_per_motor_n(self, mass_kg: float) -> float:
        """Saturation thrust of one motor (N): motors are chosen for the take-off mass at ``thrust_to_weight``."""
        return self.thrust_to_weight * mass_kg * GRAVITY_MPS2 / 4.0

    def max_rotor_speed_radps(self, mass_kg: float) -> float:
        """Rotor speed at saturation thrust (rad/s), from T = kf·ω²."""
        return math.sqrt(self.max_thrust_per_motor_n(mass_kg) / self.thrust_coefficient_n_per_radps2)

    def drag_force_n(self, velocity_mps) -> np.ndarray:
        """Airframe drag (N, world frame, shape (3,)) at world velocity ``velocity_mps`` (m/s, (3,)), still air:
        ``-(0.5·ρ·CdA·|v| + k_lin)·v``. It is what makes a quadrotor pitch nose-down in steady forward flight."""
        v = np.asarray(velocity_mps, float)
        return -(0.5 * AIR_DENSITY_KGPM3 * self.drag_area_m2 * float(np.linalg.norm(v)) + self.linear_drag_n_per_mps) * v

    def rotor_positions_m(self) -> tuple[tuple[float, float], ...]:
        """Rotor axis positions (x, y) in the body frame, X configuration, in motor order 0..3:
        front-right, rear-left, front-left, rear-right (PX4 quad-X numbering)."""
        a = self.arm_length_m / math.sqrt(2.0)
        return ((a, -a), (-a, a), (a, a), (-a, -a))

    def rotor_spin_signs(self) -> tuple[int, ...]:
        """+1: rotor spins counter-clockwise seen from above (its reaction torque on the body is -z), -1: clockwise.
        Diagonal pairs spin the same way so that yaw torques cancel at equal thrust."""
        return (1, 1, -1, -1)


@dataclass(frozen=True)
class UavIntruderParams:
    """A small multirotor intruder, scaled from its rotor-tip-to-rotor-tip diagonal ``size_m`` (scenario field)."""

    rotor_radius_per_size: float = 0.2  # rotor radius / diagonal
    body_half_extent_per_size: tuple[float, float, float] = (0.14, 0.10, 0.06)
    rotor_speed_hz: float = 90.0  # ≈ 5400 rpm, hover for a 0.5 m class quad; spins visibly strobed at 30 fps
    blade_chord_per_radius: float = 0.16
    body_rgba: tuple[float, float, float, float] = (0.18, 0.18, 0.20, 1.0)
    arm_rgba: tuple[float, float, float, float] = (0.10, 0.10, 0.11, 1.0)
    front_arm_rgba: tuple[float, float, float, float] = (0.75, 0.12, 0.10, 1.0)
    blade_rgba: tuple[float, float, float, float] = (0.05, 0.05, 0.05, 1.0)
    mass_kg: float = 1.0  # nominal only: intruders are kinematic

    def arm_length_m(self, size_m: float) -> float:
        """Centre to rotor axis: the diagonal spans two arms and two rotor radii."""
        return 0.5 * size_m - self.rotor_radius_per_size * size_m


@dataclass(frozen=True)
class BirdParams:
    """One bird size class. Wingspan tip to tip; flapping frequency in cruise; body length bill to tail."""

    wingspan_m: float
    flap_hz: float
    body_length_m: float
    mass_kg: float
    flap_amplitude_deg: float  # half peak-to-peak stroke angle at the shoulder
    cruise_speed_mps: float
    body_rgba: tuple[float, float, float, float]
    wing_rgba: tuple[float, float, float, float]

    @property
    def chord_m(self) -> float:
        """Mean wing chord (m): aspect ratio ~ 7 for the classes here (span² / area)."""
        return self.wingspan_m / 7.0


BIRDS: dict[BirdSpecies, BirdParams] = {
    # House sparrow: 0.21–0.25 m span, 12–15 Hz flapping (bounding flight).
    BirdSpecies.SPARROW: BirdParams(0.25, 12.0, 0.15, 0.03, 55.0, 9.0, (0.45, 0.33, 0.22, 1), (0.38, 0.28, 0.18, 1)),
    # Rock pigeon: 0.64–0.72 m span, 6–7 Hz.
    BirdSpecies.PIGEON: BirdParams(0.65, 6.5, 0.32, 0.35, 45.0, 15.0, (0.45, 0.47, 0.52, 1), (0.52, 0.54, 0.60, 1)),
    # Carrion crow: 0.85–1.0 m span, ~4 Hz.
    BirdSpecies.CROW: BirdParams(0.90, 4.0, 0.47, 0.55, 40.0, 12.0, (0.06, 0.06, 0.07, 1), (0.08, 0.08, 0.09, 1)),
    # Herring gull: 1.2–1.5 m span, ~3 Hz.
    BirdSpecies.GULL: BirdParams(1.20, 3.0, 0.58, 1.0, 35.0, 11.0, (0.93, 0.93, 0.92, 1), (0.70, 0.72, 0.76, 1)),
    # Canada / greylag goose: 1.5–1.8 m span, ~2.5 Hz.
    BirdSpecies.GOOSE: BirdParams(1.60, 2.5, 0.85, 3.5, 30.0, 17.0, (0.40, 0.34, 0.27, 1), (0.34, 0.29, 0.23, 1)),
}


QUADROTOR = QuadrotorParams()
UAV_INTRUDER = UavIntruderParams()


def bird_params(species: BirdSpecies) -> BirdParams:
    """The size class of ``species``; raises KeyError naming the known classes for an unknown one."""
    try:
        return BIRDS[species]
    except KeyError:
        raise KeyError(f"bird species: expected one of {[s.value for s in BIRDS]}, found {species!r}") from None
