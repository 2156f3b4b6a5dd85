"""SiamFC-3s tracking (Bertinetto, Valmadre, Henriques, Vedaldi, Torr, ECCV-W 2016).

As in the authors' code, with our network (:mod:`stt_siamfc.network`):

* init: the exemplar is the square of side z = sqrt((w + p)(h + p)), p = context (w + h),
  around the target, resampled to 127 px (cropped ``exemplar_margin`` cells wider, see the
  network); its embedding is the kernel, fixed for the whole sequence (no model update).
* each frame: ``num_scales`` search squares of side x = z 255 / 127 times scale_step^i,
  i = -1, 0, 1, around the last position, resampled to 255 px; the kernel is correlated with
  each; the score maps are upsampled ``response_up`` x by bicubic interpolation; the non-unit
  scales' maps are multiplied by ``scale_penalty``; the scale with the highest peak wins; its
  map is shifted to a minimum of 0, normalised to sum 1 and blended with a normalised cosine
  (Hann) window, ``(1 - window_influence) r + window_influence hann``; the argmax cell is
  mapped back to a displacement in the frame (score cell -> search pixels via the network's
  geometry -> frame pixels via x / 255); the size moves by a damped factor
  ``(1 - scale_lr) + scale_lr scale_step^i`` and x is kept within [min_scale, max_scale] of its
  first value.
* confidence: sigmoid of the (trained or default) logit a c + b at the chosen cell of the
  chosen scale, c the correlation normalised by the kernel's energy.

Deviations from the authors' code: the search squares are read by ``stt_dsst``'s anti-aliased
sub-pixel Sampler (a pyramid level when shrinking by 2x or more; the authors crop whole pixels
and resize), then the part outside the frame is painted with the frame's mean colour (the
authors pad with it); the scale penalty multiplies the correlation before the bias, so the
bias never changes which scale wins. Everything is float32; the runner's torch thread count is
used as set. ``backbone_runtime`` picks what runs the frozen backbone (stt_backbones.runtime):
torch by default, or ONNX Runtime (faster, features equal to torch's up to float rounding).
"""

from __future__ import annotations

import cv2
import numpy as np
import torch
from stt_backbones.runtime import frozen_runner
from stt_dsst.dsst import frame_sampler
from stt_dsst.features import RegionSampler, Sampler, hann

from stt_bench.contract import Tracker, initial_box
from stt_siamfc.config import SiamFCParams
from stt_siamfc.weights import build_network

__all__ = ["SiamFCTracker", "crop_square"]


def crop_square(frames: Sampler | RegionSampler, image_wh: tuple[int, int], centre: np.ndarray,
                side: float, out: int, fill: np.ndarray | None) -> np.ndarray:
    """The ``side``-pixel square around ``centre`` resampled to ``out`` x ``out`` (uint8 RGB).

    Outside the frame, ``fill`` (a colour) replaces the Sampler's replicated border: output
    pixel j samples frame x = cx - side / 2 + (j + 0.5) side / out, so the outside part is whole
    rows and columns.
    """
    cx, cy = float(centre[0]), float(centre[1])
    patch = frames.sample(cx, cy, side, side, out, out)
    if fill is not None:
        coords = (np.arange(out) + 0.5) * (side / out) - side / 2.0
        xs, ys = cx + coords, cy + coords
        w, h = image_wh
        out_x = (xs < 0) | (xs >= w)
        out_y = (ys < 0) | (ys >= h)
        if out_x.any() or out_y.any():
            patch[:, out_x] = fill
            patch[out_y] = fill
    return patch


