"""The core's valid/ready GMM memory port against a memory model with a read latency and random stalls
(rtl_bridge/csrc/harness.cpp; rtl/README.md, "Memory port"): masks, boxes and the GMM memory word by word stay
bit-exact with the fixed-point model under stalls and latencies in both modes; without stalls the clocks per frame
are those of latency 1 plus the extra latency, exactly (one pixel per clock); small queues throttle but stay exact;
the memory model's settings are checked. Every test but the small-queue one reuses the 64 × 48 build of the other
RTL tests."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_rtl_equivalence import random_stream  # pytest puts tests/ on sys.path
from test_rtl_hardening import scan_cycles

from detector.fixed_point import FixedPointGmmDetector
from detector.params import GmmParams

pytestmark = pytest.mark.rtl

H, W = 48, 64
N = GmmParams().median_window  # the default build's median window


def _compare_stream(mode: str, n: int, seed: int, **rtl_kw) -> tuple[list[int], list[dict]]:
    """Run ``n`` random frames through ``fixed`` and ``rtl`` (with ``rtl_kw``); assert masks, boxes and the GMM
    memory word by word equal after every frame; return the rtl's clocks and memory statistics per frame."""
    from rtl_bridge.detector import RtlDetector

    fixed = FixedPointGmmDetector(mode=mode)
    rtl = RtlDetector(mode=mode, **rtl_kw)
    cycles, stats = [], []
    try:
        for i, (g, m) in enumerate(random_stream(n, H, W, seed=seed)):
            a, b = fixed.process(g, m), rtl.process(g, m)
            assert np.array_equal(a.mask, b.mask), (mode, rtl_kw, i, int(np.count_nonzero(a.mask != b.mask)))
            assert a.boxes == b.boxes, (mode, rtl_kw, i)
            for name, x, y in zip(("w", "m", "s2"), fixed.model(), rtl.model(), strict=True):
                bad = np.argwhere(x != y)
                assert bad.size == 0, (mode, rtl_kw, i, name, len(bad), bad[:3].tolist())
            cycles.append(b.stats.cycles)
            stats.append(rtl.mem_stats())
    finally:
        rtl.close()
    return cycles, stats


@pytest.mark.parametrize("mode,latency,stall,seed", [
    ("interpolate", 1, 0.2, 11), ("interpolate", 8, 0.1, 12), ("interpolate", 23, 0.4, 13),
    ("carry", 1, 0.3, 14), ("carry", 8, 0.1, 15), ("carry", 5, 0.6, 16)])
def test_bit_exact_under_random_stalls(mode, latency, stall, seed):
    """20 random frames (sub-pixel and large motions, fills past the edges, init frame): identical to the golden
    model under every latency and stall rate, and the stalls did happen on all three channels."""
    cycles, stats = _compare_stream(mode, 20, seed, mem_latency=latency, mem_stall=stall, mem_seed=seed)
    total = {k: sum(s[k] for s in stats) for k in ("ar_stall_cycles", "w_stall_cycles", "r_withheld_cycles",
                                                   "reads", "writes", "r_backpressure_cycles")}
    assert total["ar_stall_cycles"] > 0 and total["w_stall_cycles"] > 0 and total["r_withheld_cycles"] > 0, total
    assert total["writes"] == 20 * H * W, total  # every pixel's model written once per frame
    assert total["reads"] > 0 and total["r_backpressure_cycles"] == 0, total  # the core always takes its reads
    assert all(s["read_queue_max"] <= 32 and s["write_credits_max"] <= 128 for s in stats), stats
    assert min(cycles) > scan_cycles(W, H, N)


def test_no_stall_throughput_is_one_pixel_per_clock():
    """Without stalls the clocks of a frame at read latency L are those at latency 1 plus L - 1, exactly (the init
    frame reads nothing: no change), up to the latency the read queue covers (L = 24 with 32 entries): the scan
    never waits on the memory. At latency 1 the init frame (the scan and the pipeline only) costs under 100 clocks
    over the scan, and a frame under 1.5 clocks per pixel at 64 × 48 (the border, the latency and the end-of-frame
    pass)."""
    base, base_stats = _compare_stream("interpolate", 8, 21, mem_latency=1)
    scan = scan_cycles(W, H, N)
    assert base[0] - scan < 100, base[0] - scan
    assert max(base) / (H * W) <= 1.5, base
    assert all(s["ar_stall_cycles"] == s["w_stall_cycles"] == s["r_withheld_cycles"] == 0 for s in base_stats)
    for lat in (2, 8, 24):
        cyc, stats = _compare_stream("interpolate", 8, 21, mem_latency=lat)
        assert [c - b for c, b in zip(cyc, base, strict=True)] == [0] + [lat - 1] * 7, (lat, cyc, base)
        # one read accepted per clock, each in flight for the latency
        assert max(s["reads_in_flight_max"] for s in stats) == lat, (lat, stats)
    # beyond the queue's reach the scan waits for the data: slower (32 reads per 67 clocks), still exact
    cyc, _ = _compare_stream("interpolate", 4, 21, mem_latency=64)
    assert cyc[0] == base[0] and all(c > 1.5 * b for c, b in zip(cyc[1:], base[1:4], strict=True)), (cyc, base)


