"""``uavtb detect`` and ``uavtb eval``: detectors on recordings (detector/recording.py's format).

* ``uavtb detect RECORDING --detector NAME --out DIR``: ``DIR/masks/NNNNNN.png`` (0/255 final masks),
  ``DIR/boxes.csv`` (frame, t_s, x0, y0, x1, y1, area_px; inclusive pixel bounds), ``DIR/detections.mp4``
  (the gray frames with detection boxes in red and ground-truth boxes in green), and a summary on stdout. ``DIR``
  must lie outside the recording (its own ``masks/`` are the ground truth).
* ``uavtb eval RECORDING... --detectors sw,sw-carry,gmm,mog2,homo [--motion imu|truth] [--json FILE]
  [--warmup N]``: a Markdown table per recording (headed by its path, with its scenario and seed) and pooled
  (precision, recall, F, object detection rate, false alarms per frame, ego-motion RMS, steady-state frames/s:
  the warm-up frames are not timed); with ``fixed`` and ``rtl`` both listed, their agreement too.

Both show a progress bar on stderr (and the RTL core's first build its own), unless ``--no-progress``.

Motion (``--motion``): ``imu`` (default) runs the two-EKF estimator on the recording's IMU log; ``truth`` gives the
detectors the recorded true shift, to tell estimator errors from detector errors.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import cv2
import numpy as np

from detector.base import detector_names
from detector.errors import RecordingError
from detector.evaluation import (
    MotionSource,
    display_name,
    evaluate_sequences,
    json_report,
    markdown_report,
    sequence_from_recording,
)
from detector.progress import add_progress_flag, progress_enabled


def _detector_list(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    known = detector_names()
    unknown = [n for n in names if n not in known]
    if not names or unknown:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of {', '.join(known)}, found {text!r}")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected each detector once, found {text!r}")
    return names


def _detector_name(text: str) -> str:
    names = _detector_list(text)
    if len(names) != 1:
        raise argparse.ArgumentTypeError(f"expected one detector name, found {text!r}")
    return names[0]


def _int_at_least(text: str, minimum: int, expected: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, found {text!r}") from None
    if v < minimum:
        raise argparse.ArgumentTypeError(f"expected {expected}, found {v}")
    return v


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0 (shared by every ``uavtb`` subcommand that takes a count or a seed)."""
    return _int_at_least(text, 0, "an integer >= 0")


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (worker and encounter counts)."""
    return _int_at_least(text, 1, "a positive integer")


def add_commands(subparsers) -> None:
    """Add ``detect`` and ``eval`` to the ``uavtb`` sub-command parsers (sim/cli.py calls this)."""
    p = subparsers.add_parser("detect", help="run one detector on a recording: masks, boxes CSV, annotated MP4")
    p.add_argument("recording", type=Path, metavar="RECORDING", help="recording folder")
    p.add_argument("--detector", type=_detector_name, default="sw-carry", metavar="NAME",
                   help=f"one of {', '.join(detector_names())} (default: sw-carry)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--motion", choices=[m.value for m in MotionSource], default=MotionSource.IMU.value,
                   help="ego-motion from the IMU EKF (default) or the recorded true shift")
    p.add_argument("--no-video", action="store_true", help="skip the annotated MP4")
    add_progress_flag(p)
    p.set_defaults(func=cmd_detect)

    p = subparsers.add_parser("eval", help="score detectors on recordings (Markdown tables, optional JSON)")
    p.add_argument("recordings", type=Path, nargs="+", metavar="RECORDING", help="recording folders")
    p.add_argument("--detectors", type=_detector_list, default=_detector_list("sw,sw-carry,gmm,mog2,homo"),
                   metavar="NAMES", help="comma-separated (default: sw,sw-carry,gmm,mog2,homo)")
    p.add_argument("--motion", choices=[m.value for m in MotionSource], default=MotionSource.IMU.value,
                   help="ego-motion from the IMU EKF (default) or the recorded true shift")
    p.add_argument("--warmup", type=non_negative_int, default=10, metavar="N",
                   help="frames not scored at the start of each recording (default 10)")
    p.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the figures as JSON")
    add_progress_flag(p)
    p.set_defaults(func=cmd_eval)


def cmd_eval(args) -> int:
    seqs = [sequence_from_recording(p) for p in args.recordings]
    with progress_enabled(not args.no_progress):
        ev = evaluate_sequences(seqs, args.detectors, MotionSource(args.motion), args.warmup)
    print(markdown_report(ev), end="")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(json_report(ev), indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def check_outside(out: Path, recording: Path) -> None:
    """Raise RecordingError when the output folder ``out`` is the recording folder or lies inside it (writing
    there would overwrite the recording's files, e.g. its ground-truth ``masks/``)."""
    o, r = out.resolve(), recording.resolve()
    if o == r or r in o.parents:
        raise RecordingError(f"--out {out}: expected a folder outside the recording {recording} (it would "
                             f"overwrite the recording's ground-truth masks), found "
                             f"{'the recording itself' if o == r else 'a folder inside it'}")


def cmd_detect(args) -> int:
    out: Path = args.out
    check_outside(out, args.recording)
    seq = sequence_from_recording(args.recording)
    (out / "masks").mkdir(parents=True, exist_ok=True)
    name = args.detector
    state = {"writer": None, "boxes": 0, "frames": 0}
    boxes_f = open(out / "boxes.csv", "w", newline="")
    boxes_csv = csv.writer(boxes_f, lineterminator="\n")
    boxes_csv.writerow(["frame", "t_s", "x0", "y0", "x1", "y1", "area_px"])

    def on_frame(_seq, frame, dets) -> None:
        det = dets[name]
        cv2.imwrite(str(out / "masks" / f"{frame.index:06d}.png"), det.mask.astype(np.uint8) * 255,
                    [cv2.IMWRITE_PNG_COMPRESSION, 1])
        for b in det.boxes:
            boxes_csv.writerow([frame.index, repr(float(frame.t_s)), b.x0, b.y0, b.x1, b.y1, b.area_px])
        state["boxes"] += len(det.boxes)
        state["frames"] += 1
        if args.no_video:
            return
        img = cv2.cvtColor(frame.gray, cv2.COLOR_GRAY2BGR)
        img[det.mask] = (0.5 * img[det.mask] + (0, 0, 127)).astype(np.uint8)  # foreground tinted red
        for o in frame.objects:
            cv2.rectangle(img, (o.box.x0 - 2, o.box.y0 - 2), (o.box.x1 + 2, o.box.y1 + 2), (0, 200, 0), 1)
        for b in det.boxes:
            cv2.rectangle(img, (b.x0, b.y0), (b.x1, b.y1), (0, 0, 255), 1)
        cv2.putText(img, f"{display_name(name)}  frame {frame.index}", (8, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (255, 255, 255), 1, cv2.LINE_AA)
        if state["writer"] is None:
            state["writer"] = cv2.VideoWriter(str(out / "detections.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 30.0,
                                              (img.shape[1], img.shape[0]))
        state["writer"].write(img)

    try:
        with progress_enabled(not args.no_progress):
            ev = evaluate_sequences([seq], [name], MotionSource(args.motion), warmup_frames=10, on_frame=on_frame)
    finally:
        boxes_f.close()
        if state["writer"] is not None:
            state["writer"].release()
    run = ev.runs[seq.name][name]
    s = run.score
    about = f" ({seq.info.description})" if seq.info.description else ""
    print(f"{display_name(name)} on {seq.name}{about}: {state['frames']} frames, {state['boxes']} boxes, "
          f"{run.fps:.1f} frames/s (steady state); precision {s.precision:.3f}, recall {s.recall:.3f}, F {s.f_measure:.3f} "
          f"(after 10 warm-up frames)")
    print(f"wrote {out / 'masks'}/, {out / 'boxes.csv'}" + ("" if args.no_video else f", {out / 'detections.mp4'}"))
    return 0
