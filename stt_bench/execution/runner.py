"""The runner: experiments x trackers x sequences x runs -> jobs, on an executor.

Each job is one run of an experiment (OPE: one per sequence; TRE: 20; SRE: 12): a fresh
tracker, the timed loop of :mod:`stt_bench.execution.loop`, the run's files written
atomically (the result file last, so a run is complete exactly when its result file exists).
A tracker that raises is recorded in the run's ``.error.txt`` and the run goes on.
``jobs > 1`` runs jobs in worker processes with cores / jobs threads each. What to run comes
as one :class:`~stt_bench.execution.settings.RunSettings`, recorded in every manifest.
"""

from __future__ import annotations

import os
import sys
import uuid
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stt_bench.contract.tracker import build_params, params_to_dict
from stt_bench.datasets.base import Dataset
from stt_bench.errors import RunError
from stt_bench.execution.executors.base import Executor
from stt_bench.execution.executors.local import LocalExecutor, ProcessExecutor
from stt_bench.execution.jobs import JobOutcome, JobSpec
from stt_bench.execution.manifest import environment, now_iso, record_run
from stt_bench.execution.settings import (
    DatasetSelection,
    ExecutorSettings,
    ExperimentChoice,
    JobLimits,
    RunSettings,
)
from stt_bench.execution.threads import configure_threads, restore_threads
from stt_bench.experiments.base import Experiment
from stt_bench.experiments.otb import OPE
from stt_bench.registry import Registry
from stt_bench.results.store import ResultFileError, ResultStore, RunLock
from stt_bench.results.timing import fps_summary

__all__ = ["RunError", "RunSummary", "execute", "run_benchmark"]


