"""A Tracker that runs an external process over the TraX protocol (the ``vot-trax`` client).

The process is started on the first ``init`` (``command`` split like a shell would, never run
through one; ``cwd`` and ``env`` as given; a session of its own so that everything it starts is
killed with it). Each later ``init`` re-initialises the same process (TraX's ``initialize``, as
vot-toolkit does after a failure); a process that has died is started again.

Per frame:

* the image goes as raw RGB memory, a PNG file in a private temporary folder or a PNG buffer,
  whichever the tracker accepts (``image = "auto"``: in that order of preference); files are
  written from our RGB arrays in OpenCV's BGR order, so a tracker reading them with
  ``cv2.imread`` gets the colours right;
* the answer is a rectangle, polygon or mask, converted to its axis-aligned ``[x, y, w, h]``
  (a special region, "no prediction", is a NaN box); an object property ``confidence`` is
  returned as the confidence; an ``stt.box`` property (stt-bench's own server sends one) is
  taken instead of the region because it is exact, where a TraX rectangle is a C float with
  four decimals;
* :attr:`TraxTracker.reported_time` is the time **as TraX reports it**: the seconds that
  vot-trax's ``Client`` measured between sending the request and receiving the answer (what
  vot-toolkit records as the tracker's time). It excludes our image encoding and the write of
  the request, and includes the tracker's decoding of the image, its work and the reply.
  :attr:`TraxTracker.tracker_time` is the ``stt.time`` the tracker reported itself (stt-bench's
  server: ``init`` / ``update`` only), or None.

Every call is watched: no answer within ``timeout`` seconds kills the process group and raises
:class:`TraxTimeout`; a process that exits, or cannot be started, raises :class:`TraxError`.
Both name the tracker and its command and quote the end of its stderr. :meth:`close` (also
run when the tracker is garbage-collected and at interpreter exit) sends ``quit``, waits
briefly, kills what is left and removes the temporary folder.
"""

from __future__ import annotations

import contextlib
import math
import os
import shlex
import shutil
import signal
import string
import subprocess
import tempfile
import threading
import weakref
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, TypeVar

import numpy as np

from stt_bench.contract import (
    PROP_BOX,
    PROP_CONFIDENCE,
    PROP_SEED,
    PROP_TIME,
    Tracker,
    UpdateResult,
    box_to_text,
    import_trax,
    region_to_box,
    text_to_box,
)

__all__ = ["TraxError", "TraxParams", "TraxTimeout", "TraxTracker", "command_problem"]

ImageMode = Literal["auto", "memory", "path", "buffer"]
T = TypeVar("T")

#: Environment variables of TraX's own plumbing; a child must not inherit ours.
_TRAX_VARIABLES = ("TRAX_IN", "TRAX_OUT", "TRAX_SOCKET")
_STDERR_TAIL = 12  # lines of the tracker's stderr quoted in an error
_QUIT_GRACE = 2.0  # seconds a tracker has to exit after quit before it is killed
HANDSHAKE = "the TraX handshake"


class TraxError(RuntimeError):
    """The external tracker could not be started, broke the protocol or exited."""


class TraxTimeout(TraxError):
    """The external tracker did not answer within its timeout and was killed."""


@dataclass(frozen=True)
class TraxParams:
    """How to run one external TraX tracker (each is a ``--set`` parameter)."""

    #: Command line, split like a shell would (``shlex``) but not run through one.
    command: str = ""
    #: Seconds to wait for the handshake and for each answer before the tracker is killed.
    timeout: float = 30.0
    #: How frames are passed: raw RGB memory, PNG file path, PNG buffer, or the first of
    #: these that the tracker accepts.
    image: ImageMode = "auto"
    #: Working directory of the process ("" = the current one; TOML trackers: the TOML's).
    cwd: str = ""
    #: Extra environment, NAME=VALUE items; ``$NAME`` / ``${NAME}`` expand from the
    #: environment built so far (``PYTHONPATH=/x:${PYTHONPATH}``).
    env: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not (isinstance(self.timeout, int | float) and self.timeout > 0):
            raise ValueError(f"timeout must be a number of seconds > 0, got {self.timeout!r}")
        for item in self.env:
            name, sep, _ = item.partition("=")
            if not sep or not name:
                raise ValueError(f"env item {item!r} is not NAME=VALUE")


