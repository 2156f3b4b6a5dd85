"""The Python API as functions: run, evaluate, report, load_tracker, load_dataset, track.

Each of run / evaluate / report is a thin wrapper around :class:`stt_bench.Benchmark`, the
bound object the command line itself builds, so a notebook and the CLI never behave
differently: the same dataset selection (a dataset with a ``test`` split is cut to it unless
``split="all"`` or ``sequences`` are named), the same experiments, executors and layout.

    import stt_bench
    summary = stt_bench.run(["kcf", "csrt"], "stt-synth", results="results")
    df = stt_bench.evaluate("results", "stt-synth")       # one row per tracker and sequence
    df.groupby("tracker").success_auc.mean()
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from stt_bench.benchmark import make_executor, select_dataset
from stt_bench.errors import UsageError
from stt_bench.execution.settings import DEFAULT_DATASET

if TYPE_CHECKING:
    import pandas as pd

    from stt_bench.contract.tracker import Tracker
    from stt_bench.datasets.base import Dataset
    from stt_bench.execution.executors.base import Executor
    from stt_bench.execution.runner import RunSummary
    from stt_bench.experiments.base import Experiment
    from stt_bench.registry import Registry

__all__ = ["DEFAULT_DATASET", "UsageError", "evaluate", "load_dataset", "load_tracker",
           "make_executor", "make_experiment", "report", "run", "select_dataset", "track"]


def _registry(plugins: Sequence[str] = ()) -> Registry:
    from stt_bench.registry import Registry, default_registry

    return Registry(list(plugins)) if plugins else default_registry()


def load_dataset(name: str, root: str | Path | None = None, *, split: str | None = "all",
                 sequences: Sequence[str] | None = None,
                 plugins: Sequence[str] = ()) -> Dataset:
    """A dataset by registered name (``stt-synth``, ``otb``, ...), from ``root`` if given.

    The whole dataset by default (``split="all"``); ``split=None`` applies run's rule (the
    test split where there is one), ``split="train"`` / ``"test"`` pick one.
    """
    return select_dataset(name, root=root, split=split, sequences=sequences,
                          registry=_registry(plugins))


def load_tracker(name: str, overrides: Mapping[str, Any] | None = None, seed: int = 0, *,
                 plugins: Sequence[str] = (), **params: Any) -> Tracker:
    """A fresh tracker by registered name, for one's own loop.

    Parameters as keywords (``load_tracker("csrt", padding=3.0)``) or as the ``--set``
    strings (``load_tracker("csrt", {"padding": "3"})``); both are checked by type.
    """
    values = {**dict(overrides or {}), **params}
    return _registry(plugins).make_tracker(name, values, seed)


def make_experiment(experiment: str | Experiment, fps: float | None = None, *,
                    options: Mapping[str, Any] | None = None,
                    plugins: Sequence[str] = ()) -> Experiment:
    """An experiment by registered name with ``options`` (``fps``: realtime's, ignored by
    experiments without one, as ``--fps`` always was); an Experiment is returned as is."""
    from stt_bench.benchmark import Benchmark

    if not isinstance(experiment, str):
        return experiment
    return Benchmark(experiment=experiment, options=options, fps=fps,
                     plugins=plugins).experiment


def run(trackers: Sequence[str] | str, dataset: str | Dataset = DEFAULT_DATASET, *,
        root: str | Path | None = None, split: str | None = None,
        sequences: Sequence[str] | None = None, experiment: str | Experiment = "ope",
        fps: float | None = None, options: Mapping[str, Any] | None = None,
        results: str | Path = "results",
        params: Mapping[str, Mapping[str, Any]] | None = None, seed: int = 0, jobs: int = 1,
        threads: int | None = None, executor: str | Executor = "local",
        scheduler: str | None = None, timing: str = "parallel", force: bool = False,
        progress: bool = True, plugins: Sequence[str] = (),
        command: list[str] | None = None, timeout_frame: float | None = 300.0,
        timeout_seq: float | None = None,
        memory_limit: float | str | None = "auto") -> RunSummary:
    """Run ``trackers`` on ``dataset`` under ``experiment`` and store the results.

    ``params[tracker]`` holds parameter overrides (values or ``--set`` strings), ``options``
    the experiment's (``fps`` is realtime's). Complete runs under ``results`` are skipped
    (resume) unless ``force``. On this machine the jobs run in ``jobs`` watched child
    processes: a tracker that gives no frame for ``timeout_frame`` seconds, or whose run
    exceeds ``timeout_seq``, or whose process uses more than ``memory_limit`` MiB
    (``"auto"``: 80% of the machine's memory), is killed and recorded as failed with its
    frame, and the run goes on (None: no limit). Returns the
    :class:`~stt_bench.execution.runner.RunSummary` (outcomes, failures, unavailable
    trackers). Same as ``Benchmark(dataset, ...).run(trackers, ...)``.
    """
    from stt_bench.benchmark import Benchmark

    bench = Benchmark(dataset, root=root, split=split, sequences=sequences,
                      experiment=experiment, options=options, fps=fps, results=results,
                      plugins=plugins)
    return bench.run(trackers, params=params, seed=seed, jobs=jobs, threads=threads,
                     executor=executor, scheduler=scheduler, timing=timing, force=force,
                     progress=progress, command=command, timeout_frame=timeout_frame,
                     timeout_seq=timeout_seq, memory_limit=memory_limit)


def evaluate(results: str | Path | Mapping[str, Mapping[str, Any]] = "results",
             dataset: str | Dataset = DEFAULT_DATASET, *, root: str | Path | None = None,
             split: str | None = None, sequences: Sequence[str] | None = None,
             experiment: str | Experiment = "ope", fps: float | None = None,
             options: Mapping[str, Any] | None = None,
             trackers: Sequence[str] | None = None, preset: str | None = None,
             precision_threshold: float | None = None,
             plugins: Sequence[str] = ()) -> pd.DataFrame:
    """Scores as a DataFrame: one row per tracker and sequence, the metrics as columns.

    ``results`` is a results folder, or ``{tracker: {sequence: boxes}}`` in memory (OPE).
    Columns: tracker, sequence, experiment, success_auc, precision (at the dataset's
    threshold, or ``precision_threshold``), norm_precision, op50, op75, fps, frames; a
    real-time experiment adds seen and late, vot-supervised gives accuracy, failures and the
    tracker's eao instead. Fractions in [0, 1]. Same as
    ``Benchmark(dataset, ...).evaluate(trackers, ...).to_frame()``.
    """
    from stt_bench.benchmark import Benchmark, frame_of

    bench = Benchmark(dataset, root=root, split=split, sequences=sequences,
                      experiment=experiment, options=options, fps=fps,
                      results=results if not isinstance(results, Mapping) else "results",
                      plugins=plugins)
    if isinstance(results, Mapping):  # boxes in memory: scored as one-pass runs
        from stt_bench.evaluation import evaluate as evaluate_boxes

        result = evaluate_boxes(bench.dataset, results,
                                preset=preset or bench.dataset.preset or "otb",
                                precision_threshold=precision_threshold)
        return frame_of(result, bench.experiment.name)
    return bench.evaluate(trackers, preset=preset,
                          precision_threshold=precision_threshold).to_frame()


def report(results: str | Path = "results", dataset: str | Dataset = DEFAULT_DATASET, *,
           root: str | Path | None = None, split: str | None = None,
           sequences: Sequence[str] | None = None, experiment: str | Experiment = "ope",
           fps: float | None = None, options: Mapping[str, Any] | None = None,
           trackers: Sequence[str] | None = None, fmt: str = "md",
           out: str | Path | None = None, preset: str | None = None,
           precision_threshold: float | None = None, plots: bool = True,
           stream: TextIO | None = None, log: TextIO | None = None,
           plugins: Sequence[str] = (), qualitative_sequences: Sequence[str] | None = None,
           qualitative_frames: Sequence[int] | None = None,
           qualitative_video: bool = False, per_sequence: bool = False,
           cache: bool = True) -> int:
    """Print the table of ``experiment`` in ``fmt``; with ``out``, write tables, plots and
    index.html for every experiment that has results, and the qualitative figure (the
    paper's Fig. 5) of ``qualitative_sequences`` at ``qualitative_frames`` (frame numbers as
    the images are numbered; default: where the trackers disagree most), with one mp4 per
    sequence if ``qualitative_video``. ``per_sequence`` prints the per-sequence table instead
    of the summary; ``cache=False`` scores every result file afresh instead of reusing the
    evaluation of unchanged files. Returns the exit status (0, or 1 when a tracker has
    failed sequences or nothing was found). :meth:`stt_bench.Benchmark.report` returns the
    same as data (a :class:`~stt_bench.benchmark.Report`)."""
    from stt_bench.benchmark import Benchmark

    bench = Benchmark(dataset, root=root, split=split, sequences=sequences,
                      experiment=experiment, options=options, fps=fps, results=results,
                      plugins=plugins)
    rep = bench.report(out, trackers=trackers, fmt=fmt, preset=preset,
                       precision_threshold=precision_threshold, plots=plots,
                       qualitative_sequences=qualitative_sequences,
                       qualitative_frames=qualitative_frames,
                       qualitative_video=qualitative_video, per_sequence=per_sequence,
                       cache=cache, log=log)
    (stream if stream is not None else sys.stdout).write(rep.text)
    return rep.status


def track(source: Any, tracker: str | Tracker, init_box: Any = None, **kwargs: Any) -> Any:
    """Live tracking: ``for result in stt_bench.track("clip.mp4", "csrt", [x, y, w, h]):``
    yields one :class:`stt_bench.live.session.LiveResult` per frame (the generator
    ``stt-bench track`` itself uses; keywords as :func:`stt_bench.live.session.track`:
    ``realtime``, ``params``, ...)."""
    from stt_bench.live.session import track as _track

    return _track(source, tracker, init_box, **kwargs)
