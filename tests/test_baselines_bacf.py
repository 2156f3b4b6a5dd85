"""Our BACF: the ADMM filter, the Newton peak, a translating target, scale, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from stt_bacf import plugin
from stt_bacf.bacf import BACFParams, BACFTracker, admm_filter, newton_peak

from stt_bench.boxes import iou
from stt_bench.contract.tracker import ParameterError, TrackerSpec, build_params, describe_params
from tests.targets import run_checked, translating_sequence
from tests.test_baselines_dsst import zoom_sequence


def spec() -> TrackerSpec:
    (only,) = plugin.stt_bench_trackers()
    return only


def make(**overrides: str) -> BACFTracker:
    s = spec()
    tracker = s.factory(build_params(s, overrides), 0)
    assert isinstance(tracker, BACFTracker)
    return tracker


def run(tracker: BACFTracker, frames: list[np.ndarray], gt: np.ndarray
        ) -> tuple[np.ndarray, np.ndarray]:
    return run_checked(tracker, frames, gt)

def test_spec_and_params() -> None:
    s = spec()
    assert s.name == "bacf" and s.version and s.params is BACFParams
    assert dataclasses.is_dataclass(s.params) and s.params.__dataclass_params__.frozen
    # the authors' settings are the defaults
    p = BACFParams()
    assert (p.search_area_scale, p.search_area_shape, p.filter_max_area) == (5.0, "square", 2500)
    assert (p.learning_rate, p.admm_iterations, p.number_of_scales, p.scale_step) == (
        0.013, 2, 5, 1.01)
    # every parameter can be set from the command line's strings
    for name, _, default in describe_params(BACFParams):
        assert getattr(build_params(s, {name: str(default)}), name) == default
    for name, bad in (("learning_rate", "1.5"), ("admm_iterations", "0"),
                      ("scale_step", "1.0"), ("search_area_shape", "circle"),
                      ("cell_size", "four")):
        with pytest.raises(ParameterError, match=name):
            make(**{name: bad})


def test_admm_filter_has_the_target_support() -> None:
    rng = np.random.default_rng(0)
    shape, c = (20, 24), 3
    x = rng.random((c, *shape)).astype(np.float32)
    xf = np.fft.rfft2(x).astype(np.complex64)
    yy, xx = np.meshgrid(np.fft.fftfreq(shape[0], 1 / shape[0]),
                         np.fft.fftfreq(shape[1], 1 / shape[1]), indexing="ij")
    yf = np.fft.rfft2(np.exp(-0.5 * (yy**2 + xx**2) / 1.5**2)).real.astype(np.float32)
    mask = np.zeros(shape, np.float32)
    mask[6:14, 8:16] = 1.0
    # run to convergence: g must equal its cropped copy h, i.e. live inside the mask
    g = np.fft.irfft2(admm_filter(xf, yf, mask, 0.01, 1.0, 3.0, 1e6, 25), s=shape)
    assert np.abs(g * (1 - mask)).max() < 1e-3 * np.abs(g * mask).max()
    # the authors' 2 iterations: most of the energy already is there
    g2 = np.fft.irfft2(admm_filter(xf, yf, mask, 0.01, 1.0, 10.0, 1e4, 2), s=shape)
    assert (g2 * mask).var() * mask.size > 10 * (g2 * (1 - mask)).var() * mask.size


def test_newton_peak_is_subcell() -> None:
    shape = (30, 32)
    ky = np.fft.fftfreq(shape[0], 1 / shape[0])[:, None]
    kx = np.arange(shape[1] // 2 + 1)[None, :]
    truth = [(3.3, -5.7), (-10.45, 7.2), (0.0, 0.0)]
    # band-limited bumps centred off the grid (a Gaussian spectrum times a phase ramp)
    spectra = np.stack([np.exp(-0.5 * (ky**2 + kx**2) / 4.0**2)
                        * np.exp(-2j * np.pi * (ky * r / shape[0] + kx * c / shape[1]))
                        for r, c in truth])
    rows, cols, values = newton_peak(spectra, shape, 50)
    np.testing.assert_allclose(rows, [r for r, _ in truth], atol=1e-3)
    np.testing.assert_allclose(cols, [c for _, c in truth], atol=1e-3)
    grid = np.fft.irfft2(spectra, s=shape).reshape(3, -1).max(axis=1)
    assert np.all(values >= grid) and values[0] > grid[0]
    rows0, cols0, values0 = newton_peak(spectra, shape, 0)  # grid maximum only
    np.testing.assert_array_equal(rows0, [3, -10, 0])
    np.testing.assert_array_equal(cols0, [-6, 7, 0])
    np.testing.assert_allclose(values0, grid)


def test_follows_translating_target() -> None:
    frames, gt = translating_sequence()
    tracker = make()
    boxes, confs = run(tracker, frames, gt)
    assert tracker.shape == (50, 50) and tracker.resize < 1.0  # shrunk to filter_max_area
    assert iou(boxes, gt).mean() > 0.5
    assert confs.mean() > 0.5  # an unchanging target matches the first filter well


@pytest.mark.parametrize("zoom", [1.5, 1.0 / 1.5])
def test_scale_follows_zoom(zoom: float) -> None:
    # 30 frames: 1.4 % per frame, within the 2 % per frame that 5 scales of 1.01 can follow
    frames, gt = zoom_sequence(n=30, zoom=zoom)
    boxes, _ = run(make(), frames, gt)
    ratio = np.sqrt(boxes[-1, 2] * boxes[-1, 3] / (gt[-1, 2] * gt[-1, 3]))
    assert abs(ratio - 1.0) < 0.05, ratio
    assert iou(boxes, gt).mean() > 0.8


def test_grey_frames_and_small_targets() -> None:
    frames, gt = translating_sequence(n=20)
    grey = [np.repeat(f.mean(axis=2, keepdims=True).astype(np.uint8), 3, axis=2)
            for f in frames]
    tracker = make()
    boxes, _ = run(tracker, grey, gt)
    assert not tracker.colour  # R = G = B: grey HOG, as the authors' code decides
    assert iou(boxes, gt).mean() > 0.5
    # a small target: fewer cells than cell_selection_thresh x filter_max_area -> smaller cell
    small = make()
    small.init(frames[0], np.array([100.0, 100.0, 12.0, 12.0]))
    assert small.cell == 2 and small.resize == 1.0


def test_deterministic() -> None:
    frames, gt = translating_sequence(n=8)
    a, ca = run(make(), frames, gt)
    b, cb = run(make(), frames, gt)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ca, cb)
