"""Scoring stored results: find them, check them and evaluate them, per experiment.

The evaluation step of the pipeline (results on disk -> scores); the reports only format
what these functions return. Which scoring an experiment gets is decided by the analyses
below, each saying whether it is :meth:`Analysis.compatible` with an experiment from what the
experiment declares (its ``kind`` and result layout), as vot-toolkit's analyses do: a
third-party experiment is scored without a line changing here."""

from __future__ import annotations

import math
import os
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from stt_bench.datasets.base import Dataset
from stt_bench.evaluation import (
    DEFAULT_RESAMPLES,
    DEFAULT_SEED,
    DatasetIndex,
    EvaluationResult,
    PaddingWarning,
    TrackerEvaluation,
    assemble,
    evaluate,
    evaluate_tracker,
    padding_rule,
)
from stt_bench.experiments.base import Experiment
from stt_bench.experiments.catalog import make_experiment
from stt_bench.results.discovery import LazyBoxes, TrackerResults, find_results, load_results
from stt_bench.results.store import ResultFileError, ResultStore

__all__ = ["ANALYSES", "Analysis", "ExperimentScores", "OnePassAnalysis", "RunsAnalysis",
           "VotAnalysis", "analysis_for", "evaluate_experiment", "evaluate_results",
           "experiments_found", "score"]


def _check_lengths(dataset: Dataset, tr: TrackerResults, preset: str = "otb") -> list[str]:
    """Errors for longer result files, warnings (naming the file and the preset's padding
    rule) for shorter ones."""
    notes: list[str] = list(tr.notes)
    for seq, boxes in tr.boxes.items():
        n_gt = len(dataset[seq])
        path = tr.files[seq]
        if len(boxes) > n_gt:
            raise ResultFileError(
                f"{path}: {len(boxes)} boxes but sequence {seq!r} has {n_gt} ground-truth "
                f"rows (frames {dataset[seq].start_frame}-"
                f"{dataset[seq].start_frame + n_gt - 1}); a result may not be longer")
        if len(boxes) < n_gt:
            notes.append(f"{path}: {len(boxes)} boxes for {n_gt} ground-truth rows; "
                         + padding_rule(preset, n_gt - len(boxes)))
    return notes


def evaluate_results(dataset: Dataset, results_dir: Path, *, trackers: list[str] | None = None,
                     precision_threshold: float | None = None, preset: str = "otb",
                     cache: bool = True
                     ) -> tuple[EvaluationResult, dict[str, TrackerResults], list[str]]:
    """Find, check and evaluate the stored results; returns (result, found, notes).

    With ``cache`` (and unless ``STT_BENCH_EVAL_CACHE=off``), a tracker whose files are
    unchanged since an earlier call is not read again: its evaluation comes from
    :mod:`stt_bench.evaluation.cache` and its boxes are read lazily, when a figure needs them.
    """
    from stt_bench.evaluation.cache import EvaluationCache, cache_enabled

    found = find_results(dataset, Path(results_dir), trackers, load=False)
    index = DatasetIndex.build(dataset, preset, precision_threshold)
    store = EvaluationCache(index) if cache and cache_enabled() else None
    skipped: list[str] = []
    per_tracker: dict[str, list[str]] = {}
    evaluated: dict[str, TrackerEvaluation] = {}
    eval_notes: list[str] = []
    keys: dict[str, str | None] = {}
    fresh: list[str] = []
    for name, tr in found.items():
        key = keys[name] = store.key(tr) if store is not None else None
        hit = store.get(key) if store is not None else None
        if hit is not None:
            evaluated[name], per_tracker[name], tr.fps = hit
            tr.boxes = LazyBoxes(tr, dataset)
        else:
            fresh.append(name)
    for name, outcome in zip(fresh, _evaluate_fresh(found, fresh, dataset, index, preset),
                             strict=True):
        if isinstance(outcome, ResultFileError):  # unreadable: the rest go on
            if trackers:
                raise outcome
            del found[name], keys[name]
            skipped.append(f"tracker {name!r} left out: {outcome}")
            continue
        evaluated[name], per_tracker[name], notes_of = outcome
        eval_notes += notes_of
        if store is not None:
            store.put(keys[name], evaluated[name], per_tracker[name], found[name].fps)
    evaluated = {name: evaluated[name] for name in found if name in evaluated}
    per_tracker = {name: per_tracker[name] for name in found if name in per_tracker}
    notes = skipped + [n for ns in per_tracker.values() for n in ns]
    # the bootstrap columns are the costliest part of a cached report: cached as well
    sig_key = store.significance_key(keys, DEFAULT_RESAMPLES, DEFAULT_SEED) \
        if store is not None else None
    columns = store.get_object(sig_key) if store is not None else None
    result = assemble(index, evaluated, notes + _timing_notes(found) + eval_notes,
                      significance_columns=columns)
    if store is not None and columns is None:
        store.put_object(sig_key, result.significance)
    return result, found, notes


