"""The real-time experiment: a camera at a fixed frame rate that the tracker must keep up with."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from stt_bench.contract.tracker import Tracker
from stt_bench.datasets.base import Sequence
from stt_bench.execution.loop import FramePrefetcher, preload_frames, timed_init, timed_update
from stt_bench.experiments.base import Experiment, RunPlan, RunRecord
from stt_bench.results.store import format_boxes, format_times

__all__ = ["Realtime", "RealtimeOptions", "realtime_schedule"]


@dataclass(frozen=True)
class RealtimeOptions:
    """``--set realtime.fps=N`` (or ``--fps N``): the camera's frame rate.

    ``--set realtime.preload_mb=M``: a sequence whose decoded frames fit in M MiB is decoded
    before the clock starts, as a camera hands over frames already decoded; a longer one is
    decoded by a prefetch thread beside the tracker, which then also pays for the frames it
    skips (0 = always so)."""

    fps: float = 30.0
    preload_mb: float = 2048.0


def realtime_schedule(times: np.ndarray, seen: np.ndarray, fps: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Which processed frame's box each frame reports, and the deadline misses.

    ``seen`` marks the frames the tracker processed (frame 0 = init) and ``times`` their
    measured seconds. Frame k arrives at k / fps and its deadline is (k + 1) / fps; the
    tracker starts a frame when it arrives or when the tracker is free, whichever is later.
    Returns ``source`` (for each frame, the index of the processed frame whose box it
    reports: the last one finished by its deadline; frame 0 reports the initial box) and
    ``late`` (processed frames that finished after their own deadline).
    """
    seen = np.asarray(seen, dtype=bool)
    n = seen.size
    period = 1.0 / fps
    idx = np.flatnonzero(seen)
    finish = np.empty(idx.size)
    free = 0.0
    for j, k in enumerate(idx):  # a few hundred frames: a plain loop is clearer than cumsum
        free = max(free, k * period) + float(times[k])
        finish[j] = free
    frame = np.arange(n)
    deadline = (frame + 1) * period
    # The last processed frame finished by each deadline (finish times are increasing), and
    # never a later frame than the one reported (a zero-time update finishes on arrival).
    pos = np.minimum(np.searchsorted(finish, deadline, side="right"),
                     np.searchsorted(idx, frame, side="right")) - 1
    source = np.where(pos >= 0, idx[np.clip(pos, 0, None)], 0)
    late = np.zeros(n, dtype=bool)
    late[idx] = finish > deadline[idx]
    return source, late


class Realtime(Experiment):
    """A camera at ``fps``: frames the tracker is too busy for are missed, and every frame
    reports the last box finished by its deadline."""

    name = "realtime"
    TITLE = "real-time"

    result_files: ClassVar[tuple[str, ...]] = ("", "_time", "_seen")
    extra_columns: ClassVar[dict[str, str]] = {"seen": "Frames seen (%)", "late": "Late (%)"}

    def __init__(self, fps: float = 30.0, preload_mb: float = 2048.0) -> None:
        if not fps > 0:
            raise ValueError(f"realtime fps must be > 0, got {fps}")
        if not preload_mb >= 0:
            raise ValueError(f"realtime preload_mb must be >= 0 MiB, got {preload_mb}")
        self.fps = float(fps)
        self.preload_mb = float(preload_mb)

    @property
    def folder(self) -> str:
        return f"realtime-{self.fps:g}fps"

    @property
    def title(self) -> str:
        return f"real-time at {self.fps:g} FPS"

    def options(self) -> dict[str, Any]:
        return {"fps": self.fps, "preload_mb": self.preload_mb}

    def _camera(self, sequence: Sequence) -> AbstractContextManager[Iterable[np.ndarray]]:
        """The frames as the camera delivers them: decoded up front where they fit
        ``preload_mb`` (the decoder then takes no CPU from the tracker, which on two cores
        was ~0.4 of one at 30 FPS and 1080p, for frames the tracker mostly skipped), else
        from a prefetch thread."""
        frames = preload_frames(sequence, self.preload_mb * 2 ** 20)
        if frames is not None:
            return nullcontext(frames)
        return FramePrefetcher(sequence, start=0)

    def plan(self, sequence: Sequence) -> list[RunPlan]:
        return [RunPlan(1, 0, np.asarray(sequence.ground_truth[0], dtype=np.float64))]

    def execute(self, tracker: Tracker, sequence: Sequence, plan: RunPlan,
                on_frame: Callable[[], None] | None = None) -> RunRecord:
        n = len(sequence)
        period = 1.0 / self.fps
        times = np.full(n, np.nan)
        seen = np.zeros(n, dtype=bool)
        own = np.full((n, 4), np.nan)  # the tracker's box on the frames it processed
        free = 0.0  # when the tracker is free again, on the camera's clock
        with self._camera(sequence) as frames:
            for k, image in enumerate(frames):
                if k == 0:
                    times[0] = timed_init(tracker, image, plan.init_box)
                    own[0] = plan.init_box
                    seen[0] = True
                    free = times[0]
                # The tracker takes frame k if it is free before frame k + 1 arrives, i.e.
                # frame k is the newest frame when it looks for one.
                elif free < (k + 1) * period:
                    box, _, seconds = timed_update(tracker, image, k)
                    own[k], times[k], seen[k] = box, seconds, True
                    free = max(free, k * period) + seconds
                if on_frame is not None:
                    on_frame()
        source, _ = realtime_schedule(times, seen, self.fps)
        boxes = own[source]
        seen_text = "".join(f"{int(s)}\n" for s in seen)
        files = {"_time": format_times(times), "_seen": seen_text, "": format_boxes(boxes)}
        return RunRecord(files, frames=n, boxes=boxes, times=times)

    def run_extras(self, files: dict[str, Path], times: np.ndarray, sequence: Sequence
                   ) -> dict[str, float]:
        """The share of frames the tracker processed, and of those the share it finished
        after their deadline."""
        from stt_bench.results.runs import read_seen

        if "_seen" not in files:
            return {}
        seen = read_seen(files["_seen"], len(sequence))
        _, late = realtime_schedule(times, seen, self.fps)
        return {"seen": float(seen.mean()),
                "late": float(late[1:].sum() / max(seen[1:].sum(), 1))}

    def replay(self, tracker: Tracker, sequence: Sequence, seen: np.ndarray,
               times: np.ndarray) -> np.ndarray:
        """The boxes of a stored run, recomputed: ``tracker`` processes exactly the frames
        ``seen`` marks and the stored ``times`` drive the schedule, so a deterministic
        tracker gives back the stored boxes bit for bit whatever this machine's speed."""
        seen = np.asarray(seen, dtype=bool)
        own = np.full((len(sequence), 4), np.nan)
        own[0] = sequence.ground_truth[0]
        with FramePrefetcher(sequence, start=0) as frames:
            for k, image in enumerate(frames):
                if k == 0:
                    timed_init(tracker, image, own[0])
                elif seen[k]:
                    own[k] = timed_update(tracker, image, k)[0]
        source, _ = realtime_schedule(np.asarray(times, dtype=np.float64), seen, self.fps)
        return own[source]
