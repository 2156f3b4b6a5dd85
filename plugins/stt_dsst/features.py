"""Features for the correlation filters: our own vectorised FHOG, grey, windows and cropping.

FHOG here follows the description of Felzenszwalb et al. (TPAMI 2010, section 6), written from
the paper in numpy: per-pixel central-difference gradients; each pixel votes its magnitude into
18 contrast-sensitive orientation bins, split linearly between the two nearest bins; votes are
summed over square cells (hard spatial binning, no bilinear spread between cells); each cell is
normalised by the energies of the four 2 x 2-cell blocks that contain it, truncated at 0.2; the
result has 18 contrast-sensitive + 9 contrast-insensitive + 4 texture (gradient energy) channels
= 31. The whole thing is a batch operation: N patches of one size in one call (the scale filter
needs 33 at once).
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["RegionSampler", "Sampler", "fhog", "gaussian_label", "grey_cells", "hann", "rfft2"]

_ORIENT = 18  # contrast-sensitive bins over 360 degrees
_CLIP = 0.2
_EPS = 1e-4


def hann(n: int) -> np.ndarray:
    """Symmetric Hann window of length n (zero at both ends), float32."""
    return np.hanning(n).astype(np.float32) if n > 1 else np.ones(1, np.float32)


def gaussian_label(shape: tuple[int, int], sigma: float) -> np.ndarray:
    """A 2-D Gaussian of std ``sigma`` peaking at (h // 2, w // 2)."""
    h, w = shape
    ys = np.arange(h, dtype=np.float64) - h // 2
    xs = np.arange(w, dtype=np.float64) - w // 2
    return np.exp(-0.5 * (ys[:, None] ** 2 + xs[None, :] ** 2) / sigma**2).astype(np.float32)


class Sampler:
    """Sub-pixel, anti-aliased resampling of regions of one frame (built once per frame).

    A region of any real size and centre is mapped exactly onto the output grid by an affine
    warp (bilinear, border replicated). When it shrinks by more than 2x, it is read from a
    2^L-times smaller pyramid level (cv2.pyrDown, built on first use) so that bilinear
    sampling does not alias. Continuous coordinates: pixel i covers [i, i + 1).
    """

    def __init__(self, image: np.ndarray) -> None:
        # uint8 is sampled as uint8 (as the reference code resizes uint8 patches): no per-frame
        # conversion of the whole frame; callers convert the small patches.
        self.levels = [np.ascontiguousarray(image)]

    def _level(self, n: int) -> tuple[np.ndarray, int]:
        """Pyramid level n (or the smallest there is) and its number."""
        while len(self.levels) <= n and min(self.levels[-1].shape[:2]) >= 4:
            self.levels.append(cv2.pyrDown(self.levels[-1]))
        n = min(n, len(self.levels) - 1)
        return self.levels[n], n

    def sample(self, cx: float, cy: float, w: float, h: float, out_w: int, out_h: int
               ) -> np.ndarray:
        """The w x h region centred at (cx, cy), resampled to out_h x out_w."""
        shrink = min(w / out_w, h / out_h)
        level = int(np.floor(np.log2(shrink))) if shrink >= 2.0 else 0
        image, level = self._level(level)
        f = 2.0**level
        ax, ay = w / out_w / f, h / out_h / f
        # Output pixel j (centre j + 0.5) <- frame x = cx - w/2 + (j + 0.5) w / out_w. pyrDown
        # centres its pixel i on the finer pixel 2i, so level L holds frame x at continuous
        # (x + (f - 1) / 2) / f, i.e. pixel index (x + (f - 1) / 2) / f - 0.5.
        shift = (f - 1.0) / (2.0 * f) - 0.5
        m = np.array([[ax, 0.0, (cx - w / 2.0) / f + 0.5 * ax + shift],
                      [0.0, ay, (cy - h / 2.0) / f + 0.5 * ay + shift]])
        return cv2.warpAffine(image, m, (out_w, out_h),
                              flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_REPLICATE)


class RegionSampler:
    """A Sampler restricted to the part of the frame that some regions need.

    The Sampler builds its anti-aliasing pyramid (cv2.pyrDown) over the whole frame as soon as
    one region shrinks by 2x or more, which the scale filter's patches do on every frame of a
    large target: about 1 ms for 640 x 360, 4 ms for 1280 x 720. Here the frame is cut to the
    regions' bounding box plus a margin covering the pyramid's and the bilinear kernel's reach,
    with its origin on a multiple of 32 pixels so that every pyramid level's grid is the
    full frame's: samples are the same as the full-frame Sampler's (where the cut reaches the
    frame's border it is the frame's border, replicated the same way).
    """

    _ALIGN = 32

    def __init__(self, frame: np.ndarray, cx: float, cy: float, half_w: float, half_h: float,
                 shrink: float) -> None:
        h, w = frame.shape[:2]
        if shrink < 2.0:  # no pyramid: the whole frame costs nothing
            self.x0 = self.y0 = 0
            self.sampler = Sampler(frame)
            return
        margin = 8.0 * shrink + 4.0  # pyrDown's 5-tap kernel per level, bilinear at the last
        a = self._ALIGN
        x0 = int(np.floor((cx - half_w - margin) / a)) * a
        y0 = int(np.floor((cy - half_h - margin) / a)) * a
        x0 = min(max(x0, 0), (max(w - 1, 0) // a) * a)
        y0 = min(max(y0, 0), (max(h - 1, 0) // a) * a)
        x1 = min(max(int(np.ceil(cx + half_w + margin)), x0 + 1), w)
        y1 = min(max(int(np.ceil(cy + half_h + margin)), y0 + 1), h)
        self.x0, self.y0 = x0, y0
        self.sampler = Sampler(frame[y0:y1, x0:x1])

    def sample(self, cx: float, cy: float, w: float, h: float, out_w: int, out_h: int
               ) -> np.ndarray:
        """As Sampler.sample, in frame coordinates."""
        return self.sampler.sample(cx - self.x0, cy - self.y0, w, h, out_w, out_h)


def _cell_mean(x: np.ndarray, cell: int) -> np.ndarray:
    """Mean over cell x cell blocks of the last two axes (sizes multiples of cell).

    Sums of strided slices: ten times faster than reshape(...).mean(axis=(-3, -1)), whose
    reduction runs over short, strided axes.
    """
    cols = x[..., 0::cell].copy()
    for k in range(1, cell):
        cols += x[..., k::cell]
    out = cols[..., 0::cell, :].copy()
    for k in range(1, cell):
        out += cols[..., k::cell, :]
    out *= np.float32(1.0 / (cell * cell))
    return out


def fhog(patches: np.ndarray, cell: int = 4, texture: bool = True, colour: bool = False
         ) -> np.ndarray:
    """FHOG of a batch of patches -> N x C x H/cell x W/cell float32.

    ``patches``: N x H x W grey, or with ``colour`` N x H x W x 3 (then each pixel takes the
    gradient of the channel where it is strongest, as Felzenszwalb et al. do). Values in
    [0, 1]. C = 31 (18 sensitive + 9 insensitive + 4 texture) or 27 with ``texture=False``.
    H and W are cut down to whole cells. Channels come first so that every elementwise
    operation below runs over long contiguous rows (and the FFT takes channels as they are).
    """
    x = np.asarray(patches, dtype=np.float32)
    if x.ndim == (3 if colour else 2):
        x = x[None]
    n, h, w = x.shape[:3]
    hc, wc = h // cell, w // cell
    if hc < 1 or wc < 1:
        raise ValueError(f"fhog: patch {h}x{w} is smaller than one {cell}x{cell} cell")
    x = x[:, : hc * cell, : wc * cell]
    h, w = hc * cell, wc * cell
    # Central differences, one-sided at the border (np.gradient), on the whole batch at once.
    gy, gx = np.gradient(x, axis=(1, 2))
    if colour:
        energy = gx * gx + gy * gy
        best = energy.argmax(axis=-1)[..., None]
        gx = np.take_along_axis(gx, best, axis=-1)[..., 0]
        gy = np.take_along_axis(gy, best, axis=-1)[..., 0]
        mag = np.sqrt(np.take_along_axis(energy, best, axis=-1)[..., 0])
    else:
        mag = np.sqrt(gx * gx + gy * gy)
    # The angle of -g is that of g minus pi, in [-pi, pi]: shifted by half the bins it lands in
    # [0, 18] with no float modulo (np.mod of floats took 5 ms of a 5 x 200 x 200 batch).
    pos = np.arctan2(-gy, -gx)
    pos *= np.float32(_ORIENT / (2.0 * np.pi))
    pos += np.float32(_ORIENT / 2)
    lower = pos.astype(np.intp)  # floor: pos >= 0
    frac = pos - lower
    lower[lower == _ORIENT] = 0  # pos may be exactly 18.0
    upper = lower + 1
    upper[upper == _ORIENT] = 0
    # Each pixel's two votes go straight into its cell's histogram (np.bincount on flat
    # (cell, bin) indices), not into an N x 18 x H x W per-pixel array that cells then average:
    # that array's allocation, scatter and reduction were most of the time.
    cells = ((np.arange(n, dtype=np.intp)[:, None, None] * hc
              + (np.arange(h, dtype=np.intp) // cell)[None, :, None]) * wc
             + (np.arange(w, dtype=np.intp) // cell)[None, None, :]) * _ORIENT
    size = n * hc * wc * _ORIENT
    low_vote = mag * (1.0 - frac)
    hist = np.bincount((cells + lower).ravel(), weights=low_vote.ravel(), minlength=size)
    hist += np.bincount((cells + upper).ravel(), weights=(mag - low_vote).ravel(),
                        minlength=size)
    hist = hist.reshape(n, hc, wc, _ORIENT).transpose(0, 3, 1, 2)
    # per-pixel average: same range for every cell size
    hist = np.ascontiguousarray(hist * (1.0 / (cell * cell)), dtype=np.float32)
    half = _ORIENT // 2
    insens = hist[:, :half] + hist[:, half:]
    # Block energies: every 2 x 2 group of cells, with the border cells repeated.
    energy = np.pad((insens * insens).sum(1), ((0, 0), (1, 1), (1, 1)), mode="edge")
    block = energy[:, :-1, :-1] + energy[:, 1:, :-1] + energy[:, :-1, 1:] + energy[:, 1:, 1:]
    # The four blocks touching cell (i, j) are block[i + di, j + dj], di, dj in {0, 1}.
    norms = np.stack([block[:, :-1, :-1], block[:, 1:, :-1], block[:, :-1, 1:],
                      block[:, 1:, 1:]], axis=1)
    inv = 1.0 / np.sqrt(norms + _EPS)  # N x 4 x hc x wc
    # Sum over the four normalisations, one at a time with in-place float32 ops. The 0.5 and
    # 0.2357 scalings are the paper's: they keep the three groups in comparable ranges.
    out = np.zeros((n, 27 + (4 if texture else 0), hc, wc), np.float32)
    sens, ins = out[:, :_ORIENT], out[:, _ORIENT:27]
    tmp_s = np.empty_like(hist)
    tmp_i = np.empty_like(insens)
    for k in range(4):
        inv_k = inv[:, k : k + 1]
        np.multiply(hist, inv_k, out=tmp_s)
        np.minimum(tmp_s, _CLIP, out=tmp_s)
        sens += tmp_s
        if texture:
            out[:, 27 + k] = 0.2357 * tmp_s.sum(1)
        np.multiply(insens, inv_k, out=tmp_i)
        np.minimum(tmp_i, _CLIP, out=tmp_i)
        ins += tmp_i
    out[:, :27] *= 0.5
    return out


_GREY = np.array([0.299, 0.587, 0.114], np.float32)  # ITU-R BT.601, as rgb2gray / cv2


def grey_cells(patches: np.ndarray, cell: int, colour: bool = False) -> np.ndarray:
    """Mean grey value per cell, centred on zero: N x 1 x H/cell x W/cell (input in [0, 1];
    N x H x W, or N x H x W x 3 RGB with ``colour``)."""
    x = np.asarray(patches, dtype=np.float32)
    if colour:
        x = x @ _GREY
    if x.ndim == 2:
        x = x[None]
    n, h, w = x.shape
    hc, wc = h // cell, w // cell
    x = x[:, : hc * cell, : wc * cell]
    if cell > 1:
        x = _cell_mean(x, cell)
    return (x - 0.5)[:, None]


def rfft2(channels: np.ndarray) -> np.ndarray:
    """Half-spectrum 2-D DFT of each channel: C x H x W float32 -> C x H x (W//2+1) complex64
    (the layout of np.fft.rfft2, so np.fft.irfft2 inverts it).

    cv2.dft per channel, then the redundant half dropped: several times faster here than
    numpy's rfft2 over the last two axes of a 3-D array, for the odd sizes a target gives.
    """
    c, h, w = channels.shape
    full = np.empty((c, h, w), np.complex64)
    view = full.view(np.float32).reshape(c, h, w, 2)
    for i in range(c):
        cv2.dft(np.ascontiguousarray(channels[i]), view[i], flags=cv2.DFT_COMPLEX_OUTPUT)
    return np.ascontiguousarray(full[:, :, : w // 2 + 1])
