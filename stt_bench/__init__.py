"""stt-bench: benchmark real-time surgical-instrument trackers with OTB one-pass evaluation.

Public API (small and stable):

- :class:`Benchmark` (a dataset selection, an experiment and a results folder, bound once:
  ``run`` / ``evaluate`` / ``report``), and the same as functions: :func:`run`,
  :func:`evaluate` (a DataFrame), :func:`report`, plus :func:`load_tracker`,
  :func:`load_dataset`, :func:`track`; the command line builds exactly these.
- What they return and raise: :class:`Evaluation`, :class:`Report`, :class:`RunSummary`,
  :class:`RunSettings`, :class:`LiveResult`, and :class:`SttBenchError` with its subclasses
  (one line for the user each).
- For plugins (see :mod:`stt_bench.contract` for the whole contract): :class:`Tracker`,
  :class:`TrackerSpec`, :class:`DatasetSpec`, :class:`ExperimentSpec`, :class:`CommandSpec`,
  :class:`Experiment`, :data:`hookimpl`.

Names whose modules are heavier (the runner, live tracking, experiments) are imported on
first use, so that ``import stt_bench`` stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from stt_bench.api import evaluate, load_dataset, load_tracker, report, run, track
from stt_bench.benchmark import Benchmark, Evaluation, Report
from stt_bench.contract.hookspecs import CommandSpec, ExperimentSpec, hookimpl
from stt_bench.contract.params import NoParams
from stt_bench.contract.tracker import Tracker, TrackerSpec
from stt_bench.datasets.base import Dataset, DatasetSpec, Sequence
from stt_bench.errors import (
    DatasetError,
    ParameterError,
    RegistryError,
    ResultFileError,
    RunError,
    SttBenchError,
    TrackerUnavailable,
    UsageError,
)
from stt_bench.execution.settings import (
    DatasetSelection,
    ExecutorSettings,
    ExperimentChoice,
    JobLimits,
    RunSettings,
)

if TYPE_CHECKING:
    from stt_bench.execution.runner import RunSummary
    from stt_bench.experiments.base import Experiment
    from stt_bench.live.session import LiveResult

__version__ = "0.1.0"

_LAZY = {"RunSummary": "stt_bench.execution.runner", "Experiment": "stt_bench.experiments.base",
         "LiveResult": "stt_bench.live.session"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'stt_bench' has no attribute {name!r}")


__all__ = [
    "Benchmark",
    "CommandSpec",
    "Dataset",
    "DatasetError",
    "DatasetSelection",
    "DatasetSpec",
    "Evaluation",
    "ExecutorSettings",
    "Experiment",
    "ExperimentChoice",
    "ExperimentSpec",
    "JobLimits",
    "LiveResult",
    "NoParams",
    "ParameterError",
    "RegistryError",
    "Report",
    "ResultFileError",
    "RunError",
    "RunSettings",
    "RunSummary",
    "Sequence",
    "SttBenchError",
    "Tracker",
    "TrackerSpec",
    "TrackerUnavailable",
    "UsageError",
    "__version__",
    "evaluate",
    "hookimpl",
    "load_dataset",
    "load_tracker",
    "report",
    "run",
    "track",
]
