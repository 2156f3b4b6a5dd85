"""Live tracking: one target in a video file, a camera, a stream URL or an image folder.

:func:`track` is a generator of :class:`LiveResult`, one per source frame, in frame order.
Frames are decoded (and converted BGR -> RGB) in a background thread in both modes; the
tracker runs in the caller's thread and is timed by :func:`stt_bench.execution.loop.timed_init` /
:func:`~stt_bench.execution.loop.timed_update`, as everywhere else.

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

import math
import queue
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stt_bench.boxes import valid_box
from stt_bench.contract.tracker import Tracker, close_tracker
from stt_bench.execution.loop import timed_init, timed_update
from stt_bench.live.sources import Source, open_source

__all__ = ["BoxLike", "LiveResult", "track"]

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
    #: the source frame whose update last changed the tracker's model (its weights), where
    #: the tracker says (``Tracker.weights_frame``); None otherwise
    weights_frame: int | None = None

    def to_json(self) -> dict[str, Any]:
        """The JSON-lines record (finite numbers only: NaN becomes null)."""
        def num(v: float | None, digits: int) -> float | None:
            return round(float(v), digits) if v is not None and math.isfinite(v) else None

        return {"frame": self.frame, "time": num(self.time, 6),
                "box": [num(v, 3) for v in np.asarray(self.box, dtype=float).reshape(4)],
                "confidence": num(self.confidence, 6),
                "latency_ms": num(None if self.latency is None else self.latency * 1e3, 3),
                "e2e_ms": num(None if self.e2e is None else self.e2e * 1e3, 3),
                "skipped": self.skipped, "weights_frame": self.weights_frame}


def _weights_source_frame(tracker: Any, called: list[int]) -> int | None:
    """The source frame of the tracker's ``weights_frame`` (counted in its own calls since
    ``init``: with the latest-frame policy, source frames are skipped between calls)."""
    k = getattr(tracker, "weights_frame", None)
    if not isinstance(k, int) or not 0 <= k < len(called):
        return None
    return called[k]


BoxLike = np.ndarray | list[float] | tuple[float, float, float, float]


def _as_box(box: Any, where: str) -> np.ndarray:
    """``box`` as a float64 [x, y, w, h], or a ValueError naming ``where`` and the value."""
    if not valid_box(box):
        raise ValueError(f"{where}: {box!r} is not a box; expected [x, y, w, h] with w, h > 0")
    return np.asarray(box, dtype=np.float64).reshape(-1)


def track(source: str | int | Path | Source, tracker: str | Tracker,
          init_box: BoxLike | Callable[[np.ndarray], BoxLike] | None = None, *,
          realtime: bool = False, seed: int = 0, params: Mapping[str, Any] | None = None,
          max_frames: int | None = None, fps: float | None = None,
          depth: int = 8) -> Iterator[LiveResult]:
    """Track one target through ``source``, yielding a :class:`LiveResult` per frame.

    ``tracker``: a registered name (built with ``params`` and ``seed``, closed at the end) or
    a :class:`~stt_bench.contract.tracker.Tracker` (the caller's, left open). ``init_box``:
    ``[x, y, w, h]`` on frame 0 in pixels of the image (0-based, top-left corner), or a
    function of the first RGB frame that returns it (e.g. an interactive selection).
    ``realtime``: the latest-frame policy (module docstring); ``fps`` overrides the source's
    rate; ``max_frames`` stops after that many source frames; ``depth`` bounds the queue of
    the every-frame mode. Closing the generator (or Ctrl-C) stops the decoder.
    """
    if init_box is None:
        raise ValueError("track() needs init_box: [x, y, w, h] on the first frame, or a "
                         "function of the first frame; stt_bench.live.sources.first_frame(source) "
                         "gives that frame to pick the box on")
    if max_frames is not None and max_frames < 1:
        raise ValueError(f"max_frames={max_frames}: expected at least 1")
    own = not isinstance(tracker, Tracker)
    if own:
        from stt_bench.registry import default_registry

        trk = default_registry().make_tracker(str(tracker), dict(params or {}), seed)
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
        called: list[int] = []  # source frame of each tracker call (init first)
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
            called.append(index)
            yield LiveResult(index, t, box.copy(), confidence, seconds, False, done - t, image,
                             _weights_source_frame(trk, called))
    finally:
        if decoder is not None:
            decoder.close()
        elif src is not None:
            src.close()
        if own:
            close_tracker(trk)
