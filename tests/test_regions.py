"""vot-toolkit's regions and overlaps (stt_bench.regions): hand-computed polygon, mask and
empty cases; the toolkit's own numbers on generated polygons are in test_eval_vot.py."""

from __future__ import annotations

import numpy as np
import pytest

from stt_bench.regions import (
    Mask,
    as_region,
    mask_from_rle,
    mask_to_rle,
    rectangle_overlaps,
    region_box,
    region_overlap,
    region_overlaps,
)

SQUARE = [0.0, 0.0, 10.0, 0.0, 10.0, 10.0, 0.0, 10.0]  # corners 0..10: 11 x 11 pixels


def test_polygon_fills_both_ends_of_each_row() -> None:
    # A polygon's pixels run from its min to its max corner, both included (a rectangle's
    # x .. x+w-1), so the square polygon is the 11 x 11 box.
    assert region_overlap(SQUARE, [0, 0, 11, 11]) == 1.0
    assert region_overlap(SQUARE, [0, 0, 10, 10]) == pytest.approx(100 / 121)
    # A diamond: row y holds the pixels between its two crossings, truncated toward zero.
    diamond = [5, 0, 10, 5, 5, 10, 0, 5]
    inside = sum(len(range(int(5 - min(y, 10 - y)), int(5 + min(y, 10 - y)) + 1))
                 for y in range(11))
    assert region_overlap(diamond, [0, 0, 11, 11]) == pytest.approx(inside / 121)


def test_bounds_empty_and_outside() -> None:
    # Clipped to a 6 x 6 image, the square polygon and a 6 x 6 box are the same pixels.
    assert region_overlap(SQUARE, [0, 0, 6, 6], (6, 6)) == 1.0
    assert region_overlap(None, None) == 1.0  # the toolkit: two empty regions are identical
    assert region_overlap([1, 1, 4, 4], [np.nan] * 4) == 0.0
    assert region_overlap([-30, -30, -10, -30, -20, -5], [-25, -25, 5, 5], (50, 50)) == 0.0
    # Rectangles through the general path equal the vectorised one, quirks included.
    rng = np.random.default_rng(1)
    a = np.round(np.c_[rng.uniform(-20, 40, (200, 2)), rng.uniform(0, 30, (200, 2))] * 4) / 4
    b = a + np.round(rng.normal(0, 4, (200, 4)) * 4) / 4
    b[:, 2:] = np.abs(b[:, 2:])
    for bounds in (None, (30, 25)):
        fast = rectangle_overlaps(a, b, bounds)
        slow = [region_overlap(x, y, bounds) for x, y in zip(a, b, strict=True)]
        np.testing.assert_array_equal(fast, slow)


def test_masks_and_mixed_lists() -> None:
    mask = Mask(np.ones((3, 4)), (2, 1))  # pixels x 2..5, y 1..3
    assert region_overlap(mask, [2, 1, 4, 3]) == 1.0
    assert region_overlap(mask, [2, 1, 4, 3], (4, 10)) == 1.0  # both cut at x = 3
    np.testing.assert_array_equal(region_box(mask), [2, 1, 4, 3])
    assert np.isnan(region_box(Mask(np.zeros((2, 2))))).all()
    out = region_overlaps([[0, 0, 11, 11], SQUARE, None, mask], [SQUARE, SQUARE, None,
                                                                [2, 1, 4, 3]])
    np.testing.assert_array_equal(out, [1.0, 1.0, 1.0, 1.0])


def test_rle_round_trip_and_bad_input() -> None:
    m = np.array([[0, 1, 1], [1, 0, 0]], dtype=np.uint8)
    assert mask_to_rle(m) == [1, 3, 2]
    assert mask_to_rle(np.ones((1, 2))) == [0, 2]
    assert mask_to_rle(np.zeros((0, 0))) == [0]
    np.testing.assert_array_equal(mask_from_rle([1, 3, 2], 3, 2), m)
    with pytest.raises(ValueError, match="cover 7 pixels"):
        mask_from_rle([1, 6], 3, 2)
    with pytest.raises(ValueError, match="larger than any image"):
        mask_from_rle([0], 1 << 15, 1 << 15)
    with pytest.raises(ValueError, match="3\\+ corners"):
        as_region([1, 2, 3, 4, 5, 6, 7])
    assert as_region([1, np.nan, 3, 4, 5, 6]) is None
