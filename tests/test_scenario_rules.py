"""The schema's value rules (scenarios/schema.py ``RULES``, ``check_scenario``): every field has a physically
sensible range; the loader, the camera model and the world apply the same rules (one of each); the README's
scenario table shows them."""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path

import numpy as np
import pytest

from detector.errors import ScenarioError
from scenarios import loader, schema
from scenarios.loader import load_scenario, scenario_from_dict, scenario_to_dict
from sim import world
from sim.camera_model import CameraModel

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def _fields(cls=schema.Scenario, prefix=""):
    """(key path as in the README, dataclass, field, type hint) of every field reachable from ``cls``."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if (cls, f.name) == (schema.Scenario, "source"):
            continue
        tp = hints[f.name]
        yield prefix + f.name, cls, f.name, tp
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if dataclasses.is_dataclass(tp):
            yield from _fields(tp, f"{prefix}{f.name}.")
        elif typing.get_origin(tp) is tuple and args and dataclasses.is_dataclass(args[0]):
            yield from _fields(args[0], f"{prefix}{f.name}[i].")
        elif args and dataclasses.is_dataclass(args[0]):
            yield from _fields(args[0], f"{prefix}{f.name}.")


def _is_numeric(tp) -> bool:
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    return tp in (int, float) or bool(args) and all(a in (int, float) for a in args if a is not Ellipsis)


NUMERIC = [(k, cls, name, tp) for k, cls, name, tp in _fields() if _is_numeric(tp) and k != "schema_version"]


def test_schema_has_the_numeric_fields_expected():
    keys = [k for k, _, _, _ in NUMERIC]
    assert "intruders[i].trajectory.encounter.t_cpa_s" in keys and "ego.start_position_m" in keys
    assert len(keys) > 45


@pytest.mark.parametrize("key,cls,name,tp", NUMERIC, ids=[k for k, _, _, _ in NUMERIC])
def test_every_number_has_a_bounded_range(key, cls, name, tp):
    rule = schema.RULES.get((cls, name))
    assert rule is not None, f"{key} has no range"
    default = next(f.default for f in dataclasses.fields(cls) if f.name == name)
    if typing.get_origin(tp) is tuple:  # a vector: out of range when any one component is
        n = len(typing.get_args(tp))
        base = default if isinstance(default, tuple) else (0.0,) * n
        assert rule.ok(base)

        def values(h):
            return [tuple(v if j != i else h for j, v in enumerate(base)) for i in range(n)]
    else:
        def values(h):
            return [h]
    huge = [2**64, -1] if (cls, name) == (schema.Scenario, "seed") else [1e308, -1e308, math.nan, -math.inf]
    for value in [v for h in huge for v in values(h)]:
        assert not rule.ok(value), f"{key} accepts {value}"
    if default is not dataclasses.MISSING and default is not None:
        assert rule.ok(default), f"{key}: the default {default!r} is out of its own range {rule.range}"
    assert all(rule.ok(v) for v in values(math.inf)) == ((cls, name) == (schema.CameraModelConfig, "full_well_e"))


def test_readme_table_shows_each_range():
    table = README.split("### Scenario file format", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in table.splitlines():
        if line.startswith("| `"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            for key in cells[0].replace("`", "").split(", "):
                rows[key] = cells[-1]
    for key, cls, name, _ in _fields():
        rule = schema.RULES.get((cls, name))
        if rule is not None:
            assert key in rows, f"README's scenario table has no row for {key}"
            assert rows[key] == rule.range, f"README: {key} range {rows[key]!r}, schema: {rule.range!r}"
    assert f"at most {loader.MAX_YAML_DEPTH} levels deep" in table.replace("\n", " ")
    assert f"at most {loader.MAX_YAML_NODES:,} YAML nodes".replace(",", " ") in table.replace("\n", " ")
    assert loader.MAX_SCENARIO_BYTES == 1 << 20 and "at most 1 MiB" in table


@pytest.mark.parametrize("field,value", [("supersample", 5), ("supersample", 8), ("psf_sigma_px", 20.0),
                                         ("gain", 1000.0), ("exposure_s", 1.0), ("read_noise_dn", 80.0),
                                         ("full_well_e", 1e9), ("full_well_e", 0.0)])
def test_camera_model_and_loader_reject_the_same_config(field, value):
    """One camera-model rule: what the loader refuses the camera model refuses, with the same words."""
    data = scenario_to_dict(load_scenario("crossing_uav"))
    data["ego"]["camera"]["model"][field] = value
    with pytest.raises(ScenarioError) as from_file:
        scenario_from_dict(data)
    assert from_file.value.key_path == f"ego.camera.model.{field}"
    config = dataclasses.replace(schema.CameraModelConfig(), **{field: value})
    with pytest.raises(ScenarioError) as in_code:
        CameraModel(config, 32, 32, np.random.default_rng(0))
    assert in_code.value.key_path == f"CameraModelConfig.{field}"
    assert in_code.value.expected == from_file.value.expected


def test_camera_model_takes_an_infinite_full_well():
    config = schema.CameraModelConfig(full_well_e=math.inf, read_noise_dn=0.0, supersample=4)
    assert CameraModel(config, 32, 32, np.random.default_rng(0)).noise_free


def test_one_rate_rule_for_the_loader_and_the_world():
    assert world.check_rates is schema.check_rates
    sc = load_scenario("crossing_uav")
    assert world.check_rates(sc) == {"timing.control_hz": 6, "ego.imu.rate_hz": 3, "ego.camera.rate_hz": 50}
    bad = dataclasses.replace(sc, ego=dataclasses.replace(sc.ego, imu=dataclasses.replace(sc.ego.imu, rate_hz=400.0)))
    with pytest.raises(ScenarioError) as in_world:
        world.build_world(bad)
    with pytest.raises(ScenarioError) as from_file:
        scenario_from_dict(scenario_to_dict(bad), source=sc.source)
    assert str(in_world.value) == str(from_file.value)
    assert in_world.value.key_path == "ego.imu.rate_hz" and "divides timing.physics_hz = 1500 Hz" in str(in_world.value)


def test_nominal_altitude_integrates_the_set_points():
    ego = schema.EgoConfig(start_position_m=(0.0, 0.0, 100.0), path=(
        schema.VelocitySetpoint(0.0, (5.0, 0.0, 2.0)), schema.VelocitySetpoint(4.0, (5.0, 0.0, -1.0))))
    assert [schema.nominal_altitude_m(ego, t) for t in (0.0, 2.0, 4.0, 10.0)] == [100.0, 104.0, 108.0, 102.0]
