"""ECO-HC's scale filter: the fDSST one-dimensional scale filter as the authors' ECO code runs it
(init_scale_filter / scale_filter_track / scale_filter_update), written from that code with
fDSST's Fourier interpolation helper (stt_dsst.fdsst.upsample_1d).

17 scales spread over the range of 33 (exponents k * 33 / 17 of 1.02), each a patch of the
target's size times the scale, resized to the scale model (at most 512 pixels, at least 8 x 8)
and described by 31-channel FHOG at 4-pixel cells, flattened. The filter's numerator comes from
the running template projected on an orthonormal basis of its own span; as in the authors'
code (and unlike our fDSST) the denominator's new term is the energy of the new sample
projected on an orthonormal basis of the new sample's span. The 17-point response is
interpolated to 33 scales in the Fourier domain and refined by a parabola through the maximum
and its two (circular) neighbours, in scale-factor space (do_poly_interp).
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from stt_dsst.dsst import as_unit
from stt_dsst.fdsst import upsample_1d
from stt_dsst.features import RegionSampler, fhog, hann

__all__ = ["ScaleFilter", "orthonormal_basis"]


def orthonormal_basis(cols: np.ndarray) -> np.ndarray:
    """An orthonormal basis (columns) of the span of ``cols`` (D x n, D >= n), from the
    eigenvectors of the Gram matrix (the filter depends on the span only, so this serves as
    the authors' QR).

    The same construction as stt_dsst.fdsst._orthonormal_basis, with the products by einsum
    instead of its cv2.gemm: cv2.gemm took 0.4 ms per call single-threaded here (einsum 0.1)
    and several ms when its thread pool competed on the 2-core machine; this runs 4 times a
    frame.
    """
    gram = np.einsum("ds,dt->st", cols, cols).astype(np.float64)
    _, vals, vecs = cv2.eigen(gram)  # Jacobi, single-threaded; rows, descending
    vals = vals.ravel()
    keep = vals > vals[0] * 1e-10
    coef = (vecs[keep] / np.sqrt(vals[keep])[:, None]).astype(np.float32)
    return np.einsum("ds,ks->dk", cols, coef)


class ScaleFilter:
    """The scale filter; sizes are (h, w), positions (y, x), both in frame pixels."""

    def __init__(self, params: Any, init_sz: np.ndarray, base_target_sz: np.ndarray,
                 colour: bool) -> None:
        p = params
        n, n_interp = p.number_of_scales_filter, p.number_of_interp_scales
        self.params = p
        self.colour = colour
        self.base_target_sz = np.asarray(base_target_sz, np.float64)
        exps = (np.arange(n) - (n - 1) // 2) * (n_interp / n)  # natural order
        self.size_factors = p.scale_step_filter ** exps
        exps_shift = np.roll(exps, -((n - 1) // 2))  # exponent 0 first: the label's peak
        interp_exps = np.arange(n_interp) - (n_interp - 1) // 2
        self.interp_factors = p.scale_step_filter ** np.roll(
            interp_exps, -((n_interp - 1) // 2)).astype(np.float64)
        sigma = n_interp * p.scale_sigma_factor
        self.yf = np.fft.fft(np.exp(-0.5 * exps_shift**2 / sigma**2))
        self.window = (hann(n) if n > 2 else np.ones(n, np.float32)).astype(np.float64)
        factor = p.scale_model_factor
        area = float(np.prod(init_sz))
        if factor**2 * area > p.scale_model_max_area:
            factor = np.sqrt(p.scale_model_max_area / area)
        self.model_sz = np.maximum(np.floor(np.asarray(init_sz) * factor), 8).astype(int)
        self.s_num: np.ndarray | None = None

    def _features(self, frame: np.ndarray, pos: np.ndarray, scale: float) -> np.ndarray:
        """D x S scale descriptors (one column per sampled scale) of the frame (RGB, or grey
        on grey sequences) at ``pos`` (y, x)."""
        mh, mw = (int(v) for v in self.model_sz)
        sizes = self.base_target_sz[None, :] * (scale * self.size_factors)[:, None]
        big = sizes.max(axis=0)
        region = RegionSampler(frame, pos[1], pos[0], big[1] / 2, big[0] / 2,
                               float(np.max(big / self.model_sz)))
        patches = np.stack([region.sample(pos[1], pos[0], sw, sh, mw, mh) for sh, sw in sizes])
        desc = fhog(as_unit(patches), 4, colour=self.colour)
        return desc.reshape(len(sizes), -1).T

    def _spectrum(self, basis: np.ndarray, x: np.ndarray) -> np.ndarray:
        return np.fft.fft(np.einsum("dr,ds->rs", basis, x) * self.window[None, :], axis=1)

    def track(self, frame: np.ndarray, pos: np.ndarray, scale: float) -> float:
        """The scale change factor at ``pos`` (the current scale is ``scale``)."""
        p = self.params
        xsf = self._spectrum(self.basis, self._features(frame, pos, scale))
        resp_f = (self.sf_num * xsf).sum(axis=0) / (self.sf_den + p.scale_lambda)
        resp = upsample_1d(resp_f, p.number_of_interp_scales)
        best = int(np.argmax(resp))
        if not p.do_poly_interp:
            return float(self.interp_factors[best])
        n = len(resp)
        i0, i2 = (best - 1) % n, (best + 1) % n
        x0, x1, x2 = self.interp_factors[[i0, best, i2]]
        y0, y1, y2 = resp[[i0, best, i2]]
        # vertex of the parabola through the three points
        den = (x1 - x0) * (y1 - y2) - (x1 - x2) * (y1 - y0)
        if den == 0 or not np.isfinite(den):
            return float(x1)
        num = (x1 - x0) ** 2 * (y1 - y2) - (x1 - x2) ** 2 * (y1 - y0)
        return float(x1 - 0.5 * num / den)

    def update(self, frame: np.ndarray, pos: np.ndarray, scale: float) -> None:
        p = self.params
        xs = self._features(frame, pos, scale)
        first = self.s_num is None
        lr = p.scale_learning_rate
        self.s_num = xs if first else (1 - lr) * self.s_num + lr * xs
        self.basis = orthonormal_basis(self.s_num)
        self.sf_num = self.yf[None, :] * np.conj(self._spectrum(self.basis, self.s_num))
        xsf = self._spectrum(orthonormal_basis(xs), xs)
        new_den = (xsf.real**2 + xsf.imag**2).sum(axis=0)
        self.sf_den = new_den if first else (1 - lr) * self.sf_den + lr * new_den
