"""The Gymnasium env (sim/envs, docs/env.md): registration, Gymnasium's own checker, determinism, vector envs,
wrappers, episode end and reward terms, bad arguments, and the trained-policy hook of ``uavtb run``.

Every test turns warnings into errors (``_no_warnings``): Gymnasium's checker reports through ``warnings.warn``,
so a check that only warns fails here too. No warning is filtered.
"""

from __future__ import annotations

import math
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import sim  # noqa: F401  (registers the ids)
from sim.envs import DEFAULT_MAX_EPISODE_STEPS, ENV_IDS
from sim.envs.avoid import TERMS, AvoidEnv, EnvArgumentError

ROOT = Path(__file__).resolve().parents[1]
SHORT_S = 0.5  # 16 frames: enough for the checks that do not need a whole encounter


@pytest.fixture(autouse=True)
def _no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def _rollout(env, seed: int, n: int, actions: np.ndarray):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for k in range(n):
        step = env.step(actions[k % len(actions)])
        out.append(step)
        if step[2] or step[3]:
            break
    return out


def _same(a, b) -> bool:
    from gymnasium.utils.env_checker import data_equivalence

    return data_equivalence(a, b, exact=True)


ACTIONS = np.array([[0.5, 0.0, 0.0, 0.0], [0.4, 0.3, -0.5, 0.2], [0.6, -0.2, 0.8, -0.4]], np.float32)


# --------------------------------------------------------------------------------------------- registration
def test_ids_are_registered_by_import_sim_and_by_module_path():
    """``import sim`` registers every id; ``gymnasium.make("sim.envs:uavtb/Avoid-v0")`` works in a fresh process
    that never imported sim; importing sim stays free of MuJoCo worlds and of the env module."""
    code = ("import gymnasium as gym, sys\n"
            "env = gym.make('sim.envs:uavtb/Avoid-v0'); print(type(env.unwrapped).__name__)\n"
            "import sim\n"
            "print(sorted(i for i in gym.registry if i.startswith('uavtb/')))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    lines = out.stdout.strip().splitlines()
    assert lines[0] == "AvoidEnv"
    assert lines[1] == str(sorted(ENV_IDS))
    code = "import sys, sim; print('sim.envs.avoid' in sys.modules, 'sim.simulation' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
    for env_id in ENV_IDS:
        assert env_id in gym.registry
        assert gym.registry[env_id].max_episode_steps == DEFAULT_MAX_EPISODE_STEPS


def test_registered_episode_length_is_the_default_scenarios():
    from scenarios.loader import load_scenario

    sc = load_scenario("cc_crossing_uav")
    frames = int(math.floor(sc.duration_s * sc.ego.camera.rate_hz + 1e-9)) + 1
    assert DEFAULT_MAX_EPISODE_STEPS == frames - 1


# --------------------------------------------------------------------------------------------- Gymnasium checker
def test_check_env_avoid_v0_tracks():
    env = gym.make("uavtb/Avoid-v0", seconds=SHORT_S)
    check_env(env.unwrapped)  # also makes it again with render_mode="rgb_array" (physics-only canvas)
    env.close()


@pytest.mark.parametrize("kwargs", [{"action_mode": "residual", "frames_per_step": 3, "max_tracks": 2},
                                    {"render_mode": "rgb_array"}])
def test_check_env_avoid_v0_variants(kwargs):
    env = gym.make("uavtb/Avoid-v0", seconds=SHORT_S, **kwargs)
    check_env(env.unwrapped)
    env.close()


@pytest.mark.render
@pytest.mark.slow
@pytest.mark.parametrize("mode", ["image", "dict"])
def test_check_env_image_modes_with_oracle(mode):
    env = gym.make("uavtb/Avoid-v0", seconds=SHORT_S, observation_mode=mode, image_mask=True,
                   camera_size=(160, 120), image_size=(80, 60))
    space = env.observation_space["image"] if mode == "dict" else env.observation_space
    assert space.shape == (60, 80, 2) and space.dtype == np.uint8
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=3)
    image = obs["image"] if mode == "dict" else obs
    assert image[:, :, 0].std() > 1.0  # a rendered frame, not a blank canvas
    env.close()


