"""The cold report's fast paths give what the paths they stand in for give, bit for bit.

- pandas' C reader on "plain" text (digits, '.', '-', commas, line feeds) in
  :func:`stt_bench.datasets.numbers.plain_matrix`, for large tables and for a tracker's result
  files in one batch (:func:`stt_bench.results.parser.plain_boxes`): the same numbers as
  Python's ``float`` or a refusal, never another number;
- the threshold binning by table lookups (``metrics._Bins``) against ``np.searchsorted``;
- the column-major scoring pass: the same curves, in the memory order whose means the
  reports print (a mean over sequences adds in memory order).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from stt_bench.datasets.base import Dataset, Sequence
from stt_bench.datasets.numbers import (
    PLAIN_MIN_BYTES,
    is_plain,
    pandas_rounds_long_numbers,
    plain_matrix,
)
from stt_bench.errors import ResultFileError
from stt_bench.evaluation import DatasetIndex, evaluate, evaluate_tracker
from stt_bench.evaluation.metrics import OP_THRESHOLDS, _Bins
from stt_bench.evaluation.presets import NORM_THRESHOLDS, PRESETS, precision_thresholds
from stt_bench.results import parser


def _float_or_none(token: str) -> float | None:
    try:
        return float(token)
    except ValueError:
        return None


def test_every_short_token_reads_as_float_reads_it_or_is_refused() -> None:
    """All tokens of up to 5 characters over '0', '7', '.', '-' (1,364 of them, '-', '.',
    '1-', '1.2.', '--0' among them) in a plain line: pandas' number is ``float``'s, and a
    token ``float`` refuses is refused."""
    for n in range(1, 6):
        for chars in itertools.product("07.-", repeat=n):
            token = "".join(chars)
            data = f"1,2,{token},4\n".encode()
            assert is_plain(data)
            got = plain_matrix(data, 1)
            want = _float_or_none(token)
            if want is None:
                assert got is None, token
            else:
                assert got is not None and got.tobytes() == np.array(
                    [[1.0, 2.0, want, 4.0]]).tobytes(), token  # -0.0 included


def test_numbers_of_up_to_15_characters_read_exactly_and_longer_ones_are_not_plain() -> None:
    """Up to 15 digits each reading is one correctly rounded division in every pandas; a
    longer run of digits and points goes to numpy's reader."""
    rng = np.random.default_rng(7)
    tokens = []
    for _ in range(20_000):
        digits = "".join(rng.choice(list("0123456789"), size=int(rng.integers(1, 16))))
        cut = int(rng.integers(0, len(digits) + 1))
        if rng.random() < 0.8:  # 15 characters at most, the point included
            digits = digits[:14]
            token = digits[:cut] + "." + digits[cut:]
        else:
            token = digits
        if token == ".":
            token = "0"
        tokens.append(("-" if rng.random() < 0.3 else "") + token)
    lines = [",".join(tokens[i:i + 4]) for i in range(0, len(tokens), 4)]
    data = ("\n".join(lines) + "\n").encode()
    assert is_plain(data)
    got = plain_matrix(data, len(lines))
    want = np.array([[float(t) for t in line.split(",")] for line in lines])
    assert got is not None and got.tobytes() == want.tobytes()
    # 16 digits, or 15 and a point: numpy's reader, unless this pandas rounds them all right
    for long in (b"1,2,3,1234567890123456\n", b"1,2,3,0.123456789012345\n"):
        assert is_plain(long) == pandas_rounds_long_numbers()
    for other in (b"1,2,3,nan\n", b"1 2 3 4\n", b"1,2,3,4\r\n", b"1,2,3,1e5\n",
                  b"1,2,3,+4\n", b"1\t2\t3\t4\n"):
        assert not is_plain(other)


