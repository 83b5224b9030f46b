"""Avoidance policies (docs/loop.md, "Policies"): ``none``, ``baseline`` and ``oracle``, by name
(``make_policy``).

All three share one escape manoeuvre (``EscapeManoeuvre``), so the oracle policy differs from the baseline only in
what it knows: the baseline judges confirmed tracks (bearings, angular size and τ from the camera), the oracle the
true intruder states. The oracle policy is the upper bound of what the manoeuvre can do and is always labelled as
such.

The escape rule, in words: fly away from the threat's bearing and vertically away from it, at the envelope's
limits, while turning the camera towards the threat (so it stays in view and on its track); hold that until the
threat's closest approach is past, then give the path back to the mission (the simulator rejoins it at a limited
rate).

* Horizontal: the velocity turns ``escape_turn_deg`` from the mission course, to the side away from the threat's
  azimuth relative to the course (to the right when it is within ``head_on_deg`` of dead ahead, as the rules of
  the air have both aircraft do on a head-on approach), at the mission speed (or ``min_escape_speed_mps`` when the
  mission hovers).
* Vertical: descend at the envelope's descent rate when the threat is above the ego's horizontal plane, climb
  otherwise (a threat exactly level is treated as above: descending keeps the threat in the upward-tilted camera).
* Heading: a yaw rate of ``yaw_gain_per_s`` × the threat's azimuth off the ego's heading (clipped to the
  envelope), so that the sideways escape does not carry the threat out of the forward camera's field of view.
* Duration: the escape is held until ``hold_s`` after the threat's expected closest approach (the alert time plus
  its time to go: τ for a track, the true time for the oracle), re-armed on every frame the threat is seen; a track
  lost during the escape therefore does not end it. With the threat out of sight the last escape velocity is held
  with a steady heading.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np

from sim.loop.types import Alert, PolicyObservation, Track, bearing_of
from sim.types import VelocityCommand


def _check_positive(obj: object, names: tuple[str, ...]) -> None:
    for name in names:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{type(obj).__name__}.{name}: expected a finite number > 0, found {v!r}")


def _check_non_negative(obj: object, names: tuple[str, ...]) -> None:
    for name in names:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{type(obj).__name__}.{name}: expected a finite number >= 0, found {v!r}")


@dataclass(frozen=True)
class EscapeConfig:
    """Parameters of the shared escape manoeuvre (module docstring)."""

    escape_turn_deg: float = 60.0  # horizontal turn away from the threat, from the mission course
    head_on_deg: float = 5.0  # a threat this close to dead ahead is passed on the right
    min_escape_speed_mps: float = 4.0  # horizontal escape speed when the mission speed is lower
    hold_s: float = 1.5  # the manoeuvre is held this long after the threat's expected closest approach
    yaw_gain_per_s: float = 1.5  # heading rate (rad/s) per radian of threat azimuth off the heading

    def __post_init__(self) -> None:
        _check_positive(self, ("escape_turn_deg", "min_escape_speed_mps"))
        _check_non_negative(self, ("head_on_deg", "hold_s", "yaw_gain_per_s"))


@dataclass(frozen=True)
class BaselineConfig:
    """Threat test of the ``baseline`` policy on one confirmed track (docs/loop.md, "Policies").

    A track is a threat when its angular size grows (θ̇ > 0), its time to contact τ = θ/θ̇ is below ``tau_alert_s``
    and its predicted miss distance is below ``protect_radius_m``. The miss distance comes without a range: at range
    r with closing speed r/τ, a line-of-sight rate λ̇ means a miss of about λ̇·r·τ, and r = size/θ, so
    miss ≈ λ̇·τ·size/θ; the intruder's size is not known, so ``assumed_size_m`` stands for it (a small UAV).
    """

    tau_alert_s: float = 8.0
    protect_radius_m: float = 20.0
    assumed_size_m: float = 1.0
    escape: EscapeConfig = EscapeConfig()

    def __post_init__(self) -> None:
        _check_positive(self, ("tau_alert_s", "protect_radius_m", "assumed_size_m"))


@dataclass(frozen=True)
class OracleConfig:
    """Threat test of the ``oracle`` policy on the true states: straight-line extrapolation of the relative motion
    gives the time and the horizontal and vertical miss of the closest approach; a threat is an intruder whose
    closest approach is within ``horizon_s`` ahead (or now) and inside the ``protect_horizontal_m`` ×
    ``protect_vertical_m`` cylinder."""

    horizon_s: float = 8.0
    protect_horizontal_m: float = 20.0
    protect_vertical_m: float = 8.0
    escape: EscapeConfig = EscapeConfig()

    def __post_init__(self) -> None:
        _check_positive(self, ("horizon_s", "protect_horizontal_m", "protect_vertical_m"))


# ------------------------------------------------------------------------------------------------ manoeuvre
class EscapeManoeuvre:
    """The shared escape rule (module docstring): a command from the threat's bearing and time to go, held until
    ``hold_s`` after the threat's expected closest approach."""

    def __init__(self, config: EscapeConfig):
        self.config = config
        self.reset()

    def reset(self) -> None:
        self._until_t_s = -math.inf
        self._command: VelocityCommand | None = None

    def command(self, obs: PolicyObservation, threat: tuple[float, float, float] | None) -> VelocityCommand | None:
        """The command for this frame. ``threat``: (azimuth, elevation, time to go) of the threat seen now — rad in
        the stabilised frame of sim/loop/types.py as seen from the ego, and s to its closest approach — or None.
        Then: a new escape command for a threat, the held one (with a steady heading) until ``hold_s`` after the
        last threat's expected closest approach, else None (the mission path)."""
        if threat is None:
            if self._command is not None and obs.t_s <= self._until_t_s:
                return self._command
            self._command = None
            return None
        azimuth_rad, elevation_rad, time_to_go_s = threat
        c = self.config
        env = obs.envelope
        v_mission = np.asarray(obs.mission.velocity_mps, float)
        mission_speed = float(np.hypot(v_mission[0], v_mission[1]))
        speed = max(mission_speed, c.min_escape_speed_mps)
        speed = min(speed, env.max_horizontal_speed_mps)
        course = obs.mission.yaw_rad if mission_speed < 1e-6 else math.atan2(v_mission[1], v_mission[0])
        relative = _wrap_pi(azimuth_rad - course)  # > 0: the threat is left of the course
        away = -1.0 if relative > -math.radians(c.head_on_deg) else 1.0  # -1: turn right (clockwise)
        heading = course + away * math.radians(c.escape_turn_deg)
        vz = -env.max_descent_rate_mps if elevation_rad >= 0.0 else env.max_climb_rate_mps
        velocity = np.array([speed * math.cos(heading), speed * math.sin(heading), vz])
        yaw_rate = c.yaw_gain_per_s * _wrap_pi(azimuth_rad - _heading_rad(obs.ego.quat_wxyz))
        self._until_t_s = max(self._until_t_s, obs.t_s + max(0.0, time_to_go_s) + c.hold_s)
        self._command = env.clip(VelocityCommand(velocity, 0.0))  # held without turning once the threat is unseen
        return env.clip(VelocityCommand(velocity, yaw_rate))


