"""stt_mdnet end to end: tracking a synthetic moving textured target, determinism, registry."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from stt_mdnet.config import OursParams

from stt_bench.boxes import iou


def _sequence(n: int = 60, size: tuple[int, int] = (160, 120), seed: int = 0
              ) -> tuple[list[np.ndarray], np.ndarray]:
    """A 28x22 checker-textured patch gliding over a smooth noise background."""
    rng = np.random.default_rng(seed)
    w_img, h_img = size
    coarse = rng.uniform(40, 200, (h_img // 8 + 2, w_img // 8 + 2, 3))
    background = np.kron(coarse, np.ones((8, 8, 1)))[:h_img, :w_img]
    tw, th = 28, 22
    yy, xx = np.mgrid[0:th, 0:tw]
    checker = ((yy // 4 + xx // 4) % 2).astype(float)
    patch = np.stack([255 * checker, 60 + 120 * (1 - checker), 30 * np.ones_like(checker)], -1)
    frames, boxes = [], []
    for i in range(n):
        t = i / n
        x = 20 + 90 * t + 6 * np.sin(6 * t)
        y = 30 + 50 * np.sin(3.1 * t)
        img = background.copy()
        xi, yi = int(round(x)), int(round(y))
        img[yi:yi + th, xi:xi + tw] = patch
        img += rng.normal(0, 4, img.shape)
        frames.append(np.clip(img, 0, 255).astype(np.uint8))
        boxes.append([xi, yi, tw, th])
    return frames, np.asarray(boxes, dtype=np.float64)


def _run(params: OursParams, seed: int = 0) -> np.ndarray:
    from stt_mdnet.tracker import MDNetTracker

    frames, gt = _sequence()
    tracker = MDNetTracker(params, seed=seed)
    tracker.init(frames[0], gt[0])
    out = [gt[0]]
    for f in frames[1:]:
        box, score = tracker.update(f)
        assert np.all(np.isfinite(box)) and isinstance(score, float)
        out.append(box)
    return np.asarray(out)


@pytest.fixture(scope="module")
def fast_params() -> OursParams:
    # few iterations, so a larger first-frame step than the paper's 1e-4
    torch.set_num_threads(max(1, min(2, torch.get_num_threads())))
    return OursParams(weights="random", maxiter_init=15, lr_init=1e-3, n_neg_init=1500,
                      n_bbreg=200)


@pytest.mark.slow
@pytest.mark.parametrize("backbone", ["mobilenetv2", "vggm"])
def test_tracks_synthetic_textured_target(fast_params: OursParams, backbone: str) -> None:
    _, gt = _sequence()
    boxes = _run(dataclasses.replace(fast_params, backbone=backbone))
    assert iou(boxes, gt).mean() > 0.6


def test_profiles_share_no_backbone_memory_format() -> None:
    """A fast (channels-last) tracker built first must not change the backbone a faithful
    one runs on: the boxes of a run may not depend on what else the process built."""
    from stt_mdnet.weights import build_network

    fast = build_network(OursParams(weights="random"))
    faithful = build_network(OursParams(weights="random", profile="faithful"))
    assert fast.backbone is not faithful.backbone
    conv = next(m for m in faithful.backbone.modules() if isinstance(m, torch.nn.Conv2d))
    assert conv.weight.is_contiguous()  # NCHW, as in a process that built only faithful
    again = build_network(OursParams(weights="random"))
    assert again.backbone is fast.backbone  # read once per format


def test_roi_geometry_follows_the_feature_map() -> None:
    """RT-MDNet's RoI for VGG-M ([lo, hi - 75], unpadded convs) and the same cells'
    receptive-field rule on padded MobileNetV2 (cell i centred on pixel 8 i)."""
    from stt_mdnet.tracker import MDNetTracker, _Scene

    box = np.array([[50.0, 40.0, 100.0, 80.0]])
    sc = _Scene(np.array([10.0, 20.0]), np.array([1.0, 1.0]), (300, 300))
    lo = np.array([50 - 10 - 10, 40 - 20 - 8])  # padding 1.2: 0.1 of the size each side
    hi = np.array([50 - 10 + 110, 40 - 20 + 88])
    for backbone, shift_lo, shift_hi in (("vggm", 0, -75), ("mobilenetv2", 37, -38)):
        tracker = MDNetTracker(OursParams(weights="random", backbone=backbone), seed=0)
        rois = tracker._rois(box, sc).numpy()[0]
        assert np.allclose(rois, np.r_[lo + shift_lo, hi + shift_hi])


@pytest.mark.slow
def test_deterministic_under_seed(fast_params: OursParams) -> None:
    from stt_mdnet.tracker import MDNetTracker

    frames, gt = _sequence(n=12)
    runs = []
    for _ in range(2):
        tracker = MDNetTracker(fast_params, seed=5)
        tracker.init(frames[0], gt[0])
        runs.append(np.asarray([tracker.update(f)[0] for f in frames[1:]]))
    assert np.array_equal(runs[0], runs[1])


def test_registry_lists_three_trackers() -> None:
    from stt_mdnet import plugin

    specs = {s.name: s for s in plugin.stt_bench_trackers()}
    assert set(specs) == {"ours", "rtmdnet", "ours-noinst"}
    tracker = specs["rtmdnet"].factory(specs["rtmdnet"].params(weights="random"), 0)
    assert tracker.params.loss == "ce" and tracker.name == "rtmdnet"


def test_ridge_fc6_separates_the_first_frames_samples() -> None:
    """init_fc6=ridge: before any iteration, the positive logit (the tracker's score) is
    higher on the first frame's positives than on its negatives, and the fit is repeatable."""
    from stt_mdnet.tracker import MDNetTracker

    tracker = MDNetTracker(OursParams(weights="random", init_fc6="ridge"), seed=0)
    rng = np.random.default_rng(0)
    dim = tracker.net.in_dim
    centre = torch.tensor(rng.uniform(0, 1, dim), dtype=torch.float32)
    pos = centre + 0.1 * torch.tensor(rng.standard_normal((40, dim)), dtype=torch.float32)
    neg = torch.tensor(rng.uniform(0, 1, (160, dim)), dtype=torch.float32)
    tracker._fit_fc6(pos, neg)
    with torch.no_grad():
        score = tracker.net.fc(torch.cat([pos, neg]))[:, 1]
    assert score[:40].min() > score[40:].max()
    assert score[:40].mean() > 0 > score[40:].mean()
    first = tracker.net.branch_weight.detach().clone()
    tracker._fit_fc6(pos, neg)
    assert torch.equal(first, tracker.net.branch_weight)
    with pytest.raises(ValueError, match="init_fc6"):
        OursParams(init_fc6="lda")  # type: ignore[arg-type]


def test_scene_cap_scales_a_large_crop_down_about_its_centre() -> None:
    """``scene_max_px``: a scoring crop over the cap keeps its centre and aspect and shrinks
    to about that area (up to crop_quantum's rounding); a crop under it is untouched."""
    from stt_mdnet.tracker import MDNetTracker

    tracker = MDNetTracker(OursParams(weights="random"), seed=0)
    target = np.array([60.0, 20.0])
    wide = np.array([100.0, 100.0, 900.0, 300.0])
    free, capped = tracker._scene(wide, target), tracker._scene(wide, target, max_px=40_000)
    assert free.size[0] * free.size[1] > 4 * 40_000
    assert capped.size[0] * capped.size[1] <= 1.2 * 40_000
    shrink = capped.ratio / free.ratio
    assert shrink[0] == pytest.approx(shrink[1]) and shrink[0] < 1
    np.testing.assert_allclose(capped.origin + np.array(capped.size) / capped.ratio / 2,
                               free.origin + np.array(free.size) / free.ratio / 2)
    small = np.array([100.0, 100.0, 90.0, 30.0])
    kept, plain = tracker._scene(small, target, max_px=40_000), tracker._scene(small, target)
    assert kept.size == plain.size
    np.testing.assert_array_equal(kept.ratio, plain.ratio)
    np.testing.assert_array_equal(kept.origin, plain.origin)
    with pytest.raises(ValueError, match="scene_max_px"):
        OursParams(scene_max_px=-1)
