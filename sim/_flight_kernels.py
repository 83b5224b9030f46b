"""numba kernels of the simulator's per-tick chain: airframe drag and turbulence → ``mj_step1`` → controller →
``mj_step2`` → IMU, for a whole camera frame of physics ticks in one call (docs/loop.md, "Speed").

Why: at 1500 Hz physics, 250 Hz control and 500 Hz IMU the Python around each of MuJoCo's ~10 µs steps (drag,
set-points, the cascade, the mixer, the noise models) cost several times the step itself. Here one compiled loop
calls MuJoCo's C ``mj_step1`` / ``mj_step2`` directly (ctypes function pointers into the same ``libmujoco`` the
Python bindings use, passed as integer addresses and called through a small intrinsic, so the kernels can be cached
and a call costs no ctypes unboxing) on the ``mjModel`` / ``mjData`` of the bindings' objects (``._address``), and
works on numpy views of ``mjData``'s arrays.

The arithmetic is that of the Python code it replaced (sim/controller.py, sim/wind.py, sim/imu.py,
sim/simulation.py), operation by operation in the same order, with one difference: 3-vector dot products, the
norms built on them, the mixer's 4×4 matrix-vector products and ``R @ torque`` are summed left to right here, where
numpy handed them to BLAS, whose summation order (and fused multiply-adds) are its own. Results agree with the old
code to the last few bits per step (trajectories to ~1e-9 m over a run; docs/loop.md "Speed"), not bit for bit.
The random streams are unchanged: the caller draws each frame's wind and IMU deviates in one call in the order the
per-tick code drew them.

Caveat: MuJoCo errors (``mju_error``, e.g. an arena overflow) raised inside a kernel bypass the bindings' exception
translation and end the process; warnings are counted in ``mjData.warning`` as before.

Layouts (float64 unless stated):

* ``consts`` (``CONTROLLER_CONSTS``): the controller's gains, limits, mass, inertia, drag and mixer (see
  ``controller_consts``).
* ``cstate`` (14,): vel_integral (3), yaw set-point, last attitude set-point (w, x, y, z), last rate set-point (3),
  padding (2).
* ``imu_consts`` (4,): gyro bias walk, accel bias walk, gyro white std, accel white std; ``imu_state`` (7,): gyro
  bias (3), accel bias (3), previous sample time (NaN: none yet).
"""

from __future__ import annotations

import ctypes
import glob
import math
import os

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from detector.errors import DependencyMissing

# --------------------------------------------------------------------------------------------- MuJoCo entry points


def _libmujoco() -> ctypes.CDLL:
    """The ``libmujoco`` shared library of the installed ``mujoco`` package (already loaded by its bindings, so
    ``dlopen`` returns that same instance)."""
    import mujoco

    here = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(here, "libmujoco.so*")) + glob.glob(os.path.join(here, "libmujoco*.dylib"))
                   + glob.glob(os.path.join(here, "mujoco.dll")))
    if not found:
        raise DependencyMissing(f"sim: the mujoco package at {here}: expected its libmujoco shared library, found none")
    return ctypes.CDLL(found[0])


def mujoco_step_functions() -> tuple[int, int]:
    """Addresses of ``mj_step1`` and ``mj_step2`` (``void f(const mjModel*, mjData*)``), for the kernels."""
    lib = _libmujoco()
    return tuple(int(ctypes.cast(getattr(lib, name), ctypes.c_void_p).value) for name in ("mj_step1", "mj_step2"))


