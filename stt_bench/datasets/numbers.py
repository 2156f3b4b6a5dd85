"""The one parser of number tables in text files: every dataset's ground truth and the
result boxes of every tracker.

A box file is lines of numbers separated by commas, tabs or spaces. :func:`parse_table` reads
all of its lines in one call of numpy's C reader, which is what makes a report over thousands
of files fast; any text that reader does not take exactly goes through the exact line-by-line
reader, which names the file, the line and what was expected. Both paths give the same
numbers or the same verdict (tested).

What differs between the formats read with it is a :class:`TableFormat`: which error a bad
line raises and how its message reads (results: ``<file>, line 3: ...``; ground truth:
``<file>:3: ...``), how many numbers a line holds, whether ``1,,2`` is an error (ground
truth) or one separator (results), and in which order a line's faults are reported. The
ground truth's formats are built on :data:`stt_bench.datasets.fileio.GROUND_TRUTH`, the
results' is :data:`stt_bench.results.parser.RESULT_BOXES`. It sits with the datasets, the
lower of the two folders, so that the results' modules import it and no arrow points up.
"""

from __future__ import annotations

import io
import math
import os
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

__all__ = ["PLAIN_MIN_BYTES", "TableFormat", "content_lines", "exact_table", "fast_table",
           "fixed_width_column", "is_plain", "may_hold_empty_token",
           "pandas_rounds_long_numbers", "parse_table", "plain_files", "plain_matrix"]


# One comma (with any blanks around it) or a run of blanks: the separators of every format.
_SPLIT = re.compile(r"\s*,\s*|\s+")
# What the C reader could read differently from the exact one where an empty token is an
# error: a line that is blank or starts with a comma, two commas in a row, a comma at the end.
_NOT_PLAIN = re.compile(r"(?:^|\n)[ \t]*(?:,|\n|$)|,[ \t]*(?:,|\n|$)")
_NOTHING = "(nothing between two separators)"


# Byte classes of a "plain" table, the only text pandas' C reader is given: digits and '.'
# become 'd', ',' '-' and LF stay, anything else is '?'. A run of 16 'd' is a number with more
# digits than every supported pandas rounds as Python's float does (up to 15 digits each
# reading is one correctly rounded division: the integer of the digits by a power of ten).
_PLAIN_CLASSES = bytes(ord("d") if chr(c) in "0123456789." else c if chr(c) in ",-\n"
                       else ord("?") for c in range(256))
_PLAIN_BYTES = b"0123456789.,-\n"
_TOO_LONG = b"d" * 16
#: Texts shorter than this go to numpy's reader: pandas' fixed cost per call (~0.5 ms, and
#: ~0.3 s to import it once) is more than it saves on a few hundred rows.
PLAIN_MIN_BYTES = 16_384
_rounds_long: bool | None = None


def pandas_rounds_long_numbers() -> bool:
    """Whether this pandas reads numbers of any length as ``float`` does (its parser is
    fast_float since pandas 3.1; the one before rounds about one in ten mantissas of 17 and
    more digits one unit off). Probed once, on 2,000 such numbers, so a plain text needs no
    scan for long numbers where it holds."""
    global _rounds_long
    if _rounds_long is None:
        rng = np.random.default_rng(20)
        tokens = []
        for _ in range(2000):
            digits = "".join(map(str, rng.integers(0, 10, int(rng.integers(16, 26)))))
            cut = int(rng.integers(1, len(digits)))
            tokens.append(f"{digits[:cut]}.{digits[cut:]}")
        data = "".join(f"{t},1\n" for t in tokens).encode()
        got = plain_matrix(data, len(tokens))
        _rounds_long = got is not None and got[:, 0].tolist() == [float(t) for t in tokens]
    return _rounds_long


def is_plain(data: bytes | bytearray) -> bool:
    """Whether ``data`` holds only digits, '.', '-', ',' and line feeds, and (unless
    :func:`pandas_rounds_long_numbers`) no number of more than 15 digits: text that
    :func:`plain_matrix` reads exactly as ``float`` would. The first test deletes every
    allowed byte (the fastest scan); the second maps the digits to find a long run."""
    if data.translate(None, _PLAIN_BYTES):
        return False
    return pandas_rounds_long_numbers() or _TOO_LONG not in data.translate(_PLAIN_CLASSES)


