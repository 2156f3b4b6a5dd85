"""ECO-HC's features: FHOG (ours, ``stt_dsst.features.fhog``) plus a colour block.

The authors' ECO-HC uses, besides 31-channel FHOG at 6-pixel cells, the Colour Names of van de
Weijer et al. (a 32768 x 10 lookup table ``CNnorm``, 4-pixel cells) on colour sequences and an
intensity-channel table on grey ones. Neither table ships with any package we can install, so:

* the default colour block is **CIE Lab** (``colour_feature="lab"``): per pixel L/255 - 0.5 and
  (a - 128)/255, (b - 128)/255 from OpenCV's 8-bit conversion, averaged over 4-pixel cells. Lab
  separates lightness from two opponent colour axes, the property that makes colour names
  useful, but it is a linear-ish 3-D space rather than 10 soft categories;
* ``"rgb"`` (the authors' get_colorspace 'rgb': RGB/255 - 0.5), ``"gray"`` (intensity - 0.5,
  their 'gray') and ``"none"`` (FHOG only) are offered too;
* a user can supply the original table (or any other) with ``cn_table=PATH``: a ``.npy`` array
  or a whitespace-separated text file of 32768 rows x K columns, row index
  r // 8 + 32 * (g // 8) + 1024 * (b // 8) for 8-bit R, G, B (the authors' table_lookup). The
  looked-up values are averaged over the colour cells, as in their get_table_feature.

On grey sequences (R = G = B on the first frame, the authors' test) the colour block is the
intensity channel; the authors use a 6-channel intensity table there, which we do not have.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

__all__ = ["CN_ROWS", "colour_block", "is_grey", "load_cn_table", "normalise"]

CN_ROWS = 32 * 32 * 32  # 32 levels per RGB channel


def load_cn_table(path: str) -> np.ndarray:
    """Read and check a colour lookup table: 32768 x K float32 (K >= 1), finite.

    ``.npy`` files are read with numpy (no pickles); anything else as whitespace-separated
    text. Raises ValueError naming the file and what was expected. The result is cached per
    (path, modification time, size): parameters are checked, then the tracker reads it. The
    returned array is read-only."""
    p = Path(path)
    try:
        st = p.stat()
        key = (str(p.resolve()), st.st_mtime_ns, st.st_size)
    except OSError:
        key = (str(p), 0, -1)
    return _load_cached(*key)


@lru_cache(maxsize=4)
def _load_cached(path: str, mtime_ns: int, size: int) -> np.ndarray:
    p = Path(path)
    expected = (f"expected a {CN_ROWS} x K table (K >= 1 columns) of finite numbers, one row "
                f"per RGB cube cell, row = r//8 + 32*(g//8) + 1024*(b//8), as .npy or "
                f"whitespace-separated text")
    if not p.is_file():
        raise ValueError(f"cn_table {str(p)!r}: no such file; {expected}")
    try:
        if p.suffix.lower() == ".npy":
            table = np.load(p, allow_pickle=False)
        else:
            table = np.loadtxt(p, dtype=np.float64, ndmin=2)
    except Exception as exc:  # noqa: BLE001 - any reader failure is a malformed file
        raise ValueError(f"cn_table {str(p)!r}: cannot be read ({exc}); {expected}") from None
    table = np.asarray(table)
    if table.ndim == 1 and table.shape[0] == CN_ROWS:
        table = table[:, None]
    if table.ndim != 2 or table.shape[0] != CN_ROWS or table.shape[1] < 1:
        raise ValueError(f"cn_table {str(p)!r}: has shape {table.shape}; {expected}")
    if not np.issubdtype(table.dtype, np.number) or not np.all(np.isfinite(table)):
        raise ValueError(f"cn_table {str(p)!r}: has non-numeric or non-finite values; "
                         f"{expected}")
    table = np.array(table, dtype=np.float32, order="C")
    table.setflags(write=False)
    return table


def is_grey(image: np.ndarray) -> bool:
    """The authors' test for a grey sequence: the R and G planes are identical."""
    return bool(np.array_equal(image[..., 0], image[..., 1]))


def _cells(x: np.ndarray, cell: int) -> np.ndarray:
    """Mean over cell x cell blocks of an H x W x C float32 image -> C x H/cell x W/cell (the
    trailing partial cells dropped). INTER_AREA at an integer factor is exactly the box mean."""
    h, w = x.shape[:2]
    hc, wc = h // cell, w // cell
    x = np.ascontiguousarray(x[: hc * cell, : wc * cell])
    if cell > 1:
        x = cv2.resize(x, (wc, hc), interpolation=cv2.INTER_AREA)
    if x.ndim == 2:
        x = x[:, :, None]
    return np.ascontiguousarray(np.moveaxis(x, -1, 0))


def colour_block(patch: np.ndarray, kind: str, cell: int, table: np.ndarray | None
                 ) -> np.ndarray:
    """The colour feature channels of a uint8 patch (H x W x 3 RGB, or H x W grey): C x H/cell x
    W/cell float32. ``table`` (if given) replaces ``kind`` on colour patches."""
    if patch.ndim == 2:  # grey sequence: intensity, centred
        return _cells(patch.astype(np.float32) * np.float32(1 / 255) - np.float32(0.5), cell)
    if table is not None:
        p = patch.astype(np.intp) >> 3  # 32 levels per channel
        index = p[..., 0] + 32 * p[..., 1] + 1024 * p[..., 2]
        return _cells(table[index], cell)
    if kind == "lab":
        lab = cv2.cvtColor(np.ascontiguousarray(patch), cv2.COLOR_RGB2Lab).astype(np.float32)
        lab *= np.float32(1 / 255)
        lab -= np.array([0.5, 128 / 255, 128 / 255], np.float32)
        return _cells(lab, cell)
    if kind == "rgb":
        return _cells(patch.astype(np.float32) * np.float32(1 / 255) - np.float32(0.5), cell)
    if kind == "gray":
        grey = cv2.cvtColor(np.ascontiguousarray(patch), cv2.COLOR_RGB2GRAY)
        return _cells(grey.astype(np.float32) * np.float32(1 / 255) - np.float32(0.5), cell)
    raise ValueError(f"unknown colour feature {kind!r}")


def normalise(x: np.ndarray) -> np.ndarray:
    """The authors' feature normalisation (normalize_power = 2, normalize_size and
    normalize_dim): scale a C x H x W block so that its mean squared value is 1, in place."""
    flat = x.ravel()
    energy = float(np.einsum("i,i->", flat, flat))  # einsum: no (threaded) BLAS call
    x *= np.float32(np.sqrt(x.size / (energy + np.finfo(np.float32).eps)))
    return x
