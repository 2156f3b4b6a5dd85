"""VOT's reset-based (supervised) experiment."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from stt_bench.boxes import valid_box
from stt_bench.contract.tracker import Tracker
from stt_bench.datasets.base import Sequence
from stt_bench.execution.loop import FramePrefetcher, timed_init, timed_update
from stt_bench.experiments.base import Experiment, RunPlan, RunRecord

__all__ = ["VotOptions", "VotSupervised", "vot_ground_truth"]


def vot_ground_truth(sequence: Sequence) -> np.ndarray | list[Any]:
    """The regions VOT scores a sequence against, as vot-toolkit has them: the polygons a
    VOT loader kept (``meta["regions"]``), else the (N, 4) boxes of ``ground_truth``."""
    regions = sequence.meta.get("regions")
    if regions is not None and len(regions) == len(sequence):
        return regions
    return np.asarray(sequence.ground_truth, dtype=np.float64)


@dataclass(frozen=True)
class VotOptions:
    """``--set vot-supervised.OPTION=VALUE``: vot-toolkit's supervised-stack settings."""

    skip: int = 5  # frames skipped after a failure before re-initialising
    burnin: int = 10  # frames after each initialisation left out of accuracy
    repetitions: int = 1  # runs per sequence (VOT runs 15 for stochastic trackers)
    eao_low: int = 100  # the EAO interval
    eao_high: int = 356


class VotSupervised(Experiment):
    """VOT's reset-based (supervised) protocol: a failure (overlap 0 with the ground truth)
    is recorded, and the tracker is initialised again ``skip`` frames later.

    Overlaps are vot-toolkit's (pixel IoU, bounded by the image) with the regions it has:
    the ground truth's polygons (:func:`vot_ground_truth`) against the tracker's box, so a
    failure is recorded on exactly the frame the toolkit's run records it; see
    :mod:`stt_bench.regions` and :mod:`stt_bench.evaluation.vot`, which also scores the runs
    (accuracy, robustness, EAO). The tracker is (re)initialised with the axis-aligned box of
    the region's float32 coordinates: what the toolkit holds and sends over TraX, and
    ``stt-bench serve`` gives the tracker the box of the polygon it gets.
    ``repetitions`` runs per sequence, each with its own seed (VOT runs 15 for stochastic
    trackers). The tracker's ``init`` is called again on each re-initialisation.
    """

    name = "vot-supervised"
    TITLE = "VOT supervised"
    kind = "vot"
    result_files: ClassVar[tuple[str, ...]] = ("", "_time.value")
    times_file: ClassVar[str] = "_time.value"

    def __init__(self, skip: int = 5, burnin: int = 10, repetitions: int = 1,
                 eao_low: int = 100, eao_high: int = 356) -> None:
        if skip < 1 or burnin < 0 or repetitions < 1 or not 0 <= eao_low <= eao_high:
            raise ValueError("vot-supervised: expected skip >= 1, burnin >= 0, repetitions "
                             f">= 1, 0 <= eao_low <= eao_high; got {skip}, {burnin}, "
                             f"{repetitions}, {eao_low}, {eao_high}")
        self.skip, self.burnin, self.repetitions = int(skip), int(burnin), int(repetitions)
        self.eao_low, self.eao_high = int(eao_low), int(eao_high)

    def options(self) -> dict[str, Any]:
        return {"skip": self.skip, "burnin": self.burnin, "repetitions": self.repetitions,
                "eao_low": self.eao_low, "eao_high": self.eao_high}

    def read_times(self, path: Path) -> np.ndarray:
        from stt_bench.results.vot_files import read_vot_times

        return read_vot_times(path)

    def plan(self, sequence: Sequence) -> list[RunPlan]:
        box = np.asarray(sequence.ground_truth[0], dtype=np.float64)
        return [RunPlan(i, 0, box) for i in range(1, self.repetitions + 1)]

    def execute(self, tracker: Tracker, sequence: Sequence, plan: RunPlan,
                on_frame: Callable[[], None] | None = None) -> RunRecord:
        from stt_bench.regions import as_regions, region_box, region_overlap
        from stt_bench.results.vot_files import (
            TrajectoryCodes,
            format_vot_times,
            format_vot_trajectory,
        )

        gt = np.asarray(sequence.ground_truth, dtype=np.float64)
        regions = as_regions(vot_ground_truth(sequence))
        bounds = sequence.frame_size()
        entries: list[Any] = []
        times = np.full(len(gt), np.nan)
        tracking, next_init = False, 0
        with FramePrefetcher(sequence, start=0) as frames:
            for k, image in enumerate(frames):
                if not tracking and k >= next_init:
                    if valid_box(gt[k]):  # (re)initialise on the first frame that can
                        # The box of the region as the toolkit holds it (float32), which
                        # is what a tracker it runs over TraX is given.
                        box = region_box(regions[k], stored=True)
                        times[k] = timed_init(tracker, image, box, k)
                        entries.append(int(TrajectoryCodes.INITIALIZATION))
                        tracking = True
                    else:
                        entries.append(int(TrajectoryCodes.UNKNOWN))
                        next_init = k + 1
                elif tracking:
                    box, _, times[k] = timed_update(tracker, image, k)
                    if region_overlap(box, regions[k], bounds) <= 0:
                        entries.append(int(TrajectoryCodes.FAILURE))
                        tracking, next_init = False, k + self.skip
                    else:
                        entries.append(tuple(float(v) for v in box))
                else:
                    entries.append(int(TrajectoryCodes.UNKNOWN))
                if on_frame is not None:
                    on_frame()
        files = {"_time.value": format_vot_times(times), "": format_vot_trajectory(entries)}
        return RunRecord(files, frames=len(gt), times=times)
