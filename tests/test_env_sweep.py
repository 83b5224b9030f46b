"""The env's sweep mode (``AvoidEnv(sweep=...)``) against the batch runner's ``sim.batch.sweep.load_sweep``
(``Sweep.encounter(i) -> Encounter(scenario, seed, params)``, deterministic in i).

``sim.batch`` comes with the batch runner (``uavtb regress``); on a branch without it these tests fail at the
import below, by design: the env's sweep mode is coded against that interface only.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import sim  # noqa: F401
from sim.batch.sweep import load_sweep
from sim.envs.avoid import AvoidEnv, EnvArgumentError

SWEEP = "cc_encounters"  # the library sweep of `uavtb sweep`


@pytest.fixture(autouse=True)
def _no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def test_each_reset_flies_an_encounter_of_the_sweep():
    sweep = load_sweep(SWEEP)
    env = gym.make("uavtb/Avoid-v0", sweep=SWEEP, seconds=0.5)
    obs0, info0 = env.reset(options={"encounter": 0})
    encounter = sweep.encounter(0)
    assert info0["encounter_index"] == 0 and info0["run_seed"] == encounter.seed
    assert info0["scenario"] == encounter.scenario.name and info0["encounter_params"] == dict(encounter.params)
    again, info = env.reset(options={"encounter": 0})
    assert data_equivalence(obs0, again, exact=True) and info == info0
    drawn = [env.reset(seed=s)[1]["encounter_index"] for s in (1, 2, 3, 4)]
    assert len(set(drawn)) > 1  # np_random draws the encounter
    assert [env.reset(seed=s)[1]["encounter_index"] for s in (1, 2, 3, 4)] == drawn
    env.close()


def test_check_env_in_sweep_mode():
    env = gym.make("uavtb/Avoid-v0", sweep=SWEEP, seconds=0.5)
    check_env(env.unwrapped)
    env.close()


def test_sweep_and_scenario_together_are_refused():
    with pytest.raises(EnvArgumentError, match="scenario: expected None when sweep is given"):
        AvoidEnv("cc_crossing_uav", sweep=SWEEP)
    env = AvoidEnv(sweep=SWEEP, seconds=0.5)
    with pytest.raises(EnvArgumentError, match="run_seed: expected none with a sweep"):
        env.reset(options={"run_seed": 1})
