"""What ``uavtb run`` shows of a closed-loop run: an annotated MP4, matplotlib plots and a terminal table.

* ``AnnotatedVideoWriter``: a frame callback of the loop runner; draws each ``LoopFrame`` (``annotate_loop_frame``)
  and writes the MP4 (OpenCV 'mp4v', ``sim.export.open_mp4_writer``), read back on ``close``.
* ``side_by_side``: two runs' videos next to each other (``make demo``: unequipped | equipped).
* ``plot_separation``, ``plot_timeline``, ``plot_paths``: one PNG each from the runner's image-less traces
  (``LoopFrame.without_images``). Figures are built with ``matplotlib.figure.Figure`` and saved through its Agg
  canvas: no pyplot, no display, no global backend switch.
* ``summary_table``: aligned plain-text columns for the printed summary.

Everything shown is computed from the true states in the frames (separation centre to centre, m) or read from
what the loop recorded (detections, tracks, alerts, commands); nothing here scores a run (that is
``sim.loop.daa``).

Colours in the video (BGR), drawn as nested outlines around each object so that none hides another: the ground
truth 1 px outside the true box (``sim.export.annotate``: red for UAVs, light blue for birds), a detection
``DETECTION_MARGIN_PX`` outside (green), a track ``TRACK_MARGIN_PX`` outside (amber; solid when confirmed, dashed
while tentative, a cross at its predicted bearing while coasting), the threat ``THREAT_MARGIN_PX`` outside
(magenta). Boxes smaller than ``MIN_DRAWN_PX`` are drawn as that size around their centre.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import LogFormatter

from detector.errors import UavtbError
from detector.types import Box, CameraFrame, IntruderKind
from sim.export import VideoWriteError, annotate, open_mp4_writer, verify_video
from sim.loop.daa import box_owner
from sim.loop.types import LoopFrame, Track, TrackStatus

DETECTION_BGR = (0, 220, 0)
TRACK_BGR = (0, 200, 255)
THREAT_BGR = (255, 0, 255)
TEXT_BGR = (255, 255, 255)
ALERT_TEXT_BGR = (80, 80, 255)
SKY_GREY_BGR = (205, 195, 185)  # the canvas of a physics-only run (no image rendered)
DETECTION_MARGIN_PX = 4
TRACK_MARGIN_PX = 7
THREAT_MARGIN_PX = 10
MIN_DRAWN_PX = 12  # as sim.export.annotate: a box of a few pixels is invisible in a video
MASK_INSET_FRACTION = 0.25  # the mask inset's width, as a share of the image width
BANNER_PX = 28  # side_by_side: the label strip above each video

_FONT = cv2.FONT_HERSHEY_SIMPLEX
# matplotlib colours: intruders (tab10 without the red/orange/grey the volumes use), runs' line styles, volumes
_INTRUDER_COLOURS = ("tab:blue", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
_RUN_STYLES = ("-", "--", ":", "-.")
_RUN_COLOURS = ("black", "darkorange", "crimson", "teal")
_BAND_COLOURS = ("tab:red", "tab:orange", "gold", "tab:gray", "silver")


class ReportError(UavtbError, ValueError):
    """An input to a report (a trace, a frame, a table) is malformed: names it, what was expected and found."""


# ---------------------------------------------------------------------------------------------------- geometry


@dataclass(frozen=True)
class SeparationSeries:
    """One intruder's separation from the ego over a run, from the true positions.

    ``t_s`` (N,) frame times; ``ego_m`` and ``intruder_m`` (N, 3) world positions (m) at those frames. Derived:
    ``distance_m`` (N,) centre to centre, ``horizontal_m`` (N,), ``vertical_m`` (N,) (absolute height difference),
    ``closest`` the index of the smallest ``distance_m``.
    """

    object_id: int
    kind: IntruderKind
    t_s: np.ndarray
    ego_m: np.ndarray
    intruder_m: np.ndarray

    @property
    def distance_m(self) -> np.ndarray:
        return np.linalg.norm(self.intruder_m - self.ego_m, axis=1)

    @property
    def horizontal_m(self) -> np.ndarray:
        d = self.intruder_m - self.ego_m
        return np.hypot(d[:, 0], d[:, 1])

    @property
    def vertical_m(self) -> np.ndarray:
        return np.abs(self.intruder_m[:, 2] - self.ego_m[:, 2])

    @property
    def closest(self) -> int:
        return int(np.argmin(self.distance_m))

    def inside(self, horizontal_m: float, vertical_m: float) -> np.ndarray:
        """(N,) bool: the intruder's centre is inside the cylinder of that radius and half-height (m) around the
        ego's centre (the volume test of a DAA profile, centre to centre)."""
        return (self.horizontal_m < horizontal_m) & (self.vertical_m < vertical_m)


def _check_trace(name: str, trace: Sequence[LoopFrame]) -> None:
    if len(trace) == 0:
        raise ReportError(f"{name}: expected at least one LoopFrame, found an empty trace")
    bad = next((f for f in trace if not isinstance(f, LoopFrame)), None)
    if bad is not None:
        raise ReportError(f"{name}: expected LoopFrame items, found {type(bad).__name__}")