@intrinsic
def _call_model_data(typingctx, fn, m_ptr, d_ptr):  # pragma: no cover - numba
    """Call the C function at address ``fn`` as ``void fn(const mjModel*, mjData*)`` (all three int64)."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        ptr_t = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr_t, ptr_t])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], ptr_t), builder.inttoptr(args[2], ptr_t)])
        return context.get_dummy_value()

    return sig, codegen


# --------------------------------------------------------------------------------------------- scalar geometry
@njit(cache=True, nogil=True, inline="always")
def qmul(aw, ax, ay, az, bw, bx, by, bz):  # pragma: no cover - numba
    """Hamilton product of two (w, x, y, z) quaternions, as a tuple."""
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


@njit(cache=True, nogil=True)
def attitude_from_thrust_into(f0, f1, f2, yaw_rad, r):  # pragma: no cover - numba
    """Rotation (3, 3), body→world, into ``r``: body z along the thrust (f0, f1, f2), body x in the vertical plane
    of the yaw direction (sim.controller.attitude_from_thrust)."""
    n = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    z0, z1, z2 = f0 / n, f1 / n, f2 / n
    c0, c1, c2 = math.cos(yaw_rad), math.sin(yaw_rad), 0.0
    y0, y1, y2 = z1 * c2 - z2 * c1, z2 * c0 - z0 * c2, z0 * c1 - z1 * c0
    ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    y0, y1, y2 = y0 / ny, y1 / ny, y2 / ny
    r[0, 0], r[1, 0], r[2, 0] = y1 * z2 - y2 * z1, y2 * z0 - y0 * z2, y0 * z1 - y1 * z0
    r[0, 1], r[1, 1], r[2, 1] = y0, y1, y2
    r[0, 2], r[1, 2], r[2, 2] = z0, z1, z2


@njit(cache=True, nogil=True)
def quat_from_matrix(r):  # pragma: no cover - numba
    """Unit quaternion (w, x, y, z) with w >= 0 of a rotation matrix, as a tuple: Shepperd's method, the scalar
    form of ``detector.geometry.quat_wxyz_from_matrix`` (tests/test_controller.py checks that they agree)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2.0
        w, x, y, z = 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2.0
        w, x, y, z = (r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2.0
        w, x, y, z = (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2.0
        w, x, y, z = (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    if w < 0:
        return -w, -x, -y, -z
    return w, x, y, z


# --------------------------------------------------------------------------------------------- controller
# consts layout (controller_consts in sim/controller.py fills it)
C_VEL_P, C_VEL_I, C_I_LIMIT, C_I_WINDOW = 0, 1, 2, 3
C_ATT_RP, C_ATT_YAW, C_RATE_RP, C_RATE_YAW = 4, 5, 6, 7
C_TAN_TILT, C_MAX_VERT, C_LIM_RP, C_LIM_YAW = 8, 9, 10, 11
C_MASS, C_J0, C_J1, C_J2, C_DT = 12, 13, 14, 15, 16
C_DRAG_QUAD, C_DRAG_LIN, C_GRAVITY, C_MIN_THRUST, C_TMAX = 17, 18, 19, 20, 21
C_INV = 22  # 16 values: the mixer's inverse allocation matrix, row-major
CONTROLLER_CONSTS = C_INV + 16
# cstate layout
S_VI, S_YAW, S_QDES, S_RATE = 0, 3, 4, 8
CONTROLLER_STATE = 14


@njit(cache=True, nogil=True)
def mix_into(inv, tmax, thrust_n, t0, t1, t2, out):  # pragma: no cover - numba
    """Motor thrusts (4,) N, each in [0, tmax], into ``out`` for collective ``thrust_n`` and body torques
    (t0, t1, t2): roll/pitch first, then the collective, then the largest fitting fraction of yaw
    (sim.controller.Mixer). ``inv``: the inverse allocation matrix, (16,) row-major."""
    rp = np.empty(4)
    yaw = np.empty(4)
    for i in range(4):
        rp[i] = ((inv[4 * i] * 0.0 + inv[4 * i + 1] * t0) + inv[4 * i + 2] * t1) + inv[4 * i + 3] * 0.0
        yaw[i] = ((inv[4 * i] * 0.0 + inv[4 * i + 1] * 0.0) + inv[4 * i + 2] * 0.0) + inv[4 * i + 3] * t2
    hi, lo = rp.max(), rp.min()
    span = hi - lo
    if span > tmax:  # roll/pitch alone saturate: keep their ratio, shrink them to fit
        scale = tmax / span
        for i in range(4):
            rp[i] = rp[i] * scale
        hi, lo = rp.max(), rp.min()
    # collective: as asked, shifted only as far as needed to keep the roll/pitch differential inside the range
    base = thrust_n / 4.0
    if -lo > base:  # max(base, -lo): the first argument unless the second is larger
        base = -lo
    if tmax - hi < base:
        base = tmax - hi
    k = 1.0
    for i in range(4):
        ti = base + rp[i]
        yi = yaw[i]
        if yi > 1e-12:
            k = min(k, (tmax - ti) / yi)
        elif yi < -1e-12:
            k = min(k, -ti / yi)
    k = max(k, 0.0)
    for i in range(4):
        x = (base + rp[i]) + k * yaw[i]
        x = 0.0 if 0.0 > x else x
        out[i] = tmax if tmax < x else x


@njit(cache=True, nogil=True)
def controller_update(c, s, v0, v1, v2, q, w, cv0, cv1, cv2, yaw_rate, yaw_sp, ff0, ff1, ff2, r_des, out):
    # pragma: no cover - numba
    """One control period of the cascade (sim.controller.QuadrotorController.update): motor thrusts (4,) N into
    ``out``. State ``s`` (cstate layout) is updated in place. ``yaw_sp``: the yaw set-point, NaN to integrate the
    commanded yaw rate. ``(ff0, ff1, ff2)``: acceleration feed-forward (world, m/s²). ``q`` (4,) and ``w`` (3,):
    attitude (w, x, y, z) and body rates; ``r_des``: (3, 3) scratch."""
    # --- velocity loop
    e0, e1, e2 = cv0 - v0, cv1 - v1, cv2 - v2
    # conditional integration: only near the set-point (large errors are the proportional term's job)
    win, ki, dt = c[C_I_WINDOW], c[C_VEL_I], c[C_DT]
    i0 = ki * e0 * dt if abs(e0) < win else 0.0
    i1 = ki * e1 * dt if abs(e1) < win else 0.0
    i2 = ki * e2 * dt if abs(e2) < win else 0.0
    lim = c[C_I_LIMIT]
    s0, s1, s2 = s[S_VI] + i0, s[S_VI + 1] + i1, s[S_VI + 2] + i2
    s0 = -lim if -lim > s0 else (lim if lim < s0 else s0)
    s1 = -lim if -lim > s1 else (lim if lim < s1 else s1)
    s2 = -lim if -lim > s2 else (lim if lim < s2 else s2)
    kp = c[C_VEL_P]
    a0, a1, a2 = kp * e0 + s0, kp * e1 + s1, kp * e2 + s2
    a0, a1, a2 = a0 + ff0, a1 + ff1, a2 + ff2
    mva = c[C_MAX_VERT]
    a2 = -mva if -mva > a2 else (mva if mva < a2 else a2)
    # thrust_vector_n: m·(a + g ẑ) − drag(v), drag = −(½ρ·CdA·|v| + k_lin)·v
    c_drag = -(c[C_DRAG_QUAD] * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2) + c[C_DRAG_LIN])
    m = c[C_MASS]
    f0 = m * (a0 + 0.0) - c_drag * v0
    f1 = m * (a1 + 0.0) - c_drag * v1
    f2 = m * (a2 + c[C_GRAVITY]) - c_drag * v2
    # tilt limit: shrink the horizontal thrust (keep the vertical) so it stays within max_tilt of up
    if c[C_MIN_THRUST] > f2:  # max(f2, min): f2 unless the minimum is larger
        f2 = c[C_MIN_THRUST]
    h = math.hypot(f0, f1)
    h_max = f2 * c[C_TAN_TILT]
    if h > h_max:
        scale = h_max / h
        f0, f1 = f0 * scale, f1 * scale
        s0, s1 = s0 - i0, s1 - i1  # anti-windup: no integration while saturated in tilt
    s[S_VI], s[S_VI + 1], s[S_VI + 2] = s0, s1, s2
    # --- attitude loop
    if math.isnan(yaw_sp):
        s[S_YAW] = s[S_YAW] + yaw_rate * dt
    else:
        s[S_YAW] = yaw_sp
    attitude_from_thrust_into(f0, f1, f2, s[S_YAW], r_des)
    dw, dx, dy, dz = quat_from_matrix(r_des)
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    ew, ex, ey, ez = qmul(qw, -qx, -qy, -qz, dw, dx, dy, dz)  # current → desired attitude, body frame
    k2 = 2.0 * (1.0 if ew >= 0 else -1.0)
    # the third row and column of R(q) (detector.geometry.matrix_from_quat_wxyz, unit q)
    r20, r21, r22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
    r02, r12 = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx)
    r00, r10 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz)
    r01, r11 = 2 * (qx * qy - qw * qz), 1 - 2 * (qx * qx + qz * qz)
    krp, ky = c[C_ATT_RP], c[C_ATT_YAW]
    # + R^T (0, 0, yaw rate): the yaw-rate feed-forward in body axes
    rate0 = k2 * ex * krp + ((r00 * 0.0 + r10 * 0.0) + r20 * yaw_rate)
    rate1 = k2 * ey * krp + ((r01 * 0.0 + r11 * 0.0) + r21 * yaw_rate)
    rate2 = k2 * ez * ky + ((r02 * 0.0 + r12 * 0.0) + r22 * yaw_rate)
    lim_rp, lim_y = c[C_LIM_RP], c[C_LIM_YAW]
    rate0 = -lim_rp if -lim_rp > rate0 else (lim_rp if lim_rp < rate0 else rate0)
    rate1 = -lim_rp if -lim_rp > rate1 else (lim_rp if lim_rp < rate1 else rate1)
    rate2 = -lim_y if -lim_y > rate2 else (lim_y if lim_y < rate2 else rate2)
    # --- rate loop: τ = J·K_rate·(ω* − ω) + ω × Jω
    w0, w1, w2 = w[0], w[1], w[2]
    j0, j1, j2 = c[C_J0], c[C_J1], c[C_J2]
    kr, kry = c[C_RATE_RP], c[C_RATE_YAW]
    jw0, jw1, jw2 = j0 * w0, j1 * w1, j2 * w2
    t0 = j0 * (kr * (rate0 - w0)) + (w1 * jw2 - w2 * jw1)
    t1 = j1 * (kr * (rate1 - w1)) + (w2 * jw0 - w0 * jw2)
    t2 = j2 * (kry * (rate2 - w2)) + (w0 * jw1 - w1 * jw0)
    # --- mixer: collective = thrust vector projected on the current body z (tilt-compensated)
    thrust = (f0 * r02 + f1 * r12) + f2 * r22
    thrust = max(thrust, 0.0)
    s[S_QDES], s[S_QDES + 1], s[S_QDES + 2], s[S_QDES + 3] = dw, dx, dy, dz
    s[S_RATE], s[S_RATE + 1], s[S_RATE + 2] = rate0, rate1, rate2
    mix_into(c[C_INV:C_INV + 16], c[C_TMAX], thrust, t0, t1, t2, out)


