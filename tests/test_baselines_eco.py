"""Our ECO-HC: its parameters, Fourier pieces, sample space, colour table, and tracking of a
translating target, a zoom, grey frames, with bit-identical reruns."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from stt_eco import fourier, plugin
from stt_eco.features import CN_ROWS, colour_block
from stt_eco.optimize import apply_reg
from stt_eco.sample_space import SampleSpace
from stt_eco.tracker import ECOParams, ECOTracker

from stt_bench.boxes import iou
from stt_bench.contract.tracker import ParameterError, Tracker, TrackerSpec, build_params
from tests.targets import run_checked, translating_sequence
from tests.test_baselines_dsst import zoom_sequence


def spec() -> TrackerSpec:
    return {s.name: s for s in plugin.stt_bench_trackers()}["eco-hc"]


def make(**overrides: str) -> Tracker:
    s = spec()
    return s.factory(build_params(s, overrides), 0)


def run(tracker: Tracker, frames: list[np.ndarray], gt: np.ndarray) -> np.ndarray:
    return run_checked(tracker, frames, gt)[0]


# --- spec and parameters ----------------------------------------------------------------

def test_spec_and_params() -> None:
    s = spec()
    assert s.version and s.params is ECOParams and isinstance(make(), ECOTracker)
    assert dataclasses.is_dataclass(s.params) and s.params.__dataclass_params__.frozen
    p = build_params(s, {"learning_rate": "0.02", "train_gap": "3", "cg_use_fr": "true",
                         "colour_feature": "rgb", "cn_table": "none",
                         "min_image_sample_size": "10000"})
    assert (p.learning_rate, p.train_gap, p.cg_use_fr, p.colour_feature, p.cn_table) == (
        0.02, 3, True, "rgb", None)
    # the authors' ECO-HC settings are the defaults
    d = ECOParams()
    assert (d.hog_cell_size, d.hog_compressed_dim, d.colour_cell_size, d.colour_compressed_dim,
            d.search_area_scale, d.min_image_sample_size, d.max_image_sample_size,
            d.learning_rate, d.n_samples, d.train_gap, d.skip_after_frame, d.cg_iter,
            d.init_cg_iter, d.init_gn_iter, d.number_of_scales_filter,
            d.number_of_interp_scales) == (6, 10, 4, 3, 4.0, 150.0**2, 200.0**2, 0.009, 30, 5,
                                           10, 5, 150, 10, 17, 33)
    for key, value in (("learning_rate", "1.5"), ("hog_compressed_dim", "40"),
                       ("scale_step_filter", "0.9"), ("reg_window_min", "0")):
        with pytest.raises(ParameterError, match=key):
            build_params(s, {key: value})
    with pytest.raises(ParameterError, match="colour_feature"):
        build_params(s, {"colour_feature": "hsv"})
    with pytest.raises(ParameterError, match="no parameter"):
        build_params(s, {"nonsense": "1"})


# --- Fourier pieces ---------------------------------------------------------------------

def test_cubic_kernel_fourier_matches_integral() -> None:
    a = -0.75
    t = np.linspace(-2.0, 2.0, 80001)
    at = np.abs(t)
    k = np.where(at <= 1, (a + 2) * at**3 - (a + 3) * at**2 + 1,
                 np.where(at <= 2, a * at**3 - 5 * a * at**2 + 8 * a * at - 4 * a, 0.0))
    for f in (0.0, 0.02, 0.2, 0.5):
        ref = np.trapezoid(k * np.cos(2 * np.pi * f * t), t)
        assert abs(fourier.cubic_kernel_fourier(np.array([f]), a)[0] - ref) < 1e-6


def test_cfft2_layout_and_even_sizes() -> None:
    rng = np.random.default_rng(0)
    x = rng.random((2, 7, 9)).astype(np.float32)
    half = fourier.cfft2(x)
    assert half.shape == (2, 7, 5) and half.dtype == np.complex64
    ref = np.fft.fftshift(np.fft.fft2(x), axes=(1, 2))
    np.testing.assert_allclose(fourier.full_spectrum(half), ref, atol=1e-4)
    # even sizes: odd grid, Hermitian, and the same samples back
    e = rng.random((1, 6, 8)).astype(np.float32)
    he = fourier.cfft2(e)
    assert he.shape == (1, 7, 5)
    grid = fourier.sample_grid(fourier.cfft2(x)[0], (7, 9)) / (7 * 9)
    np.testing.assert_allclose(grid, x[0], atol=1e-5)


def test_newton_finds_subcell_peak() -> None:
    """A periodic Gaussian bump at a sub-cell position: the grid maximum is a cell off, the
    Newton refinement on the Fourier series recovers the position."""
    n, m = 25, 31
    ky = np.arange(n) - (n - 1) / 2
    kx = np.arange((m + 1) // 2)
    true = (2.3, -4.6)  # cells
    coef = fourier.gaussian_label_fourier(ky, kx, (2.0, 2.5), (n, m))
    coef = coef * fourier.shift_phase(ky, kx, (-2 * np.pi * true[0] / n,
                                              -2 * np.pi * true[1] / m))
    row, col, value = fourier.maximise_score(coef, 5)
    assert abs(row - true[0]) < 1e-3 and abs(col - true[1]) < 1e-3
    assert value == pytest.approx(1.0, abs=1e-3)  # periodic Gaussian of peak 1


def test_reg_kernel_penalises_the_border() -> None:
    """The regularisation window is small at the filter's centre (T/2), large at its edge."""
    kern = fourier.reg_kernel((60, 60), (16.0, 16.0), 1e-4, 1e-2, 2.0, 0.05)
    a, b = kern.shape[0] // 2, kern.shape[1] // 2
    ky = np.arange(-a, a + 1)[:, None]
    kx = np.arange(-b, b + 1)[None, :]

    def w(ty: float, tx: float) -> float:  # the window at t (pixels from the patch origin)
        return float(np.sum(kern * np.cos(2 * np.pi * (ky * ty + kx * tx) / 60)))

    assert w(30, 30) == pytest.approx(1e-4, rel=0.05)
    assert w(0, 0) > 100 * w(30, 30)


