"""A policy trained in ``uavtb/Avoid-v0`` as a loop ``Policy`` (``sim.loop.types.Policy``), so that ``uavtb run``
and ``uavtb regress`` score it like the rule-based policies (``--policy path/to/model``; docs/env.md).

A saved model is a folder with ``policy.json`` (or the path of that file):

```json
{"schema": "uavtb.learned_policy/1", "library": "stable-baselines3", "algorithm": "PPO", "model": "model.zip",
 "env": {"observation_mode": "tracks", "max_tracks": 4, "frames_per_step": 2, "action_mode": "residual",
         "frame_period_s": 0.0333},
 "obs_normalization": null or {"mean": [...], "var": [...], "epsilon": 1e-08, "clip": 10.0}}
```

``model`` is relative to the folder. ``obs_normalization`` is a running mean/variance normalisation of the
observation (stable-baselines3's ``VecNormalize``), applied as ``clip((obs − mean) / sqrt(var + epsilon), ±clip)``.
The policy builds the env's ``tracks`` observation from the loop's tracks, ego estimate and mission
(``sim.envs.spaces.TracksLayout``), decides every ``frames_per_step``-th frame (frame 0, k, 2k, ..., as the env)
and holds the command in between. Only ``tracks`` models run as a Policy: a loop policy does not see the camera
image. A learned policy raises no alerts (``alert`` stays None): the DAA metrics of alerts are empty for it, the
separations and the outcome are scored as for any policy.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from detector.errors import UavtbError
from sim.envs.spaces import ActionMode, TracksLayout, command_from_action
from sim.loop.types import Alert, PolicyObservation
from sim.types import VelocityCommand

SCHEMA = "uavtb.learned_policy/1"
POLICY_FILE = "policy.json"
#: library name -> loader(algorithm, model path) -> object with ``predict(obs, deterministic=True)``.
LOADERS = {}


class LearnedPolicyError(UavtbError, ValueError):
    """A saved model cannot be used: names the file, the expected and the found."""


def cpu_torch_without_triton() -> None:
    """Keep torch from importing Triton in this process (call before torch is imported, or at least before its
    optimisers are built). Triton is a GPU compiler that CUDA builds of torch pull in; loaded into a process that
    already holds Mesa's llvmpipe (the EGL probe of ``sim.gl`` at ``import sim``) together with SciPy, importing it
    crashes the process (a segfault in ``triton._C``, seen with torch 2.15 / triton 3.9 here). Policies here run
    on the CPU, where torch does without Triton."""
    if "triton" not in sys.modules:
        sys.modules["triton"] = None  # ``import triton`` now raises ImportError: torch takes it as not installed


def _load_sb3(algorithm: str, path: Path):
    cpu_torch_without_triton()
    try:
        sb3 = importlib.import_module("stable_baselines3")
    except ImportError as exc:
        raise LearnedPolicyError(f"policy: {path}: expected stable-baselines3 installed to load it (pip install "
                                 f"'uavtb[rl]'), found it missing ({exc})") from None
    cls = getattr(sb3, algorithm, None)
    if cls is None or not hasattr(cls, "load"):
        raise LearnedPolicyError(f"policy: {path}: algorithm: expected a stable-baselines3 algorithm (PPO, SAC, "
                                 f"TD3, A2C, DDPG), found {algorithm!r}")
    return cls.load(str(path), device="cpu")


LOADERS["stable-baselines3"] = _load_sb3


@dataclass(frozen=True)
class LearnedPolicyConfig:
    """What a learned policy is (``RunInfo.policy_params``): its model's content hash (not its path: the same
    model from any folder scores alike) and how it acts."""

    model_sha256: str
    library: str
    algorithm: str
    max_tracks: int
    frames_per_step: int
    action_mode: str
    deterministic: bool = True


def policy_file(path: str | Path) -> Path:
    """The ``policy.json`` of a saved model (a folder or the file itself); LearnedPolicyError when missing."""
    p = Path(path)
    f = p / POLICY_FILE if p.is_dir() else p
    if not f.is_file():
        raise LearnedPolicyError(f"policy: {path}: expected a saved model (a folder with {POLICY_FILE}, or that "
                                 f"file), found {'a folder without it' if p.is_dir() else 'no such file'}")
    return f


def save_learned_policy(folder: str | Path, model, *, env: Mapping[str, object], library: str = "stable-baselines3",
                        obs_normalization: Mapping[str, object] | None = None) -> Path:
    """Write ``model`` (its ``save(path)``) and ``policy.json`` into ``folder``; returns the policy file.
    ``env``: the env's ``observation_mode``, ``max_tracks``, ``frames_per_step``, ``action_mode`` and
    ``frame_period_s``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    model.save(str(folder / "model.zip"))
    norm = None
    if obs_normalization is not None:
        norm = {"mean": [float(v) for v in np.asarray(obs_normalization["mean"]).reshape(-1)],
                "var": [float(v) for v in np.asarray(obs_normalization["var"]).reshape(-1)],
                "epsilon": float(obs_normalization.get("epsilon", 1e-8)),
                "clip": float(obs_normalization.get("clip", 10.0))}
    doc = {"schema": SCHEMA, "library": library, "algorithm": type(model).__name__, "model": "model.zip",
           "env": dict(env), "obs_normalization": norm}
    out = folder / POLICY_FILE
    out.write_text(json.dumps(doc, indent=2) + "\n")
    return out


