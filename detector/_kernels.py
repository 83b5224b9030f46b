"""numba kernels of the float GMM detectors (``sw``, ``sw-carry``, ``gmm``) and of the shared median filters.

Why one fused per-pixel kernel: the model is 3 × K float32 values per pixel (36 bytes at K = 3). Running the
compensation (integer shift + x then y interpolation, docs/algorithm.md), the GMM update (eqs. 1–7), the weight
normaliser, the background (eq. 8) and the BW decision (eq. 9) in one pass over the pixels reads the previous model
once and writes the new one once; separate numpy/OpenCV stages would stream the whole model through memory three or
four times (docs/detector.md, "The GMM kernels"). The kernel writes into a second set of
buffers (double buffering), because the shift reads neighbours that an in-place update would already have changed.

Arithmetic is float64 in registers, stored as float32 (numba would promote the Python scalars anyway; on a CPU
scalar float64 costs the same as float32). No ``fastmath``: the x-then-y order of eqs. 12–17 is kept as written.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_ROUND_INT = 1 << 20  # sw-carry's round half up of a pixel coordinate q in (-2^20, 2^20): int(q + 0.5 + 2^20) - 2^20
_ROUND_BIAS = _ROUND_INT + 0.5
_Q_LIMIT_PX = float(1 << 19)  # |q| beyond this (far outside any frame) counts as uncovered
_TINY_WEIGHT = 1e-12  # α_k = α_w / max(w_k, tiny): a Gaussian of weight 0 learns at rate 1 (docs/algorithm.md)


@njit(cache=True, nogil=True, inline="always")
def _gmm_update_pixel(w2, m2, v2, r, c, x, k_n, alpha_w, d2, w0, s0_sq, min_var):
    """GMM update (eqs. 1–7), weight normaliser and background (eq. 8) of pixel (r, c), in place; returns B."""
    best = -1
    best_w = -1.0
    for k in range(k_n):
        diff = x - m2[r, c, k]
        if diff * diff <= d2 * v2[r, c, k]:
            wk = w2[r, c, k]
            if wk > best_w:  # strict: ties keep the lowest k
                best = k
                best_w = wk
    if best >= 0:
        for k in range(k_n):
            wk = w2[r, c, k]
            if k == best:
                a = alpha_w / max(wk, _TINY_WEIGHT)
                if a > 1.0:
                    a = 1.0
                mk = m2[r, c, k]
                diff = x - mk
                w2[r, c, k] = (1.0 - alpha_w) * wk + alpha_w
                m2[r, c, k] = (1.0 - a) * mk + a * x
                vk = (1.0 - a) * v2[r, c, k] + a * diff * diff
                v2[r, c, k] = vk if vk > min_var else min_var
            else:
                w2[r, c, k] = (1.0 - alpha_w) * wk
    else:
        low = 0
        low_w = w2[r, c, 0]
        for k in range(1, k_n):
            wk = w2[r, c, k]
            if wk <= low_w:  # ties: the highest k is replaced
                low = k
                low_w = wk
        w2[r, c, low] = w0
        m2[r, c, low] = x
        v2[r, c, low] = s0_sq
    total = 0.0
    for k in range(k_n):
        total += w2[r, c, k]
    b = 0.0
    if total > 0.0:
        inv = 1.0 / total
        for k in range(k_n):
            wk = w2[r, c, k] * inv
            w2[r, c, k] = wk
            b += wk * m2[r, c, k]
    return b


@njit(cache=True, nogil=True)
def gmm_init(w, m, v, frame, s0_sq):
    """Initial model from the first frame: Gaussian 0 = (1, X, s0²), the others (0, X, s0²). Arrays (H, W, K)."""
    h, wd, k_n = w.shape
    for r in range(h):
        for c in range(wd):
            x = np.float32(frame[r, c])
            for k in range(k_n):
                w[r, c, k] = 1.0 if k == 0 else 0.0
                m[r, c, k] = x
                v[r, c, k] = s0_sq


@njit(cache=True, nogil=True)
def step_integer(w, m, v, w2, m2, v2, frame, bw, n_x, n_y, alpha_w, d2, t, w0, s0_sq, min_var):
    """Integer-shift compensation (f = 0), GMM update and BW in one pass; ``gmm`` is n_x = n_y = 0.

    docs/algorithm.md with f = 0 and I = n: M'(u, v) = S(u + 1, v + 1) = M(u + n_x, v + n_y) where that lies in the
    frame, else the fill (w0, X(min(u+1, W-1), min(v+1, H-1)), s0²) for every k. Reads (w, m, v), writes the
    compensated and updated model into (w2, m2, v2) (all (H, W, K) float32) and BW (H, W) uint8 (0/1).
    """
    h, wd, k_n = w.shape
    for r in range(h):
        sr = r + n_y
        row_ok = 0 <= sr < h
        fr = r + 1 if r + 1 < h else h - 1
        for c in range(wd):
            x = np.float64(frame[r, c])
            sc = c + n_x
            if row_ok and 0 <= sc < wd:
                for k in range(k_n):
                    w2[r, c, k] = w[sr, sc, k]
                    m2[r, c, k] = m[sr, sc, k]
                    v2[r, c, k] = v[sr, sc, k]
            else:
                fc = c + 1 if c + 1 < wd else wd - 1
                xf = frame[fr, fc]
                for k in range(k_n):
                    w2[r, c, k] = w0
                    m2[r, c, k] = xf
                    v2[r, c, k] = s0_sq
            b = _gmm_update_pixel(w2, m2, v2, r, c, x, k_n, alpha_w, d2, w0, s0_sq, min_var)
            bw[r, c] = 1 if abs(x - b) > t else 0


@njit(cache=True, nogil=True)
def gmm_background(w, m):
    """Background image B = Σ_k w_k m_k (eq. 8) of an (H, W, K) model, float32 (H, W)."""
    h, wd, k_n = w.shape
    out = np.empty((h, wd), np.float32)
    for r in range(h):
        for c in range(wd):
            b = 0.0
            for k in range(k_n):
                b += w[r, c, k] * m[r, c, k]
            out[r, c] = b
    return out


@njit(cache=True, nogil=True)
def two_1d_median_u8(bw, window):
    """Counter-based binary median, horizontal then vertical (detector/postprocess.py semantics): 1 where more than
    window // 2 of the window's pixels are 1, outside the frame counting as 0. (H, W) uint8 0/1 → (H, W) bool."""
    h, wd = bw.shape
    half = window // 2
    hz = np.empty((h, wd), np.uint8)
    for r in range(h):
        cnt = 0
        for c in range(min(half, wd)):  # window centred on column 0 holds columns 0..half
            cnt += bw[r, c]
        for c in range(wd):
            add = c + half
            if add < wd:
                cnt += bw[r, add]
            hz[r, c] = 1 if cnt > half else 0
            sub = c - half
            if sub >= 0:
                cnt -= bw[r, sub]
    out = np.empty((h, wd), np.bool_)
    acc = np.zeros(wd, np.int32)  # column counts of the vertical window, swept down the rows
    for r in range(min(half, h)):
        for c in range(wd):
            acc[c] += hz[r, c]
    for r in range(h):
        add = r + half
        if add < h:
            for c in range(wd):
                acc[c] += hz[add, c]
        for c in range(wd):
            out[r, c] = acc[c] > half
        sub = r - half
        if sub >= 0:
            for c in range(wd):
                acc[c] -= hz[sub, c]
    return out