class SiamFCTracker(Tracker):
    """SiamFC-3s (Bertinetto et al. 2016) on frozen ImageNet MobileNetV2 features."""

    name = "siamfc"
    Params = SiamFCParams

    def __init__(self, params: SiamFCParams | None = None, seed: int = 0) -> None:
        super().__init__(params, seed)
        p: SiamFCParams = self.params
        self.net = build_network(p)
        # the backbone is exported / its session opened here, not on the first frame
        self.backbone = frozen_runner(self.net.backbone, p.backbone_runtime,
                                      channels_last=p.channels_last,
                                      name=f"siamfc-{p.backbone_id}")
        n = p.num_scales
        self.scale_factors = p.scale_step ** (np.arange(n, dtype=np.float64) - n // 2)
        self.penalty = np.full(n, p.scale_penalty, dtype=np.float32)
        self.penalty[n // 2] = 1.0
        up = p.response_up * self.net.score_size
        window = np.outer(hann(up), hann(up))
        self.window = (window / window.sum()).astype(np.float32)
        self.up_size = up

    # --- helpers ---------------------------------------------------------------------------

    def _tensor(self, crops: list[np.ndarray]) -> torch.Tensor:
        x = torch.from_numpy(np.stack(crops)).permute(0, 3, 1, 2).float()
        if self.params.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        return x

    def _crop(self, frames: Sampler | RegionSampler, side: float, out: int) -> np.ndarray:
        return crop_square(frames, self.image_wh, self.center, side, out, self.fill)

    # --- the Tracker contract --------------------------------------------------------------

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        p, net = self.params, self.net
        box = initial_box(box, self.name)
        frames = frame_sampler(image, colour=True)
        self.image_wh = (int(image.shape[1]), int(image.shape[0]))
        self.fill = image.reshape(-1, 3).mean(axis=0).round().astype(np.uint8) \
            if p.mean_border else None
        self.center = box[:2] + box[2:] / 2.0
        self.target_sz = box[2:].copy()
        pad = p.context * float(self.target_sz.sum())
        self.z_sz = float(np.sqrt(np.prod(self.target_sz + pad)))
        self.x_sz = self.z_sz * p.instance_size / p.exemplar_size
        self.x_range = (p.min_scale * self.x_sz, p.max_scale * self.x_sz)
        side = self.z_sz * net.exemplar_crop / p.exemplar_size
        z = self._tensor([self._crop(frames, side, net.exemplar_crop)])
        with torch.no_grad():
            self.kernel = net.kernel(self.backbone(z))

    def update(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        p, net = self.params, self.net
        sides = self.x_sz * self.scale_factors
        # the pyramid over the search squares' part of the frame only: a 1080p frame's
        # pyrDown was ~5 ms of the frame, for the same samples
        largest = float(sides.max())
        region = (float(self.center[0]), float(self.center[1]), largest / 2.0, largest / 2.0,
                  largest / p.instance_size)
        frames = frame_sampler(image, colour=True, region=region)
        self.image_wh = (int(image.shape[1]), int(image.shape[0]))
        x = self._tensor([self._crop(frames, s, p.instance_size) for s in sides])
        with torch.no_grad():
            corr = net.correlation(self.kernel, self.backbone(x))
            scale = float(net.score_scale)
            bias = float(net.score_bias)
        up = self.up_size
        maps = np.stack([cv2.resize(m, (up, up), interpolation=cv2.INTER_CUBIC)
                         for m in (corr.numpy() * np.float32(scale))])
        peaks = maps.reshape(len(maps), -1).max(axis=1) * self.penalty
        best = int(np.argmax(peaks))
        response = maps[best] - maps[best].min()
        response /= response.sum() + np.float32(1e-16)
        response = (1.0 - p.window_influence) * response + p.window_influence * self.window
        iy, ix = np.unravel_index(int(np.argmax(response)), response.shape)
        logit = float(maps[best, iy, ix]) + bias
        # upsampled pixel u sits at score cell (u + 0.5) / up - 0.5 (cv2.resize's centres)
        cells = (np.array([ix, iy], dtype=np.float64) + 0.5) / p.response_up - 0.5
        disp = net.displacement(cells) * sides[best] / p.instance_size
        self.center = self.center + disp
        factor = (1.0 - p.scale_lr) + p.scale_lr * self.scale_factors[best]
        lo, hi = self.x_range
        factor = float(np.clip(self.x_sz * factor, lo, hi)) / self.x_sz
        self.x_sz *= factor
        self.z_sz *= factor
        self.target_sz = self.target_sz * factor
        box = np.concatenate([self.center - self.target_sz / 2.0, self.target_sz])
        confidence = float(1.0 / (1.0 + np.exp(-np.clip(logit, -50.0, 50.0))))
        return box.astype(np.float64), confidence