class LearnedPolicy:
    """A saved model as a loop ``Policy`` (module docstring)."""

    name = "learned"
    privileged = False

    def __init__(self, model, config: LearnedPolicyConfig, frame_period_s: float,
                 normalization: Mapping[str, object] | None):
        self.model = model
        self.config = config
        self.alert: Alert | None = None
        self._layout = TracksLayout(config.max_tracks, frame_period_s)
        self._mode = ActionMode(config.action_mode)
        self._norm = None
        if normalization is not None:
            mean = np.asarray(normalization["mean"], np.float64)
            scale = np.sqrt(np.asarray(normalization["var"], np.float64) + float(normalization["epsilon"]))
            self._norm = (mean, scale, float(normalization["clip"]))
        self.reset()

    def reset(self) -> None:
        self.alert = None
        self._held: VelocityCommand | None = None

    def observation_vector(self, observation: PolicyObservation) -> np.ndarray:
        """The model's input (the env's ``tracks`` observation, normalised when the model was trained so)."""
        obs = self._layout.observe(observation.tracks, observation.ego, observation.mission)
        if self._norm is not None:
            mean, scale, clip = self._norm
            obs = np.clip((obs - mean) / scale, -clip, clip).astype(np.float32)
        return obs

    def act(self, observation: PolicyObservation) -> VelocityCommand | None:
        if self._held is None or observation.frame_index % self.config.frames_per_step == 0:
            action, _ = self.model.predict(self.observation_vector(observation),
                                           deterministic=self.config.deterministic)
            self._held = command_from_action(action, observation.mission, observation.ego, observation.envelope,
                                             self._mode)
        return self._held


def load_learned_policy(path: str | Path, params: Mapping[str, object] | None = None) -> LearnedPolicy:
    """The saved model at ``path`` (module docstring) as a Policy. ``params``: ``{"deterministic": bool}``
    (default True). Raises LearnedPolicyError (one line: the file, expected, found) for a missing or unreadable
    model."""
    f = policy_file(path)
    params = dict(params or {})
    unknown = sorted(set(params) - {"deterministic"})
    if unknown:
        raise LearnedPolicyError(f"policy {str(path)!r}: unknown parameter(s) {unknown}; expected some of "
                                 f"['deterministic']")
    try:
        doc = json.loads(f.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise LearnedPolicyError(f"policy: {f}: expected a JSON document, found unreadable content ({exc})") from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        found = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise LearnedPolicyError(f"policy: {f}: schema: expected {SCHEMA!r}, found {found!r}")
    env = doc.get("env")
    if not isinstance(env, dict):
        raise LearnedPolicyError(f"policy: {f}: env: expected a mapping, found {env!r}")
    mode = env.get("observation_mode")
    if mode != "tracks":
        raise LearnedPolicyError(f"policy: {f}: env.observation_mode: expected 'tracks' (a loop policy does not "
                                 f"see the camera image), found {mode!r}")
    for key, check in (("max_tracks", lambda v: isinstance(v, int) and v >= 1),
                       ("frames_per_step", lambda v: isinstance(v, int) and v >= 1),
                       ("action_mode", lambda v: v in [m.value for m in ActionMode]),
                       ("frame_period_s", lambda v: isinstance(v, int | float) and math.isfinite(v) and v > 0)):
        if not check(env.get(key)):
            raise LearnedPolicyError(f"policy: {f}: env.{key}: expected a valid value, found {env.get(key)!r}")
    library = doc.get("library")
    if library not in LOADERS:
        raise LearnedPolicyError(f"policy: {f}: library: expected one of {sorted(LOADERS)}, found {library!r}")
    model_path = f.parent / str(doc.get("model", ""))
    if not model_path.is_file():
        raise LearnedPolicyError(f"policy: {f}: model: expected the model file {model_path}, found no such file")
    digest = hashlib.sha256(model_path.read_bytes()).hexdigest()[:16]
    norm = doc.get("obs_normalization")
    layout = TracksLayout(int(env["max_tracks"]), float(env["frame_period_s"]))
    if norm is not None and not (isinstance(norm, dict) and len(norm.get("mean", ())) == layout.size
                                 and len(norm.get("var", ())) == layout.size):
        raise LearnedPolicyError(f"policy: {f}: obs_normalization: expected mean and var of {layout.size} numbers, "
                                 f"found {norm!r}")
    try:
        model = LOADERS[library](str(doc.get("algorithm")), model_path)
    except LearnedPolicyError:
        raise
    except Exception as exc:  # noqa: BLE001 - whatever the library raises on a corrupt file: one line
        raise LearnedPolicyError(f"policy: {model_path}: expected a {library} model, found one it cannot load "
                                 f"({type(exc).__name__}: {exc})") from None
    config = LearnedPolicyConfig(model_sha256=digest, library=library,
                                 algorithm=str(doc.get("algorithm")), max_tracks=int(env["max_tracks"]),
                                 frames_per_step=int(env["frames_per_step"]), action_mode=str(env["action_mode"]),
                                 deterministic=bool(params.get("deterministic", True)))
    policy = LearnedPolicy(model, config, float(env["frame_period_s"]), norm)
    policy.path = str(f)
    return policy
