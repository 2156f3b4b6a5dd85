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

import contextlib
import math
import os
import threading
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stt_bench.datasets.base import Dataset
from stt_bench.results import ResultFileError, fps_summary, read_boxes, read_times

__all__ = [
    "LazyBoxes",
    "TrackerResults",
    "find_results",
    "load_or_leave_out",
    "load_results",
    "read_mat_result",
]

MAX_DEPTH = 3  # R/<dataset>/<tracker>/<param> is as deep as any toolkit nests


def _parse_numbers(text: str) -> np.ndarray:
    """All blank-separated numbers of a text in one C call (what :func:`read_times` accepts);
    ValueError if any token is not a number (numpy warns and stops early there)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            return np.fromstring(text, sep=" ")
        except (DeprecationWarning, ValueError) as exc:
            raise ValueError(str(exc)) from None


def _fast_boxes(path: Path) -> np.ndarray:
    """N x 4 boxes from a text result file, parsed by numpy's C ``loadtxt`` (which checks
    that every row has 4 columns); an irregular file goes through :func:`read_boxes` for its
    file-and-line error, so both give the same boxes or the same verdict."""
    try:
        lines = path.read_text(encoding="utf-8").strip().splitlines()
        if not lines:
            return np.empty((0, 4))
        first = lines[0]
        delimiter = "," if "," in first else None  # None: any blanks, as read_boxes
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            values = np.loadtxt(lines, delimiter=delimiter, comments=None, ndmin=2,
                                dtype=np.float64)
        # loadtxt skips blank lines, read_boxes refuses them: same row count or the slow path
        if values.shape == (len(lines), 4) and not np.isinf(values).any():
            return values
    except (OSError, ValueError, UnicodeDecodeError, Warning):
        pass
    return read_boxes(path)


def _fast_times(path: Path) -> np.ndarray:
    try:
        values = _parse_numbers(path.read_text(encoding="utf-8").strip())
        if not np.isinf(values).any():  # inf / 1e400: read_times names the line
            return values
    except (OSError, ValueError, UnicodeDecodeError):
        pass
    return read_times(path)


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


def read_mat_result(path: Path, isolate: bool = True) -> tuple[np.ndarray, float, int | None]:
    """Boxes, FPS and start frame from an OTB MATLAB result file (OPE: ``results{1}``).

    Accepts the toolkit's ``results`` cell of structs (type ``rect``) and plain ``result`` /
    ``res`` N x 4 matrices. Needs scipy (``pip install stt-bench[mat]``). With ``isolate``
    (where the OS can fork) the file is read in a child process: scipy's C reader segfaults
    on some corrupt files, and that must be one error naming the file, not the end of the
    report.
    """
    if isolate and hasattr(os, "fork"):
        return _MAT_READER.read(Path(path))
    return _read_mat(Path(path))


class _MatReader:
    """A forked child process that reads .mat files for us, one after another.

    Forking per file costs ~7 ms in a process with numpy loaded (100x the read itself), so
    one child serves every file, over a pipe, and a crash costs only that file: the next
    read starts a new child. Messages are length-prefixed pickles between our own processes.
    """

    def __init__(self) -> None:
        self.pid = 0
        self.to_child = self.from_child = -1
        self.lock = threading.Lock()  # one request at a time on the pipe
        if hasattr(os, "register_at_fork"):  # a forked process starts its own reader
            os.register_at_fork(after_in_child=self._forget)

    def _close_pipes(self) -> None:
        for fd in (self.to_child, self.from_child):
            with contextlib.suppress(OSError):
                os.close(fd)

    def _forget(self) -> None:
        """In a fork of this process: the reader is the parent's child, not ours."""
        if self.pid:
            self._close_pipes()
        self.pid = 0

    def _start(self) -> None:
        import atexit

        down_r, down_w = os.pipe()
        up_r, up_w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child (its after-fork hook has already forgotten any reader)
            os.close(down_w)
            os.close(up_r)
            _serve_mat(down_r, up_w)
        os.close(down_r)
        os.close(up_w)
        self.pid, self.to_child, self.from_child = pid, down_w, up_r
        atexit.register(self.stop)

    def stop(self) -> None:
        if self.pid:
            self._close_pipes()
            with contextlib.suppress(ChildProcessError):
                os.waitpid(self.pid, 0)
            self.pid = 0

    def read(self, path: Path) -> tuple[np.ndarray, float, int | None]:
        with self.lock:
            return self._read(path)

    def _read(self, path: Path) -> tuple[np.ndarray, float, int | None]:
        if not self.pid:
            self._start()
        try:
            _send(self.to_child, str(path))
            answer = _receive(self.from_child)
        except (OSError, EOFError):
            answer = None
        if answer is None:  # the child died on this file
            _, status = os.waitpid(self.pid, 0)
            self.pid = 0
            self._close_pipes()
            why = (f"signal {os.WTERMSIG(status)}" if os.WIFSIGNALED(status)
                   else f"exit status {os.waitstatus_to_exitcode(status)}")
            raise ResultFileError(f"{path}: the MATLAB reader (scipy) crashed on this file "
                                  f"({why}); it is corrupt or not a MATLAB file")
        if isinstance(answer, ResultFileError):
            raise answer
        return answer


