"""Scoring the stored runs of a VOT supervised experiment: accuracy, robustness and EAO per
tracker, with paired bootstrap intervals against the best."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stt_bench.datasets.base import Dataset
from stt_bench.evaluation import bootstrap_difference
from stt_bench.evaluation import vot as va
from stt_bench.experiments.vot import VotSupervised, vot_ground_truth
from stt_bench.results import vot_files as vf
from stt_bench.results.store import ResultStore
from stt_bench.results.timing import fps_summary

__all__ = ["VotEvaluation", "VotTracker", "evaluate_vot"]


@dataclass
class VotTracker:
    """One tracker's supervised runs, scored."""

    name: str
    sequences: list[str]
    per_sequence: list[va.ARResult]
    overall: va.ARResult
    eao: float
    eao_curve: np.ndarray
    fps: float
    failed: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)


@dataclass
class VotEvaluation:
    dataset: str
    n_sequences: int
    experiment: VotSupervised
    trackers: dict[str, VotTracker]
    #: tracker -> (Δaccuracy mean, low, high, Δfailures mean, low, high) vs the best by EAO
    significance: dict[str, tuple[float, ...] | None] = field(default_factory=dict)

    def ranking(self) -> list[str]:
        return sorted(self.trackers, key=lambda n: (-_finite(self.trackers[n].eao), n))


def _finite(v: float) -> float:
    return v if math.isfinite(v) else -math.inf


def evaluate_vot(dataset: Dataset, results_dir: Path, experiment: VotSupervised,
                 trackers: list[str] | None = None) -> VotEvaluation:
    """Score every tracker whose supervised runs are under ``results_dir``."""
    store = ResultStore(Path(results_dir))
    names = trackers if trackers is not None else store.trackers(dataset.name)
    out: dict[str, VotTracker] = {}
    for name in names:
        if not (store.tracker_dir(dataset.name, name) / experiment.folder).is_dir():
            continue
        seqs, per_seq, trajs, gts, bounds, speeds = [], [], [], [], [], []
        failed, missing = [], []
        for seq in dataset:
            runs = []
            for index in range(1, experiment.repetitions + 1):
                path = store.run_path(dataset.name, name, seq.name, experiment.folder, index)
                if not path.is_file() and path.with_suffix(".bin").is_file():
                    path = path.with_suffix(".bin")  # vot evaluate's binary results
                if store.run_path(dataset.name, name, seq.name, experiment.folder, index,
                                  ".error").is_file():
                    failed.append(seq.name)
                    break
                if not path.is_file():
                    break
                runs.append(vf.read_vot_trajectory(path))
                times = store.run_path(dataset.name, name, seq.name, experiment.folder, index,
                                       "_time.value")
                if times.is_file():
                    speeds.append(fps_summary(vf.read_vot_times(times))["fps"])
            if len(runs) < experiment.repetitions:
                if seq.name not in failed:
                    missing.append(seq.name)
                continue
            gt = vot_ground_truth(seq)  # polygons as the toolkit scores them
            bd = seq.frame_size()
            seqs.append(seq.name)
            per_seq.append(va.sequence_ar(runs, gt, burnin=experiment.burnin, bounds=bd))
            trajs += runs
            gts += [gt] * len(runs)
            bounds += [bd] * len(runs)
        if not seqs:
            continue
        curve = va.eao_curve(trajs, gts, bounds)
        finite = [s for s in speeds if math.isfinite(s)]
        out[name] = VotTracker(
            name, seqs, per_seq, va.average_ar(per_seq),
            va.eao_score(curve, experiment.eao_low, experiment.eao_high), curve,
            float(np.mean(finite)) if finite else math.nan, failed, missing)
    result = VotEvaluation(dataset.name, len(dataset), experiment, out)
    ranked = result.ranking()
    if ranked:
        ref = out[ranked[0]]
        pos = {s: i for i, s in enumerate(ref.sequences)}
        for name, t in out.items():
            common = [(i, pos[s]) for i, s in enumerate(t.sequences) if s in pos]
            if name == ref.name or not common:
                result.significance[name] = None
                continue
            diffs = np.array([[t.per_sequence[i].accuracy - ref.per_sequence[j].accuracy
                               for i, j in common],
                              [t.per_sequence[i].failures - ref.per_sequence[j].failures
                               for i, j in common]])
            mean, low, high = bootstrap_difference(diffs)
            result.significance[name] = (mean[0], low[0], high[0], mean[1], low[1], high[1])
    return result