def plain_matrix(data: bytes | bytearray, rows: int) -> np.ndarray | None:
    """``rows`` comma-separated lines of plain text (:func:`is_plain`; each line ended by a
    line feed) as a float64 matrix by pandas' C reader, or None where it does not read them
    as exactly that many full lines of numbers (then the slower readers judge the text).

    With NA detection off and blank lines kept, pandas refuses an empty token, a line with
    fewer or more fields than the first and any token that is not a number ('1-', '1.2.3',
    '-'), so a table it returns holds one number per token; the NaN check covers a version
    that would fill a short line instead."""
    import pandas as pd

    try:
        frame = pd.read_csv(io.BytesIO(data), sep=",", header=None, dtype=np.float64,
                            engine="c", na_filter=False, skip_blank_lines=False)
    except (ValueError, OverflowError):  # pandas' ParserError and EmptyDataError included
        return None
    values = np.ascontiguousarray(frame.to_numpy(dtype=np.float64))  # rows, as numpy reads
    if values.ndim != 2 or values.shape[0] != rows or np.isnan(values).any():
        return None
    return values


def _read_joined(paths: list[Path]) -> tuple[bytearray, list[tuple[int, int, int]]] | None:
    """Every file read into one buffer, each ended by one line feed (its blank lines at the
    end dropped, as :func:`content_lines` drops them) and (index, start, end) of each file
    there that holds a line; None when all of them are under :data:`PLAIN_MIN_BYTES`. A file
    that cannot be read, or changes size while read, is left out (the per-file way says)."""
    sizes = []
    for path in paths:
        try:
            sizes.append(os.stat(path).st_size)
        except OSError:
            sizes.append(0)
    if sum(sizes) < PLAIN_MIN_BYTES:
        return None
    buf = bytearray(sum(sizes) + len(paths))
    spans: list[tuple[int, int, int]] = []
    pos = 0
    with memoryview(buf) as view:
        for i, (path, size) in enumerate(zip(paths, sizes, strict=True)):
            if not size:
                continue
            try:
                with open(path, "rb") as fh:
                    if fh.readinto(view[pos:pos + size]) != size or fh.read(1):
                        continue
            except OSError:
                continue
            end = pos + size
            while end > pos and buf[end - 1] == 10:
                end -= 1
            if end > pos:
                buf[end] = 10
                spans.append((i, pos, end + 1))
                pos = end + 1
    del buf[pos:]
    return buf, spans


def plain_files(paths: list[Path]) -> list[np.ndarray | None]:
    """Each plain file of ``paths`` that holds a line as the matrix its own reading gives
    (:func:`fast_table` of its lines), all in one :func:`plain_matrix` call: pandas' fixed
    cost per call is more than a LaSOT-size file's parse. None for every other file (not
    plain, blank, unreadable) and for all of them when they are under
    :data:`PLAIN_MIN_BYTES` together (pandas is not imported for that) or pandas does not
    read the plain ones whole (a short line somewhere, another column count): those go the
    per-file way, which names a fault."""
    out: list[np.ndarray | None] = [None] * len(paths)
    joined = _read_joined(paths)
    if joined is None:
        return out
    buf, spans = joined
    if not is_plain(buf):  # the files one by one, the plain ones joined again
        kept = [(i, buf[a:b]) for i, a, b in spans]
        buf, spans = _joined([(i, piece) for i, piece in kept if is_plain(piece)])
    values, rows = _parse_spans(buf, spans)
    if values is None and buf.find(b"\n\n") >= 0:  # a blank line inside a file (a time
        # file may hold one): pandas refuses it, so the batch goes again without its file
        kept = [(i, buf[a:b]) for i, a, b in spans
                if buf[a] != 10 and buf.find(b"\n\n", a, b) < 0]
        buf, spans = _joined(kept)
        values, rows = _parse_spans(buf, spans)
    if values is not None:
        for (i, _, _), table in zip(spans, np.split(values, np.cumsum(rows)[:-1]),
                                    strict=True):
            out[i] = table
    return out


