"""fDSST: the fast DSST of Danelljan, Haeger, Khan, Felsberg ("Discriminative Scale Space
Tracking", TPAMI 2017), written from the paper on top of our DSST pieces.

What changes from DSST:

* translation features are 31-channel FHOG at 4-pixel cells plus the cell-mean grey value,
  compressed to ``compressed_dim`` channels by PCA. The projection comes from the running
  appearance template x_hat (not from the filter), recomputed every frame; the numerator is
  rebuilt from the projected template, the denominator is a running average of the projected
  samples' energy (paper section 4.2);
* the translation response, computed on the cell grid, is interpolated to pixels by
  zero-padding its spectrum (no 4-pixel quantisation);
* the scale filter samples 17 scales spread over the range of DSST's 33; the scale descriptors
  are compressed onto an orthonormal basis of the scale template (QR), and the 17-point
  response is interpolated to 33 scales, again in the Fourier domain.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from stt_dsst.dsst import DSSTTracker, _peak, as_unit
from stt_dsst.features import Sampler, fhog, gaussian_label, grey_cells, hann, rfft2

__all__ = ["FDSSTParams", "FDSSTTracker", "top_eigenvectors", "upsample_1d"]


def _upsample_half_spectrum(half: np.ndarray, shape: tuple[int, int], out: tuple[int, int]
                            ) -> np.ndarray:
    """Band-limited interpolation of a real 2-D signal of size ``shape`` given by its half
    spectrum (np.fft.rfft2 layout) to size ``out``."""
    h, w = shape
    big_h, big_w = out
    padded = np.zeros((big_h, big_w // 2 + 1), np.complex128)
    pos = (h + 1) // 2  # rows 0 .. pos-1 are the non-negative frequencies
    cols = min(w // 2 + 1, big_w // 2 + 1)
    padded[:pos, :cols] = half[:pos, :cols]
    padded[big_h - (h - pos):, :cols] = half[pos:, :cols]
    return np.fft.irfft2(padded, s=out) * (big_h * big_w / (h * w))


def upsample_1d(spectrum: np.ndarray, n_out: int) -> np.ndarray:
    """Band-limited interpolation of a real 1-D signal given by its full spectrum (np.fft.fft
    layout) to ``n_out`` samples; ECO's scale filter uses it too."""
    n = spectrum.shape[0]
    padded = np.zeros(n_out, np.complex128)
    pos = (n + 1) // 2
    padded[:pos] = spectrum[:pos]
    padded[n_out - (n - pos):] = spectrum[pos:]
    return np.fft.ifft(padded).real * (n_out / n)


def _mm(a: np.ndarray, b: np.ndarray, flags: int = 0) -> np.ndarray:
    """float32 matrix product by cv2.gemm (``flags``: cv2.GEMM_1_T / GEMM_2_T transposes).

    OpenCV's gemm follows the cv2.setNumThreads the runner sets; numpy's threaded OpenBLAS
    took 7 ms for these 18 x 32 x 2000 products on the loaded 2-core machine (0.1 ms here).
    """
    return cv2.gemm(np.ascontiguousarray(a, np.float32), np.ascontiguousarray(b, np.float32),
                    1.0, None, 0.0, flags=flags)


def top_eigenvectors(sym: np.ndarray, k: int) -> np.ndarray:
    """The k leading eigenvectors (columns) of a symmetric matrix.

    cv2.eigen (Jacobi, single-threaded) rather than LAPACK: on a loaded 2-core machine the
    threaded OpenBLAS eigh / qr of these tiny matrices took 10-50 ms instead of 0.1 ms.
    ECO-HC projects its features with it too.
    """
    _, _, vecs = cv2.eigen(np.ascontiguousarray(sym, dtype=np.float64))  # rows, descending
    return np.ascontiguousarray(vecs[:k].T, dtype=np.float32)


def _orthonormal_basis(cols: np.ndarray) -> np.ndarray:
    """An orthonormal basis (columns) of the span of ``cols`` (D x n, D >= n)."""
    gram = _mm(cols, cols, cv2.GEMM_1_T).astype(np.float64)
    _, vals, vecs = cv2.eigen(gram)
    vals = vals.ravel()
    keep = vals > vals[0] * 1e-10
    return _mm(cols, vecs[keep].T / np.sqrt(vals[keep])[None, :])


