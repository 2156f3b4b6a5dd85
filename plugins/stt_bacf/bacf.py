"""BACF: Background-Aware Correlation Filters (Kiani Galoogahi, Fagg, Lucey, ICCV 2017).

Written for stt-bench from the paper, with the settings of the authors' MATLAB release
(``BACF_optimized.m`` / ``run_BACF.m``), on our own FHOG and sampler from ``stt_dsst``.

The idea: a correlation filter trained on a search area much larger than the target (5 x its
size, square), whose spatial support is constrained to the target's size. Every cyclic shift of
the large window is then a real, background-containing negative, not a wrapped-around copy of
the target. With P^T the zero-padding that puts a target-sized filter h into the window, the
objective is (paper eq. 4)

    E(h) = 1/2 ||y - sum_c x_c * (P^T h_c)||^2 + lambda/2 ||h||^2,

solved in the Fourier domain by ADMM on the split g = F P^T h (paper eqs. 6-10):

* g-step, per frequency t: (x(t) x(t)^H + T mu I) g(t) = x(t) y(t) - T l(t) + T mu h(t), with
  T the number of cells; the rank-one matrix is inverted by Sherman-Morrison, here for all
  frequencies and channels at once (no loops, no matrices);
* h-step: h = P^T P (T / (T mu + lambda)) IFFT(mu g + l): the crop to the target's cells is a
  binary mask in the spatial domain, applied between an inverse and a forward FFT;
* l += mu (g - h); mu = min(beta mu, mu_max).

As in the authors' code the ADMM starts from g = h = l = 0 on every frame, runs 2 iterations
(mu = 1, beta = 10, mu_max = 10000), and works on the running average of the training spectra
(learning rate 0.013); the returned g is the filter.

Per frame: 5 samples at scales 1.01^k (k = -2..2) around the last position, 31-channel FHOG at
4-pixel cells times a Hann window; the filter's response to each; the grid maximum of each
scale's response refined by Newton's method on the response's Fourier series (the authors'
``resp_newton``: up to 50 iterations, a step kept only where it raised the score); the best
scale gives the new position and scale; then a training sample there updates the model.

Targets whose search area exceeds ``filter_max_area`` cells (2500 = 50 x 50) are described on
a proportionally shrunken grid; small ones get a smaller cell (``cell_selection_thresh``).

Where this differs from the authors' code (all deliberate, see docs/trackers.md):

* FHOG is ours (``stt_dsst.features.fhog``: hard spatial binning into cells, features of
  [0, 1] images) rather than Piotr's toolbox (bilinear spatial binning, [0, 255] images);
  colour frames take the gradient of the strongest channel, as Piotr's does, and a frame
  whose three channels are equal is treated as grey, as the authors' code does;
* patches are sampled sub-pixel and anti-aliased (``stt_dsst.features.Sampler``) and the
  position is kept continuous; the authors crop whole pixels, resize, and round every
  translation to whole pixels;
* the window in cells is rounded up to a DFT-friendly size (``cv2.getOptimalDFTSize``; off
  with ``dft_friendly=false``); the default 50 x 50 window is unchanged by it;
* the filter and the samples are half spectra (real FFTs; the ADMM is per frequency, so this
  is exact); the Newton refinement evaluates the authors' Fourier series on the full spectrum
  with the exact gradient and Hessian (their Hessian adds ``real(1i * value)``, zero but for
  the Nyquist terms; without it the peaks agree to 1e-14 cells on real responses) and stops
  once every step is below 1e-9 radians instead of always running 50 iterations;
* the scale limits are the authors' (a window of at least 5 pixels, a target no larger than
  the frame); the centre is also kept on the frame, which the authors' code does not do.

Confidence: the response maximum divided by the first filter's response to its own training
sample at zero shift, clipped to [0, 1]. The raw maxima are about 0.01 (the two ADMM iterations
regularise strongly); a fixed unit keeps their ranking (on otb-sample it follows IoU in 3 of 5
sequences, where the ratio to the current model's own response ran against it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np
from stt_dsst.dsst import as_unit, frame_sampler
from stt_dsst.features import Sampler, fhog, gaussian_label, hann, rfft2

from stt_bench.contract import Tracker, initial_box

__all__ = ["BACFParams", "BACFTracker", "admm_filter", "half_spectrum_weights", "newton_peak"]

_NEWTON_TOL = 1e-9  # radians; Newton's method has converged far below a cell by then


@dataclass(frozen=True)
class BACFParams:
    """BACF settings; defaults are those of the authors' ``run_BACF.m``."""

    cell_size: int = 4  # FHOG cell (pixels of the model grid)
    #: Smaller cells when the search area has fewer than this x filter_max_area cells.
    cell_selection_thresh: float = 0.75**2
    search_area_shape: Literal["square", "proportional", "fix_padding"] = "square"
    search_area_scale: float = 5.0  # search area = this x the target (in area: its square)
    filter_max_area: float = 50.0**2  # cells; larger search areas are shrunk to it
    learning_rate: float = 0.013  # running average of the training spectra
    output_sigma_factor: float = 1.0 / 16.0  # label sigma / sqrt(target cells)
    admm_iterations: int = 2
    admm_lambda: float = 0.01  # weight of ||h||^2
    admm_mu: float = 1.0  # initial penalty of the ADMM ...
    admm_beta: float = 10.0  # ... multiplied by this each iteration ...
    admm_mu_max: float = 10000.0  # ... up to this
    number_of_scales: int = 5
    scale_step: float = 1.01
    newton_iterations: int = 50  # sub-cell peak refinement; 0: the grid maximum
    #: HOG from the strongest of the R, G, B gradients (Piotr's FHOG on colour frames, as the
    #: authors use it); false: HOG of the grey frame. Grey frames (R = G = B) are always grey.
    colour_hog: bool = True
    #: Round the window (cells) up to a size with small prime factors, for faster FFTs.
    dft_friendly: bool = True

    def __post_init__(self) -> None:
        problems = []
        if self.cell_size < 1:
            problems.append("cell_size must be >= 1")
        if not 0.0 <= self.cell_selection_thresh <= 1.0:
            problems.append("cell_selection_thresh must be in [0, 1]")
        if self.search_area_shape not in ("square", "proportional", "fix_padding"):
            problems.append("search_area_shape must be square, proportional or fix_padding")
        if self.search_area_scale < 1.0:
            problems.append("search_area_scale must be >= 1")
        if self.filter_max_area < 16.0:
            problems.append("filter_max_area must be >= 16 cells")
        if not 0.0 < self.learning_rate <= 1.0:
            problems.append("learning_rate must be in (0, 1]")
        if self.output_sigma_factor <= 0.0:
            problems.append("output_sigma_factor must be > 0")
        if self.admm_iterations < 1:
            problems.append("admm_iterations must be >= 1")
        if self.admm_lambda < 0.0:
            problems.append("admm_lambda must be >= 0")
        if self.admm_mu <= 0.0:
            problems.append("admm_mu must be > 0")
        if self.admm_beta < 1.0:
            problems.append("admm_beta must be >= 1")
        if self.admm_mu_max < self.admm_mu:
            problems.append("admm_mu_max must be >= admm_mu")
        if self.number_of_scales < 1:
            problems.append("number_of_scales must be >= 1")
        if self.scale_step <= 1.0:
            problems.append("scale_step must be > 1")
        if self.newton_iterations < 0:
            problems.append("newton_iterations must be >= 0")
        if problems:
            raise ValueError("; ".join(problems))


