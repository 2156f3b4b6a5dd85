"""A hung tracker must not hang the run: jobs in watched child processes, with timeouts.

:class:`WatchedExecutor` runs jobs in ``workers`` child processes (started once and reused,
so a run pays the start-up once per worker). Each child reports every frame over a pipe;
when no frame arrives for ``timeout_frame`` seconds, or a run takes longer than
``timeout_seq``, that child is killed, its job is recorded as failed with the frame it hung
on, a fresh child takes its place and the other jobs go on. Results are written by the parent
(as every executor does), so a killed child leaves nothing half-written.

:class:`WatchedChild` is one such child; the Dask executor drives one per worker process the
same way (:meth:`WatchedChild.run_job`).
"""

from __future__ import annotations

import contextlib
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

from stt_bench.runner import (
    Executor,
    JobOutcome,
    JobSpec,
    RunError,
    compute_job,
    configure_threads,
    store_job,
    where_am_i,
)

__all__ = ["DEFAULT_TIMEOUT_FRAME", "Limits", "WatchedChild", "WatchedExecutor"]

#: seconds without a frame before a job counts as hung (a first-frame training of a deep
#: tracker on a slow CPU takes tens of seconds; nothing legitimate takes minutes)
DEFAULT_TIMEOUT_FRAME = 300.0
#: seconds a fresh child may take to import and load the plugins
STARTUP_TIMEOUT = 300.0
#: the parent looks at its children at least this often, even when none says anything (a
#: child whose pipe a grandchild still holds open dies without an end-of-file)
POLL_S = 1.0

# The child's own start: the stt_bench it must import is the parent's, wherever it lives.
_CHILD_CODE = ("import sys; sys.path.insert(0, sys.argv[2]); "
               "from stt_bench.watchdog import _child_main; _child_main(int(sys.argv[1]))")


@dataclass(frozen=True)
class Limits:
    """What a watched job may take; None: no limit."""

    timeout_frame: float | None = DEFAULT_TIMEOUT_FRAME
    timeout_seq: float | None = None

    @property
    def any(self) -> bool:
        return bool(self.timeout_frame or self.timeout_seq)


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
    path, plugins, threads, env_plugins = conn.recv()
    sys.path[:] = list(dict.fromkeys([*path, *sys.path]))  # module plugins the parent found
    configure_threads(threads)
    from stt_bench.registry import Registry

    registry = Registry(plugins, env=env_plugins)
    conn.send(("ready", os.getpid()))  # start-up is not the first frame's time
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):  # the parent is gone: nothing left to do
            return
        if job is None:
            return
        beats = [0]

        def beat(n: list[int] = beats) -> None:
            n[0] += 1
            conn.send(("frame", n[0]))

        conn.send(("done", compute_job(registry, job, on_frame=beat)))


class WatchedChild:
    """One child process that runs jobs while its parent watches the clock."""

    def __init__(self, plugins: list[str], threads: int, limits: Limits,
                 env_plugins: bool = True) -> None:
        self.threads, self.limits = int(threads), limits
        here, there = Pipe()
        root = str(Path(__file__).resolve().parents[1])
        # subprocess, not multiprocessing: a Dask worker is a daemonic process, which
        # multiprocessing forbids to have children; and no fork after torch/OpenCV threads.
        self.proc = subprocess.Popen([sys.executable, "-c", _CHILD_CODE, str(there.fileno()),
                                      root], pass_fds=[there.fileno()], stdin=subprocess.DEVNULL)
        there.close()
        self.conn: Connection | None = here
        self.ready_by = time.monotonic() + STARTUP_TIMEOUT
        self.ready = False
        self.job: JobSpec | None = None
        self.started = self.last = 0.0
        self.frame = 0  # frames this job has reported
        with contextlib.suppress(OSError):
            here.send((list(sys.path), list(plugins), self.threads, env_plugins))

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
        return min(times)

    def give(self, job: JobSpec) -> None:
        assert self.ready and self.job is None and self.conn is not None
        self.job, self.frame = job, 0
        self.started = self.last = time.monotonic()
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
                self.ready = True
            elif kind == "frame":
                self.frame, self.last = int(value), time.monotonic()
                if bar is not None:
                    bar.update(1)
            elif kind == "done":
                outcome: JobOutcome = value
                job, self.job = self.job, None
                if bar is not None and outcome.status == "failed" and job is not None:
                    bar.update(max(0, job.frames - self.frame))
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
                 timeout_seq: float | None = None, workers: int = 1) -> None:
        self.plugins, self.threads = list(plugins), int(threads)
        self.timeout_frame, self.timeout_seq = timeout_frame, timeout_seq
        self.workers = self.concurrent_per_host = max(1, int(workers))
        self._children: list[WatchedChild] = []

    @property
    def limits(self) -> Limits:
        return Limits(self.timeout_frame, self.timeout_seq)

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
