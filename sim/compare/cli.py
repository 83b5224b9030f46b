"""``uavtb compare``: detectors flown through the same closed loop on the same seeds, compared (docs/compare.md).

``uavtb compare SCENARIO|SUITE [SCENARIO ...] --detectors a,b[,..] [--policy baseline] [--seeds N,..]
[--clock-mhz 170] [--latency model|none] [--latency-s DET=S,..] [--rtl-defines NAME,..] [--trace-frames A:B]
[--trace-format vcd|fst] [--seconds S] [--no-attribution] [--no-images] [--keep-frames] --out DIR``

Each positional is a library scenario name or a YAML path; one that is neither is taken as a suite
(``sim.batch.suite.load_suite``), whose unique (scenario, seed) pairs are flown with the
detectors of ``--detectors``. ``--seeds`` flies every scenario on each seed (default: the scenario's own seed, or
the suite's seeds). Prints one line per scenario and detector as each case finishes (outcome, min separation,
first alert's time to the closest approach), then the table; writes DIR/compare.md, compare.html, compare.json
and the case folders. Exit code 0; 1 when a pair that must be bit-identical (an RTL detector and its fixed-point
golden model) differs; 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from detector.errors import UavtbError


class CompareInputError(UavtbError, ValueError):
    """A ``uavtb compare`` argument is malformed or unknown: names it, the expected and the found value."""


def _detectors(text: str) -> tuple[str, ...]:
    from detector.base import detector_names

    names = tuple(t.strip() for t in text.split(",") if t.strip())
    known = detector_names()
    bad = [n for n in names if n not in known]
    if bad:
        raise argparse.ArgumentTypeError(f"expected names from {', '.join(known)}, found {', '.join(bad)}")
    if len(names) < 2 or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected at least two different detectors, found {text!r}")
    return names


def _seeds(text: str) -> tuple[int, ...]:
    try:
        seeds = tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers >= 0, found {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers >= 0, found {text!r}")
    return seeds


def _latency_s(text: str) -> dict[str, float]:
    out = {}
    for item in (t.strip() for t in text.split(",") if t.strip()):
        name, eq, value = item.partition("=")
        try:
            v = float(value)
        except ValueError:
            v = float("nan")
        if not eq or not name or not (0.0 <= v <= 10.0):
            raise argparse.ArgumentTypeError(f"expected DETECTOR=SECONDS (0..10) items, found {item!r}")
        out[name.strip()] = v
    return out


def _frame_range(text: str) -> tuple[int, int]:
    a, sep, b = text.partition(":")
    try:
        lo, hi = int(a), int(b if sep else a)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A:B (frame indices, 0 <= A <= B), found {text!r}") from None
    if not 0 <= lo <= hi:
        raise argparse.ArgumentTypeError(f"expected A:B (frame indices, 0 <= A <= B), found {text!r}")
    return lo, hi


def _clock(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a clock in MHz > 0, found {text!r}")
    return v


def add_commands(sub) -> None:
    """Add ``compare`` to the ``uavtb`` subcommands."""
    from detector.progress import add_progress_flag
    from sim.cli import _positive_float
    from sim.loop.cli import _policy_name

    p = sub.add_parser("compare", help="fly several detectors (e.g. sw-carry, fixed-carry, rtl-carry) through the "
                                       "same closed loop and compare them frame by frame")
    p.add_argument("targets", nargs="+", metavar="SCENARIO|SUITE",
                   help="library scenario names or YAML paths, or a suite name/path")
    p.add_argument("--detectors", type=_detectors, required=True, metavar="A,B,..",
                   help="detectors to compare, e.g. sw-carry,fixed-carry,rtl-carry")
    p.add_argument("--policy", type=_policy_name, default="baseline", metavar="NAME", help="default baseline")
    p.add_argument("--seeds", type=_seeds, default=None, metavar="N,..",
                   help="run seeds (default: each scenario's own)")
    p.add_argument("--clock-mhz", type=_clock, default=170.0, metavar="MHZ",
                   help="the RTL core's clock for its latency (default 170)")
    p.add_argument("--latency", choices=("model", "none"), default="model",
                   help="command delay: model (RTL cycles at the clock; the fixed-point models their core's; "
                        "software its measured time per frame) or none (default model)")
    p.add_argument("--latency-s", type=_latency_s, default={}, metavar="DET=S,..",
                   help="configured latency per detector (seconds), overriding --latency")
    p.add_argument("--rtl-defines", default="", metavar="NAME,..",
                   help="Verilog defines of the RTL detectors' build (a variant under test)")
    p.add_argument("--trace-frames", type=_frame_range, default=None, metavar="A:B",
                   help="record frames A..B of every RTL run as a waveform (a separate cached build)")
    p.add_argument("--trace-format", choices=("vcd", "fst"), default="vcd",
                   help="waveform format (default vcd; fst needs the lz4 and zlib headers)")
    p.add_argument("--seconds", type=_positive_float, default=None, metavar="S", help="fly only the first S seconds")
    p.add_argument("--no-attribution", action="store_true",
                   help="skip the open-loop replays that attribute float/fixed differences")
    p.add_argument("--no-images", action="store_true", help="do not save the frames around divergences")
    p.add_argument("--keep-frames", action="store_true", help="keep every run's raw gray frames (DIR/*/_frames)")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    add_progress_flag(p)
    p.set_defaults(func=cmd_compare)


def resolve_targets(targets: list[str], seeds: tuple[int, ...] | None) -> list[tuple[object, int | None]]:
    """(Scenario, seed) pairs, in order, without repeats: scenarios with each of ``seeds`` (None: their own), a
    suite's unique (scenario, seed) pairs (or its scenarios with ``seeds``)."""
    from scenarios.loader import library_names, load_scenario
    from sim.batch.suite import load_suite

    cases: list[tuple[object, int | None]] = []
    seen = set()

    def add(sc, seed):
        key = (sc.name, seed)
        if key not in seen:
            seen.add(key)
            cases.append((sc, seed))

    for t in targets:
        if t in library_names() or Path(t).is_file() and _is_scenario_file(Path(t)):
            sc = load_scenario(t)
            for seed in seeds or (None,):
                add(sc, seed)
            continue
        suite = load_suite(t)
        for spec in suite.runs:
            sc = spec.load_scenario()
            for seed in seeds or (int(spec.seed),):
                add(sc, seed)
    return cases


