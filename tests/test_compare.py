"""``uavtb compare`` (sim/compare/): the pair arithmetic, the configuration and CLI errors, the latency as a command
delay, and small-frame closed-loop comparisons: float vs fixed point with the attribution, the RTL against its
golden model (bit-identical, with a waveform) and a deliberately broken RTL build caught."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from detector.fixed_point import CoreRegisters
from detector.params import GmmParams
from detector.types import FrameMotion
from scenarios.loader import load_scenario
from sim.cli import main
from sim.compare.core import (
    CompareConfig,
    LatencyMode,
    PairKind,
    compare_case,
    core_motion,
    mask_diff,
    pair_kind,
    quantised_params,
)
from sim.compare.report import write_report
from sim.loop.runner import LoopConfig

FAULT = "UAVTB_FAULT_MEAN_TRUNCATE"


def small(name: str, width: int = 64, height: int = 48):
    """A library scenario with its camera shrunk (cheap frames, a quick RTL build)."""
    sc = load_scenario(name)
    cam = dataclasses.replace(sc.ego.camera, width_px=width, height_px=height)
    return dataclasses.replace(sc, ego=dataclasses.replace(sc.ego, camera=cam))


# ------------------------------------------------------------------------------------------------ fast
def test_mask_diff_counts_xor_and_iou():
    rng = np.random.default_rng(3)
    for _ in range(20):
        a = rng.random((13, 21)) < 0.3
        b = rng.random((13, 21)) < 0.3
        d, iou = mask_diff(np.packbits(a), np.packbits(b))
        assert d == int(np.count_nonzero(a ^ b))
        assert iou == pytest.approx(np.count_nonzero(a & b) / np.count_nonzero(a | b))
    empty = np.packbits(np.zeros((4, 4), bool))
    assert mask_diff(empty, empty) == (0, 1.0)


def test_pair_kinds():
    assert pair_kind("fixed", "rtl") is PairKind.BIT_EXACT
    assert pair_kind("rtl-carry", "fixed-carry") is PairKind.BIT_EXACT
    assert pair_kind("fixed", "rtl-carry") is PairKind.OTHER  # different schemes
    assert pair_kind("sw-carry", "fixed-carry") is PairKind.QUANTISATION
    assert pair_kind("sw-carry", "rtl-carry") is PairKind.QUANTISATION
    assert pair_kind("sw", "sw-carry") is PairKind.OTHER
    assert pair_kind("mog2", "fixed") is PairKind.OTHER


def test_latency_is_a_command_delay_at_frame_resolution():
    period = 1 / 30
    assert LoopConfig().delay_frames(period) == 0
    assert LoopConfig(latency_s=0.0018).delay_frames(period) == 0  # an RTL frame at 170 MHz: under half a frame
    assert LoopConfig(latency_s=0.017).delay_frames(period) == 1
    assert LoopConfig(latency_s=0.057).delay_frames(period) == 2
    assert LoopConfig(latency_frames=2, latency_s=0.04).delay_frames(period) == 3
    with pytest.raises(ValueError, match="latency_s"):
        LoopConfig(latency_s=-0.1)


def test_quantised_params_are_the_register_values():
    p = GmmParams()
    q, table = quantised_params(p)
    r = CoreRegisters.from_params(p)
    assert q.alpha_w * 32768 == r.alpha_w_q15 and q.t * 256 == r.t_q8
    assert CoreRegisters.from_params(q) == r  # quantising twice changes nothing
    assert table["alpha_w"] == (p.alpha_w, q.alpha_w)


def test_core_motion_is_the_global_shift_in_registers():
    m = FrameMotion(0.3001, -1.2, tuple(np.eye(3).reshape(-1)))
    assert core_motion(m, False) == FrameMotion(0.3001, -1.2)
    q = core_motion(m, True)
    assert q.homography_prev_from_cur is None
    assert q.dx_px == math.floor(0.3001 * 256 + 0.5) / 256 and q.dy_px == math.floor(-1.2 * 256 + 0.5) / 256


def test_config_rejects_bad_input():
    with pytest.raises(ValueError, match="at least two"):
        CompareConfig(detectors=("sw",))
    with pytest.raises(ValueError, match="at least two"):
        CompareConfig(detectors=("sw", "sw"))
    with pytest.raises(ValueError, match="unknown detector 'bogus'"):
        CompareConfig(detectors=("sw", "bogus"))
    with pytest.raises(ValueError, match="oracle"):
        CompareConfig(detectors=("sw", "oracle"))
    with pytest.raises(ValueError, match="latency_s"):
        CompareConfig(detectors=("sw", "fixed"), latency_s={"rtl": 0.1})
    with pytest.raises(ValueError, match="trace_frames"):
        CompareConfig(detectors=("sw", "fixed"), trace_frames=(5, 2))


@pytest.mark.parametrize("argv,expected", [
    (["--detectors", "sw"], "--detectors"),
    (["--detectors", "sw,bogus"], "bogus"),
    (["--detectors", "sw,fixed", "--latency-s", "sw"], "--latency-s"),
    (["--detectors", "sw,fixed", "--trace-frames", "5:2"], "--trace-frames"),
    (["--detectors", "sw,fixed", "--clock-mhz", "0"], "--clock-mhz"),
    (["--detectors", "sw,fixed", "--rtl-defines", "1BAD"], "defines"),
])
def test_cli_bad_arguments_are_one_line_exit_2(argv, expected, tmp_path, capsys):
    try:
        code = main(["compare", "cc_crossing_uav", *argv, "--out", str(tmp_path)])
    except SystemExit as e:  # argparse's one-line error (sim.cli._OneLineErrorParser)
        code = e.code
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert expected in err and len(err.splitlines()) == 1, err


def test_cli_unknown_target_is_one_line_exit_2(tmp_path, capsys):
    code = main(["compare", "no_such_scenario_or_suite", "--detectors", "sw,fixed", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "no_such_scenario_or_suite" in err and len(err.splitlines()) == 1, err


# ------------------------------------------------------------------------------------------------ closed loop
@pytest.mark.render
@pytest.mark.slow
def test_float_vs_fixed_small_frames(tmp_path):
    """sw-carry and fixed-carry flown on the same seed at 64x48: until the loops diverge both see the same images,
    the first different image comes after the first different command; the attribution's replays are consistent
    (the float replay with nothing changed reproduces the flown masks), and the report is written."""
    from detector.base import make_detector

    sc = small("cc_crossing_uav")
    cfg = CompareConfig(detectors=("sw-carry", "fixed-carry"), latency=LatencyMode.NONE, seconds=3.0,
                        keep_frames=True)
    case = compare_case(sc, None, cfg, tmp_path, progress=False)
    (p,) = case.pairs
    assert p.kind is PairKind.QUANTISATION and p.n_frames == 91
    assert all(r.latency.delay_frames == 0 for r in case.runs.values())
    last_same = p.n_frames if p.first_input_diff is None else p.first_input_diff
    assert p.same_input[:last_same].all()
    if p.first_input_diff is not None:
        assert p.divergence is not None and p.first_input_diff > p.divergence
    # the recorded frames and motions replay to the flown masks
    run = case.runs["sw-carry"]
    det = make_detector("sw-carry")
    for i in range(run.n_frames):
        np.testing.assert_array_equal(det.process(run.gray(i), run.trace[i].motion).mask, run.mask(i))
    (a,) = case.attributions
    assert [s.label for s in a.steps][0] == "float (as flown)" and a.steps[-1].diff_px_vs_fixed == 0
    assert a.steps[0].diff_px_vs_fixed == a.steps[-1].diff_px_vs_float
    assert all(0.0 <= s.mean_iou_vs_float <= 1.0 and 0.0 <= s.mean_iou_vs_fixed <= 1.0 for s in a.steps)
    paths = write_report([case], cfg, tmp_path)
    text = paths["md"].read_text()
    assert "sw-carry vs fixed-carry" in text and "Where sw-carry and fixed-carry differ" in text
    assert (case.out / "diff_pixels.png").stat().st_size > 0 and (case.out / "alerts.png").exists()
    assert "<table>" in paths["html"].read_text()


@pytest.mark.render
@pytest.mark.rtl
@pytest.mark.slow
def test_rtl_matches_fixed_and_traces_frames(tmp_path):
    """fixed and rtl in the closed loop at 64x48: bit-identical masks, boxes, commands and metrics on every frame,
    the RTL's cycles give its latency, and --trace-frames writes the VCD waveforms (a separate cached build)."""
    sc = small("cc_crossing_uav")
    cfg = CompareConfig(detectors=("fixed", "rtl"), seconds=2.0, trace_frames=(3, 4), trace_format="vcd")
    case = compare_case(sc, None, cfg, tmp_path, progress=False)
    (p,) = case.pairs
    assert p.kind is PairKind.BIT_EXACT and p.identical and p.diff_px.sum() == 0, p.to_json()
    rtl = case.runs["rtl"]
    med, mx = rtl.cycles_stats()
    assert 64 * 48 <= med <= mx  # at least one clock per pixel
    assert rtl.latency.source == "cycles" and case.runs["fixed"].latency.latency_s == rtl.latency.latency_s
    assert math.isclose(rtl.latency.latency_s * 170e6, int(rtl.latency.detail.split(" cycles")[0].split()[-1]))
    assert [f.name for f in rtl.trace_files] == ["rtl_frame00003.vcd", "rtl_frame00004.vcd"]
    assert all(f.stat().st_size > 1000 for f in rtl.trace_files)


