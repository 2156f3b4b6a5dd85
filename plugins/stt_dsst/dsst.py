"""DSST: Discriminative Scale Space Tracker (Danelljan, Haeger, Khan, Felsberg, BMVC 2014).

Written from the paper. Two independent correlation filters learned online with the closed-form
multi-channel solution (paper eq. 5): numerator A = conj(G) . F per channel, denominator
B = sum_l |F_l|^2, both running averages with learning rate eta; the response to a new sample Z
is IFFT( sum_l conj(A_l) Z_l / (B + lambda) ).

* translation: a 2-D filter on a window (1 + padding) times the target, FHOG (27 orientation
  channels at 1-pixel cells, as in the DSST code) plus grey, times a Hann window; label a
  Gaussian of sigma = sqrt(w h) / 16 (in model pixels).
* scale: a 1-D filter over S = 33 patches of sizes target * step^k, k = -16..16, each resized
  to at most 512 px and described by a flattened 31-channel FHOG at 4-pixel cells, times a 1-D
  Hann window over the scales; label a 1-D Gaussian of sigma 0.25 * sqrt(33) scale steps.

Per frame: locate (translation filter at the previous scale), then scale (at the new
position), then update both filters at the new state. Targets larger than
``translation_model_max_area`` are described on a shrunken grid, which is what makes large
targets cheap; the box is still reported in full-resolution frame coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from stt_bench.contract import Tracker, initial_box
from stt_dsst.features import RegionSampler, Sampler, fhog, gaussian_label, grey_cells, hann, rfft2

__all__ = ["DSSTParams", "DSSTTracker", "as_unit", "frame_sampler"]


def frame_sampler(image: np.ndarray, colour: bool,
                  region: tuple[float, float, float, float, float] | None = None
                  ) -> Sampler | RegionSampler:
    """A Sampler over the RGB uint8 frame, or over its grey version (converted once).

    ``region`` = (cx, cy, half_w, half_h, shrink): only samples within that box, shrunk by
    at most ``shrink``, will be read, so the pyramid is built over that part of the frame only
    (RegionSampler: the same samples)."""
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected an H x W x 3 RGB image, got shape {image.shape}")
    if not colour:
        image = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
    return Sampler(image) if region is None else RegionSampler(image, *region)


def as_unit(patch: np.ndarray) -> np.ndarray:
    """A sampled uint8 patch (or batch) as float32 in [0, 1]."""
    return patch.astype(np.float32) * np.float32(1.0 / 255.0)


def _peak(response: np.ndarray, subpixel: bool) -> tuple[float, float, float]:
    """(row, col, value) of the maximum of a 2-D response, optionally refined by a parabola
    through the peak and its (circular) neighbours along each axis."""
    h, w = response.shape
    iy, ix = np.unravel_index(int(np.argmax(response)), response.shape)
    value = float(response[iy, ix])
    dy = dx = 0.0
    if subpixel:
        for axis, (i, n) in enumerate(((iy, h), (ix, w))):
            if n < 3:
                continue
            if axis == 0:
                a, c = response[(i - 1) % n, ix], response[(i + 1) % n, ix]
            else:
                a, c = response[iy, (i - 1) % n], response[iy, (i + 1) % n]
            denom = a - 2.0 * value + c
            off = 0.5 * (a - c) / denom if denom < 0 else 0.0
            off = float(np.clip(off, -0.5, 0.5))
            if axis == 0:
                dy = off
            else:
                dx = off
    return iy + dy, ix + dx, value


@dataclass(frozen=True)
class DSSTParams:
    """DSST settings; defaults are the paper's (BMVC 2014, section 4)."""

    learning_rate: float = 0.025  # eta, both filters
    lambda_: float = 0.01  # regularisation
    padding: float = 1.0  # translation window = (1 + padding) x target
    output_sigma_factor: float = 1.0 / 16.0  # translation label sigma / sqrt(w h)
    number_of_scales: int = 33
    scale_step: float = 1.02
    scale_sigma_factor: float = 0.25  # scale label sigma = this * sqrt(33) scale steps
    scale_model_max_area: float = 512.0  # scale patches are resized to at most this area
    scale_cell_size: int = 4  # FHOG cell of the scale descriptor
    #: Targets larger than this (pixels) are tracked on a proportionally shrunken grid.
    translation_model_max_area: float = 2500.0
    cell_size: int = 1  # FHOG cell of the translation features (DSST uses 1)
    subpixel: bool = True  # parabolic refinement of the translation peak
    #: HOG from the strongest of the R, G, B gradients (the reference code's FHOG on colour
    #: patches); False: HOG of the grey image.
    colour_hog: bool = True

    def __post_init__(self) -> None:
        problems = []
        if not 0.0 < self.learning_rate <= 1.0:
            problems.append("learning_rate must be in (0, 1]")
        if self.lambda_ <= 0.0:
            problems.append("lambda_ must be > 0")
        if self.padding < 0.0:
            problems.append("padding must be >= 0")
        if self.number_of_scales < 1:
            problems.append("number_of_scales must be >= 1")
        if self.scale_step <= 1.0:
            problems.append("scale_step must be > 1")
        if self.cell_size < 1 or self.scale_cell_size < 1:
            problems.append("cell sizes must be >= 1")
        if self.translation_model_max_area < 16 or self.scale_model_max_area < 16:
            problems.append("model max areas must be >= 16 pixels")
        if problems:
            raise ValueError("; ".join(problems))


