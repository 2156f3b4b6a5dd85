"""The built-in datasets plugin: ``otb``, ``stt``, ``vot``, the public benchmarks' layouts
(``got10k``, ``lasot``, ``trackingnet``, ``uav123``, ``nfs``, ``tc128``, ``dtb70`` and their
variants) and every datasets.toml entry.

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
    "got10k": "GOT-10k val (val/list.txt, groundtruth.txt, cover.label); AO / SR protocol",
    "got10k-test": "GOT-10k test (first box only; ground truth withheld: `stt-bench pack`)",
    "lasot": "LaSOT's 280 test videos (<class>/<class>-<n>/ or flat); lasot preset; 20 px",
    "lasot-ext": "LaSOT layout, every video found (LaSOT-ext's 150); lasot preset; 20 px",
    "trackingnet": "TrackingNet TEST (first box only; ground truth withheld: `stt-bench pack`)",
    "trackingnet-train": "TrackingNet TRAIN_<i>/ chunks (anno/, frames/<seq>/0.jpg); 20 px",
    "uav123": "UAV123 (anno/UAV123, data_seq/UAV123, config sub-sequences); 20 px",
    "uav20l": "UAV20L (anno/UAV20L, data_seq/UAV123, whole videos); 20 px",
    "nfs": "NfS 30 FPS (<seq>/30/<seq>.txt, 240 FPS boxes thinned 8:1); 20 px",
    "nfs240": "NfS 240 FPS (<seq>/240/<seq>.txt); 20 px",
    "tc128": "Temple Color 128 (<seq>_gt.txt, <seq>_frames.txt, img/); 20 px",
    "dtb70": "DTB70 (groundtruth_rect.txt, img/, attributes.txt); 20 px",
}


def load_layout(layout: str, root: Path, *, name: str, precision_threshold: float,
                attributes: Path | None = None, description: str = "",
                otb100_table: bool = True) -> Dataset:
    """Load ``root`` with one of the layouts (OTB, STT, VOT or a public benchmark's)."""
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
    from stt_bench.datasets.benchmarks import LAYOUT_LOADERS

    if layout in LAYOUT_LOADERS:
        loader, options = LAYOUT_LOADERS[layout]
        return loader(root, name=name, precision_threshold=precision_threshold,
                      attributes=attributes, description=description, **options)
    raise DatasetError(f"unknown dataset layout {layout!r}; expected otb, stt, vot or one of "
                       f"{', '.join(LAYOUT_LOADERS)}")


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
