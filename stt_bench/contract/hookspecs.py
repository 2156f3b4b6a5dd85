"""The hooks of stt-bench's plugin contract (the pytest / pluggy model).

A plugin is a module (or object) with functions marked ``@stt_bench.hookimpl`` and named
after the hooks below. Register it with an entry point in the ``stt_bench`` group, with
``--plugin MODULE_OR_FILE.py`` or with the STT_BENCH_PLUGINS environment variable
(os.pathsep-separated). Built-in plugins use exactly the same hooks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import pluggy

from stt_bench.contract.params import NoParams

if TYPE_CHECKING:  # annotations only: `import stt_bench` stays free of argparse
    import argparse

__all__ = ["COMMAND_GROUPS", "PROJECT", "CommandSpec", "ExperimentSpec", "hookimpl", "hookspec"]

PROJECT = "stt_bench"

hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

#: The commands a plugin may add actions to (``stt-bench dataset ACTION``).
COMMAND_GROUPS = ("dataset",)


@dataclass(frozen=True)
class CommandSpec:
    """One action a plugin adds to the command line: ``stt-bench GROUP NAME``.

    ``arguments(parser)`` adds the action's options to its (argparse) parser; ``run(args)``
    runs it with the parsed namespace and returns the exit status (None counts as 0). The spec
    is collected every time ``stt-bench dataset`` starts, so build it without importing
    anything heavy: import what ``run`` needs inside ``run``.
    """

    name: str
    help: str
    run: Callable[[argparse.Namespace], int | None]
    arguments: Callable[[argparse.ArgumentParser], None] | None = None
    description: str = ""
    group: str = "dataset"
    source: str = ""  # set by the registry: the plugin that contributed it

    def __post_init__(self) -> None:
        if self.group not in COMMAND_GROUPS:
            raise ValueError(f"command {self.name!r}: group {self.group!r} is not one of "
                             f"{', '.join(COMMAND_GROUPS)}")
        if not self.name or self.name.startswith("-") or any(c.isspace() for c in self.name):
            raise ValueError(f"command name {self.name!r}: expected one word, e.g. generate")

    @property
    def command(self) -> str:
        """The words that start it after ``stt-bench``, e.g. ``dataset generate``."""
        return f"{self.group} {self.name}"


@dataclass(frozen=True)
class ExperimentSpec:
    """What a plugin contributes for one experiment (an evaluation protocol).

    ``factory(options)`` returns a fresh :class:`stt_bench.Experiment`; ``options`` is an
    instance of the ``options`` dataclass: its defaults plus ``--set NAME.OPTION=VALUE``
    (typed like a tracker's Params). The experiment it builds declares its result files and
    its kind, by which the evaluation picks an analysis (see docs/plugins.md). ``source`` is
    filled in by the registry with the plugin that contributed the spec.
    """

    name: str
    factory: Callable[[Any], Any]
    options: type = NoParams
    description: str = ""
    source: str = field(default="", compare=False)


@hookspec
def stt_bench_trackers() -> list:  # list[stt_bench.TrackerSpec]
    """Return the :class:`stt_bench.TrackerSpec` objects this plugin contributes."""


@hookspec
def stt_bench_datasets() -> list:  # list[stt_bench.DatasetSpec]
    """Return the :class:`stt_bench.DatasetSpec` objects this plugin contributes."""


@hookspec
def stt_bench_cli_commands() -> list:  # list[CommandSpec]
    """Return the :class:`CommandSpec` objects (``stt-bench dataset`` actions) this plugin
    contributes."""


@hookspec
def stt_bench_experiments() -> list:  # list[ExperimentSpec]
    """Return the :class:`ExperimentSpec` objects (protocols: ``--experiment NAME``) this
    plugin contributes."""
