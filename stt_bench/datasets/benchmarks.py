"""The public benchmarks' own layouts: GOT-10k, LaSOT, TrackingNet, UAV123 / UAV20L, NfS,
TC-128 and DTB70, each read as it unpacks (``docs/datasets.md`` has each folder tree).

Boxes are ``[x, y, w, h]`` as each benchmark gives them. A folder that is not in the layout
asked for is one :class:`DatasetError` line naming the file or folder that was expected.
Frames flagged absent by the benchmark go to :attr:`Sequence.absent` (the protocols leave
them out); NaN ground-truth rows (UAV123) are kept as NaN.
"""

from __future__ import annotations

import ast
import re
import warnings
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from stt_bench.datasets.base import Dataset, DatasetError, Sequence
from stt_bench.datasets.benchmark_tables import (
    LASOT_ATTRIBUTES,
    LASOT_TEST,
    UAV123_ATTRIBUTES,
    UAV123_SUBSEQUENCES,
)
from stt_bench.datasets.fileio import (
    GROUND_TRUTH,
    assemble,
    check_root,
    dataset_warning,
    image_size,
    list_frames,
    read_attributes_file,
    read_number_table,
    read_text,
)
from stt_bench.datasets.numbers import plain_files
from stt_bench.datasets.table_cache import TableCache

__all__ = ["GOT10K_SERVER", "LAYOUT_LOADERS", "TRACKINGNET_SERVER", "load_dtb70",
           "load_got10k", "load_lasot", "load_nfs", "load_tc128", "load_trackingnet",
           "load_uav123"]

GOT10K_SERVER = "http://got-10k.aitestunion.com"
TRACKINGNET_SERVER = "https://eval.ai/web/challenges/challenge-page/1805"
OTB_CODES = ("IV", "SV", "OCC", "DEF", "MB", "FM", "IPR", "OPR", "OV", "BC", "LR")
DTB70_ATTRIBUTES: dict[str, str] = {
    "SV": "Scale Variation", "ARV": "Aspect Ratio Variation", "OCC": "Occlusion",
    "DEF": "Deformation", "FCM": "Fast Camera Motion", "IPR": "In-Plane Rotation",
    "OPR": "Out-of-Plane Rotation", "OV": "Out-of-View", "BC": "Background Clutter",
    "SOA": "Similar Objects Around", "MB": "Motion Blur",
}



_DIGITS = frozenset("0123456789")


def _range_count(count: int) -> bool:
    return count == 2


#: TC-128's ``<seq>_frames.txt``: one "first,last" line
_RANGE = replace(GROUND_TRUTH, hint="expected first,last frame numbers", columns=_range_count)


# --- shared -----------------------------------------------------------------------------


def _boxes(path: Path) -> np.ndarray:
    """An ``x, y, w, h`` file as N x 4 float64 (NaN rows kept)."""
    return _box_rows(path, read_number_table(path))


def _box_rows(path: Path, rows: np.ndarray | list[list[float]]) -> np.ndarray:
    """The table read from ``path`` as N x 4 boxes (an empty one is an error)."""
    out = np.asarray(rows, dtype=np.float64).reshape(-1, 4)
    if not len(out):
        raise DatasetError(f"{path}: empty ground truth; expected one x, y, w, h line per frame")
    return out


def _plain_ground_truth(paths: list[Path]) -> dict[Path, np.ndarray]:
    """The tables of the plain ground-truth files among ``paths`` (commas, digits, no NaN:
    LaSOT's), read in one pandas call: 280 files one by one cost more in pandas' fixed cost
    than in parsing. Each is what :func:`read_number_table` gives it; the others are not in
    the result and are read one by one, where a fault is named."""
    return {p: t for p, t in zip(paths, plain_files(paths), strict=True) if t is not None}