def fixed_width_column(buf: bytes | bytearray) -> np.ndarray | None:
    """Lines of one unsigned decimal each, all as wide (``%.8f`` time files: "0.01234567"),
    as an N x 1 float64 matrix, several times faster than pandas: the lines are a byte
    matrix, the digits one integer per line (up to 15 digits: exact in int64 and in float64)
    and each value that integer divided by a power of ten, one correctly rounded division,
    which is what ``float`` gives. None for anything else (another width somewhere, a sign,
    a comma, no digit, more digits)."""
    end = buf.find(b"\n")
    width = end + 1
    if end < 1 or len(buf) % width:
        return None
    lines = np.frombuffer(buf, dtype=np.uint8).reshape(-1, width)
    if not (lines[:, -1] == 10).all():
        return None
    body = lines[:, :-1]
    dots = np.flatnonzero(body[0] == 46)  # '.'
    if len(dots) > 1 or (len(dots) and not (body[:, dots[0]] == 46).all()):
        return None
    digits = np.delete(body, dots, axis=1) - np.uint8(48)  # a non-digit wraps above 9
    if not 1 <= digits.shape[1] <= 15 or (digits > 9).any():
        return None
    whole = np.zeros(len(body), dtype=np.int64)
    for column in np.ascontiguousarray(digits.T):  # one digit place at a time, contiguous
        whole *= 10
        whole += column
    decimals = width - 2 - int(dots[0]) if len(dots) else 0
    return (whole / float(10 ** decimals)).reshape(-1, 1)


def _joined(pieces: list[tuple[int, bytearray]]
            ) -> tuple[bytearray, list[tuple[int, int, int]]]:
    """``pieces`` (file index, text) in one buffer, and each one's (index, start, end)."""
    ends = np.cumsum([len(piece) for _, piece in pieces]).tolist()
    spans = [(i, end - len(piece), end) for (i, piece), end in zip(pieces, ends, strict=True)]
    return bytearray().join(piece for _, piece in pieces), spans


def _parse_spans(buf: bytearray, spans: list[tuple[int, int, int]]
                 ) -> tuple[np.ndarray | None, list[int]]:
    """The table of ``buf`` (by :func:`fixed_width_column` where it applies, else by
    :func:`plain_matrix`) and the rows of each span; None where pandas refuses it or the
    spans are too small together to be worth pandas."""
    if sum(b - a for _, a, b in spans) < PLAIN_MIN_BYTES:
        return None, []
    rows = [buf.count(b"\n", a, b) for _, a, b in spans]
    fixed = fixed_width_column(buf)
    return (fixed if fixed is not None else plain_matrix(buf, sum(rows))), rows


def may_hold_empty_token(text: str) -> bool:
    """Whether :data:`_NOT_PLAIN` matches ``text``, by plain string scans (the regex tried at
    every character was a third of loading LaSOT's 700,000 ground-truth rows): with the
    blanks it allows removed, each of its cases is one substring or an end."""
    t = text.replace(" ", "").replace("\t", "")
    return (t in ("", "\n") or t.startswith((",", "\n")) or t.endswith((",", "\n"))
            or ",," in t or ",\n" in t or "\n," in t or "\n\n" in t)


@dataclass(frozen=True)
class TableFormat:
    """The rules of one kind of number file, for :func:`parse_table`.

    The messages are ``str.format`` templates; their fields are ``where`` (the ``where``
    template filled with ``path`` and ``line``), ``text`` (the line, stripped), ``token``,
    ``count`` (the numbers on the line), ``plural`` ("" or "s" for ``count``) and ``hint``.
    """

    error: type[Exception]  # what a bad file raises (DatasetError, ResultFileError)
    where: str  # a line's place: "{path}:{line}" or "{path}, line {line}"
    not_number: str
    infinite: str
    wrong_count: str
    #: None: a blank line before the end holds 0 numbers (so ``wrong_count`` reports it)
    empty_line: str | None = None
    hint: str = ""
    #: the counts of numbers a line may hold; None: any (every line alike is the caller's)
    columns: Callable[[int], bool] | None = None
    #: True: an empty token (``1,,2``, a comma at an end) is skipped, a run of separators
    #: being one (results, whichever toolkit wrote them); False: an error, a number may be
    #: missing there (ground truth, which a person may have edited)
    empty_tokens: bool = False
    #: the order of a line's checks, which decides the message a faulty file gets.
    #: "token" (ground truth: the message names the token): each token is a number, then
    #: finite, and the counts are checked after the whole file; "line" (results: the message
    #: quotes the line): per line, the count, then all tokens numbers, then all finite.
    judge: Literal["token", "line"] = "token"

    def fail(self, path: Path, line: int, template: str, text: str, token: str = "",
             count: int = 0) -> Exception:
        """The error for ``line`` of ``path``, its message from ``template``."""
        where = self.where.format(path=path, line=line)
        return self.error(template.format(where=where, text=text, token=token, count=count,
                                          plural="" if count == 1 else "s", hint=self.hint))


