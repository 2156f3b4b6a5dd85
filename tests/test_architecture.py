"""The architecture's promises, checked.

Experiments come from the registry (the same hook a third party uses) and each is scored by
the analysis compatible with it; :class:`stt_bench.Benchmark` is what the functions and the
command line use; one settings object reaches the manifest; every user error is one line;
and the core keeps its shape: no import cycle, no private name imported across modules, no
function over 80 lines.
"""

from __future__ import annotations

import ast
import io
import json
from pathlib import Path

import pandas as pd
import pytest

import stt_bench
from stt_bench import errors
from stt_bench.benchmark import Benchmark
from stt_bench.evaluation.scoring import (
    OnePassAnalysis,
    RunsAnalysis,
    VotAnalysis,
    analysis_for,
)
from stt_bench.experiments.base import Experiment, RunPlan
from stt_bench.experiments.catalog import make_experiment
from tests.conftest import REPO, TOY_PLUGIN, run_cli

#: the example package's experiment, loaded as a plugin file
TOY_EXPERIMENT = REPO / "docs" / "examples" / "stt-bench-ncc" / "stt_ncc" / "experiment.py"
CORE = REPO / "stt_bench"
MAX_FUNCTION_LINES = 80


# --- experiments: a hook, options, analyses ------------------------------------------------


def test_the_cli_experiment_names_come_from_the_registry() -> None:
    from stt_bench.cli.app import ExperimentNames
    from stt_bench.registry import Registry

    assert list(ExperimentNames([])) == list(Registry().experiments())
    assert set(ExperimentNames([])) >= {"ope", "tre", "sre", "realtime", "vot-supervised"}
    assert "halves" not in ExperimentNames([])
    assert "halves" in ExperimentNames([str(TOY_EXPERIMENT)])
    listed = run_cli("list", "experiments", "-v", "--plugin", str(TOY_EXPERIMENT))
    assert listed.returncode == 0, listed.stderr
    names = [line.split()[0] for line in listed.stdout.splitlines() if not line[:1].isspace()]
    assert names == list(Registry([str(TOY_EXPERIMENT)]).experiments())
    assert "halves.start_at (float) = 0.5" in listed.stdout


