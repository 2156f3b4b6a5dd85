"""Live tracking (stt_bench.live.session, `stt-bench track`) and video-backed datasets.

Everything is generated here: a 40-frame 320x240 mp4 (mp4v, 30 fps) of a textured target
moving over noise, written with cv2.VideoWriter and decoded back for the references.
"""

from __future__ import annotations

import argparse
import json
import pickle
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

import stt_bench
from stt_bench.cli.track import add_dataset_import_parser, add_track_parser
from stt_bench.contract.tracker import Tracker
from stt_bench.datasets.base import DatasetError
from stt_bench.datasets.fileio import DatasetWarning
from stt_bench.datasets.importing import import_video
from stt_bench.datasets.otb import load_otb
from stt_bench.datasets.stt import load_stt
from stt_bench.execution.loop import track_frames
from stt_bench.live.output import write_overlay
from stt_bench.live.session import LiveResult, track
from stt_bench.live.sources import SourceError
from stt_bench.live.stats import summarize
from stt_bench.media.video import VideoFrames
from stt_bench.results.parser import read_boxes
from tests.conftest import TOY_PLUGIN
from tests.targets import translating_sequence

N, FPS = 40, 30.0
JSON_KEYS = {"frame", "time", "box", "confidence", "latency_ms", "e2e_ms", "skipped",
             "weights_frame"}


