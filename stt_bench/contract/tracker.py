"""The tracker contract: a base class, parameter declaration and the spec a plugin contributes.

Images handed to a tracker are H x W x 3 ``uint8`` numpy arrays in **RGB** order. Boxes are
``[x, y, w, h]`` floats in the dataset's own coordinates (OTB: 1-based, top-left corner).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, Union, get_args, get_origin

import numpy as np

from stt_bench.errors import ParameterError, TrackerUnavailable

__all__ = [
    "NoParams",
    "ParameterError",
    "Tracker",
    "TrackerUnavailable",
    "TrackerSpec",
    "UpdateResult",
    "build_params",
    "describe_params",
    "params_to_dict",
]

#: What ``Tracker.update`` returns: a box, or a box and a confidence.
UpdateResult = Union[np.ndarray, tuple[np.ndarray, float]]  # noqa: UP007 (runtime alias)




@dataclass(frozen=True)
class NoParams:
    """Parameters of a tracker that declares none."""


class Tracker(ABC):
    """Base class of every tracker (got10k's two-method API).

    Subclasses declare their parameters once, as a frozen dataclass in the class attribute
    ``Params``; the runner builds it from defaults plus ``--set`` overrides and passes it in.
    Optional: ``close()`` (called after every run: release processes, devices) and a float
    ``reported_time`` set after each ``init`` / ``update`` by a tracker whose time is measured
    elsewhere (an external process); the timed loop then records it instead of its own clock.
    ``init`` may be called again on the same tracker (VOT's re-initialisation).
    """

    name: ClassVar[str] = "tracker"
    Params: ClassVar[type] = NoParams

    def __init__(self, params: Any | None = None, seed: int = 0) -> None:
        self.params = params if params is not None else self.Params()
        self.seed = int(seed)

    @abstractmethod
    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        """Start tracking the target in ``box`` ([x, y, w, h]) on the first frame ``image``."""

    @abstractmethod
    def update(self, image: np.ndarray) -> UpdateResult:
        """Return the target's box on the next frame, optionally with a confidence."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"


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


# --- parameter parsing -------------------------------------------------------------------

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def _coerce(text: str, annotation: Any, where: str) -> Any:
    """Convert the command-line string ``text`` to ``annotation`` or raise ParameterError."""
    origin = get_origin(annotation)
    args = get_args(annotation)
    if annotation is Any:
        return text
    if origin in (Union, types.UnionType):
        if type(None) in args and text.lower() in {"none", "null", ""}:
            return None
        errors = []
        for option in (a for a in args if a is not type(None)):
            try:
                return _coerce(text, option, where)
            except ParameterError as exc:
                errors.append(str(exc))
        raise ParameterError(f"{where}: cannot read {text!r} as {_type_name(annotation)}")
    if origin is Literal:
        for option in args:
            if str(option) == text:
                return option
        raise ParameterError(
            f"{where}: {text!r} is not one of {', '.join(repr(a) for a in args)}")
    if origin in (tuple, list):
        parts = [p for p in text.replace(";", ",").split(",") if p.strip()]
        if origin is tuple and args and args[-1] is not Ellipsis and len(args) != len(parts):
            raise ParameterError(f"{where}: expected {len(args)} comma-separated values, "
                                 f"got {len(parts)} in {text!r}")
        item_types = [args[0]] * len(parts) if (not args or args[-1] is Ellipsis or
                                                 origin is list) else list(args)
        values = [_coerce(p.strip(), t if t is not Ellipsis else str, where)
                  for p, t in zip(parts, item_types or [str] * len(parts), strict=False)]
        return tuple(values) if origin is tuple else values
    if annotation is bool:
        low = text.strip().lower()
        if low in _TRUE:
            return True
        if low in _FALSE:
            return False
        raise ParameterError(f"{where}: expected a boolean (true/false), got {text!r}")
    if annotation is int:
        try:
            return int(text)
        except ValueError:
            raise ParameterError(f"{where}: expected an integer, got {text!r}") from None
    if annotation is float:
        try:
            return float(text)
        except ValueError:
            raise ParameterError(f"{where}: expected a number, got {text!r}") from None
    if annotation is str:
        return text
    try:
        return annotation(text)
    except Exception:  # noqa: BLE001 - any converter failure is a user error
        raise ParameterError(f"{where}: cannot read {text!r} as {_type_name(annotation)}") from None


def _type_name(annotation: Any) -> str:
    if isinstance(annotation, type):
        return annotation.__name__
    return str(annotation).replace("typing.", "")


def _hints(params_type: type) -> dict[str, Any]:
    return typing.get_type_hints(params_type)


def build_params(spec: TrackerSpec, overrides: Mapping[str, Any] | None = None) -> Any:
    """Defaults of ``spec.params`` with ``overrides`` applied (strings are parsed by type).

    Raises :class:`ParameterError` naming the tracker, the parameter and what was expected.
    """
    overrides = dict(overrides or {})
    params_type = spec.params
    if not dataclasses.is_dataclass(params_type):
        raise ParameterError(f"tracker {spec.name!r}: its Params is not a dataclass")
    fields = {f.name: f for f in dataclasses.fields(params_type)}
    hints = _hints(params_type)
    values: dict[str, Any] = {}
    for key, raw in overrides.items():
        if key not in fields:
            known = ", ".join(sorted(fields)) or "(none)"
            raise ParameterError(
                f"tracker {spec.name!r} has no parameter {key!r}; its parameters are: {known}")
        where = f"--set {spec.name}.{key}"
        values[key] = _coerce(raw, hints[key], where) if isinstance(raw, str) else raw
    try:
        params = params_type(**values)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"tracker {spec.name!r}: {exc}") from None
    return params


def params_to_dict(params: Any) -> dict[str, Any]:
    """JSON-ready view of a params dataclass (for the manifest and ``list trackers``)."""
    if not dataclasses.is_dataclass(params):
        return {}
    out = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


def describe_params(params_type: type) -> list[tuple[str, str, Any]]:
    """(name, type, default) for each declared parameter."""
    if not dataclasses.is_dataclass(params_type):
        return []
    hints = _hints(params_type)
    rows = []
    for f in dataclasses.fields(params_type):
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = None
        rows.append((f.name, _type_name(hints[f.name]), default))
    return rows