@pytest.mark.slow
def test_a_third_party_experiment_runs_is_recorded_and_scored(toy_root: Path,
                                                              tmp_path: Path) -> None:
    proc = run_cli("run", "--trackers", "toy-static", "--dataset", "toy", "--root",
                   str(toy_root), "--plugin", str(TOY_PLUGIN), "--plugin", str(TOY_EXPERIMENT),
                   "--experiment", "halves", "--set", "halves.start_at=0.25",
                   "--results", str(tmp_path), "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "two halves on toy" in proc.stdout
    folder = tmp_path / "toy" / "toy-static" / "halves"
    first = (folder / "toy00" / "toy00_001.txt").read_text().splitlines()
    second = (folder / "toy00" / "toy00_002.txt").read_text().splitlines()
    assert (len(first), len(second)) == (12, 9)  # 12 frames; the second run from frame 4
    manifest = json.loads((folder / "run.json").read_text())
    assert manifest["experiment_options"] == {"start_at": 0.25}
    settings = manifest["settings"]
    assert settings["experiment"] == {"name": "halves", "options": {"start_at": 0.25}}
    assert settings["trackers"] == ["toy-static"]
    assert settings["dataset"]["name"] == "toy" and settings["limits"]["timeout_frame"] == 300
    bench = Benchmark("toy", root=toy_root, experiment="halves",
                      options={"start_at": 0.25}, results=tmp_path,
                      plugins=[str(TOY_PLUGIN), str(TOY_EXPERIMENT)])
    scores = bench.evaluate()
    assert isinstance(scores.scores.analysis, RunsAnalysis)
    frame = scores.to_frame()
    assert sorted(frame.sequence) == ["toy00", "toy01", "toy02"]
    assert set(frame.experiment) == {"halves"}


def test_each_experiment_is_scored_by_the_analysis_compatible_with_it() -> None:
    expected = {"ope": OnePassAnalysis, "tre": RunsAnalysis, "sre": RunsAnalysis,
                "realtime": RunsAnalysis, "vot-supervised": VotAnalysis}
    for name, analysis in expected.items():
        assert type(analysis_for(make_experiment(name))) is analysis, name

    class Heatmaps(Experiment):
        name = "heatmaps"
        kind = "heatmaps"

        def plan(self, sequence: stt_bench.Sequence) -> list[RunPlan]:
            return []

    with pytest.raises(errors.UsageError, match="no analysis can score experiment 'heatmaps'"):
        analysis_for(Heatmaps())


def test_fps_is_realtime_fps_and_options_are_typed() -> None:
    assert Benchmark(experiment="realtime", fps=12).experiment.fps == 12.0
    assert Benchmark(experiment="realtime", options={"fps": "12"}).experiment.fps == 12.0
    assert Benchmark(experiment="tre", fps=30).experiment.name == "tre"  # ignored, as before
    with pytest.raises(errors.ParameterError, match="fps"):
        _ = Benchmark(experiment="realtime", options={"fps": "0"}).experiment
    with pytest.raises(errors.ParameterError, match="expected a number"):
        _ = Benchmark(experiment="realtime", options={"fps": "fast"}).experiment
    with pytest.raises(errors.ParameterError, match="has no parameter 'skips'"):
        _ = Benchmark(experiment="vot-supervised", options={"skips": "3"}).experiment
    with pytest.raises(errors.RegistryError, match="unknown experiment 'nope'"):
        _ = Benchmark(experiment="nope").experiment


# --- the API as a bound object -------------------------------------------------------------


def test_benchmark_is_what_the_functions_call(toy_root: Path, tmp_path: Path) -> None:
    plugins = [str(TOY_PLUGIN)]
    bench = Benchmark("toy", root=toy_root, results=tmp_path, plugins=plugins)
    summary = bench.run(["toy-static", "toy-walk"], progress=False, timeout_frame=None,
                        memory_limit=None)
    assert not summary.failed and len(summary.outcomes) == 6
    frame = bench.evaluate().to_frame()
    pd.testing.assert_frame_equal(
        frame, stt_bench.evaluate(tmp_path, "toy", root=toy_root, plugins=plugins))
    rep = bench.report(tmp_path / "report", plots=False)
    assert rep.status == 0 and rep.index == tmp_path / "report" / "index.html"
    assert rep.index.is_file() and "toy-walk" in rep.text and rep.files
    stream = io.StringIO()
    status = stt_bench.report(tmp_path, "toy", root=toy_root, plugins=plugins, stream=stream,
                              plots=False)
    assert (status, stream.getvalue()) == (rep.status, rep.text)


# --- errors -----------------------------------------------------------------------------


def test_every_user_error_is_an_stt_bench_error() -> None:
    classes = [getattr(errors, n) for n in errors.__all__
               if isinstance(getattr(errors, n), type)]
    assert len(classes) >= 15
    assert all(issubclass(c, errors.SttBenchError) for c in classes)


def test_any_stt_bench_error_is_one_line_without_a_table_of_names(tmp_path: Path) -> None:
    """A third party's own error class, raised from its command, reaches the user as one
    line with exit status 2: the CLI needs no list of error classes."""
    plugin = tmp_path / "boom_plugin.py"
    plugin.write_text(
        "import stt_bench\n"
        "class BoomError(stt_bench.SttBenchError):\n"
        "    pass\n"
        "def _run(args):\n"
        "    raise BoomError('boxes.txt, line 3: expected 4 numbers, got 3')\n"
        "@stt_bench.hookimpl\n"
        "def stt_bench_cli_commands():\n"
        "    return [stt_bench.CommandSpec('boom', 'raise a user error', _run)]\n")
    proc = run_cli("dataset", "--plugin", str(plugin), "boom")
    assert proc.returncode == 2
    assert proc.stderr.strip() == "stt-bench: error: boxes.txt, line 3: expected 4 numbers, got 3"


# --- the core's shape ------------------------------------------------------------------


def _module_name(path: Path) -> str:
    rel = path.relative_to(REPO).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, modules: set[str]) -> list[tuple[str, list[str], int]]:
    """(module imported, names imported from it, line) for every import in the file, at any
    depth (an import inside a function is a dependency all the same)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [a.name for a in node.names]
            # `from pkg import module` depends on the submodule
            subs = [f"{node.module}.{n}" for n in names if f"{node.module}.{n}" in modules]
            out += [(s, [], node.lineno) for s in subs]
            rest = [n for n in names if f"{node.module}.{n}" not in modules]
            if rest or not subs:
                out.append((node.module, rest, node.lineno))
    return [(m, n, line) for m, n, line in out if m in modules]


def _core() -> dict[str, Path]:
    return {_module_name(p): p for p in CORE.rglob("*.py")}


def test_the_core_has_no_import_cycle() -> None:
    files = _core()
    graph = {m: {dep for dep, _, _ in _imports(p, set(files)) if dep != m}
             for m, p in files.items()}
    # Tarjan's strongly connected components: any with two or more modules is a cycle
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert cycles == []


def test_no_private_name_is_imported_across_core_modules() -> None:
    files = _core()
    bad = [f"{p.relative_to(REPO)}:{line}: {dep}.{name}"
           for m, p in files.items() for dep, names, line in _imports(p, set(files))
           for name in names if name.startswith("_") and name != "__version__" and dep != m]
    assert bad == []


def test_no_function_in_the_core_is_over_80_lines() -> None:
    long = [f"{p.relative_to(REPO)}:{n.lineno} {n.name} ({n.end_lineno - n.lineno + 1} lines)"
            for p in sorted(CORE.rglob("*.py"))
            for n in ast.walk(ast.parse(p.read_text(encoding="utf-8")))
            if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
            and n.end_lineno is not None and n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES]
    assert long == []
