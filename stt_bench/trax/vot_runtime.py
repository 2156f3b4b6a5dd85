"""The ``stt-trax`` runtime protocol for vot-toolkit 0.9.0: its supervised (reset-based)
experiment over TraX, which the toolkit's own ``trax`` runtime cannot run.

Why: vot-toolkit 0.9.0's ``SupervisedExperiment`` hands the runtime one object status where
a list is expected. A single-object TraX tracker then fails at once ("Tracker does not
support multiple objects, but multiple objects were provided for initialization", and every
update fails the same check), and a multi-object one (``stt-bench serve`` declares it) fails
on the first update, because the experiment reads ``.properties`` of the list it gets back.
This runtime is the toolkit's ``trax`` runtime with one change: a caller that passes one
status (the supervised experiment) gets one status back, a caller that passes a list (the
unsupervised and multi-object experiments) gets the list, as from ``trax``.

This file runs inside vot-toolkit's own environment (the side venv ``.venv-vot``), never
inside stt-bench's: it imports only the standard library and, when a tracker is run, vot.
``make vot-venv`` copies it there as ``stt_vot_runtime`` with a ``.pth`` line that calls
:func:`register`; the protocol is added when the toolkit loads its TraX support, so other
programs of that venv do not pay for importing vot. In ``trackers.ini``::

    [stt_dsst]
    protocol = stt-trax
    command = stt-bench serve --tracker dsst
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
from typing import Any

PROTOCOL = "stt-trax"
_HOOKED_MODULE = "vot.tracker.trax"


def add_protocol() -> None:
    """Register :data:`PROTOCOL` with the (already imported) vot-toolkit."""
    from vot.tracker import register_runtime_protocol
    from vot.tracker.trax import TraxTrackerRuntime

    class SingleOrMultiTraxRuntime(TraxTrackerRuntime):  # type: ignore[misc, valid-type]
        """``trax`` with one status in, one status out (see the module docstring)."""

        _single = False

        def initialize(self, frame: Any, new: Any = None, properties: Any = None) -> Any:
            self._single = new is not None and not isinstance(new, list)
            objects = [new] if self._single else new
            status, elapsed = super().initialize(frame, objects, properties)
            return (status[0] if self._single else status), elapsed

        def update(self, frame: Any, new: Any = None, properties: Any = None) -> Any:
            # No new objects is an empty list for the base class (it rejects None when the
            # tracker is single-object).
            status, elapsed = super().update(frame, [] if new is None else new, properties)
            return (status[0] if self._single else status), elapsed

    register_runtime_protocol(PROTOCOL, SingleOrMultiTraxRuntime)


class _AfterImport(importlib.abc.MetaPathFinder):
    """Calls :func:`add_protocol` right after the toolkit's TraX module is executed."""

    def find_spec(self, name: str, path: Any, target: Any = None) -> Any:
        if name != _HOOKED_MODULE:
            return None
        sys.meta_path.remove(self)  # find the real module, once
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None:
            return spec
        loader = spec.loader
        original = loader.exec_module

        def exec_module(module: Any) -> None:
            original(module)
            add_protocol()

        loader.exec_module = exec_module  # type: ignore[method-assign]
        return spec


def register() -> None:
    """Add :data:`PROTOCOL` now if vot's TraX support is loaded, else when it is."""
    if _HOOKED_MODULE in sys.modules:
        add_protocol()
    elif not any(isinstance(f, _AfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterImport())
