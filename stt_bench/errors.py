"""Every error that is the user's to fix, under one base class, and how they reach a terminal.

An :class:`SttBenchError` says in its message what was wrong and what was expected (the file
and line for bad input); the command line prints it as one line and exits with status 2,
without a traceback, whatever module raised it. Each class also keeps the built-in base it
always had (``ValueError``, ``LookupError`` ...), so existing ``except`` clauses still match.
This module imports nothing heavy: the command line can name every class without loading
the runner, torch or Dask.
"""

from __future__ import annotations

import sys
import warnings
from typing import Any

__all__ = [
    "DaskExecutorError", "DaskNotInstalled", "DatasetError", "DownloadError", "ParameterError",
    "RegistryError",
    "ResultFileError", "ResultsLocked", "RunError", "SchedulerLost", "SourceError",
    "SttBenchError", "TrackerUnavailable", "TraxMissing", "UsageError", "WorkerDataError",
    "WorkerPluginError", "install_warning_format", "one_line",
]


class SttBenchError(Exception):
    """An error the user can fix; its message says what was wrong and what was expected."""


class UsageError(SttBenchError, ValueError):
    """A call (or command line) that asks for something impossible; the message says what."""


class ParameterError(SttBenchError, ValueError):
    """A ``--set tracker.param=value`` that names an unknown parameter or has the wrong type."""


class TrackerUnavailable(SttBenchError, RuntimeError):
    """A tracker that cannot run with the given parameters (e.g. its model files are missing)."""


class RegistryError(SttBenchError, LookupError):
    """An unknown or ambiguous tracker / dataset / experiment name."""


class DatasetError(SttBenchError, ValueError):
    """Bad dataset input: the message names the file (and line) and what was expected."""


class DownloadError(DatasetError):
    """A dataset download or unpack that failed (network, checksum, damaged archive, full
    disk); nothing half-unpacked is left behind, and the message says what to do."""


class ResultFileError(SttBenchError, ValueError):
    """A result file that cannot be read or written: names the file and line."""


class ResultsLocked(ResultFileError):
    """Another run is writing into the same results folder."""


class RunError(SttBenchError, RuntimeError):
    """A run that cannot start (annotation-only data, parameter clash with old results)."""


class SourceError(SttBenchError, RuntimeError):
    """A video source that cannot be opened, delivers no frame, or breaks mid-stream."""


class TraxMissing(SttBenchError, ImportError):
    """The ``vot-trax`` package (module ``trax``) is not installed."""


class DaskExecutorError(SttBenchError, RuntimeError):
    """The Dask executor cannot go on; the message is one line for the user."""


class DaskNotInstalled(DaskExecutorError, ImportError):
    """Dask (distributed) is not installed here."""


class SchedulerLost(DaskExecutorError):
    """The scheduler cannot be reached, or went away during the run."""


class WorkerPluginError(DaskExecutorError):
    """A plugin (or tracker) that loads here does not load on a worker."""


class WorkerDataError(DaskExecutorError):
    """A worker cannot see the dataset's frames at the path they have here."""


def one_line(exc: BaseException) -> str:
    """The message of ``exc`` as the user should read it (a LookupError's str() would
    quote it)."""
    if isinstance(exc, LookupError) and exc.args:
        return str(exc.args[0])
    return str(exc)


def install_warning_format() -> None:
    """Print our warnings as the single line they are, without file/line noise."""
    original = warnings.showwarning

    def show(message: Any, category: type, filename: str, lineno: int, file: Any = None,
             line: str | None = None) -> None:
        text = str(message)
        if text.startswith("stt-bench") or category.__module__.startswith("stt_bench"):
            print(text if text.startswith("stt-bench") else f"stt-bench: {text}",
                  file=sys.stderr)
        else:
            original(message, category, filename, lineno, file, line)

    warnings.showwarning = show
