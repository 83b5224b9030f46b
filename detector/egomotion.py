"""IMU-only ego-motion estimation: the background's image shift per camera frame from gyro and accelerometer.

The paper (section III.1) extracts dx, dy "using two extended Kalman filters" without giving them; ours:

* **EKF 1, tilt**: state [roll φ, pitch θ, gyro bias b_x, b_y] (rad, rad/s). Predict per IMU sample: the
  bias-corrected gyro through the ZYX Euler-rate kinematics (nonlinear in φ, θ, hence the Jacobian), process noise
  from the gyro's white-noise and bias random-walk densities. Update: the accelerometer as a gravity sensor,
  f = g·(-sin θ, sin φ cos θ, cos φ cos θ). A multirotor's accelerometer mostly reads thrust, along body z whatever
  the tilt, so it is a gravity sensor only when the vehicle is neither accelerating nor rotating: it is used when
  | |f| - g | < ``accel_gate_mps2`` and |ω| < ``accel_rate_gate_radps``, and with a large noise
  (``accel_gravity_sigma_mps2``, 5 m/s²), so that a sustained manoeuvre is not taken for gyro bias.
* **EKF 2, heading**: state [yaw ψ, gyro bias b_z]. Predict: ψ' = (sin φ ω_y + cos φ ω_z) / cos θ with EKF 1's
  tilt (the Jacobian couples ψ to b_z). No sensor sees heading, so only the zero-rate update below observes b_z.
* **Zero-rate update (ZARU)**, both EKFs: z = gyro, h(x) = bias, σ = ``zero_rate_sigma_radps``, on every sample
  while the gyro is still over the last ``zero_rate_window_s`` (0.25 s) of samples: on every axis the window's
  standard deviation is below ``zero_rate_std_factor`` (1.3) × the white noise of the configured density at the
  sample rate, and the window's mean is consistent with the bias estimate (within ``zero_rate_gate_radps`` and a
  chi-square test, 3 degrees of freedom at 1 %, on the filters' bias variance, the mean's noise and
  ``zero_rate_allowance_radps``, the true rate a vehicle holding its attitude keeps). Why a window and not a gate
  on each sample: a still gyro reads its bias plus white noise, while a vehicle jittering in turbulence crosses
  zero rate all the time; a per-sample gate takes that jitter for bias, the window's spread does not. Where the
  vehicle is at rest before the flight (the simulator's ``ego.imu.preflight_s``, a flight controller's gyro
  calibration at arming) the ZARU learns the turn-on bias there; in calm flight it keeps learning, in turbulence
  it holds what it has. The cost: a steady rotation slower than the gate, with no jitter at all, is taken for
  bias while it lasts.

Why the bias matters more than the per-frame error suggests: a GMM integrates the motion error over its memory
(about 1/α_w = 20 frames at the default α_w = 0.05, ``detector/params.py``), so a residual bias drifts the model
against the scene by its per-frame shift times that memory (the default 0.005 rad/s turn-on bias is about 0.08 px
per frame at 640×480 and 70° HFOV).

Per camera frame the camera's rotation between the two frame times is the trapezoidal integral of the
bias-corrected gyro between samples; the partial interval up to the frame time is integrated with the last rate
held and the rest of that interval when the next sample arrives, so no rotation is lost or counted twice when the
IMU and camera rates are not multiples or the time stamps are irregular. Projection, as the simulator's true
motion: the previous camera's principal ray, rotated into the current camera, lands at (u, v); dx = u - cx,
dy = v - cy (background moves by +dx; docs/algorithm.md). Translation is ignored: the background is far away.

Two implementations of the same equations:

* ``EgoMotionEstimator``: the filters' equations written out for these small matrices in one numba kernel per
  batch of samples (``add_imu_batch``; a camera frame's samples at once). This is the one to use.
* ``FilterpyEgoMotionEstimator``: the straightforward formulation, filterpy's ``ExtendedKalmanFilter`` per sample
  (its predict P = F P Fᵀ + Q, its update with K = P Hᵀ (H P Hᵀ + R)⁻¹ and the Joseph form
  P = (I - K H) P (I - K H)ᵀ + K R Kᵀ). It is the reference: tests/test_egomotion.py checks that both give the same
  estimates to float rounding, and ``uavtb bench`` times both (``egomotion_ms_per_frame``): filterpy's general
  matrix code costs far more per sample than these 4 × 4 filters' arithmetic.

Axes: body x forward, y left, z up (the IMU's); camera x right, y down, z optical axis (OpenCV).
"""

from __future__ import annotations

import abc
import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from numba import njit

from detector.types import CameraIntrinsics, FrameMotion, ImuSample

GRAVITY_MPS2 = 9.80665
_CHI2_3DOF_99 = 11.345  # the 99 % point of the chi-square distribution with 3 degrees of freedom
_MIN_COS_PITCH = 1e-3  # floor on cos θ in the heading rate (the Euler angles' singularity at θ = ±90°)
_ZARU_MIN_SAMPLES = 8  # a window of fewer samples says nothing about the gyro's spread

