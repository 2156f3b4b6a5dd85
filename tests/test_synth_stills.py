"""stt-stills: real-photo sequences, blended (no hard paste edges), seeded and cached."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("skimage")

from stt_synth import stills  # noqa: E402
from stt_synth.stills import (  # noqa: E402
    StillsConfig,
    load_stills,
    render_still_sequence,
)

from stt_bench.datasets.base import DatasetError  # noqa: E402

SMALL = StillsConfig(n_sequences=3, n_frames=8, width=160, height=120, seed=4)


def test_same_seed_same_frames_other_index_other_scene() -> None:
    a, gta, _ = render_still_sequence(SMALL, 0)
    b, gtb, _ = render_still_sequence(SMALL, 0)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    np.testing.assert_array_equal(gta, gtb)
    c, _, _ = render_still_sequence(SMALL, 1)
    assert not np.array_equal(a[0], c[0])
    assert a[0].shape == (120, 160, 3) and len(a) == 8


def test_boxes_are_inside_the_frame_and_the_target_moves() -> None:
    for k in range(3):
        _, gt, attrs = render_still_sequence(SMALL, k)
        assert np.isfinite(gt).all()
        assert (gt[:, :2] >= 1).all() and (gt[:, 0] + gt[:, 2] - 1 <= 160).all()
        assert (gt[:, 1] + gt[:, 3] - 1 <= 120).all()
        centres = gt[:, :2] + gt[:, 2:] / 2
        assert np.ptp(centres, axis=0).max() > 2.0
        assert set(attrs) == {"SV", "IPR"}


def test_patch_rim_is_feathered_not_a_hard_edge() -> None:
    rng = np.random.default_rng(0)
    alpha = stills._soft_mask(rng, 60, 80)
    assert alpha.max() == pytest.approx(1.0) and alpha[0, 0] == 0.0
    middle_row = alpha[30]
    ramp = np.flatnonzero((middle_row > 0.02) & (middle_row < 0.98))
    assert len(ramp) >= 6  # several pixels of gradual blend on each side
    assert np.abs(np.diff(middle_row)).max() < 0.35


def test_the_box_edge_shows_no_step_in_the_image() -> None:
    # a pasted patch would put a sharp step exactly on its border; blended, the border pixels
    # differ from their outside neighbours no more than pixels well inside the background do
    frames, gt, _ = render_still_sequence(StillsConfig(1, 3, 320, 240, seed=9), 0)
    img = frames[0].astype(np.float64)
    x, y, w, h = (int(v) for v in gt[0])
    row = min(max(y - 1 + h // 2, 0), 239)
    edge = np.abs(img[row, x - 1] - img[row, max(x - 2, 0)]).mean()
    assert edge < 60


def test_missing_scikit_image_gives_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stills, "_PHOTOS", None)
    monkeypatch.setitem(sys.modules, "skimage.data", None)
    with pytest.raises(DatasetError, match=r"scikit-image.*train"):
        render_still_sequence(SMALL, 0)


def test_cached_dataset(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("STT_BENCH_CACHE", str(tmp_path))
    ds = load_stills(SMALL, progress=False)
    assert ds.name == "stt-stills" and len(ds) == 3 and ds.splits == {"train": ds.names()}
    seq = ds.sequences[0]
    assert len(seq) == 8 and seq.frame(0).shape == (120, 160, 3)
    _, gt, _ = render_still_sequence(SMALL, 0)
    np.testing.assert_array_equal(seq.ground_truth, gt)
    assert load_stills(SMALL, progress=False).root == ds.root  # second time: the cache
