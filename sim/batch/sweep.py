"""Sweep files: a distribution of encounters over a base scenario, sampled for ``uavtb sweep`` (docs/batch.md,
"Sweeps"), and the risk-ratio statistics of the flown sweep.

.. code-block:: yaml

    schema_version: 1
    name: cc_encounters
    base_scenario: cc_crossing_uav       # library name or path; its first intruder is replaced by the sampled one
    seed: 20261218                       # root of the sampler
    overrides: {ego.camera.width_px: 320} # dotted keys applied to the base first (as a suite's)
    after_cpa_s: 2.0                     # each encounter's duration_s = its t_cpa_s + this
    alert_in_time_s: 3.0                 # "detected in time": first alert at least this long before the mission CPA
    parameters:                          # each: {uniform: [min, max]}, {choice: [a, b, ...]} or a constant
      angle_deg: {uniform: [90, 270]}    # intruder course relative to the ego's (the approach angle; 180 head-on)
      intruder_speed_mps: {uniform: [2, 15]}
      miss_distance_m: {uniform: [0, 8]}
      vertical_offset_m: {uniform: [-3, 3]}
      t_cpa_s: {uniform: [7, 9]}
      ego_speed_mps: {uniform: [4, 8]}
      intruder_kind: {choice: [uav, bird]}
      uav_size_m: {uniform: [0.5, 1.5]}  # used when the intruder is a UAV
      bird_species: {choice: [pigeon, crow, gull, goose]}   # used when it is a bird

Encounter ``i`` is drawn from its own generator, ``numpy.random.SeedSequence(seed, spawn_key=(i,))`` (the ``i``-th
child of ``SeedSequence(seed).spawn``): first its run seed, then every parameter in the order of ``PARAMETERS``
(each one drawn, used or not), so encounter ``i`` is the same whatever the worker count, backend or order. It is
built from the base scenario's dataclasses (``dataclasses.replace``: the ego flies straight at ``ego_speed_mps``
along its start heading; one intruder on an ``encounter`` trajectory) and validated by
``scenarios.loader.scenario_from_dict``, so every encounter is a valid ``Scenario`` with a content hash.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from detector.errors import Described, ScenarioError
from scenarios.loader import parse_yaml_text, read_bounded_text, scenario_from_dict, scenario_to_dict
from scenarios.schema import (
    BirdSpecies,
    EncounterKind,
    EncounterSpec,
    IntruderSpec,
    Scenario,
    TrajectorySpec,
    TrajectoryType,
    VelocitySetpoint,
    check_value,
)
from sim.batch.suite import (
    _known_keys,
    _load_base,
    _mapping,
    apply_overrides,
    check_schema_version,
    resolve_file,
)

SWEEPS_DIR = Path(__file__).resolve().parents[2] / "scenarios" / "sweeps"

#: name → (what it is, the schema field whose rule bounds it, or None). Sampled in this order.
PARAMETERS: dict[str, tuple[str, tuple[type, str] | None]] = {
    "angle_deg": ("intruder course relative to the ego's, deg (180: head-on)", (EncounterSpec, "angle_deg")),
    "intruder_speed_mps": ("intruder speed, m/s", (EncounterSpec, "speed_mps")),
    "miss_distance_m": ("horizontal miss distance at the closest approach, m", (EncounterSpec, "miss_distance_m")),
    "vertical_offset_m": ("vertical offset at the closest approach, m", (EncounterSpec, "vertical_offset_m")),
    "t_cpa_s": ("time of the closest approach, s", (EncounterSpec, "t_cpa_s")),
    "ego_speed_mps": ("ego speed along its start heading, m/s", None),
    "intruder_kind": ("uav or bird", None),
    "uav_size_m": ("UAV size (rotor tip to rotor tip), m", (IntruderSpec, "size_m")),
    "bird_species": ("bird species", None),
}
_CHOICES = {"intruder_kind": ("uav", "bird"), "bird_species": tuple(s.value for s in BirdSpecies)}
_TOP_KEYS = ("schema_version", "name", "description", "base_scenario", "seed", "overrides", "after_cpa_s",
             "alert_in_time_s", "parameters")


@dataclass(frozen=True)
class Distribution:
    """``kind`` "uniform" (``values`` = (min, max)), "choice" (the values) or "constant" (one value)."""

    kind: str
    values: tuple

    def sample(self, rng: np.random.Generator) -> object:
        """One draw; every kind takes exactly one draw from ``rng`` (so the stream does not depend on the kinds)."""
        u = float(rng.random())
        if self.kind == "uniform":
            lo, hi = self.values
            return lo + (hi - lo) * u
        if self.kind == "choice":
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        return self.values[0]


@dataclass(frozen=True)
class Encounter:
    """Encounter ``index`` of a sweep: the ``scenario`` to fly, its run ``seed`` and the sampled ``params``."""

    index: int
    scenario: Scenario
    seed: int
    params: dict


@dataclass(frozen=True)
class Sweep:
    """A loaded sweep file (module docstring); ``base``: the base scenario with the overrides applied."""

    name: str
    description: str
    base: Scenario
    root_seed: int
    parameters: tuple[tuple[str, Distribution], ...]
    after_cpa_s: float
    alert_in_time_s: float
    source: str

    @property
    def content_hash(self) -> str:
        text = json.dumps([scenario_to_dict(self.base), self.root_seed,
                           [(n, d.kind, list(d.values)) for n, d in self.parameters], self.after_cpa_s],
                          sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def encounter(self, i: int) -> Encounter:
        """Encounter ``i`` (module docstring); the same for the same ``i``."""
        if isinstance(i, bool) or not isinstance(i, int | np.integer) or i < 0:
            raise ValueError(f"Sweep.encounter: expected an index >= 0, found {i!r}")
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.root_seed, spawn_key=(int(i),))))
        seed = int(rng.integers(0, 2**63 - 1))
        dists = dict(self.parameters)
        p = {name: dists[name].sample(rng) for name in PARAMETERS}
        return Encounter(int(i), build_encounter(self.base, p, f"{self.name}_{int(i):05d}", seed,
                                                 self.after_cpa_s, self.source), seed, p)


def build_encounter(base: Scenario, p: dict, name: str, seed: int, after_cpa_s: float, source: str) -> Scenario:
    """``base`` with its path and intruders replaced by the encounter of parameters ``p`` (``PARAMETERS``), validated."""
    angle = float(p["angle_deg"])
    off = abs((angle % 360.0) - 180.0)  # degrees off head-on
    kind = EncounterKind.HEAD_ON if off <= 15 else EncounterKind.CROSSING if 60 <= off <= 120 else \
        EncounterKind.CONVERGING
    spec = EncounterSpec(kind=kind, speed_mps=float(p["intruder_speed_mps"]), t_cpa_s=float(p["t_cpa_s"]),
                         miss_distance_m=float(p["miss_distance_m"]),
                         vertical_offset_m=float(p["vertical_offset_m"]), angle_deg=angle)
    template = base.intruders[0] if base.intruders else IntruderSpec(kind="uav", trajectory=TrajectorySpec(
        TrajectoryType.ENCOUNTER, spec))
    is_bird = p["intruder_kind"] == "bird"
    intruder = dataclasses.replace(
        template, kind=p["intruder_kind"], trajectory=TrajectorySpec(TrajectoryType.ENCOUNTER, spec),
        name=str(p["bird_species"]) if is_bird else "uav", count=1,
        size_m=template.size_m if is_bird else float(p["uav_size_m"]),
        species=BirdSpecies(p["bird_species"]) if is_bird else template.species)
    yaw = math.radians(base.ego.start_yaw_deg)
    v = float(p["ego_speed_mps"])
    path = (VelocitySetpoint(0.0, (v * math.cos(yaw), v * math.sin(yaw), 0.0)),)
    sc = dataclasses.replace(base, name=name, seed=seed, duration_s=float(p["t_cpa_s"]) + after_cpa_s,
                             description=f"encounter {name} of {source}",
                             ego=dataclasses.replace(base.ego, path=path), intruders=(intruder,))
    return scenario_from_dict(scenario_to_dict(sc), f"{source} encounter {name}")


# ------------------------------------------------------------------------------------------------ loading
def sweep_names() -> list[str]:
    return sorted(p.stem for p in SWEEPS_DIR.glob("*.yaml"))


def load_sweep(path_or_name: str) -> Sweep:
    """Load a sweep by library name (scenarios/sweeps/NAME.yaml) or path; ScenarioError on bad input (an unknown
    parameter, a uniform with min > max, values outside the schema's ranges, a missing base scenario)."""
    path = resolve_file(str(path_or_name), SWEEPS_DIR, "sweep", sweep_names())
    source = str(path)
    data = parse_yaml_text(read_bounded_text(path, what="sweep"), source, what="sweep")
    return sweep_from_dict(data, source, base_dir=str(path.parent))


def sweep_from_dict(data: object, source: str = "<dict>", *, base_dir: str = "") -> Sweep:
    if not isinstance(data, dict):
        raise ScenarioError(source, "(top level)", "a mapping of sweep keys (schema_version, base_scenario, ...)",
                            data)
    _known_keys(data, _TOP_KEYS, source, "", "a sweep")
    check_schema_version(data, source)
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name.strip() or len(name) > 80:
        raise ScenarioError(source, "name", "a name of 1..80 characters", name)
    base_name = data.get("base_scenario")
    if not isinstance(base_name, str) or not base_name:
        raise ScenarioError(source, "base_scenario", "a library scenario name or YAML path (required)",
                            Described("missing") if base_name is None else base_name)
    try:
        base = _load_base(base_name, base_dir)
    except ScenarioError as e:
        if e.key_path == "(file)":
            raise ScenarioError(source, "base_scenario", "a library scenario (see `uavtb scenarios`) or the path of "
                                "an existing scenario file", Described(f"{base_name!r}: {e.found}")) from None
        raise
    try:
        base = apply_overrides(base, _mapping(data.get("overrides"), source, "overrides"))
    except ScenarioError as e:
        raise ScenarioError(source, f"overrides ({e.key_path})", e.expected, e.found) from None
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ScenarioError(source, "seed", "a seed in 0..2**63-1", seed)
    floats = {}
    for key, default, lo, hi in (("after_cpa_s", 2.0, 0.0, 600.0), ("alert_in_time_s", 3.0, 0.0, 600.0)):
        v = data.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
            raise ScenarioError(source, key, f"a time in {lo:g}..{hi:g} s", v)
        floats[key] = float(v)
    params = _mapping(data.get("parameters"), source, "parameters")
    _known_keys(params, tuple(PARAMETERS), source, "parameters.", "the sweep parameters")
    missing = [n for n in PARAMETERS if n not in params]
    if missing:
        raise ScenarioError(source, f"parameters.{missing[0]}", f"a distribution for {missing[0]} "
                            f"({PARAMETERS[missing[0]][0]}; required)", Described("missing"))
    dists = tuple((n, _distribution(n, params[n], source)) for n in PARAMETERS)
    sweep = Sweep(name=name, description=str(data.get("description", "")), base=base, root_seed=seed,
                  parameters=dists, after_cpa_s=floats["after_cpa_s"], alert_in_time_s=floats["alert_in_time_s"],
                  source=source)
    sweep.encounter(0)  # the base scenario takes an encounter (rates, altitudes, ...)
    return sweep


def _distribution(name: str, spec: object, source: str) -> Distribution:
    key = f"parameters.{name}"
    if isinstance(spec, dict):
        _known_keys(spec, ("uniform", "choice"), source, f"{key}.", "a distribution")
        if len(spec) != 1:
            raise ScenarioError(source, key, "one of {uniform: [min, max]}, {choice: [...]}", spec)
        (kind, values), = spec.items()
    else:
        kind, values = "constant", [spec]
    if not isinstance(values, list) or not values:
        raise ScenarioError(source, f"{key}.{kind}", "a non-empty list", values)
    if kind == "uniform":
        if len(values) != 2 or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            raise ScenarioError(source, f"{key}.uniform", "[min, max], two numbers", values)
        if not values[0] <= values[1]:
            raise ScenarioError(source, f"{key}.uniform", "[min, max] with min <= max", values)
        if name in _CHOICES:
            raise ScenarioError(source, key, f"a choice of {', '.join(_CHOICES[name])} (not a uniform)", spec)
    for j, v in enumerate(values):
        where = f"{key}.{kind}" + (f"[{j}]" if kind != "constant" else "")
        if name in _CHOICES:
            if v not in _CHOICES[name]:
                raise ScenarioError(source, where, f"one of {', '.join(_CHOICES[name])}", v)
            continue
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ScenarioError(source, where, f"a number ({PARAMETERS[name][0]})", v)
        rule = PARAMETERS[name][1]
        if rule is not None:
            check_value(*rule, v, source, where)
        elif name == "ego_speed_mps" and not 0 <= v <= 20:
            raise ScenarioError(source, where, "an ego speed in 0..20 m/s (the ego's envelope)", v)
    return Distribution(kind, tuple(values))


# ------------------------------------------------------------------------------------------------ statistics
@dataclass(frozen=True)
class RatioEstimate:
    """A ratio of two event counts over the same ``n`` encounters (equipped / unequipped): the point estimate, the
    exact 95 % interval (Clopper–Pearson on the conditional binomial: given k = a + b events, a ~ Bin(k, π) with
    RR = π / (1 − π) for equal n) and a bootstrap 95 % percentile interval (encounters resampled in pairs). None
    where undefined (no unequipped event)."""

    equipped: int
    unequipped: int
    n: int
    ratio: float | None
    exact_95: tuple[float, float] | None
    bootstrap_95: tuple[float, float] | None


def ratio_estimate(equipped: Sequence[bool], unequipped: Sequence[bool], *, seed: int = 0,
                   n_bootstrap: int = 2000) -> RatioEstimate:
    """``RatioEstimate`` of the paired event flags (one pair per encounter)."""
    from scipy import stats

    e = np.asarray(equipped, bool)
    u = np.asarray(unequipped, bool)
    a, b, n = int(e.sum()), int(u.sum()), len(e)
    if b == 0:
        return RatioEstimate(a, b, n, None, None, None)
    ci = stats.binomtest(a, a + b).proportion_ci(confidence_level=0.95, method="exact")
    exact = (ci.low / (1 - ci.low), math.inf if ci.high >= 1 else ci.high / (1 - ci.high))
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(n_bootstrap, n))
    eb, ub = e[idx].sum(axis=1), u[idx].sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        boot = np.where(ub > 0, eb / np.maximum(ub, 1), np.inf)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return RatioEstimate(a, b, n, a / b, (float(exact[0]), float(exact[1])), (float(lo), float(hi)))

