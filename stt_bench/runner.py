"""The runner: experiments x trackers x sequences x runs -> jobs, on an executor.

Each job is one run of an experiment (OPE: one per sequence; TRE: 20; SRE: 12): a fresh
tracker, the timed loop of :mod:`stt_bench.loop`, the run's files written atomically (the
result file last, so a run is complete exactly when its result file exists). A tracker that
raises is recorded in the run's ``.error.txt`` and the run goes on. ``jobs > 1`` runs jobs in
worker processes with cores / jobs threads each.
"""

from __future__ import annotations

import os
import random
import sys
import traceback
import uuid
import warnings
import zlib
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from stt_bench.boxes import invalid as invalid_boxes
from stt_bench.datasets.base import Dataset, Sequence
from stt_bench.experiments import OPE, Experiment, RunPlan
from stt_bench.loop import FramePrefetcher, track_sequence
from stt_bench.manifest import environment, now_iso, record_run
from stt_bench.registry import Registry
from stt_bench.results import ResultFileError, ResultStore, RunLock, fps_summary
from stt_bench.tracker import build_params, params_to_dict

__all__ = [
    "Executor",
    "FramePrefetcher",  # re-exported from stt_bench.loop
    "JobOutcome",
    "JobSpec",
    "LocalExecutor",
    "ProcessExecutor",
    "RunError",
    "RunSummary",
    "configure_threads",
    "job_seed",
    "restore_threads",
    "run_benchmark",
    "track_sequence",  # re-exported from stt_bench.loop
]



class RunError(RuntimeError):
    """A run that cannot start (annotation-only data, parameter clash with old results)."""


# --- frames ------------------------------------------------------------------------------


# --- jobs --------------------------------------------------------------------------------


def job_seed(seed: int, sequence: str, experiment: str = "", run: int = 1) -> int:
    """A per-job seed that depends on nothing but the names: reruns and --jobs agree.

    The tracker's name is deliberately not part of it: every tracker meets a sequence with the
    same random stream (common random numbers), so two identically configured trackers give
    identical boxes and a paired comparison measures the configuration, not the seeds. OPE's
    seed is the same as it always was; other experiments' runs add their folder and index.
    """
    key = f"{seed}:{sequence}" if not experiment else f"{seed}:{sequence}:{experiment}:{run}"
    return zlib.crc32(key.encode()) & 0x7FFFFFFF


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    if "torch" in sys.modules:
        import torch

        torch.manual_seed(seed)
    if "cv2" in sys.modules:
        sys.modules["cv2"].setRNGSeed(seed)


def configure_threads(threads: int) -> tuple[int, int | None]:
    """Set torch and OpenCV thread counts for this process; returns the previous (OpenCV,
    torch) counts so that a caller can put them back (see :func:`restore_threads`)."""
    threads = max(1, int(threads))
    import cv2

    before_cv = int(cv2.getNumThreads())
    cv2.setNumThreads(threads)
    try:
        import torch
    except ImportError:  # torch is a dependency, but a tracker-only install may lack it
        return before_cv, None
    before_torch = int(torch.get_num_threads())
    torch.set_num_threads(threads)
    return before_cv, before_torch


def restore_threads(previous: tuple[int, int | None]) -> None:
    """Put back the thread counts :func:`configure_threads` returned."""
    import cv2

    cv2.setNumThreads(previous[0])
    if previous[1] is not None:
        import torch

        torch.set_num_threads(previous[1])


@dataclass
class JobSpec:
    dataset: str
    tracker: str
    sequence: Sequence
    overrides: dict[str, Any]
    seed: int
    results: Path
    experiment: Experiment = field(default_factory=OPE)
    plan: RunPlan | None = None  # None: the experiment's only run (OPE)

    @property
    def run_plan(self) -> RunPlan:
        return self.plan if self.plan is not None else self.experiment.plan(self.sequence)[0]

    @property
    def frames(self) -> int:
        return self.experiment.frames_of(self.sequence, self.run_plan)


