"""Live tracking: one target in a video file, a camera, a stream URL or an image folder.

:func:`track` is a generator of :class:`LiveResult`, one per source frame, in frame order.
Frames are decoded (and converted BGR -> RGB) in a background thread in both modes; the
tracker runs in the caller's thread and is timed by :func:`stt_bench.loop.timed_init` /
:func:`~stt_bench.loop.timed_update`, as everywhere else.

- **Every frame** (default): the decoder fills a bounded queue; the tracker processes every
  frame and the decoder waits when the queue is full. ``time`` is when a frame was decoded,
  so ``e2e`` includes the time it waited in the queue.
- **Real time** (``realtime=True``): a 1-slot "latest frame" buffer. The tracker always takes
  the newest frame; frames that arrived while it was busy are dropped and reported as
  ``skipped`` (with the last box the tracker had produced) just before the next tracked
  frame. Frame 0 is never dropped (the initial box belongs to it); frames arriving during
  ``init`` are. A camera or stream delivers frames at its own rate. A file or an image folder
  simulates a camera: frame ``k`` arrives at ``t0 + k / fps`` (``t0``: when frame 0 was
  decoded; ``fps``: the file's rate, or ``fps=`` / 30 for an image folder), or when it is
  decoded if decoding is slower, and ``time`` is that arrival.

``e2e`` is ``time`` to the box being ready (``time.monotonic``), ``latency`` the tracker's own
``init`` / ``update`` seconds. A source that cannot be opened, delivers no frame, stops or
breaks mid-stream raises :class:`SourceError` naming it (after the frames it delivered).
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from stt_bench.loop import timed_init, timed_update
from stt_bench.tracker import Tracker

__all__ = ["DEFAULT_FPS", "JsonlWriter", "LiveResult", "LiveStats", "LiveSummary",
           "OverlayWriter", "Source", "SourceError", "first_frame", "open_source", "summarize",
           "track", "write_overlay"]

#: Frame rate assumed where the source gives none (an image folder, a camera reporting 0).
DEFAULT_FPS = 30.0
# A file may end a frame or two before its header's count (edit lists, B-frames); ending
# sooner than this many frames short is a truncated or corrupt file.
_SHORT_TOLERANCE = 2
_SHORT_FRACTION = 0.05


class SourceError(RuntimeError):
    """A video source that cannot be opened, delivers no frame, or breaks mid-stream."""


# --- sources -----------------------------------------------------------------------------


class Source:
    """A stream of RGB frames: :meth:`read` gives the next one, or None at the end.

    ``kind`` is "file", "camera", "url" or "folder"; ``live`` sources (cameras, streams
    without a frame count) deliver frames at their own rate; the others are replayed.
    """

    kind = "file"

    def __init__(self, name: str, fps: float | None, size: tuple[int, int] | None) -> None:
        self.name = name
        self.fps = fps  # nominal frames per second, None when unknown
        self.size = size  # (width, height) when known before decoding
        self.frames_read = 0

    @property
    def live(self) -> bool:
        return self.kind in ("camera", "url")

    @property
    def rate(self) -> float:
        """``fps``, or :data:`DEFAULT_FPS` where the source gives none."""
        return self.fps if self.fps and self.fps > 0 else DEFAULT_FPS

    def read(self) -> np.ndarray | None:
        raise NotImplementedError

    def close(self) -> None:
        """Release the device or file (idempotent)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class _CaptureSource(Source):
    """A video file, camera or URL read through ``cv2.VideoCapture``."""

    def __init__(self, cap: Any, name: str, kind: str) -> None:
        import cv2

        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        width, height = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(
            cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        super().__init__(name, fps if math.isfinite(fps) and fps > 0 else None,
                         (width, height) if width > 0 and height > 0 else None)
        self.kind = kind
        self._cap: Any | None = cap
        count = float(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0.0)
        # A stream with a frame count (a file over HTTP) ends like a file; one without is live.
        self.declared = int(count) if math.isfinite(count) and count > 0 else 0
        if kind == "url" and self.declared:
            self.kind = "file"

    def read(self) -> np.ndarray | None:
        import cv2

        if self._cap is None:
            return None
        ok, image = self._cap.read()
        if not ok or image is None:
            self._end()
            return None
        self.frames_read += 1
        if image.ndim == 2:
            return cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)

    def _end(self) -> None:
        n = self.frames_read
        self.close()
        if n == 0:
            raise SourceError(f"{self.name}: opened, but no frame could be read from it")
        if self.live:
            raise SourceError(f"{self.name}: the {self.kind} stopped delivering frames after "
                              f"{n} frames (read failed)")
        short = self.declared - n
        if short > max(_SHORT_TOLERANCE, _SHORT_FRACTION * self.declared):
            raise SourceError(f"{self.name}: ended after {n} of the {self.declared} frames "
                              "its header declares (truncated or corrupt file)")

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
        self._cap = None