def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _heading_rad(quat_wxyz: np.ndarray) -> float:
    """Heading (rad, from world +x towards +y) of the body x axis of attitude ``quat_wxyz`` (w, x, y, z)."""
    w, x, y, z = np.asarray(quat_wxyz, float).tolist()
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


# ------------------------------------------------------------------------------------------------ policies
class NonePolicy:
    """``none``: the unequipped ego; always flies its mission path and never alerts."""

    name = "none"
    privileged = False

    def __init__(self) -> None:
        self.alert: Alert | None = None

    def reset(self) -> None:
        self.alert = None

    def act(self, observation: PolicyObservation) -> VelocityCommand | None:
        return None


class _EscapingPolicy:
    """What ``baseline`` and ``oracle`` share: a config with an ``escape`` entry, the escape manoeuvre and the
    alert of the last decision."""

    def __init__(self, config):
        self.config = config
        self._escape = EscapeManoeuvre(config.escape)
        self.alert: Alert | None = None

    def reset(self) -> None:
        self._escape.reset()
        self.alert = None


class BaselinePolicy(_EscapingPolicy):
    """``baseline``: alerts on confirmed tracks that pass ``BaselineConfig``'s threat test and flies the escape
    manoeuvre away from the most urgent one (smallest τ)."""

    name = "baseline"
    privileged = False

    def __init__(self, config: BaselineConfig | None = None):
        super().__init__(config or BaselineConfig())

    def predicted_miss_m(self, track: Track) -> float:
        """The range-free miss estimate λ̇·τ·size/θ of ``BaselineConfig`` (m)."""
        if not track.angular_size_rad > 0:
            return math.inf
        return track.bearing_rate_radps * track.tau_s * self.config.assumed_size_m / track.angular_size_rad

    def is_threat(self, track: Track) -> bool:
        c = self.config
        return (track.confirmed and track.angular_size_rate_radps > 0 and track.tau_s < c.tau_alert_s
                and self.predicted_miss_m(track) < c.protect_radius_m)

    def act(self, observation: PolicyObservation) -> VelocityCommand | None:
        threats = sorted((t for t in observation.tracks if self.is_threat(t)), key=lambda t: (t.tau_s, t.track_id))
        if threats:
            self.alert = Alert(observation.t_s, track_ids=tuple(sorted(t.track_id for t in threats)))
            top = threats[0]
            return self._escape.command(observation, (top.azimuth_rad, top.elevation_rad, top.tau_s))
        self.alert = None
        return self._escape.command(observation, None)


