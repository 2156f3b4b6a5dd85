"""Small self-contained OPE helpers for validation inside the plugin (trainer, benchmark).

The project's own evaluation lives in stt_bench; this exists so training can score checkpoints
against the random-conv control without depending on the runner.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["load_otb_dir", "run_frames", "success_auc"]


def success_auc(pred: np.ndarray, gt: np.ndarray) -> float:
    """OTB success AUC: mean over thresholds 0, 0.05, ..., 1 of the fraction IoU > t."""
    from stt_bench.boxes import iou

    valid = np.all(np.isfinite(gt), axis=1)
    r = iou(pred[valid], gt[valid])
    thr = np.linspace(0, 1, 21)
    return float(np.mean([(r > t).mean() for t in thr]))


def load_otb_dir(seq_dir: Path, max_frames: int | None = None) -> tuple[list[Path], np.ndarray]:
    """Frames and ground truth of one OTB-layout folder (comma, tab or space separated)."""
    gt_path = seq_dir / "groundtruth_rect.txt"
    rows = []
    for i, line in enumerate(gt_path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        parts = line.replace(",", " ").replace("\t", " ").split()
        if len(parts) != 4:
            raise ValueError(f"{gt_path}:{i}: expected 4 numbers, got {line!r}")
        rows.append([float(v) for v in parts])
    frames = sorted((seq_dir / "img").glob("*.jpg"))
    n = min(len(frames), len(rows))
    if max_frames:
        n = min(n, max_frames)
    return frames[:n], np.asarray(rows[:n])


def run_frames(tracker: Any, frames: list[Any], gt0: np.ndarray) -> tuple[np.ndarray, float,
                                                                          float]:
    """Run a tracker over frames (paths or RGB arrays): boxes, first-frame s, mean later s."""
    from stt_bench.datasets.base import read_rgb

    def get(f: Any) -> np.ndarray:
        return read_rgb(f) if isinstance(f, Path) else f

    boxes = [np.asarray(gt0, dtype=np.float64)]
    img = get(frames[0])
    t0 = time.perf_counter()
    tracker.init(img, gt0)
    t_init = time.perf_counter() - t0
    t_rest = 0.0
    for f in frames[1:]:
        img = get(f)
        t0 = time.perf_counter()
        out = tracker.update(img)
        t_rest += time.perf_counter() - t0
        box = out[0] if isinstance(out, tuple) else out
        boxes.append(np.asarray(box, dtype=np.float64))
    return np.stack(boxes), t_init, t_rest / max(1, len(frames) - 1)
