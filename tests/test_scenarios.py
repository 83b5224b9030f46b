"""Scenario loading: the library loads and round-trips; every kind of user error gets one message naming the file,
the key path, what was expected and what was found; the CLI turns it into exit code 2 without a traceback."""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from detector.errors import ScenarioError
from scenarios.loader import (
    library_names,
    library_path,
    load_scenario,
    override_duration,
    scenario_from_dict,
    scenario_to_dict,
)
from scenarios.schema import EncounterKind, Scenario, TrajectoryType
from sim.trajectories import NominalPath, build_trajectories
from sim.world import STRUCTURE_CLEARANCE_M, build_world

REPO = Path(__file__).resolve().parents[1]

STARTER_LIBRARY = {
    "head_on_uav", "crossing_uav", "overtaking_uav", "converging_above_uav", "bird_crossing", "bird_flock",
    "yaw_sweep_crossing", "accel_pitch_head_on", "two_intruders", "hover_passing",
}
#: The same encounters under a cloudy sky (README "Scenarios").
CLOUDY_LIBRARY = {"crossing_uav_clouds", "bird_crossing_clouds", "yaw_sweep_crossing_clouds",
                  "accel_pitch_head_on_clouds", "cc_crossing_uav_clouds"}  # fmt: skip
#: Collision courses for the closed loop (README "Closed loop"): unequipped, each ends in an NMAC or a collision.
COLLISION_COURSE_LIBRARY = {"cc_head_on_uav", "cc_crossing_uav", "cc_converging_uav", "cc_crow_converging",
                            "cc_goose_head_on", "cc_yaw_crossing", "cc_two_intruders"}  # fmt: skip
#: Intruders seen against textured ground and structures (README "Scenarios"): low flights, cameras looking down.
TEXTURED_LIBRARY = {"terrain_crossing_uav", "structures_head_on_uav", "terrain_hover_yaw_bird"}
EXPECTED_LIBRARY = STARTER_LIBRARY | CLOUDY_LIBRARY | COLLISION_COURSE_LIBRARY | TEXTURED_LIBRARY


def test_library_has_exactly_the_starter_names_and_their_cloudy_twins():
    assert set(library_names()) == EXPECTED_LIBRARY


@pytest.mark.parametrize("name", sorted(CLOUDY_LIBRARY))
def test_cloudy_twin_differs_from_its_starter_only_in_the_sky(name):
    cloudy, clear = load_scenario(name), load_scenario(name.removesuffix("_clouds"))
    assert cloudy.world.clouds and not clear.world.clouds
    same = {"name": clear.name, "description": clear.description, "source": clear.source,
            "world": dataclasses.replace(cloudy.world, clouds=False)}  # fmt: skip
    assert dataclasses.replace(cloudy, **same) == clear


@pytest.mark.parametrize("name", sorted(TEXTURED_LIBRARY))
def test_textured_scenarios_see_their_intruders_against_the_ground(name):
    """The camera looks below the horizon (tilt_deg < 0; a forward flight's nose-down pitch lowers it further), so
    the ground fills most of the frame, and at every frame time every intruder flies below the ego's nominal
    altitude: in the image it lies below the horizon line, where its line of sight meets the ground (or a
    structure standing on it) inside the ground plane, never the sky."""
    sc = load_scenario(name)
    cam = sc.ego.camera
    assert cam.tilt_deg <= -5.0
    f_px = (cam.width_px / 2) / math.tan(math.radians(cam.hfov_deg) / 2)
    horizon_row_px = (cam.height_px - 1) / 2 + f_px * math.tan(math.radians(cam.tilt_deg))  # no pitch: the highest
    assert horizon_row_px < 0.4 * cam.height_px, "at least 60 % of the rows below the horizon"
    nominal = NominalPath(sc.ego, sc.source)
    times_s = np.arange(0.0, sc.duration_s, 1.0 / cam.rate_hz)
    for i, spec in enumerate(sc.intruders):
        for traj in build_trajectories(spec, nominal, np.random.default_rng(0), sc.duration_s, key=f"intruders[{i}]"):
            for t_s in times_s:
                ego_m, intr_m = nominal.state(float(t_s))[0], traj.state(float(t_s))[0]
                drop_m = ego_m[2] - intr_m[2]
                assert drop_m > 2.0, (name, t_s, ego_m, intr_m)
                # where the line of sight through the intruder meets the ground, from the ego
                reach_m = np.hypot(*(intr_m - ego_m)[:2]) * ego_m[2] / drop_m
                assert reach_m < sc.world.ground_size_m / 2 - np.hypot(*ego_m[:2]), (name, t_s, reach_m)