# ----------------------------------------------------------------------------------------- K = 3 specialisations
# K = 3 is the paper's hardware and our default. With the K values in scalar registers instead of indexed (H, W, K)
# loads and stores inside the update, the fused kernels run about twice as fast; the generic kernels above serve
# every other K. Same equations, same tie rules (tests/test_gmm.py compares both paths).


@njit(cache=True, nogil=True, inline="always")
def _update3(x, wa, wb, wc, ma, mb, mc, va, vb, vc, alpha_w, d2, w0, s0_sq, min_var):
    """GMM update of one pixel with K = 3 in registers; returns the 9 new parameters and B."""
    best = -1
    best_w = -1.0
    da = x - ma
    db = x - mb
    dc = x - mc
    if da * da <= d2 * va:
        best = 0
        best_w = wa
    if db * db <= d2 * vb and wb > best_w:
        best = 1
        best_w = wb
    if dc * dc <= d2 * vc and wc > best_w:
        best = 2
    keep = 1.0 - alpha_w
    if best == 0:
        a = min(alpha_w / max(wa, _TINY_WEIGHT), 1.0)
        wa = keep * wa + alpha_w
        ma = (1.0 - a) * ma + a * x
        va = max((1.0 - a) * va + a * da * da, min_var)
        wb *= keep
        wc *= keep
    elif best == 1:
        a = min(alpha_w / max(wb, _TINY_WEIGHT), 1.0)
        wb = keep * wb + alpha_w
        mb = (1.0 - a) * mb + a * x
        vb = max((1.0 - a) * vb + a * db * db, min_var)
        wa *= keep
        wc *= keep
    elif best == 2:
        a = min(alpha_w / max(wc, _TINY_WEIGHT), 1.0)
        wc = keep * wc + alpha_w
        mc = (1.0 - a) * mc + a * x
        vc = max((1.0 - a) * vc + a * dc * dc, min_var)
        wa *= keep
        wb *= keep
    else:  # no match: the smallest weight is replaced, ties → the highest k
        if wc <= min(wa, wb):
            wc, mc, vc = w0, x, s0_sq
        elif wb <= wa:
            wb, mb, vb = w0, x, s0_sq
        else:
            wa, ma, va = w0, x, s0_sq
    total = wa + wb + wc
    if total > 0.0:
        inv = 1.0 / total
        wa *= inv
        wb *= inv
        wc *= inv
    b = wa * ma + wb * mb + wc * mc
    return wa, wb, wc, ma, mb, mc, va, vb, vc, b


@njit(cache=True, nogil=True, inline="always")
def _store3(w2, m2, v2, r, c, wa, wb, wc, ma, mb, mc, va, vb, vc):
    w2[r, c, 0] = wa
    w2[r, c, 1] = wb
    w2[r, c, 2] = wc
    m2[r, c, 0] = ma
    m2[r, c, 1] = mb
    m2[r, c, 2] = mc
    v2[r, c, 0] = va
    v2[r, c, 1] = vb
    v2[r, c, 2] = vc


@njit(cache=True, nogil=True)
def step_integer3(w, m, v, w2, m2, v2, frame, bw, n_x, n_y, alpha_w, d2, t, w0, s0_sq, min_var):
    """``step_integer`` for K = 3 (same arguments and semantics)."""
    h, wd, _ = w.shape
    for r in range(h):
        sr = r + n_y
        row_ok = 0 <= sr < h
        fr = r + 1 if r + 1 < h else h - 1
        for c in range(wd):
            x = np.float64(frame[r, c])
            sc = c + n_x
            if row_ok and 0 <= sc < wd:
                wa, wb, wc = np.float64(w[sr, sc, 0]), np.float64(w[sr, sc, 1]), np.float64(w[sr, sc, 2])
                ma, mb, mc = np.float64(m[sr, sc, 0]), np.float64(m[sr, sc, 1]), np.float64(m[sr, sc, 2])
                va, vb, vc = np.float64(v[sr, sc, 0]), np.float64(v[sr, sc, 1]), np.float64(v[sr, sc, 2])
            else:
                xf = np.float64(frame[fr, c + 1 if c + 1 < wd else wd - 1])
                wa = wb = wc = w0
                ma = mb = mc = xf
                va = vb = vc = s0_sq
            wa, wb, wc, ma, mb, mc, va, vb, vc, b = _update3(x, wa, wb, wc, ma, mb, mc, va, vb, vc,
                                                             alpha_w, d2, w0, s0_sq, min_var)
            _store3(w2, m2, v2, r, c, wa, wb, wc, ma, mb, mc, va, vb, vc)
            bw[r, c] = 1 if abs(x - b) > t else 0


@njit(cache=True, nogil=True, error_model="numpy")
def _field_row(hm, off_x, off_y, off_x2, off_y2, r, src, qx, qy):
    """sw-carry's per-pixel sources for output row ``r`` (docs/algorithm.md, "sw-carry"): ``src`` (W,) int32 gets
    the flat index sr * W + sc of the previous model's cell for each column (-1: uncovered, fill), and the row's new
    offsets go to (off_x2, off_y2) (H, W) float32. (qx, qy): (W,) float64 scratch rows.

    The background now at (c, r) was at q = H·(c, r, 1) in the previous frame. Cell (sr, sc) of the previous model
    describes the previous frame's point (sc + off_x, sr + off_y); the offset field is smooth (uniform under a
    translation), so it is read at the cell nearest q, and sc = floor(q_x - off_x + 0.5) (round half up, as the
    global carry). The new offset is the described point minus q with that neighbour's offset, so it stays in
    (-0.5, 0.5] (a small rotation's homography is locally a translation, so this is also its offset from (c, r) in
    the current frame).

    Two passes over the row, with 32-bit indices and selects instead of ifs on the data: q and the cell nearest it,
    then the gathers (bit for bit the results of one fused scalar loop, and faster: docs/detector.md, "Benchmark").
    Computed row by row ahead of the update rather than inside its loop, where the dependent loads (q → offset →
    model) stall it.
    """
    h, wd = off_x.shape
    x0 = hm[0, 1] * r + hm[0, 2]  # q = H·(c, r, 1) = (x0 + h00 c, y0 + h10 c) / (z0 + h20 c)
    y0 = hm[1, 1] * r + hm[1, 2]
    z0 = hm[2, 1] * r + hm[2, 2]
    h00, h10, h20 = hm[0, 0], hm[1, 0], hm[2, 0]
    hmax, wmax, wd32 = np.int32(h - 1), np.int32(wd - 1), np.int32(wd)
    for c in range(wd):
        cf = np.float64(c)
        z = z0 + h20 * cf
        iz = 1.0 / z
        x = (x0 + h00 * cf) * iz
        y = (y0 + h10 * cf) * iz
        # a point behind the previous camera, or one mapped absurdly far, has no source (uncovered): this also
        # keeps every value below in the range of the integer conversions
        far = not ((z > 0.0) & (abs(x) < _Q_LIMIT_PX) & (abs(y) < _Q_LIMIT_PX))
        x = -_Q_LIMIT_PX if far else x
        y = -_Q_LIMIT_PX if far else y
        qx[c] = x
        qy[c] = y
        # floor(z + 0.5) as the truncation of a positive number: a libm floor per value cost more than the rest
        nr = np.int32(y + _ROUND_BIAS) - np.int32(_ROUND_INT)
        nc = np.int32(x + _ROUND_BIAS) - np.int32(_ROUND_INT)
        nr = max(np.int32(0), min(hmax, nr))
        nc = max(np.int32(0), min(wmax, nc))
        src[c] = nr * wd32 + nc  # the cell nearest q, for the pass below
    oxf, oyf, ox2f, oy2f = off_x.ravel(), off_y.ravel(), off_x2.ravel(), off_y2.ravel()
    base = r * wd
    for c in range(wd):
        n = np.uint32(src[c])
        ox = np.float64(oxf[n])
        oy = np.float64(oyf[n])
        x, y = qx[c], qy[c]
        sc = np.int32(x - ox + _ROUND_BIAS) - np.int32(_ROUND_INT)
        sr = np.int32(y - oy + _ROUND_BIAS) - np.int32(_ROUND_INT)
        ox2f[base + c] = sc + ox - x
        oy2f[base + c] = sr + oy - y
        covered = (np.uint32(sr) < np.uint32(h)) & (np.uint32(sc) < np.uint32(wd))
        src[c] = sr * wd32 + sc if covered else np.int32(-1)


