"""The executor interface: where the runner's jobs are computed."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from typing import Any

from stt_bench.execution.jobs import JobOutcome, JobSpec

__all__ = ["Executor"]


class Executor(ABC):
    """Where jobs run. ``run`` yields each (job, outcome) as it finishes, in any order, after
    writing it with :func:`~stt_bench.execution.jobs.store_job` in this process (workers only
    compute: see :func:`~stt_bench.execution.jobs.compute_job`); a job's own failures are
    outcomes, never exceptions. ``bar`` (a
    tqdm or None) is advanced by the frames the executor has seen."""

    name: str = "local"
    #: jobs that run at once (the runner gives each cores / workers threads)
    workers: int = 1
    #: timed jobs that may share one host at a time (> 1: their FPS slow each other down)
    concurrent_per_host: int = 1

    @abstractmethod
    def run(self, jobs: list[JobSpec], bar: Any = None) -> Iterator[tuple[JobSpec, JobOutcome]]:
        """Run ``jobs``; yield (job, outcome) as each finishes."""

    def close(self) -> None:  # noqa: B027 - most executors hold nothing to release
        """Release what the executor holds (child processes, a cluster); idempotent."""
