"""Suite rules checked while the tests run: a test that renders must carry the ``render`` marker, so that
``-m "not render"`` really leaves every rendering test out."""

from __future__ import annotations

import sys

import pytest


@pytest.fixture(autouse=True)
def _rendering_needs_the_render_marker(request, monkeypatch):
    """Outside ``render`` tests, ``mujoco.mjr_render`` (what ``sim.gl.OffscreenRenderer`` and ``mujoco.Renderer``
    draw with) refuses with a message naming the test. Creating a GL context is not rendering (``Simulation``
    with ``render=False`` holds one). Fixtures of a wider scope are set up before this one and are not checked."""
    mj = sys.modules.get("mujoco")
    if request.node.get_closest_marker("render") is not None or mj is None:
        return
    nodeid = request.node.nodeid

    def refused(*args, **kwargs):
        raise AssertionError(f"{nodeid}: renders (mujoco.mjr_render) but is not marked `render`")

    monkeypatch.setattr(mj, "mjr_render", refused)
