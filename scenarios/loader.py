"""Load scenario YAML files into the frozen dataclasses of ``scenarios/schema.py``.

The mapping is generic: the loader walks the dataclass fields and their type hints (nested dataclasses, enums by
value, ``X | None``, fixed-length tuples such as ``tuple[float, float, float]`` and variable ones such as
``tuple[Waypoint, ...]``), so a field added to the schema is loadable without touching this file. Range and
consistency rules (positive speeds, rates dividing the physics rate, image sizes, ...) are listed in ``_RULES`` and
``_check_scenario``.

Every user error raises ``detector.errors.ScenarioError`` with one message naming the file, the key path
(``intruders[1].trajectory.encounter.speed_mps``), what was expected and what was found.
"""

from __future__ import annotations

import dataclasses
import difflib
import enum
import math
import types
import typing
from collections.abc import Callable
from functools import cache
from pathlib import Path

import yaml

from detector.errors import ScenarioError
from scenarios import schema
from scenarios.schema import SCHEMA_VERSION, Scenario

LIBRARY_DIR = Path(__file__).resolve().parent / "library"

# Largest camera image the testbed renders (the detectors and the RTL are built for up to 1280x720; 1080p is
# allowed for recordings and visualisation).
MAX_WIDTH_PX = 1920
MAX_HEIGHT_PX = 1080

# Keys that exist on the dataclasses but are set by the loader, never by the file.
_LOADER_ONLY_FIELDS = {(Scenario, "source")}


class _Text(str):
    """A ``found`` value printed as is (ScenarioError formats ``found`` with repr)."""

    def __repr__(self) -> str:
        return str(self)


# ------------------------------------------------------------------------------------------------ range rules
def _positive(x) -> bool:
    return x > 0


def _non_negative(x) -> bool:
    return x >= 0


def _between(lo, hi) -> Callable:
    return lambda x: lo <= x <= hi


