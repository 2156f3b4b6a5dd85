"""Plugin discovery (entry points, --plugin, STT_BENCH_PLUGINS) and name resolution.

A plugin that fails to import or whose hook raises is reported as one warning line and left
out; everything else keeps working. Two specs with one name (trackers, datasets, or command
line actions) are an error naming both sources.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
import warnings
import zlib
from collections.abc import Iterable, Mapping
from importlib.metadata import entry_points
from pathlib import Path
from types import ModuleType
from typing import Any

import pluggy

from stt_bench.contract import hookspecs
from stt_bench.contract.hookspecs import CommandSpec, ExperimentSpec
from stt_bench.contract.params import build_options
from stt_bench.contract.tracker import Tracker, TrackerSpec, TrackerUnavailable, build_params
from stt_bench.datasets.base import Dataset, DatasetSpec
from stt_bench.errors import ParameterError, RegistryError

__all__ = ["PluginWarning", "Registry", "RegistryError"]

ENTRY_POINT_GROUP = "stt_bench"
ENV_PLUGINS = "STT_BENCH_PLUGINS"

_Spec = TrackerSpec | DatasetSpec | CommandSpec | ExperimentSpec
# hook -> the spec type it must return, and what a name clash calls its items
_HOOKS: dict[str, tuple[type, str]] = {
    "stt_bench_trackers": (TrackerSpec, "trackers"),
    "stt_bench_datasets": (DatasetSpec, "datasets"),
    "stt_bench_cli_commands": (CommandSpec, "command line actions"),
    "stt_bench_experiments": (ExperimentSpec, "experiments"),
}



class PluginWarning(UserWarning):
    """A plugin could not be loaded; the rest of the registry still works."""


def _import_plugin(ref: str) -> ModuleType:
    """Import ``ref``: a path to a .py file or a dotted module name."""
    path = Path(ref)
    if ref.endswith(".py") or path.is_file():
        if not path.is_file():
            raise FileNotFoundError(f"plugin file {ref} does not exist")
        # A name from the file's content, the same in every process (a watched child, a
        # Dask worker with its own copy): objects of the plugin's classes (an experiment in
        # a job) then unpickle there.
        mod_name = f"stt_bench_plugin_{path.stem}_{zlib.crc32(path.read_bytes()):08x}"
        spec = importlib.util.spec_from_file_location(mod_name, path)
        if spec is None or spec.loader is None:
            raise ImportError(f"cannot import {ref}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[mod_name] = module
        spec.loader.exec_module(module)
        return module
    return importlib.import_module(ref)


class Registry:
    """The trackers and datasets contributed by every discovered plugin."""

    def __init__(self, plugins: Iterable[str] = (), *, entry_point_plugins: bool = True,
                 env: bool = True) -> None:
        self.pm = pluggy.PluginManager(hookspecs.PROJECT)
        self.pm.add_hookspecs(hookspecs)
        self.problems: list[str] = []
        self.versions: dict[str, str] = {}
        if entry_point_plugins:
            for ep in entry_points(group=ENTRY_POINT_GROUP):
                self._register(f"entry point {ep.name!r} ({ep.value})", ep.load, ep.name,
                               ep.dist.version if ep.dist else "")
        for ref in plugins:  # asked for by name: one that does not exist is an error
            self._register(f"plugin {ref!r}", lambda r=ref: _import_plugin(r), ref, "",
                           must_exist=True)
        if env and os.environ.get(ENV_PLUGINS):
            for ref in (r for r in os.environ[ENV_PLUGINS].split(os.pathsep) if r):
                self._register(f"plugin {ref!r} (from {ENV_PLUGINS})",
                               lambda r=ref: _import_plugin(r), ref, "")
        self._found: dict[str, dict[str, Any]] = {}  # hook -> its specs, collected once

    def _warn(self, message: str) -> None:
        self.problems.append(message)
        warnings.warn(message, PluginWarning, stacklevel=3)

    def _register(self, label: str, load: Any, name: str, version: str,
                  must_exist: bool = False) -> None:
        try:
            module = load()
        except (FileNotFoundError, ModuleNotFoundError) as exc:
            missing = isinstance(exc, FileNotFoundError) or exc.name == name
            if must_exist and missing:  # a typo in --plugin, not a broken plugin
                raise RegistryError(f"--plugin {name!r}: no such file or module") from None
            self._warn(f"stt-bench: skipping {label}: {type(exc).__name__}: {exc}")
            return
        except Exception as exc:  # noqa: BLE001 - any import failure is reported, not fatal
            self._warn(f"stt-bench: skipping {label}: {type(exc).__name__}: {exc}")
            return
        if self.pm.is_registered(module):
            return
        if self.pm.has_plugin(name):
            name = f"{name}@{getattr(module, '__file__', id(module))}"
        self.pm.register(module, name=name)
        self.versions[name] = version or str(getattr(module, "__version__", ""))

    def _specs(self, hook_name: str) -> dict[str, Any]:
        """The specs of ``hook_name``, collected on first use."""
        if hook_name not in self._found:
            self._found[hook_name] = self._collect(hook_name)
        return self._found[hook_name]

    def _collect(self, hook_name: str) -> dict[str, Any]:
        expected, kind = _HOOKS[hook_name]
        found: dict[str, Any] = {}
        hook = getattr(self.pm.hook, hook_name)
        for impl in hook.get_hookimpls():
            try:
                specs = list(impl.function() or [])
            except Exception as exc:  # noqa: BLE001
                self._warn(f"stt-bench: plugin {impl.plugin_name!r} failed in {hook_name}: "
                           f"{type(exc).__name__}: {exc}")
                continue
            wrong = [s for s in specs if not isinstance(s, expected)]
            if wrong:  # one bad plugin must not take the registry down with it
                self._warn(f"stt-bench: plugin {impl.plugin_name!r} returned "
                           f"{type(wrong[0]).__name__} from {hook_name}, expected "
                           f"{expected.__name__}; its {len(specs)} item(s) are left out")
                continue
            for spec in specs:
                spec = _with_source(spec, impl.plugin_name, self.versions.get(impl.plugin_name))
                key = spec.command if isinstance(spec, CommandSpec) else spec.name
                if key in found:
                    raise RegistryError(
                        f"two {kind} are named {key!r}: one from plugin "
                        f"{found[key].source!r}, one from plugin {spec.source!r}; "
                        "uninstall or rename one of them")
                found[key] = spec
        return dict(sorted(found.items()))

    # --- trackers ----------------------------------------------------------------------

    def trackers(self) -> dict[str, TrackerSpec]:
        return self._specs("stt_bench_trackers")

    def tracker_spec(self, name: str) -> TrackerSpec:
        specs = self.trackers()
        if name not in specs:
            raise RegistryError(f"unknown tracker {name!r}; available: "
                                f"{', '.join(specs) or '(none)'} (see `stt-bench list trackers`)")
        return specs[name]

    def make_tracker(self, name: str, overrides: dict[str, Any] | None = None,
                     seed: int = 0) -> Tracker:
        spec = self.tracker_spec(name)
        params = build_params(spec, overrides)
        reason = spec.unavailable(params)
        if reason:
            raise TrackerUnavailable(f"tracker {name!r} is unavailable: {reason}")
        return spec.factory(params, seed)

    # --- datasets ----------------------------------------------------------------------

    def datasets(self) -> dict[str, DatasetSpec]:
        return self._specs("stt_bench_datasets")

    def dataset_spec(self, name: str) -> DatasetSpec:
        specs = self.datasets()
        if name not in specs:
            raise RegistryError(f"unknown dataset {name!r}; available: "
                                f"{', '.join(specs) or '(none)'} (see `stt-bench list datasets`)")
        return specs[name]

    def load_dataset(self, name: str, root: str | Path | None = None) -> Dataset:
        spec = self.dataset_spec(name)
        return spec.load(Path(root).expanduser() if root is not None else None)

    # --- experiments -------------------------------------------------------------------

    def experiments(self) -> dict[str, ExperimentSpec]:
        return self._specs("stt_bench_experiments")

    def experiment_spec(self, name: str) -> ExperimentSpec:
        specs = self.experiments()
        if name not in specs:
            raise RegistryError(f"unknown experiment {name!r}; choose one of: "
                                f"{', '.join(specs) or '(none)'} (see `stt-bench list "
                                "experiments`)")
        return specs[name]

    def make_experiment(self, name: str, options: Mapping[str, Any] | None = None) -> Any:
        """A fresh experiment by name; ``options`` are values or ``--set`` strings of its
        options dataclass (None values are left at their defaults)."""
        spec = self.experiment_spec(name)
        given = {k: v for k, v in (options or {}).items() if v is not None}
        opts = build_options(spec.options, name, given, kind="experiment")
        try:
            return spec.factory(opts)
        except ValueError as exc:  # the experiment's own check of its options
            raise ParameterError(f"experiment {name!r}: {exc}") from None

    # --- command line ------------------------------------------------------------------

    def commands(self) -> dict[str, CommandSpec]:
        """The actions plugins add to the command line, by their words ("dataset generate")."""
        return self._specs("stt_bench_cli_commands")


def _with_source(spec: Any, plugin: str, version: str | None) -> Any:
    import dataclasses

    if not isinstance(spec, _Spec):
        raise RegistryError(f"plugin {plugin!r} returned {type(spec).__name__}, "
                            "expected TrackerSpec, DatasetSpec, CommandSpec or ExperimentSpec")
    changes: dict[str, Any] = {"source": plugin}
    if isinstance(spec, TrackerSpec) and not spec.version and version:
        changes["version"] = version
    return dataclasses.replace(spec, **changes)


_default: Registry | None = None


def default_registry() -> Registry:
    """The registry of installed plugins and STT_BENCH_PLUGINS (built once per process)."""
    global _default
    if _default is None:
        _default = Registry()
    return _default
