"""The one reader of result files: boxes (x,y,w,h per line) and per-frame seconds.

:func:`read_boxes` and :func:`read_times` parse with numpy's C readers, which is what makes a
report over thousands of files fast; any file they do not accept exactly goes through the
exact line-by-line reader, which names the file, the line and what was expected. Both paths
give the same numbers or the same verdict (tested)."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np

from stt_bench.errors import ResultFileError

__all__ = ["exact_boxes", "exact_times", "parse_numbers", "read_boxes", "read_times"]


_SPLIT = re.compile(r"[,\s]+")


def read_result_text(path: Path, what: str) -> str:
    """The text of a result file, or one ResultFileError naming it (unreadable, a symlink
    loop, a folder, not UTF-8: a UTF-16 export, binary garbage)."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ResultFileError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ResultFileError(f"{path}: {what} is not UTF-8 text (byte {exc.start})") from None


def exact_boxes(path: Path) -> np.ndarray:
    """N x 4 float64 boxes from a result file (comma, tab or space separated)."""
    path = Path(path)
    lines = read_result_text(path, "result file").splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    rows = []
    for number, line in enumerate(lines, start=1):
        parts = [p for p in _SPLIT.split(line.strip()) if p]
        if len(parts) != 4:
            raise ResultFileError(f"{path}, line {number}: expected 4 numbers x,y,w,h, "
                                  f"got {len(parts)} in {line.strip()!r}")
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            raise ResultFileError(f"{path}, line {number}: expected numbers, got "
                                  f"{line.strip()!r}") from None
        if any(math.isinf(v) for v in rows[-1]):  # inf, or 1e400 read as inf
            raise ResultFileError(f"{path}, line {number}: expected finite numbers x,y,w,h "
                                  f"(nan for no box), got {line.strip()!r}")
    return np.asarray(rows, dtype=np.float64).reshape(-1, 4)


def exact_times(path: Path) -> np.ndarray:
    """Per-frame seconds from a ``_time.txt`` file (one number per line)."""
    path = Path(path)
    values: list[float] = []
    for number, line in enumerate(read_result_text(path, "time file").splitlines(), start=1):
        for token in line.split():
            try:
                value = float(token)
            except ValueError:
                value = math.inf
            if math.isinf(value):
                raise ResultFileError(f"{path}, line {number}: expected one finite number of "
                                      f"seconds per line, got {line.strip()!r}")
            values.append(value)
    return np.asarray(values, dtype=np.float64)


def parse_numbers(text: str) -> np.ndarray:
    """All blank-separated numbers of a text in one C call (what :func:`exact_times` accepts);
    ValueError if any token is not a number (numpy warns and stops early there)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            return np.fromstring(text, sep=" ")
        except (DeprecationWarning, ValueError) as exc:
            raise ValueError(str(exc)) from None


def read_boxes(path: Path) -> np.ndarray:
    """N x 4 float64 boxes from a result file (comma, tab or space separated), parsed by
    numpy's C ``loadtxt`` (which checks that every row has 4 columns); an irregular file goes
    through :func:`exact_boxes` for its file-and-line error, so both give the same boxes or
    the same verdict."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").strip().splitlines()
        if not lines:
            return np.empty((0, 4))
        first = lines[0]
        delimiter = "," if "," in first else None  # None: any blanks, as read_boxes
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            values = np.loadtxt(lines, delimiter=delimiter, comments=None, ndmin=2,
                                dtype=np.float64)
        # loadtxt skips blank lines, read_boxes refuses them: same row count or the slow path
        if values.shape == (len(lines), 4) and not np.isinf(values).any():
            return values
    except (OSError, ValueError, UnicodeDecodeError, Warning):
        pass
    return exact_boxes(path)


def read_times(path: Path) -> np.ndarray:
    """Per-frame seconds from a ``_time.txt`` file (one number per line), by numpy's C
    parser; anything it does not accept goes through :func:`exact_times`."""
    path = Path(path)
    try:
        values = parse_numbers(path.read_text(encoding="utf-8").strip())
        if not np.isinf(values).any():  # inf / 1e400: read_times names the line
            return values
    except (OSError, ValueError, UnicodeDecodeError):
        pass
    return exact_times(path)