@dataclass
class JobOutcome:
    """What one job did, with the files it made (written by the runner, not the worker, so
    that results are written atomically in one place whichever process or host computed
    them, and a worker lost mid-job leaves nothing behind)."""

    tracker: str
    sequence: str
    status: str  # "done" | "failed"
    run: int = 1
    frames: int = 0
    invalid_boxes: int = 0
    fps: float = float("nan")
    speed: dict[str, float] = field(default_factory=dict)  # results.fps_summary
    error: str = ""
    files: dict[str, str] = field(default_factory=dict, repr=False)  # suffix -> text
    error_text: str = field(default="", repr=False)  # the traceback, for <run>.error.txt
    #: where and how it ran: host, pid, threads, load average, concurrent jobs on the host
    worker: dict[str, Any] = field(default_factory=dict)


def where_am_i(threads: int | None = None) -> dict[str, Any]:
    """This process's host, pid, thread count and the host's 1-minute load average."""
    import socket

    try:
        load = os.getloadavg()[0]
    except OSError:  # not on every platform
        load = float("nan")
    if threads is None:
        try:
            import torch

            threads = torch.get_num_threads()
        except ImportError:
            threads = 1
    return {"host": socket.gethostname(), "pid": os.getpid(), "threads": int(threads),
            "load1": round(float(load), 2)}


def compute_job(registry: Registry, job: JobSpec,
                on_frame: Callable[[], None] | None = None) -> JobOutcome:
    """Run one job and return its outcome and files; writes nothing (see :func:`store_job`)."""
    exp = job.experiment
    plan = job.run_plan
    seed = job_seed(job.seed, job.sequence.name, exp.folder, plan.index)
    try:
        spec = registry.tracker_spec(job.tracker)
        _seed_everything(seed)
        tracker = spec.factory(build_params(spec, job.overrides), seed)
        try:
            record = exp.execute(tracker, job.sequence, plan, on_frame=on_frame)
        finally:
            close = getattr(tracker, "close", None)
            if callable(close):  # trackers holding processes or devices release them
                close()
    except Exception as exc:  # noqa: BLE001 - one failing job must not end the run
        where = f" (run {plan.index}: {plan.label})" if plan.label else ""
        text = (f"tracker {job.tracker!r} failed on sequence {job.sequence.name!r}{where}\n"
                + traceback.format_exc())
        from stt_bench.loop import TrackerError

        error = str(exc) if isinstance(exc, TrackerError) else f"{type(exc).__name__}: {exc}"
        return JobOutcome(job.tracker, job.sequence.name, "failed", run=plan.index,
                          error=error, error_text=text, worker=where_am_i())
    invalid = 0
    if record.boxes is not None:
        b = record.boxes
        invalid = int(invalid_boxes(b).sum())
    speed = fps_summary(record.times) if record.times is not None else {}
    return JobOutcome(job.tracker, job.sequence.name, "done", run=plan.index,
                      frames=record.frames, invalid_boxes=invalid,
                      fps=speed.get("fps", float("nan")), speed=speed, files=record.files,
                      worker=where_am_i())


def store_job(job: JobSpec, outcome: JobOutcome) -> None:
    """Write a finished job's files (or its error) atomically, the result file last."""
    store = ResultStore(job.results)
    plan = job.run_plan
    args = (job.dataset, job.tracker, job.sequence.name, job.experiment.folder, plan.index)
    if outcome.status == "failed":
        store.write_run_error(*args, outcome.error_text or outcome.error)
    else:
        store.write_run(*args, outcome.files)


def _execute_job(registry: Registry, job: JobSpec,
                 on_frame: Callable[[], None] | None = None) -> JobOutcome:
    """compute_job then store_job, in this process."""
    outcome = compute_job(registry, job, on_frame)
    store_job(job, outcome)
    return outcome


