"""Our DSST: FHOG and sampling helpers, a translating target, and scale estimation."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from stt_dsst import plugin
from stt_dsst.features import RegionSampler, Sampler, fhog, rfft2

from stt_bench.boxes import iou
from stt_bench.contract.tracker import ParameterError, Tracker, TrackerSpec, build_params
from tests.targets import run_checked, textured_patch, translating_sequence


def zoom_sequence(n: int = 50, zoom: float = 1.5, seed: int = 0
                  ) -> tuple[list[np.ndarray], np.ndarray]:
    """The camera zooms on a textured target by ``zoom`` over n frames (exact warps)."""
    rng = np.random.default_rng(seed)
    h, w, th, tw = 240, 320, 48, 40
    scene = cv2.GaussianBlur(rng.integers(0, 256, (h, w, 3), dtype=np.uint8), (5, 5), 0)
    cx, cy = 160.0, 120.0
    scene[int(cy) - th // 2:int(cy) + th // 2, int(cx) - tw // 2:int(cx) + tw // 2] = (
        textured_patch(rng, th, tw))
    frames, boxes = [], []
    for i in range(n):
        s = 1.0 + (zoom - 1.0) * i / (n - 1)
        # scale about the target centre (continuous coordinates, pixel centres at +0.5)
        off = (cx - 0.5) * (1.0 - s)
        m = np.array([[s, 0.0, off], [0.0, s, (cy - 0.5) * (1.0 - s)]])
        frames.append(cv2.warpAffine(scene, m, (w, h), flags=cv2.INTER_LINEAR,
                                     borderMode=cv2.BORDER_REFLECT))
        boxes.append([cx - tw * s / 2, cy - th * s / 2, tw * s, th * s])
    return frames, np.asarray(boxes)


def make(name: str, **overrides: str) -> Tracker:
    spec = {s.name: s for s in plugin.stt_bench_trackers()}[name]
    return spec.factory(build_params(spec, overrides), 0)


def run(tracker: Tracker, frames: list[np.ndarray], gt: np.ndarray) -> np.ndarray:
    return run_checked(tracker, frames, gt)[0]


NAMES = [s.name for s in plugin.stt_bench_trackers()]


def test_specs() -> None:
    specs = plugin.stt_bench_trackers()
    assert "dsst" in NAMES
    for s in specs:
        assert isinstance(s, TrackerSpec) and s.version
        assert dataclasses.is_dataclass(s.params) and s.params.__dataclass_params__.frozen
    with pytest.raises(ParameterError, match="learning_rate"):
        make("dsst", learning_rate="1.5")


def test_fhog_shapes_and_invariances() -> None:
    rng = np.random.default_rng(0)
    x = rng.random((3, 24, 21)).astype(np.float32)
    f = fhog(x, 4)
    assert f.shape == (3, 31, 6, 5) and f.dtype == np.float32
    assert np.all(f >= 0) and np.all(f[:, :27] <= 0.4 + 1e-6)  # 4 x clip 0.2 x 0.5
    assert fhog(x[0], 1, texture=False).shape == (1, 27, 24, 21)
    # batch = one at a time; brightness offset changes nothing (gradients only)
    np.testing.assert_allclose(fhog(x[1:2], 4), f[1:2], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(fhog(x + 0.3, 4), f, rtol=1e-4, atol=1e-5)
    # a vertical step edge votes into the horizontal-gradient bins only (0 and 9 degrees bins)
    edge = np.zeros((1, 16, 16), np.float32)
    edge[:, :, 8:] = 1.0
    g = fhog(edge, 4)[0, :18].sum(axis=(1, 2))
    assert g[0] > 0 and np.all(g[1:] == 0)


def test_rfft2_matches_numpy() -> None:
    x = np.random.default_rng(1).random((3, 13, 11)).astype(np.float32)
    np.testing.assert_allclose(rfft2(x), np.fft.rfft2(x), atol=1e-4)


def test_sampler_is_exact_and_subpixel() -> None:
    img = np.random.default_rng(2).random((60, 80)).astype(np.float32)
    s = Sampler(img)
    np.testing.assert_allclose(s.sample(30.0, 20.0, 20, 10, 20, 10), img[15:25, 20:40])
    half = (img[15:25, 20:40] + img[15:25, 21:41]) / 2
    np.testing.assert_allclose(s.sample(30.5, 20.0, 20, 10, 20, 10), half, atol=1e-6)
    # shrinking 4x reads a pyrDown level: a linear ramp must still be sampled where it is
    yy, xx = np.mgrid[0:200, 0:300].astype(np.float32)
    ramp = Sampler(xx * 0.5 + yy * 0.25)
    for shrink in (1, 2, 4, 8):
        out = ramp.sample(150.0, 100.0, 16 * shrink, 16 * shrink, 16, 16)
        assert abs(out[7:9, 7:9].mean() - (149.5 * 0.5 + 99.5 * 0.25)) < 1e-3
    # far outside: the border is repeated, never an error
    assert s.sample(-100.0, -100.0, 30, 30, 15, 15).shape == (15, 15)


@pytest.mark.parametrize("name", NAMES)
def test_follows_translating_target(name: str) -> None:
    frames, gt = translating_sequence()
    boxes = run(make(name), frames, gt)
    assert iou(boxes, gt).mean() > 0.5


@pytest.mark.parametrize("name", ["dsst", "fdsst"])  # mosse-np has no scale estimate
@pytest.mark.parametrize("zoom", [1.5, 1.0 / 1.5])
def test_scale_follows_zoom(name: str, zoom: float) -> None:
    frames, gt = zoom_sequence(zoom=zoom)
    boxes = run(make(name), frames, gt)
    ratio = np.sqrt(boxes[-1, 2] * boxes[-1, 3] / (gt[-1, 2] * gt[-1, 3]))
    assert abs(ratio - 1.0) < 0.10, ratio
    assert iou(boxes, gt).mean() > 0.7


@pytest.mark.parametrize("name", NAMES)
def test_deterministic(name: str) -> None:
    frames, gt = translating_sequence(n=10)
    np.testing.assert_array_equal(run(make(name), frames, gt), run(make(name), frames, gt))


def test_large_target_downsampled() -> None:
    frames, gt = translating_sequence(n=10)
    small = make("dsst", translation_model_max_area="400")
    boxes = run(small, frames, gt)
    assert small.resize < 1.0 and iou(boxes, gt).mean() > 0.5


def test_region_sampler_equals_full_frame_sampler() -> None:
    """Cutting the frame before building the pyramid changes no sample, borders included."""
    rng = np.random.default_rng(4)
    frame = rng.integers(0, 256, (150, 230, 3), dtype=np.uint8)
    full = Sampler(frame)
    for _ in range(60):
        cx, cy = rng.uniform(-30, 260), rng.uniform(-30, 180)
        w, h = rng.uniform(8, 160, 2)
        region = RegionSampler(frame, cx, cy, w / 2, h / 2, max(w / 12, h / 10))
        np.testing.assert_array_equal(region.sample(cx, cy, w, h, 12, 10),
                                      full.sample(cx, cy, w, h, 12, 10))
