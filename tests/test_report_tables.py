"""run_report on a results folder in our layout: tables, flags, warnings, exit status."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

from stt_bench.datasets.base import Dataset, Sequence
from stt_bench.reports import run_report
from stt_bench.reports.tables import format_table, table_json
from stt_bench.results.store import ResultFileError, ResultStore


def _dataset(n_seq: int = 4) -> Dataset:
    seqs = []
    for i in range(n_seq):
        n = 15 + i
        gt = np.column_stack([np.arange(n) * 2.0 + 5, np.full(n, 8.0), np.full(n, 20.0),
                              np.full(n, 25.0)])
        seqs.append(Sequence(f"Seq{i}", [], gt, attributes=("IV",) if i % 2 else ("SV",)))
    return Dataset("toy", seqs, precision_threshold=20.0,
                   attribute_names={"IV": "Illumination Variation", "SV": "Scale Variation"})


def _write(store: ResultStore, ds: Dataset, tracker: str, offset: float,
           skip: tuple[str, ...] = (), fail: tuple[str, ...] = ()) -> None:
    for s in ds:
        if s.name in skip:
            continue
        if s.name in fail:
            store.write_run_error(ds.name, tracker, s.name, "", 1, "Traceback: boom\n")
            continue
        boxes = s.ground_truth + [offset, 0, 0, 0]
        store.write_sequence(ds.name, tracker, s.name, boxes, np.full(len(s), 0.01))


@pytest.fixture
def results(tmp_path: Path) -> tuple[Dataset, Path]:
    ds = _dataset()
    store = ResultStore(tmp_path / "results")
    _write(store, ds, "Good", 1.0)
    _write(store, ds, "Bad", 9.0, skip=("Seq3",))
    return ds, store.root


def test_json_schema_is_exactly_the_stable_one(results: tuple[Dataset, Path]) -> None:
    ds, root = results
    out = io.StringIO()
    log = io.StringIO()
    rc = run_report(ds, root, fmt="json", stream=out, log=log, plots=False)
    assert rc == 0
    doc = json.loads(out.getvalue())  # only JSON on the stream
    assert set(doc) == {"dataset", "preset", "precision_threshold", "trackers"}
    assert doc["dataset"] == "toy" and doc["preset"] == "otb"
    assert doc["precision_threshold"] == 20.0
    assert list(doc["trackers"]) == ["Good", "Bad"]
    good = doc["trackers"]["Good"]
    assert set(good) == {"success_auc", "precision", "norm_precision", "op50", "fps",
                         "n_sequences", "invalid_boxes", "missing", "failed", "sequences"}
    assert set(good["sequences"]["Seq0"]) == {"success_auc", "precision", "fps"}
    assert 0 <= good["success_auc"] <= 1 and good["precision"] == 1.0
    assert good["fps"] == pytest.approx(100.0)
    bad = doc["trackers"]["Bad"]
    assert bad["n_sequences"] == 3 and bad["missing"] == ["Seq3"] and bad["failed"] == []
    assert "Bad: missing results for 1 of 4 sequences: Seq3" in log.getvalue()


def test_markdown_flags_incomplete_trackers_and_states_preset(results) -> None:
    ds, root = results
    out = io.StringIO()
    run_report(ds, root, stream=out, log=io.StringIO(), plots=False, preset="pysot",
               precision_threshold=25)
    md = out.getvalue()
    assert "preset `pysot`, precision at 25 px" in md
    assert "| Bad* |" in md and "| Good |" in md
    assert "* Bad: scored over 3 of 4 sequences; 1 missing (Seq3)" in md
    assert "Precision@25px (%)" in md
    assert "best" in md and "[" in md  # the bootstrap column


def test_failed_sequences_give_status_1(tmp_path: Path) -> None:
    ds = _dataset()
    store = ResultStore(tmp_path / "r")
    _write(store, ds, "Crashy", 2.0, fail=("Seq1",))
    out, log = io.StringIO(), io.StringIO()
    assert run_report(ds, store.root, stream=out, log=log, plots=False) == 1
    doc = table_json(_result(ds, store.root))
    assert doc["trackers"]["Crashy"]["failed"] == ["Seq1"]
    assert doc["trackers"]["Crashy"]["missing"] == []
    assert "failed on 1 sequence(s)" in log.getvalue()


def _result(ds: Dataset, root: Path):
    from stt_bench.evaluation.scoring import evaluate_results

    return evaluate_results(ds, root)[0]


def test_short_file_is_padded_with_a_warning_naming_it(tmp_path: Path) -> None:
    ds = _dataset(2)
    store = ResultStore(tmp_path / "r")
    _write(store, ds, "T", 0.0)
    path = store.run_path("toy", "T", "Seq1")
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:-2]) + "\n")
    log = io.StringIO()
    out = io.StringIO()
    assert run_report(ds, store.root, stream=out, log=log, plots=False) == 0
    assert (f"warning: {path}: 14 boxes for 16 ground-truth rows; padded the last 2 frame(s) "
            "with NaN rows, which repair to the previous box (otb rule)") in log.getvalue()
    assert "short result padded (otb rule) on Seq1" in out.getvalue()
    log, out = io.StringIO(), io.StringIO()
    run_report(ds, store.root, stream=out, log=log, plots=False, preset="pytracking")
    assert "with zero-size rows (misses) (pytracking rule)" in log.getvalue()
    assert "short result padded (pytracking rule) on Seq1" in out.getvalue()
    assert log.getvalue().count("14 boxes for 16") == 1  # once, naming the file


def test_longer_file_is_an_error_naming_it(tmp_path: Path) -> None:
    ds = _dataset(2)
    store = ResultStore(tmp_path / "r")
    _write(store, ds, "T", 0.0)
    path = store.run_path("toy", "T", "Seq0")
    path.write_text(path.read_text() + "1,2,3,4\n")
    with pytest.raises(ResultFileError, match=r"Seq0\.txt: 16 boxes but sequence 'Seq0' has 15"):
        run_report(ds, store.root, stream=io.StringIO(), log=io.StringIO(), plots=False)


def test_nothing_found(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    log = io.StringIO()
    assert run_report(_dataset(), tmp_path / "empty", stream=io.StringIO(), log=log) == 1
    assert "no results for dataset 'toy'" in log.getvalue()


def test_unknown_tracker_lists_those_found(results) -> None:
    ds, root = results
    with pytest.raises(ValueError, match=r"no results for tracker\(s\) Nope .*found: Bad, Good"):
        run_report(ds, root, trackers=["Nope"], stream=io.StringIO(), plots=False)


def test_csv_and_latex(results) -> None:
    ds, root = results
    r = _result(ds, root)
    rows = list(csv.DictReader(io.StringIO(format_table(r, "csv"))))
    assert [row["tracker"] for row in rows] == ["Good", "Bad"]
    assert rows[1]["complete"] == "0" and rows[1]["n_sequences"] == "3"
    assert all(row["preset"] == "otb" and row["precision_threshold_px"] == "20" for row in rows)
    assert float(rows[0]["precision_pct"]) == 100.0
    tex = format_table(r, "latex")
    assert r"\begin{tabular}" in tex and r"Bad$^{*}$" in tex
    assert "preset otb, precision at 20 px" in tex
    assert r"\textbf{" in tex


def test_writes_all_tables_and_index_without_plots(results, tmp_path: Path) -> None:
    ds, root = results
    out = tmp_path / "report"
    run_report(ds, root, out=out, stream=io.StringIO(), log=io.StringIO(), plots=False)
    for name in ("table.md", "table.csv", "table.tex", "table.json", "index.html"):
        assert (out / name).is_file(), name
    assert json.loads((out / "table.json").read_text())["dataset"] == "toy"
    html = (out / "index.html").read_text()
    assert "Bad*" in html and "precision at 20 px" in html


def _expected_cells(r, trackers: list[str], seq: str, keys: tuple[str, ...]) -> list[str]:
    """Each tracker's sequence_scores() as the tables print them, the row's best in bold."""
    import math

    scores = {n: r.trackers[n].sequence_scores().get(seq, {}) for n in trackers}
    best = {k: max((scores[n][k] for n in trackers if k in scores[n]
                    and math.isfinite(scores[n][k])), default=None) for k in keys}
    cells = []
    for n in trackers:
        for k in keys:
            v = scores[n].get(k)
            if v is None or not math.isfinite(v):
                cells.append("–")
                continue
            text = f"{v:.1f}" if k == "fps" else f"{100 * v:.1f}"
            cells.append(f"**{text}**" if v == best[k] else text)
    return cells


def test_per_sequence_tables_hold_every_trackers_sequence_scores(results, tmp_path: Path
                                                                  ) -> None:
    ds, root = results
    out = tmp_path / "report"
    run_report(ds, root, out=out, stream=io.StringIO(), log=io.StringIO(), plots=False)
    r = _result(ds, root)
    keys = ("success_auc", "precision", "fps")
    md = (out / "table_sequences.md").read_text()
    assert md.startswith("**Per-sequence scores: OPE on toy (4 sequences), preset `otb`")
    lines = [line for line in md.splitlines() if line.startswith("| ")]
    assert lines[0] == ("| Sequence | Good AUC (%) | Good P@20px (%) | Good FPS | Bad* AUC (%) "
                        "| Bad* P@20px (%) | Bad* FPS |")
    rows = {cells[0]: cells[1:] for cells in
            ([c.strip() for c in line.strip("| ").split(" | ")] for line in lines[1:])}
    assert list(rows) == ["Seq0", "Seq1", "Seq2", "Seq3"]  # the dataset's order
    for seq, cells in rows.items():
        assert cells == _expected_cells(r, ["Good", "Bad"], seq, keys), seq
    assert rows["Seq3"][3:] == ["–", "–", "–"]  # Bad has no result there
    good = r.trackers["Good"].sequence_scores()["Seq0"]
    assert rows["Seq0"][0] == f"**{100 * good['success_auc']:.1f}**"  # 1 px off beats 9 px

    tex = (out / "table_sequences.tex").read_text()
    assert r"\multicolumn{3}{c}{Good} & \multicolumn{3}{c}{Bad$^{*}$} \\" in tex
    assert r"\cmidrule(lr){2-4} \cmidrule(lr){5-7}" in tex
    tex_rows = {line.split(" & ")[0]: line.removesuffix(r" \\").split(" & ")[1:]
                for line in tex.splitlines() if line.startswith("Seq") and "&" in line
                and not line.startswith("Sequence")}
    assert list(tex_rows) == list(rows)
    for seq, cells in tex_rows.items():  # the same cells, bold and dashes in LaTeX
        expect = [rf"\textbf{{{c[2:-2]}}}" if c.startswith("**") else c.replace("–", "--")
                  for c in rows[seq]]
        assert cells == expect, seq

    page = (out / "index.html").read_text()
    assert "<summary>Per-sequence scores (4 sequences" in page
    assert f"<td><strong>{100 * good['success_auc']:.1f}</strong></td>" in page
    assert '<th class="group" colspan="3">Bad*</th>' in page
    assert 'href="table_sequences.md"' in page and 'href="table_sequences.tex"' in page
    doc = json.loads((out / "table.json").read_text())  # the JSON holds the same scores
    assert doc["trackers"]["Good"]["sequences"]["Seq0"]["success_auc"] == pytest.approx(
        good["success_auc"])


def test_per_sequence_table_without_fps_and_with_the_leader_missing_a_sequence() -> None:
    from stt_bench.evaluation import evaluate
    from stt_bench.reports.tables import format_sequence_table, sequence_table

    ds = _dataset()
    boxes = {"A": {s.name: s.ground_truth for s in ds if s.name != "Seq1"},
             "B": {s.name: s.ground_truth + [5.0, 0, 0, 0] for s in ds}}
    r = evaluate(ds, boxes)  # no times: no FPS columns
    table = sequence_table(r)
    assert table["trackers"] == ["A", "B"] and table["columns"] == ["success_auc", "precision"]
    # A ranks first but lacks Seq1: B's Seq1 still goes in its place, not at the end
    assert [seq for seq, _ in table["rows"]] == ["Seq0", "Seq1", "Seq2", "Seq3"]
    md = format_sequence_table(r, "md")
    assert "FPS" not in md
    line = next(x for x in md.splitlines() if x.startswith("| Seq1 |"))
    b = r.trackers["B"].sequence_scores()["Seq1"]
    assert line == (f"| Seq1 | – | – | **{100 * b['success_auc']:.1f}** | "
                    f"**{100 * b['precision']:.1f}** |")
    assert format_sequence_table(r, "json") == format_table(r, "json")
    with pytest.raises(ValueError, match="per-sequence"):
        format_sequence_table(r, "csv")


def test_vot_per_sequence_table_marks_the_highest_accuracy_and_fewest_failures(
        tmp_path: Path) -> None:
    from stt_bench.evaluation.vot import ARResult
    from stt_bench.evaluation.vot_scoring import VotEvaluation, VotTracker
    from stt_bench.experiments.vot import VotSupervised
    from stt_bench.reports.vot import format_vot_sequence_table, write_vot_report

    def tracker(name: str, eao: float, per: dict[str, tuple[float, float]]) -> VotTracker:
        ar = [ARResult(a, f, 0.0, 10.0) for a, f in per.values()]
        return VotTracker(name, list(per), ar, ARResult(0.5, 1.0, 0.0, 10.0), eao,
                          np.linspace(1, 0, 20), 30.0, missing=[])

    result = VotEvaluation("toy", 3, VotSupervised(), {
        "X": tracker("X", 0.4, {"s1": (0.61, 2.0), "s3": (0.5, 0.0)}),
        "Y": tracker("Y", 0.3, {"s1": (0.55, 1.0), "s2": (0.7, 3.0), "s3": (0.5, 0.5)})})
    md = format_vot_sequence_table(result)
    rows = [line for line in md.splitlines() if line.startswith("| ")]
    assert rows[0] == ("| Sequence | X Accuracy (%) | X Failures | Y Accuracy (%) | "
                       "Y Failures |")
    assert rows[1:] == ["| s1 | **61.0** | 2.00 | 55.0 | **1.00** |",
                        "| s2 | – | – | **70.0** | **3.00** |",  # s2 after s1, as Y lists it
                        "| s3 | **50.0** | **0.00** | **50.0** | 0.50 |"]
    written = write_vot_report(result, tmp_path / "vot")
    assert tmp_path / "vot" / "table_sequences.md" in written
    assert (tmp_path / "vot" / "table_sequences.md").read_text() == md
    page = (tmp_path / "vot" / "index.html").read_text()
    assert "<summary>Per-sequence scores (3 sequences" in page
    assert "<td>s2</td><td>–</td><td>–</td><td><strong>70.0</strong></td>" in page
