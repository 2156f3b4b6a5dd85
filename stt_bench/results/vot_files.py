"""vot-toolkit's trajectory model and file format: ``1`` / ``2`` / ``0`` codes and regions
(rectangles, polygons, VOTS masks), per-frame ``_time.value`` files, and their paths in a
vot-toolkit workspace. Trajectories are read from the toolkit's text files and from its
binary ``.bin`` ones (what ``vot evaluate`` writes by default); they are written as text.

A run is written the one way every run is: ``ResultStore.write_run`` with the files
:func:`format_vot_trajectory` and :func:`format_vot_times` give (what the VOT supervised
experiment's runs return).
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np

from stt_bench.regions import Mask, Region, mask_from_rle, mask_to_rle, region_box
from stt_bench.results.store import ResultFileError, atomic_write_text, run_file

__all__ = ["REGION", "Entry", "TrajectoryCodes", "TrajectoryLike", "VotTrajectory", "as_trajectory",
           "format_vot_times", "format_vot_trajectory", "read_vot_times", "read_vot_trajectory",
           "vot_result_path", "vot_time_path", "vot_trajectory_path", "write_vot_trajectory"]


#: Code in :attr:`VotTrajectory.codes` for a frame that holds a region.
REGION = -1


class TrajectoryCodes(IntEnum):
    """The special per-frame values of VOT's raw results."""

    UNKNOWN = 0  # not tracked: skipped after a failure
    INITIALIZATION = 1
    FAILURE = 2


Entry = int | Sequence[float] | Mask


@dataclass(frozen=True, eq=False)
class VotTrajectory:
    """One supervised run: ``codes`` (N,) int8, :data:`REGION` (-1) where the frame holds a
    region, else a :class:`TrajectoryCodes`; ``boxes`` (N, 4) float64 [x, y, w, h], NaN where
    the frame holds a code; ``shapes``, when a frame holds a polygon or a mask, the region of
    every frame (None for a code; rectangles as their box), else empty: the boxes are the
    regions. With ``shapes`` given, ``boxes`` may be None (their axis-aligned boxes)."""

    codes: np.ndarray
    boxes: np.ndarray | None
    shapes: tuple[Region, ...] = ()

    def __post_init__(self) -> None:
        codes = np.asarray(self.codes, dtype=np.int8).reshape(-1)
        if not np.isin(codes, (REGION, *TrajectoryCodes)).all():
            raise ValueError(f"codes must be {REGION} (region) or 0, 1, 2")
        shapes = tuple(self.shapes)
        if shapes:
            if len(shapes) != codes.size:
                raise ValueError(f"{len(shapes)} shapes for {codes.size} frames")
            if any((r is None) != (c != REGION) for r, c in zip(shapes, codes.tolist(),
                                                               strict=True)):
                raise ValueError("a shape is None exactly where the frame holds a code")
            if all(r is None or (isinstance(r, np.ndarray) and r.size == 4) for r in shapes):
                shapes = ()  # rectangles only: the boxes say it all
        boxes = (np.array([region_box(r) for r in self.shapes]).reshape(-1, 4)
                 if self.boxes is None else np.asarray(self.boxes, dtype=np.float64))
        if boxes.ndim != 2 or boxes.shape != (codes.size, 4):
            raise ValueError(f"expected boxes of shape ({codes.size}, 4), got {boxes.shape}")
        boxes = np.where((codes == REGION)[:, None], boxes, np.nan)
        if not np.isfinite(boxes[(codes == REGION) & ~self._masks(shapes, codes.size)]).all():
            raise ValueError("a region entry has a non-finite value")
        object.__setattr__(self, "codes", codes)
        object.__setattr__(self, "boxes", boxes)
        object.__setattr__(self, "shapes", shapes)

    @staticmethod
    def _masks(shapes: tuple[Region, ...], n: int) -> np.ndarray:
        # An empty mask is a region with no box (NaN), not an error.
        return np.array([isinstance(r, Mask) for r in shapes], dtype=bool) if shapes \
            else np.zeros(n, dtype=bool)

    def regions(self) -> list[Region]:
        """Per-frame regions as :mod:`stt_bench.regions` has them (None for a code)."""
        if self.shapes:
            return list(self.shapes)
        return [b if c == REGION else None for c, b in zip(self.codes.tolist(), self.boxes,
                                                           strict=True)]

    def __len__(self) -> int:
        return int(self.codes.size)

    @classmethod
    def from_entries(cls, entries: Iterable[Entry]) -> VotTrajectory:
        """From per-frame entries: an int code (0, 1, 2), a box [x, y, w, h], a polygon
        [x1, y1, x2, y2, x3, y3, ...] or a :class:`~stt_bench.regions.Mask`."""
        codes: list[int] = []
        shapes: list[Region] = []
        for i, entry in enumerate(entries):
            if isinstance(entry, int | np.integer):
                if int(entry) not in TrajectoryCodes._value2member_map_:
                    raise ValueError(f"entry {i}: code {int(entry)} is not 0, 1 or 2")
                codes.append(int(entry))
                shapes.append(None)
            elif isinstance(entry, Mask):
                codes.append(REGION)
                shapes.append(entry)
            else:
                values = np.array([float(v) for v in entry], dtype=np.float64)
                if values.size != 4 and (values.size < 6 or values.size % 2):
                    raise ValueError(f"entry {i}: expected a code, [x, y, w, h] or a polygon "
                                     f"[x1, y1, x2, y2, x3, y3, ...], got {entry!r}")
                if not np.isfinite(values).all():
                    raise ValueError(f"entry {i}: a region entry has a non-finite value")
                codes.append(REGION)
                shapes.append(values)
        return cls(np.array(codes, dtype=np.int8), None, tuple(shapes))

    def entries(self) -> list[int | tuple[float, ...] | Mask]:
        """Per-frame entries: an int code, an (x, y, w, h) or polygon tuple, or a Mask."""
        return [int(c) if r is None else r if isinstance(r, Mask)
                else tuple(float(v) for v in r)
                for c, r in zip(self.codes.tolist(), self.regions(), strict=True)]

    @property
    def failures(self) -> np.ndarray:
        """Frame indices coded as failures."""
        return np.flatnonzero(self.codes == TrajectoryCodes.FAILURE)

    @property
    def initializations(self) -> np.ndarray:
        """Frame indices coded as (re)initialisations."""
        return np.flatnonzero(self.codes == TrajectoryCodes.INITIALIZATION)