# --------------------------------------------------------------------------------------------- IMU
@njit(cache=True, nogil=True)
def imu_sample_into(k, st, t_s, g0, g1, g2, a0, a1, a2, n, out):  # pragma: no cover - numba
    """One IMU reading (sim.imu): bias walk by √Δt, then truth + bias + white noise. ``n``: 12 standard normals
    (gyro walk, accel walk, gyro white, accel white); ``out`` (7,): t, gyro (3), accel (3)."""
    dt = 0.0 if math.isnan(st[6]) else t_s - st[6]
    st[6] = t_s
    sq = math.sqrt(dt)
    gw, aw = k[0] * sq, k[1] * sq
    for j in range(3):
        st[j] = st[j] + gw * n[j]
        st[3 + j] = st[3 + j] + aw * n[3 + j]
    out[0] = t_s
    out[1] = (g0 + st[0]) + k[2] * n[6]
    out[2] = (g1 + st[1]) + k[2] * n[7]
    out[3] = (g2 + st[2]) + k[2] * n[8]
    out[4] = (a0 + st[3]) + k[3] * n[9]
    out[5] = (a1 + st[4]) + k[3] * n[10]
    out[6] = (a2 + st[5]) + k[3] * n[11]


@njit(cache=True, nogil=True)
def imu_block_into(k, st, t_s, gyro, accel, noise, out):  # pragma: no cover - numba
    """``imu_sample_into`` for each row: times (n,), true gyro and accel (n, 3), deviates (n, 12); out (n, 7)."""
    for i in range(t_s.shape[0]):
        imu_sample_into(k, st, t_s[i], gyro[i, 0], gyro[i, 1], gyro[i, 2], accel[i, 0], accel[i, 1], accel[i, 2],
                        noise[i], out[i])


