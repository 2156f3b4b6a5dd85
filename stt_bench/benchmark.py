"""The Python API as a bound object: a dataset selection, an experiment and a results folder,
given once (as got10k's ``ExperimentOTB(root)`` is), then run, evaluated and reported.

    import stt_bench
    b = stt_bench.Benchmark("otb", root="~/data/OTB100", experiment="ope", results="results")
    b.run(["kcf", "csrt"])                       # a RunSummary; results on disk
    scores = b.evaluate()                        # an Evaluation
    scores.to_frame().groupby("tracker").success_auc.mean()
    rep = b.report("report/")                    # a Report: the table, the status, the files

The command line builds exactly this object (``stt-bench run`` is :meth:`Benchmark.run` then
:meth:`Benchmark.report`), so a notebook and the CLI never behave differently.
"""

from __future__ import annotations

import io
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from stt_bench.errors import UsageError
from stt_bench.execution.settings import (
    DEFAULT_DATASET,
    DatasetSelection,
    ExecutorSettings,
    ExperimentChoice,
    JobLimits,
    RunSettings,
)

if TYPE_CHECKING:
    import pandas as pd

    from stt_bench.datasets.base import Dataset
    from stt_bench.evaluation.scoring import ExperimentScores
    from stt_bench.execution.executors.base import Executor
    from stt_bench.execution.runner import RunSummary
    from stt_bench.experiments.base import Experiment
    from stt_bench.registry import Registry

__all__ = ["Benchmark", "Evaluation", "Report", "make_executor", "select_dataset"]

#: The columns of Evaluation.to_frame() for box experiments, in order.
FRAME_COLUMNS = ["tracker", "sequence", "experiment", "success_auc", "precision",
                 "norm_precision", "op50", "op75", "fps", "frames"]


@dataclass
class Evaluation:
    """Scores of one experiment's stored runs; :meth:`to_frame` gives one row per tracker
    and sequence. ``result`` is an :class:`~stt_bench.evaluation.EvaluationResult` (OPE,
    TRE, SRE, real-time) or a :class:`~stt_bench.evaluation.vot_scoring.VotEvaluation`."""

    scores: ExperimentScores

    @property
    def result(self) -> Any:
        return self.scores.result

    @property
    def experiment(self) -> Experiment:
        return self.scores.experiment

    def to_frame(self) -> pd.DataFrame:
        """Columns: tracker, sequence, experiment, success_auc, precision (at the dataset's
        threshold), norm_precision, op50, op75, fps, frames, plus the experiment's extras
        (real-time: seen, late); VOT: accuracy, failures, eao, frames. Fractions in [0, 1]."""
        return frame_of(self.result, self.experiment.name)


def frame_of(result: Any, experiment: str) -> pd.DataFrame:
    """One row per tracker and sequence of an evaluation result (see Evaluation.to_frame)."""
    import pandas as pd

    from stt_bench.evaluation.vot_scoring import VotEvaluation

    if isinstance(result, VotEvaluation):
        rows = [{"tracker": t.name, "sequence": s, "experiment": experiment,
                 "accuracy": r.accuracy, "failures": r.failures, "eao": t.eao,
                 "frames": int(r.length)}
                for t in result.trackers.values()
                for s, r in zip(t.sequences, t.per_sequence, strict=True)]
        return pd.DataFrame(rows)
    rows = []
    for t in result.trackers.values():
        auc = t.sequence_auc()
        for i, s in enumerate(t.sequences):
            row = {"tracker": t.name, "sequence": s, "experiment": experiment,
                   "success_auc": float(auc[i]), "precision": float(t.precision_at[i]),
                   "norm_precision": float(t.norm_precision[i, 20]),
                   "op50": float(t.op_at[i, 0]), "op75": float(t.op_at[i, 1]),
                   "fps": float(t.sequence_fps.get(s, float("nan"))),
                   "frames": int(t.n_frames[i])}
            for column, values in result.sequence_extras.get(t.name, {}).items():
                row[column] = values.get(s, float("nan"))
            rows.append(row)
    extra = sorted({k for r in rows for k in r} - set(FRAME_COLUMNS))
    return pd.DataFrame(rows, columns=FRAME_COLUMNS + extra)


@dataclass
class Report:
    """What :meth:`Benchmark.report` made: the table text in its format, the exit status
    the command line would give (0, or 1 when a tracker failed somewhere or nothing was
    found), and with ``out`` the report's index page."""

    text: str
    status: int
    index: Path | None = None
    files: list[Path] = field(default_factory=list)


