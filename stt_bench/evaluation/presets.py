"""Evaluation presets: the OTB MATLAB toolkit's rules, and each other toolkit's as a preset.

A :class:`Preset` says how one toolkit turns boxes into per-frame errors (``docs/evaluation.md``
has the comparison table); the thresholds of the curves live here too."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

NORM_THRESHOLDS = np.arange(51, dtype=np.float64) / 100.0  # 0 .. 0.5 step 0.01
NORM_SCORE_AT = 0.2
DEFAULT_RESAMPLES = 10_000
DEFAULT_SEED = 0


def matlab_colon(start: float, step: float, stop: float) -> np.ndarray:
    """``start:step:stop`` as MATLAB builds it: the first half counted up from ``start``,
    the second half down from ``stop``, so both end points are exact (0:0.05:1 ends in 1.0)."""
    n = int(math.floor((stop - start) / step * (1 + 1e-12)))
    k = np.arange(n + 1, dtype=np.float64)
    out = start + k * step
    last = start + n * step
    half = (n + 1) // 2
    out[half:] = last - (n - k[half:]) * step
    return out


@dataclass(frozen=True)
class Preset:
    """How one toolkit turns boxes into per-frame errors (see the spec's comparison table).

    ``force_first``: frame 1 := ground truth. ``repair``: which bad predictions take the
    previous box ("otb": NaN or w<=0 or h<=0; "zero": w==0 or h==0 where the GT has no NaN
    (pytracking); "none"). ``reject``: NaN or negative w/h is an error (pytracking).
    ``iou_valid`` / ``center_valid``: which GT frames are scored ("all4": all four values > 0;
    "center": the GT centre's x and y > 0; "none"). ``invalid_center``: the centre error of an
    invalid frame (-1: a hit, as OTB; inf: a miss, as pytracking). ``iou_form``: "plus_one"
    (MATLAB's +1-pixel form), "eps" (continuous, union + eps, got10k), "plain" (continuous,
    pysot). ``pad``: how a short result file is completed (NaN rows repair to the last box in
    OTB; pytracking pads zeros after its repair step). ``repair_before_force``: the repair
    runs on the tracker's own boxes and frame 1 is replaced afterwards (the order of
    ``calcSeqErrRobust.m`` and pytracking; it matters only when frame 2 is bad and the saved
    frame 1 is not the ground truth). ``absent``: what a frame the benchmark flags as
    target absent (:attr:`Sequence.absent`) counts as ("keep": scored like any frame; "miss":
    a miss in every curve, still counted, as LaSOT's toolkit removes it from the hits but
    divides by the whole length). ``nan_gt``: "drop" leaves NaN ground-truth frames out of
    the counts and the frame total (got10k-toolkit's UAV123); "keep" scores them.
    ``zero_curves``: "drop" leaves a sequence whose curve is all zero out of that curve's
    average (and its scores), as the MATLAB toolkits' ``plotDrawSave.m`` does, each of the
    success, precision and normalised precision plots on its own; "keep" averages it in.
    """

    name: str
    description: str
    force_first: bool
    repair: Literal["otb", "zero", "none"]
    reject: bool
    iou_valid: Literal["all4", "none"]
    center_valid: Literal["all4", "center", "none"]
    invalid_center: float
    iou_form: Literal["plus_one", "eps", "plain"]
    success_thresholds: np.ndarray = field(repr=False, compare=False)
    pad: Literal["nan", "zero"] = "nan"
    repair_before_force: bool = False
    absent: Literal["keep", "miss"] = "keep"
    nan_gt: Literal["keep", "drop"] = "keep"
    zero_curves: Literal["keep", "drop"] = "keep"


PRESETS: dict[str, Preset] = {
    "otb": Preset(
        name="otb",
        description="OTB MATLAB toolkit v1.0: frame 1 = GT, NaN/w<=0/h<=0 -> previous box, "
                    "GT valid iff all 4 > 0 (invalid: success miss, precision hit)",
        force_first=True, repair="otb", reject=False, iou_valid="all4", center_valid="all4",
        invalid_center=-1.0, iou_form="plus_one", success_thresholds=matlab_colon(0, 0.05, 1),
        # calcSeqErrRobust.m repairs first, then sets rectMat(1,:) = rect_anno(1,:)
        repair_before_force=True,
    ),
    "got10k": Preset(
        name="got10k",
        description="got10k-toolkit ExperimentOTB: frame 1 = GT, no repair, no GT validity, "
                    "IoU / (union + eps)",
        force_first=True, repair="none", reject=False, iou_valid="none", center_valid="none",
        invalid_center=-1.0, iou_form="eps", success_thresholds=np.linspace(0, 1, 21),
    ),
    "pysot": Preset(
        name="pysot",
        description="pysot-toolkit OPEBenchmark: frame 1 as saved, no repair, GT valid iff all "
                    "4 > 0 for success and centre > 0 for precision (invalid: precision hit)",
        force_first=False, repair="none", reject=False, iou_valid="all4", center_valid="center",
        invalid_center=-1.0, iou_form="plain", success_thresholds=np.arange(0, 1.05, 0.05),
    ),
    "pytracking": Preset(
        name="pytracking",
        description="pytracking analysis: frame 1 = GT, zero w/h -> previous box, NaN or "
                    "negative size is an error, GT valid iff all 4 > 0 (invalid: miss in both)",
        force_first=True, repair="zero", reject=True, iou_valid="all4", center_valid="all4",
        invalid_center=math.inf, iou_form="plus_one", success_thresholds=np.arange(0, 1.05, 0.05),
        pad="zero", repair_before_force=True,
    ),
    "lasot": Preset(
        name="lasot",
        description="LaSOT toolkit (official): OTB rules (frame 1 = GT, NaN/w<=0/h<=0 -> "
                    "previous box, +1-pixel IoU), absent frames (full occlusion, out of view) "
                    "a miss in every curve over the whole length; normalised precision at 0.20; "
                    "a sequence whose curve is all zero left out of that curve's average",
        force_first=True, repair="otb", reject=False, iou_valid="all4", center_valid="all4",
        invalid_center=-1.0, iou_form="plus_one", success_thresholds=matlab_colon(0, 0.05, 1),
        repair_before_force=True, absent="miss", zero_curves="drop",
    ),
    "got10k-uav": Preset(
        name="got10k-uav",
        description="got10k-toolkit ExperimentUAV123: the got10k rules, NaN ground-truth "
                    "frames left out of the counts and the frame total",
        force_first=True, repair="none", reject=False, iou_valid="none", center_valid="none",
        invalid_center=-1.0, iou_form="eps", success_thresholds=np.linspace(0, 1, 21),
        nan_gt="drop",
    ),
}


def preset_named(preset: str | Preset) -> Preset:
    if isinstance(preset, Preset):
        return preset
    try:
        return PRESETS[preset]
    except KeyError:
        raise ValueError(f"unknown evaluation preset {preset!r} "
                         f"(choose one of: {', '.join(PRESETS)})") from None


def precision_thresholds(ranking_threshold: float) -> np.ndarray:
    """Integer pixel thresholds 0 .. max(50, ceil(ranking threshold))."""
    top = max(50, int(math.ceil(ranking_threshold)))
    return np.arange(top + 1, dtype=np.float64)
