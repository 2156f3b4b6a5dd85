"""Regions as vot-toolkit 0.9.0 has them (rectangle, polygon, VOTS mask, empty) and its
rasterised overlap, used by the VOT analysis *and* by the VOT run's failure detection.

No code is taken from the toolkit; these are its rules (``vot.region.raster``), read there:

Kinds (:data:`Region`)
    ``None`` is an empty region (the toolkit's ``Special``: a code, a NaN value, nothing
    predicted); a 1-D array of 4 numbers is a rectangle ``x, y, w, h``; a 1-D array of 2k
    numbers, k >= 3, a polygon ``x1, y1, x2, y2, ...``; a :class:`Mask` a binary mask with
    the offset of its top-left pixel. Rectangles and polygons are kept as float64 here; the
    overlap takes them as float32, as the toolkit stores them.

Bounding box in pixels (left, top, right, bottom, inclusive)
    each coordinate float32, then rounded half-to-even; a rectangle covers ``x .. x+w-1`` by
    ``y .. y+h-1``; a polygon ``min .. max`` of its corners (no ``-1``); a mask its set pixels
    plus its offset (an empty mask: just its offset); an empty region the pixel (0, 0).

Overlap (:func:`region_overlap`)
    the union of the two bounding boxes; when it is at most one pixel wide or high the
    overlap is 1 ("two empty regions are identical"). With ``bounds = (width, height)`` it is
    clipped to the image; when that leaves at most one pixel wide or high the overlap is 0.
    Both regions are rasterised on that area and IoU = |A and B| / |A or B| in pixels (0 when
    the union is empty). Rectangles fill their pixel box (with the toolkit's clip of the
    right / bottom edge in raster coordinates, which only differs unbounded left of / above
    0); polygons are filled row by row at integer y: every edge whose closed y-range holds
    the row gives a crossing ``x1 + (y - y1) / (y2 - y1) * (x2 - x1)`` truncated toward zero
    (its first corner's x for a horizontal edge), crossings are sorted and filled in pairs,
    both ends included, clipped to the raster; where two crossings are equal and more than
    two remain, the first is dropped (the toolkit's rule for a corner on the row).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Bounds", "Mask", "Region", "RegionLike", "as_region", "as_regions", "is_polygon",
           "is_rectangle", "mask_from_rle", "mask_to_rle", "rectangle_overlaps", "region_box",
           "region_overlap", "region_overlaps"]

Bounds = tuple[int, int] | None

#: The largest mask read from a file (16k x 16k): a larger one is a corrupt file.
MAX_MASK_PIXELS = 1 << 28


@dataclass(frozen=True, eq=False)
class Mask:
    """A binary mask (H x W, 0/1 uint8) whose pixel (0, 0) is image pixel ``offset`` (x, y)."""

    mask: np.ndarray
    offset: tuple[int, int] = (0, 0)

    def __post_init__(self) -> None:
        arr = np.asarray(self.mask)
        if arr.ndim != 2:
            raise ValueError(f"a mask is 2-D, got shape {arr.shape}")
        object.__setattr__(self, "mask", (arr != 0).astype(np.uint8))
        object.__setattr__(self, "offset", (int(self.offset[0]), int(self.offset[1])))

    def pixel_bounds(self) -> tuple[int, int, int, int]:
        """(left, top, right, bottom) of the set pixels in image pixels; the toolkit gives an
        empty mask (0, 0, 0, 0) plus its offset."""
        ys, xs = np.nonzero(self.mask)
        ox, oy = self.offset
        if xs.size == 0:
            return ox, oy, ox, oy
        return int(xs.min()) + ox, int(ys.min()) + oy, int(xs.max()) + ox, int(ys.max()) + oy


Region = np.ndarray | Mask | None
RegionLike = Region | Sequence[float]


def as_region(value: RegionLike) -> Region:
    """A :data:`Region` from a box, a flat polygon, a :class:`Mask` or None; a region with a
    NaN is empty (None), as the toolkit reads it."""
    if value is None or isinstance(value, Mask):
        return value
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.size != 4 and (arr.size < 6 or arr.size % 2):
        raise ValueError(f"a region is 4 numbers x, y, w, h or a polygon of 3+ corners, "
                         f"got {arr.size} numbers")
    if np.isnan(arr).any():
        return None
    if not np.isfinite(arr).all():
        raise ValueError(f"infinite value in region {arr.tolist()}")
    return arr


def as_regions(values: Iterable[RegionLike] | np.ndarray) -> list[Region]:
    """Per-frame regions from an (N, 4) / (N, 2k) array or a list of region-likes."""
    if isinstance(values, np.ndarray) and values.ndim == 1:
        values = values[None, :]
    return [as_region(v) for v in values]


def is_rectangle(region: Region) -> bool:
    return isinstance(region, np.ndarray) and region.size == 4


def is_polygon(region: Region) -> bool:
    return isinstance(region, np.ndarray) and region.size >= 6


def region_box(region: Region, stored: bool = False) -> np.ndarray:
    """The axis-aligned ``[x, y, w, h]`` (float64) of a region: a polygon's corner extent, a
    mask's set pixels (w, h count pixels); NaN for an empty region or mask. ``stored``: of
    the coordinates as the toolkit stores them (float32), the box a tracker it runs gets."""
    if stored and isinstance(region, np.ndarray):
        region = region.astype(np.float32).astype(np.float64)
    if region is None:
        return np.full(4, np.nan)
    if isinstance(region, Mask):
        ys, xs = np.nonzero(region.mask)
        if xs.size == 0:
            return np.full(4, np.nan)
        ox, oy = region.offset
        return np.array([xs.min() + ox, ys.min() + oy, xs.max() - xs.min() + 1,
                         ys.max() - ys.min() + 1], dtype=np.float64)
    if region.size == 4:
        return region.astype(np.float64)
    xs, ys = region[0::2], region[1::2]
    return np.array([xs.min(), ys.min(), xs.max() - xs.min(), ys.max() - ys.min()])


# --- run-length masks (the toolkit's 'm' text format and binary results) -------------------


def mask_to_rle(mask: np.ndarray) -> list[int]:
    """Alternating run lengths of a row-major 0/1 mask, zeros first ([0] for no pixels)."""
    flat = (np.asarray(mask).reshape(-1) != 0).astype(np.int8)
    if flat.size == 0:
        return [0]
    change = np.flatnonzero(np.diff(flat)) + 1
    edges = np.concatenate([[0], change, [flat.size]])
    runs = np.diff(edges).tolist()
    return ([0] if flat[0] else []) + runs


def mask_from_rle(rle: Sequence[int], width: int, height: int) -> np.ndarray:
    """The H x W 0/1 mask of alternating run lengths (zeros first)."""
    if width * height > MAX_MASK_PIXELS:  # a corrupt size, not an image
        raise ValueError(f"a mask of {width} x {height} pixels is larger than any image")
    if any(int(r) < 0 for r in rle):
        raise ValueError("negative run length")
    total = int(sum(int(r) for r in rle))
    if total > width * height:
        raise ValueError(f"run lengths cover {total} pixels, the mask has {width * height}")
    values = np.repeat(np.arange(len(rle)) % 2, [int(r) for r in rle]).astype(np.uint8)
    flat = np.zeros(width * height, dtype=np.uint8)
    flat[:values.size] = values
    return flat.reshape(height, width)


# --- overlaps ------------------------------------------------------------------------------


def _pixel_span(start: np.ndarray, size: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The [begin, end) pixel range, in raster coordinates, that the toolkit's rectangle
    rasteriser fills along one axis of a raster spanning absolute pixels lo..hi (n = hi-lo+1).

    Its right edge is clipped to ``hi`` *in raster coordinates* (only different from the
    plain clip when lo < 0, i.e. unbounded with negative coordinates) and then used as a
    numpy slice end, so a negative end counts from the end of the raster.
    """
    last = start + size - 1
    begin = np.maximum(0.0, start - lo)
    end = np.minimum(hi, last - lo) + 1
    end = np.clip(np.where(end < 0, end + n, end), 0, n)
    begin = np.minimum(begin, n)
    return begin, np.maximum(end, begin)


