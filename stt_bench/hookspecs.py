"""The whole plugin contract of stt-bench, in one file (the pytest / pluggy model).

A plugin is a module (or object) with functions marked ``@stt_bench.hookimpl`` and named
after the hooks below. Register it with an entry point in the ``stt_bench`` group, with
``--plugin MODULE_OR_FILE.py`` or with the STT_BENCH_PLUGINS environment variable
(os.pathsep-separated). Built-in plugins use exactly the same hooks.
"""

from __future__ import annotations

import pluggy

PROJECT = "stt_bench"

hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def stt_bench_trackers() -> list:  # list[stt_bench.TrackerSpec]
    """Return the :class:`stt_bench.TrackerSpec` objects this plugin contributes."""


@hookspec
def stt_bench_datasets() -> list:  # list[stt_bench.DatasetSpec]
    """Return the :class:`stt_bench.DatasetSpec` objects this plugin contributes."""
