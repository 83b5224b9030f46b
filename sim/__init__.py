"""The MuJoCo world, sensors, controller and CLI of the testbed.

``sim.gl`` is imported first: it picks the headless OpenGL backend before anything imports ``mujoco``. Then
``sim.envs`` registers the Gymnasium environments (``uavtb/Avoid-v0`` and its variants; docs/env.md), without
importing the env classes.
"""

from sim import gl as _gl  # noqa: I001,F401  (first, for its side effect: sets MUJOCO_GL when the user has not)
from sim import envs as _envs  # noqa: F401  (side effect: registers the Gymnasium ids)
