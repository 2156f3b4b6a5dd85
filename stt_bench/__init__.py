"""stt-bench: benchmark real-time surgical-instrument trackers with OTB one-pass evaluation.

Public API (small and stable): :class:`Tracker`, :class:`TrackerSpec`, :class:`DatasetSpec`,
:data:`hookimpl`, :func:`load_tracker`, :func:`load_dataset`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from stt_bench.datasets.base import Dataset, DatasetError, DatasetSpec, Sequence
from stt_bench.hookspecs import hookimpl
from stt_bench.tracker import NoParams, ParameterError, Tracker, TrackerSpec

__version__ = "0.1.0"

__all__ = [
    "Dataset",
    "DatasetError",
    "DatasetSpec",
    "NoParams",
    "ParameterError",
    "Sequence",
    "Tracker",
    "TrackerSpec",
    "__version__",
    "hookimpl",
    "load_dataset",
    "load_tracker",
]


def load_tracker(name: str, overrides: dict[str, Any] | None = None, seed: int = 0) -> Tracker:
    """A fresh tracker by registered name, with parameter overrides (``{"padding": "3"}``)."""
    from stt_bench.registry import default_registry

    return default_registry().make_tracker(name, overrides, seed)


def load_dataset(name: str, root: str | Path | None = None) -> Dataset:
    """A dataset by registered name (``stt-synth``, ``otb``, ...), from ``root`` if given."""
    from stt_bench.registry import default_registry

    return default_registry().load_dataset(name, root)
