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

Steps 1 (the loads), 2, 3, 5 and 6 run compiled (``sim._flight_kernels.run_ticks``: one call per stretch of ticks,
calling MuJoCo's C step functions directly); the intruders, the camera and the exact crash check (wherever the
kernel's broad phase finds the ego's box near the ground or a structure) stay in Python between those calls. Each
frame's wind and IMU deviates are drawn in one call per stream, in the order the per-tick models draw them.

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
from sim import _flight_kernels as K
from sim.controller import QuadrotorController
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


def _imu_samples(rows: np.ndarray) -> tuple[ImuSample, ...]:
    """ImuSample objects of kernel output rows (n, 7): t, gyro (3), accel (3); the arrays are views of ``rows``.
    Built without the dataclass ``__init__`` (values from this module's kernel: float, (3,) float64 arrays), which
    costs several times more for the ~17 samples of every frame."""
    new = object.__new__
    gyro, accel = rows[:, 1:4], rows[:, 4:7]
    out = []
    for i, t in enumerate(rows[:, 0].tolist()):
        s = new(ImuSample)
        d = s.__dict__
        d["t_s"], d["gyro_radps"], d["accel_mps2"] = t, gyro[i], accel[i]
        out.append(s)
    return tuple(out)


_NO_ROWS = np.zeros((1, K.NOMINAL_COLS))  # a stand-in table for inputs a frame does not read
_NO_IMU_NOISE = np.zeros((0, 12))  # a frame without IMU ticks: no deviates, no readings
_NO_IMU_OUT = np.zeros((0, 7))

# Airframe drag F = -(½ρ·CdA·|v| + k_lin)·v (QuadrotorParams.drag_force_n), evaluated per physics tick inline with the
# same operation order.
_DRAG_QUAD_COEF = 0.5 * AIR_DENSITY_KGPM3 * QUADROTOR.drag_area_m2