def _flags(path: Path, n: int) -> np.ndarray:
    """A 0/1 (or 0..8 cover) flag file, one value per frame, on lines or comma separated."""
    text = read_text(path).replace(",", " ")
    tokens = text.split()
    if set(tokens) <= _DIGITS:  # single digits (0/1 flags, 0-8 cover): no float parsing
        values = np.frombuffer("".join(tokens).encode(), dtype=np.uint8) - 48.0
        if values.size != n:
            raise DatasetError(f"{path}: {values.size} flags for {n} ground-truth rows; "
                               "expected one per frame")
        return values
    try:
        with warnings.catch_warnings():  # numpy warns, and stops early, at a bad token
            warnings.simplefilter("error")
            values = np.fromstring(text, sep=" ") if text.strip() else np.zeros(0)
        if "(" in text or not np.isfinite(values).all():  # C's nan(...), inf
            raise ValueError(path)
    except (DeprecationWarning, ValueError):
        raise DatasetError(f"{path}: expected one number per frame (0 or 1), commas or "
                           "lines between them") from None
    if values.size != n:
        raise DatasetError(f"{path}: {values.size} flags for {n} ground-truth rows; expected "
                           "one per frame")
    return values


def _frames_for(folder: Path, n: int, gt: Path, *, exact: bool = False) -> list[Path]:
    """The first ``n`` images of ``folder`` in frame order (fewer is an error)."""
    _, found = list_frames(folder)
    frames = [p for _, p in found]
    if len(frames) < n:
        raise DatasetError(f"{gt}: {n} ground-truth rows but {folder} holds {len(frames)} "
                           "images; expected one image per row")
    if len(frames) > n and exact:
        dataset_warning(f"{folder}: {len(frames)} images for {n} ground-truth rows; using "
                        f"the first {n}")
    return frames[:n]


def _boxes_and_frames(folder: Path, gt: Path, withheld: bool
                      ) -> tuple[np.ndarray, list[Path]]:
    """``gt``'s boxes and ``folder``'s frames, one per row. ``withheld``: a test set that
    gives the first box only (GOT-10k's, TrackingNet's), so the rows after it are NaN, as
    many as there are frames, and a tracker can still run on every frame."""
    boxes = _boxes(gt)
    if withheld:
        _, found = list_frames(folder)
        first = boxes[0]
        boxes = np.full((max(len(found), 1), 4), np.nan)
        boxes[0] = first
    return boxes, _frames_for(folder, len(boxes), gt, exact=True)


def _sequence(name: str, folder: Path, gt_file: Path, boxes: np.ndarray, frames: list[Path],
              layout: str, *, size: tuple[int, int] | None = None, **extra: object) -> Sequence:
    """A Sequence of ``layout``; ``size`` where the layout says it (else the first frame's
    header), ``extra`` other Sequence fields (absent, attributes, frame_attributes)."""
    if size is None and frames:
        size = image_size(frames[0])
    seq = Sequence(name=name, frames=frames, ground_truth=boxes, image_size=size,
                   meta={"layout": layout, "folder": str(folder), "gt_file": str(gt_file)})
    for key, value in extra.items():
        setattr(seq, key, value)
    return seq


def _finish(root: Path, name: str, seqs: list[Sequence], *, threshold: float,
            attribute_names: dict[str, str] | None = None, description: str = "",
            attributes: Path | None = None, withheld: str = "", preset: str = "") -> Dataset:
    loaded = [(Path(str(s.meta["folder"])), [s]) for s in seqs]
    ds = assemble(root, name, loaded, precision_threshold=threshold,
                  attribute_names=attribute_names or {}, attributes=attributes,
                  vocabulary=None, description=description)
    ds.withheld, ds.preset = withheld, preset
    return ds


# --- GOT-10k ----------------------------------------------------------------------------


def _got10k_split(root: Path, subset: str) -> Path:
    if (root / "list.txt").is_file():  # the split folder itself
        return root
    if (root / subset / "list.txt").is_file():
        return root / subset
    raise DatasetError(f"{root}: not a GOT-10k folder; expected {root / subset / 'list.txt'} "
                       "(GOT-10k layout: train/, val/, test/, each with list.txt and one "
                       "folder per sequence holding 00000001.jpg ... and groundtruth.txt)")


