"""Suite rules checked while the tests run: a test that creates an OpenGL context (i.e. renders) must carry the
``render`` marker, so that ``-m "not render"`` really leaves every rendering test out."""

from __future__ import annotations

import sys

import pytest


@pytest.fixture(autouse=True)
def _rendering_needs_the_render_marker(request, monkeypatch):
    """Outside ``render`` tests, MuJoCo's GL context classes (the ones ``sim.gl.create_context`` and
    ``mujoco.Renderer`` instantiate) refuse with a message naming the test. Fixtures of a wider scope are set up
    before this one and are not checked."""
    mj = sys.modules.get("mujoco")
    if request.node.get_closest_marker("render") is not None or mj is None:
        return
    nodeid = request.node.nodeid

    class Refused:
        def __init__(self, *args, **kwargs):
            raise AssertionError(f"{nodeid}: creates an OpenGL context (renders) but is not marked `render`")

    monkeypatch.setattr(mj, "GLContext", Refused, raising=False)
    gl_context = sys.modules.get("mujoco.rendering.classic.gl_context")
    if gl_context is not None:
        monkeypatch.setattr(gl_context, "GLContext", Refused, raising=False)
