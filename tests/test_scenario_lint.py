"""Lint of the scenario library: every library scenario loads, compiles into a MuJoCo world and flies 2 s of its
scripted path (physics, controller, IMU; no rendering) without a single MuJoCo warning (instability, bad contacts,
buffer overflows) and with the ego still airborne and near its nominal path."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from scenarios.loader import library_names, load_scenario
from sim.simulation import Simulation
from sim.trajectories import NominalPath

LINT_SECONDS = 2.0


@pytest.mark.parametrize("name", library_names())
def test_library_scenario_compiles_and_steps_cleanly(name):
    sc = dataclasses.replace(load_scenario(name), duration_s=LINT_SECONDS)
    with Simulation(sc, render=False) as sim:
        assert sim.model.nbody > 1 + sum(i.count for i in sc.intruders), "ego and every intruder are bodies"
        steps = [sim.step_frame() for _ in range(sim.n_frames)]
        warnings = {mujoco.mjtWarning(i).name: int(sim.data.warning[i].number)
                    for i in range(len(sim.data.warning)) if sim.data.warning[i].number}
        assert not warnings, f"{name}: MuJoCo warnings {warnings}"
        t_end = steps[-1].frame.t_s
        assert t_end == pytest.approx(LINT_SECONDS, abs=1.0 / sc.ego.camera.rate_hz)
        assert sim.data.time == pytest.approx(t_end, abs=1.5 / sc.timing.physics_hz)
    # the ego flew: still in the air, close to its nominal path, with a finite state and IMU
    nominal_m, _ = NominalPath(sc.ego, sc.source).state(t_end)
    ego = steps[-1].ego
    assert np.all(np.isfinite(ego.position_m)) and ego.position_m[2] > 5.0
    assert np.linalg.norm(ego.position_m - nominal_m) < 5.0, (ego.position_m, nominal_m)
    imu = [s for st in steps for s in st.imu]
    # the flight's samples plus the pre-flight readings at rest (ego.imu.preflight_s) that come with frame 0
    n_pre = round(sc.ego.imu.preflight_s * sc.ego.imu.rate_hz)
    assert len(imu) == pytest.approx(LINT_SECONDS * sc.ego.imu.rate_hz + 1 + n_pre, abs=2)
    assert all(np.all(np.isfinite(s.gyro_radps)) and np.all(np.isfinite(s.accel_mps2)) for s in imu)


# Each library scenario is about its intruders: they must be in the camera's view for a good part of the run.
MIN_VISIBLE_FRACTION = 0.5


@pytest.mark.slow
@pytest.mark.parametrize("name", library_names())
def test_library_intruders_are_in_view_for_most_of_the_run(name):
    sc = load_scenario(name)
    with Simulation(sc, render=False) as sim:  # ground-truth geometry without rendering
        n = sim.n_frames
        in_view = sum(bool(sim.step_frame().frame.objects) for _ in range(n))
    assert in_view >= MIN_VISIBLE_FRACTION * n, f"{name}: intruders in view in {in_view} of {n} frames"