def select_dataset(dataset: str | Dataset, *, root: str | Path | None = None,
                   split: str | None = None, sequences: Sequence[str] | None = None,
                   registry: Registry | None = None) -> Dataset:
    """A dataset (by name or as is) restricted to ``split`` / ``sequences``.

    Without either, a dataset that has a ``test`` split is cut to it (the paper's protocol);
    ``split="all"`` keeps every sequence.
    """
    from stt_bench.datasets.base import Dataset as _Dataset

    if isinstance(dataset, _Dataset):
        ds = dataset
    else:
        from stt_bench.registry import default_registry

        ds = (registry or default_registry()).load_dataset(dataset, root)
    names = list(sequences) if sequences else None
    if split is None and "test" in ds.splits and not names:
        split = "test"
    if split == "all":
        split = None
    if names is None and split is None:
        return ds
    return ds.select(names, split=split)


def make_executor(executor: str | Executor = "local", *, jobs: int = 1,
                  threads: int | None = None, scheduler: str | None = None,
                  timing: str = "parallel", plugins: Sequence[str] = (),
                  registry: Registry | None = None, timeout_frame: float | None = None,
                  timeout_seq: float | None = None,
                  memory_limit: float | str | None = None) -> Executor | None:
    """``local`` (this process, or ``jobs`` worker processes) or ``dask`` (a running
    cluster at ``scheduler``, else a LocalCluster sized to this machine, each worker running
    its jobs under the watchdog's limits); an Executor instance is returned as is. None means
    the runner's default for ``jobs``."""
    from stt_bench.execution.executors.base import Executor as _Executor

    if isinstance(executor, _Executor):
        return executor
    if executor == "local":
        if scheduler is not None:
            raise UsageError("--scheduler needs --executor dask")
        if timing == "serial" and jobs > 1:
            raise UsageError("--timing serial on this machine is --jobs 1 (one timed job at a "
                             "time); or use --executor dask --timing serial")
        return None
    if executor == "dask":
        from stt_bench.execution.executors.dask import DaskExecutor

        return DaskExecutor(scheduler=scheduler, plugins=list(plugins), threads=threads,
                            timing=timing, timeout_frame=timeout_frame,
                            timeout_seq=timeout_seq, memory_limit=memory_limit)
    raise UsageError(f"unknown executor {executor!r}; choose local or dask")


