"""Where an MDNet frame's milliseconds go at 1080p: decode, crop, features, scoring, update.

Wraps the tracker's stages with a clock (``time.perf_counter``) and runs one stt-synth test
sequence (1920x1080) per profile; prints the median and p99 milliseconds per frame of each
stage over the frames after the first, beside the frame's whole ``update``. Decoding is
timed separately on the same frames (it runs in the prefetch thread in every command, so it
is not part of the tracker's time, but a camera pipeline pays it once per frame).

    .venv/bin/python benchmarks/latency_budget.py [--sequence lap-clipper-04]
        [--profiles fast,realtime] [--threads 2] [--tracker ours]

A profile may carry parameter overrides after colons, e.g. ``realtime:fc_width=256``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from stt_bench import load_dataset
from stt_bench.registry import default_registry

STAGES = {"_crop": "crop (warpAffine)", "_conv": "features (backbone)", "_pool": "RoIAlign",
          "_score": "fc passes (scoring; inline training's too)", "_collect": "collect samples",
          "_land": "landing / waiting for a job", "_train": "inline fine-tuning"}


def instrument(tracker: Any, spent: dict[str, float]) -> None:
    """Replace the tracker's stage methods by timed wrappers adding into ``spent``."""
    def timed(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*a: Any, **k: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                if name != "_train" or not k.get("head"):  # background jobs: not the frame's
                    spent[name] += time.perf_counter() - t0
        return wrapper

    for name in STAGES:
        if name == "_score":
            net = tracker.net
            net.fc = timed(name, net.fc)
        elif hasattr(tracker, name):
            setattr(tracker, name, timed(name, getattr(tracker, name)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequence", default="lap-clipper-04")
    ap.add_argument("--profiles", default="fast,realtime",
                    help="comma-separated; each PROFILE[:key=value...], e.g. realtime:fc_width=256")
    ap.add_argument("--tracker", default="ours")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", type=int, default=0, help="0 = the whole sequence")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    seq = load_dataset("stt-synth", split="all", sequences=[args.sequence])[args.sequence]
    t0 = time.perf_counter()
    n = min(len(seq), args.frames) if args.frames else len(seq)
    frames = [seq.frame(i) for i in range(n)]
    decode_ms = (time.perf_counter() - t0) / len(frames) * 1000
    print(f"{seq.name}: {len(frames)} frames {frames[0].shape[1]}x{frames[0].shape[0]}, "
          f"threads={args.threads}, load={os.getloadavg()[0]:.2f}")
    print(f"decode (the dataset's reader, outside the tracker's time): {decode_ms:.1f} ms/frame")
    registry = default_registry()
    for profile in [p for p in args.profiles.split(",") if p]:
        prof, *extra = profile.split(":")
        kw = {"profile": prof, **dict(e.split("=") for e in extra)}
        tracker = registry.make_tracker(args.tracker, kw, args.seed)
        t0 = time.perf_counter()
        tracker.init(frames[0], seq.ground_truth[0])
        init_s = time.perf_counter() - t0
        per: dict[str, list[float]] = defaultdict(list)
        spent: dict[str, float] = defaultdict(float)
        instrument(tracker, spent)
        for image in frames[1:]:
            spent.clear()
            t0 = time.perf_counter()
            tracker.update(image)
            per["update"].append(time.perf_counter() - t0)
            for name in STAGES:
                per[name].append(spent.get(name, 0.0))
        tracker.close()
        print(f"\n{args.tracker} profile={profile}: init {init_s:.2f} s, background CPU "
              f"{getattr(tracker, 'background_cpu_s', 0.0):.2f} s")
        print("| stage | p50 ms | p99 ms | mean ms |")
        print("|---|---|---|---|")
        for name in [*STAGES, "update"]:
            v = np.asarray(per[name]) * 1000
            label = STAGES.get(name, "whole update()")
            print(f"| {label} | {np.median(v):.1f} | {np.percentile(v, 99):.1f} | "
                  f"{v.mean():.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
