"""VOT's supervised (reset-based) analysis and its raw result files, as pure functions.

This reproduces vot-toolkit 0.9.0 (the Python toolkit, ``vot.analysis.supervised``,
``vot.analysis.failures``, ``vot.region.raster``, ``vot.region.io``, ``vot.tracker.results``)
and is checked against it by ``benchmarks/vot_crosscheck.py`` / ``tests/test_eval_vot.py``.
No code is taken from the toolkit; the definitions are:

Raw results (one line per frame of ``<seq>_001.txt``)
    ``1`` the tracker was (re)initialised on this frame, ``2`` failure on this frame (the
    predicted region had overlap 0 with the ground truth), ``0`` frame not tracked (skipped
    after a failure), otherwise the predicted region: a rectangle ``x,y,w,h``, a polygon
    ``x1,y1,x2,y2,x3,y3,...`` or a VOTS mask ``mX,Y,W,H,RLE...``; the toolkit's binary
    ``.bin`` files too. Polygons and masks are kept as they are (not reduced to a box), as is
    the ground truth's polygons. A region with a NaN reads as code ``0``, as vot-toolkit
    reads it.

Overlap (:func:`vot_overlap`, :mod:`stt_bench.regions`)
    vot-toolkit's rasterised IoU, not the continuous IoU of :func:`stt_bench.boxes.iou`:
    coordinates are taken as float32 (as the toolkit stores them) and rounded
    half-to-even; a box covers the pixels ``x .. x+w-1`` by ``y .. y+h-1`` (w, h count
    pixels), a polygon is scan-filled at integer rows, a mask is its pixels; both regions
    are clipped to the image (``bounds = (width, height)``), and IoU = |A and B| / |A or B|
    in pixels. A special entry or NaN region is an empty region whose bounding box is the
    single pixel (0, 0). Quirks kept for exact agreement: when the union of the two bounding
    boxes is at most one pixel wide or high the overlap is 1 (two empty regions are
    "identical"); when the clipped union is at most one pixel wide or high it is 0; without
    bounds and with a union reaching left of / above 0 the toolkit clips a rectangle's
    right/bottom edge in mixed coordinates, which is reproduced too. The same overlap
    detects failures in the run (:class:`stt_bench.experiments.vot.VotSupervised`), so a
    reset happens exactly where the toolkit's would.

Accuracy (:func:`accuracy`, vot ``compute_accuracy``)
    Mean overlap over the frames that hold a region, leaving out: failure frames, skipped
    frames (code 0, when ``ignore_unknown``), and ``burnin`` frames from each
    (re)initialisation *counting the initialisation frame itself* (burn-in 10 leaves out
    the init frame and the 9 after it; burn-in 0 leaves none out, and the init frame then
    counts with overlap 0). No frame left: accuracy 0 (not NaN). Ground-truth NaN frames
    are not left out: the toolkit reads them as an empty region, so they count with
    overlap 0 (1 if the tracker entry is also empty).

Robustness (:func:`robustness`, :func:`ar_robustness`)
    The number of failures (frames coded 2). For the AR plot the toolkit also reports
    ``exp(-sensitivity * failures / length)`` with sensitivity 30.

Per sequence and averaged (:func:`sequence_ar`, :func:`average_ar`)
    As ``AccuracyRobustness``: accuracy and failures are means over the repetitions of a
    sequence; ``AverageAccuracyRobustness`` weights each sequence by its frame count:
    ``A = sum(a_i n_i) / sum(n_i)``, ``F = sum(f_i n_i) / sum(n_i)``, the AR point's
    robustness is ``exp(-S F / L)`` with ``L = sum(n_i) / #sequences``.

EAO (:func:`eao_curve`, :func:`eao_score`, vot ``EAOCurve``/``EAOScore``)
    Every trajectory (every repetition of every sequence) is cut into segments: from each
    initialisation up to (not including) the failure that ends it, plus the last one to the
    end of the sequence if it ends without failure (a trajectory with no failure is one
    segment, the whole of it). Entry 0 of a segment is its init frame. A segment's average
    overlap at length ``j >= 1`` is ``mean(o[1..j])``; a segment that ended in a failure is
    padded with zeros to any length (it counts at every length), one that reached the end
    counts only for ``j < len(segment)``. The curve at ``j`` is the mean of the counted
    segments' averages, every segment weighing 1; the curve at 0 is the mean overlap of
    the init frames (0 in practice). The score is ``mean(curve[low : high + 1])`` (both ends
    included; a range past the curve's end is cut short, as numpy slicing does). The
    toolkit has no default interval: each stack sets it. VOT2017/VOT2018 (and their
    real-time experiments) use ``low=100, high=356``, VOT2015/2016 ``108, 371``, VOT2019
    ``46, 291``; we default to VOT2017/2018's. EAO uses bounded overlaps, no burn-in.

Result files (:func:`write_vot_trajectory`, :func:`read_vot_trajectory`)
    ``<results>/<tracker>/<experiment>/<sequence>/<sequence>_<rep:03d>.txt``, one line per
    frame: a code as an integer, a box as ``x,y,w,h`` with each value written as Python's
    ``str`` of the float32 value (``10.0``, ``10.100000381469727``), exactly as the toolkit
    writes them. Per-frame times go to ``<sequence>_<rep:03d>_time.value`` (seconds, one
    per line, an empty line where there is none); the MATLAB toolkit's
    ``<sequence>_time.txt`` (milliseconds, one column per repetition) is not written.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stt_bench.regions import (
    Bounds,
    Mask,
    Region,
    as_regions,
    rectangle_overlaps,
    region_overlaps,
)
from stt_bench.results.vot_files import (
    REGION,
    TrajectoryCodes,
    TrajectoryLike,
    VotTrajectory,
    as_trajectory,
)

__all__ = [
    "ARResult", "Bounds", "DEFAULT_BURNIN", "DEFAULT_EAO_HIGH", "DEFAULT_EAO_LOW",
    "DEFAULT_SENSITIVITY", "DEFAULT_SKIP_INITIALIZE", "REGION", "accuracy",
    "ar_robustness", "average_ar", "cumulative_failures", "eao_curve", "eao_score",
    "eao_segments", "robustness", "sequence_ar", "vot_overlap",
]


#: vot-toolkit's defaults (supervised stacks): burn-in, frames skipped after a failure,
#: AR sensitivity, EAO interval of VOT2017/VOT2018.
DEFAULT_BURNIN = 10


DEFAULT_SKIP_INITIALIZE = 5


DEFAULT_SENSITIVITY = 30.0


DEFAULT_EAO_LOW = 100


DEFAULT_EAO_HIGH = 356


GroundTruth = np.ndarray | Sequence


def _as_regions(regions: GroundTruth, n: int | None = None) -> np.ndarray | list[Region]:
    """Ground truth as (N, 4) boxes when it is boxes, else per-frame regions (polygons and
    masks kept as they are, NaN rows empty)."""
    arr: np.ndarray | None = None
    if isinstance(regions, np.ndarray):
        arr = regions.astype(np.float64)
    elif not any(r is None or isinstance(r, Mask) for r in regions):
        try:  # rows of one length: an array
            arr = np.asarray(regions, dtype=np.float64)
        except ValueError:
            arr = None
    if arr is not None:
        if arr.ndim == 1:
            arr = arr[None, :]
        if arr.ndim != 2 or not (arr.shape[1] == 4 or (arr.shape[1] >= 6
                                                       and arr.shape[1] % 2 == 0)):
            raise ValueError(f"expected regions of shape (N, 4) or (N, 2k), k >= 3, "
                             f"got {arr.shape}")
    out: np.ndarray | list[Region] = (as_regions(regions) if arr is None
                                      else arr if arr.shape[1] == 4 else as_regions(arr))
    if n is not None and len(out) != n:
        raise ValueError(f"ground truth has {len(out)} frames, the trajectory {n}")
    return out


def vot_overlap(a: GroundTruth, b: GroundTruth, bounds: Bounds = None) -> np.ndarray:
    """vot-toolkit's overlap of paired regions, optionally clipped to an image of
    ``bounds = (width, height)``: (N, 4) boxes (a row with a non-finite value is an empty
    region), (N, 2k) polygons, or per-frame region lists (see :mod:`stt_bench.regions`).

    This is what the toolkit uses both to detect failures (overlap <= 0) and in the analysis.
    """
    ra, rb = _as_regions(a), _as_regions(b)
    if isinstance(ra, np.ndarray) and isinstance(rb, np.ndarray):
        if ra.shape != rb.shape:
            raise ValueError(f"paired regions differ in shape: {ra.shape} vs {rb.shape}")
        return rectangle_overlaps(ra, rb, bounds)
    return region_overlaps(list(ra), list(rb), bounds)


def _overlaps(trajectory: VotTrajectory, gt: GroundTruth, bounds: Bounds) -> np.ndarray:
    """Per-frame overlap of a trajectory with its ground truth; code frames are empty regions."""
    regions = _as_regions(gt, len(trajectory))
    if isinstance(regions, np.ndarray) and not trajectory.shapes:
        return rectangle_overlaps(trajectory.boxes, regions, bounds)
    return region_overlaps(trajectory.regions(), list(regions), bounds)


def _accuracy_mask(codes: np.ndarray, burnin: int, ignore_unknown: bool) -> np.ndarray:
    """Frames that count for accuracy (see the module docstring)."""
    idx = np.arange(codes.size)
    last_init = np.maximum.accumulate(np.where(codes == TrajectoryCodes.INITIALIZATION, idx, -1))
    in_burnin = (last_init >= 0) & (idx - last_init < burnin)  # the init frame is in its burn-in
    mask = ~in_burnin & (codes != TrajectoryCodes.FAILURE)
    if ignore_unknown:
        mask &= codes != TrajectoryCodes.UNKNOWN
    return mask


def accuracy(trajectory: TrajectoryLike, gt: GroundTruth, burnin: int = DEFAULT_BURNIN,
             ignore_unknown: bool = True, bounds: Bounds = None) -> float:
    """Supervised accuracy of one run: mean :func:`vot_overlap` over the frames that count
    (not failures, not skipped when ``ignore_unknown``, not in the ``burnin`` frames from
    each initialisation, init frame included); 0.0 when no frame counts.

    ``gt``: (N, 4) boxes or (N, 2k) polygons, NaN rows where unknown, or per-frame regions.
    ``bounds``: (width, height) of the images; vot-toolkit clips to them by default
    (``bounded: true``), so pass them to match it.
    """
    if burnin < 0:
        raise ValueError(f"burnin must be >= 0, got {burnin}")
    traj = as_trajectory(trajectory)
    overlaps = _overlaps(traj, gt, bounds)
    mask = _accuracy_mask(traj.codes, burnin, ignore_unknown)
    return float(overlaps[mask].mean()) if mask.any() else 0.0


def robustness(trajectory: TrajectoryLike) -> int:
    """Number of failures (frames coded 2) of one run."""
    return int(np.count_nonzero(as_trajectory(trajectory).codes == TrajectoryCodes.FAILURE))


def ar_robustness(failures: float, length: float,
                  sensitivity: float = DEFAULT_SENSITIVITY) -> float:
    """The AR plot's robustness, ``exp(-sensitivity * failures / length)``."""
    return math.exp(-(float(failures) / float(length)) * sensitivity)