def _meta_info(path: Path) -> dict[str, str]:
    out: dict[str, str] = {}
    for line in read_text(path).splitlines()[1:]:  # the first line is "[METAINFO]"
        key, sep, value = line.partition(": ")
        if sep:
            out[key.strip()] = value.strip()
    return out


def _got10k_sequence(folder: Path, test: bool) -> Sequence:
    gt = folder / "groundtruth.txt"
    if not gt.is_file():
        raise DatasetError(f"{folder}: no groundtruth.txt; expected a GOT-10k sequence folder "
                           "(00000001.jpg ..., groundtruth.txt)")
    boxes, frames = _boxes_and_frames(folder, gt, withheld=test)
    meta_file = folder / "meta_info.ini"
    meta = _meta_info(meta_file) if meta_file.is_file() else {}
    size = None
    if "resolution" in meta:
        try:
            w, h = ast.literal_eval(meta["resolution"])
            size = (int(w), int(h))
        except (ValueError, SyntaxError, TypeError):
            raise DatasetError(f"{meta_file}: resolution {meta['resolution']!r}; expected "
                               "(width, height)") from None
    absent = None
    if not test:
        if (folder / "cover.label").is_file():  # got10k-toolkit scores frames with cover > 0
            absent = _flags(folder / "cover.label", len(boxes)) == 0
        elif (folder / "absence.label").is_file():
            absent = _flags(folder / "absence.label", len(boxes)) == 1
    seq = _sequence(folder.name, folder, gt, boxes, frames, "got10k", size=size, absent=absent)
    seq.meta["info"] = meta
    return seq


def load_got10k(root: Path | None, *, name: str = "got10k", subset: str = "val",
                precision_threshold: float = 20.0, attributes: Path | None = None,
                description: str = "") -> Dataset:
    """GOT-10k's ``<root>/<subset>/list.txt`` sequences (``root`` may be the split folder)."""
    root = check_root(root, name)
    split = _got10k_split(root, subset)
    test = split.name == "test"
    seqs = []
    for lineno, line in enumerate(read_text(split / "list.txt").splitlines(), start=1):
        seq_name = line.strip()
        if not seq_name:
            continue
        folder = split / seq_name
        if not folder.is_dir():
            raise DatasetError(f"{split / 'list.txt'}:{lineno}: sequence {seq_name!r} has no "
                               f"folder {folder}; expected one folder per listed name")
        seqs.append(_got10k_sequence(folder, test))
    withheld = (f"GOT-10k's test ground truth is not public: `stt-bench pack` writes the "
                f"archive to submit to {GOT10K_SERVER}" if test else "")
    return _finish(root, name, seqs, threshold=precision_threshold, attributes=attributes,
                   description=description or f"GOT-10k {split.name}", withheld=withheld,
                   preset="got10k")


# --- LaSOT ------------------------------------------------------------------------------


def _lasot_folders(root: Path) -> dict[str, Path]:
    """Sequence name -> folder, per-class (``<class>/<class>-<n>``) or flat (``<class>-<n>``)."""
    found: dict[str, Path] = {}
    for child in sorted(p for p in root.iterdir() if p.is_dir()):
        if (child / "groundtruth.txt").is_file():
            found[child.name] = child  # flat
            continue
        for sub in sorted(p for p in child.iterdir() if p.is_dir()):
            if (sub / "groundtruth.txt").is_file():
                found[sub.name] = sub
    return found


def _lasot_files(folder: Path) -> list[Path]:
    """The annotation files of a LaSOT sequence that are parsed into arrays."""
    flags = (folder / f"{f}.txt" for f in ("full_occlusion", "out_of_view"))
    return [folder / "groundtruth.txt", *(p for p in flags if p.is_file())]


