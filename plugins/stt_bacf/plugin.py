"""stt-bench plugin: registers our BACF tracker (bacf)."""

from __future__ import annotations

import stt_bench
from stt_bacf import __version__
from stt_bacf.bacf import BACFTracker
from stt_bench.contract import TrackerSpec


@stt_bench.hookimpl
def stt_bench_trackers() -> list[TrackerSpec]:
    return [TrackerSpec.from_class(BACFTracker, version=__version__)]
