"""``stt-bench track`` and ``stt-bench dataset import``: their parsers and commands.

Light at import (argparse only), like cli/app.py, so that ``stt-bench --help`` stays fast; the
commands import OpenCV when they run.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_dataset_import_parser", "add_track_parser", "cmd_dataset_import", "cmd_track",
           "parse_box"]

FIRST_FRAME = "first-frame.png"


def parse_box(text: str) -> list[float]:
    """``"x,y,w,h"`` (commas or spaces) -> 4 floats with w, h > 0; else a UsageError."""
    from stt_bench.errors import UsageError

    parts = [p for p in text.replace(",", " ").split() if p]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 4 or values[2] <= 0 or values[3] <= 0:
        raise UsageError(f"--init {text!r}: expected x,y,w,h in pixels of the first frame "
                         "(top-left corner, 0-based), w and h > 0, e.g. --init 310,220,80,60")
    return values


def add_track_parser(sub: Any, common: argparse.ArgumentParser) -> None:
    """``stt-bench track``: one tracker on a video file, camera, stream URL or image folder."""
    fmt = argparse.RawDescriptionHelpFormatter
    p = sub.add_parser(
        "track", parents=[common], formatter_class=fmt,
        help="track one target live in a video file, camera, stream URL or image folder",
        description="Track one target from --init through --source, frame by frame; boxes "
                    "as JSON lines (--jsonl - for a pipe), an overlay video (--out), a "
                    "latency summary on stderr. See docs/live.md.",
        epilog="examples:\n"
               "  stt-bench track --tracker kcf --source clip.mp4 --init 310,220,80,60 "
               "--out overlay.mp4\n"
               "  stt-bench track --tracker csrt --source 0 --init 310,220,80,60 --realtime "
               "--jsonl - | python controller.py\n"
               "  stt-bench track --tracker kcf --source clip.mp4   # writes first-frame.png "
               "to pick the box on")
    p.add_argument("--tracker", required=True, help="registered tracker name")
    p.add_argument("--source", required=True,
                   help="video file (mp4 / avi / mkv), camera index (0), stream URL "
                        "(rtsp://..., http://...) or image folder")
    p.add_argument("--init", metavar="X,Y,W,H",
                   help="the target's box on the first frame, in pixels (top-left corner, "
                        "0-based); without it the first frame is written to --first-frame")
    p.add_argument("--select", action="store_true",
                   help="draw the initial box with the mouse (cv2.selectROI; needs OpenCV "
                        "with a GUI and a display)")
    p.add_argument("--first-frame", default=FIRST_FRAME, metavar="PNG",
                   help=f"where the first frame goes when --init is missing (default "
                        f"{FIRST_FRAME})")
    p.add_argument("--realtime", action="store_true",
                   help="track the newest frame, skip the ones that came while the tracker "
                        "was busy (a file is played at its frame rate)")
    p.add_argument("--fps", type=float,
                   help="frame rate of the source (default: the file's; 30 for a folder)")
    p.add_argument("--max-frames", type=int, metavar="N", help="stop after N source frames")
    p.add_argument("--out", metavar="OVERLAY.mp4",
                   help="write the frames with the box and FPS drawn (mp4v)")
    p.add_argument("--jsonl", metavar="FILE|-",
                   help="one JSON object per frame, flushed per line (- : standard output)")
    p.add_argument("--set", action="append", metavar="TRACKER.PARAM=VALUE",
                   help="set a tracker parameter (repeatable), e.g. csrt.padding=3")
    p.add_argument("--seed", type=int, default=0, help="tracker seed (default 0)")
    p.set_defaults(func=cmd_track)


@contextlib.contextmanager
def _quiet_stderr() -> Any:
    """While opening a source: FFmpeg prints its own reason on file descriptor 2 ("moov
    atom not found"); our SourceError says it in one line. Only the command does this (no
    other thread runs yet); the library never touches the process's stderr."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    try:
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def _gui_missing() -> str:
    """Why a window cannot open here ("" when it can)."""
    import cv2

    info = cv2.getBuildInformation()
    gui = next((ln.split(":", 1)[1].strip() for ln in info.splitlines()
                if ln.strip().startswith("GUI:")), "")
    if gui.upper() in ("NONE", ""):
        return "this OpenCV is headless (no GUI)"
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (DISPLAY is not set)"
    return ""


def _select_box(image: Any) -> list[float] | None:
    import cv2

    window = "stt-bench: drag the target's box, then Enter (c cancels)"
    try:
        x, y, w, h = cv2.selectROI(window, cv2.cvtColor(image, cv2.COLOR_RGB2BGR),
                                   showCrosshair=True, fromCenter=False)
        cv2.destroyWindow(window)
    except cv2.error:
        return None
    return [float(x), float(y), float(w), float(h)] if w > 0 and h > 0 else None


def _write_first_frame(args: argparse.Namespace, why: str) -> int:
    import cv2

    from stt_bench.errors import UsageError
    from stt_bench.live.sources import first_frame

    with _quiet_stderr():
        image = first_frame(args.source, fps=args.fps)
    path = Path(args.first_frame)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise UsageError(f"--first-frame {path}: cannot write a PNG there")
    h, w = image.shape[:2]
    print(f"stt-bench: {why}: wrote the first frame ({w}x{h}) to {path}; read the target's "
          "box off it and pass --init x,y,w,h (pixels, top-left corner)", file=sys.stderr)
    return 2


