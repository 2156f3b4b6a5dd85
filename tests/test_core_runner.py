"""The timed runner: timing, results, resume after kill -9, failures, --jobs, manifests."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stt_bench.contract.tracker import TrackerUnavailable
from stt_bench.execution.jobs import job_seed
from stt_bench.execution.manifest import cpu_vector_flags
from stt_bench.execution.runner import RunError, run_benchmark
from stt_bench.registry import Registry
from stt_bench.results.parser import read_boxes, read_times
from stt_bench.results.store import ResultStore
from stt_bench.results.timing import fps_summary
from tests.conftest import REPO, TOY_PLUGIN, run_cli


def _run(reg: Registry, root: Path, results: Path, trackers: list[str], name: str = "toy",
         **kwargs) -> object:
    dataset = reg.load_dataset(name, root)
    return run_benchmark(reg, dataset, trackers, results, progress=False,
                         plugins=[str(TOY_PLUGIN)], **kwargs)


def _box_files(results: Path) -> dict[str, bytes]:
    return {str(p.relative_to(results)): p.read_bytes()
            for p in sorted(results.rglob("*.txt")) if not p.name.endswith("_time.txt")}


def test_results_layout_and_format(toy_registry: Registry, toy_root: Path,
                                   tmp_path: Path) -> None:
    summary = _run(toy_registry, toy_root, tmp_path, ["toy-static"])
    assert not summary.failed
    store = ResultStore(tmp_path)
    boxes = read_boxes(store.run_path("toy", "toy-static", "toy00"))
    gt = toy_registry.load_dataset("toy", toy_root)["toy00"].ground_truth
    assert boxes.shape == (12, 4)
    np.testing.assert_allclose(boxes, np.repeat(gt[:1], 12, axis=0))
    first = store.run_path("toy", "toy-static", "toy00").read_text().splitlines()[0]
    assert first == ",".join(f"{v:.4f}" for v in gt[0])  # line 1 = init box, 4 decimals
    assert read_times(store.run_path("toy", "toy-static", "toy00", suffix="_time")).shape == (12,)
    assert not list(tmp_path.rglob("*.tmp"))


def test_timing_excludes_decoding(toy_registry: Registry,
                                  tmp_path_factory: pytest.TempPathFactory) -> None:
    """A tracker that sleeps 10 ms measures the same FPS on 160x120 and on 1920x1080 frames:
    decoding is not timed. Relative to each other, so a loaded machine cannot fail it."""
    fps = {}
    for dataset in ("toy", "toy-hd"):
        root = tmp_path_factory.mktemp(dataset)
        results = tmp_path_factory.mktemp("res")
        _run(toy_registry, root, results, ["toy-sleep"], name=dataset)
        seq = toy_registry.load_dataset(dataset, root).sequences[0]
        if dataset == "toy-hd":
            assert seq.frame(0).shape == (1080, 1920, 3)
        times = read_times(ResultStore(results).run_path(dataset, "toy-sleep", seq.name,
                                                          suffix="_time"))
        fps[dataset] = fps_summary(times)["fps"]
        assert fps[dataset] <= 101, fps  # a 10 ms sleep is never shorter
    assert abs(fps["toy-hd"] / fps["toy"] - 1) < 0.25, fps


@pytest.mark.slow
def test_raising_tracker_is_recorded_and_the_run_goes_on(toy_root: Path, tmp_path: Path) -> None:
    proc = run_cli("run", "--trackers", "toy-raise,toy-static", "--dataset", "toy", "--root",
                   str(toy_root), "--results", str(tmp_path), "--plugin", str(TOY_PLUGIN),
                   "--quiet")
    assert proc.returncode == 1
    error = tmp_path / "toy" / "toy-raise" / "toy01.error.txt"
    assert "deliberate failure on frame 5" in error.read_text()
    assert "Traceback" in error.read_text()
    assert not (tmp_path / "toy" / "toy-raise" / "toy01.txt").exists()
    for seq in ("toy00", "toy02"):  # the other jobs still ran
        assert (tmp_path / "toy" / "toy-raise" / f"{seq}.txt").is_file()
        assert (tmp_path / "toy" / "toy-static" / f"{seq}.txt").is_file()
    assert "toy-raise failed on toy01" in proc.stderr
    assert "toy-raise*" in proc.stdout and "1 failed (toy01)" in proc.stdout  # report marks it
    # NaN boxes are stored as returned and counted.
    assert "nan" in (tmp_path / "toy" / "toy-raise" / "toy00.txt").read_text().splitlines()[2]
    manifest = json.loads((tmp_path / "toy" / "toy-raise" / "run.json").read_text())
    assert manifest["invalid_boxes"] == 2
    assert "toy01" in manifest["failed"]


def test_rerun_skips_complete_and_force_reruns(toy_registry: Registry, toy_root: Path,
                                               tmp_path: Path) -> None:
    first = _run(toy_registry, toy_root, tmp_path, ["toy-walk"])
    assert len(first.outcomes) == 3
    again = _run(toy_registry, toy_root, tmp_path, ["toy-walk"])
    assert again.outcomes == [] and len(again.skipped) == 3
    forced = _run(toy_registry, toy_root, tmp_path, ["toy-walk"], force=True)
    assert len(forced.outcomes) == 3
    manifest = json.loads((tmp_path / "toy" / "toy-walk" / "run.json").read_text())
    assert len(manifest["runs"]) == 3


def test_other_parameters_into_the_same_folder_are_refused(toy_registry: Registry,
                                                           toy_root: Path, tmp_path: Path) -> None:
    _run(toy_registry, toy_root, tmp_path, ["toy-walk"])
    with pytest.raises(RunError, match="other parameters \\(step\\)"):
        _run(toy_registry, toy_root, tmp_path, ["toy-walk"], overrides={"toy-walk": {"step": "3"}})


@pytest.mark.parametrize("params", [[1, 2], "step=3", None])
def test_a_run_json_whose_params_is_not_an_object_is_one_line(toy_registry: Registry,
                                                              toy_root: Path, tmp_path: Path,
                                                              params: object) -> None:
    from stt_bench.results.store import ResultFileError

    _run(toy_registry, toy_root, tmp_path, ["toy-static"])
    path = tmp_path / "toy" / "toy-static" / "run.json"
    doc = json.loads(path.read_text())
    path.write_text(json.dumps({**doc, "params": params}))
    kind = {list: "array", str: "string", type(None): "null"}[type(params)]
    with pytest.raises(RunError) as err:
        _run(toy_registry, toy_root, tmp_path, ["toy-static"])
    assert str(err.value).startswith(f'{path}: "params" is a JSON {kind}, expected an object')
    assert "\n" not in str(err.value)
    # --force re-runs regardless; a "runs" history that is not a list is one line too
    path.write_text(json.dumps({**doc, "params": params, "runs": "lost"}))
    with pytest.raises(ResultFileError, match=r'run.json: expected a JSON object whose "runs" '
                                              r"is a list"):
        _run(toy_registry, toy_root, tmp_path, ["toy-static"], force=True)
    path.write_text(json.dumps({**doc, "params": params}))
    assert not _run(toy_registry, toy_root, tmp_path, ["toy-static"], force=True).failed


def test_manifest_records_the_run(toy_registry: Registry, toy_root: Path, tmp_path: Path) -> None:
    _run(toy_registry, toy_root, tmp_path, ["toy-sleep"], seed=7,
         overrides={"toy-sleep": {"delay": "0.001"}})
    m = json.loads((tmp_path / "toy" / "toy-sleep" / "run.json").read_text())
    assert m["params"] == {"delay": 0.001, "scale": 1}
    assert m["seed"] == 7 and m["status"] == "finished"
    assert m["environment"]["python"] and m["environment"]["numpy"] and m["environment"]["cpu"]
    assert m["environment"]["opencv"] and "opencv" in m["environment"]["threads"]
    assert isinstance(m["environment"]["cpu_flags"], list)
    assert m["started"] <= m["ended"]
    assert m["tracker_source"] == str(TOY_PLUGIN)


def test_cpu_vector_flags_pick_the_kernel_flags_in_a_fixed_order() -> None:
    info = ("processor\t: 0\nmodel name\t: AMD EPYC\n"
            "flags\t\t: fpu sse avx512_bf16 avx2 fma avx512f sha_ni avx512_vnni\n")
    assert cpu_vector_flags(info) == ["avx2", "fma", "avx512f", "avx512_vnni", "avx512_bf16"]
    assert cpu_vector_flags("Features\t: fp asimd\n") == []  # an ARM CPU: none of them
    assert cpu_vector_flags("") == []


def test_seeds_depend_on_names_only() -> None:
    assert job_seed(0, "b") == job_seed(0, "b")
    assert job_seed(0, "b") != job_seed(1, "b")
    assert job_seed(0, "b") != job_seed(0, "c")


def test_same_tracker_under_two_names_gives_the_same_boxes(toy_registry: Registry, toy_root: Path,
                                                           tmp_path: Path) -> None:
    """Common random numbers: every tracker meets a sequence with the same seed."""
    _run(toy_registry, toy_root, tmp_path, ["toy-walk", "toy-walk-twin"])
    boxes = [f for f in sorted((tmp_path / "toy" / "toy-walk").glob("toy*.txt"))
             if not f.name.endswith("_time.txt")]
    assert boxes
    for f in boxes:
        assert f.read_bytes() == (tmp_path / "toy" / "toy-walk-twin" / f.name).read_bytes()


@pytest.mark.slow
def test_jobs_2_equals_jobs_1(toy_registry: Registry, toy_root: Path, tmp_path: Path) -> None:
    _run(toy_registry, toy_root, tmp_path / "one", ["toy-walk", "toy-static"], jobs=1)
    _run(toy_registry, toy_root, tmp_path / "two", ["toy-walk", "toy-static"], jobs=2)
    one, two = _box_files(tmp_path / "one"), _box_files(tmp_path / "two")
    assert one == two and len(one) == 6
    m = json.loads((tmp_path / "two" / "toy" / "toy-walk" / "run.json").read_text())
    assert m["jobs"] == 2 and m["threads_per_job"] == max(1, (os.cpu_count() or 1) // 2)


@pytest.mark.slow
def test_kill_9_then_rerun_gives_the_same_files(toy_registry: Registry, toy_root: Path,
                                                tmp_path: Path) -> None:
    toy_registry.load_dataset("toy", toy_root)  # generate the frames before timing anything
    args = ["run", "--trackers", "toy-walk", "--set", "toy-walk.delay=0.03", "--dataset", "toy",
            "--root", str(toy_root), "--plugin", str(TOY_PLUGIN), "--quiet"]
    clean = run_cli(*args, "--results", str(tmp_path / "clean"))
    assert clean.returncode == 0, clean.stderr

    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "stt_bench", *args, "--results", str(killed)],
                            cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    first = killed / "toy" / "toy-walk" / "toy00.txt"
    deadline = time.monotonic() + 60
    while not first.exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.15)  # well inside the second sequence (12 frames x 30 ms)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert first.exists() and not (killed / "toy" / "toy-walk" / "toy02.txt").exists()
    resumed = run_cli(*args, "--results", str(killed))
    assert resumed.returncode == 0, resumed.stderr
    assert _box_files(killed) == _box_files(tmp_path / "clean")
    assert not list(killed.rglob("*.tmp"))


def test_unavailable_tracker_is_reported_and_never_started(toy_registry: Registry,
                                                           toy_root: Path, tmp_path: Path) -> None:
    with pytest.warns(RuntimeWarning, match="toy-model is unavailable"):
        summary = _run(toy_registry, toy_root, tmp_path / "a", ["toy-model", "toy-static"])
    assert summary.unavailable == {"toy-model": "needs --set toy-model.model=PATH"}
    assert {o.tracker for o in summary.outcomes} == {"toy-static"} and not summary.failed
    assert not (tmp_path / "a" / "toy" / "toy-model").exists()  # nothing written for it
    with pytest.raises(TrackerUnavailable, match="toy-model.*needs"):
        toy_registry.make_tracker("toy-model")
    model = tmp_path / "model.bin"
    model.write_bytes(b"x")
    summary = _run(toy_registry, toy_root, tmp_path / "b", ["toy-model"],
                   overrides={"toy-model": {"model": str(model)}})
    assert not summary.unavailable and summary.outcomes and not summary.failed


@pytest.mark.slow
def test_unavailable_tracker_on_the_command_line(toy_root: Path, tmp_path: Path) -> None:
    common = ("--dataset", "toy", "--root", str(toy_root), "--plugin", str(TOY_PLUGIN),
              "--results", str(tmp_path), "--quiet")
    proc = run_cli("run", "--trackers", "toy-model,toy-static", *common)
    assert proc.returncode == 1, proc.stderr  # asked for, not run: not a silent success
    assert "toy-model was not run (unavailable): needs --set toy-model.model=PATH" in proc.stderr
    assert "| toy-static |" in proc.stdout and "Traceback" not in proc.stderr
    proc = run_cli("run", "--trackers", "toy-model", *common)
    assert proc.returncode == 2 and "no tracker could run" in proc.stderr
    listing = run_cli("list", "trackers", "--plugin", str(TOY_PLUGIN))
    assert "[unavailable: needs --set toy-model.model=PATH]" in listing.stdout


def test_a_run_leaves_the_callers_thread_settings_alone(toy_registry: Registry, toy_root: Path,
                                                        tmp_path: Path) -> None:
    import cv2
    import torch

    before = (cv2.getNumThreads(), torch.get_num_threads())
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    try:
        _run(toy_registry, toy_root, tmp_path, ["toy-static"], threads=2)
        assert (cv2.getNumThreads(), torch.get_num_threads()) == (1, 1)
    finally:
        cv2.setNumThreads(before[0])
        torch.set_num_threads(before[1])


def test_importing_and_reporting_never_switch_the_matplotlib_backend(tmp_path: Path) -> None:
    code = ("import sys, matplotlib; matplotlib.use('svg'); import stt_bench, stt_bench.reports,"
            " stt_bench.reports.plots, stt_bench.reports.qualitative;"
            " assert matplotlib.get_backend() == 'svg', matplotlib.get_backend();"
            " assert 'matplotlib.pyplot' not in sys.modules; print('ok')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and "ok" in proc.stdout, proc.stderr
