"""What the avoidance env (``sim.envs.avoid``) and a learned policy (``sim.envs.learned``) share: the ``tracks``
observation vector built from the loop's tracks, the ego estimate and the mission path, and the action → command
mapping. Pure numpy: no MuJoCo, no Gymnasium.

The mission-path frame. At a frame, the path's *course* is the direction of the mission velocity's horizontal part
(the mission yaw when the mission hovers); ``along`` is the unit vector of the course, ``across`` the unit vector
90° to its left (counter-clockwise seen from above), ``vertical`` is world +z. Offsets and velocities of the ego are
expressed in these three axes, bearings relative to the course.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim.loop.types import EgoEstimate, Track
from sim.types import CommandEnvelope, MissionReference, VelocityCommand

#: Below this horizontal mission speed (m/s) the course is the mission yaw (a hovering mission has no direction).
HOVER_SPEED_MPS = 0.1

#: Per-track features of the ``tracks`` observation, in order, with the Box bounds each is clipped to (units in the
#: names; ``*_flag`` are 0 or 1). τ is ``TAU_MAX_S`` when the track is not closing (τ = inf).
TRACK_FEATURES: tuple[tuple[str, float, float], ...] = (
    ("azimuth_from_course_rad", -math.pi, math.pi),
    ("elevation_rad", -math.pi / 2, math.pi / 2),
    ("azimuth_rate_radps", -5.0, 5.0),
    ("elevation_rate_radps", -5.0, 5.0),
    ("angular_size_rad", 0.0, 1.0),  # the tracker keeps θ <= 1 rad (docs/loop.md, "Filter")
    ("angular_size_rate_radps", -5.0, 5.0),
    ("tau_s", 0.0, 30.0),
    ("age_s", 0.0, 60.0),
    ("confirmed_flag", 0.0, 1.0),
    ("valid_flag", 0.0, 1.0),  # 1: a live track fills the slot; 0: an empty slot (every feature 0)
)
TAU_MAX_S = 30.0

#: The ego's features after the track slots, with their bounds.
EGO_FEATURES: tuple[tuple[str, float, float], ...] = (
    ("offset_along_m", -200.0, 200.0),  # ego estimate − mission reference position, mission-path frame
    ("offset_across_m", -200.0, 200.0),
    ("offset_vertical_m", -200.0, 200.0),
    ("velocity_along_mps", -30.0, 30.0),  # ego velocity estimate, mission-path frame
    ("velocity_across_mps", -30.0, 30.0),
    ("velocity_vertical_mps", -30.0, 30.0),
    ("mission_speed_mps", 0.0, 30.0),  # |mission velocity| (3-D)
    ("heading_from_course_rad", -math.pi, math.pi),
    ("roll_rad", -math.pi, math.pi),
    ("pitch_rad", -math.pi / 2, math.pi / 2),  # positive: nose down (sim.types.EgoState.euler_rpy_rad)
)


class ActionMode(enum.Enum):
    """How the action becomes a velocity command (``command_from_action``).

    ``ABSOLUTE``: the action is the command itself, scaled to the envelope (the zero action hovers with a steady
    heading). ``RESIDUAL``: the action is added to the mission path's own command (mission velocity plus a
    correction back towards the path, and a yaw rate back to the mission heading), so the zero action flies the
    mission path.
    """

    ABSOLUTE = "absolute"
    RESIDUAL = "residual"


def wrap_pi(a: float) -> float:
    """``a`` wrapped into [-π, π)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def course_rad(mission: MissionReference) -> float:
    """The mission path's course (rad, from world +x towards +y; module docstring)."""
    v = mission.velocity_mps
    if math.hypot(v[0], v[1]) < HOVER_SPEED_MPS:
        return float(mission.yaw_rad)
    return math.atan2(float(v[1]), float(v[0]))


