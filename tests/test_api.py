"""The Python API is what the CLI runs: same files, same selection, and docs/api.md runs."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

import stt_bench
from stt_bench.api import UsageError, select_dataset
from stt_bench.datasets.base import Dataset, Sequence
from tests.conftest import REPO, TOY_PLUGIN, run_cli


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.txt"))
            if not p.name.endswith("_time.txt")}


@pytest.mark.slow
def test_cli_and_api_write_the_same_files(toy_root: Path, tmp_path: Path) -> None:
    args = ["--dataset", "toy", "--root", str(toy_root), "--plugin", str(TOY_PLUGIN)]
    proc = run_cli("run", "--trackers", "toy-walk,toy-static", "--set", "toy-walk.step=2",
                   "--results", str(tmp_path / "cli"), "--quiet", *args)
    assert proc.returncode == 0, proc.stderr
    summary = stt_bench.run(["toy-walk", "toy-static"], "toy", root=toy_root,
                            params={"toy-walk": {"step": 2.0}}, results=tmp_path / "api",
                            plugins=[str(TOY_PLUGIN)], progress=False)
    assert not summary.failed and len(summary.outcomes) == 6
    assert _files(tmp_path / "cli") == _files(tmp_path / "api")
    df = stt_bench.evaluate(tmp_path / "api", "toy", root=toy_root, plugins=[str(TOY_PLUGIN)])
    assert len(df) == 6 and set(df.tracker) == {"toy-walk", "toy-static"}
    assert {"success_auc", "precision", "op50", "fps", "frames"} <= set(df.columns)
    assert df.frames.tolist() == [12] * 6 and df.success_auc.between(0, 1).all()
    with pytest.raises(UsageError, match="not among the trackers"):
        stt_bench.run(["toy-walk"], "toy", root=toy_root, params={"kcf": {}},
                      plugins=[str(TOY_PLUGIN)])


def test_the_default_split_is_the_same_everywhere() -> None:
    seqs = [Sequence(n, [], np.ones((3, 4))) for n in ("a", "b", "c")]
    ds = Dataset("d", seqs, splits={"train": ["a", "b"], "test": ["c"]})
    assert select_dataset(ds).names() == ["c"]
    assert select_dataset(ds, split="all").names() == ["a", "b", "c"]
    assert select_dataset(ds, split="train").names() == ["a", "b"]
    assert select_dataset(ds, sequences=["a"]).names() == ["a"]


def test_load_tracker_takes_keywords_or_set_strings() -> None:
    a = stt_bench.load_tracker("kcf", interp_factor=0.1)
    b = stt_bench.load_tracker("kcf", {"interp_factor": "0.1"})
    assert a.params == b.params and a.params.interp_factor == 0.1
    with pytest.raises(stt_bench.ParameterError, match="interp_factr"):
        stt_bench.load_tracker("kcf", interp_factr=0.1)


@pytest.mark.slow
def test_the_api_page_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    text = (REPO / "docs" / "api.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 2
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        exec(compile(code, "docs/api.md", "exec"), {"__name__": "__docs__"})  # noqa: S102
    assert (tmp_path / "results-api" / "stt-synth" / "kcf" / "lap-clipper-04.txt").is_file()
    found = sorted(p for p in os.listdir(tmp_path / "results-api" / "stt-synth")
                   if not p.startswith("."))  # .stt-bench.lock: one run at a time
    assert found == ["kcf", "mosse-np"]