def _is_scenario_file(path: Path) -> bool:
    """A YAML file is a suite when its top level has ``runs`` or ``scenarios`` (the batch runner's format), else a
    scenario."""
    import yaml

    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        return True  # let the scenario loader report it in its words
    return not (isinstance(data, dict) and ("runs" in data or "scenarios" in data))


def cmd_compare(args: argparse.Namespace) -> int:
    from detector.progress import progress_enabled
    from sim.compare.core import CompareConfig, LatencyMode, PairKind, compare_cases
    from sim.compare.report import suite_lines, suite_table, write_report

    try:
        config = CompareConfig(
            detectors=args.detectors, policy=args.policy, clock_mhz=args.clock_mhz, latency=LatencyMode(args.latency),
            latency_s=args.latency_s, rtl_defines=tuple(t.strip() for t in args.rtl_defines.split(",") if t.strip()),
            trace_frames=args.trace_frames, trace_format=args.trace_format, seconds=args.seconds,
            attribution=not args.no_attribution, images=not args.no_images, keep_frames=args.keep_frames,
        )  # fmt: skip
        if config.rtl_defines:
            from rtl_bridge.build import CoreConfig

            CoreConfig(4, 4, defines=config.rtl_defines)
    except ValueError as e:
        raise CompareInputError(f"uavtb compare: {e}") from None
    cases = resolve_targets(args.targets, args.seeds)
    out: Path = args.out
    command = "uavtb compare " + " ".join(sys.argv[2:] if sys.argv[1:2] == ["compare"] else args.targets)
    done = []

    def on_case(case) -> None:
        done.append(case)
        for line in suite_lines(case):
            print(line, flush=True)
        write_report(done, config, out, command)  # the report so far: nothing computed is lost

    with progress_enabled(not args.no_progress):
        results = compare_cases(cases, config, out, progress=not args.no_progress, on_case=on_case)
    paths = write_report(results, config, out, command)
    print(suite_table(results))
    print(f"uavtb compare: {len(results)} case(s), report {paths['md']} and {paths['html']}")
    broken = [(c.name, p) for c in results for p in c.pairs if p.kind is PairKind.BIT_EXACT and not p.identical]
    for name, p in broken:
        print(f"uavtb compare: {name}: {p.a} and {p.b} differ (first differing mask at frame {p.first_mask_diff}, "
              f"{int(p.diff_px[p.first_mask_diff or 0])} px)", file=sys.stderr)
    return 1 if broken else 0
