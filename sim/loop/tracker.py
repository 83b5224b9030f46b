"""Bearing tracker: detection boxes → tracks in the stabilised bearing frame (docs/loop.md, "Tracker").

Each frame's boxes are turned into bearings: the box centre's camera ray (pinhole inverse with the intrinsics),
into body axes (``rotation_cam_from_body.T``), into the world (the ego's attitude estimate), then azimuth (from
world +x towards +y) and elevation (from the horizontal, positive up), as in ``sim/loop/types.py``. Rotating the
camera does not move a bearing; only the object's motion relative to the ego (and the attitude estimate's error)
does.

The angular size θ of a box is the angle between the rays through its two outer corners (the top-left corner of
its top-left pixel and the bottom-right corner of its bottom-right pixel): the box's angular diagonal, exact off
the optical axis. Any linear angular measure of an object of fixed size is proportional to 1 / range, which is
all that τ = θ / θ̇ needs.

Per track, one filterpy ``KalmanFilter`` with the state (az, az', el, el', ρ, ρ'), ρ = 1 / θ (1/rad), each pair a
constant-velocity model driven by white acceleration noise. The inverse size is filtered because it is
proportional to range: for an object closing at a constant speed it changes linearly in time, so the
constant-velocity model is exact for the encounter that matters (θ ∝ 1 / (t_c − t)), where a constant-velocity
model of θ itself lags ever more as θ grows. θ = 1 / ρ, θ' = −ρ' / ρ², τ = θ / θ' = −ρ / ρ' (inf unless ρ' < 0).
The measurement noise of ρ is the size noise carried through 1 / θ (σ_ρ = σ_θ / θ², set per update). Azimuth
wraps at ±π: each measured azimuth is unwrapped to the prediction before the update and the state is wrapped
back after it.

Association: the angle between each track's predicted line of sight and each box's is the cost;
``scipy.optimize.linear_sum_assignment`` picks the cheapest one-to-one assignment and pairs beyond a track's gate
are dropped. The gate (rad) = ``gate_min_rad`` + ``gate_sigmas`` × the predicted bearing's standard deviation
(state covariance plus measurement noise) + ``gate_size_fraction`` × the predicted angular size; a pair whose
angular sizes differ by more than ``size_gate_ratio`` is outside the gate too.

A box that touches the image border (``BearingMeasurement.clipped``) shows only part of its object: its size is
a lower bound and its centre is biased inwards. It updates the bearing only, with the noise grown by half the
predicted angular size, and only a box too *large* for the track is outside the size gate.

Life of a track (``TrackerConfig``): a box no track takes starts a tentative track; it is confirmed once ``m_hits``
of its last ``n_window`` frames had a box; a tentative track that can no longer reach ``m_hits`` within its first
``n_window`` frames is deleted; a confirmed track that misses a frame coasts (status COASTING, predicted only) and
is deleted after ``max_misses`` consecutive misses while its predicted bearing is in the image, or after
``max_coast_frames`` consecutive misses in all (an object the ego's yaw took out of the image). Confidence: the share of the last ``n_window`` frames (or of
the track's age, if younger) with a box.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment

from detector.geometry import matrix_from_quat_wxyz
from detector.types import Box, CameraIntrinsics
from sim.loop.types import Track, TrackStatus, bearing_of

_TWO_PI = 2.0 * math.pi
_UNASSIGNABLE = 1e6  # cost of a pair outside its gate (radians are never this large)


def _wrap_pi(angle_rad: float) -> float:
    """``angle_rad`` wrapped into [-π, π)."""
    return (angle_rad + math.pi) % _TWO_PI - math.pi


def _rotation_world_from_body(quat_wxyz: np.ndarray) -> np.ndarray:
    """3×3 rotation (body → world) of the attitude (w, x, y, z), normalised first; ValueError naming
    ``attitude_quat_wxyz`` unless it is 4 finite numbers of non-zero norm."""
    q = np.asarray(quat_wxyz, dtype=float).reshape(-1)
    # math.isfinite and sqrt(q·q): np.isfinite's verdict and np.linalg.norm's value (its formula for a vector),
    # without their per-call cost
    if q.shape != (4,) or not all(map(math.isfinite, q.tolist())) or math.sqrt(float(q.dot(q))) < 1e-9:
        raise ValueError(f"attitude_quat_wxyz: expected a (w, x, y, z) quaternion of 4 finite numbers with a "
                         f"non-zero norm, found {quat_wxyz!r}")
    return matrix_from_quat_wxyz(q)


def _unit(az_rad: float, el_rad: float) -> np.ndarray:
    ce = math.cos(el_rad)
    return np.array([ce * math.cos(az_rad), ce * math.sin(az_rad), math.sin(el_rad)])


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker settings (docs/loop.md, "Tracker"). Frame counts are camera frames; angles are radians.

    * ``m_hits`` of ``n_window`` (5 of 8): confirmation. Five hits in eight frames (at best 0.13 s after the first
      detection at 30 Hz, a small part of the seconds of warning a DAA needs) confirm a real object through three dropped detections,
      while a false alarm must recur five times on its predicted bearing, inside the gate, at a consistent size.
      Uniform random clutter at 640x480, 30 s, three seeds (docs/loop.md): at 3 boxes a frame 3 of 5 confirms 4-7
      false tracks, 4 of 6 none, 5 of 8 none; at 5 boxes a frame 4 of 6 confirms 1-3 and 5 of 8 0-1.
    * ``max_misses`` (15): a confirmed track is deleted after this many consecutive misses while its predicted
      bearing is in the image: 0.5 s at 30 Hz of coasting through a detector dropout or an object passing a
      background of its own brightness.
    * ``max_coast_frames`` (90): ... and after this many consecutive misses in all, out of the image included
      (3 s at 30 Hz): an ego yawing the object out of the image and back keeps its track and its τ.
    * ``gate_min_rad`` (0.005, ~2.8 px at 640 px and 60° HFOV): the smallest gate, a few pixels of box-centre
      jitter from segmentation.
    * ``gate_sigmas`` (4.0): gate half-width in predicted standard deviations (4σ keeps a true detection with
      probability > 0.999 under Gaussian errors).
    * ``gate_size_fraction`` (0.5): plus half the object's angular size: the centre of a large, close object's box
      can jump by a fraction of its size when its segmentation changes.
    * ``box_center_noise_px`` (1.0): 1-σ error of a box centre (pixel quantisation and segmentation of the edges).
    * ``box_size_noise_px`` (1.0): 1-σ error of a box's diagonal (each edge within about a pixel).
    * ``attitude_noise_rad`` (0.0035, 0.2°): 1-σ error of the attitude estimate, added to the bearing noise (a
      small flight controller's attitude estimate is good to a few tenths of a degree; set it to the runner's
      attitude noise).
    * ``bearing_accel_radps2`` (0.5): 1-σ white-acceleration noise of azimuth and elevation: bearings accelerate
      when the ego manoeuvres and as a crossing object passes its closest approach.
    * ``inverse_size_accel_per_s2`` (5.0): 1-σ white-acceleration noise of ρ = 1/θ (1/rad/s²); ρ'' = r'' / D for an
      object of size D at range r: an ego accelerating at ~4 m/s² towards an object of ~1 m.
    * ``initial_bearing_rate_sigma_radps`` (0.1): prior 1-σ of a new track's bearing rates. The gate then admits
      a second detection up to ~0.4 rad/s away (4σ; crossing traffic at tens of metres); a larger prior widens
      the first gates and lets clutter chain (3 of 5 with the size gate, 3 boxes a frame: 14-35 false tracks in
      30 s at 0.3 rad/s, 4-7 at 0.1). A threat on a collision course has a small bearing rate.
    * ``initial_inverse_size_rate_sigma`` (20.0): prior 1-σ of ρ' (1/rad/s): a closing speed of ~20 m/s on an
      object of ~1 m.
    * ``size_gate_ratio`` (2.0): a box is only associated with a track if its angular size is within this factor
      of the predicted one (0: no size gate). An object's size changes by a few per cent a frame even at τ = 1 s
      and a flapping bird's box by well under 2x; random clutter is any size.
    """

    m_hits: int = 5
    n_window: int = 8
    max_misses: int = 15
    max_coast_frames: int = 90
    gate_min_rad: float = 0.005
    gate_sigmas: float = 4.0
    gate_size_fraction: float = 0.5
    box_center_noise_px: float = 1.0
    box_size_noise_px: float = 1.0
    attitude_noise_rad: float = 0.0035
    bearing_accel_radps2: float = 0.5
    inverse_size_accel_per_s2: float = 5.0
    initial_bearing_rate_sigma_radps: float = 0.1
    initial_inverse_size_rate_sigma: float = 20.0
    size_gate_ratio: float = 2.0

    def __post_init__(self) -> None:
        if not (isinstance(self.n_window, int) and isinstance(self.m_hits, int) and 1 <= self.m_hits <= self.n_window):
            raise ValueError(f"TrackerConfig: expected integers 1 <= m_hits <= n_window, found m_hits="
                             f"{self.m_hits!r}, n_window={self.n_window!r}")
        if not (isinstance(self.max_misses, int) and self.max_misses >= 1):
            raise ValueError(f"TrackerConfig.max_misses: expected an integer >= 1, found {self.max_misses!r}")
        if not (isinstance(self.max_coast_frames, int) and self.max_coast_frames >= self.max_misses):
            raise ValueError(f"TrackerConfig.max_coast_frames: expected an integer >= max_misses "
                             f"({self.max_misses!r}), found {self.max_coast_frames!r}")
        for name in ("gate_min_rad", "gate_sigmas", "gate_size_fraction", "box_center_noise_px",
                     "box_size_noise_px", "attitude_noise_rad", "bearing_accel_radps2",
                     "inverse_size_accel_per_s2", "initial_bearing_rate_sigma_radps",
                     "initial_inverse_size_rate_sigma", "size_gate_ratio"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"TrackerConfig.{name}: expected a finite number >= 0, found {v!r}")
        if 0 < self.size_gate_ratio < 1:
            raise ValueError(f"TrackerConfig.size_gate_ratio: expected 0 (no size gate) or a ratio >= 1, found "
                             f"{self.size_gate_ratio!r}")
        if self.box_center_noise_px + self.attitude_noise_rad <= 0 or self.box_size_noise_px <= 0:
            raise ValueError("TrackerConfig: expected a positive measurement noise (box_center_noise_px or "
                             f"attitude_noise_rad, and box_size_noise_px), found {self.box_center_noise_px!r}, "
                             f"{self.attitude_noise_rad!r}, {self.box_size_noise_px!r}")


