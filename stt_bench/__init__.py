"""stt-bench: benchmark real-time surgical-instrument trackers with OTB one-pass evaluation.

Public API (small and stable): :func:`run`, :func:`evaluate` (a DataFrame), :func:`report`,
:func:`load_tracker`, :func:`load_dataset`, :func:`track` (all in :mod:`stt_bench.api`, which
the CLI calls),
and for plugins :class:`Tracker`, :class:`TrackerSpec`, :class:`DatasetSpec`, :class:`CommandSpec`,
:data:`hookimpl`.
"""

from __future__ import annotations

from stt_bench.api import evaluate, load_dataset, load_tracker, report, run, track
from stt_bench.contract.hookspecs import CommandSpec, hookimpl
from stt_bench.contract.tracker import (
    NoParams,
    ParameterError,
    Tracker,
    TrackerSpec,
    TrackerUnavailable,
)
from stt_bench.datasets.base import Dataset, DatasetError, DatasetSpec, Sequence

__version__ = "0.1.0"

__all__ = [
    "CommandSpec",
    "Dataset",
    "DatasetError",
    "DatasetSpec",
    "NoParams",
    "ParameterError",
    "Sequence",
    "Tracker",
    "TrackerSpec",
    "TrackerUnavailable",
    "__version__",
    "evaluate",
    "hookimpl",
    "load_dataset",
    "load_tracker",
    "report",
    "run",
    "track",
]