def child_environment(params: TraxParams) -> dict[str, str]:
    """Our environment without TraX's plumbing variables, plus ``params.env`` (expanded)."""
    env = {k: v for k, v in os.environ.items() if k not in _TRAX_VARIABLES}
    for item in params.env:
        name, _, value = item.partition("=")
        env[name] = string.Template(value).safe_substitute(env)
    return env


def command_problem(params: TraxParams, name: str = "trax") -> str:
    """Why ``params`` cannot start a process ("" when it can): for ``TrackerSpec.check``."""
    if not params.command.strip():
        return f"needs --set {name}.command=COMMAND (the command that starts a TraX tracker)"
    try:
        argv = shlex.split(params.command)
    except ValueError as exc:
        return f"cannot split command {params.command!r}: {exc}"
    cwd = Path(params.cwd or ".").expanduser()
    if not cwd.is_dir():
        return f"its cwd {str(cwd)!r} is not a directory"
    program = argv[0]
    if os.sep in program or (os.altsep and os.altsep in program):
        path = Path(program).expanduser()
        path = path if path.is_absolute() else cwd / path
        if not (path.is_file() and os.access(path, os.X_OK)):
            return f"program {program!r} of its command is not an executable file (in {cwd})"
        return ""
    if shutil.which(program, path=child_environment(params).get("PATH", os.defpath)) is None:
        return f"program {program!r} of its command is not on PATH"
    return ""


