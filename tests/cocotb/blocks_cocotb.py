"""cocotb tests of single blocks (run through cocotb_tools.runner by tests/test_rtl_cocotb.py): every output word
is compared against the pure-Python golden models in golden.py."""

from __future__ import annotations

import random

import cocotb
import golden
from cocotb.clock import Clock
from cocotb.triggers import FallingEdge, RisingEdge

PX = PY = 2


async def _reset(dut):
    cocotb.start_soon(Clock(dut.clk, 10, unit="ns").start())
    for name in ("mh_in_valid", "mv_in_valid", "ip_t_valid", "bg_in_valid", "bg_init", "ip_bypass", "bf_start",
                 "bf_in_valid"):
        getattr(dut, name).value = 0
    dut.rst.value = 1
    for _ in range(3):
        await RisingEdge(dut.clk)
    await FallingEdge(dut.clk)
    dut.rst.value = 0


def _u(sig) -> int:
    v = sig.value
    return v.to_unsigned() if hasattr(v, "to_unsigned") else int(v)


@cocotb.test()
async def median_h_matches_golden(dut):
    """Horizontal median: random rows with pad columns and random input gaps."""
    await _reset(dut)
    rng = random.Random(1)
    w, rows = 16, 5
    bits = [[rng.random() < 0.5 for _ in range(w)] for _ in range(rows)]
    got = []
    for r in range(rows):
        for c in range(w + PX):
            while rng.random() < 0.2:  # bubble
                dut.mh_in_valid.value = 0
                await RisingEdge(dut.clk)
                await FallingEdge(dut.clk)
                if _u(dut.mh_out_valid):
                    got.append((_u(dut.mh_out_c), _u(dut.mh_out_r), _u(dut.mh_out_bit)))
            dut.mh_in_valid.value = 1
            dut.mh_in_c.value = c
            dut.mh_in_r.value = r
            dut.mh_in_bit.value = int(bits[r][c]) if c < w else 0
            await RisingEdge(dut.clk)
            await FallingEdge(dut.clk)
            if _u(dut.mh_out_valid):
                got.append((_u(dut.mh_out_c), _u(dut.mh_out_r), _u(dut.mh_out_bit)))
    dut.mh_in_valid.value = 0
    for _ in range(3):
        await RisingEdge(dut.clk)
        await FallingEdge(dut.clk)
        if _u(dut.mh_out_valid):
            got.append((_u(dut.mh_out_c), _u(dut.mh_out_r), _u(dut.mh_out_bit)))
    want = [(c, r, b) for r in range(rows) for c, b in enumerate(golden.median_row([int(x) for x in bits[r]], 5))]
    assert got == want, (got[:10], want[:10])


@cocotb.test()
async def median_v_matches_golden(dut):
    """Vertical median with the BW image buffer: columns of a random image, pad rows at the bottom."""
    await _reset(dut)
    rng = random.Random(2)
    w, h = 16, 6
    img = [[int(rng.random() < 0.5) for _ in range(w)] for _ in range(h)]
    got = []
    for r in range(h + PY):
        for c in range(w):
            dut.mv_in_valid.value = 1
            dut.mv_in_c.value = c
            dut.mv_in_r.value = r
            dut.mv_in_bit.value = img[r][c] if r < h else 0
            await RisingEdge(dut.clk)
            await FallingEdge(dut.clk)
            if _u(dut.mv_out_valid):
                got.append((_u(dut.mv_out_c), _u(dut.mv_out_r), _u(dut.mv_out_bit)))
    dut.mv_in_valid.value = 0
    for _ in range(4):
        await RisingEdge(dut.clk)
        await FallingEdge(dut.clk)
        if _u(dut.mv_out_valid):
            got.append((_u(dut.mv_out_c), _u(dut.mv_out_r), _u(dut.mv_out_bit)))
    cols = [golden.median_row([img[r][c] for r in range(h)], 5) for c in range(w)]
    want = [(c, r, cols[c][r]) for r in range(h) for c in range(w)]
    assert got == want, (got[:10], want[:10])


