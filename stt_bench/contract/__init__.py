"""The plugin contract: everything a plugin or a third-party experiment may import.

A plugin imports from ``stt_bench`` or from here, never from another core module: these
names stay put when the core is rearranged (tests/test_contract.py checks every plugin).

The names of the bottom layer (tracker, parameters, hooks, boxes, the data model) are
imported at once. Those of the layers above (the timed loop, experiments, the OTB loader,
evaluation, the TraX protocol) are imported on first use: they import the contract's
modules themselves, so importing them here would be an import cycle, and ``import
stt_bench`` stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from stt_bench.boxes import initial_box, valid_box
from stt_bench.contract.hookspecs import CommandSpec, ExperimentSpec, hookimpl
from stt_bench.contract.params import NoParams, build_options, describe_params, params_to_dict
from stt_bench.contract.tracker import (
    Tracker,
    TrackerSpec,
    UpdateResult,
    build_params,
    close_tracker,
)
from stt_bench.contract.training import command_line, parse_seeds, plot_log, write_rows
from stt_bench.datasets.base import Dataset, DatasetSpec, Sequence
from stt_bench.errors import DatasetError, ParameterError, TrackerUnavailable, TraxMissing
from stt_bench.media.images import read_rgb

if TYPE_CHECKING:  # the lazy names below, for type checkers and readers
    from stt_bench.datasets.otb import load_otb
    from stt_bench.evaluation.metrics import sequence_curves
    from stt_bench.execution.loop import (
        FramePrefetcher,
        TrackerError,
        TrackOutput,
        as_box,
        timed_init,
        timed_update,
        track_frames,
        track_sequence,
    )
    from stt_bench.experiments.base import Experiment, RunPlan, RunRecord
    from stt_bench.trax.serve import (
        PROP_BOX,
        PROP_CONFIDENCE,
        PROP_SEED,
        PROP_TIME,
        box_to_text,
        import_trax,
        region_to_box,
        text_to_box,
    )

#: Lazy name -> the module that defines it (imported on first access).
_LAZY = {
    **dict.fromkeys(["load_otb"], "stt_bench.datasets.otb"),
    **dict.fromkeys(["sequence_curves"], "stt_bench.evaluation.metrics"),
    **dict.fromkeys(["bootstrap_difference"], "stt_bench.evaluation.significance"),
    **dict.fromkeys(["FramePrefetcher", "TrackOutput", "TrackerError", "as_box", "timed_init",
                     "timed_update", "track_frames", "track_sequence"],
                    "stt_bench.execution.loop"),
    **dict.fromkeys(["Experiment", "RunPlan", "RunRecord"], "stt_bench.experiments.base"),
    **dict.fromkeys(["PROP_BOX", "PROP_CONFIDENCE", "PROP_SEED", "PROP_TIME", "box_to_text",
                     "import_trax", "region_to_box", "text_to_box"], "stt_bench.trax.serve"),
}

__all__ = [
    "PROP_BOX",
    "PROP_CONFIDENCE",
    "PROP_SEED",
    "PROP_TIME",
    "CommandSpec",
    "Dataset",
    "DatasetError",
    "DatasetSpec",
    "Experiment",
    "ExperimentSpec",
    "FramePrefetcher",
    "NoParams",
    "ParameterError",
    "RunPlan",
    "RunRecord",
    "Sequence",
    "TrackOutput",
    "Tracker",
    "TrackerError",
    "TrackerSpec",
    "TrackerUnavailable",
    "TraxMissing",
    "UpdateResult",
    "as_box",
    "box_to_text",
    "bootstrap_difference",
    "build_options",
    "build_params",
    "close_tracker",
    "command_line",
    "describe_params",
    "hookimpl",
    "import_trax",
    "initial_box",
    "load_otb",
    "params_to_dict",
    "parse_seeds",
    "plot_log",
    "read_rgb",
    "region_to_box",
    "sequence_curves",
    "text_to_box",
    "timed_init",
    "timed_update",
    "track_frames",
    "track_sequence",
    "valid_box",
    "write_rows",
]


def __getattr__(name: str) -> Any:
    """Import a lazy name's module on first access and keep the name here."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
