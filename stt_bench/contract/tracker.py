"""The tracker contract: a base class, parameter declaration and the spec a plugin contributes.

Images handed to a tracker are H x W x 3 ``uint8`` numpy arrays in **RGB** order. Boxes are
``[x, y, w, h]`` floats in the dataset's own coordinates (OTB: 1-based, top-left corner).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Union

import numpy as np

from stt_bench.contract.params import NoParams, build_options, describe_params, params_to_dict
from stt_bench.errors import ParameterError, TrackerUnavailable

__all__ = [
    "NoParams",
    "ParameterError",
    "Tracker",
    "TrackerUnavailable",
    "TrackerSpec",
    "UpdateResult",
    "build_params",
    "close_tracker",
    "describe_params",
    "params_to_dict",
]

#: What ``Tracker.update`` returns: a box, or a box and a confidence.
UpdateResult = Union[np.ndarray, tuple[np.ndarray, float]]  # noqa: UP007 (runtime alias)


class Tracker(ABC):
    """Base class of every tracker (got10k's two-method API).

    Subclasses declare their parameters once, as a frozen dataclass in the class attribute
    ``Params``; the runner builds it from defaults plus ``--set`` overrides and passes it in.
    ``init`` may be called again on the same tracker (VOT's re-initialisation).
    """

    name: ClassVar[str] = "tracker"
    Params: ClassVar[type] = NoParams
    #: Seconds of the last ``init`` / ``update`` as measured where the tracker really runs (an
    #: external process: TraX's round trip); set after each call, and the timed loop records
    #: it instead of its own clock, which would include the transfer. None: use the clock.
    reported_time: float | None = None
    #: Which of the tracker's own frames (0 = the ``init`` frame, k = the k-th ``update``
    #: after it) last changed its model, for trackers that learn online; the live overlay
    #: shows it. None: the tracker does not say.
    weights_frame: int | None = None

    def __init__(self, params: Any | None = None, seed: int = 0) -> None:
        self.params = params if params is not None else self.Params()
        self.seed = int(seed)

    @abstractmethod
    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        """Start tracking the target in ``box`` ([x, y, w, h]) on the first frame ``image``."""

    @abstractmethod
    def update(self, image: np.ndarray) -> UpdateResult:
        """Return the target's box on the next frame, optionally with a confidence."""

    def close(self) -> None:  # noqa: B027 - optional: a no-op unless a tracker holds something
        """Release what the tracker holds (processes, devices); called once after every run,
        also after a failure. The default holds nothing."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"


def close_tracker(tracker: object) -> None:
    """Call ``tracker.close()`` where it has one; None or an object without ``close`` is left
    alone (the core also drives duck-typed trackers that are no :class:`Tracker`)."""
    close = getattr(tracker, "close", None)
    if callable(close):
        close()


@dataclass(frozen=True)
class TrackerSpec:
    """What a plugin contributes for one tracker.

    ``factory(params, seed)`` returns a fresh :class:`Tracker`; ``params`` is an instance of
    the ``params`` dataclass type (defaults plus overrides). ``source`` is filled in by the
    registry with the plugin that contributed the spec.
    """

    name: str
    factory: Callable[[Any, int], Tracker]
    description: str = ""
    params: type = NoParams
    version: str = ""
    #: Optional offline training entry point used by ``stt-bench train``:
    #: ``trainer(dataset=Dataset, out=Path, params=..., seed=int, epochs=int | None,
    #: resume=bool, progress=bool) -> None``.
    trainer: Callable[..., None] | None = None
    #: Optional ``check(params) -> str``: why the tracker cannot run with these parameters
    #: (e.g. "needs nano.backbone=PATH (NanoTrack's backbone ONNX)"), or "" when it can.
    #: An unavailable tracker is listed as such and skipped by ``run``, never started.
    check: Callable[[Any], str] | None = None
    #: Optional ``details() -> list[str]``: more lines for ``stt-bench list trackers -v``,
    #: e.g. which weights the tracker runs by default and where they came from.
    details: Callable[[], list[str]] | None = None
    source: str = field(default="", compare=False)

    def unavailable(self, params: Any) -> str:
        """One line saying what this tracker still needs to run with ``params``; "" if none."""
        return self.check(params) if self.check is not None else ""

    @classmethod
    def from_class(
        cls, tracker_cls: type[Tracker], name: str | None = None, description: str = "",
        version: str = "", params: Any | None = None,
    ) -> TrackerSpec:
        """A spec for a Tracker subclass; ``params`` overrides the class's default Params type
        (e.g. two named trackers sharing one class with different defaults)."""
        params_type = params if params is not None else tracker_cls.Params

        def factory(p: Any, seed: int) -> Tracker:
            return tracker_cls(p, seed=seed)

        doc = description or (tracker_cls.__doc__ or "").strip().splitlines()[0:1]
        if isinstance(doc, list):
            doc = doc[0] if doc else ""
        return cls(name=name or tracker_cls.name, factory=factory, description=doc,
                   params=params_type, version=version)


def build_params(spec: TrackerSpec, overrides: Mapping[str, Any] | None = None) -> Any:
    """Defaults of ``spec.params`` with ``overrides`` applied (strings are parsed by type).

    Raises :class:`ParameterError` naming the tracker, the parameter and what was expected.
    """
    return build_options(spec.params, spec.name, overrides, kind="tracker")