@njit(cache=True, nogil=True)
def step_field(w, m, v, w2, m2, v2, off_x, off_y, off_x2, off_y2, frame, bw, hm, alpha_w, d2, t, w0, s0_sq,
               min_var):
    """sw-carry: per-pixel integer resampling of the model along the homography ``hm`` (3, 3) float64 (previous
    pixel ← current pixel), the sub-pixel remainder carried per cell in the offset field (off_x, off_y) (H, W)
    float32 (``_field_row``), then GMM update and BW; any K. Reads (w, m, v, off_x, off_y), writes (w2, m2, v2,
    off_x2, off_y2). An uncovered cell gets the fill (w0, X(min(c+1, W-1), min(r+1, H-1)), s0²), as
    ``step_integer``, and the neighbouring offset, so a pure translation gives exactly the global carry's shifts."""
    h, wd, k_n = w.shape
    src, qx, qy = np.empty(wd, np.int32), np.empty(wd), np.empty(wd)
    wf, mf, vf = w.reshape(-1, k_n), m.reshape(-1, k_n), v.reshape(-1, k_n)
    for r in range(h):
        _field_row(hm, off_x, off_y, off_x2, off_y2, r, src, qx, qy)
        fr = r + 1 if r + 1 < h else h - 1
        for c in range(wd):
            x = np.float64(frame[r, c])
            s = src[c]
            if s >= 0:
                for k in range(k_n):
                    w2[r, c, k] = wf[s, k]
                    m2[r, c, k] = mf[s, k]
                    v2[r, c, k] = vf[s, k]
            else:
                xf = frame[fr, c + 1 if c + 1 < wd else wd - 1]
                for k in range(k_n):
                    w2[r, c, k] = w0
                    m2[r, c, k] = xf
                    v2[r, c, k] = s0_sq
            b = _gmm_update_pixel(w2, m2, v2, r, c, x, k_n, alpha_w, d2, w0, s0_sq, min_var)
            bw[r, c] = 1 if abs(x - b) > t else 0


@njit(cache=True, nogil=True)
def step_field3(w, m, v, w2, m2, v2, off_x, off_y, off_x2, off_y2, frame, bw, hm, alpha_w, d2, t, w0, s0_sq,
                min_var):
    """``step_field`` for K = 3 (same arguments and semantics)."""
    h, wd, _ = w.shape
    src, qx, qy = np.empty(wd, np.int32), np.empty(wd), np.empty(wd)
    wf, mf, vf = w.reshape(-1, 3), m.reshape(-1, 3), v.reshape(-1, 3)
    for r in range(h):
        _field_row(hm, off_x, off_y, off_x2, off_y2, r, src, qx, qy)
        fr = r + 1 if r + 1 < h else h - 1
        for c in range(wd):
            x = np.float64(frame[r, c])
            s = src[c]
            if s >= 0:
                wa, wb, wc = np.float64(wf[s, 0]), np.float64(wf[s, 1]), np.float64(wf[s, 2])
                ma, mb, mc = np.float64(mf[s, 0]), np.float64(mf[s, 1]), np.float64(mf[s, 2])
                va, vb, vc = np.float64(vf[s, 0]), np.float64(vf[s, 1]), np.float64(vf[s, 2])
            else:
                xf = np.float64(frame[fr, c + 1 if c + 1 < wd else wd - 1])
                wa = wb = wc = w0
                ma = mb = mc = xf
                va = vb = vc = s0_sq
            wa, wb, wc, ma, mb, mc, va, vb, vc, b = _update3(x, wa, wb, wc, ma, mb, mc, va, vb, vc,
                                                             alpha_w, d2, w0, s0_sq, min_var)
            _store3(w2, m2, v2, r, c, wa, wb, wc, ma, mb, mc, va, vb, vc)
            bw[r, c] = 1 if abs(x - b) > t else 0


# ------------------------------------------------------------------------------ row-separable interpolation (sw)
# The x interpolation (eqs. 12–14) of one S row is a contiguous 1-D lerp over W·K floats with the neighbour K floats
# further on, and the y interpolation (eqs. 15–17) of two Sx rows is another; written as flat loops over slices
# (indices provably non-negative, so no wrap-around checks) LLVM vectorises both (docs/detector.md, "The GMM kernels").
# Each S row's Sx is computed once and used by the two output rows that need it (rolling buffers). The interpolation
# runs in float32 arithmetic (the model's precision); the GMM update stays float64 in registers.


@njit(cache=True, nogil=True, inline="always")
def _sx_fill_column(plane, which, frame, sr, b, c, i_x, fx, gx, w0, s0_sq, out):
    """Sx(c, b) of one column whose S samples are (partly) fill, into the flat row ``out``."""
    h, wd, k_n = plane.shape
    sc0 = c + i_x - 1
    row_ok = 0 <= sr < h
    ok0 = row_ok and 0 <= sc0 < wd
    ok1 = row_ok and 0 <= sc0 + 1 < wd
    if which == 0:
        f0 = np.float32(w0)
        f1 = f0
    elif which == 2:
        f0 = np.float32(s0_sq)
        f1 = f0
    else:  # m: the current pixel at the S position, clamped to the frame
        rr = b if b < h else h - 1
        f0 = np.float32(frame[rr, c if c < wd else wd - 1])
        f1 = np.float32(frame[rr, c + 1 if c + 1 < wd else wd - 1])
    for k in range(k_n):
        s0 = plane[sr, sc0, k] if ok0 else f0
        s1 = plane[sr, sc0 + 1, k] if ok1 else f1
        out[c * k_n + k] = fx * s0 + gx * s1