@pytest.mark.render
@pytest.mark.rtl
@pytest.mark.slow
def test_broken_rtl_rounding_is_caught(tmp_path):
    """The RTL built with one rounding changed (bg_mean_calculator.v truncates, UAVTB_FAULT_MEAN_TRUNCATE) no
    longer matches its golden model: the comparison names the first differing frame and its pixel count.

    The truncation biases each mean update by at most 1/256 gray level; at the default threshold T = 35 that
    flipped no mask pixel in 3 s at 64x48 (nor at T = 5 on synthetic frames), so both detectors run with T = 2,
    where the noise puts pixels close enough to the threshold for the bias to show."""
    sc = small("cc_crossing_uav")
    params = {"fixed": {"t": 2.0}, "rtl": {"t": 2.0}}
    cfg = CompareConfig(detectors=("fixed", "rtl"), seconds=4.0, rtl_defines=(FAULT,), latency=LatencyMode.NONE,
                        detector_params=params)
    case = compare_case(sc, None, cfg, tmp_path, progress=False)
    (p,) = case.pairs
    assert not p.identical and p.first_mask_diff is not None and p.diff_px[p.first_mask_diff] > 0
    assert p.diff_px[:p.first_mask_diff].sum() == 0
    text = write_report([case], cfg, tmp_path)["md"].read_text()
    k = p.first_mask_diff
    assert f"first differing mask at frame {k} ({k / 30:.2f} s) with {p.diff_px[k]} pixels" in text
    assert (case.out / "frames" / f"fixed_vs_rtl_frame{k:05d}.png").exists()


def test_a_suite_target_flies_its_unique_scenario_seed_pairs():
    from sim.batch.suite import load_suite
    from sim.compare.cli import resolve_targets

    suite = load_suite("smoke")
    expected = list(dict.fromkeys((spec.load_scenario().name, spec.seed) for spec in suite.runs))
    cases = resolve_targets(["smoke"], None)
    assert [(sc.name, seed) for sc, seed in cases] == expected and len(expected) == 4
    assert [(sc.name, seed) for sc, seed in resolve_targets(["smoke", "cc_crossing_uav"], (3, 4))] == [
        (name, seed) for name, _ in expected for seed in (3, 4)]