async def _interp_run(dut, rng, fx, fy, bypass):
    w, h = 8, 6
    w0, s0 = rng.randrange(1 << 16), rng.randrange(1 << 16)
    dut.ip_fx.value = fx
    dut.ip_fy.value = fy
    dut.ip_bypass.value = bypass
    dut.ip_w0.value = w0
    dut.ip_s0.value = s0
    S, plb = {}, {}
    xfill_prev = 0
    got = []
    for r in range(h + 1 + PY):
        for c in range(w + 1 + PX):
            inr = rng.random() < 0.7
            word = rng.randrange(1 << 48)
            px, pl = rng.randrange(256), rng.randrange(256)
            xfill = (px if r < h else pl) if c < w else xfill_prev
            xfill_prev = xfill
            S[c, r] = word if inr else golden.pack([(w0, xfill << 8, s0)])
            plb[c, r] = pl
            dut.ip_t_valid.value = 1
            dut.ip_t_c.value = c
            dut.ip_t_r.value = r
            dut.ip_t_inrange.value = int(inr)
            dut.ip_t_px.value = px
            dut.ip_t_plb.value = pl
            dut.ip_t_word.value = word
            await RisingEdge(dut.clk)
            await FallingEdge(dut.clk)
            if _u(dut.ip_m_valid):
                got.append((_u(dut.ip_m_c), _u(dut.ip_m_r), _u(dut.ip_m_real), _u(dut.ip_m_x), _u(dut.ip_m_model)))
    dut.ip_t_valid.value = 0
    for _ in range(12):  # drain: more than the interpolator's latency
        await RisingEdge(dut.clk)
        await FallingEdge(dut.clk)
        if _u(dut.ip_m_valid):
            got.append((_u(dut.ip_m_c), _u(dut.ip_m_r), _u(dut.ip_m_real), _u(dut.ip_m_x), _u(dut.ip_m_model)))

    def field(word, j):
        return (word >> (16 * j)) & 0xFFFF

    def sx(c, r):
        if bypass:
            return S[c + 1, r]
        return sum(golden.lerp(fx, field(S[c, r], j), field(S[c + 1, r], j)) << (16 * j) for j in range(3))

    want = []
    for r in range(h + PY):
        for c in range(w + PX):
            if bypass:
                mm = sx(c, r + 1)
            else:
                a, b = sx(c, r), sx(c, r + 1)
                mm = sum(golden.lerp(fy, field(a, j), field(b, j)) << (16 * j) for j in range(3))
            want.append((c, r, int(c < w and r < h), plb[c, r + 1], mm))
    # every real output word must match; pad positions only carry position and the real flag
    assert [g[:3] for g in got] == [x[:3] for x in want]
    for g, x in zip(got, want, strict=True):
        if x[2]:
            assert g == x, (g, x)


@cocotb.test()
async def interpolator_matches_golden(dut):
    """Integer-shift fill + x then y interpolation, random f, and the bypass mode."""
    await _reset(dut)
    rng = random.Random(3)
    for fx, fy, bypass in [(0, 0, 0), (37, 201, 0), (255, 1, 0), (128, 128, 0), (77, 99, 1)]:
        await _interp_run(dut, rng, fx, fy, bypass)