@njit(cache=True, nogil=True)
def _sx_row(plane, which, frame, b, i_x, i_y, fx, gx, w0, s0_sq, out):
    """Sx(u, b) for u in 0..W-1 (eqs. 12–14) of one plane ((H, W, K) float32) into ``out`` (flat (W·K,) float32).
    ``fx``, ``gx`` = f_x, 1 - f_x as float32."""
    h, wd, k_n = plane.shape
    sr = b + i_y - 1
    lo = wd
    hi = wd  # columns lo..hi-1 have both S samples inside the model
    if 0 <= sr < h:
        a = max(0, 1 - i_x)
        z = min(wd, wd - i_x)
        if z > a:
            lo = a
            hi = z
            row = plane[sr].reshape(-1)
            src0 = row[(lo + i_x - 1) * k_n:(hi + i_x - 1) * k_n]
            src1 = row[(lo + i_x) * k_n:(hi + i_x) * k_n]
            dst = out[lo * k_n:hi * k_n]
            for j in range(dst.size):
                dst[j] = fx * src0[j] + gx * src1[j]
    for c in range(lo):
        _sx_fill_column(plane, which, frame, sr, b, c, i_x, fx, gx, w0, s0_sq, out)
    for c in range(hi, wd):
        _sx_fill_column(plane, which, frame, sr, b, c, i_x, fx, gx, w0, s0_sq, out)


@njit(cache=True, nogil=True)
def step_interp_rows(w, m, v, w2, m2, v2, frame, bw, i_x, i_y, f_x, f_y, alpha_w, d2, t, w0, s0_sq, min_var):
    """The paper's compensation (``sw``): integer shift onto the (H+1) × (W+1) grid S with the fill rules, then
    interpolation in x then y (eqs. 12–17), then GMM update and BW, one output row at a time.

    S(u, v) = M(u + I_x - 1, v + I_y - 1) inside the frame, else fill (w0, X(min(u, W-1), min(v, H-1)), s0²).
    Sx(u, v) = f_x S(u, v) + (1 - f_x) S(u + 1, v); M'(u, v) = f_y Sx(u, v) + (1 - f_y) Sx(u, v + 1).
    w, m, v: the model, (H, W, K) float32; w2, m2, v2: the new model out, same shape; frame: (H, W) uint8;
    bw: (H, W) uint8 out (0/1). i_x, i_y, f_x, f_y: eqs. 10–11 of the sampling offset p = -d. The interpolation
    runs in float32 (the model's precision), the update in float64; tests/test_compensation.py compares the result
    with an independent numpy implementation of both."""
    h, wd, k_n = w.shape
    n = wd * k_n
    fx = np.float32(f_x)
    gx = np.float32(1.0 - f_x)
    fy = np.float32(f_y)
    gy = np.float32(1.0 - f_y)
    cur = np.empty((3, n), np.float32)
    nxt = np.empty((3, n), np.float32)
    for which in range(3):
        arr = w if which == 0 else (m if which == 1 else v)
        _sx_row(arr, which, frame, 0, i_x, i_y, fx, gx, w0, s0_sq, cur[which])
    for r in range(h):
        for which in range(3):
            arr = w if which == 0 else (m if which == 1 else v)
            _sx_row(arr, which, frame, r + 1, i_x, i_y, fx, gx, w0, s0_sq, nxt[which])
        if k_n == 3:
            # y interpolation read straight from the two Sx rows into registers, then the update: the
            # interpolated model never goes through memory (docs/detector.md, "Benchmark")
            cw, cm, cv = cur[0], cur[1], cur[2]
            nw, nm, nv = nxt[0], nxt[1], nxt[2]
            frow = frame[r]
            brow = bw[r]
            for c in range(wd):
                x = np.float64(frow[c])
                j = c * 3
                wa = np.float64(fy * cw[j] + gy * nw[j])
                wb = np.float64(fy * cw[j + 1] + gy * nw[j + 1])
                wc = np.float64(fy * cw[j + 2] + gy * nw[j + 2])
                ma = np.float64(fy * cm[j] + gy * nm[j])
                mb = np.float64(fy * cm[j + 1] + gy * nm[j + 1])
                mc = np.float64(fy * cm[j + 2] + gy * nm[j + 2])
                va = np.float64(fy * cv[j] + gy * nv[j])
                vb = np.float64(fy * cv[j + 1] + gy * nv[j + 1])
                vc = np.float64(fy * cv[j + 2] + gy * nv[j + 2])
                wa, wb, wc, ma, mb, mc, va, vb, vc, b = _update3(x, wa, wb, wc, ma, mb, mc, va, vb, vc,
                                                                 alpha_w, d2, w0, s0_sq, min_var)
                _store3(w2, m2, v2, r, c, wa, wb, wc, ma, mb, mc, va, vb, vc)
                brow[c] = 1 if abs(x - b) > t else 0
        else:
            for which in range(3):
                dst = (w2 if which == 0 else (m2 if which == 1 else v2))[r].reshape(-1)
                c0 = cur[which]
                c1 = nxt[which]
                for j in range(n):
                    dst[j] = fy * c0[j] + gy * c1[j]
            for c in range(wd):
                x = np.float64(frame[r, c])
                b = _gmm_update_pixel(w2, m2, v2, r, c, x, k_n, alpha_w, d2, w0, s0_sq, min_var)
                bw[r, c] = 1 if abs(x - b) > t else 0
        cur, nxt = nxt, cur


# ------------------------------------------------------------------------- sub-pixel registered matching (sw-subpix)
# sw-subpix moves the model exactly as sw-carry (whole cells along the homography, the remainder carried per cell),
# so the model is never resampled. What changes is where it is read and written: a cell learns the frame sampled at
# the scene point it describes (bilinear in the fresh frame, never accumulated), and a pixel is compared with the
# background read at its own position (bilinear between the cells around it), with a threshold that grows with the
# background's gradient there. Both sides are then registered to the sub-pixel; sw-carry compares a pixel with a
# cell that describes a point up to half a pixel away.


_F32_ZERO = np.float32(0.0)


@njit(cache=True, nogil=True, inline="always")
def _lerp3(a_minus, a_0, a_plus, o):
    """Linear interpolation at ``o`` px (|o| <= 1) from the sample ``a_0``, between its neighbours at -1 and +1,
    float32: only one of the two terms is non-zero, so it is exact and needs no branch (selects vectorise)."""
    pos = o if o > _F32_ZERO else _F32_ZERO
    neg = -o if o < _F32_ZERO else _F32_ZERO
    return a_0 + pos * (a_plus - a_0) + neg * (a_minus - a_0)