def test_reg_term_is_double_convolution_of_full_spectrum() -> None:
    """W * (W * H) on the half spectrum equals the 2-D convolutions of the full spectrum."""
    signal = pytest.importorskip("scipy.signal")
    rng = np.random.default_rng(1)
    h = fourier.cfft2(rng.random((3, 15, 17)).astype(np.float32))
    kern = fourier.reg_kernel((60, 60), (20.0, 14.0), 1e-4, 1e-2, 2.0, 0.05)
    full = fourier.full_spectrum(h)
    ref = np.stack([signal.convolve2d(signal.convolve2d(f, kern, mode="full"), kern,
                                      mode="valid") for f in full])
    np.testing.assert_allclose(apply_reg(h, kern), ref[:, :, 8:], atol=1e-5)


# --- sample space -----------------------------------------------------------------------

def test_sample_space_merges_and_keeps_its_gram_matrix() -> None:
    rng = np.random.default_rng(3)
    shapes = [(2, 5, 3), (1, 7, 4)]
    space = SampleSpace(4, 0.2, shapes)
    for _ in range(12):
        space.update([(rng.normal(size=s) + 1j * rng.normal(size=s)).astype(np.complex64)
                      for s in shapes])
    assert space.count == 4
    assert space.weights.sum() == pytest.approx(1.0)
    assert np.all(space.weights > 0)
    flat = np.concatenate([s.reshape(4, -1) for s in space.samples], axis=1)
    gram = 2.0 * (flat @ flat.conj().T).real
    np.testing.assert_allclose(space.gram, gram, rtol=1e-4, atol=1e-3)
    dist = np.diag(gram)[:, None] + np.diag(gram)[None, :] - 2 * gram
    off = ~np.eye(4, dtype=bool)
    np.testing.assert_allclose(space.distance[off], np.maximum(dist, 0)[off], rtol=1e-4,
                               atol=1e-3)


