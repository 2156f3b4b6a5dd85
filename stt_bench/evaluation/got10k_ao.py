"""GOT-10k's protocol: average overlap (AO) and success rates (SR at 0.5 and 0.75).

The rules are those of GOT-10k's own toolkit (got10k-toolkit's ``ExperimentGOT10k``, the
evaluation server's): frame 1 (the initial box) is not scored; frames whose ``cover.label``
is 0 (target absent) are left out; both boxes are clipped to the image (``meta_info.ini``'s
resolution) before the IoU ``inter / (union + eps)``; every scored frame of every sequence
and every repetition is pooled, so AO is a mean over frames, not over sequences. The
``absent="keep"`` variant scores the absent frames too (what an OTB-style experiment does).
One difference, by choice: a NaN box scores IoU 0 (got10k's mean would turn NaN).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from stt_bench.datasets.base import Dataset

__all__ = ["AO_THRESHOLDS", "AOScores", "ao_iou", "evaluate_ao"]

AO_THRESHOLDS = np.linspace(0, 1, 101)


@dataclass
class AOScores:
    """One tracker's GOT-10k scores: pooled over frames, and per sequence."""

    ao: float
    sr50: float
    sr75: float
    success_curve: np.ndarray  # 101 thresholds, IoU > t
    n_frames: int
    sequences: dict[str, dict[str, float]] = field(default_factory=dict)


def _clip(boxes: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Boxes clipped to a ``size`` (width, height) image, in got10k's order: corner, then
    width and height against what is left of the image."""
    w, h = float(size[0]), float(size[1])
    out = boxes.copy()
    out[:, 0] = np.clip(out[:, 0], 0, w)
    out[:, 1] = np.clip(out[:, 1], 0, h)
    out[:, 2] = np.clip(out[:, 2], 0, w - out[:, 0])
    out[:, 3] = np.clip(out[:, 3], 0, h - out[:, 1])
    return out


def ao_iou(pred: np.ndarray, gt: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
    """Per-frame IoU as GOT-10k scores it (clipped boxes, continuous, union + eps)."""
    a = np.asarray(pred, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(gt, dtype=np.float64).reshape(-1, 4)
    if size is not None:
        a, b = _clip(a, size), _clip(b, size)
    iw = np.maximum(np.minimum(a[:, 0] + a[:, 2], b[:, 0] + b[:, 2])
                    - np.maximum(a[:, 0], b[:, 0]), 0)
    ih = np.maximum(np.minimum(a[:, 1] + a[:, 3], b[:, 1] + b[:, 3])
                    - np.maximum(a[:, 1], b[:, 1]), 0)
    inter = iw * ih
    union = a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter
    with np.errstate(invalid="ignore"):
        iou = np.clip(inter / (union + np.finfo(float).eps), 0.0, 1.0)
    return np.nan_to_num(iou, nan=0.0)


def _summary(ious: np.ndarray) -> tuple[float, float, float, np.ndarray]:
    if not ious.size:
        return np.nan, np.nan, np.nan, np.full(AO_THRESHOLDS.size, np.nan)
    curve = (ious[:, None] > AO_THRESHOLDS[None, :]).mean(axis=0)
    return float(ious.mean()), float((ious > 0.5).mean()), float((ious > 0.75).mean()), curve


def evaluate_ao(dataset: Dataset, boxes: Mapping[str, np.ndarray | Sequence[np.ndarray]], *,
                absent: Literal["drop", "keep"] = "drop") -> AOScores:
    """AO / SR of one tracker: ``boxes[sequence]`` is one N x 4 run or a list of repetitions.

    Sequences without boxes are skipped (the caller says which are missing); a run whose
    length differs from the ground truth is a ValueError, as in got10k-toolkit.
    """
    pooled: list[np.ndarray] = []
    per_seq: dict[str, dict[str, float]] = {}
    for seq in dataset:
        runs = boxes.get(seq.name)
        if runs is None:
            continue
        runs_list = [runs] if isinstance(runs, np.ndarray) and runs.ndim == 2 else list(runs)
        gt = np.asarray(seq.ground_truth, dtype=np.float64)
        keep = np.ones(len(gt), dtype=bool)
        keep[0] = False  # the initial box is given, not tracked
        if absent == "drop" and seq.absent is not None:
            keep &= ~np.asarray(seq.absent, dtype=bool)
        seq_ious = []
        for run in runs_list:
            run = np.asarray(run, dtype=np.float64).reshape(-1, 4)
            if run.shape != gt.shape:
                raise ValueError(f"{seq.name}: {len(run)} result rows for {len(gt)} "
                                 "ground-truth rows; GOT-10k scores whole runs only")
            seq_ious.append(ao_iou(run[keep], gt[keep], seq.image_size))
        ious = np.concatenate(seq_ious) if seq_ious else np.zeros(0)
        ao, sr50, sr75, _ = _summary(ious)
        per_seq[seq.name] = {"ao": ao, "sr50": sr50, "sr75": sr75, "frames": float(ious.size)}
        pooled.append(ious)
    every = np.concatenate(pooled) if pooled else np.zeros(0)
    ao, sr50, sr75, curve = _summary(every)
    return AOScores(ao=ao, sr50=sr50, sr75=sr75, success_curve=curve, n_frames=int(every.size),
                    sequences=per_seq)
