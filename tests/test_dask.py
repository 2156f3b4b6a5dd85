"""The Dask executor on a real LocalCluster of processes: same files as a local run, a worker
killed mid-job, the scheduler lost, a plugin only the client can import, serial timing."""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from stt_bench.datasets.base import Dataset, Sequence  # noqa: E402
from stt_bench.execution.executors.dask import (  # noqa: E402
    LOCAL_CLUSTER_CONFIG,
    DaskExecutor,
    DaskNotInstalled,
    SchedulerLost,
    WorkerDataError,
    WorkerPluginError,
)
from stt_bench.execution.runner import RunSummary, run_benchmark  # noqa: E402
from stt_bench.registry import Registry  # noqa: E402
from tests.conftest import REPO, TOY_PLUGIN  # noqa: E402

PLUGINS = [str(TOY_PLUGIN)]
SLOW_WALK = {"toy-walk": {"delay": "0.1"}}  # 12 frames: 1.2 s a job; boxes as with no delay


def _run(reg: Registry, root: Path, results: Path, trackers: list[str],
         **kwargs: object) -> RunSummary:
    return run_benchmark(reg, reg.load_dataset("toy", root), trackers, results, progress=False,
                         plugins=PLUGINS, **kwargs)


def _box_files(results: Path) -> dict[str, bytes]:
    return {str(p.relative_to(results)): p.read_bytes()
            for p in sorted(results.rglob("*.txt")) if not p.name.endswith("_time.txt")}


@contextlib.contextmanager
def _local_cluster() -> Iterator[object]:
    """Two worker processes of one thread each."""
    import dask

    # as DaskExecutor's own LocalCluster (the nanny's default environment would also leak
    # into this process's os.environ, and so into later tests' subprocesses)
    with dask.config.set(LOCAL_CLUSTER_CONFIG), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=None, silence_logs=logging.ERROR) as c:
        yield c


@pytest.fixture(scope="module")
def cluster() -> Iterator[object]:
    """The cluster the tests of this file share."""
    with _local_cluster() as c:
        yield c


@pytest.fixture
def lone_cluster() -> Iterator[object]:
    """A cluster of its own, for a test that kills both workers: whether and when the nannies
    bring them back is Dask's business, and the shared cluster's other tests need not wait
    on it."""
    with _local_cluster() as c:
        yield c