@njit(cache=True, nogil=True, inline="always")
def _bilinear_clamped(img, x, y):
    """``img`` (H, W) (H, W >= 2) sampled bilinearly at (x, y) px (column, row), clamped to the pixel centres;
    float64. The border rows and columns use it; the interior takes ``_lerp3`` on the 3 × 3 neighbourhood."""
    h, wd = img.shape
    x = min(max(x, 0.0), np.float64(wd - 1))
    y = min(max(y, 0.0), np.float64(h - 1))
    c0 = min(int(x), wd - 2)
    r0 = min(int(y), h - 2)
    fx = x - c0
    top = np.float64(img[r0, c0]) + fx * (np.float64(img[r0, c0 + 1]) - np.float64(img[r0, c0]))
    bot = np.float64(img[r0 + 1, c0]) + fx * (np.float64(img[r0 + 1, c0 + 1]) - np.float64(img[r0 + 1, c0]))
    return top + (y - r0) * (bot - top)


@njit(cache=True, nogil=True, inline="always")
def _neighbourhood_at(up, mid, down, j, ox, oy):
    """The image at (c + ox, r + oy), |ox|, |oy| <= 1, of the interior pixel c = j + 1 of row r, given the rows
    r - 1, r, r + 1 (``up``, ``mid``, ``down``, 1-D): bilinear from the 3 × 3 neighbourhood, and |∂/∂x| + |∂/∂y|
    there (central differences, per pixel). Indices j, j + 1, j + 2 are non-negative by construction, so numba
    drops the negative-index handling and LLVM vectorises the callers' loops (float32 arithmetic: the model's
    precision; in float64 with min/max the same loop ran about 7× slower)."""
    u = _lerp3(np.float32(up[j]), np.float32(up[j + 1]), np.float32(up[j + 2]), ox)
    m = _lerp3(np.float32(mid[j]), np.float32(mid[j + 1]), np.float32(mid[j + 2]), ox)
    d = _lerp3(np.float32(down[j]), np.float32(down[j + 1]), np.float32(down[j + 2]), ox)
    grad = np.float32(0.5) * (abs(np.float32(mid[j + 2]) - np.float32(mid[j])) + abs(d - u))
    return _lerp3(u, m, d, oy), grad


@njit(cache=True, nogil=True)
def _subpix_decide_row(frame, background, off_x, off_y, bw, r, t, t_grad_px):
    """sw-subpix's BW of row ``r`` (eq. 9 read at the pixel): pixel (c, r) sits at (c - off_x, r - off_y) on the
    grid of model cells (the cells around it carry about the same offset, |offset| <= 0.5), so B there is the
    bilinear of the cells' backgrounds ``background`` (H, W) float32 (rows r - 1 .. r + 1 must be final); BW =
    |X - B| > t + t_grad_px · (|∂B/∂x| + |∂B/∂y|), the gradients in gray levels per pixel. ``t_grad_px``: the
    registration uncertainty in pixels (0: the plain threshold). Writes ``bw[r]`` (uint8 0/1)."""
    h, wd = frame.shape
    if 1 <= r < h - 1:
        up, mid, down = background[r - 1], background[r], background[r + 1]
        xr, oxr, oyr, bwr = frame[r, 1:], off_x[r, 1:], off_y[r, 1:], bw[r, 1:]
        t32, g32 = np.float32(t), np.float32(t_grad_px)
        for j in range(wd - 2):  # the interior pixels c = j + 1: contiguous loads, no branches
            b, grad = _neighbourhood_at(up, mid, down, j, -oxr[j], -oyr[j])
            bwr[j] = abs(np.float32(xr[j]) - b) > t32 + g32 * grad
        _subpix_decide_edge(frame, background, off_x, off_y, bw, r, 0, t, t_grad_px)
        _subpix_decide_edge(frame, background, off_x, off_y, bw, r, wd - 1, t, t_grad_px)
    else:
        for c in range(wd):
            _subpix_decide_edge(frame, background, off_x, off_y, bw, r, c, t, t_grad_px)


@njit(cache=True, nogil=True, inline="always")
def _subpix_decide_edge(frame, background, off_x, off_y, bw, r, c, t, t_grad_px):
    """``_subpix_decide_row`` at a pixel of the frame's border (the cells clamped to the frame)."""
    gx, gy = c - np.float64(off_x[r, c]), r - np.float64(off_y[r, c])
    b = _bilinear_clamped(background, gx, gy)
    grad = (abs(_bilinear_clamped(background, gx + 0.5, gy) - _bilinear_clamped(background, gx - 0.5, gy))
            + abs(_bilinear_clamped(background, gx, gy + 0.5) - _bilinear_clamped(background, gx, gy - 0.5)))
    bw[r, c] = abs(np.float64(frame[r, c]) - b) > t + t_grad_px * grad


@njit(cache=True, nogil=True)
def _subpix_sample_row(frame, off_x2, off_y2, r, xs):
    """X̃ of row ``r``: the frame sampled bilinearly at each cell's described point (c + off_x2, r + off_y2)
    (clamped to the pixel centres at the border), into ``xs`` (W,) float32."""
    h, wd = frame.shape
    if 1 <= r < h - 1:
        up, mid, down = frame[r - 1], frame[r], frame[r + 1]
        oxr, oyr, xsr = off_x2[r, 1:], off_y2[r, 1:], xs[1:]
        for j in range(wd - 2):
            xsr[j] = _neighbourhood_at(up, mid, down, j, oxr[j], oyr[j])[0]
        xs[0] = _bilinear_clamped(frame, np.float64(off_x2[r, 0]), r + np.float64(off_y2[r, 0]))
        xs[wd - 1] = _bilinear_clamped(frame, wd - 1 + np.float64(off_x2[r, wd - 1]),
                                       r + np.float64(off_y2[r, wd - 1]))
    else:
        for c in range(wd):
            xs[c] = _bilinear_clamped(frame, c + np.float64(off_x2[r, c]), r + np.float64(off_y2[r, c]))


