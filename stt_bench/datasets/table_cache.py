"""A large dataset's parsed annotation files, kept between processes.

Loading LaSOT's 280 test sequences parses 700,000 ground-truth rows and 560 flag files,
most of a repeated report's time. Here the parsed arrays of one load are stored under a key
that covers every file read: path, size, mtime (ns) and inode, so an edited, replaced or
moved file gives another key. A file modified less than :data:`RACY_SECONDS` before the
load is not trusted to its timestamp and nothing is stored (the evaluation cache's rule).
Entries live in ``$STT_BENCH_CACHE/tables`` (default ``~/.cache/stt-bench/tables``), at most
:data:`MAX_ENTRIES` of them; ``STT_BENCH_EVAL_CACHE=off`` turns this off too. An unreadable
entry is a miss.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["TableCache"]

FORMAT = 1  # bump when the stored arrays change shape
RACY_SECONDS = 2.0
MAX_ENTRIES = 4  # LaSOT's tables are ~20 MB an entry


def _enabled() -> bool:
    return os.environ.get("STT_BENCH_EVAL_CACHE", "").strip().lower() not in {
        "off", "0", "no", "false"}


def _cache_dir() -> Path:
    env = os.environ.get("STT_BENCH_CACHE")
    return (Path(env).expanduser() if env else Path.home() / ".cache" / "stt-bench") / "tables"


class TableCache:
    """The parsed arrays of ``files`` (in this order), from an earlier load when every file
    is as it was then; :meth:`get` parses on a miss and :meth:`save` stores what was parsed."""

    def __init__(self, tag: str, files: list[Path]) -> None:
        self.files = [str(f) for f in files]
        self._new: dict[str, np.ndarray] = {}
        self._hit: dict[str, np.ndarray] = {}
        self._key: str | None = None
        self._racy = False
        if not _enabled():
            return
        h = hashlib.sha256(f"{FORMAT}|{tag}".encode())
        now = time.time()
        for f in files:
            try:
                st = os.stat(f)
            except OSError:
                return  # a file gone: the loader says so, nothing cached
            self._racy |= now - st.st_mtime < RACY_SECONDS
            h.update(f"|{os.path.abspath(f)}|{st.st_size}|{st.st_mtime_ns}|{st.st_ino}"
                     .encode())
        self._key = h.hexdigest()
        self._load()

    def _load(self) -> None:
        path = _cache_dir() / f"{self._key}.npz"
        try:
            with np.load(path, allow_pickle=False) as z:
                data, shapes = z["data"], z["shapes"]
        except (OSError, ValueError, KeyError):
            return
        if len(shapes) != len(self.files):
            return
        out, at = {}, 0
        for name, (rows, cols) in zip(self.files, shapes.tolist(), strict=True):
            size = rows * max(cols, 1)
            chunk = data[at:at + size]
            out[name] = chunk.reshape(rows, cols) if cols >= 0 else chunk.copy()
            at += size
        self._hit = out
        os.utime(path)  # recently used: kept by the eviction

    @property
    def hit(self) -> bool:
        """Whether an earlier load's arrays were found (nothing is parsed then)."""
        return bool(self._hit)

    def get(self, path: Path, parse: Callable[[Path], np.ndarray]) -> np.ndarray:
        """``path``'s array: the stored one, or ``parse(path)`` (kept for :meth:`save`)."""
        hit = self._hit.get(str(path))
        if hit is not None:
            return hit
        value = parse(path)
        self._new[str(path)] = value
        return value

    def save(self) -> None:
        """Store the arrays parsed in this load, when every file was parsed and none is
        racy; a cache folder that cannot be written is no error."""
        if self._key is None or self._hit or self._racy or set(self._new) != set(self.files):
            return
        arrays = [np.asarray(self._new[f], dtype=np.float64) for f in self.files]
        shapes = np.array([(a.shape[0], a.shape[1] if a.ndim == 2 else -1) for a in arrays],
                          dtype=np.int64)
        data = np.concatenate([a.ravel() for a in arrays]) if arrays else np.zeros(0)
        folder = _cache_dir()
        with contextlib.suppress(OSError):
            folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=".tables.", suffix=".npz", dir=folder)
            try:
                with os.fdopen(fd, "wb") as fh:
                    np.savez(fh, data=data, shapes=shapes)
                os.replace(tmp, folder / f"{self._key}.npz")
            except OSError:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
                raise
            entries = sorted(folder.glob("*.npz"), key=lambda p: p.stat().st_mtime)
            for old in entries[:-MAX_ENTRIES]:
                old.unlink()