@pytest.mark.render
@pytest.mark.slow
@pytest.mark.parametrize("env_id", [i for i in ENV_IDS if i != "uavtb/Avoid-v0"])
def test_check_env_registered_rendering_ids(env_id):
    env = gym.make(env_id, seconds=SHORT_S)
    check_env(env.unwrapped)
    env.close()


# --------------------------------------------------------------------------------------------- determinism
def test_same_seed_same_rollout_other_seed_differs():
    a = gym.make("uavtb/Avoid-v0", seconds=2.0)
    b = gym.make("uavtb/Avoid-v0", seconds=2.0)
    ra, rb = _rollout(a, 7, 60, ACTIONS), _rollout(b, 7, 60, ACTIONS)
    assert len(ra) == len(rb) == 61
    assert all(_same(x, y) for x, y in zip(ra, rb, strict=True))
    rc = _rollout(b, 8, 60, ACTIONS)
    assert rc[0][4]["run_seed"] != ra[0][4]["run_seed"]
    assert not all(_same(x[0], y[0]) for x, y in zip(ra, rc, strict=True))
    # the run seed drawn from np_random is the one uavtb run --seed takes: options={"run_seed"} replays it
    rd = _rollout(b, 123, 60, ACTIONS[:1])
    obs, info = b.reset(options={"run_seed": rd[0][4]["run_seed"]})
    assert _same(obs, rd[0][0])
    a.close()
    b.close()


def test_resets_reuse_the_compiled_world():
    env = gym.make("uavtb/Avoid-v0", seconds=SHORT_S)
    env.reset(seed=1)
    runner = env.unwrapped._runner
    model = runner.sim.model
    for seed in (2, 3):
        env.reset(seed=seed)
        assert env.unwrapped._runner is runner and runner.sim.model is model
    env.close()


def test_env_pickles_before_reset_and_builds_the_world_where_it_is_stepped():
    env = AvoidEnv(seconds=SHORT_S)
    assert env._runner is None  # nothing compiled, no GL context, until the first reset
    clone = pickle.loads(pickle.dumps(env))
    obs, _ = clone.reset(seed=5)
    assert obs in clone.observation_space and clone._runner is not None
    clone.close()


# --------------------------------------------------------------------------------------------- episode, reward
def test_full_episode_truncates_at_the_registered_limit_with_daa_metrics():
    """The zero residual flies the unequipped encounter to its end: reward terms, episode end, final metrics."""
    env = gym.make("uavtb/Avoid-v0", action_mode="residual")
    env.reset(seed=0)
    n, total, terms, rows = 0, 0.0, dict.fromkeys(TERMS, 0.0), []
    while True:
        obs, reward, terminated, truncated, info = env.step(np.zeros(4, np.float32))
        n += 1
        total += reward
        rows.append((info["reward_well_clear"], info["reward_nmac"], info["min_separation_m"]))
        assert math.isclose(reward, sum(info[f"reward_{t}"] for t in TERMS), rel_tol=1e-12, abs_tol=1e-12)
        for t in TERMS:
            terms[t] += info[f"reward_{t}"]
        if terminated or truncated:
            break
    # the zero residual flies the mission path: the unequipped encounter, an NMAC or a collision
    assert info["outcome"] in ("nmac", "collision")
    assert info["daa"]["schema"] == "uavtb.daa.run_metrics/1"
    if terminated:
        assert info["collision"] and terms["collision"] < 0
    else:
        assert n == DEFAULT_MAX_EPISODE_STEPS and truncated
    assert terms["progress"] > 40.0  # ~6 m/s for ~11 s along the course
    assert terms["nmac"] < 0 and terms["well_clear"] < 0
    # the separation terms: well-clear penalties start before the NMAC ones, and the NMAC term is non-zero only
    # while the NMAC cylinder (15 m x 5 m) is intruded
    first_wc = next(k for k, r in enumerate(rows) if r[0] < 0)
    first_nmac = next(k for k, r in enumerate(rows) if r[1] < 0)
    assert first_wc + 30 < first_nmac  # over a second earlier
    assert all(r[2] < math.hypot(15.0, 5.0) for r in rows if r[1] < 0)
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(np.zeros(4, np.float32))
    env.close()