def _evaluate_fresh(found: dict[str, TrackerResults], names: list[str], dataset: Dataset,
                    index: DatasetIndex, preset: str
                    ) -> list[tuple[TrackerEvaluation, list[str], list[str]] | ResultFileError]:
    """Read and score the trackers ``names`` (no cached evaluation), two at a time where
    there are two cores: the parse (pandas) and numpy's passes release the GIL, and a
    LaSOT-size report is most of its time here. Each outcome is (evaluation, the tracker's
    notes, the evaluation's notes), or the ResultFileError that left the tracker unread, in
    ``names`` order; any other error is raised for the first tracker in that order, as a
    one-at-a-time loop would raise it."""
    from concurrent.futures import ThreadPoolExecutor

    def one(name: str) -> tuple[TrackerEvaluation, list[str], list[str]] | ResultFileError:
        tr = found[name]
        try:
            load_results(tr, dataset)
        except ResultFileError as exc:
            return exc
        notes = _check_lengths(dataset, tr, preset)
        eval_notes: list[str] = []
        evaluation = evaluate_tracker(index, name, tr.boxes, fps=tr.fps,
                                      failed=list(tr.failed), notes=eval_notes)
        return evaluation, notes, eval_notes

    workers = min(len(names), os.cpu_count() or 1, 2)
    # padding is reported by _check_lengths, naming the file; the filter is process-wide,
    # so it is set once around all the workers
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PaddingWarning)
        if workers <= 1:
            return [one(name) for name in names]
        with ThreadPoolExecutor(workers, thread_name_prefix="stt-eval") as pool:
            return list(pool.map(one, names))


