"""IMU-only ego-motion estimation: the background's image shift per camera frame from gyro and accelerometer.

The paper (section III.1) extracts dx, dy "using two extended Kalman filters" without giving them; ours:

* EKF 1, tilt (filterpy ``ExtendedKalmanFilter``, state [roll φ, pitch θ, gyro bias b_x, b_y], rad and rad/s):
  propagated per IMU sample by the bias-corrected gyro through the ZYX Euler-rate kinematics (nonlinear in φ, θ:
  the EKF's Jacobian), corrected by the accelerometer's gravity direction f = g·(-sin θ, sin φ cos θ, cos φ cos θ).
  A multirotor's accelerometer mostly measures thrust, along body z whatever the tilt, so it is a gravity sensor
  only when the vehicle is neither accelerating nor rotating: it is used when | |f| - g | < ``accel_gate_mps2`` and
  |ω| < ``accel_rate_gate_radps``, with a large noise (``accel_gravity_sigma_mps2`` = 5 m/s²). Trusting it more
  made the filter take a sustained pitch manoeuvre for gyro bias (measured: 0.96 px RMS dy on
  accel_pitch_head_on with σ = 0.5 m/s² and no rate gate, 0.05 px with these settings, 0.03 px with the ZARU).
* EKF 2, heading (state [yaw ψ, gyro bias b_z]): propagated by ψ' = (sin φ ω_y + cos φ ω_z) / cos θ with EKF 1's
  tilt (its Jacobian couples ψ to b_z). No sensor sees heading, so b_z is invisible to gravity.
* Both EKFs take a zero-angular-rate update (ZARU), b = gyro with σ = 0.02 rad/s per sample, while the gyro is
  still: over the last ``zero_rate_window_s`` (0.25 s) of samples its standard deviation on every axis stays below
  ``zero_rate_std_factor`` (1.3) × the white noise of the configured density at the sample rate (5 σ of that
  std's estimate over 125 samples), and the window's mean is consistent with the bias estimate: within
  ``zero_rate_gate_radps`` (0.03 rad/s, above any plausible turn-on bias) and within a chi-square test on the
  filters' bias covariance, the mean's noise and ``zero_rate_allowance_radps`` (0.002 rad/s of true rate a vehicle
  holding its attitude keeps). A still gyro reads its bias plus white noise; a vehicle jittering in turbulence does
  not, though its rate crosses zero all the time. The earlier per-sample gate, |gyro - bias| < 0.03 rad/s, fired on
  35 % of the samples of a turbulent flight (rate 0.05 rad/s RMS) and took the jitter for bias: 0.27 px per frame
  of dy error, 64 px summed over 8 s of crossing_uav in turbulence. A 0.1 s window with a 2 × std bound still took
  slow jitter for stillness (38 px summed); this test does not fire in that flight (13 px summed, the uncorrected
  turn-on bias, the same as with no ZARU), and still air keeps its 0.2–0.5 px. Where the vehicle is at rest before
  the flight (the simulator's ``ego.imu.preflight_s``, a flight controller's calibration at arming) the filter
  learns the turn-on bias there: then 0.6–1.3 px summed over the turbulent 8 s. In calm flight it keeps learning;
  in turbulence it holds what it has. The cost: a steady rotation slower than the gate, with no jitter at all, is
  taken for bias while it lasts.
  This is what matters for the detector: a GMM integrates the motion error over its memory (~1/α_w = 50 frames),
  so a residual bias of 0.005 rad/s (the turn-on bias) drifts the model 2–4 px against the scene even though the
  per-frame error is only 0.04–0.08 px. Measured on the library exports: drift over 8 s from 4–13 px without the
  ZARU to 0.1–1.3 px with it (in still air, without a pre-flight segment).

Per camera frame the camera's rotation between the two frame times comes from integrating the bias-corrected
gyro (trapezoidal between samples; the last partial interval up to the frame time with the last rate held, and the
rest of that interval integrated when the next sample arrives, so no rotation is lost or counted twice when the IMU
and camera rates are not multiples or the time stamps are irregular). Projection, as the simulator's true motion:
the previous camera's principal ray, rotated into the current camera, lands at (u, v); dx = u - cx, dy = v - cy
(background moves by +dx; docs/algorithm.md). Translation is ignored: the background is far away.

Axes: body x forward, y left, z up (the IMU's); camera x right, y down, z optical axis (OpenCV).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from detector.types import CameraIntrinsics, FrameMotion, ImuSample

GRAVITY_MPS2 = 9.80665
_CHI2_3DOF_99 = 11.345  # the 99 % point of the chi-square distribution with 3 degrees of freedom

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
    # zero-angular-rate update of all three biases while |gyro - bias| is below this (None: off)
    # zero-angular-rate update while the gyro is still (see the module docstring; gate None: off)
    zero_rate_gate_radps: float | None = 0.03  # |window mean - bias| below this, rad/s
    zero_rate_window_s: float = 0.25  # the window, s
    zero_rate_std_factor: float = 1.3  # per-axis std in the window below this × the white noise per sample
    zero_rate_allowance_radps: float = 0.002  # true rate a vehicle holding its attitude may keep, rad/s
    zero_rate_sigma_radps: float = 0.02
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


def _h_zaru_tilt(x):
    return np.array([[float(x.flat[2])], [float(x.flat[3])]])


def _h_zaru_tilt_jacobian(_x):
    return np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def _h_zaru_head(x):
    return np.array([[float(x.flat[1])]])


def _h_zaru_head_jacobian(_x):
    return np.array([[0.0, 1.0]])


class _NonlinearEkf(ExtendedKalmanFilter):
    """filterpy's EKF with a nonlinear state propagation ``f(x, u)`` (filterpy's default is x = F x + B u)."""

    def __init__(self, dim_x: int, dim_z: int, f):
        super().__init__(dim_x, dim_z)
        self._f = f

    def predict_x(self, u=0):
        self.x = self._f(self.x, u)


class EgoMotionEstimator:
    """Two EKFs on the IMU stream → FrameMotion per camera frame.

    Use: ``add_imu(sample)`` for every IMU sample in time order, and ``motion_at_frame(t_s)`` once per camera frame
    after the samples with t <= t_s were added (the first call returns zero motion and starts the frame clock).
    ``rotation_cam_from_body`` (3, 3): camera axes (OpenCV) as rows in body coordinates (x fwd, y left, z up);
    for a forward camera with no tilt ``FORWARD_CAMERA_CAM_FROM_BODY``.
    """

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

    # -- state ---------------------------------------------------------------------------------------------------
    def reset(self) -> None:
        c = self.config
        self._tilt = _NonlinearEkf(4, 3, self._f_tilt)
        self._tilt.P = np.diag([c.initial_tilt_sigma_rad**2] * 2 + [c.gyro_turn_on_bias_radps**2] * 2)
        self._tilt.R = np.eye(3) * c.accel_gravity_sigma_mps2**2
        self._head = _NonlinearEkf(2, 1, self._f_head)
        self._head.P = np.diag([math.pi**2, c.gyro_turn_on_bias_radps**2])
        self._head.R = np.array([[c.zero_rate_sigma_radps**2]])
        self._initialised = False
        self._last_t: float | None = None  # end of the rotation integral so far (last sample or frame knot), s
        self._ekf_t: float | None = None  # time of the last sample the filters were propagated to, s
        self._last_rate = np.zeros(3)  # bias-corrected body rate at _last_t, rad/s
        self._rot = np.eye(3)  # body rotation since the last frame time: prev-frame body ← now
        self._frame_t: float | None = None
        self._n_samples = 0
        self._window: deque[tuple[float, np.ndarray]] = deque()  # (t_s, gyro) of the zero-rate window

    @property
    def gyro_bias_radps(self) -> np.ndarray:
        """Current gyro bias estimate (3,), rad/s, body frame."""
        return np.array([self._tilt.x.flat[2], self._tilt.x.flat[3], self._head.x.flat[1]], dtype=float).reshape(3)

    @property
    def attitude_rad(self) -> tuple[float, float, float]:
        """Current (roll, pitch, yaw) estimate, rad (ZYX Euler angles of body in world)."""
        return float(self._tilt.x.flat[0]), float(self._tilt.x.flat[1]), float(self._head.x.flat[0])

    # -- EKF models ----------------------------------------------------------------------------------------------
    @staticmethod
    def _f_tilt(x, u):
        gyro, dt, bz = u
        phi, th = float(x.flat[0]), float(x.flat[1])
        wx, wy, wz = gyro[0] - float(x.flat[2]), gyro[1] - float(x.flat[3]), gyro[2] - bz
        dphi = wx + math.tan(th) * (math.sin(phi) * wy + math.cos(phi) * wz)
        dth = math.cos(phi) * wy - math.sin(phi) * wz
        out = np.array(x, dtype=float).reshape(4)
        out[0] += dt * dphi
        out[1] += dt * dth
        return out.reshape(x.shape)

    @staticmethod
    def _f_head(x, u):
        gyro, dt, phi, th, by = u
        wy, wz = gyro[1] - by, gyro[2] - float(x.flat[1])
        out = np.array(x, dtype=float).reshape(2)
        out[0] += dt * (math.sin(phi) * wy + math.cos(phi) * wz) / max(math.cos(th), 1e-3)
        return out.reshape(x.shape)

    @staticmethod
    def _tilt_jacobian(x, gyro, dt, bz) -> np.ndarray:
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

    @staticmethod
    def _h_accel(x) -> np.ndarray:
        phi, th = float(x.flat[0]), float(x.flat[1])
        g = GRAVITY_MPS2
        return np.array([[-g * math.sin(th)], [g * math.sin(phi) * math.cos(th)], [g * math.cos(phi) * math.cos(th)]])

    @staticmethod
    def _h_accel_jacobian(x) -> np.ndarray:
        phi, th = float(x.flat[0]), float(x.flat[1])
        g = GRAVITY_MPS2
        return np.array([
            [0.0, -g * math.cos(th), 0.0, 0.0],
            [g * math.cos(phi) * math.cos(th), -g * math.sin(phi) * math.sin(th), 0.0, 0.0],
            [-g * math.sin(phi) * math.cos(th), -g * math.cos(phi) * math.sin(th), 0.0, 0.0],
        ])

    # -- input ---------------------------------------------------------------------------------------------------
    def add_imu(self, sample: ImuSample) -> None:
        """Feed one IMU sample (time stamps strictly increasing). Raises ValueError on non-finite or out-of-order
        input."""
        t = float(sample.t_s)
        gyro = np.asarray(sample.gyro_radps, dtype=float).reshape(-1)
        acc = np.asarray(sample.accel_mps2, dtype=float).reshape(-1)
        if gyro.shape != (3,) or acc.shape != (3,) or not (np.all(np.isfinite(gyro)) and np.all(np.isfinite(acc))
                                                          and math.isfinite(t)):
            raise ValueError(f"IMU sample at t_s={t!r}: expected finite t_s, gyro_radps (3,), accel_mps2 (3,), "
                             f"found gyro {gyro.tolist()} accel {acc.tolist()}")
        if self._ekf_t is not None and not t > self._ekf_t:
            raise ValueError(f"IMU sample: expected t_s > {self._ekf_t} (increasing), found {t}")
        if self._frame_t is not None and t < self._frame_t:
            raise ValueError(f"IMU sample: expected t_s >= {self._frame_t} (the last frame time asked for), found {t}")
        c = self.config
        if not self._initialised:
            # tilt from the first accelerometer reading (assumes the vehicle is not accelerating hard at start)
            self._tilt.x = np.array([[math.atan2(acc[1], acc[2])], [math.atan2(-acc[0], math.hypot(acc[1], acc[2]))],
                                     [0.0], [0.0]])
            self._head.x = np.array([[0.0], [0.0]])
            self._initialised = True
            self._last_t = self._ekf_t = t
            self._last_rate = gyro - self.gyro_bias_radps
            self._n_samples = 1
            self._window.append((t, gyro))
            return
        bias = self.gyro_bias_radps
        rate = gyro - bias
        # the frame integral first (with the bias known before this sample), then the filters
        self._rot = self._rot @ _so3_exp(0.5 * (self._last_rate + rate) * (t - self._last_t))
        dt = t - self._ekf_t
        phi, th = float(self._tilt.x.flat[0]), float(self._tilt.x.flat[1])
        q_rate = c.gyro_noise_density_radps_rthz**2 * dt
        q_bias = c.gyro_bias_rw_radps2_rthz**2 * dt
        self._tilt.F = self._tilt_jacobian(self._tilt.x, gyro, dt, bias[2])
        self._tilt.Q = np.diag([q_rate, q_rate, q_bias, q_bias])
        self._tilt.predict(u=(gyro, dt, bias[2]))
        f_head = np.array([[1.0, -dt * math.cos(phi) / max(math.cos(th), 1e-3)], [0.0, 1.0]])
        self._head.F = f_head
        self._head.Q = np.diag([q_rate, q_bias])
        self._head.predict(u=(gyro, dt, phi, th, bias[1]))
        if (abs(float(np.linalg.norm(acc)) - GRAVITY_MPS2) < c.accel_gate_mps2
                and float(np.linalg.norm(rate)) < c.accel_rate_gate_radps):
            self._tilt.update(acc.reshape(3, 1), self._h_accel_jacobian, self._h_accel)
        if c.zero_rate_gate_radps is not None and self._gyro_is_still(t, gyro):
            # zero-angular-rate update: while the vehicle is not rotating, the gyro reads its bias
            r_zaru = np.eye(2) * c.zero_rate_sigma_radps**2
            self._tilt.update(gyro[:2].reshape(2, 1), _h_zaru_tilt_jacobian, _h_zaru_tilt, R=r_zaru)
            self._head.update(np.array([[gyro[2]]]), _h_zaru_head_jacobian, _h_zaru_head)
        self._last_t = self._ekf_t = t
        self._last_rate = gyro - self.gyro_bias_radps
        self._n_samples += 1

    def _gyro_is_still(self, t: float, gyro: np.ndarray) -> bool:
        """Add the sample to the zero-rate window and test it (module docstring): a full window whose per-axis
        std is within the white noise and whose mean is within the gate of the bias estimate."""
        c = self.config
        win = self._window
        win.append((t, gyro))
        while t - win[0][0] > c.zero_rate_window_s + 1e-9:
            win.popleft()
        span = t - win[0][0]
        if len(win) < 8 or span < c.zero_rate_window_s * (1.0 - 1.0 / len(win)) - 1e-9:
            return False
        g = np.array([x for _, x in win])
        white_var = c.gyro_noise_density_radps_rthz**2 * (len(win) - 1) / span  # per sample, (rad/s)²
        if float(g.var(axis=0).max()) > c.zero_rate_std_factor**2 * white_var:
            return False
        # the window's mean against the bias estimate: within the gate, and consistent with the filters' own
        # bias uncertainty (a chi-square test, 3 degrees of freedom, 1 %) plus the mean's noise and the true
        # rate a still vehicle may keep (zero_rate_allowance_radps)
        innov = g.mean(axis=0) - self.gyro_bias_radps
        if float(np.linalg.norm(innov)) >= c.zero_rate_gate_radps:
            return False
        p_bias = np.array([self._tilt.P[2, 2], self._tilt.P[3, 3], self._head.P[1, 1]])
        s = p_bias + white_var / len(win) + c.zero_rate_allowance_radps**2
        return float(np.sum(innov**2 / s)) < _CHI2_3DOF_99

    def add_imu_samples(self, samples: Iterable[ImuSample]) -> None:
        for s in samples:
            self.add_imu(s)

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
            self._rot = self._rot @ _so3_exp(self._last_rate * (t_s - self._last_t))
            self._last_t = t_s
        rot, self._rot = self._rot, np.eye(3)
        if first:
            return FrameMotion(0.0, 0.0)
        return motion_from_rotation(rot, self.intrinsics, self.rotation_cam_from_body)


def estimate_motions(frames: Sequence[tuple[float, Sequence[ImuSample]]], intrinsics: CameraIntrinsics,
                     rotation_cam_from_body: np.ndarray = FORWARD_CAMERA_CAM_FROM_BODY,
                     config: EgoMotionConfig | None = None) -> list[FrameMotion]:
    """FrameMotion per frame from (frame t_s, IMU samples since the previous frame) pairs; the first is zero."""
    est = EgoMotionEstimator(intrinsics, rotation_cam_from_body, config)
    out = []
    for t_s, imu in frames:
        est.add_imu_samples(imu)
        out.append(est.motion_at_frame(t_s))
    return out


def estimate_recording_motions(recording, config: EgoMotionConfig | None = None) -> list[FrameMotion]:
    """FrameMotion per frame of a ``detector.recording.Recording`` from its IMU log only (never ground truth)."""
    rot_cam_from_body = np.asarray(recording.rotation_body_from_cam, dtype=float).T
    pairs = ((float(recording.frame_times_s[i]), recording.imu_between(i)) for i in range(recording.n_frames))
    return estimate_motions(list(pairs), recording.intrinsics, rot_cam_from_body, config)