# Camera axes of a forward camera with no tilt, as rows in body coordinates: cam x = -body y, cam y = -body z,
# cam z = body x.
FORWARD_CAMERA_CAM_FROM_BODY = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class EgoMotionConfig:
    """Noise model and gates of the two EKFs. Defaults: a consumer MEMS IMU (scenarios' ImuConfig defaults)."""

    gyro_noise_density_radps_rthz: float = 1.7e-4
    gyro_bias_rw_radps2_rthz: float = 2.0e-5
    gyro_turn_on_bias_radps: float = 0.005
    # accelerometer as a gravity sensor: its white noise is tiny (2e-3 m/s²/√Hz) next to the vehicle's own
    # accelerations, which are what the measurement noise must cover
    accel_gravity_sigma_mps2: float = 5.0
    accel_gate_mps2: float = 0.3  # use the accelerometer only when | |f| - g | is below this ...
    accel_rate_gate_radps: float = 0.1  # ... and the vehicle is hardly rotating (see the module docstring)
    # zero-angular-rate update while the gyro is still (see the module docstring; gate None: off)
    zero_rate_gate_radps: float | None = 0.03  # |window mean - bias| below this, rad/s
    zero_rate_window_s: float = 0.25  # the window, s
    zero_rate_std_factor: float = 1.3  # per-axis std in the window below this × the white noise per sample
    zero_rate_allowance_radps: float = 0.002  # true rate a vehicle holding its attitude may keep, rad/s
    zero_rate_sigma_radps: float = 0.02  # the update's measurement noise, rad/s
    initial_tilt_sigma_rad: float = 0.1

    def __post_init__(self) -> None:
        for name in ("gyro_noise_density_radps_rthz", "gyro_bias_rw_radps2_rthz", "gyro_turn_on_bias_radps",
                     "accel_gravity_sigma_mps2", "accel_gate_mps2", "accel_rate_gate_radps", "zero_rate_sigma_radps",
                     "zero_rate_window_s", "zero_rate_std_factor", "zero_rate_allowance_radps",
                     "initial_tilt_sigma_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"EgoMotionConfig: {name}: expected a finite value > 0, found {v!r}")
        g = self.zero_rate_gate_radps
        if g is not None and not (math.isfinite(g) and g > 0):
            raise ValueError(f"EgoMotionConfig: zero_rate_gate_radps: expected None or a finite value > 0, found {g!r}")


def _so3_exp(phi: np.ndarray) -> np.ndarray:
    """Rotation matrix of the rotation vector ``phi`` (3,), rad (Rodrigues)."""
    theta = float(np.linalg.norm(phi))
    k = np.array([[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]])
    if theta < 1e-8:
        return np.eye(3) + k + 0.5 * k @ k
    return np.eye(3) + (math.sin(theta) / theta) * k + ((1.0 - math.cos(theta)) / theta**2) * (k @ k)


def motion_from_rotation(rotation_prev_from_cur_body: np.ndarray, intrinsics: CameraIntrinsics,
                         rotation_cam_from_body: np.ndarray) -> FrameMotion:
    """Image motion of the background for a body rotation between two frames.

    ``rotation_prev_from_cur_body`` (3, 3): the current body orientation in the previous body frame (the product
    of the gyro increments). In camera axes the rotation is R = R_cb ΔR R_cbᵀ (current camera → previous camera);
    ``FrameMotion.from_rotation`` gives the shift of the previous principal ray (dx, dy, pixels) and the per-pixel
    homography H = K R K⁻¹.
    """
    r_cb = rotation_cam_from_body
    return FrameMotion.from_rotation(r_cb @ rotation_prev_from_cur_body @ r_cb.T, intrinsics)


def _imu_arrays(samples: Sequence[ImuSample]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t_s (n,), gyro_radps (n, 3), accel_mps2 (n, 3)) float64, C-contiguous, of the samples; ValueError naming
    the first sample that is not finite or not of shape (3,)."""
    n = len(samples)
    try:
        t = np.array([s.t_s for s in samples], dtype=float).reshape(n)
        gyro = np.array([s.gyro_radps for s in samples], dtype=float).reshape(n, 3)
        acc = np.array([s.accel_mps2 for s in samples], dtype=float).reshape(n, 3)
        ok = bool(np.isfinite(t).all() and np.isfinite(gyro).all() and np.isfinite(acc).all())
    except (ValueError, TypeError):
        ok = False
    if not ok:
        for s in samples:
            g = np.asarray(s.gyro_radps, dtype=float).reshape(-1)
            a = np.asarray(s.accel_mps2, dtype=float).reshape(-1)
            if g.shape != (3,) or a.shape != (3,) or not (np.isfinite(g).all() and np.isfinite(a).all()
                                                          and math.isfinite(s.t_s)):
                raise ValueError(f"IMU sample at t_s={s.t_s!r}: expected finite t_s, gyro_radps (3,), accel_mps2 "
                                 f"(3,), found gyro {g.tolist()} accel {a.tolist()}")
    return t, gyro, acc


class _EstimatorBase(abc.ABC):
    """What both implementations share: input checks, initialisation, the frame clock and the projection. A
    subclass holds the filters: ``_start_filters``, ``_propagate`` (the samples after the first, with the frame
    integral), ``_tilt_state`` and ``_head_state``."""

    def __init__(self, intrinsics: CameraIntrinsics,
                 rotation_cam_from_body: np.ndarray = FORWARD_CAMERA_CAM_FROM_BODY,
                 config: EgoMotionConfig | None = None):
        r = np.asarray(rotation_cam_from_body, dtype=float)
        if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
            raise ValueError(f"rotation_cam_from_body: expected a 3x3 rotation matrix, found {r.tolist()}")
        self.intrinsics = intrinsics
        self.rotation_cam_from_body = r
        self.config = config or EgoMotionConfig()
        self.reset()

    def reset(self) -> None:
        """Forget every sample and frame: the filters restart from their priors."""
        self._initialised = False
        self._last_t: float | None = None  # end of the rotation integral so far (last sample or frame knot), s
        self._ekf_t: float | None = None  # time of the last sample the filters were propagated to, s
        self._last_rate = np.zeros(3)  # bias-corrected body rate at _last_t, rad/s
        self._rot = np.eye(3)  # body rotation since the last frame time: prev-frame body ← now
        self._frame_t: float | None = None
        self._n_samples = 0
        self._n_zaru = 0
        self._reset_filters()

    @property
    def gyro_bias_radps(self) -> np.ndarray:
        """Current gyro bias estimate (3,), rad/s, body frame."""
        xt, xh = self._tilt_state(), self._head_state()
        return np.array([xt[2], xt[3], xh[1]], dtype=float)

    @property
    def attitude_rad(self) -> tuple[float, float, float]:
        """Current (roll, pitch, yaw) estimate, rad (ZYX Euler angles of body in world)."""
        xt, xh = self._tilt_state(), self._head_state()
        return float(xt[0]), float(xt[1]), float(xh[0])

    @property
    def zero_rate_updates(self) -> int:
        """How many samples so far took the zero-rate update (the gyro was still over its window)."""
        return self._n_zaru

    # -- input ---------------------------------------------------------------------------------------------------
    def add_imu(self, sample: ImuSample) -> None:
        """Feed one IMU sample (time stamps strictly increasing). Raises ValueError on non-finite or out-of-order
        input."""
        self.add_imu_batch((sample,))

    def add_imu_batch(self, samples: Iterable[ImuSample]) -> None:
        """Feed IMU samples in time order (e.g. a camera frame's), the same as ``add_imu`` on each in turn. The
        batch is checked whole before any sample is used: ValueError on non-finite or out-of-order input."""
        samples = samples if isinstance(samples, Sequence) else list(samples)
        if len(samples) == 0:
            return
        t, gyro, acc = _imu_arrays(samples)
        last = self._ekf_t
        if (last is not None and not t[0] > last) or (t.size > 1 and not (t[1:] > t[:-1]).all()):
            prev = np.concatenate(([-math.inf if last is None else last], t[:-1]))
            i = int(np.flatnonzero(~(t > prev))[0])
            raise ValueError(f"IMU sample: expected t_s > {float(prev[i])} (increasing), found {float(t[i])}")
        if self._frame_t is not None and t[0] < self._frame_t:
            raise ValueError(f"IMU sample: expected t_s >= {self._frame_t} (the last frame time asked for), "
                             f"found {float(t[0])}")
        first = 0
        if not self._initialised:
            a = acc[0]
            # tilt from the first accelerometer reading (assumes the vehicle is not accelerating hard at start)
            roll, pitch = math.atan2(a[1], a[2]), math.atan2(-a[0], math.hypot(a[1], a[2]))
            self._start_filters(float(t[0]), gyro[0], roll, pitch)
            self._initialised = True
            self._last_t = self._ekf_t = float(t[0])
            self._last_rate = gyro[0] - self.gyro_bias_radps
            first = 1
        if t.size > first:
            self._propagate(t[first:], gyro[first:], acc[first:])
            self._last_t = self._ekf_t = float(t[-1])
        self._n_samples += t.size

    def motion_at_frame(self, t_s: float) -> FrameMotion:
        """The background shift between the previous frame time and ``t_s`` (pixels). The first call (or a call
        before any IMU sample) returns zero motion. Samples after ``t_s`` must not have been added yet."""
        t_s = float(t_s)
        if not math.isfinite(t_s):
            raise ValueError(f"motion_at_frame: expected a finite frame time, found {t_s!r}")
        if self._frame_t is not None and not t_s > self._frame_t:
            raise ValueError(f"motion_at_frame: expected t_s > {self._frame_t} (the previous frame), found {t_s}")
        first = self._frame_t is None
        self._frame_t = t_s
        if self._last_t is None:
            return FrameMotion(0.0, 0.0)
        if t_s < self._last_t - 1e-9:
            raise ValueError(f"motion_at_frame: expected IMU samples only up to the frame time {t_s}, found one "
                             f"at {self._last_t}")
        if t_s > self._last_t:
            # the partial interval up to the frame time with the last rate held; the sample that ends this
            # interval integrates the rest from this knot (linear from the held rate to its own)
            h = t_s - self._last_t
            _rotate_by_exp(self._rot, self._last_rate[0] * h, self._last_rate[1] * h, self._last_rate[2] * h)
            self._last_t = t_s
        rot, self._rot = self._rot, np.eye(3)
        if first:
            return FrameMotion(0.0, 0.0)
        return motion_from_rotation(rot, self.intrinsics, self.rotation_cam_from_body)

    # -- the filters (subclasses) --------------------------------------------------------------------------------
    @abc.abstractmethod
    def _reset_filters(self) -> None:
        """Both EKFs back to their priors."""

    @abc.abstractmethod
    def _start_filters(self, t_s: float, gyro: np.ndarray, roll_rad: float, pitch_rad: float) -> None:
        """Initialise the filters at the first sample (tilt from its accelerometer reading)."""

    @abc.abstractmethod
    def _propagate(self, t: np.ndarray, gyro: np.ndarray, acc: np.ndarray) -> None:
        """Run both EKFs over the samples ``t`` (n,), ``gyro`` and ``acc`` (n, 3) and integrate the rotation."""

    @abc.abstractmethod
    def _tilt_state(self) -> np.ndarray:
        """EKF 1's state (roll, pitch, b_x, b_y), (4,)."""

    @abc.abstractmethod
    def _head_state(self) -> np.ndarray:
        """EKF 2's state (yaw, b_z), (2,)."""


# ---------------------------------------------------------------------------------------------------------------
# The reference: filterpy's ExtendedKalmanFilter, one sample at a time
# ---------------------------------------------------------------------------------------------------------------
def _h_zaru_tilt(x):
    return np.array([[float(x.flat[2])], [float(x.flat[3])]])


def _h_zaru_tilt_jacobian(_x):
    return np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def _h_zaru_head(x):
    return np.array([[float(x.flat[1])]])


def _h_zaru_head_jacobian(_x):
    return np.array([[0.0, 1.0]])


def _f_tilt(x, u):
    """Tilt state after one gyro sample: x (4, 1), u = (gyro (3,), dt s, b_z rad/s)."""
    gyro, dt, bz = u
    phi, th = float(x.flat[0]), float(x.flat[1])
    wx, wy, wz = gyro[0] - float(x.flat[2]), gyro[1] - float(x.flat[3]), gyro[2] - bz
    out = np.array(x, dtype=float).reshape(4)
    out[0] += dt * (wx + math.tan(th) * (math.sin(phi) * wy + math.cos(phi) * wz))
    out[1] += dt * (math.cos(phi) * wy - math.sin(phi) * wz)
    return out.reshape(x.shape)


def _f_head(x, u):
    """Heading state after one gyro sample: x (2, 1), u = (gyro (3,), dt s, φ rad, θ rad, b_y rad/s)."""
    gyro, dt, phi, th, by = u
    wy, wz = gyro[1] - by, gyro[2] - float(x.flat[1])
    out = np.array(x, dtype=float).reshape(2)
    out[0] += dt * (math.sin(phi) * wy + math.cos(phi) * wz) / max(math.cos(th), _MIN_COS_PITCH)
    return out.reshape(x.shape)


def _tilt_jacobian(x, gyro, dt, bz) -> np.ndarray:
    """∂f_tilt/∂x (4, 4) at x."""
    phi, th = float(x.flat[0]), float(x.flat[1])
    wy, wz = gyro[1] - float(x.flat[3]), gyro[2] - bz
    s, c, t = math.sin(phi), math.cos(phi), math.tan(th)
    sec2 = 1.0 / math.cos(th) ** 2
    f = np.eye(4)
    f[0, 0] += dt * t * (c * wy - s * wz)
    f[0, 1] += dt * sec2 * (s * wy + c * wz)
    f[0, 2] = -dt
    f[0, 3] = -dt * t * s
    f[1, 0] += dt * (-s * wy - c * wz)
    f[1, 3] = -dt * c
    return f


def _h_accel(x) -> np.ndarray:
    """The accelerometer's gravity reading (3, 1), m/s², at tilt x."""
    phi, th = float(x.flat[0]), float(x.flat[1])
    g = GRAVITY_MPS2
    return np.array([[-g * math.sin(th)], [g * math.sin(phi) * math.cos(th)], [g * math.cos(phi) * math.cos(th)]])


def _h_accel_jacobian(x) -> np.ndarray:
    """∂h_accel/∂x (3, 4) at x."""
    phi, th = float(x.flat[0]), float(x.flat[1])
    g = GRAVITY_MPS2
    return np.array([
        [0.0, -g * math.cos(th), 0.0, 0.0],
        [g * math.cos(phi) * math.cos(th), -g * math.sin(phi) * math.sin(th), 0.0, 0.0],
        [-g * math.sin(phi) * math.cos(th), -g * math.cos(phi) * math.sin(th), 0.0, 0.0],
    ])


class _NonlinearEkf(ExtendedKalmanFilter):
    """filterpy's EKF with a nonlinear state propagation ``f(x, u)`` (filterpy's default is x = F x + B u)."""

    def __init__(self, dim_x: int, dim_z: int, f):
        super().__init__(dim_x, dim_z)
        self._f = f

    def predict_x(self, u=0):
        self.x = self._f(self.x, u)


class FilterpyEgoMotionEstimator(_EstimatorBase):
    """The two EKFs as filterpy ``ExtendedKalmanFilter`` objects, one sample at a time: the reference formulation
    of ``EgoMotionEstimator`` (same API, same estimates to float rounding, much slower; module docstring)."""

    def _reset_filters(self) -> None:
        c = self.config
        self._tilt = _NonlinearEkf(4, 3, _f_tilt)
        self._tilt.P = np.diag([c.initial_tilt_sigma_rad**2] * 2 + [c.gyro_turn_on_bias_radps**2] * 2)
        self._tilt.R = np.eye(3) * c.accel_gravity_sigma_mps2**2
        self._head = _NonlinearEkf(2, 1, _f_head)
        self._head.P = np.diag([math.pi**2, c.gyro_turn_on_bias_radps**2])
        self._head.R = np.array([[c.zero_rate_sigma_radps**2]])
        self._window: deque[tuple[float, np.ndarray]] = deque()  # (t_s, gyro) of the zero-rate window

    def _tilt_state(self) -> np.ndarray:
        return np.asarray(self._tilt.x, dtype=float).reshape(4)

    def _head_state(self) -> np.ndarray:
        return np.asarray(self._head.x, dtype=float).reshape(2)

    def _start_filters(self, t_s, gyro, roll_rad, pitch_rad) -> None:
        self._tilt.x = np.array([[roll_rad], [pitch_rad], [0.0], [0.0]])
        self._head.x = np.array([[0.0], [0.0]])
        self._window.append((t_s, gyro.copy()))

    def _propagate(self, t, gyro, acc) -> None:
        for i in range(t.size):
            self._step(float(t[i]), gyro[i], acc[i])

    def _step(self, t: float, gyro: np.ndarray, acc: np.ndarray) -> None:
        c = self.config
        bias = self.gyro_bias_radps
        rate = gyro - bias
        # the frame integral first (with the bias known before this sample), then the filters
        self._rot = self._rot @ _so3_exp(0.5 * (self._last_rate + rate) * (t - self._last_t))
        dt = t - self._ekf_t
        phi, th = float(self._tilt.x.flat[0]), float(self._tilt.x.flat[1])
        q_rate = c.gyro_noise_density_radps_rthz**2 * dt
        q_bias = c.gyro_bias_rw_radps2_rthz**2 * dt
        self._tilt.F = _tilt_jacobian(self._tilt.x, gyro, dt, bias[2])
        self._tilt.Q = np.diag([q_rate, q_rate, q_bias, q_bias])
        self._tilt.predict(u=(gyro, dt, bias[2]))
        self._head.F = np.array([[1.0, -dt * math.cos(phi) / max(math.cos(th), _MIN_COS_PITCH)], [0.0, 1.0]])
        self._head.Q = np.diag([q_rate, q_bias])
        self._head.predict(u=(gyro, dt, phi, th, bias[1]))
        if (abs(float(np.linalg.norm(acc)) - GRAVITY_MPS2) < c.accel_gate_mps2
                and float(np.linalg.norm(rate)) < c.accel_rate_gate_radps):
            self._tilt.update(acc.reshape(3, 1), _h_accel_jacobian, _h_accel)
        if c.zero_rate_gate_radps is not None and self._gyro_is_still(t, gyro):
            # zero-angular-rate update: while the vehicle is not rotating, the gyro reads its bias
            r_zaru = np.eye(2) * c.zero_rate_sigma_radps**2
            self._tilt.update(gyro[:2].reshape(2, 1), _h_zaru_tilt_jacobian, _h_zaru_tilt, R=r_zaru)
            self._head.update(np.array([[gyro[2]]]), _h_zaru_head_jacobian, _h_zaru_head)
            self._n_zaru += 1
        self._last_t = self._ekf_t = t
        self._last_rate = gyro - self.gyro_bias_radps

    def _gyro_is_still(self, t: float, gyro: np.ndarray) -> bool:
        """Add the sample to the zero-rate window and test it (module docstring): a full window whose per-axis
        std is within the white noise and whose mean is consistent with the bias estimate."""
        c = self.config
        win = self._window
        win.append((t, gyro.copy()))
        while t - win[0][0] > c.zero_rate_window_s + 1e-9:
            win.popleft()
        span = t - win[0][0]
        if len(win) < _ZARU_MIN_SAMPLES or span < c.zero_rate_window_s * (1.0 - 1.0 / len(win)) - 1e-9:
            return False
        g = np.array([x for _, x in win])
        white_var = c.gyro_noise_density_radps_rthz**2 * (len(win) - 1) / span  # per sample, (rad/s)²
        if float(g.var(axis=0).max()) > c.zero_rate_std_factor**2 * white_var:
            return False
        # the window's mean against the bias estimate: within the gate, and consistent with the filters' own
        # bias uncertainty plus the mean's noise and the true rate a still vehicle may keep
        innov = g.mean(axis=0) - self.gyro_bias_radps
        if float(np.linalg.norm(innov)) >= c.zero_rate_gate_radps:
            return False
        p_bias = np.array([self._tilt.P[2, 2], self._tilt.P[3, 3], self._head.P[1, 1]])
        s = p_bias + white_var / len(win) + c.zero_rate_allowance_radps**2
        return float(np.sum(innov**2 / s)) < _CHI2_3DOF_99


# ---------------------------------------------------------------------------------------------------------------
# The fast path: the same equations for a batch of samples in one numba kernel
# ---------------------------------------------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _inverse_small(a):
    """The inverse of an innovation covariance ``a`` (m, m), m = 1, 2 or 3 (symmetric positive definite): the
    adjugate over the determinant (cheaper at these sizes than calling LAPACK, and as exact)."""
    m = a.shape[0]
    inv = np.empty((m, m))
    if m == 1:
        inv[0, 0] = 1.0 / a[0, 0]
    elif m == 2:
        det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
        inv[0, 0], inv[0, 1] = a[1, 1] / det, -a[0, 1] / det
        inv[1, 0], inv[1, 1] = -a[1, 0] / det, a[0, 0] / det
    else:
        c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
        c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
        c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
        det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
        inv[0, 0] = c00 / det
        inv[1, 0] = c01 / det
        inv[2, 0] = c02 / det
        inv[0, 1] = (a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]) / det
        inv[1, 1] = (a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]) / det
        inv[2, 1] = (a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]) / det
        inv[0, 2] = (a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]) / det
        inv[1, 2] = (a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]) / det
        inv[2, 2] = (a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]) / det
    return inv


