"""The synthetic datasets' plugin: stt-synth (the default) and stt-synth-full."""

from __future__ import annotations

from pathlib import Path

import stt_bench
from stt_bench.datasets.base import Dataset, DatasetSpec


def _preset_loader(name: str):  # noqa: ANN202 - returns DatasetSpec.load
    def load(root: Path | None) -> Dataset:
        from stt_bench.datasets.synthetic.cache import ensure_preset, load_generated

        # --root: a folder written by `stt-bench dataset generate`; else the cache
        return load_generated(root if root is not None else ensure_preset(name))

    return load


@stt_bench.hookimpl
def stt_bench_datasets() -> list[DatasetSpec]:
    return [
        DatasetSpec(
            name="stt-synth", load=_preset_loader("stt-synth"),
            description="synthetic STT stand-in: 8 test sequences, 718 frames at 1920x1080, "
                        "generated on first use (the default dataset)",
            layout="stt", precision_threshold=50.0, needs_root=False),
        DatasetSpec(
            name="stt-synth-full", load=_preset_loader("stt-synth-full"),
            description="synthetic mirror of STT's Table 1: 28 train + 17 test sequences, "
                        "22,591 frames at 1920x1080, generated on first use",
            layout="stt", precision_threshold=50.0, needs_root=False),
    ]
