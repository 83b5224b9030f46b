"""The closed loop (docs/loop.md): simulator → ego-motion estimate → detector → tracker → policy → (latency) →
simulator, scored by the DAA monitor. One ``LoopRunner`` serves ``uavtb run``, the batch runner, the Gymnasium env
(which owns the policy slot) and the RTL/software comparison.

Per camera frame n:

1. ``Simulation.step_frame(applied)`` flies to frame n with the command applied for this interval;
2. the IMU samples since frame n−1 go into the ``EgoMotionEstimator`` (two EKFs), which gives the frame's
   ``FrameMotion`` (skipped for the oracle detector, which reads the ground truth: its simulator makes no IMU
   readings, ``Simulation(imu=False)``, so its frames' ``step.imu`` is empty);
3. the detector (any registered name) turns the frame into ``Detections``;
4. the attitude estimate (the truth with ``AttitudeNoise``: what a flight controller's attitude filter knows)
   stabilises the boxes into tracks (``Tracker``);
5. the policy decides (``PolicyObservation`` → ``VelocityCommand`` or None for the mission path) and the decision
   joins a queue of K = ``LoopConfig.delay_frames`` frames (``latency_frames`` plus ``latency_s`` rounded to
   whole frames): the decision made at frame n is flown from frame n+K to n+K+1 (K = 0: over the very next
   interval, the least a frame-by-frame loop can do);
6. the DAA monitor scores the frame from the true states.

A run is a pure function of the scenario, the run seed, the detector and policy parameters and the code: the same
inputs give the same ``RunMetrics`` (no wall-clock figures in them; timing is reported beside, in ``RunTiming``).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib.metadata
import json
import math
import subprocess
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from detector.base import make_detector
from detector.egomotion import EgoMotionEstimator
from scenarios.loader import override_duration, scenario_to_dict
from scenarios.schema import Scenario
from sim._flight_kernels import qmul
from sim.loop.daa import DaaConfig, DaaMonitor, RunInfo, RunMetrics
from sim.loop.policies import make_policy, policy_params
from sim.loop.tracker import Tracker, TrackerConfig
from sim.loop.types import Alert, EgoEstimate, LoopFrame, Policy, PolicyObservation
from sim.types import VelocityCommand, copy_with

FrameCallback = Callable[[LoopFrame], None]


@dataclass(frozen=True)
class AttitudeNoise:
    """Error of the flight controller's attitude estimate that the tracker uses: a constant bias per axis, drawn
    once per run (std ``bias_sigma_deg``), plus white noise per frame (std ``sigma_deg``). The defaults are those of
    a small-UAV autopilot's attitude filter in steady flight (roughly 0.1–0.5° quoted for such filters; this is a
    testbed assumption, not a measured part)."""

    sigma_deg: float = 0.2  # the tracker's TrackerConfig.attitude_noise_rad assumes the same 0.2°
    bias_sigma_deg: float = 0.3

    def __post_init__(self) -> None:
        for name in ("sigma_deg", "bias_sigma_deg"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"AttitudeNoise.{name}: expected a finite number >= 0, found {v!r}")


@dataclass(frozen=True)
class LoopConfig:
    """What a closed-loop run flies besides the scenario and seed.

    ``detector``: a registered detector name (``detector.base.detector_names()``), with ``detector_params``.
    ``policy``: ``none``, ``baseline`` or ``oracle`` (``sim.loop.policies``) with ``policy_params``; the Gymnasium
    env drives the loop itself and leaves it unused. ``latency_frames``: frames between a decision and the interval
    it is flown in (module docstring). ``latency_s``: a further command delay in seconds (a detector's processing
    latency), applied at frame resolution: rounded half up to whole camera periods and added to
    ``latency_frames`` (``delay_frames``), so the delay flown is within half a frame of the one asked for.
    ``render``: None renders unless the detector is the oracle (which reads
    the geometric ground truth of a physics-only frame).
    """

    detector: str = "sw-carry"
    detector_params: Mapping[str, object] = field(default_factory=dict)
    policy: str = "baseline"
    policy_params: Mapping[str, object] = field(default_factory=dict)
    latency_frames: int = 0
    latency_s: float = 0.0
    render: bool | None = None
    attitude_noise: AttitudeNoise = AttitudeNoise()
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    daa: DaaConfig = field(default_factory=DaaConfig)

    def __post_init__(self) -> None:
        if not (isinstance(self.latency_frames, int) and not isinstance(self.latency_frames, bool)
                and 0 <= self.latency_frames <= 300):
            raise ValueError(f"latency_frames: expected an integer number of frames in 0..300, found "
                             f"{self.latency_frames!r}")
        if not (isinstance(self.latency_s, (int, float)) and not isinstance(self.latency_s, bool)
                and 0.0 <= self.latency_s <= 10.0):
            raise ValueError(f"latency_s: expected a command delay in 0..10 s, found {self.latency_s!r}")

    def delay_frames(self, camera_period_s: float) -> int:
        """The command delay flown, in whole frames: ``latency_frames`` + ``latency_s`` / period rounded half up."""
        return self.latency_frames + math.floor(self.latency_s / camera_period_s + 0.5)

    @property
    def renders(self) -> bool:
        return self.detector != "oracle" if self.render is None else bool(self.render)


@dataclass(frozen=True)
class RunTiming:
    """Wall-clock figures of a run (never part of ``RunMetrics``, which must not depend on the machine)."""

    wall_s: float
    simulated_s: float
    detector_s: float

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall second."""
        return self.simulated_s / self.wall_s if self.wall_s > 0 else math.inf


