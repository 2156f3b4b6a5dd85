"""Validation helpers for the trainer and benchmarks/bench_mdnet.py.

They run a tracker over in-memory frames without the runner (no result files, no manifest)
but read sequences and score them with the core's loader and evaluator, so a checkpoint's AUC
is the number `stt-bench report` would give for the same boxes.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["otb_sequences", "run_frames", "sequence_auc"]


def sequence_auc(pred: np.ndarray, gt: np.ndarray) -> float:
    """Success AUC of one sequence by the core evaluator's OTB rules (frame 1 forced,
    invalid boxes repaired, invalid ground truth counted as a miss)."""
    from stt_bench.evaluation import sequence_curves

    return float(sequence_curves(pred, gt, "otb")["success_auc"])


def otb_sequences(root: Path, max_frames: int | None = None
                  ) -> list[tuple[str, list[Path], np.ndarray]]:
    """(name, frame files, ground truth) of every sequence under an OTB-layout ``root``,
    read by the core loader (its errors name the file and line), cut to ``max_frames``."""
    from stt_bench.datasets.otb import load_otb

    out = []
    for seq in load_otb(root, name=root.name):
        n = min(len(seq), max_frames) if max_frames else len(seq)
        out.append((seq.name, list(seq.frames[:n]), seq.ground_truth[:n]))
    return out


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
