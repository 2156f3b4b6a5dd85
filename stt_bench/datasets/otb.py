"""OTB layout: one folder per sequence holding ``groundtruth_rect*.txt`` and its frames.

Loading reads the ground truth, lists (never decodes) the frames and reads the first frame's
header for the image size. Every quirk of the published OTB-100 copies is handled: mixed
delimiters, CRLF, missing final newline (by the file reading every layout shares,
:mod:`stt_bench.datasets.fileio`), and here frame ranges that do not start at image 1 (David,
BlurCar1, ...), folders with more images than annotations (Diving), multi-target folders
(Jogging, Skating2, Human4) and Tiger1, whose OPE segment starts at frame 6. The STT layout
reads its sequence folders with :func:`load_otb_folder`.

Coordinates are kept exactly as the files give them (OTB: 1-based pixels); results are written
and evaluated in the same convention, as the OTB toolkit does.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from stt_bench.datasets.base import Dataset, DatasetError, Sequence
from stt_bench.datasets.fileio import (
    GROUND_TRUTH,
    assemble,
    check_root,
    dataset_warning,
    find_sequence_folders,
    frame_names,
    image_size,
    read_attributes_file,
    read_number_table,
    read_text,
)
from stt_bench.datasets.otb100_table import OTB_ATTRIBUTES, Otb100Entry, is_otb100_folder
from stt_bench.datasets.otb100_table import lookup_folder as _table_entry
from stt_bench.media.video import VideoFrames, find_video, video_frames_for

__all__ = [
    "FRAME_ATTRIBUTES_FILE",
    "GT_PREFIX",
    "OTB_ATTRIBUTES",
    "OTB_BOXES",
    "gt_files",
    "load_otb",
    "load_otb_folder",
    "parse_ground_truth",
]

GT_PREFIX = "groundtruth_rect"
FRAME_ATTRIBUTES_FILE = "frame_attributes.csv"

_TABLE_SOURCE = "the OTB-100 table"
#: ``groundtruth_rect*.txt``: 4 numbers on every line.
OTB_BOXES = replace(GROUND_TRUTH, columns=lambda count: count == 4)


# --- files -------------------------------------------------------------------------------


def parse_ground_truth(path: Path) -> np.ndarray:
    """OTB ground truth as an N x 4 float64 array ``[x, y, w, h]`` (NaN / zero rows kept)."""
    return np.asarray(read_number_table(path, OTB_BOXES), dtype=np.float64).reshape(-1, 4)


def _read_frame_attributes(path: Path, n: int) -> dict[str, np.ndarray]:
    """Per-frame labels: a header of codes, then one 0/1 row per frame (missing rows: 0)."""
    rows = read_text(path).splitlines()
    while rows and not rows[-1].strip():
        rows.pop()
    if not rows:
        return {}
    codes = [c.strip().upper() for c in re.split(r"[,;\s]+", rows[0].strip()) if c.strip()]
    out = np.zeros((n, len(codes)), dtype=bool)
    for lineno, line in enumerate(rows[1:], start=2):
        cells = [c for c in re.split(r"[,;\s]+", line.strip()) if c]
        if len(cells) != len(codes) or any(c not in ("0", "1") for c in cells):
            raise DatasetError(f"{path}:{lineno}: {line.strip()!r}; expected {len(codes)} "
                               f"values 0 or 1 (one per code of the header: {' '.join(codes)})")
        if lineno - 2 >= n:
            raise DatasetError(f"{path}:{lineno}: more frame rows than the {n} ground-truth "
                               "rows; expected one row per frame")
        out[lineno - 2] = [c == "1" for c in cells]
    return {code: out[:, j].copy() for j, code in enumerate(codes)}


@dataclass
class _Cfg:
    start: int | None = None
    end: int | None = None
    attributes: tuple[str, ...] = ()


def _read_cfg_json(path: Path) -> _Cfg:
    """The OTB python port's per-sequence cfg.json (startFrame, endFrame, attributes)."""
    try:
        data = json.loads(read_text(path))
    except DatasetError:
        raise  # unreadable or not UTF-8: read_text's line already names the file
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg}); expected the "
                           "OTB python port's cfg.json") from None
    except (RecursionError, ValueError) as exc:  # nested too deeply, a 5000-digit integer
        raise DatasetError(f"{path}: not readable JSON ({str(exc).splitlines()[0]}); expected "
                           "the OTB python port's cfg.json") from None
    if not isinstance(data, dict):
        raise DatasetError(f"{path}:1: expected a JSON object with startFrame / endFrame")
    cfg = _Cfg()
    for key in ("startFrame", "endFrame"):
        if key in data:
            value = data[key]
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise DatasetError(f"{path}: {key} is {value!r}; expected a frame number >= 0")
            setattr(cfg, "start" if key == "startFrame" else "end", value)
    attrs = data.get("attributes", [])
    if not isinstance(attrs, list) or not all(isinstance(a, str) for a in attrs):
        raise DatasetError(f"{path}: attributes is {attrs!r}; expected a list of codes")
    cfg.attributes = tuple(a.strip().upper() for a in attrs if a.strip())
    return cfg


