"""Serve a registered stt-bench tracker over the TraX protocol on stdio.

This is how vot-toolkit (or any TraX client) evaluates our trackers: it starts
``stt-bench serve --tracker NAME`` (or ``python -m stt_bench.trax --tracker NAME``), talks
TraX on the process's stdin / stdout and measures the time of each request itself.

The server declares multi-object support (TraX 4, the VOTS protocol): vot-toolkit 0.9 only
runs TraX trackers that do (see :mod:`stt_bench.trax.vot_runtime` for its supervised
experiment), and a single-object client (one object per ``initialize``) sees no difference.
What the server does, per TraX request:

* ``initialize``: every tracker of the session is closed and a **fresh** one is made per
  object of the request (as the runner makes one per sequence), each ``init`` with the frame
  and its object's box; an ``initialize`` is also how a client drops objects. The seed is the
  ``stt.seed`` property of the request when the client sends one (stt-bench's own client
  sends its per-sequence job seed), else ``--seed``; object k (0-based) gets seed + k, so a
  single object gets the seed itself. A second ``initialize`` in the same session
  (vot-toolkit's re-initialisation after a failure) starts from fresh trackers.
* ``frame``: ``update`` of each tracker on the frame; objects the request adds get a fresh
  tracker initialised on this frame, after the others. The reply holds one status per object,
  in the order the client gave them: the box as a TraX rectangle.
* ``quit`` / end of input: the process exits with status 0.

Images arrive as files (vot-toolkit's choice), raw memory (RGB) or encoded buffers; all are
decoded to the RGB ``uint8`` arrays of the tracker contract. Regions may be rectangles or
polygons (polygons are reduced to their axis-aligned bounding box).

Every reply's object properties carry, besides the TraX region:

``confidence``
    the tracker's confidence when ``update`` returned one (vot-toolkit's long-term key);
``stt.box``
    the box as four comma-separated ``repr`` floats. A TraX rectangle is a C ``float`` printed
    with four decimals, so it loses precision; a client that reads ``stt.box`` (stt-bench's
    does) gets the tracker's float64 box bit for bit;
``stt.time``
    the seconds ``init`` / ``update`` took inside this process (``time.perf_counter`` around
    that call only), for comparing with the time the client measured over TraX.

The TraX channel is moved off file descriptor 1 before the tracker is built: anything a
tracker or a library prints (Python or C) goes to stderr and cannot corrupt the protocol.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
import traceback
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import numpy as np

from stt_bench.contract.tracker import (
    ParameterError,
    TrackerSpec,
    TrackerUnavailable,
    build_params,
    close_tracker,
)
from stt_bench.errors import TraxMissing
from stt_bench.execution.loop import as_box

__all__ = [
    "PROP_BOX",
    "PROP_CONFIDENCE",
    "PROP_SEED",
    "PROP_TIME",
    "TraxMissing",
    "box_to_text",
    "image_to_rgb",
    "main",
    "region_to_box",
    "serve",
    "text_to_box",
]

#: Object property with the exact box, ``repr`` floats "x,y,w,h" (both directions).
PROP_BOX = "stt.box"
#: Object property with the tracker's confidence (the key vot-toolkit's analyses read).
PROP_CONFIDENCE = "confidence"
#: Initialize property with the seed the served tracker should use.
PROP_SEED = "stt.seed"
#: Object property with the seconds init / update took inside the serving process.
PROP_TIME = "stt.time"

TRAX_PIN = "vot-trax==4.0.2"


def import_trax() -> Any:
    """The ``trax`` module, or a TraxMissing saying how to install it."""
    try:
        import trax
        import trax.client  # noqa: F401 - the client half is a submodule
    except ImportError as exc:
        raise TraxMissing(f"the TraX protocol needs the vot-trax package ({exc}); "
                          f"install it with: pip install {TRAX_PIN}") from None
    return trax


# --- conversions shared by the server and the trax client plugin --------------------------


def box_to_text(box: Iterable[float]) -> str:
    """``[x, y, w, h]`` as the exact text of :data:`PROP_BOX`."""
    return ",".join(repr(float(v)) for v in box)


def text_to_box(text: str | None) -> np.ndarray | None:
    """The box of a :data:`PROP_BOX` value, or None when absent or not four numbers."""
    if not text:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        return None
    return np.asarray(values, dtype=np.float64) if len(values) == 4 else None


def region_to_box(region: Any) -> np.ndarray:
    """``[x, y, w, h]`` (float64) of a TraX region.

    Rectangles as they are; polygons and masks by their axis-aligned bounding box (a mask's
    box covers its set pixels); a special region (VOT's codes for "no prediction") or an
    empty mask is a NaN box, which the runner stores and counts as invalid.
    """
    trax = import_trax()
    nan = np.full(4, np.nan)
    if isinstance(region, trax.Rectangle):
        return np.asarray(region.bounds(), dtype=np.float64)
    if isinstance(region, trax.Polygon):
        points = np.asarray(list(region), dtype=np.float64).reshape(-1, 2)
        if len(points) == 0:
            return nan
        low, high = points.min(axis=0), points.max(axis=0)
        return np.concatenate([low, high - low])
    if isinstance(region, trax.Mask):
        ys, xs = np.nonzero(region.array())
        if len(xs) == 0:
            return nan
        return np.asarray([xs.min(), ys.min(), xs.max() - xs.min() + 1,
                           ys.max() - ys.min() + 1], dtype=np.float64)
    return nan


def image_to_rgb(image: Any) -> np.ndarray:
    """An ``H x W x 3`` RGB ``uint8`` array from a TraX image of any of its kinds.

    Files and buffers are decoded with OpenCV as the datasets decode frames (BGR, converted
    to RGB); raw memory images are RGB (or grey, repeated to three channels) already.
    """
    import cv2

    from stt_bench.media.images import read_rgb

    trax = import_trax()
    if isinstance(image, trax.MemoryImage):
        array = image.array()
        if array.dtype == np.uint16:  # gray16: keep the high byte
            array = (array >> 8).astype(np.uint8)
        if array.ndim == 2:
            array = array[:, :, None]
        if array.shape[2] == 1:
            array = np.repeat(array, 3, axis=2)
        return np.ascontiguousarray(array, dtype=np.uint8)
    if isinstance(image, trax.FileImage):
        return read_rgb(Path(image.path()))
    if isinstance(image, trax.BufferImage):
        data = np.frombuffer(image.buffer(), dtype=np.uint8)
        decoded = cv2.imdecode(data, cv2.IMREAD_COLOR)
        if decoded is None:
            raise ValueError("cannot decode the TraX buffer image (not a JPEG or PNG)")
        return cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB)
    if isinstance(image, trax.URLImage):
        url = image.url()
        if url.startswith("file://"):
            return read_rgb(Path(url[len("file://"):]))
        raise ValueError(f"cannot read TraX image URL {url!r} (only file:// URLs)")
    raise ValueError(f"unsupported TraX image {image!r}")


def _reply(trax: Any, box: np.ndarray, confidence: float, seconds: float) -> list[Any]:
    """The status of one object: its TraX rectangle and the stt properties."""
    properties = {PROP_BOX: box_to_text(box), PROP_TIME: repr(float(seconds))}
    if not math.isnan(confidence):
        properties[PROP_CONFIDENCE] = repr(float(confidence))
    x, y, w, h = (float(v) for v in box)
    return [(trax.Rectangle.create(x, y, w, h), properties)]


# --- the server ----------------------------------------------------------------------------

#: The TraX variables this process set (and must drop before a tracker starts children).
_OWN_ENV: set[str] = set()


@contextmanager
def _protocol_off_stdout() -> Iterator[None]:
    """Give the TraX library private copies of stdin / stdout (TRAX_IN / TRAX_OUT) and point
    fds 0 and 1 at /dev/null and stderr, so stray prints cannot corrupt the protocol.

    Nothing is moved when the client chose a socket (TRAX_SOCKET) or its own descriptors.
    """
    if os.name != "posix" or any(k in os.environ for k in ("TRAX_SOCKET", "TRAX_IN",
                                                            "TRAX_OUT")):
        yield
        return
    sys.stdout.flush()
    saved_in, saved_out = os.dup(0), os.dup(1)
    os.environ["TRAX_IN"], os.environ["TRAX_OUT"] = str(saved_in), str(saved_out)
    _OWN_ENV.update(("TRAX_IN", "TRAX_OUT"))
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.close(null)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved_in, 0)
        os.dup2(saved_out, 1)
        os.close(saved_in)
        os.close(saved_out)
        _forget_trax_env()


def _forget_trax_env() -> None:
    """Drop the TraX variables that name this process's private descriptors."""
    for key in ("TRAX_IN", "TRAX_OUT"):
        if key in _OWN_ENV:
            os.environ.pop(key, None)
            _OWN_ENV.discard(key)


def serve(tracker_name: str, overrides: Mapping[str, Any] | None = None, seed: int = 0, *,
          registry: Any = None, plugins: Iterable[str] = (), log: bool = False,
          threads: int | None = None) -> int:
    """Serve ``tracker_name`` over TraX on stdio until the client quits; the exit status.

    ``overrides`` are ``--set`` values (strings parsed by type, as in ``run``); ``registry``
    defaults to one of the installed plugins plus ``plugins``. An unknown tracker, a bad
    parameter or an unavailable tracker raises before the TraX handshake. A tracker that
    raises during a session ends it with a TraX ``quit`` whose reason is the error (the client
    sees it), the traceback goes to stderr and the status is 1. ``log`` writes the TraX
    message log to stderr; ``threads`` sets torch / OpenCV thread counts as ``run --threads``
    does (default: the libraries' own).
    """
    trax = import_trax()
    if threads is not None:
        from stt_bench.execution.threads import configure_threads

        configure_threads(threads)
    spec, params = _served_spec(tracker_name, overrides, registry, plugins)
    with _protocol_off_stdout():
        server = _open_server(trax, tracker_name, spec, log)
        _forget_trax_env()  # read by the library once; a tracker's own children must not
        session = _Session(trax, spec, params, seed)
        try:
            return _answer(trax, server, session)
        except Exception as exc:  # noqa: BLE001 - reported to the client, then to stderr
            where = f" on frame {session.frame}" if session.frame else ""
            message = f"stt-bench serve {tracker_name}{where}: {type(exc).__name__}: {exc}"
            traceback.print_exc(file=sys.stderr)
            with suppress(trax.TraxException):
                server.quit(reason=message)
            print(message, file=sys.stderr)
            return 1
        finally:
            session.close()


def _served_spec(tracker_name: str, overrides: Mapping[str, Any] | None, registry: Any,
                 plugins: Iterable[str]) -> tuple[TrackerSpec, Any]:
    """The spec and parameters to serve, checked before the handshake so that a wrong name or
    parameter is a usage error on the command line, not a TraX session that fails."""
    from stt_bench.registry import Registry

    registry = registry if registry is not None else Registry(list(plugins))
    spec = registry.tracker_spec(tracker_name)
    params = build_params(spec, overrides)
    reason = spec.unavailable(params)
    if reason:
        raise TrackerUnavailable(f"tracker {tracker_name!r} is unavailable: {reason}")
    return spec, params


def _open_server(trax: Any, tracker_name: str, spec: TrackerSpec, log: bool) -> Any:
    """The TraX server (the handshake): the region and image kinds we accept, and metadata
    naming the tracker and the versions for the client's records."""
    from stt_bench import __version__

    return trax.Server(
        [trax.Region.RECTANGLE, trax.Region.POLYGON],
        [trax.Image.PATH, trax.Image.MEMORY, trax.Image.BUFFER], ["color"],
        tracker_name=tracker_name, tracker_description=spec.description or tracker_name,
        tracker_family="stt-bench",
        metadata={"stt.bench": __version__, "stt.tracker": tracker_name,
                  "stt.version": spec.version}, log=log, multiobject=True)


def _answer(trax: Any, server: Any, session: _Session) -> int:
    """Answer requests until the client quits or goes away (status 0)."""
    while True:
        try:
            request = server.wait()
        except trax.TraxException:  # the client went away without a quit
            return 0
        if request.type == trax.TraxStatus.QUIT:
            return 0
        image = image_to_rgb(request.image["color"])
        if request.type == trax.TraxStatus.INITIALIZE:
            server.status(session.initialize(request, image))
        else:
            server.status(session.update(request, image))


class _Session:
    """The served trackers of one TraX session, one per object, and the frame count (for
    error messages).

    Each ``initialize`` makes fresh trackers, as the runner makes one per sequence, so a
    re-initialisation (vot-toolkit's, after a failure) starts from a clean state.
    """

    def __init__(self, trax: Any, spec: TrackerSpec, params: Any, seed: int) -> None:
        self.trax = trax
        self.spec = spec
        self.params = params
        self.seed = seed
        self.trackers: list[Any] = []
        self.session_seed = seed
        self.frame = 0  # 1-based frame since the last initialize; 0 before the first

    def close(self) -> None:
        for tracker in self.trackers:
            close_tracker(tracker)
        self.trackers = []

    def _start(self, objects: list[Any], image: np.ndarray) -> list[Any]:
        """Fresh trackers for ``objects`` on ``image`` (exact ``stt.box`` first); their status."""
        out = []
        for region, object_props in objects:
            box = text_to_box(object_props.get(PROP_BOX))
            if box is None:
                box = region_to_box(region)
            tracker = self.spec.factory(self.params, self.session_seed + len(self.trackers))
            self.trackers.append(tracker)
            start = time.perf_counter()
            tracker.init(image, box.copy())
            seconds = time.perf_counter() - start
            out += _reply(self.trax, box, float("nan"), seconds)
        return out

    def initialize(self, request: Any, image: np.ndarray) -> list[Any]:
        """Fresh trackers on ``image``, one per object of the request."""
        if not request.objects:
            raise ValueError("initialize request without a region")
        self.close()
        request_seed = request.properties.get(PROP_SEED)
        self.session_seed = int(request_seed) if request_seed else self.seed
        self.frame = 1
        return self._start(list(request.objects), image)

    def update(self, request: Any, image: np.ndarray) -> list[Any]:
        """Each tracker's box (and confidence) on the next frame; added objects start here."""
        if not self.trackers:
            raise ValueError("frame request before initialize")
        self.frame += 1
        out = []
        for tracker in list(self.trackers):
            start = time.perf_counter()
            result = tracker.update(image)
            seconds = time.perf_counter() - start
            box, confidence = as_box(result)
            out += _reply(self.trax, box, confidence, seconds)
        return out + self._start(list(request.objects or []), image)


# --- command line: python -m stt_bench.trax (stt-bench serve shares the options) ---------


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m stt_bench.trax``."""
    parser = argparse.ArgumentParser(
        prog="python -m stt_bench.trax",
        description="Serve an stt-bench tracker over the TraX protocol on stdin/stdout "
                    "(for vot-toolkit: command = python -m stt_bench.trax --tracker NAME).")
    add_serve_arguments(parser)
    return parser


def add_serve_arguments(parser: argparse.ArgumentParser, plugin: bool = True) -> None:
    """The options of ``serve`` (``plugin=False`` where a parent parser has --plugin)."""
    parser.add_argument("--tracker", required=True, help="registered tracker name")
    parser.add_argument("--set", action="append", metavar="TRACKER.PARAM=VALUE",
                        help="set a tracker parameter (repeatable), e.g. dsst.padding=1.5")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed when the client sends none (default 0)")
    parser.add_argument("--threads", type=int,
                        help="torch / OpenCV threads (default: the libraries' own)")
    parser.add_argument("--log", action="store_true", help="TraX message log on stderr")
    if plugin:
        parser.add_argument("--plugin", action="append", metavar="MODULE_OR_FILE.py",
                            help="load a plugin module or .py file (repeatable)")


def main(argv: list[str] | None = None) -> int:
    """``python -m stt_bench.trax``: the exit status; a usage error is one line, status 2."""
    from stt_bench.api import UsageError
    from stt_bench.contract.params import parse_sets
    from stt_bench.errors import install_warning_format
    from stt_bench.registry import RegistryError

    args = build_parser().parse_args(argv)
    install_warning_format()  # a skipped plugin is one line on stderr, as in stt-bench
    try:
        overrides = parse_sets(args.set or [], [args.tracker]).get(args.tracker)
        return serve(args.tracker, overrides, seed=args.seed, plugins=args.plugin or [],
                     log=args.log, threads=args.threads)
    except (UsageError, ParameterError, RegistryError, TrackerUnavailable, TraxMissing) as exc:
        message = exc.args[0] if isinstance(exc, LookupError) and exc.args else exc
        print(f"stt-bench: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
