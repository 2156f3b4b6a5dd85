"""benchmarks/paired_seeds.py: which runs it pairs, and the differences it prints.

The script's figures go into the evidence notes, so its pairing rules are tested here:
``{seed}`` patterns, a seedless pattern serving every seed, ``@LABEL`` renaming, the later
``--run`` winning, and a printed difference that matches the evaluator's per-run AUCs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stt_bench.evaluation import sequence_curves
from stt_bench.results.store import ResultStore
from tests.conftest import benchmark_module
from tests.test_datasets_otb import gt_rows, write_seq

N = 6


def _script():
    return benchmark_module("paired_seeds")


def _gt() -> np.ndarray:
    """The ground truth write_seq puts on disk (one source: gt_rows)."""
    return np.array([row.split(",") for row in gt_rows(N)], dtype=float)


def _boxes(shift: float) -> np.ndarray:
    b = _gt()
    b[1:, :2] += shift  # frame 1 is the given box
    return b


@pytest.fixture()
def layout(tmp_path: Path) -> tuple[Path, Path]:
    data = tmp_path / "data"
    for name in ("A", "B"):
        write_seq(data, name, N, frames=range(1, N + 1))
    runs = tmp_path / "runs"
    shifts = {  # (folder, tracker) -> shift per sequence
        ("seed0", "ours"): 2.0, ("seed1", "ours"): 4.0,
        ("seed0", "other"): 8.0, ("seed1", "other"): 12.0,
        ("det", "csrt"): 6.0,
        ("old0", "ours"): 10.0, ("old1", "ours"): 14.0,
    }
    for (folder, tracker), shift in shifts.items():
        store = ResultStore(runs / folder)
        for k, seq in enumerate(("A", "B")):
            store.write_sequence("data", tracker, seq, _boxes(shift + k),
                                 np.full(N, 0.01))
    return data, runs


def _auc(shift: float) -> float:
    return float(sequence_curves(_boxes(shift), _gt(), "otb")["success_auc"])


def test_collect_pairs_seeds_seedless_runs_and_labels(layout: tuple[Path, Path]) -> None:
    data, runs = layout
    ps = _script()
    table = ps.collect([f"otb:{data}={runs}/seed{{seed}}", f"otb:{data}={runs}/det",
                        f"otb:{data}={runs}/old{{seed}}@old"], [0, 1], None)
    assert set(table) == {"ours", "other", "csrt", "ours@old"}
    assert set(table["ours"]) == {("otb", s, seed) for s in ("A", "B") for seed in (0, 1)}
    assert table["ours"][("otb", "B", 1)][0] == pytest.approx(_auc(5.0))
    assert table["ours@old"][("otb", "A", 1)][0] == pytest.approx(_auc(14.0))
    # the seedless folder serves both seeds with the same boxes
    assert table["csrt"][("otb", "A", 0)] == table["csrt"][("otb", "A", 1)]
    assert table["csrt"][("otb", "B", 0)][0] == pytest.approx(_auc(7.0))
    # a tracker filter keeps only those names, even from folders that hold others
    only = ps.collect([f"otb:{data}={runs}/seed{{seed}}"], [0], ["other"])
    assert set(only) == {"other"}


def test_later_run_wins_for_the_same_tracker(layout: tuple[Path, Path]) -> None:
    data, runs = layout
    table = _script().collect([f"otb:{data}={runs}/seed{{seed}}",
                               f"otb:{data}={runs}/old{{seed}}"], [0], None)
    assert table["ours"][("otb", "A", 0)][0] == pytest.approx(_auc(10.0))


def test_printed_difference_is_the_mean_over_paired_runs(
        layout: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    data, runs = layout
    assert _script().main(["--run", f"otb:{data}={runs}/seed{{seed}}", "--seeds", "0-1",
                           "--ref", "ours"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("4 (dataset, sequence, seed) runs")
    row = next(line for line in out.splitlines() if line.startswith("| other |"))
    want = np.mean([_auc(2.0 + 2 * s + k) - _auc(8.0 + 4 * s + k)
                    for s in (0, 1) for k in (0, 1)])
    assert f"{100 * want:+.1f} [" in row
    assert row.split("|")[2].strip() == "4"


def test_bad_seeds_and_missing_ref_are_one_line_errors(layout: tuple[Path, Path]) -> None:
    data, runs = layout
    ps = _script()
    with pytest.raises(SystemExit, match="--seeds"):
        ps.main(["--run", f"otb:{data}={runs}/seed{{seed}}", "--seeds", "1-x", "--ref", "ours"])
    with pytest.raises(SystemExit, match="no results for --ref 'nobody'"):
        ps.main(["--run", f"otb:{data}={runs}/seed{{seed}}", "--ref", "nobody"])
