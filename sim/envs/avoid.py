"""``AvoidEnv``: the closed loop (``sim.loop.runner.LoopRunner``) as a Gymnasium environment, for training
avoidance policies (docs/env.md). Registered as ``uavtb/Avoid-v0`` and its variants by ``sim.envs``.

The env takes the policy's place in the loop: each ``step`` turns the action into a ``VelocityCommand``
(``sim.envs.spaces.command_from_action``), flies it for ``frames_per_step`` camera frames through
``LoopRunner.step`` and builds the observation of the frame it arrives at. The run is scored by the loop's own
``DaaMonitor``, so the final ``info["daa"]`` is the same ``RunMetrics`` (``metrics.json``) that ``uavtb run``
writes for a rule-based policy.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from detector.base import detector_names
from detector.errors import UavtbError
from scenarios.schema import MAX_HEIGHT_PX, MAX_WIDTH_PX, Scenario
from sim.envs.spaces import ActionMode, TracksLayout, command_from_action, effort, path_axes

DEFAULT_SCENARIO = "cc_crossing_uav"


class EnvArgumentError(UavtbError, ValueError):
    """A bad constructor or reset argument of the env: names it, the expected and the found value."""


class ObservationMode:
    """The observation modes (``observation_mode``): ``tracks`` (a vector), ``image`` (the gray frame),
    ``dict`` (both, keys ``"tracks"`` and ``"image"``)."""

    TRACKS = "tracks"
    IMAGE = "image"
    DICT = "dict"
    ALL = (TRACKS, IMAGE, DICT)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (``AvoidEnv`` docstring, "Rewards"); each term is in ``info`` as
    ``reward_<name>``, signed, and they sum to the reward.

    ``progress`` per metre flown along the mission course; ``path_offset`` per metre·second away from the mission
    reference position; ``well_clear`` and ``nmac`` per second at full intrusion into the volume (the intrusion is
    1 − max(h / H, v / V) inside the H × V cylinder, 0 outside); ``collision`` once, on the collision or crash that
    ends the episode; ``effort`` per second of ``sim.envs.spaces.effort`` (1: a full-scale deviation from the
    mission command on one axis).
    """

    progress: float = 1.0
    path_offset: float = 0.02
    well_clear: float = 1.0
    nmac: float = 10.0
    collision: float = 100.0
    effort: float = 0.05

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                raise EnvArgumentError(f"reward_weights: {f.name}: expected a finite number >= 0, found {v!r}")

    @classmethod
    def from_mapping(cls, weights: Mapping[str, float] | None) -> RewardWeights:
        if weights is None:
            return cls()
        if isinstance(weights, RewardWeights):
            return weights
        if not isinstance(weights, Mapping):
            raise EnvArgumentError(f"reward_weights: expected a mapping of term name to weight, found {weights!r}")
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(weights) - set(known))
        if unknown:
            raise EnvArgumentError(f"reward_weights: expected some of {known}, found unknown term(s) {unknown}")
        return cls(**{k: float(v) if isinstance(v, int | float) and not isinstance(v, bool) else v
                      for k, v in weights.items()})


TERMS = ("progress", "path_offset", "well_clear", "nmac", "collision", "effort")


def _size(name: str, value: object, limit: tuple[int, int]) -> tuple[int, int] | None:
    """A (width, height) kwarg in pixels, or None."""
    if value is None:
        return None
    ok = (isinstance(value, tuple | list) and len(value) == 2
          and all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in value)
          and 16 <= value[0] <= limit[0] and 16 <= value[1] <= limit[1])
    if not ok:
        raise EnvArgumentError(f"{name}: expected (width, height) in pixels, 16..{limit[0]} x 16..{limit[1]}, "
                               f"found {value!r}")
    return int(value[0]), int(value[1])


def _load_scenario(value: object) -> Scenario:
    from scenarios.loader import load_scenario

    if isinstance(value, Scenario):
        return value
    if not isinstance(value, str | Path):
        raise EnvArgumentError(f"scenario: expected a library name, a YAML path or a Scenario, found {value!r}")
    return load_scenario(value)


