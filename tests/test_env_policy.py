"""A policy trained in the env as a loop Policy (sim/envs/learned.py): ``make_policy(path)``, ``uavtb run
--policy PATH``, one-line errors for missing or unreadable models, and the same flight in the env and in the loop.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import sim  # noqa: F401
from detector.errors import UavtbError
from sim.envs.avoid import AvoidEnv
from sim.envs.learned import LearnedPolicy, LearnedPolicyConfig, LearnedPolicyError
from sim.loop.policies import make_policy, policy_names


class LinearModel:
    """A linear policy a = clip(W·obs + b, -1, 1): a real, if small, model with the ``predict`` interface of
    the RL libraries."""

    def __init__(self, n_obs: int, seed: int):
        rng = np.random.default_rng(seed)
        self.w = rng.normal(0.0, 0.3, (4, n_obs))
        self.b = np.array([0.0, 0.1, -0.1, 0.05])

    def predict(self, obs, deterministic=True):
        return np.clip(self.w @ np.asarray(obs, float) + self.b, -1.0, 1.0).astype(np.float32), None


def test_policy_names_unchanged():
    assert policy_names() == ["baseline", "none", "oracle"]


@pytest.mark.parametrize("content", [None, "{", json.dumps({"schema": "other"}),
                                     json.dumps({"schema": "uavtb.learned_policy/1", "library": "stable-baselines3",
                                                 "env": {"observation_mode": "image"}})])
def test_missing_or_unreadable_model_is_one_line(tmp_path, content):
    folder = tmp_path / "model"
    if content is not None:
        folder.mkdir()
        (folder / "policy.json").write_text(content)
    with pytest.raises(LearnedPolicyError) as e:
        make_policy(str(folder))
    text = str(e.value)
    assert "\n" not in text and str(folder) in text and "expected" in text and "found" in text
    assert isinstance(e.value, UavtbError)


def test_unknown_name_mentions_model_paths():
    with pytest.raises(ValueError, match="or a path to a saved model"):
        make_policy("basline")


def test_uavtb_run_refuses_a_missing_model(tmp_path, capsys):
    from sim.cli import main

    with pytest.raises(SystemExit) as e:  # argparse rejects it before anything is built
        main(["run", "cc_crossing_uav", "--policy", str(tmp_path / "nope"), "--out", str(tmp_path / "o")])
    code = e.value.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "expected a saved model" in err


def test_the_loop_flies_a_learned_policy_as_the_env_does():
    """The env's observation and action mapping and the loop Policy's are one: the same model, run seed and
    decision rate give the same flight, frame for frame."""
    from scenarios.loader import load_scenario
    from sim.loop.runner import LoopConfig, LoopRunner

    env = AvoidEnv("cc_crossing_uav", seconds=2.0, frames_per_step=2, action_mode="residual", max_tracks=3)
    model = LinearModel(env.observation_space.shape[0], seed=3)
    obs, _ = env.reset(options={"run_seed": 5})
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(model.predict(obs)[0])
        done = terminated or truncated
    env_positions = np.array([f.step.ego.position_m for f in env._runner.trace])
    env.close()

    config = LearnedPolicyConfig("test", "linear", "LinearModel", 3, 2, "residual")
    policy = LearnedPolicy(model, config, 1.0 / 30.0, None)
    with LoopRunner(load_scenario("cc_crossing_uav"), LoopConfig(detector="oracle", policy="none"),
                    seconds=2.0) as runner:
        result = runner.run(policy, seed=5)
    loop_positions = np.array([f.step.ego.position_m for f in result.trace])
    assert loop_positions.shape == env_positions.shape == (61, 3)
    np.testing.assert_array_equal(loop_positions, env_positions)
    assert result.metrics.run.policy == "learned"
    # it left the mission path: the model acted (the zero residual would fly it within a few cm)
    mission = np.array([f.mission.position_m for f in result.trace])
    assert np.max(np.linalg.norm(loop_positions - mission, axis=1)) > 1.0


@pytest.mark.slow
def test_stable_baselines3_model_round_trip(tmp_path):
    """Train PPO for a few steps, save it with save_learned_policy, load it with make_policy and fly it."""
    pytest.importorskip("stable_baselines3")
    from sim.envs.learned import cpu_torch_without_triton, save_learned_policy

    cpu_torch_without_triton()
    import gymnasium as gym
    from stable_baselines3 import PPO

    from scenarios.loader import load_scenario
    from sim.loop.runner import LoopConfig, LoopRunner

    kwargs = {"seconds": 1.0, "frames_per_step": 2, "action_mode": "residual"}
    env = gym.make("uavtb/Avoid-v0", **kwargs)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=32)
    save_learned_policy(tmp_path / "m", model, env={"observation_mode": "tracks", "max_tracks": 4,
                                                     "frames_per_step": 2, "action_mode": "residual",
                                                     "frame_period_s": env.unwrapped.frame_period_s})
    policy = make_policy(str(tmp_path / "m"))
    assert isinstance(policy, LearnedPolicy) and policy.config.algorithm == "PPO"
    with LoopRunner(load_scenario("cc_crossing_uav"), LoopConfig(detector="oracle", policy="none"),
                    seconds=1.0) as runner:
        result = runner.run(policy, seed=1)
    assert result.metrics.run.policy == "learned"
    assert result.metrics.run.policy_params["model_sha256"] == policy.config.model_sha256
    env.close()
