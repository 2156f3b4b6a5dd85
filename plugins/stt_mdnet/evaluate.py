"""Validation helpers for the trainer and benchmarks/bench_mdnet.py.

They run a tracker over in-memory frames without the runner (no result files, no manifest)
but read sequences and score them with the core's loader and evaluator, so a checkpoint's AUC
is the number `stt-bench report` would give for the same boxes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["otb_sequences", "run_frames", "sequence_auc"]


def sequence_auc(pred: np.ndarray, gt: np.ndarray) -> float:
    """Success AUC of one sequence by the core evaluator's OTB rules (frame 1 forced,
    invalid boxes repaired, invalid ground truth counted as a miss)."""
    from stt_bench.contract import sequence_curves

    return float(sequence_curves(pred, gt, "otb")["success_auc"])


def otb_sequences(root: Path, max_frames: int | None = None
                  ) -> list[tuple[str, list[Path], np.ndarray]]:
    """(name, frame files, ground truth) of every sequence under an OTB-layout ``root``,
    read by the core loader (its errors name the file and line), cut to ``max_frames``."""
    from stt_bench.contract import load_otb

    out = []
    for seq in load_otb(root, name=root.name):
        n = min(len(seq), max_frames) if max_frames else len(seq)
        out.append((seq.name, list(seq.frames[:n]), seq.ground_truth[:n]))
    return out


def run_frames(tracker: Any, frames: list[Any], gt0: np.ndarray) -> tuple[np.ndarray, float,
                                                                          float]:
    """Run a tracker over frames (paths, video frames or RGB arrays) in the core's timed loop
    (:func:`stt_bench.contract.track_frames`): boxes, first-frame s, mean later s."""
    from stt_bench.contract import read_rgb, track_frames

    # decoded lazily, outside the timed calls
    images = (f if isinstance(f, np.ndarray) else read_rgb(f) for f in frames)
    out = track_frames(tracker, images, np.asarray(gt0, dtype=np.float64))
    return out.boxes, float(out.times[0]), float(out.times[1:].mean()) if len(out.times) > 1 \
        else 0.0