# --- sequences ---------------------------------------------------------------------------


def gt_files(folder: Path) -> list[Path]:
    """The ``groundtruth_rect*.txt`` files of a folder (one per target), sorted by name."""
    try:
        with os.scandir(folder) as it:
            found = [Path(e.path) for e in it if e.is_file()
                     and e.name.lower().startswith(GT_PREFIX) and e.name.lower().endswith(".txt")]
    except OSError:
        return []
    return sorted(found, key=lambda p: p.name.lower())


def _target_suffix(gt: Path) -> str:
    """'' for groundtruth_rect.txt, '2' for groundtruth_rect.2.txt (or _2, -2)."""
    return gt.name[len(GT_PREFIX):-len(".txt")].lstrip("._- ")


def _target_aliases(base: str, suffix: str) -> tuple[str, ...]:
    # pytracking (Jogging_1), got10k (Jogging.1), vot-toolkit (Jogging1)
    return (f"{base}_{suffix}", f"{base}.{suffix}", f"{base}{suffix}")


@dataclass
class _Options:
    use_table: bool = True
    layout: str = "otb"
    attribute_vocabulary: frozenset[str] | None = None
    notes: list[str] = field(default_factory=list)


def _select_range(frame_dir: Path, frames: list[tuple[int | None, str]], lo: int,
                  hi: int | None, source: str) -> list[str]:
    sel = [p for num, p in frames if num is not None and num >= lo and (hi is None or num <= hi)]
    if not sel:
        nums = [num for num, _ in frames if num is not None]
        have = f"numbered {min(nums)}-{max(nums)}" if nums else "without frame numbers"
        span = f"{lo}-{hi}" if hi is not None else f"from {lo}"
        plural = "s are" if len(frames) != 1 else " is"
        hint = ("; a folder that is not OTB-100's needs otb100_table = false in its "
                "datasets.toml entry" if source == _TABLE_SOURCE else "")
        raise DatasetError(f"{frame_dir}: no image numbered {span} ({source} says ground-truth "
                           f"row 1 is image {lo}); its {len(frames)} image{plural} {have}{hint}")
    return sel


def load_otb_folder(folder: Path, *, use_table: bool = True, layout: str = "otb",
                    vocabulary: Iterable[str] | None = None) -> list[Sequence]:
    """The sequences of one OTB-layout folder (one per ground-truth file, usually one)."""
    opts = _Options(use_table=use_table, layout=layout,
                    attribute_vocabulary=frozenset(vocabulary) if vocabulary else None)
    return _load_folder(folder, opts)


