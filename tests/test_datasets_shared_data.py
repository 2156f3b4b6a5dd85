"""Acceptance on the real sequences in ../shared/data (skipped where that folder is absent)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from stt_bench.datasets.otb import load_otb
from stt_bench.datasets.vot import load_vot

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason="../shared/data is not here")

# name -> (frames, (width, height)), from shared/README.md
OTB_EXPECTED = {
    "Couple": (140, (320, 240)),
    "Crossing": (120, (360, 240)),
    "DragonBaby": (113, (640, 360)),
    "Human3": (199, (480, 640)),
    "Surfing06": (106, (1280, 720)),
}


def _raw_rows(path: Path) -> np.ndarray:
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    return np.array([[float(v) for v in re.split(r"[,\s]+", ln.strip())] for ln in lines])


def test_otb_sample_loads_with_right_counts_sizes_and_boxes() -> None:
    ds = load_otb(DATA / "otb-sample")
    assert sorted(ds.names()) == sorted(OTB_EXPECTED)
    for name, (n, size) in OTB_EXPECTED.items():
        seq = ds[name]
        assert len(seq) == n and len(seq.frames) == n, name
        assert seq.image_size == size, name
        raw = _raw_rows(DATA / "otb-sample" / name / "groundtruth_rect.txt")
        np.testing.assert_array_equal(seq.ground_truth, raw)
        numbers = [int(re.sub(r"\D", "", p.stem)) for p in seq.frames]
        assert numbers == list(range(1, n + 1)), name
    assert ds["Couple"].attributes == ("SV", "DEF", "FM", "OPR", "BC")
    assert ds["Surfing06"].frames[0].name == "00001.jpg"


def test_vot_sample_polygons_become_boxes() -> None:
    ds = load_vot(DATA / "vot-sample")
    seq = ds["bag"]
    assert len(seq) == 196 and len(seq.frames) == 196
    poly = _raw_rows(DATA / "vot-sample" / "bag" / "groundtruth.txt")
    assert poly.shape == (196, 8)
    xs, ys = poly[:, 0::2], poly[:, 1::2]
    expected = np.stack([xs.min(1), ys.min(1), xs.max(1) - xs.min(1), ys.max(1) - ys.min(1)], 1)
    np.testing.assert_allclose(seq.ground_truth, expected)
