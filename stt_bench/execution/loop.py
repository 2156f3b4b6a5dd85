"""The one timed frame loop: frames from a prefetch thread, the clock around the tracker only.

Every offline timing of a tracker uses this module: the runner's experiments, the trainers'
evaluation on held-out video and the benchmarks. (Live tracking and the TraX server time
``update`` with the same clock in their own loops, since their frames arrive from a source or
a client instead of a prefetch queue.) Decoding never runs inside the timed region
(a background thread fills a bounded queue); ``time.perf_counter`` wraps ``init`` and each
``update`` and nothing else. A tracker that runs elsewhere and knows its own time better
(TraX: the protocol's round trip) sets ``reported_time`` after each call, and that is used.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from stt_bench.contract.tracker import Tracker
from stt_bench.datasets.base import Sequence

__all__ = ["FramePrefetcher", "TrackOutput", "TrackerError", "as_box", "preload_frames",
           "timed_init", "timed_update", "track_frames", "track_sequence"]


class FramePrefetcher:
    """Decode a sequence's frames ``start``, ``start + 1``, ... in a background thread.

    Decoding therefore never runs inside the timed region; ``depth`` bounds the memory held
    (a 1920x1080 RGB frame is 6 MB).
    """

    _END = object()

    def __init__(self, sequence: Sequence, depth: int = 8, start: int = 0) -> None:
        self.sequence = sequence
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=max(1, depth))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._work, args=(start,), daemon=True,
                                        name=f"prefetch-{sequence.name}")
        self._thread.start()

    def _work(self, start: int) -> None:
        try:
            shape = None
            for index in range(start, len(self.sequence)):
                frame = self.sequence.frame(index)
                shape = _same_size(self.sequence, index, frame, shape)
                while not self._stop.is_set():
                    try:
                        self._queue.put(frame, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if self._stop.is_set():
                    return
            self._queue.put(self._END)
        except BaseException as exc:  # noqa: BLE001 - handed to the consumer
            self._queue.put(exc)

    def __iter__(self) -> Iterator[np.ndarray]:
        while True:
            item = self._queue.get()
            if item is self._END:
                return
            if isinstance(item, BaseException):
                raise item
            yield item

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def __enter__(self) -> FramePrefetcher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _same_size(sequence: Sequence, index: int, frame: np.ndarray,
               shape: tuple[int, ...] | None) -> tuple[int, ...]:
    """The sequence's frame shape so far; a frame of another size is a DatasetError naming
    its file (trackers assume one frame size per sequence)."""
    if shape is None or frame.shape == shape:
        return frame.shape
    from stt_bench.datasets.base import DatasetError

    where = sequence.frames[index] if sequence.frames else index + 1
    raise DatasetError(
        f"{where}: frame {index + 1} of {sequence.name!r} is {frame.shape[1]}x"
        f"{frame.shape[0]}, the sequence's frames before it are {shape[1]}x{shape[0]}")


def preload_frames(sequence: Sequence, budget_bytes: float) -> list[np.ndarray] | None:
    """Every frame of ``sequence`` decoded now, before any clock starts, or None (nothing
    kept) when they would hold more than ``budget_bytes``, judged by the first frame."""
    n = len(sequence)
    if n == 0 or budget_bytes <= 0:
        return None
    first = sequence.frame(0)
    if first.nbytes * n > budget_bytes:
        return None
    frames = [first]
    shape = first.shape
    for index in range(1, n):
        frames.append(sequence.frame(index))
        shape = _same_size(sequence, index, frames[-1], shape)
    return frames


@dataclass
class TrackOutput:
    boxes: np.ndarray  # N x 4
    times: np.ndarray  # N seconds; [0] = init
    confidences: np.ndarray  # N (NaN where the tracker gave none)


def as_box(result: Any, frame: int | None = None) -> tuple[np.ndarray, float]:
    """(box, confidence) of what ``update`` returned: a box, or a box and a confidence.

    The confidence is NaN where the tracker gave none. Anything else is a TypeError naming the
    1-based frame when ``frame`` (0-based) is given; the one reading of every update result.
    """
    confidence = float("nan")
    if isinstance(result, tuple) and len(result) == 2 and np.ndim(result[1]) == 0:
        result, confidence = result[0], float(result[1])
    where = "" if frame is None else f" on frame {frame + 1}"
    try:
        box = np.asarray(result, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):  # a string, a ragged list, None ...
        raise TypeError(f"update(){where} returned {result!r:.60}; expected a "
                        "box [x, y, w, h] or (box, confidence)") from None
    if box.shape != (4,):
        raise TypeError(f"update(){where} returned {np.shape(result)} values; "
                        "expected a box [x, y, w, h] or (box, confidence)")
    return box, confidence


def _seconds(tracker: Tracker, measured: float) -> float:
    """The tracker's own :attr:`~stt_bench.contract.tracker.Tracker.reported_time` where it
    sets one (an external process over TraX: the protocol's time, without our image
    transfer), else our clock's."""
    reported = getattr(tracker, "reported_time", None)  # duck-typed trackers may lack it
    if isinstance(reported, float | int) and np.isfinite(reported) and reported >= 0:
        return float(reported)
    return measured