def _send(fd: int, obj: object) -> None:
    import pickle

    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(len(data).to_bytes(8, "little") + data)
    while view:
        view = view[os.write(fd, view):]


def _receive(fd: int) -> object:
    import pickle

    def exactly(n: int) -> bytes:
        chunks, left = [], n
        while left:
            chunk = os.read(fd, min(left, 1 << 20))
            if not chunk:
                raise EOFError
            chunks.append(chunk)
            left -= len(chunk)
        return b"".join(chunks)

    return pickle.loads(exactly(int.from_bytes(exactly(8), "little")))


def _serve_mat(requests: int, replies: int) -> None:
    """The child's loop: a path in, (boxes, fps, start) or the ResultFileError out; it ends
    when the parent closes the pipe, without running the parent's cleanup handlers."""
    import faulthandler

    faulthandler.disable()  # a crash is reported by the parent, in one line
    code = 0
    try:
        while True:
            try:
                path = _receive(requests)
            except EOFError:
                break
            try:
                answer: object = _read_mat(Path(str(path)))
            except ResultFileError as exc:
                answer = exc
            _send(replies, answer)
    except BaseException:
        code = 1
    finally:
        os._exit(code)


_MAT_READER = _MatReader()


def _read_mat(path: Path) -> tuple[np.ndarray, float, int | None]:
    try:
        import scipy.io
    except ImportError:
        raise ResultFileError(f"{path}: reading OTB .mat results needs scipy "
                              "(pip install 'stt-bench[mat]')") from None
    try:
        mat = scipy.io.loadmat(str(path), squeeze_me=True, struct_as_record=False)
    except OSError as exc:  # missing, unreadable, a folder
        raise ResultFileError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except Exception as exc:  # scipy raises several types for corrupt files
        raise ResultFileError(f"{path}: not a readable MATLAB file ({exc})") from None
    fps, start = math.nan, None
    if "results" in mat:
        res = mat["results"]
        if isinstance(res, np.ndarray) and res.dtype == object:
            if res.size == 0:
                raise ResultFileError(f"{path}: 'results' is an empty cell")
            res = res.flat[0]  # OPE: the first (only) run
        kind = str(getattr(res, "type", "rect"))
        if kind != "rect":
            raise ResultFileError(f"{path}: result type {kind!r} is not supported (only "
                                  "'rect'); convert the boxes to [x y w h] first")
        boxes = np.asarray(getattr(res, "res", np.empty((0, 4))), dtype=np.float64)
        fps = float(np.asarray(getattr(res, "fps", math.nan), dtype=np.float64).ravel()[0]) \
            if np.size(getattr(res, "fps", math.nan)) else math.nan
        if hasattr(res, "startFrame"):
            start = int(np.asarray(res.startFrame).ravel()[0])
    else:
        keys = [k for k in ("result", "res", "results_rect") if k in mat]
        if not keys:
            have = ", ".join(k for k in mat if not k.startswith("__")) or "nothing"
            raise ResultFileError(f"{path}: expected a 'results' cell or a 'result' matrix, "
                                  f"found {have}")
        boxes = np.asarray(mat[keys[0]], dtype=np.float64)
    if boxes.ndim != 2 or boxes.shape[1] != 4:
        raise ResultFileError(f"{path}: expected N x 4 boxes [x y w h], got shape "
                              f"{boxes.shape}")
    return boxes, fps, start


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
    """(N - 1) / sum of update times, as :func:`stt_bench.results.fps_summary` defines it."""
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
    tr.boxes = {seq: _load_one(tr, seq, dataset) for seq in tr.files}
    for seq, tpath in tr.times.items():
        tr.fps[seq] = _tracking_fps(_fast_times(tpath))


def _load_one(tr: TrackerResults, seq: str, dataset: Dataset) -> np.ndarray:
    path = tr.files[seq]
    sequence = dataset[seq]
    first = 1  # the image number of a foreign result's row 1, when the file says so
    if path.suffix == ".mat":
        boxes, fps, start = read_mat_result(path)
        if math.isfinite(fps) and fps > 0:
            tr.fps[seq] = fps
        first = start if start is not None else 1
    else:
        boxes = _fast_boxes(path)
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