@dataclass(frozen=True)
class RunResult:
    """A finished run: its metrics, the image-less frame trace and the timing."""

    metrics: RunMetrics
    trace: tuple[LoopFrame, ...]
    timing: RunTiming


def scenario_hash(scenario: Scenario) -> str:
    """SHA-256 (hex, first 16 characters) of the scenario's content (``scenario_to_dict``, canonical JSON):
    the same scenario from any file path hashes alike."""
    text = json.dumps(scenario_to_dict(scenario), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@functools.cache
def code_version() -> tuple[str, str]:
    """(package version, git revision) of the running code, read once per process; the revision is "unknown"
    outside a git checkout and ends in "+dirty" when the checkout has uncommitted changes to tracked files."""
    try:
        version = importlib.metadata.version("uavtb")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    root = Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        if dirty:
            rev += "+dirty"
    except (OSError, subprocess.SubprocessError):
        rev = "unknown"
    return version, rev


class LoopRunner:
    """Drives one scenario's closed loop (module docstring), one camera frame per decision.

    Stepwise use (the Gymnasium env): ``obs = reset(seed)``; then, while not ``done``,
    ``obs = step(command, alert)`` with the decision for the current frame; ``metrics()`` at the end. Or
    ``run(policy)`` for a whole run. ``frame_callbacks`` get every completed ``LoopFrame`` with its images (the
    annotated video; the attribute may be replaced between runs). The simulator, detector, estimator and tracker
    are built once and reused by ``reset``.
    """

    def __init__(self, scenario: Scenario, config: LoopConfig | None = None, *, seconds: float | None = None,
                 seed: int | None = None, frame_callbacks: tuple[FrameCallback, ...] = ()):
        from sim.simulation import Simulation  # MuJoCo (and a GL context when rendering) only when flown

        self.config = config or LoopConfig()
        self.scenario = override_duration(scenario, seconds)
        self.detector = make_detector(self.config.detector, **dict(self.config.detector_params))
        self._uses_motion = not getattr(self.detector, "is_oracle", False)
        # the IMU feeds only the ego-motion estimate: a loop on oracle boxes asks the simulator for none
        self.sim = Simulation(self.scenario, seed=seed, render=self.config.renders, imu=self._uses_motion)
        self.frame_callbacks = tuple(frame_callbacks)
        self._estimator = EgoMotionEstimator(self.sim.intrinsics, self.sim.rotation_cam_from_body)
        self._tracker = Tracker(self.sim.intrinsics, self.sim.rotation_cam_from_body, self.sim.camera_period_s,
                                self.config.tracker)
        self._info_intruders = self.sim.intruder_info()
        self._monitor: DaaMonitor | None = None
        self._pending: LoopFrame | None = None
        self._trace: list[LoopFrame] = []
        self._done = True
        self._detector_s = 0.0
        self._wall_t0 = 0.0
        self._privileged = False

    # ------------------------------------------------------------------ stepwise
    @property
    def done(self) -> bool:
        """True once the last frame is completed (the scenario's end, or a crash)."""
        return self._done

    @property
    def n_frames(self) -> int:
        return self.sim.n_frames

    def reset(self, seed: int | None = None, *, privileged: bool = False) -> PolicyObservation:
        """Back to frame 0 with run seed ``seed`` (None: the current one); returns frame 0's observation. The
        true states go into the observations only when ``privileged``."""
        self.sim.reset(seed=seed)
        self.detector.reset()
        self._estimator.reset()
        self._tracker.reset()
        self._monitor = DaaMonitor(self._info_intruders, self.sim.ego_radius_m, self.sim.camera_period_s,
                                   self.config.daa)
        ss = np.random.SeedSequence([int(self.sim.seed), 0x10]).spawn(1)[0]  # the loop's own stream of the seed
        self._rng = np.random.Generator(np.random.PCG64(ss))
        noise = self.config.attitude_noise
        self._attitude_bias_rad = self._rng.normal(0.0, math.radians(noise.bias_sigma_deg), 3)
        self._attitude_sigma_rad = math.radians(noise.sigma_deg)
        self._queue: deque[VelocityCommand | None] = deque([None] * self.config.delay_frames(self.sim.camera_period_s))
        self._applied: VelocityCommand | None = None
        self._trace = []
        self._detector_s = 0.0
        self._privileged = bool(privileged)
        self._done = False
        self._wall_t0 = time.perf_counter()
        self._pending = self._perceive(self.sim.step_frame(None), applied=None)
        return self._observation(self._pending)

    def step(self, decision: VelocityCommand | None, alert: Alert | None = None) -> PolicyObservation | None:
        """Complete the current frame with the policy's ``decision`` (None: the mission path) and ``alert``, fly
        to the next frame and return its observation; None when the run has ended (then ``metrics()``)."""
        if self._done or self._pending is None:
            raise RuntimeError("LoopRunner.step: the run has ended (or was never reset); call reset()")
        if decision is not None and not isinstance(decision, VelocityCommand):
            raise TypeError(f"LoopRunner.step: decision: expected VelocityCommand or None, found "
                            f"{type(decision).__name__}")
        # the pending frame with its decision: a copy with two fields set (its other fields are already checked)
        frame = copy_with(self._pending, decision=decision, alert=alert)
        self._complete(frame)
        if frame.step.frame.index >= self.sim.n_frames - 1 or frame.step.crash is not None:
            self._done = True
            self._pending = None
            return None
        self._queue.append(decision)
        self._applied = self._queue.popleft()
        self._pending = self._perceive(self.sim.step_frame(self._applied), applied=self._applied)
        return self._observation(self._pending)

    @property
    def current_frame(self) -> LoopFrame | None:
        """The frame of the latest observation, with its images, before its decision (None once the run has
        ended): what the Gymnasium env builds its observation, reward and render from."""
        return self._pending

    def finish(self) -> RunMetrics:
        """End the run at the current frame (completed without a decision) and return the metrics of the frames
        flown: the Gymnasium env ends an episode on a collision this way. Idempotent once ended."""
        if self._monitor is None:
            raise RuntimeError("LoopRunner.finish: the run was never reset; call reset()")
        if self._pending is not None:
            self._complete(self._pending)
            self._pending = None
        self._done = True
        return self.metrics()

    def metrics(self) -> RunMetrics:
        """The DAA metrics of the finished run."""
        if not self._done or self._monitor is None:
            raise RuntimeError("LoopRunner.metrics: the run has not ended")
        return self._monitor.result(self.run_info())

    def timing(self) -> RunTiming:
        n = len(self._trace)
        return RunTiming(time.perf_counter() - self._wall_t0, n * self.sim.camera_period_s, self._detector_s)

    @property
    def trace(self) -> tuple[LoopFrame, ...]:
        """The completed frames so far, without images."""
        return tuple(self._trace)

    def run_info(self, policy: Policy | None = None, policy_name: str | None = None) -> RunInfo:
        version, rev = code_version()
        det_params = {k: _plain(v) for k, v in sorted(dict(self.config.detector_params).items())}
        pol_name = policy_name or (policy.name if policy is not None else self.config.policy)
        pol_params = policy_params(policy) if policy is not None else dict(self.config.policy_params)
        return RunInfo(
            scenario=self.scenario.name, scenario_hash=scenario_hash(self.scenario), run_seed=int(self.sim.seed),
            world_seed=int(self.sim.world_seed), detector=self.config.detector, detector_params=det_params,
            policy=pol_name, policy_params={k: _plain(v) for k, v in pol_params.items()},
            latency_frames=self.config.delay_frames(self.sim.camera_period_s), package_version=version, git_revision=rev,
        )  # fmt: skip

    # ------------------------------------------------------------------ whole runs
    def run(self, policy: Policy, *, seed: int | None = None, progress: Callable[[int], None] | None = None
            ) -> RunResult:
        """Fly the whole scenario with ``policy``; ``progress(frames_done)`` after each frame."""
        policy.reset()
        obs = self.reset(seed, privileged=policy.privileged)
        while obs is not None:
            decision = policy.act(obs)
            obs = self.step(decision, policy.alert)
            if progress is not None:
                progress(len(self._trace))
        assert self._monitor is not None
        metrics = self._monitor.result(self.run_info(policy))
        return RunResult(metrics, self.trace, self.timing())

    def close(self) -> None:
        """Release the simulator (and its GL context); idempotent."""
        closer = getattr(self.detector, "close", None)
        if callable(closer):
            closer()
        self.sim.close()

    def __enter__(self) -> LoopRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _perceive(self, step, applied: VelocityCommand | None) -> LoopFrame:
        t_s = step.frame.t_s
        motion = None
        if self._uses_motion:
            self._estimator.add_imu_batch(step.imu)
            motion = self._estimator.motion_at_frame(t_s)
        t0 = time.perf_counter()
        detections = self.detector.process(step.frame, motion)
        self._detector_s += time.perf_counter() - t0
        rotvec = self._attitude_bias_rad + self._rng.normal(0.0, self._attitude_sigma_rad, 3)
        # the error in the body frame: q_true ⊗ q_error (sim.controller.quat_mul's product, on the floats)
        quat = np.array(qmul(*step.ego.quat_wxyz.tolist(), *_quat_from_rotvec(rotvec)))
        estimate = EgoEstimate(t_s, step.ego.position_m, step.ego.velocity_mps, quat / math.sqrt(quat.dot(quat)))
        tracks = self._tracker.update(t_s, detections.boxes, estimate.quat_wxyz)
        return LoopFrame(step=step, motion=motion, detections=detections, tracks=tracks, ego_estimate=estimate,
                         mission=self.sim.mission(t_s), decision=None, applied=applied, alert=None)

    def _observation(self, frame: LoopFrame) -> PolicyObservation:
        return PolicyObservation(
            t_s=frame.t_s, frame_index=frame.step.frame.index, ego=frame.ego_estimate, mission=frame.mission,
            tracks=frame.tracks, envelope=self.sim.envelope, intrinsics=self.sim.intrinsics,
            rotation_cam_from_body=self.sim.rotation_cam_from_body,
            truth=frame.step.intruders if self._privileged else None,
            true_ego=frame.step.ego if self._privileged else None,
        )  # fmt: skip

    def _complete(self, frame: LoopFrame) -> None:
        assert self._monitor is not None
        self._monitor.update(frame)
        for callback in self.frame_callbacks:
            callback(frame)
        self._trace.append(frame.without_images())


def _quat_from_rotvec(rotvec: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z), 4 floats, of the rotation vector ``rotvec`` (rad, (3,)): angle θ = |rotvec|,
    q = (cos θ/2, sin(θ/2)/θ · rotvec), with the Taylor series of sin(θ/2)/θ below θ = 1e-3 rad (the formula and
    branch of scipy's ``Rotation.from_rotvec``, without its per-call overhead)."""
    r0, r1, r2 = float(rotvec[0]), float(rotvec[1]), float(rotvec[2])
    angle = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if angle <= 1e-3:
        a2 = angle * angle
        scale = 0.5 - a2 / 48 + a2 * a2 / 3840
    else:
        scale = math.sin(angle / 2) / angle
    return math.cos(angle / 2), scale * r0, scale * r1, scale * r2


def _plain(value: object) -> object:
    """A JSON-ready copy of a parameter value (dataclasses and enums flattened)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if hasattr(value, "value") and hasattr(type(value), "__members__"):
        return value.value
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


def run_scenario(scenario: Scenario, config: LoopConfig | None = None, *, seed: int | None = None,
                 seconds: float | None = None, frame_callbacks: tuple[FrameCallback, ...] = (),
                 progress: Callable[[int], None] | None = None) -> RunResult:
    """Build a ``LoopRunner`` and the configured policy, fly one run, close; the convenience of ``uavtb run``."""
    config = config or LoopConfig()
    policy = make_policy(config.policy, config.policy_params)
    with LoopRunner(scenario, config, seconds=seconds, seed=seed, frame_callbacks=frame_callbacks) as runner:
        return runner.run(policy, progress=progress)
