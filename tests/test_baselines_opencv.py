"""The OpenCV wrappers: registration, parameters, lost handling and a translating target."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest
from stt_opencv import plugin, wrappers

from stt_bench.boxes import iou
from stt_bench.contract.tracker import ParameterError, TrackerSpec, build_params
from tests.targets import translating_sequence

# The classic trackers; nano and vit need model files (tested below).
NAMES = [n for n in wrappers.AVAILABLE
         if not issubclass(wrappers.TRACKER_CLASSES[n], wrappers.ModelFileTracker)]
NANO = Path(__file__).resolve().parents[2] / "shared" / "models" / "nanotrack-v2"
NANO_FILES = {"backbone": str(NANO / "nanotrack_backbone_sim.onnx"),
              "neckhead": str(NANO / "nanotrack_head_sim.onnx")}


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
    assert names == list(wrappers.AVAILABLE) and len(set(names)) == len(names)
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


def test_model_trackers_without_files_are_unavailable_in_one_line(tmp_path: Path) -> None:
    specs = {s.name: s for s in plugin.stt_bench_trackers()}
    assert {"nano", "vit"} <= set(specs)
    nano = specs["nano"].unavailable(build_params(specs["nano"]))
    assert nano.startswith("needs --set nano.backbone=PATH") and "nano.neckhead=PATH" in nano
    assert "\n" not in nano
    assert "vit.net=PATH" in specs["vit"].unavailable(build_params(specs["vit"]))
    missing = str(tmp_path / "none.onnx")
    reason = specs["nano"].unavailable(build_params(specs["nano"], {"backbone": missing,
                                                                     "neckhead": missing}))
    assert reason.startswith("model file not found") and missing in reason
    with pytest.raises(ParameterError, match="tracking_score_threshold"):
        build_params(specs["vit"], {"tracking_score_threshold": "2"})


@pytest.mark.skipif(not NANO.is_dir(), reason="needs ../shared/models/nanotrack-v2")
def test_nano_follows_and_repeats_with_its_model_files() -> None:
    frames, gt = translating_sequence()
    boxes, confs = run("nano", frames, gt, **NANO_FILES)
    assert iou(boxes, gt).mean() > 0.5
    assert all(0.0 <= c <= 1.0 for c in confs) and max(confs[1:]) < 1.0  # its own score
    again, _ = run("nano", frames, gt, **NANO_FILES)
    np.testing.assert_array_equal(boxes, again)