def _lasot_att_folder(root: Path) -> Path | None:
    """The folder of LaSOT's per-sequence attribute files: its toolkit's ``annos/att``,
    copied into the dataset root as ``att/`` or ``annos/att/``; None where there is none."""
    for folder in (root / "att", root / "annos" / "att"):
        if folder.is_dir():
            return folder
    return None


def _lasot_attributes(att: Path | None, name: str) -> tuple[str, ...]:
    """The codes flagged 1 in ``att/<name>.txt`` (14 flags, :data:`LASOT_ATTRIBUTES`'
    order); () without the file."""
    path = att / f"{name}.txt" if att is not None else None
    if path is None or not path.is_file():
        return ()
    try:
        flags = _flags(path, len(LASOT_ATTRIBUTES))
    except DatasetError:
        flags = np.full(len(LASOT_ATTRIBUTES), -1.0)
    if not np.isin(flags, (0.0, 1.0)).all():
        raise DatasetError(f"{path}: expected one line of {len(LASOT_ATTRIBUTES)} comma-"
                           f"separated 0/1 flags, for {', '.join(LASOT_ATTRIBUTES)}")
    return tuple(code for code, flag in zip(LASOT_ATTRIBUTES, flags, strict=True) if flag == 1)


def _lasot_sequence(name: str, folder: Path, cache: TableCache,
                    read: dict[Path, np.ndarray], att: Path | None) -> Sequence:
    gt = folder / "groundtruth.txt"
    boxes = cache.get(gt, lambda p: _box_rows(p, read[p]) if p in read else _boxes(p))
    # no img/ at all: annotations only (LaSOT's toolkit layout), scored but not run
    frames = _frames_for(folder / "img", len(boxes), gt, exact=True) \
        if (folder / "img").is_dir() else []
    absent = np.zeros(len(boxes), dtype=bool)
    flags: dict[str, np.ndarray] = {}
    for flag, code in (("full_occlusion", "FOC"), ("out_of_view", "OV")):
        path = folder / f"{flag}.txt"
        if path.is_file():
            flags[code] = cache.get(path, lambda p: _flags(p, len(boxes))) == 1
            absent |= flags[code]
    nlp = folder / "nlp.txt"
    seq = _sequence(name, folder, gt, boxes, frames, "lasot", absent=absent,
                    frame_attributes=flags, attributes=_lasot_attributes(att, name))
    if nlp.is_file():
        seq.meta["nlp"] = read_text(nlp).strip()
    return seq


def load_lasot(root: Path | None, *, name: str = "lasot", subset: str = "test",
               precision_threshold: float = 20.0, attributes: Path | None = None,
               description: str = "") -> Dataset:
    """LaSOT (``subset`` "test": the official 280 videos; "all": every video found, e.g.
    LaSOT-ext), per-class or flat layout."""
    root = check_root(root, name)
    found = _lasot_folders(root)
    if not found:
        raise DatasetError(f"{root}: not a LaSOT folder; expected <class>/<class>-<n>/"
                           "groundtruth.txt (or <class>-<n>/groundtruth.txt), e.g. "
                           f"{root / 'airplane' / 'airplane-1' / 'groundtruth.txt'}")
    if subset == "test":
        wanted = sorted(f"{c}-{n}" for c, nums in LASOT_TEST.items() for n in nums)
        missing = [s for s in wanted if s not in found]
        if len(missing) == len(wanted):
            raise DatasetError(f"{root}: none of LaSOT's 280 test sequences is here; expected "
                               f"e.g. {root / 'airplane' / 'airplane-1'} (for a folder of "
                               "other videos, use the lasot-ext dataset)")
        if missing:
            dataset_warning(f"{root}: {len(missing)} of LaSOT's 280 test sequences missing "
                            f"({', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''})")
        names = [s for s in wanted if s in found]
    else:
        names = sorted(found)
    # 700,000 rows for the test set: parsed once, then read back while no file changes
    cache = TableCache("lasot", [f for s in names for f in _lasot_files(found[s])])
    read = {} if cache.hit else _plain_ground_truth(
        [found[s] / "groundtruth.txt" for s in names])
    att = _lasot_att_folder(root)
    seqs = [_lasot_sequence(s, found[s], cache, read, att) for s in names]
    cache.save()
    # with the toolkit's attribute files, its 14 per-sequence attributes; without, the
    # two that the frames' own flags name (full occlusion and out of view)
    names_of = LASOT_ATTRIBUTES if att is not None else {"FOC": "Full Occlusion",
                                                          "OV": "Out-of-View"}
    ds = _finish(root, name, seqs, threshold=precision_threshold, attributes=attributes,
                 attribute_names=names_of,
                 description=description or "LaSOT", preset="lasot")
    test = set(names) if subset == "test" else set()
    ds.splits = {"test": [s for s in ds.names() if s in test]} if test else {}
    for seq in ds:
        seq.subset = seq.name.rsplit("-", 1)[0]  # the class
    ds.subsets = {}
    for seq in ds:
        ds.subsets.setdefault(str(seq.subset), []).append(seq.name)
    return ds


