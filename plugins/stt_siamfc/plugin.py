"""stt-bench plugin: registers ``siamfc`` (SiamFC-3s on frozen ImageNet MobileNetV2 features).

Importing this module is cheap: torch, the network and the trainer are imported when a tracker
is built or trained.
"""

from __future__ import annotations

from typing import Any

import stt_bench
from stt_bench.contract import Tracker, TrackerSpec
from stt_siamfc import __version__
from stt_siamfc.config import SiamFCParams

__all__ = ["stt_bench_trackers"]


def _factory(params: Any, seed: int) -> Tracker:
    from stt_siamfc.tracker import SiamFCTracker

    return SiamFCTracker(params, seed=seed)


def _trainer(**kwargs: Any) -> None:
    from stt_siamfc.train import train

    train(**kwargs)


@stt_bench.hookimpl
def stt_bench_trackers() -> list[TrackerSpec]:
    return [TrackerSpec(name="siamfc", factory=_factory, params=SiamFCParams,
                        version=__version__, trainer=_trainer,
                        description="SiamFC-3s, Bertinetto et al. 2016, on frozen ImageNet "
                                    "MobileNetV2 features with a trained 1x1 adjust layer")]