def _check_traces(name: str, traces: Mapping[str, Sequence[LoopFrame]]) -> None:
    if len(traces) == 0:
        raise ReportError(f"{name}: expected at least one labelled trace, found none")
    for label, trace in traces.items():
        _check_trace(f"{name}[{label!r}]", trace)


def separation_series(trace: Sequence[LoopFrame]) -> dict[int, SeparationSeries]:
    """Per intruder (object id, in order of first appearance): its separation from the ego over ``trace``, over
    the frames whose ``step.intruders`` list it."""
    _check_trace("separation_series: trace", trace)
    rows: dict[int, list[tuple[float, np.ndarray, np.ndarray]]] = {}
    kinds: dict[int, IntruderKind] = {}
    for f in trace:
        for s in f.step.intruders:
            rows.setdefault(s.object_id, []).append((f.t_s, f.step.ego.position_m, s.position_m))
            kinds[s.object_id] = s.kind
    out = {}
    for oid, r in rows.items():
        out[oid] = SeparationSeries(oid, kinds[oid], np.array([x[0] for x in r], float),
                                    np.array([x[1] for x in r], float), np.array([x[2] for x in r], float))
    return out


def nearest_separation(frame: LoopFrame) -> tuple[int, float] | None:
    """(object id, centre-to-centre distance in m) of the intruder nearest the ego at this frame, from the true
    positions; None when the frame has no intruder."""
    ego = np.asarray(frame.step.ego.position_m, float)
    best = None
    for s in frame.step.intruders:
        d = float(np.linalg.norm(np.asarray(s.position_m, float) - ego))
        if best is None or d < best[1]:
            best = (s.object_id, d)
    return best


@dataclass(frozen=True)
class IntruderTimeline:
    """What the loop knew of one intruder, frame by frame: each array (N,) bool over the trace's frames.

    ``in_view``: the ground truth lists it in the frame. ``detected``: a detection box belongs to it.
    ``tracked``: a confirmed (or coasting) track is on it. ``alerted``: the alert names it (``object_ids``) or
    names a track on it. A box belongs to the intruder whose true box it overlaps with the largest IoU, as the DAA
    monitor attributes it (``sim.loop.daa.box_owner``); a track is *on* the intruder its box belongs to, and while
    it has no box (coasting, or the intruder out of view) it stays on the intruder it was last on.
    ``t_closest_s``: the time of closest approach (true positions, centre to centre); None when the intruder's
    state is in no frame.
    """

    object_id: int
    t_s: np.ndarray
    in_view: np.ndarray
    detected: np.ndarray
    tracked: np.ndarray
    alerted: np.ndarray
    t_closest_s: float | None


def intruder_timelines(trace: Sequence[LoopFrame]) -> dict[int, IntruderTimeline]:
    """Per intruder (object id, sorted) the timeline of ``IntruderTimeline``, over every frame of ``trace``."""
    _check_trace("intruder_timelines: trace", trace)
    ids = sorted({s.object_id for f in trace for s in f.step.intruders}
                 | {o.object_id for f in trace for o in f.step.frame.objects})
    n = len(trace)
    col = {oid: k for k, oid in enumerate(ids)}
    in_view, detected, tracked, alerted = (np.zeros((n, len(ids)), bool) for _ in range(4))
    track_on: dict[int, int] = {}  # track id -> the object id it was last on
    for i, f in enumerate(trace):
        objects = f.step.frame.objects
        for o in objects:
            in_view[i, col[o.object_id]] = True
        for b in f.detections.boxes:  # attributed as the DAA monitor does (sim.loop.daa.box_owner)
            if (oid := box_owner(b, objects)) is not None:
                detected[i, col[oid]] = True
        for tr in f.tracks:
            if tr.box is not None:
                if (oid := box_owner(tr.box, objects)) is not None:
                    track_on[tr.track_id] = oid
                else:
                    track_on.pop(tr.track_id, None)
            oid = track_on.get(tr.track_id)
            if oid is not None and tr.confirmed:
                tracked[i, col[oid]] = True
        if f.alert is not None:
            for oid in f.alert.object_ids:
                if oid in col:
                    alerted[i, col[oid]] = True
            for tid in f.alert.track_ids:
                oid = track_on.get(tid)
                if oid is not None:
                    alerted[i, col[oid]] = True
    series = separation_series(trace)
    t = np.array([f.t_s for f in trace], float)
    out = {}
    for oid in ids:
        s = series.get(oid)
        k = col[oid]
        out[oid] = IntruderTimeline(oid, t, in_view[:, k], detected[:, k], tracked[:, k], alerted[:, k],
                                    None if s is None else float(s.t_s[s.closest]))
    return out


# ------------------------------------------------------------------------------------------------------ video


