"""Per-frame latency of trackers at 1080p: FPS, p50/p95/p99/max and the first frame, same run.

A surgical robot's controller needs every box in time, so the tail matters as much as the
mean: a tracker that fine-tunes inside a frame has a p99 of hundreds of milliseconds however
good its FPS. Every variant runs over the same frames, decoded (and resized to
``--size``) into memory before any timing; only ``init`` / ``update`` are timed, in the
core's timed loop. Figures are pooled over all frames of all sequences and seeds (the first
frame of each run is reported as ``init``, not in the percentiles). The FPS ratio is against
the first variant, measured in the same run, and a calibration line before and after shows
how loaded the machine was (give figures as quiet only when the load average is < 0.3).

    .venv/bin/python benchmarks/bench_latency.py [--dataset stt-synth] [--size 1920x1080]
        [--variant LABEL=TRACKER[:key=value,...]] [--seeds 0] [--frames 0] [--threads 2]

Default variants: ``ours`` (fast profile) and ``ours-rt`` (realtime profile), the same pair
for ``rtmdnet``, ``siamfc`` with the torch backbone and with its default (ONNX Runtime where
installed), and ``csrt``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import cv2
import numpy as np
import torch

from stt_bench import load_dataset
from stt_bench.contract import track_frames
from stt_bench.contract.tracker import close_tracker
from stt_bench.execution.manifest import cpu_summary
from stt_bench.registry import default_registry

DEFAULT_VARIANTS = ["ours=ours", "ours-rt=ours:profile=realtime", "rtmdnet=rtmdnet",
                    "rtmdnet-rt=rtmdnet:profile=realtime",
                    "siamfc-torch=siamfc:backbone_runtime=torch", "siamfc=siamfc", "csrt=csrt"]


def parse_variant(text: str) -> tuple[str, str, dict[str, str]]:
    label, _, rest = text.partition("=")
    tracker, _, sets = rest.partition(":")
    if not label or not tracker:
        raise SystemExit(f"--variant {text!r}: expected LABEL=TRACKER[:key=value,...]")
    return label, tracker, dict(kv.split("=", 1) for kv in sets.split(",") if kv)


def calibrate() -> float:
    """ms of a fixed fp32 conv workload: its rise over the quiet figure shows contention."""
    conv = torch.nn.Conv2d(64, 64, 3, padding=1).eval()
    x = torch.randn(1, 64, 128, 128)
    with torch.inference_mode():
        conv(x)
        t0 = time.perf_counter()
        for _ in range(10):
            conv(x)
    return (time.perf_counter() - t0) / 10 * 1000


def frames_of(sequence, size: tuple[int, int] | None, max_frames: int
              ) -> tuple[list[np.ndarray], np.ndarray]:
    n = min(len(sequence), max_frames) if max_frames else len(sequence)
    frames = [sequence.frame(i) for i in range(n)]
    gt = np.asarray(sequence.ground_truth[:n], dtype=np.float64)
    h, w = frames[0].shape[:2]
    if size is not None and (w, h) != size:
        sx, sy = size[0] / w, size[1] / h
        frames = [cv2.resize(f, size, interpolation=cv2.INTER_LINEAR) for f in frames]
        gt = gt * np.array([sx, sy, sx, sy])
    return frames, gt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", default="stt-synth", help="NAME or NAME:ROOT")
    ap.add_argument("--split", default="test")
    ap.add_argument("--size", default="1920x1080", help="WxH, or 'native'")
    ap.add_argument("--variant", action="append", default=[])
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--frames", type=int, default=0, help="frames per sequence (0 = all)")
    ap.add_argument("--sequences", default="")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    name, _, root = args.dataset.partition(":")
    only = [s for s in args.sequences.split(",") if s] or None
    dataset = load_dataset(name, root or None, split=args.split, sequences=only)
    size = None if args.size == "native" else tuple(int(v) for v in args.size.split("x"))
    variants = [parse_variant(v) for v in (args.variant or DEFAULT_VARIANTS)]
    seeds = [int(s) for s in args.seeds.split(",") if s]
    registry = default_registry()
    print(f"dataset={args.dataset} split={args.split} size={args.size} seeds={seeds} "
          f"threads={args.threads} cpus={os.cpu_count()} load={os.getloadavg()[0]:.2f}")
    # one model name covers hosts 3x apart at 1080p: the vector flags tell them apart
    print(f"cpu: {cpu_summary()}")
    print(f"calibration before: {calibrate():.2f} ms")
    later: dict[str, list[float]] = {v[0]: [] for v in variants}
    inits: dict[str, list[float]] = {v[0]: [] for v in variants}
    background: dict[str, float] = {v[0]: 0.0 for v in variants}
    for sequence in dataset:
        frames, gt = frames_of(sequence, size, args.frames)
        for seed in seeds:
            for label, tracker_name, sets in variants:
                tracker = registry.make_tracker(tracker_name, sets, seed)
                try:
                    out = track_frames(tracker, frames, gt[0])
                finally:
                    close_tracker(tracker)
                inits[label].append(float(out.times[0]))
                later[label].extend(out.times[1:].tolist())
                background[label] += float(getattr(tracker, "background_cpu_s", 0.0) or 0.0)
            print(f"  {sequence.name} seed {seed}: {len(frames)} frames", flush=True)
    print(f"calibration after: {calibrate():.2f} ms  load={os.getloadavg()[0]:.2f}")
    ref = variants[0][0]
    ref_fps = len(later[ref]) / max(sum(later[ref]), 1e-9)
    print(f"\n| tracker | FPS | x {ref} | p50 ms | p95 ms | p99 ms | max ms | init s (mean / max) "
          "| background CPU s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, _, _ in variants:
        t = np.asarray(later[label]) * 1000
        fps = len(t) / max(t.sum() / 1000, 1e-9)
        p50, p95, p99 = np.percentile(t, [50, 95, 99])
        i = np.asarray(inits[label])
        print(f"| {label} | {fps:.1f} | {fps / ref_fps:.2f} | {p50:.1f} | {p95:.1f} | "
              f"{p99:.1f} | {t.max():.1f} | {i.mean():.2f} / {i.max():.2f} | "
              f"{background[label]:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