@dataclass(frozen=True)
class FDSSTParams:
    """fDSST settings (TPAMI 2017, section 6.1, as far as the paper states them)."""

    learning_rate: float = 0.025
    lambda_: float = 0.01
    padding: float = 2.0  # translation window = (1 + padding) x target
    output_sigma_factor: float = 1.0 / 16.0
    cell_size: int = 4
    compressed_dim: int = 18  # PCA dimensions of the translation features
    #: Targets larger than this (pixels) are tracked on a proportionally shrunken grid.
    translation_model_max_area: float = 4096.0
    number_of_scales: int = 17  # scales the filter samples ...
    number_of_interp_scales: int = 33  # ... and the scales its response is interpolated to
    scale_step: float = 1.02  # between interpolated scales
    scale_sigma_factor: float = 1.0 / 16.0  # label sigma = this x interp scales, in steps
    scale_model_max_area: float = 512.0
    scale_cell_size: int = 4
    colour_hog: bool = True  # HOG from the strongest colour gradient (False: grey HOG)

    def __post_init__(self) -> None:
        problems = []
        if not 0.0 < self.learning_rate <= 1.0:
            problems.append("learning_rate must be in (0, 1]")
        if self.lambda_ <= 0.0:
            problems.append("lambda_ must be > 0")
        if not 1 <= self.compressed_dim <= 32:
            problems.append("compressed_dim must be in 1..32 (32 feature channels)")
        if self.number_of_scales < 1 or self.number_of_interp_scales < self.number_of_scales:
            problems.append("need 1 <= number_of_scales <= number_of_interp_scales")
        if self.scale_step <= 1.0:
            problems.append("scale_step must be > 1")
        if self.cell_size < 1 or self.scale_cell_size < 1:
            problems.append("cell sizes must be >= 1")
        if problems:
            raise ValueError("; ".join(problems))