TrajectoryLike = VotTrajectory | Sequence[Entry]


def as_trajectory(trajectory: TrajectoryLike) -> VotTrajectory:
    """A :class:`VotTrajectory` from one or from per-frame entries (checked on the way)."""
    if isinstance(trajectory, VotTrajectory):
        return trajectory
    return VotTrajectory.from_entries(trajectory)


def vot_trajectory_path(root: str | os.PathLike, tracker: str, experiment: str, sequence: str,
                        repetition: int = 1) -> Path:
    """``root/<tracker>/<experiment>/<sequence>/<sequence>_<rep:03d>.txt``: vot-toolkit's
    workspace layout, which has no dataset level (``ResultStore(root.parent).run_path(
    root.name, ...)`` is the same file)."""
    return Path(root) / tracker / experiment / run_file(sequence, repetition)


def vot_result_path(root: str | os.PathLike, tracker: str, experiment: str, sequence: str,
                    repetition: int = 1) -> Path:
    """The run's trajectory file as vot-toolkit looks for it: ``.bin`` when there is one
    (``vot evaluate`` writes binary results by default), else the ``.txt``."""
    text = vot_trajectory_path(root, tracker, experiment, sequence, repetition)
    binary = text.with_suffix(".bin")
    return binary if binary.is_file() and not text.is_file() else text


def vot_time_path(root: str | os.PathLike, tracker: str, experiment: str, sequence: str,
                  repetition: int = 1) -> Path:
    """``root/<tracker>/<experiment>/<sequence>/<sequence>_<rep:03d>_time.value``."""
    return Path(root) / tracker / experiment / run_file(sequence, repetition, "_time.value")


def _format_value(v: float) -> str:
    # The toolkit keeps regions as float32 and writes str(float(value)).
    return str(float(np.float32(v)))


