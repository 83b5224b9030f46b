"""Headless OpenGL for MuJoCo: choose a backend before ``mujoco`` is imported, and own offscreen renderers.

Why this module exists
----------------------
MuJoCo's Python bindings pick their OpenGL backend once, from the ``MUJOCO_GL`` environment variable, when
``mujoco`` is first imported (``mujoco/rendering/classic/gl_context.py``). Unset, Linux gets GLFW, which needs a
display and fails on a headless machine. So this module must run before the first ``import mujoco``:
``sim/__init__.py`` imports it first, which makes every ``import sim.<anything>`` safe.

Backend choice (only when ``MUJOCO_GL`` is unset; a value the user set is always respected):

1. ``egl`` -- EGL's device platform. On these machines it runs on Mesa's llvmpipe (software) and on a GPU where
   there is one; it is the fastest headless path that needs no X server.
2. ``osmesa`` -- Mesa's off-screen software renderer, if EGL cannot initialise a device display.

The probe talks to ``libEGL`` / ``libOSMesa`` through ctypes, not through PyOpenGL: PyOpenGL fixes its platform
(``PYOPENGL_PLATFORM``) on first import, so once MuJoCo's EGL module has been imported an in-process switch to
OSMesa is impossible -- the decision has to be made before either is imported.

When no backend can create a context, :func:`create_context` raises :class:`detector.errors.RenderBackendError`
naming the fix (install the Mesa EGL/OSMesa libraries, or set ``MUJOCO_GL``).

:class:`OffscreenRenderer` is this project's one owner of a GL context + ``mujoco.MjrContext`` + ``mujoco.MjvScene``
(the same resources ``mujoco.Renderer`` holds, with an idempotent ``close()``). It exists because the camera needs
two things ``mujoco.Renderer`` does not offer: rendering a pixel-exact sub-window of the image (the segmentation
pass only renders the few pixels around intruders) and reading the raw segmentation colours without the per-frame
Python decoding ``mujoco.Renderer.render`` does (docs/rendering.md has its cost).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
from dataclasses import dataclass

from detector.errors import RenderBackendError

#: Where ``MUJOCO_GL`` came from: "environment" (the user set it), "probe" (chosen here) or "default".
BACKEND_SOURCE: str
#: Diagnostics of the probe, one line per backend tried (shown in RenderBackendError messages).
PROBE_NOTES: list[str] = []

_FIX = (
    "Fix: install Mesa's EGL and software rasteriser (Debian/Ubuntu: `apt-get install libegl1 libgl1-mesa-dri`; "
    "or OSMesa: `apt-get install libosmesa6` and set MUJOCO_GL=osmesa), or set MUJOCO_GL=glfw on a machine with a "
    "display."
)

_EGL_PLATFORM_DEVICE_EXT = 0x313F
_EGL_TRUE = 1


def _probe_egl() -> tuple[bool, str]:
    """Can EGL initialise a device display (what ``mujoco.egl`` needs)? Returns (ok, note). Never raises."""
    name = ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        lib = ctypes.CDLL(name)
    except OSError as exc:
        return False, f"egl: cannot load {name}: {exc}"
    try:
        lib.eglGetProcAddress.restype = ctypes.c_void_p
        lib.eglGetProcAddress.argtypes = [ctypes.c_char_p]
        query_addr = lib.eglGetProcAddress(b"eglQueryDevicesEXT")
        display_addr = lib.eglGetProcAddress(b"eglGetPlatformDisplayEXT")
        if not query_addr or not display_addr:
            return False, "egl: the EGL library lacks EGL_EXT_device_enumeration / EGL_EXT_platform_device"
        query_devices = ctypes.CFUNCTYPE(
            ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int)
        )(query_addr)
        get_display = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p)(
            display_addr
        )
        lib.eglInitialize.restype = ctypes.c_uint
        lib.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)]
        lib.eglTerminate.argtypes = [ctypes.c_void_p]
        devices = (ctypes.c_void_p * 16)()
        n_devices = ctypes.c_int(0)
        if query_devices(16, devices, ctypes.byref(n_devices)) != _EGL_TRUE or n_devices.value == 0:
            return False, "egl: eglQueryDevicesEXT found no EGL device"
        for i in range(n_devices.value):
            display = get_display(_EGL_PLATFORM_DEVICE_EXT, devices[i], None)
            if not display:
                continue
            major, minor = ctypes.c_int(), ctypes.c_int()
            if lib.eglInitialize(display, ctypes.byref(major), ctypes.byref(minor)) == _EGL_TRUE:
                # Hand it back: mujoco.egl initialises the same display itself later (eglInitialize after
                # eglTerminate re-initialises it), and a probe must leave no state behind.
                lib.eglTerminate(display)
                return True, f"egl: device {i} of {n_devices.value} initialised (EGL {major.value}.{minor.value})"
        return False, f"egl: none of {n_devices.value} EGL devices could be initialised"
    except (AttributeError, OSError) as exc:  # a broken or partial libEGL
        return False, f"egl: probe failed: {exc}"


def _probe_osmesa() -> tuple[bool, str]:
    """Is libOSMesa loadable with the entry points ``mujoco.osmesa`` uses? Returns (ok, note). Never raises."""
    name = ctypes.util.find_library("OSMesa") or "libOSMesa.so"
    try:
        lib = ctypes.CDLL(name)
    except OSError as exc:
        return False, f"osmesa: cannot load {name}: {exc}"
    if not hasattr(lib, "OSMesaCreateContextExt"):
        return False, f"osmesa: {name} lacks OSMesaCreateContextExt"
    return True, f"osmesa: {name} loaded"


def _choose_backend() -> tuple[str, str]:
    """Return (MUJOCO_GL value, source). Respects a value the user set; probes otherwise."""
    user = os.environ.get("MUJOCO_GL", "").strip()
    if user:
        return user.lower(), "environment"
    if sys.platform != "linux":
        return "", "default"  # macOS / Windows: MuJoCo's own default (CGL / GLFW / WGL) works headless enough
    ok, note = _probe_egl()
    PROBE_NOTES.append(note)
    if ok:
        return "egl", "probe"
    ok, note = _probe_osmesa()
    PROBE_NOTES.append(note)
    if ok:
        return "osmesa", "probe"
    # Nothing works: keep EGL so that the error, raised at the first renderer, names the fix.
    return "egl", "default"


_backend, BACKEND_SOURCE = _choose_backend()
if _backend and BACKEND_SOURCE != "environment":
    os.environ.setdefault("MUJOCO_GL", _backend)

# If mujoco was imported before this module with MUJOCO_GL unset, it picked GLFW; install the chosen backend's
# context class instead (possible as long as PyOpenGL has not fixed another platform yet).
if "mujoco" in sys.modules and BACKEND_SOURCE == "probe":
    try:
        from mujoco.rendering.classic import gl_context as _mj_gl_context  # type: ignore[import-not-found]

        if _backend == "egl":
            from mujoco.egl import GLContext as _Chosen  # type: ignore[import-not-found]
        else:
            from mujoco.osmesa import GLContext as _Chosen  # type: ignore[import-not-found]
        _mj_gl_context.GLContext = _Chosen
        sys.modules["mujoco"].GLContext = _Chosen
    except ImportError as _exc:  # pragma: no cover - depends on import order in a foreign program
        PROBE_NOTES.append(f"mujoco was imported before sim.gl and its GL backend could not be switched: {_exc}")

import mujoco  # noqa: E402  (must come after MUJOCO_GL is set)
import numpy as np  # noqa: E402


def backend() -> str:
    """The OpenGL backend MuJoCo uses in this process ("egl", "osmesa", "glfw", ...)."""
    return os.environ.get("MUJOCO_GL", "") or "default"


def create_context(width_px: int, height_px: int):
    """Create and make current a headless GL context able to hold ``width_px`` × ``height_px`` images.

    Raises RenderBackendError (naming the backend, what was tried and the fix) when none can be created.
    """
    cls = getattr(mujoco, "GLContext", None)
    try:
        if cls is None:
            raise ImportError("mujoco exposes no GLContext (MUJOCO_GL disables rendering?)")
        context = cls(width_px, height_px)
        context.make_current()
        return context
    except Exception as exc:  # ImportError, RuntimeError, OpenGL.error.Error ... all mean "no context"
        notes = "; ".join(PROBE_NOTES) or "no probe run"
        raise RenderBackendError(
            f"offscreen OpenGL: expected a context from MUJOCO_GL={backend()!r} ({BACKEND_SOURCE}), "
            f"found {type(exc).__name__}: {exc}. Probe: {notes}. {_FIX}"
        ) from exc


@dataclass(frozen=True)
class PixelRect:
    """A pixel-aligned window of an image: columns x0..x0+width-1, rows y0..y0+height-1 (row 0 = top)."""

    x0: int
    y0: int
    width: int
    height: int


class OffscreenRenderer:
    """One GL context, ``MjrContext`` and ``MjvScene`` for a model: the MuJoCo renderer the camera owns.

    ``width_px`` × ``height_px`` is the largest image it renders (the offscreen buffer is grown to fit).
    ``multisample`` turns the offscreen buffer's 4× MSAA on (``model.vis.quality.offsamples``); ``shadows``
    keeps shadow maps (``model.vis.quality.shadowsize``, 4096 if the model has 0). Both are read when the
    ``MjrContext`` is created, so this writes them into ``model.vis`` first: the camera owns those settings.
    ``min_focal_px``: the smallest focal length (pixels per radian) any camera will render with through it; where
    that magnifies a skybox everywhere, the skybox is sampled without mipmaps (same pixels, faster; see
    :meth:`_skybox_without_mipmaps`). Close with :meth:`close` (idempotent) or use as a context manager.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        width_px: int,
        height_px: int,
        *,
        multisample: bool = False,
        shadows: bool = False,
        max_geom: int = 10000,
        min_focal_px: float | None = None,
    ) -> None:
        if width_px < 1 or height_px < 1:
            raise ValueError(f"OffscreenRenderer: expected a positive image size, found {width_px}x{height_px}")
        self._gl = None
        self._con = None
        self.model = model
        self.width_px = int(width_px)
        self.height_px = int(height_px)
        vis = model.vis
        vis.global_.offwidth = max(int(vis.global_.offwidth), self.width_px)
        vis.global_.offheight = max(int(vis.global_.offheight), self.height_px)
        vis.quality.offsamples = 4 if multisample else 0
        if shadows:
            vis.quality.shadowsize = int(vis.quality.shadowsize) or 4096
        else:
            vis.quality.shadowsize = 0
        self.scene = mujoco.MjvScene(model, maxgeom=max_geom)
        self.option = mujoco.MjvOption()
        # Sites (e.g. the IMU site) are debugging aids, not things a camera sees.
        self.option.sitegroup[:] = 0
        self._gl = create_context(self.width_px, self.height_px)
        try:
            self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        except Exception as exc:  # mujoco.FatalError: e.g. an OpenGL version the renderer cannot use
            self._gl.free()
            self._gl = None
            raise RenderBackendError(
                f"offscreen OpenGL: MUJOCO_GL={backend()!r} created a context but MuJoCo could not use it: "
                f"{type(exc).__name__}: {exc}. {_FIX}"
            ) from exc
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._con)
        #: Model texture ids of the skyboxes whose minification filter was set to GL_LINEAR (see below).
        self.skybox_linear: tuple[int, ...] = ()
        if min_focal_px is not None:
            self.skybox_linear = self._skybox_without_mipmaps(float(min_focal_px))
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED

    def _skybox_without_mipmaps(self, min_focal_px: float) -> tuple[int, ...]:
        """Sample each skybox that is magnified everywhere at ``min_focal_px`` without mipmaps; return their ids.

        MuJoCo gives every texture trilinear filtering (``GL_LINEAR_MIPMAP_LINEAR``). A skybox face of F texels
        spans [-1, 1] on its cube plane, so one texel subtends at least (2 / F) / 3 rad (at the face corners,
        radially); one pixel of a pinhole camera of focal length f subtends at most 1 / f rad (at the principal
        point). With f >= 1.5 F every pixel is smaller than every texel, the texture is magnified (mip level 0,
        the ``GL_LINEAR`` magnification filter) wherever it is drawn, and a ``GL_LINEAR`` minification filter
        gives the same pixels while llvmpipe skips the per-pixel level-of-detail work of a mipmapped cube map
        (docs/rendering.md; tests/test_render_speed.py checks the pixels are identical).
        Best effort: any failure leaves MuJoCo's filter (slower, same image).
        """
        ids = [
            i for i in range(self.model.ntex)
            if int(self.model.tex_type[i]) == mujoco.mjtTexture.mjTEXTURE_SKYBOX
            and min_focal_px >= 1.5 * int(self.model.tex_width[i])
        ]  # fmt: skip
        if not ids:
            return ()
        try:
            from OpenGL import (
                GL,  # PyOpenGL: a dependency of mujoco, already loaded by its EGL/OSMesa backends
            )

            self._gl.make_current()
            for i in ids:
                GL.glBindTexture(GL.GL_TEXTURE_CUBE_MAP, int(self._con.texture[i]))
                GL.glTexParameteri(GL.GL_TEXTURE_CUBE_MAP, GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR)
            GL.glBindTexture(GL.GL_TEXTURE_CUBE_MAP, 0)
        except Exception:  # noqa: BLE001 - an optimisation only; MuJoCo's own filter stays
            return ()
        return tuple(ids)

    @property
    def closed(self) -> bool:
        return self._con is None

    def update_scene(self, data: mujoco.MjData, camera_id: int) -> None:
        """Rebuild the scene from ``data`` as seen from model camera ``camera_id``."""
        self._camera.fixedcamid = camera_id
        mujoco.mjv_updateScene(
            self.model, data, self.option, None, self._camera, mujoco.mjtCatBit.mjCAT_ALL.value, self.scene
        )

    def _require_open(self) -> None:
        if self._con is None:
            raise RuntimeError("OffscreenRenderer: render called after close()")
        self._gl.make_current()

    def render_rgb(self, out: np.ndarray, depth: np.ndarray | None = None) -> np.ndarray:
        """Render the whole image into ``out`` ((H, W, 3) uint8, C-contiguous), rows bottom-up (GL order).

        ``depth``: optional (H, W) float32, C-contiguous, filled with the OpenGL window depth in [0, 1] of the same
        render (standard perspective depth between the model's znear and zfar), also bottom-up.
        """
        self._require_open()
        if depth is not None and depth.shape != out.shape[:2]:
            raise ValueError(f"render_rgb: expected depth of shape {out.shape[:2]}, found {depth.shape}")
        rect = mujoco.MjrRect(0, 0, out.shape[1], out.shape[0])
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = False
        self.scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = False
        mujoco.mjr_render(rect, self.scene, self._con)
        mujoco.mjr_readPixels(out, depth, rect, self._con)
        return out

    def render_segment_window(self, window: PixelRect, image_w_px: int, image_h_px: int, out: np.ndarray) -> None:
        """Render the segmentation colours of ``window`` of a ``image_w_px`` × ``image_h_px`` image.

        The camera frustum is narrowed to exactly the window's pixels (an off-axis crop), so every pixel centre
        maps to the same ray as in a full render. ``out``: (window.height, window.width, 3) uint8, rows bottom-up;
        colour r + 256 g + 65536 b = scene geom segid + 1 (0 = nothing). Must follow :meth:`update_scene`.
        """
        self._require_open()
        flags = self.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        saved = []
        try:
            for cam in self.scene.camera:
                saved.append((cam.frustum_center, cam.frustum_width, cam.frustum_bottom, cam.frustum_top))
                top, bottom = cam.frustum_top, cam.frustum_bottom
                # With frustum_width 0, mjr_render derives the half width from the viewport aspect.
                half_w = cam.frustum_width if cam.frustum_width > 0 else 0.5 * (top - bottom) * image_w_px / image_h_px
                left_full = cam.frustum_center - half_w
                px_w = 2.0 * half_w / image_w_px  # near-plane width of one pixel
                px_h = (top - bottom) / image_h_px
                left = left_full + window.x0 * px_w
                right = left_full + (window.x0 + window.width) * px_w
                cam.frustum_center = 0.5 * (left + right)
                cam.frustum_width = 0.5 * (right - left)
                cam.frustum_top = top - window.y0 * px_h
                cam.frustum_bottom = top - (window.y0 + window.height) * px_h
            rect = mujoco.MjrRect(0, 0, window.width, window.height)
            mujoco.mjr_render(rect, self.scene, self._con)
            mujoco.mjr_readPixels(out, None, rect, self._con)
        finally:
            for cam, (c, w, b, t) in zip(self.scene.camera, saved, strict=False):
                cam.frustum_center, cam.frustum_width, cam.frustum_bottom, cam.frustum_top = c, w, b, t
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = False
            flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = False

    def close(self) -> None:
        """Free the GL resources. Safe to call more than once."""
        if self._con is not None:
            if self._gl is not None:
                with self._gl.as_current():
                    self._con.free()
            else:  # pragma: no cover
                self._con.free()
            self._con = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: GL libraries may already be gone
            pass
