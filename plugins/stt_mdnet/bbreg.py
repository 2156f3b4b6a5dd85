"""Bounding-box regression: dual-form ridge with intercept on RoI features (spec section 8)."""

from __future__ import annotations

import numpy as np
import torch

from stt_mdnet.sampling import iou_one

__all__ = ["BBoxRegressor"]


class BBoxRegressor:
    """Ridge(alpha) from 4608-d features to centre-form deltas, RT-MDNet's revert rule."""

    def __init__(self, alpha: float = 1000.0, overlap: tuple[float, float] = (0.6, 1.0),
                 scale_range: tuple[float, float] = (1.0, 2.0)) -> None:
        self.alpha = alpha
        self.overlap = overlap
        self.scale_range = scale_range
        self.weight: torch.Tensor | None = None
        self.bias: torch.Tensor | None = None

    def fit(self, feats: torch.Tensor, boxes: np.ndarray, gt: np.ndarray) -> None:
        """Fit on (n, d) features of sample ``boxes`` (n, 4) around the ground truth ``gt``."""
        r = iou_one(boxes, gt)
        ratio = boxes[:, 2] * boxes[:, 3] / (gt[2] * gt[3])
        keep = ((r >= self.overlap[0]) & (r <= self.overlap[1])
                & (ratio >= self.scale_range[0]) & (ratio <= self.scale_range[1]))
        if keep.sum() < 2:
            self.weight = None
            return
        x = feats[torch.as_tensor(np.flatnonzero(keep))].double()
        y = torch.as_tensor(self._targets(boxes[keep], gt))
        xm, ym = x.mean(0), y.mean(0)
        xc, yc = x - xm, y - ym
        # dual form: n < d, so solve the n x n system (X X^T + alpha I) A = Y
        gram = xc @ xc.t()
        gram.diagonal().add_(self.alpha)
        a = torch.linalg.solve(gram, yc)
        w = xc.t() @ a
        self.weight = w.float()
        self.bias = (ym - xm @ w).float()

    @staticmethod
    def _targets(boxes: np.ndarray, gt: np.ndarray) -> np.ndarray:
        sc = boxes[:, :2] + boxes[:, 2:] / 2
        gc = gt[:2] + gt[2:] / 2
        d_xy = (gc[None] - sc) / boxes[:, 2:]
        d_wh = np.log(gt[None, 2:] / boxes[:, 2:])
        return np.concatenate([d_xy, d_wh], axis=1)

    def predict(self, feats: torch.Tensor, boxes: np.ndarray,
                img_wh: tuple[int, int]) -> np.ndarray:
        """Regressed boxes (n, 4); boxes that move too far revert to the input (RT rule)."""
        if self.weight is None:
            return boxes.copy()
        d = (feats.float() @ self.weight + self.bias).double().numpy()
        c = boxes[:, :2] + boxes[:, 2:] / 2 + d[:, :2] * boxes[:, 2:]
        wh = boxes[:, 2:] * np.exp(d[:, 2:])
        out = np.concatenate([c - wh / 2, wh], axis=1)
        r = np.array([iou_one(out[i:i + 1], boxes[i])[0] for i in range(len(boxes))])
        ratio = boxes[:, 2] * boxes[:, 3] / np.maximum(out[:, 2] * out[:, 3], 1e-12)
        bad = ((r < self.overlap[0]) | (ratio < self.scale_range[0])
               | (ratio > self.scale_range[1]))
        out[bad] = boxes[bad]
        out[:, :2] = np.maximum(out[:, :2], 0)
        out[:, 2] = np.minimum(out[:, 2], img_wh[0] - boxes[:, 0])
        out[:, 3] = np.minimum(out[:, 3], img_wh[1] - boxes[:, 1])
        return out
