"""Ego-motion compensation of the GMM model (docs/algorithm.md): signs, indices, fill, interpolation, carry."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from detector.gmm import (
    CompensationMode,
    ModifiedGmmDetector,
    carry_round,
    compensate_reference,
    make_sw,
    make_sw_carry,
    make_sw_subpix,
    split_offset,
)
from detector.params import GmmParams
from detector.types import FrameMotion

H, W = 96, 128
MARGIN = 40
# per-frame background motion, including negative, fractional and > 1 px shifts
MOTIONS = [(0.3, -0.7), (-1.6, 0.25), (2.5, -2.2), (-0.5, 1.75), (1.0, 0.0), (-2.35, -1.1), (0.0, 0.6)]


def _texture(seed: int = 0, sigma: float = 3.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = cv2.GaussianBlur(rng.normal(0, 1, (H + 2 * MARGIN, W + 2 * MARGIN)).astype(np.float32), (0, 0), sigma)
    return cv2.normalize(t, None, 30.0, 220.0, cv2.NORM_MINMAX)


def _view(tex: np.ndarray, cx: float, cy: float) -> np.ndarray:
    """The frame when the background has moved by (cx, cy) in total: image(u, v) = tex(u - cx, v - cy), float."""
    m = np.float32([[1, 0, MARGIN - cx], [0, 1, MARGIN - cy]])
    return cv2.warpAffine(tex, m, (W, H), flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP)


def test_split_offset_eqs_10_11():
    for p in (-2.35, -1.0, -0.2, 0.0, 0.4, 1.0, 2.5):
        i, f = split_offset(p)
        assert 0.0 <= f < 1.0 and i - f == pytest.approx(p) and i == int(np.ceil(p))


def test_reference_compensation_matches_shifted_background():
    """M'(u, v) = M(u - dx, v - dy): a model holding the previous frame, compensated by the true motion, equals the
    current frame within interpolation error, for negative, fractional and multi-pixel shifts."""
    tex = _texture()
    p = GmmParams()
    cx = cy = 0.0
    for dx, dy in MOTIONS:
        prev = _view(tex, cx, cy)
        cx, cy = cx + dx, cy + dy
        cur = _view(tex, cx, cy)
        m = np.repeat(prev[..., None], 3, axis=2)
        w = np.tile(np.float32([1, 0, 0]), (H, W, 1))
        v = np.full((H, W, 3), 50.0, np.float32)
        _, m2, _ = compensate_reference(w, m, v, np.clip(cur, 0, 255).astype(np.uint8), FrameMotion(dx, dy), p)
        inner = (slice(4, H - 4), slice(4, W - 4))
        err = np.abs(m2[..., 0] - cur)[inner]
        assert err.mean() < 1.0 and err.max() < 4.0, (dx, dy, err.mean(), err.max())
        # and it is exactly bilinear resampling at (u - dx, v - dy): OpenCV's independent implementation agrees
        bil = cv2.warpAffine(prev, np.float32([[1, 0, dx], [0, 1, dy]]), (W, H), flags=cv2.INTER_LINEAR)
        np.testing.assert_allclose(m2[..., 0][inner], bil[inner], atol=2e-3)
        # the test can fail: the opposite sign is far off
        _, bad, _ = compensate_reference(w, m, v, cur.astype(np.uint8), FrameMotion(-dx, -dy), p)
        assert np.abs(bad[..., 0] - cur)[inner].mean() > 3 * max(err.mean(), 0.5)


def test_integer_shift_is_exact_copy_and_fill_rules():
    rng = np.random.default_rng(1)
    p = GmmParams()
    w = rng.random((H, W, 3)).astype(np.float32)
    m = rng.random((H, W, 3)).astype(np.float32) * 255
    v = rng.random((H, W, 3)).astype(np.float32) * 100 + 16
    frame = rng.integers(0, 256, (H, W)).astype(np.uint8)
    for dx, dy in [(3, -2), (-4, 5), (0, 0)]:
        for mode in (CompensationMode.INTERPOLATE, CompensationMode.CARRY):
            w2, m2, v2 = compensate_reference(w, m, v, frame, FrameMotion(dx, dy), p, mode)
            # interior: an exact copy M'(u, v) = M(u - dx, v - dy)
            r0, r1 = max(0, dy), H + min(0, dy)
            c0, c1 = max(0, dx), W + min(0, dx)
            np.testing.assert_array_equal(m2[r0:r1, c0:c1], m[r0 - dy:r1 - dy, c0 - dx:c1 - dx])
            np.testing.assert_array_equal(w2[r0:r1, c0:c1], w[r0 - dy:r1 - dy, c0 - dx:c1 - dx])
            # uncovered band: w0, s0², and the current frame's pixel (neighbour at +1, +1 per docs/algorithm.md)
            band = np.ones((H, W), bool)
            band[r0:r1, c0:c1] = False
            assert np.all(w2[band] == p.w0) and np.all(v2[band] == p.s0_sq)
            rr, cc = np.nonzero(band)
            np.testing.assert_array_equal(m2[band][:, 0], frame[np.minimum(rr + 1, H - 1), np.minimum(cc + 1, W - 1)])


@pytest.mark.parametrize("factory", [make_sw, make_sw_carry])
def test_detector_model_follows_translated_texture_without_foreground(factory):
    """Frames of a texture translated by known sub-pixel motions (negative, fractional, > 1 px): the compensated
    model's background B equals the truly shifted background within interpolation error, and the background alone
    gives no foreground. sw-carry's model is on the true grid up to its carried remainder, so it is compared with
    the truth directly; sw's model is low-passed by every interpolation (the reason sw-carry exists), so it is
    compared with the same recursion done by OpenCV's bilinear warp, B_t = (1 - α) warp(B_t-1, d_t) + α X_t."""
    tex = _texture(2)
    det = factory()
    alpha = det.params.alpha_w
    cx = cy = 0.0
    errs, errs_rec = [], []
    seq = [(0.0, 0.0)] + MOTIONS * 3
    inner = (slice(8, H - 8), slice(8, W - 8))
    rec = None
    for i, (dx, dy) in enumerate(seq):
        cx, cy = cx + dx, cy + dy
        img = np.clip(np.rint(_view(tex, cx, cy)), 0, 255).astype(np.uint8)
        out = det.process(img, FrameMotion(dx, dy))
        assert not out.mask.any() and out.boxes == (), (i, int(out.mask.sum()))
        rec = img.astype(np.float32) if rec is None else (
            (1 - alpha) * cv2.warpAffine(rec, np.float32([[1, 0, dx], [0, 1, dy]]), (W, H), flags=cv2.INTER_LINEAR,
                                         borderMode=cv2.BORDER_REPLICATE) + alpha * img)
        if i == 0:
            continue
        b = det.background()
        rx, ry = det.carry_px  # sw-carry's model lags by the carried remainder: it shows image(u - carry)
        errs.append(float(np.abs(b - _view(tex, cx + rx, cy + ry))[inner].mean()))
        errs_rec.append(float(np.abs(b - rec)[inner].mean()))
    if factory is make_sw_carry:
        assert max(errs) < 0.6, errs
    else:
        assert max(errs_rec) < 0.4, errs_rec
        assert max(errs) < 4.0, errs  # the accumulated blur, documented (docs/detector.md)
    # and the comparison can fail: the same sequence with the sign of the motion flipped gives foreground
    det.reset()
    cx = cy = 0.0
    fg = 0
    for dx, dy in seq:
        cx, cy = cx + dx, cy + dy
        fg += int(det.process(np.clip(_view(tex, cx, cy), 0, 255).astype(np.uint8), FrameMotion(-dx, -dy)).mask.sum())
    assert fg > 100


