"""Video files as a sequence's frames, and turning a video plus boxes into an OTB folder.

An OTB- or STT-layout sequence folder may hold a video (``Seq/video.mp4`` beside
``groundtruth_rect.txt``) instead of an image folder. Its ``Sequence.frames`` is then a
:class:`VideoFrames`: list-like (``len``, index, slice), each item a :class:`VideoFrame`
reference that :func:`stt_bench.media.images.read_rgb` decodes, so ``Sequence.frame(i)``,
the prefetcher and the runner need no change. One ``cv2.VideoCapture`` is kept open per
``VideoFrames``: reading frames in order costs one decode each, a jump seeks.

The frame count must equal the ground-truth rows (a video is strict where an image folder
is not: a count that differs usually means the boxes belong to another encoding or frame
rate). Loading reads the count from the file's header; only where the header disagrees with
the ground truth are the frames counted one by one (headers can be off by a frame or two).
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Iterator
from collections.abc import Sequence as SequenceABC
from dataclasses import dataclass
from pathlib import Path
from typing import Any, overload

import numpy as np

from stt_bench.errors import DatasetError

__all__ = [
    "VIDEO_EXTENSIONS", "VideoFrame", "VideoFrames", "count_frames", "find_video",
    "open_capture", "quiet_opencv", "video_frames_for",
]


VIDEO_EXTENSIONS = (".mp4", ".avi", ".mkv", ".mov", ".m4v")


# A sequential read is cheaper than a seek for short forward gaps (a seek decodes from the
# previous key frame anyway).
_GRAB_AHEAD = 16


@contextlib.contextmanager
def quiet_opencv() -> Iterator[None]:
    """Silence OpenCV's own log lines (e.g. "can't open camera by index") while opening:
    our error says what went wrong in one line."""
    import cv2

    logging = getattr(getattr(cv2, "utils", None), "logging", None)
    if logging is None:
        yield
        return
    level = logging.getLogLevel()
    logging.setLogLevel(logging.LOG_LEVEL_SILENT)
    try:
        yield
    finally:
        logging.setLogLevel(level)


def open_capture(path: Path | str) -> Any | None:
    """An opened ``cv2.VideoCapture`` of the file ``path``, or None where OpenCV cannot."""
    import cv2

    with quiet_opencv():
        cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        cap.release()
        return None
    return cap


def count_frames(path: Path | str) -> int:
    """The frames a video really holds, counted by reading (grab, no colour conversion)."""
    cap = open_capture(path)
    if cap is None:
        raise DatasetError(f"{path}: cannot open as a video (expected an mp4 / avi / mkv file "
                           "OpenCV can decode)")
    n = 0
    try:
        while cap.grab():
            n += 1
    finally:
        cap.release()
    return n


@dataclass(frozen=True)
class VideoFrame:
    """Frame ``index`` (0-based, in ``video``) of a video-backed sequence."""

    video: VideoFrames
    index: int

    def read_rgb(self) -> np.ndarray:
        return self.video.read(self.index)

    # Path-like as the file that holds the frame: code that checks a sequence's first frame
    # exists (the dask executor's worker check) works unchanged.
    def __fspath__(self) -> str:
        return str(self.video.path)

    def __str__(self) -> str:
        return str(self.video.path)

    def __repr__(self) -> str:
        return f"VideoFrame({str(self.video.path)!r}, frame {self.video.start + self.index + 1})"


class VideoFrames(SequenceABC):  # type: ignore[type-arg]
    """Frames ``start`` .. ``start + count - 1`` (0-based) of the video file ``path``.

    ``read(i)`` decodes frame ``i`` of this range as RGB uint8; thread-safe (one lock per
    object, as the prefetch thread and a caller may share it). Pickles without its capture
    (worker processes open their own).
    """

    def __init__(self, path: Path | str, start: int = 0, count: int | None = None, *,
                 size: tuple[int, int] | None = None, fps: float | None = None) -> None:
        self.path = Path(path)
        self.start = int(start)
        if count is None:
            count = count_frames(self.path) - self.start
        self.count = max(int(count), 0)
        self.size = size  # (width, height)
        self.fps = fps
        self._cap: Any | None = None
        self._next = -1  # file index the capture reads next
        self._lock = threading.Lock()

    # --- list-like ---

    def __len__(self) -> int:
        return self.count

    @overload
    def __getitem__(self, index: int) -> VideoFrame: ...

    @overload
    def __getitem__(self, index: slice) -> VideoFrames: ...

    def __getitem__(self, index: int | slice) -> VideoFrame | VideoFrames:
        if isinstance(index, slice):
            lo, hi, step = index.indices(self.count)
            if step != 1:
                raise ValueError("VideoFrames slices take every frame (step 1)")
            return VideoFrames(self.path, self.start + lo, max(hi - lo, 0), size=self.size,
                               fps=self.fps)
        i = int(index)
        if i < 0:
            i += self.count
        if not 0 <= i < self.count:
            raise IndexError(f"{self.path}: frame index {index} out of range "
                             f"(0..{self.count - 1})")
        return VideoFrame(self, i)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, VideoFrames) and other.path == self.path
                and other.start == self.start and other.count == self.count)

    def __hash__(self) -> int:
        return hash((self.path, self.start, self.count))

    def __repr__(self) -> str:
        return f"VideoFrames({str(self.path)!r}, start={self.start}, count={self.count})"

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.update(_cap=None, _next=-1, _lock=None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()

    # --- decoding ---

    def read(self, index: int) -> np.ndarray:
        """Frame ``index`` (0-based, in this range) as an H x W x 3 uint8 RGB array."""
        import cv2

        if not 0 <= index < self.count:
            raise IndexError(f"{self.path}: frame index {index} out of range "
                             f"(0..{self.count - 1})")
        target = self.start + index
        with self._lock:
            if self._cap is None:
                self._cap = open_capture(self.path)
                self._next = 0
                if self._cap is None:
                    raise DatasetError(f"{self.path}: cannot open as a video (expected an mp4 "
                                       "/ avi / mkv file OpenCV can decode)")
            cap = self._cap
            ok = True
            if not self._next <= target <= self._next + _GRAB_AHEAD:
                ok = cap.set(cv2.CAP_PROP_POS_FRAMES, target)
                self._next = target
            while ok and self._next < target:
                ok = cap.grab()
                self._next += 1
            ok, image = cap.read() if ok else (False, None)
            if not ok or image is None:
                self._release()
                raise DatasetError(f"{self.path}: cannot decode frame {target + 1} (the "
                                   "file is shorter than its ground truth, truncated or "
                                   "corrupt)")
            self._next = target + 1
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)

    def _release(self) -> None:
        if self._cap is not None:
            self._cap.release()
        self._cap = None
        self._next = -1

    def close(self) -> None:
        """Release the cached capture (a later read opens it again)."""
        with self._lock:
            self._release()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self._release()


def find_video(folder: Path) -> Path | None:
    """The video file of a sequence folder: the only one there, or the one named video.*."""
    try:
        with os.scandir(folder) as it:
            found = sorted(Path(e.path) for e in it if e.is_file() and not e.name.startswith(".")
                           and e.name.lower().endswith(VIDEO_EXTENSIONS))
    except OSError:
        return None
    if len(found) <= 1:
        return found[0] if found else None
    named = [p for p in found if p.stem.lower() == "video"]
    if len(named) == 1:
        return named[0]
    raise DatasetError(f"{folder}: holds {len(found)} video files "
                       f"({', '.join(p.name for p in found[:4])}); expected one, or one "
                       "named video.mp4 (or .avi / .mkv)")


def video_frames_for(video: Path, gt: Path, rows: int, first: int = 1, last: int | None = None,
                     source: str = "") -> VideoFrames:
    """The frames of ``video`` for the ``rows`` ground-truth rows of ``gt``.

    Row 1 is video frame ``first`` (1-based; a frame range from the OTB-100 table or a
    cfg.json, named by ``source``); without a range the video must hold exactly ``rows``
    frames, with one it must hold the range's frames for every row.
    """
    import cv2

    cap = open_capture(video)
    if cap is None:
        raise DatasetError(f"{video}: cannot open as a video (expected an mp4 / avi / mkv file "
                           "OpenCV can decode)")
    try:
        header = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        size = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0) or None
    finally:
        cap.release()
    ranged = first != 1 or last is not None
    needed = first - 1 + rows
    have = header
    if (have != needed) if not ranged else (have < needed):
        have = count_frames(video)  # headers can be off by a frame or two: count for real
    if not ranged and have != rows:
        raise DatasetError(f"{video}: holds {have} frames but {gt} has {rows} rows; expected "
                           "one video frame per ground-truth row")
    if ranged:
        end = have if last is None else min(last, have)
        available = max(end - first + 1, 0)
        if available < rows:
            raise DatasetError(f"{video}: holds {have} frames, {available} of them from frame "
                               f"{first} ({source or 'the frame range'} says ground-truth row "
                               f"1 is frame {first}), but {gt} has {rows} rows; expected one "
                               "video frame per row")
    return VideoFrames(video, first - 1, rows, size=size if size[0] > 0 else None, fps=fps)
