"""The sequence and dataset model every layout loader produces and every stage consumes."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from stt_bench.errors import DatasetError

if TYPE_CHECKING:
    from stt_bench.media.video import VideoFrames
from stt_bench.media.images import read_rgb

__all__ = ["Dataset", "DatasetError", "DatasetSpec", "Sequence"]



@dataclass
class Sequence:
    """One video with one target.

    ``ground_truth`` is N x 4 float64 ``[x, y, w, h]`` (NaN rows: target absent); ``frames``
    lists the N image files in order (empty for an annotation-only sequence, which can be
    evaluated but not run), or a :class:`~stt_bench.media.video.VideoFrames` when the
    frames are those of a video file. ``frame_attributes`` maps an attribute code to an
    N-long bool array where per-frame labels are known. ``init_omit`` holds 1-based,
    inclusive frame intervals (relative to this sequence's first frame) never used to start a
    run (TRE).
    ``start_frame`` is the number of the first frame in the original video (OTB ranges).
    ``absent`` marks the frames the benchmark itself flags as target absent (GOT-10k's
    ``cover.label`` 0, LaSOT's full occlusion or out of view), where its protocol leaves them
    out; None where the layout has no such flags (a NaN ground-truth row is absent too).
    """

    name: str
    frames: list[Path] | VideoFrames
    ground_truth: np.ndarray
    attributes: tuple[str, ...] = ()
    frame_attributes: dict[str, np.ndarray] = field(default_factory=dict)
    init_omit: tuple[tuple[int, int], ...] = ()
    start_frame: int = 1
    image_size: tuple[int, int] | None = None  # (width, height) when known without decoding
    subset: str | None = None
    aliases: tuple[str, ...] = ()
    meta: dict[str, Any] = field(default_factory=dict)
    absent: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.ground_truth.shape[0])

    @property
    def has_images(self) -> bool:
        return len(self.frames) > 0

    def frame(self, index: int) -> np.ndarray:
        """Frame ``index`` (0-based) as RGB uint8."""
        if not self.frames:
            raise DatasetError(f"sequence {self.name!r} has ground truth but no images: "
                               "it can be evaluated (`stt-bench report`) but not run")
        return read_rgb(self.frames[index])

    def frame_size(self) -> tuple[int, int]:
        """(width, height) of the images: :attr:`image_size`, or the first frame's."""
        if self.image_size is not None:
            return self.image_size
        h, w = self.frame(0).shape[:2]
        return w, h

    @property
    def init_box(self) -> np.ndarray:
        return np.asarray(self.ground_truth[0], dtype=np.float64)


@dataclass
class Dataset:
    """A named collection of sequences plus the evaluation facts that belong to it."""

    name: str
    sequences: list[Sequence]
    precision_threshold: float = 20.0
    attribute_names: dict[str, str] = field(default_factory=dict)  # code -> long name
    subsets: dict[str, list[str]] = field(default_factory=dict)  # subset -> sequence names
    splits: dict[str, list[str]] = field(default_factory=dict)  # "train"/"test" -> names
    root: Path | None = None
    description: str = ""
    #: Where the ground truth past frame 1 is withheld (GOT-10k and TrackingNet test sets):
    #: one line saying so and where results are scored instead; "" when it is public.
    withheld: str = ""
    #: The evaluation preset of its benchmark's protocol, used when none is asked for
    #: ("" = "otb"): lasot for LaSOT, got10k-uav for UAV123, got10k for GOT-10k.
    preset: str = ""

    def __len__(self) -> int:
        return len(self.sequences)

    def __iter__(self) -> Iterator[Sequence]:
        return iter(self.sequences)

    def names(self) -> list[str]:
        return [s.name for s in self.sequences]

    def __getitem__(self, name: str) -> Sequence:
        # A name -> position table (a report looks up every result file: 1,400 linear scans
        # of 100 sequences were a tenth of a cached report). It is rebuilt when the list is
        # replaced or resized, and a hit is checked, so an edited list is never misread.
        table = self.__dict__.get("_positions")
        if table is None or table[0] is not self.sequences or table[1] != len(self.sequences):
            positions: dict[str, int] = {}
            for i, seq in enumerate(self.sequences):
                for n in (seq.name, *seq.aliases):
                    positions.setdefault(n, i)  # the first sequence wins, as a scan would
            table = self.__dict__["_positions"] = (self.sequences, len(self.sequences),
                                                   positions)
        i = table[2].get(name)
        if i is not None:
            seq = self.sequences[i]
            if seq.name == name or name in seq.aliases:
                return seq
        for seq in self.sequences:  # a miss, or a sequence replaced in place
            if seq.name == name or name in seq.aliases:
                return seq
        raise KeyError(f"dataset {self.name!r} has no sequence {name!r}")

    def resolve(self, name: str) -> str | None:
        """The canonical name of ``name`` (an alias or exact name), or None."""
        try:
            return self[name].name
        except KeyError:
            return None

    def select(self, names: list[str] | None = None, split: str | None = None) -> Dataset:
        """A copy restricted to a split and/or named sequences (aliases accepted)."""
        seqs = self.sequences
        if split is not None:
            if split not in self.splits:
                have = ", ".join(sorted(self.splits)) or "none"
                raise DatasetError(f"dataset {self.name!r} has no split {split!r} "
                                   f"(splits: {have})")
            keep = set(self.splits[split])
            seqs = [s for s in seqs if s.name in keep]
        if names:
            chosen = []
            for n in names:
                canonical = self.resolve(n)
                if canonical is None:
                    import difflib

                    names_all = self.names()
                    close = difflib.get_close_matches(n, names_all, n=3, cutoff=0.6)
                    hint = (f"; did you mean {', '.join(close)}?" if close else "")
                    listing = ", ".join(names_all[:30]) + (" ..." if len(names_all) > 30 else "")
                    raise DatasetError(f"dataset {self.name!r} has no sequence {n!r}{hint} "
                                       f"(its sequences: {listing})")
                chosen.append(canonical)
            seqs = [s for s in seqs if s.name in set(chosen)]
        kept = {s.name for s in seqs}
        return Dataset(
            name=self.name, sequences=list(seqs), precision_threshold=self.precision_threshold,
            attribute_names=dict(self.attribute_names),
            subsets={k: [n for n in v if n in kept] for k, v in self.subsets.items()},
            splits={k: [n for n in v if n in kept] for k, v in self.splits.items()},
            root=self.root, description=self.description, withheld=self.withheld,
            preset=self.preset,
        )


@dataclass(frozen=True)
class DatasetSpec:
    """What a plugin contributes for one dataset name.

    ``load(root)`` returns the :class:`Dataset`; ``root`` is the folder the user gave
    (``--root``, STT_BENCH_DATA or the config file) or None, which a dataset that
    needs one rejects with a clear error. ``source`` is filled in by the registry.
    """

    name: str
    load: Callable[[Path | None], Dataset]
    description: str = ""
    layout: str = ""
    precision_threshold: float = 20.0
    needs_root: bool = True
    default_root: Path | None = None
    source: str = field(default="", compare=False)
