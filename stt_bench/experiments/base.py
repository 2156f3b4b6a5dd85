"""Experiments: how a sequence becomes runs, and how one run drives a tracker.

An experiment turns a sequence into :class:`RunPlan` s (start frame, initial box, index) and
runs a fresh tracker through each plan with the timed loop of :mod:`stt_bench.execution.loop`,
returning the text of the files to store. The runner expands experiments x trackers x
sequences x runs into jobs; the result store decides where the files go; evaluation reads
them back, with the analysis that declares itself compatible with the experiment (see
:mod:`stt_bench.evaluation.scoring`). Experiments are registered through the
``stt_bench_experiments`` hook, the built-in ones in :mod:`stt_bench.experiments.builtin`.

- ``ope``: one run from frame 1 with the ground truth (results layout as always).
- ``tre``: OTB's temporal robustness: 20 runs from start frames spread over the sequence.
- ``sre``: OTB's spatial robustness: 12 runs on the OPE segment from perturbed boxes.
- ``realtime``: one pass as seen by a camera at ``fps``: the tracker misses the frames that
  arrive while it is busy, and each frame gets the last box it had finished by that frame's
  deadline (the next frame's arrival). The clock is the tracker's measured time.
- ``vot-supervised``: VOT's reset-based protocol (see :mod:`stt_bench.evaluation.vot`).

The OTB rules (``splitSeqTRE.m``, ``shiftInitBB.m`` of the MATLAB toolkit) are restated in
../shared/spec/ope.md ("TRE and SRE") and docs/evaluation.md.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from stt_bench.contract.tracker import Tracker
from stt_bench.datasets.base import Sequence
from stt_bench.execution.loop import track_sequence
from stt_bench.results.parser import read_times
from stt_bench.results.store import format_boxes, format_times

__all__ = ["Experiment", "RunPlan", "RunRecord"]


@dataclass(frozen=True)
class RunPlan:
    """One run of a tracker on a sequence: files ``<seq>_<index:03d>``, 0-based ``start``."""

    index: int
    start: int
    init_box: np.ndarray = field(compare=False)
    label: str = ""


@dataclass
class RunRecord:
    """What one run produced, as text files: suffix -> text ("" = the result file itself,
    written last so that its presence means the run is complete)."""

    files: dict[str, str]
    frames: int = 0
    boxes: np.ndarray | None = None
    times: np.ndarray | None = None


def _one_pass_files(boxes: np.ndarray, times: np.ndarray) -> dict[str, str]:
    return {"_time": format_times(times), "": format_boxes(boxes)}


class Experiment(ABC):
    """A protocol: a sequence -> runs, and one run -> stored files."""

    name: ClassVar[str] = ""
    TITLE: ClassVar[str] = ""  # as in plot titles: "Success plots of <title>"
    #: "boxes": the main file holds one box per frame from the run's start (OTB-style
    #: evaluation); "vot": VOT's 1 / 2 / 0 codes (A/R/EAO analysis).
    kind: ClassVar[str] = "boxes"
    #: The files one run writes, as suffixes after ``<sequence>_<NNN>`` (OPE: after
    #: ``<sequence>``): the result file first (written last: its presence means "complete"),
    #: then the others. ``times_file`` is the one holding per-frame seconds.
    result_files: ClassVar[tuple[str, ...]] = ("", "_time")
    times_file: ClassVar[str] = "_time"
    #: Per-sequence figures besides the boxes (see :meth:`run_extras`): key -> column title.
    extra_columns: ClassVar[dict[str, str]] = {}

    @property
    def folder(self) -> str:
        """Results sub-folder below the tracker's ("" = OPE's layout, files beside run.json)."""
        return self.name

    @property
    def title(self) -> str:
        """The name in plot titles and captions ("Success plots of TRE")."""
        return self.TITLE

    def options(self) -> dict[str, Any]:
        """The experiment's settings, recorded in the manifest."""
        return {}

    @abstractmethod
    def plan(self, sequence: Sequence) -> list[RunPlan]:
        """The runs of ``sequence``."""

    def execute(self, tracker: Tracker, sequence: Sequence, plan: RunPlan,
                on_frame: Callable[[], None] | None = None) -> RunRecord:
        """One-pass tracking from ``plan.start`` with ``plan.init_box`` (OPE, TRE, SRE)."""
        out = track_sequence(tracker, sequence, start=plan.start, init_box=plan.init_box,
                             on_frame=on_frame)
        return RunRecord(_one_pass_files(out.boxes, out.times), frames=len(out.boxes),
                         boxes=out.boxes, times=out.times)

    def read_times(self, path: Path) -> np.ndarray:
        """Per-frame seconds from a stored ``times_file``."""
        return read_times(path)

    def run_extras(self, files: dict[str, Path], times: np.ndarray, sequence: Sequence
                   ) -> dict[str, float]:
        """Figures of one stored run beyond its boxes, keyed as :attr:`extra_columns`
        (``files``: suffix -> path of the run's files that exist). None by default."""
        return {}

    def frames_of(self, sequence: Sequence, plan: RunPlan) -> int:
        """How many frames ``plan`` decodes (for the progress bar)."""
        return len(sequence) - plan.start

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in self.options().items())
        return f"{type(self).__name__}({opts})"
