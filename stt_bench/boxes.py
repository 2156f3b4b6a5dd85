"""Box conventions and vectorised box geometry. Boxes are [x, y, w, h], top-left corner."""

from __future__ import annotations

import numpy as np

__all__ = ["as_boxes", "center_error", "centers", "initial_box", "invalid", "iou",
           "polygon_to_box", "valid_box"]


def as_boxes(boxes: np.ndarray | list) -> np.ndarray:
    """An N x 4 float64 array (a single box becomes 1 x 4)."""
    arr = np.asarray(boxes, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"expected boxes of shape (N, 4), got {arr.shape}")
    return arr


def invalid(boxes: np.ndarray) -> np.ndarray:
    """Rows that are no box: a NaN or inf, or w <= 0 or h <= 0 (the OTB repair rule's test)."""
    b = as_boxes(boxes)
    with np.errstate(invalid="ignore"):
        return ~np.isfinite(b).all(axis=1) | (b[:, 2] <= 0) | (b[:, 3] <= 0)


def valid_box(box: object) -> bool:
    """Whether ``box`` is one box: four finite numbers [x, y, w, h] with w > 0 and h > 0.

    The rule of :func:`invalid`, for a single box; anything that is not four numbers (a
    string, None, a ragged list) is no box rather than an error.
    """
    try:
        arr = np.asarray(box, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        return False
    return arr.shape == (4,) and bool(np.isfinite(arr).all() and arr[2] > 0 and arr[3] > 0)


def initial_box(box: np.ndarray | list, tracker: str) -> np.ndarray:
    """The first frame's box as a float64 [x, y, w, h], or a ValueError naming ``tracker``."""
    if not valid_box(box):
        try:
            shown = np.asarray(box, dtype=np.float64).reshape(-1).tolist()
        except (TypeError, ValueError):
            shown = box
        raise ValueError(f"{tracker}: expected an initial box [x, y, w, h] with w, h > 0, "
                         f"got {shown}")
    return np.asarray(box, dtype=np.float64).reshape(-1)


def iou(a: np.ndarray, b: np.ndarray, form: str = "continuous") -> np.ndarray:
    """IoU of paired boxes (N x 4 each): the only IoU code of the project.

    ``form``: "continuous" (0 where the union is empty), or one toolkit's exact arithmetic,
    which the evaluation presets select: "plus_one" (OTB MATLAB ``calcRectInt``: right =
    x + w - 1, side = min(right) - max(left) + 1; algebraically the continuous IoU for boxes
    with w, h > 0, see docs/evaluation.md), "eps" (got10k: union + eps, clipped to [0, 1]),
    "plain" (pysot: clipped to [0, 1]). The toolkit forms give NaN where they would.
    """
    a = as_boxes(a)
    b = as_boxes(b)
    with np.errstate(invalid="ignore", divide="ignore"):
        if form == "plus_one":
            iw = np.minimum(a[:, 0] + a[:, 2] - 1, b[:, 0] + b[:, 2] - 1) \
                - np.maximum(a[:, 0], b[:, 0]) + 1
            ih = np.minimum(a[:, 1] + a[:, 3] - 1, b[:, 1] + b[:, 3] - 1) \
                - np.maximum(a[:, 1], b[:, 1]) + 1
        else:
            iw = np.minimum(a[:, 0] + a[:, 2], b[:, 0] + b[:, 2]) - np.maximum(a[:, 0], b[:, 0])
            ih = np.minimum(a[:, 1] + a[:, 3], b[:, 1] + b[:, 3]) - np.maximum(a[:, 1], b[:, 1])
        inter = np.maximum(iw, 0) * np.maximum(ih, 0)
        union = a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter
        if form == "continuous":
            return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
        if form == "eps":
            return np.clip(inter / (union + np.finfo(float).eps), 0.0, 1.0)
        out = inter / union
        if form == "plain":
            out = np.maximum(np.minimum(1.0, out), 0.0)
        elif form != "plus_one":
            raise ValueError(f"unknown IoU form {form!r}")
        return out


def centers(boxes: np.ndarray) -> np.ndarray:
    """Box centres in the toolkits' own ``x + (w - 1) / 2`` form: the -1/2 cancels in any
    difference, and keeping their arithmetic keeps floating-point ties identical to theirs."""
    b = as_boxes(boxes)
    return b[:, :2] + (b[:, 2:] - 1) / 2


def center_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance between the centres of paired boxes (the only centre-error code)."""
    diff = centers(a) - centers(b)
    with np.errstate(invalid="ignore"):
        return np.sqrt((diff ** 2).sum(axis=1))


def polygon_to_box(points: np.ndarray) -> np.ndarray:
    """Axis-aligned [x, y, w, h] of polygons given as N x 2k corner coordinates."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim == 1:
        pts = pts[None, :]
    xs = pts[:, 0::2]
    ys = pts[:, 1::2]
    x0, y0 = xs.min(axis=1), ys.min(axis=1)
    return np.stack([x0, y0, xs.max(axis=1) - x0, ys.max(axis=1) - y0], axis=1)
