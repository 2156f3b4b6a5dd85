"""A third-party experiment: ``halves`` runs a tracker from the start of each sequence and
again from ``start_at`` of its length (does a tracker do as well when it starts late?).

Registered by the entry point ``ncc-halves`` (pyproject.toml), or with
``--plugin stt_ncc/experiment.py``; ``stt-bench run --experiment halves --set
halves.start_at=0.25 --trackers ncc`` runs, resumes, records and reports it like any of
stt-bench's own experiments."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import stt_bench
from stt_bench.contract import Experiment, ExperimentSpec, RunPlan


@dataclass(frozen=True)
class HalvesOptions:
    start_at: float = 0.5  # the second run starts at this fraction of the sequence


class Halves(Experiment):
    """Two one-pass runs per sequence: from frame 1, and from ``start_at`` of its length."""

    name = "halves"
    TITLE = "two halves"

    def __init__(self, start_at: float = 0.5) -> None:
        if not 0 < start_at < 1:
            raise ValueError(f"start_at must be in (0, 1), got {start_at}")
        self.start_at = float(start_at)

    def options(self) -> dict[str, float]:
        return {"start_at": self.start_at}

    def plan(self, sequence: stt_bench.Sequence) -> list[RunPlan]:
        gt = np.asarray(sequence.ground_truth, dtype=np.float64)
        later = int(len(sequence) * self.start_at)
        return [RunPlan(1, 0, gt[0].copy(), "start"), RunPlan(2, later, gt[later].copy(),
                                                              f"frame {later + 1}")]


@stt_bench.hookimpl
def stt_bench_experiments() -> list[ExperimentSpec]:
    return [ExperimentSpec("halves", lambda o: Halves(o.start_at), options=HalvesOptions,
                           description="two runs per sequence: from the start and the middle")]