@pytest.fixture(scope="module")
def local(toy_registry: Registry, toy_root: Path,
          tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    """The reference: toy-walk and toy-static run in this process."""
    results = tmp_path_factory.mktemp("local")
    _run(toy_registry, toy_root, results, ["toy-walk", "toy-static"])
    files = _box_files(results)
    assert len(files) == 6
    return files


def _walk_only(files: dict[str, bytes]) -> dict[str, bytes]:
    return {k: v for k, v in files.items() if "toy-walk" in k}


def test_without_dask_one_clear_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` fails
    with pytest.raises(DaskNotInstalled, match=r"pip install stt-bench\[dask\]"):
        DaskExecutor()


@pytest.mark.slow
def test_own_local_cluster_gives_the_local_files(toy_registry: Registry, toy_root: Path,
                                                 tmp_path: Path,
                                                 local: dict[str, bytes]) -> None:
    with DaskExecutor(plugins=PLUGINS, workers=2, threads=1) as ex:
        assert ex.workers == 2 and ex.concurrent_per_host == 2 and ex.threads == 1
        summary = _run(toy_registry, toy_root, tmp_path, ["toy-walk", "toy-static"],
                       executor=ex)
        cluster = ex._cluster
    assert cluster.status.name == "closed"  # close() shut down the LocalCluster it started
    assert len(summary.outcomes) == 6 and not summary.failed
    assert _box_files(tmp_path) == local
    assert not list(tmp_path.rglob("*.tmp"))
    m = json.loads((tmp_path / "toy" / "toy-walk" / "run.json").read_text())
    assert m["executor"] == {"name": "dask", "workers": 2, "concurrent_per_host": 2}
    for info in m["workers"].values():
        assert info["address"].startswith("tcp://") and info["pid"] != os.getpid()
        assert info["threads"] == 1 and info["concurrent_per_host"] == 2 and info["host"]


@pytest.mark.slow
def test_worker_killed_mid_job_is_retried(toy_registry: Registry, toy_root: Path,
                                          tmp_path: Path, cluster: object,
                                          local: dict[str, bytes]) -> None:
    spy = distributed.Client(cluster, set_as_default=False)
    pids = spy.run(os.getpid)
    victim: dict[str, object] = {}

    def kill_a_busy_worker() -> None:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not victim:
            busy = [a for a, keys in spy.processing().items()
                    if any(str(k).startswith("stt-bench-") for k in keys)]
            if busy:
                time.sleep(0.4)  # inside the 1.2 s job
                still = spy.processing().get(busy[0], ())
                if still:
                    victim.update(address=busy[0], keys=list(still))
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    return
            time.sleep(0.02)

    killer = threading.Thread(target=kill_a_busy_worker)
    try:
        with DaskExecutor(cluster.scheduler_address, plugins=PLUGINS) as ex:
            killer.start()
            summary = _run(toy_registry, toy_root, tmp_path, ["toy-walk"], overrides=SLOW_WALK,
                           executor=ex)
        killer.join()
        assert victim, "no job was seen running"
        assert len(summary.outcomes) == 3 and not summary.failed
        # the killed worker finished nothing: its job was run again by another worker
        assert all(o.worker["address"] != victim["address"] for o in summary.outcomes)
        assert _box_files(tmp_path) == _walk_only(local)
        assert not list(tmp_path.rglob("*.tmp"))
    finally:
        spy.wait_for_workers(2, timeout=60)  # the nanny restarts it for the next tests
        spy.close()


@pytest.mark.slow
def test_scheduler_lost_then_rerun_resumes(toy_registry: Registry, toy_root: Path,
                                           tmp_path: Path, cluster: object,
                                           local: dict[str, bytes],
                                           capfd: pytest.CaptureFixture[str]) -> None:
    toy_registry.load_dataset("toy", toy_root)
    file = tmp_path / "scheduler.json"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": REPO}
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                              "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                              str(file)], **quiet)
    worker = None
    results = tmp_path / "results"
    try:
        deadline = time.monotonic() + 30
        while not file.is_file() and time.monotonic() < deadline:
            time.sleep(0.05)
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker",
                                   "--scheduler-file", str(file), "--nthreads", "1",
                                   "--no-dashboard"], **quiet)
        address = json.loads(file.read_text())["address"]
        first = results / "toy" / "toy-walk" / "toy00.txt"

        def kill_scheduler() -> None:
            end = time.monotonic() + 60
            while not first.exists() and time.monotonic() < end:
                time.sleep(0.01)
            sched.send_signal(signal.SIGKILL)  # while toy01 runs

        ex = DaskExecutor(address, plugins=PLUGINS)
        try:
            ex.client.wait_for_workers(1, timeout=30)
            threading.Thread(target=kill_scheduler, daemon=True).start()
            # (a plain `dask worker` keeps Dask's nanny environment: the executor says so)
            with pytest.warns(RuntimeWarning, match="does not time like this machine"), \
                    pytest.raises(SchedulerLost) as lost:
                _run(toy_registry, toy_root, results, ["toy-walk"], overrides=SLOW_WALK,
                     executor=ex)
        finally:
            ex.close()
    finally:
        for proc in (sched, worker):
            if proc is not None:
                proc.kill()
                proc.wait()
    message = str(lost.value)
    assert "\n" not in message and "lost the Dask scheduler" in message
    assert "run the same command again" in message
    assert "Traceback" not in capfd.readouterr().err
    assert first.exists() and not (results / "toy" / "toy-walk" / "toy02.txt").exists()
    assert not list(results.rglob("*.tmp"))
    with DaskExecutor(cluster.scheduler_address, plugins=PLUGINS) as ex:
        again = _run(toy_registry, toy_root, results, ["toy-walk"], overrides=SLOW_WALK,
                     executor=ex)
    assert ("toy-walk", "toy00") in again.skipped and not again.failed
    assert len(again.outcomes) + len(again.skipped) == 3
    assert _box_files(results) == _walk_only(local)


def test_unreachable_scheduler_is_one_line(unused_port: int) -> None:
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}), \
            pytest.raises(SchedulerLost, match="cannot reach the Dask scheduler") as err:
        DaskExecutor(f"tcp://127.0.0.1:{unused_port}")
    assert "\n" not in str(err.value)


@pytest.fixture
def unused_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


CLIENT_ONLY_PLUGIN = '''
import os

if os.environ.get("STT_BENCH_TEST_CLIENT_PID") != str(os.getpid()):
    raise ImportError("the licence server answers the client's process only")

import stt_bench
from stt_bench import TrackerSpec, Tracker


class Here(Tracker):
    """Returns the first box forever."""

    name = "client-only"

    def init(self, image, box):
        self.box = box

    def update(self, image):
        return self.box


@stt_bench.hookimpl
def stt_bench_trackers():
    return [TrackerSpec.from_class(Here)]
'''


@pytest.mark.parametrize("kind", ["file", "module"])
def test_plugin_only_the_client_can_import(toy_root: Path, tmp_path: Path, cluster: object,
                                           monkeypatch: pytest.MonkeyPatch, kind: str) -> None:
    """A file that fails to import on workers; a module installed on the client only."""
    plugin = tmp_path / "stt_test_client_only.py"
    plugin.write_text(CLIENT_ONLY_PLUGIN)
    monkeypatch.setenv("STT_BENCH_TEST_CLIENT_PID", str(os.getpid()))
    if kind == "module":
        monkeypatch.syspath_prepend(str(tmp_path))  # here only: the workers are running
        monkeypatch.delitem(sys.modules, plugin.stem, raising=False)
    ref = str(plugin) if kind == "file" else plugin.stem
    reg = Registry([*PLUGINS, ref], entry_point_plugins=False, env=False)
    assert "client-only" in reg.trackers() and not reg.problems
    results = tmp_path / "results"
    with DaskExecutor(cluster.scheduler_address, plugins=[*PLUGINS, ref]) as ex, \
            pytest.raises(WorkerPluginError) as err:
        run_benchmark(reg, reg.load_dataset("toy", toy_root), ["client-only"], results,
                      progress=False, executor=ex)
    message = str(err.value)
    assert "\n" not in message
    assert f"plugin {ref} loads here but not on dask worker tcp://" in message
    assert ("licence server" if kind == "file" else "no such module here") in message
    assert not list(results.rglob("client-only/*.txt"))


CRASHING_PLUGIN = '''
import os
import signal

import stt_bench
from stt_bench import TrackerSpec, Tracker


class Crash(Tracker):
    """Takes its worker process down (not the client's): a segfault, say."""

    name = "crash"

    def init(self, image, box):
        self.box = box

    def update(self, image):
        if os.environ.get("STT_BENCH_TEST_CLIENT_PID") != str(os.getpid()):
            os.kill(os.getpid(), signal.SIGKILL)
        return self.box


@stt_bench.hookimpl
def stt_bench_trackers():
    return [TrackerSpec.from_class(Crash)]
'''


def test_a_job_that_kills_every_worker_is_a_failed_run(toy_registry: Registry, toy_root: Path,
                                                        tmp_path: Path, lone_cluster: object,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    cluster = lone_cluster
    plugin = tmp_path / "crashing.py"
    plugin.write_text(CRASHING_PLUGIN)
    monkeypatch.setenv("STT_BENCH_TEST_CLIENT_PID", str(os.getpid()))
    # the scheduler gives up on a job after it killed 2 workers (default: 4)
    monkeypatch.setattr(cluster.scheduler, "allowed_failures", 1)
    reg = Registry([*PLUGINS, str(plugin)], entry_point_plugins=False, env=False)
    seq = reg.load_dataset("toy", toy_root)["toy00"]
    results = tmp_path / "results"
    with DaskExecutor(cluster.scheduler_address, plugins=[*PLUGINS, str(plugin)]) as ex, \
            pytest.warns(RuntimeWarning, match="crash failed on toy00: KilledWorker"):
        summary = run_benchmark(reg, Dataset("toy", [seq]), ["toy-static", "crash"],
                                results, progress=False, executor=ex)
    assert [o.tracker for o in summary.failed] == ["crash"]
    assert (results / "toy" / "toy-static" / "toy00.txt").is_file()
    assert "killed its Dask worker" in (results / "toy" / "crash" / "toy00.error.txt").read_text()
    assert not (results / "toy" / "crash" / "toy00.txt").exists()


def test_frames_missing_on_the_workers(toy_registry: Registry, toy_root: Path, tmp_path: Path,
                                       cluster: object) -> None:
    seq = toy_registry.load_dataset("toy", toy_root)["toy00"]
    gone = Sequence("gone", [tmp_path / "elsewhere" / f.name for f in seq.frames],
                    seq.ground_truth)
    with DaskExecutor(cluster.scheduler_address, plugins=PLUGINS) as ex, \
            pytest.raises(WorkerDataError, match="same path on every worker"):
        run_benchmark(toy_registry, Dataset("toy", [gone]), ["toy-static"], tmp_path,
                      progress=False, executor=ex)


@pytest.mark.slow
def test_serial_timing_never_overlaps_on_a_host(toy_registry: Registry, toy_root: Path,
                                                tmp_path: Path, cluster: object) -> None:
    with DaskExecutor(cluster.scheduler_address, plugins=PLUGINS, timing="serial") as ex:
        assert ex.concurrent_per_host == 1
        summary = _run(toy_registry, toy_root, tmp_path, ["toy-sleep", "toy-walk"],
                       overrides={"toy-sleep": {"delay": "0.02"}, "toy-walk": {"delay": "0.02"}},
                       executor=ex)
    assert len(summary.outcomes) == 6 and not summary.failed
    spans = sorted((o.worker["started"], o.worker["ended"], o.worker["host"])
                   for o in summary.outcomes)
    assert len({host for *_, host in spans}) == 1
    for (_, end, _), (start, _, _) in zip(spans, spans[1:], strict=False):
        assert start >= end, spans
    assert all(o.worker["concurrent_per_host"] == 1 for o in summary.outcomes)
    m = json.loads((tmp_path / "toy" / "toy-sleep" / "run.json").read_text())
    assert m["executor"]["concurrent_per_host"] == 1


@pytest.mark.slow
def test_a_hung_tracker_is_killed_on_its_worker_and_the_run_goes_on(
        toy_registry: Registry, toy_root: Path, tmp_path: Path, cluster: object) -> None:
    with distributed.Client(cluster, set_as_default=False) as spy:
        workers = set(spy.run(os.getpid).values())
    with DaskExecutor(cluster.scheduler_address, plugins=PLUGINS, timeout_frame=3,
                      memory_limit="auto") as ex, \
            pytest.warns(RuntimeWarning, match=r"toy-hang failed on toy01: hung on frame 5: "
                                               r"no answer for 3 s \(--timeout-frame\)"):
        summary = _run(toy_registry, toy_root, tmp_path, ["toy-hang", "toy-static"],
                       executor=ex)
    assert [(o.tracker, o.sequence) for o in summary.failed] == [("toy-hang", "toy01")]
    assert len(summary.outcomes) == 6
    folder = tmp_path / "toy" / "toy-hang"
    assert "hung on frame 5" in (folder / "toy01.error.txt").read_text()
    assert (folder / "toy00.txt").is_file() and (folder / "toy02.txt").is_file()
    # the jobs ran in the workers' children; the workers themselves lived on
    assert all(o.worker["pid"] not in workers for o in summary.outcomes)
    with distributed.Client(cluster, set_as_default=False) as spy:
        assert set(spy.run(os.getpid).values()) == workers
    m = json.loads((folder / "run.json").read_text())
    assert m["timeouts"] == {"frame_s": 3.0, "sequence_s": None}
    # "auto" is each worker's own share of its host's memory
    from stt_bench.execution.executors.watchdog import default_memory_limit

    assert m["memory_limit_mib"] == "auto"
    assert {o.worker["memory_limit_mib"] for o in summary.outcomes} == {default_memory_limit()}