# (dataclass, field) -> (predicate on the converted value, what is expected)
_RULES: dict[tuple[type, str], tuple[Callable, str]] = {
    (schema.Scenario, "duration_s"): (_between(1e-3, 3600.0), "a duration in (0, 3600] s"),
    (schema.Scenario, "seed"): (_between(0, 2**63 - 1), "a seed in 0..2**63-1"),
    (schema.Scenario, "name"): (lambda s: bool(s.strip()), "a non-empty name"),
    (schema.Timing, "physics_hz"): (_between(50.0, 20000.0), "a physics rate in 50..20000 Hz"),
    (schema.Timing, "control_hz"): (_positive, "a rate > 0 Hz"),
    (schema.CameraConfig, "width_px"): (_between(16, MAX_WIDTH_PX), f"a width in 16..{MAX_WIDTH_PX} px"),
    (schema.CameraConfig, "height_px"): (_between(16, MAX_HEIGHT_PX), f"a height in 16..{MAX_HEIGHT_PX} px"),
    (schema.CameraConfig, "hfov_deg"): (lambda x: 1.0 <= x <= 170.0, "a horizontal field of view in 1..170 deg"),
    (schema.CameraConfig, "tilt_deg"): (_between(-90.0, 90.0), "a tilt in -90..90 deg"),
    (schema.CameraConfig, "rate_hz"): (_positive, "a rate > 0 Hz"),
    (schema.CameraModelConfig, "psf_sigma_px"): (_between(0.0, 10.0), "a PSF sigma in 0..10 px"),
    (schema.CameraModelConfig, "read_noise_dn"): (_between(0.0, 50.0), "a read noise in 0..50 DN"),
    (schema.CameraModelConfig, "full_well_e"): (_positive, "a full-well capacity > 0 electrons"),
    (schema.CameraModelConfig, "gain"): (_between(0.01, 100.0), "a gain in 0.01..100"),
    (schema.CameraModelConfig, "exposure_s"): (_between(0.0, 0.1), "an exposure time in 0..0.1 s"),
    (schema.CameraModelConfig, "supersample"): (_between(1, 4), "a supersampling factor in 1..4"),
    (schema.ImuConfig, "rate_hz"): (_positive, "a rate > 0 Hz"),
    (schema.ImuConfig, "gyro_noise_density_radps_rthz"): (_non_negative, "a noise density >= 0"),
    (schema.ImuConfig, "gyro_bias_rw_radps2_rthz"): (_non_negative, "a bias random walk >= 0"),
    (schema.ImuConfig, "gyro_turn_on_bias_radps"): (_non_negative, "a turn-on bias std >= 0"),
    (schema.ImuConfig, "accel_noise_density_mps2_rthz"): (_non_negative, "a noise density >= 0"),
    (schema.ImuConfig, "accel_bias_rw_mps3_rthz"): (_non_negative, "a bias random walk >= 0"),
    (schema.ImuConfig, "accel_turn_on_bias_mps2"): (_non_negative, "a turn-on bias std >= 0"),
    (schema.ImuConfig, "preflight_s"): (_between(0.0, 60.0), "a pre-flight duration in 0..60 s"),
    (schema.VelocitySetpoint, "t_s"): (_non_negative, "a time >= 0 s"),
    (schema.VelocitySetpoint, "velocity_mps"): (lambda v: math.hypot(*v) <= 20.0,
                                                "a velocity of at most 20 m/s (the ego's envelope)"),
    (schema.VelocitySetpoint, "yaw_rate_dps"): (_between(-180.0, 180.0), "a yaw rate in -180..180 deg/s"),
    (schema.EgoConfig, "mass_kg"): (_between(0.2, 10.0), "a mass in 0.2..10 kg"),
    (schema.EgoConfig, "start_position_m"): (lambda p: p[2] > 0.5, "a start position with z > 0.5 m"),
    (schema.EgoConfig, "path"): (lambda p: len(p) >= 1, "at least one velocity set-point"),
    (schema.EncounterSpec, "speed_mps"): (_between(0.1, 60.0), "a speed in 0.1..60 m/s"),
    (schema.EncounterSpec, "t_cpa_s"): (_non_negative, "a time of closest approach >= 0 s"),
    (schema.EncounterSpec, "miss_distance_m"): (_non_negative, "a miss distance >= 0 m"),
    (schema.EncounterSpec, "angle_deg"): (lambda a: a is None or -360.0 <= a <= 360.0,
                                          "an angle in -360..360 deg"),
    (schema.Waypoint, "t_s"): (_non_negative, "a time >= 0 s"),
    (schema.WanderSpec, "radius_m"): (_positive, "a radius > 0 m"),
    (schema.WanderSpec, "speed_mps"): (_between(0.1, 40.0), "a speed in 0.1..40 m/s"),
    (schema.IntruderSpec, "kind"): (lambda k: k in ("uav", "bird"), "one of 'uav', 'bird'"),
    (schema.IntruderSpec, "size_m"): (_between(0.05, 10.0), "a size in 0.05..10 m"),
    (schema.IntruderSpec, "count"): (_between(1, 200), "a count in 1..200"),
    (schema.IntruderSpec, "spread_m"): (_non_negative, "a spread >= 0 m"),
    (schema.StructuresConfig, "trees"): (_between(0, 2000), "a count in 0..2000"),
    (schema.StructuresConfig, "buildings"): (_between(0, 500), "a count in 0..500"),
    (schema.StructuresConfig, "poles"): (_between(0, 2000), "a count in 0..2000"),
    (schema.StructuresConfig, "area_m"): (_positive, "an area side > 0 m"),
    (schema.WorldConfig, "ground_size_m"): (_between(50.0, 20000.0), "a ground size in 50..20000 m"),
    (schema.WorldConfig, "texture_px"): (_between(64, 8192), "a texture size in 64..8192 px"),
    (schema.WorldConfig, "seed"): (lambda s: s is None or 0 <= s <= 2**63 - 1, "a seed in 0..2**63-1 or null"),
    (schema.WindConfig, "gust_std_mps"): (_between(0.0, 15.0), "a gust std in 0..15 m/s"),
    (schema.WindConfig, "gust_time_constant_s"): (_between(0.01, 600.0), "a time constant in 0.01..600 s"),
    (schema.WindConfig, "torque_std_nm"): (_between(0.0, 1.0), "a torque std in 0..1 N·m"),
    (schema.WindConfig, "torque_time_constant_s"): (_between(0.01, 60.0), "a time constant in 0.01..60 s"),
}