# --- TrackingNet ------------------------------------------------------------------------


def load_trackingnet(root: Path | None, *, name: str = "trackingnet", subset: str = "test",
                     precision_threshold: float = 20.0, attributes: Path | None = None,
                     description: str = "") -> Dataset:
    """TrackingNet: ``TEST/`` (``subset`` "test") or every ``TRAIN_<i>/`` ("train"), each with
    ``anno/<seq>.txt`` and ``frames/<seq>/<n>.jpg`` (0-based, no zero padding)."""
    root = check_root(root, name)
    if subset == "test":
        chunks = [root / "TEST"] if (root / "TEST").is_dir() else []
    else:
        chunks = sorted((p for p in root.glob("TRAIN_*") if p.is_dir()),
                        key=lambda p: int(p.name[6:]) if p.name[6:].isdigit() else 1 << 30)
    if (root / "anno").is_dir() and (root / "frames").is_dir():
        chunks = [root]  # one chunk folder given as the root
    if not chunks or not all((c / "anno").is_dir() and (c / "frames").is_dir() for c in chunks):
        want = "TEST" if subset == "test" else "TRAIN_0"
        raise DatasetError(f"{root}: not a TrackingNet folder; expected {root / want / 'anno'} "
                           f"and {root / want / 'frames'} (anno/<seq>.txt, "
                           "frames/<seq>/0.jpg ...)")
    # the test set's anno holds the first box only; a TRAIN_<i> chunk given as the root is
    # read whole whichever name it was given under
    test = subset == "test" and not chunks[0].name.startswith("TRAIN")
    seqs = []
    for chunk in chunks:
        for gt in sorted((chunk / "anno").glob("*.txt")):
            folder = chunk / "frames" / gt.stem
            if not folder.is_dir():
                raise DatasetError(f"{gt}: no frame folder {folder}; expected "
                                   "frames/<seq>/0.jpg ...")
            boxes, frames = _boxes_and_frames(folder, gt, withheld=test)
            seq = _sequence(gt.stem, folder, gt, boxes, frames, "trackingnet")
            seq.meta["folder"] = str(chunk / gt.stem)  # names stay <seq>, not frames/<seq>
            seqs.append(seq)
    withheld = (f"TrackingNet's test ground truth is not public: `stt-bench pack` writes the "
                f"archive to submit to {TRACKINGNET_SERVER}" if test else "")
    return _finish(root, name, seqs, threshold=precision_threshold, attributes=attributes,
                   description=description or "TrackingNet", withheld=withheld)


# --- UAV123 / UAV20L --------------------------------------------------------------------


