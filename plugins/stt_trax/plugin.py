"""stt-bench plugin: ``trax`` (command given by --set) and one ``trax-<section>`` tracker per
section of the TraX tracker files (see :mod:`stt_trax.config`)."""

from __future__ import annotations

import dataclasses
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import stt_bench
from stt_bench.contract import TrackerSpec, TraxMissing, import_trax
from stt_trax import __version__
from stt_trax.client import TraxParams, TraxTracker, command_problem
from stt_trax.config import TraxEntry, load_entries, params_type


def _version() -> str:
    try:
        return f"{__version__}+vot-trax{version('vot-trax')}"
    except PackageNotFoundError:
        return __version__


def _check(name: str) -> Any:
    def check(params: TraxParams) -> str:
        try:
            import_trax()
        except TraxMissing as exc:
            return str(exc)
        return command_problem(params, name)

    return check


def _factory(label: str) -> Any:
    def factory(params: TraxParams, seed: int) -> TraxTracker:
        return TraxTracker(params, seed, label=label)

    return factory


def entry_spec(entry: TraxEntry) -> TrackerSpec:
    """The TrackerSpec of one declared external tracker."""
    description = entry.description or f"TraX: {entry.params.command}"
    return TrackerSpec(name=entry.name, factory=_factory(entry.name),
                       description=f"{description} [{entry.source}]",
                       params=params_type(entry), version=_version(), check=_check(entry.name))


def generic_spec() -> TrackerSpec:
    spec = TrackerSpec.from_class(
        TraxTracker, description="any external tracker over TraX: --set trax.command=...",
        version=_version())
    return dataclasses.replace(spec, factory=_factory("trax"), check=_check("trax"))


@stt_bench.hookimpl
def stt_bench_trackers() -> list[TrackerSpec]:
    return [generic_spec(), *(entry_spec(entry) for entry in load_entries())]
