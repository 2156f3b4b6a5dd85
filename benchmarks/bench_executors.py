"""Throughput of the executors on one job set: Dask (2 local workers) against the local
process pool (``--jobs 2``) and this process (``--jobs 1``).

    python benchmarks/bench_executors.py [--trackers mosse-np,kcf] [--frames 60] \
        [--workers 2] [--repeat 1]

The job set is every (tracker, sequence) of stt-synth's test split, each sequence cut to its
first ``--frames`` frames (0: whole sequences; the frames are read from disk by the workers,
as in a real run). Every executor runs the same jobs with one thread per job into a fresh
results folder, and must write the same box files as the local run.

- ``wall``: run_benchmark's wall time; for Dask "cold" also counts starting the LocalCluster
  (each ``stt-bench run --executor dask`` pays it, as each ``--jobs 2`` run spawns its
  pool), "warm" is a second run on the same cluster.
- ``jobs/s`` = jobs / wall; ``vs pool`` = that over the process pool's jobs/s (the acceptance:
  Dask >= 0.90).
- ``overhead ms/job`` = (wall x workers - local wall) / jobs: time the executor's slots spent
  on anything but the jobs themselves (the local run's wall is the jobs' own time).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import stt_bench
from stt_bench.datasets.base import Dataset
from stt_bench.execution.executors.base import Executor
from stt_bench.execution.executors.local import LocalExecutor, ProcessExecutor
from stt_bench.execution.runner import run_benchmark
from stt_bench.registry import Registry

STARTUP: list[float] = []  # seconds each timed_run spent building its executor


def cut(dataset: Dataset, frames: int) -> Dataset:
    """``dataset`` with each sequence cut to its first ``frames`` frames (0: as is)."""
    if frames <= 0:
        return dataset
    seqs = [dataclasses.replace(
        s, frames=s.frames[:frames], ground_truth=s.ground_truth[:frames],
        frame_attributes={k: v[:frames] for k, v in s.frame_attributes.items()})
        for s in dataset]
    return dataclasses.replace(dataset, sequences=seqs)


def box_files(results: Path) -> dict[str, bytes]:
    return {str(p.relative_to(results)): p.read_bytes()
            for p in sorted(results.rglob("*.txt")) if not p.name.endswith("_time.txt")}


def timed_run(registry: Registry, dataset: Dataset, trackers: list[str],
              executor: Executor | Callable[[], Executor]
              ) -> tuple[float, dict[str, bytes], Executor]:
    """(wall s, box files, executor) of one run into a fresh folder; an executor given as a
    factory is built inside the timed span (a cluster's start-up counts)."""
    with tempfile.TemporaryDirectory(prefix="stt-bench-exec-") as tmp:
        start = time.perf_counter()
        ex = executor if isinstance(executor, Executor) else executor()
        STARTUP.append(time.perf_counter() - start)
        summary = run_benchmark(registry, dataset, trackers, Path(tmp), threads=1,
                                progress=False, executor=ex, command=["bench_executors"])
        wall = time.perf_counter() - start
        if summary.failed:
            raise SystemExit(f"{ex.name}: {len(summary.failed)} jobs failed: "
                             f"{summary.failed[0].error}")
        return wall, box_files(Path(tmp)), ex


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trackers", default="mosse-np,kcf")
    ap.add_argument("--frames", type=int, default=60, help="frames per sequence (0: all)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1, help="runs of each; the median is shown")
    args = ap.parse_args()

    from stt_bench.execution.executors.dask import DaskExecutor

    trackers = [t for t in args.trackers.split(",") if t]
    registry = Registry()
    dataset = cut(stt_bench.load_dataset("stt-synth").select(split="test"), args.frames)
    n_jobs = len(trackers) * len(dataset)
    frames = sum(len(s) for s in dataset) * len(trackers)
    print(f"{n_jobs} jobs ({', '.join(trackers)} x {len(dataset)} stt-synth test sequences, "
          f"{frames} frames), {args.workers} workers, 1 thread per job, "
          f"median of {args.repeat}")

    walls: dict[str, list[float]] = {}
    reference: dict[str, bytes] | None = None

    def record(label: str, wall: float, files: dict[str, bytes]) -> None:
        nonlocal reference
        if reference is None:
            reference = files
        elif files != reference:
            raise SystemExit(f"{label}: box files differ from the local run's")
        walls.setdefault(label, []).append(wall)

    for _ in range(args.repeat):  # interleaved, so a busy spell hits all of them alike
        wall, files, _ex = timed_run(registry, dataset, trackers, lambda: LocalExecutor(registry))
        record("local (--jobs 1)", wall, files)
        wall, files, _ex = timed_run(registry, dataset, trackers,
                                     lambda: ProcessExecutor(args.workers, 1, []))
        record(f"process pool (--jobs {args.workers})", wall, files)
        wall, files, dask = timed_run(registry, dataset, trackers,
                                      lambda: DaskExecutor(workers=args.workers, threads=1))
        walls.setdefault("dask start-up", []).append(STARTUP[-1])
        try:
            record(f"dask cold ({args.workers} workers)", wall, files)
            wall, files, _ex = timed_run(registry, dataset, trackers, dask)
            record(f"dask warm ({args.workers} workers)", wall, files)
        finally:
            dask.close()

    startup = statistics.median(walls.pop("dask start-up"))
    median = {label: statistics.median(v) for label, v in walls.items()}
    local = median["local (--jobs 1)"]
    pool = median[f"process pool (--jobs {args.workers})"]
    print("\n| executor | wall s | jobs/s | vs pool | overhead ms/job |")
    print("|---|---:|---:|---:|---:|")
    for label, wall in median.items():
        slots = 1 if label.startswith("local") else args.workers
        overhead = (wall * slots - local) / n_jobs * 1000
        print(f"| {label} | {wall:.2f} | {n_jobs / wall:.2f} | {pool / wall:.2f} | "
              f"{overhead:.0f} |")
    print(f"\ndask cold includes {startup:.2f} s to start the LocalCluster; "
          "all executors wrote the same box files")


if __name__ == "__main__":
    main()