class Simulation:
    """One scenario run. ``step_frame`` advances to the next camera time and returns a ``SimStep``.

    ``seed``: the run seed (default ``scenario.seed``): IMU and camera noise, wind, the intruders' wandering, flock
    offsets and looks. The world seed (``scenario.world.seed``, default ``scenario.seed``) fixes terrain, sky and
    structures (``world_seed``). ``render=False``: physics-only frames: no renderer and no GL context is created,
    ``gray`` is an empty (0, 0) array, the ground truth comes from geometry (``sim.camera``) and the world is
    compiled with flat textures (``build_world(textures=False)``: the physics is the same). ``imu=False``: no
    IMU readings are made (``SimStep.imu`` is empty) and MuJoCo's sensor stage is off (the IMU's gyro and
    accelerometer are the model's only sensors); nothing else changes, since the IMU has its own random stream and
    nothing in the simulation reads it (for a consumer that does not either, e.g. the loop on oracle boxes).
    ``reset(seed)`` restarts the run on the same compiled world (and the same GL context).

    Attributes (units): ``seed``, ``world_seed``; ``intrinsics`` (CameraIntrinsics); ``rotation_cam_from_body``
    (3, 3): the camera axes (OpenCV: x right, y down, z optical axis) as rows in body coordinates (x forward, y left,
    z up), so ``v_cam = R @ v_body``; ``envelope`` (CommandEnvelope); ``ego_radius_m`` (m, the ego's bounding
    sphere: centre to rotor tip); ``camera_period_s``; ``n_frames`` (frames in ``duration_s``, t = 0 included; the
    run may go on beyond it); ``frame_setpoints_mps`` ((n, 3), m/s, world): the velocity set-point the controller
    flew at each of the last ``step_frame``'s control ticks, in time order.
    """

    def __init__(self, scenario: Scenario, *, seed: int | None = None, render: bool = True, imu: bool = True):
        self.scenario = scenario
        self.render = bool(render)
        self.imu = bool(imu)
        divs = check_rates(scenario)
        self._div_control = divs["timing.control_hz"]
        self._div_imu = divs["ego.imu.rate_hz"]
        self._div_camera = divs["ego.camera.rate_hz"]
        self.physics_hz = float(scenario.timing.physics_hz)
        self.world: World = build_world(scenario, seed, world_seed=scenario_world_seed(scenario),
                                        textures=self.render)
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
        if not self.imu and self.model.nsensor == 2:
            # the IMU's gyro and accelerometer are the model's only sensors and nothing reads them: MuJoCo skips
            # them (the accelerometer's post-constraint pass included); the dynamics do not read sensor values
            self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self._ego_geom = self.world.ego_collision_geom_id
        # views into MjData (its arrays are allocated once; mj_resetData keeps them)
        self._qvel_lin = self.data.qvel[self._vadr:self._vadr + 3]
        self._qpos_pos = self.data.qpos[self._qadr:self._qadr + 3]
        self._qpos_quat = self.data.qpos[self._qadr + 3:self._qadr + 7]
        self._qvel_rot = self.data.qvel[self._vadr + 3:self._vadr + 6]
        self._xmat_ego_flat = self.data.xmat[self._ego]
        self._xfrc_ego = self.data.xfrc_applied[self._ego]
        self._mocap_pos, self._mocap_quat = self.data.mocap_pos, self.data.mocap_quat
        self._init_kernel()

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
        w, ints, fl = self._wind, self._k_ints, self._k_floats
        ints[K.I_WIND_GUST], ints[K.I_WIND_TORQUE] = int(w.gust.draws), int(w.torque.draws)
        ints[K.I_WIND_STILL] = int(w.still)
        fl[K.F_GUST_A], fl[K.F_GUST_B] = w.gust.a, w.gust.b
        fl[K.F_TORQUE_A], fl[K.F_TORQUE_B] = w.torque.a, w.torque.b
        fl[K.F_MEAN:K.F_MEAN + 3] = w.mean_mps
        if not fresh_camera:
            self._camera.reset(_generator(streams.camera))
        self._tick = 0
        self._phase = K.PHASE_STEP1
        self._frame_index = -1
        self._crash: Crash | None = None
        # once a command was flown, the mission path is rejoined through the limiter
        ints[K.I_COMMANDED] = 0
        self._sim_state = np.empty(K.SIM_STATE)  # velocity set-point, air velocity (changes when the wind steps)
        self._sim_state[K.SS_SETPOINT:K.SS_SETPOINT + 3] = self.world.nominal.state(0.0)[1]
        self._sim_state[K.SS_AIR:K.SS_AIR + 3] = w.air_velocity_mps
        if self._nominal_of is not self.world.nominal:
            self._nominal_of, self._nominal_rows = self.world.nominal, np.empty((0, K.NOMINAL_COLS))
        self._pending_imu: list[ImuSample] = self._preflight_imu(ego.imu.preflight_s)
        # the kernel's leading arguments, fixed for the run (arrays it updates in place; looked up once, not on
        # each of a frame's three calls)
        d = self.data
        self._kernel_args = (
            self._mj_step1, self._mj_step2, self.model._address, d._address, d.qpos, d.qvel, self._xfrc_ego,
            self._xmat_ego_flat, d.ctrl, d.sensordata, d.geom_xpos, d.geom_xmat, self._k_ints, self._k_floats,
            self.controller.consts, self.controller.state, self._wind.gust.value, self._wind.torque.value,
            self._imu.consts, self._imu.state, self._sim_state,
        )  # fmt: skip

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
        if n == 0 or not self.imu:
            return []
        rot_world_from_body = np.empty(9)
        mujoco.mju_quat2Mat(rot_world_from_body, self.data.qpos[self._qadr + 3:self._qadr + 7])
        g = float(np.linalg.norm(self.model.opt.gravity))
        accel = rot_world_from_body.reshape(3, 3).T @ np.array([0.0, 0.0, g])
        times = np.array([-k / rate for k in range(n, 0, -1)])
        return list(self._imu.sample_block(times, np.zeros((n, 3)), np.tile(accel, (n, 1))))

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

    def _set_intruders(self, t_s: float) -> tuple[IntruderState, ...]:
        """Pose the intruders at ``t_s`` and return their true states there (object-id order; each trajectory
        evaluated once, a pure function of time)."""
        d = self.data
        states = []
        for k, body in enumerate(self.world.intruders):
            p, v = body.member.trajectory.state(t_s)
            q, self._intruder_yaw[k] = heading_quat_wxyz(v, self._intruder_yaw[k])
            self._mocap_pos[body.mocap_id] = p
            self._mocap_quat[body.mocap_id] = q
            states.append(IntruderState(body.member.object_id, body.kind, p, v))
        self.world.parts.apply(d.qpos, d.qvel, t_s)
        return tuple(states)

    def _nominal_reference(self, t_s: float) -> list[float]:
        """The mission path's reference at a control tick, one ``nominal`` row of ``sim._flight_kernels.run_ticks``:
        position (3), velocity (3), reference acceleration (3), yaw, yaw rate."""
        nom = self.world.nominal
        p_nom, v_nom = nom.state(t_s)
        # Reference acceleration: the nominal velocity's central difference over ±ACCEL_FF_HALF_WINDOW_S. The nominal
        # path changes velocity in steps; this spreads each step over a short window, so the vehicle starts to
        # accelerate a little before it and lags the path less.
        h = ACCEL_FF_HALF_WINDOW_S
        t_lo = max(t_s - h, 0.0)
        if nom.segment_index(t_s + h) == nom.segment_index(t_lo):
            a_ff = [0.0, 0.0, 0.0]  # one set-point over the window: v − v = 0 exactly, the same bits as the difference
        else:
            a_ff = ((nom.state(t_s + h)[1] - nom.state(t_lo)[1]) / (t_s + h - t_lo)).tolist()
        yaw_nom, rate_nom = nom.yaw(t_s)
        return p_nom.tolist() + v_nom.tolist() + a_ff + [yaw_nom, rate_nom]

    def _nominal_table(self, last_tick: int) -> np.ndarray:
        """Rows of ``_nominal_reference`` for control ticks 0, div, 2·div, ... up to ``last_tick`` at least; the
        table grows a second at a time and is kept across ``reset`` (the mission path depends on the scenario
        only)."""
        rows = self._nominal_rows
        need = last_tick // self._div_control + 1
        if rows.shape[0] < need:
            per_s = int(round(self.scenario.timing.control_hz))
            n = max(need, rows.shape[0] + per_s)
            new = [self._nominal_reference(k * self._div_control / self.physics_hz) for k in range(rows.shape[0], n)]
            rows = self._nominal_rows = np.vstack([rows, np.array(new, float).reshape(-1, K.NOMINAL_COLS)])
        return rows

    def _ego_state(self, t_s: float) -> EgoState:
        return EgoState(
            t_s=t_s,
            position_m=self._qpos_pos.copy(),
            velocity_mps=self._qvel_lin.copy(),
            quat_wxyz=self._qpos_quat.copy(),
            body_rates_radps=self._qvel_rot.copy(),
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
        return self._sim_state[K.SS_SETPOINT:K.SS_SETPOINT + 3].copy()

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

    def _init_kernel(self) -> None:
        """The constant inputs of ``sim._flight_kernels.run_ticks``: MuJoCo's step functions, index and parameter
        tables, and the geoms the ego's collision box could touch (for its broad-phase contact test)."""
        m = self.model
        self._mj_step1, self._mj_step2 = K.mujoco_step_functions()
        ints = self._k_ints = np.zeros(K.TICK_INTS, np.int64)
        ints[K.I_QADR], ints[K.I_VADR] = self._qadr, self._vadr
        ints[K.I_ACT:K.I_ACT + 4] = self._act_ids
        ints[K.I_GYRO], ints[K.I_ACCEL] = self._gyro_adr, self._accel_adr
        ints[K.I_DIV_CONTROL], ints[K.I_DIV_IMU] = self._div_control, self._div_imu
        ints[K.I_EGO_GEOM] = self._ego_geom
        ints[K.I_IMU_ON] = int(self.imu)
        fl = self._k_floats = np.zeros(K.TICK_FLOATS)
        fl[K.F_PHYSICS_HZ] = self.physics_hz
        fl[K.F_DRAG_QUAD], fl[K.F_DRAG_LIN] = _DRAG_QUAD_COEF, QUADROTOR.linear_drag_n_per_mps
        fl[K.F_GROUND_Z] = GROUND_Z_M
        env = self.envelope
        fl[K.F_ENV_H], fl[K.F_ENV_CLIMB] = env.max_horizontal_speed_mps, env.max_climb_rate_mps
        fl[K.F_ENV_DESCENT], fl[K.F_ENV_YAW] = env.max_descent_rate_mps, env.max_yaw_rate_radps
        fl[K.F_ENV_ACCEL] = env.max_accel_mps2
        fl[K.F_PATH_GAIN], fl[K.F_PATH_LIMIT] = PATH_POSITION_GAIN_PER_S, PATH_CORRECTION_LIMIT_MPS
        fl[K.F_CONTROL_DT] = self._control_dt_s
        # Contact candidates: every geom whose contype/conaffinity pairs with the ego's box (or an explicit pair),
        # off the ego's body. Reach: how close (bounding spheres, or the box's centre to a plane) they must come
        # before MuJoCo could report a contact; margins added in full, so the test never misses one.
        e = self._ego_geom
        paired = {int(g) for a, b in zip(m.pair_geom1, m.pair_geom2, strict=True) for g in (a, b) if e in (a, b)}
        margin_all = abs(float(m.opt.o_margin))
        cand, plane, reach = [], [], []
        for g in range(m.ngeom):
            if g == e or m.geom_bodyid[g] == m.geom_bodyid[e]:
                continue
            pairs = (m.geom_contype[e] & m.geom_conaffinity[g]) or (m.geom_contype[g] & m.geom_conaffinity[e])
            if not pairs and g not in paired:
                continue
            margin = float(m.geom_margin[e] + m.geom_margin[g]) + margin_all
            is_plane = m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE
            cand.append(g)
            plane.append(is_plane)
            if is_plane:
                reach.append(float(m.geom_rbound[e]) + margin)
            else:
                rg = float(m.geom_rbound[g])
                reach.append(float(m.geom_rbound[e]) + rg + margin if rg > 0 else math.inf)
        self._cand = np.array(cand, np.int64)
        self._cand_plane = np.array(plane, np.bool_)
        self._cand_reach = np.array(reach, float)
        self.frame_setpoints_mps = np.empty((0, 3))
        self._nominal_of = None
        self._nominal_rows = np.empty((0, K.NOMINAL_COLS))

    def _advance(self, end_tick: int, end_phase: int, command: np.ndarray, nominal: np.ndarray,
                 wind_noise: np.ndarray, wind_first: int, imu_noise: np.ndarray, imu_out: np.ndarray,
                 imu_first: int, setpoints: np.ndarray, setpoint_first: int) -> None:
        """Run the compiled tick chain up to (``end_tick``, ``end_phase``), doing the exact contact check (crash)
        wherever the kernel's broad phase stops it."""
        d = self.data
        while True:
            code = K.run_ticks(
                *self._kernel_args, command, nominal, 0, wind_noise, wind_first, imu_noise, imu_out, imu_first,
                setpoints, setpoint_first, self._cand, self._cand_plane, self._cand_reach, self._tick, self._phase,
                end_tick, end_phase, self._crash is None,
            )  # fmt: skip
            self._tick, self._phase = divmod(int(code), 3)
            if self._tick == end_tick and self._phase == end_phase:
                return
            # stopped after mj_step1 of a tick where the ego may touch something: MuJoCo's contacts decide
            if self._crash is None and (d.ncon or self._qpos_pos[2] <= GROUND_Z_M):
                self._check_crash(self._tick / self.physics_hz)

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
        first = self._tick
        div_c, div_i = self._div_control, self._div_imu
        # the frame's inputs to the kernel: the command, the mission reference, the wind and IMU deviates (drawn
        # in one call each, in the order the per-tick models draw them)
        cmd = np.zeros(5)
        if command is not None:
            cmd[:3], cmd[3], cmd[4] = command.velocity_mps, command.yaw_rate_radps, 1.0
            nominal = self._nominal_rows if self._nominal_rows.shape[0] else _NO_ROWS
        else:
            nominal = self._nominal_table(last_tick)
        wind_first = max(-(-first // div_c), 1)
        n_wind = last_tick // div_c - wind_first + 1
        per_step = self._wind.draws_per_step
        wind_noise = self._wind.rng.standard_normal((n_wind, per_step)) if n_wind > 0 and per_step else _NO_ROWS
        imu_first = -(-first // div_i)
        n_imu = max(last_tick // div_i - imu_first + 1, 0) if self.imu else 0
        if n_imu:
            imu_noise = self._imu.rng.standard_normal((n_imu, 12))
            imu_out = np.empty((n_imu, 7))
        else:  # no IMU tick (or no IMU): nothing drawn, as a draw of 0 deviates leaves the stream where it is
            imu_noise, imu_out = _NO_IMU_NOISE, _NO_IMU_OUT
        sp_first = -(-first // div_c)
        setpoints = np.empty((max(last_tick // div_c - sp_first + 1, 0), 3))
        args = (cmd, nominal, wind_noise, wind_first, imu_noise, imu_out, imu_first, setpoints, sp_first)
        self._advance(last_tick, K.PHASE_STEP1, *args)  # the ticks before the frame's own
        t_s = last_tick / self.physics_hz
        intruders = self._set_intruders(t_s)  # kinematic intruders at the frame time (module docstring, step 1)
        self._advance(last_tick, K.PHASE_STEP2, *args)  # loads, mj_step1, control
        ego = self._ego_state(t_s)
        frame = self._camera.capture(k, t_s, render=self.render)
        self._advance(last_tick + 1, K.PHASE_STEP1, *args)  # mj_step2, IMU
        imu = _imu_samples(imu_out) if n_imu else ()
        if self._pending_imu:
            imu, self._pending_imu = tuple(self._pending_imu) + imu, []
        self._frame_index = k
        self.frame_setpoints_mps = setpoints
        return SimStep(frame=frame, imu=imu, ego=ego, intruders=intruders, crash=self._crash)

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
