"""``uavtb``: the testbed's command line (console script ``uavtb = sim.cli:main``).

Subcommands here: ``scenarios``, ``export``, ``render``, ``demo``, ``bench``, ``parallax``. Other packages add
theirs through an ``add_commands(subparsers)`` function in ``detector/cli.py`` (``detect``, ``eval``) and
``rtl_bridge/cli.py`` (``synth``): each adds parsers with ``subparsers.add_parser(...)`` and sets ``func`` on them
(``parser.set_defaults(func=handler)``); ``handler(args)`` returns the exit code (None means 0).

Every ``UavtbError`` (detector/errors.py: scenario, recording, missing dependency, render backend, RTL build) is
printed as one message on stderr with exit code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import detector.cli
import rtl_bridge.cli
import sim.batch.cli
import sim.compare.cli
import sim.loop.cli
from detector.cli import non_negative_int, positive_int
from detector.errors import UavtbError
from detector.progress import add_progress_flag, progress_enabled

#: What ``--seed`` changes; README.md says the same sentence (prose and the schema table's ``seed`` row).
SEED_HELP = "run seed: IMU and camera noise, wind, wandering, flock offsets and the intruders' looks; the world (terrain, sky, structures) is fixed by world.seed"

# Modules that add subcommands (each has ``add_commands(subparsers)``).
HOSTED_COMMAND_MODULES = (detector.cli, rtl_bridge.cli, sim.loop.cli, sim.compare.cli, sim.batch.cli)


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, found {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a duration > 0 s, found {text!r}")
    return v


def _add_flight_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", metavar="SCENARIO", help="library scenario name (see `uavtb scenarios`) or YAML path")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument("--seconds", type=_positive_float, default=None, metavar="S",
                   help="fly only the first S seconds (default: the scenario's duration_s)")
    p.add_argument("--seed", type=non_negative_int, default=None, metavar="N",
                   help=f"{SEED_HELP} (default: the scenario's seed)")
    add_progress_flag(p)


# ------------------------------------------------------------------------------------------------ commands
def cmd_scenarios(args: argparse.Namespace) -> int:
    from scenarios.loader import library_names, load_scenario

    rows = []
    for name in library_names():
        sc = load_scenario(name)
        n = sum(i.count for i in sc.intruders)
        kinds = ",".join(sorted({i.kind for i in sc.intruders}))
        rows.append((name, f"{sc.duration_s:g} s", f"{n} {kinds}", sc.description))
    w0 = max(len(r[0]) for r in rows)
    w2 = max(len(r[2]) for r in rows)
    for name, dur, intr, desc in rows:
        print(f"{name:<{w0}}  {dur:>6}  {intr:<{w2}}  {desc}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from scenarios.loader import load_scenario
    from sim.export import export_recording

    sc = load_scenario(args.scenario)
    res = export_recording(sc, args.out, seconds=args.seconds, seed=args.seed, progress=not args.no_progress)
    print(f"wrote recording {res.recording_dir} ({res.n_frames} frames, {res.duration_s:g} s, seed {res.seed}; "
          f"intruders visible in {res.frames_with_objects} frames)")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from scenarios.loader import load_scenario
    from sim.export import render_video

    sc = load_scenario(args.scenario)
    res = render_video(sc, args.out, seconds=args.seconds, seed=args.seed, progress=not args.no_progress)
    print(f"wrote video {res.video_path} ({res.n_frames} frames) and contact sheet {res.contact_sheet_path}")
    return 0


def cmd_parallax(args: argparse.Namespace) -> int:
    from sim.parallax import cmd_parallax as run

    return run(args)


def cmd_demo(args: argparse.Namespace) -> int:
    from scenarios.loader import load_scenario
    from sim.loop.cli import SUMMARY_COLUMNS, fly_and_report, summary_rows
    from sim.loop.report import summary_table

    sc = load_scenario(args.scenario)
    out = Path(args.out)
    with progress_enabled(not args.no_progress):
        runs = fly_and_report(sc, out, detector=args.detector, policy="baseline", seed=args.seed,
                              seconds=args.seconds, latency_frames=0, also_unequipped=True, video=True,
                              progress=not args.no_progress)
    print(summary_table(summary_rows(runs), SUMMARY_COLUMNS))
    print(f"uavtb demo: flew {sc.name} unequipped and equipped ({args.detector} + baseline policy)")
    print(f"  side by side:  {out / (sc.name + '_side_by_side.mp4')}")
    print(f"  plots:         {out / 'separation.png'}, {out / 'timeline.png'}, {out / 'paths.png'}")
    print(f"  metrics:       {out / 'metrics.json'}, {out / 'unequipped' / 'metrics.json'}")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from sim.bench import run_all

    with progress_enabled(not args.no_progress):  # the RTL section's first build follows the flag too
        result = run_all(json_path=args.json, quick=args.quick, progress=not args.no_progress)
    failed = sorted(k for k, v in result["sections"].items() if v.startswith("failed"))
    if failed:
        print(f"uavtb bench: sections failed: {', '.join(failed)} (the others' figures were written)",
              file=sys.stderr)
        return 1
    return 0


# ------------------------------------------------------------------------------------------------ parser
class _OneLineErrorParser(argparse.ArgumentParser):
    """argparse with a bad argument reported as one line (``uavtb run: error: argument --policy: ...; see
    uavtb run --help``) and exit code 2, instead of the usage block and the error."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}; see {self.prog} --help\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineErrorParser(
        prog="uavtb",
        description="Testbed for vision-based UAV collision avoidance (MuJoCo world, camera, IMU, detectors).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("scenarios", help="list the library scenarios, one line each")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("export", help="fly a scenario and write a recording (frames, masks, IMU, ground truth)")
    _add_flight_args(p)
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("render", help="fly a scenario and write an MP4 with ground-truth boxes and a contact sheet")
    _add_flight_args(p)
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("demo", help="fly a collision course unequipped and equipped (closed loop), side by side")
    p.add_argument("--out", type=Path, default=Path("results/demo"), metavar="DIR")
    p.add_argument("--scenario", default="cc_crossing_uav", metavar="SCENARIO")
    p.add_argument("--detector", type=sim.loop.cli.detector_name, default="sw-carry", metavar="NAME",
                   help="detector (default sw-carry)")
    p.add_argument("--seconds", type=_positive_float, default=None, metavar="S")
    p.add_argument("--seed", type=non_negative_int, default=None, metavar="N")
    add_progress_flag(p)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("bench", help="measure physics, render, world-step and detector speed")
    p.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the figures as JSON")
    p.add_argument("--quick", action="store_true", help="fewer and shorter runs (a smoke test, noisier figures)")
    add_progress_flag(p)
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("parallax", help="measure the translation parallax of recordings' background (what neither "
                       "a rotation compensation nor a homography removes)")
    p.add_argument("recordings", nargs="+", type=Path, metavar="RECORDING", help="simulated recording folder")
    p.add_argument("--gap", type=positive_int, default=1, metavar="N", help="pair frames t-N and t (default 1)")
    p.add_argument("--step", type=positive_int, default=1, metavar="M", help="every M-th pair (default 1)")
    p.add_argument("--stride", type=positive_int, default=4, metavar="PX", help="sample every PX-th pixel (default 4)")
    p.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the figures as JSON")
    add_progress_flag(p)
    p.set_defaults(func=cmd_parallax)

    for mod in HOSTED_COMMAND_MODULES:
        mod.add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns (and, as a console script, exits with) the command's exit code.

    A ``UavtbError`` (a user error) is one line on stderr, exit code 2; Ctrl-C exits 130. Any other exception is a
    bug: one line ``uavtb: internal error while <command> <input>: <type>: <message> (full traceback: <file>)``,
    exit code 1, with the traceback written to a new file in ``$UAVTB_LOG_DIR`` (default: the system temp dir).
    """
    args = None
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        code = args.func(args)
        return 0 if code is None else int(code)
    except UavtbError as e:
        print(f"uavtb: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("uavtb: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # not a user error but a bug: one line here, the traceback kept in a file
        import os
        import tempfile
        import traceback

        from detector.errors import Described, excerpt

        command = getattr(args, "command", None)
        inputs: list[str] = []
        if command is not None:
            try:  # the chosen subcommand's positional arguments (the scenario, the recordings, ...)
                sub = parser._subparsers._group_actions[0].choices[command]
                for action in sub._get_positional_actions():
                    value = getattr(args, action.dest, None)
                    inputs += [str(v) for v in (value if isinstance(value, list) else [value]) if v is not None]
            except (AttributeError, KeyError, IndexError):
                pass
        what = excerpt(Described(" ".join([command or "starting uavtb", *inputs])), 400)
        log_dir = os.environ.get("UAVTB_LOG_DIR") or tempfile.gettempdir()
        try:
            os.makedirs(log_dir, exist_ok=True)
            fd, log_path = tempfile.mkstemp(prefix="uavtb-traceback-", suffix=".txt", dir=log_dir)
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(f"uavtb {' '.join(sys.argv[1:] if argv is None else argv)}\n")
                f.write("".join(traceback.format_exception(e)))
            where = f"full traceback: {log_path}"
        except OSError as log_error:
            where = f"traceback not written: {excerpt(Described(str(log_error)))}"
        message = excerpt(Described(str(e)), 200)
        print(f"uavtb: internal error while {what}: {type(e).__name__}: {message} ({where})", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
