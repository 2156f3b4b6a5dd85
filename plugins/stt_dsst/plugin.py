"""stt-bench plugin: registers our DSST, fDSST and MOSSE (mosse-np) trackers."""

from __future__ import annotations

import stt_bench
from stt_bench.contract import TrackerSpec
from stt_dsst import __version__
from stt_dsst.dsst import DSSTTracker
from stt_dsst.fdsst import FDSSTTracker
from stt_dsst.mosse import MOSSETracker


@stt_bench.hookimpl
def stt_bench_trackers() -> list[TrackerSpec]:
    return [TrackerSpec.from_class(DSSTTracker, version=__version__),
            TrackerSpec.from_class(FDSSTTracker, version=__version__),
            TrackerSpec.from_class(MOSSETracker, version=__version__)]
