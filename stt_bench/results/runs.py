"""Read back the runs of an experiment other than OPE (TRE, SRE, real-time) for evaluation.

Layout (see :meth:`stt_bench.results.store.ResultStore.run_path`):
``<results>/<dataset>/<tracker>/<experiment>/<seq>/<seq>_<NNN>.txt`` plus the other files the
experiment declares (``_time``; for real-time runs ``_seen``). The start frame of each run is
not stored: the experiment's plan for the sequence is recomputed from the dataset, exactly as
the runner made it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stt_bench.datasets.base import Dataset
from stt_bench.errors import ResultFileError
from stt_bench.experiments.base import Experiment
from stt_bench.results.parser import read_boxes
from stt_bench.results.store import ResultStore
from stt_bench.results.timing import fps_summary

__all__ = ["ExperimentResults", "collect_runs", "read_seen"]


@dataclass
class ExperimentResults:
    """One tracker's runs of one experiment on one dataset, as found on disk."""

    name: str
    runs: dict[str, list[tuple[int, np.ndarray]]] = field(default_factory=dict)
    fps: dict[str, float] = field(default_factory=dict)
    failed: dict[str, Path] = field(default_factory=dict)  # sequence -> a run's .error.txt
    incomplete: dict[str, int] = field(default_factory=dict)  # sequence -> runs missing
    #: the experiment's per-sequence figures (Experiment.run_extras), e.g. real-time's
    #: "seen" (fraction processed) and "late" (processed, but late): key -> sequence -> value
    extras: dict[str, dict[str, float]] = field(default_factory=dict)


def read_seen(path: Path, n: int) -> np.ndarray:
    """A real-time run's per-frame ``1`` (processed) / ``0`` (missed) flags."""
    try:
        lines = Path(path).read_text(encoding="utf-8").split()
    except OSError as exc:
        raise ResultFileError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ResultFileError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    bad = next((i for i, v in enumerate(lines, start=1) if v not in ("0", "1")), None)
    if bad is not None:
        raise ResultFileError(f"{path}, line {bad}: expected 0 or 1, got {lines[bad - 1]!r}")
    if len(lines) != n:
        raise ResultFileError(f"{path}: {len(lines)} lines for {n} frames")
    return np.asarray([v == "1" for v in lines], dtype=bool)


def collect_runs(dataset: Dataset, results_dir: Path, experiment: Experiment,
                 trackers: list[str] | None = None) -> dict[str, ExperimentResults]:
    """Every tracker's complete runs of ``experiment`` for ``dataset``.

    A sequence counts only when all of its runs are there (TRE pools 20 runs; a partial set
    would be a different measure); one with a failed run is listed in ``failed``, one with
    runs simply missing in ``incomplete``.
    """
    store = ResultStore(Path(results_dir))
    names = trackers if trackers is not None else store.trackers(dataset.name)
    found: dict[str, ExperimentResults] = {}
    plans = {s.name: experiment.plan(s) for s in dataset}
    for name in names:
        if not (store.tracker_dir(dataset.name, name) / experiment.folder).is_dir():
            continue
        out = ExperimentResults(name)
        for seq in dataset:
            runs: list[tuple[int, np.ndarray]] = []
            speeds: list[float] = []
            for plan in plans[seq.name]:
                def path(suffix: str = "", index: int = plan.index, tracker: str = name,
                         sequence: str = seq.name) -> Path:
                    return store.run_path(dataset.name, tracker, sequence, experiment.folder,
                                          index, suffix)

                if path(".error").is_file():
                    out.failed[seq.name] = path(".error")
                if not path().is_file():
                    continue
                runs.append((plan.start, read_boxes(path())))
                if path(experiment.times_file).is_file():
                    times = experiment.read_times(path(experiment.times_file))
                    speeds.append(fps_summary(times)["fps"])
                    files = {s: path(s) for s in experiment.result_files if path(s).is_file()}
                    for key, value in experiment.run_extras(files, times, seq).items():
                        out.extras.setdefault(key, {})[seq.name] = value
            if runs and len(runs) == len(plans[seq.name]) and seq.name not in out.failed:
                out.runs[seq.name] = runs
                finite = [v for v in speeds if np.isfinite(v)]
                if finite:
                    out.fps[seq.name] = float(np.mean(finite))
            elif runs and seq.name not in out.failed:
                out.incomplete[seq.name] = len(plans[seq.name]) - len(runs)
        if out.runs or out.failed or out.incomplete:
            found[name] = out
    return found
