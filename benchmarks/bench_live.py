"""End-to-end latency (capture to box) of live tracking at 1920x1080, against update time.

    python benchmarks/bench_live.py [--trackers kcf,csrt,dsst,mosse-np] [--frames 88]
        [--fps 30] [--mode realtime|every] [--threads 1] [--video clip.mp4 --init x,y,w,h]

Without ``--video`` the frames of stt-synth's lap-clipper-04 (1920x1080 JPEG, 88 frames)
are written once to an mp4 (mp4v) in a temporary folder, with its ground truth's first box.
Each tracker then runs through :func:`stt_bench.live.session.track` on that file: decoding and the
BGR -> RGB conversion in the decoder thread, the tracker in this one, timed by the core's
``timed_update``. ``--mode realtime`` (default) plays the file as a camera at ``--fps`` and
tracks the newest frame; ``every`` queues every frame (e2e then includes the queue wait).
Printed per tracker: frames tracked / skipped, p50 / p95 of the update time and of e2e
(``time`` of capture or arrival to the box; init excluded), the ratio e2e / update at p50
and the median overhead e2e - update. The decode cost of one 1080p frame is printed first.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

import stt_bench
from stt_bench.live.session import track
from stt_bench.live.stats import LiveStats


def write_clip(path: Path, frames: int, fps: float) -> np.ndarray:
    """stt-synth lap-clipper-04 as an mp4; returns the first ground-truth box."""
    seq = stt_bench.load_dataset("stt-synth")["lap-clipper-04"]
    n = min(frames, len(seq))
    first = seq.frame(0)
    h, w = first.shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for i in range(n):
        writer.write(cv2.cvtColor(seq.frame(i), cv2.COLOR_RGB2BGR))
    writer.release()
    return np.asarray(seq.ground_truth[0], dtype=float)


def decode_ms(path: Path) -> float:
    """Median milliseconds of one read + BGR -> RGB of the file's frames."""
    cap = cv2.VideoCapture(str(path))
    times = []
    while True:
        start = time.perf_counter()
        ok, image = cap.read()
        if not ok:
            break
        cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
        times.append(time.perf_counter() - start)
    cap.release()
    return float(np.median(times) * 1e3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trackers", default="kcf,csrt,dsst,mosse-np")
    ap.add_argument("--frames", type=int, default=88)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--mode", choices=["realtime", "every"], default="realtime")
    ap.add_argument("--threads", type=int, default=1, help="OpenCV threads (0: its default)")
    ap.add_argument("--video", type=Path, help="use this video instead (needs --init)")
    ap.add_argument("--init", help="x,y,w,h on the first frame of --video")
    args = ap.parse_args()
    if args.threads:
        cv2.setNumThreads(args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        if args.video is not None:
            if not args.init:
                ap.error("--video needs --init x,y,w,h")
            video, box = args.video, np.array([float(v) for v in args.init.split(",")])
        else:
            video = Path(tmp) / "lap-clipper-04.mp4"
            box = write_clip(video, args.frames, args.fps)
        cap = cv2.VideoCapture(str(video))
        size = f"{int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))}x{int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))}"
        cap.release()
        print(f"{video.name}: {size}, decode + BGR->RGB {decode_ms(video):.1f} ms/frame (median); "
              f"mode {args.mode}" + (f" at {args.fps:g} fps" if args.mode == "realtime" else ""))
        print("| tracker | frames | tracked | skipped | update p50 | update p95 | e2e p50 | "
              "e2e p95 | e2e/update p50 | e2e - update p50 |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for name in [t for t in args.trackers.split(",") if t]:
            stats = LiveStats(name)
            overhead = []
            for r in track(video, name, box, realtime=args.mode == "realtime", fps=args.fps):
                stats.add(r)
                if not r.skipped and r.frame > 0:
                    overhead.append((r.e2e - r.latency) * 1e3)
            s = stats.summary()
            print(f"| {name} | {s.frames} | {s.tracked} | {s.skipped} | "
                  f"{s.latency_ms[0]:.1f} ms | {s.latency_ms[1]:.1f} ms | {s.e2e_ms[0]:.1f} ms | "
                  f"{s.e2e_ms[1]:.1f} ms | {s.e2e_ms[0] / s.latency_ms[0]:.2f} | "
                  f"{float(np.median(overhead)):.1f} ms |")


if __name__ == "__main__":
    main()
