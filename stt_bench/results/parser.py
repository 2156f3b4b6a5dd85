"""Reading result files: boxes (x,y,w,h per line, with the one table parser of
:mod:`stt_bench.datasets.numbers`) and per-frame times (one number per line, a simpler
reader of their own), each fast, with an exact reader that names file and line behind it.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from stt_bench.datasets.numbers import (
    TableFormat,
    content_lines,
    exact_table,
    fast_table,
    plain_files,
)
from stt_bench.errors import ResultFileError

__all__ = ["RESULT_BOXES", "exact_boxes", "exact_times", "parse_numbers", "plain_boxes",
           "plain_times", "read_boxes", "read_result_text", "read_times"]


#: Result boxes: x,y,w,h on each line, any run of commas and blanks between them.
RESULT_BOXES = TableFormat(
    error=ResultFileError,
    where="{path}, line {line}",
    wrong_count="{where}: expected 4 numbers x,y,w,h, got {count} in {text!r}",
    not_number="{where}: expected numbers, got {text!r}",
    infinite="{where}: expected finite numbers x,y,w,h (nan for no box), got {text!r}",
    columns=lambda count: count == 4,
    empty_tokens=True,
    judge="line",
)


def read_result_text(path: Path, what: str) -> str:
    """The text of a result file, or one ResultFileError naming it (unreadable, a symlink
    loop, a folder, not UTF-8: a UTF-16 export, binary garbage)."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ResultFileError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ResultFileError(f"{path}: {what} is not UTF-8 text (byte {exc.start})") from None


# --- result files ------------------------------------------------------------------------


def exact_boxes(path: Path) -> np.ndarray:
    """N x 4 float64 boxes from a result file, read line by line (:func:`exact_table`)."""
    path = Path(path)
    lines = content_lines(read_result_text(path, "result file"))
    return np.asarray(exact_table(path, lines, RESULT_BOXES), dtype=np.float64).reshape(-1, 4)


def read_boxes(path: Path) -> np.ndarray:
    """N x 4 float64 boxes from a result file (comma, tab or space separated), parsed by
    numpy's C reader; anything it does not take goes through :func:`exact_boxes` for its
    file-and-line error, so both give the same boxes or the same verdict."""
    path = Path(path)
    try:
        lines = content_lines(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError):
        return exact_boxes(path)  # its one-line error naming the file
    if not lines:
        return np.empty((0, 4))
    values = fast_table(lines, RESULT_BOXES)
    return values if values is not None else exact_boxes(path)


def plain_boxes(paths: list[Path]) -> list[np.ndarray | None]:
    """The boxes of the plain result files among ``paths`` (digits, '.', '-', commas and line
    feeds only: what got10k, pysot and our trackers write), parsed in one call of pandas' C
    reader (:func:`stt_bench.datasets.numbers.plain_files`); None for every other file and
    whenever the batch is not read whole: those go through :func:`read_boxes`, the one to
    name a file and line. Each array is what read_boxes gives."""
    tables = plain_files(paths)
    if any(t is not None and t.shape[1] != 4 for t in tables):
        return [None] * len(paths)
    return tables


def plain_times(paths: list[Path]) -> list[np.ndarray | None]:
    """The per-frame seconds of the plain time files among ``paths`` (one number a line),
    parsed in one pandas call as :func:`plain_boxes` parses boxes; None for the others and
    whenever the batch is not one column read whole (they go through :func:`read_times`).
    Each array is what read_times gives."""
    tables = plain_files(paths)
    if any(t is not None and t.shape[1] != 1 for t in tables):
        return [None] * len(paths)
    return [None if t is None else t.reshape(-1) for t in tables]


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


def read_times(path: Path) -> np.ndarray:
    """Per-frame seconds from a ``_time.txt`` file (one number per line), by numpy's C
    parser; anything it does not accept goes through :func:`exact_times`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8").strip()
        # numpy's parser takes C's "nan(chars)", which Python's float (the exact reader)
        # refuses: such a file goes the exact way, so both readers give one verdict
        if "(" not in text:
            values = parse_numbers(text)
            if not np.isinf(values).any():  # inf / 1e400: exact_times names the line
                return values
    except (OSError, ValueError, UnicodeDecodeError):
        pass
    return exact_times(path)
