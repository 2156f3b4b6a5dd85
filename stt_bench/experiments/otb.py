"""OTB's experiments: OPE, TRE (20 start frames) and SRE (12 perturbed initial boxes), with
the toolkit's rules for start frames and shifted boxes (``splitSeqTRE.m``,
``shiftInitBB.m``)."""

from __future__ import annotations

import math

import numpy as np

from stt_bench.datasets.base import Sequence
from stt_bench.evaluation import matlab_colon
from stt_bench.experiments.base import Experiment, RunPlan

__all__ = ["OPE", "SRE", "SRE_SHIFTS", "TRE", "TRE_MIN_FRAMES", "TRE_SEGMENTS", "sre_box",
           "tre_starts"]


#: OTB's 12 SRE perturbations, in the toolkit's order (file suffixes _001 .. _012).
SRE_SHIFTS: tuple[str, ...] = ("left", "right", "up", "down", "topLeft", "topRight",
                               "bottomLeft", "bottomRight", "scale_8", "scale_9", "scale_11",
                               "scale_12")


TRE_SEGMENTS = 20


TRE_MIN_FRAMES = 20  # the last start must leave this many frames to the end


def _matlab_round(x: np.ndarray | float) -> np.ndarray:
    """MATLAB's round: halves away from zero (numpy rounds them to even)."""
    x = np.asarray(x, dtype=np.float64)
    return np.sign(x) * np.floor(np.abs(x) + 0.5)


def _valid_gt(gt: np.ndarray) -> np.ndarray:
    """OTB's start-frame validity: all four numbers > 0 (NaN is not)."""
    with np.errstate(invalid="ignore"):
        return np.all(gt > 0, axis=1)


def tre_starts(sequence: Sequence, segments: int = TRE_SEGMENTS,
               min_frames: int = TRE_MIN_FRAMES) -> list[int]:
    """0-based start frames of OTB's TRE runs (``splitSeqTRE.m``).

    Candidates are all frames except the ``init_omit`` intervals and frames whose ground
    truth is not valid; the last candidate that leaves ``min_frames`` frames to the end is the
    last start; ``floor(1 : E/(segments-1) : E)`` plus E itself picks the starts among the
    first E candidates (MATLAB's colon, so duplicates are kept as the toolkit keeps them).
    """
    n = len(sequence)
    keep = np.ones(n, dtype=bool)
    for a, b in sequence.init_omit:  # 1-based, inclusive
        keep[max(a - 1, 0):max(b, 0)] = False
    keep &= _valid_gt(np.asarray(sequence.ground_truth, dtype=np.float64))
    candidates = np.flatnonzero(keep)  # 0-based frame numbers
    usable = np.flatnonzero(n - candidates >= min_frames)
    if usable.size == 0:
        return [int(candidates[0])] if candidates.size else [0]
    end = int(usable[-1]) + 1  # endSegIdx, 1-based position among the candidates
    picks = np.floor(matlab_colon(1.0, end / (segments - 1), float(end))).astype(int)
    picks = np.concatenate([picks, [end]])
    return [int(candidates[p - 1]) for p in picks]


def sre_box(box: np.ndarray, shift: str, image_w: int, image_h: int, origin: int = 1
            ) -> np.ndarray:
    """OTB's ``shiftInitBB``: ``box`` perturbed by ``shift`` and clipped to the image.

    The clipping moves a box that starts before the first pixel (``origin``: 1 for OTB's
    1-based coordinates, 0 for VOT's) and trims one that ends past the last, as the toolkit.
    """
    x, y, w, h = (float(v) for v in np.asarray(box, dtype=np.float64).reshape(4))
    cx, cy = x + w / 2.0, y + h / 2.0
    br_x, br_y = x + w - 1.0, y + h - 1.0
    rnd = _matlab_round
    if shift.startswith("scale_"):
        ratio = int(shift.split("_")[1]) / 10.0
        sw, sh = ratio * w, ratio * h
        x, y, w, h = (float(v) for v in rnd(np.array([cx - sw / 2, cy - sh / 2, sw, sh])))
    elif shift == "left":
        x -= math.ceil(0.1 * w)
    elif shift == "right":
        x += math.ceil(0.1 * w)
    elif shift == "up":
        y -= math.ceil(0.1 * h)
    elif shift == "down":
        y += math.ceil(0.1 * h)
    elif shift in ("topLeft", "topRight", "bottomLeft", "bottomRight"):
        if shift in ("topLeft", "bottomLeft"):
            x = float(rnd(x - 0.1 * w))
        else:
            br_x = float(rnd(br_x + 0.1 * w))
        if shift in ("topLeft", "topRight"):
            y = float(rnd(y - 0.1 * h))
        else:
            br_y = float(rnd(br_y + 0.1 * h))
        w, h = br_x - x + 1.0, br_y - y + 1.0
    else:
        raise ValueError(f"unknown SRE shift {shift!r}; expected one of {', '.join(SRE_SHIFTS)}")
    first = float(origin)
    last_x, last_y = image_w - 1.0 + first, image_h - 1.0 + first
    x, y = max(x, first), max(y, first)
    if x + w - 1.0 > last_x:
        w = last_x - x + 1.0
    if y + h - 1.0 > last_y:
        h = last_y - y + 1.0
    return np.array([x, y, w, h], dtype=np.float64)


class OPE(Experiment):
    """One-pass evaluation: frame 1, ground-truth box, to the end."""

    name = "ope"
    TITLE = "OPE"

    @property
    def folder(self) -> str:
        return ""

    def plan(self, sequence: Sequence) -> list[RunPlan]:
        return [RunPlan(1, 0, np.asarray(sequence.ground_truth[0], dtype=np.float64))]


class TRE(Experiment):
    """OTB temporal robustness: 20 start frames, each run to the end of the sequence."""

    name = "tre"
    TITLE = "TRE"

    def plan(self, sequence: Sequence) -> list[RunPlan]:
        gt = np.asarray(sequence.ground_truth, dtype=np.float64)
        return [RunPlan(i, s, gt[s].copy(), f"start {sequence.start_frame + s}")
                for i, s in enumerate(tre_starts(sequence), start=1)]


class SRE(Experiment):
    """OTB spatial robustness: 12 perturbed initial boxes on the OPE segment."""

    name = "sre"
    TITLE = "SRE"

    def plan(self, sequence: Sequence) -> list[RunPlan]:
        start = tre_starts(sequence)[0]
        w, h = sequence.frame_size()
        origin = int(sequence.meta.get("origin", 1))
        gt = np.asarray(sequence.ground_truth[start], dtype=np.float64)
        return [RunPlan(i, start, sre_box(gt, shift, w, h, origin), shift)
                for i, shift in enumerate(SRE_SHIFTS, start=1)]