class OraclePolicy(_EscapingPolicy):
    """``oracle`` (privileged, an upper bound): the escape manoeuvre on the true intruder states, with
    ``OracleConfig``'s threat test; the most urgent threat is the earliest closest approach."""

    name = "oracle"
    privileged = True

    def __init__(self, config: OracleConfig | None = None):
        super().__init__(config or OracleConfig())

    def act(self, observation: PolicyObservation) -> VelocityCommand | None:
        if observation.truth is None or observation.true_ego is None:
            raise ValueError("oracle policy: expected the true states in the observation (truth, true_ego), found "
                             "None (the loop gives them to privileged policies only)")
        c = self.config
        ego = observation.true_ego
        threats = []
        for intruder in observation.truth:
            rel_p = np.asarray(intruder.position_m, float) - ego.position_m
            rel_v = np.asarray(intruder.velocity_mps, float) - ego.velocity_mps
            vv = float(rel_v @ rel_v)
            t_cpa = 0.0 if vv < 1e-12 else max(0.0, -float(rel_p @ rel_v) / vv)
            if t_cpa > c.horizon_s:
                continue
            miss = rel_p + rel_v * t_cpa
            if math.hypot(miss[0], miss[1]) < c.protect_horizontal_m and abs(miss[2]) < c.protect_vertical_m:
                threats.append((t_cpa, intruder.object_id, rel_p))
        if threats:
            threats.sort(key=lambda x: (x[0], x[1]))
            self.alert = Alert(observation.t_s, object_ids=tuple(sorted(oid for _, oid, _ in threats)))
            t_cpa, _, rel_p = threats[0]
            az, el = bearing_of(rel_p)
            return self._escape.command(observation, (az, el, t_cpa))
        self.alert = None
        return self._escape.command(observation, None)


# ------------------------------------------------------------------------------------------------ registry
_POLICIES = {"none": (NonePolicy, None), "baseline": (BaselinePolicy, BaselineConfig),
             "oracle": (OraclePolicy, OracleConfig)}


def policy_names() -> list[str]:
    return sorted(_POLICIES)


def is_model_path(name: str) -> bool:
    """True when ``name`` names a saved model rather than a registered policy: it is not registered and it is
    a path (it exists, has a folder separator or ends in ``.json``)."""
    from pathlib import Path

    return name not in _POLICIES and (Path(name).exists() or "/" in name or name.endswith(".json"))


def make_policy(name: str, params: Mapping[str, object] | None = None):
    """The policy registered as ``name``, its config built from ``params`` (field name → value; an ``escape``
    entry may be a mapping of ``EscapeConfig`` fields); or, when ``name`` is a path to a saved model (a folder
    with ``policy.json``, or that file: ``sim.envs.learned``), the trained policy it holds. Raises ValueError
    naming the unknown name or field, a ``LearnedPolicyError`` (one line) for a missing or unreadable model."""
    if is_model_path(name):
        from sim.envs.learned import load_learned_policy  # torch and the RL library only for a learned policy

        return load_learned_policy(name, params)
    if name not in _POLICIES:
        raise ValueError(f"policy: unknown policy {name!r}; expected one of {policy_names()} or a path to a saved "
                         f"model")
    cls, config_cls = _POLICIES[name]
    params = dict(params or {})
    if config_cls is None:
        if params:
            raise ValueError(f"policy {name!r}: takes no parameters, found {sorted(params)}")
        return cls()
    return cls(_build_config(config_cls, params, f"policy {name!r}"))


def _build_config(config_cls, params: dict, where: str):
    known = {f.name for f in fields(config_cls)}
    unknown = sorted(set(params) - known)
    if unknown:
        raise ValueError(f"{where}: unknown parameter(s) {unknown}; expected some of {sorted(known)}")
    if isinstance(params.get("escape"), Mapping):
        params["escape"] = _build_config(EscapeConfig, dict(params["escape"]), f"{where}.escape")
    return config_cls(**params)


def policy_params(policy) -> dict[str, object]:
    """The parameters of ``policy`` as a plain dict (for RunInfo and reports); {} for ``none``."""
    config = getattr(policy, "config", None)
    if config is None:
        return {}
    return _config_dict(config)


def _config_dict(config) -> dict[str, object]:
    out = {}
    for f in fields(config):
        v = getattr(config, f.name)
        out[f.name] = _config_dict(v) if hasattr(v, "__dataclass_fields__") else v
    return out
