"""VOT layout: ``<root>/<sequence>/groundtruth.txt`` and the frames.

Each ground-truth line is a box (4 numbers ``x, y, w, h``) or a polygon (6 or more numbers,
``x1, y1, x2, y2, ...``; VOT2015-2019 rotated rectangles have 8); a polygon becomes the
axis-aligned box of its corners in ``ground_truth`` (what trackers are given and OPE-style
scores use), and the regions as the file has them are kept in ``meta["regions"]`` (what the
VOT supervised run and analysis use, as vot-toolkit does). Frames are in ``color/``
(VOT2020+), ``img/`` or the sequence folder itself. ``list.txt`` at the root, when present,
names the sequences and their order.
Per-frame tags (``occlusion.tag``, ``illum_change.tag``, ``size_change.tag``,
``motion_change.tag``, ``camera_motion.tag``; ``.label`` in VOT2013) become frame attributes.

Coordinates are kept as VOT gives them: 0-based pixels (OTB's are 1-based). Trackers get and
return boxes in the dataset's own convention, so evaluation is consistent within a dataset.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from stt_bench.boxes import polygon_to_box
from stt_bench.datasets.base import Dataset, DatasetError, Sequence
from stt_bench.datasets.fileio import (
    GROUND_TRUTH,
    assemble,
    check_root,
    dataset_warning,
    find_sequence_folders,
    image_size,
    list_frames,
    read_number_table,
    read_text,
)

__all__ = ["VOT_ATTRIBUTES", "VOT_REGIONS", "VOT_TAGS", "load_vot", "load_vot_sequence",
           "parse_vot_ground_truth", "read_vot_regions"]

VOT_TAGS: dict[str, str] = {
    "occlusion": "OCC",
    "illum_change": "IV",
    "size_change": "SV",
    "motion_change": "MC",
    "camera_motion": "CM",
}
VOT_ATTRIBUTES: dict[str, str] = {
    "OCC": "Occlusion",
    "IV": "Illumination Change",
    "SV": "Size Change",
    "MC": "Motion Change",
    "CM": "Camera Motion",
}
_HINT = ("expected 4 numbers x, y, w, h or a polygon of 3+ corners x1, y1, x2, y2, ... "
         "separated by commas, tabs or spaces")


def _is_region(count: int) -> bool:
    return count == 4 or (count >= 6 and count % 2 == 0)  # a box, or a polygon's corners


#: ``groundtruth.txt``: a box or a polygon on each line, one or the other.
VOT_REGIONS = replace(GROUND_TRUTH, hint=_HINT, columns=_is_region)
_TAGS = replace(GROUND_TRUTH, hint="expected one 0 or 1 per frame")


def read_vot_regions(path: Path) -> np.ndarray | list[list[float]]:
    """VOT ground truth as the file has it: an N x 4 / N x 2k array, or per-row lists where
    boxes and polygons are mixed (NaN rows kept)."""
    text_lines = read_text(path).splitlines()
    for lineno, line in enumerate(text_lines, start=1):
        if line.lstrip().startswith("m"):
            raise DatasetError(f"{path}:{lineno}: a segmentation mask (VOT2020 'm...' line); "
                               f"masks are not supported: {_HINT}")
    return read_number_table(path, VOT_REGIONS)


def parse_vot_ground_truth(path: Path,
                           rows: np.ndarray | list[list[float]] | None = None) -> np.ndarray:
    """VOT ground truth as N x 4 ``[x, y, w, h]`` (polygons converted; NaN rows kept);
    ``rows``: :func:`read_vot_regions` of the file when already read."""
    rows = read_vot_regions(path) if rows is None else rows
    if isinstance(rows, np.ndarray):
        return rows if rows.shape[1] == 4 else polygon_to_box(rows)
    out = np.empty((len(rows), 4), dtype=np.float64)
    for i, row in enumerate(rows):  # boxes and polygons mixed
        out[i] = row if len(row) == 4 else polygon_to_box(np.asarray(row))[0]
    return out


def _read_tag(path: Path, n: int) -> np.ndarray:
    """A VOT per-frame tag file: one 0/1 per line (a shorter file: the rest are 0)."""
    table = read_number_table(path, _TAGS)
    rows = table.tolist() if isinstance(table, np.ndarray) else table
    flags = np.zeros(n, dtype=bool)
    for lineno, row in enumerate(rows, start=1):
        if len(row) != 1 or row[0] not in (0.0, 1.0):
            raise DatasetError(f"{path}:{lineno}: {row}; expected one 0 or 1 per frame")
        if lineno > n:
            raise DatasetError(f"{path}:{lineno}: more lines than the {n} ground-truth rows; "
                               "expected one 0 or 1 per frame")
        flags[lineno - 1] = row[0] == 1.0
    return flags


def load_vot_sequence(folder: Path) -> Sequence:
    """One VOT sequence folder."""
    gt = folder / "groundtruth.txt"
    regions = read_vot_regions(gt)
    boxes = parse_vot_ground_truth(gt, regions)
    n = len(boxes)
    frame_dir, frames = list_frames(folder, ("color", "img"))
    selected = [p for _, p in frames]
    if selected and len(selected) < n:
        raise DatasetError(f"{gt}:{len(selected) + 1}: ground-truth row {len(selected) + 1} has "
                           f"no image: {frame_dir} holds {len(selected)} images for {n} rows; "
                           "expected one image per row")
    if len(selected) > n:
        dataset_warning(f"{folder.name}: {frame_dir} holds {len(selected)} images for {n} "
                        f"ground-truth rows; using the first {n}")
        selected = selected[:n]
    frame_attrs: dict[str, np.ndarray] = {}
    for tag, code in VOT_TAGS.items():
        for ext in (".tag", ".label"):
            tag_path = folder / f"{tag}{ext}"
            if tag_path.is_file():
                frame_attrs[code] = _read_tag(tag_path, n)
                break
    attributes = tuple(code for code, flags in frame_attrs.items() if flags.any())
    return Sequence(
        name=folder.name, frames=selected, ground_truth=boxes, attributes=attributes,
        frame_attributes=frame_attrs, image_size=image_size(selected[0]) if selected else None,
        meta={"layout": "vot", "folder": str(folder), "gt_file": str(gt), "origin": 0,
              **({} if _boxes_only(regions) else {"regions": regions})},
    )


def _boxes_only(rows: np.ndarray | list[list[float]]) -> bool:
    if isinstance(rows, np.ndarray):
        return rows.shape[1] == 4
    return all(len(r) == 4 for r in rows)


def _listed(root: Path, list_file: Path) -> list[Path]:
    folders = []
    for lineno, line in enumerate(read_text(list_file).splitlines(), start=1):
        name = line.strip()
        if not name or name.startswith("#"):
            continue
        folder = root / name
        if not (folder / "groundtruth.txt").is_file():
            raise DatasetError(f"{list_file}:{lineno}: sequence {name!r} has no "
                               f"{folder / 'groundtruth.txt'}; expected one folder per line")
        folders.append(folder)
    return folders


def load_vot(root: Path | None, *, name: str = "vot", precision_threshold: float = 20.0,
             attributes: Path | None = None, description: str = "") -> Dataset:
    """Every VOT-layout sequence under ``root`` (in list.txt order when there is one)."""
    root = check_root(root, name)
    list_file = root / "list.txt"
    if list_file.is_file():
        folders = _listed(root, list_file)
    else:
        folders = find_sequence_folders(root, lambda p: (p / "groundtruth.txt").is_file())
    if not folders:
        raise DatasetError(f"{root}: no sequence found for dataset {name!r}; expected folders "
                           "holding groundtruth.txt (VOT layout), e.g. "
                           f"{root / 'bag' / 'groundtruth.txt'}")
    loaded = [(f, [load_vot_sequence(f)]) for f in folders]
    return assemble(root, name, loaded, precision_threshold=precision_threshold,
                    attribute_names=VOT_ATTRIBUTES, attributes=attributes, vocabulary=None,
                    description=description or "VOT layout (polygons as axis-aligned boxes)")
