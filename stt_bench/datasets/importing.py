"""``stt-bench dataset import``: a video (plus optional ground truth) becomes an OTB-layout
sequence folder."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from stt_bench.datasets.base import DatasetError
from stt_bench.media.video import open_capture

__all__ = ["import_video"]


def _boxes_of(boxes: Path | str | np.ndarray) -> tuple[np.ndarray, str]:
    from stt_bench.datasets.otb import parse_ground_truth

    if isinstance(boxes, str | os.PathLike):
        path = Path(boxes)
        if not path.is_file():
            raise DatasetError(f"{path}: boxes file does not exist")
        return parse_ground_truth(path), str(path)
    arr = np.asarray(boxes, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise DatasetError(f"boxes: an array of shape {arr.shape}; expected N x 4 "
                           "[x, y, w, h] rows")
    return arr, "the boxes given"


def _format_row(row: np.ndarray) -> str:
    return ",".join("NaN" if not np.isfinite(v) else format(float(v), ".10g") for v in row)


def import_video(video: Path | str, boxes: Path | str | np.ndarray, out_dir: Path | str,
                 name: str | None = None, *, quality: int = 95) -> Path:
    """Write ``video`` and its boxes as an OTB-layout sequence ``out_dir/name``.

    ``name`` defaults to the video's file name without extension. Writes
    ``img/0001.jpg`` ... (JPEG at ``quality``) and ``groundtruth_rect.txt`` (one
    ``x,y,w,h`` per line, as given: the coordinates are not converted), first into a hidden
    folder that is renamed at the end, so an interrupted import leaves no half sequence.
    ``boxes`` is a file any OTB ground truth may be (commas, tabs or spaces) or an N x 4
    array; the video must hold exactly N frames. Returns the sequence folder.
    """
    import cv2

    video = Path(video)
    if not video.is_file():
        raise DatasetError(f"{video}: video file does not exist")
    rows, where = _boxes_of(boxes)
    out_dir = Path(out_dir)
    name = name or video.stem
    if not name or "/" in name or name.startswith("."):
        raise DatasetError(f"sequence name {name!r}: expected a plain folder name")
    target = out_dir / name
    if target.exists() and any(target.iterdir()):
        raise DatasetError(f"{target}: already exists and is not empty; remove it or choose "
                           "another --name")
    cap = open_capture(video)
    if cap is None:
        raise DatasetError(f"{video}: cannot open as a video (expected an mp4 / avi / mkv file "
                           "OpenCV can decode)")
    out_dir.mkdir(parents=True, exist_ok=True)
    partial = Path(tempfile.mkdtemp(prefix=f".{name}.partial-", dir=out_dir))
    try:
        img = partial / "img"
        img.mkdir()
        digits = max(4, len(str(len(rows))))
        n = 0
        params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            n += 1
            if n <= len(rows):  # beyond the rows only counted, for the error below
                path = img / f"{n:0{digits}d}.jpg"
                if not cv2.imwrite(str(path), frame, params):
                    raise DatasetError(f"{path}: cannot write the frame")
        if n != len(rows):
            raise DatasetError(f"{video}: holds {n} frames but {where} has {len(rows)} rows; "
                               "expected one box per video frame")
        (partial / "groundtruth_rect.txt").write_text(
            "".join(_format_row(r) + "\n" for r in rows), encoding="utf-8")
        if target.exists():
            target.rmdir()  # empty (checked above)
        partial.rename(target)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    finally:
        cap.release()
    return target
