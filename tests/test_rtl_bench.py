"""The RTL bench's measurement and report (rtl_bridge/bench.py) on the small cached 64 × 48 core: every figure the
table prints is measured and positive, the ratios are the bridge's frame rate over MOG2's from the same samples."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.rtl


def test_measure_and_report_on_a_small_core():
    from rtl_bridge.bench import _measure, report

    m = _measure(48, 64, 3)
    assert m["frames"] == 3 and m["cycles_per_frame"] > 48 * 64
    for key in ("fps", "sim_cycles_per_s", "sim_cycles_per_cpu_s", "mog2_fps", "mog2_fps_1thread",
                "ratio_to_mog2", "ratio_to_mog2_1thread"):
        assert m[key] > 0, key
    # CPU time of the simulating thread never exceeds its wall time (by more than the clocks' resolution)
    assert m["sim_cycles_per_cpu_s"] >= 0.9 * m["sim_cycles_per_s"]
    # a median of per-frame ratios lies within the per-frame extremes of bridge and MOG2 rates
    assert m["ratio_to_mog2"] <= m["fps"] * 10 / m["mog2_fps"] and m["ratio_to_mog2"] >= m["fps"] / 10 / m["mog2_fps"]
    out = report(m, m)
    r = out["json"]["rtl"]
    assert r["fps_640x480_vs_mog2"] == m["ratio_to_mog2"] and r["fps_640x480_vs_mog2_1thread"] == m["ratio_to_mog2_1thread"]
    assert r["mog2_threads"] >= 1
    table = out["table"]
    for row in ("bridge frames/s", "threads (same frames, interleaved, median)", "1 thread (the detector section's",
                "simulated cycles/s", "simulated cycles per CPU second"):
        assert row in table, row
    assert "nan" not in table.lower()


def test_memory_port_rows_on_a_small_core():
    """The memory-port measurement: stalls cost clocks (ratio > 1), latency alone costs a few clocks per frame,
    and the table prints the three figures with the ratio."""
    from rtl_bridge.bench import _measure, _measure_memory, report

    mem = _measure_memory(48, 64, 2, latency=8, stall=0.1)
    assert mem["cycles_per_pixel_latency1"] < mem["cycles_per_pixel_latency"] < mem["cycles_per_pixel_stall"]
    assert mem["stall_ratio"] == mem["cycles_per_pixel_stall"] / mem["cycles_per_pixel_latency"] > 1.0
    # the latency is paid once per frame (7 clocks more at latency 8), not per pixel
    assert (mem["cycles_per_pixel_latency"] - mem["cycles_per_pixel_latency1"]) * 48 * 64 == pytest.approx(7)
    assert min(mem["stall_waits"].values()) > 0, mem["stall_waits"]
    m = _measure(48, 64, 1)
    out = report(m, m, mem)
    assert out["json"]["rtl"]["mem_stall_ratio"] == mem["stall_ratio"]
    assert "read latency 8, stalls p = 0.1 per cycle and channel" in out["table"]
    assert f"({mem['stall_ratio']:.3f}x)" in out["table"]
