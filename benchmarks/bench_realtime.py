"""What a tracker of known speed sees of a real-time source on this machine, against what
the schedule allows: the speed figures the tests leave out (tests/test_live.py and
tests/test_experiments.py check only what follows from the clocks they read).

    python benchmarks/bench_realtime.py [--frames 40] [--fps 30] [--delays 0,0.02,0.05,0.1]
        [--exp-fps 200] [--exp-delay 0.01] [--repeat 3]

Baselines, measured in the same run:

- ``sleep``: the median of ``time.sleep(delay)`` timed here (what this machine gives a
  tracker that sleeps ``delay``; a sleep is never shorter, and oversleeps on a loaded machine);
- ``ideal``: the schedule with updates lasting exactly that baseline and no other cost:
  frame k arrives at k / fps and the tracker takes the newest frame the moment it is free.

Part 1, live (:func:`stt_bench.live.session.track` with ``realtime=True``): a generated
320x240 mp4 (the tests' kind of clip) played as a camera at ``--fps``, a tracker sleeping
``delay`` per update. Per delay (the median of ``--repeat`` sessions): frames tracked and
their ratio to the ideal count, update p50 and its ratio to the sleep baseline, the session's
wall time (first arrival to last box) and its ratio to the ideal session.

Part 2, the real-time experiment (:class:`stt_bench.experiments.realtime.Realtime` at
``--exp-fps`` on the same frames as a folder sequence): the share of frames seen by a tracker
sleeping ``--exp-delay`` and by a no-op one, against the share the experiment's own code
gives a tracker that reports the sleep baseline as its time without sleeping (the ideal).
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from stt_bench.contract.tracker import Tracker
from stt_bench.datasets.base import Sequence
from stt_bench.experiments.realtime import Realtime
from stt_bench.live.session import track
from stt_bench.live.stats import summarize


class Sleeper(Tracker):
    """Sleeps ``delay`` per update (none on init); with ``report`` it sleeps not at all and
    reports ``report`` seconds as its time instead (the ideal tracker of that speed)."""

    def __init__(self, delay: float, report: float | None = None) -> None:
        super().__init__()
        self.delay, self.report = delay, report

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        self.box = np.asarray(box, dtype=float)

    def update(self, image: np.ndarray) -> np.ndarray:
        if self.report is not None:
            self.reported_time = self.report
        elif self.delay:
            time.sleep(self.delay)
        return self.box


def frames_and_box(n: int) -> tuple[list[np.ndarray], np.ndarray]:
    """A 48x40 noise patch moving right over a noise background, 320x240 RGB."""
    rng = np.random.default_rng(0)
    background = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    patch = rng.integers(0, 256, (40, 48, 3), dtype=np.uint8)
    frames = []
    for k in range(n):
        f = background.copy()
        x = 40 + (3 * k) % 220
        f[100:140, x:x + 48] = patch
        frames.append(f)
    return frames, np.array([40.0, 100.0, 48.0, 40.0])


def write_mp4(path: Path, frames: list[np.ndarray], fps: float) -> None:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (320, 240))
    for f in frames:
        writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    writer.release()


def sleep_baseline(delay: float, repeat: int = 20) -> float:
    """Median seconds of ``time.sleep(delay)`` here, now."""
    if delay <= 0:
        return 0.0
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        time.sleep(delay)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def ideal_live(n: int, fps: float, update: float) -> tuple[int, float]:
    """(frames tracked, seconds from frame 0's arrival to the last box) of the real-time
    policy with instant init and every update lasting ``update``."""
    free, last, tracked = 0.0, 0, 1
    while last < n - 1:
        newest = min(n - 1, math.floor(free * fps + 1e-9))
        nxt = newest if newest > last else last + 1  # the newest, or wait for the next
        free = max(free, nxt / fps) + update
        last, tracked = nxt, tracked + 1
    return tracked, free


def part_live(mp4: Path, box: np.ndarray, n: int, fps: float, delays: list[float],
              repeat: int) -> None:
    print(f"## live: {n} frames of 320x240 mp4 as a {fps:g} fps camera "
          f"(median of {repeat} sessions)")
    print("| delay | sleep baseline | tracked | ideal | tracked/ideal | update p50 | "
          "p50/sleep | session | ideal session | session/ideal |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for delay in delays:
        base = sleep_baseline(delay)
        want, want_s = ideal_live(n, fps, base)
        tracked, p50, wall = [], [], []
        for _ in range(repeat):
            results = list(track(mp4, Sleeper(delay), box, realtime=True))
            s = summarize(results)
            tracked.append(s.tracked)
            p50.append(s.latency_ms[0])
            wall.append(s.seconds)
        t, p, w = (statistics.median(v) for v in (tracked, p50, wall))
        p_ratio = f"{p / (base * 1e3):.2f}" if base > 0 else "-"
        print(f"| {delay * 1e3:g} ms | {base * 1e3:.2f} ms | {t:g} | {want} | {t / want:.2f} | "
              f"{p:.2f} ms | {p_ratio} | {w:.3f} s | {want_s:.3f} s | {w / want_s:.2f} |")


def part_experiment(folder: Path, frames: list[np.ndarray], box: np.ndarray, fps: float,
                    delay: float, repeat: int) -> None:
    paths = []
    for k, f in enumerate(frames, start=1):
        paths.append(folder / f"{k:04d}.png")
        cv2.imwrite(str(paths[-1]), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    gt = np.tile(box, (len(frames), 1))
    seq = Sequence("bench", paths, gt, image_size=(320, 240))
    exp = Realtime(fps)
    plan = exp.plan(seq)[0]

    def seen_share(tracker: Tracker) -> float:
        record = exp.execute(tracker, seq, plan)
        return float(np.mean([int(v) for v in record.files["_seen"].split()]))

    base = sleep_baseline(delay)
    ideal = seen_share(Sleeper(0.0, report=base))
    slept = statistics.median(seen_share(Sleeper(delay)) for _ in range(repeat))
    noop = statistics.median(seen_share(Sleeper(0.0)) for _ in range(repeat))
    print(f"\n## the real-time experiment at {fps:g} FPS, {len(frames)} frames "
          f"(median of {repeat} runs)")
    print("| tracker | seen | ideal | seen/ideal |")
    print("|---|---|---|---|")
    print(f"| sleeps {delay * 1e3:g} ms (baseline {base * 1e3:.2f} ms) | {100 * slept:.1f}% | "
          f"{100 * ideal:.1f}% | {slept / ideal:.2f} |")
    print(f"| no-op | {100 * noop:.1f}% | 100.0% | {noop:.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--delays", default="0,0.02,0.05,0.1",
                    help="seconds per update, comma-separated")
    ap.add_argument("--exp-fps", type=float, default=200.0)
    ap.add_argument("--exp-delay", type=float, default=0.01)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    frames, box = frames_and_box(args.frames)
    with tempfile.TemporaryDirectory() as tmp:
        mp4 = Path(tmp) / "clip.mp4"
        write_mp4(mp4, frames, args.fps)
        part_live(mp4, box, args.frames, args.fps,
                  [float(d) for d in args.delays.split(",") if d], args.repeat)
        folder = Path(tmp) / "frames"
        folder.mkdir()
        part_experiment(folder, frames, box, args.exp_fps, args.exp_delay, args.repeat)


if __name__ == "__main__":
    main()
