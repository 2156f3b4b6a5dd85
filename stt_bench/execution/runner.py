"""The runner: experiments x trackers x sequences x runs -> jobs, on an executor.

Each job is one run of an experiment (OPE: one per sequence; TRE: 20; SRE: 12): a fresh
tracker, the timed loop of :mod:`stt_bench.execution.loop`, the run's files written atomically (the
result file last, so a run is complete exactly when its result file exists). A tracker that
raises is recorded in the run's ``.error.txt`` and the run goes on. ``jobs > 1`` runs jobs in
worker processes with cores / jobs threads each.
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
from stt_bench.execution.threads import configure_threads, restore_threads
from stt_bench.experiments.base import Experiment
from stt_bench.experiments.otb import OPE
from stt_bench.registry import Registry
from stt_bench.results.store import ResultFileError, ResultStore, RunLock
from stt_bench.results.timing import fps_summary

__all__ = ["RunError", "RunSummary", "run_benchmark"]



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
    from stt_bench.results.parser import read_times

    for suffix in ("_time", "_time.value"):
        path = store.run_path(dataset, tracker, sequence, exp.folder, index, suffix)
        if path.is_file():
            try:
                if suffix == "_time.value":
                    from stt_bench.results.vot_files import read_vot_times

                    return fps_summary(read_vot_times(path))
                return fps_summary(read_times(path))
            except ValueError:
                return {}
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
    """Run every (tracker, sequence, run) job of ``experiment`` (default OPE) on ``dataset``
    and store the results.

    Complete runs are skipped unless ``force``; failures are recorded and the run goes on.
    ``executor`` decides where jobs run (default: this process for ``jobs`` 1, else
    ``jobs`` local worker processes; with ``timeout_frame`` / ``timeout_seq``, ``jobs``
    watched child processes, one of which is killed and replaced when its tracker hangs, see
    :mod:`stt_bench.execution.executors.watchdog`; the same for ``memory_limit``, MiB of memory per job process,
    ``"auto"``: :func:`stt_bench.execution.executors.watchdog.default_memory_limit`). Returns what happened; the
    caller decides the exit status.
    """
    exp = experiment if experiment is not None else OPE()
    overrides = overrides or {}
    store = ResultStore(Path(results))
    missing_images = [s.name for s in dataset if not s.has_images]
    if missing_images:
        where = f" under {dataset.root}" if dataset.root else ""
        raise RunError(f"dataset {dataset.name!r}{where} has ground truth but no images for "
                       f"{', '.join(missing_images[:5])}{' ...' if len(missing_images) > 5 else ''}"
                       "; `run` needs the frames (`report` can evaluate existing results)")
    jobs = max(1, int(jobs))
    cores = os.cpu_count() or 1
    threads = threads or max(1, cores // jobs)
    specs = {name: registry.tracker_spec(name) for name in trackers}
    built = {name: build_params(specs[name], overrides.get(name)) for name in trackers}
    # A tracker that cannot run here (missing model files ...) is reported, never started:
    # the others still run.
    unavailable = {name: reason for name in trackers
                   if (reason := specs[name].unavailable(built[name]))}
    for name, reason in unavailable.items():
        warnings.warn(f"stt-bench: {name} is unavailable and was not run: {reason}",
                      RuntimeWarning, stacklevel=2)
    trackers = [name for name in trackers if name not in unavailable]
    params = {name: params_to_dict(built[name]) for name in trackers}
    for name in trackers:
        _check_params(store, dataset.name, name, params[name], force, exp.folder)
    if memory_limit == "auto":
        from stt_bench.execution.executors.watchdog import default_memory_limit

        memory_limit = default_memory_limit()
    elif isinstance(memory_limit, str) or (memory_limit is not None and memory_limit < 0):
        raise RunError(f"--memory-limit must be MiB (0 or None: none) or 'auto', not "
                       f"{memory_limit!r}")

    # One run at a time per results folder: a second one is refused with one line.
    with RunLock(store.root / dataset.name):
        return _run_locked(registry, store, dataset, trackers, specs, params, overrides,
                           plugins, jobs, threads, force, seed, progress, command, exp,
                           executor, timeout_frame, timeout_seq, memory_limit or None,
                           unavailable)


def _run_locked(registry: Registry, store: ResultStore, dataset: Dataset, trackers: list[str],
                specs: dict[str, Any], params: dict[str, Any],
                overrides: dict[str, dict[str, Any]], plugins: Iterable[str], jobs: int,
                threads: int, force: bool, seed: int, progress: bool,
                command: list[str] | None, exp: Experiment, executor: Executor | None,
                timeout_frame: float | None, timeout_seq: float | None,
                memory_limit: float | None, unavailable: dict[str, str]) -> RunSummary:
    """run_benchmark's body, under the results folder's lock."""
    summary = RunSummary(dataset.name, store.root, unavailable=unavailable)
    plans = {seq.name: exp.plan(seq) for seq in dataset}
    todo: list[JobSpec] = []
    for name in trackers:
        for seq in dataset:
            for plan in plans[seq.name]:
                if force:
                    store.clear_run(dataset.name, name, seq.name, exp.folder, plan.index)
                elif store.run_complete(dataset.name, name, seq.name, exp.folder, plan.index):
                    summary.skipped.append((name, seq.name))
                    summary.skipped_speed.setdefault(name, []).append(
                        _stored_speed(store, dataset.name, name, seq.name, exp, plan.index))
                    continue
                todo.append(JobSpec(dataset.name, name, seq, dict(overrides.get(name, {})),
                                    seed, store.root, exp, plan))

    if executor is None and (timeout_frame or timeout_seq or memory_limit):
        from stt_bench.execution.executors.watchdog import WatchedExecutor

        executor = WatchedExecutor(list(plugins), threads, timeout_frame, timeout_seq,
                                   workers=jobs, memory_limit=memory_limit)
    if executor is None:
        executor = (LocalExecutor(registry) if jobs == 1
                    else ProcessExecutor(jobs, threads, list(plugins)))
    run_id = uuid.uuid4().hex[:12]
    started = now_iso()
    # A notebook's own thread settings are put back when the run ends (finally, below).
    previous_threads = configure_threads(threads) if jobs == 1 else None
    env = environment()

    def label(o: JobOutcome) -> str:  # OPE names sequences; others name their runs
        return o.sequence if not exp.folder else f"{o.sequence}_{o.run:03d}"

    def manifest(name: str, end: str | None) -> None:
        mine = [o for o in summary.outcomes if o.tracker == name]
        record_run(store.manifest_path(dataset.name, name, exp.folder), {
            "run_id": run_id,
            "experiment": exp.name,
            "experiment_options": exp.options(),
            "tracker": name,
            "tracker_source": specs[name].source,
            "tracker_version": specs[name].version,
            "params": params[name],
            "dataset": dataset.name,
            "dataset_root": str(dataset.root) if dataset.root else None,
            "sequences": [s.name for s in dataset],
            "seed": seed,
            "jobs": jobs,
            "threads_per_job": threads,
            "command": command if command is not None else sys.argv,
            "started": started,
            "ended": end,
            "status": _status(end, mine, summary.interrupted),
            "completed": [label(o) for o in mine if o.status == "done"],
            "failed": {label(o): o.error for o in mine if o.status == "failed"},
            "skipped": [s for t, s in summary.skipped if t == name],
            "invalid_boxes": sum(o.invalid_boxes for o in mine),
            "executor": {"name": executor.name, "workers": executor.workers,
                         "concurrent_per_host": executor.concurrent_per_host},
            "timeouts": {"frame_s": getattr(executor, "timeout_frame", None),
                         "sequence_s": getattr(executor, "timeout_seq", None)},
            "memory_limit_mib": getattr(executor, "memory_limit", None),
            "workers": {label(o): o.worker for o in mine},
            "environment": env,
        })

    for name in trackers:
        manifest(name, None)

    total_frames = sum(j.frames for j in todo)
    bar = _progress_bar(total_frames, progress and bool(todo))

    def finish(outcome: JobOutcome) -> None:
        summary.outcomes.append(outcome)
        if outcome.status == "failed":
            path = store.run_path(dataset.name, outcome.tracker, outcome.sequence, exp.folder,
                                  outcome.run, ".error")
            warnings.warn(f"stt-bench: {outcome.tracker} failed on {label(outcome)}: "
                          f"{outcome.error} (traceback in {path})", RuntimeWarning, stacklevel=2)
        if bar is not None:
            bar.set_postfix_str(f"{len(summary.outcomes)}/{len(todo)} jobs", refresh=False)
        elif progress and todo:  # no terminal (a log, CI): one plain line per finished run
            what = f"{outcome.tracker} {label(outcome)}"
            how = (f"{outcome.fps:.1f} FPS" if outcome.status == "done"
                   else f"failed: {outcome.error}")
            print(f"[{len(summary.outcomes)}/{len(todo)}] {what}: {how}", file=sys.stderr,
                  flush=True)

    try:
        for _job, outcome in executor.run(todo, bar):
            finish(outcome)
    except KeyboardInterrupt:
        summary.interrupted = True  # recorded in run.json, then passed on
        raise
    finally:
        if bar is not None:
            bar.close()
        propagating = sys.exc_info()[1] is not None
        for name in trackers:
            try:
                manifest(name, now_iso())
            except ResultFileError:
                if not propagating:  # a full disk: the first file that failed is the news
                    raise
        if previous_threads is not None:
            restore_threads(previous_threads)
    return summary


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
