"""The experiments by name: a shortcut to the registry's, for code that has no registry."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from stt_bench.experiments.base import Experiment
    from stt_bench.registry import Registry

__all__ = ["make_experiment"]


def make_experiment(name: str, registry: Registry | None = None, **options: Any) -> Experiment:
    """The experiment ``name`` (``stt-bench list experiments``) with ``options`` (``fps`` for
    realtime; values or ``--set`` strings); the default registry unless one is given."""
    from stt_bench.registry import default_registry

    return (registry or default_registry()).make_experiment(name, options)
