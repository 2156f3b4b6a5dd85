"""A hung tracker must not hang the run: jobs in watched child processes, with timeouts.

:class:`WatchedExecutor` runs jobs in ``workers`` child processes (started once and reused,
so a run pays the start-up once per worker). Each child reports every frame over a pipe;
when no frame arrives for ``timeout_frame`` seconds, or a run takes longer than
``timeout_seq``, that child is killed, its job is recorded as failed with the frame it hung
on, a fresh child takes its place and the other jobs go on. Results are written by the parent
(as every executor does), so a killed child leaves nothing half-written.

:class:`WatchedChild` is one such child; the Dask executor drives one per worker process the
same way (:meth:`WatchedChild.run_job`).

A memory limit is enforced the same way: the child puts its resident memory (RSS, from
``/proc/self/statm``) in each frame's report and the parent also reads it from
``/proc/<pid>/statm`` twice a second, so a leaking tracker is killed with the frame it was on.
Not ``RLIMIT_AS`` / ``RLIMIT_DATA``: they count address space that torch, BLAS and CUDA
reserve without using, and turn an overrun into a ``MemoryError`` (or a NULL from malloc)
inside whatever library asked, which a tracker may catch or crash on.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
import warnings
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection, Pipe, wait
from pathlib import Path
from typing import Any

from stt_bench.errors import RunError
from stt_bench.execution.executors.base import Executor
from stt_bench.execution.jobs import JobOutcome, JobSpec, compute_job, store_job
from stt_bench.execution.threads import configure_threads, where_am_i

__all__ = ["DEFAULT_MEMORY_SHARE", "DEFAULT_TIMEOUT_FRAME", "Limits", "WatchedChild",
           "WatchedExecutor", "default_memory_limit"]

#: seconds without a frame before a job counts as hung (a first-frame training of a deep
#: tracker on a slow CPU takes tens of seconds; nothing legitimate takes minutes)
DEFAULT_TIMEOUT_FRAME = 300.0
#: seconds a fresh child may take to import and load the plugins
STARTUP_TIMEOUT = 300.0
#: the parent looks at its children at least this often, even when none says anything (a
#: child whose pipe a grandchild still holds open dies without an end-of-file)
POLL_S = 1.0
#: the parent reads a busy child's memory this often between its frame reports
MEMORY_POLL_S = 0.5
#: the default --memory-limit per job: this share of the machine's (or container's) memory,
#: so a leak is stopped before the kernel's OOM killer picks a victim (maybe the run itself)
DEFAULT_MEMORY_SHARE = 0.8

# The child's own start, on the parent's sys.path (as multiprocessing's spawn does): the same
# stt_bench, and module plugins wherever the parent found them.
_CHILD_CODE = ("import json, sys; sys.path[:] = json.loads(sys.argv[2]); "
               "from stt_bench.execution.executors.watchdog import _child_main; "
               "_child_main(int(sys.argv[1]))")


@dataclass(frozen=True)
class Limits:
    """What a watched job may take; None: no limit."""

    timeout_frame: float | None = DEFAULT_TIMEOUT_FRAME
    timeout_seq: float | None = None
    memory_mib: float | None = None


def _read_int(path: str) -> int | None:
    try:
        return int(Path(path).read_text().split()[0])
    except (OSError, ValueError, IndexError):  # absent, or cgroup v2's "max"
        return None


def default_memory_limit() -> int | None:
    """MiB: :data:`DEFAULT_MEMORY_SHARE` of this machine's memory, or of its cgroup's limit
    when that is lower (a container); None where neither is known."""
    sizes = []
    with contextlib.suppress(ValueError, OSError, AttributeError):
        sizes.append(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        limit = _read_int(path)
        if limit and limit < 2**60:  # cgroup v1 writes "no limit" as a huge number
            sizes.append(limit)
    return int(min(sizes) * DEFAULT_MEMORY_SHARE / 2**20) if sizes else None


_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def rss_mib(pid: int | str = "self") -> float | None:
    """Resident memory of process ``pid`` in MiB (Linux ``/proc``); None where unknown."""
    try:
        with open(f"/proc/{pid}/statm", "rb") as fh:
            return int(fh.read().split()[1]) * _PAGE / 2**20
    except (OSError, ValueError, IndexError):
        return None


def _mib(value: float) -> str:
    return f"{value:.0f}" if float(value).is_integer() else f"{value:g}"


def _die_with_parent() -> None:
    """Linux: the kernel kills this child when its parent dies (a ``kill -9`` of the run), so a
    hung tracker never outlives it."""
    with contextlib.suppress(Exception):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _child_main(fd: int) -> None:
    """The child: set up as the parent says, then run jobs as they come, one at a time."""
    parent = os.getppid()
    _die_with_parent()
    if os.getppid() != parent:  # the parent died before prctl: nobody is listening
        return
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    warnings.simplefilter("ignore")  # the parent reported plugin problems already
    conn = Connection(fd)
    plugins, threads, env_plugins, measure = conn.recv()
    configure_threads(threads)
    from stt_bench.registry import Registry

    registry = Registry(plugins, env=env_plugins)
    conn.send(("ready", rss_mib()))  # start-up is not the first frame's time
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):  # the parent is gone: nothing left to do
            return
        if job is None:
            return
        beats = [0]

        def beat(n: list[int] = beats) -> None:
            n[0] += 1  # with the memory now, so that a leak is caught on the frame it grew
            conn.send(("frame", (n[0], rss_mib() if measure else None)))

        conn.send(("done", compute_job(registry, job, on_frame=beat)))


class WatchedChild:
    """One child process that runs jobs while its parent watches the clock."""

    def __init__(self, plugins: list[str], threads: int, limits: Limits,
                 env_plugins: bool = True) -> None:
        self.threads, self.limits = int(threads), limits
        here, there = Pipe()
        # subprocess, not multiprocessing: a Dask worker is a daemonic process, which
        # multiprocessing forbids to have children; and no fork after torch/OpenCV threads.
        self.proc = subprocess.Popen([sys.executable, "-c", _CHILD_CODE, str(there.fileno()),
                                      json.dumps(sys.path)], pass_fds=[there.fileno()],
                                     stdin=subprocess.DEVNULL)
        there.close()
        self.conn: Connection | None = here
        self.ready_by = time.monotonic() + STARTUP_TIMEOUT
        self.ready = False
        self.job: JobSpec | None = None
        self.started = self.last = 0.0
        self.frame = 0  # frames this job has reported
        self.ready_mib: float | None = None  # its memory when it was ready
        self.next_memory = float("inf")
        with contextlib.suppress(OSError):
            here.send((list(plugins), self.threads, env_plugins, bool(limits.memory_mib)))

    # --- state -------------------------------------------------------------------------------

    @property
    def busy(self) -> bool:
        return self.job is not None

    def deadline(self) -> float:
        """The monotonic time by which this child must have said something."""
        if not self.ready:
            return self.ready_by
        if self.job is None:
            return float("inf")
        times = [float("inf")]
        if self.limits.timeout_frame:
            times.append(self.last + self.limits.timeout_frame)
        if self.limits.timeout_seq:
            times.append(self.started + self.limits.timeout_seq)
        if self.limits.memory_mib:
            times.append(self.next_memory)
        return min(times)

    def give(self, job: JobSpec) -> None:
        assert self.ready and self.job is None and self.conn is not None
        self.job, self.frame = job, 0
        self.started = self.last = time.monotonic()
        self.next_memory = self.started + MEMORY_POLL_S
        with contextlib.suppress(OSError):  # it has died: the next read says so
            self.conn.send(job)

    def _frame_no(self) -> int:
        """The 1-based frame of the sequence the job is on (as a tracker's own error names)."""
        start = self.job.run_plan.start if self.job is not None else 0
        return start + self.frame + 1

    # --- what it said --------------------------------------------------------------------

    def read(self, bar: Any = None) -> JobOutcome | None:
        """Take every message waiting; the job's outcome when it has one (done, or the child
        died), else None. Raises RunError for a child that dies while starting."""
        assert self.conn is not None
        while True:
            try:
                if not self.conn.poll(0):
                    break
                kind, value = self.conn.recv()
            except (EOFError, OSError):
                return self._died(bar)
            if kind == "ready":
                self.ready, self.ready_mib = True, value
            elif kind == "frame":
                self.frame, self.last = int(value[0]), time.monotonic()
                if bar is not None:
                    bar.update(1)
                if self._over(value[1]):  # grown on the frame just reported
                    return self._fail(self._too_big(self._frame_no() - 1), bar)
            elif kind == "done":
                outcome: JobOutcome = value
                job, self.job = self.job, None
                if bar is not None and outcome.status == "failed" and job is not None:
                    bar.update(max(0, job.frames - self.frame))
                self._recycle_if_bloated()
                return outcome
        if self.proc.poll() is not None:  # dead, though its pipe is still open somewhere
            return self._died(bar)
        return None

    def check(self, bar: Any = None) -> JobOutcome | None:
        """After :meth:`read`: kill the child if it is past its deadline, returning the
        job's failed outcome. Raises RunError for a child that never got ready."""
        now = time.monotonic()
        if now < self.deadline():
            return None
        if self.job is not None and now >= self.next_memory:
            self.next_memory = now + MEMORY_POLL_S
            if self._over(rss_mib(self.proc.pid)):  # grown inside the frame it is on
                return self._fail(self._too_big(self._frame_no()), bar)
            if now < self.deadline():
                return None
        if not self.ready:
            code = self.proc.poll()
            self.kill()
            raise RunError(f"the watched tracker process did not start within "
                           f"{STARTUP_TIMEOUT:g} s (exit code {code})")
        lim = self.limits
        if lim.timeout_seq and now - self.started >= lim.timeout_seq:
            why = (f"timed out: the run took over {lim.timeout_seq:g} s (--timeout-seq), "
                   f"at frame {self._frame_no()}")
        else:
            why = (f"hung on frame {self._frame_no()}: no answer for "
                   f"{lim.timeout_frame:g} s (--timeout-frame)")
        return self._fail(why, bar)

    def _over(self, mib: float | None) -> bool:
        return bool(self.limits.memory_mib) and mib is not None and mib > self.limits.memory_mib

    def _too_big(self, frame: int) -> str:
        assert self.limits.memory_mib
        return f"used more than {_mib(self.limits.memory_mib)} MiB on frame {frame} " \
               "(--memory-limit)"

    def _recycle_if_bloated(self) -> None:
        """A child that kept over half its headroom after a job is replaced: what a job left
        behind (a leak under the limit, memory the allocator did not give back) must not be
        charged to the next job."""
        limit = self.limits.memory_mib
        if not limit or self.ready_mib is None:
            return
        now = rss_mib(self.proc.pid)
        if now is not None and now > (self.ready_mib + limit) / 2:
            self.stop()

    def _died(self, bar: Any = None) -> JobOutcome | None:
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(timeout=5)  # let it finish dying, to read its exit code
        code = self.proc.returncode
        if self.job is None:  # no job lost: only a child that never started is an error
            starting = not self.ready
            self.kill()
            if starting:
                raise RunError(f"the watched tracker process exited while starting "
                               f"(exit code {code})")
            return None
        return self._fail(f"the tracker's process died on frame {self._frame_no()} "
                          f"(exit code {code})", bar)

    def _fail(self, why: str, bar: Any = None) -> JobOutcome:
        job = self.job
        assert job is not None
        pid, frame = self.proc.pid, self.frame
        self.kill()
        self.job = None
        if bar is not None:  # the frames this job will never show
            bar.update(max(0, job.frames - frame))
        plan = job.run_plan
        return JobOutcome(job.tracker, job.sequence.name, "failed", run=plan.index, error=why,
                          error_text=f"tracker {job.tracker!r} on sequence "
                                     f"{job.sequence.name!r} (run {plan.index}): {why}\n",
                          worker={**where_am_i(self.threads), "pid": pid})

    # --- life ------------------------------------------------------------------------------

    @property
    def alive(self) -> bool:
        return self.conn is not None

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout=5)
        if self.conn is not None:
            self.conn.close()
        self.conn = None

    def stop(self) -> None:
        """Ask an idle child to leave (it exits at once); kill it otherwise."""
        if self.conn is not None and self.job is None and self.proc.poll() is None:
            with contextlib.suppress(OSError):
                self.conn.send(None)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout=5)
        self.kill()

    def wait_ready(self) -> None:
        """Block until the child is ready (RunError if it never is)."""
        while not self.ready:
            assert self.conn is not None
            self.conn.poll(max(0.0, min(POLL_S, self.deadline() - time.monotonic())))
            self.read()
            self.check()

    def run_job(self, job: JobSpec) -> JobOutcome:
        """Run ``job`` here and block until its outcome (done, failed, hung or died)."""
        self.wait_ready()
        self.give(job)
        while True:
            assert self.conn is not None
            self.conn.poll(max(0.0, min(POLL_S, self.deadline() - time.monotonic())))
            outcome = self.read() or self.check()
            if outcome is not None:
                return outcome