# Worker-process state: one registry per worker, built once by the initializer.
_WORKER_REGISTRY: Registry | None = None


def _worker_init(plugins: list[str], threads: int) -> None:
    global _WORKER_REGISTRY
    warnings.simplefilter("ignore")  # the parent already reported plugin problems
    configure_threads(threads)
    _WORKER_REGISTRY = Registry(plugins)


def _worker_run(job: JobSpec) -> JobOutcome:
    assert _WORKER_REGISTRY is not None
    return compute_job(_WORKER_REGISTRY, job)  # the parent stores it


# --- the run -----------------------------------------------------------------------------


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
    from stt_bench.results import read_times

    for suffix in ("_time", "_time.value"):
        path = store.run_path(dataset, tracker, sequence, exp.folder, index, suffix)
        if path.is_file():
            try:
                if suffix == "_time.value":
                    from stt_bench.vot_analysis import read_vot_times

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
    :mod:`stt_bench.watchdog`; the same for ``memory_limit``, MiB of memory per job process,
    ``"auto"``: :func:`stt_bench.watchdog.default_memory_limit`). Returns what happened; the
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
        from stt_bench.watchdog import default_memory_limit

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
        from stt_bench.watchdog import WatchedExecutor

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


# --- executors ---------------------------------------------------------------------------


class Executor(ABC):
    """Where jobs run. ``run`` yields each (job, outcome) as it finishes, in any order, after
    writing it with :func:`store_job` in this process (workers only compute: see
    :func:`compute_job`); a job's own failures are outcomes, never exceptions. ``bar`` (a
    tqdm or None) is advanced by the frames the executor has seen."""

    name: str = "local"
    #: jobs that run at once (the runner gives each cores / workers threads)
    workers: int = 1
    #: timed jobs that may share one host at a time (> 1: their FPS slow each other down)
    concurrent_per_host: int = 1

    @abstractmethod
    def run(self, jobs: list[JobSpec], bar: Any = None) -> Iterator[tuple[JobSpec, JobOutcome]]:
        """Run ``jobs``; yield (job, outcome) as each finishes."""


class LocalExecutor(Executor):
    """In this process, one job after another, the progress bar ticking per frame."""

    def __init__(self, registry: Registry) -> None:
        self.registry = registry

    def run(self, jobs: list[JobSpec], bar: Any = None) -> Iterator[tuple[JobSpec, JobOutcome]]:
        for job in jobs:
            if bar is not None:
                bar.set_description(f"{job.tracker} {job.sequence.name}", refresh=False)
            frames_seen = [0]

            def tick(n: list[int] = frames_seen) -> None:
                n[0] += 1
                bar.update(1)

            outcome = _execute_job(self.registry, job, on_frame=tick if bar is not None else None)
            if bar is not None and outcome.status == "failed":
                bar.update(job.frames - frames_seen[0])
            yield job, outcome


class ProcessExecutor(Executor):
    """``workers`` spawned processes on this machine, each with ``threads`` threads and its
    own registry of the same plugins."""

    name = "processes"

    def __init__(self, workers: int, threads: int, plugins: list[str]) -> None:
        self.workers, self.threads, self.plugins = max(1, int(workers)), int(threads), plugins
        self.concurrent_per_host = self.workers

    def run(self, jobs: list[JobSpec], bar: Any = None) -> Iterator[tuple[JobSpec, JobOutcome]]:
        if not jobs:
            return
        ctx = get_context("spawn")  # fork after torch/OpenCV threads start is unsafe
        with ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                 initializer=_worker_init,
                                 initargs=(self.plugins, self.threads)) as pool:
            pending = {pool.submit(_worker_run, job): job for job in jobs}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    job = pending.pop(fut)
                    if bar is not None:
                        bar.update(job.frames)
                    outcome = fut.result()
                    store_job(job, outcome)
                    yield job, outcome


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