@njit(cache=True, nogil=True)
def _matmul(a, b, b_transposed=False):
    """a @ b (or a @ b.T) for small matrices: a (n, k), b (k, m) (or (m, k)), summed over k in index order."""
    n, kk = a.shape[0], a.shape[1]
    m = b.shape[0] if b_transposed else b.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(kk):
                acc += a[i, k] * (b[j, k] if b_transposed else b[k, j])
            out[i, j] = acc
    return out


@njit(cache=True, nogil=True)
def _ekf_update(x, p, h, y, r):
    """filterpy's ``ExtendedKalmanFilter.update`` in place: x (n,), p (n, n), h (m, n) the measurement Jacobian,
    y (m,) the innovation z - h(x), r (m, m). K = P Hᵀ S⁻¹ with S = H P Hᵀ + R; x += K y;
    P = (I - K H) P (I - K H)ᵀ + K R Kᵀ."""
    n, m = x.shape[0], y.shape[0]
    pht = _matmul(p, h, True)
    s = r + _matmul(h, pht)
    gain = _matmul(pht, _inverse_small(s))
    for i in range(n):
        acc = 0.0
        for j in range(m):
            acc += gain[i, j] * y[j]
        x[i] += acc
    ikh = np.eye(n) - _matmul(gain, h)
    joseph = _matmul(_matmul(ikh, p), ikh, True)  # (I - K H) P (I - K H)ᵀ
    noise = _matmul(_matmul(gain, r), gain, True)  # K R Kᵀ
    for i in range(n):
        for j in range(n):
            p[i, j] = joseph[i, j] + noise[i, j]