@njit(cache=True, nogil=True)
def step_subpix(w, m, v, w2, m2, v2, off_x, off_y, off_x2, off_y2, frame, background, bw, hm, alpha_w, d2, t,
                w0, s0_sq, min_var, t_grad_px):
    """sw-subpix, any K (frames of at least 2 × 2 px): the cells move as in ``step_field`` (``_field_row``: whole
    cells along the homography ``hm``, the remainder carried in the offset field); each cell then learns X̃, the
    frame sampled at the point it describes (``_subpix_sample_row``); an uncovered cell starts from (w0, X̃, s0²).
    Writes (w2, m2, v2, off_x2, off_y2), each cell's background B = Σ w m (eq. 8) of the moved model *before* it
    learns X̃ into ``background`` (H, W) float32, and the BW image ``bw`` read at the pixels
    (``_subpix_decide_row``, one row behind the update). B before the update: a pixel is classified against a model
    that has not seen it yet, so an intruder's own learning does not pull B, or the gradient the threshold grows
    with, toward it (on bird_flock at registration_px 1.0, F 0.206 with B after the update, 0.260 before;
    docs/detector.md)."""
    h, wd, k_n = w.shape
    src, qx, qy, xs = np.empty(wd, np.int32), np.empty(wd), np.empty(wd), np.empty(wd, np.float32)
    wf, mf, vf = w.reshape(-1, k_n), m.reshape(-1, k_n), v.reshape(-1, k_n)
    for r in range(h):
        _field_row(hm, off_x, off_y, off_x2, off_y2, r, src, qx, qy)
        _subpix_sample_row(frame, off_x2, off_y2, r, xs)
        for c in range(wd):
            x = np.float64(xs[c])
            s = src[c]
            if s >= 0:
                for k in range(k_n):
                    w2[r, c, k] = wf[s, k]
                    m2[r, c, k] = mf[s, k]
                    v2[r, c, k] = vf[s, k]
            else:
                for k in range(k_n):
                    w2[r, c, k] = w0
                    m2[r, c, k] = x
                    v2[r, c, k] = s0_sq
            acc = 0.0
            for k in range(k_n):  # the weights sum to 1 (see step_subpix3); a fill cell's means are all X̃
                acc += w2[r, c, k] * m2[r, c, k]
            background[r, c] = acc if s >= 0 else x
            _gmm_update_pixel(w2, m2, v2, r, c, x, k_n, alpha_w, d2, w0, s0_sq, min_var)
        if r >= 1:
            _subpix_decide_row(frame, background, off_x2, off_y2, bw, r - 1, t, t_grad_px)
    _subpix_decide_row(frame, background, off_x2, off_y2, bw, h - 1, t, t_grad_px)


@njit(cache=True, nogil=True)
def step_subpix3(w, m, v, w2, m2, v2, off_x, off_y, off_x2, off_y2, frame, background, bw, hm, alpha_w, d2, t,
                 w0, s0_sq, min_var, t_grad_px):
    """``step_subpix`` for K = 3 (same arguments and semantics)."""
    h, wd, _ = w.shape
    src, qx, qy, xs = np.empty(wd, np.int32), np.empty(wd), np.empty(wd), np.empty(wd, np.float32)
    wf, mf, vf = w.reshape(-1, 3), m.reshape(-1, 3), v.reshape(-1, 3)
    for r in range(h):
        _field_row(hm, off_x, off_y, off_x2, off_y2, r, src, qx, qy)
        _subpix_sample_row(frame, off_x2, off_y2, r, xs)
        for c in range(wd):
            x = np.float64(xs[c])
            s = src[c]
            if s >= 0:
                wa, wb, wc = np.float64(wf[s, 0]), np.float64(wf[s, 1]), np.float64(wf[s, 2])
                ma, mb, mc = np.float64(mf[s, 0]), np.float64(mf[s, 1]), np.float64(mf[s, 2])
                va, vb, vc = np.float64(vf[s, 0]), np.float64(vf[s, 1]), np.float64(vf[s, 2])
            else:
                wa = wb = wc = w0
                ma = mb = mc = x
                va = vb = vc = s0_sq
            # the moved cell's weights sum to 1 (normalised by its last update); a fill cell's means are all X̃
            background[r, c] = wa * ma + wb * mb + wc * mc if s >= 0 else x
            wa, wb, wc, ma, mb, mc, va, vb, vc, _ = _update3(x, wa, wb, wc, ma, mb, mc, va, vb, vc,
                                                             alpha_w, d2, w0, s0_sq, min_var)
            _store3(w2, m2, v2, r, c, wa, wb, wc, ma, mb, mc, va, vb, vc)
        if r >= 1:
            _subpix_decide_row(frame, background, off_x2, off_y2, bw, r - 1, t, t_grad_px)
    _subpix_decide_row(frame, background, off_x2, off_y2, bw, h - 1, t, t_grad_px)


# ------------------------------------------------------------------------ bilinear model warp (homo, homo-imu, sw-warp)
# The GMM of homo/homo-imu/sw-warp is resampled every frame: each new cell is the bilinear interpolation of the
# previous model's four cells around the point the homography maps it to, plane by plane (w, m and s² of every
# Gaussian), then the GMM update. One fused pass reads the previous model once and writes the new one once, where
# warping the 3 × K planes with OpenCV and updating them afterwards streamed the model through memory four times
# and dominated these detectors' cost (docs/detector.md, "The model warp kernel").


@njit(cache=True, nogil=True, error_model="numpy")
def _warp_row(hm, h, wd, r, src, fx, fy):
    """The bilinear taps of output row ``r``: the background now at (c, r) was at q = H·(c, r, 1) in the previous
    frame (``hm`` (3, 3) float64, previous pixel ← current pixel). ``src`` (W,) int32 gets the flat index sr * W +
    sc of the top-left tap (-1: q outside the pixel centres [0, W-1] × [0, H-1], or behind the camera: uncovered),
    (fx, fy) (W,) float32 the weights of the right and lower taps in [0, 1] (sc <= W - 2, sr <= H - 2, so all four
    taps lie in the frame; a q on the last column or row has weight 1 there). Frames of at least 2 × 2 px.

    float32 arithmetic (q to about 1e-4 px at 1280 px: far below the registration's own error), so the loop
    vectorises eight wide: about 0.95 ms per 640×480 frame, against 1.4 ms in float64."""
    f32 = np.float32
    x0 = f32(hm[0, 1] * r + hm[0, 2])  # q = (x0 + h00 c, y0 + h10 c) / (z0 + h20 c)
    y0 = f32(hm[1, 1] * r + hm[1, 2])
    z0 = f32(hm[2, 1] * r + hm[2, 2])
    h00, h10, h20 = f32(hm[0, 0]), f32(hm[1, 0]), f32(hm[2, 0])
    xmax, ymax, zero, one = f32(wd - 1), f32(h - 1), f32(0.0), f32(1.0)
    cmax, rmax, wd32 = np.int32(wd - 2), np.int32(h - 2), np.int32(wd)
    for c in range(wd):
        cf = f32(c)
        z = z0 + h20 * cf
        iz = one / z
        x = (x0 + h00 * cf) * iz
        y = (y0 + h10 * cf) * iz
        # NaN and ±inf (z = 0) fail these comparisons too: uncovered
        inside = (z > zero) & (x >= zero) & (x <= xmax) & (y >= zero) & (y <= ymax)
        x = x if inside else zero
        y = y if inside else zero
        sc = min(np.int32(x), cmax)
        sr = min(np.int32(y), rmax)
        fx[c] = x - f32(sc)
        fy[c] = y - f32(sr)
        src[c] = sr * wd32 + sc if inside else np.int32(-1)