def content_lines(text: str) -> list[str]:
    """The lines of ``text`` (CRLF, CR and LF alike) without the blank ones at the end."""
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    return lines


# --- the one table parser ----------------------------------------------------------------


def fast_table(lines: list[str], fmt: TableFormat) -> np.ndarray | None:
    """All ``lines`` as one float64 matrix, parsed by numpy's C reader, when that gives what
    :func:`exact_table` gives (as many finite numbers or NaN on every line, a count
    ``fmt.columns`` allows); else None, and the exact reader then says what is wrong."""
    if not lines:
        return None
    joined = "\n".join(lines)
    if len(joined) >= PLAIN_MIN_BYTES:
        data = joined.encode("utf-8") + b"\n"
        values = plain_matrix(data, len(lines)) if is_plain(data) else None
        if values is not None:  # no blank or inf, no empty token: only the count to check
            return values if fmt.columns is None or fmt.columns(values.shape[1]) else None
    if not fmt.empty_tokens and may_hold_empty_token(joined):
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            # a comma is one more blank: the exact reader's separators, read by the C reader;
            # the lines go in as one text (none holds a line break: they were split on every
            # kind), which saves a Python replace per line
            text = "\n".join(lines).replace(",", " ")
            values = np.loadtxt(io.StringIO(text), comments=None, ndmin=2, dtype=np.float64)
    except (ValueError, Warning):
        return None
    # loadtxt skips blank lines, the exact reader refuses them: same row count or the slow path
    if values.shape[0] != len(lines) or np.isinf(values).any():
        return None
    if fmt.columns is not None and not fmt.columns(values.shape[1]):
        return None
    return values


def exact_table(path: Path, lines: list[str], fmt: TableFormat) -> list[list[float]]:
    """The numbers on each line, read one line at a time; the first fault is ``fmt.error``
    naming ``path``, the 1-based line and what was expected."""
    rows: list[list[float]] = []
    for lineno, line in enumerate(lines, start=1):
        text = line.strip()
        if not text and fmt.empty_line is not None:
            raise fmt.fail(path, lineno, fmt.empty_line, text)
        tokens = _SPLIT.split(text)
        if fmt.empty_tokens:
            tokens = [t for t in tokens if t]
        if fmt.judge == "line" and fmt.columns is not None and not fmt.columns(len(tokens)):
            raise fmt.fail(path, lineno, fmt.wrong_count, text, count=len(tokens))
        rows.append(_line_numbers(path, lineno, text, tokens, fmt))
    if fmt.judge == "token" and fmt.columns is not None:
        for lineno, row in enumerate(rows, start=1):
            if not fmt.columns(len(row)):
                raise fmt.fail(path, lineno, fmt.wrong_count, lines[lineno - 1].strip(),
                               count=len(row))
    return rows


def _line_numbers(path: Path, lineno: int, text: str, tokens: list[str],
                  fmt: TableFormat) -> list[float]:
    """The tokens of one line as numbers (``nan`` is one; ``inf`` and 1e400 are not)."""
    values: list[float] = []
    for token in tokens:
        try:
            value = float(token)
        except ValueError:
            raise fmt.fail(path, lineno, fmt.not_number, text, token or _NOTHING) from None
        if fmt.judge == "token" and math.isinf(value):
            raise fmt.fail(path, lineno, fmt.infinite, text, token)
        values.append(value)
    if any(math.isinf(v) for v in values):  # "line": only after every token is a number
        raise fmt.fail(path, lineno, fmt.infinite, text)
    return values


def parse_table(path: Path, lines: list[str], fmt: TableFormat) -> np.ndarray | list[list[float]]:
    """``lines`` of ``path`` as one matrix (the C reader), else as the exact reader's rows
    (which may differ in length where ``fmt.columns`` allows it, e.g. VOT boxes and
    polygons); a fault raises ``fmt.error``."""
    values = fast_table(lines, fmt)
    return values if values is not None else exact_table(path, lines, fmt)
