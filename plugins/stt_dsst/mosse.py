"""MOSSE (Bolme, Beveridge, Draper, Lui, "Visual object tracking using adaptive correlation
filters", CVPR 2010), written from the paper: the correlation filter that OpenCV's legacy
MOSSE implements, without its compiled-in give-up threshold (PSR 5.7), which on real footage
makes it refuse most frames (see docs/trackers.md).

Grey window of the target's size (times 1 + padding), log-transformed, normalised to zero mean
and unit norm, times a Hann window; Gaussian label of sigma 2 px; filter H* = A / B with
A = sum G conj(F), B = sum F conj(F) + eps, initialised on 8 random small affine warps of the
first window (seeded) and updated with learning rate 0.125. No scale estimation.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from stt_bench.contract import Tracker, initial_box
from stt_dsst.dsst import _peak, frame_sampler
from stt_dsst.features import gaussian_label, hann

__all__ = ["MOSSEParams", "MOSSETracker"]


@dataclass(frozen=True)
class MOSSEParams:
    """MOSSE settings (the paper's, section 3)."""

    learning_rate: float = 0.125
    sigma: float = 2.0  # label sigma, pixels
    eps: float = 1e-5  # regularisation of the denominator
    padding: float = 0.0  # window = (1 + padding) x target; 0 = the target box, as OpenCV
    init_warps: int = 8  # random affine perturbations of the first window
    #: Skip the model update on frames whose peak-to-sidelobe ratio is below this (the paper
    #: suggests ~7 to detect occlusion); 0 (default) = always update, never give up.
    psr_threshold: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 < self.learning_rate <= 1.0:
            raise ValueError("learning_rate must be in (0, 1]")
        if self.sigma <= 0 or self.eps <= 0 or self.padding < 0 or self.init_warps < 0:
            raise ValueError("sigma and eps must be > 0, padding and init_warps >= 0")


def _preprocess(patch: np.ndarray, window: np.ndarray) -> np.ndarray:
    """log(1 + I), zero mean, unit norm, times the Hann window (paper section 3.1)."""
    x = np.log1p(patch.astype(np.float32))
    x -= x.mean()
    x /= np.sqrt((x * x).sum()) + 1e-5
    return x * window


class MOSSETracker(Tracker):
    """MOSSE (Bolme et al., CVPR 2010) in numpy, without OpenCV's hard-coded give-up."""

    name = "mosse-np"
    Params = MOSSEParams

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        box = initial_box(box, self.name)
        p = self.params
        self.size = box[2:4].copy()
        self.pos = box[:2] + box[2:] / 2.0
        win = np.maximum(np.floor(self.size * (1.0 + p.padding)), 4)
        self.win = np.array([cv2.getOptimalDFTSize(int(v)) for v in win])  # (w, h)
        w, h = (int(v) for v in self.win)
        self.window = np.outer(hann(h), hann(w))
        self.gf = np.fft.fft2(gaussian_label((h, w), p.sigma))
        patch = frame_sampler(image, colour=False).sample(self.pos[0], self.pos[1], w, h, w, h)
        rng = np.random.default_rng(self.seed)
        samples = [patch]
        for _ in range(p.init_warps):
            # small random rotation and scale about the window centre
            angle = rng.uniform(-np.pi / 16, np.pi / 16)
            scale = 1.0 + rng.uniform(-0.05, 0.05)
            m = cv2.getRotationMatrix2D((w / 2.0 - 0.5, h / 2.0 - 0.5), np.degrees(angle), scale)
            samples.append(cv2.warpAffine(patch, m, (w, h), borderMode=cv2.BORDER_REFLECT))
        ff = np.fft.fft2(np.stack([_preprocess(s, self.window) for s in samples]))
        self.a = (self.gf[None] * np.conj(ff)).sum(axis=0)
        self.b = (ff * np.conj(ff)).real.sum(axis=0)

    def update(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        p = self.params
        w, h = (int(v) for v in self.win)
        frames = frame_sampler(image, colour=False)
        f = np.fft.fft2(_preprocess(frames.sample(self.pos[0], self.pos[1], w, h, w, h),
                                    self.window))
        resp = np.fft.ifft2(self.a / (self.b + p.eps) * f).real
        row, col, _ = _peak(resp, True)
        psr = _psr(resp, int(round(row)) % h, int(round(col)) % w)
        self.pos = self.pos + np.array([col - w // 2, row - h // 2])
        self.pos = np.clip(self.pos, 0.0, np.array(image.shape[1::-1], np.float64)[:2])
        if psr >= p.psr_threshold:
            f = np.fft.fft2(_preprocess(frames.sample(self.pos[0], self.pos[1], w, h, w, h),
                                        self.window))
            eta = p.learning_rate
            self.a = eta * self.gf * np.conj(f) + (1 - eta) * self.a
            self.b = eta * (f * np.conj(f)).real + (1 - eta) * self.b
        box = np.concatenate([self.pos - self.size / 2.0, self.size])
        # PSR 20-60 marks a confident peak in the paper: map it onto [0, 1]
        return box, float(np.clip(psr / 20.0, 0.0, 1.0))


def _psr(resp: np.ndarray, row: int, col: int) -> float:
    """Peak-to-sidelobe ratio: (peak - mean) / std of the response outside 11 x 11 around it."""
    mask = np.ones(resp.shape, bool)
    h, w = resp.shape
    rows = np.arange(row - 5, row + 6) % h
    cols = np.arange(col - 5, col + 6) % w
    mask[np.ix_(rows, cols)] = False
    side = resp[mask]
    if side.size < 2:
        return 0.0
    return float((resp[row, col] - side.mean()) / (side.std() + 1e-12))
