"""Typed parameters: a frozen dataclass of defaults, and ``--set NAME.PARAM=VALUE`` strings
parsed by each field's annotation. Trackers declare their ``Params`` this way, experiments
their options."""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, Union, get_args, get_origin

from stt_bench.errors import ParameterError, UsageError

__all__ = ["NoParams", "build_options", "describe_params", "params_to_dict", "parse_sets"]


@dataclass(frozen=True)
class NoParams:
    """Parameters of a tracker (or options of an experiment) that declares none."""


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


def build_options(params_type: type, name: str, overrides: Mapping[str, Any] | None = None,
                  *, kind: str = "tracker") -> Any:
    """Defaults of the dataclass ``params_type`` with ``overrides`` applied (strings are
    parsed by type), for the ``kind`` (tracker, experiment) called ``name``.

    Raises :class:`ParameterError` naming it, the parameter and what was expected.
    """
    overrides = dict(overrides or {})
    if not dataclasses.is_dataclass(params_type):
        raise ParameterError(f"{kind} {name!r}: its Params is not a dataclass")
    fields = {f.name: f for f in dataclasses.fields(params_type)}
    hints = _hints(params_type)
    values: dict[str, Any] = {}
    for key, raw in overrides.items():
        if key not in fields:
            known = ", ".join(sorted(fields)) or "(none)"
            raise ParameterError(
                f"{kind} {name!r} has no parameter {key!r}; its parameters are: {known}")
        where = f"--set {name}.{key}"
        values[key] = _coerce(raw, hints[key], where) if isinstance(raw, str) else raw
    try:
        params = params_type(**values)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{kind} {name!r}: {exc}") from None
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


def parse_sets(items: list[str], trackers: list[str] | None = None,
               experiment: str | None = None) -> dict[str, dict[str, str]]:
    """``["csrt.padding=3"]`` -> ``{"csrt": {"padding": "3"}}``; values parsed later by type.

    With ``trackers``, a name must be one of them or ``experiment`` (the chosen experiment's
    options: ``--set realtime.fps=30``)."""
    out: dict[str, dict[str, str]] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        tracker, dot, param = key.partition(".")
        if not sep or not dot or not tracker or not param:
            raise UsageError(f"--set {item!r}: expected TRACKER.PARAM=VALUE, e.g. csrt.padding=3")
        if trackers is not None and tracker not in trackers and tracker != experiment:
            if not trackers:  # report: only the experiment's options
                raise UsageError(f"--set {item!r}: {tracker!r} is not the experiment "
                                 f"({experiment}); only its options can be set here")
            raise UsageError(f"--set {item!r}: tracker {tracker!r} is not among --trackers "
                             f"({', '.join(trackers)})")
        out.setdefault(tracker, {})[param] = value
    return out