# --------------------------------------------------------------------------------------------- the tick loop
# ints layout (Simulation fills it)
I_QADR, I_VADR, I_ACT, I_GYRO, I_ACCEL, I_DIV_CONTROL, I_DIV_IMU, I_EGO_GEOM = 0, 1, 2, 6, 7, 8, 9, 10
I_COMMANDED, I_WIND_GUST, I_WIND_TORQUE, I_WIND_STILL, I_IMU_ON = 11, 12, 13, 14, 15
TICK_INTS = 16
# floats layout
F_PHYSICS_HZ, F_DRAG_QUAD, F_DRAG_LIN, F_GROUND_Z = 0, 1, 2, 3
F_GUST_A, F_GUST_B, F_TORQUE_A, F_TORQUE_B, F_MEAN = 4, 5, 6, 7, 8
F_ENV_H, F_ENV_CLIMB, F_ENV_DESCENT, F_ENV_YAW, F_ENV_ACCEL = 11, 12, 13, 14, 15
F_PATH_GAIN, F_PATH_LIMIT, F_CONTROL_DT = 16, 17, 18
TICK_FLOATS = 19
# sim state layout: velocity set-point (3), air velocity (3)
SS_SETPOINT, SS_AIR = 0, 3
SIM_STATE = 6
# nominal reference rows: p (3), v (3), a_ff (3), yaw, yaw rate
NOMINAL_COLS = 11
# phases of a tick
PHASE_STEP1, PHASE_CONTROL, PHASE_STEP2 = 0, 1, 2