class _FolderSource(Source):
    """The images of a folder (or its img/ ...), in frame-number order."""

    kind = "folder"

    def __init__(self, folder: Path, fps: float | None) -> None:
        from stt_bench.datasets.fileio import IMAGE_EXTENSIONS, image_size, list_frames

        frame_dir, numbered = list_frames(folder)
        self.paths = [p for _, p in numbered]
        if not self.paths:
            raise SourceError(f"{folder}: no images ({', '.join(IMAGE_EXTENSIONS)}) in it or "
                              "in its img/, color/, imgs/, images/")
        super().__init__(str(frame_dir), fps, image_size(self.paths[0]))

    def read(self) -> np.ndarray | None:
        from stt_bench.datasets.base import DatasetError, read_rgb

        if self.frames_read >= len(self.paths):
            return None
        try:
            image = read_rgb(self.paths[self.frames_read])
        except DatasetError as exc:  # already names the file
            raise SourceError(str(exc)) from None
        self.frames_read += 1
        return image


def _camera_index(source: Any) -> int | None:
    if isinstance(source, bool):
        return None
    if isinstance(source, int):
        return source
    if isinstance(source, str) and source.strip().isdigit():
        return int(source.strip())
    return None


def open_source(source: str | int | Path | Source, *, fps: float | None = None) -> Source:
    """Open ``source``: a camera index (int or digit string), a URL (``rtsp://``,
    ``http://``, ...), an image folder or a video file. ``fps`` overrides the source's own
    rate (the realtime simulation and the overlay use it). Raises :class:`SourceError`."""
    from stt_bench.datasets.video import quiet_opencv

    if isinstance(source, Source):
        if fps:
            source.fps = fps
        return source
    import cv2

    index = _camera_index(source)
    text = str(source)
    if index is not None:
        with quiet_opencv():
            cap = cv2.VideoCapture(index)
        if not cap.isOpened():
            cap.release()
            raise SourceError(f"camera {index}: cannot open it (no such device, or in use)")
        opened: Source = _CaptureSource(cap, f"camera {index}", "camera")
    elif "://" in text:
        with quiet_opencv():
            cap = cv2.VideoCapture(text, cv2.CAP_FFMPEG)
        if not cap.isOpened():
            cap.release()
            raise SourceError(f"{text}: cannot open the stream (unreachable, or not a "
                              "video stream OpenCV's FFmpeg can read)")
        opened = _CaptureSource(cap, text, "url")
    else:
        path = Path(text).expanduser()
        if path.is_dir():
            opened = _FolderSource(path, fps)
        elif not path.exists():
            raise SourceError(f"{path}: no such file or folder (expected a video file, an "
                              "image folder, a camera index or a stream URL)")
        else:
            from stt_bench.datasets.video import open_capture

            cap = open_capture(path)
            if cap is None:
                raise SourceError(f"{path}: cannot open as a video (not a video file, or a "
                                  "codec OpenCV cannot decode; expected mp4 / avi / mkv)")
            opened = _CaptureSource(cap, str(path), "file")
    if fps:
        opened.fps = fps
    return opened


def first_frame(source: str | int | Path, *, fps: float | None = None) -> np.ndarray:
    """The first frame of ``source`` as RGB (to pick the initial box on)."""
    src = open_source(source, fps=fps)
    try:
        image = src.read()
    finally:
        src.close()
    if image is None:  # pragma: no cover - read() raises for an empty source
        raise SourceError(f"{src.name}: no frame")
    return image


