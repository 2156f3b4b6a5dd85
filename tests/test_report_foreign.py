"""Results written by other toolkits: got10k, pysot, pytracking and OTB MATLAB .mat files."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stt_bench.datasets.base import Dataset, Sequence
from stt_bench.evaluation.scoring import evaluate_results
from stt_bench.reports import run_report
from stt_bench.results import matfiles
from stt_bench.results.discovery import find_results
from stt_bench.results.matfiles import read_mat_result
from stt_bench.results.store import ResultFileError


def _gt(n: int, x0: float = 10.0) -> np.ndarray:
    return np.column_stack([np.arange(n) * 1.5 + x0, np.full(n, 12.0), np.full(n, 30.0),
                            np.full(n, 20.0)])


def _dataset() -> Dataset:
    return Dataset("otb", [
        Sequence("Basketball", [], _gt(12)),
        Sequence("Jogging-1", [], _gt(10, 20.0), aliases=("Jogging_1", "Jogging.1")),
        Sequence("Human4-2", [], _gt(9, 30.0), aliases=("Human4_2", "Human4")),
        Sequence("Tiger1", [], _gt(8, 40.0), start_frame=6),
    ])


def _txt(path: Path, boxes: np.ndarray, sep: str = ",", fmt: str = "%.3f") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, boxes, fmt=fmt, delimiter=sep)


def test_got10k_layout_with_times(tmp_path: Path) -> None:
    ds = _dataset()
    d = tmp_path / "OTB2015" / "SiamFC"
    for s, name in ((ds["Basketball"], "Basketball"), (ds["Jogging-1"], "Jogging.1")):
        _txt(d / f"{name}.txt", s.ground_truth)
        _txt(d / "times" / f"{name}_time.txt", np.full(len(s), 0.02), fmt="%.8f")
    found = find_results(ds, tmp_path)
    tr = found["SiamFC"]
    assert tr.layout == "got10k"
    assert sorted(tr.boxes) == ["Basketball", "Jogging-1"]
    assert tr.fps["Jogging-1"] == pytest.approx(50.0)
    result = evaluate_results(ds, tmp_path)[0]
    t = result.trackers["SiamFC"]
    assert t.missing == ["Human4-2", "Tiger1"] and t.fps == pytest.approx(50.0)


def test_pysot_and_pytracking_layouts(tmp_path: Path) -> None:
    ds = _dataset()
    for s in ds:
        _txt(tmp_path / "OTB100" / "SiamRPN" / f"{s.name}.txt", s.ground_truth)
        pt = s.aliases[0] if s.aliases else s.name
        _txt(tmp_path / "tracking_results" / "dimp" / "dimp50" / f"{pt}.txt",
             np.round(s.ground_truth), sep="\t", fmt="%d")
        _txt(tmp_path / "tracking_results" / "dimp" / "dimp50" / f"{pt}_time.txt",
             np.full(len(s), 0.05), fmt="%.6f")
    found = find_results(ds, tmp_path)
    assert found["SiamRPN"].layout == "pysot"
    assert found["dimp_dimp50"].layout == "pytracking"
    assert sorted(found["dimp_dimp50"].boxes) == sorted(ds.names())
    assert found["dimp_dimp50"].fps["Tiger1"] == pytest.approx(20.0)


def test_our_layout_wins_over_a_foreign_copy(tmp_path: Path) -> None:
    ds = _dataset()
    _txt(tmp_path / "otb" / "KCF" / "Basketball.txt", ds["Basketball"].ground_truth)
    _txt(tmp_path / "other" / "KCF" / "Tiger1.txt", ds["Tiger1"].ground_truth)
    found = find_results(ds, tmp_path)
    assert found["KCF"].layout == "stt-bench" and list(found["KCF"].boxes) == ["Basketball"]


def test_foreign_result_from_image_1_is_trimmed_to_the_ope_range(tmp_path: Path) -> None:
    ds = _dataset()
    full = np.vstack([np.tile(_gt(1, 99.0), (5, 1)), ds["Tiger1"].ground_truth])  # frames 1-13
    _txt(tmp_path / "MDNet" / "Tiger1.txt", full)
    log = io.StringIO()
    run_report(ds, tmp_path, stream=io.StringIO(), log=log, plots=False)
    assert "first 5 row(s) were dropped" in log.getvalue()
    t = evaluate_results(ds, tmp_path)[0].trackers["MDNet"]
    assert t.overall.precision == 1.0


scipy_io = pytest.importorskip("scipy.io")


def _mat(path: Path, boxes: np.ndarray, fps: float = 100.0, start: int = 1,
         kind: str = "rect") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    cell = np.empty((1, 1), dtype=object)
    cell[0, 0] = {"type": kind, "res": boxes, "fps": fps, "len": len(boxes),
                  "annoBegin": 1, "startFrame": start}
    scipy_io.savemat(str(path), {"results": cell})


def test_otb_mat_results_with_aliases_and_case(tmp_path: Path) -> None:
    ds = _dataset()
    d = tmp_path / "results_OPE"
    _mat(d / "basketball_KCF.mat", ds["Basketball"].ground_truth, fps=250.0)
    _mat(d / "jogging-1_KCF.mat", ds["Jogging-1"].ground_truth)
    _mat(d / "Human4.2_KCF_GaussHog.mat", ds["Human4-2"].ground_truth)
    _mat(d / "tiger1_KCF.mat", ds["Tiger1"].ground_truth, start=6)
    scipy_io.savemat(str(d / "Basketball_Plain.mat"), {"result": ds["Basketball"].ground_truth})
    found = find_results(ds, tmp_path)
    assert sorted(found) == ["KCF", "KCF_GaussHog", "Plain"]
    assert sorted(found["KCF"].boxes) == ["Basketball", "Jogging-1", "Tiger1"]
    assert found["KCF"].fps["Basketball"] == 250.0
    assert list(found["KCF_GaussHog"].boxes) == ["Human4-2"]
    r = evaluate_results(ds, tmp_path)[0]
    assert r.trackers["KCF"].overall.success_auc == pytest.approx(20 / 21)


def test_mat_errors_name_the_file(tmp_path: Path) -> None:
    path = tmp_path / "Basketball_IVT.mat"
    _mat(path, np.zeros((3, 6)), kind="ivtAff")
    with pytest.raises(ResultFileError, match=r"Basketball_IVT\.mat: result type 'ivtAff'"):
        read_mat_result(path)
    bad = tmp_path / "x.mat"
    bad.write_bytes(b"not a mat file")
    with pytest.raises(ResultFileError, match=r"x\.mat: not a readable MATLAB file"):
        read_mat_result(bad)


def test_our_results_for_another_dataset_are_not_taken(tmp_path: Path) -> None:
    ds = _dataset()
    _txt(tmp_path / "otb" / "KCF" / "Basketball.txt", ds["Basketball"].ground_truth)
    other = tmp_path / "otb-sample" / "CSRT"
    _txt(other / "Basketball.txt", ds["Basketball"].ground_truth[:5])
    (other / "run.json").write_text("{}")
    assert sorted(find_results(ds, tmp_path)) == ["KCF"]


# ------------------------------------------------------------- fast reader == exact reader

def _verdict(read, path: Path) -> object:  # noqa: ANN001
    try:
        return ("boxes", read(path).tolist().__repr__())
    except ResultFileError as exc:
        return ("error", str(exc))


def test_the_fast_box_reader_refuses_rows_that_only_add_up_to_four_columns(
        tmp_path: Path) -> None:
    """3 numbers on one line and 5 on the next are 8 numbers, i.e. "2 rows" to a reader that
    only counts; it must be the exact reader's error for line 1."""
    from stt_bench.results.parser import read_boxes

    path = tmp_path / "Seq.txt"
    path.write_text("1,2,3\n4,5,6,7,8\n")
    with pytest.raises(ResultFileError, match=r"Seq\.txt, line 1: expected 4 numbers"):
        read_boxes(path)


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.one_of(
    st.lists(st.sampled_from(["1", "-2.5", "3e2", "nan", "0", "1e400", "7.25", "x", "",
                              "1_0", "inf"]), min_size=0, max_size=6),
), min_size=0, max_size=6), st.sampled_from([",", " ", "\t", ", ", ";", "  "]),
       st.sampled_from(["\n", "\r\n", "\n\n", "\x0c"]))
