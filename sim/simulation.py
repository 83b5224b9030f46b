"""The simulation facade (docs/contracts/sim_api.md): world + controller + kinematic intruders + IMU + camera.

Time line. Physics runs at ``timing.physics_hz``; tick ``i`` is the step from ``t_i = i / physics_hz`` to ``t_{i+1}``.
Each tick, in this order:

1. on a camera tick, the intruders' mocap poses and their rotor / wing joints are set to their values at ``t_i``
   (they are kinematic, collide with nothing and hang in kinematic trees of their own, so nothing physical reads
   them in between; the joints keep turning at their set rates meanwhile); the ego's airframe drag at its current
   velocity is applied (``xfrc_applied``);
2. ``mj_step1``: kinematics and velocity-stage sensors (the gyro) at ``t_i``;
3. on a control tick, the controller reads the state at ``t_i`` and sets the motor commands;
4. on a camera tick, the frame at ``t_i`` is captured (kinematics are those of ``t_i``) with the true states;
5. ``mj_step2``: accelerations (with the new commands), acceleration-stage sensors (the accelerometer) at ``t_i``,
   then integration to ``t_{i+1}``;
6. on an IMU tick, gyro and specific force at ``t_i`` go through the IMU noise model.

So sensors, control, camera and IMU all see one consistent instant, and a frame at ``t_n`` is delivered together
with every IMU sample in ``(t_{n-1}, t_n]``. Splitting ``mj_step`` this way needs the Euler integrator (set by
``sim/world.py``).

Scripted flight (``command=None``): the ego follows its nominal path (set-points integrated exactly) with a
velocity command of ``v_nominal + K_pos·(p_nominal − p)``, the nominal yaw and a reference acceleration (the nominal
velocity's central difference over ±0.3 s), so it stays close to the path that the encounters are defined against
(at constant velocity exactly; through a 0 → 8 m/s step it lags by at most ≈ 4 m and is back within 0.2 m
≈ 6 s after the step). It starts in trimmed flight at the nominal velocity of ``t = 0``.

Commanded flight (``step_frame(command)``): the command is clipped to ``Simulation.envelope``
(``CommandEnvelope.clip``: horizontal speed, climb and descent rates, yaw rate) and the velocity set-point the
controller flies moves towards it by at most ``envelope.max_accel_mps2`` per second (on every control tick, by at
most ``max_accel_mps2 / control_hz``), with that slew as the controller's acceleration feed-forward. Once a
command has been flown, ``command=None`` rejoins the mission path through the same limiter: the set-point slews
towards ``v_nominal + K_pos·(p_nominal − p)`` (the correction capped at ``PATH_CORRECTION_LIMIT_MPS``, the whole
clipped to the envelope) and the yaw set-point turns towards the nominal yaw at no more than
``envelope.max_yaw_rate_radps``; so the hand-back never jumps. After a 10 m sideways excursion at 8 m/s the ego is
back within 0.5 m of the path 5.5 s after the hand-back, without overshoot (tests/test_loop_sim.py checks
``REJOIN_TIME_10M_S`` = 6 s). A run that never got a command flies exactly the scripted path above.

Crash: the ego's one colliding geom (``ego_collision``, a box around the rotor tips) touching the ground or a
structure (MuJoCo contacts; the intruders collide with nothing), or its centre at or below the ground (z <= 0), is
a crash: the first tick where it happens sets ``SimStep.crash`` on that frame and every later one. Physics goes
on (the ego lies on the ground or bounces off a wall).

Seeds: ``seed`` is the run seed (IMU and camera noise, wind, the intruders' wandering, flock offsets, wing-beat /
rotor phases and bird tones); the world (terrain texture, sky, structures) comes from the world seed,
``scenario.world.seed`` (default: ``scenario.seed``); see ``sim.world.SeedStreams``. ``reset(seed)`` starts a new
run on the same compiled world.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from detector.errors import DependencyMissing
from detector.types import CameraIntrinsics, ImuSample
from scenarios.schema import Scenario
from sim.controller import QuadrotorController, wrap_pi
from sim.models import AIR_DENSITY_KGPM3, QUADROTOR
from sim.trajectories import heading_quat_wxyz
from sim.types import (
    CommandEnvelope,
    Crash,
    EgoState,
    IntruderInfo,
    IntruderState,
    MissionReference,
    SimStep,
    VelocityCommand,
)
from sim.wind import Wind
from sim.world import World, build_world, check_rates, intruder_radius_m, reseed_world, scenario_world_seed

PATH_POSITION_GAIN_PER_S = 1.0  # scripted flight: velocity correction per metre of position error
PATH_CORRECTION_LIMIT_MPS = 5.0
ACCEL_FF_HALF_WINDOW_S = 0.3
GROUND_Z_M = 0.0  # the ground plane's height (sim/world.py)
REJOIN_TIME_10M_S = 6.0  # bound (s): back within 0.5 m of the path after a 10 m excursion (module docstring)


def _generator(ss: np.random.SeedSequence) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(ss))


def _trusted_command(velocity_mps: np.ndarray, yaw_rate_radps: float) -> VelocityCommand:
    """A VelocityCommand from values this module computed (finite (3,) float arrays it does not change again),
    without the validating copy of ``VelocityCommand.__init__``: set-points are made on every control tick."""
    cmd = object.__new__(VelocityCommand)
    object.__setattr__(cmd, "velocity_mps", velocity_mps)
    object.__setattr__(cmd, "yaw_rate_radps", float(yaw_rate_radps))
    return cmd


_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)

# Airframe drag F = -(½ρ·CdA·|v| + k_lin)·v (QuadrotorParams.drag_force_n), evaluated per physics tick inline with the
# same operation order.
_DRAG_QUAD_COEF = 0.5 * AIR_DENSITY_KGPM3 * QUADROTOR.drag_area_m2


class Simulation:
    """One scenario run. ``step_frame`` advances to the next camera time and returns a ``SimStep``.

    ``seed``: the run seed (default ``scenario.seed``): IMU and camera noise, wind, the intruders' wandering, flock
    offsets and looks. The world seed (``scenario.world.seed``, default ``scenario.seed``) fixes terrain, sky and
    structures (``world_seed``). ``render=False``: physics-only frames: no renderer and no GL context is created,
    ``gray`` is an empty (0, 0) array and the ground truth comes from geometry (``sim.camera``).
    ``reset(seed)`` restarts the run on the same compiled world (and the same GL context).

    Attributes (units): ``seed``, ``world_seed``; ``intrinsics`` (CameraIntrinsics); ``rotation_cam_from_body``
    (3, 3): the camera axes (OpenCV: x right, y down, z optical axis) as rows in body coordinates (x forward, y left,
    z up), so ``v_cam = R @ v_body``; ``envelope`` (CommandEnvelope); ``ego_radius_m`` (m, the ego's bounding
    sphere: centre to rotor tip); ``camera_period_s``; ``n_frames`` (frames in ``duration_s``, t = 0 included; the
    run may go on beyond it).
    """

    def __init__(self, scenario: Scenario, *, seed: int | None = None, render: bool = True):
        self.scenario = scenario
        self.render = bool(render)
        divs = check_rates(scenario)
        self._div_control = divs["timing.control_hz"]
        self._div_imu = divs["ego.imu.rate_hz"]
        self._div_camera = divs["ego.camera.rate_hz"]
        self.physics_hz = float(scenario.timing.physics_hz)
        self.world: World = build_world(scenario, seed, world_seed=scenario_world_seed(scenario))
        self.model = self.world.model
        self.data = mujoco.MjData(self.model)
        self.camera_period_s = self._div_camera / self.physics_hz
        self.n_frames = int(math.floor(scenario.duration_s / self.camera_period_s + 1e-9)) + 1
        self.envelope = CommandEnvelope()
        self.ego_radius_m = QUADROTOR.arm_length_m + QUADROTOR.rotor_radius_m
        self._control_dt_s = self._div_control / self.physics_hz

        self._qadr = self.world.ego_qpos_adr
        self._vadr = self.world.ego_dof_adr
        self._ego = self.world.ego_body_id
        self._act_ids = np.array(self.world.actuator_ids)
        self._gyro_adr = int(self.model.sensor("imu_gyro").adr[0])
        self._accel_adr = int(self.model.sensor("imu_accel").adr[0])
        self._ego_geom = self.world.ego_collision_geom_id
        # views into MjData (its arrays are allocated once; mj_resetData keeps them)
        self._qvel_lin = self.data.qvel[self._vadr:self._vadr + 3]
        self._qpos_pos = self.data.qpos[self._qadr:self._qadr + 3]
        self._qpos_quat = self.data.qpos[self._qadr + 3:self._qadr + 7]
        self._qvel_rot = self.data.qvel[self._vadr + 3:self._vadr + 6]
        self._xfrc_lin = self.data.xfrc_applied[self._ego, :3]
        self._xfrc_rot = self.data.xfrc_applied[self._ego, 3:]
        self._xmat_ego = self.data.xmat[self._ego].reshape(3, 3)
        self._ctrl = self.data.ctrl
        self._gyro_view = self.data.sensordata[self._gyro_adr:self._gyro_adr + 3]
        self._accel_view = self.data.sensordata[self._accel_adr:self._accel_adr + 3]
        self._rel_buf = np.empty(3)  # the ego's velocity relative to the air, per tick

        try:
            from sim.camera import EgoCamera
            from sim.imu import ImuModel
        except ImportError as exc:  # the sensors layer is a separate module of this package
            raise DependencyMissing(f"sim.Simulation needs sim.camera and sim.imu: {exc}") from exc
        self._imu_class = ImuModel
        self._closed = False
        self._camera = EgoCamera(self.model, self.data, "ego_cam", scenario.ego.camera,
                                 dict(self.world.object_ids_by_body), _generator(self.world.streams.camera),
                                 render=self.render)
        self.intrinsics: CameraIntrinsics = self._camera.intrinsics
        self.rotation_cam_from_body: np.ndarray = self._camera.rotation_cam_from_body
        self._start_run(fresh_camera=True)

    @property
    def seed(self) -> int:
        """The run seed (IMU and camera noise, wind, wandering, flock offsets, intruder looks)."""
        return self.world.seed

    @property
    def world_seed(self) -> int:
        """The world seed (terrain texture, sky, structures)."""
        return self.world.world_seed

    def _start_run(self, *, fresh_camera: bool) -> None:
        """Everything a run starts from: t = 0, trimmed flight on the path, fresh controller, noise and wind."""
        ego = self.scenario.ego
        streams = self.world.streams
        self.controller = QuadrotorController(QUADROTOR, ego.mass_kg, self.scenario.timing.control_hz,
                                              yaw_rad=math.radians(ego.start_yaw_deg))
        self._intruder_yaw = [0.0] * len(self.world.intruders)
        self._init_state()
        self._imu = self._imu_class(ego.imu, _generator(streams.imu))
        # advanced on control ticks: gusts and turbulence moments have time constants of 0.1 s and more
        self._wind = Wind(self.scenario.world.wind, 1.0 / self.scenario.timing.control_hz, _generator(streams.wind))
        self._wind_still = self._wind.still
        self._air_mps = self._wind.air_velocity_mps  # changes only when the wind steps (control ticks)
        if not fresh_camera:
            self._camera.reset(_generator(streams.camera))
        self._tick = 0
        self._frame_index = -1
        self._crash: Crash | None = None
        self._commanded = False  # once a command was flown, the mission path is rejoined through the limiter
        self._setpoint_mps = np.asarray(self.world.nominal.state(0.0)[1], float).copy()
        self._pending_imu: list[ImuSample] = self._preflight_imu(ego.imu.preflight_s)

    def reset(self, seed: int | None = None) -> None:
        """Start a new run on the same compiled world, renderer and GL context: the next ``step_frame`` returns
        frame 0 at t = 0 with the pre-flight IMU block. ``seed``: the new run seed (None: keep the current one);
        the intruders' trajectories and looks are drawn again from it (``sim.world.reseed_world``), and the
        controller, wind, IMU and camera noise and the camera's motion state restart. The run then equals a fresh
        ``Simulation(scenario, seed=seed, render=...)`` bit for bit."""
        if self._closed:
            raise RuntimeError("Simulation.reset: the simulation is closed")
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= int(seed) < 2**63:
                raise ValueError(f"Simulation.reset: seed: expected an integer in 0..2**63-1 or None, found {seed!r}")
            self.world = reseed_world(self.world, int(seed))
        mujoco.mj_resetData(self.model, self.data)
        self._start_run(fresh_camera=False)

    def _preflight_imu(self, duration_s: float) -> list[ImuSample]:
        """IMU readings at t = -duration_s .. -1/rate with the ego at rest in its initial attitude: zero body
        rate, specific force = gravity's reaction (R_wbᵀ (0, 0, g)). They come with frame 0, as the log a flight
        controller keeps while it calibrates its gyro at arming. A modelling shortcut: the run itself starts in
        trimmed flight at t = 0, so the vehicle does not take off in between."""
        rate = self.scenario.ego.imu.rate_hz
        n = int(math.floor(duration_s * rate + 1e-9))
        if n == 0:
            return []
        rot_world_from_body = np.empty(9)
        mujoco.mju_quat2Mat(rot_world_from_body, self.data.qpos[self._qadr + 3:self._qadr + 7])
        g = float(np.linalg.norm(self.model.opt.gravity))
        accel = rot_world_from_body.reshape(3, 3).T @ np.array([0.0, 0.0, g])
        return [self._imu.sample(-k / rate, np.zeros(3), accel) for k in range(n, 0, -1)]

    # ----------------------------------------------------------------------------------------------------------
    def _init_state(self) -> None:
        """Start in trimmed flight on the nominal path at t = 0: position, velocity, attitude, motor thrusts."""
        d, m = self.data, self.model
        p0, v0 = self.world.nominal.state(0.0)
        yaw0, _ = self.world.nominal.yaw(0.0)
        q0, thrust0 = self.controller.trim(v0, yaw0)
        d.qpos[self._qadr:self._qadr + 3] = p0
        d.qpos[self._qadr + 3:self._qadr + 7] = q0
        d.qvel[self._vadr:self._vadr + 3] = v0
        d.qvel[self._vadr + 3:self._vadr + 6] = 0.0
        for k, a in enumerate(self._act_ids):
            d.ctrl[a] = thrust0[k]
            d.act[m.actuator_actadr[a]] = thrust0[k]
        self._set_intruders(0.0)
        mujoco.mj_forward(m, d)

    def _set_intruders(self, t_s: float) -> None:
        d = self.data
        for k, body in enumerate(self.world.intruders):
            p, v = body.member.trajectory.state(t_s)
            q, self._intruder_yaw[k] = heading_quat_wxyz(v, self._intruder_yaw[k])
            d.mocap_pos[body.mocap_id] = p
            d.mocap_quat[body.mocap_id] = q
        self.world.parts.apply(d.qpos, d.qvel, t_s)

    def _scripted_command(self, t_s: float) -> tuple[VelocityCommand, float, np.ndarray]:
        p_nom, v_nom = self.world.nominal.state(t_s)
        # Reference acceleration: the nominal velocity's central difference over ±ACCEL_FF_HALF_WINDOW_S. The nominal
        # path changes velocity in steps; this spreads each step over a short window, so the vehicle starts to
        # accelerate a little before it and lags the path less.
        nom = self.world.nominal
        h = ACCEL_FF_HALF_WINDOW_S
        t_lo = max(t_s - h, 0.0)
        if nom.segment_index(t_s + h) == nom.segment_index(t_lo):
            a_ff = _ZERO3  # one set-point over the window: v − v = 0 exactly, so the same bits as the difference
        else:
            a_ff = (nom.state(t_s + h)[1] - nom.state(t_lo)[1]) / (t_s + h - t_lo)
        yaw_nom, rate_nom = self.world.nominal.yaw(t_s)
        corr = PATH_POSITION_GAIN_PER_S * (p_nom - self._qpos_pos)
        n = math.sqrt(corr.dot(corr))  # = np.linalg.norm, without its overhead
        if n > PATH_CORRECTION_LIMIT_MPS:
            corr *= PATH_CORRECTION_LIMIT_MPS / n
        return _trusted_command(v_nom + corr, rate_nom), yaw_nom, a_ff

    def _ego_state(self, t_s: float) -> EgoState:
        d = self.data
        return EgoState(
            t_s=t_s,
            position_m=d.qpos[self._qadr:self._qadr + 3].copy(),
            velocity_mps=d.qvel[self._vadr:self._vadr + 3].copy(),
            quat_wxyz=d.qpos[self._qadr + 3:self._qadr + 7].copy(),
            body_rates_radps=d.qvel[self._vadr + 3:self._vadr + 6].copy(),
        )

    def mission(self, t_s: float) -> MissionReference:
        """The mission path (the scenario's nominal path) at ``t_s`` (s, >= 0): position (m), velocity (m/s), yaw
        (rad, unwrapped)."""
        p, v = self.world.nominal.state(float(t_s))
        yaw, _ = self.world.nominal.yaw(float(t_s))
        return MissionReference(float(t_s), p, v, yaw)

    def intruder_info(self) -> tuple[IntruderInfo, ...]:
        """What is fixed about each intruder body over a run, object-id order: id, kind, name (the scenario's
        ``name``, else ``intruders[i]``; flock members ``name#k``, k = 0 the leader) and bounding-sphere radius
        (m: a UAV's rotor-tip diagonal / 2, a bird's wingspan / 2)."""
        out = []
        for body in self.world.intruders:
            m = body.member
            name = m.spec.name or f"intruders[{m.spec_index}]"
            if m.spec.count > 1:
                name = f"{name}#{m.member_index}"
            out.append(IntruderInfo(m.object_id, body.kind, name, intruder_radius_m(body.kind, m.spec)))
        return tuple(out)

    def line_of_sight_world(self, u_px: float, v_px: float, quat_wxyz: np.ndarray) -> np.ndarray:
        """Unit vector (3,), world frame, along the ray through pixel (u_px, v_px) for a body attitude
        ``quat_wxyz`` (w, x, y, z, body→world; the true one or an estimate). A direction only: the camera sits
        ``0.11 m`` ahead of the body's centre, which this ignores."""
        from sim.camera import line_of_sight_world

        return line_of_sight_world(self.intrinsics, self.rotation_cam_from_body, quat_wxyz, u_px, v_px)

    @property
    def velocity_setpoint_mps(self) -> np.ndarray:
        """The velocity set-point (m/s, world, (3,)) of the last control tick (a copy)."""
        return np.array(self._setpoint_mps, float)

    @property
    def crash(self) -> Crash | None:
        """The run's crash (the first contact with the ground or a structure), or None."""
        return self._crash

    def intruder_states(self, t_s: float) -> tuple[IntruderState, ...]:
        """True intruder states at ``t_s`` (from their trajectories), object-id order."""
        out = []
        for body in self.world.intruders:
            p, v = body.member.trajectory.state(t_s)
            out.append(IntruderState(body.member.object_id, body.kind, p, v))
        return tuple(out)

    def _commanded_setpoint(self, command: VelocityCommand | None, t_s: float
                            ) -> tuple[VelocityCommand, float | None, np.ndarray]:
        """The slewed set-point of a control tick after the first command (module docstring): velocity command,
        yaw set-point (None: the controller integrates the yaw rate) and acceleration feed-forward."""
        env, dt = self.envelope, self._control_dt_s
        yaw_sp = None
        if command is None:  # rejoin the mission path
            target, yaw_nom, _ = self._scripted_command(t_s)
            target = env.clip(VelocityCommand(target.velocity_mps, 0.0))
            prev_yaw = self.controller.yaw_setpoint_rad
            max_turn = env.max_yaw_rate_radps * dt
            turn = min(max(wrap_pi(yaw_nom - prev_yaw), -max_turn), max_turn)
            yaw_sp, yaw_rate = prev_yaw + turn, turn / dt
        else:
            target, yaw_rate = command, command.yaw_rate_radps
        prev = self._setpoint_mps
        delta = target.velocity_mps - prev
        n = float(np.sqrt(delta @ delta))
        max_dv = env.max_accel_mps2 * dt
        if n > max_dv:
            delta = delta * (max_dv / n)
        sp = prev + delta
        self._setpoint_mps = sp
        return VelocityCommand(sp, yaw_rate), yaw_sp, delta / dt

    def _check_crash(self, t_s: float) -> None:
        d = self.data
        what = None
        for c in d.contact[: d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            if self._ego_geom in (g1, g2):
                other = g2 if g1 == self._ego_geom else g1
                what = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, other) or f"geom {other}"
                break
        if what is None and d.qpos[self._qadr + 2] <= GROUND_Z_M:
            what = "ground"
        if what is not None:
            self._crash = Crash(t_s, what)

    def _loads_and_step1(self, t_s: float) -> None:
        """The ego's airframe drag and turbulence moment into ``xfrc_applied``, ``mj_step1``, the crash check."""
        # drag acts on the velocity relative to the air; turbulence moments are body-frame torques (world here)
        rel = np.subtract(self._qvel_lin, self._air_mps, out=self._rel_buf)
        np.multiply(rel, -(_DRAG_QUAD_COEF * math.sqrt(rel.dot(rel)) + QUADROTOR.linear_drag_n_per_mps),
                    out=self._xfrc_lin)
        if not self._wind_still:
            np.matmul(self._xmat_ego, self._wind.torque_body_nm, out=self._xfrc_rot)
        mujoco.mj_step1(self.model, self.data)
        if self._crash is None and (self.data.ncon or self._qpos_pos[2] <= GROUND_Z_M):
            self._check_crash(t_s)

    def _run_tick(self, command: VelocityCommand | None, capture_index: int | None) -> SimStep | None:
        m, d, i = self.model, self.data, self._tick
        t_s = i / self.physics_hz
        control_tick = i % self._div_control == 0
        if capture_index is not None:
            self._set_intruders(t_s)
        if control_tick and i > 0:
            self._wind.step()
            self._air_mps = self._wind.air_velocity_mps
        self._loads_and_step1(t_s)
        if control_tick:
            if command is None and not self._commanded:
                cmd, yaw_sp, a_ff = self._scripted_command(t_s)
                self._setpoint_mps = cmd.velocity_mps
            else:
                self._commanded = True
                cmd, yaw_sp, a_ff = self._commanded_setpoint(command, t_s)
            thrust = self.controller.update(self._qvel_lin, self._qpos_quat, self._qvel_rot, cmd,
                                            yaw_setpoint_rad=yaw_sp, accel_feedforward_mps2=a_ff)
            self._ctrl[self._act_ids] = thrust
        result = None
        if capture_index is not None:
            ego = self._ego_state(t_s)
            frame = self._camera.capture(capture_index, t_s, render=self.render)
            result = (frame, ego, self.intruder_states(t_s))
        mujoco.mj_step2(m, d)
        if i % self._div_imu == 0:
            gyro = self._gyro_view.copy()
            accel = self._accel_view.copy()
            self._pending_imu.append(self._imu.sample(t_s, gyro, accel))
        self._tick += 1
        if result is None:
            return None
        frame, ego, intruders = result
        return SimStep(frame=frame, imu=(), ego=ego, intruders=intruders)

    # ----------------------------------------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Time of the last delivered frame (s); -inf before the first ``step_frame``."""
        return self._frame_index * self.camera_period_s if self._frame_index >= 0 else float("-inf")

    @property
    def frame_index(self) -> int:
        """Index of the last delivered frame (-1 before the first)."""
        return self._frame_index

    def step_frame(self, command: VelocityCommand | None = None) -> SimStep:
        """Advance to the next camera time and return its frame, the IMU samples since the previous frame, the
        true states and the crash (None while the ego has touched nothing). The first call returns frame 0 at
        t = 0. ``command`` (world velocity m/s + yaw rate rad/s) is clipped to ``envelope`` and held as the
        set-point's target over the whole interval (the set-point slews towards it at ``envelope.max_accel_mps2``);
        ``None`` flies the mission path (the scripted path; after a command, rejoined at a limited rate: module
        docstring). Any number of frames may be stepped, also beyond ``n_frames``."""
        if self._closed:
            raise RuntimeError("Simulation.step_frame: the simulation is closed")
        if command is not None:
            if not isinstance(command, VelocityCommand):
                raise TypeError(f"Simulation.step_frame: command: expected VelocityCommand or None, found "
                                f"{type(command).__name__}")
            command = self.envelope.clip(command)
        k = self._frame_index + 1
        last_tick = k * self._div_camera
        step = None
        div_control, div_imu = self._div_control, self._div_imu
        m, d = self.model, self.data
        while self._tick <= last_tick:
            i = self._tick
            if i % div_control and i % div_imu and i != last_tick:
                # a physics-only tick (no control, IMU or camera work): _run_tick's steps 1, 2 and 5
                self._loads_and_step1(i / self.physics_hz)
                mujoco.mj_step2(m, d)
                self._tick = i + 1
                continue
            out = self._run_tick(command, k if i == last_tick else None)
            if out is not None:
                step = out
        assert step is not None
        imu, self._pending_imu = tuple(self._pending_imu), []
        self._frame_index = k
        return SimStep(frame=step.frame, imu=imu, ego=step.ego, intruders=step.intruders, crash=self._crash)

    def warnings(self) -> dict[str, int]:
        """MuJoCo warning counters that are non-zero (name → count); empty when the run is clean."""
        out = {}
        for i in range(len(self.data.warning)):
            n = int(self.data.warning[i].number)
            if n:
                out[mujoco.mjtWarning(i).name] = n
        return out

    def close(self) -> None:
        """Release the renderer (if any); idempotent."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        self._camera.close()

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # best effort: GL contexts must not outlive the process silently
        try:
            self.close()
        except Exception:
            pass
