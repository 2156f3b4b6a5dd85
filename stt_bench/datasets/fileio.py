"""File reading shared by every layout loader (OTB, STT, VOT) and by video import and live.

Text files (BOM, CRLF and a missing final newline tolerated), number tables (read by the one
number-file parser, :mod:`stt_bench.results.parser`, with errors that name the file and line
in the datasets' wording: :data:`GROUND_TRUTH`), attribute files and tables, frame folders
(numbering, mixed image kinds), image sizes from headers, the search for sequence folders
under a root, and assembling the sequences found into a :class:`Dataset` (name clashes,
subsets / splits, the attribute table). Layout-specific files (OTB's ``groundtruth_rect*.txt``
and ``cfg.json``, VOT's ``groundtruth.txt`` and tags) are read by the layout's own module.
"""

from __future__ import annotations

import os
import re
import struct
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import BinaryIO

import numpy as np

from stt_bench.datasets.base import Dataset, DatasetError, Sequence
from stt_bench.datasets.numbers import TableFormat, content_lines, parse_table

__all__ = [
    "BOX_HINT",
    "DatasetWarning",
    "FRAME_DIRS",
    "GROUND_TRUTH",
    "IMAGE_EXTENSIONS",
    "ROOT_ATTRIBUTE_TABLES",
    "assemble",
    "check_root",
    "dataset_warning",
    "find_sequence_folders",
    "frame_names",
    "image_size",
    "list_frames",
    "read_attribute_table",
    "read_attributes_file",
    "read_number_table",
    "read_text",
]

IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png")
# Folders searched for frames, in order, before the sequence folder itself.
FRAME_DIRS = ("img", "color", "imgs", "images")
# Files at a dataset root that hold one attribute table for every sequence.
ROOT_ATTRIBUTE_TABLES = ("attributes.csv", "attributes.txt")
BOX_HINT = "expected 4 numbers x, y, w, h separated by commas, tabs or spaces"

#: Every dataset number file (ground truth, VOT tags): ``<file>:<line>: ...; <hint>`` errors,
#: a blank line before the end or an empty token (``1,,2``) refused, each token checked in
#: turn and the count per line (the layout's ``columns``) after the whole file.
GROUND_TRUTH = TableFormat(
    error=DatasetError,
    where="{path}:{line}",
    empty_line="{where}: empty line before the end of the file; {hint}",
    not_number="{where}: {token!r} is not a number in {text!r}; {hint}",
    infinite="{where}: {token!r} is not a finite number; {hint}",
    wrong_count="{where}: found {count} number{plural}; {hint}",
    hint=BOX_HINT,
)

_LAST_NUMBER = re.compile(r"(\d+)(?!.*\d)")
_SPLIT_FOLDERS = {"train": "train", "training": "train", "test": "test", "testing": "test",
                  "val": "val", "validation": "val"}


class DatasetWarning(UserWarning):
    """Input that loads but deserves one line of notice (extra frames, empty files, ...)."""


def dataset_warning(message: str) -> None:
    """One line of notice as a :class:`DatasetWarning`, attributed to the reader's caller."""
    warnings.warn(message, DatasetWarning, stacklevel=3)


# --- text files --------------------------------------------------------------------------


