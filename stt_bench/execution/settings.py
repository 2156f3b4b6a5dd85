"""A run's settings as one typed object: built once (by the CLI or the Python API), written to
each manifest as it is, and passed down whole, instead of a dozen keywords handed on from
function to function.

    RunSettings(trackers=("kcf", "csrt"), dataset=DatasetSelection("otb", root="~/OTB100"),
                experiment=ExperimentChoice("realtime", {"fps": 30}),
                executor=ExecutorSettings(jobs=2), limits=JobLimits(timeout_frame=60))
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["DEFAULT_DATASET", "DatasetSelection", "ExecutorSettings", "ExperimentChoice",
           "JobLimits", "RunSettings"]

#: The embedded synthetic surgical set: what every command uses without --dataset.
DEFAULT_DATASET = "stt-synth"


@dataclass(frozen=True)
class DatasetSelection:
    """Which sequences: a registered dataset (from ``root`` if given) cut to ``split`` or
    ``sequences``; without either, a dataset with a ``test`` split is cut to it."""

    name: str = DEFAULT_DATASET
    root: str | None = None
    split: str | None = None
    sequences: tuple[str, ...] | None = None


@dataclass(frozen=True)
class ExperimentChoice:
    """An experiment by registered name with its options (values or ``--set`` strings)."""

    name: str = "ope"
    options: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ExecutorSettings:
    """Where jobs run: ``local`` (this process or ``jobs`` processes) or ``dask``."""

    kind: str = "local"
    jobs: int = 1
    threads: int | None = None  # per job; None: cores / jobs
    scheduler: str | None = None  # dask: a running scheduler's address
    timing: str = "parallel"  # serial: one timed job per host at a time


@dataclass(frozen=True)
class JobLimits:
    """The watchdog's limits per job (None: no limit); ``memory_limit`` in MiB or "auto"
    (80 % of the machine's memory)."""

    timeout_frame: float | None = 300.0
    timeout_seq: float | None = None
    memory_limit: float | str | None = "auto"


@dataclass(frozen=True)
class RunSettings:
    """Everything one ``run`` was asked to do."""

    trackers: tuple[str, ...]
    dataset: DatasetSelection = field(default_factory=DatasetSelection)
    experiment: ExperimentChoice = field(default_factory=ExperimentChoice)
    executor: ExecutorSettings = field(default_factory=ExecutorSettings)
    limits: JobLimits = field(default_factory=JobLimits)
    params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    results: Path = Path("results")
    seed: int = 0
    force: bool = False
    progress: bool = True
    plugins: tuple[str, ...] = ()
    command: tuple[str, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, for the manifest."""
        def plain(value: Any) -> Any:
            if isinstance(value, Path):
                return str(value)
            if isinstance(value, Mapping):
                return {str(k): plain(v) for k, v in value.items()}
            if isinstance(value, tuple | list):
                return [plain(v) for v in value]
            return value

        return {f.name: plain(dataclasses.asdict(v) if dataclasses.is_dataclass(v)
                              else v)
                for f in dataclasses.fields(self) for v in [getattr(self, f.name)]}