def path_axes(mission: MissionReference) -> np.ndarray:
    """(3, 3): the mission-path frame's along, across and vertical unit vectors as rows, world coordinates."""
    c = course_rad(mission)
    cs, sn = math.cos(c), math.sin(c)
    return np.array([[cs, sn, 0.0], [-sn, cs, 0.0], [0.0, 0.0, 1.0]])


def _roll_pitch_yaw(quat_wxyz: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) rad, ZYX, as ``sim.types.EgoState.euler_rpy_rad`` (positive pitch: nose down)."""
    w, x, y, z = (float(c) for c in quat_wxyz)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    r10, r00 = 2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z)
    r20 = 2.0 * (x * z - w * y)
    r21, r22 = 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
    return math.atan2(r21, r22), math.asin(min(max(-r20, -1.0), 1.0)), math.atan2(r10, r00)


def _urgency(track: Track) -> tuple:
    """Sort key of the top-N selection: confirmed tracks first, then the shortest τ, the largest angular size,
    the lowest id (deterministic)."""
    return (not track.confirmed, track.tau_s, -track.angular_size_rad, track.track_id)


@dataclass(frozen=True)
class TracksLayout:
    """The ``tracks`` observation: ``max_tracks`` slots of ``TRACK_FEATURES`` (the most urgent tracks first; module
    ``_urgency``), then ``EGO_FEATURES``. ``frame_period_s`` converts a track's age in frames to seconds."""

    max_tracks: int
    frame_period_s: float

    @property
    def size(self) -> int:
        return self.max_tracks * len(TRACK_FEATURES) + len(EGO_FEATURES)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high), float32 (size,)."""
        feats = list(TRACK_FEATURES) * self.max_tracks + list(EGO_FEATURES)
        return (np.array([f[1] for f in feats], np.float32), np.array([f[2] for f in feats], np.float32))

    def feature_names(self) -> list[str]:
        names = [f"track{k}.{f[0]}" for k in range(self.max_tracks) for f in TRACK_FEATURES]
        return names + [f"ego.{f[0]}" for f in EGO_FEATURES]

    def observe(self, tracks: Sequence[Track], ego: EgoEstimate, mission: MissionReference,
                out: np.ndarray | None = None) -> np.ndarray:
        """The observation (size,) float32 of one frame (a new array unless ``out`` is given), clipped to
        ``bounds``."""
        obs = np.zeros(self.size, np.float32) if out is None else out
        if out is not None:
            obs[:] = 0.0
        course = course_rad(mission)
        nf = len(TRACK_FEATURES)
        for k, tr in enumerate(sorted(tracks, key=_urgency)[: self.max_tracks]):
            tau = tr.tau_s if math.isfinite(tr.tau_s) else TAU_MAX_S
            obs[k * nf:(k + 1) * nf] = (
                wrap_pi(tr.azimuth_rad - course), tr.elevation_rad, tr.azimuth_rate_radps, tr.elevation_rate_radps,
                tr.angular_size_rad, tr.angular_size_rate_radps, tau, tr.age_frames * self.frame_period_s,
                1.0 if tr.confirmed else 0.0, 1.0,
            )  # fmt: skip
        axes = path_axes(mission)
        offset = axes @ (np.asarray(ego.position_m) - np.asarray(mission.position_m))
        velocity = axes @ np.asarray(ego.velocity_mps)
        roll, pitch, yaw = _roll_pitch_yaw(ego.quat_wxyz)
        base = self.max_tracks * nf
        obs[base:] = (*offset, *velocity, float(np.linalg.norm(mission.velocity_mps)), wrap_pi(yaw - course),
                      roll, pitch)
        np.clip(obs, self._low, self._high, out=obs)
        return obs

    def __post_init__(self) -> None:
        if isinstance(self.max_tracks, bool) or not isinstance(self.max_tracks, int | np.integer) \
                or self.max_tracks <= 0:
            raise ValueError(f"max_tracks: expected an integer >= 1, found {self.max_tracks!r}")
        low, high = self.bounds()  # kept for observe's clip
        object.__setattr__(self, "_low", low)
        object.__setattr__(self, "_high", high)


#: Residual mode: the correction back to the path, as the simulator's scripted flight (sim/simulation.py) uses.
RESIDUAL_POSITION_GAIN_PER_S = 1.0
RESIDUAL_CORRECTION_LIMIT_MPS = 5.0
RESIDUAL_YAW_GAIN_PER_S = 1.0  # rad/s of yaw rate per rad of heading error from the mission yaw


def command_from_action(action: np.ndarray, mission: MissionReference, ego: EgoEstimate, envelope: CommandEnvelope,
                        mode: ActionMode = ActionMode.ABSOLUTE) -> VelocityCommand:
    """The velocity command of an action (4,) in [-1, 1] (clipped there first): along, across, vertical velocity
    (mission-path frame) and yaw rate.

    Scaling onto the envelope: along and across × ``max_horizontal_speed_mps``; vertical × ``max_climb_rate_mps``
    when positive, × ``max_descent_rate_mps`` when negative; yaw rate × ``max_yaw_rate_radps``. ``ABSOLUTE``: that is
    the command. ``RESIDUAL``: it is added to the mission's command: the mission velocity plus
    ``RESIDUAL_POSITION_GAIN_PER_S`` × the position error (capped at ``RESIDUAL_CORRECTION_LIMIT_MPS``), and
    ``RESIDUAL_YAW_GAIN_PER_S`` × the heading error from the mission yaw. Either way the result is clipped to the
    envelope (``CommandEnvelope.clip``: a horizontal speed beyond the limit is scaled down, keeping its direction).
    """
    a = np.clip(np.asarray(action, dtype=float).reshape(-1), -1.0, 1.0)
    if a.shape != (4,) or not np.all(np.isfinite(a)):
        raise ValueError(f"action: expected 4 finite numbers in [-1, 1], found {action!r}")
    axes = path_axes(mission)
    vz = a[2] * (envelope.max_climb_rate_mps if a[2] > 0 else envelope.max_descent_rate_mps)
    velocity = axes.T @ np.array([a[0] * envelope.max_horizontal_speed_mps,
                                  a[1] * envelope.max_horizontal_speed_mps, vz])
    yaw_rate = float(a[3]) * envelope.max_yaw_rate_radps
    if mode is ActionMode.RESIDUAL:
        correction = RESIDUAL_POSITION_GAIN_PER_S * (np.asarray(mission.position_m) - np.asarray(ego.position_m))
        n = float(np.linalg.norm(correction))
        if n > RESIDUAL_CORRECTION_LIMIT_MPS:
            correction *= RESIDUAL_CORRECTION_LIMIT_MPS / n
        velocity = velocity + np.asarray(mission.velocity_mps) + correction
        heading = _roll_pitch_yaw(ego.quat_wxyz)[2]
        yaw_rate += RESIDUAL_YAW_GAIN_PER_S * wrap_pi(float(mission.yaw_rad) - heading)
    return envelope.clip(VelocityCommand(velocity, yaw_rate))


def effort(command: VelocityCommand, mission: MissionReference, envelope: CommandEnvelope) -> float:
    """The control effort of a command: the squared deviation of its velocity from the mission velocity, per axis
    of the mission-path frame over that axis's envelope limit (horizontal speed; climb or descent rate), plus the
    squared yaw rate over the yaw-rate limit. 0 when the mission's own velocity is commanded without turning; at
    most about 4 + 1 + 1 (a full reversal of a mission at the speed limit)."""
    d = path_axes(mission) @ (np.asarray(command.velocity_mps) - np.asarray(mission.velocity_mps))
    h = envelope.max_horizontal_speed_mps
    v = envelope.max_climb_rate_mps if d[2] > 0 else envelope.max_descent_rate_mps
    return float((d[0] / h) ** 2 + (d[1] / h) ** 2 + (d[2] / v) ** 2
                 + (command.yaw_rate_radps / envelope.max_yaw_rate_radps) ** 2)