@dataclass(frozen=True)
class ARResult:
    """Accuracy, mean failure count, the AR plot's robustness and the frame count (for
    :func:`average_ar`: the mean frame count per sequence)."""

    accuracy: float
    failures: float
    robustness: float
    length: float


def sequence_ar(trajectories: Sequence[TrajectoryLike], gt: GroundTruth,
                burnin: int = DEFAULT_BURNIN, ignore_unknown: bool = True, bounds: Bounds = None,
                sensitivity: float = DEFAULT_SENSITIVITY) -> ARResult:
    """One sequence's AR over its repetitions (vot ``AccuracyRobustness``): accuracy and
    failures are the means over the runs (a run with no counted frame adds accuracy 0)."""
    if len(trajectories) == 0:
        raise ValueError("no trajectories for this sequence")
    trajs = [as_trajectory(t) for t in trajectories]
    regions = _as_regions(gt)
    acc = float(np.mean([accuracy(t, regions, burnin, ignore_unknown, bounds) for t in trajs]))
    fails = float(np.mean([robustness(t) for t in trajs]))
    length = len(regions)
    return ARResult(acc, fails, ar_robustness(fails, length, sensitivity), float(length))


def average_ar(results: Sequence[ARResult],
               sensitivity: float = DEFAULT_SENSITIVITY) -> ARResult:
    """Over sequences (vot ``AverageAccuracyRobustness``): accuracy and failures weighted by
    each sequence's frame count; robustness ``exp(-S F / L)`` with L the mean frame count."""
    if len(results) == 0:
        raise ValueError("no sequences")
    a = np.array([r.accuracy for r in results])
    f = np.array([r.failures for r in results])
    w = np.array([r.length for r in results])
    total = float(w.sum())
    fails = float((f * w).sum() / total)
    length = total / len(results)
    return ARResult(float((a * w).sum() / total), fails, ar_robustness(fails, length, sensitivity),
                    length)


