"""One tracker's evaluation of stored results, cached by the files it was computed from.

A report re-reads and re-scores every result file on each call; with many trackers that is
most of its time, though almost nothing changed since the last call. Here a tracker's
:class:`~stt_bench.evaluation.TrackerEvaluation` is stored under a key that covers everything
it depends on:

- each file the evaluation read (boxes, times, ``.error.txt``): path, size, mtime (ns), inode;
- the dataset (names, ground truth, attributes, subsets), the preset and the threshold;
- the source of the modules that compute it (any edit of the evaluator changes every key).

A file modified less than :data:`RACY_SECONDS` before the key was made is not cached: a
rewrite within the file system's timestamp granularity could keep its size and mtime (git's
"racy" index entries). Entries live in ``$STT_BENCH_CACHE/evaluation`` (default
``~/.cache/stt-bench/evaluation``), so read-only result folders are cached too; set
``STT_BENCH_EVAL_CACHE=off`` to disable it. An unreadable or foreign entry is a miss.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pickle
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from stt_bench.evaluation import DatasetIndex, TrackerEvaluation
from stt_bench.results.discovery import TrackerResults

__all__ = ["EvaluationCache", "cache_enabled"]

FORMAT = 1  # bump when the stored tuple changes shape
RACY_SECONDS = 2.0
MAX_ENTRIES = 2000  # beyond this the least recently used half is removed
ENV_ROOT = "STT_BENCH_CACHE"
ENV_SWITCH = "STT_BENCH_EVAL_CACHE"

_HERE = Path(__file__).resolve().parent.parent  # the stt_bench package
#: the modules whose code decides what is cached
_SOURCES = ("evaluation/__init__.py", "evaluation/aggregation.py", "evaluation/metrics.py",
            "evaluation/presets.py", "evaluation/significance.py", "evaluation/scoring.py",
            "evaluation/cache.py", "results/discovery.py", "results/parser.py",
            "results/store.py", "results/timing.py", "datasets/numbers.py", "boxes.py")
_code_digest: str | None = None


def cache_enabled() -> bool:
    return os.environ.get(ENV_SWITCH, "").strip().lower() not in {"off", "0", "no", "false"}


def _cache_dir() -> Path:
    env = os.environ.get(ENV_ROOT)
    root = Path(env).expanduser() if env else Path.home() / ".cache" / "stt-bench"
    return root / "evaluation"


def code_digest() -> str:
    global _code_digest
    if _code_digest is None:
        h = hashlib.sha256(f"format {FORMAT}".encode())
        for name in _SOURCES:
            h.update(name.encode() + b"\0" + (_HERE / name).read_bytes())
        _code_digest = h.hexdigest()
    return _code_digest


def index_digest(index: DatasetIndex) -> str:
    """Everything of the dataset and the preset that the scores depend on."""
    h = hashlib.sha256()
    p = index.preset
    h.update(repr((index.dataset.name, p, p.success_thresholds.tolist(), index.threshold,
                   index.names, index.attr_rows, index.subset_rows)).encode())
    for s in index.dataset:
        h.update(repr((s.name, tuple(s.aliases), s.start_frame)).encode())
    for gt in index.gts:
        h.update(np.ascontiguousarray(gt).tobytes())
    for flags in index.absent:  # the benchmark's absent frames change the lasot scores
        h.update(b"-" if flags is None else np.packbits(flags).tobytes() + b"|")
    return h.hexdigest()


class EvaluationCache:
    """Get and put one tracker's evaluation; every failure to read or write is a miss."""

    def __init__(self, index: DatasetIndex, directory: Path | None = None) -> None:
        self.directory = directory if directory is not None else _cache_dir()
        self._base = f"{code_digest()}:{index_digest(index)}"

    def key(self, tr: TrackerResults) -> str | None:
        """The key of ``tr``'s files as they are now; None when one is too new to trust or
        cannot be read (so it is evaluated afresh, and not stored)."""
        h = hashlib.sha256(f"{self._base}:{tr.name}:{tr.layout}:{tr.directory}".encode())
        newest = 0
        for path in sorted(str(p) for p in tr.paths()):
            try:
                st = os.stat(path)
            except OSError:
                return None
            newest = max(newest, st.st_mtime_ns)
            h.update(f"{path}\0{st.st_size}\0{st.st_mtime_ns}\0{st.st_ino}\n".encode())
        if newest > (time.time() - RACY_SECONDS) * 1e9:
            return None
        return h.hexdigest()

    def _path(self, key: str) -> Path:
        return self.directory / f"{key}.pkl"

    def _read(self, key: str | None, size: int) -> tuple | None:
        """The stored tuple of ``size`` items under ``key`` in this FORMAT, or None."""
        if key is None:
            return None
        path = self._path(key)
        try:
            with open(path, "rb") as f:
                stored: Any = pickle.load(f)
        except Exception:  # missing, truncated, or written by another version: a miss
            return None
        if not (isinstance(stored, tuple) and len(stored) == size and stored[0] == FORMAT):
            return None
        with contextlib.suppress(OSError):
            os.utime(path)  # least recently used goes first when pruning
        return stored

    def get(self, key: str | None) -> tuple[TrackerEvaluation, list[str], dict[str, float]
                                            ] | None:
        """(evaluation, notes, fps per sequence) stored under ``key``, or None."""
        stored = self._read(key, 4)
        if stored is None or not isinstance(stored[1], TrackerEvaluation):
            return None
        return stored[1], list(stored[2]), dict(stored[3])

    def put(self, key: str | None, evaluation: TrackerEvaluation, notes: list[str],
            fps: dict[str, float]) -> None:
        self._write(key, (FORMAT, evaluation, list(notes), dict(fps)))

    def _write(self, key: str | None, value: tuple) -> None:
        if key is None:
            return
        path = self._path(key)
        tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            with open(tmp, "wb") as f:
                pickle.dump(value, f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)
        except OSError:  # a read-only or full cache costs speed, never the report
            with contextlib.suppress(OSError):
                tmp.unlink()
            return
        self._prune()

    def significance_key(self, keys: dict[str, str | None], resamples: int, seed: int
                         ) -> str | None:
        """The key of the significance columns of these trackers (None if one has none)."""
        if any(k is None for k in keys.values()):
            return None
        blob = f"{self._base}:{resamples}:{seed}:" + ",".join(
            f"{n}={keys[n]}" for n in sorted(keys))
        return "sig-" + hashlib.sha256(blob.encode()).hexdigest()

    def get_object(self, key: str | None) -> Any:
        """Any other object stored with :meth:`put_object` (None on a miss)."""
        stored = self._read(key, 2)
        return None if stored is None else stored[1]

    def put_object(self, key: str | None, value: Any) -> None:
        self._write(key, (FORMAT, value))

    def _prune(self) -> None:
        try:
            entries = list(os.scandir(self.directory))
        except OSError:
            return
        if len(entries) <= MAX_ENTRIES:
            return
        with contextlib.suppress(OSError):
            entries.sort(key=lambda e: e.stat().st_mtime_ns)
        for e in entries[: len(entries) // 2]:
            with contextlib.suppress(OSError):
                os.unlink(e.path)
