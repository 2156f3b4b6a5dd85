"""Success AUC and FPS of baseline trackers on OTB-format folders and registered datasets.

    python benchmarks/bench_baselines.py --otb ../shared/data/otb-sample \
        [--trackers dsst,kcf,csrt,mosse,bacf,eco-hc,siamfc] [--baseline dsst] \
        [--dataset stt-synth --split test] [--resize 640x360] [--threads 1] \
        [--set nano.backbone=PATH --set nano.neckhead=PATH]

Success AUC is the core evaluator's (``stt_bench.evaluation.sequence_curves``, OTB rules:
21 thresholds 0, 0.05, ..., 1 of the fraction of frames with IoU > t, frame 1 forced to the
ground truth, frames without a target counted as misses). ``--otb`` folders are read by the
core OTB loader. FPS = (N - 1) / (sum of update() times); frame decoding is not timed.
Frames are decoded once per sequence and kept in memory; ``--resize`` scales frames and
ground truth in memory first (the FPS at that size; the AUC is then of resized video). The
last line gives each tracker's FPS as a ratio to ``--baseline``'s, measured in the same run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

import stt_bench
from stt_bench.evaluation import sequence_curves
from stt_bench.execution.loop import track_frames


def run_one(name: str, images: list[np.ndarray], gt: np.ndarray, seed: int = 0,
            overrides: dict[str, str] | None = None) -> tuple[float, float]:
    """(AUC, FPS) of one tracker on frames in memory, in the core's timed loop."""
    tracker = stt_bench.load_tracker(name, overrides, seed=seed)
    out = track_frames(tracker, images, gt[0])
    auc = float(sequence_curves(out.boxes, gt, "otb")["success_auc"])
    return auc, (len(images) - 1) / max(float(out.times[1:].sum()), 1e-9)


def resized(images: list[np.ndarray], gt: np.ndarray, size: tuple[int, int] | None
            ) -> tuple[list[np.ndarray], np.ndarray]:
    """Frames scaled to ``size`` (w, h) and the 1-based OTB boxes scaled with them."""
    if size is None:
        return images, gt
    h, w = images[0].shape[:2]
    sx, sy = size[0] / w, size[1] / h
    scale = np.array([sx, sy, sx, sy])
    shift = np.array([1 - sx, 1 - sy, 0, 0])  # pixel x (1-based) -> (x - 1) * sx + 1
    return ([cv2.resize(im, size, interpolation=cv2.INTER_AREA if sx < 1 else cv2.INTER_LINEAR)
             for im in images], gt * scale + shift)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trackers", default="dsst,kcf,csrt,mosse,bacf,eco-hc,siamfc")
    ap.add_argument("--baseline", default="dsst", help="FPS ratios are against this tracker")
    ap.add_argument("--otb", type=Path, default=None, help="folder of OTB-layout sequences")
    ap.add_argument("--dataset", default=None, help="a registered dataset, e.g. stt-synth")
    ap.add_argument("--split", default=None)
    ap.add_argument("--resize", default=None, metavar="WxH", help="e.g. 640x360 or 1920x1080")
    ap.add_argument("--threads", type=int, default=1, help="cv2/torch threads (0: default)")
    ap.add_argument("--set", action="append", default=[], metavar="TRACKER.PARAM=VALUE")
    args = ap.parse_args()
    if args.threads:
        cv2.setNumThreads(args.threads)
        import torch

        torch.set_num_threads(args.threads)
    size = tuple(int(v) for v in args.resize.lower().split("x")) if args.resize else None
    names = [t for t in args.trackers.split(",") if t]
    overrides: dict[str, dict[str, str]] = {}
    for item in args.set:
        key, _, value = item.partition("=")
        tracker, _, param = key.partition(".")
        overrides.setdefault(tracker, {})[param] = value
    seqs: list[tuple[str, list[Path] | list[np.ndarray], np.ndarray]] = []
    if args.otb is not None:
        for s in stt_bench.load_dataset("otb", args.otb):
            seqs.append((s.name, s.frames, s.ground_truth))
    if args.dataset:
        ds = stt_bench.load_dataset(args.dataset)
        if args.split:
            ds = ds.select(split=args.split)
        for s in ds:
            seqs.append((s.name, [s.frame(i) for i in range(len(s))], s.ground_truth))
    print("| sequence | frames | size | " + " | ".join(f"{n} AUC | {n} FPS" for n in names) + " |")
    print("|---" * (3 + 2 * len(names)) + "|")
    totals = {n: [] for n in names}
    for seq_name, frames, gt in seqs:
        images = [f if isinstance(f, np.ndarray) else stt_bench.media.images.read_rgb(f)
                  for f in frames]
        images, gt = resized(images, gt, size)
        h, w = images[0].shape[:2]
        cells = []
        for n in names:
            auc, fps = run_one(n, images, gt, overrides=overrides.get(n))
            totals[n].append((auc, fps))
            cells.append(f"{auc:.3f} | {fps:.0f}")
        print(f"| {seq_name} | {len(images)} | {w}x{h} | " + " | ".join(cells) + " |", flush=True)
    if seqs:
        mean = " | ".join(f"{np.mean([a for a, _ in totals[n]]):.3f} | "
                          f"{np.mean([f for _, f in totals[n]]):.0f}" for n in names)
        print(f"| **mean** | | | {mean} |")
        if args.baseline in totals:
            base = np.mean([f for _, f in totals[args.baseline]])
            ratio = " | ".join(f"| {np.mean([f for _, f in totals[n]]) / base:.2f}x"
                               for n in names)
            print(f"| **FPS / {args.baseline}** | | | {ratio} |")


if __name__ == "__main__":
    main()