def cmd_track(args: argparse.Namespace) -> int:
    """Run :func:`stt_bench.live.session.track` and write what was asked; exit 0, 1 when the source
    broke after some frames, 2 when it could not be used, 130 on Ctrl-C."""
    from stt_bench.contract.params import parse_sets
    from stt_bench.contract.tracker import build_params
    from stt_bench.errors import UsageError
    from stt_bench.live.sources import SourceError, first_frame
    from stt_bench.registry import Registry

    if args.max_frames is not None and args.max_frames < 1:
        raise UsageError(f"--max-frames {args.max_frames}: expected at least 1")
    if args.fps is not None and not args.fps > 0:
        raise UsageError(f"--fps {args.fps}: expected a positive frame rate")
    box = parse_box(args.init) if args.init else None
    overrides = parse_sets(args.set or [], [args.tracker]).get(args.tracker)
    registry = Registry(args.plugin or [])
    # unknown name or bad --set: said before any frame is read or a model is loaded
    build_params(registry.tracker_spec(args.tracker), overrides)
    if box is None:
        try:
            if not args.select:
                return _write_first_frame(args, "no --init box")
            why = _gui_missing()
            if why:
                return _write_first_frame(args, f"--select needs a window, but {why}")
            with _quiet_stderr():
                image = first_frame(args.source, fps=args.fps)
            box = _select_box(image)
            if box is None:
                return _write_first_frame(args, "no box selected")
        except SourceError as exc:
            print(f"stt-bench: error: {exc}", file=sys.stderr)
            return 2
    tracker = registry.make_tracker(args.tracker, overrides, args.seed)
    try:
        return _run(args, tracker, box)
    finally:
        from stt_bench.contract.tracker import close_tracker

        close_tracker(tracker)


def _run(args: argparse.Namespace, tracker: Any, box: list[float]) -> int:
    from stt_bench.live.output import JsonlWriter, OverlayWriter
    from stt_bench.live.session import track
    from stt_bench.live.sources import SourceError, open_source
    from stt_bench.live.stats import LiveStats

    try:
        with _quiet_stderr():
            source = open_source(args.source, fps=args.fps)
    except SourceError as exc:
        print(f"stt-bench: error: {exc}", file=sys.stderr)
        return 2
    stats = LiveStats(source.name)
    jsonl = JsonlWriter.open(args.jsonl) if args.jsonl else None
    overlay = OverlayWriter(args.out, source.rate, threaded=True) if args.out else None
    status = 0
    results = track(source, tracker, box, realtime=args.realtime,
                    max_frames=args.max_frames)
    try:
        for result in results:
            stats.add(result)
            if jsonl is not None:
                jsonl.write(result)
            if overlay is not None:
                overlay.add(result)
    except SourceError as exc:
        print(f"stt-bench: error: {exc}", file=sys.stderr)
        status = 1 if stats.frames else 2
    except BrokenPipeError:  # the reader of --jsonl - went away: stop, as asked
        _silence_stdout()
    except OSError as exc:  # the overlay or the JSON-lines file cannot be written
        print(f"stt-bench: error: {exc}", file=sys.stderr)
        status = 2
    except KeyboardInterrupt:
        print(f"stt-bench: interrupted after {stats.frames} frames", file=sys.stderr)
        status = 130
    finally:
        results.close()  # stops the decoder thread now, not at garbage collection
        if jsonl is not None:
            try:
                jsonl.close()
            except BrokenPipeError:
                _silence_stdout()
        if overlay is not None:
            try:
                overlay.close()
                print(f"stt-bench: wrote {overlay.frames} frames to {overlay.path}",
                      file=sys.stderr)
            except OSError as exc:
                print(f"stt-bench: error: {exc}", file=sys.stderr)
                status = max(status, 2)
    if stats.frames:
        print(stats.summary().format(), file=sys.stderr)
    return status


def _silence_stdout() -> None:
    """After a broken pipe, point stdout at /dev/null so the interpreter's final flush does
    not print a second error."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    finally:
        os.close(devnull)


# --- dataset import ----------------------------------------------------------------------


def add_dataset_import_parser(ds_sub: Any) -> None:
    """``stt-bench dataset import``: a video and its boxes -> an OTB-layout sequence."""
    imp = ds_sub.add_parser(
        "import", help="write a video and its boxes as an OTB-layout sequence",
        description="Decode --video into DIR/NAME/img/0001.jpg ... and write --boxes (one "
                    "x,y,w,h per frame, as any OTB ground truth) as groundtruth_rect.txt; "
                    "the video must have one frame per box. Then: stt-bench run --dataset "
                    "otb --root DIR (or stt). A sequence folder may also hold the video "
                    "itself (DIR/NAME/video.mp4), without importing; see docs/datasets.md.")
    imp.add_argument("--video", required=True, help="video file (mp4 / avi / mkv)")
    imp.add_argument("--boxes", required=True,
                     help="ground truth: one x,y,w,h per video frame (commas, tabs or spaces)")
    imp.add_argument("--out", required=True, help="dataset root to write the sequence into")
    imp.add_argument("--name", help="sequence folder name (default: the video's file name)")
    imp.add_argument("--quality", type=int, default=95, help="JPEG quality (default 95)")
    imp.set_defaults(func=cmd_dataset_import)


def cmd_dataset_import(args: argparse.Namespace) -> int:
    from stt_bench.datasets.importing import import_video

    folder = import_video(args.video, args.boxes, args.out, args.name, quality=args.quality)
    n = sum(1 for _ in (folder / "img").iterdir())
    print(f"wrote sequence {folder.name} ({n} frames) in OTB layout to {folder}; run it with "
          f"--dataset otb --root {Path(args.out)}")
    return 0
