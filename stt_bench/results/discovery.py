"""Finding and reading tracking results, ours and those written by other toolkits.

Layouts recognised under a results folder ``R`` (a tracker is a folder of per-sequence files):

- stt-bench (ours): ``R/<dataset>/<tracker>/<seq>.txt``, ``<seq>_time.txt``, ``<seq>.error.txt``;
- pysot-toolkit: ``R/<DATASET>/<tracker>/<seq>.txt`` (comma separated, no times);
- got10k-toolkit: ``R/[<DATASET>/]<tracker>/<seq>.txt`` with ``times/<seq>_time.txt``;
- pytracking: ``R/<tracker>/<param>/<seq>.txt`` (tab separated integers) + ``<seq>_time.txt``;
- OTB MATLAB toolkit: ``<seq>_<tracker>.mat`` files (``results{1}.res``, ``.fps``, ``.type``),
  several trackers in one folder, read with ``scipy.io.loadmat`` (the ``mat`` extra).

Sequence names are matched through :meth:`Dataset.resolve` (so got10k's ``Jogging.1`` or
pytracking's ``Jogging_1`` find ``Jogging-1``), then case-insensitively (the MATLAB toolkit
names OTB-2013 sequences in lower case: ``basketball_KCF.mat``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stt_bench.datasets.base import Dataset
from stt_bench.results import parser
from stt_bench.results.matfiles import read_mat_result
from stt_bench.results.store import ResultFileError
from stt_bench.results.timing import fps_summary

__all__ = ["MAX_DEPTH", "LazyBoxes", "TrackerResults", "find_results", "load_or_leave_out",
           "load_results"]


MAX_DEPTH = 3  # R/<dataset>/<tracker>/<param> is as deep as any toolkit nests


@dataclass
class TrackerResults:
    """One tracker's results for one dataset, as found on disk."""

    name: str
    layout: str  # "stt-bench", "got10k", "pysot", "pytracking", "otb-mat"
    directory: Path
    files: dict[str, Path] = field(default_factory=dict)  # canonical sequence -> result file
    #: canonical sequence -> boxes; filled by :func:`load_results` (or lazily, file by file,
    #: when the evaluation came from the cache)
    boxes: Mapping[str, np.ndarray] = field(default_factory=dict)
    fps: dict[str, float] = field(default_factory=dict)
    failed: dict[str, Path] = field(default_factory=dict)  # sequence -> its .error.txt
    notes: list[str] = field(default_factory=list)  # warnings naming files
    times: dict[str, Path] = field(default_factory=dict)  # sequence -> its _time.txt

    def paths(self) -> list[Path]:
        """Every file the evaluation of this tracker reads (what a cache key must cover)."""
        return [*self.files.values(), *self.times.values(), *self.failed.values()]


class LazyBoxes(Mapping[str, np.ndarray]):
    """A tracker's boxes read on first use, one file at a time (a report whose evaluation
    came from the cache reads only the sequences its qualitative figure shows)."""

    def __init__(self, tr: TrackerResults, dataset: Dataset) -> None:
        self._tr, self._dataset = tr, dataset
        self._loaded: dict[str, np.ndarray] = {}

    def __getitem__(self, seq: str) -> np.ndarray:
        if seq not in self._loaded:
            if seq not in self._tr.files:
                raise KeyError(seq)
            self._loaded[seq] = _load_one(self._tr, seq, self._dataset)
        return self._loaded[seq]

    def __iter__(self) -> Iterator[str]:
        return iter(self._tr.files)

    def __len__(self) -> int:
        return len(self._tr.files)


def _loose(name: str) -> str:
    return "".join(ch for ch in name.lower() if ch not in "-._ ")


class _Names:
    """Sequence-name resolution: exact / alias via the dataset, then case-insensitive."""

    def __init__(self, dataset: Dataset) -> None:
        self.dataset = dataset
        self.lower: dict[str, str | None] = {}
        for s in dataset:
            for n in (s.name, *s.aliases):
                key = n.lower()
                prev = self.lower.get(key, s.name)
                self.lower[key] = s.name if prev == s.name else None  # None: ambiguous
        # last resort, separators ignored: the OTB toolkit's "Human4.2", "jogging-1"
        self.loose: dict[str, str | None] = {}
        for s in dataset:
            for n in (s.name, *s.aliases):
                key = _loose(n)
                prev = self.loose.get(key, s.name)
                self.loose[key] = s.name if prev == s.name else None

    def __call__(self, name: str) -> str | None:
        return (self.dataset.resolve(name) or self.lower.get(name.lower())
                or self.loose.get(_loose(name)))


def _stem(name: str) -> str | None:
    """The sequence part of a result file name, or None for files that hold no boxes."""
    if not name.endswith(".txt") or name.endswith("_time.txt") or name.endswith(".error.txt"):
        return None
    return name[: -len(".txt")]