def test_structures_scenario_has_structures_ahead_in_the_field_of_view():
    """structures_head_on_uav flies among trees and buildings: dozens stand inside the camera's horizontal field of
    view ahead at the start, none within the 25 m corridor around the ego's path (sim/world.py)."""
    sc = load_scenario("structures_head_on_uav")
    model = build_world(sc).model
    names = [model.geom(i).name for i in range(model.ngeom)]
    # one geom per structure, at its base's (x, y)
    base_m = np.array([model.geom_pos[i] for i, n in enumerate(names)
                       if re.fullmatch(r"tree_\d+_trunk|building_\d+|pole_\d+", n)])
    assert len(base_m) == sum(dataclasses.astuple(sc.world.structures)[:3])
    bearing_deg = np.degrees(np.arctan2(base_m[:, 1], base_m[:, 0]))
    ahead = (base_m[:, 0] > 0) & (np.abs(bearing_deg) < sc.ego.camera.hfov_deg / 2)
    assert ahead.sum() >= 30
    path_m = np.array([NominalPath(sc.ego).state(t)[0] for t in np.linspace(0.0, sc.duration_s, 41)])
    gap_m = np.min(np.hypot(*(path_m[None, :, :2] - base_m[:, None, :2]).transpose(2, 0, 1)), axis=1)
    assert gap_m.min() >= STRUCTURE_CLEARANCE_M - 1e-9


@pytest.mark.parametrize("name", sorted(EXPECTED_LIBRARY))
def test_library_scenario_loads_with_defaults_and_round_trips(name):
    sc = load_scenario(name)
    assert isinstance(sc, Scenario)
    assert sc.name == name
    assert sc.description.strip(), "every library scenario has a description line"
    assert 8.0 <= sc.duration_s <= 13.0
    assert (sc.ego.camera.width_px, sc.ego.camera.height_px, sc.ego.camera.rate_hz) == (640, 480, 30.0)
    assert sc.intruders
    assert sc.source == str(library_path(name))
    # the inverse mapping (used for meta.json) reads back to the same scenario
    assert scenario_from_dict(scenario_to_dict(sc), sc.source) == sc


def test_load_by_path_equals_load_by_name(tmp_path):
    p = tmp_path / "mine.yaml"
    p.write_text(library_path("crossing_uav").read_text())
    by_path = load_scenario(str(p))
    assert by_path.source == str(p)
    assert by_path == dataclasses.replace(load_scenario("crossing_uav"), source=str(p))


def test_nested_types_are_converted():
    sc = load_scenario("two_intruders")
    enc = sc.intruders[1].trajectory.encounter
    assert sc.intruders[1].trajectory.type is TrajectoryType.ENCOUNTER
    assert enc.kind is EncounterKind.CROSSING
    assert isinstance(enc.speed_mps, float) and enc.angle_deg == -100.0
    assert sc.ego.start_position_m == (0.0, 0.0, 120.0) and isinstance(sc.ego.path, tuple)
    assert isinstance(sc.intruders, tuple)


def test_name_defaults_to_file_stem(tmp_path):
    p = tmp_path / "no_name_here.yaml"
    p.write_text("schema_version: 1\nduration_s: 3\n")
    assert load_scenario(p).name == "no_name_here"


def _base() -> dict:
    return yaml.safe_load(library_path("two_intruders").read_text())


def _write(tmp_path: Path, data: dict | str) -> Path:
    p = tmp_path / "bad.yaml"
    p.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return p


def _set(d: dict, path: list, value) -> dict:
    d = copy.deepcopy(d)
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return d


# (id, mutate(base) -> data, key path, words expected in "expected ...", words in "found ...")
CASES = [
    ("unknown_key",
     lambda b: _set(b, ["intruders", 1, "trajectory", "encounter", "sped_mps"], 3.0),
     "intruders[1].trajectory.encounter.sped_mps", ["speed_mps", "did you mean"], ["sped_mps"]),
    ("wrong_type",
     lambda b: _set(b, ["intruders", 1, "trajectory", "encounter", "speed_mps"], "fast"),
     "intruders[1].trajectory.encounter.speed_mps", ["number"], ["'fast'"]),
    ("negative_speed",
     lambda b: _set(b, ["intruders", 1, "trajectory", "encounter", "speed_mps"], -3.0),
     "intruders[1].trajectory.encounter.speed_mps", ["speed", "0.1..60"], ["-3.0"]),
    ("bad_enum",
     lambda b: _set(b, ["intruders", 0, "trajectory", "encounter", "kind"], "sideways"),
     "intruders[0].trajectory.encounter.kind", ["'head_on'", "'crossing'"], ["'sideways'"]),
    ("resolution_too_big",
     lambda b: _set(b, ["ego"], {**b["ego"], "camera": {"width_px": 4096, "height_px": 2160}}),
     "ego.camera.width_px", ["1920"], ["4096"]),
    ("rate_not_dividing_physics",
     lambda b: _set(b, ["ego"], {**b["ego"], "imu": {"rate_hz": 400.0}}),
     "ego.imu.rate_hz", ["divides", "1500"], ["400"]),
    ("wrong_tuple_length",
     lambda b: _set(b, ["ego"], {**b["ego"], "start_position_m": [0.0, 30.0]}),
     "ego.start_position_m", ["list of 3 numbers"], ["2 items"]),
    ("missing_required",
     lambda b: {k: v for k, v in b.items() if k != "duration_s"},
     "duration_s", ["required"], ["missing"]),
    ("bool_is_not_a_number",
     lambda b: _set(b, ["duration_s"], True),
     "duration_s", ["number"], ["True"]),
    ("missing_trajectory_entry",
     lambda b: _set(b, ["intruders", 0, "trajectory"], {"type": "encounter"}),
     "intruders[0].trajectory.encounter", ["'encounter' entry"], ["missing"]),
    ("schema_version_wrong",
     lambda b: _set(b, ["schema_version"], 2),
     "schema_version", ["1"], ["2"]),
    ("schema_version_missing",
     lambda b: {k: v for k, v in b.items() if k != "schema_version"},
     "schema_version", ["required"], ["missing"]),
    ("path_not_starting_at_zero",
     lambda b: _set(b, ["ego", "path", 0, "t_s"], 1.0),
     "ego.path[0].t_s", ["0"], ["1.0"]),
    # every number has an upper bound, positions stay over the ground and under a ceiling (z up)
    ("ego_start_far_up",
     lambda b: _set(b, ["ego"], {**b["ego"], "start_position_m": [0.0, 0.0, 1e9]}),
     "ego.start_position_m", ["z in 0.5..1000 m"], ["1000000000.0"]),
    ("t_cpa_huge",
     lambda b: _set(b, ["intruders", 1, "trajectory", "encounter", "t_cpa_s"], 1.0e308),
     "intruders[1].trajectory.encounter.t_cpa_s", ["0..3600 s"], ["1e+308"]),
    ("intruder_below_ground",
     lambda b: _set(b, ["intruders", 1, "trajectory", "encounter", "vertical_offset_m"], -150.0),
     "intruders[1].trajectory.encounter.vertical_offset_m", ["altitude in 0..1000 m", "z = -30"], ["-150.0"]),
    ("waypoint_below_ground",
     lambda b: _set(b, ["intruders"], [{"kind": "uav", "trajectory": {"type": "waypoints", "waypoints": [
         {"t_s": 0.0, "position_m": [40.0, 0.0, -5.0]}, {"t_s": 9.0, "position_m": [40.0, 5.0, 100.0]}]}}]),
     "intruders[0].trajectory.waypoints[0].position_m", ["z in 0..1000 m", "ground is z = 0"], ["-5.0"]),
    ("ego_flies_into_the_ground",
     lambda b: _set(b, ["ego", "path"], [{"t_s": 0.0, "velocity_mps": [5.0, 0.0, -15.0]}]),
     "ego.path[0].velocity_mps", ["nominal altitude in 0.5..1000 m"], ["-15.0"]),
    ("imu_rate_huge",
     lambda b: _set(b, ["ego"], {**b["ego"], "imu": {"rate_hz": 1.5e6}}),
     "ego.imu.rate_hz", ["10..10000 Hz"], ["1500000.0"]),
    ("supersample_beyond_camera_range",
     lambda b: _set(b, ["ego"], {**b["ego"], "camera": {"model": {"supersample": 8}}}),
     "ego.camera.model.supersample", ["1..4"], ["8"]),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_malformed_scenario_gets_one_message(tmp_path, case):
    _, mutate, key_path, expected_words, found_words = case
    p = _write(tmp_path, mutate(_base()))
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(p))
    e = info.value
    msg = str(e)
    assert "\n" not in msg, "one message, one line"
    assert e.source == str(p) and msg.startswith(f"{p}: ")
    assert e.key_path == key_path, msg
    expected_part, _, found_part = msg.partition(": expected ")[2].rpartition(", found ")
    for w in expected_words:
        assert w in expected_part, f"{w!r} not in expected part of: {msg}"
    for w in found_words:
        assert w in found_part, f"{w!r} not in found part of: {msg}"


def test_yaml_syntax_error_names_the_line(tmp_path):
    p = _write(tmp_path, "schema_version: 1\nname: x\nduration_s: [1.0, 2.0\nego: {}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(p))
    msg = str(info.value)
    assert msg.startswith(f"{p}: line ") and "valid YAML" in msg and "syntax error" in msg


def test_duplicate_key_is_a_yaml_error_naming_both_lines(tmp_path):
    p = _write(tmp_path, "schema_version: 1\nduration_s: 5\nseed: 1\nduration_s: 6\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(p))
    msg = str(info.value)
    assert msg.startswith(f"{p}: line 4, column 1: expected valid YAML") and "'duration_s' given twice" in msg
    assert "first on line 2" in msg


def test_top_level_must_be_a_mapping(tmp_path):
    p = _write(tmp_path, "- 1\n- 2\n")
    with pytest.raises(ScenarioError, match=r"\(top level\): expected a mapping"):
        load_scenario(str(p))


def test_missing_file_and_misspelt_library_name():
    with pytest.raises(ScenarioError) as info:
        load_scenario("/nonexistent/dir/scenario.yaml")
    assert str(info.value).startswith("/nonexistent/dir/scenario.yaml: (file): expected ")
    assert "no such file" in str(info.value)
    with pytest.raises(ScenarioError, match="did you mean 'crossing_uav'"):
        load_scenario("crosing_uav")


def test_override_duration_checks_range():
    sc = load_scenario("head_on_uav")
    assert override_duration(sc, 1.5).duration_s == 1.5
    assert override_duration(sc, None) is sc
    with pytest.raises(ScenarioError, match="--seconds"):
        override_duration(sc, -1.0)


def test_cli_exits_2_with_one_message_and_no_traceback(tmp_path):
    bad = _set(_base(), ["intruders", 1, "trajectory", "encounter", "speed_mps"], -3.0)
    p = _write(tmp_path, bad)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-m", "sim.cli", "export", str(p), "--out", str(tmp_path / "rec")],
                          capture_output=True, text=True, cwd=REPO, env=env, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert str(p) in lines[0] and "intruders[1].trajectory.encounter.speed_mps" in lines[0]
    assert not (tmp_path / "rec").exists(), "nothing is written for an invalid scenario"


# ------------------------------------------------------------------------------------------------ input bounds
def _one_line_error(text: str, tmp_path: Path) -> ScenarioError:
    p = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(p))
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(f"{p}: "), msg
    return info.value


def test_exponent_form_is_a_number(tmp_path):
    """YAML 1.1 reads 1e9 as a string; the loader reads the YAML 1.2 form, so it is a number with a range."""
    base = _base()
    base["ego"]["camera"] = {"model": {"exposure_s": "2e-3", "full_well_e": "6E3"}}
    text = yaml.safe_dump(base, sort_keys=False).replace("'2e-3'", "2e-3").replace("'6E3'", "6E3")
    sc = load_scenario(_write(tmp_path, text))
    assert sc.ego.camera.model.exposure_s == 2e-3 and sc.ego.camera.model.full_well_e == 6000.0
    e = _one_line_error(text.replace("duration_s: 10.0", "duration_s: 1e308"), tmp_path)
    assert e.key_path == "duration_s" and "0.001..3600 s" in e.expected and str(e).endswith("found 1e+308")
    # a string that only looks like one stays a string
    assert scenario_from_dict({**_base(), "name": "1e9x"}).name == "1e9x"


def test_deep_nesting_is_one_error_not_a_recursion_error(tmp_path):
    e = _one_line_error("schema_version: 1\nduration_s: 5\na: " + "[" * 5000 + "]" * 5000 + "\n", tmp_path)
    assert e.key_path.startswith("line 3, column ") and "nested at most 32 levels" in e.expected


def test_alias_bomb_is_refused_before_it_is_expanded(tmp_path):
    levels = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    levels += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 7)]  # 10**7 leaves
    e = _one_line_error("schema_version: 1\nduration_s: 5\n" + "\n".join(levels) + "\nname: *a6\n", tmp_path)
    assert "at most 100000 YAML nodes" in e.expected and len(str(e)) < 400
    e = _one_line_error("schema_version: 1\nduration_s: 5\nname: &r [1, *r]\n", tmp_path)
    assert "alias inside its own anchor" in str(e)
    # nesting built from aliases, each anchor shallow: deep once expanded
    chain = ["b0: &b0 [[[[x]]]]"] + [f"b{i}: &b{i} [[[[*b{i - 1}]]]]" for i in range(1, 20)]
    e = _one_line_error("schema_version: 1\nduration_s: 5\n" + "\n".join(chain) + "\n", tmp_path)
    assert "nested at most 32 levels deep (aliases expanded)" in e.expected


def test_input_is_size_limited_before_parsing(tmp_path):
    from scenarios.loader import MAX_SCENARIO_BYTES, parse_scenario_text

    text = "schema_version: 1\nduration_s: 5\n# " + "x" * MAX_SCENARIO_BYTES + "\n"
    e = _one_line_error(text, tmp_path)
    assert e.key_path == "(file)" and f"at most {MAX_SCENARIO_BYTES} bytes" in e.expected and len(str(e)) < 400
    with pytest.raises(ScenarioError, match=f"at most {MAX_SCENARIO_BYTES} bytes"):
        parse_scenario_text(text)


def test_error_quotes_a_short_one_line_excerpt(tmp_path):
    from detector.errors import EXCERPT_CHARS

    # a large file that is one scalar (not a mapping), a long string where a number belongs
    e = _one_line_error("y" * 500_000 + "\n", tmp_path)
    assert e.key_path == "(top level)" and len(str(e)) < len(str(e.source)) + 200
    e = _one_line_error(f"schema_version: 1\nduration_s: '{'9' * 5000}'\n", tmp_path)
    found = str(e).rpartition(", found ")[2]
    assert len(found) <= EXCERPT_CHARS and found.startswith("'999")
    # a key and a parser message with newlines or control characters stay on one line, escaped
    e = _one_line_error('schema_version: 1\nduration_s: 5\n"ego\\nx": 1\n', tmp_path)
    assert e.key_path == "ego\\nx"
    e = _one_line_error("schema_version: 1\nduration_s: 5\nname: a\x01b\n", tmp_path)  # PyYAML: 2 lines
    assert e.expected == "valid YAML" and "unacceptable character #x0001" in str(e)