def _uav_attributes(base: Path, seq_name: str) -> tuple[str, ...]:
    for path in (base / "att" / f"{seq_name}.txt", base.parent.parent / "att" / base.name
                 / f"{seq_name}.txt"):
        if path.is_file():
            flags = _flags(path, len(UAV123_ATTRIBUTES))
            return tuple(c for c, f in zip(UAV123_ATTRIBUTES, flags, strict=True) if f == 1)
    return ()


def load_uav123(root: Path | None, *, name: str = "uav123", version: str = "UAV123",
                precision_threshold: float = 20.0, attributes: Path | None = None,
                description: str = "") -> Dataset:
    """UAV123 or UAV20L: ``anno/<version>/<seq>.txt`` and ``data_seq/UAV123/<video>/
    000001.jpg ...``; a sub-sequence ``<video>_<k>`` takes its frames from its config range."""
    root = check_root(root, name)
    anno = root / "anno" / version
    data = root / "data_seq" / "UAV123"
    if not anno.is_dir() or not data.is_dir():
        raise DatasetError(f"{root}: not a UAV123 folder; expected {anno} and {data} "
                           f"(anno/{version}/<seq>.txt, data_seq/UAV123/<seq>/000001.jpg ...)")
    seqs = []
    for gt in sorted(anno.glob("*.txt")):
        boxes = _boxes(gt)
        video, first = gt.stem, 1
        head, _, part = gt.stem.rpartition("_")
        if version == "UAV123" and head in UAV123_SUBSEQUENCES and part.isdigit():
            ranges = UAV123_SUBSEQUENCES[head]
            k = int(part)
            if not 1 <= k <= len(ranges):
                raise DatasetError(f"{gt}: UAV123 has {len(ranges)} parts of {head}, not "
                                   f"{k}; expected {head}_1 ... {head}_{len(ranges)}")
            video, (first, last) = head, ranges[k - 1]
            if last - first + 1 != len(boxes):
                raise DatasetError(f"{gt}: {len(boxes)} rows but UAV123's config gives {head} "
                                   f"frames {first}-{last} ({last - first + 1}); expected one "
                                   "row per frame of that range")
        folder = data / video
        if not folder.is_dir():
            raise DatasetError(f"{gt}: no frame folder {folder}; expected "
                               f"data_seq/UAV123/{video}/000001.jpg ...")
        _, found = list_frames(folder)
        numbered = {k: p for k, p in found if k is not None}
        frames = [numbered.get(f) for f in range(first, first + len(boxes))]
        lacking = [first + i for i, p in enumerate(frames) if p is None]
        if lacking:
            raise DatasetError(f"{gt}: {folder} has no image {lacking[0]:06d}.jpg; expected "
                               f"frames {first}-{first + len(boxes) - 1}")
        seq = _sequence(gt.stem, folder, gt, boxes, [p for p in frames if p is not None],
                        "uav123", attributes=_uav_attributes(anno, gt.stem))
        seq.start_frame = first
        seq.meta["folder"] = str(anno / gt.stem)  # a name per sub-sequence, not per video
        seqs.append(seq)
    if not seqs:
        raise DatasetError(f"{anno}: no annotation file; expected {anno / 'bike1.txt'} ...")
    ds = _finish(root, name, seqs, threshold=precision_threshold, attributes=attributes,
                 attribute_names=UAV123_ATTRIBUTES, description=description or version,
                 preset="got10k-uav")
    for seq in ds:  # anno/UAV123/ is where the files are, not a subset of the benchmark
        seq.subset = None
    ds.subsets = {}
    return ds


# --- NfS --------------------------------------------------------------------------------