class Clip:
    def __init__(self, root: Path) -> None:
        frames, self.boxes = translating_sequence(N)
        self.mp4 = root / "clip.mp4"
        writer = cv2.VideoWriter(str(self.mp4), cv2.VideoWriter_fourcc(*"mp4v"), FPS,
                                 (320, 240))
        for f in frames:
            writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
        writer.release()
        cap = cv2.VideoCapture(str(self.mp4))
        self.decoded: list[np.ndarray] = []  # what any reader of the mp4 sees, as RGB
        while True:
            ok, image = cap.read()
            if not ok:
                break
            self.decoded.append(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
        cap.release()
        assert len(self.decoded) == N
        self.pngs = root / "pngs"
        self.pngs.mkdir()
        for i, f in enumerate(self.decoded, start=1):
            cv2.imwrite(str(self.pngs / f"{i:04d}.png"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
        self.gt_text = "".join(",".join(f"{v:g}" for v in b) + "\n" for b in self.boxes)


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Clip:
    return Clip(tmp_path_factory.mktemp("clip"))


def _parser() -> argparse.ArgumentParser:
    """The real parser with our two commands added as the lead will wire them."""
    from stt_bench.cli import app as cli

    parser = cli.build_parser()
    sub = parser._subparsers._group_actions[0]  # type: ignore[union-attr]
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--plugin", action="append")
    if "track" not in sub.choices:
        add_track_parser(sub, common)
    ds_sub = sub.choices["dataset"]._subparsers._group_actions[0]
    if "import" not in ds_sub.choices:
        add_dataset_import_parser(ds_sub)
    return parser


def _cli(*argv: str) -> int:
    args = _parser().parse_args(list(argv))
    return int(args.func(args))


class Sleeper(Tracker):
    """Sleeps ``delay`` per update and moves the box 1 px right, so boxes tell frames apart."""

    def __init__(self, delay: float) -> None:
        super().__init__()
        self.delay = delay

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        self.box = np.asarray(box, dtype=float)

    def update(self, image: np.ndarray) -> np.ndarray:
        time.sleep(self.delay)
        self.box = self.box + [1, 0, 0, 0]
        return self.box


# --- track() -----------------------------------------------------------------------------


def test_file_boxes_equal_image_folder_and_track_frames(clip: Clip) -> None:
    live = list(track(clip.mp4, "kcf", clip.boxes[0]))
    folder = list(track(clip.pngs, "kcf", clip.boxes[0]))
    reference = track_frames(stt_bench.load_tracker("kcf"), clip.decoded, clip.boxes[0])
    boxes = np.array([r.box for r in live])
    assert [r.frame for r in live] == list(range(N))
    assert not any(r.skipped for r in live)
    np.testing.assert_array_equal(boxes, reference.boxes)
    np.testing.assert_array_equal(np.array([r.box for r in folder]), reference.boxes)
    centre = boxes[:, :2] + boxes[:, 2:] / 2 - (clip.boxes[:, :2] + clip.boxes[:, 2:] / 2)
    assert np.linalg.norm(centre, axis=1).mean() < 5  # it really tracked the moving target
    for r in live:
        assert r.latency is not None and r.e2e is not None and r.e2e >= r.latency - 1e-3
        assert r.image is not None and r.image.shape == (240, 320, 3)
    assert all(b.time >= a.time for a, b in zip(live, live[1:], strict=False))


def _lockstep(frames: list[np.ndarray], per_update: int) -> tuple[object, Tracker]:
    """A camera whose frames arrive while the tracker works, ``per_update`` of them during
    each ``init`` / ``update`` and none otherwise, and the tracker that lets them in: which
    frames the real-time mode drops then depends on its policy alone, not on the clock.
    The tracker moves its box 1 px right per update, so boxes tell updates apart."""
    import threading

    from stt_bench.live.sources import Source

    class Lockstep(Source):
        kind = "camera"  # live: delivered as they come, not paced

        def __init__(self) -> None:
            super().__init__("lockstep", None, None)
            self.cond = threading.Condition()
            self.allowed = 1  # frame 0 is there at the start
            self.returned = self.calls = 0

        def read(self) -> np.ndarray | None:
            with self.cond:
                self.calls += 1  # the decoder is back: the frame it read last is published
                self.cond.notify_all()
                self.cond.wait_for(lambda: self.returned < min(self.allowed, len(frames))
                                   or self.returned >= len(frames), timeout=10)
                if self.returned >= min(self.allowed, len(frames)):
                    return None  # the end (or a stuck test: the stream stops)
                self.returned += 1
                return frames[self.returned - 1]

        def arrive(self) -> None:
            """Let the next ``per_update`` frames in; return once they are all published."""
            with self.cond:
                self.allowed += per_update
                self.cond.notify_all()
                target = min(self.allowed, len(frames))
                assert self.cond.wait_for(lambda: self.calls > target, timeout=10)

    class Releaser(Tracker):
        def __init__(self, source: Lockstep) -> None:
            super().__init__()
            self.source = source

        def init(self, image: np.ndarray, box: np.ndarray) -> None:
            self.box = np.asarray(box, dtype=float)
            self.source.arrive()

        def update(self, image: np.ndarray) -> np.ndarray:
            self.source.arrive()
            self.box = self.box + [1, 0, 0, 0]
            return self.box

    source = Lockstep()
    return source, Releaser(source)


@pytest.mark.parametrize("per_update", [1, 3, 7])
def test_realtime_takes_the_newest_frame_and_drops_those_that_came_while_busy(
        clip: Clip, per_update: int) -> None:
    """Deterministic, whatever the machine's speed: frames arrive only while the tracker is
    busy, ``per_update`` per update. With 1 it sees every frame; with k it takes every k-th
    (the newest), drops the k - 1 before it, and still takes the last frame of the stream."""
    source, tracker = _lockstep(clip.decoded, per_update)
    results = list(track(source, tracker, clip.boxes[0], realtime=True))
    assert [r.frame for r in results] == list(range(N))  # every frame reported once, in order
    tracked = [r.frame for r in results if not r.skipped]
    expected = list(range(0, N, per_update))
    assert tracked == expected + ([N - 1] if expected[-1] != N - 1 else [])
    by_frame = {r.frame: r for r in results}
    for n_updates, (a, b) in enumerate(zip(tracked, tracked[1:], strict=False)):
        done = by_frame[a].time + by_frame[a].e2e
        for d in range(a + 1, b + 1):  # all of them arrived while the tracker was busy on a
            assert by_frame[a].time <= by_frame[d].time <= done + 1e-6, (a, d)
        for d in range(a + 1, b):  # dropped: they report a's box and nothing of their own
            r = by_frame[d]
            assert r.skipped and r.latency is None and r.e2e is None and r.image is None
            assert r.confidence is None
            np.testing.assert_array_equal(r.box, by_frame[a].box)
        np.testing.assert_allclose(by_frame[b].box, clip.boxes[0] + [n_updates + 1, 0, 0, 0])
        np.testing.assert_array_equal(by_frame[b].image, clip.decoded[b])
    summary = summarize(results)
    assert summary.frames == N and summary.tracked == len(tracked)
    assert summary.skipped == N - len(tracked)


def test_realtime_file_plays_at_its_rate_and_drops_frames_while_busy(clip: Clip) -> None:
    """The mp4 as a 30 fps camera and a tracker 3x too slow for it (0.1 s per update). Only
    what follows from the clocks is asserted (the figures, e.g. how many of the 40 frames it
    tracks and how long it takes here, are printed by benchmarks/bench_realtime.py)."""
    start = time.monotonic()
    results = list(track(clip.mp4, Sleeper(0.1), clip.boxes[0], realtime=True))
    wall = time.monotonic() - start
    assert [r.frame for r in results] == list(range(N))  # every frame reported once, in order
    tracked = [r.frame for r in results if not r.skipped]
    # frame 0 holds the initial box; the end of the file waits behind the newest frame
    assert tracked[0] == 0 and tracked[-1] == N - 1, tracked
    # the file plays at its rate: frame k arrives k / 30 s after frame 0, so it lasts 1.3 s
    times = np.array([r.time for r in results]) - results[0].time
    assert np.all(times >= np.arange(N) / FPS - 1e-6)
    assert wall >= (N - 1) / FPS
    last = None
    for r in results:
        if r.skipped:
            assert r.latency is None and r.e2e is None and r.image is None
            np.testing.assert_array_equal(r.box, last)
        else:
            last = r.box
    updates = [r for r in results if not r.skipped and r.frame > 0]
    # time.sleep is never shorter than asked, and the updates run one after another between
    # the first frame's arrival and the last box: at most one update per 0.1 s of session
    assert all(r.latency >= 0.1 for r in updates)
    span = max(r.time + r.e2e for r in results if not r.skipped) - results[0].time
    busy = sum(r.latency for r in updates)
    assert 0.1 * len(updates) <= busy <= span + 1e-3
    # it never waits for a frame while one is there (idle: the 33 ms to frame 1 and the
    # moments between updates; half the session is a margin a loaded machine cannot eat)
    assert busy >= 0.5 * span, (busy, span)
    # 40 frames come in 1.3 s and 39 updates need 3.9 s: frames are dropped (unless decoding
    # a 320x240 frame took the tracker's 0.1 s, a hundred times what it takes)
    assert len(tracked) < N
    summary = summarize(results)
    assert summary.frames == N and summary.skipped == N - len(tracked)
    assert summary.latency_ms[0] >= 100.0
    assert summary.e2e_ms[0] >= summary.latency_ms[0] - 1.0


def test_realtime_paces_an_image_folder_at_the_given_fps(clip: Clip) -> None:
    """``fps=`` sets a folder's camera rate. How many frames a fast tracker sees at 30 fps
    depends on the machine (benchmarks/bench_realtime.py prints it); that it sees every
    frame when each arrives after the last update is the lockstep test above."""
    results = list(track(clip.pngs, Sleeper(0.0), clip.boxes[0], realtime=True, fps=30))
    assert [r.frame for r in results] == list(range(N))
    times = np.array([r.time for r in results]) - results[0].time
    assert np.all(times >= np.arange(N) / 30 - 1e-6)
    tracked = [r.frame for r in results if not r.skipped]
    assert tracked[0] == 0 and tracked[-1] == N - 1
    for r in results:
        if not r.skipped:
            np.testing.assert_array_equal(r.image, clip.decoded[r.frame])


def test_max_frames_and_init_box_function(clip: Clip) -> None:
    seen: list[tuple[int, ...]] = []

    def pick(image: np.ndarray) -> list[float]:
        seen.append(image.shape)
        return list(clip.boxes[0])

    results = list(track(clip.mp4, "kcf", pick, max_frames=5))
    assert [r.frame for r in results] == [0, 1, 2, 3, 4] and seen == [(240, 320, 3)]
    with pytest.raises(ValueError, match="needs init_box"):
        next(track(clip.mp4, "kcf"))


def test_bad_sources_raise_one_clear_error(tmp_path: Path, clip: Clip) -> None:
    junk = tmp_path / "broken.mp4"
    junk.write_bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    with pytest.raises(SourceError, match=r"broken\.mp4: cannot open as a video"):
        next(track(junk, "kcf", clip.boxes[0]))
    with pytest.raises(SourceError, match=r"missing\.mp4: no such file"):
        next(track(tmp_path / "missing.mp4", "kcf", clip.boxes[0]))
    with pytest.raises(SourceError, match="camera 99: cannot open"):
        next(track(99, "kcf", clip.boxes[0]))
    (tmp_path / "empty").mkdir()
    with pytest.raises(SourceError, match="no images"):
        next(track(tmp_path / "empty", "kcf", clip.boxes[0]))


def test_source_breaking_mid_stream(tmp_path: Path, clip: Clip) -> None:
    # an image folder with an unreadable 11th image: 10 frames, then the error naming it
    folder = tmp_path / "frames"
    folder.mkdir()
    for i, f in enumerate(clip.decoded[:20], start=1):
        cv2.imwrite(str(folder / f"{i:04d}.png"), f)
    (folder / "0011.png").write_bytes(b"not a png")
    got: list[LiveResult] = []
    with pytest.raises(SourceError, match=r"0011\.png: cannot decode"):
        for r in track(folder, "kcf", clip.boxes[0]):
            got.append(r)
    assert len(got) == 10
    # an mp4 whose middle is zeroed: the decoder stops early, which the header contradicts
    data = bytearray(clip.mp4.read_bytes())
    n = len(data)
    data[n // 2:n // 2 + n // 5] = bytes(n // 5)
    broken = tmp_path / "zeroed.mp4"
    broken.write_bytes(bytes(data))
    got = []
    with pytest.raises(SourceError, match=r"zeroed\.mp4: ended after \d+ of the 40 frames"):
        for r in track(broken, "kcf", clip.boxes[0]):
            got.append(r)
    assert 5 <= len(got) < 38


# --- stt-bench track ---------------------------------------------------------------------


def test_cli_jsonl_schema_summary_and_overlay(tmp_path: Path, clip: Clip,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    jsonl, overlay = tmp_path / "boxes.jsonl", tmp_path / "overlay.mp4"
    box = ",".join(f"{v:g}" for v in clip.boxes[0])
    assert _cli("track", "--tracker", "kcf", "--source", str(clip.mp4), "--init", box,
                "--jsonl", str(jsonl), "--out", str(overlay)) == 0
    err = capsys.readouterr().err
    assert "40 frames, 40 tracked, 0 skipped" in err and "tracker update p50" in err
    assert "end to end" in err
    lines = [json.loads(ln) for ln in jsonl.read_text().splitlines()]
    assert [d["frame"] for d in lines] == list(range(N))
    for d in lines:
        assert set(d) == JSON_KEYS and d["skipped"] is False
        assert len(d["box"]) == 4 and all(isinstance(v, float) for v in d["box"])
        assert isinstance(d["time"], float) and d["latency_ms"] > 0 and d["e2e_ms"] > 0
    assert lines[0]["confidence"] is None  # init: no confidence
    reference = track_frames(stt_bench.load_tracker("kcf"), clip.decoded, clip.boxes[0])
    np.testing.assert_allclose([d["box"] for d in lines], reference.boxes, atol=1e-3)
    cap = cv2.VideoCapture(str(overlay))
    assert cap.isOpened() and int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)) == 320
    count = 0
    while cap.read()[0]:
        count += 1
    assert count == N


def test_cli_realtime_jsonl_reports_skipped_frames(tmp_path: Path, clip: Clip) -> None:
    jsonl = tmp_path / "rt.jsonl"
    box = ",".join(f"{v:g}" for v in clip.boxes[0])
    assert _cli("track", "--plugin", str(TOY_PLUGIN), "--tracker", "toy-sleep",
                "--set", "toy-sleep.delay=0.1", "--source", str(clip.mp4), "--init", box,
                "--realtime", "--jsonl", str(jsonl)) == 0
    lines = [json.loads(ln) for ln in jsonl.read_text().splitlines()]
    assert [d["frame"] for d in lines] == list(range(N))
    skipped = [d for d in lines if d["skipped"]]
    tracked = [d for d in lines if not d["skipped"]]
    assert tracked[0]["frame"] == 0 and tracked[-1]["frame"] == N - 1
    assert all(d["latency_ms"] is None and d["e2e_ms"] is None and d["confidence"] is None
               for d in skipped)
    # --set reached the tracker: every update slept 0.1 s (a sleep is never shorter), one
    # after another within the session; so a 30 fps file (40 frames in 1.3 s) drops frames
    updates = tracked[1:]
    assert all(d["latency_ms"] >= 100.0 for d in updates)
    span_ms = 1e3 * (tracked[-1]["time"] - lines[0]["time"]) + tracked[-1]["e2e_ms"]
    assert 100.0 * len(updates) <= sum(d["latency_ms"] for d in updates) <= span_ms + 1.0
    assert skipped


def test_cli_one_line_errors(tmp_path: Path, clip: Clip,
                             capfd: pytest.CaptureFixture[str]) -> None:
    junk = tmp_path / "broken.mp4"
    junk.write_bytes(b"\x00" * 4096)
    assert _cli("track", "--tracker", "kcf", "--source", str(junk), "--init", "1,2,3,4") == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("stt-bench: error: ") and "broken.mp4" in err[0]
    assert _cli("track", "--tracker", "kcf", "--source", "99", "--init", "1,2,3,4") == 2
    err = capfd.readouterr().err.strip().splitlines()  # OpenCV's own warnings silenced
    assert err == ["stt-bench: error: camera 99: cannot open it (no such device, or in use)"]
    from stt_bench.api import UsageError

    with pytest.raises(UsageError, match="expected x,y,w,h"):
        _cli("track", "--tracker", "kcf", "--source", str(clip.mp4), "--init", "1,2,3")


def test_cli_without_init_writes_the_first_frame(tmp_path: Path, clip: Clip,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "first.png"
    assert _cli("track", "--tracker", "kcf", "--source", str(clip.mp4),
                "--first-frame", str(png)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pass --init x,y,w,h" in err[0] and str(png) in err[0]
    np.testing.assert_array_equal(cv2.cvtColor(cv2.imread(str(png)), cv2.COLOR_BGR2RGB),
                                  clip.decoded[0])
    from stt_bench.cli.track import _gui_missing

    if _gui_missing():  # headless OpenCV (as in this venv): --select says so in one line
        assert _cli("track", "--tracker", "kcf", "--source", str(clip.mp4), "--select",
                    "--first-frame", str(png)) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--select needs a window" in err[0]


def test_write_overlay_from_results(tmp_path: Path, clip: Clip) -> None:
    results = list(track(clip.mp4, Sleeper(0.05), clip.boxes[0], realtime=True))
    out = tmp_path / "o.mp4"
    assert write_overlay(out, results, FPS) == N  # skipped frames repeat the last image
    cap = cv2.VideoCapture(str(out))
    assert cap.isOpened() and int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == N


# --- video datasets ----------------------------------------------------------------------


def _roots(tmp_path: Path, clip: Clip, rows: str | None = None) -> tuple[Path, Path]:
    images, video = tmp_path / "images" / "seq", tmp_path / "video" / "seq"
    (images / "img").mkdir(parents=True)
    video.mkdir(parents=True)
    for p in sorted(clip.pngs.iterdir()):
        (images / "img" / p.name).write_bytes(p.read_bytes())
    (video / "video.mp4").write_bytes(clip.mp4.read_bytes())
    for folder in (images, video):
        (folder / "groundtruth_rect.txt").write_text(rows if rows is not None else clip.gt_text)
    return images.parent, video.parent


@pytest.mark.slow
def test_video_sequence_loads_reads_and_runs_like_the_image_folder(tmp_path: Path,
                                                                   clip: Clip) -> None:
    image_root, video_root = _roots(tmp_path, clip)
    seq = load_otb(video_root)["seq"]
    assert isinstance(seq.frames, VideoFrames) and len(seq.frames) == N
    assert seq.image_size == (320, 240) and seq.meta["video"].endswith("video.mp4")
    for i in (0, 1, 2, 30, 5, 6, 39, 12):  # in order, forward jumps and back
        np.testing.assert_array_equal(seq.frame(i), clip.decoded[i])
    again = pickle.loads(pickle.dumps(seq))  # as a worker process receives it
    np.testing.assert_array_equal(again.frame(17), clip.decoded[17])
    tail = seq.frames[10:]
    assert len(tail) == N - 10 and "frame 11" in repr(tail[0])
    assert Path(tail[0]) == video_root / "seq" / "video.mp4"  # path-like: the file holding it
    np.testing.assert_array_equal(tail.read(0), clip.decoded[10])
    outs = {}
    for name, root in (("images", image_root), ("video", video_root)):
        ds = stt_bench.load_dataset("otb", root)
        summary = stt_bench.run(["kcf"], ds, results=tmp_path / f"res-{name}", progress=False)
        assert not summary.failed
        outs[name] = read_boxes(tmp_path / f"res-{name}" / "otb" / "kcf" / "seq.txt")
    np.testing.assert_array_equal(outs["images"], outs["video"])
    # the STT loader reads the same folder (as <subset>/<sequence>)
    with pytest.warns(DatasetWarning, match="1920x1080"):  # our clip is 320x240
        stt = load_stt(tmp_path)
    assert isinstance(stt["video/seq"].frames, VideoFrames) and stt["video/seq"].subset == "video"


def test_video_frame_count_mismatch_is_an_error(tmp_path: Path, clip: Clip) -> None:
    rows = clip.gt_text.splitlines(keepends=True)
    _, video_root = _roots(tmp_path, clip, "".join(rows[:-1]))
    with pytest.raises(DatasetError, match=r"video\.mp4: holds 40 frames but .*"
                                           r"groundtruth_rect\.txt has 39 rows"):
        load_otb(video_root)
    (video_root / "seq" / "groundtruth_rect.txt").write_text("".join(rows + rows[-1:]))
    with pytest.raises(DatasetError, match="holds 40 frames but .* has 41 rows"):
        load_otb(video_root)


def test_dataset_import_round_trip(tmp_path: Path, clip: Clip,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    boxes = tmp_path / "boxes.txt"
    boxes.write_text(clip.gt_text.replace(",", "\t"))
    out = tmp_path / "root"
    assert _cli("dataset", "import", "--video", str(clip.mp4), "--boxes", str(boxes),
                "--out", str(out)) == 0
    assert "wrote sequence clip (40 frames)" in capsys.readouterr().out
    seq = load_otb(out)["clip"]
    assert len(seq) == N and (out / "clip" / "img" / "0001.jpg").is_file()
    np.testing.assert_array_equal(seq.ground_truth, clip.boxes)
    for i in (0, 39):  # exactly the decoded frames, as JPEG at quality 95
        ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(clip.decoded[i], cv2.COLOR_RGB2BGR),
                                [cv2.IMWRITE_JPEG_QUALITY, 95])
        expected = cv2.cvtColor(cv2.imdecode(jpeg, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        np.testing.assert_array_equal(seq.frame(i), expected)
    with pytest.raises(DatasetError, match="already exists"):
        import_video(clip.mp4, boxes, out)
    short = tmp_path / "short.txt"
    short.write_text("".join(clip.gt_text.splitlines(keepends=True)[:30]))
    with pytest.raises(DatasetError, match="holds 40 frames but .*short.txt has 30 rows"):
        import_video(clip.mp4, short, out, "other")
    assert sorted(p.name for p in out.iterdir()) == ["clip"]  # nothing half-written left


INTERRUPT_PLUGIN = '''
import numpy as np
import stt_bench
from stt_bench import Tracker, TrackerSpec


class Interrupted(Tracker):
    """Ctrl-C arrives during the 5th update."""

    name = "ctrl-c"

    def init(self, image, box):
        self.box, self.count = np.asarray(box, dtype=float), 0

    def update(self, image):
        self.count += 1
        if self.count == 5:
            raise KeyboardInterrupt
        return self.box


@stt_bench.hookimpl
def stt_bench_trackers():
    return [TrackerSpec.from_class(Interrupted)]
'''


def _decoders() -> list[str]:
    import threading

    return [t.name for t in threading.enumerate() if t.name.startswith("decode-")]


def test_ctrl_c_and_early_close_stop_cleanly(tmp_path: Path, clip: Clip,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    plugin = tmp_path / "interrupt_plugin.py"
    plugin.write_text(INTERRUPT_PLUGIN)
    jsonl, overlay = tmp_path / "i.jsonl", tmp_path / "i.mp4"
    assert _cli("track", "--plugin", str(plugin), "--tracker", "ctrl-c", "--source",
                str(clip.mp4), "--init", "80,100,48,40", "--jsonl", str(jsonl), "--out",
                str(overlay)) == 130
    err = capsys.readouterr().err
    assert "interrupted after 5 frames" in err and "5 frames, 5 tracked" in err
    assert len(jsonl.read_text().splitlines()) == 5  # frame 0 (init) and updates 1-4
    cap = cv2.VideoCapture(str(overlay))  # finalised: readable
    assert cap.isOpened() and int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 5
    assert not _decoders()
    results = track(clip.mp4, "kcf", clip.boxes[0], realtime=True)
    next(results)
    assert _decoders()
    results.close()  # a caller that stops early: the decoder thread goes at once
    assert not _decoders()


def test_weights_frame_is_the_source_frame_of_the_last_model_change() -> None:
    """A tracker that says which of its calls last changed its model (weights_frame, counted
    in calls since init) gets it reported in source frames, skipped frames included."""
    from stt_bench.live.output import _draw
    from stt_bench.live.session import LiveResult, _weights_source_frame

    class Learner:
        weights_frame = 2

    assert _weights_source_frame(Learner(), [0, 3, 7]) == 7  # its 2nd update: source frame 7
    assert _weights_source_frame(Learner(), [0, 3]) is None  # not yet called that often
    assert _weights_source_frame(object(), [0, 3, 7]) is None  # says nothing
    image = np.zeros((360, 1600, 3), np.uint8)  # wide enough for the whole status line
    res = LiveResult(7, 0.0, np.array([10.0, 10, 20, 20]), 1.0, 0.01, False, 0.02, image, 7)
    assert res.to_json()["weights_frame"] == 7
    plain = LiveResult(7, 0.0, np.array([10.0, 10, 20, 20]), 1.0, 0.01, False, 0.02, image)
    assert not np.array_equal(_draw(image, res, None), _draw(image, plain, None))
