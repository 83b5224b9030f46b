"""Gymnasium environments of the testbed (docs/env.md). Importing this package (``import sim`` does) registers
the ids below with Gymnasium; the env classes load only when an env is made (``sim.envs.avoid``), so the import
stays cheap (no MuJoCo world, no GL context, no detector).

``gymnasium.make("uavtb/Avoid-v0")`` after ``import sim``, or ``gymnasium.make("sim.envs:uavtb/Avoid-v0")`` (the
module path before the colon makes Gymnasium import this package first).

| id | observation | detector | camera |
|---|---|---|---|
| ``uavtb/Avoid-v0`` | tracks | oracle (physics only, no rendering) | - |
| ``uavtb/AvoidDetector-v0`` | tracks | sw-carry | 640x480 |
| ``uavtb/AvoidImage-v0`` | image + mask channel | sw-carry | 320x240 |
| ``uavtb/AvoidDict-v0`` | tracks and image + mask | sw-carry | 320x240 |

Each is ``cc_crossing_uav`` at one camera frame per step; ``max_episode_steps`` is that scenario's frame count
less one (the steps to its last frame). Every constructor argument of ``AvoidEnv`` can be passed to ``make``.
"""

from __future__ import annotations

import math

ENTRY_POINT = "sim.envs.avoid:AvoidEnv"
#: The default scenario's steps to its last frame at one frame per step: cc_crossing_uav, 11 s at 30 Hz.
_DEFAULT_SCENARIO_S, _DEFAULT_RATE_HZ = 11.0, 30.0
DEFAULT_MAX_EPISODE_STEPS = int(math.floor(_DEFAULT_SCENARIO_S * _DEFAULT_RATE_HZ + 1e-9))

#: id -> constructor kwargs of AvoidEnv.
ENV_IDS: dict[str, dict[str, object]] = {
    "uavtb/Avoid-v0": {},
    "uavtb/AvoidDetector-v0": {"detector": "sw-carry"},
    "uavtb/AvoidImage-v0": {"detector": "sw-carry", "observation_mode": "image", "image_mask": True,
                            "camera_size": (320, 240)},
    "uavtb/AvoidDict-v0": {"detector": "sw-carry", "observation_mode": "dict", "image_mask": True,
                           "camera_size": (320, 240)},
}


def _register() -> None:
    from gymnasium.envs.registration import register, registry

    for env_id, kwargs in ENV_IDS.items():
        if env_id not in registry:  # importing both ``sim`` and ``sim.envs`` registers once
            register(id=env_id, entry_point=ENTRY_POINT, kwargs=dict(kwargs),
                     max_episode_steps=DEFAULT_MAX_EPISODE_STEPS)


_register()
