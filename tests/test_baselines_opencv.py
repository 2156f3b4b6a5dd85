"""The OpenCV wrappers: registration, parameters, lost handling and a translating target."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from stt_opencv import plugin, wrappers

from stt_bench.boxes import iou
from stt_bench.tracker import ParameterError, TrackerSpec, build_params
from tests.targets import translating_sequence

NAMES = list(wrappers.AVAILABLE)


def run(name: str, frames: list[np.ndarray], gt: np.ndarray, **overrides: str
        ) -> tuple[np.ndarray, list[float]]:
    spec = {s.name: s for s in plugin.stt_bench_trackers()}[name]
    tracker = spec.factory(build_params(spec, overrides), 0)
    tracker.init(frames[0], gt[0])
    boxes, confs = [gt[0]], [1.0]
    for frame in frames[1:]:
        box, conf = tracker.update(frame)
        assert isinstance(box, np.ndarray) and box.dtype == np.float64 and box.shape == (4,)
        boxes.append(box)
        confs.append(conf)
    return np.asarray(boxes), confs


def test_registers_what_opencv_offers() -> None:
    specs = plugin.stt_bench_trackers()
    assert all(isinstance(s, TrackerSpec) for s in specs)
    names = [s.name for s in specs]
    assert names == NAMES and len(set(names)) == len(names)
    # opencv-contrib 4.5.1+ offers all seven (main API or legacy)
    assert {"kcf", "csrt", "mosse", "mil", "medianflow", "tld", "boosting"} <= set(names)
    for s in specs:
        assert dataclasses.is_dataclass(s.params) and s.params.__dataclass_params__.frozen
        assert s.version


@pytest.mark.parametrize("name", NAMES)
def test_follows_translating_target(name: str) -> None:
    frames, gt = translating_sequence()
    boxes, _ = run(name, frames, gt)
    assert iou(boxes, gt).mean() > 0.5


def test_parameters_reach_opencv() -> None:
    spec = {s.name: s for s in plugin.stt_bench_trackers()}["medianflow"]
    tracker = spec.factory(build_params(spec, {"points_in_grid": "7", "win_size": "5"}), 0)
    frames, gt = translating_sequence(n=2)
    tracker.init(frames[0], gt[0])
    storage = cv2.FileStorage(".yml", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
    tracker._cv.write(storage)
    text = storage.releaseAndGetString()
    assert "pointsInGrid: 7" in text and "winSize: [ 5, 5 ]" in text


def test_bad_parameter_is_a_clear_error() -> None:
    spec = {s.name: s for s in plugin.stt_bench_trackers()}["kcf"]
    with pytest.raises(ParameterError, match="detect_tresh"):
        build_params(spec, {"detect_tresh": "0.1"})
    with pytest.raises(ParameterError, match="features"):
        build_params(spec, {"features": "rgb"})


def test_kcf_keeps_tracking_where_opencv_gives_up() -> None:
    """The target vanishes for 5 frames: with OpenCV's default threshold KCF declares it lost
    (and would stop moving and adapting); ours, without a threshold, never does."""
    frames, gt = translating_sequence(n=40)
    blank = frames[-1].copy()
    blank[:] = np.random.default_rng(1).integers(0, 256, blank.shape, dtype=np.uint8)
    frames = frames[:20] + [blank] * 5 + frames[20:]
    gt = np.concatenate([gt[:20], np.repeat(gt[19:20], 5, axis=0), gt[20:]])
    ours, ours_confs = run("kcf", frames, gt)
    assert min(ours_confs) == 1.0
    given_up, confs = run("kcf", frames, gt, detect_thresh="0.5")
    assert min(confs) == 0.0  # OpenCV declared it lost ...
    lost = [i for i, c in enumerate(confs) if c == 0.0]
    # ... and we returned the last good box instead of OpenCV's zeros
    assert np.all(given_up[lost[0]] == given_up[lost[0] - 1])
    assert iou(ours[-10:], gt[-10:]).mean() > 0.5


def test_bad_init_box() -> None:
    spec = {s.name: s for s in plugin.stt_bench_trackers()}["csrt"]
    tracker = spec.factory(spec.params(), 0)
    frames, _ = translating_sequence(n=1)
    with pytest.raises(ValueError, match="w, h > 0"):
        tracker.init(frames[0], np.array([10.0, 10.0, 0.0, 5.0]))


@pytest.mark.parametrize(
    "name", [n for n in NAMES if wrappers.TRACKER_CLASSES[n].deterministic])
def test_reruns_repeat(name: str) -> None:
    """Every tracker not marked otherwise gives the same boxes twice (MIL and TLD: OpenCV's
    samplers ignore cv2.setRNGSeed, see docs/trackers.md)."""
    frames, gt = translating_sequence(n=12)
    a, _ = run(name, frames, gt)
    b, _ = run(name, frames, gt)
    np.testing.assert_array_equal(a, b)