@cocotb.test()
async def gmm_update_matches_golden(dut):
    """GMM update, dividers, normaliser and background on random pixels (matches, misses, clamps)."""
    await _reset(dut)
    rng = random.Random(4)
    aw, w0, s0, min_var, d2 = 655, 1638, 3600, 256, 100
    dut.bg_aw.value = aw
    dut.bg_w0.value = w0
    dut.bg_s0.value = s0
    dut.bg_min_var.value = min_var
    dut.bg_d2.value = d2
    cases = []
    for _ in range(400):
        x = rng.randrange(256)
        gs = []
        for _ in range(3):
            kind = rng.random()
            m = min(max((x << 8) + rng.randrange(-40 * 256, 40 * 256), 0), 0xFFFF) if kind < 0.6 \
                else rng.randrange(1 << 16)
            w = rng.choice([0, rng.randrange(700), rng.randrange(1 << 15), rng.randrange(1 << 16)])
            v = rng.choice([min_var, rng.randrange(1 << 16), s0])
            gs.append((w, m, v))
        cases.append((x, gs))
    got_wr, got_bg = [], []
    n_in = 0
    tail = 0
    while tail < 80:  # drain: more than the generator's latency
        if n_in == len(cases):
            tail += 1
        if n_in < len(cases) and rng.random() < 0.9:
            x, gs = cases[n_in]
            dut.bg_in_valid.value = 1
            dut.bg_in_c.value = n_in & 0xFFFF
            dut.bg_in_r.value = 0
            dut.bg_in_real.value = 1
            dut.bg_in_x.value = x
            dut.bg_in_model.value = golden.pack(gs)
            n_in += 1
        else:
            dut.bg_in_valid.value = 0
        await RisingEdge(dut.clk)
        await FallingEdge(dut.clk)
        if _u(dut.bg_wr_en):
            got_wr.append(_u(dut.bg_wr_data))
        if _u(dut.bg_out_valid):
            got_bg.append((_u(dut.bg_out_c), _u(dut.bg_out_bg)))
    assert n_in == len(cases)
    want = [golden.gmm_update(gs, x, aw, w0, s0, min_var, d2) for x, gs in cases]
    assert len(got_wr) == len(want) and len(got_bg) == len(want)
    for i, ((gw, (c, bg)), (gs, wbg)) in enumerate(zip(zip(got_wr, got_bg, strict=True), want, strict=True)):
        assert golden.unpack(gw, 3) == gs, (i, golden.unpack(gw, 3), gs)
        assert (c, bg) == (i, wbg), (i, bg, wbg)


def _bf_images(rng: random.Random, w: int, h: int) -> list[list[list[int]]]:
    """Boundary finder stimuli: random densities, U/V merges, a comb, a spiral-like ring, isolated pixels at a
    pitch of 2 (more regions than the 31 labels), an empty and a full frame."""
    imgs = [[[int(rng.random() < p) for _ in range(w)] for _ in range(h)] for p in (0.15, 0.3, 0.45, 0.6, 0.75)]
    imgs += [[[int(rng.random() < p) for _ in range(w)] for _ in range(h)] for p in (0.5, 0.55, 0.65)]
    comb = [[int(y >= h - 2 or x % 3 == 0) for x in range(w)] for y in range(h)]
    vees = [[int(abs((x % 8) - 3.5) > 2.5 - y * 0.6 and y < 5) for x in range(w)] for y in range(h)]
    ring = [[int(y in (1, h - 2) and 1 <= x <= w - 2 or x in (1, w - 2) and 1 <= y <= h - 2
                 or (y == 3 and 3 <= x <= w - 4) or (x == w - 4 and 3 <= y <= h - 3)) for x in range(w)]
            for y in range(h)]
    dots = [[int(x % 2 == 0 and y % 2 == 0) for x in range(w)] for y in range(h)]
    stairs = [[int((x + y) % 5 == 0 or (x - y) % 7 == 0) for x in range(w)] for y in range(h)]
    return imgs + [comb, vees, ring, dots, stairs, [[0] * w for _ in range(h)], [[1] * w for _ in range(h)]]


async def _bf_clock(dut, out: dict) -> None:
    """One clock of the boundary finder; collects boxes and the done pulse's status into ``out``."""
    await RisingEdge(dut.clk)
    await FallingEdge(dut.clk)
    if _u(dut.bf_box_valid):
        out["got"].append((_u(dut.bf_box_x0), _u(dut.bf_box_y0), _u(dut.bf_box_x1), _u(dut.bf_box_y1),
                           _u(dut.bf_box_area)))
    if _u(dut.bf_done):
        out["done"], out["overflow"] = True, bool(_u(dut.bf_overflow))


