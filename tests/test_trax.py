"""TraX both ways: our trackers served to TraX clients, external TraX trackers run by ours.

Precision: a TraX rectangle is a C float printed with four decimals, so a box read from the
region alone agrees with the tracker's to 5e-5 plus float32 rounding. Our server also sends the
float64 box as the ``stt.box`` property and our client prefers it, so stt-bench to stt-bench
is compared bit for bit.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

trax = pytest.importorskip("trax")
pytest.importorskip("trax.client")  # the client half is a submodule

from stt_bench.contract.tracker import TrackerUnavailable, build_params  # noqa: E402
from stt_bench.registry import Registry  # noqa: E402
from tests.conftest import REPO  # noqa: E402
from tests.targets import translating_sequence  # noqa: E402
from tests.vot_side import VOT_CLI, needs_vot  # noqa: E402

if importlib.util.find_spec("stt_trax") is None:  # until the entry point is installed
    sys.path.insert(0, str(REPO / "plugins"))

from stt_trax.client import (  # noqa: E402
    TraxError,
    TraxParams,
    TraxTimeout,
    TraxTracker,
    child_environment,
)
from stt_trax.config import TraxConfigError, config_files, load_entries  # noqa: E402

PLUGIN_FILE = REPO / "plugins" / "stt_trax" / "plugin.py"
SERVE = [sys.executable, "-m", "stt_bench.trax.serve"]
N_FRAMES = 12

# A foreign TraX tracker (the shape of a vot-toolkit Python wrapper): path images only; it
# reads frames with cv2.imread (BGR), moves the init box 1 px right per frame, answers with a
# polygon and confidence = mean red / 255; hang=N / crash=N misbehave on frame N.
FOREIGN = textwrap.dedent("""\
    import sys, time
    import cv2, numpy as np, trax

    args = dict(a.split("=", 1) for a in sys.argv[1:])
    hang, crash = int(args.get("hang", 0)), int(args.get("crash", 0))
    server = trax.Server([trax.Region.RECTANGLE], [trax.Image.PATH], ["color"],
                         tracker_name="foreign")
    print("foreign tracker: hello on stdout, outside the protocol", flush=True)
    frame, box = 0, None
    while True:
        request = server.wait()
        if request.type == trax.TraxStatus.QUIT:
            sys.exit(0)
        initialize = request.type == trax.TraxStatus.INITIALIZE
        frame = 1 if initialize else frame + 1
        if frame == hang:
            time.sleep(600)
        if frame == crash:
            print("boom: crashing on purpose", file=sys.stderr, flush=True)
            sys.exit(3)
        bgr = cv2.imread(request.image["color"].path())
        if initialize:
            box = request.objects[0][0].bounds()
        x, y, w, h = box[0] + frame - 1, box[1], box[2], box[3]
        polygon = trax.Polygon.create([(x, y), (x + w, y), (x + w, y + h), (x, y + h)])
        server.status([(polygon, {"confidence": bgr[..., 2].mean() / 255})])
    """)

# A plugin whose trackers misbehave inside the server: 'noisy' prints on stdout (Python and
# the raw file descriptor), 'failing' raises on its second update.
NOISY_PLUGIN = textwrap.dedent("""\
    import os
    import numpy as np
    import stt_bench
    from stt_bench import Tracker, TrackerSpec

    class Noisy(Tracker):
        name = "noisy"
        def init(self, image, box):
            print("noisy: init", flush=True)
            self.box = np.asarray(box, dtype=np.float64) + 0.1
        def update(self, image):
            print("noisy: update")
            os.write(1, b"noisy: raw write on fd 1\\n")
            self.box = self.box + 1.0 / 3.0
            return self.box

    class Failing(Noisy):
        name = "failing"
        def init(self, image, box):
            self.count = 0
            self.box = np.asarray(box, dtype=np.float64)
        def update(self, image):
            self.count += 1
            if self.count == 2:
                raise RuntimeError("failing on purpose")
            return self.box

    @stt_bench.hookimpl
    def stt_bench_trackers():
        return [TrackerSpec.from_class(Noisy), TrackerSpec.from_class(Failing)]
    """)


@pytest.fixture(scope="module")
def sequence() -> tuple[list[np.ndarray], np.ndarray]:
    return translating_sequence(N_FRAMES)


def in_process(name: str, frames: list[np.ndarray], box: np.ndarray, seed: int = 0,
               registry: Registry | None = None) -> tuple[np.ndarray, list[float]]:
    tracker = (registry or Registry(entry_point_plugins=True, env=False)).make_tracker(
        name, seed=seed)
    return run(tracker, frames, box)


def run(tracker, frames: list[np.ndarray], box: np.ndarray) -> tuple[np.ndarray, list[float]]:
    tracker.init(frames[0], box.copy())
    boxes, confidences = [box.copy()], []
    for frame in frames[1:]:
        result = tracker.update(frame)
        if isinstance(result, tuple):
            result, confidence = result
            confidences.append(confidence)
        boxes.append(np.asarray(result, dtype=np.float64))
    return np.asarray(boxes), confidences


@pytest.fixture(scope="module")
def dsst_direct(sequence) -> tuple[np.ndarray, list[float]]:
    frames, gt = sequence
    return in_process("dsst", frames, gt[0], seed=7)


@pytest.fixture()
def no_user_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Keep a developer's ~/.config/stt-bench/trackers.toml out of the tests."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("STT_BENCH_TRAX", raising=False)


def gone(pid: int | None) -> bool:
    assert pid is not None
    for _ in range(50):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def foreign_tracker(tmp_path: Path, *args: str, timeout: float = 20.0) -> TraxTracker:
    script = tmp_path / "foreign.py"
    script.write_text(FOREIGN)
    command = " ".join([sys.executable, str(script), *args])
    return TraxTracker(TraxParams(command=command, timeout=timeout), label="trax-foreign")


# --- the server, driven by vot-trax's own client ------------------------------------------


def test_served_dsst_equals_in_process_dsst(sequence, dsst_direct) -> None:
    frames, gt = sequence
    expected, confidences = dsst_direct
    proc = subprocess.Popen([*SERVE, "--tracker", "dsst"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)
    try:
        client = trax.client.Client(stream=(proc.stdin.fileno(), proc.stdout.fileno()),
                                    log=lambda text: None)
        assert client.tracker_name == "dsst"
        assert {"memory", "path"} <= set(client.image_formats)
        answer, _ = client.initialize({"color": trax.MemoryImage.create(frames[0])},
                                      [(trax.Rectangle.create(*gt[0]), {})], {"stt.seed": "7"})
        regions, exact, served_conf = [answer[0][0].bounds()], [gt[0]], []
        for frame in frames[1:]:
            answer, elapsed = client.frame({"color": trax.MemoryImage.create(frame)}, {}, [])
            region, properties = answer[0]
            regions.append(region.bounds())
            exact.append([float(v) for v in properties["stt.box"].split(",")])
            served_conf.append(float(properties["confidence"]))
            assert elapsed > 0 and float(properties["stt.time"]) > 0
        client.quit()
        assert proc.wait(timeout=10) == 0, proc.stderr.read().decode()
    finally:
        proc.kill()
        proc.wait()
    # the TraX region: float32, four decimals
    np.testing.assert_allclose(np.asarray(regions), expected, rtol=2e-7, atol=6e-5)
    # the stt.box property: bit for bit, as is the confidence
    assert np.array_equal(np.asarray(exact), expected)
    assert served_conf == confidences


def test_served_trackers_one_per_object_added_and_dropped(sequence, dsst_direct) -> None:
    """Multi-object TraX: each object its own tracker (its boxes are the single-object run's),
    an object added on a frame starts there, an initialize drops the others."""
    frames, gt = sequence
    expected, _ = dsst_direct
    late = in_process("dsst", frames[3:], gt[3], seed=8)[0]
    proc = subprocess.Popen([*SERVE, "--tracker", "dsst"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)

    def image(k: int) -> dict:
        return {"color": trax.MemoryImage.create(frames[k])}

    def boxes(answer: list) -> list[list[float]]:
        return [[float(v) for v in props["stt.box"].split(",")] for _, props in answer]

    try:
        client = trax.client.Client(stream=(proc.stdin.fileno(), proc.stdout.fileno()),
                                    log=lambda text: None)
        assert client.get("multiobject")
        obj = [(trax.Rectangle.create(*gt[0]), {})]
        answer, _ = client.initialize(image(0), obj, {"stt.seed": "7"})
        assert len(answer) == 1
        first, second = [], []
        for k in range(1, len(frames)):
            new = [(trax.Rectangle.create(*gt[3]), {})] if k == 3 else []
            answer, _ = client.frame(image(k), {}, new)
            assert len(answer) == (1 if k < 3 else 2)
            first.append(boxes(answer)[0])
            if k >= 3:
                second.append(boxes(answer)[1])
        answer, _ = client.initialize(image(0), obj, {})
        assert len(answer) == 1  # the added object is gone
        answer, _ = client.frame(image(1), {}, [])
        assert len(answer) == 1
        client.quit()
        assert proc.wait(timeout=10) == 0, proc.stderr.read().decode()
    finally:
        proc.kill()
        proc.wait()
    assert np.array_equal(np.asarray(first), expected[1:])
    assert np.array_equal(np.asarray(second), late)  # seed 7 + 1: the second object's


def test_bad_tracker_name_fails_before_the_handshake() -> None:
    proc = subprocess.run([*SERVE, "--tracker", "nope"], capture_output=True, text=True,
                          timeout=60, cwd=REPO, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2
    assert "unknown tracker 'nope'" in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stdout == ""


def test_prints_do_not_corrupt_the_protocol_and_errors_reach_the_client(
        tmp_path: Path, sequence) -> None:
    frames, gt = sequence
    plugin = tmp_path / "noisy_plugin.py"
    plugin.write_text(NOISY_PLUGIN)
    command = f"{sys.executable} -m stt_bench.trax.serve --plugin {plugin} --tracker"
    noisy = TraxTracker(TraxParams(command=f"{command} noisy", timeout=30), label="trax-noisy")
    try:
        boxes, _ = run(noisy, frames[:4], gt[0])
    finally:
        noisy.close()
    expected = [gt[0] + 0.1]
    for _ in range(3):
        expected.append(expected[-1] + 1.0 / 3.0)
    assert np.array_equal(boxes[1:], np.asarray(expected[1:]))  # exact, through stt.box

    failing = TraxTracker(TraxParams(command=f"{command} failing", timeout=30),
                          label="trax-failing")
    try:
        failing.init(frames[0], gt[0])
        failing.update(frames[1])
        with pytest.raises(TraxError) as err:
            failing.update(frames[2])
        pid = failing.pid
    finally:
        failing.close()
    message = str(err.value)
    assert "'trax-failing'" in message and "--tracker failing" in message
    assert "exited with status 1 during frame 3" in message
    assert "RuntimeError: failing on purpose" in message
    assert pid is None or gone(pid)


# --- the client plugin --------------------------------------------------------------------


def test_toml_tracker_round_trip_is_bit_for_bit(tmp_path: Path, sequence, dsst_direct,
                                                monkeypatch, no_user_config) -> None:
    """trax client -> `serve --tracker dsst` gives exactly the boxes of dsst in-process."""
    frames, gt = sequence
    toml = tmp_path / "trackers.toml"
    serve = ", ".join(f'"{a}"' for a in [*SERVE, "--tracker", "dsst"])
    toml.write_text(f'[served-dsst]\ncommand = [{serve}]\ntimeout = 30\n'
                    f'description = "our dsst over TraX"\n')
    monkeypatch.setenv("STT_BENCH_TRAX", str(toml))
    registry = Registry([str(PLUGIN_FILE)], entry_point_plugins=False, env=False)
    spec = registry.tracker_spec("trax-served-dsst")
    assert "our dsst over TraX" in spec.description
    params = build_params(spec)
    assert params.timeout == 30 and params.cwd == str(tmp_path.resolve())
    assert spec.unavailable(params) == ""
    tracker = registry.make_tracker("trax-served-dsst", seed=7)
    expected, confidences = dsst_direct
    try:
        boxes, served_conf = run(tracker, frames, gt[0])
        assert tracker.reported_time is not None and tracker.reported_time > 0
        assert tracker.tracker_time is not None and tracker.tracker_time > 0
        pid = tracker.pid
        assert np.array_equal(boxes, expected) and served_conf == confidences
        # a second init re-initialises the same process (TraX initialize, as vot-toolkit)
        again, _ = run(tracker, frames[:4], gt[0])
        assert tracker.pid == pid
        assert np.array_equal(again, expected[:4])
    finally:
        tracker.close()
    assert gone(pid)


@pytest.mark.parametrize("image", ["path", "buffer"])
def test_images_as_files_and_buffers_keep_rgb(image: str, sequence, dsst_direct) -> None:
    frames, gt = sequence
    command = " ".join([*SERVE, "--tracker", "dsst"])
    tracker = TraxTracker(TraxParams(command=command, image=image), seed=7)
    try:
        boxes, _ = run(tracker, frames[:6], gt[0])
    finally:
        tracker.close()
    assert np.array_equal(boxes, dsst_direct[0][:6])


def test_foreign_tracker_polygons_confidence_and_colours(tmp_path: Path, sequence) -> None:
    frames, gt = sequence
    tracker = foreign_tracker(tmp_path)
    try:
        tracker.init(frames[0], gt[0])
        for i, frame in enumerate(frames[1:4], start=1):
            frame = frame.copy()
            frame[..., 2] //= 4  # blue much darker than red: a swap would show
            box, confidence = tracker.update(frame)
            # polygon -> axis-aligned box, at TraX precision (no stt.box from a foreign one)
            np.testing.assert_allclose(box, gt[0] + [i, 0, 0, 0], atol=1e-4)
            # the file it read is our RGB frame in BGR order: its red is our channel 0
            assert confidence == pytest.approx(frame[..., 0].mean() / 255, abs=1e-6)
            assert confidence > 2 * frame[..., 2].mean() / 255
        workdir = tracker._session.workdir
        assert list(workdir.glob("*.png")) == []  # each frame file is removed after use
    finally:
        tracker.close()
    assert not workdir.exists()


def test_hung_tracker_times_out_with_a_clear_error(tmp_path: Path, sequence) -> None:
    frames, gt = sequence
    tracker = foreign_tracker(tmp_path, "hang=3", timeout=1.0)
    try:
        tracker.init(frames[0], gt[0])
        tracker.update(frames[1])
        pid = tracker.pid
        start = time.monotonic()
        with pytest.raises(TraxTimeout) as err:
            tracker.update(frames[2])
        waited = time.monotonic() - start
    finally:
        tracker.close()
    message = str(err.value)
    assert "'trax-foreign'" in message and "foreign.py hang=3" in message
    assert "no answer to frame 3 within 1 s" in message and "killed" in message
    assert 0.9 < waited < 5.0
    assert gone(pid)


def test_silent_tracker_times_out_at_the_handshake(sequence) -> None:
    frames, gt = sequence
    command = f'{sys.executable} -c "import time; time.sleep(600)"'
    tracker = TraxTracker(TraxParams(command=command, timeout=1.0), label="trax-silent")
    start = time.monotonic()
    with pytest.raises(TraxTimeout, match=r"'trax-silent'.*no answer to the TraX handshake "
                                          r"within 1 s"):
        tracker.init(frames[0], gt[0])
    assert time.monotonic() - start < 5.0
    tracker.close()


def test_crashed_tracker_names_its_status_and_stderr(tmp_path: Path, sequence) -> None:
    frames, gt = sequence
    tracker = foreign_tracker(tmp_path, "crash=2")
    try:
        tracker.init(frames[0], gt[0])
        with pytest.raises(TraxError) as err:
            tracker.update(frames[1])
    finally:
        tracker.close()
    message = str(err.value)
    assert "'trax-foreign'" in message and "crash=2" in message
    assert "exited with status 3 during frame 2" in message
    assert "boom: crashing on purpose" in message
    assert "hello on stdout" in message  # what it printed outside the protocol
    with pytest.raises(TraxError, match="update\\(\\) before init\\(\\)"):
        tracker.update(frames[2])


def test_missing_command_is_a_clear_error(tmp_path: Path, sequence, no_user_config) -> None:
    frames, gt = sequence
    registry = Registry([str(PLUGIN_FILE)], entry_point_plugins=False, env=False)
    spec = registry.tracker_spec("trax")
    assert "needs --set trax.command=" in spec.unavailable(build_params(spec))
    missing = {"command": "no-such-tracker-program --fast"}
    assert "'no-such-tracker-program' of its command is not on PATH" in spec.unavailable(
        build_params(spec, missing))
    assert "not an executable file" in spec.unavailable(
        build_params(spec, {"command": str(tmp_path / "absent" / "tracker")}))
    with pytest.raises(TrackerUnavailable, match="'trax' is unavailable: program "
                                                 "'no-such-tracker-program'"):
        registry.make_tracker("trax", missing)
    tracker = TraxTracker(TraxParams(**missing), label="trax-missing")
    with pytest.raises(TraxError, match=r"'trax-missing' \(command: no-such-tracker-program "
                                        r"--fast\): program .* not on PATH"):
        tracker.init(frames[0], gt[0])


def test_toml_errors_name_the_file_and_section(tmp_path: Path, no_user_config) -> None:
    def entries(text: str) -> list:
        path = tmp_path / "t.toml"
        path.write_text(text)
        return load_entries([path])

    ok = entries('[a]\ncommand = "x"\n[b]\ncommand = ["y", "z w"]\nimage = "path"\n')
    assert [(e.name, e.params.command, e.params.image) for e in ok] == [
        ("trax-a", "x", "auto"), ("trax-b", "y 'z w'", "path")]
    for text, match in [
            ('[a]\ncomand = "x"\n', r"\[a\]: unknown key\(s\) comand; known keys"),
            ('[a]\ncommand = "x"\nenv_PATH = "/x"\n', r"env = \{ NAME"),
            ('[a]\ncommand = "x"\nprotocol = "traxpython"\n', "protocol 'traxpython'"),
            ('[a]\ntimeout = 3\n', r"\[a\]: needs command"),
            ('[a]\ncommand = "x"\ntimeout = 0\n', "timeout must be"),
            ('[a]\ncommand = "x"\nimage = "jpeg"\n', "image must be one of"),
            ('command = "x"\n', "is not a tracker section"),
            ('["a b"]\ncommand = "x"\n', "letters, digits"),
            ('[a.b]\ncommand = "x"\n', r"\[a\.b\] .*cannot contain '\.'"),
            ('[a\n', "not valid TOML")]:
        with pytest.raises(TraxConfigError, match=match) as err:
            entries(text)
        assert "t.toml" in str(err.value)
    other = tmp_path / "other.toml"
    other.write_text('[a]\ncommand = "y"\n')
    first = tmp_path / "first.toml"
    first.write_text('[a]\ncommand = "x"\n')
    with pytest.raises(TraxConfigError, match="declared twice: in .*first.toml and in "
                                              ".*other.toml"):
        load_entries([first, other])
    with pytest.raises(TraxConfigError, match="STT_BENCH_TRAX names .*nope.toml"):
        config_files({"STT_BENCH_TRAX": str(tmp_path / "nope.toml")})
    user = tmp_path / "xdg" / "stt-bench" / "trackers.toml"
    user.parent.mkdir(parents=True)
    user.write_text('[mine]\ncommand = "x"\n')
    assert config_files({"STT_BENCH_TRAX": str(other)}) == [user, other]


def test_child_environment_expands_and_drops_trax_plumbing(monkeypatch) -> None:
    monkeypatch.setenv("TRAX_OUT", "9")  # as inside a served tracker: never inherited
    monkeypatch.setenv("STT_TEST_BASE", "/base")
    env = child_environment(TraxParams(env=("A=1", "B=${A}:$STT_TEST_BASE:${UNSET_X}")))
    assert "TRAX_OUT" not in env
    assert env["A"] == "1" and env["B"] == "1:/base:${UNSET_X}"
    with pytest.raises(ValueError, match="not NAME=VALUE"):
        TraxParams(env=("nothing",))


@needs_vot
def test_vot_toolkit_runs_our_server(tmp_path: Path) -> None:
    """vot-toolkit's own `vot test` (its synthetic sequence, file images) against serve."""
    ini = tmp_path / "trackers.ini"
    ini.write_text("[stt_mosse]\nlabel = stt-bench mosse-np\nprotocol = trax\n"
                   f"command = {sys.executable} -m stt_bench.trax.serve --tracker mosse-np\n"
                   "timeout = 60\n")
    proc = subprocess.run([str(VOT_CLI), "--registry", str(ini), "test",
                           "stt_mosse"], capture_output=True, text=True, timeout=240,
                          cwd=tmp_path)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, output[-3000:]
    assert "Test concluded successfuly" in output  # the toolkit's spelling
