"""What `stt-bench list datasets` shows: each dataset with its root and size, or why not."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from stt_bench.datasets.base import DatasetError, DatasetSpec
from stt_bench.datasets.config import config_path, load_config, resolve_root

__all__ = ["describe_dataset", "describe_datasets"]


def _uses_config(spec: DatasetSpec) -> bool:
    from stt_bench.datasets import builtin

    return getattr(spec.load, "func", None) is builtin._load


def describe_dataset(spec: DatasetSpec, root: str | Path | None = None,
                     config: Mapping[str, Any] | None = None,
                     config_problem: str = "") -> dict[str, Any]:
    """One row: name, layout, root, root_from, sequences, frames, available, reason, status,
    source, description, precision_threshold, notes (warnings the load gave, one line each).

    ``status`` is the one-line summary to print: "12 sequences, 9044 frames",
    "unavailable: <reason>" or, for a generated dataset, "built in (...)".

    A dataset that needs a root is loaded (ground truth parsed, frames listed, one header read
    per sequence: no frame is decoded) to count its sequences; one that does not (a generated
    dataset) is not loaded here, since that could mean generating it: ``sequences`` is None.
    """
    row = _describe(spec, root, config, config_problem)
    if not row["available"]:
        row["status"] = f"unavailable: {row['reason']}"
    return row


def _describe(spec: DatasetSpec, root: str | Path | None, config: Mapping[str, Any] | None,
              config_problem: str) -> dict[str, Any]:
    row: dict[str, Any] = {
        "name": spec.name, "layout": spec.layout, "root": None, "root_from": "",
        "sequences": None, "frames": None, "available": False, "reason": "",
        "source": spec.source, "description": spec.description,
        "precision_threshold": spec.precision_threshold, "notes": [], "status": "",
    }
    if not spec.needs_root:
        row.update(available=True, reason="", root_from="built in",
                   status="built in (generated on first use; not counted here)")
        if spec.default_root is not None:
            row["root"] = str(spec.default_root)
        return row
    if root is None and config_problem and _uses_config(spec):
        row["reason"] = config_problem
        return row
    try:
        choice = resolve_root(spec.name, root, dict(config or {}))
    except DatasetError as exc:
        row["reason"] = str(exc)
        return row
    path, origin = choice.path, choice.origin
    if path is None and spec.default_root is not None:
        path, origin = spec.default_root, "plugin default"
    if path is None:
        row["reason"] = (f"no root ({choice.problem}); " if choice.problem else "no root: ") + \
            (f"pass --root DIR, add [{spec.name}] root = \"DIR\" to {config_path()}, or set "
             f"STT_BENCH_DATA to a folder holding {spec.name}/")
        return row
    row["root"], row["root_from"] = str(path), origin
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            dataset = spec.load(Path(path))
        except (DatasetError, OSError) as exc:
            row["reason"] = str(exc)
            return row
    frames = int(sum(len(s) for s in dataset))  # rows = frames evaluated
    row.update(available=True, sequences=len(dataset), frames=frames,
               notes=[str(w.message) for w in caught],
               status=f"{len(dataset)} sequences, {frames} frames")
    return row


def describe_datasets(registry: Any, roots: Mapping[str, str | Path] | None = None
                      ) -> list[dict[str, Any]]:
    """A row per registered dataset (see :func:`describe_dataset`), sorted by name.

    ``registry`` is a :class:`stt_bench.registry.Registry`; ``roots`` maps dataset names to a
    root given on the command line (``--root`` applies to one dataset).
    """
    try:
        config: Mapping[str, Any] = load_config()
        problem = ""
    except DatasetError as exc:
        config, problem = {}, str(exc)
    rows = []
    for name, spec in sorted(registry.datasets().items()):
        root = (roots or {}).get(name)
        rows.append(describe_dataset(spec, root, config, problem))
    return rows