@njit(cache=True, nogil=True)
def _predict_cov(p, f, q_diag):
    """P = F P Fᵀ + diag(q) in place: p, f (n, n), q_diag (n,)."""
    fpf = _matmul(_matmul(f, p), f, True)
    for i in range(p.shape[0]):
        for j in range(p.shape[1]):
            p[i, j] = fpf[i, j] + (q_diag[i] if i == j else 0.0)


@njit(cache=True, nogil=True)
def _rotate_by_exp(rot, px, py, pz):
    """rot = rot · exp([p]×) in place (Rodrigues, as ``_so3_exp``): rot (3, 3), p the rotation vector, rad."""
    theta = math.sqrt(px * px + py * py + pz * pz)
    if theta < 1e-8:
        a, b = 1.0, 0.5
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta**2
    k = np.zeros((3, 3))
    k[0, 1], k[0, 2], k[1, 0], k[1, 2], k[2, 0], k[2, 1] = -pz, py, pz, -px, -py, px
    e = np.eye(3)
    for i in range(3):
        for j in range(3):
            e[i, j] += a * k[i, j] + b * (k[i, 0] * k[0, j] + k[i, 1] * k[1, j] + k[i, 2] * k[2, j])
    out = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = rot[i, 0] * e[0, j] + rot[i, 1] * e[1, j] + rot[i, 2] * e[2, j]
    for i in range(3):
        for j in range(3):
            rot[i, j] = out[i, j]


