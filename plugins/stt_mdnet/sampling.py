"""RT-MDNet's sample generator (spec section 4), vectorised numpy, one rng for determinism."""

from __future__ import annotations

import numpy as np

__all__ = ["draw", "gen_samples", "iou_one"]


def iou_one(boxes: np.ndarray, box: np.ndarray) -> np.ndarray:
    """IoU of each of N [x, y, w, h] boxes with one box."""
    x1 = np.maximum(boxes[:, 0], box[0])
    y1 = np.maximum(boxes[:, 1], box[1])
    x2 = np.minimum(boxes[:, 0] + boxes[:, 2], box[0] + box[2])
    y2 = np.minimum(boxes[:, 1] + boxes[:, 3], box[1] + box[3])
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    union = boxes[:, 2] * boxes[:, 3] + box[2] * box[3] - inter
    return inter / np.maximum(union, 1e-12)


def draw(kind: str, box: np.ndarray, n: int, rng: np.random.Generator, img_wh: tuple[int, int],
         trans: float, scale: float, aspect: float | None = None, valid: bool = False,
         min_size: float = 5.0) -> np.ndarray:
    """``n`` boxes around ``box``: kind ``gaussian`` or ``uniform`` (RT SampleGenerator)."""
    w_img, h_img = float(img_wh[0]), float(img_wh[1])
    b = np.asarray(box, dtype=np.float64)
    cx, cy = b[0] + b[2] / 2, b[1] + b[3] / 2
    s = np.tile(np.array([cx, cy, b[2], b[3]]), (n, 1))
    if aspect is not None:
        r = rng.uniform(-1.0, 1.0, n)
        s[:, 2] *= aspect ** r
        s[:, 3] *= aspect ** -r
    mean_wh = b[2:].mean()
    if kind == "gaussian":
        s[:, :2] += trans * mean_wh * np.clip(0.5 * rng.standard_normal((n, 2)), -1, 1)
        s[:, 2:] *= (scale ** np.clip(0.5 * rng.standard_normal(n), -1, 1))[:, None]
    elif kind == "uniform":
        s[:, :2] += trans * mean_wh * rng.uniform(-1.0, 1.0, (n, 2))
        s[:, 2:] *= (scale ** rng.uniform(-1.0, 1.0, n))[:, None]
    else:
        raise ValueError(f"unknown sample kind {kind!r} (expected 'gaussian' or 'uniform')")
    s[:, 2] = np.clip(s[:, 2], min_size, max(min_size, w_img - min_size))
    s[:, 3] = np.clip(s[:, 3], min_size, max(min_size, h_img - min_size))
    if valid:
        s[:, 0] = np.clip(s[:, 0], s[:, 2] / 2, w_img - s[:, 2] / 2 - 1)
        s[:, 1] = np.clip(s[:, 1], s[:, 3] / 2, h_img - s[:, 3] / 2 - 1)
    else:
        s[:, 0] = np.clip(s[:, 0], 0, w_img)
        s[:, 1] = np.clip(s[:, 1], 0, h_img)
    s[:, :2] -= s[:, 2:] / 2
    return s


def gen_samples(kind: str, box: np.ndarray, n: int, rng: np.random.Generator,
                img_wh: tuple[int, int], trans: float, scale: float,
                aspect: float | None = None, overlap: tuple[float, float] | None = None,
                scale_range: tuple[float, float] | None = None, valid: bool = False,
                min_size: float = 5.0) -> np.ndarray:
    """Rejection sampling into an IoU range and/or area-ratio range (may return fewer than n)."""
    if n <= 0:
        return np.zeros((0, 4))
    if overlap is None and scale_range is None:
        return draw(kind, box, n, rng, img_wh, trans, scale, aspect, valid, min_size)
    out: list[np.ndarray] = []
    remain, factor = n, 2
    area = float(box[2] * box[3])
    while remain > 0 and factor < 16:
        s = draw(kind, box, remain * factor, rng, img_wh, trans, scale, aspect, valid, min_size)
        keep = np.ones(len(s), dtype=bool)
        if overlap is not None:
            r = iou_one(s, box)
            keep &= (r >= overlap[0]) & (r <= overlap[1])
        if scale_range is not None:
            ratio = s[:, 2] * s[:, 3] / max(area, 1e-12)
            keep &= (ratio >= scale_range[0]) & (ratio <= scale_range[1])
        s = s[keep][:remain]
        out.append(s)
        remain -= len(s)
        factor *= 2
    return np.concatenate(out, axis=0)
