"""Types of the closed loop (docs/loop.md): what the tracker, the policies, the runner and the DAA monitor hand
each other. Frozen dataclasses, units in the names.

The stabilised bearing frame of a ``Track`` is the world frame's axes (z up, gravity-aligned; x and y fixed in
heading), centred on the ego: azimuth is measured from world +x towards +y (counter-clockwise seen from above),
elevation from the horizontal plane, positive up. Rotating the camera therefore does not move a track's bearing;
only the intruder's motion relative to the ego does (and the error of the attitude estimate).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from detector.types import Box, CameraIntrinsics, Detections, FrameMotion
from sim.types import (
    CommandEnvelope,
    EgoState,
    IntruderState,
    MissionReference,
    SimStep,
    VelocityCommand,
    _vec,
    copy_with,
)


def bearing_of(vector_world: np.ndarray) -> tuple[float, float]:
    """(azimuth, elevation) in rad of a world vector (3,) in the stabilised frame (module docstring); the inverse of
    ``Track.line_of_sight_world``."""
    x, y, z = (float(c) for c in vector_world)
    return math.atan2(y, x), math.atan2(z, math.hypot(x, y))


class TrackStatus(enum.Enum):
    """A track's life: tentative until M of its last N frames had a detection, then confirmed; coasting while it
    is confirmed but missed the latest frame (it is deleted after too many misses)."""

    TENTATIVE = "tentative"
    CONFIRMED = "confirmed"
    COASTING = "coasting"


@dataclass(frozen=True)
class Track:
    """One tracked object at ``t_s`` in the stabilised bearing frame (module docstring).

    ``tau_s``: time to contact θ / θ̇ from the angular size θ and its growth rate; ``math.inf`` when θ is not
    growing. ``box``: the detection associated this frame (image pixels), None when coasting. ``confidence``:
    0..1, the share of recent frames with a detection.
    """

    track_id: int
    t_s: float
    status: TrackStatus
    azimuth_rad: float
    elevation_rad: float
    azimuth_rate_radps: float
    elevation_rate_radps: float
    angular_size_rad: float
    angular_size_rate_radps: float
    tau_s: float
    age_frames: int
    hits: int
    consecutive_misses: int
    confidence: float
    box: Box | None = None

    @property
    def confirmed(self) -> bool:
        """True once confirmed, also while coasting."""
        return self.status is not TrackStatus.TENTATIVE

    @property
    def bearing_rate_radps(self) -> float:
        """Angular rate of the line of sight (rad/s): |(cos(el) · az', el')|."""
        return math.hypot(math.cos(self.elevation_rad) * self.azimuth_rate_radps, self.elevation_rate_radps)

    def line_of_sight_world(self) -> np.ndarray:
        """Unit vector (3,) towards the object in the world frame."""
        ce = math.cos(self.elevation_rad)
        return np.array([ce * math.cos(self.azimuth_rad), ce * math.sin(self.azimuth_rad),
                         math.sin(self.elevation_rad)])


@dataclass(frozen=True)
class EgoEstimate:
    """What the ego's flight controller knows of itself at ``t_s``: position (m), velocity (m/s), both world (3,),
    and attitude quaternion (w, x, y, z, body→world). In the loop: the truth plus the documented noise of
    ``sim.loop.runner.AttitudeNoise`` on the attitude (position and velocity are taken as known: a GNSS/INS)."""

    t_s: float
    position_m: np.ndarray
    velocity_mps: np.ndarray
    quat_wxyz: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m", _vec("EgoEstimate.position_m", self.position_m, 3))
        object.__setattr__(self, "velocity_mps", _vec("EgoEstimate.velocity_mps", self.velocity_mps, 3))
        object.__setattr__(self, "quat_wxyz", _vec("EgoEstimate.quat_wxyz", self.quat_wxyz, 4))


@dataclass(frozen=True)
class Alert:
    """A policy's alert at ``t_s``: the threats it is reacting to. A track-based policy names tracks, a
    privileged one (the oracle policy) names intruders by object id."""

    t_s: float
    track_ids: tuple[int, ...] = ()
    object_ids: tuple[int, ...] = ()


@dataclass(frozen=True)
class PolicyObservation:
    """What a policy sees at one decision (one camera frame).

    ``truth``: the true intruder states, given only to privileged policies (``Policy.privileged``), else None.
    ``rotation_cam_from_body`` (3, 3): camera axes (OpenCV) as rows in body coordinates.
    """

    t_s: float
    frame_index: int
    ego: EgoEstimate
    mission: MissionReference
    tracks: tuple[Track, ...]
    envelope: CommandEnvelope
    intrinsics: CameraIntrinsics
    rotation_cam_from_body: np.ndarray
    truth: tuple[IntruderState, ...] | None = None
    true_ego: EgoState | None = None


@runtime_checkable
class Policy(Protocol):
    """An avoidance policy: one decision per camera frame.

    ``act`` returns the velocity command to fly, or None to fly the mission path (the simulator's path
    following, which rejoins the path at a limited rate after a manoeuvre). ``alert`` is the alert behind the last
    decision (None: no threat). ``privileged`` policies receive the true intruder states (``truth``) and are
    labelled as oracles in every report.
    """

    name: str
    privileged: bool
    alert: Alert | None

    def reset(self) -> None:
        """Forget everything: a new run starts."""

    def act(self, observation: PolicyObservation) -> VelocityCommand | None:
        """The decision for this frame."""


@dataclass(frozen=True)
class LoopFrame:
    """One camera frame of a closed-loop run, as ``LoopRunner`` hands it to its frame callbacks (the annotated
    video, the Gymnasium env) and, without images (``without_images``), keeps in its trace for the plots.

    ``step``: the simulator's output (frame, IMU, true ego and intruders, crash). ``motion``: the ego-motion
    estimate fed to the detector. ``decision``: what the policy decided at this frame (None: fly the mission
    path); ``applied``: the command the simulator flies from this frame on, after the loop's latency (None: the
    mission path). ``alert``: the policy's alert behind ``decision``.
    """

    step: SimStep
    motion: FrameMotion | None
    detections: Detections
    tracks: tuple[Track, ...]
    ego_estimate: EgoEstimate
    mission: MissionReference
    decision: VelocityCommand | None
    applied: VelocityCommand | None
    alert: Alert | None

    @property
    def t_s(self) -> float:
        return self.step.frame.t_s

    def without_images(self) -> LoopFrame:
        """A copy without the frame's images, instance mask and the detector's mask (kept: boxes, ground-truth
        objects, states), small enough to keep for every frame of a run."""
        # shallow copies with the heavy fields swapped: dataclasses.replace would re-run every __init__ and
        # __post_init__ (validation of values that are already valid), the larger part of this call's cost
        light = copy_with(self.step.frame, gray=_NO_GRAY, rgb=None, instance_ids=None)
        det = copy_with(self.detections, mask=_NO_MASK)
        return copy_with(self, step=copy_with(self.step, frame=light, imu=()), detections=det)


_NO_GRAY = np.empty((0, 0), np.uint8)
_NO_GRAY.flags.writeable = False
_NO_MASK = np.zeros((0, 0), bool)
_NO_MASK.flags.writeable = False