def _timing_notes(found: dict[str, TrackerResults]) -> list[str]:
    """A warning per tracker whose FPS comes from jobs that shared a host (run.json)."""
    import json

    notes = []
    for name, tr in found.items():
        manifest = Path(tr.directory) / "run.json"
        try:
            doc = json.loads(manifest.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        concurrent = int((doc.get("executor") or {}).get("concurrent_per_host", 1) or 1)
        if concurrent > 1:
            notes.append(f"{name}: its FPS comes from up to {concurrent} jobs that ran at once "
                         f"on one host ({manifest}); they slow each other down, so rerun with "
                         "--jobs 1 or --timing serial for speed figures")
    return notes


def evaluate_experiment(dataset: Dataset, results_dir: Path, experiment: Experiment, *,
                        trackers: list[str] | None = None,
                        precision_threshold: float | None = None, preset: str = "otb"
                        ) -> tuple[EvaluationResult, list[str]]:
    """Evaluate the stored runs of a TRE / SRE / real-time experiment; (result, notes).

    TRE and SRE pool each sequence's runs as the OTB toolkit does; a real-time run is scored
    like OPE on the boxes reported at each frame, with the experiment's extra columns (for
    real-time: the frames the tracker saw and the share of those it finished after their
    deadline).
    """
    from stt_bench.results.runs import collect_runs

    found = collect_runs(dataset, Path(results_dir), experiment, trackers)
    notes = [f"{name}: {len(r.incomplete)} sequence(s) with runs missing, not scored: "
             + ", ".join(f"{s} ({k} missing)" for s, k in sorted(r.incomplete.items()))
             for name, r in found.items() if r.incomplete]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = evaluate(
            dataset, {t: r.runs for t, r in found.items()}, preset=preset,
            precision_threshold=precision_threshold, fps={t: r.fps for t, r in found.items()},
            failed={t: list(r.failed) for t, r in found.items()}, experiment=experiment.title)
    if experiment.extra_columns:  # e.g. real-time: frames seen, late
        def mean(values: dict[str, float]) -> float:
            return 100.0 * sum(values.values()) / len(values) if values else float("nan")

        result.extra_columns = {
            title: {t: mean(r.extras.get(key, {})) for t, r in found.items()}
            for key, title in experiment.extra_columns.items()}
        result.sequence_extras = {
            t: {key: dict(r.extras.get(key, {})) for key in experiment.extra_columns}
            for t, r in found.items()}
    result.warnings = notes + result.warnings
    return result, notes


def experiments_found(dataset: Dataset, results_dir: Path) -> list[Experiment]:
    """The experiments with results for ``dataset`` under ``results_dir`` (OPE first), each
    rebuilt with the settings its manifest recorded (real-time fps, VOT repetitions ...)."""
    import json

    from stt_bench.errors import RegistryError

    store = ResultStore(Path(results_dir))
    found: dict[str, Experiment] = {}
    ope = False
    for tracker in store.trackers(dataset.name):
        base = store.tracker_dir(dataset.name, tracker)
        ope = ope or any(p.suffix == ".txt" for p in base.iterdir())
        for manifest in sorted(base.glob("*/run.json")):
            if manifest.parent.name in found:
                continue
            try:
                doc = json.loads(manifest.read_text(encoding="utf-8"))
                exp = make_experiment(doc["experiment"], **doc.get("experiment_options", {}))
            except (ValueError, KeyError, TypeError, RegistryError):
                continue  # not an experiment's folder (an unreadable manifest, a plugin gone)
            if exp.folder == manifest.parent.name:
                found[exp.folder] = exp
    return ([make_experiment("ope")] if ope else []) + [found[k] for k in sorted(found)]


# --- analyses: which scoring an experiment gets ------------------------------------------


@dataclass
class ExperimentScores:
    """One experiment's stored runs, scored: ``result`` is an :class:`EvaluationResult`
    (box experiments) or a :class:`~stt_bench.evaluation.vot_scoring.VotEvaluation`;
    ``found`` the one-pass result files found (for the qualitative figure), else None."""

    experiment: Experiment
    analysis: Analysis
    result: Any
    found: dict[str, TrackerResults] | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def empty(self) -> bool:
        return not self.result.trackers

    @property
    def failed(self) -> bool:
        return any(t.failed for t in self.result.trackers.values())


class Analysis(ABC):
    """Scores the stored runs of the experiments it is compatible with."""

    name: ClassVar[str] = ""

    @classmethod
    @abstractmethod
    def compatible(cls, experiment: Experiment) -> bool:
        """Whether this analysis can score ``experiment``'s stored runs."""

    @abstractmethod
    def score(self, dataset: Dataset, results_dir: Path, experiment: Experiment, *,
              trackers: list[str] | None, precision_threshold: float | None, preset: str,
              cache: bool) -> ExperimentScores:
        """Every tracker's stored runs of ``experiment``, scored."""

    def looked_for(self, dataset: Dataset, experiment: Experiment) -> str:
        """Where the results were looked for, for the "nothing found" line."""
        return (f"<results>/{dataset.name}/<tracker>/{experiment.folder}/<seq>/"
                "<seq>_001.txt")


class OnePassAnalysis(Analysis):
    """One box per frame from frame 1, stored at the tracker's folder: OPE in our layout or
    any other toolkit's (got10k, pysot, pytracking, OTB .mat); scores cached by their files."""

    name = "one-pass"

    @classmethod
    def compatible(cls, experiment: Experiment) -> bool:
        return experiment.kind == "boxes" and not experiment.folder

    def score(self, dataset: Dataset, results_dir: Path, experiment: Experiment, *,
              trackers: list[str] | None, precision_threshold: float | None, preset: str,
              cache: bool) -> ExperimentScores:
        result, found, notes = evaluate_results(
            dataset, results_dir, trackers=trackers, precision_threshold=precision_threshold,
            preset=preset, cache=cache)
        if any(s.meta.get("layout") == "got10k" for s in dataset):
            notes = notes + _got10k_columns(dataset, result, found)
        return ExperimentScores(experiment, self, result, found, notes)

    def looked_for(self, dataset: Dataset, experiment: Experiment) -> str:
        return ("<results>/<dataset>/<tracker>/<seq>.txt and the got10k, pysot, pytracking "
                "and OTB .mat layouts")


def _got10k_columns(dataset: Dataset, result: EvaluationResult,
                    found: dict[str, TrackerResults]) -> list[str]:
    """GOT-10k's own scores beside the OTB-style ones: AO, SR0.5 and SR0.75 (percent), by
    its protocol (:mod:`stt_bench.evaluation.got10k_ao`); notes for what cannot be scored."""
    from stt_bench.evaluation.got10k_ao import evaluate_ao

    columns: dict[str, dict[str, float]] = {"AO": {}, "SR0.5": {}, "SR0.75": {}}
    notes = []
    for name in result.trackers:
        tr = found.get(name)
        if tr is None:
            continue
        try:
            ao = evaluate_ao(dataset, tr.boxes)
        except ValueError as exc:  # GOT-10k scores whole runs only
            notes.append(f"{name}: no GOT-10k AO / SR ({exc})")
            ao = None
        for key, value in (("AO", "ao"), ("SR0.5", "sr50"), ("SR0.75", "sr75")):
            columns[key][name] = 100.0 * getattr(ao, value) if ao is not None else math.nan
    result.extra_columns = {**result.extra_columns, **columns}
    return notes


class RunsAnalysis(Analysis):
    """Runs of boxes in an experiment's own folder (TRE, SRE, real-time), pooled per
    sequence as the OTB toolkit pools them, plus the experiment's extra columns."""

    name = "runs"

    @classmethod
    def compatible(cls, experiment: Experiment) -> bool:
        return experiment.kind == "boxes"

    def score(self, dataset: Dataset, results_dir: Path, experiment: Experiment, *,
              trackers: list[str] | None, precision_threshold: float | None, preset: str,
              cache: bool) -> ExperimentScores:
        result, notes = evaluate_experiment(dataset, results_dir, experiment,
                                            trackers=trackers,
                                            precision_threshold=precision_threshold,
                                            preset=preset)
        return ExperimentScores(experiment, self, result, None, notes)


class VotAnalysis(Analysis):
    """VOT trajectories (1 / 2 / 0 codes and regions): accuracy, robustness and EAO as
    vot-toolkit computes them; the experiment provides burnin and the EAO interval."""

    name = "vot"

    @classmethod
    def compatible(cls, experiment: Experiment) -> bool:
        return experiment.kind == "vot"

    def score(self, dataset: Dataset, results_dir: Path, experiment: Experiment, *,
              trackers: list[str] | None, precision_threshold: float | None, preset: str,
              cache: bool) -> ExperimentScores:
        from stt_bench.evaluation.vot_scoring import evaluate_vot

        vot = evaluate_vot(dataset, Path(results_dir), experiment,  # type: ignore[arg-type]
                           trackers)
        return ExperimentScores(experiment, self, vot)


#: In order of preference: the first compatible analysis scores an experiment.
ANALYSES: tuple[type[Analysis], ...] = (OnePassAnalysis, VotAnalysis, RunsAnalysis)


def analysis_for(experiment: Experiment) -> Analysis:
    """The analysis that scores ``experiment`` (the first compatible one)."""
    for cls in ANALYSES:
        if cls.compatible(experiment):
            return cls()
    from stt_bench.errors import UsageError

    raise UsageError(f"no analysis can score experiment {experiment.name!r} (its kind "
                     f"{experiment.kind!r}); known kinds: boxes, vot")


def score(dataset: Dataset, results_dir: Path, experiment: Experiment, *,
          trackers: list[str] | None = None, precision_threshold: float | None = None,
          preset: str = "otb", cache: bool = True) -> ExperimentScores:
    """``experiment``'s stored runs under ``results_dir``, scored by its analysis."""
    return analysis_for(experiment).score(
        dataset, Path(results_dir), experiment, trackers=trackers,
        precision_threshold=precision_threshold, preset=preset, cache=cache)
