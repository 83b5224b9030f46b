"""Pure-Python golden models of single blocks for the cocotb block tests (one value at a time, no numpy; except
recip_divide, on numpy arrays). They restate the README's arithmetic table independently of
detector/fixed_point.py's vectorised kernel (and a unit test checks the two agree)."""

from __future__ import annotations

W_ONE = 1 << 15
U16 = 0xFFFF


def lerp(f: int, a: int, b: int) -> int:
    """Interpolator arithmetic (eqs. 12-17), f in Q.8."""
    return (f * a + (256 - f) * b + 128) >> 8


def median_row(bits: list[int], n: int) -> list[int]:
    """Counter-based 1-D binary median (outside counts as 0)."""
    half = n // 2
    w = len(bits)
    return [int(sum(bits[j] for j in range(c - half, c + half + 1) if 0 <= j < w) > half) for c in range(w)]


def unpack(word: int, k: int) -> list[tuple[int, int, int]]:
    """Model word → [(w Q1.15, m Q8.8, v Q12.4)] per Gaussian."""
    return [((word >> (48 * i)) & U16, (word >> (48 * i + 16)) & U16, (word >> (48 * i + 32)) & U16)
            for i in range(k)]


def pack(gs: list[tuple[int, int, int]]) -> int:
    word = 0
    for i, (w, m, v) in enumerate(gs):
        word |= (w | (m << 16) | (v << 32)) << (48 * i)
    return word


def gmm_update(gs: list[tuple[int, int, int]], x: int, aw: int, w0: int, s0: int, min_var: int, d2: int):
    """One pixel's GMM update, normaliser and background; returns (new gaussians, B in Q8.8)."""
    k = len(gs)
    xs = x << 8
    w = [g[0] for g in gs]
    m = [g[1] for g in gs]
    v = [g[2] for g in gs]
    best = -1
    for i in range(k):
        d = xs - m[i]
        if d * d <= (d2 * v[i]) << 8 and (best < 0 or w[i] > w[best]):
            best = i
    if best >= 0:
        wo = w[best]
        wu = [min(((w[i] * (W_ONE - aw) + (1 << 14)) >> 15) + (aw if i == best else 0), U16) for i in range(k)]
        alpha = W_ONE if wo <= aw else (aw << 15) // wo
        d = xs - m[best]
        m[best] = m[best] + ((alpha * d + (1 << 14)) >> 15)
        dd = min((d * d + (1 << 11)) >> 12, U16)
        v[best] = max(v[best] + ((alpha * (dd - v[best]) + (1 << 14)) >> 15), min_var)
    else:
        low = 0
        for i in range(1, k):
            if w[i] <= w[low]:
                low = i
        wu = list(w)
        wu[low], m[low], v[low] = w0, xs, s0
    tot = sum(wu)
    rcp = (1 << 20) - 1 if tot <= (1 << 10) else (1 << 30) // tot
    wn = [min((wi * rcp + (1 << 14)) >> 15, U16) for wi in wu]
    bg = min((sum(wn[i] * m[i] for i in range(k)) + (1 << 14)) >> 15, U16)
    return list(zip(wn, m, v, strict=True)), bg


def regions_8conn(bits: list[list[int]]) -> list[tuple[int, int, int, int, int]]:
    """The 8-connected regions of a binary image (rows of 0/1) by flood fill: (x0, y0, x1, y1, area) each, box
    inclusive, sorted by (y0, x0, y1, x1, area) (the order the driver sorts the boundary finder's boxes in)."""
    h, w = len(bits), len(bits[0])
    seen = [[False] * w for _ in range(h)]
    out = []
    for y in range(h):
        for x in range(w):
            if not bits[y][x] or seen[y][x]:
                continue
            seen[y][x] = True
            stack = [(x, y)]
            x0, y0, x1, y1, area = x, y, x, y, 0
            while stack:
                cx, cy = stack.pop()
                area += 1
                x0, y0, x1, y1 = min(x0, cx), min(y0, cy), max(x1, cx), max(y1, cy)
                for ny in (cy - 1, cy, cy + 1):
                    for nx in (cx - 1, cx, cx + 1):
                        if 0 <= ny < h and 0 <= nx < w and bits[ny][nx] and not seen[ny][nx]:
                            seen[ny][nx] = True
                            stack.append((nx, ny))
            out.append((x0, y0, x1, y1, area))
    return sorted(out, key=lambda b: (b[1], b[0], b[3], b[2], b[4]))


# recip_divider.v's constants: table index bits, fraction bits of the table's r0 and of the Newton step's r1
RECIP_TB, RECIP_F0, RECIP_F1 = 10, 12, 22


def recip_divide(num_hi, num_sh: int, den, den_w: int):
    """recip_divider.v's steps on numpy int64 arrays, integer for integer: (q0, remainder num - q0 den) with
    num = num_hi << num_sh; the RTL's quotient is q0 + (remainder >= den). For den >= 1."""
    import numpy as np

    tb, f0, f1 = RECIP_TB, RECIP_F0, RECIP_F1
    num_hi = np.asarray(num_hi, np.int64)
    den = np.asarray(den, np.int64)
    i = np.arange(1 << tb, dtype=np.int64)
    table = ((1 << (f0 + tb + 2)) + (1 << tb) + i) // ((1 << (tb + 1)) + 2 * i + 1)
    p = np.frexp(den.astype(np.float64))[1].astype(np.int64) - 1  # the leading one (exact below 2^53)
    dn = den << (den_w - 1 - p)
    r0 = table[(dn >> (den_w - 1 - tb)) & ((1 << tb) - 1)]
    delta = (1 << (den_w + f0)) - dn * r0
    r1 = (r0 << (f1 - f0)) + ((r0 * delta) >> (den_w + 2 * f0 - f1))
    q0 = ((num_hi * r1) << num_sh) >> (f1 + 1 + p)
    return q0, (num_hi << num_sh) - q0 * den