class Benchmark:
    """A dataset selection, an experiment and a results folder, bound once.

    ``dataset`` is a registered name (``stt-bench list datasets``) or a
    :class:`~stt_bench.Dataset`; ``split`` / ``sequences`` cut it (a dataset with a ``test``
    split is cut to it unless ``split="all"`` or sequences are named). ``experiment`` is a
    registered name (``stt-bench list experiments``) or an Experiment, ``options`` its
    options (``{"fps": 30}`` for realtime; ``fps`` is a shortcut kept from the command
    line's ``--fps``). ``plugins`` are modules or .py files loaded beside the installed ones.
    """

    def __init__(self, dataset: str | Dataset = DEFAULT_DATASET, *,
                 root: str | Path | None = None, split: str | None = None,
                 sequences: Sequence[str] | None = None,
                 experiment: str | Experiment = "ope",
                 options: Mapping[str, Any] | None = None, fps: float | None = None,
                 results: str | Path = "results", plugins: Sequence[str] = (),
                 registry: Registry | None = None) -> None:
        self.results = Path(results)
        self.plugins = tuple(plugins)
        self._registry = registry
        self._dataset_given = None if isinstance(dataset, str) else dataset
        self.selection = DatasetSelection(
            dataset if isinstance(dataset, str) else dataset.name,
            str(root) if root is not None else None, split,
            tuple(sequences) if sequences else None)
        self._experiment_given = None if isinstance(experiment, str) else experiment
        opts = dict(options or {})
        if fps is not None:
            opts.setdefault("fps", fps)
        self.choice = ExperimentChoice(
            experiment if isinstance(experiment, str) else experiment.name, opts)
        self._dataset: Dataset | None = None
        self._experiment: Experiment | None = None

    # --- what the selection resolves to ----------------------------------------------

    @property
    def registry(self) -> Registry:
        if self._registry is None:
            from stt_bench.registry import Registry, default_registry

            self._registry = Registry(list(self.plugins)) if self.plugins \
                else default_registry()
        return self._registry

    @property
    def dataset(self) -> Dataset:
        """The selected sequences (loaded on first use)."""
        if self._dataset is None:
            sel = self.selection
            given = self._dataset_given
            self._dataset = select_dataset(
                given if given is not None else sel.name, root=sel.root, split=sel.split,
                sequences=sel.sequences,
                registry=None if given is not None else self.registry)
        return self._dataset

    @property
    def experiment(self) -> Experiment:
        """The experiment, built from its registered spec and options (once)."""
        if self._experiment is None:
            if self._experiment_given is not None:
                self._experiment = self._experiment_given
            else:
                spec = self.registry.experiment_spec(self.choice.name)
                import dataclasses

                known = {f.name for f in dataclasses.fields(spec.options)}
                # --fps is the command line's shortcut for realtime: other experiments
                # have no fps and ignore it, as they always did
                opts = {k: v for k, v in self.choice.options.items()
                        if k in known or k != "fps"}
                self._experiment = self.registry.make_experiment(self.choice.name, opts)
        return self._experiment

    # --- the pipeline ----------------------------------------------------------------

    def run(self, trackers: Sequence[str] | str, *,
            params: Mapping[str, Mapping[str, Any]] | None = None, seed: int = 0,
            jobs: int = 1, threads: int | None = None, executor: str | Executor = "local",
            scheduler: str | None = None, timing: str = "parallel", force: bool = False,
            progress: bool = True, command: Sequence[str] | None = None,
            timeout_frame: float | None = 300.0, timeout_seq: float | None = None,
            memory_limit: float | str | None = "auto") -> RunSummary:
        """Run ``trackers`` and store the results; see :func:`stt_bench.run`."""
        from stt_bench.contract.tracker import build_params
        from stt_bench.execution.runner import execute

        names = [t for t in (trackers.split(",") if isinstance(trackers, str) else trackers)
                 if t]
        if not names:
            raise UsageError("--trackers needs at least one name (see `stt-bench list "
                             "trackers`)")
        overrides = {k: dict(v) for k, v in (params or {}).items()}
        unknown = sorted(set(overrides) - set(names))
        if unknown:
            raise UsageError(f"parameters given for {', '.join(unknown)}, which is not among "
                             f"the trackers ({', '.join(names)})")
        for name in names:  # fail fast on unknown names and bad parameters before any data
            build_params(self.registry.tracker_spec(name), overrides.get(name))
        if len(self.dataset) == 0:
            raise UsageError(f"dataset {self.dataset.name!r} selection is empty")
        exp = self.experiment
        kind = executor if isinstance(executor, str) else getattr(executor, "name", "custom")
        settings = RunSettings(
            trackers=tuple(names), dataset=self.selection,
            experiment=ExperimentChoice(exp.name, exp.options()),
            executor=ExecutorSettings(kind, jobs, threads, scheduler, timing),
            limits=JobLimits(timeout_frame, timeout_seq, memory_limit), params=overrides,
            results=self.results, seed=seed, force=force, progress=progress,
            plugins=self.plugins,
            command=tuple(command) if command is not None else tuple(sys.argv))
        ex = make_executor(executor, jobs=jobs, threads=threads, scheduler=scheduler,
                           timing=timing, plugins=self.plugins, timeout_frame=timeout_frame,
                           timeout_seq=timeout_seq, memory_limit=memory_limit)
        try:
            return execute(settings, self.registry, self.dataset, exp, ex)
        finally:
            if ex is not None:
                ex.close()

    def evaluate(self, trackers: Sequence[str] | None = None, *, preset: str | None = None,
                 precision_threshold: float | None = None, cache: bool = True) -> Evaluation:
        """Score the stored runs of this experiment (all trackers found, or ``trackers``);
        ``preset`` None: the dataset's own (LaSOT's, UAV123's ...), else ``otb``."""
        from stt_bench.evaluation.scoring import score

        preset = preset or self.dataset.preset or "otb"
        return Evaluation(score(self.dataset, self.results, self.experiment,
                                trackers=list(trackers) if trackers else None,
                                precision_threshold=precision_threshold, preset=preset,
                                cache=cache))

    def report(self, out: str | Path | None = None, *, trackers: Sequence[str] | None = None,
               fmt: str = "md", preset: str | None = None,
               precision_threshold: float | None = None,
               plots: bool = True, qualitative_sequences: Sequence[str] | None = None,
               qualitative_frames: Sequence[int] | None = None,
               qualitative_video: bool = False, per_sequence: bool = False,
               cache: bool = True, log: TextIO | None = None) -> Report:
        """The table of this experiment in ``fmt`` and, with ``out``, the tables, plots and
        index.html of every experiment with results; see :func:`stt_bench.report`."""
        from stt_bench.reports import run_report

        preset = preset or self.dataset.preset or "otb"
        stream = io.StringIO()
        status = run_report(
            self.dataset, self.results, trackers=list(trackers) if trackers else None,
            fmt=fmt, out=Path(out) if out is not None else None,
            precision_threshold=precision_threshold, preset=preset, plots=plots,
            stream=stream, log=log, experiment=self.experiment,
            qualitative={"sequences": list(qualitative_sequences)
                         if qualitative_sequences else None,
                         "frames": list(qualitative_frames) if qualitative_frames else None,
                         "video": qualitative_video},
            per_sequence=per_sequence, cache=cache)
        index = Path(out) / "index.html" if out is not None else None
        files = sorted(p for p in Path(out).rglob("*") if p.is_file()) \
            if out is not None and Path(out).is_dir() else []
        return Report(stream.getvalue(), status,
                      index if index is not None and index.is_file() else None, files)

    def __repr__(self) -> str:
        return (f"Benchmark({self.selection.name!r}, experiment={self.choice.name!r}, "
                f"results={str(self.results)!r})")