@njit(cache=True, nogil=True)
def _window_is_still(win_t, win_g, xt, pt, xh, ph, noise_density, gate, window_s, std_factor, allowance):
    """``FilterpyEgoMotionEstimator._gyro_is_still`` on the window's samples win_t (k,), win_g (k, 3) (the new
    sample included) and the filters' state."""
    count = win_t.shape[0]
    span = win_t[count - 1] - win_t[0]
    if count < _ZARU_MIN_SAMPLES or span < window_s * (1.0 - 1.0 / count) - 1e-9:
        return False
    white_var = noise_density * noise_density * (count - 1) / span
    mean = np.zeros(3)
    for k in range(count):
        for a in range(3):
            mean[a] += win_g[k, a]
    var_max = 0.0
    for a in range(3):
        mean[a] /= count
        ss = 0.0
        for k in range(count):
            d = win_g[k, a] - mean[a]
            ss += d * d
        var_max = max(var_max, ss / count)
    if var_max > std_factor * std_factor * white_var:
        return False
    i0, i1, i2 = mean[0] - xt[2], mean[1] - xt[3], mean[2] - xh[1]
    if math.sqrt(i0 * i0 + i1 * i1 + i2 * i2) >= gate:
        return False
    extra = white_var / count + allowance * allowance
    chi2 = i0 * i0 / (pt[2, 2] + extra) + i1 * i1 / (pt[3, 3] + extra) + i2 * i2 / (ph[1, 1] + extra)
    return chi2 < _CHI2_3DOF_99