# --- colour table -----------------------------------------------------------------------

def _table(k: int) -> np.ndarray:
    """Channel c of row i: (i >> (5 c)) & 31 (the c-th colour's level), a checkable table."""
    i = np.arange(CN_ROWS)
    return np.stack([((i >> (5 * c)) & 31) / 31.0 for c in range(k)], axis=1)


def test_cn_table_is_used(tmp_path: Path) -> None:
    table = _table(3)
    path = tmp_path / "cn.npy"
    np.save(path, table)
    tracker = make(cn_table=str(path))
    rng = np.random.default_rng(0)
    patch = rng.integers(0, 256, (8, 8, 3), dtype=np.uint8)
    block = colour_block(patch, "lab", 4, tracker._table)
    # the table gives back each pixel's (r, g, b) // 8 / 31, averaged over 4 x 4 cells
    expect = (patch // 8 / 31.0).reshape(2, 4, 2, 4, 3).mean(axis=(1, 3)).transpose(2, 0, 1)
    np.testing.assert_allclose(block, expect, atol=1e-6)
    frames, gt = translating_sequence(n=12)
    boxes = run(tracker, frames, gt)
    assert tracker.blocks[1].dim == 3 and tracker.table is not None
    assert iou(boxes, gt).mean() > 0.5
    # the same table as text, with another column count
    text = tmp_path / "cn.txt"
    np.savetxt(text, _table(2), fmt="%.4f")
    t2 = make(cn_table=str(text))
    t2.init(frames[0], gt[0])
    assert t2.blocks[1].dim == 2 and t2.blocks[1].cdim == 2


def test_malformed_cn_table_is_rejected(tmp_path: Path) -> None:
    short = tmp_path / "short.npy"
    np.save(short, np.zeros((100, 10)))
    with pytest.raises(ParameterError, match=r"short\.npy.*\(100, 10\).*32768 x K"):
        make(cn_table=str(short))
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 x\n3 4 5\n")
    with pytest.raises(ParameterError, match=r"bad\.txt.*cannot be read.*32768"):
        make(cn_table=str(bad))
    nan = tmp_path / "nan.npy"
    table = _table(2)
    table[5, 1] = np.nan
    np.save(nan, table)
    with pytest.raises(ParameterError, match=r"nan\.npy.*non-finite"):
        make(cn_table=str(nan))
    with pytest.raises(ParameterError, match=r"missing\.npy.*no such file"):
        make(cn_table=str(tmp_path / "missing.npy"))


# --- tracking ---------------------------------------------------------------------------

def test_follows_translating_target() -> None:
    frames, gt = translating_sequence()
    boxes = run(make(), frames, gt)
    assert iou(boxes, gt).mean() > 0.5


@pytest.mark.parametrize("zoom", [1.5, 1.0 / 1.5])
def test_scale_follows_zoom(zoom: float) -> None:
    frames, gt = zoom_sequence(zoom=zoom)
    boxes = run(make(), frames, gt)
    ratio = np.sqrt(boxes[-1, 2] * boxes[-1, 3] / (gt[-1, 2] * gt[-1, 3]))
    assert abs(ratio - 1.0) < 0.10, ratio
    assert iou(boxes, gt).mean() > 0.7


def test_grey_frames() -> None:
    frames, gt = translating_sequence(n=30)
    grey = [np.repeat(f.mean(axis=2, keepdims=True).astype(np.uint8), 3, axis=2)
            for f in frames]
    tracker = make()
    boxes = run(tracker, grey, gt)
    assert tracker.grey and tracker.blocks[1].dim == 1
    assert iou(boxes, gt).mean() > 0.5


def test_deterministic() -> None:
    frames, gt = translating_sequence(n=15)
    np.testing.assert_array_equal(run(make(), frames, gt), run(make(), frames, gt))
