"""RT-MDNet's network (spec section 1.1) and the adaptive RoIAlign (section 2), pure torch.

Two feature extractors feed the same fc4-fc6 head: RT-MDNet's VGG-M conv1-3 (parameter names
of the official ``shared_layers`` checkpoint, ``conv1.0.weight`` ... ``fc5.1.bias``) or frozen
ImageNet MobileNetV2 blocks from :mod:`stt_backbones`. The K domain branches are one
``[K, 2, 512]`` tensor so the instance loss over all domains is one matmul.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["LRN", "MDNet", "SHARED_SHAPES", "VGGM_OFFSET", "roi_align_ada",
           "roi_align_reference"]

#: VGG-M's convolutions are unpadded: conv3 cell i is centred on crop pixel 8 i + 37.
VGGM_OFFSET = 37.0

#: The ten tensors of the official ``shared_layers`` checkpoint and their shapes (spec 9.1).
SHARED_SHAPES: dict[str, tuple[int, ...]] = {
    "conv1.0.weight": (96, 3, 7, 7), "conv1.0.bias": (96,),
    "conv2.0.weight": (256, 96, 5, 5), "conv2.0.bias": (256,),
    "conv3.0.weight": (512, 256, 3, 3), "conv3.0.bias": (512,),
    "fc4.0.weight": (512, 4608), "fc4.0.bias": (512,),
    "fc5.1.weight": (512, 512), "fc5.1.bias": (512,),
}


class LRN(nn.Module):
    """RT-MDNet's within-channel LRN (local_size 1): y = x / (2 + 1e-4 x^2)^0.75."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * torch.pow(x * x * 1e-4 + 2.0, -0.75)


class MDNet(nn.Module):
    """Features (VGG-M conv1-3, or a frozen ``backbone``), fc4-fc5 and ``n_branches`` fc6
    domain branches.

    ``features`` takes RGB 0..255 and does its own normalisation (VGG-M: minus 128). The
    feature map's geometry is ``stride`` and ``offset``: cell i is centred on crop pixel
    ``offset + stride * i``; fc4 takes the ``in_dim = channels * 9`` pooled RoI features.
    """

    def __init__(self, n_branches: int = 1, backbone: nn.Module | None = None,
                 width: int = 512) -> None:
        super().__init__()
        if backbone is None and width != 512:
            raise ValueError(f"VGG-M's fc4-fc5 are RT-MDNet's 512 wide, got width={width}")
        if width < 1:
            raise ValueError(f"fc4-fc5 width must be >= 1, got {width}")
        self.width = int(width)
        if backbone is None:
            self.conv1 = nn.Sequential(nn.Conv2d(3, 96, 7, stride=2), nn.ReLU(), LRN(),
                                       nn.MaxPool2d(3, 2))
            self.conv2 = nn.Sequential(nn.Conv2d(96, 256, 5, stride=2), nn.ReLU(), LRN())
            self.conv3 = nn.Sequential(nn.Conv2d(256, 512, 3, stride=1, dilation=3), nn.ReLU())
            self.stride, self.offset, channels = 8, VGGM_OFFSET, 512
        else:
            self.backbone = backbone
            self.stride = int(backbone.stride)
            self.offset = float(backbone.offset)
            channels = int(backbone.channels)
        self.in_dim = channels * 9
        self.fc4 = nn.Sequential(nn.Linear(self.in_dim, width), nn.ReLU())
        self.fc5 = nn.Sequential(nn.Dropout(0.5), nn.Linear(width, width), nn.ReLU())
        self.branch_dropout = nn.Dropout(0.5)
        self.branch_weight = nn.Parameter(torch.empty(n_branches, 2, width))
        self.branch_bias = nn.Parameter(torch.empty(n_branches, 2))
        self.reset_branches(n_branches)

    @property
    def is_vggm(self) -> bool:
        return not hasattr(self, "backbone")

    def reset_branches(self, n_branches: int, generator: torch.Generator | None = None) -> None:
        """Fresh fc6 branches with nn.Linear's default init (RT leaves fc6 at the default)."""
        bound = 1.0 / math.sqrt(self.width)
        w = torch.empty(n_branches, 2, self.width).uniform_(-bound, bound, generator=generator)
        b = torch.empty(n_branches, 2).uniform_(-bound, bound, generator=generator)
        self.branch_weight = nn.Parameter(w)
        self.branch_bias = nn.Parameter(b)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """The feature map of RGB 0..255 crops (N, 3, H, W)."""
        if self.is_vggm:
            return self.conv3(self.conv2(self.conv1(x - 128.0)))
        return self.backbone(x)

    def conv_modules(self) -> list[nn.Module]:
        """The feature layers (VGG-M conv1-3 or the backbone)."""
        return [self.conv1, self.conv2, self.conv3] if self.is_vggm else [self.backbone]

    def fc(self, roi_feats: torch.Tensor, branch: int = 0) -> torch.Tensor:
        """fc4 -> fc6 of one branch: (N, in_dim) -> (N, 2) raw logits."""
        h = self.fc5(self.fc4(roi_feats))
        h = self.branch_dropout(h)
        return h @ self.branch_weight[branch].t() + self.branch_bias[branch]

    def fc_all_branches(self, roi_feats: torch.Tensor) -> torch.Tensor:
        """fc4 -> fc6 of every branch at once: (N, in_dim) -> (N, K, 2) (one dropout mask)."""
        h = self.branch_dropout(self.fc5(self.fc4(roi_feats)))
        return torch.einsum("nd,kcd->nkc", h, self.branch_weight) + self.branch_bias

    def shared_shapes(self) -> dict[str, tuple[int, ...]]:
        """Names and shapes of the tensors a weights file holds: the ten official
        ``shared_layers`` ones for VGG-M; fc4-fc5 only on a frozen backbone (its weights come
        from their own package)."""
        if self.is_vggm:
            return dict(SHARED_SHAPES)
        w = self.width
        return {"fc4.0.weight": (w, self.in_dim), "fc4.0.bias": (w,),
                "fc5.1.weight": (w, w), "fc5.1.bias": (w,)}

    def shared_state(self) -> dict[str, torch.Tensor]:
        """The tensors of :meth:`shared_shapes`."""
        state = self.state_dict()
        return {k: state[k] for k in self.shared_shapes()}


