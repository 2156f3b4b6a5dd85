"""The results store: where result files live, and atomic reading/writing of them.

Layout (the one pysot-toolkit reads)::

    <results>/<dataset>/<tracker>/<sequence>.txt        x,y,w,h per frame, line 1 = init box
    <results>/<dataset>/<tracker>/<sequence>_time.txt   seconds per frame (line 1 = init)
    <results>/<dataset>/<tracker>/<sequence>.error.txt  traceback when the tracker raised
    <results>/<dataset>/<tracker>/run.json              the manifest of the last run

and for any other experiment (TRE, SRE, VOT supervised; vot-toolkit's layout, :func:`run_file`)::

    <results>/<dataset>/<tracker>/<experiment>/<sequence>/<sequence>_<NNN><suffix>.txt

A sequence is complete when its box file exists: the time file is written first and the box
file last, each by temp file + rename, so an interrupted run never leaves a half file behind.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stt_bench.errors import ResultFileError, ResultsLocked
from stt_bench.results.parser import read_result_text

__all__ = ["ResultFileError", "ResultStore", "ResultsLocked", "RunLock", "atomic_write_text",
           "format_boxes", "format_times", "run_file"]


_UMASK = os.umask(0)  # the process umask can only be read by setting it: set it back at once
os.umask(_UMASK)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so readers see the old file or the whole new one."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise ResultFileError(f"{path}: could not be written ({exc.strerror or exc}); the "
                              "files written before it are complete and kept") from None
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; results are ordinary files
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:  # a full disk, a read-only folder: one line naming the file
        Path(tmp).unlink(missing_ok=True)
        raise ResultFileError(f"{path}: could not be written ({exc.strerror or exc}); the "
                              "files written before it are complete and kept") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def format_boxes(boxes: np.ndarray) -> str:
    """Comma-separated x,y,w,h with 4 decimals. NaN is written as returned; an infinite value
    is written as nan (an invalid box either way), because :func:`read_boxes` refuses inf in
    a result file: our own files must always read back."""
    rows = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    rows = np.where(np.isinf(rows), np.nan, rows)
    return "".join(",".join(f"{v:.4f}" for v in row) + "\n" for row in rows)


def format_times(times: np.ndarray) -> str:
    """One number of seconds per line, 7 decimals (``nan`` for a frame not processed)."""
    return "".join(f"{t:.7f}\n" for t in np.asarray(times, dtype=np.float64).reshape(-1))



class RunLock:
    """An exclusive lock on ``<results>/<dataset>`` for one run (``fcntl.flock``: the kernel
    drops it when the process dies, so a killed run never leaves a stale lock). A second run
    into the same folder is refused with one line naming the first."""

    def __init__(self, folder: Path) -> None:
        self.path = Path(folder) / ".stt-bench.lock"
        self._fh: Any = None

    def __enter__(self) -> RunLock:
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock (documented)
            return self
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a+", encoding="utf-8")  # noqa: SIM115 - held for the run
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            fh.close()
            raise ResultsLocked(f"{self.path.parent}: another stt-bench run ({holder}) is "
                                "writing here; wait for it to finish or use another "
                                "--results folder") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()}, started {time.strftime('%Y-%m-%d %H:%M:%S')}")
        fh.flush()
        self._fh = fh
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fh is not None:
            self._fh.close()  # closing releases the flock
            self._fh = None


def _file(stem: str, suffix: str) -> str:
    """``<stem><suffix>.txt``; vot-toolkit's ``.value`` files keep their own ending."""
    return f"{stem}{suffix}" if suffix.endswith(".value") else f"{stem}{suffix}.txt"


def run_file(sequence: str, index: int = 1, suffix: str = "") -> Path:
    """``<seq>/<seq>_<index:03d><suffix>.txt`` (``.value`` files: no ``.txt``), the place of a
    run's file in vot-toolkit's layout, relative to its experiment folder. The one rule for
    every layout that numbers its runs: :meth:`ResultStore.run_path` and the vot-toolkit
    workspace paths of :mod:`stt_bench.results.vot_files` both build on it."""
    return Path(sequence) / _file(f"{sequence}_{index:03d}", suffix)


