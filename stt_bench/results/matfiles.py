"""OTB MATLAB result files (``*.mat``), read in a separate reader process: scipy crashing
on a corrupt file costs that file, never the report."""

from __future__ import annotations

import contextlib
import math
import os
import threading
from pathlib import Path

import numpy as np

from stt_bench.errors import ResultFileError

__all__ = ["read_mat_result"]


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
        """End the reader child (at exit, or so the next read forks a fresh one)."""
        if self.pid:
            self._close_pipes()
            with contextlib.suppress(ChildProcessError):
                os.waitpid(self.pid, 0)
            self.pid = 0

    def read(self, path: Path) -> tuple[np.ndarray, float, int | None]:
        """Boxes, fps and start frame of one .mat file, read in the child (one at a time:
        the pipes carry one request)."""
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
