"""stt-bench plugin: ``ours``, ``rtmdnet`` and ``ours-noinst`` (one implementation).

Importing this module is cheap: torch and the tracker are imported when a tracker is built.
"""

from __future__ import annotations

from typing import Any

import stt_bench
from stt_bench.contract import Tracker, TrackerSpec
from stt_mdnet.config import OursNoInstParams, OursParams, RTMDNetParams

__all__ = ["stt_bench_trackers"]

VERSION = "0.1.0"


def _factory(name: str) -> Any:
    def factory(params: Any, seed: int) -> Tracker:
        from stt_mdnet.tracker import MDNetTracker

        tracker = MDNetTracker(params, seed=seed)
        tracker.name = name
        return tracker

    return factory


def _weights_details(name: str) -> Any:
    """``list trackers -v`` lines: which weights the variant runs by default (MobileNetV2)
    and where they came from, read from its shipped JSON (no torch import)."""

    def details() -> list[str]:
        import json
        from pathlib import Path

        card = Path(__file__).resolve().parent / "weights" / f"{name}.json"
        try:
            meta = json.loads(card.read_text())
            entry = meta["backbones"]["mobilenetv2-14-s8"]
            file = meta["files"]["mobilenetv2-14-s8"]
        except (OSError, ValueError, KeyError) as exc:
            return [f"weights: {card} unreadable ({exc})"]
        lines = [f"weights: {entry['kind']} (weights/{file if file != 'random' else card.name})"]
        if entry.get("why"):
            lines.append(f"why: {entry['why']}")
        data = entry.get("data") or {}
        if data.get("train_sequences"):
            lines.append(f"trained on {len(data['train_sequences'])} sequences, judged on "
                         f"{len(data.get('validation_sequences') or [])} held out "
                         f"(weights/{card.name} lists them)")
        return lines

    return details


def _trainer(**kwargs: Any) -> None:
    from stt_mdnet.train import train

    train(**kwargs)


@stt_bench.hookimpl
def stt_bench_trackers() -> list[TrackerSpec]:
    return [
        TrackerSpec(name="ours", factory=_factory("ours"), params=OursParams, version=VERSION,
                    trainer=_trainer,
                    description="RT-MDNet + focal loss (gamma 1) + 0.2 instance loss "
                                "(Qiu, Li, Ren 2019), on ImageNet MobileNetV2 features",
                    details=_weights_details("ours")),
        TrackerSpec(name="rtmdnet", factory=_factory("rtmdnet"), params=RTMDNetParams,
                    version=VERSION, trainer=_trainer,
                    description="RT-MDNet: cross-entropy + 0.1 instance loss (Jung et al. 2018), "
                                "on ImageNet MobileNetV2 features",
                    details=_weights_details("rtmdnet")),
        TrackerSpec(name="ours-noinst", factory=_factory("ours-noinst"),
                    params=OursNoInstParams, version=VERSION, trainer=_trainer,
                    description="ablation: RT-MDNet + focal loss, no instance loss",
                    details=_weights_details("ours-noinst")),
    ]