class _Session:
    """One running external tracker: its process, vot-trax client and temporary folder."""

    def __init__(self, label: str, params: TraxParams) -> None:
        self.label = label
        self.params = params
        self.trax = import_trax()
        self.proc: subprocess.Popen[bytes] | None = None
        self.client: Any = None
        self.frame = 0  # 1-based number of the frame being (or last) processed
        self._log: deque[str] = deque(maxlen=_STDERR_TAIL)  # stray stdout lines (TraX log)
        self._partial: list[str] = []
        self._last_file: Path | None = None
        self._timed_out = threading.Event()
        self.workdir = Path(tempfile.mkdtemp(prefix="stt-trax-"))
        self.stderr_path = self.workdir / "stderr.log"
        reason = command_problem(params, label)
        if reason:
            self.close()
            raise TraxError(f"{self.describe()}: {reason}")
        try:
            with open(self.stderr_path, "wb") as stderr:
                self.proc = subprocess.Popen(
                    shlex.split(params.command), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                    stderr=stderr, cwd=params.cwd or None, env=child_environment(params),
                    start_new_session=True, bufsize=0)
        except OSError as exc:
            self.close()
            raise TraxError(f"{self.describe()}: cannot start it: {exc}") from None
        proc = self.proc
        assert proc.stdin is not None and proc.stdout is not None
        # vot-trax 4.0.2's Client needs a log callable (log=False fails in ctypes); ours
        # keeps the last lines the tracker printed on stdout outside the protocol.
        self.client = self._guarded(HANDSHAKE, lambda: self.trax.client.Client(
            stream=(proc.stdin.fileno(), proc.stdout.fileno()), log=self._on_log))
        if "color" not in self.client.channels:
            self.close()
            raise TraxError(f"{self.describe()}: it wants image channels "
                            f"{self.client.channels}; stt-bench sends colour frames only")
        self.image_mode = self._image_mode()

    # --- diagnostics ----------------------------------------------------------------------

    def describe(self) -> str:
        cwd = f" in {self.params.cwd}" if self.params.cwd else ""
        return f"trax tracker {self.label!r} (command: {self.params.command}{cwd})"

    def _on_log(self, text: str) -> None:
        if len(text) > 512:  # our own outgoing requests (images): not the tracker's output
            return
        for char in text:
            if char == "\n":
                line = "".join(self._partial).strip()
                self._partial.clear()
                if line and not line.startswith("@@TRAX:"):
                    self._log.append(line)
            elif len(self._partial) < 1000:
                self._partial.append(char)

    def _stderr_tail(self) -> str:
        try:
            lines = self.stderr_path.read_text(errors="replace").splitlines()
        except OSError:
            lines = []
        parts = []
        if lines:
            parts.append("last lines of its stderr:\n    " +
                         "\n    ".join(lines[-_STDERR_TAIL:]))
        if self._log:
            parts.append("it printed on stdout:\n    " + "\n    ".join(self._log))
        return ("; " + "; ".join(parts)) if parts else "; it wrote nothing on stderr"

    def _failure(self, what: str, exc: BaseException) -> TraxError:
        if self._timed_out.is_set():
            return TraxTimeout(f"{self.describe()}: no answer to {what} within "
                               f"{self.params.timeout:g} s (its timeout); the process was "
                               f"killed{self._stderr_tail()}")
        status = None
        if self.proc is not None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                status = self.proc.wait(timeout=1.0)
        if status is not None:
            how = (f"was killed by signal {-status}" if status < 0
                   else f"exited with status {status}")
            said = f" ({exc})" if str(exc) else ""
            return TraxError(f"{self.describe()} {how} during {what}{said}"
                             f"{self._stderr_tail()}")
        return TraxError(f"{self.describe()}: TraX error during {what}: {exc}"
                         f"{self._stderr_tail()}")

    # --- the watched call -----------------------------------------------------------------

    def _kill(self) -> None:
        proc = self.proc
        if proc is None or proc.poll() is not None:
            return
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)  # its own session: pgid == pid
        with contextlib.suppress(ProcessLookupError):
            proc.kill()

    def _on_timeout(self) -> None:
        self._timed_out.set()
        self._kill()

    def _guarded(self, what: str, call: Callable[[], T]) -> T:
        """``call()`` (a blocking vot-trax call) with the process killed after ``timeout``;
        any failure becomes a TraxError naming the tracker, or a TraxTimeout."""
        if self._timed_out.is_set() or self.proc is None or (
                self.client is None and what != HANDSHAKE):
            raise TraxError(f"{self.describe()}: its process is gone (see the first error)")
        timer = threading.Timer(self.params.timeout, self._on_timeout)
        timer.daemon = True
        timer.start()
        try:
            result = call()
        except (self.trax.TraxException, OSError) as exc:
            error = self._failure(what, exc)
            self.close()
            raise error from None
        finally:
            timer.cancel()
        if self._timed_out.is_set():  # answered just as the watchdog fired
            error = self._failure(what, TimeoutError())
            self.close()
            raise error
        return result

    # --- requests -------------------------------------------------------------------------

    @property
    def alive(self) -> bool:
        return (self.client is not None and self.proc is not None
                and self.proc.poll() is None and not self._timed_out.is_set())

    def _image_mode(self) -> str:
        accepted = list(self.client.image_formats)
        wanted = self.params.image
        if wanted == "auto":
            for mode in ("memory", "path", "buffer"):
                if mode in accepted:
                    return mode
        elif wanted in accepted:
            return wanted
        self.close()
        raise TraxError(f"{self.describe()}: it accepts images as {accepted or 'nothing'}; "
                        f"stt-bench can send memory, path or buffer (image = {wanted!r})")

    def _image(self, image: np.ndarray) -> Any:
        rgb = np.ascontiguousarray(image, dtype=np.uint8)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"expected an H x W x 3 RGB image, got shape {image.shape}")
        if self.image_mode == "memory":
            return self.trax.MemoryImage.create(rgb)
        import cv2

        bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        if self.image_mode == "buffer":
            ok, data = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
            if not ok:
                raise TraxError(f"{self.describe()}: cannot encode frame {self.frame} as PNG")
            return self.trax.BufferImage.create(data.tobytes())
        path = self.workdir / f"{self.frame:08d}.png"
        if not cv2.imwrite(str(path), bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
            raise TraxError(f"{self.describe()}: cannot write frame {self.frame} to {path}")
        self._last_file = path
        return self.trax.FileImage.create(str(path))

    def _forget_file(self) -> None:
        if self._last_file is not None:
            with contextlib.suppress(OSError):
                self._last_file.unlink()
            self._last_file = None

    def initialize(self, image: np.ndarray, box: np.ndarray, seed: int
                   ) -> tuple[list[Any], float]:
        self.frame = 1
        trax = self.trax
        x, y, w, h = (float(v) for v in box)
        objects = [(trax.Rectangle.create(x, y, w, h), {PROP_BOX: box_to_text(box)})]
        images = {"color": self._image(image)}
        properties = {PROP_SEED: str(int(seed))}
        try:
            return self._guarded(f"initialize (frame {self.frame})",
                                 lambda: self.client.initialize(images, objects, properties))
        finally:
            self._forget_file()

    def frame_request(self, image: np.ndarray) -> tuple[list[Any], float]:
        self.frame += 1
        images = {"color": self._image(image)}
        try:
            return self._guarded(f"frame {self.frame}",
                                 lambda: self.client.frame(images, {}, []))
        finally:
            self._forget_file()

    # --- shutdown -------------------------------------------------------------------------

    def close(self) -> None:
        """Quit, wait briefly, kill what is left, remove the temporary folder (idempotent)."""
        client, self.client = self.client, None
        proc = self.proc
        if client is not None:
            # Always quit, even a dead tracker: a terminated handle never writes again, so the
            # library's own clean-up (at garbage collection) cannot touch a reused descriptor.
            with contextlib.suppress(Exception):  # EPIPE when the process is gone
                client.quit()
            del client
        if proc is not None:
            for stream in (proc.stdin, proc.stdout):
                with contextlib.suppress(OSError):
                    if stream is not None:
                        stream.close()
            try:
                proc.wait(timeout=_QUIT_GRACE)
            except subprocess.TimeoutExpired:
                self._kill()
                with contextlib.suppress(subprocess.TimeoutExpired):
                    proc.wait(timeout=5.0)
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)  # anything it left behind in its group
        shutil.rmtree(self.workdir, ignore_errors=True)