def cumulative_failures(results: Sequence[ARResult]) -> float:
    """Sum over sequences of the mean failure count (vot ``CumulativeFailureCount``)."""
    return float(sum(r.failures for r in results))


def eao_segments(trajectory: TrajectoryLike, gt: GroundTruth,
                 bounds: Bounds = None) -> list[tuple[np.ndarray, bool]]:
    """The EAO segments of one run: (overlaps from an init frame on, ended-in-failure)."""
    traj = as_trajectory(trajectory)
    overlaps = _overlaps(traj, gt, bounds)
    fails, inits = traj.failures, traj.initializations
    if fails.size == 0:
        return [(overlaps, False)]  # the toolkit takes the whole run, whatever its first frame
    if inits.size < fails.size:
        raise ValueError(f"{fails.size} failures but only {inits.size} initialisations")
    # The i-th failure ends the segment that the i-th initialisation started.
    segments = [(overlaps[i:f], True) for i, f in zip(inits, fails, strict=False)]
    if inits.size > fails.size:
        segments.append((overlaps[inits[-1]:], False))
    return segments


def eao_curve(trajectories: Sequence[TrajectoryLike], gts: Sequence[GroundTruth],
              bounds: Sequence[Bounds] | Bounds = None) -> np.ndarray:
    """Expected average overlap per sequence length (vot ``EAOCurve``).

    ``trajectories[k]`` is one run on the sequence whose ground truth is ``gts[k]`` (pass a
    sequence's ground truth once per repetition) and whose image size is ``bounds[k]`` (or
    one (width, height) for all, or None for unbounded). Returns an array as long as the
    longest segment; entry j is the expected average overlap over j frames after the init.
    """
    if len(trajectories) == 0 or len(trajectories) != len(gts):
        raise ValueError(f"need one ground truth per trajectory, got {len(trajectories)} "
                         f"trajectories and {len(gts)} ground truths")
    if bounds is None or (len(bounds) == 2 and isinstance(bounds[0], int | float | np.number)):
        per_run: Sequence[Bounds] = [bounds] * len(trajectories)  # type: ignore[list-item]
    else:
        per_run = bounds  # type: ignore[assignment]
        if len(per_run) != len(trajectories):
            raise ValueError("need one bounds per trajectory")
    segments = [s for t, g, bd in zip(trajectories, gts, per_run, strict=True)
                for s in eao_segments(t, g, bd)]
    lengths = np.array([o.size for o, _ in segments])
    failed = np.array([f for _, f in segments])
    width = int(lengths.max())
    padded = np.zeros((len(segments), width))
    for row, (o, _) in enumerate(segments):
        padded[row, :o.size] = o
    # running[:, j] = mean(o[1..j]) for j >= 1 (failed segments continue with zeros);
    # column 0 keeps the init frame's own overlap, as the toolkit leaves it.
    running = padded.copy()
    running[:, 1:] = np.cumsum(padded[:, 1:], axis=1) / np.arange(1, width)
    counted = failed[:, None] | (np.arange(width)[None, :] < lengths[:, None])
    return (running * counted).sum(axis=0) / counted.sum(axis=0)


def eao_score(curve: np.ndarray | Sequence[float], low: int = DEFAULT_EAO_LOW,
              high: int = DEFAULT_EAO_HIGH) -> float:
    """Mean of the EAO curve over sequence lengths ``low .. high`` (both included), cut short
    at the curve's end; NaN when the curve is shorter than ``low + 1``."""
    if low < 0 or high < low:
        raise ValueError(f"expected 0 <= low <= high, got {low}, {high}")
    part = np.asarray(curve, dtype=np.float64)[low:high + 1]
    return float(part.mean()) if part.size else math.nan