# ------------------------------------------------------------------------------------------------ conversion
def _describe(tp) -> str:
    """Human wording of a type hint, for 'expected ...'."""
    origin = typing.get_origin(tp)
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return "one of " + ", ".join(repr(m.value) for m in tp)
    if dataclasses.is_dataclass(tp):
        return f"a mapping ({tp.__name__})"
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return " or ".join(_describe(a) for a in args) + " or null"
    if origin is tuple:
        args = typing.get_args(tp)
        item = (f"{args[0].__name__} mappings" if dataclasses.is_dataclass(args[0])
                else _describe(args[0]).removeprefix("a ").removeprefix("an ") + "s")
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {item}"
        return f"a list of {len(args)} {item}"
    return str(tp)


def _found(value) -> object:
    """What was found, short: the value for scalars, its YAML type for containers."""
    if isinstance(value, dict):
        return _Text(f"a mapping with keys {sorted(map(str, value))}")
    if isinstance(value, list):
        return _Text(f"a list of {len(value)} items {value!r}" if len(repr(value)) < 80 else
                     f"a list of {len(value)} items")
    if value is None:
        return _Text("null (an empty value)")
    return value


@cache
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _convert(value, tp, path: str, source: str):
    """Convert a YAML value to type hint ``tp``; raises ScenarioError at ``path``."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        non_none = [a for a in args if a is not type(None)]
        if len(non_none) == 1:
            try:
                return _convert(value, non_none[0], path, source)
            except ScenarioError as e:
                if type(None) in args and e.expected == _describe(non_none[0]):
                    raise ScenarioError(source, path, _describe(tp), e.found) from None
                raise
        raise TypeError(f"scenario schema: unsupported union {tp} at {path}")
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ScenarioError(source, path, _describe(tp), _found(value))
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(source, path, _describe(tp), _found(value))
        if isinstance(value, float) and not value.is_integer():
            raise ScenarioError(source, path, _describe(tp), value)
        return int(value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(source, path, _describe(tp), _found(value))
        if not math.isfinite(value):
            raise ScenarioError(source, path, "a finite number", value)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(source, path, _describe(tp), _found(value))
        return value
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        for member in tp:
            if value == member.value:
                return member
        raise ScenarioError(source, path, _describe(tp), _found(value))
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, path, source)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            raise ScenarioError(source, path, _describe(tp), _found(value))
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{path}[{i}]", source) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(source, path, _describe(tp), _found(value))
        return tuple(_convert(v, a, f"{path}[{i}]", source) for i, (v, a) in enumerate(zip(value, args, strict=True)))
    raise TypeError(f"scenario schema: unsupported type {tp} at {path}")


def _build(cls, value, path: str, source: str):
    """Build dataclass ``cls`` from a YAML mapping, checking keys, types and ranges."""
    if not isinstance(value, dict):
        raise ScenarioError(source, path or "(top level)", _describe(cls), _found(value))
    hints = _hints(cls)
    fields = [f for f in dataclasses.fields(cls) if (cls, f.name) not in _LOADER_ONLY_FIELDS]
    known = [f.name for f in fields]
    prefix = f"{path}." if path else ""
    for key in value:
        if key not in known:
            close = difflib.get_close_matches(str(key), known, n=1, cutoff=0.5)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(source, f"{prefix}{key}", f"a known key of {cls.__name__}: {', '.join(known)}{hint}",
                                _Text(f"unknown key {str(key)!r}"))
    kwargs = {}
    for f in fields:
        key_path = f"{prefix}{f.name}"
        if f.name not in value:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ScenarioError(source, key_path, f"{_describe(hints[f.name])} (required)", _Text("missing"))
            continue
        v = _convert(value[f.name], hints[f.name], key_path, source)
        rule = _RULES.get((cls, f.name))
        if rule is not None and not rule[0](v):
            raise ScenarioError(source, key_path, rule[1], value[f.name])
        kwargs[f.name] = v
    _check_object(cls, kwargs, value, prefix, source)
    return cls(**kwargs)


def _check_object(cls, kw: dict, raw: dict, prefix: str, source: str) -> None:
    """Consistency rules inside one object (fields that depend on each other)."""
    if cls is schema.TrajectorySpec:
        t = kw["type"]
        need = {schema.TrajectoryType.ENCOUNTER: "encounter", schema.TrajectoryType.WAYPOINTS: "waypoints",
                schema.TrajectoryType.WANDER: "wander"}[t]
        if not kw.get(need):
            raise ScenarioError(source, f"{prefix}{need}", f"an '{need}' entry for type {t.value!r}",
                                _Text("missing"))
        for other in ("encounter", "waypoints", "wander"):
            if other != need and raw.get(other) not in (None, [], {}):  # empty = the default, as written back
                raise ScenarioError(source, f"{prefix}{other}", f"no '{other}' entry for type {t.value!r} "
                                    f"(only '{need}')", _found(raw[other]))
    if cls is schema.TrajectorySpec and kw["type"] is schema.TrajectoryType.WAYPOINTS:
        times = [w.t_s for w in kw["waypoints"]]
        if len(times) < 2:
            raise ScenarioError(source, f"{prefix}waypoints", "at least 2 waypoints", _Text(f"{len(times)}"))
        for i in range(1, len(times)):
            if not times[i] > times[i - 1]:
                raise ScenarioError(source, f"{prefix}waypoints[{i}].t_s",
                                    f"a time after the previous waypoint's ({times[i - 1]} s)", times[i])
    if cls is schema.EgoConfig and "path" in kw:
        times = [sp.t_s for sp in kw["path"]]
        if times[0] != 0.0:
            raise ScenarioError(source, f"{prefix}path[0].t_s", "0 (the first set-point starts the flight)",
                                times[0])
        for i in range(1, len(times)):
            if not times[i] > times[i - 1]:
                raise ScenarioError(source, f"{prefix}path[{i}].t_s",
                                    f"a time after the previous set-point's ({times[i - 1]} s)", times[i])
    if cls is schema.IntruderSpec:
        if kw.get("count", 1) > 1 and kw.get("kind") != "bird":
            raise ScenarioError(source, f"{prefix}count", "1 for a 'uav' intruder (flocks are birds)",
                                raw["count"])


def _divides(rate_hz: float, physics_hz: float) -> bool:
    ratio = physics_hz / rate_hz
    return abs(ratio - round(ratio)) < 1e-9 * ratio and round(ratio) >= 1


def _check_scenario(sc: Scenario, source: str) -> None:
    """Rules across the whole scenario: rates dividing the physics rate, times within the run."""
    phys = sc.timing.physics_hz
    for path, rate in (("timing.control_hz", sc.timing.control_hz), ("ego.imu.rate_hz", sc.ego.imu.rate_hz),
                       ("ego.camera.rate_hz", sc.ego.camera.rate_hz)):
        if not _divides(rate, phys):
            raise ScenarioError(source, path, f"a rate that divides timing.physics_hz = {phys:g} Hz evenly "
                                f"(e.g. {', '.join(f'{phys / n:g}' for n in (1, 2, 3, 5, 10, 50) if phys / n >= 1)})",
                                rate)
    for i, sp in enumerate(sc.ego.path):
        if sp.t_s > sc.duration_s:
            raise ScenarioError(source, f"ego.path[{i}].t_s", f"a time within duration_s ({sc.duration_s} s)", sp.t_s)
    cam = sc.ego.camera
    if cam.width_px * cam.height_px > MAX_WIDTH_PX * MAX_HEIGHT_PX:
        raise ScenarioError(source, "ego.camera", f"at most {MAX_WIDTH_PX}x{MAX_HEIGHT_PX} pixels",
                            _Text(f"{cam.width_px}x{cam.height_px}"))


class _UniqueKeySafeLoader(yaml.SafeLoader):
    """yaml.SafeLoader (same safety: plain data only) that rejects a key given twice in one mapping, which
    yaml.safe_load would silently resolve to the last value."""

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, str) and key in seen:
                raise yaml.constructor.ConstructorError(
                    f"in the mapping starting on line {node.start_mark.line + 1}", node.start_mark,
                    f"key {key!r} given twice (first on line {seen[key] + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


# ------------------------------------------------------------------------------------------------ public API
def scenario_from_dict(data: object, source: str = "<dict>") -> Scenario:
    """Validate a parsed YAML document (a dict) into a Scenario. ``source`` names it in messages."""
    if not isinstance(data, dict):
        raise ScenarioError(source, "(top level)", "a mapping of scenario keys (name, duration_s, ego, ...)",
                            _found(data))
    if "schema_version" not in data:
        raise ScenarioError(source, "schema_version", f"schema_version: {SCHEMA_VERSION} (required, first key)",
                            _Text("missing"))
    version = data["schema_version"]
    if isinstance(version, bool) or version != SCHEMA_VERSION:
        raise ScenarioError(source, "schema_version", f"{SCHEMA_VERSION} (the version this testbed reads)",
                            _found(version))
    sc = _build(Scenario, data, "", source)
    _check_scenario(sc, source)
    return dataclasses.replace(sc, source=source)


def parse_scenario_text(text: str, source: str = "<string>", *, default_name: str = "") -> Scenario:
    """Parse and validate YAML text. ``default_name`` is used when the document has no ``name``."""
    try:
        data = yaml.load(text, Loader=_UniqueKeySafeLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "(YAML)"
        problem = " ".join(str(x) for x in (e.context, e.problem) if x)
        raise ScenarioError(source, where, "valid YAML", _Text(f"a syntax error: {problem}")) from None
    except yaml.YAMLError as e:
        raise ScenarioError(source, "(YAML)", "valid YAML", _Text(f"an error: {e}")) from None
    if isinstance(data, dict) and "name" not in data and default_name:
        data = {**data, "name": default_name}
    return scenario_from_dict(data, source)


def library_names() -> list[str]:
    """Names of the library scenarios (the YAML files in scenarios/library), sorted."""
    return sorted(p.stem for p in LIBRARY_DIR.glob("*.yaml"))


def library_path(name: str) -> Path:
    """Path of library scenario ``name``."""
    return LIBRARY_DIR / f"{name}.yaml"


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a scenario by library name (``crossing_uav``) or by path to a YAML file.

    A name without a path separator or suffix is looked up in the library first. Raises ScenarioError (file, key
    path, expected, found) for a missing file, a YAML syntax error or any schema violation.
    """
    text_name = str(name_or_path)
    path = Path(name_or_path)
    is_plain_name = isinstance(name_or_path, str) and "/" not in text_name and not path.suffix
    if is_plain_name and library_path(text_name).is_file():
        path = library_path(text_name)
    if not path.is_file():
        names = library_names()
        close = difflib.get_close_matches(text_name, names, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ScenarioError(text_name, "(file)", f"a library scenario ({', '.join(names)}) or the path of an "
                            f"existing YAML file{hint}",
                            _Text("a directory" if path.is_dir() else "no such file"))
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(str(path), "(file)", "a readable UTF-8 text file", _Text(str(e))) from None
    return parse_scenario_text(text, str(path), default_name=path.stem)


def scenario_to_dict(obj) -> object:
    """The inverse mapping: a Scenario (or any schema dataclass) as plain YAML/JSON data (enums by value, tuples as
    lists). ``scenario_from_dict(scenario_to_dict(s))`` equals ``s`` up to ``source``."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: scenario_to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if (type(obj), f.name) not in _LOADER_ONLY_FIELDS}
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, tuple | list):
        return [scenario_to_dict(v) for v in obj]
    return obj


def override_duration(scenario: Scenario, seconds: float | None) -> Scenario:
    """A copy of ``scenario`` that runs ``seconds`` long (None: unchanged). Raises ScenarioError when out of range."""
    if seconds is None:
        return scenario
    if not (isinstance(seconds, int | float) and 0 < seconds <= 3600):
        raise ScenarioError("--seconds", "duration_s", "a duration in (0, 3600] s", seconds)
    return dataclasses.replace(scenario, duration_s=float(seconds))
