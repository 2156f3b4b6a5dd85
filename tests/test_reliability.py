"""What a user sees when things go wrong: one clear line, the frame, the honest status."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stt_bench.datasets.base import Dataset, DatasetError, Sequence
from stt_bench.execution.loop import as_box
from stt_bench.registry import Registry, RegistryError
from stt_bench.results.timing import fps_summary
from tests.conftest import TOY_PLUGIN, run_cli


def _cli(toy_root: Path, results: Path, *args: str) -> object:
    return run_cli("run", "--dataset", "toy", "--root", str(toy_root), "--results",
                   str(results), "--plugin", str(TOY_PLUGIN), *args)


@pytest.mark.slow
def test_a_crash_names_its_frame_and_run_json_says_what_happened(toy_root: Path,
                                                                 tmp_path: Path) -> None:
    proc = _cli(toy_root, tmp_path, "--trackers", "toy-raise,toy-static")
    assert proc.returncode == 1
    # the console line names the sequence, the frame and the reason, without a traceback
    assert ("toy-raise failed on toy01: on frame 5: RuntimeError: deliberate failure"
            in proc.stderr) and "Traceback" not in proc.stderr
    # the NaN box toy-raise returns on frame 3 of each sequence is in the report, not only
    # in the run summary
    assert "toy-raise: 2 of 24 boxes invalid (NaN or w/h <= 0)" in proc.stdout
    # not a terminal: plain progress lines, one per finished run
    assert "[1/6] toy-raise toy00:" in proc.stderr and "FPS" in proc.stderr
    status = json.loads((tmp_path / "toy" / "toy-raise" / "run.json").read_text())["status"]
    assert status == "finished with failures"
    ok = json.loads((tmp_path / "toy" / "toy-static" / "run.json").read_text())["status"]
    assert ok == "finished"
    # a rerun that skips everything still shows the stored speed, not nan
    again = _cli(toy_root, tmp_path, "--trackers", "toy-static", "--quiet")
    row = next(ln for ln in again.stdout.splitlines() if ln.startswith("| toy-static |"))
    assert "nan" not in row.split("|")[6]


def test_a_tracker_returning_a_string_gets_the_contract_message() -> None:
    with pytest.raises(TypeError, match=r"update\(\) on frame 7 returned 'lost'; expected a box"):
        as_box("lost", 6)
    with pytest.raises(TypeError, match="frame 3 returned"):
        as_box((1.0, 2.0, 3.0), 2)


def test_one_stall_shows_in_the_maximum_latency() -> None:
    times = np.r_[0.5, np.full(999, 0.01), 30.0]
    s = fps_summary(times)
    assert s["latency_p99_ms"] == pytest.approx(10.0) and s["latency_max_ms"] == 30000.0


def test_a_missing_plugin_file_is_an_error_not_a_warning(tmp_path: Path) -> None:
    with pytest.raises(RegistryError, match="no such file or module"):
        Registry([str(tmp_path / "nope.py")], entry_point_plugins=False, env=False)
    proc = run_cli("list", "trackers", "--plugin", str(tmp_path / "nope.py"))
    assert proc.returncode == 2 and "--plugin" in proc.stderr and "Traceback" not in proc.stderr


def test_a_misspelt_sequence_lists_the_real_ones() -> None:
    ds = Dataset("d", [Sequence(n, [], np.ones((2, 4))) for n in ("Crossing", "Couple")])
    with pytest.raises(DatasetError, match="no sequence 'Crosing'; did you mean Crossing.*"
                                           "its sequences: Crossing, Couple"):
        ds.select(["Crosing"])


@pytest.mark.slow
def test_report_warns_when_fps_came_from_concurrent_jobs(toy_root: Path, tmp_path: Path) -> None:
    proc = _cli(toy_root, tmp_path, "--trackers", "toy-static", "--jobs", "2", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "toy-static: its FPS comes from up to 2 jobs that ran at once" in proc.stderr
    proc = _cli(toy_root, tmp_path / "b", "--trackers", "toy-static", "--jobs", "2",
                "--timing", "serial")
    assert proc.returncode == 2 and "--timing serial on this machine is --jobs 1" in proc.stderr


@pytest.mark.slow
def test_help_and_report_never_import_torch_or_the_runner(toy_root: Path, tmp_path: Path) -> None:
    import subprocess
    import sys

    _cli(toy_root, tmp_path, "--trackers", "toy-static", "--quiet")
    code = ("import sys; from stt_bench.cli.app import main\n"
            "for argv in (['--help'], ['report', '--dataset', 'toy', '--root', sys.argv[1],"
            " '--results', sys.argv[2], '--plugin', sys.argv[3]]):\n"
            "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
            "print(sorted(m for m in ('torch', 'stt_bench.execution.runner',"
            " 'stt_bench.execution.executors.dask', 'dask', 'matplotlib.pyplot')"
            " if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code, str(toy_root), str(tmp_path),
                           str(TOY_PLUGIN)], capture_output=True, text=True, timeout=120)
    # nor the runner, Dask or pyplot: a report reads files and prints a table
    assert proc.stdout.strip().splitlines()[-1] == "[]", proc.stdout + proc.stderr


@pytest.mark.slow
@pytest.mark.parametrize(("how", "jobs"), [("hang", 1), ("exit", 1), ("hang", 2)])
def test_a_hung_or_dying_tracker_is_killed_and_the_run_goes_on(toy_root: Path, tmp_path: Path,
                                                               how: str, jobs: int) -> None:
    proc = _cli(toy_root, tmp_path, "--trackers", "toy-hang,toy-static", "--set",
                f"toy-hang.how={how}", "--timeout-frame", "3", "--jobs", str(jobs), "--quiet")
    assert proc.returncode == 1, proc.stderr
    expected = ("hung on frame 5: no answer for 3 s (--timeout-frame)" if how == "hang"
                else "the tracker's process died on frame 5 (exit code 3)")
    assert f"toy-hang failed on toy01: {expected}" in proc.stderr
    error = tmp_path / "toy" / "toy-hang" / "toy01.error.txt"
    assert expected in error.read_text() and not (error.parent / "toy01.txt").exists()
    for seq in ("toy00", "toy02"):  # before and after the killed job: a fresh child ran them
        assert (tmp_path / "toy" / "toy-hang" / f"{seq}.txt").is_file()
        assert (tmp_path / "toy" / "toy-static" / f"{seq}.txt").is_file()
    manifest = json.loads((tmp_path / "toy" / "toy-hang" / "run.json").read_text())
    assert manifest["timeouts"] == {"frame_s": 3.0, "sequence_s": None}
    assert manifest["status"] == "finished with failures"
    assert manifest["executor"] == {"name": "watched", "workers": jobs,
                                    "concurrent_per_host": jobs}


@pytest.mark.slow
def test_a_run_over_the_sequence_timeout_is_killed(toy_registry: Registry, toy_root: Path,
                                                   tmp_path: Path) -> None:
    from stt_bench.datasets.base import Dataset
    from stt_bench.execution.runner import run_benchmark

    seq = toy_registry.load_dataset("toy", toy_root)["toy00"]  # 12 frames x 0.5 s: 6 s
    with pytest.warns(RuntimeWarning, match=r"toy-sleep failed on toy00: timed out: the run "
                                            r"took over 2 s \(--timeout-seq\), at frame \d+"):
        summary = run_benchmark(toy_registry, Dataset("toy", [seq]), ["toy-sleep"], tmp_path,
                                overrides={"toy-sleep": {"delay": "0.5"}}, progress=False,
                                plugins=[str(TOY_PLUGIN)], timeout_seq=2)
    assert [o.sequence for o in summary.failed] == ["toy00"]
    assert not (tmp_path / "toy" / "toy-sleep" / "toy00.txt").exists()


@pytest.mark.slow
def test_a_leaking_tracker_is_killed_at_the_memory_limit(toy_root: Path, tmp_path: Path) -> None:
    import re

    # 40 MiB more per frame on toy01: over 500 MiB within its 12 frames from any start-up
    # size between 60 and 460 MiB (numpy, OpenCV and torch imported: about 260 here)
    proc = _cli(toy_root, tmp_path, "--trackers", "toy-leak", "--set", "toy-leak.mib=40",
                "--memory-limit", "500", "--jobs", "2", "--quiet")
    assert proc.returncode == 1, proc.stderr
    found = re.search(r"toy-leak failed on toy01: used more than 500 MiB on frame (\d+) "
                      r"\(--memory-limit\) \(traceback", proc.stderr)
    assert found and 2 <= int(found[1]) <= 12, proc.stderr
    folder = tmp_path / "toy" / "toy-leak"
    assert found[0].split(": ", 1)[1].split(" (traceback")[0] in (
        folder / "toy01.error.txt").read_text()
    assert (folder / "toy00.txt").is_file() and (folder / "toy02.txt").is_file()
    manifest = json.loads((folder / "run.json").read_text())
    assert manifest["memory_limit_mib"] == 500 and "used more than" in manifest["failed"]["toy01"]


@pytest.mark.slow
def test_the_default_memory_limit_is_written_down(toy_root: Path, tmp_path: Path) -> None:
    from stt_bench.execution.executors.watchdog import default_memory_limit

    proc = _cli(toy_root, tmp_path, "--trackers", "toy-static", "--quiet")
    assert proc.returncode == 0, proc.stderr
    manifest = json.loads((tmp_path / "toy" / "toy-static" / "run.json").read_text())
    assert manifest["memory_limit_mib"] == default_memory_limit() > 0
    assert manifest["timeouts"] == {"frame_s": 300.0, "sequence_s": None}


@pytest.mark.slow
def test_a_second_run_into_the_same_folder_is_refused(toy_root: Path, tmp_path: Path) -> None:
    from stt_bench.results.store import RunLock

    with RunLock(tmp_path / "toy"):
        proc = _cli(toy_root, tmp_path, "--trackers", "toy-static", "--quiet")
    assert proc.returncode == 2
    assert "another stt-bench run (pid" in proc.stderr and "is writing here" in proc.stderr
    assert not list((tmp_path / "toy").glob("toy-static/*.txt"))  # nothing interleaved
    assert _cli(toy_root, tmp_path, "--trackers", "toy-static", "--quiet").returncode == 0


def test_a_full_disk_loses_no_completed_result_and_names_the_file(
        toy_registry: Registry, toy_root: Path, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    import errno
    import os

    import stt_bench.results.store as results
    from stt_bench.execution.runner import run_benchmark
    from stt_bench.results.store import ResultFileError

    real_fsync, calls = os.fsync, [0]

    def fsync(fd: int) -> None:
        calls[0] += 1
        if calls[0] > 4:  # the disk fills up part way through the run (after 1.5 jobs)
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(results.os, "fsync", fsync)
    with pytest.raises(ResultFileError, match=r"toy0\d(_time)?\.txt: could not be written "
                                              r"\(No space left on device\); the files"):
        run_benchmark(toy_registry, toy_registry.load_dataset("toy", toy_root), ["toy-walk"],
                      tmp_path, progress=False, plugins=[str(TOY_PLUGIN)])
    monkeypatch.undo()
    done = sorted(p.name for p in (tmp_path / "toy" / "toy-walk").glob("toy0?.txt"))
    assert done and not list(tmp_path.rglob("*.tmp"))
    for name in done:  # every result that is there is whole
        assert len((tmp_path / "toy" / "toy-walk" / name).read_text().splitlines()) == 12


def test_bad_frames_have_defined_outcomes(tmp_path: Path) -> None:
    import cv2

    from stt_bench.execution.loop import FramePrefetcher, preload_frames
    from stt_bench.media.images import read_rgb

    img = (np.arange(40 * 60 * 3) % 251).astype(np.uint8).reshape(40, 60, 3)
    good = tmp_path / "good.jpg"
    cv2.imwrite(str(good), img)
    cut = tmp_path / "cut.jpg"
    cut.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2])
    with pytest.raises(DatasetError, match="cut.jpg: truncated JPEG"):
        read_rgb(cut)
    with pytest.raises(DatasetError, match="missing.png: cannot read image"):
        read_rgb(tmp_path / "missing.png")
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    with pytest.raises(DatasetError, match="junk.png: cannot decode image"):
        read_rgb(tmp_path / "junk.png")
    grey = tmp_path / "grey.png"
    cv2.imwrite(str(grey), img[:, :, 0])
    deep = tmp_path / "deep.png"
    cv2.imwrite(str(deep), img.astype(np.uint16) * 257)
    for path in (grey, deep):  # converted to the trackers' 8-bit RGB
        out = read_rgb(path)
        assert out.shape == (40, 60, 3) and out.dtype == np.uint8
    # a frame of another size in the middle of a sequence stops the job, naming it
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), img[:20, :30])
    seq = Sequence("s", [good, good, small, good], np.ones((4, 4)))
    with pytest.raises(DatasetError, match="small.png: frame 3 of 's' is 30x20, the "
                                           "sequence's frames before it are 60x40"):
        list(FramePrefetcher(seq))
    with pytest.raises(DatasetError, match="small.png: frame 3 of 's' is 30x20"):
        preload_frames(seq, 2 ** 20)  # the realtime experiment's up-front decoding
    assert preload_frames(seq, 3 * img.nbytes) is None  # over its budget: nothing decoded


@pytest.mark.slow
def test_report_on_another_datasets_results_suggests_it(toy_root: Path, tmp_path: Path) -> None:
    _cli(toy_root, tmp_path, "--trackers", "toy-static", "--quiet")
    proc = run_cli("report", "--results", str(tmp_path))  # default dataset: stt-synth
    assert proc.returncode == 1
    assert "results of toy are there: pass --dataset toy (and --root)" in proc.stderr


def test_a_tracker_returning_inf_boxes_still_reads_back(tmp_path: Path) -> None:
    from stt_bench.results.parser import read_boxes
    from stt_bench.results.store import format_boxes

    path = tmp_path / "s.txt"
    path.write_text(format_boxes(np.array([[1.0, 2.0, 3.0, 4.0], [np.inf, 2.0, -np.inf, 4.0]])))
    boxes = read_boxes(path)  # the reader refuses inf in a file: ours never holds one
    assert boxes[0].tolist() == [1, 2, 3, 4] and np.isnan(boxes[1, [0, 2]]).all()
