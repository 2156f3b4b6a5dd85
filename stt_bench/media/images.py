"""Reading one image (or one video frame) as an RGB array, with one clear error for a file
that is missing, empty or not an image."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from stt_bench.media.video import VideoFrame
from stt_bench.errors import DatasetError

__all__ = ["read_rgb"]


def read_rgb(path: Path | VideoFrame) -> np.ndarray:
    """Decode one frame as an H x W x 3 uint8 RGB array, or raise DatasetError naming it."""
    reader = getattr(path, "read_rgb", None)
    if reader is not None:  # a frame of a video file (datasets/video.py): it decodes itself
        return reader()
    import cv2  # local: keeps `import stt_bench` light

    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read image ({exc.strerror or exc})") from None
    # A JPEG cut short still decodes (libjpeg fills the rest with grey and only warns on
    # stderr): silent garbage, so a missing end-of-image marker is an error.
    if data[:2].tobytes() == b"\xff\xd8" and b"\xff\xd9" not in data[-64:].tobytes():
        raise DatasetError(f"{path}: truncated JPEG (no end-of-image marker); re-extract the "
                           "frame")
    # Grey and 16-bit images are read as 8-bit RGB (IMREAD_COLOR), the trackers' contract.
    image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if image is None:
        raise DatasetError(f"{path}: cannot decode image (missing, empty or not an image file)")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
