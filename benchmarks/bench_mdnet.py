"""Speed and accuracy of the ``fast`` and ``faithful`` profiles, side by side, in one run.

Frames are 1920x1080: every sequence (../shared/data/otb-sample if present, else synthetic
in-memory sequences) is resized to 1920x1080 in memory before timing, so the FPS is the
1080p figure and the AUC is the sequence's own (ground truth scaled with the frames).
Timing covers ``init`` + ``update`` only (no decoding / resizing), first frame included in
the FPS as RT-MDNet reports it; the first frame and the FPS of the later frames (FPS>1) are
also shown separately. A calibration line times a fixed conv workload before and after, to
show how loaded the machine was.

The tracker is chaotic: any change of arithmetic (a profile, a seed, a thread count) can send
one sequence from 0.7 to 0.1 AUC. So ``--seeds`` repeats every run with several seeds and the
summary gives each variant's mean AUC over (sequence, seed) runs and the paired difference to
the first variant with a bootstrap 95 % interval (10,000 resamples of the runs, seed 0).

``--variant LABEL=PROFILE[:key=value,key=value]`` adds a variant with its own overrides (e.g.
``--variant fast-old=fast:maxiter_update=10,mine_bf16=false``); without it the variants are
the ``--profiles``. ``--baselines csrt`` (the default) times those registered trackers on the
same frames in the same run, and the last lines give every FPS as a ratio to the first
variant's.

    .venv/bin/python benchmarks/bench_mdnet.py [--threads 2] [--profiles fast,faithful]
        [--variant ...] [--seeds 0,1,2] [--weights ours] [--frames 0]
        [--sequences Couple,Crossing] [--set key=value ...] [--baselines csrt]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import torch
from stt_mdnet.config import OursParams
from stt_mdnet.evaluate import otb_sequences, run_frames, sequence_auc
from stt_mdnet.tracker import MDNetTracker

from stt_bench.contract.tracker import Tracker, TrackerSpec, build_params, close_tracker
from stt_bench.evaluation import bootstrap_difference
from stt_bench.execution.manifest import cpu_summary
from stt_bench.registry import default_registry

OTB = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "otb-sample"
SIZE = (1920, 1080)


def synthetic(n: int = 100, seed: int = 0) -> tuple[list[np.ndarray], np.ndarray]:
    """A textured blob drifting over textured clutter, generated at 1920x1080."""
    rng = np.random.default_rng(seed)
    small = rng.uniform(30, 220, (34, 60, 3)).astype(np.float32)
    bg = cv2.resize(small, SIZE, interpolation=cv2.INTER_CUBIC)
    tex = cv2.resize(rng.uniform(0, 255, (8, 8, 3)).astype(np.float32), (160, 120),
                     interpolation=cv2.INTER_NEAREST)
    frames, gt = [], []
    for i in range(n):
        t = i / n
        x, y = 300 + 1200 * t, 400 + 250 * np.sin(5 * t)
        img = bg.copy()
        img[int(y):int(y) + 120, int(x):int(x) + 160] = tex
        frames.append(np.clip(img, 0, 255).astype(np.uint8))
        gt.append([int(x), int(y), 160, 120])
    return frames, np.asarray(gt, dtype=np.float64)


def sequences(names: list[str] | None, max_frames: int) -> list[tuple[str, list, np.ndarray]]:
    from stt_bench.media.images import read_rgb

    out = []
    if OTB.is_dir():
        for name, files, gt in otb_sequences(OTB, max_frames or None):
            if names and name not in names:
                continue
            first = read_rgb(files[0])
            sx, sy = SIZE[0] / first.shape[1], SIZE[1] / first.shape[0]
            frames = [cv2.resize(read_rgb(f), SIZE, interpolation=cv2.INTER_LINEAR)
                      for f in files]
            out.append((name, frames, gt * np.array([sx, sy, sx, sy])))
    if not out:
        frames, gt = synthetic(max_frames or 100)
        out.append(("synthetic-1080p", frames, gt))
    return out


def run(tracker: Tracker, frames: list[np.ndarray], gt: np.ndarray
        ) -> tuple[float, float, float, float]:
    """(AUC, FPS with the first frame, first-frame seconds, FPS of the later frames); the
    tracker is closed after (a background update in flight is joined, off the clock)."""
    try:
        boxes, t_init, t_frame = run_frames(tracker, frames, gt[0])
    finally:
        close_tracker(tracker)
    later = t_frame * (len(frames) - 1)
    fps_later = (len(frames) - 1) / max(later, 1e-9)
    return sequence_auc(boxes, gt), len(frames) / (t_init + later), t_init, fps_later


def calibrate(threads: int) -> float:
    """ms of fp32 conv1-3 on one 263x263 crop; spec section 12 measured 26.2 ms on this kind
    of machine with 2 threads and no other load, so the ratio shows the contention."""
    from stt_mdnet.network import MDNet

    net = MDNet(1).eval()
    x = torch.randn(1, 3, 263, 263)
    with torch.inference_mode():
        for _ in range(2):
            net.features(x)
        t0 = time.perf_counter()
        for _ in range(5):
            net.features(x)
    return (time.perf_counter() - t0) / 5 * 1000


def parse_variants(profiles: str, variants: list[str]) -> list[tuple[str, str, dict[str, str]]]:
    """(label, profile, overrides) per variant."""
    if not variants:
        return [(p, p, {}) for p in profiles.split(",") if p]
    out = []
    for v in variants:
        label, _, rest = v.partition("=")
        prof, _, sets = rest.partition(":")
        if not label or prof not in ("fast", "faithful", "realtime"):
            raise SystemExit(f"--variant {v!r}: expected "
                             "LABEL=fast|faithful|realtime[:key=value,...]")
        out.append((label, prof, dict(kv.split("=", 1) for kv in sets.split(",") if kv)))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--profiles", default="fast,faithful")
    ap.add_argument("--variant", action="append", default=[], metavar="LABEL=PROFILE[:K=V,...]")
    ap.add_argument("--weights", default="ours")
    ap.add_argument("--frames", type=int, default=0, help="frames per sequence (0 = all)")
    ap.add_argument("--sequences", default="")
    ap.add_argument("--seeds", default="0", help="comma-separated tracker seeds")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--baselines", default="csrt",
                    help="registered trackers timed beside the variants ('' = none)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    spec = TrackerSpec(name="ours", factory=lambda p, s: None, params=OursParams)  # type: ignore
    overrides = dict(kv.split("=", 1) for kv in args.set)
    variants = parse_variants(args.profiles, args.variant)
    baselines = [b for b in args.baselines.split(",") if b]
    registry = default_registry()
    seeds = [int(s) for s in args.seeds.split(",") if s]
    seqs = sequences([s for s in args.sequences.split(",") if s], args.frames)
    print(f"threads={args.threads} weights={args.weights} frames={SIZE[0]}x{SIZE[1]} "
          f"seeds={seeds} overrides={overrides}")
    print(f"cpu: {cpu_summary()}")
    for label, prof, sets in variants:
        print(f"variant {label}: profile={prof} {sets}")
    print(f"calibration: conv1-3 fp32 on 263x263 = {calibrate(args.threads):.1f} ms "
          "(26.2 ms unloaded, 2 threads, spec section 12)")
    labels = [v[0] for v in variants] + baselines
    rows: dict[str, list[tuple[float, float, float, float]]] = {label: [] for label in labels}
    head = "".join(f" | {label + ' AUC':>13s} {'FPS':>6s} {'init s':>6s} {'FPS>1':>6s}"
                   for label in labels)
    print(f"{'sequence':14s} {'seed':>4s} {'frames':>6s}{head}")
    for name, frames, gt in seqs:
        for seed in seeds:
            cells = ""
            for label, prof, sets in variants:
                params = build_params(spec, {**overrides, **sets, "profile": prof,
                                             "weights": args.weights})
                r = run(MDNetTracker(params, seed=seed), frames, gt)
                rows[label].append(r)
                cells += f" | {r[0]:13.3f} {r[1]:6.1f} {r[2]:6.2f} {r[3]:6.1f}"
            for label in baselines:
                r = run(registry.make_tracker(label, {}, seed), frames, gt)
                rows[label].append(r)
                cells += f" | {r[0]:13.3f} {r[1]:6.1f} {r[2]:6.2f} {r[3]:6.1f}"
            print(f"{name:14s} {seed:4d} {len(frames):6d}{cells}", flush=True)
    cells = ""
    for label in labels:
        a = np.asarray(rows[label])
        cells += (f" | {a[:, 0].mean():13.3f} {a[:, 1].mean():6.1f} {a[:, 2].mean():6.2f} "
                  f"{a[:, 3].mean():6.1f}")
    print(f"{'mean':14s} {'':4s} {'':6s}{cells}")
    ref = variants[0][0]
    base = np.asarray(rows[ref])[:, 0]
    for label in labels[1:]:
        d, lo, hi = bootstrap_difference(base - np.asarray(rows[label])[:, 0])
        print(f"AUC {ref} - {label}: {100 * d:+.1f} points, 95 % CI [{100 * lo:+.1f}, "
              f"{100 * hi:+.1f}] over {len(base)} paired runs")
    ref_fps = np.asarray(rows[ref])[:, 1].mean()
    for label in labels[1:]:
        fps = np.asarray(rows[label])[:, 1].mean()
        print(f"FPS {label} / {ref}: {fps / ref_fps:.2f}x ({fps:.1f} against {ref_fps:.1f})")
    print(f"calibration after: {calibrate(args.threads):.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