def _roi_taps(rois: torch.Tensor, height: int, width: int, scale: float, aligned: int,
              adaptive: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """Flat tap indices (R*a*a, 4) into an H*W map and their weights (spec section 2).

    In float32 numpy, not torch: the same IEEE operations in the same order, so the same
    bits. The RoI axis is kept last until the final copy, so every elementwise loop runs
    over R values; ~40 small torch ops (or numpy ones broadcasting over axes of 2) took
    1.65 ms a call on the frame path, this 0.47 ms (lap-grasper-01's calls, interleaved).
    """
    f32 = np.float32
    r = rois.detach().to(torch.float32).cpu().numpy()
    sx, sy, ex, ey = (r[:, i] * f32(scale) for i in range(4))
    rw = np.maximum(ex - sx + f32(1.0), f32(0.0))
    rh = np.maximum(ey - sy + f32(1.0), f32(0.0))
    bw, bh = rw / f32(aligned), rh / f32(aligned)
    if adaptive:
        # round half away from zero (bin sizes are >= 0), at least 1
        stride_w = np.maximum(np.floor(bw + f32(0.5)), f32(1.0))
        stride_h = np.maximum(np.floor(bh + f32(0.5)), f32(1.0))
    else:
        stride_w = np.ones_like(bw)
        stride_h = np.ones_like(bh)
    steps = np.arange(aligned, dtype=f32)[:, None]
    hs = sy + steps * bh  # (a, R): bin top-left corners
    ws = sx + steps * bw

    def axis(p: np.ndarray, stride: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
        base = np.minimum(np.floor(p), f32(size - 2))
        taps = np.stack([base, base + stride])  # (2, a, R)
        weight = f32(1.0) - np.abs(p - taps) / stride
        inside = (taps >= 0) & (taps <= size - 1) & ((p >= 0) & (p < size))
        weight = np.where(inside, weight, f32(0.0))
        return np.clip(taps, 0, size - 1).astype(np.int64), weight

    ty, wy = axis(hs, stride_h, height)
    tx, wx = axis(ws, stride_w, width)
    # (2, 2, ph, pw, R) -> (R, ph, pw, 2, 2): flat index and product weight; the output of a
    # point is 0 when its row or column is outside (wy or wx is then 0 for both taps)
    index = (ty * width)[:, None, :, None] + tx[None, :, None, :]
    weight = wy[:, None, :, None] * wx[None, :, None, :]
    n = r.shape[0] * aligned * aligned
    return (torch.from_numpy(index.transpose(4, 2, 3, 0, 1).reshape(n, 4)).to(rois.device),
            torch.from_numpy(weight.transpose(4, 2, 3, 0, 1).reshape(n, 4)).to(rois.device))


def roi_align_ada(feat: torch.Tensor, rois: torch.Tensor, scale: float = 1.0 / 8,
                  aligned: int = 7, adaptive: bool = True,
                  batch_index: torch.Tensor | None = None) -> torch.Tensor:
    """Adaptive RoIAlign to ``aligned`` x ``aligned``, MaxPool 3/2, flattened (c, y, x).

    ``feat`` is (B, C, H, W) or one map (C, H, W); ``rois`` (R, 4) are [x1, y1, x2, y2] in
    crop pixels of map ``batch_index[r]`` (default 0). Returns (R, C * 9) for aligned = 7.
    All RoIs go through one fused gather-and-sum (``embedding_bag`` with per-tap weights),
    which is differentiable w.r.t. ``feat``.
    """
    if feat.dim() == 3:
        feat = feat[None]
    n_maps, channels, height, width = feat.shape
    n_rois = rois.shape[0]
    if n_rois == 0:
        pooled = (aligned - 3) // 2 + 1
        return feat.new_zeros((0, channels * pooled * pooled))
    index, weight = _roi_taps(rois, height, width, scale, aligned, adaptive)
    if batch_index is not None:
        offsets = (batch_index.long() * (height * width)).repeat_interleave(aligned * aligned)
        index = index + offsets[:, None]
    elif n_maps != 1:
        raise ValueError(f"roi_align_ada: {n_maps} maps need a batch_index per RoI")
    # (B*H*W, C) rows: each tap is one contiguous channel vector. From an NCHW map (ONNX
    # Runtime's output) the permuted view is strided, and embedding_bag's strided kernel
    # took 6.6 ms for 256 RoIs on one thread against 0.9 ms on the copy (a 64 x 20 x 32 map:
    # ~10 us); the two kernels round differently, by up to an ulp.
    table = feat.permute(0, 2, 3, 1).reshape(n_maps * height * width, channels)
    table = table.to(torch.float32).contiguous()
    points = F.embedding_bag(index, table, per_sample_weights=weight.to(table.dtype),
                             mode="sum")  # (R*a*a, C)
    grid = points.view(n_rois, aligned, aligned, channels).permute(0, 3, 1, 2)
    pooled = F.max_pool2d(grid, 3, 2)  # channels-last strides: the fast path on CPU
    return pooled.reshape(n_rois, -1)


def roi_align_reference(feat: torch.Tensor, rois: torch.Tensor, scale: float = 1.0 / 8,
                        aligned: int = 7) -> torch.Tensor:
    """Direct per-RoI, per-bin transcription of spec section 2 (slow; for tests)."""
    if feat.dim() == 4:
        feat = feat[0]
    channels, height, width = feat.shape
    out = torch.zeros(rois.shape[0], channels, aligned, aligned, dtype=torch.float64)
    f = feat.double()
    for i, (x1, y1, x2, y2) in enumerate(rois.double().tolist()):
        sx, sy, ex, ey = x1 * scale, y1 * scale, x2 * scale, y2 * scale
        rw, rh = max(ex - sx + 1, 0.0), max(ey - sy + 1, 0.0)
        bw, bh = rw / aligned, rh / aligned
        stw, sth = max(1, math.floor(bw + 0.5)), max(1, math.floor(bh + 0.5))
        for ph in range(aligned):
            for pw in range(aligned):
                h, w = sy + ph * bh, sx + pw * bw
                if h < 0 or h >= height or w < 0 or w >= width:
                    continue
                h0, w0 = min(math.floor(h), height - 2), min(math.floor(w), width - 2)
                acc = torch.zeros(channels, dtype=torch.float64)
                for th in (h0, h0 + sth):
                    for tw in (w0, w0 + stw):
                        if 0 <= th < height and 0 <= tw < width:
                            acc += f[:, th, tw] * (1 - abs(h - th) / sth) * (1 - abs(w - tw) / stw)
                out[i, :, ph, pw] = acc
    return F.max_pool2d(out, 3, 2).reshape(rois.shape[0], -1)
