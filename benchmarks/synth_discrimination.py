"""Does a synthetic preset discriminate trackers? Success AUC of constant-box, KCF and CSRT.

    python benchmarks/synth_discrimination.py stt-synth [--split test] [--max-frames N]
        [--sequences a,b] [--scale 0.5] [--in-memory]

``--in-memory`` renders each sequence of the split into JPEG bytes in memory (the same bytes
the cache would hold) instead of generating the whole preset into the cache: the way to
measure stt-synth-full's test split without writing its 22,591 frames.

Frame 1 is the ground truth (OTB one-pass); AUC is the core evaluator's (OTB rules: mean over
21 IoU thresholds 0, 0.05 .. 1 of the fraction of frames with IoU > t). ``--scale`` runs the
OpenCV trackers on downscaled frames (boxes mapped back), as a real-time runner would at
1920x1080.
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np
from stt_synth.cache import ensure_preset, load_generated
from stt_synth.presets import get_preset
from stt_synth.render import encode_jpeg, render_sequence_detailed

from stt_bench.datasets.base import Sequence
from stt_bench.evaluation import sequence_curves


class _MemorySequence:
    """Just what run() needs: frames (decoded once, already downscaled), ground truth."""

    prescaled = True

    def __init__(self, name: str, frames: list[np.ndarray], gt: np.ndarray,
                 attributes: tuple[str, ...]) -> None:
        self.name, self.frames, self.ground_truth, self.attributes = name, frames, gt, attributes

    def __len__(self) -> int:
        return len(self.ground_truth)

    def read(self, i: int) -> np.ndarray:
        return self.frames[i]


def _in_memory(preset: str, split: str, names: list[str], scale: float):  # noqa: ANN202
    for plan in get_preset(preset).sequences:
        if plan.split != split or (names and plan.name not in names):
            continue
        frames: list[np.ndarray] = []

        def sink(i: int, f: np.ndarray, frames: list[np.ndarray] = frames) -> None:
            # through the same JPEG bytes the cache would hold, then downscaled once
            img = cv2.imdecode(np.frombuffer(encode_jpeg(f), np.uint8), cv2.IMREAD_COLOR)
            if scale != 1.0:
                img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            frames.append(img)

        t = time.process_time()
        r = render_sequence_detailed(plan.config, plan.seed, sink=sink)
        print(f"  (rendered {plan.name}: {len(frames)} frames, "
              f"{time.process_time() - t:.1f} s CPU)", flush=True)
        yield _MemorySequence(plan.name, frames, r.ground_truth, plan.config.challenges)


def auc(pred: np.ndarray, gt: np.ndarray) -> float:
    return float(sequence_curves(pred, gt, "otb")["success_auc"])


def make(name: str):  # noqa: ANN201
    if name == "kcf":
        p = cv2.TrackerKCF_Params()
        p.detect_thresh = 0.0  # OpenCV's KCF otherwise reports failure and stops updating
        return cv2.TrackerKCF_create(p)
    if name == "csrt":
        return cv2.TrackerCSRT_create()
    raise ValueError(name)


def run(seq: Sequence | _MemorySequence, name: str, max_frames: int,
        scale: float) -> tuple[np.ndarray, float]:
    n = min(len(seq), max_frames)
    gt = seq.ground_truth[:n]
    out = np.tile(gt[0], (n, 1))
    if name == "constant":
        return out, 0.0
    trk = make(name)
    spent = 0.0
    for i in range(n):
        img = seq.read(i) if hasattr(seq, "read") else cv2.imread(str(seq.frames[i]))
        if scale != 1.0 and not getattr(seq, "prescaled", False):
            img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        t = time.perf_counter()
        if i == 0:
            b = (gt[0] - [1, 1, 0, 0]) * scale
            trk.init(img, tuple(int(round(v)) for v in b))
        else:
            ok, b = trk.update(img)
            if ok:
                out[i] = np.asarray(b, float) / scale + [1, 1, 0, 0]
            else:
                out[i] = out[i - 1]
        spent += time.perf_counter() - t
    return out, spent / max(1, n - 1)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("preset")
    ap.add_argument("--split", default="test")
    ap.add_argument("--max-frames", type=int, default=10**9)
    ap.add_argument("--sequences", default="")
    ap.add_argument("--scale", type=float, default=0.5)
    ap.add_argument("--in-memory", action="store_true")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    wanted = [s for s in args.sequences.split(",") if s]
    if args.in_memory:
        ds = _in_memory(args.preset, args.split, wanted, args.scale)
    else:
        ds = load_generated(ensure_preset(args.preset)).select(names=wanted or None,
                                                               split=args.split)
    names = ("constant", "kcf", "csrt")
    per: dict[str, list[float]] = {k: [] for k in names}
    weights = []
    print(f"{'sequence':28s} {'frames':>6s} " + " ".join(f"{k:>9s}" for k in names)
          + "  attributes")
    for seq in ds:
        row = []
        n = min(len(seq), args.max_frames)
        for k in names:
            pred, _ = run(seq, k, args.max_frames, args.scale)
            a = auc(pred, seq.ground_truth[:n])
            per[k].append(a)
            row.append(a)
        weights.append(n)
        print(f"{seq.name:28s} {n:6d} " + " ".join(f"{a:9.3f}" for a in row)
              + "  " + ",".join(seq.attributes), flush=True)
    w = np.asarray(weights, float)
    print(f"{'mean over sequences':28s} {int(w.sum()):6d} "
          + " ".join(f"{np.mean(per[k]):9.3f}" for k in names))
    print(f"{'frame-weighted':28s} {'':6s} "
          + " ".join(f"{np.average(per[k], weights=w):9.3f}" for k in names))


if __name__ == "__main__":
    main()
