"""stt-bench plugin: registers our ECO-HC (``eco-hc``)."""

from __future__ import annotations

import stt_bench
from stt_bench.contract import TrackerSpec
from stt_eco import __version__
from stt_eco.tracker import ECOTracker


@stt_bench.hookimpl
def stt_bench_trackers() -> list[TrackerSpec]:
    return [TrackerSpec.from_class(ECOTracker, version=__version__)]