def test_sw_carry_keeps_remainder_in_half_pixel():
    det = make_sw_carry()
    frame = np.full((H, W), 100, np.uint8)
    det.process(frame, None)
    total = 0.0
    for dx, _dy in MOTIONS * 2:
        det.process(frame, FrameMotion(dx, 0.0))
        total += -dx
        rx, _ = det.carry_px
        assert -0.5 <= rx < 0.5
    # the integer shifts applied plus the carried remainder add up to the total offset (to the float32 precision
    # the per-cell offsets are stored in)
    assert abs((total - det.carry_px[0]) - round(total - det.carry_px[0])) < 1e-6
    off_x, off_y = det.offset_field_px()  # a translation keeps the remainder uniform
    assert np.all(off_x == off_x[0, 0]) and np.all(off_y == 0.0)


def _ref_update(w, m, v, frame, p: GmmParams):
    """Independent numpy re-implementation of docs/algorithm.md steps 1–7 (float64)."""
    x = frame.astype(np.float64)[..., None]
    w, m, v = w.astype(np.float64).copy(), m.astype(np.float64).copy(), v.astype(np.float64).copy()
    k = w.shape[2]
    match = (x - m) ** 2 <= p.d**2 * v
    anym = match.any(axis=2)
    best = np.argmax(np.where(match, w, -1.0), axis=2)
    onehot = np.arange(k)[None, None, :] == best[..., None]
    sel = onehot & anym[..., None]
    a = np.minimum(p.alpha_w / np.maximum(w, 1e-12), 1.0)
    diff = x - m
    w_new = np.where(sel, (1 - p.alpha_w) * w + p.alpha_w, (1 - p.alpha_w) * w)
    m_new = np.where(sel, (1 - a) * m + a * x, m)
    v_new = np.where(sel, np.maximum((1 - a) * v + a * diff**2, p.min_var), v)
    low = k - 1 - np.argmin(w[..., ::-1], axis=2)  # smallest weight, ties → highest k
    rep = (np.arange(k)[None, None, :] == low[..., None]) & ~anym[..., None]
    w_new = np.where(rep, p.w0, np.where(anym[..., None], w_new, w))
    m_new = np.where(rep, x, m_new)
    v_new = np.where(rep, p.s0_sq, v_new)
    w_new = w_new / w_new.sum(axis=2, keepdims=True)
    b = (w_new * m_new).sum(axis=2)
    return w_new, m_new, v_new, np.abs(x[..., 0] - b) > p.t