def test_the_fast_and_the_exact_readers_agree(tmp_path: Path, rows: list[list[str]],
                                              sep: str, newline: str) -> None:
    """Whatever the text, read_boxes (numpy's C parser) gives the boxes or the error that
    exact_boxes (the line-by-line reader with file-and-line messages) gives."""
    from stt_bench.results.parser import exact_boxes, read_boxes

    path = tmp_path / "Seq.txt"
    path.write_text(newline.join(sep.join(r) for r in rows), encoding="utf-8")
    assert _verdict(read_boxes, path) == _verdict(exact_boxes, path)


def test_a_crash_in_the_mat_reader_is_one_error_naming_the_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """scipy's C reader segfaults on some corrupt .mat files (the fuzzing found 88 in 5,668);
    the file is read in a child process, so the report gets an error, not a dead process."""
    import os
    import signal


    def crash(path: Path) -> None:
        os.kill(os.getpid(), signal.SIGSEGV)

    real = matfiles._read_mat
    matfiles._MAT_READER.stop()  # the next reader child is forked with the crashing reader
    monkeypatch.setattr(matfiles, "_read_mat", crash)
    path = tmp_path / "basketball_KCF.mat"
    path.write_bytes(b"MATLAB 5.0 MAT-file")
    with pytest.raises(ResultFileError, match=r"basketball_KCF\.mat: the MATLAB reader "
                                              r"\(scipy\) crashed on this file \(signal 11\)"):
        read_mat_result(path)
    # the next file gets a fresh reader
    monkeypatch.setattr(matfiles, "_read_mat", real)
    scipy_io = pytest.importorskip("scipy.io")
    good = tmp_path / "basketball_CSK.mat"
    scipy_io.savemat(good, {"result": np.ones((3, 4))})
    np.testing.assert_array_equal(read_mat_result(good)[0], np.ones((3, 4)))
