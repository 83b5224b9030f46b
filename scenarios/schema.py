"""Scenario schema: frozen dataclasses that a YAML scenario file is validated into (see scenarios/loader.py).

Units are in the field names. Angles in scenario files are degrees (``_deg``), converted where used.
World frame: x east/forward of the ego's start heading when ``start_yaw_deg`` = 0, y left, z up, metres.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

SCHEMA_VERSION = 1


class TrajectoryType(enum.Enum):
    ENCOUNTER = "encounter"  # straight line, defined relative to the ego's nominal path
    WAYPOINTS = "waypoints"  # timed positions, linearly interpolated
    WANDER = "wander"  # seeded random wandering around a centre (birds, flocks)


class EncounterKind(enum.Enum):
    HEAD_ON = "head_on"
    CROSSING = "crossing"
    OVERTAKING = "overtaking"
    CONVERGING = "converging"


class BirdSpecies(enum.Enum):
    """Size class of a bird; wingspan and flapping frequency per class live in sim/models.py."""

    SPARROW = "sparrow"
    PIGEON = "pigeon"
    CROW = "crow"
    GULL = "gull"
    GOOSE = "goose"


@dataclass(frozen=True)
class Timing:
    """Physics and control rates. The IMU and camera rates (in ImuConfig / CameraConfig) must divide physics_hz."""

    physics_hz: float = 1500.0
    control_hz: float = 250.0


@dataclass(frozen=True)
class CameraModelConfig:
    """Sensor model applied to every rendered frame (sim/camera_model.py documents each term)."""

    psf_sigma_px: float = 0.6  # Gaussian lens PSF, standard deviation in pixels
    read_noise_dn: float = 1.5  # read noise, 8-bit digital numbers (std)
    full_well_e: float = 6000.0  # electrons at full scale: sets shot noise
    gain: float = 1.0  # digital gain applied before quantisation
    exposure_s: float = 0.004  # exposure time (motion blur length when motion_blur is on)
    motion_blur: bool = False
    supersample: int = 1  # render at N× resolution and area-average (anti-aliasing)


@dataclass(frozen=True)
class CameraConfig:
    width_px: int = 640
    height_px: int = 480
    hfov_deg: float = 70.0
    tilt_deg: float = 0.0  # pitch of the optical axis above the body x axis (positive = up)
    rate_hz: float = 30.0
    shadows: bool = False
    multisample: bool = False  # 4× MSAA (costly on llvmpipe); replaces edge_antialiasing when on
    edge_antialiasing: bool = True  # analytic anti-aliasing of geometric edges (sim/edge_aa.py)
    model: CameraModelConfig = field(default_factory=CameraModelConfig)


@dataclass(frozen=True)
class ImuConfig:
    """MEMS-grade IMU noise (defaults roughly those of a consumer 6-axis part, e.g. ICM-20602 class)."""

    rate_hz: float = 500.0
    gyro_noise_density_radps_rthz: float = 1.7e-4  # white noise, rad/s/√Hz (≈ 0.01 °/s/√Hz)
    gyro_bias_rw_radps2_rthz: float = 2.0e-5  # bias random walk, rad/s²/√Hz
    gyro_turn_on_bias_radps: float = 0.005  # std of the constant bias drawn at start, rad/s
    accel_noise_density_mps2_rthz: float = 2.0e-3  # m/s²/√Hz
    accel_bias_rw_mps3_rthz: float = 3.0e-4
    accel_turn_on_bias_mps2: float = 0.05
    # IMU readings before t = 0 with the vehicle at rest in its initial attitude, s: what a flight controller
    # records while it calibrates the gyro at arming; recordings carry them (t_s < 0) and the estimator learns the
    # turn-on bias from them. 0: the log starts with the flight, as a log cut at take-off would.
    preflight_s: float = 2.0


@dataclass(frozen=True)
class VelocitySetpoint:
    """Ego command from ``t_s`` on (held until the next one): world-frame velocity and yaw rate."""

    t_s: float
    velocity_mps: tuple[float, float, float]
    yaw_rate_dps: float = 0.0


@dataclass(frozen=True)
class EgoConfig:
    start_position_m: tuple[float, float, float] = (0.0, 0.0, 30.0)
    start_yaw_deg: float = 0.0
    mass_kg: float = 1.5
    path: tuple[VelocitySetpoint, ...] = (VelocitySetpoint(0.0, (8.0, 0.0, 0.0)),)
    camera: CameraConfig = field(default_factory=CameraConfig)
    imu: ImuConfig = field(default_factory=ImuConfig)


@dataclass(frozen=True)
class EncounterSpec:
    """Straight encounter relative to the ego's nominal path (the path set-points integrated exactly).

    At ``t_cpa_s`` the intruder is ``miss_distance_m`` from the ego's nominal position, horizontally
    perpendicular to the relative velocity, plus ``vertical_offset_m`` up. ``angle_deg`` is the intruder's heading
    relative to the ego's (head_on: 180, overtaking: 0, crossing: default 90, converging: default 45).
    """

    kind: EncounterKind
    speed_mps: float
    t_cpa_s: float
    miss_distance_m: float = 0.0
    vertical_offset_m: float = 0.0
    angle_deg: float | None = None


@dataclass(frozen=True)
class Waypoint:
    t_s: float
    position_m: tuple[float, float, float]


@dataclass(frozen=True)
class WanderSpec:
    center_m: tuple[float, float, float]
    radius_m: float = 20.0
    speed_mps: float = 8.0


@dataclass(frozen=True)
class TrajectorySpec:
    type: TrajectoryType
    encounter: EncounterSpec | None = None
    waypoints: tuple[Waypoint, ...] = ()
    wander: WanderSpec | None = None


@dataclass(frozen=True)
class IntruderSpec:
    """One intruder (or a flock of ``count`` birds spread around the trajectory by ``spread_m``)."""

    kind: str  # "uav" or "bird" (detector.types.IntruderKind values)
    trajectory: TrajectorySpec
    name: str = ""
    size_m: float = 0.5  # UAV: rotor-tip to rotor-tip diagonal
    species: BirdSpecies = BirdSpecies.PIGEON
    count: int = 1
    spread_m: float = 3.0


@dataclass(frozen=True)
class StructuresConfig:
    trees: int = 0
    buildings: int = 0
    poles: int = 0
    area_m: float = 400.0  # side of the square around the ego's path where structures are placed


@dataclass(frozen=True)
class WindConfig:
    """Wind and turbulence acting on the ego (sim/wind.py). Zero by default: still air.

    Gusts: each axis of the air velocity is mean + a first-order Gauss-Markov process (the low-order form of the
    Dryden spectrum) of std ``gust_std_mps`` and correlation time ``gust_time_constant_s``; the airframe drag acts on
    the velocity relative to the air. Turbulence moments: a body-frame torque of the same kind (std
    ``torque_std_nm``, time constant ``torque_time_constant_s``), the net effect of uneven inflow over the rotors,
    which the rate loop fights and the body-fixed camera sees as attitude jitter.
    """

    mean_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_mps: float = 0.0
    gust_time_constant_s: float = 3.0
    torque_std_nm: float = 0.0
    torque_time_constant_s: float = 0.3


@dataclass(frozen=True)
class WorldConfig:
    """The world a scenario is flown in. ``seed``: the world seed (terrain texture, sky, structures); None: the
    scenario's ``seed``. The run seed (``Scenario.seed`` or ``--seed``) never changes the world."""

    ground_size_m: float = 2000.0
    texture_px: int = 2048
    clouds: bool = True
    structures: StructuresConfig = field(default_factory=StructuresConfig)
    wind: WindConfig = field(default_factory=WindConfig)
    seed: int | None = None


@dataclass(frozen=True)
class Scenario:
    name: str
    duration_s: float
    seed: int = 0
    description: str = ""
    schema_version: int = SCHEMA_VERSION
    timing: Timing = field(default_factory=Timing)
    ego: EgoConfig = field(default_factory=EgoConfig)
    intruders: tuple[IntruderSpec, ...] = ()
    world: WorldConfig = field(default_factory=WorldConfig)
    source: str = ""  # the file it was loaded from (for messages)