@njit(cache=True, nogil=True)
def _propagate_kernel(t, gyro, acc, xt, pt, xh, ph, rot, last_rate, last_t, ekf_t, win_t, win_g, win_se,
                      noise_density, bias_rw, accel_var, accel_gate, accel_rate_gate, zaru_on, zaru_gate,
                      zaru_window_s, zaru_std_factor, zaru_allowance, zaru_var):
    """``FilterpyEgoMotionEstimator._step`` for samples t (n,), gyro (n, 3), acc (n, 3), on the filters' state in
    place: tilt x (4,), P (4, 4); heading x (2,), P (2, 2); the frame integral rot (3, 3) and last_rate (3,)
    from last_t; the zero-rate window, samples start .. start + count - 1 of the buffers win_t (cap,),
    win_g (cap, 3), win_se = [start, count] (cap > count + n). Returns the number of zero-rate updates."""
    cap = win_t.shape[0]
    h_zt = np.zeros((2, 4))
    h_zt[0, 2] = 1.0
    h_zt[1, 3] = 1.0
    h_zh = np.zeros((1, 2))
    h_zh[0, 1] = 1.0
    r_accel = np.eye(3) * accel_var
    r_zt = np.eye(2) * zaru_var
    r_zh = np.eye(1) * zaru_var
    f_tilt = np.eye(4)
    f_head = np.eye(2)
    q_tilt = np.zeros(4)
    q_head = np.zeros(2)
    h_acc = np.zeros((3, 4))
    y3 = np.zeros(3)
    y2 = np.zeros(2)
    y1 = np.zeros(1)
    n_zaru = 0
    for i in range(t.shape[0]):
        ti = t[i]
        gx, gy, gz = gyro[i, 0], gyro[i, 1], gyro[i, 2]
        bx, by, bz = xt[2], xt[3], xh[1]
        rx, ry, rz = gx - bx, gy - by, gz - bz
        # the frame integral first (with the bias known before this sample), then the filters
        h = ti - last_t
        _rotate_by_exp(rot, 0.5 * (last_rate[0] + rx) * h, 0.5 * (last_rate[1] + ry) * h,
                       0.5 * (last_rate[2] + rz) * h)
        dt = ti - ekf_t
        phi, th = xt[0], xt[1]
        sp, cp, tt = math.sin(phi), math.cos(phi), math.tan(th)
        q_rate = noise_density * noise_density * dt
        q_bias = bias_rw * bias_rw * dt
        # tilt predict: F at the prior, then x = f(x, u)
        sec2 = 1.0 / math.cos(th) ** 2
        f_tilt[:, :] = 0.0
        for k in range(4):
            f_tilt[k, k] = 1.0
        f_tilt[0, 0] += dt * tt * (cp * ry - sp * rz)
        f_tilt[0, 1] += dt * sec2 * (sp * ry + cp * rz)
        f_tilt[0, 2] = -dt
        f_tilt[0, 3] = -dt * tt * sp
        f_tilt[1, 0] += dt * (-sp * ry - cp * rz)
        f_tilt[1, 3] = -dt * cp
        xt[0] += dt * (rx + tt * (sp * ry + cp * rz))
        xt[1] += dt * (cp * ry - sp * rz)
        q_tilt[0] = q_rate
        q_tilt[1] = q_rate
        q_tilt[2] = q_bias
        q_tilt[3] = q_bias
        _predict_cov(pt, f_tilt, q_tilt)
        # heading predict with the tilt before this sample
        cth = max(math.cos(th), _MIN_COS_PITCH)
        xh[0] += dt * (sp * ry + cp * rz) / cth
        f_head[0, 1] = -dt * cp / cth
        q_head[0] = q_rate
        q_head[1] = q_bias
        _predict_cov(ph, f_head, q_head)
        ax, ay, az = acc[i, 0], acc[i, 1], acc[i, 2]
        if (abs(math.sqrt(ax * ax + ay * ay + az * az) - GRAVITY_MPS2) < accel_gate
                and math.sqrt(rx * rx + ry * ry + rz * rz) < accel_rate_gate):
            g = GRAVITY_MPS2
            s1, c1, s2, c2 = math.sin(xt[0]), math.cos(xt[0]), math.sin(xt[1]), math.cos(xt[1])
            h_acc[0, 1] = -g * c2
            h_acc[1, 0] = g * c1 * c2
            h_acc[1, 1] = -g * s1 * s2
            h_acc[2, 0] = -g * s1 * c2
            h_acc[2, 1] = -g * c1 * s2
            y3[0] = ax + g * s2
            y3[1] = ay - g * s1 * c2
            y3[2] = az - g * c1 * c2
            _ekf_update(xt, pt, h_acc, y3, r_accel)
        if zaru_on:
            # the window: append (moving the live part to the front when the buffer's end is reached), then
            # drop what is older than the window
            start, count = win_se[0], win_se[1]
            if start + count == cap:
                win_t[:count] = win_t[start:start + count].copy()
                win_g[:count] = win_g[start:start + count].copy()
                start = 0
            j = start + count
            win_t[j] = ti
            win_g[j, 0], win_g[j, 1], win_g[j, 2] = gx, gy, gz
            count += 1
            while ti - win_t[start] > zaru_window_s + 1e-9:
                start += 1
                count -= 1
            win_se[0], win_se[1] = start, count
            still = _window_is_still(win_t[start:start + count], win_g[start:start + count], xt, pt, xh, ph,
                                     noise_density, zaru_gate, zaru_window_s, zaru_std_factor, zaru_allowance)
            if still:
                y2[0] = gx - xt[2]
                y2[1] = gy - xt[3]
                _ekf_update(xt, pt, h_zt, y2, r_zt)
                y1[0] = gz - xh[1]
                _ekf_update(xh, ph, h_zh, y1, r_zh)
                n_zaru += 1
        last_t = ti
        ekf_t = ti
        last_rate[0], last_rate[1], last_rate[2] = gx - xt[2], gy - xt[3], gz - xh[1]
    return n_zaru


