"""Run the runner's jobs on a Dask cluster (``stt-bench run --executor dask``).

Workers only compute (:func:`stt_bench.execution.jobs.compute_job`); each outcome travels back and
is written here, in the client, by :func:`stt_bench.execution.jobs.store_job`. So the results folder
needs no shared file system, every file is written atomically in one place, and a lost worker
or scheduler leaves nothing half-written: a rerun skips the complete runs and does the rest.

Workers must have stt-bench and the trackers' packages installed and the dataset's frames at
the same path as here (they read the frames themselves). ``--plugin FILE.py`` files travel
with each job (their source, not their folder); module plugins and entry points must be
installed on the workers. See docs/distributed.md.

With ``timeout_frame`` / ``timeout_seq`` / ``memory_limit`` (as ``stt-bench run`` passes
them) each worker process runs its jobs in a watched child process of its own
(:class:`stt_bench.execution.executors.watchdog.WatchedChild`): a hung or leaking
tracker's child is killed and its job comes back as a failed run naming the frame, and the
Dask worker itself never hangs.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import logging
import os
import pickle
import socket
import tempfile
import threading
import time
import traceback
import warnings
from collections.abc import Iterable, Iterator
from concurrent.futures import CancelledError
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stt_bench.errors import (
    DaskExecutorError,
    DaskNotInstalled,
    RunError,
    SchedulerLost,
    WorkerDataError,
    WorkerPluginError,
)
from stt_bench.execution.executors.base import Executor
from stt_bench.execution.jobs import JobOutcome, JobSpec, compute_job, store_job
from stt_bench.execution.threads import configure_threads
from stt_bench.registry import ENV_PLUGINS, Registry

__all__ = [
    "DaskExecutor",
    "DaskExecutorError",
    "DaskNotInstalled",
    "SchedulerLost",
    "WorkerDataError",
    "WorkerPluginError",
]

TIMINGS = ("parallel", "serial")

#: Dask settings that would make a worker time trackers differently from a local run: the
#: nanny's MALLOC_TRIM_THRESHOLD_ (glibc then maps and unmaps every large array: numpy
#: trackers ran at half their FPS) and one BLAS thread, and the statistical profiler that
#: samples every thread's stack each 10 ms. None unsets a nanny variable.
TIMING_ENVIRON = ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                  "OPENBLAS_NUM_THREADS")
LOCAL_CLUSTER_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    **{f"distributed.nanny.pre-spawn-environ.{k}": None for k in TIMING_ENVIRON},
}







def _distributed() -> Any:
    try:
        import distributed
    except ImportError as exc:
        raise DaskNotInstalled(f"the dask executor needs Dask: "
                               f"pip install stt-bench[dask] ({exc})") from None
    return distributed


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


# --- what travels to the workers ----------------------------------------------------------


@dataclass(frozen=True)
class _Plugin:
    given: str  # as the user wrote it (for messages)
    ref: str  # an absolute path for files, else the module name
    source: bytes | None  # a file's contents, sent to workers that lack it


@dataclass(frozen=True)
class _Setup:
    """Everything a worker needs besides the job; small, pickled with each task."""

    plugins: tuple[_Plugin, ...]
    failed_here: frozenset[str]  # refs that fail on the client too (not a worker's fault)
    threads: int | None
    threads_by_host: dict[str, int] = field(default_factory=dict)
    serial: bool = False
    #: (timeout_frame, timeout_seq, memory_limit MiB or "auto"); None: jobs run in the worker
    watch: tuple[float | None, float | None, float | str | None] | None = None

    @property
    def key(self) -> str:
        h = hashlib.sha256()
        for p in self.plugins:
            h.update(p.ref.encode() + b"\0" + (p.source or b"") + b"\0")
        return h.hexdigest()[:16]


def _plugin_problems(registry: Registry, refs: dict[str, str]) -> dict[str, str]:
    """{ref: the registry's one-line complaint} for the plugins ``refs`` (ref -> the ref the
    registry was given) that failed to import or whose hooks raised."""
    found: dict[str, str] = {}
    for ref, local in refs.items():
        for problem in registry.problems:
            if f"plugin {local!r}" in problem:
                text = problem.removeprefix("stt-bench: ")
                found[ref] = _one_line(text.replace(f"skipping plugin {local!r}: ", ""))
                break
    return found


def _quiet_registry(refs: list[str], entry_points: bool = True) -> Registry:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # problems are compared, then reported as one line
        # env=False: the client's STT_BENCH_PLUGINS are already in ``refs``
        registry = Registry(refs, entry_point_plugins=entry_points, env=False)
        registry.trackers()  # plugin hooks run now, so their failures are known
    return registry


# --- the worker's side --------------------------------------------------------------------


@dataclass
class _WorkerState:
    registry: Registry
    problems: dict[str, str]  # plugin ref -> why it failed on this worker
    host: str
    refs: list[str] = field(default_factory=list)  # the plugins as this worker imports them


_STATES: dict[str, _WorkerState] = {}
_STATE_LOCK = threading.Lock()
# One job at a time per worker process: the runner seeds process-wide RNGs (numpy, torch,
# OpenCV) and sets process-wide thread counts per job, so two jobs in one process would
# change each other's boxes.
_JOB_LOCK = threading.Lock()
_threads_now: list[int] = []
# This worker process's watched child (reused across its jobs) and what it was made for.
_CHILD: dict[str, Any] = {}


def _materialise(plugin: _Plugin) -> str:
    """The path (or module) this worker imports ``plugin`` from: the client's own path where
    it holds the same file (a shared checkout), else the sent source in a temp folder."""
    if plugin.source is None:
        return plugin.ref
    path = Path(plugin.ref)
    with contextlib.suppress(OSError):
        if path.is_file() and path.read_bytes() == plugin.source:
            return plugin.ref
    digest = hashlib.sha256(plugin.source).hexdigest()[:16]
    target = Path(tempfile.gettempdir()) / "stt-bench-plugins" / digest / path.name
    if not target.is_file():  # content-addressed: racing workers write the same bytes
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(f"{target.name}.{os.getpid()}.tmp")
        tmp.write_bytes(plugin.source)
        os.replace(tmp, target)
    return str(target)


def _worker_state(setup: _Setup) -> _WorkerState:
    host = socket.gethostname()
    with _STATE_LOCK:
        state = _STATES.get(setup.key)
        if state is None:
            # A module missing here is this worker's problem to report, not the registry's
            # (it refuses a --plugin that does not exist at all, which is right on the client)
            absent = {p.ref: "ModuleNotFoundError: no such module here" for p in setup.plugins
                      if p.source is None and not _module_exists(p.ref)}
            local = {p.ref: _materialise(p) for p in setup.plugins if p.ref not in absent}
            registry = _quiet_registry(list(local.values()))
            state = _WorkerState(registry, {**absent, **_plugin_problems(registry, local)},
                                 host, list(local.values()))
            _STATES[setup.key] = state
    return state


def _module_exists(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except Exception:  # noqa: BLE001 - a parent package that fails to import: not here
        return False


def _job_threads(setup: _Setup, host: str, nthreads: int) -> int:
    """Threads per job: as asked, else the host's cores over its worker processes (known
    from the start-up probe), else over this worker's Dask threads (a late joiner)."""
    return setup.threads or setup.threads_by_host.get(host) or max(
        1, (os.cpu_count() or 1) // max(1, nthreads))


def _worker_nthreads() -> int:
    try:
        from distributed import get_worker

        return int(get_worker().state.nthreads)
    except (ImportError, ValueError, AttributeError):
        return 1


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "?"


def _check_worker(state: _WorkerState, setup: _Setup, trackers: Iterable[str],
                  frames: Iterable[tuple[str, str]], address: str) -> None:
    """Raise the one-line error for a plugin, tracker or dataset this worker lacks."""
    where = f"dask worker {address} (host {state.host})"
    for plugin in setup.plugins:
        problem = state.problems.get(plugin.ref)
        if problem and plugin.ref not in setup.failed_here:
            raise WorkerPluginError(f"plugin {plugin.given} loads here but not on "
                                    f"{where}: {problem}")
    known = state.registry.trackers()
    for name in trackers:
        if name not in known:
            raise WorkerPluginError(
                f"tracker {name!r} is not registered on {where}: install its "
                "plugin there (or pass it as --plugin FILE.py)"
                + (f"; worker problems: {'; '.join(state.problems.values())}"
                   if state.problems else ""))
    for dataset, frame in frames:
        if not os.path.exists(frame):
            raise WorkerDataError(
                f"dataset {dataset!r}: {frame} is missing on {where}; workers read "
                "the frames themselves, so the data must be at the same path on every worker")


def _configure(threads: int) -> None:
    if _threads_now != [threads]:
        configure_threads(threads)
        _threads_now[:] = [threads]


def _check_and_warm(setup: _Setup, trackers: list[str], frames: list[tuple[str, str]],
                    address: str, nthreads: int) -> dict[str, Any]:
    state = _worker_state(setup)
    _check_worker(state, setup, trackers, frames, address)
    import cv2  # noqa: F401 - imported now, not inside the first timed job
    with contextlib.suppress(ImportError):
        import torch  # noqa: F401
    return {"host": state.host, "pid": os.getpid(), "nthreads": nthreads,
            "cores": os.cpu_count() or 1,
            "environ": {k: os.environ.get(k) for k in TIMING_ENVIRON},
            "profile": _worker_profiling()}


def _worker_profiling() -> bool:
    try:
        import dask

        return bool(dask.config.get("distributed.worker.profile.enabled"))
    except ImportError:
        return False


async def _probe(setup: _Setup, trackers: list[str], frames: list[tuple[str, str]],
                 dask_worker: Any = None) -> dict[str, Any]:
    """Run on every worker at the start (``client.run``): build the registry, check plugins
    and data, import the heavy modules, and say what this worker is. In a thread, so the
    worker's event loop (heartbeats) is not held up by imports."""
    import asyncio

    return await asyncio.get_running_loop().run_in_executor(
        None, _check_and_warm, setup, trackers, frames, str(dask_worker.address),
        int(dask_worker.state.nthreads))


def _first_frames(jobs: Iterable[JobSpec]) -> list[tuple[str, str]]:
    seen: dict[str, tuple[str, str]] = {}
    for job in jobs:
        if job.sequence.frames and job.sequence.name not in seen:
            seen[job.sequence.name] = (job.dataset, str(job.sequence.frames[0]))
    return list(seen.values())


@contextlib.contextmanager
def _host_timing_lock(serial: bool) -> Iterator[None]:
    """With ``serial``, hold this host's timing lock: an OS file lock in the temp folder, so
    any number of worker processes on one host time one job at a time, and a worker killed
    while holding it releases it at once (the kernel drops the lock with the process)."""
    if not serial:
        yield
        return
    import fcntl

    path = os.path.join(tempfile.gettempdir(), "stt-bench-timing.lock")
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing drops the lock


def _watched(setup: _Setup, state: _WorkerState, threads: int, address: str) -> Any:
    """This worker process's watched child for ``setup`` (started, or reused while alive)."""
    from stt_bench.execution.executors.watchdog import Limits, WatchedChild, default_memory_limit

    assert setup.watch is not None
    frame, seq, memory = setup.watch
    limits = Limits(frame, seq, default_memory_limit() if memory == "auto" else memory)
    key = (setup.key, threads, limits)
    child = _CHILD.get("child")
    if child is not None and (_CHILD.get("key") != key or not child.alive
                              or child.proc.poll() is not None):
        child.stop()
        child = None
    if child is None:
        # env_plugins=False: STT_BENCH_PLUGINS are the client's, already in the refs
        child = WatchedChild(state.refs, threads, limits, env_plugins=False)
        _CHILD.update(child=child, key=key)
        try:
            child.wait_ready()
        except RunError as exc:
            _CHILD.clear()
            raise DaskExecutorError(f"dask worker {address} (host {state.host}): "
                                    f"{exc}") from None
    return child


def _dask_job(setup: _Setup, packed: bytes) -> JobOutcome:
    """The task: compute one job on this worker and send its outcome (files included) back.

    The job comes pickled on its own and is unpickled only once this worker has loaded the
    run's plugins: an experiment from a plugin file is an instance of a class of that file."""
    state = _worker_state(setup)
    job: JobSpec = pickle.loads(packed)  # noqa: S301 - our own client's job
    address = _worker_address()
    _check_worker(state, setup, [job.tracker], _first_frames([job]), address)
    nthreads = _worker_nthreads()
    with _JOB_LOCK, _host_timing_lock(setup.serial):
        threads = _job_threads(setup, state.host, nthreads)
        if setup.watch is None:
            _configure(threads)
            started = time.time()
            outcome = compute_job(state.registry, job)
        else:  # in the watched child: a hung or leaking tracker takes only the child down
            child = _watched(setup, state, threads, address)
            started = time.time()
            outcome = child.run_job(job)
            outcome.worker["memory_limit_mib"] = child.limits.memory_mib
        ended = time.time()
    outcome.worker.update({"executor": "dask", "address": address,
                           "nthreads": nthreads, "started": round(started, 6),
                           "ended": round(ended, 6)})
    return outcome


# --- the client's side --------------------------------------------------------------------


@contextlib.contextmanager
def _silenced(name: str = "distributed") -> Iterator[None]:
    """Mute Dask's own loggers (reconnect tracebacks after a lost scheduler ...)."""
    loggers = [logging.getLogger(name)] + [
        logging.getLogger(n) for n in list(logging.root.manager.loggerDict)
        if n.startswith(name + ".")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def _plugins(given: Iterable[str]) -> tuple[_Plugin, ...]:
    """The client's plugin list (arguments, then STT_BENCH_PLUGINS, as the registry reads
    them), files resolved and read here so workers import the same code."""
    refs = list(given)
    if os.environ.get(ENV_PLUGINS):
        refs += [r for r in os.environ[ENV_PLUGINS].split(os.pathsep) if r]
    out: list[_Plugin] = []
    for ref in dict.fromkeys(refs):
        path = Path(ref)
        # What the client itself lacks (a stale STT_BENCH_PLUGINS entry) is not sent: its
        # registry has already said so, and a worker without it is no worse off.
        if ref.endswith(".py") or path.is_file():  # the registry's own rule for files
            resolved = path.expanduser().resolve()
            with contextlib.suppress(OSError):
                out.append(_Plugin(ref, str(resolved), resolved.read_bytes()))
        elif _module_exists(ref):
            out.append(_Plugin(ref, ref, None))
    return tuple(out)


class DaskExecutor(Executor):
    """Jobs on a Dask cluster: a LocalCluster of processes sized to this machine
    (``scheduler=None``), or the running scheduler at ``tcp://HOST:PORT``.

    Each worker process runs one job at a time with ``threads`` threads (default: its
    host's cores / worker processes there) and its own registry of the same plugins.
    ``workers`` sizes the LocalCluster (default cores / threads; unused with a scheduler).
    ``timing="serial"`` times one job per host at a time. With ``timeout_frame`` (s),
    ``timeout_seq`` (s) or ``memory_limit`` (MiB per job, or ``"auto"``: 80% of each worker
    host's memory) every worker runs its jobs in a watched child process, killed when its
    tracker hangs or leaks (see :mod:`stt_bench.execution.executors.watchdog`). Use as a
    context manager, or call :meth:`close` (it shuts down a LocalCluster it started).

    Raises (all :class:`DaskExecutorError`, one line each): :class:`DaskNotInstalled`,
    :class:`SchedulerLost` (unreachable or gone), :class:`WorkerPluginError`,
    :class:`WorkerDataError`.
    """

    name = "dask"

    def __init__(self, scheduler: str | None = None, plugins: Iterable[str] = (),
                 threads: int | None = None, timing: str = "parallel",
                 workers: int | None = None, timeout_frame: float | None = None,
                 timeout_seq: float | None = None,
                 memory_limit: float | str | None = None) -> None:
        if timing not in TIMINGS:
            raise ValueError(f"timing must be one of {', '.join(TIMINGS)}, not {timing!r}")
        distributed = _distributed()
        self.timing = timing
        self.timeout_frame, self.timeout_seq = timeout_frame or None, timeout_seq or None
        self.memory_limit = memory_limit or None  # "auto": resolved on each worker
        self.plugins = _plugins(plugins)
        self.threads = int(threads) if threads else None
        self.scheduler = scheduler
        self._cluster: Any = None
        self._lost = False
        self._failed_here: frozenset[str] | None = None
        if scheduler is None:
            cores = os.cpu_count() or 1
            n = max(1, int(workers) if workers else cores // (self.threads or 1))
            self.threads = self.threads or max(1, cores // n)
            # One Dask thread per worker process: each job gets the whole ``threads`` budget,
            # and worker-process isolation keeps jobs from sharing process-wide state.
            import dask

            seed = os.environ.get("PYTHONHASHSEED")
            with dask.config.set(LOCAL_CLUSTER_CONFIG):
                self._cluster = distributed.LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                    silence_logs=logging.ERROR)
            if seed is None:  # the nanny sets the workers' seed in this process's environ
                os.environ.pop("PYTHONHASHSEED", None)
            address = self._cluster.scheduler_address
        else:
            address = scheduler
        try:
            self.client = distributed.Client(address, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            self.close()
            raise SchedulerLost(f"cannot reach the Dask scheduler at {address}: "
                                f"{_one_line(exc)}") from None
        self.address = address
        self.workers = max(1, len(self._worker_info()))
        hosts = self._hosts()
        self.concurrent_per_host = 1 if timing == "serial" else max(
            [*(len(v) for v in hosts.values()), 1])

    # --- cluster state -------------------------------------------------------------------

    def _worker_info(self) -> dict[str, Any]:
        try:
            return dict(self.client.scheduler_info(n_workers=-1)["workers"])
        except TypeError:  # older distributed: no n_workers, and all workers
            return dict(self.client.scheduler_info()["workers"])

    def _hosts(self) -> dict[str, list[str]]:
        """The scheduler's view: host (IP) -> worker addresses."""
        hosts: dict[str, list[str]] = {}
        for address, info in self._worker_info().items():
            hosts.setdefault(str(info.get("host", address)), []).append(address)
        return hosts

    # --- running -------------------------------------------------------------------------

    def _lost_error(self, exc: BaseException | None = None) -> SchedulerLost:
        self._lost = True
        why = f" ({_one_line(exc)})" if exc is not None and str(exc) else ""
        with _silenced(), contextlib.suppress(Exception):
            self.client.close(timeout=2)
        return SchedulerLost(f"lost the Dask scheduler at {self.address}{why}; "
                             "finished runs are stored: run the same command again to resume")

    def _setup(self, jobs: list[JobSpec]) -> _Setup:
        if self._failed_here is None:  # once: this imports the plugin files again
            here = _quiet_registry([p.ref for p in self.plugins], entry_points=False)
            self._failed_here = frozenset(
                _plugin_problems(here, {p.ref: p.ref for p in self.plugins}))
        failed = self._failed_here
        watch = ((self.timeout_frame, self.timeout_seq, self.memory_limit)
                 if self.timeout_frame or self.timeout_seq or self.memory_limit else None)
        base = _Setup(self.plugins, failed, self.threads, serial=self.timing == "serial",
                      watch=watch)
        trackers = sorted({j.tracker for j in jobs})
        try:
            infos = self.client.run(_probe, base, trackers, _first_frames(jobs))
        except DaskExecutorError:
            raise
        except (OSError, CancelledError) as exc:
            if self.client.status != "running":
                raise self._lost_error(exc) from None
            raise
        per_host: dict[str, list[dict[str, Any]]] = {}
        for info in infos.values():
            per_host.setdefault(info["host"], []).append(info)
        threads_by_host = {host: max(1, v[0]["cores"] // len(v)) for host, v in per_host.items()}
        here = {k: os.environ.get(k) for k in TIMING_ENVIRON}
        odd = next(((a, i) for a, i in infos.items()
                    if i.get("environ", here) != here or i.get("profile")), None)
        if odd is not None:
            diff = [f"{k}={v}" for k, v in odd[1]["environ"].items() if here.get(k) != v]
            diff += ["the profiler on"] if odd[1].get("profile") else []
            warnings.warn(
                f"stt-bench: dask worker {odd[0]} does not time like this machine would "
                f"({', '.join(diff)}; Dask's defaults): start workers as docs/distributed.md "
                "says, or compare FPS only between runs on the same workers",
                RuntimeWarning, stacklevel=3)
        many = [a for a, i in infos.items() if i["nthreads"] > 1]
        if many:
            warnings.warn(
                f"stt-bench: dask worker {many[0]} has {infos[many[0]]['nthreads']} threads; "
                "stt-bench runs one job at a time per worker process: start workers with "
                "--nthreads 1 --nworkers N for N jobs per host", RuntimeWarning, stacklevel=3)
        if infos:
            self.workers = len(infos)
            if self.timing != "serial":
                self.concurrent_per_host = max(len(v) for v in per_host.values())
        return _Setup(self.plugins, failed, self.threads, threads_by_host, base.serial,
                      watch)

    def run(self, jobs: list[JobSpec], bar: Any = None) -> Iterator[tuple[JobSpec, JobOutcome]]:
        if not jobs:
            return
        distributed = _distributed()
        if self._lost or self.client.status != "running":
            raise self._lost_error()
        setup = self._setup(jobs)
        futures = {}
        for job in jobs:
            plan = job.run_plan
            key = (f"stt-bench-{job.tracker}-{job.sequence.name}-{plan.index}-"
                   f"{os.urandom(4).hex()}")
            # No retries= for exceptions: compute_job turns tracker errors into outcomes, so
            # a task raises only for a worker that lacks a plugin or data, which a retry
            # does not fix. A worker that dies mid-job is another matter: the scheduler
            # reruns its jobs elsewhere (distributed.scheduler.allowed-failures, default 3).
            fut = self.client.submit(_dask_job, setup, pickle.dumps(job), key=key, pure=False)
            futures[fut] = job
        hosts = self._hosts()
        try:
            for fut in distributed.as_completed(list(futures), loop=self.client.loop):
                job = futures.pop(fut)
                outcome = self._outcome(fut, job, distributed)
                if self.timing == "serial":
                    outcome.worker["concurrent_per_host"] = 1
                else:
                    address = outcome.worker.get("address", "")
                    if not any(address in v for v in hosts.values()):
                        hosts = self._hosts()  # a worker that joined during the run
                    mates = next((v for v in hosts.values() if address in v), [address])
                    outcome.worker["concurrent_per_host"] = len(mates)
                    self.concurrent_per_host = max(self.concurrent_per_host, len(mates))
                store_job(job, outcome)
                if bar is not None:
                    bar.update(job.frames)
                yield job, outcome
        finally:
            if futures and not self._lost:  # stopped early: leave nothing running
                with contextlib.suppress(Exception):
                    self.client.cancel(list(futures))

    def _outcome(self, fut: Any, job: JobSpec, distributed: Any) -> JobOutcome:
        try:
            return fut.result()
        except DaskExecutorError:
            raise
        except distributed.KilledWorker as exc:
            # The job took its worker down every time it ran (a crash or out of memory in
            # the tracker): a failed run, stored as such; a rerun tries it again.
            plan = job.run_plan
            error = (f"KilledWorker: the job's Dask worker died each time it ran it "
                     f"({_one_line(exc)})")
            text = (f"tracker {job.tracker!r} on sequence {job.sequence.name!r} (run "
                    f"{plan.index}) killed its Dask worker repeatedly\n"
                    + "".join(traceback.format_exception_only(exc)))
            return JobOutcome(job.tracker, job.sequence.name, "failed", run=plan.index,
                              error=error, error_text=text, worker={"executor": "dask"})
        except (CancelledError, OSError) as exc:
            if self.client.status != "running":
                raise self._lost_error(exc) from None
            raise DaskExecutorError(f"dask job {fut.key} was cancelled on the "
                                    f"scheduler: {_one_line(exc)}") from None

    # --- life cycle ----------------------------------------------------------------------

    def close(self) -> None:
        """Disconnect; shut down the LocalCluster this executor started (if any)."""
        client = getattr(self, "client", None)
        with _silenced():
            if client is not None:
                with contextlib.suppress(Exception):
                    client.close(timeout=5)
            if self._cluster is not None:
                with contextlib.suppress(Exception):
                    self._cluster.close(timeout=10)
                self._cluster = None

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