@cocotb.test()
async def boundary_finder_matches_golden(dut):
    """Boundary finder (W=16, H=10, 31 labels, 32 edges): boxes against an 8-connected flood fill, frame after
    frame with random input gaps; the overflow flag whenever the regions alone exceed the labels."""
    await _reset(dut)
    rng = random.Random(3)
    w, h, max_labels = 16, 10, 31
    n_exact = n_over = 0
    for img in _bf_images(rng, w, h):
        min_area = rng.choice([1, 1, 2, 3])
        dut.bf_min_area.value = min_area
        dut.bf_start.value = 1
        await RisingEdge(dut.clk)
        await FallingEdge(dut.clk)
        dut.bf_start.value = 0
        out = {"got": [], "done": False, "overflow": False}
        for r in range(h):
            for c in range(w):
                while rng.random() < 0.15:
                    dut.bf_in_valid.value = 0
                    await _bf_clock(dut, out)
                dut.bf_in_valid.value = 1
                dut.bf_in_c.value = c
                dut.bf_in_r.value = r
                dut.bf_in_bit.value = img[r][c]
                await _bf_clock(dut, out)
        dut.bf_in_valid.value = 0
        for _ in range(5000):
            if out["done"]:
                break
            await _bf_clock(dut, out)
        assert out["done"], "no done pulse"
        regions = golden.regions_8conn(img)
        want = [b for b in regions if b[4] >= min_area]
        if len(regions) > max_labels:
            assert out["overflow"], (len(regions), "regions but no overflow")
            n_over += 1
        elif not out["overflow"]:
            assert sorted(out["got"], key=lambda b: (b[1], b[0], b[3], b[2], b[4])) == want, (img, out["got"], want)
            n_exact += 1
        for _ in range(3):
            await _bf_clock(dut, out)
    assert n_exact >= 8 and n_over >= 1, (n_exact, n_over)


DIVIDER_LATENCY = 13  # recip_divider's documented latency (clocks)


@cocotb.test()
async def dividers_match_floor(dut):
    """recip_divider in the background generator's two configurations against exact floor division, one operand
    pair per clock: alpha_w * 2^15 / w for w > alpha_w (the range the caller does not clamp), and 2^30 / sum for
    sum > 1024 (the range it does not saturate); boundary divisors (near powers of two, the range ends) and
    random ones."""
    await _reset(dut)
    rng = random.Random(11)
    sums = [1025, 1026, (1 << 20) - 1, (1 << 20) - 2]
    sums += [v for b in range(11, 20) for v in ((1 << b) - 1, 1 << b, (1 << b) + 1)]
    sums += [rng.randrange(1025, 1 << 20) for _ in range(6000)]
    alphas = []
    for aw in (0, 1, 2, 328, 655, 1638, 16384, 32767, 65534):
        alphas += [(aw, w) for w in (aw + 1, aw + 2, 65535, 65534) if aw < w < 65536]
        alphas += [(aw, w) for b in range(aw.bit_length(), 16) for w in ((1 << b) - 1, 1 << b, (1 << b) + 1)
                   if aw < w < 65536]
    alphas += [(aw, rng.randrange(aw + 1, 65536)) for aw in (rng.randrange(65535) for _ in range(6000))]
    n = max(len(sums), len(alphas))
    sums += [sums[-1]] * (n - len(sums))
    alphas += [alphas[-1]] * (n - len(alphas))
    bad = []
    for i in range(n + DIVIDER_LATENCY + 1):
        await FallingEdge(dut.clk)
        j = i - DIVIDER_LATENCY  # set at the falling edge j, captured at the next rising edge, out DIVIDER_LATENCY clocks later
        if 0 <= j < n:
            s, (aw, w) = sums[j], alphas[j]
            got_n, got_a = _u(dut.dvn_quo), _u(dut.dva_quo)
            if got_n != (1 << 30) // s or got_a != (aw << 15) // w:
                bad.append((s, got_n, (1 << 30) // s, aw, w, got_a, (aw << 15) // w))
        if i < n:
            dut.dvn_den.value = sums[i]
            dut.dva_num_hi.value, dut.dva_den.value = alphas[i]
    assert not bad, bad[:10]