class WatchedExecutor(Executor):
    """This machine, ``workers`` jobs at a time, each in a child process the parent watches."""

    name = "watched"

    def __init__(self, plugins: list[str], threads: int,
                 timeout_frame: float | None = DEFAULT_TIMEOUT_FRAME,
                 timeout_seq: float | None = None, workers: int = 1,
                 memory_limit: float | None = None) -> None:
        self.plugins, self.threads = list(plugins), int(threads)
        self.timeout_frame, self.timeout_seq = timeout_frame, timeout_seq
        self.memory_limit = memory_limit  # MiB per job process
        self.workers = self.concurrent_per_host = max(1, int(workers))
        self._children: list[WatchedChild] = []
        if memory_limit and rss_mib() is None:
            warnings.warn("stt-bench: --memory-limit is not enforced on this system (no "
                          "/proc to read a process's memory from)", RuntimeWarning,
                          stacklevel=2)

    @property
    def limits(self) -> Limits:
        return Limits(self.timeout_frame, self.timeout_seq, self.memory_limit)

    def _spawn(self) -> WatchedChild:
        return WatchedChild(self.plugins, self.threads, self.limits)

    def close(self) -> None:
        for child in self._children:
            child.stop()
        self._children = []

    def run(self, jobs: list[JobSpec], bar: Any = None) -> Iterator[tuple[JobSpec, JobOutcome]]:
        todo = deque(jobs)
        try:
            # All children start at once; each says when it is ready for its first job.
            self._children = [self._spawn() for _ in range(min(self.workers, len(todo)))]
            running: dict[int, JobSpec] = {}  # id(child) -> its job
            while todo or running:
                for child in self._children:
                    if child.ready and not child.busy and todo:
                        job = todo.popleft()
                        if bar is not None:
                            bar.set_description(f"{job.tracker} {job.sequence.name}",
                                                refresh=False)
                        child.give(job)
                        running[id(child)] = job
                soonest = min(c.deadline() for c in self._children)
                wait([c.conn for c in self._children if c.conn is not None],
                     timeout=max(0.0, min(POLL_S, soonest - time.monotonic())))
                finished: list[tuple[JobSpec, JobOutcome]] = []
                for i, child in enumerate(self._children):
                    outcome = child.read(bar) or child.check(bar)
                    if outcome is not None:
                        finished.append((running.pop(id(child)), outcome))
                    if not child.alive:  # killed (hung) or dead: a fresh one if work is left
                        fresh = self._spawn() if len(todo) > 0 else None
                        if fresh is not None:
                            self._children[i] = fresh
                self._children = [c for c in self._children if c.alive]
                for job, outcome in finished:
                    store_job(job, outcome)
                    yield job, outcome
        finally:
            self.close()
