"""Train an avoidance policy in ``uavtb/Avoid-v0`` with stable-baselines3's PPO, on the oracle detector's tracks,
and save it where ``uavtb run --policy`` loads it (docs/env.md, README "Training a policy").

    pip install -e '.[rl]'
    python examples/train_avoid_ppo.py --out results/rl/ppo_avoid        # 400k steps: about 15 min here (docs/env.md)
    uavtb run cc_crossing_uav --detector sw-carry --policy results/rl/ppo_avoid --out results/rl/run

The agent flies the collision courses of the library (``cc_*``, one env each in one process: a
``DummyVecEnv``), physics-only with the exact ground-truth boxes (``detector="oracle"``), in the residual action
mode (the zero action flies the mission path) at 15 decisions a second (``frames_per_step=2``). Observations and
rewards are normalised by ``VecNormalize``; its observation statistics are saved with the model so that the loop
policy normalises alike.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import sim  # noqa: F401  (registers uavtb/Avoid-v0)
from sim.envs.learned import cpu_torch_without_triton, save_learned_policy

cpu_torch_without_triton()  # before torch: Triton crashes next to llvmpipe (sim.envs.learned)
import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize  # noqa: E402

TRAIN_SCENARIOS = ("cc_crossing_uav", "cc_head_on_uav", "cc_converging_uav", "cc_two_intruders", "cc_yaw_crossing",
                   "cc_goose_head_on", "cc_crow_converging")
ENV_KWARGS = {"detector": "oracle", "observation_mode": "tracks", "max_tracks": 4, "frames_per_step": 2,
              "action_mode": "residual"}


def make_env(scenario: str, rank: int, seed: int):
    def thunk():
        env = Monitor(gym.make("uavtb/Avoid-v0", scenario=scenario, **ENV_KWARGS))
        env.reset(seed=seed + rank)
        return env
    return thunk


class StopAfter(BaseCallback):
    """Ends training once ``minutes`` of wall-clock time have passed (the model trained so far is saved)."""

    def __init__(self, minutes: float | None):
        super().__init__()
        self.limit_s = None if minutes is None else 60.0 * minutes
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        return self.limit_s is None or time.perf_counter() - self.t0 < self.limit_s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/rl/ppo_avoid"))
    ap.add_argument("--timesteps", type=int, default=400_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-minutes", type=float, default=None, help="stop training after this wall-clock time")
    args = ap.parse_args()
    torch.set_num_threads(1)  # a small MLP: one thread is fastest, and leaves the other core to the simulator
    venv = DummyVecEnv([make_env(s, k, args.seed) for k, s in enumerate(TRAIN_SCENARIOS)])
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=0.99)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=5, learning_rate=3e-4, gamma=0.99,
                gae_lambda=0.95, ent_coef=0.0, seed=args.seed, verbose=1,
                policy_kwargs={"net_arch": [64, 64], "log_std_init": -1.0})
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=args.timesteps, callback=StopAfter(args.max_minutes))
    wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    period_s = venv.get_attr("frame_period_s")[0]
    rms = venv.obs_rms
    policy_json = save_learned_policy(args.out, model, env=dict(ENV_KWARGS, frame_period_s=period_s),
                                      obs_normalization={"mean": rms.mean, "var": rms.var,
                                                         "epsilon": venv.epsilon, "clip": venv.clip_obs})
    episodes = [ep for env in venv.venv.envs for ep in env.get_episode_rewards()]
    summary = {"timesteps": int(model.num_timesteps), "wall_s": round(wall_s, 1), "cpu_s": round(cpu_s, 1),
               "episodes": len(episodes),
               "first_20_episode_return_mean": float(np.mean(episodes[:20])) if episodes else None,
               "last_20_episode_return_mean": float(np.mean(episodes[-20:])) if episodes else None}
    (args.out / "training.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary))
    print(f"saved {policy_json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