@njit(cache=True, nogil=True)
def _warp_decide_row(frame, background, bw, r, t, t_grad_px):
    """sw-warp's BW of row ``r`` against the warped model's background ``background`` (H, W) float32 before the
    update (rows r - 1 .. r + 1 final): |X - B| > t + t_grad_px · (|∂B/∂x| + |∂B/∂y|), the derivatives half the
    central differences (a reflected border: 0 across the frame's edge). Writes ``bw[r]`` (uint8 0/1)."""
    h, wd = frame.shape
    t32, g32, half = np.float32(t), np.float32(t_grad_px), np.float32(0.5)
    mid = background[r]
    up, down = mid, mid  # the first and last rows: reflect-101, B[-1] = B[1], so the difference is 0
    if 1 <= r < h - 1:
        up, down = background[r - 1], background[r + 1]
    xr, bwr = frame[r], bw[r]
    for c in range(1, wd - 1):
        grad = half * (abs(mid[c + 1] - mid[c - 1]) + abs(down[c] - up[c]))
        bwr[c] = abs(np.float32(xr[c]) - mid[c]) > t32 + g32 * grad
    for c in (0, wd - 1):
        grad = half * abs(down[c] - up[c])
        bwr[c] = abs(np.float32(xr[c]) - mid[c]) > t32 + g32 * grad


@njit(cache=True, nogil=True)
def step_warp(w, m, v, w2, m2, v2, frame, background, bw, hm, alpha_w, d2, t, w0, s0_sq, min_var, t_grad_px,
              decide_before):
    """homo/homo-imu/sw-warp, any K: the model (w, m, v), each (K, H, W) float32 (one plane per Gaussian), warped
    bilinearly along ``hm`` (3, 3) (previous pixel ← current pixel; ``_warp_row``), an uncovered cell filled with
    (w0, X, s0²) (X: the current pixel), then the GMM update (eqs. 1–7) into (w2, m2, v2). ``background`` (H, W)
    float32 gets the warped model's B = Σ w m before the update (X where uncovered). BW into ``bw`` (H, W) uint8:
    with ``decide_before`` sw-warp's rule (``_warp_decide_row``, one row behind the update), else |X - B| > t with
    B after the update (eq. 9). Frames of at least 2 × 2 px."""
    k_n, h, wd = w.shape
    src, fx, fy = np.empty(wd, np.int32), np.empty(wd, np.float32), np.empty(wd, np.float32)
    wf, mf, vf = w.reshape(k_n, -1), m.reshape(k_n, -1), v.reshape(k_n, -1)
    # the per-pixel update indexes (H, W, K): views of the planes
    w2p, m2p, v2p = np.transpose(w2, (1, 2, 0)), np.transpose(m2, (1, 2, 0)), np.transpose(v2, (1, 2, 0))
    for r in range(h):
        _warp_row(hm, h, wd, r, src, fx, fy)
        for c in range(wd):
            x = np.float64(frame[r, c])
            s = src[c]
            if s >= 0:
                ax, ay = fx[c], fy[c]
                a00, a01, a10, a11 = (1.0 - ax) * (1.0 - ay), ax * (1.0 - ay), (1.0 - ax) * ay, ax * ay
                s01, s10, s11 = s + 1, s + wd, s + wd + 1
                acc = 0.0
                for k in range(k_n):
                    wk = a00 * wf[k, s] + a01 * wf[k, s01] + a10 * wf[k, s10] + a11 * wf[k, s11]
                    mk = a00 * mf[k, s] + a01 * mf[k, s01] + a10 * mf[k, s10] + a11 * mf[k, s11]
                    w2p[r, c, k] = wk
                    m2p[r, c, k] = mk
                    v2p[r, c, k] = a00 * vf[k, s] + a01 * vf[k, s01] + a10 * vf[k, s10] + a11 * vf[k, s11]
                    acc += np.float64(w2p[r, c, k]) * np.float64(m2p[r, c, k])
                background[r, c] = acc  # Σ w m: the bilinear of weights that sum to 1 sums to 1
            else:
                for k in range(k_n):
                    w2p[r, c, k] = w0
                    m2p[r, c, k] = x
                    v2p[r, c, k] = s0_sq
                background[r, c] = x
            b = _gmm_update_pixel(w2p, m2p, v2p, r, c, x, k_n, alpha_w, d2, w0, s0_sq, min_var)
            if not decide_before:
                bw[r, c] = 1 if abs(x - b) > t else 0
        if decide_before and r >= 1:
            _warp_decide_row(frame, background, bw, r - 1, t, t_grad_px)
    if decide_before:
        _warp_decide_row(frame, background, bw, h - 1, t, t_grad_px)


@njit(cache=True, nogil=True, fastmath={"contract"})
def _warp_gather3_row(wf, mf, vf, xrow, wd, src, fx, fy, w0, s0_sq, rows, b_before):
    """The warped model of one output row, K = 3: ``rows`` (9, W) float32 gets w, m and s² of the three
    Gaussians (rows 0-2, 3-5, 6-8), bilinear at the taps of ``_warp_row`` (src, fx, fy) from the previous model's
    planes flattened to (3, H·W), or the fill (w0, X, s0²) where uncovered (X: ``xrow``, the current pixels);
    ``b_before`` (W,) float32 the background Σ w m of the warped cell (the weights of a covered one sum to 1 as
    its taps' do), X where uncovered. float32 with fused multiply-adds (the model's precision)."""
    one, w0f, s0f = np.float32(1.0), np.float32(w0), np.float32(s0_sq)
    wdu = np.uint32(wd)
    for c in range(wd):
        s = src[c]
        covered = s >= 0
        s00 = np.uint32(s if covered else 0)  # unsigned: no negative-index handling in the gathers
        s01, s10 = s00 + np.uint32(1), s00 + wdu
        s11 = s10 + np.uint32(1)
        ax, ay = np.float32(fx[c]), np.float32(fy[c])
        a00, a01, a10, a11 = (one - ax) * (one - ay), ax * (one - ay), (one - ax) * ay, ax * ay
        x = np.float32(xrow[c])
        b = np.float32(0.0)
        for k in range(3):
            wk = a00 * wf[k, s00] + a01 * wf[k, s01] + a10 * wf[k, s10] + a11 * wf[k, s11]
            mk = a00 * mf[k, s00] + a01 * mf[k, s01] + a10 * mf[k, s10] + a11 * mf[k, s11]
            vk = a00 * vf[k, s00] + a01 * vf[k, s01] + a10 * vf[k, s10] + a11 * vf[k, s11]
            b += wk * mk
            rows[k, c] = wk if covered else w0f
            rows[3 + k, c] = mk if covered else x
            rows[6 + k, c] = vk if covered else s0f
        b_before[c] = b if covered else x