def _outline(box: Box, margin_px: int) -> tuple[tuple[int, int], tuple[int, int]]:
    """Corners of the outline drawn ``margin_px`` outside ``box`` (at least ``MIN_DRAWN_PX`` wide and high)."""
    pad_x = max(0, (MIN_DRAWN_PX - box.width_px) // 2)
    pad_y = max(0, (MIN_DRAWN_PX - box.height_px) // 2)
    return ((box.x0 - pad_x - margin_px, box.y0 - pad_y - margin_px),
            (box.x1 + pad_x + margin_px, box.y1 + pad_y + margin_px))


def _dashed_rectangle(img: np.ndarray, p0: tuple[int, int], p1: tuple[int, int], colour, dash_px: int = 4) -> None:
    (x0, y0), (x1, y1) = p0, p1
    for x in range(x0, x1 + 1, 2 * dash_px):
        xe = min(x + dash_px - 1, x1)
        cv2.line(img, (x, y0), (xe, y0), colour, 1)
        cv2.line(img, (x, y1), (xe, y1), colour, 1)
    for y in range(y0, y1 + 1, 2 * dash_px):
        ye = min(y + dash_px - 1, y1)
        cv2.line(img, (x0, y), (x0, ye), colour, 1)
        cv2.line(img, (x1, y), (x1, ye), colour, 1)


def _project_bearing(track: Track, frame: CameraFrame) -> tuple[int, int] | None:
    """Pixel of the track's line of sight in this frame's camera (true pose), or None when it is behind the
    camera or the frame has no pose."""
    if frame.pose is None or frame.intrinsics is None:
        return None
    d = frame.pose.rotation_world_from_cam.T @ track.line_of_sight_world()
    if d[2] <= 1e-6:
        return None
    k = frame.intrinsics
    u, v = k.fx_px * d[0] / d[2] + k.cx_px, k.fy_px * d[1] / d[2] + k.cy_px
    if not (abs(u) < 1e5 and abs(v) < 1e5):
        return None
    return round(u), round(v)


def _tau_text(tau_s: float) -> str:
    return "tau inf" if not math.isfinite(tau_s) else f"tau {tau_s:.1f}s"


def _plain_image(frame: LoopFrame) -> np.ndarray:
    """The frame's image as BGR (H, W, 3) uint8, a copy; a physics-only frame (no image) gets a sky-grey canvas
    of the intrinsics' size."""
    cam = frame.step.frame
    if cam.rgb is not None:
        return cv2.cvtColor(cam.rgb, cv2.COLOR_RGB2BGR)
    if cam.gray.size:
        return cv2.cvtColor(cam.gray, cv2.COLOR_GRAY2BGR)
    k = cam.intrinsics
    if k is None:
        raise ReportError(f"frame {cam.index}: expected an image or camera intrinsics to size the canvas, "
                          f"found neither")
    canvas = np.empty((k.height_px, k.width_px, 3), np.uint8)
    canvas[:] = SKY_GREY_BGR
    return canvas


def _command_text(frame: LoopFrame) -> str:
    c = frame.applied
    if c is None:
        return "cmd MISSION"
    v = c.velocity_mps
    return f"cmd v {v[0]:+.1f} {v[1]:+.1f} {v[2]:+.1f} m/s yaw {c.yaw_rate_radps:+.2f} rad/s"


def _draw_panel(img: np.ndarray, lines: Sequence[tuple[str, tuple[int, int, int]]], scale: float) -> None:
    """Text lines at the top left on a darkened background."""
    sizes = [cv2.getTextSize(t, _FONT, scale, 1)[0] for t, _ in lines]
    line_h = max(h for _, h in sizes) + 6
    w = min(img.shape[1], max(s[0] for s in sizes) + 10)
    h = min(img.shape[0], line_h * len(lines) + 6)
    img[:h, :w] = (img[:h, :w] * 0.45).astype(np.uint8)
    for k, (text, colour) in enumerate(lines):
        cv2.putText(img, text, (5, (k + 1) * line_h), _FONT, scale, colour, 1, cv2.LINE_AA)


def _draw_mask_inset(img: np.ndarray, mask: np.ndarray, scale: float) -> None:
    """The detector's mask, white on black, scaled to ``MASK_INSET_FRACTION`` of the width, at the bottom right."""
    h, w = img.shape[:2]
    iw = max(8, round(w * MASK_INSET_FRACTION))
    ih = max(6, round(h * iw / w))
    # INTER_AREA keeps a one-pixel blob visible as grey rather than dropping it
    inset = cv2.resize(mask.astype(np.uint8) * 255, (iw, ih), interpolation=cv2.INTER_AREA)
    x0, y0 = w - iw - 6, h - ih - 6
    img[y0:y0 + ih, x0:x0 + iw] = inset[:, :, None]
    cv2.rectangle(img, (x0 - 1, y0 - 1), (x0 + iw, y0 + ih), TEXT_BGR, 1)
    cv2.putText(img, "mask", (x0 + 3, y0 + ih - 4), _FONT, scale * 0.8, (0, 160, 255), 1, cv2.LINE_AA)


def annotate_loop_frame(frame: LoopFrame, title: str = "") -> np.ndarray:
    """BGR image (H, W, 3) uint8 of one loop frame with everything the video shows (module docstring): the
    ground truth, detections, tracks (id, τ), the threat, a text panel (title, applied command, separation to the
    nearest intruder, alert, crash) and the detector's mask inset (when the mask has the image's shape)."""
    img = _plain_image(frame)
    cam = frame.step.frame
    h, w = img.shape[:2]
    scale = max(0.35, w / 1600.0)  # as sim.export.annotate
    mask = frame.detections.mask
    if mask.shape == (h, w):  # first: the outlines and the ground truth stay visible over it
        _draw_mask_inset(img, mask, scale)
    for b in frame.detections.boxes:
        cv2.rectangle(img, *_outline(b, DETECTION_MARGIN_PX), DETECTION_BGR, 1)
    threat_tracks = set(frame.alert.track_ids) if frame.alert is not None else set()
    threat_objects = set(frame.alert.object_ids) if frame.alert is not None else set()
    for tr in frame.tracks:
        label = f"T{tr.track_id} {_tau_text(tr.tau_s)}" + ("" if tr.confirmed else "?")
        if tr.box is not None:
            p0, p1 = _outline(tr.box, TRACK_MARGIN_PX)
            if tr.status is TrackStatus.TENTATIVE:
                _dashed_rectangle(img, p0, p1, TRACK_BGR)
            else:
                cv2.rectangle(img, p0, p1, TRACK_BGR, 2)
            if tr.track_id in threat_tracks:
                cv2.rectangle(img, *_outline(tr.box, THREAT_MARGIN_PX), THREAT_BGR, 2)
            anchor = (p0[0], p1[1] + 14)
        else:
            px = _project_bearing(tr, cam)
            if px is None or not (0 <= px[0] < w and 0 <= px[1] < h):
                continue
            colour = THREAT_BGR if tr.track_id in threat_tracks else TRACK_BGR
            cv2.drawMarker(img, px, colour, cv2.MARKER_TILTED_CROSS, 14, 2)
            anchor = (px[0] - 10, px[1] + 20)
        cv2.putText(img, label, anchor, _FONT, scale, TRACK_BGR, 1, cv2.LINE_AA)
    for o in cam.objects:
        if o.object_id in threat_objects:
            cv2.rectangle(img, *_outline(o.box, THREAT_MARGIN_PX), THREAT_BGR, 2)
    # the ground truth last (sim.export.annotate: boxes, labels, time), so its labels stay on top of the outlines
    img = annotate(dataclasses.replace(cam, rgb=cv2.cvtColor(img, cv2.COLOR_BGR2RGB)),
                   label_offset_px=THREAT_MARGIN_PX + 1)
    lines: list[tuple[str, tuple[int, int, int]]] = []
    if title:
        lines.append((title, TEXT_BGR))
    lines.append((_command_text(frame), TEXT_BGR))
    near = nearest_separation(frame)
    lines.append(("sep -- (no intruder)" if near is None else f"sep #{near[0]} {near[1]:.1f} m", TEXT_BGR))
    if frame.alert is not None:
        names = [f"T{t}" for t in frame.alert.track_ids] + [f"#{o}" for o in frame.alert.object_ids]
        lines.append(("ALERT " + " ".join(names), ALERT_TEXT_BGR))
    if frame.step.crash is not None:
        lines.append((f"CRASH {frame.step.crash.what}", ALERT_TEXT_BGR))
    _draw_panel(img, lines, scale)
    return img


class AnnotatedVideoWriter:
    """The annotated MP4 of a closed-loop run: a frame callback (``writer(frame)``) and a context manager.

    Each call draws the ``LoopFrame`` (``annotate_loop_frame``; a physics-only frame on a sky-grey canvas) and
    appends it to ``path`` at ``fps`` frames per second; the video takes the first frame's size and every later
    frame must have it. ``close()`` (also on leaving the ``with`` block without an exception) finalises the file
    and reads it back: it returns the number of frames decoded and raises ``VideoWriteError`` when that differs
    from the number written or when no frame was written. ``title`` is shown in the text panel (e.g. the run's
    label).
    """

    def __init__(self, path: Path, fps: float, title: str = ""):
        if not (isinstance(fps, numbers.Real) and math.isfinite(fps) and fps > 0):
            raise ReportError(f"AnnotatedVideoWriter: fps: expected a positive number, found {fps!r}")
        self.path = Path(path)
        self.fps = float(fps)
        self.title = title
        self.n_frames = 0
        self._video: cv2.VideoWriter | None = None
        self._size_wh: tuple[int, int] | None = None
        self._closed = False

    def __enter__(self) -> AnnotatedVideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:  # keep the original error: release the file, skip the read-back
            self._release()
            self._closed = True

    def __call__(self, frame: LoopFrame) -> None:
        if self._closed:
            raise VideoWriteError(f"{self.path}: expected an open video, found it closed")
        img = annotate_loop_frame(frame, self.title)
        size = (img.shape[1], img.shape[0])
        if self._video is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._video = open_mp4_writer(self.path, self.fps, size)
            self._size_wh = size
        elif size != self._size_wh:
            raise VideoWriteError(f"{self.path}: frame {frame.step.frame.index}: expected {self._size_wh[0]}x"
                                  f"{self._size_wh[1]} px like the first frame, found {size[0]}x{size[1]}")
        self._video.write(img)
        self.n_frames += 1

    def _release(self) -> None:
        if self._video is not None:
            self._video.release()
            self._video = None

    def close(self) -> int:
        """Finalise and verify the MP4; returns the number of frames read back. Idempotent."""
        if self._closed:
            return self.n_frames
        self._release()
        self._closed = True
        if self.n_frames == 0:
            raise VideoWriteError(f"{self.path}: expected at least one frame written, found none")
        n = verify_video(self.path)
        if n != self.n_frames:
            raise VideoWriteError(f"{self.path}: expected {self.n_frames} frames to read back, found {n}")
        return n


class _HeldVideo:
    """Frames of an MP4 one at a time (a run's video does not fit in memory as a list); after the last frame it
    keeps returning the last one (``done`` then True)."""

    def __init__(self, path: Path):
        self.path = path
        self._cap = cv2.VideoCapture(str(path))
        if not self._cap.isOpened():
            raise VideoWriteError(f"{path}: expected a playable MP4, found a file OpenCV cannot open")
        self.fps = float(self._cap.get(cv2.CAP_PROP_FPS))
        ok, self.frame = self._cap.read()
        if not ok:
            self.close()
            raise VideoWriteError(f"{path}: expected at least one decodable frame, found none")
        self.done = False

    def advance(self) -> None:
        if not self.done:
            ok, img = self._cap.read()
            if ok:
                self.frame = img
            else:
                self.done = True

    def close(self) -> None:
        self._cap.release()


def side_by_side(left: Path, right: Path, out: Path, labels: tuple[str, str] = ("unequipped", "equipped")) -> int:
    """Write ``out``: the videos ``left`` and ``right`` next to each other, frame by frame, each under a
    ``BANNER_PX`` label strip (``labels``); the shorter is padded with its last frame, a lower one with black
    below. Size: (w_left + w_right) × (max height + ``BANNER_PX``); frame rate: the left video's. Streams both
    inputs (a frame of each in memory). Returns the number of frames written (verified by reading ``out``
    back)."""
    a = _HeldVideo(Path(left))
    try:
        b = _HeldVideo(Path(right))
    except VideoWriteError:
        a.close()
        raise
    out = Path(out)
    try:
        if not (math.isfinite(a.fps) and a.fps > 0):
            raise VideoWriteError(f"{left}: expected a positive frame rate, found {a.fps!r}")
        (ha, wa), (hb, wb) = a.frame.shape[:2], b.frame.shape[:2]
        height = max(ha, hb) + BANNER_PX
        out.parent.mkdir(parents=True, exist_ok=True)
        canvas = np.zeros((height, wa + wb, 3), np.uint8)
        scale = max(0.45, (wa + wb) / 2400.0)
        for x0, w, text in ((0, wa, labels[0]), (wa, wb, labels[1])):
            (tw, th), _ = cv2.getTextSize(text, _FONT, scale, 1)
            cv2.putText(canvas, text, (x0 + max(4, (w - tw) // 2), (BANNER_PX + th) // 2), _FONT, scale, TEXT_BGR,
                        1, cv2.LINE_AA)
        video = open_mp4_writer(out, a.fps, (wa + wb, height))
        n = 0
        try:
            while not (a.done and b.done):
                canvas[BANNER_PX:BANNER_PX + ha, :wa] = a.frame
                canvas[BANNER_PX:BANNER_PX + hb, wa:] = b.frame
                video.write(canvas)
                n += 1
                a.advance()
                b.advance()
        finally:
            video.release()
    finally:
        a.close()
        b.close()
    got = verify_video(out)
    if got != n:
        raise VideoWriteError(f"{out}: expected {n} frames to read back, found {got}")
    return n


# ------------------------------------------------------------------------------------------------------ plots


def _save(fig: Figure, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", dpi=110)
    return path


def _plain_log_ticks(axis, linthresh: float | None = None) -> None:
    """Plain numbers (2, 5, 20, ...) on a log or symlog axis, minor ticks labelled when few decades show:
    more readable than the default 2×10¹, and it skips mathtext, which dominates a plot's drawing time."""
    kw = {} if linthresh is None else {"linthresh": linthresh}
    axis.set_major_formatter(LogFormatter(labelOnlyBase=False, **kw))
    axis.set_minor_formatter(LogFormatter(labelOnlyBase=False, minor_thresholds=(2, 0.4), **kw))


def _label_axes(ax, xlabel: str, ylabel: str, title: str, *, legend: bool = True) -> None:
    """Axis labels, title, a light grid and (``legend``) a legend when something is labelled."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="best")


def _intruder_label(s: SeparationSeries) -> str:
    return f"{s.kind.value} #{s.object_id}"


def plot_separation(traces: Mapping[str, Sequence[LoopFrame]], bands: Sequence[tuple[str, float, float]],
                    path: Path) -> Path:
    """PNG of the separation (true positions, centre to centre, m) per labelled run and intruder.

    Top: 3-D separation against time (log scale), with a band from 0 to each volume's horizontal size, and a
    triangle where the intruder first enters each volume (``SeparationSeries.inside``). Bottom: horizontal
    against vertical separation over the run, each volume a rectangle (horizontal_m × vertical_m, from the
    origin): the curve inside a rectangle is the time spent inside that volume. ``bands``: (name, horizontal_m,
    vertical_m) per volume (``sim.loop.daa``'s profiles). Closest approach marked with a dot. Returns ``path``.
    """
    _check_traces("plot_separation: traces", traces)
    for b in bands:
        if len(b) != 3 or not all(isinstance(x, numbers.Real) and x > 0 for x in b[1:]):
            raise ReportError(f"plot_separation: bands: expected (name, horizontal_m > 0, vertical_m > 0), "
                              f"found {b!r}")
    bands = sorted(bands, key=lambda b: (b[1], b[2]))
    series = {label: separation_series(tr) for label, tr in traces.items()}
    ids = sorted({oid for s in series.values() for oid in s})
    fig = Figure(figsize=(10, 9), layout="constrained")
    ax_t, ax_hv = fig.subplots(2, 1, height_ratios=(1.0, 1.1))
    band_colour = {b[0]: _BAND_COLOURS[k % len(_BAND_COLOURS)] for k, b in enumerate(bands)}
    for name, h_m, v_m in reversed(bands):  # the largest first, the smaller drawn over it
        ax_t.axhspan(0.0, h_m, color=band_colour[name], alpha=0.15, lw=0,
                     label=f"{name}: {h_m:g} m horizontal")
        ax_hv.add_patch(Rectangle((0.0, 0.0), h_m, v_m, facecolor=band_colour[name], alpha=0.2,
                                  edgecolor=band_colour[name], lw=1.5, label=f"{name}: {h_m:g} m x {v_m:g} m"))
    d_min = math.inf
    entered_any = False
    for r, (label, by_id) in enumerate(series.items()):
        ls = _RUN_STYLES[r % len(_RUN_STYLES)]
        for oid, s in by_id.items():
            c = _INTRUDER_COLOURS[ids.index(oid) % len(_INTRUDER_COLOURS)]
            d, k = s.distance_m, s.closest
            d_min = min(d_min, float(d[k]))
            name = f"{label}, {_intruder_label(s)}"
            ax_t.plot(s.t_s, d, ls=ls, color=c, lw=1.5, label=name)
            ax_t.plot(s.t_s[k], d[k], "o", color=c, ms=6)
            ax_t.annotate(f"{d[k]:.1f} m", (s.t_s[k], d[k]), textcoords="offset points", xytext=(5, -12),
                          fontsize=8, color=c)
            for bname, h_m, v_m in bands:
                entered = np.flatnonzero(s.inside(h_m, v_m))
                if entered.size:
                    j = entered[0]
                    ax_t.plot(s.t_s[j], d[j], "v", color=band_colour[bname], mec="black", ms=8)
                    entered_any = True
            ax_hv.plot(s.horizontal_m, s.vertical_m, ls=ls, color=c, lw=1.5, label=name)
            ax_hv.plot(s.horizontal_m[k], s.vertical_m[k], "o", color=c, ms=6)
    if entered_any:
        ax_t.plot([], [], "v", color="white", mec="black", ms=8, label="first entry into a volume")
    ax_t.set_yscale("log")
    _plain_log_ticks(ax_t.yaxis)
    low = min([d_min] + [b[1] for b in bands])
    low = low if math.isfinite(low) else 1.0
    t_all = np.concatenate([[f.t_s for f in tr] for tr in traces.values()])
    ax_t.set_xlim(float(t_all.min()), float(t_all.max()) + 1e-6)
    if not ids:
        for ax in (ax_t, ax_hv):
            ax.text(0.5, 0.5, "no intruders in this run", transform=ax.transAxes, ha="center", va="center")
        ax_t.set_ylim(top=max([100.0] + [2.0 * b[1] for b in bands]))
        ax_hv.set_xlim(right=max([100.0] + [2.0 * b[1] for b in bands]))
        ax_hv.set_ylim(top=max([30.0] + [2.0 * b[2] for b in bands]))
    ax_t.set_ylim(bottom=max(0.1, 0.5 * low))
    _label_axes(ax_t, "time (s)", "3-D separation, centre to centre (m)",
                "Separation from the ego (closest approach: dot)")
    # symlog: linear below 1 m (a vertical separation of 0 is common), logarithmic above
    ax_hv.set_xscale("symlog", linthresh=1.0)
    ax_hv.set_yscale("symlog", linthresh=1.0)
    _plain_log_ticks(ax_hv.xaxis, 1.0)
    _plain_log_ticks(ax_hv.yaxis, 1.0)
    ax_hv.set_xlim(left=0.0)
    ax_hv.set_ylim(bottom=0.0)
    _label_axes(ax_hv, "horizontal separation (m)", "vertical separation (m)",
                "Horizontal vs vertical separation: inside a rectangle = inside that volume")
    return _save(fig, path)


def _runs(flags: np.ndarray, t_s: np.ndarray, dt_s: float) -> list[tuple[float, float]]:
    """(start, width) in s of each run of True frames, each frame lasting ``dt_s``."""
    if not flags.any():
        return []
    f = np.concatenate(([False], flags, [False])).astype(np.int8)
    starts = np.flatnonzero(np.diff(f) == 1)
    ends = np.flatnonzero(np.diff(f) == -1)  # exclusive
    return [(float(t_s[s]), float(t_s[e - 1] - t_s[s] + dt_s)) for s, e in zip(starts, ends, strict=True)]


def plot_timeline(trace: Sequence[LoopFrame], path: Path) -> Path:
    """PNG of what the loop knew of each intruder over one run (``intruder_timelines``): per object id, rows for
    the frames where it is in view, detected, tracked and alerted, and a vertical line at its closest approach;
    a top row for the frames with any alert (an alert on no intruder is a false alert). Returns ``path``."""
    _check_trace("plot_timeline: trace", trace)
    lines = intruder_timelines(trace)
    t = np.array([f.t_s for f in trace], float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0 / 30.0
    kinds = {s.object_id: s.kind for f in trace for s in f.step.intruders}
    kinds.update({o.object_id: o.kind for f in trace for o in f.step.frame.objects})
    rows = (("in view", "tab:gray"), ("detected", "tab:green"), ("tracked", "orange"), ("alerted", "magenta"))
    fig = Figure(figsize=(10, 1.2 + 1.1 * max(1, len(lines)) + 0.4), layout="constrained")
    ax = fig.subplots()
    ticks, tick_labels = [], []
    y = 0.0
    any_alert = np.array([f.alert is not None for f in trace])
    ax.broken_barh(_runs(any_alert, t, dt), (y - 0.35, 0.7), color="tab:red")
    ticks.append(y)
    tick_labels.append("any alert")
    for k, (oid, tl) in enumerate(lines.items()):
        y0 = y + 1.0
        for name, colour in rows:
            y += 1.0
            ax.broken_barh(_runs(getattr(tl, name.replace(" ", "_")), t, dt), (y - 0.35, 0.7), color=colour)
            ticks.append(y)
            kind = kinds.get(oid)
            tick_labels.append(f"{kind.value if kind else '?'} #{oid} {name}")
        if tl.t_closest_s is not None:
            ax.vlines(tl.t_closest_s, y0 - 0.5, y + 0.5, colors="black", linestyles="--",
                      label="closest approach" if k == 0 else None)
        if k < len(lines) - 1:
            ax.axhline(y + 0.5, color="black", lw=0.5)
    if not lines:
        ax.text(0.5, 0.05, "no intruders in this run", transform=ax.transAxes, ha="center", va="bottom")
    ax.set_yticks(ticks, tick_labels)
    ax.set_ylim(y + 0.6, -0.6)  # the first row on top
    ax.set_xlim(float(t[0]), float(t[-1] + dt))
    ax.set_xlabel("time (s)")
    ax.set_title("Detection, tracking and alert timeline per intruder")
    ax.grid(True, axis="x", alpha=0.3)
    if any(tl.t_closest_s is not None for tl in lines.values()):
        ax.legend(fontsize=8, loc="upper right")
    return _save(fig, path)


def along_track_m(points_m: np.ndarray, path_m: np.ndarray) -> np.ndarray:
    """(N,) along-track distance (m) of each point of ``points_m`` (N, 3): the arc length, from the start of the
    polyline ``path_m`` (M, 3), of the point of the polyline nearest to it in the horizontal plane. A path
    shorter than 1 m (a hover) has no direction: then the world x coordinate relative to its start."""
    pts = np.asarray(points_m, float)[:, :2]
    p = np.asarray(path_m, float)[:, :2]
    seg = np.diff(p, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    if seg_len.sum() < 1.0:
        return pts[:, 0] - p[0, 0]
    keep = seg_len > 1e-9
    a, seg, seg_len = p[:-1][keep], seg[keep], seg_len[keep]
    s0 = np.concatenate(([0.0], np.cumsum(seg_len)[:-1]))
    rel = pts[:, None, :] - a[None, :, :]  # (N, S, 2)
    u = np.clip(np.einsum("nsk,sk->ns", rel, seg) / seg_len**2, 0.0, 1.0)
    dist = np.linalg.norm(rel - u[..., None] * seg[None], axis=2)
    j = np.argmin(dist, axis=1)
    n = np.arange(len(pts))
    return s0[j] + u[n, j] * seg_len[j]


def plot_paths(traces: Mapping[str, Sequence[LoopFrame]], path: Path) -> Path:
    """PNG with the top view (x–y, m, equal scale) and the side view (along-track distance on the mission path
    vs altitude, m) of the ego's true path per labelled run, the mission path (from the first run), each
    intruder's true path (from the first run: intruders fly their scripted trajectories whatever the ego does)
    and, per run and intruder, the two positions at closest approach joined by a thin line. Returns ``path``."""
    _check_traces("plot_paths: traces", traces)
    first = next(iter(traces.values()))
    mission = np.array([f.mission.position_m for f in first], float)
    fig = Figure(figsize=(10, 9), layout="constrained")
    ax_top, ax_side = fig.subplots(2, 1, height_ratios=(1.4, 1.0))

    def draw(points: np.ndarray, *args, **kwargs) -> None:
        ax_top.plot(points[:, 0], points[:, 1], *args, **kwargs)
        ax_side.plot(along_track_m(points, mission), points[:, 2], *args, **kwargs)

    draw(mission, ":", color="gray", lw=2, label="mission path")
    first_series = separation_series(first)
    for k, s in enumerate(first_series.values()):
        c = _INTRUDER_COLOURS[k % len(_INTRUDER_COLOURS)]
        draw(s.intruder_m, "-", color=c, lw=1.2, label=f"intruder {_intruder_label(s)}")
        draw(s.intruder_m[:1], "o", color=c, ms=6)
    colour_of = {oid: _INTRUDER_COLOURS[k % len(_INTRUDER_COLOURS)] for k, oid in enumerate(first_series)}
    for r, (label, trace) in enumerate(traces.items()):
        c = _RUN_COLOURS[r % len(_RUN_COLOURS)]
        ego = np.array([f.step.ego.position_m for f in trace], float)
        draw(ego, _RUN_STYLES[r % len(_RUN_STYLES)], color=c, lw=1.6, label=f"ego, {label}")
        draw(ego[:1], "o", color=c, ms=6)
        for s in separation_series(trace).values():
            k = s.closest
            pair = np.stack([s.ego_m[k], s.intruder_m[k]])
            ci = colour_of.get(s.object_id, "black")
            draw(pair, "-", color=ci, lw=0.8)
            draw(pair[:1], "x", color=c, ms=9, mew=2)
            draw(pair[1:], "x", color=ci, ms=9, mew=2)
    ax_top.plot([], [], "x", color="black", ms=9, mew=2, label="closest approach (ego, intruder)")
    ax_top.plot([], [], "o", color="black", ms=6, label="start")
    ax_top.set_aspect("equal", adjustable="datalim")
    _label_axes(ax_top, "x (m)", "y (m)", "Top view")
    _label_axes(ax_side, "along-track distance on the mission path (m)", "altitude (m)", "Side view", legend=False)
    return _save(fig, path)


# ------------------------------------------------------------------------------------------------------ table


def _cell(value: object, fmt: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, enum.Enum):
        return str(value.value)
    if isinstance(value, float):
        return "inf" if value == math.inf else "-inf" if value == -math.inf else format(value, fmt)
    return str(value)


def summary_table(rows: Sequence[Mapping[str, object]],
                  columns: Sequence[str | tuple[str, str] | tuple[str, str, str]]) -> str:
    """A plain-text table: one header line, a rule, one line per row; columns separated by two spaces, numbers
    right-aligned, text left-aligned.

    ``columns``: per column the row key, or (key, header), or (key, header, format spec for floats, e.g.
    ".1f"; default ".2f"). Cells: a missing key or None ``-``, a bool ``yes``/``no``, an enum its value, ±inf
    ``inf``/``-inf``. A column is right-aligned when every cell that has a value is a number (int or float).
    """
    cols = []
    for c in columns:
        if isinstance(c, str):
            cols.append((c, c, ".2f"))
        elif isinstance(c, tuple) and len(c) in (2, 3) and all(isinstance(x, str) for x in c):
            cols.append((c[0], c[1], c[2] if len(c) == 3 else ".2f"))
        else:
            raise ReportError(f"summary_table: columns: expected a key or (key, header[, format]), found {c!r}")
    if not cols:
        raise ReportError("summary_table: columns: expected at least one column, found none")
    cells = [[_cell(r.get(k), fmt) for k, _, fmt in cols] for r in rows]
    numeric = [all(isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool)
                   for r in rows if r.get(k) is not None) for k, _, _ in cols]
    widths = [max([len(h)] + [len(line[j]) for line in cells]) for j, (_, h, _) in enumerate(cols)]

    def line(values: Sequence[str]) -> str:
        parts = [v.rjust(w) if num else v.ljust(w) for v, w, num in zip(values, widths, numeric, strict=True)]
        return "  ".join(parts).rstrip()

    out = [line([h for _, h, _ in cols]), "  ".join("-" * w for w in widths)]
    out += [line(c) for c in cells]
    return "\n".join(out)


# ------------------------------------------------------------------------------------------------ html
_PAGE_STYLE = ("body{font-family:sans-serif;max-width:1300px;margin:auto;padding:1em}table{border-collapse:collapse;"
               "font-size:85%}td,th{border:1px solid #bbb;padding:2px 6px}img{max-width:100%}")


def html_page_from_markdown(markdown_text: str, title: str) -> str:
    """A static HTML page of a Markdown report (the ``markdown`` package, with tables): the reports of
    ``uavtb compare`` and ``uavtb sweep`` write their ``.md`` and this page from the same text."""
    import html

    import markdown

    body = markdown.markdown(markdown_text, extensions=["tables"])
    return (f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>"
            f"{_PAGE_STYLE}</style></head><body>\n{body}\n</body></html>\n")