# --- the decoding thread and its two buffers ---------------------------------------------

_Item = tuple[int, float, np.ndarray]  # frame index, capture time, RGB image


class _Fifo:
    """Every frame, in order; the decoder waits while ``depth`` frames are waiting."""

    def __init__(self, depth: int) -> None:
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=max(1, depth))

    def put(self, item: Any, stop: threading.Event) -> None:
        while not stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    def get(self) -> tuple[Any, list[tuple[int, float]]]:
        while True:  # a timeout so that Ctrl-C reaches the caller
            try:
                return self._queue.get(timeout=0.1), []
            except queue.Empty:
                continue


class _Latest:
    """The newest frame only: a new frame replaces one not yet taken (that one is dropped);
    an end or error marker waits behind the newest frame. Frame 0 is never replaced."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._first: Any | None = None
        self._latest: Any | None = None
        self._final: Any | None = None  # _END or an exception, after the frames
        self._dropped: list[tuple[int, float]] = []

    def put(self, item: Any, stop: threading.Event) -> None:
        with self._cond:
            if not isinstance(item, tuple):
                self._final = item
            elif item[0] == 0:
                self._first = item
            else:
                if self._latest is not None:
                    self._dropped.append((self._latest[0], self._latest[1]))
                self._latest = item
            self._cond.notify()

    def get(self) -> tuple[Any, list[tuple[int, float]]]:
        with self._cond:
            while self._first is None and self._latest is None and self._final is None:
                self._cond.wait(timeout=0.1)  # a timeout so that Ctrl-C reaches the caller
            if self._first is not None:
                item, self._first = self._first, None
                return item, []
            if self._latest is not None:
                item, self._latest = self._latest, None
                dropped, self._dropped = self._dropped, []
                return item, dropped
            return self._final, []


class _Decoder:
    """Reads ``source`` in a thread into ``buffer``; with ``pace``, frame k is published no
    sooner than ``t0 + k / pace`` (a simulated camera)."""

    END = object()

    def __init__(self, source: Source, buffer: _Fifo | _Latest, pace: float | None,
                 max_frames: int | None) -> None:
        self.source = source
        self.buffer = buffer
        self.pace = pace
        self.max_frames = max_frames
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._work, daemon=True,
                                       name=f"decode-{source.name}")

    def start(self) -> None:
        self.thread.start()

    def _work(self) -> None:
        t0: float | None = None
        index = 0
        try:
            while not self.stop.is_set() and (self.max_frames is None
                                              or index < self.max_frames):
                image = self.source.read()
                if image is None:
                    break
                now = time.monotonic()
                if self.pace is not None:
                    if t0 is None:
                        t0 = now
                    due = t0 + index / self.pace
                    if due > now:
                        if self.stop.wait(due - now):
                            break
                        now = due  # the simulated camera's capture time
                self.buffer.put((index, now, image), self.stop)
                index += 1
            self.buffer.put(self.END, self.stop)
        except BaseException as exc:  # noqa: BLE001 - handed to the tracking thread
            self.buffer.put(exc, self.stop)
        finally:
            self.source.close()  # in this thread: never while a read() is running

    def items(self) -> Iterator[tuple[_Item, list[tuple[int, float]]]]:
        while True:
            item, dropped = self.buffer.get()
            if item is self.END:
                return
            if isinstance(item, BaseException):
                raise item
            yield item, dropped

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)  # a stuck network read is left to the daemon thread


# --- tracking ----------------------------------------------------------------------------


@dataclass
class LiveResult:
    """One source frame: its box and when it came.

    ``time`` is the monotonic second the frame was decoded / arrived (see the module
    docstring); ``latency`` the tracker's own seconds on it (``init`` on frame 0, ``update``
    after), ``e2e`` from ``time`` to the box being ready; both None for a skipped frame,
    which reports the last box. ``image`` is the RGB frame the tracker saw (None when
    skipped).
    """

    frame: int
    time: float
    box: np.ndarray
    confidence: float | None
    latency: float | None
    skipped: bool
    e2e: float | None
    image: np.ndarray | None = field(default=None, repr=False, compare=False)

    def to_json(self) -> dict[str, Any]:
        """The JSON-lines record (finite numbers only: NaN becomes null)."""
        def num(v: float | None, digits: int) -> float | None:
            return round(float(v), digits) if v is not None and math.isfinite(v) else None

        return {"frame": self.frame, "time": num(self.time, 6),
                "box": [num(v, 3) for v in np.asarray(self.box, dtype=float).reshape(4)],
                "confidence": num(self.confidence, 6),
                "latency_ms": num(None if self.latency is None else self.latency * 1e3, 3),
                "e2e_ms": num(None if self.e2e is None else self.e2e * 1e3, 3),
                "skipped": self.skipped}


BoxLike = np.ndarray | list[float] | tuple[float, float, float, float]


def _as_box(box: Any, where: str) -> np.ndarray:
    arr = np.asarray(box, dtype=np.float64).reshape(-1)
    if arr.shape != (4,) or not np.isfinite(arr).all() or arr[2] <= 0 or arr[3] <= 0:
        raise ValueError(f"{where}: {box!r} is not a box; expected [x, y, w, h] with w, h > 0")
    return arr


def track(source: str | int | Path | Source, tracker: str | Tracker,
          init_box: BoxLike | Callable[[np.ndarray], BoxLike] | None = None, *,
          realtime: bool = False, seed: int = 0, params: Mapping[str, Any] | None = None,
          max_frames: int | None = None, fps: float | None = None,
          depth: int = 8) -> Iterator[LiveResult]:
    """Track one target through ``source``, yielding a :class:`LiveResult` per frame.

    ``tracker``: a registered name (built with ``params`` and ``seed``, closed at the end) or
    a :class:`~stt_bench.tracker.Tracker` (the caller's, left open). ``init_box``:
    ``[x, y, w, h]`` on frame 0 in pixels of the image (0-based, top-left corner), or a
    function of the first RGB frame that returns it (e.g. an interactive selection).
    ``realtime``: the latest-frame policy (module docstring); ``fps`` overrides the source's
    rate; ``max_frames`` stops after that many source frames; ``depth`` bounds the queue of
    the every-frame mode. Closing the generator (or Ctrl-C) stops the decoder.
    """
    if init_box is None:
        raise ValueError("track() needs init_box: [x, y, w, h] on the first frame, or a "
                         "function of the first frame; stt_bench.live.first_frame(source) "
                         "gives that frame to pick the box on")
    if max_frames is not None and max_frames < 1:
        raise ValueError(f"max_frames={max_frames}: expected at least 1")
    own = not isinstance(tracker, Tracker)
    if own:
        from stt_bench.api import load_tracker

        trk = load_tracker(str(tracker), params, seed)
    else:
        if params:
            raise ValueError("params are for a tracker given by name; this one is built")
        trk = tracker  # type: ignore[assignment]
    src: Source | None = None
    decoder: _Decoder | None = None
    try:
        src = open_source(source, fps=fps)
        pace = None if (not realtime or src.live) else src.rate
        buffer: _Fifo | _Latest = _Latest() if realtime else _Fifo(depth)
        decoder = _Decoder(src, buffer, pace, max_frames)
        decoder.start()
        last: np.ndarray | None = None
        for (index, t, image), dropped in decoder.items():
            for d_index, d_time in dropped:  # dropped while the tracker was busy
                yield LiveResult(d_index, d_time, last.copy() if last is not None else
                                 np.full(4, np.nan), None, None, True, None)
            if last is None:
                box = _as_box(init_box(image) if callable(init_box) else init_box,
                              "init_box")
                seconds = timed_init(trk, image, box)
                confidence: float | None = None
            else:
                box, c, seconds = timed_update(trk, image, index)
                confidence = c if math.isfinite(c) else None
            done = time.monotonic()
            last = box
            yield LiveResult(index, t, box.copy(), confidence, seconds, False, done - t, image)
    finally:
        if decoder is not None:
            decoder.close()
        elif src is not None:
            src.close()
        close = getattr(trk, "close", None)
        if own and callable(close):
            close()


# --- outputs -----------------------------------------------------------------------------


class JsonlWriter:
    """One JSON object per line (:meth:`LiveResult.to_json`), flushed after each line so a
    reader at the other end of a pipe sees every frame at once."""

    def __init__(self, stream: IO[str]) -> None:
        self.stream = stream

    @classmethod
    def open(cls, target: str | Path) -> JsonlWriter:
        """``-``: standard output; else a file (created or truncated)."""
        import sys

        if str(target) == "-":
            return cls(sys.stdout)
        return cls(open(target, "w", encoding="utf-8"))  # noqa: SIM115 - closed by close()

    def write(self, result: LiveResult) -> None:
        self.stream.write(json.dumps(result.to_json(), allow_nan=False) + "\n")
        self.stream.flush()

    def close(self) -> None:
        import sys

        if self.stream not in (sys.stdout, sys.stderr):
            self.stream.close()


def _draw(image: np.ndarray, result: LiveResult, rate: float | None) -> np.ndarray:
    """BGR copy of ``image`` with the box and a status line (tracker FPS, e2e, frame)."""
    import cv2

    bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    h = bgr.shape[0]
    thick = max(1, round(h / 360))
    box = np.asarray(result.box, dtype=float)
    if np.isfinite(box).all():
        x, y, w, hh = (round(v) for v in box)
        colour = (0, 165, 255) if result.skipped else (0, 220, 0)
        cv2.rectangle(bgr, (x, y), (x + w, y + hh), colour, thick)
    parts = [f"frame {result.frame}"]
    if result.skipped:
        parts.append("skipped")
    else:
        if result.latency and result.frame > 0:
            parts.append(f"tracker {1.0 / result.latency:.0f} fps")
        if result.e2e is not None:
            parts.append(f"e2e {result.e2e * 1e3:.0f} ms")
    if rate is not None:
        parts.append(f"tracked {rate:.1f} frames/s")
    scale = max(0.4, h / 900)
    org = (8, int(24 * scale) + 4)
    text = "  ".join(parts)
    cv2.putText(bgr, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), thick + 2,
                cv2.LINE_AA)
    cv2.putText(bgr, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), thick,
                cv2.LINE_AA)
    return bgr


class OverlayWriter:
    """An mp4 (``mp4v``) of the tracked frames with the box and the FPS drawn, one video
    frame per source frame at ``fps``: a skipped frame repeats the last tracked image with
    the box in orange. With ``threaded``, drawing and encoding run in a thread (a bounded
    queue of 32 frames; :meth:`add` waits when it is full)."""

    def __init__(self, path: str | Path, fps: float, *, threaded: bool = False) -> None:
        self.path = Path(path)
        self.fps = float(fps)
        self.frames = 0
        self._writer: Any | None = None
        self._last: np.ndarray | None = None
        self._done: list[float] = []  # capture times of tracked frames, for the rate
        self._start: float | None = None
        self._error: BaseException | None = None
        self._queue: queue.Queue[Any] | None = None
        self._thread: threading.Thread | None = None
        if threaded:
            self._queue = queue.Queue(maxsize=32)
            self._thread = threading.Thread(target=self._work, daemon=True, name="overlay")
            self._thread.start()

    def add(self, result: LiveResult, image: np.ndarray | None = None) -> None:
        """Write ``result`` on ``image`` (default ``result.image``; a skipped frame with none
        repeats the last tracked image)."""
        if self._error is not None:
            raise self._error
        if self._queue is not None:
            self._queue.put((result, image))
        else:
            self._write(result, image)

    def _work(self) -> None:
        assert self._queue is not None
        while True:
            entry = self._queue.get()
            if entry is None:
                return
            if self._error is None:
                try:
                    self._write(*entry)
                except BaseException as exc:  # noqa: BLE001 - reported by add() / close()
                    self._error = exc

    def _write(self, result: LiveResult, image: np.ndarray | None) -> None:
        import cv2

        image = image if image is not None else result.image
        if image is None:
            image = self._last
        if image is None:
            return  # nothing tracked yet to show
        if not result.skipped:
            self._last = image
            self._done.append(result.time)
        # frames tracked in the last second of capture time, once a second has passed
        self._done = [t for t in self._done if t > result.time - 1.0]
        if self._start is None:
            self._start = result.time
        rate = float(len(self._done)) if result.time - self._start >= 1.0 else None
        frame = _draw(image, result, rate)
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            h, w = frame.shape[:2]
            self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"),
                                           self.fps, (w, h))
            if not self._writer.isOpened():
                self._writer = None
                raise OSError(f"{self.path}: cannot write an mp4 (mp4v) video there")
        self._writer.write(frame)
        self.frames += 1

    def close(self) -> None:
        if self._thread is not None and self._queue is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def __enter__(self) -> OverlayWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_overlay(path: str | Path, results: Iterable[LiveResult], fps: float,
                  frames: Iterable[np.ndarray] | None = None) -> int:
    """Write ``results`` (with their images, or ``frames`` in the same order) as an overlay
    mp4 at ``fps``; returns the number of video frames written."""
    images: Iterator[np.ndarray | None] = iter(frames) if frames is not None else iter(())
    with OverlayWriter(path, fps) as writer:
        for result in results:
            writer.add(result, next(images, None) if frames is not None else None)
        return writer.frames


# --- summary -----------------------------------------------------------------------------


def _percentiles(values: list[float]) -> tuple[float, float, float]:
    if not values:
        return (math.nan, math.nan, math.nan)
    p = np.percentile(np.asarray(values) * 1e3, [50, 95, 99])
    return (float(p[0]), float(p[1]), float(p[2]))


@dataclass
class LiveSummary:
    """Frames seen / tracked / skipped and latency percentiles (ms) of the updates
    (frame 0's ``init`` is reported on its own)."""

    source: str
    frames: int
    tracked: int
    skipped: int
    seconds: float  # first capture to last box
    init_ms: float
    latency_ms: tuple[float, float, float]  # p50, p95, p99 of the tracker's update time
    e2e_ms: tuple[float, float, float]  # p50, p95, p99 of capture -> box

    def format(self) -> str:
        def trio(v: tuple[float, float, float]) -> str:
            return "p50 {:.1f} / p95 {:.1f} / p99 {:.1f} ms".format(*v)

        rate = self.tracked / self.seconds if self.seconds > 0 else math.nan
        return (f"{self.source}: {self.frames} frames, {self.tracked} tracked, "
                f"{self.skipped} skipped in {self.seconds:.2f} s ({rate:.1f} tracked/s); "
                f"init {self.init_ms:.1f} ms\n"
                f"  tracker update {trio(self.latency_ms)}\n"
                f"  end to end     {trio(self.e2e_ms)}")


class LiveStats:
    """Accumulates results as they stream (:meth:`add`) into a :class:`LiveSummary`."""

    def __init__(self, source: str = "") -> None:
        self.source = source
        self.frames = 0
        self.skipped = 0
        self.latency: list[float] = []
        self.e2e: list[float] = []
        self.init = math.nan
        self.first_time: float | None = None
        self.last_done: float | None = None

    def add(self, result: LiveResult) -> None:
        self.frames += 1
        if self.first_time is None:
            self.first_time = result.time
        if result.skipped:
            self.skipped += 1
            return
        assert result.latency is not None and result.e2e is not None
        if result.frame == 0:  # init, reported on its own
            self.init = result.latency
        else:
            self.latency.append(result.latency)
            self.e2e.append(result.e2e)
        self.last_done = result.time + result.e2e

    def summary(self) -> LiveSummary:
        seconds = ((self.last_done - self.first_time)
                   if self.last_done is not None and self.first_time is not None else 0.0)
        return LiveSummary(self.source, self.frames, self.frames - self.skipped, self.skipped,
                           seconds, self.init * 1e3, _percentiles(self.latency),
                           _percentiles(self.e2e))


def summarize(results: Iterable[LiveResult], source: str = "") -> LiveSummary:
    """The :class:`LiveSummary` of finished results."""
    stats = LiveStats(source)
    for r in results:
        stats.add(r)
    return stats.summary()