@njit(cache=True, nogil=True)
def _may_touch(qpos, qadr, geom_xpos, geom_xmat, ego_geom, cand, cand_plane, cand_reach, ground_z):
    # pragma: no cover - numba
    """False only when the ego's collision geom cannot be in contact with anything: its centre above the ground
    and its bounding sphere clear of every candidate geom (planes: by their normal; others: bounding spheres, reach
    = the two radii + margins), the broad phase MuJoCo's own contacts need."""
    if qpos[qadr + 2] <= ground_z:
        return True
    c0, c1, c2 = geom_xpos[ego_geom, 0], geom_xpos[ego_geom, 1], geom_xpos[ego_geom, 2]
    for j in range(cand.shape[0]):
        g = cand[j]
        d0, d1, d2 = c0 - geom_xpos[g, 0], c1 - geom_xpos[g, 1], c2 - geom_xpos[g, 2]
        if cand_plane[j]:
            if d0 * geom_xmat[g, 2] + d1 * geom_xmat[g, 5] + d2 * geom_xmat[g, 8] <= cand_reach[j]:
                return True
        elif d0 * d0 + d1 * d1 + d2 * d2 <= cand_reach[j] * cand_reach[j]:
            return True
    return False


@njit(cache=True, nogil=True)
def run_ticks(step1, step2, m_ptr, d_ptr, qpos, qvel, xfrc, xmat, ctrl, sensordata, geom_xpos, geom_xmat,
              ints, fl, cconsts, cstate, gust, torque, imu_consts, imu_state, sim_state, command, nominal,
              nominal_first, wind_noise, wind_first, imu_noise, imu_out, imu_first, setpoints, setpoint_first,
              cand, cand_plane, cand_reach, tick, phase, end_tick, end_phase, check_contacts):  # pragma: no cover - numba
    """Advance the tick chain (sim/simulation.py's module docstring, steps 2, 3, 5, 6 and the loads of step 1)
    from (``tick``, ``phase``) up to, not including, (``end_tick``, ``end_phase``). Returns ``3·tick + phase``
    of where it stopped: the end, or the control phase of a tick whose ``mj_step1`` left the ego possibly touching
    something (``check_contacts``: no crash yet), for the caller's exact contact check.

    ``command`` (5,): target velocity (3), yaw rate, flag (1: a command; 0: the mission path). ``nominal`` rows
    (``NOMINAL_COLS``) hold the mission path's reference at control ticks ``i`` (row ``i // div_control −
    nominal_first``); ``wind_noise`` rows the deviates of a wind step at control tick i > 0 (row ``i // div_control
    − wind_first``: gust (3) then torque (3), each only when its process draws); ``imu_noise`` / ``imu_out`` rows
    the IMU ticks (row ``i // div_imu − imu_first``); ``setpoints`` rows (3) receive the velocity set-point each
    control tick flies (row ``i // div_control − setpoint_first``).
    """
    div_c, div_i = ints[I_DIV_CONTROL], ints[I_DIV_IMU]
    qadr, vadr = ints[I_QADR], ints[I_VADR]
    gadr, aadr = ints[I_GYRO], ints[I_ACCEL]
    phys_hz = fl[F_PHYSICS_HZ]
    thrust = np.empty(4)
    r_des = np.empty((3, 3))
    q = qpos[qadr + 3:qadr + 7]
    w = qvel[vadr + 3:vadr + 6]
    dt = fl[F_CONTROL_DT]  # the set-point limiter's period (div_control / physics_hz)
    while tick < end_tick or (tick == end_tick and phase < end_phase):
        t_s = tick / phys_hz
        control = tick % div_c == 0
        if phase == PHASE_STEP1:
            if control and tick > 0:  # the wind advances on control ticks
                row = tick // div_c - wind_first
                col = 0
                if ints[I_WIND_GUST]:
                    for j in range(3):
                        gust[j] = fl[F_GUST_A] * gust[j] + fl[F_GUST_B] * wind_noise[row, j]
                    col = 3
                if ints[I_WIND_TORQUE]:
                    for j in range(3):
                        torque[j] = fl[F_TORQUE_A] * torque[j] + fl[F_TORQUE_B] * wind_noise[row, col + j]
                for j in range(3):
                    sim_state[SS_AIR + j] = fl[F_MEAN + j] + gust[j]
            # airframe drag on the velocity relative to the air; turbulence moment (body) into world axes
            r0 = qvel[vadr] - sim_state[SS_AIR]
            r1 = qvel[vadr + 1] - sim_state[SS_AIR + 1]
            r2 = qvel[vadr + 2] - sim_state[SS_AIR + 2]
            k = -(fl[F_DRAG_QUAD] * math.sqrt(r0 * r0 + r1 * r1 + r2 * r2) + fl[F_DRAG_LIN])
            xfrc[0], xfrc[1], xfrc[2] = r0 * k, r1 * k, r2 * k
            if not ints[I_WIND_STILL]:
                for j in range(3):
                    xfrc[3 + j] = (xmat[3 * j] * torque[0] + xmat[3 * j + 1] * torque[1]) + xmat[3 * j + 2] * torque[2]
            _call_model_data(step1, m_ptr, d_ptr)
            phase = PHASE_CONTROL
            if check_contacts and _may_touch(qpos, qadr, geom_xpos, geom_xmat, ints[I_EGO_GEOM], cand, cand_plane,
                                             cand_reach, fl[F_GROUND_Z]):
                return 3 * tick + phase
            continue
        if phase == PHASE_CONTROL:
            if control:
                row = tick // div_c - nominal_first
                v0, v1, v2 = qvel[vadr], qvel[vadr + 1], qvel[vadr + 2]
                yaw_sp = math.nan
                if command[4] == 0.0 and ints[I_COMMANDED] == 0:
                    # scripted flight: v_nominal + K_pos·(p_nominal − p) (capped), the nominal yaw and its reference
                    # acceleration
                    c0, c1, c2 = _path_target(fl, nominal, row, qpos, qadr)
                    sim_state[SS_SETPOINT], sim_state[SS_SETPOINT + 1], sim_state[SS_SETPOINT + 2] = c0, c1, c2
                    yaw_rate, yaw_sp = nominal[row, 10], nominal[row, 9]
                    ff0, ff1, ff2 = nominal[row, 6], nominal[row, 7], nominal[row, 8]
                else:
                    ints[I_COMMANDED] = 1
                    if command[4] == 0.0:  # rejoin the mission path through the limiter (clipped to the envelope)
                        c0, c1, c2 = _path_target(fl, nominal, row, qpos, qadr)
                        h = math.hypot(c0, c1)
                        if h > fl[F_ENV_H]:
                            sc = fl[F_ENV_H] / h
                            c0, c1 = c0 * sc, c1 * sc
                        c2 = min(max(c2, -fl[F_ENV_DESCENT]), fl[F_ENV_CLIMB])
                        prev_yaw = cstate[S_YAW]
                        max_turn = fl[F_ENV_YAW] * dt
                        turn = min(max(wrap_pi(nominal[row, 9] - prev_yaw), -max_turn), max_turn)
                        yaw_sp, yaw_rate = prev_yaw + turn, turn / dt
                    else:
                        c0, c1, c2, yaw_rate = command[0], command[1], command[2], command[3]
                    p0, p1, p2 = sim_state[SS_SETPOINT], sim_state[SS_SETPOINT + 1], sim_state[SS_SETPOINT + 2]
                    d0, d1, d2 = c0 - p0, c1 - p1, c2 - p2
                    n = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                    max_dv = fl[F_ENV_ACCEL] * dt
                    if n > max_dv:
                        sc = max_dv / n
                        d0, d1, d2 = d0 * sc, d1 * sc, d2 * sc
                    c0, c1, c2 = p0 + d0, p1 + d1, p2 + d2
                    sim_state[SS_SETPOINT], sim_state[SS_SETPOINT + 1], sim_state[SS_SETPOINT + 2] = c0, c1, c2
                    ff0, ff1, ff2 = d0 / dt, d1 / dt, d2 / dt
                srow = tick // div_c - setpoint_first
                setpoints[srow, 0], setpoints[srow, 1], setpoints[srow, 2] = c0, c1, c2
                controller_update(cconsts, cstate, v0, v1, v2, q, w, c0, c1, c2, yaw_rate, yaw_sp, ff0, ff1, ff2,
                                  r_des, thrust)
                for j in range(4):
                    ctrl[ints[I_ACT + j]] = thrust[j]
            phase = PHASE_STEP2
            continue
        # PHASE_STEP2
        _call_model_data(step2, m_ptr, d_ptr)
        if ints[I_IMU_ON] and tick % div_i == 0:
            row = tick // div_i - imu_first
            imu_sample_into(imu_consts, imu_state, t_s, sensordata[gadr], sensordata[gadr + 1], sensordata[gadr + 2],
                            sensordata[aadr], sensordata[aadr + 1], sensordata[aadr + 2], imu_noise[row],
                            imu_out[row])
        tick += 1
        phase = PHASE_STEP1
    return 3 * tick + phase


@njit(cache=True, nogil=True, inline="always")
def _path_target(fl, nominal, row, qpos, qadr):  # pragma: no cover - numba
    """v_nominal + K_pos·(p_nominal − p), the correction capped at ``PATH_CORRECTION_LIMIT_MPS``."""
    g = fl[F_PATH_GAIN]
    e0 = g * (nominal[row, 0] - qpos[qadr])
    e1 = g * (nominal[row, 1] - qpos[qadr + 1])
    e2 = g * (nominal[row, 2] - qpos[qadr + 2])
    n = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    lim = fl[F_PATH_LIMIT]
    if n > lim:
        sc = lim / n
        e0, e1, e2 = e0 * sc, e1 * sc, e2 * sc
    return nominal[row, 3] + e0, nominal[row, 4] + e1, nominal[row, 5] + e2


@njit(cache=True, nogil=True, inline="always")
def wrap_pi(a):  # pragma: no cover - numba
    """Angle wrapped to [-π, π) (sim.controller.wrap_pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi
