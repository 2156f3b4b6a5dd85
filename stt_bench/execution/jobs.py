"""One job = one run of one tracker on one sequence: its seed, its computation and the
writing of its files."""

from __future__ import annotations

import random
import sys
import time
import traceback
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stt_bench.boxes import invalid as invalid_boxes
from stt_bench.contract.tracker import build_params, close_tracker
from stt_bench.datasets.base import Sequence
from stt_bench.execution.threads import where_am_i
from stt_bench.experiments.base import Experiment, RunPlan
from stt_bench.experiments.otb import OPE
from stt_bench.registry import Registry
from stt_bench.results.store import ResultStore
from stt_bench.results.timing import fps_summary

__all__ = ["JobOutcome", "JobSpec", "compute_job", "job_seed", "store_job"]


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
        cpu_start = time.process_time()
        try:
            record = exp.execute(tracker, job.sequence, plan, on_frame=on_frame)
        finally:
            close_tracker(tracker)  # trackers holding processes or devices release them
        # FPS is the caller's wall time of init/update; CPU the tracker spends off that path
        # (a background fine-tuning thread) is recorded beside it so the FPS stays honest
        cpu = {"process_cpu_s": round(time.process_time() - cpu_start, 3)}
        background = getattr(tracker, "background_cpu_s", None)
        if isinstance(background, float | int):
            cpu["background_cpu_s"] = round(float(background), 3)
    except Exception as exc:  # noqa: BLE001 - one failing job must not end the run
        where = f" (run {plan.index}: {plan.label})" if plan.label else ""
        text = (f"tracker {job.tracker!r} failed on sequence {job.sequence.name!r}{where}\n"
                + traceback.format_exc())
        from stt_bench.execution.loop import TrackerError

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
                      worker={**where_am_i(), **cpu})


def store_job(job: JobSpec, outcome: JobOutcome) -> None:
    """Write a finished job's files (or its error) atomically, the result file last."""
    store = ResultStore(job.results)
    plan = job.run_plan
    args = (job.dataset, job.tracker, job.sequence.name, job.experiment.folder, plan.index)
    if outcome.status == "failed":
        store.write_run_error(*args, outcome.error_text or outcome.error)
    else:
        store.write_run(*args, outcome.files)


def execute_job(registry: Registry, job: JobSpec,
                 on_frame: Callable[[], None] | None = None) -> JobOutcome:
    """compute_job then store_job, in this process."""
    outcome = compute_job(registry, job, on_frame)
    store_job(job, outcome)
    return outcome