def _detector_step(mode: CompensationMode, p: GmmParams, model, frame, motion: FrameMotion):
    """One ``process`` of the detector of ``mode`` started from ``model`` (w, m, v): its new model and raw BW."""
    det = ModifiedGmmDetector(p, mode=mode)
    det.process(frame, None)  # allocates the state (and sw-carry's zero offset field)
    for dst, src in zip((det._w, det._m, det._v), model, strict=True):
        dst[...] = src
    det.process(frame, motion)
    return (*det.model(), det.raw_foreground())


@pytest.mark.parametrize("k", [3, 2])
@pytest.mark.parametrize("dxdy", [(0.37, -1.62), (-2.5, 0.25), (3.0, -2.0), (0.0, 0.0)])
def test_detector_kernels_equal_reference_compensation_plus_update(k, dxdy):
    """The fused kernels each detector runs (sw: the row-separable interpolation; sw-carry: the per-pixel field;
    gmm: the integer step; each in its K = 3 and generic-K form), driven through the detectors, give the staged
    numpy reference of docs/algorithm.md followed by an independent numpy update."""
    rng = np.random.default_rng(7)
    p = GmmParams(k=k)
    w = rng.random((H, W, k)).astype(np.float32)
    w /= w.sum(axis=2, keepdims=True)
    base = rng.integers(0, 256, (H, W)).astype(np.float32)
    m = (base[..., None] + rng.normal(0, 20, (H, W, k))).astype(np.float32)
    v = (rng.random((H, W, k)) * 200 + 16).astype(np.float32)
    frame = np.clip(base + rng.normal(0, 15, (H, W)), 0, 255).astype(np.uint8)
    motion = FrameMotion(*dxdy)
    cases = [(CompensationMode.INTERPOLATE, motion, CompensationMode.INTERPOLATE),
             (CompensationMode.NONE, FrameMotion(0.0, 0.0), CompensationMode.NONE)]
    if float(motion.dx_px).is_integer() and float(motion.dy_px).is_integer():
        cases.append((CompensationMode.CARRY, motion, CompensationMode.CARRY))  # integer: no remainder to carry
    for mode, ref_motion, ref_mode in cases:
        rw, rm, rv = compensate_reference(w, m, v, frame, ref_motion, p, ref_mode)
        ew, em, ev, ebw = _ref_update(rw, rm, rv, frame, p)
        ow, om, ov, obw = _detector_step(mode, p, (w, m, v), frame, motion)
        np.testing.assert_allclose(ow, ew, atol=2e-5, err_msg=mode.value)
        np.testing.assert_allclose(om, em, atol=2e-3, err_msg=mode.value)
        np.testing.assert_allclose(ov, ev, atol=2e-2, rtol=1e-4, err_msg=mode.value)
        # BW may differ only where |X - B| is within float rounding of T
        assert np.count_nonzero(obw != ebw) <= 2, mode.value


