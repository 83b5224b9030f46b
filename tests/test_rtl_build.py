"""The build cache and its failure modes: RtlBuildError with the tool output on a broken source, DependencyMissing
naming the fix, a new cache entry when a parameter or a source changes, and lint cleanliness."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from detector.errors import DependencyMissing, RtlBuildError
from rtl_bridge import build as B

pytestmark = pytest.mark.rtl


def test_broken_source_raises_rtl_build_error(tmp_path: Path):
    rtl = tmp_path / "rtl"
    shutil.copytree(B.RTL_DIR, rtl)
    src = rtl / "cmc_lerp.v"
    text = src.read_text()
    broken = text.replace("endmodule", "wire +;  // a syntax error\nendmodule", 1)
    assert broken != text
    src.write_text(broken)
    with pytest.raises(RtlBuildError) as ei:
        B.build(B.CoreConfig(16, 12), rtl_dir=rtl, cache=tmp_path / "cache")
    assert "cmc_lerp.v" in ei.value.tool_output and "verilator" in str(ei.value)
    # nothing half-built is left in the cache
    assert not [p for p in (tmp_path / "cache").iterdir() if p.is_dir()]


def test_cache_key_changes_with_parameters_and_sources(tmp_path: Path):
    base = B.cache_key(B.CoreConfig(64, 48))
    assert base == B.cache_key(B.CoreConfig(64, 48))
    assert base != B.cache_key(B.CoreConfig(64, 49))
    assert base != B.cache_key(B.CoreConfig(64, 48, k=4))
    assert base != B.cache_key(B.CoreConfig(64, 48, trace=True))
    rtl = tmp_path / "rtl"
    shutil.copytree(B.RTL_DIR, rtl)
    (rtl / "cmc_lerp.v").write_text((rtl / "cmc_lerp.v").read_text() + "\n// edited\n")
    assert base != B.cache_key(B.CoreConfig(64, 48), rtl_dir=rtl)


def test_parameter_change_rebuilds_into_a_new_entry(tmp_path: Path):
    p1 = B.build(B.CoreConfig(64, 48))  # the equivalence tests' core: normally a cache hit
    _, t_hit = B.timed_build(B.CoreConfig(64, 48))
    assert t_hit < 5.0  # a hit does not rebuild
    cache = tmp_path / "cache"
    shutil.copytree(p1.parent, cache / p1.parent.name)  # same cache content, private folder
    assert B.build(B.CoreConfig(64, 48), cache=cache).parent.name == p1.parent.name
    p3 = B.build(B.CoreConfig(64, 48, median_window=3), cache=cache)  # parameter changed: a new build
    assert p3.parent != cache / p1.parent.name and p3.exists()
    assert (p3.parent / "build.log").read_text().count("verilator") > 0


def test_missing_compiler_raises_dependency_missing(monkeypatch):
    monkeypatch.delenv("CXX", raising=False)
    monkeypatch.setattr(B.shutil, "which", lambda name: None)
    with pytest.raises(DependencyMissing, match="apt-get install"):
        B.tool_versions()


def test_config_validation():
    with pytest.raises(ValueError, match="width"):
        B.CoreConfig(2000, 48)
    with pytest.raises(ValueError, match="median_window"):
        B.CoreConfig(64, 48, median_window=4)


def test_lint_clean():
    from rtl_bridge import lint

    out = lint.run_lint()
    assert out == "", out


@pytest.mark.slow
def test_vcd_trace_of_chosen_frames(tmp_path: Path):
    """Tracing is a separate cached build; the chosen frame gives a VCD file, the results stay bit-exact."""
    import numpy as np

    from detector.fixed_point import FixedPointGmmDetector
    from detector.types import FrameMotion
    from rtl_bridge.detector import RtlDetector

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (12, 16), dtype=np.uint8) for _ in range(3)]
    rtl = RtlDetector(trace_frames=[1], trace_dir=tmp_path)
    fixed = FixedPointGmmDetector()
    try:
        for g in frames:
            a, b = fixed.process(g, FrameMotion(0.4, -1.3)), rtl.process(g, FrameMotion(0.4, -1.3))
            assert np.array_equal(a.mask, b.mask) and a.boxes == b.boxes
    finally:
        rtl.close()
    assert [p.name for p in rtl.trace_files] == ["rtl_frame00001.vcd"]
    assert (tmp_path / "rtl_frame00001.vcd").stat().st_size > 1000


def test_two_processes_building_at_once(tmp_path: Path):
    """Two processes asking for the same new build: one builds (file lock), both load the same module."""
    import subprocess
    import sys

    code = ("import sys; from pathlib import Path; from rtl_bridge.build import CoreConfig, build; "
            "print(build(CoreConfig(12, 10, median_window=3), cache=Path(sys.argv[1])))")
    root = Path(__file__).resolve().parents[1]
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "cache")], cwd=root,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=900) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    paths = {o[0].strip() for o in outs}
    assert len(paths) == 1 and Path(paths.pop()).exists()
    entries = [p for p in (tmp_path / "cache").iterdir() if p.is_dir()]
    assert len(entries) == 1 and not entries[0].name.startswith("tmp-")
