"""Executors without a watchdog: this process, or a process pool (``--timeout-frame 0``)."""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from typing import Any

from stt_bench.execution.executors.base import Executor
from stt_bench.execution.jobs import JobOutcome, JobSpec, compute_job, execute_job, store_job
from stt_bench.execution.threads import configure_threads
from stt_bench.registry import Registry

__all__ = ["LocalExecutor", "ProcessExecutor"]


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

            outcome = execute_job(self.registry, job, on_frame=tick if bar is not None else None)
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
