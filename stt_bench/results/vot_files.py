"""vot-toolkit's trajectory model and file format: ``1`` / ``2`` / ``0`` codes and regions,
per-frame ``_time.value`` files, and their paths in a vot-toolkit workspace.

A run is written the one way every run is: ``ResultStore.write_run`` with the files
:func:`format_vot_trajectory` and :func:`format_vot_times` give (what the VOT supervised
experiment's runs return).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

import numpy as np

from stt_bench.boxes import polygon_to_box
from stt_bench.results.store import ResultFileError, atomic_write_text, run_file

__all__ = ["REGION", "Entry", "TrajectoryCodes", "TrajectoryLike", "VotTrajectory", "as_trajectory",
           "format_vot_times", "format_vot_trajectory", "read_vot_times", "read_vot_trajectory",
           "vot_time_path", "vot_trajectory_path", "write_vot_trajectory"]


#: Code in :attr:`VotTrajectory.codes` for a frame that holds a region.
REGION = -1


class TrajectoryCodes(IntEnum):
    """The special per-frame values of VOT's raw results."""

    UNKNOWN = 0  # not tracked: skipped after a failure
    INITIALIZATION = 1
    FAILURE = 2


Entry = int | Sequence[float]


@dataclass(frozen=True, eq=False)
class VotTrajectory:
    """One supervised run: ``codes`` (N,) int8, :data:`REGION` (-1) where the frame holds a
    box, else a :class:`TrajectoryCodes`; ``boxes`` (N, 4) float64 [x, y, w, h], NaN where
    the frame holds a code."""

    codes: np.ndarray
    boxes: np.ndarray

    def __post_init__(self) -> None:
        codes = np.asarray(self.codes, dtype=np.int8).reshape(-1)
        boxes = np.asarray(self.boxes, dtype=np.float64)
        if boxes.ndim != 2 or boxes.shape != (codes.size, 4):
            raise ValueError(f"expected boxes of shape ({codes.size}, 4), got {boxes.shape}")
        if not np.isin(codes, (REGION, *TrajectoryCodes)).all():
            raise ValueError(f"codes must be {REGION} (region) or 0, 1, 2")
        boxes = np.where((codes == REGION)[:, None], boxes, np.nan)
        if not np.isfinite(boxes[codes == REGION]).all():
            raise ValueError("a region entry has a non-finite value")
        object.__setattr__(self, "codes", codes)
        object.__setattr__(self, "boxes", boxes)

    def __len__(self) -> int:
        return int(self.codes.size)

    @classmethod
    def from_entries(cls, entries: Iterable[Entry]) -> VotTrajectory:
        """From per-frame entries: an int code (0, 1, 2) or a box [x, y, w, h]."""
        codes: list[int] = []
        boxes: list[Sequence[float]] = []
        nan4 = (math.nan,) * 4
        for i, entry in enumerate(entries):
            if isinstance(entry, int | np.integer):
                if int(entry) not in TrajectoryCodes._value2member_map_:
                    raise ValueError(f"entry {i}: code {int(entry)} is not 0, 1 or 2")
                codes.append(int(entry))
                boxes.append(nan4)
            else:
                box = tuple(float(v) for v in entry)
                if len(box) != 4:
                    raise ValueError(f"entry {i}: expected a code or [x, y, w, h], got {entry!r}")
                codes.append(REGION)
                boxes.append(box)
        return cls(np.array(codes, dtype=np.int8), np.array(boxes, dtype=np.float64).reshape(-1, 4))

    def entries(self) -> list[int | tuple[float, float, float, float]]:
        """Per-frame entries: an int code or an (x, y, w, h) tuple."""
        return [int(c) if c != REGION else tuple(float(v) for v in b)  # type: ignore[misc]
                for c, b in zip(self.codes.tolist(), self.boxes, strict=True)]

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


def vot_time_path(root: str | os.PathLike, tracker: str, experiment: str, sequence: str,
                  repetition: int = 1) -> Path:
    """``root/<tracker>/<experiment>/<sequence>/<sequence>_<rep:03d>_time.value``."""
    return Path(root) / tracker / experiment / run_file(sequence, repetition, "_time.value")


def _format_value(v: float) -> str:
    # The toolkit keeps regions as float32 and writes str(float(value)).
    return str(float(np.float32(v)))


def format_vot_trajectory(entries: TrajectoryLike) -> str:
    """One run as the text of vot-toolkit's trajectory file."""
    traj = as_trajectory(entries)
    lines = [str(int(c)) if c != REGION else ",".join(_format_value(v) for v in box)
             for c, box in zip(traj.codes.tolist(), traj.boxes.tolist(), strict=True)]
    return "".join(line + "\n" for line in lines)


def write_vot_trajectory(path: str | os.PathLike, entries: TrajectoryLike) -> None:
    """Write one run as vot-toolkit's text trajectory (atomically)."""
    atomic_write_text(Path(path), format_vot_trajectory(entries))


def _read_lines(path: str | os.PathLike) -> list[str]:
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ResultFileError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    if data[:2] == b"\x01\x00":
        raise ResultFileError(f"{path}: vot-toolkit's binary trajectory format is not supported")
    try:
        return data.decode("utf-8").splitlines()
    except UnicodeDecodeError as exc:
        raise ResultFileError(f"{path}: not UTF-8 text: {exc}") from exc


def read_vot_trajectory(path: str | os.PathLike) -> VotTrajectory:
    """Read a vot-toolkit text trajectory; a polygon is read as its axis-aligned box, a
    region with a NaN as code 0. A malformed line is a ResultFileError (a ValueError) naming
    file and line."""
    codes: list[int] = []
    boxes: list[np.ndarray] = []
    nan4 = np.full(4, np.nan)
    expected = "a code 0, 1 or 2, a box x,y,w,h or a polygon x1,y1,x2,y2,x3,y3,..."
    for lineno, raw in enumerate(_read_lines(path), start=1):
        line = raw.strip()
        where = f"{path}: line {lineno}"
        if not line:
            raise ResultFileError(f"{where}: empty line, expected {expected}")
        if line[0] == "m":
            raise ResultFileError(f"{where}: masks are not supported, expected {expected}")
        try:
            values = np.array([float(t) for t in line.split(",")])
        except ValueError:
            raise ResultFileError(f"{where}: {line!r} is not numbers, "
                                  f"expected {expected}") from None
        if values.size == 1:
            if values[0] not in (0.0, 1.0, 2.0):
                raise ResultFileError(f"{where}: unknown code {line!r}, expected {expected}")
            codes.append(int(values[0]))
            boxes.append(nan4)
        elif values.size == 4 or (values.size >= 6 and values.size % 2 == 0):
            if np.isnan(values).any():
                codes.append(int(TrajectoryCodes.UNKNOWN))  # the toolkit reads these as 0
                boxes.append(nan4)
                continue
            if not np.isfinite(values).all():
                raise ResultFileError(f"{where}: infinite value in {line!r}, expected {expected}")
            box = values if values.size == 4 else polygon_to_box(values)[0]
            if not np.isfinite(box).all():  # a polygon spanning -1e308..1e308 overflows
                raise ResultFileError(f"{where}: the box of {line!r} overflows, expected "
                                      f"{expected}")
            codes.append(REGION)
            boxes.append(box)
        else:
            raise ResultFileError(f"{where}: {values.size} values in {line!r}, expected {expected}")
    return VotTrajectory(np.array(codes, dtype=np.int8), np.array(boxes).reshape(-1, 4))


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