def rectangle_overlaps(a: np.ndarray, b: np.ndarray, bounds: Bounds = None) -> np.ndarray:
    """:func:`region_overlap` of paired rectangles (N x 4 each; a row with a non-finite value
    is an empty region), vectorised: the same numbers without rasterising."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    if a.shape != b.shape:
        raise ValueError(f"paired regions differ in shape: {a.shape} vs {b.shape}")
    empty_a = ~np.isfinite(a).all(axis=1)
    empty_b = ~np.isfinite(b).all(axis=1)
    ra = np.round(np.where(empty_a[:, None], 0.0, a).astype(np.float32)).astype(np.float64)
    rb = np.round(np.where(empty_b[:, None], 0.0, b).astype(np.float32)).astype(np.float64)

    def extent(r: np.ndarray, empty: np.ndarray) -> tuple[np.ndarray, ...]:
        left, top = r[:, 0], r[:, 1]
        right = np.where(empty, 0.0, left + r[:, 2] - 1)
        bottom = np.where(empty, 0.0, top + r[:, 3] - 1)
        return left, top, right, bottom

    la, ta, rra, ba = extent(ra, empty_a)
    lb, tb, rrb, bb = extent(rb, empty_b)
    u0, u1 = np.minimum(la, lb), np.minimum(ta, tb)
    u2, u3 = np.maximum(rra, rrb), np.maximum(ba, bb)
    identical = (u0 >= u2) | (u1 >= u3)
    if bounds is not None:
        width, height = bounds
        u0, u1 = np.maximum(0.0, u0), np.maximum(0.0, u1)
        u2, u3 = np.minimum(width - 1.0, u2), np.minimum(height - 1.0, u3)
    outside = (u0 >= u2) | (u1 >= u3)
    nx, ny = u2 - u0 + 1, u3 - u1 + 1

    def mask_spans(r: np.ndarray, empty: np.ndarray) -> tuple[np.ndarray, ...]:
        x, y, w, h = r.T
        # The rasteriser draws nothing when the box misses the raster on either axis.
        miss = empty | (x > u2) | (x + w - 1 < u0) | (y > u3) | (y + h - 1 < u1)
        cx0, cx1 = _pixel_span(x, w, u0, u2, nx)
        cy0, cy1 = _pixel_span(y, h, u1, u3, ny)
        cx1 = np.where(miss, cx0, cx1)
        return cx0, cx1, cy0, cy1

    ax0, ax1, ay0, ay1 = mask_spans(ra, empty_a)
    bx0, bx1, by0, by1 = mask_spans(rb, empty_b)
    area_a = (ax1 - ax0) * (ay1 - ay0)
    area_b = (bx1 - bx0) * (by1 - by0)
    inter = (np.clip(np.minimum(ax1, bx1) - np.maximum(ax0, bx0), 0, None)
             * np.clip(np.minimum(ay1, by1) - np.maximum(ay0, by0), 0, None))
    union = area_a + area_b - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    return np.where(identical, 1.0, np.where(outside, 0.0, iou))


def _rounded(region: np.ndarray) -> np.ndarray:
    """Coordinates as the toolkit rasterises them: float32, rounded half-to-even."""
    return np.round(region.astype(np.float32)).astype(np.float64)


def _pixel_bounds(region: Region) -> tuple[int, int, int, int]:
    if region is None:
        return 0, 0, 0, 0
    if isinstance(region, Mask):
        return region.pixel_bounds()
    r = _rounded(region)
    if r.size == 4:
        return int(r[0]), int(r[1]), int(r[0] + r[2] - 1), int(r[1] + r[3] - 1)
    xs, ys = r[0::2], r[1::2]
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


def _raster_rectangle(r: np.ndarray, area: tuple[int, int, int, int],
                      out: np.ndarray) -> None:
    x, y, w, h = _rounded(r)
    x0, y0, x1, y1 = area
    if x > x1 or x + w - 1 < x0 or y > y1 or y + h - 1 < y0:
        return
    left, top = max(0.0, x - x0), max(0.0, y - y0)
    # The right / bottom clip compares raster coordinates with absolute bounds (the
    # toolkit's); a negative slice end then counts from the end, as numpy does.
    right, bottom = min(float(x1), x + w - 1 - x0), min(float(y1), y + h - 1 - y0)
    out[int(top):int(bottom) + 1, int(left):int(right) + 1] = 1


def _raster_polygon(p: np.ndarray, area: tuple[int, int, int, int], out: np.ndarray) -> None:
    x0, y0 = area[0], area[1]
    height, width = out.shape
    pts = _rounded(p).reshape(-1, 2) - np.array([x0, y0], dtype=np.float64)
    xi, yi = pts[:, 0], pts[:, 1]
    xj, yj = np.roll(xi, 1), np.roll(yi, 1)  # edge i runs from corner i-1 to corner i
    rows = np.arange(height, dtype=np.float64)[:, None]
    crosses = (np.minimum(yi, yj) <= rows) & (rows <= np.maximum(yi, yj))
    dy, dx = yj - yi, xj - xi
    with np.errstate(invalid="ignore", divide="ignore"):
        along = xi + (rows - yi) / np.where(dy != 0, dy, 1.0) * dx
    x = np.trunc(np.where(dy != 0, along, xi))  # the toolkit stores crossings as int64
    big = np.iinfo(np.int64).max
    nodes = np.sort(np.where(crosses, x, np.inf), axis=1)
    count = crosses.sum(axis=1)
    nodes = np.where(np.isfinite(nodes), nodes, 0).astype(np.int64)
    starts: list[np.ndarray] = []
    ends: list[np.ndarray] = []
    which: list[np.ndarray] = []
    index = np.zeros(height, dtype=np.int64)
    row_ids = np.arange(height)
    active = index < count - 1
    while active.any():
        i = np.minimum(index, nodes.shape[1] - 2) if nodes.shape[1] > 1 else index
        first = nodes[row_ids, i]
        second = nodes[row_ids, np.minimum(i + 1, nodes.shape[1] - 1)]
        stop = active & (first >= width)
        index[stop] = big // 2  # the toolkit leaves the row at the first crossing past it
        active &= ~stop
        skip = active & (first == second) & (index < count - 2)
        index[skip] += 1
        fill = active & ~skip & (second >= 0)
        if fill.any():
            starts.append(np.maximum(first[fill], 0))
            ends.append(np.minimum(second[fill], width - 1))
            which.append(row_ids[fill])
        index[active & ~skip] += 2
        active = index < count - 1
    if not starts:
        return
    s, e, r = np.concatenate(starts), np.concatenate(ends), np.concatenate(which)
    diff = np.zeros((height, width + 1), dtype=np.int64)
    np.add.at(diff, (r, s), 1)
    np.add.at(diff, (r, e + 1), -1)
    out |= (np.cumsum(diff[:, :width], axis=1) > 0).astype(np.uint8)


def _raster_mask(m: Mask, area: tuple[int, int, int, int], out: np.ndarray) -> None:
    ox, oy = m.offset
    x0, y0, x1, y1 = area
    tx, ty = max(ox, x0), max(oy, y0)
    tw = min(x1 + 1, ox + m.mask.shape[1]) - tx
    th = min(y1 + 1, oy + m.mask.shape[0]) - ty
    if tw > 0 and th > 0:
        out[ty - y0:ty - y0 + th, tx - x0:tx - x0 + tw] = \
            m.mask[ty - oy:ty - oy + th, tx - ox:tx - ox + tw]


def _raster(region: Region, area: tuple[int, int, int, int]) -> np.ndarray:
    out = np.zeros((area[3] - area[1] + 1, area[2] - area[0] + 1), dtype=np.uint8)
    if isinstance(region, Mask):
        _raster_mask(region, area, out)
    elif region is not None and region.size == 4:
        _raster_rectangle(region, area, out)
    elif region is not None:
        _raster_polygon(region, area, out)
    return out


def region_overlap(a: RegionLike, b: RegionLike, bounds: Bounds = None) -> float:
    """vot-toolkit's overlap of two regions (see the module docstring), optionally bounded by
    an image of ``bounds = (width, height)``."""
    ra, rb = as_region(a), as_region(b)
    pa, pb = _pixel_bounds(ra), _pixel_bounds(rb)
    union = (min(pa[0], pb[0]), min(pa[1], pb[1]), max(pa[2], pb[2]), max(pa[3], pb[3]))
    if union[0] >= union[2] or union[1] >= union[3]:
        return 1.0  # the toolkit: two empty regions are identical
    if bounds is not None:
        union = (max(0, union[0]), max(0, union[1]), min(int(bounds[0]) - 1, union[2]),
                 min(int(bounds[1]) - 1, union[3]))
    if union[0] >= union[2] or union[1] >= union[3]:
        return 0.0  # outside the image
    ma, mb = _raster(ra, union), _raster(rb, union)
    both = int(np.count_nonzero(ma & mb))
    either = int(np.count_nonzero(ma | mb))
    return both / either if either else 0.0


def region_overlaps(a: Sequence[RegionLike] | np.ndarray, b: Sequence[RegionLike] | np.ndarray,
                    bounds: Bounds = None) -> np.ndarray:
    """Per-pair :func:`region_overlap`; pairs of rectangles / empty regions take the
    vectorised :func:`rectangle_overlaps` (the same numbers)."""
    ra, rb = as_regions(a), as_regions(b)
    if len(ra) != len(rb):
        raise ValueError(f"paired regions differ in length: {len(ra)} vs {len(rb)}")
    out = np.empty(len(ra))
    simple = np.array([(x is None or is_rectangle(x)) and (y is None or is_rectangle(y))
                       for x, y in zip(ra, rb, strict=True)], dtype=bool)
    if simple.any():
        def boxes(regions: list[Region]) -> np.ndarray:
            return np.array([np.full(4, np.nan) if regions[i] is None else regions[i]
                             for i in np.flatnonzero(simple)], dtype=np.float64)

        out[simple] = rectangle_overlaps(boxes(ra), boxes(rb), bounds)
    for i in np.flatnonzero(~simple):
        out[i] = region_overlap(ra[i], rb[i], bounds)
    return out