def test_frames_per_step_sets_the_episode_length():
    env = gym.make("uavtb/Avoid-v0", seconds=1.0, frames_per_step=4, action_mode="residual")
    obs, info = env.reset(seed=1)
    indices = []
    while True:
        obs, _, terminated, truncated, info = env.step(np.zeros(4, np.float32))
        indices.append(info["frame_index"])
        if terminated or truncated:
            break
    assert indices == [4, 8, 12, 16, 20, 24, 28, 30]  # 31 frames: the last step has the 2 frames left
    assert env.unwrapped.metadata["render_fps"] == pytest.approx(7.5)
    env.close()


def test_seconds_ends_the_run_with_metrics_a_shorter_time_limit_without():
    env = gym.make("uavtb/Avoid-v0", seconds=1.0)
    env.reset(seed=1)
    for _ in range(30):
        _, _, terminated, truncated, info = env.step(np.array([0.5, 0, 0, 0], np.float32))
    assert truncated and not terminated and info["frame_index"] == 30 and "daa" in info
    env = gym.make("uavtb/Avoid-v0", max_episode_steps=10)
    env.reset(seed=1)
    for _ in range(10):
        _, _, terminated, truncated, info = env.step(np.array([0.5, 0, 0, 0], np.float32))
    assert truncated and not terminated and info["frame_index"] == 10 and "daa" not in info
    env.close()


def test_action_maps_onto_the_envelope():
    from sim.envs.spaces import ActionMode, command_from_action
    from sim.loop.types import EgoEstimate
    from sim.types import CommandEnvelope, MissionReference

    env_ = CommandEnvelope()
    mission = MissionReference(0.0, np.zeros(3), np.array([0.0, 6.0, 0.0]), math.pi / 2)  # course +y
    ego = EgoEstimate(0.0, np.zeros(3), np.array([0.0, 6.0, 0.0]), np.array([math.cos(math.pi / 4), 0, 0,
                                                                              math.sin(math.pi / 4)]))
    c = command_from_action([1.0, 0.0, 1.0, -1.0], mission, ego, env_)
    np.testing.assert_allclose(c.velocity_mps, [0.0, 12.0, 4.0], atol=1e-12)  # along = +y, full climb
    assert c.yaw_rate_radps == pytest.approx(-env_.max_yaw_rate_radps)
    c = command_from_action([0.0, 1.0, -1.0, 0.0], mission, ego, env_)
    np.testing.assert_allclose(c.velocity_mps, [-12.0, 0.0, -3.0], atol=1e-12)  # across = left of +y = -x
    c = command_from_action([1.0, 1.0, 0.0, 0.0], mission, ego, env_)
    assert np.hypot(*c.velocity_mps[:2]) == pytest.approx(12.0)  # the disk of the horizontal limit
    c = command_from_action([0.0, 0.0, 0.0, 0.0], mission, ego, env_, ActionMode.RESIDUAL)
    np.testing.assert_allclose(c.velocity_mps, [0.0, 6.0, 0.0], atol=1e-12)  # on the path: the mission
    assert c.yaw_rate_radps == pytest.approx(0.0, abs=1e-12)


# --------------------------------------------------------------------------------------------- bad arguments
@pytest.mark.parametrize(("kwargs", "words"), [
    ({"observation_mode": "pixels"}, ["observation_mode", "expected one of", "'pixels'"]),
    ({"max_tracks": 0}, ["max_tracks", "expected an integer >= 1", "found 0"]),
    ({"max_tracks": -3}, ["max_tracks", "found -3"]),
    ({"frames_per_step": 0}, ["frames_per_step", "expected an integer >= 1", "found 0"]),
    ({"detector": "nope"}, ["detector", "expected one of", "'nope'"]),
    ({"action_mode": "torque"}, ["action_mode", "expected one of", "'torque'"]),
    ({"render_mode": "human"}, ["render_mode", "expected None or one of", "'human'"]),
    ({"image_size": (8, 8)}, ["image_size", "expected (width, height)", "(8, 8)"]),
    ({"reward_weights": {"speed": 1.0}}, ["reward_weights", "unknown term", "speed"]),
    ({"reward_weights": {"nmac": -1.0}}, ["reward_weights", "nmac", "expected a finite number >= 0"]),
    ({"scenario": "no_such_scenario"}, ["no_such_scenario"]),
])
def test_bad_kwargs_raise_one_clear_line(kwargs, words):
    from detector.errors import UavtbError

    with pytest.raises(UavtbError) as e:
        AvoidEnv(**kwargs)  # what gym.make passes on (make itself would wrap a "human" render mode first)
    text = str(e.value)
    assert "\n" not in text
    for w in words:
        assert w in text, text
    if "scenario" not in kwargs:
        assert isinstance(e.value, EnvArgumentError)