def _candidate_dirs(root: Path) -> list[Path]:
    """Folders under ``root`` (root included) up to MAX_DEPTH, breadth first, sorted."""
    out: list[Path] = []
    level = [root]
    for _ in range(MAX_DEPTH + 1):
        out.extend(level)
        nxt: list[Path] = []
        for d in level:
            try:
                with os.scandir(d) as it:  # d_type: no stat per entry
                    subdirs = sorted(e.name for e in it if e.is_dir()
                                     and not e.name.startswith(".") and e.name != "times")
            except OSError:
                continue
            nxt.extend(d / name for name in subdirs)
        level = nxt
    return out


def _split_mat_name(stem: str, names: _Names) -> tuple[str, str] | None:
    """``Human4_2_siamfc3s`` -> ("Human4-2", "siamfc3s"): the longest prefix that is a sequence."""
    cuts = [i for i, ch in enumerate(stem) if ch == "_"]
    for i in reversed(cuts):
        seq = names(stem[:i])
        if seq is not None and stem[i + 1:]:
            return seq, stem[i + 1:]
    return None


def _listing(directory: Path) -> list[str]:
    """File names in ``directory``, sorted (empty when it cannot be read)."""
    try:
        with os.scandir(directory) as it:
            return sorted(e.name for e in it if e.is_file())
    except OSError:
        return []


def _tracker_from_dir(directory: Path, name: str, layout: str, names: _Names,
                      dataset: Dataset, listing: list[str] | None = None
                      ) -> TrackerResults | None:
    tr = TrackerResults(name=name, layout=layout, directory=directory)
    listing = _listing(directory) if listing is None else listing
    for fname in listing:
        if fname.endswith(".error.txt"):
            seq = names(fname[: -len(".error.txt")])
            if seq is not None:
                tr.failed[seq] = directory / fname
            continue
        stem = _stem(fname)
        if stem is None:
            continue
        seq = names(stem)
        if seq is None or seq in tr.files:
            continue
        tr.files[seq] = directory / fname
    for seq in list(tr.failed):
        if seq in tr.files:  # a later successful run wins
            del tr.failed[seq]
    if not tr.files and not tr.failed:
        return None
    here = set(listing)
    times_dir = directory / "times"
    in_times = set(_listing(times_dir))
    if layout == "auto":
        if times_dir.is_dir():
            tr.layout = "got10k"
        elif any(f"{p.name[:-4]}_time.txt" in here for p in tr.files.values()):
            sample = next(iter(tr.files.values()))
            first = sample.read_text(encoding="utf-8", errors="replace").split("\n", 1)[0]
            tr.layout = "pytracking" if "\t" in first else "stt-bench"
        else:
            tr.layout = "pysot"
    for seq, path in tr.files.items():
        tname = f"{path.name[: -len('.txt')]}_time.txt"
        if tname in here:
            tr.times[seq] = directory / tname
        elif tname in in_times:
            tr.times[seq] = times_dir / tname
    return tr


def _tracking_fps(times: np.ndarray) -> float:
    """(N - 1) / sum of update times, as :func:`stt_bench.results.timing.fps_summary` defines it."""
    updates = times[1:]
    total = float(updates.sum())
    return updates.size / total if total > 0 else fps_summary(times)["fps"]


def _trackers_from_mat_dir(directory: Path, names: _Names, listing: list[str]
                           ) -> dict[str, TrackerResults]:
    out: dict[str, TrackerResults] = {}
    for path in (directory / f for f in listing if f.endswith(".mat")):
        stem = path.stem
        seq = names(stem)
        if seq is not None:
            tname = directory.name  # one tracker per folder: <seq>.mat
        else:
            split = _split_mat_name(stem, names)
            if split is None:
                continue
            seq, tname = split
        tr = out.setdefault(tname, TrackerResults(name=tname, layout="otb-mat",
                                                  directory=directory))
        if seq not in tr.files:
            tr.files[seq] = path
    return out