class TrackerError(RuntimeError):
    """A tracker's own exception, with the (1-based) frame it was raised on."""

    def __init__(self, frame: int, exc: BaseException) -> None:
        super().__init__(f"on frame {frame + 1}: {type(exc).__name__}: {exc}")
        self.frame = frame


def timed_init(tracker: Tracker, image: np.ndarray, box: np.ndarray, frame: int = 0) -> float:
    """Seconds ``tracker.init`` took (on 0-based ``frame``, for error messages)."""
    start = time.perf_counter()
    try:
        tracker.init(image, np.asarray(box, dtype=np.float64).copy())
    except Exception as exc:  # noqa: BLE001 - re-raised with the frame it happened on
        raise TrackerError(frame, exc) from exc
    return _seconds(tracker, time.perf_counter() - start)


def timed_update(tracker: Tracker, image: np.ndarray, frame: int
                 ) -> tuple[np.ndarray, float, float]:
    """(box, confidence, seconds) of ``tracker.update`` on 0-based ``frame``."""
    start = time.perf_counter()
    try:
        result = tracker.update(image)
    except Exception as exc:  # noqa: BLE001 - re-raised with the frame it happened on
        raise TrackerError(frame, exc) from exc
    seconds = _seconds(tracker, time.perf_counter() - start)
    box, confidence = as_box(result, frame)
    return box, confidence, seconds


def track_frames(tracker: Tracker, frames: Iterable[np.ndarray], init_box: np.ndarray, *,
                 first: int = 0, on_frame: Callable[[], None] | None = None) -> TrackOutput:
    """One pass: ``init`` on the first of ``frames`` with ``init_box``, ``update`` on the rest.

    ``frames`` may be a list in memory or a :class:`FramePrefetcher`; ``first`` numbers the
    frames in error messages.
    """
    boxes: list[np.ndarray] = []
    times: list[float] = []
    conf: list[float] = []
    init_box = np.asarray(init_box, dtype=np.float64).reshape(4)
    for i, image in enumerate(frames):
        if i == 0:
            times.append(timed_init(tracker, image, init_box, first))
            boxes.append(init_box.copy())
            conf.append(float("nan"))
        else:
            box, c, seconds = timed_update(tracker, image, first + i)
            boxes.append(box)
            conf.append(c)
            times.append(seconds)
        if on_frame is not None:
            on_frame()
    return TrackOutput(np.asarray(boxes, dtype=np.float64).reshape(-1, 4),
                       np.asarray(times, dtype=np.float64), np.asarray(conf, dtype=np.float64))


def track_sequence(tracker: Tracker, sequence: Sequence, *, start: int = 0,
                   init_box: np.ndarray | None = None, prefetch: int = 8,
                   on_frame: Callable[[], None] | None = None) -> TrackOutput:
    """Run ``tracker`` over ``sequence`` from 0-based frame ``start`` to its end.

    ``init_box`` defaults to the ground truth of frame ``start`` (SRE passes a perturbed one).
    """
    box = sequence.ground_truth[start] if init_box is None else init_box
    with FramePrefetcher(sequence, depth=prefetch, start=start) as frames:
        return track_frames(tracker, frames, box, first=start, on_frame=on_frame)