class FDSSTTracker(DSSTTracker):
    """fDSST (Danelljan et al., TPAMI 2017): DSST with PCA-compressed features, 17 scales."""

    name = "fdsst"
    Params = FDSSTParams

    def _setup(self, image_shape: tuple[int, ...], box: np.ndarray) -> None:
        p = self.params
        c = p.cell_size
        wc, hc, area = self._translation_window(box)
        self.cos_window = np.outer(hann(hc), hann(wc)).astype(np.float32)
        sigma = np.sqrt(area) * self.resize * p.output_sigma_factor / c
        self.yf = np.fft.rfft2(gaussian_label((hc, wc), sigma))

        n, n_interp = p.number_of_scales, p.number_of_interp_scales
        # Scales in exponents of scale_step, ordered so that exponent 0 comes first and the
        # negative ones last (as the FFT orders frequencies): then the Fourier interpolation
        # of the n-point response to n_interp points puts interpolated point j at exponent j
        # (or j - n_interp), and nothing needs re-centring.
        self.scale_exps = np.roll((np.arange(n) - n // 2) * (n_interp / n), -(n // 2))
        self.interp_exps = np.roll(np.arange(n_interp) - n_interp // 2, -(n_interp // 2))
        self.sample_factors = p.scale_step ** self.scale_exps
        self.interp_factors = p.scale_step ** self.interp_exps.astype(np.float64)
        scale_sigma = p.scale_sigma_factor * n_interp
        self.ysf = np.fft.fft(np.exp(-0.5 * self.scale_exps**2 / scale_sigma**2))
        window = hann(n) if n > 2 else np.ones(n, np.float32)
        self.scale_window = np.roll(window, -(n // 2))
        factor = min(1.0, float(np.sqrt(p.scale_model_max_area / area)))
        self.scale_model = np.maximum(np.floor(self.base_sz * factor),
                                      2 * p.scale_cell_size).astype(int)

        ih, iw = image_shape[:2]
        log_step = np.log(p.scale_step)
        window_frame = self.base_sz * (1.0 + p.padding)
        self.min_scale = p.scale_step ** np.ceil(np.log(np.max(5.0 / window_frame)) / log_step)
        self.max_scale = max(1.0, p.scale_step ** np.floor(
            np.log(np.min(np.array([iw, ih]) / self.base_sz)) / log_step))

    # --- features -----------------------------------------------------------------------

    def _translation_features(self, frames: Sampler, pos: np.ndarray, scale: float
                              ) -> np.ndarray:
        """Uncompressed, unwindowed features, C x (hc * wc)."""
        c = self.params.cell_size
        region = self.window_px / self.resize * scale
        w, h = (int(v) for v in self.window_px)
        colour = self.params.colour_hog
        patch = as_unit(frames.sample(pos[0], pos[1], region[0], region[1], w, h))
        feats = np.concatenate([fhog(patch, c, colour=colour)[0],
                                grey_cells(patch, c, colour=colour)[0]])
        return feats.reshape(feats.shape[0], -1)

    def _project(self, feats: np.ndarray) -> np.ndarray:
        """Compress (C x hc*wc) with the current projection, window, FFT (half spectrum)."""
        hc, wc = self.cos_window.shape
        proj = _mm(self.projection, feats, cv2.GEMM_1_T).reshape(-1, hc, wc)
        proj *= self.cos_window
        return rfft2(proj)

    def _scale_features(self, frames: Sampler, pos: np.ndarray, scale: float) -> np.ndarray:
        """Scale descriptors, D x S (one column per sampled scale)."""
        w, h = (int(v) for v in self.scale_model)
        sizes = self.base_sz[None, :] * (scale * self.sample_factors)[:, None]
        patches = as_unit(np.stack([frames.sample(pos[0], pos[1], sw, sh, w, h)
                                    for sw, sh in sizes]))
        desc = fhog(patches, self.params.scale_cell_size, colour=self.params.colour_hog)
        return desc.reshape(len(sizes), -1).T

    def _scale_project(self, feats: np.ndarray) -> np.ndarray:
        return np.fft.fft(_mm(self.scale_basis, feats, cv2.GEMM_1_T) * self.scale_window[None, :],
                          axis=1)

    # --- learning -----------------------------------------------------------------------

    def _learn(self, frames: Sampler, first: bool) -> None:
        p = self.params
        eta = 1.0 if first else p.learning_rate
        x = self._translation_features(frames, self.pos, self.scale)
        s = self._scale_features(frames, self.pos, self.scale)
        if first:
            self.template, self.s_template = x, s
        else:
            self.template = (1 - eta) * self.template + eta * x
            self.s_template = (1 - eta) * self.s_template + eta * s
        # translation: PCA of the template's channels (their covariance over the cells)
        cov = _mm(self.template, self.template, cv2.GEMM_2_T) / self.template.shape[1]
        self.projection = top_eigenvectors(cov, p.compressed_dim)
        self.num = np.conj(self.yf)[None] * self._project(self.template)
        xf = self._project(x)
        den = (xf.real**2 + xf.imag**2).sum(axis=0)
        # scale: an orthonormal basis of the span of the scale template's columns. The filter
        # depends on the span only (energies and correlations summed over the components are
        # invariant to rotating the basis), so the Gram matrix's eigenvectors serve as QR.
        self.scale_basis = _orthonormal_basis(self.s_template)
        self.s_num = np.conj(self.ysf)[None] * self._scale_project(self.s_template)
        sf = self._scale_project(s)
        s_den = (sf.real**2 + sf.imag**2).sum(axis=0)
        if first:
            self.den, self.s_den = den, s_den
        else:
            self.den = (1 - eta) * self.den + eta * den
            self.s_den = (1 - eta) * self.s_den + eta * s_den

    # --- Tracker API --------------------------------------------------------------------

    def _locate(self, frames: Sampler) -> float:
        p = self.params
        zf = self._project(self._translation_features(frames, self.pos, self.scale))
        hc, wc = self.cos_window.shape
        resp_f = (np.conj(self.num) * zf).sum(axis=0) / (self.den + p.lambda_)
        c = p.cell_size
        resp = _upsample_half_spectrum(resp_f, (hc, wc), (hc * c, wc * c))
        row, col, value = _peak(resp, True)
        step = self.scale / self.resize  # frame pixels per model pixel
        self.pos = self.pos + np.array([col - (wc // 2) * c, row - (hc // 2) * c]) * step
        self.pos = np.clip(self.pos, 0.0, np.array(frames.levels[0].shape[1::-1], np.float64))
        return value

    def _rescale(self, frames: Sampler) -> None:
        p = self.params
        sf = self._scale_project(self._scale_features(frames, self.pos, self.scale))
        resp_f = (np.conj(self.s_num) * sf).sum(axis=0) / (self.s_den + p.lambda_)
        resp = upsample_1d(resp_f, p.number_of_interp_scales)
        best = int(np.argmax(resp))
        self.scale = float(np.clip(self.scale * self.interp_factors[best],
                                   self.min_scale, self.max_scale))