def _load_folder(folder: Path, opts: _Options) -> list[Sequence]:
    gts = gt_files(folder)
    table_folder = opts.use_table and is_otb100_folder(folder.name)
    cfg_path = folder / "cfg.json"
    cfg = _read_cfg_json(cfg_path) if cfg_path.is_file() else None
    attrs_path = folder / "attrs.txt"
    file_attrs = (read_attributes_file(attrs_path, opts.attribute_vocabulary)
                  if attrs_path.is_file() else ())
    frames_cache: tuple[Path, list[tuple[int | None, str]]] | None = None
    out: list[Sequence] = []
    for gt in gts:
        entry = _table_entry(folder.name, gt.name) if table_folder else None
        suffix = _target_suffix(gt)
        if table_folder and entry is None and suffix.isdigit():
            continue  # e.g. Human4's target 1: not part of OTB-100 (its file is empty there)
        if not read_text(gt).strip():
            dataset_warning(f"{gt}: empty ground-truth file; skipped")
            continue
        if frames_cache is None or entry is not None:
            prefer = (entry.img_dir,) if entry is not None else ()
            frames_cache = frame_names(folder, prefer)
        out.append(_make_sequence(folder, gt, suffix, entry, cfg, file_attrs, frames_cache, opts))
    return out


def _make_sequence(folder: Path, gt: Path, suffix: str, entry: Otb100Entry | None,
                   cfg: _Cfg | None, file_attrs: tuple[str, ...],
                   frames_info: tuple[Path, list[tuple[int | None, str]]],
                   opts: _Options) -> Sequence:
    """The sequence of one ground-truth file: its name, the frames of its rows, the OPE
    segment (Tiger1), attributes, per-frame labels and the image size."""
    boxes = parse_ground_truth(gt)
    n = len(boxes)
    frame_dir = frames_info[0]
    if entry is not None:
        name, aliases = entry.name, entry.aliases
    else:
        name = f"{folder.name}-{suffix}" if suffix else folder.name
        aliases = _target_aliases(folder.name, suffix) if suffix else ()
    sel = _select_frames(folder, gt, n, entry, cfg, frames_info)
    _match_rows(sel, gt, name, n, frame_dir)
    meta: dict[str, object] = {"layout": opts.layout, "folder": str(folder), "gt_file": str(gt),
                               "origin": 1, "otb100": entry is not None}
    if sel.video is not None:
        meta["video"] = str(sel.video)
    init_omit: tuple[tuple[int, int], ...] = ()
    if entry is not None:
        boxes, init_omit = _ope_segment(entry, boxes, sel, meta)
    attributes = _attributes(folder, entry, cfg, file_attrs, opts)
    frame_attrs: dict[str, np.ndarray] = {}
    fa_path = folder / FRAME_ATTRIBUTES_FILE
    if fa_path.is_file():
        frame_attrs = _read_frame_attributes(fa_path, len(boxes))
    if isinstance(sel.frames, VideoFrames):
        paths: list[Path] | VideoFrames = sel.frames
        size = sel.frames.size
    else:
        paths = [frame_dir / f for f in sel.frames]
        size = image_size(paths[0]) if paths else None
    return Sequence(
        name=name, frames=paths, ground_truth=boxes, attributes=tuple(attributes),
        frame_attributes=frame_attrs, init_omit=init_omit, start_frame=sel.start_frame,
        image_size=size, aliases=tuple(aliases), meta=meta,
    )


@dataclass
class _Selection:
    """The frames of a sequence's ground-truth rows, and what says where they start."""

    frames: list[str] | VideoFrames  # image names in the frame folder, or a video's frames
    start_frame: int = 1  # the image number of ground-truth row 1
    source: str = ""  # what gave the range (the OTB-100 table, a cfg.json); "": no range
    video: Path | None = None  # the video file the frames come from, if any


def _select_frames(folder: Path, gt: Path, n: int, entry: Otb100Entry | None,
                   cfg: _Cfg | None,
                   frames_info: tuple[Path, list[tuple[int | None, str]]]) -> _Selection:
    """The frames of the ``n`` rows of ``gt``: the range the OTB-100 table or a cfg.json
    gives (David starts at image 300), else every image; a video file's frames when the
    folder holds no images."""
    frame_dir, frames = frames_info
    if entry is not None:
        sel = _Selection([], entry.start, _TABLE_SOURCE)
        if frames:
            sel.frames = _select_range(frame_dir, frames, entry.start, entry.end, sel.source)
    elif cfg is not None and cfg.start is not None:
        sel = _Selection([], cfg.start, str(folder / "cfg.json"))
        if frames:
            sel.frames = _select_range(frame_dir, frames, cfg.start, cfg.end, sel.source)
    else:
        sel = _Selection([p for _, p in frames])
    sel.video = None if frames else find_video(folder)
    if sel.video is not None:  # a video file instead of an image folder: frames by index
        last = entry.end if entry is not None else (cfg.end if cfg is not None and sel.source
                                                    else None)
        sel.frames = video_frames_for(sel.video, gt, n, sel.start_frame, last, sel.source)
    return sel