@njit(cache=True, nogil=True, inline="always", fastmath={"contract"}, error_model="numpy")
def _update3_lanes(x, wa, wb, wc, ma, mb, mc, va, vb, vc, aw, d2, w0, s0_sq, min_var):
    """``_update3``'s GMM update of one pixel in float32 with no branches: every choice (the matched Gaussian,
    the largest weight among the matches, the replaced one with its tie rule) is a 0/1 factor, so the loops that
    call it vectorise. Multiplying by 0 or 1 and adding 0 are exact, so it computes ``_update3``'s equations, in
    float32 arithmetic. All arguments float32; returns the 9 new parameters and B (eq. 8)."""
    one, zero, tiny = np.float32(1.0), np.float32(0.0), np.float32(_TINY_WEIGHT)
    keep = one - aw
    da, db, dc = x - ma, x - mb, x - mc
    ok_a = np.float32(da * da <= d2 * va)
    ok_b = np.float32(db * db <= d2 * vb)
    ok_c = np.float32(dc * dc <= d2 * vc)
    best_w = ok_a * wa - (one - ok_a)  # the first match's weight, or -1
    sel_b = ok_b * np.float32(wb > best_w)
    best_w = sel_b * wb + (one - sel_b) * best_w
    is_c = ok_c * np.float32(wc > best_w)
    is_b = sel_b * (one - is_c)
    is_a = ok_a * (one - sel_b) * (one - is_c)
    matched = max(max(ok_a, ok_b), ok_c)
    unmatched = one - matched
    w_best = is_a * wa + is_b * wb + is_c * wc
    d_best = is_a * da + is_b * db + is_c * dc
    v_best = is_a * va + is_b * vb + is_c * vc
    rate = min(aw / max(w_best, tiny), one)
    v_new = max((one - rate) * v_best + rate * d_best * d_best, min_var)
    rep_c = np.float32(wc <= min(wa, wb))  # no match: the smallest weight is replaced, ties → the highest k
    rep_b = (one - rep_c) * np.float32(wb <= wa)
    rep_a = (one - rep_c) * (one - rep_b)
    fill_a, fill_b, fill_c = unmatched * rep_a, unmatched * rep_b, unmatched * rep_c
    wa = matched * (keep * wa + is_a * aw) + unmatched * (rep_a * w0 + (one - rep_a) * wa)
    wb = matched * (keep * wb + is_b * aw) + unmatched * (rep_b * w0 + (one - rep_b) * wb)
    wc = matched * (keep * wc + is_c * aw) + unmatched * (rep_c * w0 + (one - rep_c) * wc)
    ma = is_a * ((one - rate) * ma + rate * x) + fill_a * x + (one - is_a - fill_a) * ma
    mb = is_b * ((one - rate) * mb + rate * x) + fill_b * x + (one - is_b - fill_b) * mb
    mc = is_c * ((one - rate) * mc + rate * x) + fill_c * x + (one - is_c - fill_c) * mc
    va = is_a * v_new + fill_a * s0_sq + (one - is_a - fill_a) * va
    vb = is_b * v_new + fill_b * s0_sq + (one - is_b - fill_b) * vb
    vc = is_c * v_new + fill_c * s0_sq + (one - is_c - fill_c) * vc
    total = wa + wb + wc
    inv = one / total if total > zero else one
    wa, wb, wc = wa * inv, wb * inv, wc * inv
    return wa, wb, wc, ma, mb, mc, va, vb, vc, wa * ma + wb * mb + wc * mc


@njit(cache=True, nogil=True, inline="always", fastmath={"contract"}, error_model="numpy")
def _update3_column(rows, xrow, c, aw, d2, w0, s0_sq, min_var):
    """``_update3_lanes`` of column ``c`` of the row buffers ``rows`` (9, W) and the pixels ``xrow``."""
    return _update3_lanes(np.float32(xrow[c]), rows[0, c], rows[1, c], rows[2, c], rows[3, c], rows[4, c],
                          rows[5, c], rows[6, c], rows[7, c], rows[8, c], aw, d2, w0, s0_sq, min_var)


@njit(cache=True, nogil=True, fastmath={"contract"}, error_model="numpy")
def _update3_wm_row(rows, xrow, wd, aw, d2, w0, s0_sq, min_var, wa_out, wb_out, wc_out, ma_out, mb_out, mc_out,
                    b_after):
    """``_update3_lanes`` over one row of ``rows`` (9, W), storing the new weights and means into the model's rows
    (``wa_out`` … ``mc_out``, (W,) each) and B after the update into ``b_after`` (W,); the parameters float32.
    The variances come from ``_update3_v_row``: one loop storing all ten results needs more run-time overlap
    checks of its arrays than LLVM makes before it vectorises; two loops of the same arithmetic need fewer, and
    vectorised they cost far less than one scalar loop."""
    for c in range(wd):
        wa, wb, wc, ma, mb, mc, _va, _vb, _vc, b = _update3_column(rows, xrow, c, aw, d2, w0, s0_sq, min_var)
        wa_out[c] = wa
        wb_out[c] = wb
        wc_out[c] = wc
        ma_out[c] = ma
        mb_out[c] = mb
        mc_out[c] = mc
        b_after[c] = b


@njit(cache=True, nogil=True, fastmath={"contract"}, error_model="numpy")
def _update3_v_row(rows, xrow, wd, aw, d2, w0, s0_sq, min_var, va_out, vb_out, vc_out):
    """The new variances of ``_update3_lanes`` over one row, into the model's rows; see ``_update3_wm_row``."""
    for c in range(wd):
        _wa, _wb, _wc, _ma, _mb, _mc, va, vb, vc, _b = _update3_column(rows, xrow, c, aw, d2, w0, s0_sq, min_var)
        va_out[c] = va
        vb_out[c] = vb
        vc_out[c] = vc


@njit(cache=True, nogil=True)
def step_warp3(w, m, v, w2, m2, v2, frame, background, bw, hm, alpha_w, d2, t, w0, s0_sq, min_var, t_grad_px,
               decide_before):
    """``step_warp`` for K = 3 (same arguments, (3, H, W) planes, same semantics) in float32 arithmetic and
    vectorised passes per row: the taps (``_warp_row``), the warped cells (``_warp_gather3_row``), the branch-free
    update straight into the new model's rows (``_update3_wm_row``, ``_update3_v_row``); the values can differ
    from ``step_warp``'s (float64) in the last bits of float32."""
    _, h, wd = w.shape
    src, fx, fy = np.empty(wd, np.int32), np.empty(wd, np.float32), np.empty(wd, np.float32)
    rows = np.empty((9, wd), np.float32)
    b_after = np.empty(wd, np.float32)
    wf, mf, vf = w.reshape(3, -1), m.reshape(3, -1), v.reshape(3, -1)
    t32 = np.float32(t)
    f32 = (np.float32(alpha_w), np.float32(d2), np.float32(w0), np.float32(s0_sq), np.float32(min_var))
    for r in range(h):
        xrow = frame[r]
        _warp_row(hm, h, wd, r, src, fx, fy)
        _warp_gather3_row(wf, mf, vf, xrow, wd, src, fx, fy, w0, s0_sq, rows, background[r])
        _update3_wm_row(rows, xrow, wd, *f32, w2[0, r], w2[1, r], w2[2, r], m2[0, r], m2[1, r], m2[2, r], b_after)
        _update3_v_row(rows, xrow, wd, *f32, v2[0, r], v2[1, r], v2[2, r])
        if not decide_before:
            bwr = bw[r]
            for c in range(wd):
                bwr[c] = abs(np.float32(xrow[c]) - b_after[c]) > t32
        elif r >= 1:
            _warp_decide_row(frame, background, bw, r - 1, t, t_grad_px)
    if decide_before:
        _warp_decide_row(frame, background, bw, h - 1, t, t_grad_px)