def read_text(path: Path) -> str:
    """The text of a dataset file, or one DatasetError naming it (unreadable, not UTF-8)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    try:
        return data.decode("utf-8-sig")  # tolerate a BOM from Windows editors
    except UnicodeDecodeError as exc:
        raise DatasetError(f"{path}: not UTF-8 text (byte {exc.start})") from exc


def _content_lines(path: Path) -> list[str]:
    return content_lines(read_text(path))  # CRLF, CR and LF alike; trailing blank lines dropped


def read_number_table(path: Path, fmt: TableFormat = GROUND_TRUTH
                      ) -> np.ndarray | list[list[float]]:
    """The numbers on each line of ``path`` (split on a comma, tabs or any whitespace), by the
    one number-file parser (:func:`stt_bench.results.parser.parse_table`): one matrix when
    numpy's C reader takes the whole file, else the exact reader's list of rows.

    CRLF line ends, a BOM, a missing final newline and blank trailing lines are fine; a blank
    line before the end, an empty token or one that is not a number, or a count of numbers
    ``fmt.columns`` does not allow raises :class:`DatasetError` naming the file, the 1-based
    line and ``fmt.hint``. ``nan`` is accepted (an absent target); ``inf`` is not.
    """
    return parse_table(path, _content_lines(path), fmt)


# --- attributes --------------------------------------------------------------------------


def _split_codes(text: str) -> list[str]:
    return [t.upper() for t in re.split(r"[,;\s]+", text.strip()) if t]


def read_attributes_file(path: Path, vocabulary: Iterable[str] | None = None) -> tuple[str, ...]:
    """Attribute codes from an ``attrs.txt`` ("SV, DEF, FM" - commas, spaces or lines)."""
    allowed = set(vocabulary) if vocabulary is not None else None
    codes: list[str] = []
    for lineno, line in enumerate(read_text(path).splitlines(), start=1):
        for code in _split_codes(line.split("#", 1)[0]):
            if allowed is not None and code not in allowed:
                raise DatasetError(f"{path}:{lineno}: unknown attribute {code!r}; expected "
                                   f"codes from {', '.join(sorted(allowed))}")
            if code not in codes:
                codes.append(code)
    return tuple(codes)


_TRUE = {"1", "x", "y", "yes", "true"}
_FALSE = {"0", "", "n", "no", "false", "-"}


def read_attribute_table(path: Path,
                         vocabulary: Iterable[str] | None = None) -> dict[str, tuple[str, ...]]:
    """One attribute table for a whole dataset: sequence name -> attribute codes.

    Two forms are read: one line per sequence, ``name: IV, BC`` / ``name,IV,BC`` /
    ``name IV BC``; or a 0/1 matrix with a header ``sequence,IV,BC,...`` (first header cell
    ``sequence`` or ``name``) and one row per sequence. ``#`` starts a comment.
    """
    allowed = set(vocabulary) if vocabulary is not None else None
    lines = [(i, ln.split("#", 1)[0].rstrip()) for i, ln in
             enumerate(read_text(path).splitlines(), start=1)]
    lines = [(i, ln) for i, ln in lines if ln.strip()]
    table: dict[str, tuple[str, ...]] = {}

    def check(code: str, lineno: int) -> str:
        if allowed is not None and code not in allowed:
            raise DatasetError(f"{path}:{lineno}: unknown attribute {code!r}; expected codes "
                               f"from {', '.join(sorted(allowed))}")
        return code

    if not lines:
        return table
    first_no, first = lines[0]
    header = [c.strip() for c in re.split(r"[,;\t]", first)]
    if header[0].lower() in {"sequence", "name", "seq", "video"}:
        codes = [check(c.upper(), first_no) for c in header[1:]]
        for lineno, line in lines[1:]:
            cells = [c.strip() for c in re.split(r"[,;\t]", line)]
            if len(cells) != len(header):
                raise DatasetError(f"{path}:{lineno}: found {len(cells)} cells; expected "
                                   f"{len(header)} (a name and one 0/1 per attribute of the "
                                   "header line)")
            flags = []
            for code, cell in zip(codes, cells[1:], strict=True):
                if cell.lower() in _TRUE:
                    flags.append(code)
                elif cell.lower() not in _FALSE:
                    raise DatasetError(f"{path}:{lineno}: {cell!r} under {code}; expected "
                                       "0 or 1")
            table[cells[0]] = tuple(flags)
        return table
    for lineno, line in lines:
        name, sep, rest = line.partition(":")
        if not sep:
            parts = re.split(r"[,;\s]+", line.strip(), maxsplit=1)
            name, rest = parts[0], (parts[1] if len(parts) > 1 else "")
        name = name.strip()
        if not name:
            raise DatasetError(f"{path}:{lineno}: no sequence name; expected 'name: CODE, ...'")
        table[name] = tuple(dict.fromkeys(check(c, lineno) for c in _split_codes(rest)))
    return table


# --- frames ------------------------------------------------------------------------------


def _frame_number(name: str) -> int | None:
    m = _LAST_NUMBER.search(name.rsplit(".", 1)[0])
    return int(m.group(1)) if m else None


def _image_names(folder: Path) -> list[str]:
    try:
        with os.scandir(folder) as it:
            return [e.name for e in it
                    if e.name.lower().endswith(IMAGE_EXTENSIONS) and not e.name.startswith(".")
                    and e.is_file()]
    except OSError:
        return []


def _children(folder: Path, names: Iterable[str]) -> list[Path]:
    return [folder / n for n in names]


def frame_names(folder: Path, prefer: Iterable[str] = ()
                ) -> tuple[Path, list[tuple[int | None, str]]]:
    """Like :func:`list_frames`, with file names instead of paths (cheaper for many)."""
    for sub in (*prefer, *FRAME_DIRS, ""):
        frame_dir = folder / sub if sub else folder
        names = _image_names(frame_dir) if frame_dir.is_dir() else []
        if names:
            break
    else:
        return folder, []
    kinds: dict[str, list[str]] = {}
    for n in names:
        ext = n.rsplit(".", 1)[1].lower()
        kinds.setdefault("jpg" if ext == "jpeg" else ext, []).append(n)
    if len(kinds) > 1:
        ranked = sorted(kinds.items(), key=lambda kv: (-len(kv[1]), kv[0]))
        others = ", ".join(f"{len(v)} .{k}" for k, v in ranked[1:])
        top, top_files = ranked[0]
        dataset_warning(f"{frame_dir}: holds {len(top_files)} .{top} and {others} images; "
                        f"using the .{top} ones")
        names = top_files
    numbered = [(_frame_number(n), n) for n in names]
    numbered.sort(key=lambda kn: (kn[0] is None, kn[0] or 0, kn[1]))
    seen: dict[int, str] = {}
    for num, n in numbered:
        if num is None:
            continue
        if num in seen:
            raise DatasetError(f"{frame_dir}: {seen[num]} and {n} are both frame {num}; "
                               "expected one image per frame number")
        seen[num] = n
    return frame_dir, numbered


def list_frames(folder: Path, prefer: Iterable[str] = ()
                ) -> tuple[Path, list[tuple[int | None, Path]]]:
    """The frame folder of a sequence and its images as (number, path), numerically sorted.

    Frames live in the first of ``prefer``, img/, color/, imgs/, images/ that holds images, or
    in ``folder`` itself. Any zero padding and any first number work: the last run of digits
    in a file name is its frame number. A folder mixing .jpg and .png keeps the more numerous
    kind (said once); two images with one number is an error.
    """
    frame_dir, numbered = frame_names(folder, prefer)
    paths = _children(frame_dir, (n for _, n in numbered))
    return frame_dir, [(k, p) for (k, _), p in zip(numbered, paths, strict=True)]


_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def _jpeg_size(f: BinaryIO) -> tuple[int, int] | None:
    f.seek(2)
    while True:
        byte = f.read(1)
        while byte and byte != b"\xff":
            byte = f.read(1)
        while byte == b"\xff":
            byte = f.read(1)
        if not byte:
            return None
        marker = byte[0]
        if marker in (0x01, 0xD8) or 0xD0 <= marker <= 0xD7:
            continue
        if marker in (0xD9, 0xDA):
            return None
        length_bytes = f.read(2)
        if len(length_bytes) < 2:
            return None
        length = struct.unpack(">H", length_bytes)[0]
        if marker == 0xE1:
            # An Exif block may rotate the picture (cv2 honours it): let the decoder decide.
            head = f.read(min(6, length - 2))
            if head.startswith(b"Exif"):
                return None
            f.seek(length - 2 - len(head), 1)
            continue
        if marker in _JPEG_SOF:
            data = f.read(5)
            if len(data) < 5:
                return None
            h, w = struct.unpack(">HH", data[1:5])
            return (w, h) if w and h else None
        f.seek(length - 2, 1)


def image_size(path: Path) -> tuple[int, int] | None:
    """(width, height) of an image from its header (PNG, JPEG); decodes only as a fallback.

    None when the file cannot be read: loading never fails on a bad frame, running does.
    """
    try:
        with open(path, "rb") as f:
            head = f.read(24)
            if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
                w, h = struct.unpack(">II", head[16:24])
                return (int(w), int(h))
            if head[:2] == b"\xff\xd8":
                size = _jpeg_size(f)
                if size is not None:
                    return size
    except OSError:
        return None
    import cv2  # local: keeps `import stt_bench` light

    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    return None if image is None else (int(image.shape[1]), int(image.shape[0]))


# --- datasets ----------------------------------------------------------------------------


def find_sequence_folders(root: Path, is_sequence: Callable[[Path], bool]) -> list[Path]:
    """Folders under ``root`` (itself included) for which ``is_sequence(path)`` holds.

    A sequence folder is not searched further; hidden folders are skipped.
    """
    found: list[Path] = []
    for dirpath, dirnames, _files in os.walk(root):
        here = Path(dirpath)
        if is_sequence(here):
            found.append(here)
            dirnames[:] = []
            continue
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
    return sorted(found, key=lambda p: p.relative_to(root).as_posix().lower())


def _place(root: Path, folder: Path) -> tuple[str | None, str | None]:
    """(subset, split) from the folders between the root and a sequence folder."""
    parts = folder.relative_to(root).parts[:-1]
    split = next((_SPLIT_FOLDERS[p.lower()] for p in parts if p.lower() in _SPLIT_FOLDERS), None)
    subset = next((p for p in parts if p.lower() not in _SPLIT_FOLDERS), None)
    return subset, split


def check_root(root: Path | None, dataset: str) -> Path:
    """``root`` as an existing folder, or a DatasetError saying what is wrong."""
    if root is None:
        raise DatasetError(f"dataset {dataset!r} needs a root folder (--root DIR, a "
                           "datasets.toml entry or STT_BENCH_DATA)")
    root = Path(root).expanduser()
    if not root.exists():
        raise DatasetError(f"{root}: dataset root for {dataset!r} does not exist")
    if not root.is_dir():
        raise DatasetError(f"{root}: dataset root for {dataset!r} is not a folder")
    return root


def assemble(root: Path, name: str, folders_and_seqs: list[tuple[Path, list[Sequence]]], *,
             precision_threshold: float, attribute_names: dict[str, str], description: str,
             attributes: Path | None, vocabulary: Iterable[str] | None) -> Dataset:
    """Name-collision handling, subsets / splits and the dataset attribute table."""
    seqs: list[Sequence] = []
    places: list[tuple[str | None, str | None]] = []
    for folder, found in folders_and_seqs:
        for seq in found:
            seqs.append(seq)
            places.append(_place(root, folder))
    counts: dict[str, int] = {}
    for s in seqs:
        counts[s.name] = counts.get(s.name, 0) + 1
    for s in seqs:
        if counts[s.name] > 1:  # same folder name at two places: name by relative path
            folder = Path(str(s.meta["folder"]))
            rel = folder.relative_to(root).as_posix()
            s.aliases = ()
            s.name = rel + (s.name[len(folder.name):] if s.name.startswith(folder.name) else "")
    canonical = {s.name for s in seqs}
    for s in seqs:  # an alias never shadows another sequence's own name
        s.aliases = tuple(a for a in s.aliases if a not in canonical)
    subsets: dict[str, list[str]] = {}
    splits: dict[str, list[str]] = {}
    for s, (subset, split) in zip(seqs, places, strict=True):
        s.subset = subset
        if subset is not None:
            subsets.setdefault(subset, []).append(s.name)
        if split is not None:
            splits.setdefault(split, []).append(s.name)
    ds = Dataset(name=name, sequences=seqs, precision_threshold=precision_threshold,
                 attribute_names=dict(attribute_names), subsets=subsets, splits=splits,
                 root=root, description=description)
    table_path = attributes
    if table_path is None:
        table_path = next((root / t for t in ROOT_ATTRIBUTE_TABLES if (root / t).is_file()), None)
    elif not table_path.is_absolute():
        table_path = root / table_path
    if table_path is not None:
        if not table_path.is_file():
            raise DatasetError(f"{table_path}: attribute table for dataset {name!r} does not "
                               "exist")
        table = read_attribute_table(table_path, vocabulary)
        unknown = []
        for seq_name, codes in table.items():
            canonical_name = ds.resolve(seq_name)
            if canonical_name is None:
                unknown.append(seq_name)
                continue
            ds[canonical_name].attributes = codes
        if unknown:
            more = " ..." if len(unknown) > 5 else ""
            dataset_warning(f"{table_path}: no sequence named {', '.join(unknown[:5])}{more} "
                            f"in dataset {name!r}; those rows ignored")
    return ds