def _nfs_boxes(path: Path) -> np.ndarray:
    """NfS lines ``<id> xmin ymin xmax ymax <frame> <lost> <occluded> <generated> "label"``
    as ``[xmin, ymin, xmax - xmin, ymax - ymin]`` (got10k-toolkit's reading)."""
    rows = []
    for lineno, line in enumerate(read_text(path).splitlines(), start=1):
        tokens = line.split()
        if not tokens:
            continue
        try:
            x1, y1, x2, y2 = (float(t) for t in tokens[1:5])
        except ValueError:
            raise DatasetError(f"{path}:{lineno}: {line.strip()!r}; expected NfS's "
                               "'<id> xmin ymin xmax ymax <frame> ...' line") from None
        rows.append((x1, y1, x2 - x1, y2 - y1))
    if not rows:
        raise DatasetError(f"{path}: empty annotation; expected NfS's '<id> xmin ymin xmax "
                           "ymax ...' lines")
    return np.asarray(rows, dtype=np.float64)


def load_nfs(root: Path | None, *, name: str = "nfs", fps: int = 30,
             precision_threshold: float = 20.0, attributes: Path | None = None,
             description: str = "") -> Dataset:
    """NfS at ``fps`` (30 or 240): ``<seq>/<fps>/<seq>.txt`` and ``<seq>/<fps>/<seq>/*.jpg``.
    The 30 FPS folders carry the 240 FPS annotation: every 8th row is kept, and a count one
    off the frames is cut to the shorter, as got10k-toolkit does."""
    root = check_root(root, name)
    seqs = []
    for gt in sorted(root.glob(f"*/{fps}/*.txt")):
        folder = gt.parent / gt.stem
        if not folder.is_dir():
            continue
        boxes = _nfs_boxes(gt)
        _, found = list_frames(folder)
        frames = [p for _, p in found]
        if len(frames) != len(boxes) and frames and abs(len(boxes) / len(frames) - 8) < 1:
            boxes = boxes[0::8]
        if 0 < abs(len(frames) - len(boxes)) <= 1:
            n = min(len(frames), len(boxes))
            boxes, frames = boxes[:n], frames[:n]
        if len(frames) != len(boxes):
            raise DatasetError(f"{gt}: {len(boxes)} boxes for {len(frames)} images in "
                               f"{folder}; expected one per frame (or 8 per frame at 30 FPS)")
        seqs.append(_sequence(gt.stem, gt.parent.parent, gt, boxes, frames, "nfs"))
    if not seqs:
        raise DatasetError(f"{root}: not an NfS folder; expected <seq>/{fps}/<seq>.txt and "
                           f"<seq>/{fps}/<seq>/00001.jpg ..., e.g. "
                           f"{root / 'Basketball' / str(fps) / 'Basketball.txt'}")
    return _finish(root, name, seqs, threshold=precision_threshold, attributes=attributes,
                   description=description or f"NfS {fps} FPS")


# --- TC-128 -----------------------------------------------------------------------------


def load_tc128(root: Path | None, *, name: str = "tc128", precision_threshold: float = 20.0,
               attributes: Path | None = None, description: str = "") -> Dataset:
    """Temple Color 128: ``<seq>/<seq>_gt.txt``, ``<seq>_frames.txt`` (first, last frame)
    and ``img/0001.jpg ...``; ``<seq>_att.txt`` (OTB codes) when present."""
    root = check_root(root, name)
    seqs = []
    for gt in sorted(root.glob("*/*_gt.txt")):
        folder = gt.parent
        ranges = sorted(folder.glob("*_frames.txt"))
        if not ranges:
            raise DatasetError(f"{folder}: no <seq>_frames.txt; expected TC-128's first,last "
                               "frame file beside " + gt.name)
        numbers = read_number_table(ranges[0], _RANGE)
        first, last = (int(v) for v in np.asarray(numbers, dtype=np.float64).ravel()[:2])
        boxes = _boxes(gt)
        if last - first + 1 != len(boxes):
            raise DatasetError(f"{gt}: {len(boxes)} rows for frames {first}-{last} of "
                               f"{ranges[0].name}; expected one row per frame")
        _, found = list_frames(folder)
        numbered = {k: p for k, p in found if k is not None}
        frames = [numbered.get(f) for f in range(first, last + 1)]
        if any(p is None for p in frames):
            k = first + [p is None for p in frames].index(True)
            raise DatasetError(f"{gt}: {folder / 'img'} has no image {k:04d}.jpg; expected "
                               f"frames {first}-{last}")
        att = folder / f"{folder.name}_att.txt"
        codes = read_attributes_file(att) if att.is_file() else ()
        seq = _sequence(folder.name, folder, gt, boxes, [p for p in frames if p is not None],
                        "tc128", attributes=codes)
        seq.start_frame = first
        seqs.append(seq)
    if not seqs:
        raise DatasetError(f"{root}: not a TC-128 folder; expected <seq>/<seq>_gt.txt, "
                           f"<seq>_frames.txt and img/0001.jpg ..., e.g. "
                           f"{root / 'Airport_ce' / 'Airport_ce_gt.txt'}")
    return _finish(root, name, seqs, threshold=precision_threshold, attributes=attributes,
                   description=description or "Temple Color 128")


