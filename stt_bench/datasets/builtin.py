"""The built-in datasets plugin: ``otb``, ``stt``, ``vot`` and every datasets.toml entry.

It registers through the same ``stt_bench_datasets`` hook (and entry point group) that a
third-party package uses. Roots are resolved when a dataset is loaded (see
:mod:`stt_bench.datasets.config`), so editing the config file needs no restart of anything.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

from stt_bench.contract.hookspecs import hookimpl
from stt_bench.datasets.base import Dataset, DatasetError, DatasetSpec
from stt_bench.datasets.config import (
    BUILTIN,
    LAYOUT_THRESHOLDS,
    DatasetEntry,
    load_config,
    require_root,
    resolve_root,
)

__all__ = ["DESCRIPTIONS", "load_layout", "stt_bench_datasets"]

DESCRIPTIONS: dict[str, str] = {
    "otb": "OTB layout (folders with groundtruth_rect*.txt); OTB-100 table built in; 20 px",
    "stt": "STT surgical tool tracking layout (1920x1080, 8 attributes, subsets); 50 px",
    "vot": "VOT layout (groundtruth.txt, polygons -> axis-aligned boxes, 0-based); 20 px",
}


def load_layout(layout: str, root: Path, *, name: str, precision_threshold: float,
                attributes: Path | None = None, description: str = "",
                otb100_table: bool = True) -> Dataset:
    """Load ``root`` with one of the three layouts."""
    if layout == "otb":
        from stt_bench.datasets.otb import load_otb

        return load_otb(root, name=name, use_table=otb100_table,
                        precision_threshold=precision_threshold, attributes=attributes,
                        description=description)
    if layout == "stt":
        from stt_bench.datasets.stt import load_stt

        return load_stt(root, name=name, precision_threshold=precision_threshold,
                        attributes=attributes, description=description)
    if layout == "vot":
        from stt_bench.datasets.vot import load_vot

        return load_vot(root, name=name, precision_threshold=precision_threshold,
                        attributes=attributes, description=description)
    raise DatasetError(f"unknown dataset layout {layout!r}; expected otb, stt or vot")


def _load(name: str, root: Path | None) -> Dataset:
    """Resolve the root (--root > config > STT_BENCH_DATA) and the entry's options, load."""
    config = load_config()
    entry: DatasetEntry | None = config.get(name)
    if entry is None and name not in BUILTIN:
        raise DatasetError(f"dataset {name!r} is no longer in the dataset config file")
    path = require_root(name, root, config)
    layout = entry.layout if entry is not None else name
    return load_layout(
        layout, path, name=name,
        precision_threshold=entry.threshold if entry is not None else LAYOUT_THRESHOLDS[name],
        attributes=entry.attributes if entry is not None else None,
        description=(entry.description if entry is not None else "") or DESCRIPTIONS.get(name, ""),
        otb100_table=entry.otb100_table if entry is not None else True,
    )


@hookimpl
def stt_bench_datasets() -> list[DatasetSpec]:
    # A broken config file must not hide the built-ins: its error surfaces when a dataset
    # that needs it is loaded (and in `stt-bench list datasets`).
    try:
        config = load_config()
    except DatasetError:
        config = {}
    specs = []
    for name in BUILTIN:
        entry = config.get(name)
        try:
            default_root = resolve_root(name, None, config).path
        except DatasetError:
            default_root = None
        specs.append(DatasetSpec(
            name=name, load=partial(_load, name), layout=name,
            description=(entry.description if entry else "") or DESCRIPTIONS[name],
            precision_threshold=entry.threshold if entry else LAYOUT_THRESHOLDS[name],
            needs_root=True, default_root=default_root,
        ))
    for name, entry in config.items():
        if name in BUILTIN:
            continue
        specs.append(DatasetSpec(
            name=name, load=partial(_load, name), layout=entry.layout,
            description=entry.description or f"{entry.layout} layout, from {entry.config_file}",
            precision_threshold=entry.threshold, needs_root=True, default_root=entry.root,
        ))
    return specs
