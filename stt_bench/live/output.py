"""Where live results go: JSON lines and an overlay video."""

from __future__ import annotations

import json
import queue
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

from stt_bench.live.session import LiveResult

__all__ = ["JsonlWriter", "OverlayWriter", "write_overlay"]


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
        if result.weights_frame is not None:
            parts.append(f"weights from frame {result.weights_frame}")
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
