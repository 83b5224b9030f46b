"""Scenario schema: frozen dataclasses that a YAML scenario file is validated into (see scenarios/loader.py), and
the rules their values obey.

Units are in the field names. Angles in scenario files are degrees (``_deg``), converted where used.
World frame: x east/forward of the ego's start heading when ``start_yaw_deg`` = 0, y left, z up, metres; the ground
is the plane z = 0.

Every field has a physically sensible range: ``RULES`` at the end of this file (one ``Rule`` per field, the same
words in the error messages and in the README's scenario table), checked by ``check_value`` / ``check_fields``
(the loader field by field, ``sim.camera_model`` on its config) and, across fields, by ``check_scenario`` (rates
dividing the physics rate, times within the run, the ego's and the intruders' altitudes).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from detector.errors import Described, ScenarioError

SCHEMA_VERSION = 1

# Largest camera image the testbed renders (the detectors and the RTL are built for up to 1280x720; 1080p is
# allowed for recordings and visualisation).
MAX_WIDTH_PX = 1920
MAX_HEIGHT_PX = 1080
#: Highest altitude anything starts or flies at, m (a small UAV's airspace; the renderer's far plane is 4 km).
MAX_ALTITUDE_M = 1000.0
#: Largest horizontal distance of a position from the origin, m (half the largest ground plane).
MAX_HORIZONTAL_M = 10000.0
#: Longest run, s.
MAX_DURATION_S = 3600.0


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


# ------------------------------------------------------------------------------------------------ value rules
@dataclass(frozen=True)
class Rule:
    """Admissible values of one field: ``ok(value)``; ``expected`` (the words of an error message) and ``range``
    (the short form in the README's scenario table, e.g. ``0.1..60 m/s``)."""

    ok: Callable[[object], bool]
    expected: str
    range: str


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def _is_number(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _in(what: str, lo: float, hi: float, unit: str = "", *, integer: bool = False, inf_ok: bool = False,
        none_ok: bool = False, text: str = "") -> Rule:
    """``lo <= x <= hi`` (NaN never is); ``inf_ok``: +inf too; ``none_ok``: null too; ``integer``: an int."""
    rng = (text or f"{_num(lo)}..{_num(hi)}") + (f" {unit}" if unit else "")
    rng += ", or .inf" if inf_ok else ""
    rng += ", or null" if none_ok else ""

    def ok(x) -> bool:
        if x is None:
            return none_ok
        if not _is_number(x) or (integer and not isinstance(x, int)):
            return False
        return lo <= x <= hi or (inf_ok and x == math.inf)

    return Rule(ok, f"{what} in {rng}", rng)


def _norm_at_most(what: str, hi: float, unit: str) -> Rule:
    """A vector whose Euclidean norm is at most ``hi``."""
    rng = f"norm at most {_num(hi)} {unit}"
    return Rule(lambda v: math.hypot(*v) <= hi, f"{what} with {rng}", rng)


def _position(lo_z_m: float) -> Rule:
    """A world position over the ground plane: |x|, |y| <= MAX_HORIZONTAL_M, lo_z_m <= z <= MAX_ALTITUDE_M."""
    h = _num(MAX_HORIZONTAL_M)
    rng = f"x, y in -{h}..{h} m, z in {_num(lo_z_m)}..{_num(MAX_ALTITUDE_M)} m"
    return Rule(lambda p: abs(p[0]) <= MAX_HORIZONTAL_M and abs(p[1]) <= MAX_HORIZONTAL_M
                and lo_z_m <= p[2] <= MAX_ALTITUDE_M,
                f"a position with {rng} (z up: the ground is z = 0)", rng)


def _length(what: str, lo: int, hi: int, noun: str, *, blank_ok: bool = True) -> Rule:
    """``lo <= len(v) <= hi`` for a string or a list; ``blank_ok=False``: a string with a non-space character."""
    rng = f"{lo}..{hi} {noun}"
    return Rule(lambda v: lo <= len(v) <= hi and (blank_ok or bool(v.strip())), f"{what} of {rng}", rng)


_TIME = _in("a time", 0.0, MAX_DURATION_S, "s")
_POSITION = _position(0.0)

#: (dataclass, field name) -> Rule. A field without an entry here is a bool or an enum (its type is its rule).
RULES: dict[tuple[type, str], Rule] = {
    (Scenario, "name"): _length("a name", 1, 100, "characters", blank_ok=False),
    (Scenario, "description"): _length("a description", 0, 1000, "characters"),
    (Scenario, "duration_s"): _in("a duration", 0.001, MAX_DURATION_S, "s"),
    (Scenario, "seed"): _in("a seed", 0, 2**63 - 1, integer=True, text="0..2**63-1"),
    (Scenario, "intruders"): _length("a list", 0, 50, "intruder entries"),
    (Timing, "physics_hz"): _in("a physics rate", 50.0, 20000.0, "Hz"),
    (Timing, "control_hz"): _in("a control rate", 1.0, 10000.0, "Hz"),
    (CameraConfig, "width_px"): _in("a width", 16, MAX_WIDTH_PX, "px", integer=True),
    (CameraConfig, "height_px"): _in("a height", 16, MAX_HEIGHT_PX, "px", integer=True),
    (CameraConfig, "hfov_deg"): _in("a horizontal field of view", 1.0, 170.0, "deg"),
    (CameraConfig, "tilt_deg"): _in("a tilt", -90.0, 90.0, "deg"),
    (CameraConfig, "rate_hz"): _in("a frame rate", 1.0, 240.0, "Hz"),
    (CameraModelConfig, "psf_sigma_px"): _in("a PSF sigma", 0.0, 10.0, "px"),
    (CameraModelConfig, "read_noise_dn"): _in("a read noise", 0.0, 50.0, "DN"),
    (CameraModelConfig, "full_well_e"): _in("a full-well capacity", 100.0, 1e7, "electrons", inf_ok=True),
    (CameraModelConfig, "gain"): _in("a gain", 0.01, 100.0),
    (CameraModelConfig, "exposure_s"): _in("an exposure time", 0.0, 0.1, "s"),
    (CameraModelConfig, "supersample"): _in("a supersampling factor", 1, 4, integer=True),
    (ImuConfig, "rate_hz"): _in("an IMU rate", 10.0, 10000.0, "Hz"),
    (ImuConfig, "gyro_noise_density_radps_rthz"): _in("a noise density", 0.0, 0.01, "rad/s/√Hz"),
    (ImuConfig, "gyro_bias_rw_radps2_rthz"): _in("a bias random walk", 0.0, 0.01, "rad/s²/√Hz"),
    (ImuConfig, "gyro_turn_on_bias_radps"): _in("a turn-on bias std", 0.0, 0.5, "rad/s"),
    (ImuConfig, "accel_noise_density_mps2_rthz"): _in("a noise density", 0.0, 0.1, "m/s²/√Hz"),
    (ImuConfig, "accel_bias_rw_mps3_rthz"): _in("a bias random walk", 0.0, 0.1, "m/s³/√Hz"),
    (ImuConfig, "accel_turn_on_bias_mps2"): _in("a turn-on bias std", 0.0, 2.0, "m/s²"),
    (ImuConfig, "preflight_s"): _in("a pre-flight duration", 0.0, 60.0, "s"),
    (VelocitySetpoint, "t_s"): _TIME,
    (VelocitySetpoint, "velocity_mps"): _norm_at_most("a velocity (the ego's envelope)", 20.0, "m/s"),
    (VelocitySetpoint, "yaw_rate_dps"): _in("a yaw rate", -180.0, 180.0, "deg/s"),
    (EgoConfig, "start_position_m"): _position(0.5),
    (EgoConfig, "start_yaw_deg"): _in("a heading", -360.0, 360.0, "deg"),
    (EgoConfig, "mass_kg"): _in("a mass", 0.2, 10.0, "kg"),
    (EgoConfig, "path"): _length("a list", 1, 1000, "velocity set-points"),
    (EncounterSpec, "speed_mps"): _in("a speed", 0.1, 60.0, "m/s"),
    (EncounterSpec, "t_cpa_s"): _in("a time of closest approach", 0.0, MAX_DURATION_S, "s"),
    (EncounterSpec, "miss_distance_m"): _in("a miss distance", 0.0, 1000.0, "m"),
    (EncounterSpec, "vertical_offset_m"): _in("a vertical offset", -MAX_ALTITUDE_M, MAX_ALTITUDE_M, "m"),
    (EncounterSpec, "angle_deg"): _in("an angle", -360.0, 360.0, "deg", none_ok=True),
    (Waypoint, "t_s"): _TIME,
    (Waypoint, "position_m"): _POSITION,
    (TrajectorySpec, "waypoints"): _length("a list", 0, 1000, "waypoints"),
    (WanderSpec, "center_m"): _POSITION,
    (WanderSpec, "radius_m"): _in("a radius", 0.1, 1000.0, "m"),
    (WanderSpec, "speed_mps"): _in("a speed", 0.1, 40.0, "m/s"),
    (IntruderSpec, "kind"): Rule(lambda k: k in ("uav", "bird"), "one of 'uav', 'bird'", "`uav`, `bird`"),
    (IntruderSpec, "name"): _length("a name", 0, 100, "characters"),
    (IntruderSpec, "size_m"): _in("a size", 0.05, 10.0, "m"),
    (IntruderSpec, "count"): _in("a count", 1, 200, integer=True),
    (IntruderSpec, "spread_m"): _in("a spread", 0.0, 100.0, "m"),
    (StructuresConfig, "trees"): _in("a count", 0, 2000, integer=True),
    (StructuresConfig, "buildings"): _in("a count", 0, 500, integer=True),
    (StructuresConfig, "poles"): _in("a count", 0, 2000, integer=True),
    (StructuresConfig, "area_m"): _in("an area side", 1.0, 20000.0, "m"),
    (WorldConfig, "ground_size_m"): _in("a ground size", 50.0, 20000.0, "m"),
    (WorldConfig, "texture_px"): _in("a texture size", 64, 8192, "px", integer=True),
    (WorldConfig, "seed"): _in("a seed", 0, 2**63 - 1, integer=True, none_ok=True, text="0..2**63-1"),
    (WindConfig, "mean_mps"): _norm_at_most("a mean wind", 30.0, "m/s"),
    (WindConfig, "gust_std_mps"): _in("a gust std", 0.0, 15.0, "m/s"),
    (WindConfig, "gust_time_constant_s"): _in("a time constant", 0.01, 600.0, "s"),
    (WindConfig, "torque_std_nm"): _in("a torque std", 0.0, 1.0, "N·m"),
    (WindConfig, "torque_time_constant_s"): _in("a time constant", 0.01, 60.0, "s"),
}


def check_value(cls: type, name: str, value: object, source: str, key_path: str) -> None:
    """Raise ScenarioError(source, key_path, expected, value) when ``value`` breaks the rule of ``cls.name``."""
    rule = RULES.get((cls, name))
    if rule is None:
        return
    try:
        ok = bool(rule.ok(value))
    except (TypeError, ValueError):  # a value of the wrong shape (built in code, not by the loader)
        ok = False
    if not ok:
        raise ScenarioError(source, key_path, rule.expected, value)


def check_fields(obj: object, source: str, prefix: str = "") -> None:
    """Check every field of dataclass instance ``obj`` (not the nested ones) against ``RULES``; key paths are
    ``prefix + field name``."""
    for f in dataclasses.fields(obj):
        check_value(type(obj), f.name, getattr(obj, f.name), source, f"{prefix}{f.name}")


def _divides(rate_hz: float, physics_hz: float) -> bool:
    ratio = physics_hz / rate_hz
    return abs(ratio - round(ratio)) < 1e-9 * ratio and round(ratio) >= 1


def check_rates(sc: Scenario, source: str = "") -> dict[str, int]:
    """Physics steps per control, IMU and camera tick (keys: the rates' key paths). Raises ScenarioError naming
    the rate and the physics rate when one is not a positive rate dividing ``timing.physics_hz`` evenly."""
    source = source or sc.source or f"<scenario {sc.name}>"
    phys = float(sc.timing.physics_hz)
    if not phys > 0:
        raise ScenarioError(source, "timing.physics_hz", "a rate > 0 Hz", sc.timing.physics_hz)
    out = {}
    for path, rate in (("timing.control_hz", sc.timing.control_hz), ("ego.imu.rate_hz", sc.ego.imu.rate_hz),
                       ("ego.camera.rate_hz", sc.ego.camera.rate_hz)):
        if not (_is_number(rate) and rate > 0 and _divides(float(rate), phys)):
            examples = ", ".join(f"{phys / n:g}" for n in (1, 2, 3, 5, 10, 50) if phys / n >= 1)
            raise ScenarioError(source, path, f"a rate that divides timing.physics_hz = {phys:g} Hz evenly "
                                f"(e.g. {examples})", rate)
        out[path] = round(phys / rate)
    return out


def nominal_altitude_m(ego: EgoConfig, t_s: float) -> float:
    """z of the ego's nominal path at ``t_s`` (its set-points' vertical velocities integrated, as
    ``sim.trajectories.NominalPath`` does; hovering before the first set-point), m."""
    z = float(ego.start_position_m[2])
    for i, sp in enumerate(ego.path):
        end = ego.path[i + 1].t_s if i + 1 < len(ego.path) else math.inf
        if t_s <= sp.t_s:
            break
        z += float(sp.velocity_mps[2]) * (min(t_s, end) - sp.t_s)
    return z


def check_scenario(sc: Scenario, source: str = "") -> None:
    """Rules across fields: rates dividing the physics rate, set-points within the run, the pixel count, and
    altitudes: the ego's nominal path stays within 0.5..MAX_ALTITUDE_M m over the run, an encounter intruder
    (level at the ego's nominal altitude at ``t_cpa_s`` plus ``vertical_offset_m``) flies above the ground.
    Raises ScenarioError with the key path of the field to change."""
    source = source or sc.source or f"<scenario {sc.name}>"
    check_rates(sc, source)
    ego = sc.ego
    for i, sp in enumerate(ego.path):
        if sp.t_s > sc.duration_s:
            raise ScenarioError(source, f"ego.path[{i}].t_s", f"a time within duration_s ({sc.duration_s} s)", sp.t_s)
    cam = ego.camera
    if cam.width_px * cam.height_px > MAX_WIDTH_PX * MAX_HEIGHT_PX:
        raise ScenarioError(source, "ego.camera", f"at most {MAX_WIDTH_PX}x{MAX_HEIGHT_PX} pixels",
                            Described(f"{cam.width_px}x{cam.height_px}"))
    # The nominal altitude is piecewise linear: its extremes are at set-point times and at the end of the run.
    for i, sp in enumerate(ego.path):
        end = ego.path[i + 1].t_s if i + 1 < len(ego.path) else sc.duration_s
        z = nominal_altitude_m(ego, end)
        if not 0.5 <= z <= MAX_ALTITUDE_M:
            raise ScenarioError(source, f"ego.path[{i}].velocity_mps",
                                f"a climb rate that keeps the ego's nominal altitude in 0.5..{_num(MAX_ALTITUDE_M)} m "
                                f"(it reaches {z:.6g} m at t = {end:g} s)", sp.velocity_mps)
    for i, intr in enumerate(sc.intruders):
        enc = intr.trajectory.encounter
        if intr.trajectory.type is TrajectoryType.ENCOUNTER and enc is not None:
            z = nominal_altitude_m(ego, enc.t_cpa_s) + enc.vertical_offset_m
            if not 0.0 <= z <= MAX_ALTITUDE_M:
                raise ScenarioError(source, f"intruders[{i}].trajectory.encounter.vertical_offset_m",
                                    f"an offset that puts the intruder at an altitude in 0..{_num(MAX_ALTITUDE_M)} m "
                                    f"(z up; it would fly at z = {z:.6g} m)", enc.vertical_offset_m)