def _match_rows(sel: _Selection, gt: Path, name: str, n: int, frame_dir: Path) -> None:
    """One frame per ground-truth row: fewer frames is an error naming the first row
    without one; more (Diving's folder) are cut to the rows, said once."""
    count = len(sel.frames)
    if sel.frames and count < n:
        where = f" in the range {sel.source} gives" if sel.source else ""
        raise DatasetError(f"{gt}:{count + 1}: ground-truth row {count + 1} has "
                           f"no image: {frame_dir} holds {count} images{where} for "
                           f"{n} rows; expected one image per row")
    if count > n:
        dataset_warning(f"{name}: {frame_dir} holds {count} images for {n} ground-truth "
                        f"rows; using the first {n}")
        sel.frames = sel.frames[:n]


def _ope_segment(entry: Otb100Entry, boxes: np.ndarray, sel: _Selection,
                 meta: dict[str, object]) -> tuple[np.ndarray, tuple[tuple[int, int], ...]]:
    """An OTB-100 sequence's OPE rows and its initOmit spans (1-based rows of that segment):
    Tiger1's frames 1-5 are never a start, so OPE begins at frame 6."""
    n = len(boxes)
    skip = entry.ope_start - entry.start
    if skip > 0 and n > skip:
        boxes = boxes[skip:]
        sel.frames = sel.frames[skip:]
        sel.start_frame = entry.ope_start
        meta["ope_trimmed_frames"] = skip
    m = len(boxes)
    spans = []
    for a, b in entry.init_omit:
        ra, rb = max(a - sel.start_frame + 1, 1), min(b - sel.start_frame + 1, m)
        if ra <= rb:
            spans.append((ra, rb))
    return boxes, tuple(spans)


def _attributes(folder: Path, entry: Otb100Entry | None, cfg: _Cfg | None,
                file_attrs: tuple[str, ...], opts: _Options) -> tuple[str, ...]:
    """The table's attributes, else cfg.json's, else attrs.txt's; checked against the
    layout's codes (STT's 8) when it has a vocabulary."""
    if entry is not None:
        attributes = entry.attributes
    elif cfg is not None and cfg.attributes:
        attributes = cfg.attributes
    else:
        attributes = file_attrs
    if opts.attribute_vocabulary is not None:
        bad = [a for a in attributes if a not in opts.attribute_vocabulary]
        if bad:
            raise DatasetError(f"{folder / 'cfg.json'}: unknown attribute {bad[0]!r}; expected "
                               f"codes from {', '.join(sorted(opts.attribute_vocabulary))}")
    return attributes


# --- datasets ----------------------------------------------------------------------------


def load_otb(root: Path | None, *, name: str = "otb", use_table: bool = True,
             precision_threshold: float = 20.0, attributes: Path | None = None,
             description: str = "") -> Dataset:
    """Every OTB-layout sequence under ``root`` (folders holding ``groundtruth_rect*.txt``).

    ``use_table`` applies the built-in OTB-100 table to folders named like OTB-100 sequences;
    ``attributes`` is an optional dataset-wide attribute table (relative paths: to ``root``).
    """
    root = check_root(root, name)
    folders = find_sequence_folders(root, lambda p: bool(gt_files(p)))
    if not folders:
        raise DatasetError(f"{root}: no sequence found for dataset {name!r}; expected folders "
                           "holding groundtruth_rect.txt (OTB layout), e.g. "
                           f"{root / 'Basketball' / 'groundtruth_rect.txt'}")
    opts = _Options(use_table=use_table, layout="otb")
    loaded = [(f, _load_folder(f, opts)) for f in folders]
    return assemble(root, name, loaded, precision_threshold=precision_threshold,
                    attribute_names=OTB_ATTRIBUTES, attributes=attributes, vocabulary=None,
                    description=description or "OTB layout (OTB-100 table built in)")