def test_bad_reset_options():
    env = gym.make("uavtb/Avoid-v0", seconds=SHORT_S)
    with pytest.raises(EnvArgumentError, match="options: expected some of"):
        env.reset(options={"seed": 1})
    with pytest.raises(EnvArgumentError, match="run_seed: expected an integer"):
        env.reset(options={"run_seed": -1})
    env.close()


# --------------------------------------------------------------------------------------------- wrappers, vector
def test_frame_stack_observation():
    env = gym.wrappers.FrameStackObservation(gym.make("uavtb/Avoid-v0", seconds=SHORT_S), stack_size=4)
    obs, _ = env.reset(seed=2)
    n = env.unwrapped.observation_space.shape[0]
    assert obs.shape == (4, n) and obs in env.observation_space
    assert all(np.array_equal(obs[k], obs[3]) for k in range(3))  # padded with the reset observation
    obs2, *_ = env.step(ACTIONS[0])
    np.testing.assert_array_equal(obs2[2], obs[3])
    env.close()


def test_record_video(tmp_path):
    env = gym.make("uavtb/Avoid-v0", seconds=SHORT_S, render_mode="rgb_array")
    folder = tmp_path / "videos"  # a new folder: RecordVideo warns about overwriting an existing one
    env = gym.wrappers.RecordVideo(env, str(folder), episode_trigger=lambda k: True, disable_logger=True)
    env.reset(seed=4)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (480, 640, 3)
    while True:
        *_, terminated, truncated, _ = env.step(ACTIONS[0])
        if terminated or truncated:
            break
    env.close()
    videos = list(folder.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_vector_env_sync_autoreset_next_step():
    """The declared autoreset mode (NEXT_STEP): the step after an episode's end returns the next episode's first
    observation with reward 0, as a single env reset without a seed would."""
    assert AvoidEnv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    venv = gym.make_vec("uavtb/Avoid-v0", num_envs=2, vectorization_mode="sync", seconds=0.2)
    assert venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    single = gym.make("uavtb/Avoid-v0", seconds=0.2)
    obs, _ = venv.reset(seed=[10, 11])
    single.reset(seed=10)
    act = np.zeros((2, 4), np.float32)
    for _ in range(6):  # 0.2 s at 30 Hz: 7 frames, 6 steps
        obs, reward, terminated, truncated, info = venv.step(act)
    assert truncated.all() and "daa" in info
    obs, reward, terminated, truncated, info = venv.step(act)
    expected, _ = single.reset()
    np.testing.assert_array_equal(obs[0], expected)
    assert np.all(reward == 0) and not terminated.any() and not truncated.any()
    venv.close()
    single.close()


@pytest.mark.render
@pytest.mark.slow
def test_async_vector_env_renders_in_the_workers():
    """``make_vec(..., vectorization_mode="async")`` as a user's script runs it: in a fresh process (forking a
    process that already holds a GL context, as this test process may, can hang the workers' llvmpipe: docs/env.md),
    with a GL context and rendered camera images in each worker, through one autoreset."""
    code = """
import gymnasium as gym, numpy as np, sim
from gymnasium.vector import AutoresetMode
venv = gym.make_vec("uavtb/Avoid-v0", num_envs=2, vectorization_mode="async", seconds=0.2,
                    render_mode="rgb_array", render_images=True, camera_size=(160, 120))
assert venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
venv.reset(seed=[1, 2])
for _ in range(7):
    venv.step(np.zeros((2, 4), np.float32))
frames = venv.render()
print(len(frames), *(f"{f.shape}/{f.dtype}/{f.std() > 1.0}" for f in frames))
venv.close()
"""
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["2", "(120,", "160,", "3)/uint8/True", "(120,", "160,", "3)/uint8/True"]
