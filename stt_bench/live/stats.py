"""Latency and rate summaries of a live session."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from stt_bench.live.session import LiveResult

__all__ = ["LiveStats", "LiveSummary", "summarize"]


def _percentiles(values: list[float]) -> tuple[float, float, float, float]:
    """p50, p95, p99 and the worst, in ms: a controller waits for the worst frame too."""
    if not values:
        return (math.nan, math.nan, math.nan, math.nan)
    ms = np.asarray(values) * 1e3
    p = np.percentile(ms, [50, 95, 99])
    return (float(p[0]), float(p[1]), float(p[2]), float(ms.max()))


@dataclass
class LiveSummary:
    """Frames seen / tracked / skipped and latency percentiles and maxima (ms) of the
    updates (frame 0's ``init`` is reported on its own)."""

    source: str
    frames: int
    tracked: int
    skipped: int
    seconds: float  # first capture to last box
    init_ms: float
    latency_ms: tuple[float, ...]  # p50, p95, p99, max of the tracker's update time
    e2e_ms: tuple[float, ...]  # p50, p95, p99, max of capture -> box

    def format(self) -> str:
        def trio(v: tuple[float, ...]) -> str:
            return "p50 {:.1f} / p95 {:.1f} / p99 {:.1f} / max {:.1f} ms".format(*v)

        rate = self.tracked / self.seconds if self.seconds > 0 else math.nan
        return (f"{self.source}: {self.frames} frames, {self.tracked} tracked, "
                f"{self.skipped} skipped in {self.seconds:.2f} s ({rate:.1f} tracked/s); "
                f"init {self.init_ms:.1f} ms\n"
                f"  tracker update {trio(self.latency_ms)}\n"
                f"  end to end     {trio(self.e2e_ms)}")


class LiveStats:
    """Accumulates results as they stream (:meth:`add`) into a :class:`LiveSummary`."""

    def __init__(self, source: str = "") -> None:
        self.source = source
        self.frames = 0
        self.skipped = 0
        self.latency: list[float] = []
        self.e2e: list[float] = []
        self.init = math.nan
        self.first_time: float | None = None
        self.last_done: float | None = None

    def add(self, result: LiveResult) -> None:
        self.frames += 1
        if self.first_time is None:
            self.first_time = result.time
        if result.skipped:
            self.skipped += 1
            return
        assert result.latency is not None and result.e2e is not None
        if result.frame == 0:  # init, reported on its own
            self.init = result.latency
        else:
            self.latency.append(result.latency)
            self.e2e.append(result.e2e)
        self.last_done = result.time + result.e2e

    def summary(self) -> LiveSummary:
        seconds = ((self.last_done - self.first_time)
                   if self.last_done is not None and self.first_time is not None else 0.0)
        return LiveSummary(self.source, self.frames, self.frames - self.skipped, self.skipped,
                           seconds, self.init * 1e3, _percentiles(self.latency),
                           _percentiles(self.e2e))


def summarize(results: Iterable[LiveResult], source: str = "") -> LiveSummary:
    """The :class:`LiveSummary` of finished results."""
    stats = LiveStats(source)
    for r in results:
        stats.add(r)
    return stats.summary()