class EgoMotionEstimator(_EstimatorBase):
    """Two EKFs on the IMU stream → FrameMotion per camera frame (module docstring).

    Use: ``add_imu_batch(samples)`` with each camera frame's IMU samples (or ``add_imu(sample)`` for each) in time
    order, and ``motion_at_frame(t_s)`` once per camera frame after the samples with t <= t_s were added (the first
    call returns zero motion and starts the frame clock). ``rotation_cam_from_body`` (3, 3): camera axes (OpenCV)
    as rows in body coordinates (x fwd, y left, z up); for a forward camera with no tilt
    ``FORWARD_CAMERA_CAM_FROM_BODY``. The filters run in a numba kernel over each batch: the equations of
    ``FilterpyEgoMotionEstimator``, written out for these matrix sizes. A batch costs one call into the kernel,
    so feeding a frame's samples at once is cheaper than one ``add_imu`` each (same estimates).
    """

    def _reset_filters(self) -> None:
        c = self.config
        self._xt = np.zeros(4)  # tilt: roll, pitch (rad), b_x, b_y (rad/s)
        self._pt = np.diag([c.initial_tilt_sigma_rad**2] * 2 + [c.gyro_turn_on_bias_radps**2] * 2)
        self._xh = np.zeros(2)  # heading: yaw (rad), b_z (rad/s)
        self._ph = np.diag([math.pi**2, c.gyro_turn_on_bias_radps**2])
        # the zero-rate window (t_s, gyro): rows start .. start + count - 1 of the buffers, [start, count]; the
        # buffers grow as the sample rate needs
        self._win_t = np.zeros(256)
        self._win_g = np.zeros((256, 3))
        self._win_se = np.zeros(2, dtype=np.int64)

    def _tilt_state(self) -> np.ndarray:
        return self._xt

    def _head_state(self) -> np.ndarray:
        return self._xh

    def _start_filters(self, t_s, gyro, roll_rad, pitch_rad) -> None:
        self._xt[:] = (roll_rad, pitch_rad, 0.0, 0.0)
        self._xh[:] = 0.0
        self._win_t[0] = t_s
        self._win_g[0] = gyro
        self._win_se[:] = (0, 1)

    def _propagate(self, t, gyro, acc) -> None:
        c = self.config
        start, count = int(self._win_se[0]), int(self._win_se[1])
        cap = self._win_t.size
        if count + t.size >= cap:  # the window may keep every new sample: move it into larger buffers
            new_cap = max(2 * cap, count + t.size + 1)
            win_t, win_g = np.zeros(new_cap), np.zeros((new_cap, 3))
            win_t[:count], win_g[:count] = self._win_t[start:start + count], self._win_g[start:start + count]
            self._win_t, self._win_g = win_t, win_g
            self._win_se[:] = (0, count)
        gate = c.zero_rate_gate_radps
        self._n_zaru += _propagate_kernel(
            t, gyro, acc,
            self._xt, self._pt, self._xh, self._ph, self._rot, self._last_rate, self._last_t, self._ekf_t,
            self._win_t, self._win_g, self._win_se,
            c.gyro_noise_density_radps_rthz, c.gyro_bias_rw_radps2_rthz, c.accel_gravity_sigma_mps2**2,
            c.accel_gate_mps2, c.accel_rate_gate_radps, gate is not None, 0.0 if gate is None else gate,
            c.zero_rate_window_s, c.zero_rate_std_factor, c.zero_rate_allowance_radps, c.zero_rate_sigma_radps**2)


def estimate_motions(frames: Iterable[tuple[float, Sequence[ImuSample]]], intrinsics: CameraIntrinsics,
                     rotation_cam_from_body: np.ndarray = FORWARD_CAMERA_CAM_FROM_BODY,
                     config: EgoMotionConfig | None = None) -> list[FrameMotion]:
    """FrameMotion per frame from (frame t_s, IMU samples since the previous frame) pairs; the first is zero."""
    est = EgoMotionEstimator(intrinsics, rotation_cam_from_body, config)
    out = []
    for t_s, imu in frames:
        est.add_imu_batch(imu)
        out.append(est.motion_at_frame(t_s))
    return out


def estimate_recording_motions(recording, config: EgoMotionConfig | None = None) -> list[FrameMotion]:
    """FrameMotion per frame of a ``detector.recording.Recording`` from its IMU log only (never ground truth)."""
    rot_cam_from_body = np.asarray(recording.rotation_body_from_cam, dtype=float).T
    pairs = ((float(recording.frame_times_s[i]), recording.imu_between(i)) for i in range(recording.n_frames))
    return estimate_motions(list(pairs), recording.intrinsics, rot_cam_from_body, config)
