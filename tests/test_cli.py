"""The `uavtb` CLI (sim/cli.py), exports and renders (sim/export.py), the bench harness (sim/bench.py) and the README:
its Quick start, its Python example (run here) and its scenario-key table (checked against the schema)."""

from __future__ import annotations

import dataclasses
import filecmp
import json
import math
import re
import sys
import typing
from pathlib import Path

import cv2
import numpy as np
import pytest

from detector.recording import FORWARD_CAMERA_BODY_FROM_CAM, read_recording
from scenarios import schema
from scenarios.loader import library_names
from sim.cli import main

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()
EXPORT_SECONDS = "0.5"


def _code_blocks(section_title: str, lang: str) -> list[str]:
    """Fenced code blocks of language ``lang`` in the README section that starts with ``## section_title``."""
    m = re.search(rf"^## {re.escape(section_title)}\s*$(.*?)(?=^## |\Z)", README, re.M | re.S)
    assert m, f"README has no section '## {section_title}'"
    return re.findall(rf"^```{lang}\n(.*?)^```", m.group(1), re.M | re.S)


# ------------------------------------------------------------------------------------------------ README
def test_readme_quick_start_opens_with_make_demo_and_make_test():
    blocks = _code_blocks("Quick start", "sh")
    assert blocks and blocks[0].strip().splitlines() == ["make demo", "make test"]


def _leaf_keys(cls, prefix: str = "") -> list[str]:
    out = []
    for f in dataclasses.fields(cls):
        if (cls, f.name) == (schema.Scenario, "source"):
            continue
        tp = typing.get_type_hints(cls)[f.name]
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if dataclasses.is_dataclass(tp):
            out += _leaf_keys(tp, f"{prefix}{f.name}.")
        elif typing.get_origin(tp) is tuple and args and dataclasses.is_dataclass(args[0]):
            out += _leaf_keys(args[0], f"{prefix}{f.name}[i].")
        elif args and dataclasses.is_dataclass(args[0]):  # Optional[dataclass]
            out += _leaf_keys(args[0], f"{prefix}{f.name}.")
        else:
            out.append(prefix + f.name)
    return out


def test_readme_documents_every_scenario_key():
    keys = _leaf_keys(schema.Scenario)
    assert "intruders[i].trajectory.encounter.speed_mps" in keys and len(keys) > 50
    table = README.split("### Scenario file format", 1)[1]
    missing = [k for k in keys if f"`{k}`" not in table]
    assert not missing, f"README's scenario table lacks {missing}"


@pytest.mark.render
def test_readme_python_example_runs(capsys):
    blocks = _code_blocks("Python example", "python")
    code = blocks[0]
    assert "load_scenario" in code and "Simulation" in code and "step.imu" in code
    exec(compile(code, "README.md:python-example", "exec"), {"__name__": "readme_example"})
    out = capsys.readouterr().out
    assert "IMU samples since the previous frame" in out
    n_imu = int(re.search(r"^(\d+) IMU samples since the previous frame", out, re.M).group(1))
    assert n_imu in (500 // 30, 500 // 30 + 1)  # 500 Hz IMU, 30 Hz camera: 16 or 17 samples per frame


# ------------------------------------------------------------------------------------------------ CLI basics
def test_scenarios_command_lists_the_library_one_line_each(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == library_names()
    assert all(re.search(r"\d+(\.\d+)? s\s+\d+ (uav|bird)", ln) for ln in lines), lines


def test_hosted_commands_are_added_and_their_errors_handled(monkeypatch, capsys):
    """A package's ``add_commands(subparsers)`` adds subcommands; their exit code and UavtbErrors go through main."""
    import types

    from detector.errors import RecordingError

    def add_commands(sub):
        p = sub.add_parser("fake-detect")
        p.add_argument("--fail", action="store_true")
        p.set_defaults(func=lambda a: (_ for _ in ()).throw(RecordingError("rec: meta.json: expected x, found y"))
                       if a.fail else 7)

    import sim.cli

    monkeypatch.setattr(sim.cli, "HOSTED_COMMAND_MODULES",
                        (*sim.cli.HOSTED_COMMAND_MODULES, types.SimpleNamespace(add_commands=add_commands)))
    assert main(["fake-detect"]) == 7
    assert main(["fake-detect", "--fail"]) == 2
    assert capsys.readouterr().err.strip() == "uavtb: error: rec: meta.json: expected x, found y"


def test_user_error_is_one_message_and_exit_2(capsys, tmp_path):
    code = main(["export", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("uavtb: error: ") and "missing.yaml" in err[0]


# ------------------------------------------------------------------------------------------------ export/render
def _export(out: Path, seed: str | None = None) -> Path:
    args = ["export", "crossing_uav", "--out", str(out), "--seconds", EXPORT_SECONDS, "--no-progress"]
    assert main(args + (["--seed", seed] if seed else [])) == 0
    return out


@pytest.fixture(scope="module")
def two_exports(tmp_path_factory):
    base = tmp_path_factory.mktemp("exports")
    return _export(base / "a"), _export(base / "b")


@pytest.mark.render
def test_same_scenario_and_seed_export_bit_identical(two_exports):
    a, b = two_exports
    frames = sorted(p.name for p in (a / "frames").glob("*.png"))
    assert len(frames) == round(float(EXPORT_SECONDS) * 30) + 1
    for sub in ("frames", "masks"):
        names = sorted(p.name for p in (a / sub).glob("*.png"))
        assert names == sorted(p.name for p in (b / sub).glob("*.png")) and names
        match, mismatch, errors = filecmp.cmpfiles(a / sub, b / sub, names, shallow=False)
        assert not mismatch and not errors, f"{sub}: differ {mismatch}"
    for name in ("imu.csv", "frames.csv", "objects.csv", "meta.json"):
        assert filecmp.cmp(a / name, b / name, shallow=False), name


@pytest.mark.render
@pytest.mark.slow
def test_another_seed_changes_the_noise(two_exports, tmp_path):
    a, _ = two_exports
    c = _export(tmp_path / "c", seed="12345")
    assert not filecmp.cmp(a / "imu.csv", c / "imu.csv", shallow=False)
    assert json.loads((c / "meta.json").read_text())["seed"] == 12345


@pytest.mark.render
def test_export_reads_back_with_consistent_ground_truth(two_exports):
    rec = read_recording(two_exports[0])
    meta = rec.meta
    assert meta["scenario_name"] == "crossing_uav" and meta["scenario"]["duration_s"] == float(EXPORT_SECONDS)
    assert meta["versions"]["mujoco"] and meta["intrinsics"]["width_px"] == 640
    # a forward camera pitched up by the scenario's tilt: the mounting the EKF needs, taken from the simulated poses
    def body_from_cam(tilt_rad: float) -> np.ndarray:  # columns: image right, image down, optical axis (body axes)
        c, s = math.cos(tilt_rad), math.sin(tilt_rad)
        return np.array([[0.0, s, c], [-1.0, 0.0, 0.0], [0.0, -c, s]])

    np.testing.assert_allclose(body_from_cam(0.0), FORWARD_CAMERA_BODY_FROM_CAM, atol=1e-12)
    tilt = math.radians(meta["scenario"]["ego"]["camera"]["tilt_deg"])
    assert tilt > 0  # the library's crossing_uav looks above the horizon (README "Scenarios")
    np.testing.assert_allclose(rec.rotation_body_from_cam, body_from_cam(tilt), atol=1e-9)
    assert rec.has_masks and rec.has_objects and rec.has_true_motion
    # the flight's samples and the 2 s pre-flight segment before t = 0 (ego.imu.preflight_s)
    assert len(rec.imu) == pytest.approx(float(EXPORT_SECONDS) * 500 + 1 + 1000, abs=1)
    assert rec.imu.t_s[0] == pytest.approx(-2.0) and rec.imu_between(0)[-1].t_s == 0.0
    seen = 0
    for item in rec:
        f = item.frame
        assert f.gray.shape == (480, 640) and f.rgb.shape == (480, 640, 3)
        for o in f.objects:  # every ground-truth box is the bounding box of its mask pixels
            ys, xs = np.nonzero(f.instance_ids == o.object_id)
            assert len(xs) > 0
            assert (o.box.x0, o.box.y0, o.box.x1, o.box.y1) == (xs.min(), ys.min(), xs.max(), ys.max())
            seen += 1
    assert seen > 0, "the crossing UAV is in view at the start of crossing_uav"


@pytest.mark.render
def test_render_writes_playable_mp4_and_contact_sheet(tmp_path, capsys):
    assert main(["render", "crossing_uav", "--out", str(tmp_path), "--seconds", EXPORT_SECONDS,
                 "--no-progress"]) == 0
    mp4, sheet = tmp_path / "crossing_uav.mp4", tmp_path / "crossing_uav_contact.png"
    assert str(mp4) in capsys.readouterr().out
    cap = cv2.VideoCapture(str(mp4))
    n, first = 0, None
    while True:
        ok, img = cap.read()
        if not ok:
            break
        first = img if first is None else first
        n += 1
    cap.release()
    assert n == round(float(EXPORT_SECONDS) * 30) + 1
    assert first.shape == (480, 640, 3) and first.std() > 5  # a real picture, not a blank frame
    img = cv2.imread(str(sheet))
    assert img is not None and img.shape[1] == 4 * 320


# ------------------------------------------------------------------------------------------------ bench
def test_bench_table_and_json_shape(monkeypatch, tmp_path, capsys):
    import io

    from sim import bench

    monkeypatch.setattr(bench, "bench_physics", lambda plan: (3000.0, [2900.0, 3000.0, 3100.0], 1500.0))
    monkeypatch.setattr(bench, "bench_render", lambda plan, w, h: (1e7 / (w * h), 0.5e7 / (w * h)))
    monkeypatch.setattr(bench, "bench_edge_aa_cost", lambda plan: (50.0, 55.0))
    monkeypatch.setattr(bench, "bench_world_step", lambda plan: (45.0, [44.0, 45.0, 46.0], 30.0))
    import types

    def broken(quick):
        raise RuntimeError("core exploded")

    monkeypatch.setitem(sys.modules, "uavtb_fake_rtl_bench", types.SimpleNamespace(run_benchmarks=broken))
    monkeypatch.setattr(bench, "HOSTED_BENCH_MODULES", (("detector", "detector.no_such_bench_module"),
                                                        ("rtl", "uavtb_fake_rtl_bench")))
    out = io.StringIO()
    res = bench.run_all(json_path=tmp_path / "b.json", quick=True, progress=False, out=out)
    on_disk = json.loads((tmp_path / "b.json").read_text())
    assert on_disk == json.loads(json.dumps(res))
    assert on_disk["physics_steps_per_s"] == 3000.0
    assert set(on_disk["render_fps"]) == {"320x240", "640x480", "1280x720"}
    assert on_disk["render_fps_one_core"]["640x480"] == pytest.approx(0.5e7 / (640 * 480))
    assert on_disk["world_step_fps"] == {"640x480": 45.0}
    assert on_disk["edge_aa_cost_one_core"] == {"640x480": {"with": 50.0, "without": 55.0}}
    assert on_disk["sections"]["detector"].startswith("failed: ModuleNotFoundError")
    table = out.getvalue()
    assert "| sim | physics (mj_step) | 3,000.0 steps/s | 1,500 (real time at physics_hz) | 2.00 |" in table
    assert f"| {1e7 / (640 * 480) / 60:.2f} |" in table  # render ratio against the 60 fps target
    assert "interleaved: with edge anti-aliasing | 50.0 frames/s | 55 (without it) | 0.91 |" in table
    assert on_disk["sections"]["rtl"] == "failed: RuntimeError: core exploded"
    assert "Sections FAILED: detector (ModuleNotFoundError" in table and "rtl (RuntimeError: core exploded)" in table


@pytest.mark.render
@pytest.mark.slow
def test_bench_quick_measures_for_real(tmp_path, monkeypatch):
    from sim import bench

    # the simulator's own sections; the detector and RTL benches are measured and tested by their packages
    monkeypatch.setattr(bench, "HOSTED_BENCH_MODULES", ())
    proc_json = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--json", str(proc_json), "--no-progress"]) == 0
    res = json.loads(proc_json.read_text())
    assert res["physics_steps_per_s"] > 0 and res["world_step_fps"]["640x480"] > 0
    assert all(v > 0 for v in res["render_fps"].values())
    assert all(v > 0 for v in res["render_fps_one_core"].values())
    cost = res["edge_aa_cost_one_core"]["640x480"]
    assert cost["with"] > 0 and cost["without"] > 0
    print(json.dumps({k: res[k] for k in ("physics_steps_per_s", "render_fps", "render_fps_one_core", "world_step_fps")}), file=sys.stderr)


# ------------------------------------------------------------------------------------------------ issue 10
def _fake_sim_sections(monkeypatch):
    from sim import bench

    monkeypatch.setattr(bench, "bench_physics", lambda plan: (3000.0, [3000.0], 1500.0))
    monkeypatch.setattr(bench, "bench_render", lambda plan, w, h: (100.0, 50.0))
    monkeypatch.setattr(bench, "bench_edge_aa_cost", lambda plan: (50.0, 55.0))
    monkeypatch.setattr(bench, "bench_world_step", lambda plan: (45.0, [45.0], 30.0))
    return bench


def test_bench_with_a_section_that_cannot_be_imported_fails(monkeypatch, capsys):
    """No "optional import": a section whose module is missing is a failed section and a failed bench."""
    bench = _fake_sim_sections(monkeypatch)
    monkeypatch.setattr(bench, "HOSTED_BENCH_MODULES", (("detector", "detector.no_such_bench_module"),))
    assert main(["bench", "--quick", "--no-progress"]) == 1
    captured = capsys.readouterr()
    assert "Sections FAILED: detector (ModuleNotFoundError" in captured.out
    assert "uavtb bench: sections failed: detector" in captured.err


def test_bench_names_every_hosted_section():
    from sim import bench

    assert dict(bench.HOSTED_BENCH_MODULES) == {"detector": "detector.bench", "rtl": "rtl_bridge.bench",
                                               "loop": "sim.loop.bench", "env": "sim.envs.bench",
                                               "batch": "sim.batch.bench"}


@pytest.mark.parametrize("argv", [
    ["export", "crossing_uav", "--out", "o"], ["render", "crossing_uav", "--out", "o"], ["demo"], ["bench"],
    ["detect", "rec", "--out", "o"], ["eval", "rec"], ["synth"], ["regress", "smoke"],
    ["sweep", "cc_encounters", "--n", "1"], ["parallax", "rec"],
])
def test_every_long_command_takes_no_progress(argv):
    from sim.cli import build_parser

    args = build_parser().parse_args([*argv, "--no-progress"])
    assert args.no_progress is True
    assert build_parser().parse_args(argv).no_progress is False


def test_timed_step_shows_message_and_duration_unless_progress_is_off(capsys):
    from detector.progress import progress_enabled, timed_step

    with timed_step("building the thing (about 3 s)", 3.0):
        pass
    err = capsys.readouterr().err
    assert "building the thing (about 3 s)" in err
    assert err.rstrip().splitlines()[-1].startswith("building the thing (about 3 s): done in ")
    with progress_enabled(False), timed_step("building the thing", 3.0):
        pass
    with timed_step("building the thing", 3.0, enabled=False):
        pass
    assert capsys.readouterr().err == ""
    with timed_step("synthesising", None):  # no estimate: the elapsed time only
        pass
    assert capsys.readouterr().err.rstrip().splitlines()[-1].startswith("synthesising: done in ")


def test_rtl_build_estimate_is_the_previous_build_or_the_default(tmp_path):
    from rtl_bridge import build as B

    assert B.build_estimate_s(tmp_path) == B.DEFAULT_BUILD_ESTIMATE_S
    (tmp_path / "last_build_s.txt").write_text("87.5\n")
    assert B.build_estimate_s(tmp_path) == 87.5
    (tmp_path / "last_build_s.txt").write_text("garbage\n")
    assert B.build_estimate_s(tmp_path) == B.DEFAULT_BUILD_ESTIMATE_S


@pytest.mark.rtl
@pytest.mark.slow
def test_rtl_build_says_so_on_a_miss_and_nothing_on_a_hit(tmp_path, capsys):
    from rtl_bridge import build as B

    cfg = B.CoreConfig(16, 12)
    p = B.build(cfg, cache=tmp_path)
    err = capsys.readouterr().err
    assert f"building the verilated core 16x12 (about {B.DEFAULT_BUILD_ESTIMATE_S:.0f} s)" in err
    assert "done in " in err.rstrip().splitlines()[-1]
    assert float((tmp_path / "last_build_s.txt").read_text()) > 0  # the next miss's estimate
    assert B.build(cfg, cache=tmp_path) == p
    assert capsys.readouterr().err == ""  # a cache hit is silent


def test_ci_runs_lint_before_the_tests():
    run = (REPO / ".ci" / "run").read_text().strip().splitlines()
    assert run[-2:] == ["make lint", "make test"]  # set -e: a lint failure stops CI before the tests
    makefile = (REPO / "Makefile").read_text()
    lint = makefile.split("\nlint:", 1)[1].split("\n\n", 1)[0]
    assert "ruff check sim detector rtl_bridge scenarios tests" in lint and "-m rtl_bridge.lint" in lint
    assert "skipped" not in lint  # the Verilator lint is not optional
