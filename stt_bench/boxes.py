"""Box conventions and vectorised box geometry. Boxes are [x, y, w, h], top-left corner."""

from __future__ import annotations

import numpy as np

__all__ = ["as_boxes", "center_error", "initial_box", "iou", "polygon_to_box"]


def as_boxes(boxes: np.ndarray | list) -> np.ndarray:
    """An N x 4 float64 array (a single box becomes 1 x 4)."""
    arr = np.asarray(boxes, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"expected boxes of shape (N, 4), got {arr.shape}")
    return arr


def initial_box(box: np.ndarray | list, tracker: str) -> np.ndarray:
    """The first frame's box as a float64 [x, y, w, h], or a ValueError naming ``tracker``."""
    box = np.asarray(box, dtype=np.float64).reshape(-1)
    if box.shape != (4,) or not np.all(np.isfinite(box)) or box[2] <= 0 or box[3] <= 0:
        raise ValueError(f"{tracker}: expected an initial box [x, y, w, h] with w, h > 0, "
                         f"got {box.tolist()}")
    return box


def iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Continuous IoU of paired boxes (N x 4 each); 0 where the union is empty.

    Equal to the OTB MATLAB "+1 pixel" form for boxes with w, h > 0 (see docs/evaluation.md).
    """
    a = as_boxes(a)
    b = as_boxes(b)
    left = np.maximum(a[:, 0], b[:, 0])
    top = np.maximum(a[:, 1], b[:, 1])
    right = np.minimum(a[:, 0] + a[:, 2], b[:, 0] + b[:, 2])
    bottom = np.minimum(a[:, 1] + a[:, 3], b[:, 1] + b[:, 3])
    inter = np.clip(right - left, 0, None) * np.clip(bottom - top, 0, None)
    union = a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    return out


def center_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance between the centres (x + w/2, y + h/2) of paired boxes."""
    a = as_boxes(a)
    b = as_boxes(b)
    ca = a[:, :2] + a[:, 2:] / 2.0
    cb = b[:, :2] + b[:, 2:] / 2.0
    return np.sqrt(((ca - cb) ** 2).sum(axis=1))


def polygon_to_box(points: np.ndarray) -> np.ndarray:
    """Axis-aligned [x, y, w, h] of polygons given as N x 2k corner coordinates."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim == 1:
        pts = pts[None, :]
    xs = pts[:, 0::2]
    ys = pts[:, 1::2]
    x0, y0 = xs.min(axis=1), ys.min(axis=1)
    return np.stack([x0, y0, xs.max(axis=1) - x0, ys.max(axis=1) - y0], axis=1)