def _format_region(region: Region) -> str:
    if isinstance(region, Mask):  # 'm' x, y, width, height, then the run lengths
        h, w = region.mask.shape
        return "m" + ",".join(str(v) for v in (*region.offset, w, h, *mask_to_rle(region.mask)))
    return ",".join(_format_value(v) for v in np.asarray(region).tolist())


def format_vot_trajectory(entries: TrajectoryLike) -> str:
    """One run as the text of vot-toolkit's trajectory file."""
    traj = as_trajectory(entries)
    lines = [str(int(c)) if r is None else _format_region(r)
             for c, r in zip(traj.codes.tolist(), traj.regions(), strict=True)]
    return "".join(line + "\n" for line in lines)


def write_vot_trajectory(path: str | os.PathLike, entries: TrajectoryLike) -> None:
    """Write one run as vot-toolkit's text trajectory (atomically)."""
    atomic_write_text(Path(path), format_vot_trajectory(entries))


def _read_bytes(path: str | os.PathLike) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise ResultFileError(f"{path}: cannot read ({exc.strerror or exc})") from exc


def _is_binary(data: bytes) -> bool:
    # The toolkit's binary trajectories start with the little-endian int16 version 1.
    return data[:2] == b"\x01\x00"


def _read_lines(path: str | os.PathLike) -> list[str]:
    data = _read_bytes(path)
    if _is_binary(data):
        raise ResultFileError(f"{path}: a binary vot-toolkit file where text is expected")
    try:
        return data.decode("utf-8").splitlines()
    except UnicodeDecodeError as exc:
        raise ResultFileError(f"{path}: not UTF-8 text: {exc}") from exc


_EXPECTED = ("a code 0, 1 or 2, a box x,y,w,h, a polygon x1,y1,x2,y2,x3,y3,... or a mask "
             "mX,Y,W,H,RLE...")


def _parse_mask(text: str, where: str) -> Mask:
    try:
        values = [int(t) for t in text.split(",")]
    except ValueError:
        raise ResultFileError(f"{where}: mask {text[:40]!r} is not integers, expected "
                              f"{_EXPECTED}") from None
    if len(values) < 4 or values[2] < 0 or values[3] < 0:
        raise ResultFileError(f"{where}: a mask needs x, y, width >= 0, height >= 0 and run "
                              f"lengths, expected {_EXPECTED}")
    try:
        return Mask(mask_from_rle(values[4:], values[2], values[3]), (values[0], values[1]))
    except ValueError as exc:
        raise ResultFileError(f"{where}: {exc}, expected {_EXPECTED}") from None


def _parse_line(line: str, where: str) -> tuple[int, Region]:
    """(code, region) of one text line: REGION and the region, or a code and None."""
    if not line:
        raise ResultFileError(f"{where}: empty line, expected {_EXPECTED}")
    if line[0] == "m":
        return REGION, _parse_mask(line[1:], where)
    try:
        values = np.array([float(t) for t in line.split(",")])
    except ValueError:
        raise ResultFileError(f"{where}: {line!r} is not numbers, expected {_EXPECTED}") from None
    if values.size == 1:
        if values[0] not in (0.0, 1.0, 2.0):
            raise ResultFileError(f"{where}: unknown code {line!r}, expected {_EXPECTED}")
        return int(values[0]), None
    if values.size == 4 or (values.size >= 6 and values.size % 2 == 0):
        if np.isnan(values).any():
            return int(TrajectoryCodes.UNKNOWN), None  # the toolkit reads these as 0
        if not np.isfinite(values).all():
            raise ResultFileError(f"{where}: infinite value in {line!r}, expected {_EXPECTED}")
        if not np.isfinite(region_box(values)).all():  # a polygon spanning -1e308..1e308
            raise ResultFileError(f"{where}: the box of {line!r} overflows, expected "
                                  f"{_EXPECTED}")
        return REGION, values
    raise ResultFileError(f"{where}: {values.size} values in {line!r}, expected {_EXPECTED}")


