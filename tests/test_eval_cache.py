"""The report's evaluation cache: a tracker whose files are unchanged is not read again, and
any change to its files (or to the preset) is seen."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

import stt_bench.results.parser as parser
from stt_bench.datasets.base import Dataset, Sequence
from stt_bench.evaluation.scoring import evaluate_results

OLD = time.time() - 3600  # result files written an hour ago: old enough to trust


def _dataset() -> Dataset:
    rng = np.random.default_rng(1)
    seqs = []
    for k in range(4):
        n = 30 + 5 * k
        xy = np.cumsum(rng.normal(0, 2, (n, 2)), axis=0) + 100
        seqs.append(Sequence(f"Seq{k}", [], np.round(np.hstack([xy, np.full((n, 2), 40.0)])),
                             attributes=("OCC",) if k % 2 else ()))
    return Dataset("cachetest", seqs, attribute_names={"OCC": "Occlusion"})


def _write(path: Path, boxes: np.ndarray, when: float = OLD) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, boxes, fmt="%.3f", delimiter=",")
    os.utime(path, (when, when))


@pytest.fixture
def results(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Dataset, Path]:
    monkeypatch.setenv("STT_BENCH_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("STT_BENCH_EVAL_CACHE", raising=False)
    ds = _dataset()
    rng = np.random.default_rng(2)
    for t in ("alpha", "beta"):
        for s in ds:
            _write(tmp_path / "res" / t / f"{s.name}.txt",
                   s.ground_truth + rng.normal(0, 3 if t == "alpha" else 9, (len(s), 4)))
    return ds, tmp_path / "res"


def _reads(monkeypatch: pytest.MonkeyPatch) -> list[Path]:
    """Every result file read from now on."""
    seen: list[Path] = []
    real = parser.read_boxes

    def spy(path: Path) -> np.ndarray:
        seen.append(path)
        return real(path)

    monkeypatch.setattr(parser, "read_boxes", spy)
    return seen


def _same(a, b) -> None:  # noqa: ANN001
    assert list(a.trackers) == list(b.trackers)
    for name in a.trackers:
        ta, tb = a.trackers[name], b.trackers[name]
        assert ta.sequences == tb.sequences
        np.testing.assert_array_equal(ta.success, tb.success)
        np.testing.assert_array_equal(ta.precision, tb.precision)
        np.testing.assert_array_equal(ta.overall.success_curve, tb.overall.success_curve)
        assert (ta.overall.success_auc, ta.overall.precision, ta.fps) == \
            (tb.overall.success_auc, tb.overall.precision, tb.fps) or np.isnan(ta.fps)
        assert ta.attributes["OCC"].success_auc == tb.attributes["OCC"].success_auc
    assert a.significance == b.significance


def test_a_repeated_report_reads_no_file_and_gives_the_same_result(
        results: tuple[Dataset, Path], monkeypatch: pytest.MonkeyPatch) -> None:
    ds, root = results
    cold = evaluate_results(ds, root, cache=False)[0]
    first = evaluate_results(ds, root)[0]  # fills the cache
    reads = _reads(monkeypatch)
    warm, found, _ = evaluate_results(ds, root)
    assert reads == []
    _same(cold, first)
    _same(cold, warm)
    # boxes are still there for the figures, read lazily, one file at a time
    np.testing.assert_allclose(found["alpha"].boxes["Seq1"],
                               np.loadtxt(root / "alpha" / "Seq1.txt", delimiter=","))
    assert reads == [root / "alpha" / "Seq1.txt"]


def test_a_changed_file_is_evaluated_again_and_only_its_tracker(
        results: tuple[Dataset, Path], monkeypatch: pytest.MonkeyPatch) -> None:
    ds, root = results
    evaluate_results(ds, root)
    seq = ds["Seq2"]
    _write(root / "beta" / "Seq2.txt", seq.ground_truth, when=OLD + 60)  # now perfect
    reads = _reads(monkeypatch)
    warm = evaluate_results(ds, root)[0]
    assert {p.parent.name for p in reads} == {"beta"}
    _same(warm, evaluate_results(ds, root, cache=False)[0])
    assert warm.trackers["beta"].success[2, 1:-1].min() == 1.0


def test_another_preset_or_threshold_is_another_entry(
        results: tuple[Dataset, Path]) -> None:
    ds, root = results
    evaluate_results(ds, root)
    for kwargs in ({"preset": "got10k"}, {"precision_threshold": 5.0}):
        cached = evaluate_results(ds, root, **kwargs)[0]
        _same(cached, evaluate_results(ds, root, cache=False, **kwargs)[0])


def test_fresh_files_are_not_cached(tmp_path: Path, results: tuple[Dataset, Path]) -> None:
    """A file younger than the timestamp granularity could be rewritten unseen (same size
    and mtime), so it is evaluated afresh each time until it is old enough."""
    ds, root = results
    now = time.time()
    os.utime(root / "alpha" / "Seq0.txt", (now, now))
    evaluate_results(ds, root)
    entries = sorted(p.name for p in (tmp_path / "cache" / "evaluation").iterdir())
    assert len(entries) == 1  # beta only; no significance entry either (alpha has no key)


def test_a_corrupt_entry_is_a_miss(tmp_path: Path, results: tuple[Dataset, Path]) -> None:
    ds, root = results
    cold = evaluate_results(ds, root)[0]
    for entry in (tmp_path / "cache" / "evaluation").iterdir():
        entry.write_bytes(b"\x80\x05 not a pickle")
    _same(cold, evaluate_results(ds, root)[0])


def test_the_switch_turns_it_off(tmp_path: Path, results: tuple[Dataset, Path],
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    ds, root = results
    monkeypatch.setenv("STT_BENCH_EVAL_CACHE", "off")
    evaluate_results(ds, root)
    assert not (tmp_path / "cache" / "evaluation").exists()


def test_an_unwritable_cache_costs_nothing_but_speed(
        tmp_path: Path, results: tuple[Dataset, Path],
        monkeypatch: pytest.MonkeyPatch) -> None:
    ds, root = results
    blocker = tmp_path / "blocked"
    blocker.write_text("a file where the cache folder should be")
    monkeypatch.setenv("STT_BENCH_CACHE", str(blocker))
    _same(evaluate_results(ds, root)[0], evaluate_results(ds, root, cache=False)[0])


def test_report_per_sequence_and_no_cache_on_the_command_line(
        tmp_path: Path, results: tuple[Dataset, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    """`stt-bench report --per-sequence` prints a row per sequence; `--no-cache` stores
    nothing; a second plain report is served from the cache with the same table."""
    from stt_bench.cli.app import main

    ds, root = results
    data = tmp_path / "data"
    for s in ds:
        (data / s.name).mkdir(parents=True)
        np.savetxt(data / s.name / "groundtruth_rect.txt", s.ground_truth, fmt="%d",
                   delimiter=",")
    base = ["report", "--dataset", "otb", "--root", str(data), "--results", str(root),
            "--no-plots"]
    assert main([*base, "--per-sequence", "--no-cache"]) == 0
    table = capsys.readouterr().out
    rows = [line for line in table.splitlines()
            if line.startswith("| Seq") and "Sequence" not in line]
    assert [r.split("|")[1].strip() for r in rows] == ["Seq0", "Seq1", "Seq2", "Seq3"]
    assert not (tmp_path / "cache" / "evaluation").exists()
    assert main(base) == 0
    first = capsys.readouterr().out
    assert len(list((tmp_path / "cache" / "evaluation").iterdir())) == 3  # 2 + significance
    assert main(base) == 0
    assert capsys.readouterr().out == first
    assert main([*base, "--per-sequence", "--format", "csv"]) == 2  # one line, not a traceback
    assert "md, latex or json" in capsys.readouterr().err
