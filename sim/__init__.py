"""The MuJoCo world, sensors, controller and CLI of the testbed.

``sim.gl`` is imported first: it picks the headless OpenGL backend before anything imports ``mujoco``.
"""

from sim import gl as _gl  # noqa: F401  (side effect: sets MUJOCO_GL when the user has not)