def find_results(dataset: Dataset, results_dir: Path, trackers: list[str] | None = None,
                 load: bool = True, skipped: list[str] | None = None
                 ) -> dict[str, TrackerResults]:
    """Every tracker with results for ``dataset`` under ``results_dir``.

    Our layout ``<results>/<dataset>/<tracker>`` is searched first; a tracker name found
    again in another layout deeper down is skipped (the first wins). ``trackers`` restricts
    (and orders) the names; an unknown one raises ValueError listing those found. With
    ``load`` the boxes (and FPS) are read; result files are not checked against the ground
    truth here (see :func:`stt_bench.reports.run_report`). When ``trackers`` is not given, a
    tracker whose files cannot be read (e.g. an affine-type OTB .mat) is left out and the
    reason, naming the file, is appended to ``skipped``; a named tracker raises instead.
    """
    root = Path(results_dir)
    if not root.is_dir():
        raise ResultFileError(f"{root}: results folder not found")
    names = _Names(dataset)
    found: dict[str, TrackerResults] = {}
    ours = root / dataset.name
    if ours.is_dir():
        for d in sorted(p for p in ours.iterdir() if p.is_dir() and not p.name.startswith(".")):
            tr = _tracker_from_dir(d, d.name, "stt-bench", names, dataset)
            if tr is not None:
                found[d.name] = tr
    for d in _candidate_dirs(root):
        if d.parent == ours or d == ours:
            continue
        listing = _listing(d)
        for tname, tr in _trackers_from_mat_dir(d, names, listing).items():
            found.setdefault(tname, tr)
        if d == root:
            continue
        if "run.json" in listing:
            continue  # stt-bench results of another dataset (same sequence names, other GT)
        tr = _tracker_from_dir(d, d.name, "auto", names, dataset, listing)
        if tr is None:
            continue
        parts = d.relative_to(root).parts
        if tr.layout == "pytracking" and len(parts) >= 2:
            tr.name = f"{parts[-2]}_{parts[-1]}"  # pytracking nests <tracker>/<parameter>
        if tr.name not in found:
            found[tr.name] = tr
    if trackers:
        unknown = [t for t in trackers if t not in found]
        if unknown:
            have = ", ".join(sorted(found)) or "none"
            raise ValueError(f"{root}: no results for tracker(s) {', '.join(unknown)} on "
                             f"dataset {dataset.name!r} (found: {have})")
        found = {t: found[t] for t in trackers}
    if load:
        for name in list(found):
            load_or_leave_out(found, name, dataset, strict=bool(trackers), skipped=skipped)
    return found


def load_or_leave_out(found: dict[str, TrackerResults], name: str, dataset: Dataset, *,
                      strict: bool, skipped: list[str] | None = None) -> bool:
    """:func:`load_results` of ``found[name]``; True when it loaded. An unreadable tracker
    (e.g. an affine-type OTB .mat) raises when ``strict`` (the user named it), else it is
    removed from ``found`` and the reason, naming the file, appended to ``skipped``."""
    try:
        load_results(found[name], dataset)
    except ResultFileError as exc:
        if strict:
            raise
        del found[name]
        if skipped is not None:
            skipped.append(f"tracker {name!r} left out: {exc}")
        return False
    return True


def load_results(tr: TrackerResults, dataset: Dataset) -> None:
    """Read every box and time file of ``tr`` (ResultFileError naming the file and line)."""
    text = [seq for seq, path in tr.files.items() if path.suffix != ".mat"]
    # the plain text files in one parse (a LaSOT-size tracker: 280 files, 700,000 rows);
    # the others, file by file, in order, so the first bad file is still the one named
    read = dict(zip(text, parser.plain_boxes([tr.files[s] for s in text]), strict=True))
    tr.boxes = {seq: _load_one(tr, seq, dataset, read.get(seq)) for seq in tr.files}
    times = dict(zip(tr.times, parser.plain_times(list(tr.times.values())), strict=True))
    for seq, tpath in tr.times.items():
        found = times[seq]
        tr.fps[seq] = _tracking_fps(found if found is not None else parser.read_times(tpath))


def _load_one(tr: TrackerResults, seq: str, dataset: Dataset,
              boxes: np.ndarray | None = None) -> np.ndarray:
    """``seq``'s boxes from its file (``boxes``: already read from it)."""
    path = tr.files[seq]
    sequence = dataset[seq]
    first = 1  # the image number of a foreign result's row 1, when the file says so
    if path.suffix == ".mat":
        boxes, fps, start = read_mat_result(path)
        if math.isfinite(fps) and fps > 0:
            tr.fps[seq] = fps
        first = start if start is not None else 1
    elif boxes is None:
        boxes = parser.read_boxes(path)
    extra = len(boxes) - len(sequence)
    if tr.layout != "stt-bench" and extra > 0 and extra == sequence.start_frame - first:
        # A foreign run that began before the evaluated range (MDNet's Tiger1 from image
        # 1, OPE from 6): keep the rows of the evaluated frames. Only when the count fits
        # exactly; the toolkits' startFrame fields are otherwise unreliable (BlurCar1's
        # published results say 1 and hold the 742 rows of frames 247-988).
        boxes = boxes[extra:]
        tr.notes.append(f"{path}: {len(boxes) + extra} rows start at image {first}; the "
                        f"sequence is evaluated from image {sequence.start_frame}, so its "
                        f"first {extra} row(s) were dropped")
    return boxes