@dataclass(frozen=True)
class ResultStore:
    """Paths of the results of one results folder (``--results``)."""

    root: Path

    def tracker_dir(self, dataset: str, tracker: str) -> Path:
        """``<results>/<dataset>/<tracker>``: everything one tracker wrote for a dataset."""
        return Path(self.root) / dataset / tracker

    def manifest_path(self, dataset: str, tracker: str, experiment: str = "") -> Path:
        """``run.json`` of an experiment's results ("" = OPE's, beside its files)."""
        base = self.tracker_dir(dataset, tracker)
        return (base / experiment if experiment else base) / "run.json"

    # --- any experiment: "" is OPE's layout, else one folder level of its own ------------

    def run_path(self, dataset: str, tracker: str, sequence: str, experiment: str = "",
                 index: int = 1, suffix: str = "") -> Path:
        """A file of run ``index`` of ``sequence``.

        OPE (``experiment`` ""): ``<tracker>/<seq><suffix>.txt`` as always (pysot-toolkit
        reads it; ``_time`` its times, ``.error`` its traceback). Other experiments:
        ``<tracker>/<experiment>/<seq>/<seq>_<index:03d><suffix>.txt``, the vot-toolkit
        layout (:func:`run_file`).
        """
        base = self.tracker_dir(dataset, tracker)
        if not experiment:
            return base / _file(sequence, suffix)
        return base / experiment / run_file(sequence, index, suffix)

    def run_complete(self, dataset: str, tracker: str, sequence: str, experiment: str = "",
                     index: int = 1) -> bool:
        """Whether the run is done: its result file is written last, so it exists only then
        (what a resumed run skips)."""
        return self.run_path(dataset, tracker, sequence, experiment, index).is_file()

    def write_run(self, dataset: str, tracker: str, sequence: str, experiment: str,
                  index: int, files: dict[str, str]) -> None:
        """Store a finished run: every extra file first, the result file ("") last."""
        self.run_path(dataset, tracker, sequence, experiment, index, ".error").unlink(
            missing_ok=True)
        for suffix, text in sorted(files.items(), key=lambda kv: kv[0] == ""):
            atomic_write_text(self.run_path(dataset, tracker, sequence, experiment, index,
                                            suffix), text)

    def write_run_error(self, dataset: str, tracker: str, sequence: str, experiment: str,
                        index: int, text: str) -> Path:
        """Keep the traceback of a run whose tracker raised (``<run>.error.txt``), so the
        report can say which sequence failed and why; returns its path."""
        path = self.run_path(dataset, tracker, sequence, experiment, index, ".error")
        atomic_write_text(path, text)
        return path

    def clear_run(self, dataset: str, tracker: str, sequence: str, experiment: str = "",
                  index: int = 1,
                  suffixes: tuple[str, ...] = ("", "_time", ".error", "_seen", "_time.value")
                  ) -> None:
        """Remove a run's files before it is run again (``--force``), so no file of the old
        run can pass for one of the new."""
        for suffix in suffixes:
            self.run_path(dataset, tracker, sequence, experiment, index, suffix).unlink(
                missing_ok=True)

    # --- OPE shorthands that only tests still call (tests/test_report_tables.py,
    # test_report_plots.py, test_paired_seeds.py); the run methods above are the real ones

    def write_sequence(self, dataset: str, tracker: str, sequence: str,
                       boxes: np.ndarray, times: np.ndarray) -> None:
        """Store the boxes and times of one OPE run from one's own loop, in this layout
        (:meth:`write_run` with the files an OPE run writes: times first, boxes last)."""
        self.write_run(dataset, tracker, sequence, "", 1,
                       {"_time": format_times(times), "": format_boxes(boxes)})

    def trackers(self, dataset: str) -> list[str]:
        """Tracker folders present for ``dataset`` (sorted)."""
        base = Path(self.root) / dataset
        if not base.is_dir():
            return []
        return sorted(p.name for p in base.iterdir() if p.is_dir() and not p.name.startswith("."))

    def read_manifest(self, dataset: str, tracker: str, experiment: str = ""
                      ) -> dict[str, Any] | None:
        """The run manifest (None when there is none); a broken one is a ResultFileError
        naming the file, never a JSON traceback."""
        path = self.manifest_path(dataset, tracker, experiment)
        if not path.is_file():
            return None
        text = read_result_text(path, "run manifest")
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ResultFileError(
                f"{path}, line {exc.lineno}: not valid JSON ({exc.msg})") from None
        except (RecursionError, ValueError) as exc:  # nested too deeply, a 5000-digit integer
            raise ResultFileError(
                f"{path}: not readable JSON ({str(exc).splitlines()[0]})") from None
        if not isinstance(data, dict):
            raise ResultFileError(f"{path}, line 1: expected a JSON object (the run manifest), "
                                  f"got a JSON {type(data).__name__}")
        return data