# --- the filter ---------------------------------------------------------------------------


def admm_filter(xf: np.ndarray, yf: np.ndarray, mask: np.ndarray, lam: float, mu: float,
                beta: float, mu_max: float, iterations: int) -> np.ndarray:
    """The BACF filter g (half spectrum, C x H x W//2+1) for the model spectrum ``xf``.

    ``yf``: the label's half spectrum (H x W//2+1, real: the label is symmetric); ``mask``: the
    H x W binary support of the filter (P^T P). The response of the filter to a sample Z is
    IFFT(sum_c conj(g_c) Z_c). Every operation of the g-step is per frequency; with the
    Hermitian symmetry of real signals, the half spectrum carries the whole problem.
    """
    shape = mask.shape
    big_t = float(shape[0] * shape[1])  # T: cells of the window
    g = h = np.zeros_like(xf)
    lag = np.zeros_like(xf)
    xc = np.conj(xf)
    s_xx = (xf.real**2 + xf.imag**2).sum(axis=0)  # x^H x per frequency
    s_xx_y = s_xx * yf
    y_x = yf * xf
    for it in range(iterations):
        tm = big_t * mu
        # Sherman-Morrison: (x x^H + T mu I)^-1 v = (v - x (x^H v) / (x^H x + T mu)) / (T mu)
        # with v = x y - T l + T mu h; divided through by T mu as the authors write it.
        if it == 0:  # g = h = l = 0 so far: v = x y
            g = y_x * (1.0 / (s_xx + tm)).astype(np.float32)
        else:
            s_lx = (xc * lag).sum(axis=0)
            s_hx = (xc * h).sum(axis=0)
            coef = ((s_xx_y / tm - s_lx / mu + s_hx) / (s_xx + tm)).astype(np.complex64)
            g = y_x * np.float32(1.0 / tm) - lag * np.float32(1.0 / mu) + h - xf * coef
        if it == iterations - 1:
            break  # the last h and l are never used: g is the filter, the next frame restarts
        # h-step: the least-squares h in the spatial domain, cropped to the target (P^T P)
        h_sp = np.fft.irfft2(mu * g + lag, s=shape, axes=(-2, -1)).astype(np.float32)
        h_sp *= mask * np.float32(big_t / (big_t * mu + lam))
        h = rfft2(h_sp)
        lag = lag + mu * (g - h)
        mu = min(beta * mu, mu_max)
    return g