def _read_binary(data: bytes, path: str | os.PathLike) -> list[tuple[int, Region]]:
    """vot-toolkit's binary trajectory: int16 version 1, uint32 frame count, then per frame a
    uint8 kind: 0 code (uint32), 1 rectangle (4 float32), 2 polygon (uint16 corner count,
    float32 x, y each), 3 mask (int16 x, y, uint16 width, height, count, uint16 run lengths);
    all little-endian. (Kind 4, a point, has no overlap in a VOT analysis and is refused.)"""
    offset = 0

    def take(fmt: str) -> tuple[Any, ...]:
        nonlocal offset
        try:
            values = struct.unpack_from("<" + fmt, data, offset)
        except struct.error:
            raise ResultFileError(f"{path}: binary trajectory ends early at byte {offset}") \
                from None
        offset += struct.calcsize("<" + fmt)
        return values

    _, length = take("hI")
    out: list[tuple[int, Region]] = []
    for frame in range(1, length + 1):
        (kind,) = take("B")
        if kind == 0:
            (code,) = take("I")
            if code not in (0, 1, 2):
                raise ResultFileError(f"{path}: frame {frame}: unknown code {code}")
            out.append((int(code), None))
        elif kind == 1:
            values = np.array(take("4f"), dtype=np.float64)
            out.append((int(TrajectoryCodes.UNKNOWN), None) if np.isnan(values).any()
                       else (REGION, values))
        elif kind == 2:
            (count,) = take("H")
            values = np.array(take(f"{2 * count}f"), dtype=np.float64)
            if count < 3:
                raise ResultFileError(f"{path}: frame {frame}: a polygon of {count} corners")
            out.append((int(TrajectoryCodes.UNKNOWN), None) if np.isnan(values).any()
                       else (REGION, values))
        elif kind == 3:
            x, y, w, h, count = take("hhHHH")
            try:
                mask = mask_from_rle(take(f"{count}H"), w, h)
            except ValueError as exc:
                raise ResultFileError(f"{path}: frame {frame}: {exc}") from None
            out.append((REGION, Mask(mask, (x, y))))
        else:
            raise ResultFileError(f"{path}: frame {frame}: region kind {kind} is not a code, "
                                  "rectangle, polygon or mask")
    if offset != len(data):
        raise ResultFileError(f"{path}: {len(data) - offset} bytes after the {length} frames")
    return out


def read_vot_trajectory(path: str | os.PathLike) -> VotTrajectory:
    """Read a vot-toolkit trajectory, text or binary (``.bin``, told by its first bytes as
    the toolkit tells them); polygons and masks are kept, a region with a NaN reads as code
    0. A malformed line is a ResultFileError (a ValueError) naming file and line."""
    data = _read_bytes(path)
    if _is_binary(data):
        frames = _read_binary(data, path)
    else:
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ResultFileError(f"{path}: not UTF-8 text: {exc}") from exc
        frames = [_parse_line(raw.strip(), f"{path}: line {lineno}")
                  for lineno, raw in enumerate(text.splitlines(), start=1)]
    codes = np.array([c for c, _ in frames], dtype=np.int8)
    return VotTrajectory(codes, None, tuple(r for _, r in frames))


def format_vot_times(times: Sequence[float | None] | np.ndarray,
                     frames: int | None = None) -> str:
    """Per-frame seconds, one per line, an empty line for None/NaN (``_time.value``);
    ``frames``: the length of the run's trajectory, which the times must match."""
    if frames is not None and len(times) != frames:
        raise ValueError(f"{len(times)} times for {frames} frames")
    lines = ["" if t is None or math.isnan(float(t)) else str(float(t)) for t in times]
    return "".join(line + "\n" for line in lines)


def read_vot_times(path: str | os.PathLike) -> np.ndarray:
    """Per-frame times from a ``_time.value`` file; NaN for an empty line."""
    out = []
    for lineno, raw in enumerate(_read_lines(path), start=1):
        line = raw.strip()
        try:
            out.append(float(line) if line else math.nan)
            if math.isinf(out[-1]):  # inf, or 1e400 read as inf
                raise ValueError(line)
        except ValueError:
            raise ResultFileError(f"{path}: line {lineno}: {line!r} is not a finite number, "
                                  "expected a time in seconds or an empty line") from None
    return np.array(out, dtype=np.float64)