class TraxTracker(Tracker):
    """An external tracker in any language, run over the TraX protocol (vot-trax client)."""

    name = "trax"
    Params = TraxParams

    def __init__(self, params: TraxParams | None = None, seed: int = 0, *,
                 label: str | None = None) -> None:
        super().__init__(params, seed)
        self.label = label or self.name
        #: Seconds of the last init / update as TraX reports them (vot-trax's measurement
        #: from request sent to answer received); None before the first answer.
        self.reported_time: float | None = None
        #: Seconds the tracker said its last init / update took (``stt.time``), or None.
        self.tracker_time: float | None = None
        self._session: _Session | None = None
        self._finalizer: weakref.finalize | None = None

    @property
    def pid(self) -> int | None:
        """The process id of the running external tracker, if one runs."""
        session = self._session
        return session.proc.pid if session is not None and session.proc is not None else None

    def _start(self) -> _Session:
        if self._session is not None and self._session.alive:
            return self._session
        self.close()
        session = _Session(self.label, self.params)
        self._session = session
        self._finalizer = weakref.finalize(self, session.close)
        return session

    def _answer(self, answer: tuple[list[Any], float], what: str
                ) -> tuple[np.ndarray, float]:
        objects, elapsed = answer
        session = self._session
        assert session is not None
        self.reported_time = float(elapsed)
        if not objects:
            raise TraxError(f"{session.describe()}: answered {what} with no region")
        region, properties = objects[0]
        box = text_to_box(properties.get(PROP_BOX))
        if box is None:
            box = region_to_box(region)
        self.tracker_time = _number(properties.get(PROP_TIME))
        confidence = _number(properties.get(PROP_CONFIDENCE))
        return box, (math.nan if confidence is None else confidence)

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        box = np.asarray(box, dtype=np.float64).reshape(4)
        self.reported_time = self.tracker_time = None
        session = self._start()
        self._answer(session.initialize(image, box, self.seed), "initialize")

    def update(self, image: np.ndarray) -> UpdateResult:
        session = self._session
        if session is None:
            raise TraxError(f"trax tracker {self.label!r}: update() before init()")
        self.reported_time = self.tracker_time = None
        box, confidence = self._answer(session.frame_request(image), f"frame {session.frame}")
        return box if math.isnan(confidence) else (box, confidence)

    def close(self) -> None:
        """Stop the external process (quit, then kill) and remove its temporary files."""
        session, self._session = self._session, None
        if self._finalizer is not None:
            self._finalizer.detach()
            self._finalizer = None
        if session is not None:
            session.close()

    def __repr__(self) -> str:
        return f"TraxTracker({self.label!r}, {self.params!r})"


def _number(text: str | None) -> float | None:
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        return None
