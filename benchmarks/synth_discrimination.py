"""Does a synthetic preset discriminate trackers? Success AUC of constant-box, KCF and CSRT.

    python benchmarks/synth_discrimination.py stt-synth [--split test] [--max-frames N]
        [--sequences a,b] [--scale 0.5]

Frame 1 is the ground truth (OTB one-pass); AUC = mean over 21 IoU thresholds 0, 0.05 .. 1 of
the fraction of frames with IoU > t. ``--scale`` runs the OpenCV trackers on downscaled frames
(boxes mapped back), as a real-time runner would at 1920x1080.
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from stt_bench.boxes import iou
from stt_bench.datasets.base import Sequence
from stt_bench.datasets.synthetic.cache import ensure_preset, load_generated


def auc(pred: np.ndarray, gt: np.ndarray) -> float:
    ov = iou(pred, gt)
    return float(np.mean([(ov > t).mean() for t in np.linspace(0, 1, 21)]))


def make(name: str):  # noqa: ANN201
    if name == "kcf":
        p = cv2.TrackerKCF_Params()
        p.detect_thresh = 0.0  # OpenCV's KCF otherwise reports failure and stops updating
        return cv2.TrackerKCF_create(p)
    if name == "csrt":
        return cv2.TrackerCSRT_create()
    raise ValueError(name)


def run(seq: Sequence, name: str, max_frames: int, scale: float) -> tuple[np.ndarray, float]:
    n = min(len(seq), max_frames)
    gt = seq.ground_truth[:n]
    out = np.tile(gt[0], (n, 1))
    if name == "constant":
        return out, 0.0
    trk = make(name)
    spent = 0.0
    for i in range(n):
        img = cv2.imread(str(seq.frames[i]))
        if scale != 1.0:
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
    args = ap.parse_args()
    cv2.setNumThreads(1)
    ds = load_generated(ensure_preset(args.preset)).select(
        names=[s for s in args.sequences.split(",") if s] or None, split=args.split)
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