def _rot(axis: int, angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i] = r[j, j] = c
    r[i, j], r[j, i] = -s, s
    return r


def _rolling_camera(tex: np.ndarray, n: int = 36) -> tuple[list[np.ndarray], list[FrameMotion | None]]:
    """Frames of a far scene ``tex`` (3W × 3W float, at infinity) seen by a 60° HFOV camera rolling 0.5 °/frame
    and yawing ±0.4 °/frame, with each frame's rotation homography (None for the first)."""
    from detector.types import CameraIntrinsics

    intr = CameraIntrinsics.from_hfov(W, H, 60.0)
    k = intr.matrix()
    side = tex.shape[0]
    k_scene = np.array([[intr.fx_px, 0.0, side / 2], [0.0, intr.fy_px, side / 2], [0.0, 0.0, 1.0]])
    rots = [_rot(2, np.radians(0.5) * i) @ _rot(1, np.radians(0.4) * (i if i < n // 2 else n - i))
            for i in range(n)]
    frames = [np.clip(np.rint(cv2.warpPerspective(tex, k_scene @ r @ np.linalg.inv(k), (W, H),
                                                  flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP)), 0, 255
                      ).astype(np.uint8) for r in rots]
    motions = [None] + [FrameMotion.from_rotation(a.T @ b, intr) for a, b in zip(rots, rots[1:], strict=False)]
    return frames, motions


def test_sw_carry_follows_a_rotating_camera_per_pixel():
    """A camera rolling 0.5 °/frame and yawing ±0.4 °/frame at 60° HFOV over a far textured scene: roll moves the
    corners by 0.8 px a frame in different directions, which no single shift can follow. Given the rotation's
    homography (FrameMotion.from_rotation), sw-carry's model follows the scene everywhere: its background equals the
    frame sampled at each cell's carried offset, and the background alone gives no foreground. Given only the
    centre's (dx, dy), the same frames do give foreground (the test can fail)."""
    side = 3 * W
    rng = np.random.default_rng(4)
    tex = cv2.GaussianBlur(rng.normal(0, 1, (side, side)).astype(np.float32), (0, 0), 2.5)
    frames, motions = _rolling_camera(cv2.normalize(tex, None, 30.0, 220.0, cv2.NORM_MINMAX))
    inner = (slice(8, H - 8), slice(8, W - 8))

    det = make_sw_carry()
    errs = []
    for i, (img, mo) in enumerate(zip(frames, motions, strict=True)):
        out = det.process(img, mo)
        assert not out.mask.any(), (i, int(out.mask.sum()))
        if i:
            off_x, off_y = det.offset_field_px()
            assert np.abs(off_x).max() <= 0.55 and np.abs(off_y).max() <= 0.55
            gx, gy = np.meshgrid(np.arange(W, dtype=np.float32), np.arange(H, dtype=np.float32))
            truth = cv2.remap(img.astype(np.float32), gx + off_x, gy + off_y, cv2.INTER_LINEAR)
            errs.append(float(np.abs(det.background() - truth)[inner].mean()))
    # the model stays registered to within a few gray levels of the truth on a texture of 30..220 (the remainder is
    # read at the cell nearest q and the local flow taken as a translation: the small drift this leaves is what
    # the GMM's learning absorbs; docs/algorithm.md)
    assert max(errs) < 5.0, errs
    off_x, off_y = det.offset_field_px()
    assert off_x.std() > 0.1 or off_y.std() > 0.1  # the remainders do differ across the image under roll

    det.reset()
    fg = 0
    for img, mo in zip(frames, motions, strict=True):
        fg += int(det.process(img, None if mo is None else FrameMotion(mo.dx_px, mo.dy_px)).mask.sum())
    assert fg > 200, fg


@pytest.mark.parametrize("h_bad", [
    (1.0, 0.0, 1e7, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),  # every point mapped far outside the previous frame
    (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0),  # every point behind the previous camera
])
def test_sw_carry_degenerate_homography_uncovers_everything(h_bad):
    """A homography that is no camera's (finite, so FrameMotion accepts it) leaves every pixel uncovered: the model
    becomes the fill, X(min(u+1, W-1), min(v+1, H-1)) with weight w0, and the offsets stay finite and bounded."""
    tex = _texture(5)
    det = make_sw_carry()
    det.process(np.clip(np.rint(_view(tex, 0, 0)), 0, 255).astype(np.uint8), None)
    frame = np.clip(np.rint(_view(tex, 3.0, 1.0)), 0, 255).astype(np.uint8)
    det.process(frame, FrameMotion(0.0, 0.0, h_bad))
    _, m, _ = det.model()
    fill = frame[np.minimum(np.arange(H) + 1, H - 1)][:, np.minimum(np.arange(W) + 1, W - 1)].astype(np.float32)
    hit = np.isclose(m, fill[..., None], atol=1e-3).any(axis=2)  # the matched Gaussian learned X, the others = fill
    assert hit.all()
    off_x, off_y = det.offset_field_px()
    assert np.isfinite(off_x).all() and np.isfinite(off_y).all()
    assert np.abs(off_x).max() <= 0.5 and np.abs(off_y).max() <= 0.5


# ------------------------------------------------------------------------------------------------------ sw-subpix


def _bilinear_np(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``img`` (H, W) sampled bilinearly at (x, y) (column, row arrays), clamped to the pixel centres; float64."""
    h, w = img.shape
    img = img.astype(np.float64)
    x = np.clip(x.astype(np.float64), 0, w - 1)
    y = np.clip(y.astype(np.float64), 0, h - 1)
    c0 = np.minimum(np.floor(x).astype(int), w - 2)
    r0 = np.minimum(np.floor(y).astype(int), h - 2)
    fx, fy = x - c0, y - r0
    top = img[r0, c0] + fx * (img[r0, c0 + 1] - img[r0, c0])
    bot = img[r0 + 1, c0] + fx * (img[r0 + 1, c0 + 1] - img[r0 + 1, c0])
    return top + fy * (bot - top)


@pytest.mark.parametrize("k", [3, 2])
@pytest.mark.parametrize("dxdy", [(0.37, -1.62), (-2.5, 0.25), (3.0, -2.0), (0.0, 0.0), (-0.5, 0.5)])
def test_sw_subpix_kernels_equal_staged_numpy_reference(k, dxdy):
    """sw-subpix (K = 3 and generic K) against a numpy staging of its definition: the model moves by the whole
    cells n = round_half_up(-d) with the remainder carried (offset n + d), each cell learns the frame sampled
    bilinearly at the point it describes (uncovered cells start from w0, that sample, s0²), and each pixel is
    compared with the moved model's background before the update, read bilinearly at its own position (the plain
    threshold, registration_px = 0)."""
    rng = np.random.default_rng(11)
    p = GmmParams(k=k)
    w = rng.random((H, W, k)).astype(np.float32)
    w /= w.sum(axis=2, keepdims=True)
    base = cv2.GaussianBlur(rng.integers(0, 256, (H, W)).astype(np.float32), (0, 0), 1.0)
    m = (base[..., None] + rng.normal(0, 20, (H, W, k))).astype(np.float32)
    v = (rng.random((H, W, k)) * 200 + 16).astype(np.float32)
    frame = np.clip(base + rng.normal(0, 15, (H, W)), 0, 255).astype(np.uint8)
    dx, dy = dxdy
    nx, ny = carry_round(-dx), carry_round(-dy)
    off_x, off_y = np.float32(nx + dx), np.float32(ny + dy)
    gx, gy = np.meshgrid(np.arange(W), np.arange(H))
    x_tilde = _bilinear_np(frame, gx + off_x, gy + off_y)
    inside = ((gx + nx >= 0) & (gx + nx < W) & (gy + ny >= 0) & (gy + ny < H))[..., None]
    src_r, src_c = np.clip(gy + ny, 0, H - 1), np.clip(gx + nx, 0, W - 1)
    mw = np.where(inside, w[src_r, src_c], p.w0)
    mm = np.where(inside, m[src_r, src_c], x_tilde[..., None])
    mv = np.where(inside, v[src_r, src_c], p.s0_sq)
    ew, em, ev, _ = _ref_update(mw, mm, mv, x_tilde, p)
    b_before = (mw * mm).sum(axis=2) / mw.sum(axis=2)
    ebw = np.abs(frame - _bilinear_np(b_before, gx - off_x, gy - off_y)) > p.t

    det = make_sw_subpix(params=p, registration_px=0.0)
    det.process(frame, None)  # allocates the state and a zero offset field
    for dst, src in zip((det._w, det._m, det._v), (w, m, v), strict=True):
        dst[...] = src
    det.process(frame, FrameMotion(dx, dy))
    ow, om, ov = det.model()
    np.testing.assert_allclose(ow, ew, atol=2e-5)
    np.testing.assert_allclose(om, em, atol=2e-3)
    np.testing.assert_allclose(ov, ev, atol=2e-2, rtol=1e-4)
    fx, fy = det.offset_field_px()
    assert np.all(fx == off_x) and np.all(fy == off_y)
    # BW may differ only where |X - B| is within float rounding of T
    assert np.count_nonzero(det.raw_foreground() != ebw) <= 2


def _edge_texture(seed: int, psf_px: float) -> np.ndarray:
    """Cloud-like blobs with sharp edges (two levels, 60 and 200) seen through a Gaussian PSF of ``psf_px``."""
    rng = np.random.default_rng(seed)
    t = cv2.GaussianBlur(rng.normal(0, 1, (H + 2 * MARGIN, W + 2 * MARGIN)).astype(np.float32), (0, 0), 6.0)
    return cv2.GaussianBlur(np.where(t > 0, 200.0, 60.0).astype(np.float32), (0, 0), psf_px)


def test_sw_subpix_registers_sharp_edges_that_sw_carry_misses():
    """A sharp-edged texture (PSF 0.6 px) translated by sub-pixel motions: sw-carry compares each pixel with a cell
    describing a point up to half a pixel away, and the edges become raw foreground; sw-subpix (the plain
    threshold, registration_px = 0) reads both sides at the same sub-pixel point and gives none. With the motion's
    sign flipped sw-subpix does give foreground (the comparison can fail)."""
    tex = _edge_texture(3, 0.6)
    inner = (slice(8, H - 8), slice(8, W - 8))
    seq = [(0.0, 0.0)] + MOTIONS * 3

    def raw_foreground_px(det, flip: float = 1.0) -> int:
        cx = cy = 0.0
        total = 0
        for dx, dy in seq:
            cx, cy = cx + dx, cy + dy
            img = np.clip(np.rint(_view(tex, cx, cy)), 0, 255).astype(np.uint8)
            det.process(img, FrameMotion(flip * dx, flip * dy))
            total += int(det.raw_foreground()[inner].sum())
        return total

    carry, subpix = raw_foreground_px(make_sw_carry()), raw_foreground_px(make_sw_subpix(registration_px=0.0))
    assert carry > 500, carry
    assert subpix <= 0.01 * carry, (subpix, carry)
    assert raw_foreground_px(make_sw_subpix(registration_px=0.0), flip=-1.0) > 100


def test_sw_subpix_follows_a_rotating_camera_on_sharp_edges():
    """The rolling and yawing camera of the sw-carry test over the sharp-edged texture: given the rotation's
    homography both move their cells per pixel. The sub-pixel read alone (registration_px = 0) leaves about 0.7 of
    sw-carry's raw foreground: each cell takes the offset of the cell nearest its source (docs/algorithm.md), so
    near the seams of the offset field a cell's recorded point can be off by up to a pixel. The default threshold,
    grown with the background's gradient, leaves about 2 %."""
    side = 3 * W
    rng = np.random.default_rng(4)
    blobs = cv2.GaussianBlur(rng.normal(0, 1, (side, side)).astype(np.float32), (0, 0), 6.0)
    frames, motions = _rolling_camera(
        cv2.GaussianBlur(np.where(blobs > 0, 200.0, 60.0).astype(np.float32), (0, 0), 0.6))
    inner = (slice(8, H - 8), slice(8, W - 8))
    raw = {}
    for name, det in (("carry", make_sw_carry()), ("subpix", make_sw_subpix(registration_px=0.0)),
                      ("default", make_sw_subpix())):
        raw[name] = 0
        for img, mo in zip(frames, motions, strict=True):
            det.process(img, mo)
            raw[name] += int(det.raw_foreground()[inner].sum())
    assert raw["carry"] > 300, raw
    assert raw["subpix"] <= 0.8 * raw["carry"], raw
    assert raw["default"] <= 0.05 * raw["carry"], raw


def test_sw_subpix_registration_threshold_and_still_camera():
    """registration_px raises the threshold by the local background gradient only: on the same state it can only
    remove foreground, and where the background is flat it changes nothing. On a still camera (no motion: every
    offset 0, so every cell learns its own pixel) sw-subpix's model is sw-carry's."""
    rng = np.random.default_rng(3)
    tex = np.clip(np.rint(_view(_edge_texture(1, 0.8), 0.0, 0.0)), 0, 255).astype(np.uint8)
    frames = [np.clip(tex + rng.normal(0, 3, tex.shape), 0, 255).astype(np.uint8) for _ in range(8)]
    frames[-1][40:50, 20:30] = 255  # an object, over flat and textured background alike
    masks = {}
    for name, det in (("carry", make_sw_carry()), ("subpix", make_sw_subpix(registration_px=0.0)),
                      ("subpix-reg", make_sw_subpix())):
        for img in frames:
            out = det.process(img, FrameMotion(0.0, 0.0))
        masks[name] = (out.mask, det.raw_foreground(), det.model())
    for a, b in zip(masks["carry"][2], masks["subpix"][2], strict=True):
        np.testing.assert_array_equal(a, b)
    plain, reg = masks["subpix"][1], masks["subpix-reg"][1]
    assert plain.sum() > 50 and not (reg & ~plain).any()
    flat = cv2.morphologyEx(tex, cv2.MORPH_GRADIENT, np.ones((5, 5), np.uint8)) == 0
    assert flat[40:50, 20:30].any() and np.array_equal(reg[flat], plain[flat])
    with pytest.raises(ValueError, match="registration_px: expected a finite value >= 0.*found -0.5"):
        make_sw_subpix(registration_px=-0.5)
    with pytest.raises(ValueError, match="registration_px applies to mode 'subpix' only"):
        ModifiedGmmDetector(mode="carry", registration_px=1.0)