@dataclass(frozen=True)
class BearingMeasurement:
    """One box seen as a bearing: azimuth, elevation and angular size (rad), and the line of sight (3,) world.
    ``clipped``: the box touches the image border, so its size is a lower bound and its centre is biased inwards."""

    azimuth_rad: float
    elevation_rad: float
    angular_size_rad: float
    line_of_sight: np.ndarray
    box: Box
    clipped: bool = False


class _TrackState:
    """One live track: its Kalman filter (state az, az', el, el', ρ, ρ') and its hit history."""

    def __init__(self, track_id: int, kf: KalmanFilter, t_s: float, box: Box) -> None:
        self.track_id = track_id
        self.kf = kf
        self.t_s = t_s
        self.box: Box | None = box
        self.history: deque[bool] = deque([True])  # hit (True) or miss per frame since birth, newest last
        self.age_frames = 1
        self.hits = 1
        self.consecutive_misses = 0
        self.misses_in_view = 0  # consecutive misses while the predicted bearing was in the image
        self.confirmed = False

    def predicted(self) -> tuple[float, float, float]:
        x = self.kf.x
        return _wrap_pi(float(x[0, 0])), float(x[2, 0]), 1.0 / max(float(x[4, 0]), 1e-9)


class Tracker:
    """Tracks detection boxes in the stabilised bearing frame (module docstring).

    ``intrinsics``: the camera's pinhole intrinsics. ``rotation_cam_from_body`` (3, 3): camera axes (OpenCV) as
    rows in body coordinates (v_cam = R v_body). ``frame_period_s``: the camera period (s), the time step of the
    first prediction and the check of the frame times. ``config``: ``TrackerConfig()`` by default.
    """

    def __init__(self, intrinsics: CameraIntrinsics, rotation_cam_from_body: np.ndarray, frame_period_s: float,
                 config: TrackerConfig | None = None) -> None:
        r = np.asarray(rotation_cam_from_body, dtype=float)
        if r.shape != (3, 3) or not np.all(np.isfinite(r)) or not np.allclose(r @ r.T, np.eye(3), atol=1e-6) \
                or np.linalg.det(r) < 0:
            raise ValueError(f"Tracker: rotation_cam_from_body: expected a 3x3 rotation matrix, found {r.tolist()!r}")
        if not (isinstance(frame_period_s, (int, float)) and math.isfinite(frame_period_s) and frame_period_s > 0):
            raise ValueError(f"Tracker: frame_period_s: expected a positive number of seconds, found "
                             f"{frame_period_s!r}")
        self.intrinsics = intrinsics
        self.rotation_cam_from_body = r
        self._body_from_cam = r.T
        self.frame_period_s = float(frame_period_s)
        self.config = config if config is not None else TrackerConfig()
        self._tracks: list[_TrackState] = []
        self._next_id = 1
        self._t_s: float | None = None
        self._model_dt: float | None = None
        self._model: tuple[np.ndarray, np.ndarray, np.ndarray] = (np.eye(6), np.zeros((2, 2)), np.zeros((6, 6)))

    # ------------------------------------------------------------------ public
    def reset(self) -> None:
        """Forget every track; ids start again at 1."""
        self._tracks = []
        self._next_id = 1
        self._t_s = None

    def measure(self, box: Box, attitude_quat_wxyz: np.ndarray) -> BearingMeasurement:
        """The bearing and angular size of ``box`` (pixels) seen with the attitude ``attitude_quat_wxyz``
        (w, x, y, z, body → world)."""
        r_wc = _rotation_world_from_body(attitude_quat_wxyz) @ self.rotation_cam_from_body.T
        return self._measure(box, r_wc)

    def update(self, t_s: float, boxes: Sequence[Box], attitude_quat_wxyz: np.ndarray) -> tuple[Track, ...]:
        """Advance to the frame at ``t_s`` (s, increasing) with its detection ``boxes`` and the ego's attitude
        estimate (w, x, y, z, body → world); return every live track (tentative ones too), in id order."""
        if not math.isfinite(t_s) or (self._t_s is not None and t_s <= self._t_s):
            raise ValueError(f"Tracker.update: t_s: expected a finite time after the previous frame's "
                             f"{self._t_s!r} s, found {t_s!r}")
        r_wc = _rotation_world_from_body(attitude_quat_wxyz) @ self._body_from_cam
        dt = self.frame_period_s if self._t_s is None else t_s - self._t_s
        self._t_s = float(t_s)
        measurements = [self._measure(b, r_wc) for b in boxes]
        for tr in self._tracks:
            self._predict(tr, dt)
        assigned = self._associate(measurements)
        cfg = self.config
        survivors: list[_TrackState] = []
        for i, tr in enumerate(self._tracks):
            j = assigned.get(i)
            tr.t_s = float(t_s)
            tr.age_frames += 1
            if j is not None:
                self._correct(tr, measurements[j])
                tr.box = measurements[j].box
                tr.hits += 1
                tr.consecutive_misses = 0
                tr.misses_in_view = 0
                tr.history.append(True)
            else:
                tr.box = None
                tr.consecutive_misses += 1
                if self._in_view(tr, r_wc):
                    tr.misses_in_view += 1
                tr.history.append(False)
            while len(tr.history) > cfg.n_window:
                tr.history.popleft()
            if not tr.confirmed:
                recent_hits = sum(tr.history)
                if recent_hits >= cfg.m_hits:
                    tr.confirmed = True
                elif tr.age_frames >= cfg.n_window or recent_hits + (cfg.n_window - tr.age_frames) < cfg.m_hits:
                    continue  # cannot reach M hits within its first N frames: a false alarm
            elif tr.misses_in_view >= cfg.max_misses or tr.consecutive_misses >= cfg.max_coast_frames:
                continue
            survivors.append(tr)
        taken = set(assigned.values())
        for j, m in enumerate(measurements):
            if j not in taken:
                survivors.append(self._new_track(m, float(t_s)))
        self._tracks = survivors
        return tuple(self._snapshot(tr) for tr in sorted(self._tracks, key=lambda s: s.track_id))

    # ------------------------------------------------------------------ internals
    def _measure(self, box: Box, r_wc: np.ndarray) -> BearingMeasurement:
        if box.x1 < box.x0 or box.y1 < box.y0:
            raise ValueError(f"Tracker: box: expected x0 <= x1 and y0 <= y1, found {box!r}")
        cx = 0.5 * (box.x0 + box.x1)
        cy = 0.5 * (box.y0 + box.y1)
        # rows: the centre's ray, the outer top-left and bottom-right corners' rays (camera axes, unit)
        rays = self._rays_cam((cx, box.x0 - 0.5, box.x1 + 0.5), (cy, box.y0 - 0.5, box.y1 + 0.5))
        size = float(np.arccos(min(max(float(rays[1] @ rays[2]), -1.0), 1.0)))
        los = r_wc @ rays[0]
        az, el = bearing_of(los)
        w, h = self.intrinsics.width_px, self.intrinsics.height_px
        clipped = box.x0 <= 0 or box.y0 <= 0 or box.x1 >= w - 1 or box.y1 >= h - 1
        return BearingMeasurement(az, el, size, los, box, clipped)

    def _rays_cam(self, us_px: tuple[float, ...], vs_px: tuple[float, ...]) -> np.ndarray:
        """``CameraIntrinsics.pixel_to_ray_cam`` of the pixels (us_px[i], vs_px[i]), (n, 3), the same bits: each
        value's arithmetic in the same order (its norm over the last axis sums x² + y² + 1 left to right), on
        Python floats instead of a dozen small numpy calls."""
        k = self.intrinsics
        rows = []
        for u, v in zip(us_px, vs_px, strict=True):
            x = (float(u) - k.cx_px) / k.fx_px
            y = (float(v) - k.cy_px) / k.fy_px
            n = math.sqrt(x * x + y * y + 1.0)
            rows.append((x / n, y / n, 1.0 / n))
        return np.array(rows)

    def _in_view(self, tr: _TrackState, r_wc: np.ndarray) -> bool:
        """Whether the track's predicted bearing projects into the image (a miss there is a detector miss; out
        of the image it is not)."""
        az, el, _ = tr.predicted()
        v = r_wc.T @ _unit(az, el)
        if v[2] <= 1e-6:
            return False
        u = self.intrinsics.fx_px * v[0] / v[2] + self.intrinsics.cx_px
        w = self.intrinsics.fy_px * v[1] / v[2] + self.intrinsics.cy_px
        return 0.0 <= u <= self.intrinsics.width_px - 1 and 0.0 <= w <= self.intrinsics.height_px - 1

    def _bearing_noise_rad(self) -> float:
        return math.hypot(self.config.box_center_noise_px / self.intrinsics.fx_px, self.config.attitude_noise_rad)

    def _size_noise_rad(self) -> float:
        return self.config.box_size_noise_px / self.intrinsics.fx_px

    def _new_track(self, m: BearingMeasurement, t_s: float) -> _TrackState:
        cfg = self.config
        kf = KalmanFilter(dim_x=6, dim_z=3)
        kf.x = np.array([[m.azimuth_rad], [0.0], [m.elevation_rad], [0.0], [1.0 / m.angular_size_rad], [0.0]])
        kf.H = np.zeros((3, 6))
        kf.H[0, 0] = kf.H[1, 2] = kf.H[2, 4] = 1.0
        sb = self._bearing_noise_rad()
        srho = self._size_noise_rad() / m.angular_size_rad ** 2
        if m.clipped:  # the centre may be off by half the size, the size may be much larger than seen
            sb += 0.5 * m.angular_size_rad
            srho = 1.0 / m.angular_size_rad
        cos_el = max(math.cos(m.elevation_rad), 1e-3)
        kf.P = np.diag([(sb / cos_el) ** 2, (cfg.initial_bearing_rate_sigma_radps / cos_el) ** 2,
                        sb ** 2, cfg.initial_bearing_rate_sigma_radps ** 2,
                        srho ** 2, cfg.initial_inverse_size_rate_sigma ** 2])
        track = _TrackState(self._next_id, kf, t_s, m.box)
        self._next_id += 1
        if cfg.m_hits == 1:
            track.confirmed = True
        return track

    def _motion_model(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """F (6, 6), the unit-variance white-acceleration block (2, 2) and the process noise Q (6, 6) without its
        azimuth block (which depends on the elevation) for a step of ``dt`` s (cached: the camera period
        repeats)."""
        if self._model_dt is None or abs(self._model_dt - dt) > 1e-9:
            cfg = self.config
            self._model_dt = dt
            q1 = Q_discrete_white_noise(2, dt, 1.0)
            q = np.zeros((6, 6))
            q[2:4, 2:4] = q1 * cfg.bearing_accel_radps2 ** 2
            q[4:6, 4:6] = q1 * cfg.inverse_size_accel_per_s2 ** 2
            self._model = (np.kron(np.eye(3), np.array([[1.0, dt], [0.0, 1.0]])), q1, q)
        return self._model

    def _predict(self, tr: _TrackState, dt: float) -> None:
        cfg = self.config
        f, q1, q_rest = self._motion_model(dt)
        kf = tr.kf
        kf.F = f
        cos_el = max(math.cos(float(kf.x[2, 0])), 1e-3)
        q = q_rest.copy()
        # azimuth rate per unit line-of-sight rate grows as 1/cos(el): its noise does too
        q[0:2, 0:2] = q1 * (cfg.bearing_accel_radps2 / cos_el) ** 2
        kf.predict(Q=q)
        kf.x[0, 0] = _wrap_pi(float(kf.x[0, 0]))
        if kf.x[4, 0] < 1.0:  # ρ = 1/θ >= 1 for any box inside a < 57° diagonal: keep the inverse finite
            kf.x[4, 0] = 1.0

    def _measurement_noise(self, theta_rad: float, el_rad: float) -> np.ndarray:
        sb = self._bearing_noise_rad()
        cos_el = max(math.cos(el_rad), 1e-3)
        srho = self._size_noise_rad() / theta_rad ** 2
        return np.diag([(sb / cos_el) ** 2, sb ** 2, srho ** 2])

    def _gate_rad(self, tr: _TrackState) -> float:
        cfg = self.config
        az, el, theta = tr.predicted()
        p = tr.kf.P
        cos_el = math.cos(el)
        sigma = math.sqrt(max(cos_el ** 2 * p[0, 0] + p[2, 2], 0.0) + 2.0 * self._bearing_noise_rad() ** 2)
        return cfg.gate_min_rad + cfg.gate_sigmas * sigma + cfg.gate_size_fraction * theta

    def _associate(self, measurements: list[BearingMeasurement]) -> dict[int, int]:
        """Track index → measurement index, one-to-one, inside the gates."""
        if not self._tracks or not measurements:
            return {}
        if len(self._tracks) == 1 and len(measurements) == 1:
            return self._associate_one(self._tracks[0], measurements[0])
        pred = np.array([_unit(*tr.predicted()[:2]) for tr in self._tracks])
        # sqrt(v·v): np.linalg.norm's formula for a vector, without its per-call cost
        meas = np.array([m.line_of_sight / math.sqrt(float(m.line_of_sight.dot(m.line_of_sight)))
                         for m in measurements])
        cost = np.arccos(np.clip(pred @ meas.T, -1.0, 1.0))
        gates = np.array([self._gate_rad(tr) for tr in self._tracks])
        inside = cost <= gates[:, None]
        if self.config.size_gate_ratio > 0:
            pred_size = np.array([tr.predicted()[2] for tr in self._tracks])
            meas_size = np.array([m.angular_size_rad for m in measurements])
            log_ratio = np.log(meas_size[None, :] / pred_size[:, None])
            clipped = np.array([m.clipped for m in measurements])[None, :]
            # a clipped box may be any amount smaller than the object: only too large a box is out of the gate
            inside &= np.where(clipped, log_ratio, np.abs(log_ratio)) <= math.log(self.config.size_gate_ratio)
        if not inside.any():
            return {}  # every pair is outside its gate: whatever the assignment, none is kept
        if inside.shape == (1, 1):
            return {0: 0}  # one track, one box, inside the gate: the only assignment there is
        rows, cols = linear_sum_assignment(np.where(inside, cost, _UNASSIGNABLE))
        return {int(i): int(j) for i, j in zip(rows, cols, strict=True) if inside[i, j]}

    def _associate_one(self, tr: _TrackState, m: BearingMeasurement) -> dict[int, int]:
        """``_associate`` of one track and one box, the same values computed on scalars: the 1 × 1 matrix product
        is the vectors' dot product, and np.arccos and np.log give the same bits on a float as on an array of
        one; the assignment of a 1 × 1 problem is that pair."""
        az, el, theta = tr.predicted()
        los = m.line_of_sight
        cost = float(np.arccos(min(max(float(_unit(az, el) @ (los / math.sqrt(float(los.dot(los))))), -1.0),
                                   1.0)))
        inside = cost <= self._gate_rad(tr)
        if inside and self.config.size_gate_ratio > 0:
            log_ratio = float(np.log(m.angular_size_rad / theta))
            # a clipped box may be any amount smaller than the object: only too large a box is out of the gate
            inside = (log_ratio if m.clipped else abs(log_ratio)) <= math.log(self.config.size_gate_ratio)
        return {0: 0} if inside else {}

    def _correct(self, tr: _TrackState, m: BearingMeasurement) -> None:
        kf = tr.kf
        az_pred = float(kf.x[0, 0])
        z = np.array([[az_pred + _wrap_pi(m.azimuth_rad - az_pred)], [m.elevation_rad],
                      [1.0 / m.angular_size_rad]])
        if m.clipped:
            # bearing only: the size is a lower bound, and the centre may be off by up to half the object
            sb = self._bearing_noise_rad() + 0.5 * tr.predicted()[2]
            cos_el = max(math.cos(m.elevation_rad), 1e-3)
            kf.update(z[:2], R=np.diag([(sb / cos_el) ** 2, sb ** 2]), H=kf.H[:2])
        else:
            kf.update(z, R=self._measurement_noise(m.angular_size_rad, m.elevation_rad))
        kf.x[0, 0] = _wrap_pi(float(kf.x[0, 0]))
        if kf.x[4, 0] < 1.0:
            kf.x[4, 0] = 1.0

    def _snapshot(self, tr: _TrackState) -> Track:
        x = tr.kf.x[:, 0].tolist()
        rho, rho_rate = x[4], x[5]
        theta = 1.0 / rho
        theta_rate = -rho_rate / rho ** 2
        tau = -rho / rho_rate if rho_rate < 0 else math.inf
        if not tr.confirmed:
            status = TrackStatus.TENTATIVE
        else:
            status = TrackStatus.CONFIRMED if tr.consecutive_misses == 0 else TrackStatus.COASTING
        window = min(len(tr.history), self.config.n_window)
        return Track(
            track_id=tr.track_id, t_s=tr.t_s, status=status,
            azimuth_rad=_wrap_pi(x[0]), elevation_rad=x[2],
            azimuth_rate_radps=x[1], elevation_rate_radps=x[3],
            angular_size_rad=theta, angular_size_rate_radps=theta_rate, tau_s=tau,
            age_frames=tr.age_frames, hits=tr.hits, consecutive_misses=tr.consecutive_misses,
            confidence=sum(tr.history) / window, box=tr.box,
        )  # fmt: skip