@dataclass
class RunSummary:
    dataset: str
    results: Path
    outcomes: list[JobOutcome] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    #: Trackers that were asked for but cannot run here -> the one line saying what they need.
    unavailable: dict[str, str] = field(default_factory=dict)
    #: Speed figures of the complete runs that were skipped, per tracker.
    skipped_speed: dict[str, list[dict[str, float]]] = field(default_factory=dict)
    interrupted: bool = False

    @property
    def failed(self) -> list[JobOutcome]:
        return [o for o in self.outcomes if o.status == "failed"]

    def table(self) -> str:
        """Plain per-tracker summary of this run (speed, failures, invalid boxes)."""
        rows = ["| tracker | runs done | skipped (complete) | failed | invalid boxes | "
                "FPS | init s | p50 ms | p95 ms | p99 ms | max ms |",
                "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        names = sorted({o.tracker for o in self.outcomes} | {t for t, _ in self.skipped})
        for name in names:
            mine = [o for o in self.outcomes if o.tracker == name]
            done = [o for o in mine if o.status == "done"]

            # complete runs skipped by a rerun still count: their stored times are read back
            speeds = [o.speed for o in done] + self.skipped_speed.get(name, [])

            def mean(key: str, speeds: list[dict[str, float]] = speeds) -> float:
                values = [s[key] for s in speeds if np.isfinite(s.get(key, np.nan))]
                return float(np.mean(values)) if values else float("nan")

            def worst(key: str, speeds: list[dict[str, float]] = speeds) -> float:
                values = [s[key] for s in speeds if np.isfinite(s.get(key, np.nan))]
                return float(np.max(values)) if values else float("nan")

            rows.append(f"| {name} | {len(done)} | {sum(t == name for t, _ in self.skipped)} | "
                        f"{len(mine) - len(done)} | {sum(o.invalid_boxes for o in done)} | "
                        f"{mean('fps'):.1f} | {mean('init_s'):.2f} | "
                        f"{mean('latency_p50_ms'):.1f} | {mean('latency_p95_ms'):.1f} | "
                        f"{mean('latency_p99_ms'):.1f} | {worst('latency_max_ms'):.1f} |")
        return "\n".join(rows)


def _check_params(store: ResultStore, dataset: str, tracker: str,
                  params: dict[str, Any], force: bool, experiment: str = "") -> None:
    """Refuse to mix results made with other parameters into one folder (unless --force)."""
    manifest = store.read_manifest(dataset, tracker, experiment)
    if manifest is None or force:
        return
    if "params" not in manifest:  # written before params were recorded: nothing to compare
        return
    old = manifest["params"]
    if not isinstance(old, dict):  # hand-edited or another tool's: say so, not .get() fails
        raise RunError(
            f"{store.manifest_path(dataset, tracker, experiment)}: \"params\" is a JSON "
            f"{_json_type(old)}, expected an object of the tracker's parameters; fix or move "
            "the file away, or use --force to re-run the results it describes")
    if old != params:
        changed = sorted(k for k in set(old) | set(params) if old.get(k) != params.get(k))
        raise RunError(
            f"{store.manifest_path(dataset, tracker, experiment)}: existing results of "
            f"{tracker!r} were made with other parameters ({', '.join(changed)}); use --force "
            "to re-run them, or another --results folder")


def _json_type(value: Any) -> str:
    """The JSON name of a decoded value's type (null, array, string ...)."""
    names = {type(None): "null", bool: "boolean", list: "array", str: "string",
             int: "number", float: "number", dict: "object"}
    return names.get(type(value), type(value).__name__)


def _stored_speed(store: ResultStore, dataset: str, tracker: str, sequence: str,
                  exp: Experiment, index: int) -> dict[str, float]:
    """fps_summary of a complete run's stored times ({} when there are none)."""
    path = store.run_path(dataset, tracker, sequence, exp.folder, index, exp.times_file)
    if not path.is_file():
        return {}
    try:
        return fps_summary(exp.read_times(path))
    except ValueError:
        return {}


def run_benchmark(
    registry: Registry,
    dataset: Dataset,
    trackers: list[str],
    results: Path,
    *,
    overrides: dict[str, dict[str, Any]] | None = None,
    jobs: int = 1,
    threads: int | None = None,
    force: bool = False,
    seed: int = 0,
    progress: bool = True,
    plugins: Iterable[str] = (),
    command: list[str] | None = None,
    experiment: Experiment | None = None,
    executor: Executor | None = None,
    timeout_frame: float | None = None,
    timeout_seq: float | None = None,
    memory_limit: float | str | None = None,
) -> RunSummary:
    """:func:`execute` with its settings given as keywords (the runner's older signature,
    which scripts and tests call).

    Its keyword defaults are the runner's own: no watchdog unless a timeout or a memory
    limit is given (the CLI and :class:`stt_bench.Benchmark` default to a 300 s frame
    timeout and the "auto" memory limit).
    """
    exp = experiment if experiment is not None else OPE()
    settings = RunSettings(
        trackers=tuple(trackers),
        dataset=DatasetSelection(dataset.name, str(dataset.root) if dataset.root else None),
        experiment=ExperimentChoice(exp.name, exp.options()),
        executor=ExecutorSettings(getattr(executor, "name", "local"), jobs, threads),
        limits=JobLimits(timeout_frame, timeout_seq, memory_limit),
        params={k: dict(v) for k, v in (overrides or {}).items()}, results=Path(results),
        seed=seed, force=force, progress=progress, plugins=tuple(plugins),
        command=tuple(command) if command is not None else None)
    return execute(settings, registry, dataset, exp, executor)


def execute(settings: RunSettings, registry: Registry, dataset: Dataset, experiment: Experiment,
            executor: Executor | None = None) -> RunSummary:
    """Run every (tracker, sequence, run) job of ``experiment`` on ``dataset`` as
    ``settings`` say (``dataset`` and ``experiment`` are what its selection and choice
    resolved to) and store the results.

    Complete runs are skipped unless ``settings.force``; failures are recorded and the run
    goes on. ``executor`` decides where jobs run (default: this process for one job, else
    ``jobs`` local worker processes; with a timeout or a memory limit, ``jobs`` watched child
    processes, one of which is killed and replaced when its tracker hangs or bloats, see
    :mod:`stt_bench.execution.executors.watchdog`). Returns what happened; the caller decides
    the exit status.
    """
    missing_images = [s.name for s in dataset if not s.has_images]
    if missing_images:
        where = f" under {dataset.root}" if dataset.root else ""
        raise RunError(f"dataset {dataset.name!r}{where} has ground truth but no images for "
                       f"{', '.join(missing_images[:5])}{' ...' if len(missing_images) > 5 else ''}"
                       "; `run` needs the frames (`report` can evaluate existing results)")
    run = _Run(settings, registry, dataset, experiment, executor)
    # One run at a time per results folder: a second one is refused with one line.
    with RunLock(run.store.root / dataset.name):
        return run.go()


def _memory_limit(value: float | str | None) -> float | None:
    """MiB, or None for no limit; "auto" is the watchdog's share of this machine's memory."""
    if value == "auto":
        from stt_bench.execution.executors.watchdog import default_memory_limit

        return default_memory_limit() or None
    if isinstance(value, str) or (value is not None and value < 0):
        raise RunError(f"--memory-limit must be MiB (0 or None: none) or 'auto', not "
                       f"{value!r}")
    return value or None


class _Run:
    """One call of :func:`execute`: its jobs, its executor, its manifests."""

    def __init__(self, settings: RunSettings, registry: Registry, dataset: Dataset,
                 experiment: Experiment, executor: Executor | None) -> None:
        self.settings, self.registry, self.dataset, self.exp = (settings, registry, dataset,
                                                                experiment)
        self.store = ResultStore(Path(settings.results))
        self.jobs = max(1, int(settings.executor.jobs))
        self.threads = settings.executor.threads or max(1, (os.cpu_count() or 1) // self.jobs)
        names = list(settings.trackers)
        self.specs = {name: registry.tracker_spec(name) for name in names}
        built = {name: build_params(self.specs[name], settings.params.get(name))
                 for name in names}
        # A tracker that cannot run here (missing model files ...) is reported, never
        # started: the others still run.
        self.unavailable = {name: reason for name in names
                            if (reason := self.specs[name].unavailable(built[name]))}
        for name, reason in self.unavailable.items():
            warnings.warn(f"stt-bench: {name} is unavailable and was not run: {reason}",
                          RuntimeWarning, stacklevel=4)
        self.trackers = [name for name in names if name not in self.unavailable]
        self.params = {name: params_to_dict(built[name]) for name in self.trackers}
        for name in self.trackers:
            _check_params(self.store, dataset.name, name, self.params[name], settings.force,
                          experiment.folder)
        self.memory_limit = _memory_limit(settings.limits.memory_limit)
        self.executor = executor
        self.summary = RunSummary(dataset.name, self.store.root, unavailable=self.unavailable)
        self.run_id = uuid.uuid4().hex[:12]
        self.started = now_iso()

    def label(self, o: JobOutcome) -> str:
        """OPE names sequences; other experiments name their runs."""
        return o.sequence if not self.exp.folder else f"{o.sequence}_{o.run:03d}"

    def todo(self) -> list[JobSpec]:
        """The jobs to run: every run not complete yet (all of them with ``force``)."""
        store, exp, ds, summary = self.store, self.exp, self.dataset, self.summary
        plans = {seq.name: exp.plan(seq) for seq in ds}
        todo: list[JobSpec] = []
        for name in self.trackers:
            for seq in ds:
                for plan in plans[seq.name]:
                    if self.settings.force:
                        store.clear_run(ds.name, name, seq.name, exp.folder, plan.index,
                                        (*exp.result_files, ".error"))
                    elif store.run_complete(ds.name, name, seq.name, exp.folder, plan.index):
                        summary.skipped.append((name, seq.name))
                        summary.skipped_speed.setdefault(name, []).append(
                            _stored_speed(store, ds.name, name, seq.name, exp, plan.index))
                        continue
                    todo.append(JobSpec(ds.name, name, seq,
                                        dict(self.settings.params.get(name, {})),
                                        self.settings.seed, store.root, exp, plan))
        return todo

    def make_executor(self) -> Executor:
        """The executor given, else the watchdog when a limit is set, else plain local."""
        if self.executor is not None:
            return self.executor
        limits, plugins = self.settings.limits, list(self.settings.plugins)
        if limits.timeout_frame or limits.timeout_seq or self.memory_limit:
            from stt_bench.execution.executors.watchdog import WatchedExecutor

            return WatchedExecutor(plugins, self.threads, limits.timeout_frame,
                                   limits.timeout_seq, workers=self.jobs,
                                   memory_limit=self.memory_limit)
        return (LocalExecutor(self.registry) if self.jobs == 1
                else ProcessExecutor(self.jobs, self.threads, plugins))

    def manifest(self, name: str, end: str | None, executor: Executor,
                 env: dict[str, Any]) -> None:
        """Write ``name``'s run.json: what was asked (the settings), where, and what
        happened so far (``end`` None: still running)."""
        s, ds, exp, summary = self.settings, self.dataset, self.exp, self.summary
        mine = [o for o in summary.outcomes if o.tracker == name]
        record_run(self.store.manifest_path(ds.name, name, exp.folder), {
            "run_id": self.run_id,
            "experiment": exp.name,
            "experiment_options": exp.options(),
            "tracker": name,
            "tracker_source": self.specs[name].source,
            "tracker_version": self.specs[name].version,
            "params": self.params[name],
            "dataset": ds.name,
            "dataset_root": str(ds.root) if ds.root else None,
            "sequences": [q.name for q in ds],
            "seed": s.seed,
            "jobs": self.jobs,
            "threads_per_job": self.threads,
            "command": list(s.command) if s.command is not None else sys.argv,
            "started": self.started,
            "ended": end,
            "status": _status(end, mine, summary.interrupted),
            "completed": [self.label(o) for o in mine if o.status == "done"],
            "failed": {self.label(o): o.error for o in mine if o.status == "failed"},
            "skipped": [q for t, q in summary.skipped if t == name],
            "invalid_boxes": sum(o.invalid_boxes for o in mine),
            # process CPU of the runs (decoding thread included) and, of it, what trackers
            # spent in background threads off the timed path (deferred fine-tuning)
            "cpu_s": {key: round(sum(o.worker.get(key, 0.0) for o in mine), 3)
                      for key in ("process_cpu_s", "background_cpu_s")},
            "executor": {"name": executor.name, "workers": executor.workers,
                         "concurrent_per_host": executor.concurrent_per_host},
            "timeouts": {"frame_s": getattr(executor, "timeout_frame", None),
                         "sequence_s": getattr(executor, "timeout_seq", None)},
            "memory_limit_mib": getattr(executor, "memory_limit", None),
            "workers": {self.label(o): o.worker for o in mine},
            "settings": s.to_dict(),
            "environment": env,
        })

    def finish(self, outcome: JobOutcome, todo: list[JobSpec], bar: Any) -> None:
        """Record one finished job and say so (the bar, or one plain line without a tty)."""
        summary = self.summary
        summary.outcomes.append(outcome)
        if outcome.status == "failed":
            path = self.store.run_path(self.dataset.name, outcome.tracker, outcome.sequence,
                                       self.exp.folder, outcome.run, ".error")
            warnings.warn(f"stt-bench: {outcome.tracker} failed on {self.label(outcome)}: "
                          f"{outcome.error} (traceback in {path})", RuntimeWarning,
                          stacklevel=4)
        if bar is not None:
            bar.set_postfix_str(f"{len(summary.outcomes)}/{len(todo)} jobs", refresh=False)
        elif self.settings.progress and todo:
            what = f"{outcome.tracker} {self.label(outcome)}"
            how = (f"{outcome.fps:.1f} FPS" if outcome.status == "done"
                   else f"failed: {outcome.error}")
            print(f"[{len(summary.outcomes)}/{len(todo)}] {what}: {how}", file=sys.stderr,
                  flush=True)

    def go(self) -> RunSummary:
        """Run the jobs, keeping every tracker's manifest current; put back a notebook's
        own thread settings at the end."""
        todo = self.todo()
        executor = self.make_executor()
        previous_threads = configure_threads(self.threads) if self.jobs == 1 else None
        env = environment()
        for name in self.trackers:
            self.manifest(name, None, executor, env)
        bar = _progress_bar(sum(j.frames for j in todo), self.settings.progress and bool(todo))
        try:
            for _job, outcome in executor.run(todo, bar):
                self.finish(outcome, todo, bar)
        except KeyboardInterrupt:
            self.summary.interrupted = True  # recorded in run.json, then passed on
            raise
        finally:
            if bar is not None:
                bar.close()
            propagating = sys.exc_info()[1] is not None
            for name in self.trackers:
                try:
                    self.manifest(name, now_iso(), executor, env)
                except ResultFileError:
                    if not propagating:  # a full disk: the first file that failed is news
                        raise
            if previous_threads is not None:
                restore_threads(previous_threads)
        return self.summary


def _status(end: str | None, mine: list[JobOutcome], interrupted: bool) -> str:
    """What run.json says happened: running, interrupted, finished, finished with failures,
    or failed (every job this run started failed)."""
    if end is None:
        return "running"
    if interrupted:
        return "interrupted"
    failed = sum(o.status == "failed" for o in mine)
    if failed and failed == len(mine):
        return "failed"
    return "finished with failures" if failed else "finished"


def _progress_bar(total: int, enabled: bool) -> Any:
    if not enabled or not sys.stdout.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="frame", dynamic_ncols=True, smoothing=0.1)