# --- DTB70 ------------------------------------------------------------------------------


def _dtb70_attributes(path: Path) -> tuple[str, ...]:
    """``attributes.txt``: codes (``SV, OCC``) or 11 flags in DTB70_ATTRIBUTES order."""
    text = read_text(path)
    tokens = [t for t in re.split(r"[,\s]+", text) if t]
    if tokens and all(t in ("0", "1") for t in tokens):
        if len(tokens) != len(DTB70_ATTRIBUTES):
            raise DatasetError(f"{path}: {len(tokens)} flags; expected "
                               f"{len(DTB70_ATTRIBUTES)} ({', '.join(DTB70_ATTRIBUTES)})")
        return tuple(c for c, t in zip(DTB70_ATTRIBUTES, tokens, strict=True) if t == "1")
    return read_attributes_file(path, DTB70_ATTRIBUTES)


def load_dtb70(root: Path | None, *, name: str = "dtb70", precision_threshold: float = 20.0,
               attributes: Path | None = None, description: str = "") -> Dataset:
    """DTB70: ``<seq>/groundtruth_rect.txt``, ``<seq>/img/00001.jpg ...`` and, when present,
    ``<seq>/attributes.txt``."""
    root = check_root(root, name)
    seqs = []
    for gt in sorted(root.glob("*/groundtruth_rect.txt")):
        folder = gt.parent
        boxes = _boxes(gt)
        frames = _frames_for(folder, len(boxes), gt, exact=True)
        att = folder / "attributes.txt"
        seqs.append(_sequence(folder.name, folder, gt, boxes, frames, "dtb70",
                              attributes=_dtb70_attributes(att) if att.is_file() else ()))
    if not seqs:
        raise DatasetError(f"{root}: not a DTB70 folder; expected <seq>/groundtruth_rect.txt "
                           f"and <seq>/img/00001.jpg ..., e.g. "
                           f"{root / 'Animal1' / 'groundtruth_rect.txt'}")
    return _finish(root, name, seqs, threshold=precision_threshold, attributes=attributes,
                   attribute_names=DTB70_ATTRIBUTES, description=description or "DTB70")


#: layout -> (loader, its keyword options) for each dataset name of these layouts
LAYOUT_LOADERS: dict[str, tuple[Callable[..., Dataset], dict[str, object]]] = {
    "got10k": (load_got10k, {"subset": "val"}),
    "got10k-test": (load_got10k, {"subset": "test"}),
    "lasot": (load_lasot, {"subset": "test"}),
    "lasot-ext": (load_lasot, {"subset": "all"}),
    "trackingnet": (load_trackingnet, {"subset": "test"}),
    "trackingnet-train": (load_trackingnet, {"subset": "train"}),
    "uav123": (load_uav123, {"version": "UAV123"}),
    "uav20l": (load_uav123, {"version": "UAV20L"}),
    "nfs": (load_nfs, {"fps": 30}),
    "nfs240": (load_nfs, {"fps": 240}),
    "tc128": (load_tc128, {}),
    "dtb70": (load_dtb70, {}),
}