class DSSTTracker(Tracker):
    """DSST (Danelljan et al., BMVC 2014): separate translation and scale correlation filters."""

    name = "dsst"
    Params = DSSTParams

    def __init__(self, params: Any | None = None, seed: int = 0) -> None:
        super().__init__(params, seed)
        self.pos = np.zeros(2)  # (cx, cy) in frame pixels
        self.scale = 1.0  # current size / initial size

    # --- set-up -------------------------------------------------------------------------

    def _translation_window(self, box: np.ndarray) -> tuple[int, int, float]:
        """Target size, model resize and the translation window (cells, pixels) for ``box``;
        returns (wc, hc, target area). Shared by DSST and fDSST."""
        p = self.params
        self.base_sz = box[2:4].astype(np.float64)  # (w, h) at init, frame pixels
        area = float(np.prod(self.base_sz))
        # model pixels per frame pixel at scale 1: shrink large targets
        self.resize = min(1.0, float(np.sqrt(p.translation_model_max_area / area)))
        c = p.cell_size
        model = np.floor(self.base_sz * (1.0 + p.padding) * self.resize)
        # Whole cells, at least 2 per side, rounded up to a size with only small prime
        # factors: the DFT of 93 x 108 (31 is prime) was 3x slower than that of 96 x 108.
        self.window_cells = np.array([cv2.getOptimalDFTSize(int(v)) for v in
                                      np.maximum(np.floor(model / c), 2)])  # (wc, hc)
        self.window_px = self.window_cells * c  # (w, h) model pixels
        wc, hc = (int(v) for v in self.window_cells)
        return wc, hc, area

    def _setup(self, image_shape: tuple[int, ...], box: np.ndarray) -> None:
        p = self.params
        c = p.cell_size
        wc, hc, area = self._translation_window(box)
        self.cos_window = np.outer(hann(hc), hann(wc))
        sigma = np.sqrt(area) * self.resize * p.output_sigma_factor / c
        self.yf = np.fft.rfft2(gaussian_label((hc, wc), sigma)).astype(np.complex64)

        # Scale filter
        n = p.number_of_scales
        steps = np.arange(n) - n // 2
        self.scale_factors = p.scale_step ** steps.astype(np.float64)
        scale_sigma = p.scale_sigma_factor * n / np.sqrt(33.0)
        self.ysf = np.fft.fft(np.exp(-0.5 * steps**2 / scale_sigma**2))
        self.scale_window = hann(n)[:, None] if n > 2 else np.ones((n, 1), np.float32)
        factor = min(1.0, float(np.sqrt(p.scale_model_max_area / area)))
        min_side = 2 * p.scale_cell_size  # 2 cells per side at least
        self.scale_model = np.maximum(np.floor(self.base_sz * factor), min_side).astype(int)

        # Scale range: the window may not shrink below 5 pixels nor outgrow the frame.
        ih, iw = image_shape[:2]
        log_step = np.log(p.scale_step)
        window_frame = self.base_sz * (1.0 + p.padding)
        self.min_scale = p.scale_step ** np.ceil(np.log(np.max(5.0 / window_frame)) / log_step)
        self.max_scale = p.scale_step ** np.floor(
            np.log(np.min(np.array([iw, ih]) / self.base_sz)) / log_step)
        self.max_scale = max(self.max_scale, 1.0)

    # --- features -----------------------------------------------------------------------

    def _translation_sample(self, frames: Sampler, pos: np.ndarray, scale: float
                            ) -> np.ndarray:
        """Half-spectrum FFT (C x hc x wc//2+1) of the windowed translation features."""
        c = self.params.cell_size
        region = self.window_px / self.resize * scale  # frame pixels
        w, h = (int(v) for v in self.window_px)
        colour = self.params.colour_hog
        patch = as_unit(frames.sample(pos[0], pos[1], region[0], region[1], w, h))
        feats = np.concatenate([fhog(patch, c, texture=False, colour=colour)[0],
                                grey_cells(patch, c, colour=colour)[0]])
        feats *= self.cos_window
        return rfft2(feats)

    def _scale_sample(self, frames: Sampler, pos: np.ndarray, scale: float) -> np.ndarray:
        """FFT over scales (S x D) of the windowed, flattened scale descriptors."""
        w, h = (int(v) for v in self.scale_model)
        sizes = self.base_sz[None, :] * (scale * self.scale_factors)[:, None]
        patches = as_unit(np.stack([frames.sample(pos[0], pos[1], sw, sh, w, h)
                                    for sw, sh in sizes]))
        desc = fhog(patches, self.params.scale_cell_size, colour=self.params.colour_hog)
        desc = desc.reshape(len(sizes), -1)
        return np.fft.fft(desc * self.scale_window, axis=0)

    # --- learning -----------------------------------------------------------------------

    def _learn(self, frames: Sampler, first: bool) -> None:
        eta = 1.0 if first else self.params.learning_rate
        xf = self._translation_sample(frames, self.pos, self.scale)
        num = np.conj(self.yf)[None] * xf
        den = (xf.real**2 + xf.imag**2).sum(axis=0)
        sf = self._scale_sample(frames, self.pos, self.scale)
        s_num = np.conj(self.ysf)[:, None] * sf
        s_den = (sf.real**2 + sf.imag**2).sum(axis=1)
        if first:
            self.num, self.den, self.s_num, self.s_den = num, den, s_num, s_den
        else:
            for model, new in ((self.num, num), (self.den, den), (self.s_num, s_num),
                               (self.s_den, s_den)):
                model *= 1.0 - eta  # in place: these are the largest arrays per frame
                new *= eta
                model += new

    # --- Tracker API --------------------------------------------------------------------

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        box = initial_box(box, self.name)
        self._setup(image.shape, box)
        self.pos = box[:2] + box[2:] / 2.0
        self.scale = 1.0
        self._learn(frame_sampler(image, self.params.colour_hog), first=True)

    def _locate(self, frames: Sampler) -> float:
        """Move self.pos to the translation-response peak; return the peak value."""
        p = self.params
        zf = self._translation_sample(frames, self.pos, self.scale)
        hc, wc = self.cos_window.shape
        resp = np.fft.irfft2((np.conj(self.num) * zf).sum(axis=0) / (self.den + p.lambda_),
                             s=(hc, wc))
        row, col, value = _peak(resp, p.subpixel)
        step = p.cell_size / self.resize * self.scale  # frame pixels per response cell
        self.pos = self.pos + np.array([col - wc // 2, row - hc // 2]) * step
        # keep the centre on the frame: beyond it there is nothing but replicated border
        self.pos = np.clip(self.pos, 0.0, np.array(frames.levels[0].shape[1::-1], np.float64))
        return value

    def _rescale(self, frames: Sampler) -> None:
        p = self.params
        sf = self._scale_sample(frames, self.pos, self.scale)
        resp = np.fft.ifft((np.conj(self.s_num) * sf).sum(axis=1) / (self.s_den + p.lambda_))
        best = int(np.argmax(resp.real))
        self.scale = float(np.clip(self.scale * self.scale_factors[best],
                                   self.min_scale, self.max_scale))

    def update(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        frames = frame_sampler(image, self.params.colour_hog)
        peak = self._locate(frames)
        self._rescale(frames)
        self._learn(frames, first=False)
        return self.box(), float(np.clip(peak, 0.0, 1.0))

    def box(self) -> np.ndarray:
        size = self.base_sz * self.scale
        return np.concatenate([self.pos - size / 2.0, size])
