"""Live sources: video files, cameras, stream URLs and image folders, as RGB frames."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from stt_bench.errors import SourceError

__all__ = ["DEFAULT_FPS", "Source", "SourceError", "first_frame", "open_source"]


#: The rate assumed for a source that states none (a folder of images, some streams).
DEFAULT_FPS = 30.0

# A file may end a frame or two before its header's count (edit lists, B-frames); ending
# sooner than this many frames short is a truncated or corrupt file.
_SHORT_TOLERANCE = 2
_SHORT_FRACTION = 0.05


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
        from stt_bench.errors import DatasetError
        from stt_bench.media.images import read_rgb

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
    from stt_bench.media.video import quiet_opencv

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
            from stt_bench.media.video import open_capture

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
