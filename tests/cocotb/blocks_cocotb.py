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
    for name in ("mh_in_valid", "mv_in_valid", "ip_t_valid", "bg_in_valid", "bg_init", "ip_bypass"):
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
            dut.ip_mem_rd_data.value = word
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