def test_stalls_cost_clocks_and_are_reported():
    """Latency 8 with 10 % stalls on every channel costs more clocks per pixel than without; the results do not
    change (checked inside) and the cost stays within the stall rate's reach (< 1 / (1 - 3p) per pixel)."""
    calm, _ = _compare_stream("carry", 6, 22, mem_latency=8)
    stormy, stats = _compare_stream("carry", 6, 22, mem_latency=8, mem_stall=0.1, mem_seed=3)
    ratio = sum(stormy[1:]) / sum(calm[1:])
    assert 1.0 < ratio < 1.0 / (1.0 - 3 * 0.1), ratio
    assert all(s["stall"] == pytest.approx(0.1, abs=1e-6) and s["latency"] == 8 for s in stats)


def test_small_queues_apply_back_pressure_and_stay_exact():
    """A core with 4 read-queue entries and 8 write credits: with latency 6 and 30 % stalls the queue and the
    credits fill to their limits (the scan waits on them) and never beyond, and the results are exact."""
    cycles, stats = _compare_stream("interpolate", 10, 23, mem_latency=6, mem_stall=0.3, mem_seed=9,
                                    read_queue_bits=2, write_queue_bits=3)
    assert max(s["read_queue_max"] for s in stats) == 4, stats
    assert max(s["write_credits_max"] for s in stats) == 8, stats
    # without stalls the 4-entry queue covers 4 of the 8 cycles a read takes: the scan runs below one pixel a clock
    slow, _ = _compare_stream("interpolate", 3, 23, mem_latency=6, read_queue_bits=2, write_queue_bits=3)
    assert min(slow[1:]) > 1.5 * scan_cycles(W, H, N), slow


@pytest.mark.parametrize("kw,match", [
    ({"mem_latency": 0}, r"expected mem_latency an integer in 1\.\.4096 cycles, found 0"),
    ({"mem_latency": 5000}, r"mem_latency .* found 5000"),
    ({"mem_latency": 2.5}, r"mem_latency .* found 2\.5"),
    ({"mem_stall": -0.1}, r"expected mem_stall a probability in \[0, 0\.95\], found -0\.1"),
    ({"mem_stall": 0.99}, r"mem_stall .* found 0\.99"),
    ({"mem_stall": "0.1"}, r"mem_stall .* found '0\.1'"),
    ({"mem_seed": -1}, r"expected mem_seed an integer in 0\.\.2\^32-1, found -1"),
    ({"read_queue_bits": 0}, r"read_queue_bits in 1\.\.10"),
    ({"write_queue_bits": 13}, r"write_queue_bits in 1\.\.12"),
])
def test_memory_model_settings_are_checked(kw, match):
    from rtl_bridge.detector import RtlDetector

    with pytest.raises(ValueError, match=match):
        RtlDetector(**kw)


def test_harness_checks_its_memory_settings():
    """The C++ harness refuses a latency or stall probability out of range itself (one line, the parameter)."""
    from rtl_bridge.build import CoreConfig, default_table_bits, load

    tb = default_table_bits(W, H)
    mod = load(CoreConfig(W, H, median_window=N, label_bits=tb, edge_bits=tb))
    with pytest.raises(ValueError, match=r"expected mem_latency in 1\.\.4096 cycles, found 0"):
        mod.Harness(0, 0, 0.0, 1)
    with pytest.raises(ValueError, match=r"expected mem_stall in \[0, 0\.95"):
        mod.Harness(0, 1, 1.0, 1)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(mode=st.sampled_from(["interpolate", "carry"]), latency=st.integers(1, 40), stall=st.floats(0.0, 0.7),
       seed=st.integers(0, 2**32 - 1), frames=st.integers(2, 5), stream_seed=st.integers(0, 2**16))
def test_property_random_latency_and_stalls(mode, latency, stall, seed, frames, stream_seed):
    """Any latency (also past the read queue's reach), stall rate and stall seed: bit-exact."""
    _compare_stream(mode, frames, stream_seed, mem_latency=latency, mem_stall=stall, mem_seed=seed)


def test_stalls_are_reproducible():
    """The same stall seed gives the same clocks; another seed other clocks (and the same results)."""
    from rtl_bridge.detector import RtlDetector

    g = random_stream(3, H, W, seed=5)
    runs = []
    for seed in (7, 7, 8):
        rtl = RtlDetector(mem_latency=4, mem_stall=0.25, mem_seed=seed)
        try:
            runs.append([rtl.process(x, m if i else None).stats.cycles for i, (x, m) in enumerate(g)])
        finally:
            rtl.close()
    assert runs[0] == runs[1] and runs[0] != runs[2], runs