class AvoidEnv(gym.Env):
    """Avoid intruders with a forward camera, scored for detect-and-avoid.

    ## Description

    The ego, a 450 mm quadrotor, flies a scenario's mission path in the MuJoCo world of the testbed while bird or
    small-UAV intruders approach on scripted encounters (default ``cc_crossing_uav``: a small UAV crossing 1 m
    ahead of the ego at t = 8 s). The closed loop of ``uavtb run`` runs unchanged (docs/loop.md): simulator,
    IMU ego-motion estimate, detector (``oracle`` by default: the exact ground-truth boxes; or any registered
    detector on the rendered camera, e.g. ``sw-carry``), tracker and the DAA monitor. The agent takes the avoidance
    policy's place: each step it commands a velocity and yaw rate, which the simulator's flight controller flies
    within the command envelope. One step is ``frames_per_step`` camera frames (default 1: 30 decisions a second).

    ## Action Space

    ``Box(-1, 1, (4,), float32)``: velocity along the mission course, across it (positive to the left), vertical
    (positive up), and yaw rate (positive counter-clockwise seen from above). With ``action_mode="absolute"``
    (default) the action is the command, scaled onto the envelope (``sim.types.CommandEnvelope``): ±12 m/s
    horizontally (a longer horizontal vector is scaled down to 12 m/s), +4 m/s climb / −3 m/s descent, ±90 °/s;
    the zero action hovers. With ``action_mode="residual"`` the scaled action is added to the mission path's own
    command (mission velocity, a correction back to the path, a yaw rate back to the mission heading), so the zero
    action flies the mission. The simulator slews the velocity set-point to the command at 4 m/s²
    (``sim.envs.spaces.command_from_action``).

    ## Observation Space

    * ``observation_mode="tracks"`` (default): ``Box(float32, (10·N + 10,))``, N = ``max_tracks`` (4). N slots of
      the most urgent tracks (confirmed first, then shortest τ, then largest size): azimuth from the mission
      course, elevation (rad), their rates (rad/s), angular size (rad) and its growth (rad/s), τ (s, 30 when not
      closing), age (s), a confirmed flag and a valid flag (0: an empty slot, all zero); then the ego's state
      estimate: its offset from the mission reference (along, across, vertical; m), its velocity in the same axes
      (m/s), the mission speed (m/s), its heading from the course, roll and pitch (rad). Each feature is clipped to
      its bound (``sim.envs.spaces.TRACK_FEATURES``, ``EGO_FEATURES``; names: ``feature_names``).
    * ``observation_mode="image"``: ``Box(uint8, (H, W, C))``: the gray camera frame (resized with ``INTER_AREA``
      to ``image_size`` when given), C = 1, or 2 with ``image_mask=True`` (the detector's mask, 0 or 255).
    * ``observation_mode="dict"``: ``Dict({"tracks": ..., "image": ...})``.

    ## Rewards

    Summed over the step's frames, with the weights of ``reward_weights`` (``RewardWeights``), each term also in
    ``info`` as ``reward_<term>`` (signed; they sum to the reward):

    * ``progress``: + metres flown along the mission course (true positions);
    * ``path_offset``: − metre·seconds away from the mission reference position;
    * ``well_clear`` and ``nmac``: − seconds × intrusion into the DAA monitor's well-clear and NMAC volumes
      (``sim.loop.daa.VOLUME_PROFILES`` by ``DaaConfig``'s profile names; 50 m × 15 m and 15 m × 5 m by default),
      summed over intruders, true centre separations; the intrusion is 1 − max(h / H, v / V), 0 outside;
    * ``collision``: − once, when the bounding spheres of the ego and an intruder touch or the ego crashes;
    * ``effort``: − seconds × the squared deviation of the command from the mission command (per axis over its
      envelope limit; ``sim.envs.spaces.effort``).

    ## Starting State

    Frame 0 of the scenario: the ego in trimmed flight on its mission path. ``reset(seed=...)`` seeds
    ``np_random``, from which each reset draws the run seed (0..2³¹−1: the IMU and camera noise, wind, wandering
    and flock offsets, the intruders' looks and the loop's attitude-estimate noise; as ``uavtb run --seed``); the
    world (terrain, sky, structures) is the scenario's and is compiled once. ``options={"run_seed": n}`` flies run
    seed n instead. With ``sweep`` each reset flies encounter i of the sweep (i drawn from ``np_random``;
    ``options={"encounter": i}`` picks it) with the encounter's own seed.

    ## Episode End

    * ``terminated``: a collision (the bounding spheres touch) or a crash (ground or structure contact).
    * ``truncated``: the scenario's last frame, i.e. after ``ceil((n_frames − 1) / frames_per_step)`` steps; the
      registration's ``max_episode_steps`` is that count for its scenario. A longer scenario needs
      ``gymnasium.make(..., max_episode_steps=k)`` with k at least its count; a ``TimeLimit`` that cuts the
      scenario short truncates without the DAA metrics below (``seconds=S`` flies a shorter part with them).

    The final step's ``info`` carries ``daa`` (the run's ``RunMetrics.to_json()``, the ``metrics.json`` of
    ``uavtb run``, over the frames flown) and ``outcome``. A terminated episode's metrics end at the collision.

    ## Arguments

    ``gymnasium.make("uavtb/Avoid-v0", **kwargs)``:

    * ``scenario``: a library name, a YAML path or a ``Scenario`` (default ``cc_crossing_uav``);
    * ``sweep``: a sweep file or name (``sim.batch.sweep.load_sweep``) to fly a new encounter at each reset
      (instead of ``scenario``);
    * ``detector`` (``"oracle"``): any registered detector name (``uavtb run --detector``), ``detector_params``;
    * ``observation_mode`` (``"tracks"``), ``max_tracks`` (4), ``image_size`` ((width, height) or None: the
      camera's), ``image_mask`` (False), ``camera_size`` ((width, height) or None: the scenario camera's);
    * ``frames_per_step`` (1): camera frames per step (the decision rate is the camera rate over this);
    * ``action_mode`` (``"absolute"`` or ``"residual"``); ``reward_weights`` (a mapping of ``RewardWeights`` fields);
    * ``seconds`` (None): fly only the first S seconds of each scenario; ``latency_frames`` (0): as ``uavtb run``;
    * ``render_mode``: None or ``"rgb_array"``: ``render()`` returns the annotated frame of ``uavtb run``'s video
      (``sim.loop.report.annotate_loop_frame``, RGB); on a physics-only run (the oracle detector without an image
      observation) it is drawn on a plain sky-grey canvas unless ``render_images=True``;
    * ``render_images`` (None): render camera images even when neither the detector nor the observation needs them.

    The world is built at the first ``reset``, in the process that steps the env (a GL context cannot be pickled;
    ``AsyncVectorEnv`` builds its envs in the workers).

    ## Version History

    * v0: first version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, scenario: str | Path | Scenario | None = None, *, sweep: str | Path | None = None,
                 detector: str = "oracle", detector_params: Mapping[str, Any] | None = None,
                 observation_mode: str = ObservationMode.TRACKS, max_tracks: int = 4,
                 image_size: tuple[int, int] | None = None, image_mask: bool = False,
                 camera_size: tuple[int, int] | None = None, frames_per_step: int = 1,
                 action_mode: str = "absolute", reward_weights: Mapping[str, float] | None = None,
                 seconds: float | None = None, latency_frames: int = 0, render_mode: str | None = None,
                 render_images: bool | None = None):
        if observation_mode not in ObservationMode.ALL:
            raise EnvArgumentError(f"observation_mode: expected one of {list(ObservationMode.ALL)}, found "
                                   f"{observation_mode!r}")
        if isinstance(max_tracks, bool) or not isinstance(max_tracks, int | np.integer) or max_tracks <= 0:
            raise EnvArgumentError(f"max_tracks: expected an integer >= 1, found {max_tracks!r}")
        if isinstance(frames_per_step, bool) or not isinstance(frames_per_step, int | np.integer) \
                or frames_per_step <= 0:
            raise EnvArgumentError(f"frames_per_step: expected an integer >= 1 (camera frames per step), found "
                                   f"{frames_per_step!r}")
        if detector not in detector_names():
            raise EnvArgumentError(f"detector: expected one of {detector_names()}, found {detector!r}")
        try:
            self.action_mode = ActionMode(action_mode)
        except ValueError:
            raise EnvArgumentError(f"action_mode: expected one of {[m.value for m in ActionMode]}, found "
                                   f"{action_mode!r}") from None
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvArgumentError(f"render_mode: expected None or one of {self.metadata['render_modes']}, found "
                                   f"{render_mode!r}")
        if not isinstance(image_mask, bool):
            raise EnvArgumentError(f"image_mask: expected True or False, found {image_mask!r}")
        if render_images is not None and not isinstance(render_images, bool):
            raise EnvArgumentError(f"render_images: expected None, True or False, found {render_images!r}")
        if seconds is not None and not (isinstance(seconds, int | float) and not isinstance(seconds, bool)
                                        and math.isfinite(seconds) and seconds > 0):
            raise EnvArgumentError(f"seconds: expected None or a duration > 0 s, found {seconds!r}")
        if isinstance(latency_frames, bool) or not isinstance(latency_frames, int) or not 0 <= latency_frames <= 300:
            raise EnvArgumentError(f"latency_frames: expected an integer number of frames in 0..300, found "
                                   f"{latency_frames!r}")
        self.camera_size = _size("camera_size", camera_size, (MAX_WIDTH_PX, MAX_HEIGHT_PX))
        self.image_size = _size("image_size", image_size, (MAX_WIDTH_PX, MAX_HEIGHT_PX))
        self.weights = RewardWeights.from_mapping(reward_weights)
        self.detector = detector
        self.detector_params = dict(detector_params or {})
        self.observation_mode = observation_mode
        self.max_tracks = int(max_tracks)
        self.image_mask = image_mask
        self.frames_per_step = int(frames_per_step)
        self.seconds = None if seconds is None else float(seconds)
        self.latency_frames = latency_frames
        self.render_mode = render_mode
        self.render_images = render_images

        self._sweep = None
        if sweep is not None:
            if scenario is not None:
                raise EnvArgumentError(f"scenario: expected None when sweep is given (each reset flies an encounter "
                                       f"of the sweep), found {scenario!r}")
            try:
                from sim.batch.sweep import load_sweep  # the batch runner's sweeps (uavtb regress)
            except ImportError as exc:
                raise EnvArgumentError(f"sweep: expected the batch runner's sweeps (sim.batch.sweep), found them "
                                       f"missing ({exc})") from None
            self._sweep = load_sweep(sweep)
            template = self._sweep.encounter(0).scenario
        else:
            template = _load_scenario(DEFAULT_SCENARIO if scenario is None else scenario)
        self._scenario = self._prepared(template)
        cam = self._scenario.ego.camera
        self.frame_period_s = 1.0 / float(cam.rate_hz)
        self.metadata = dict(type(self).metadata, render_fps=float(cam.rate_hz) / self.frames_per_step)

        self._layout = TracksLayout(self.max_tracks, self.frame_period_s)
        tracks_space = spaces.Box(*self._layout.bounds(), dtype=np.float32)
        w, h = self.image_size or (cam.width_px, cam.height_px)
        self._image_shape = (h, w, 2 if image_mask else 1)
        image_space = spaces.Box(0, 255, self._image_shape, dtype=np.uint8)
        self.observation_space = {ObservationMode.TRACKS: tracks_space, ObservationMode.IMAGE: image_space,
                                  ObservationMode.DICT: spaces.Dict({"tracks": tracks_space, "image": image_space}),
                                  }[observation_mode]
        self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)

        self._runner = None  # built at the first reset, in the process that steps the env (GL is not picklable)
        self._runner_key: str | None = None
        self._last_completed = None
        self._run_seed: int | None = None
        self._last_index = 0
        self._radii_m: dict[int, float] = {}
        self._ended = True

    # ------------------------------------------------------------------ configuration
    @property
    def needs_images(self) -> bool:
        """True when the observation carries the camera image."""
        return self.observation_mode != ObservationMode.TRACKS

    @property
    def feature_names(self) -> list[str]:
        """Names of the ``tracks`` vector's entries, in order."""
        return self._layout.feature_names()

    def _prepared(self, scenario: Scenario) -> Scenario:
        """``scenario`` with the env's camera size and duration."""
        if self.camera_size is not None:
            cam = dataclasses.replace(scenario.ego.camera, width_px=self.camera_size[0],
                                      height_px=self.camera_size[1])
            scenario = dataclasses.replace(scenario, ego=dataclasses.replace(scenario.ego, camera=cam))
        return scenario

    def _loop_config(self):
        from sim.loop.runner import LoopConfig

        render = True if (self.needs_images or self.render_images) else None
        return LoopConfig(detector=self.detector, detector_params=self.detector_params, policy="none",
                          latency_frames=self.latency_frames, render=render)

    def _runner_for(self, scenario: Scenario):
        """The LoopRunner of ``scenario``: the current one while the scenario's content (and so its compiled world)
        is unchanged, else a new one (the old one closed)."""
        from sim.loop.runner import LoopRunner, scenario_hash

        period_s = 1.0 / float(scenario.ego.camera.rate_hz)
        full = n_frames = int(math.floor(scenario.duration_s / period_s + 1e-9)) + 1
        if self.seconds is not None:
            n_frames = min(n_frames, int(math.floor(self.seconds / period_s + 1e-9)) + 1)
        seconds = (n_frames - 1) * period_s if n_frames < full else None
        key = f"{scenario_hash(scenario)}/{n_frames}"
        if self._runner is None or key != self._runner_key:
            if self._runner is not None:
                self._runner.close()
                self._runner = None
            runner = LoopRunner(scenario, self._loop_config(), seconds=seconds)
            runner.frame_callbacks = (self._keep_completed,)
            self._runner, self._runner_key = runner, key
            self._radii_m = {i.object_id: i.radius_m for i in runner.sim.intruder_info()}
            from sim.loop.daa import VOLUME_PROFILES

            daa = runner.config.daa
            self._volume_profiles = (VOLUME_PROFILES[daa.well_clear_profile], VOLUME_PROFILES[daa.nmac_profile])
        return self._runner

    def _keep_completed(self, frame) -> None:
        self._last_completed = frame

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"run_seed", "encounter"})
        if unknown:
            raise EnvArgumentError(f"reset: options: expected some of ['encounter', 'run_seed'], found {unknown}")
        info: dict[str, Any] = {}
        if self._sweep is not None:
            if "run_seed" in options:
                raise EnvArgumentError("reset: options: run_seed: expected none with a sweep (each encounter has "
                                       "its seed), found one")
            index = options.get("encounter", int(self.np_random.integers(0, _sweep_size(self._sweep))))
            if isinstance(index, bool) or not isinstance(index, int | np.integer) or index < 0:
                raise EnvArgumentError(f"reset: options: encounter: expected an integer >= 0, found {index!r}")
            encounter = self._sweep.encounter(int(index))
            scenario, run_seed = self._prepared(encounter.scenario), int(encounter.seed)
            info.update(encounter_index=int(index), encounter_params=dict(encounter.params))
        else:
            drawn = int(self.np_random.integers(0, 2**31))
            run_seed = options.get("run_seed", drawn)
            if isinstance(run_seed, bool) or not isinstance(run_seed, int | np.integer) or not 0 <= run_seed < 2**63:
                raise EnvArgumentError(f"reset: options: run_seed: expected an integer in 0..2**63-1, found "
                                       f"{run_seed!r}")
            scenario = self._scenario
        runner = self._runner_for(scenario)
        self._last_completed = None
        runner.reset(int(run_seed))
        self._run_seed = int(run_seed)
        self._last_index = runner.n_frames - 1
        self._ended = False
        frame = runner.current_frame
        info.update(scenario=scenario.name, run_seed=self._run_seed, t_s=frame.t_s,
                    frame_index=frame.step.frame.index)
        return self._observe(frame), info

    def step(self, action):
        if self._ended or self._runner is None:
            raise RuntimeError("AvoidEnv.step: the episode has ended (or was never reset); call reset()")
        runner = self._runner
        frame = runner.current_frame
        envelope = runner.sim.envelope
        command = command_from_action(action, frame.mission, frame.ego_estimate, envelope, self.action_mode)
        cmd_effort = effort(command, frame.mission, envelope)
        dt = runner.sim.camera_period_s
        w = self.weights
        terms = dict.fromkeys(TERMS, 0.0)
        progress_m = 0.0
        collided = crashed = last = False
        for _ in range(self.frames_per_step):
            runner.step(command, None)
            new = runner.current_frame
            along = path_axes(frame.mission)[0]
            moved = float(along @ (new.step.ego.position_m - frame.step.ego.position_m))
            progress_m += moved
            terms["progress"] += w.progress * moved
            terms["path_offset"] -= w.path_offset * dt * float(
                np.linalg.norm(new.step.ego.position_m - new.mission.position_m))
            wc, nmac, collided = self._intrusions(new)
            terms["well_clear"] -= w.well_clear * dt * wc
            terms["nmac"] -= w.nmac * dt * nmac
            terms["effort"] -= w.effort * dt * cmd_effort
            crashed = new.step.crash is not None
            last = new.step.frame.index >= self._last_index
            frame = new
            if collided or crashed or last:
                break
        terminated = collided or crashed
        truncated = last and not terminated
        if terminated:
            terms["collision"] -= w.collision
        reward = float(sum(terms.values()))
        info: dict[str, Any] = {f"reward_{k}": float(v) for k, v in terms.items()}
        info.update(progress_m=progress_m, t_s=frame.t_s, frame_index=frame.step.frame.index,
                    run_seed=self._run_seed, min_separation_m=self._min_separation_m(frame), collision=collided,
                    crashed=crashed)
        obs = self._observe(frame)
        if terminated or truncated:
            metrics = runner.finish()
            self._ended = True
            info.update(daa=metrics.to_json(), outcome=metrics.outcome.value)
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from sim.loop.report import annotate_loop_frame

        frame = self._runner.current_frame if self._runner is not None else None
        frame = frame if frame is not None else self._last_completed
        if frame is None:
            raise RuntimeError("AvoidEnv.render: nothing to render before the first reset()")
        bgr = annotate_loop_frame(frame, title=f"env: {self.detector} / agent")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    def close(self) -> None:
        if self._runner is not None:
            self._runner.close()
            self._runner = None
            self._runner_key = None
        self._last_completed = None
        self._ended = True

    # ------------------------------------------------------------------ internals
    def _observe(self, frame):
        if self.observation_mode == ObservationMode.TRACKS:
            return self._tracks_obs(frame)
        if self.observation_mode == ObservationMode.IMAGE:
            return self._image_obs(frame)
        return {"tracks": self._tracks_obs(frame), "image": self._image_obs(frame)}

    def _tracks_obs(self, frame) -> np.ndarray:
        return self._layout.observe(frame.tracks, frame.ego_estimate, frame.mission)

    def _image_obs(self, frame) -> np.ndarray:
        h, w, c = self._image_shape
        gray = frame.step.frame.gray
        out = np.empty((h, w, c), np.uint8)
        out[:, :, 0] = gray if gray.shape == (h, w) else cv2.resize(gray, (w, h), interpolation=cv2.INTER_AREA)
        if c == 2:
            mask = frame.detections.mask
            if mask.shape != gray.shape:  # a detector without a mask (the oracle on physics-only frames)
                out[:, :, 1] = 0
            else:
                m8 = mask.view(np.uint8) * np.uint8(255)
                out[:, :, 1] = m8 if m8.shape == (h, w) else (
                    cv2.resize(m8, (w, h), interpolation=cv2.INTER_AREA) > 127).astype(np.uint8) * 255
        return out

    def _intrusions(self, frame) -> tuple[float, float, bool]:
        """(well-clear intrusion, NMAC intrusion, collision) of one frame, summed over intruders (true states)."""
        wc_p, nmac_p = self._volume_profiles
        ego = frame.step.ego.position_m
        r_ego = self._runner.sim.ego_radius_m
        wc = nmac = 0.0
        collided = False
        for intruder in frame.step.intruders:
            d = intruder.position_m - ego
            hsep, vsep = math.hypot(d[0], d[1]), abs(float(d[2]))
            wc += max(0.0, 1.0 - max(hsep / wc_p.horizontal_m, vsep / wc_p.vertical_m))
            nmac += max(0.0, 1.0 - max(hsep / nmac_p.horizontal_m, vsep / nmac_p.vertical_m))
            if math.sqrt(hsep * hsep + vsep * vsep) < r_ego + self._radii_m.get(intruder.object_id, 0.0):
                collided = True
        return wc, nmac, collided

    @staticmethod
    def _min_separation_m(frame) -> float:
        ego = frame.step.ego.position_m
        return min((float(np.linalg.norm(i.position_m - ego)) for i in frame.step.intruders), default=math.inf)


def _sweep_size(sweep) -> int:
    """How many encounters a reset draws from: ``len(sweep)`` when the sweep has a length, else 2**31 (a sweep whose
    ``encounter(i)`` is defined for every i >= 0)."""
    try:
        return max(1, int(len(sweep)))
    except TypeError:
        return 2**31