# --- the response peak --------------------------------------------------------------------


def half_spectrum_weights(w: int) -> np.ndarray:
    """Weight of each half-spectrum column (W//2+1 of them) in a sum over the full spectrum of a
    real signal: 2 for the columns whose mirror image is left out, 1 for DC and Nyquist. The
    real part of a weighted half sum is then the full (real) sum."""
    weights = np.full(w // 2 + 1, 2.0)
    weights[0] = 1.0
    if w % 2 == 0:
        weights[-1] = 1.0
    return weights


def _frequencies(n: int) -> np.ndarray:
    """Signed integer frequency of each DFT index (the Nyquist one, for even n, positive:
    ``-floor((n-1)/2) .. ceil((n-1)/2)`` circularly shifted, as the authors' ky / kx)."""
    k = np.arange(n, dtype=np.float64)
    return np.where(k > n // 2, k - n, k)


def _signed(index: np.ndarray, n: int) -> np.ndarray:
    """Grid index -> signed displacement in ``-floor((n-1)/2) .. ceil((n-1)/2)``."""
    half = (n - 1) // 2
    return (index + half) % n - half


def _full_spectrum(half: np.ndarray, w: int) -> np.ndarray:
    """The full 2-D spectra (... x H x W) of real signals from their half spectra."""
    h = half.shape[-2]
    rest = half[..., (-np.arange(h)) % h, 1:w - half.shape[-1] + 1][..., ::-1]
    return np.concatenate([half, np.conj(rest)], axis=-1)


def newton_peak(responsef: np.ndarray, shape: tuple[int, int], iterations: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sub-cell maxima of S responses given by their half spectra (S x H x W//2+1).

    Returns (rows, cols, values), each of length S: the signed displacement of each response's
    maximum from the origin (cells, in [-H/2, H/2) and [-W/2, W/2)) and the response there.
    Start: the grid maximum. Then Newton's method on the response's Fourier series
    r(y, x) = 1/(HW) sum_k,l R[k, l] exp(i (ky y + kx x)), vectorised over the S responses;
    where it ends lower than the grid maximum (or diverges), the grid maximum is kept.
    """
    n_s = responsef.shape[0]
    h, w = shape
    resp = np.fft.irfft2(responsef, s=shape, axes=(-2, -1))
    flat = resp.reshape(n_s, -1)
    best = flat.argmax(axis=1)
    init_val = flat[np.arange(n_s), best].astype(np.float64)
    row0 = _signed(best // w, h).astype(np.float64)
    col0 = _signed(best % w, w).astype(np.float64)
    if iterations == 0:
        return row0, col0, init_val
    # The authors' series: the real part of the full sum with their frequencies (the Nyquist
    # one positive). On the full spectrum, as the 5 x 50 x 50 sums cost nothing; a half
    # spectrum gives the (H/2, W/2) term another (symmetric) form and moved some peaks by
    # tenths of a cell on real responses.
    f = _full_spectrum(responsef.astype(np.complex128), w)
    ky, kx = _frequencies(h), _frequencies(w)
    y = 2.0 * np.pi * row0 / h  # positions in radians
    x = 2.0 * np.pi * col0 / w
    failed = np.zeros(n_s, bool)  # a singular Hessian: that scale keeps its grid maximum
    for _ in range(iterations):
        ey = np.exp(1j * y[:, None] * ky)  # S x H
        ex = np.exp(1j * x[:, None] * kx)  # S x W
        y_resp = np.einsum("sh,shw->sw", ey, f)  # the rows summed at y
        resp_x = np.einsum("shw,sw->sh", f, ex)  # the columns summed at x
        # d/dy Re(sum) = Re(sum i ky ...) = -Im(sum ky ...), and so on
        grad_y = -(ky * ey * resp_x).sum(axis=1).imag
        grad_x = -(y_resp * kx * ex).sum(axis=1).imag
        h_yy = -(ky * ky * ey * resp_x).sum(axis=1).real
        h_xx = -(y_resp * kx * kx * ex).sum(axis=1).real
        h_xy = -(ky * ey * np.einsum("shw,sw->sh", f, kx * ex)).sum(axis=1).real
        det = h_yy * h_xx - h_xy * h_xy
        with np.errstate(divide="ignore", invalid="ignore"):
            dy = (h_xx * grad_y - h_xy * grad_x) / det
            dx = (h_yy * grad_x - h_xy * grad_y) / det
        failed |= ~(np.isfinite(dy) & np.isfinite(dx))
        dy[failed] = 0.0
        dx[failed] = 0.0
        y = y - dy
        x = x - dx
        if max(np.abs(dy).max(), np.abs(dx).max()) < _NEWTON_TOL:
            break
    ey = np.exp(1j * y[:, None] * ky)
    ex = np.exp(1j * x[:, None] * kx)
    value = np.einsum("sh,shw,sw->s", ey, f, ex).real / (h * w)
    # the authors' check: keep the grid maximum where the refined score is not higher
    worse = failed | (value < init_val)
    rows = np.where(worse, row0, (np.mod(y + np.pi, 2.0 * np.pi) - np.pi) * (h / (2.0 * np.pi)))
    cols = np.where(worse, col0, (np.mod(x + np.pi, 2.0 * np.pi) - np.pi) * (w / (2.0 * np.pi)))
    return rows, cols, np.where(worse, init_val, value)


def _is_grey(image: np.ndarray) -> bool:
    """True when the three channels of an RGB frame are equal (a grey video stored as RGB)."""
    return bool(np.array_equal(image[..., 0], image[..., 1])
                and np.array_equal(image[..., 0], image[..., 2]))


# --- the tracker --------------------------------------------------------------------------


class BACFTracker(Tracker):
    """BACF (Kiani Galoogahi et al., ICCV 2017): target-sized filter learned on a 5x search area.

    The filter is learned by ADMM with the background of the whole area as negatives, and
    searched at 5 scales."""

    name = "bacf"
    Params = BACFParams

    def __init__(self, params: Any | None = None, seed: int = 0) -> None:
        super().__init__(params, seed)
        self.pos = np.zeros(2)  # (cx, cy), frame pixels
        self.scale = 1.0  # current size / initial size

    # --- set-up -------------------------------------------------------------------------

    def _setup(self, image: np.ndarray, box: np.ndarray) -> None:
        p = self.params
        self.colour = p.colour_hog and not _is_grey(image)
        self.base_sz = box[2:4].astype(np.float64)  # (w, h) at init, frame pixels
        cell = p.cell_size
        sas = p.search_area_scale
        search_cells = float(np.prod(self.base_sz / cell * sas))
        if search_cells < p.cell_selection_thresh * p.filter_max_area:
            # few cells: a smaller cell (the authors' cell_selection_thresh rule)
            want = np.sqrt(np.prod(self.base_sz * sas) /
                           (p.cell_selection_thresh * p.filter_max_area))
            cell = int(min(cell, max(1, np.ceil(want))))
            search_cells = float(np.prod(self.base_sz / cell * sas))
        self.cell = cell
        # model pixels per frame pixel at scale 1 (the authors' 1 / initial currentScaleFactor)
        self.resize = min(1.0, float(np.sqrt(p.filter_max_area / search_cells)))
        base = self.base_sz * self.resize  # target in model pixels
        if p.search_area_shape == "square":
            window = np.full(2, np.sqrt(np.prod(base * sas)))
        elif p.search_area_shape == "proportional":
            window = np.floor(base * sas)
        else:  # fix_padding: a constant margin around the target
            window = base + np.sqrt(np.prod(base * sas) + (base[0] - base[1]) / 4.0) \
                - base.sum() / 2.0
        cells = np.maximum(np.round(window / cell), 2).astype(int)  # (wc, hc)
        if p.dft_friendly:
            cells = np.array([cv2.getOptimalDFTSize(int(c)) for c in cells])
        self.cells = cells
        self.window_px = cells * cell  # (w, h), model pixels
        wc, hc = (int(c) for c in cells)
        self.shape = (hc, wc)

        # filter support: floor(target / cell) cells at the window centre (the authors' crop)
        small = np.clip(np.floor(base / cell), 1, cells).astype(int)  # (w, h)
        self.mask = np.zeros(self.shape, np.float32)
        r0, c0 = hc // 2 - small[1] // 2, wc // 2 - small[0] // 2
        self.mask[r0:r0 + small[1], c0:c0 + small[0]] = 1.0

        sigma = np.sqrt(float(np.prod(small))) * p.output_sigma_factor
        label = np.roll(gaussian_label(self.shape, sigma), (-(hc // 2), -(wc // 2)), (0, 1))
        self.yf = np.fft.rfft2(label).real.astype(np.float32)  # symmetric label: real
        self.cos_window = np.outer(hann(hc), hann(wc)).astype(np.float32)
        self.half_weights = half_spectrum_weights(wc)

        n = p.number_of_scales
        exps = np.arange(-((n - 1) // 2), (n - 1) - (n - 1) // 2 + 1)
        self.scale_factors = p.scale_step ** exps.astype(np.float64)
        ih, iw = image.shape[:2]
        log_step = np.log(p.scale_step)
        window_frame = self.window_px / self.resize
        self.min_scale = p.scale_step ** np.ceil(np.log(np.max(5.0 / window_frame)) / log_step)
        self.max_scale = max(1.0, p.scale_step ** np.floor(
            np.log(np.min(np.array([iw, ih]) / self.base_sz)) / log_step))

    # --- features -----------------------------------------------------------------------

    def _samples(self, frames: Sampler, scales: np.ndarray) -> np.ndarray:
        """Half spectra (N x C x H x W//2+1) of the windowed FHOG of windows at ``scales``."""
        w, h = (int(v) for v in self.window_px)
        regions = self.window_px[None, :] / self.resize * scales[:, None]  # frame pixels
        patches = np.stack([frames.sample(self.pos[0], self.pos[1], rw, rh, w, h)
                            for rw, rh in regions])
        feats = fhog(as_unit(patches), self.cell, colour=self.colour)
        feats *= self.cos_window
        n, c = feats.shape[:2]
        return rfft2(feats.reshape(n * c, *self.shape)).reshape(n, c, self.shape[0], -1)

    def _train(self, frames: Sampler, first: bool) -> None:
        p = self.params
        xf = self._samples(frames, np.array([self.scale]))[0]
        if first:
            self.model_xf = xf
        else:
            self.model_xf *= np.float32(1.0 - p.learning_rate)
            self.model_xf += np.float32(p.learning_rate) * xf
        self.g_f = admm_filter(self.model_xf, self.yf, self.mask, p.admm_lambda, p.admm_mu,
                               p.admm_beta, p.admm_mu_max, p.admm_iterations)
        if first:
            # The first filter's response to its own sample at zero shift: the unit of the
            # confidence (raw peaks are about 0.01: the 2-iteration ADMM is strongly
            # regularised). A fixed unit, so that the confidence ranks frames as the raw peak
            # does; relative to the current model it fell as the model drifted with the box.
            own = (np.conj(self.g_f) * self.model_xf).real.sum(axis=0) @ self.half_weights
            self.unit_peak = float(own.sum()) / float(np.prod(self.shape))

    # --- Tracker API --------------------------------------------------------------------

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        box = initial_box(box, self.name)
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"expected an H x W x 3 RGB image, got shape {image.shape}")
        self._setup(image, box)
        self.pos = box[:2] + box[2:] / 2.0
        self.scale = 1.0
        self._train(frame_sampler(image, self.colour), first=True)

    def update(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        p = self.params
        frames = frame_sampler(image, self.colour)
        xtf = self._samples(frames, self.scale * self.scale_factors)
        responsef = np.einsum("chw,schw->shw", np.conj(self.g_f), xtf)
        rows, cols, values = newton_peak(responsef, self.shape, p.newton_iterations)
        best = int(np.argmax(values))
        factor = self.scale_factors[best]
        step = self.cell / self.resize * self.scale * factor  # frame pixels per cell
        self.pos = self.pos + np.array([cols[best], rows[best]]) * step
        self.pos = np.clip(self.pos, 0.0, np.array(image.shape[1::-1], np.float64))
        self.scale = float(np.clip(self.scale * factor, self.min_scale, self.max_scale))
        self.peak = float(values[best])  # the raw response maximum
        conf = self.peak / self.unit_peak if self.unit_peak > 0 else 0.0
        self._train(frames, first=False)
        return self.box(), float(np.clip(conf, 0.0, 1.0))

    def box(self) -> np.ndarray:
        size = self.base_sz * self.scale
        return np.concatenate([self.pos - size / 2.0, size])