def test_long_numbers_are_plain_only_where_pandas_reads_them_as_float_does(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The probe's verdict holds on other long numbers than its own, and without it the
    digits are scanned for a run of 16."""
    import stt_bench.datasets.numbers as numbers

    rng = np.random.default_rng(21)
    tokens = ["".join(map(str, rng.integers(0, 10, 19))) for _ in range(3000)]
    tokens = [f"{t[:3]}.{t[3:]}" for t in tokens] + ["1.700000000000000177635684"]
    data = "".join(f"1,{t}\n" for t in tokens).encode()
    if pandas_rounds_long_numbers():
        got = plain_matrix(data, len(tokens))
        assert got is not None and got[:, 1].tolist() == [float(t) for t in tokens]
    monkeypatch.setattr(numbers, "_rounds_long", False)
    assert not is_plain(data) and is_plain(b"1,123456789012345\n")


@pytest.mark.parametrize("text", [
    "1,2,3,4\n\n5,6,7,8\n",  # a blank line before the end
    "1,2,3,4\n5,6,7\n",  # a short line
    "1,2,3\n5,6,7,8\n",  # a short first line
    "1,2,3,4\n5,6,7,8,9\n",  # a long line
    "1,2,,4\n",  # an empty token
    "1,2,3,4,\n",  # a comma at the end
    ",1,2,3\n",
])
def test_pandas_refuses_what_is_not_a_full_table(text: str) -> None:
    data = text.encode()
    assert plain_matrix(data, data.count(b"\n")) is None


def _write_tracker(folder: Path, n_files: int, rows: int, rng: np.random.Generator
                   ) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(n_files):
        boxes = np.round(rng.normal(100, 40, (rows, 4)), 3)
        path = folder / f"seq{i:02d}.txt"
        path.write_text("".join(",".join(f"{v:.3f}" for v in row) + "\n" for row in boxes))
        paths.append(path)
    return paths


def _verdicts(read, paths: list[Path]) -> list[object]:  # noqa: ANN001
    out: list[object] = []
    for path in paths:
        try:
            boxes = read(path)
            out.append(("boxes", boxes.tobytes(), boxes.shape, boxes.flags.c_contiguous))
        except ResultFileError as exc:
            out.append(("error", str(exc)))
    return out


def test_a_batch_of_result_files_reads_as_each_file_alone(tmp_path: Path) -> None:
    """Plain files in one pandas call, the others (NaN rows, tabs, CRLF, a bad line, an empty
    file, blank lines at the end, no final newline) file by file: each file gives the boxes
    or the error read_boxes gives it."""
    rng = np.random.default_rng(3)
    paths = _write_tracker(tmp_path / "t", 12, 300, rng)
    paths[1].write_text(paths[1].read_text().replace("\n", ",nan\n", 1).replace(
        ",nan\n", "\n", 1).replace("\n", "\nnan,nan,nan,nan\n", 1))
    paths[2].write_text(paths[2].read_text().replace(",", "\t"))
    paths[3].write_bytes(paths[3].read_bytes().replace(b"\n", b"\r\n"))
    paths[4].write_text(paths[4].read_text().replace("\n", "\n1,2,x,4\n", 5))
    paths[5].write_text("")
    paths[6].write_text(paths[6].read_text() + "\n\n\n")
    paths[7].write_text(paths[7].read_text().rstrip("\n"))
    paths[8].write_text("\n\n")
    boxes = parser.plain_boxes(paths)
    assert [i for i, b in enumerate(boxes) if b is None] == [1, 2, 3, 4, 5, 8]
    assert sum(len(b) for b in boxes if b is not None) >= PLAIN_MIN_BYTES // 40

    def batched(path: Path) -> np.ndarray:
        found = boxes[paths.index(path)]
        return found if found is not None else parser.read_boxes(path)

    assert _verdicts(batched, paths) == _verdicts(parser.exact_boxes, paths)


def test_a_batch_that_pandas_refuses_is_read_file_by_file(tmp_path: Path) -> None:
    """A plain file pandas refuses (a short line) takes its whole batch the per-file way,
    where read_boxes names the file and the line."""
    paths = _write_tracker(tmp_path / "t", 6, 400, np.random.default_rng(4))
    paths[3].write_text(paths[3].read_text().replace("\n", "\n1,2,3\n", 1))
    assert parser.plain_boxes(paths) == [None] * 6
    with pytest.raises(ResultFileError, match=r"seq03\.txt, line 2: expected 4 numbers"):
        parser.read_boxes(paths[3])


def test_a_few_small_files_do_not_use_pandas(tmp_path: Path) -> None:
    paths = _write_tracker(tmp_path / "t", 3, 20, np.random.default_rng(5))
    assert parser.plain_boxes(paths) == [None, None, None]


def test_the_table_binning_equals_searchsorted() -> None:
    rng = np.random.default_rng(11)
    tables = [p.success_thresholds for p in PRESETS.values()]
    tables += [NORM_THRESHOLDS, precision_thresholds(20), precision_thresholds(73.5),
               OP_THRESHOLDS, np.union1d(PRESETS["pysot"].success_thresholds, OP_THRESHOLDS),
               np.array([-3.0, 0.1, 0.11, 7.0, 100.0])]
    for thr in tables:
        bins = _Bins(thr)
        assert bins.tables is not None
        values = np.concatenate([
            rng.random(50_000) * 1.4 - 0.2, rng.normal(0, 40, 50_000), thr,
            np.nextafter(thr, np.inf), np.nextafter(thr, -np.inf),
            [np.inf, -np.inf, 0.0, -0.0, 1e308, -1e308, 5e-324]])
        np.testing.assert_array_equal(bins.below(values),
                                      np.searchsorted(thr, values, side="left"))
    # what the lookups cannot do goes to numpy's search
    for thr in (np.array([0.5]), np.array([0.0, 0.5, 0.5, 1.0]), np.array([0.0, np.inf]),
                np.array([-3.0, 0.1, 0.1000001, 7.0, 1e6])):  # the last: too many cells
        assert _Bins(thr).tables is None
        np.testing.assert_array_equal(_Bins(thr).below(np.array([0.5, 2.0, -1.0])),
                                      np.searchsorted(thr, [0.5, 2.0, -1.0], side="left"))


def _dataset(rng: np.random.Generator) -> Dataset:
    seqs = []
    for s in range(9):
        n = int(rng.integers(30, 90))
        xy = np.cumsum(rng.normal(0, 3, (n, 2)), axis=0) + 200
        wh = np.clip(np.cumsum(rng.normal(0, 0.5, (n, 2)), axis=0) + 40, 8, None)
        gt = np.round(np.hstack([xy, wh]))
        if s == 2:
            gt[5:9] = np.nan  # absent rows (UAV123)
        absent = rng.random(n) < 0.1 if s % 3 == 0 else None
        seqs.append(Sequence(f"S{s}", [], gt, attributes=("OCC",) if s % 2 else (),
                             absent=absent))
    return Dataset("fast", seqs, attribute_names={"OCC": "Occlusion"})


@pytest.mark.parametrize("preset", list(PRESETS))
def test_the_scoring_pass_keeps_every_curve_and_its_memory_order(preset: str) -> None:
    """Repaired boxes (NaN, zero and negative sizes), short results, TRE-style runs that
    start later: the curves equal those of a row-major pass over each sequence alone (the
    reference below, sequence by sequence), and are row-major like them."""
    from stt_bench.evaluation.metrics import sequence_curves

    rng = np.random.default_rng(list(PRESETS).index(preset))
    ds = _dataset(rng)
    boxes = {}
    for s in ds:
        b = np.round(s.ground_truth + rng.normal(0, 6, (len(s), 4)), 2)
        b[rng.random(len(s)) < 0.05] = np.nan
        b[rng.random(len(s)) < 0.05, 2] = 0.0
        b[rng.random(len(s)) < 0.05, 3] = -2.0
        b[0] = s.ground_truth[0] if not np.isnan(s.ground_truth[0]).any() else [1, 1, 5, 5]
        boxes[s.name] = b
    if preset == "pytracking":  # its preset refuses NaN and negative sizes
        boxes = {k: np.where(np.isnan(v) | (v < 0), 1.0, v) for k, v in boxes.items()}
    index = DatasetIndex.build(ds, preset)
    with pytest.warns(UserWarning):
        shorter = {**boxes, "S4": boxes["S4"][:-7]}
        ev = evaluate_tracker(index, "t", shorter)
    for name in ("success", "precision", "norm_precision", "precision_at", "op_at"):
        assert getattr(ev, name).flags.c_contiguous, name
    for row, s in enumerate(ds):
        pred = shorter[s.name]
        if len(pred) < len(s):
            fill = np.nan if PRESETS[preset].pad == "nan" else 0.0
            pred = np.vstack([pred, np.full((len(s) - len(pred), 4), fill)])
        ref = sequence_curves(pred, s.ground_truth, preset, absent=s.absent)
        np.testing.assert_array_equal(ev.success[row], ref["success_curve"])
        np.testing.assert_array_equal(ev.precision[row], ref["precision_curve"])
        np.testing.assert_array_equal(ev.norm_precision[row], ref["norm_precision_curve"])
        assert ev.precision_at[row] == ref["precision"]
    # a second tracker on the same sequences reuses the joined ground truth, same result
    assert len(index._passes) == 1
    with pytest.warns(UserWarning):
        twice = evaluate_tracker(index, "u", shorter)
    assert len(index._passes) == 1
    np.testing.assert_array_equal(twice.success, ev.success)
    assert evaluate(ds, {"a": boxes}, preset).trackers["a"].overall.success_auc == \
        evaluate_tracker(DatasetIndex.build(ds, preset), "a", boxes).overall.success_auc


def test_a_batch_of_time_files_reads_as_each_file_alone(tmp_path: Path) -> None:
    """Time files (one number of seconds a line) in one pandas call, the others file by
    file: each gives what read_times gives it, and a batch with two numbers on a line (a
    comma: two columns to pandas, an error to read_times) goes the per-file way whole."""
    rng = np.random.default_rng(8)
    folder = tmp_path / "times"
    folder.mkdir()
    paths = []
    for i in range(10):
        path = folder / f"s{i}_time.txt"
        path.write_text("".join(f"{t:.8f}\n" for t in rng.random(600) * 0.05))
        paths.append(path)
    paths[1].write_text("0.5 0.25\n0.1\n")  # two on a line: read_times takes both
    paths[2].write_text(paths[2].read_text() + "nan\n")
    paths[3].write_text("0.1\n\n0.2\n")  # a blank line: read_times skips it
    paths[4].write_text("")
    paths[5].write_text(paths[5].read_text().rstrip("\n"))
    paths[7].write_text("\n" + paths[7].read_text())  # a blank line first: also skipped
    times = parser.plain_times(paths)
    # 3 and 7: plain, but pandas refuses their blank lines; the rest is read again without
    assert [i for i, t in enumerate(times) if t is None] == [1, 2, 3, 4, 7]

    def verdict(read, path: Path) -> object:  # noqa: ANN001
        try:
            values = read(path)
            return values.tobytes(), values.shape
        except ResultFileError as exc:
            return str(exc)

    for path, got in zip(paths, times, strict=True):
        batched = got if got is not None else parser.read_times(path)
        assert (batched.tobytes(), batched.shape) == verdict(parser.read_times, path)
    paths[6].write_text("0.1,0.2\n" * 700)
    assert parser.plain_times(paths) == [None] * 10
    with pytest.raises(ResultFileError, match="s6_time.txt, line 1"):
        parser.read_times(paths[6])


def test_fixed_width_columns_read_as_float_reads_them() -> None:
    """Lines of one unsigned decimal, all as wide: the integer-and-division reading equals
    ``float`` for every width and point position up to 15 digits; anything else is None."""
    from stt_bench.datasets.numbers import fixed_width_column

    rng = np.random.default_rng(12)
    for digits in range(1, 16):
        for point in [None, *range(digits + 1)]:
            values = rng.integers(0, 10, (300, digits))
            tokens = ["".join(map(str, row)) for row in values]
            if point is not None:
                tokens = [f"{t[:point]}.{t[point:]}" for t in tokens]
            if point == 0 and digits == 0:
                continue
            data = "".join(f"{t}\n" for t in tokens).encode()
            got = fixed_width_column(data)
            assert got is not None and got.shape == (300, 1)
            assert got.ravel().tolist() == [float(t) for t in tokens], (digits, point)
    for other in (b"0.5\n0.25\n", b"1.5\n-1.5\n", b".\n.\n", b"1,2\n3,4\n", b"1.2.\n3.45\n",
                  b"12345678901234567\n", b"0.5\n0.5", b"\n\n", b"1.5 \n2.5 \n"):
        assert fixed_width_column(other) is None, other
