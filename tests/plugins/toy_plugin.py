"""A plugin used by the core tests: tiny generated sequences and trivial trackers.

Loaded with ``--plugin tests/plugins/toy_plugin.py`` exactly as a user's plugin file would be.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

import stt_bench
from stt_bench import Dataset, DatasetSpec, Sequence, Tracker, TrackerSpec


def _write_sequences(root: Path, size: tuple[int, int], n_seq: int, n_frames: int) -> None:
    """Deterministic moving-square sequences in OTB layout (written once)."""
    w, h = size
    for s in range(n_seq):
        folder = root / f"toy{s:02d}"
        if (folder / "groundtruth_rect.txt").is_file():
            continue
        (folder / "img").mkdir(parents=True, exist_ok=True)
        rng = np.random.default_rng(s)
        background = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
        rows = []
        for i in range(n_frames):
            x = int(w * 0.2 + i * 2 + s)
            y = int(h * 0.3 + i)
            img = background.copy()
            img[y:y + 20, x:x + 30] = (200, 40, 40)
            cv2.imwrite(str(folder / "img" / f"{i + 1:04d}.jpg"), img)
            rows.append(f"{x + 1},{y + 1},30,20")
        (folder / "groundtruth_rect.txt").write_text("\n".join(rows) + "\n")


def _load(root: Path | None, size: tuple[int, int], name: str) -> Dataset:
    if root is None:
        raise stt_bench.DatasetError(f"dataset {name!r} needs --root")
    n_seq, n_frames = (3, 12) if size[0] < 1000 else (1, 30)
    _write_sequences(root, size, n_seq, n_frames)
    seqs = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        gt = np.loadtxt(folder / "groundtruth_rect.txt", delimiter=",", ndmin=2)
        frames = sorted((folder / "img").glob("*.jpg"))
        seqs.append(Sequence(folder.name, frames, gt, attributes=("SV",) if "01" in folder.name
                             else ()))
    return Dataset(name, seqs, precision_threshold=20.0, root=root)


class Static(Tracker):
    """Returns the first box forever."""

    name = "toy-static"

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        self.box = box

    def update(self, image: np.ndarray) -> np.ndarray:
        return self.box


@dataclass(frozen=True)
class SleepParams:
    delay: float = 0.01
    scale: int = 1


class Sleeper(Static):
    """Sleeps ``delay`` seconds per update: a known tracker time."""

    name = "toy-sleep"
    Params = SleepParams

    def update(self, image: np.ndarray) -> np.ndarray:
        time.sleep(self.params.delay)
        return self.box


@dataclass(frozen=True)
class WalkParams:
    step: float = 1.5
    delay: float = 0.0


class RandomWalk(Static):
    """A seeded random walk: equal seeds must give equal boxes."""

    name = "toy-walk"
    Params = WalkParams

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        super().init(image, box)
        self.rng = np.random.default_rng(self.seed)

    def update(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        if self.params.delay:
            time.sleep(self.params.delay)
        self.box = self.box + np.r_[self.rng.normal(0, self.params.step, 2), 0, 0]
        return self.box, float(image.mean() / 255.0)


class Raiser(Static):
    """Raises on the 5th frame of sequence toy01, works elsewhere."""

    name = "toy-raise"

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        super().init(image, box)
        self.count = 0
        self.bad = abs(float(box[0]) - 0.2 * image.shape[1] - 2) < 1.0  # toy01 starts at +1

    def update(self, image: np.ndarray) -> np.ndarray:
        self.count += 1
        if self.bad and self.count == 4:
            raise RuntimeError("deliberate failure on frame 5")
        return np.array([np.nan, 0, 0, 0]) if self.count == 2 else self.box


class RandomWalkTwin(RandomWalk):
    """The same tracker under another name (the runner's seeds must not depend on names)."""

    name = "toy-walk-twin"


@dataclass(frozen=True)
class HangParams:
    how: str = "hang"  # "hang": sleep for an hour on frame 5 of toy01; "exit": kill the process


class Hanger(Raiser):
    """Hangs (or kills its own process) on the 5th frame of toy01, works elsewhere."""

    name = "toy-hang"
    Params = HangParams

    def update(self, image: np.ndarray) -> np.ndarray:
        self.count += 1
        if self.bad and self.count == 4:
            if self.params.how == "exit":
                import os

                os._exit(3)
            time.sleep(3600)
        return self.box


@dataclass(frozen=True)
class LeakParams:
    mib: int = 20  # MiB kept per update on toy01


class Leaker(Raiser):
    """Allocates and keeps ``mib`` MiB on every update of toy01 (a leak); fine elsewhere."""

    name = "toy-leak"
    Params = LeakParams

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        super().init(image, box)
        self.kept: list[np.ndarray] = []

    def update(self, image: np.ndarray) -> np.ndarray:
        if self.bad:  # ones, not zeros: untouched calloc pages would not be resident
            self.kept.append(np.ones(self.params.mib * 2**20, dtype=np.uint8))
        return self.box


@dataclass(frozen=True)
class ModelParams:
    model: str | None = None  # a file the tracker needs (as nano's ONNX files)


class NeedsModel(Static):
    """Static, but unavailable until ``model`` names an existing file."""

    name = "toy-model"
    Params = ModelParams

    @staticmethod
    def check(params: ModelParams) -> str:
        if not params.model:
            return "needs --set toy-model.model=PATH"
        return "" if Path(params.model).is_file() else f"no such file: {params.model}"


@stt_bench.hookimpl
def stt_bench_trackers() -> list[TrackerSpec]:
    specs = [TrackerSpec.from_class(c) for c in (Static, Sleeper, RandomWalk, RandomWalkTwin,
                                                 Raiser, Hanger, Leaker)]
    model = TrackerSpec.from_class(NeedsModel)
    return [*specs, replace(model, check=NeedsModel.check)]


@stt_bench.hookimpl
def stt_bench_datasets() -> list[DatasetSpec]:
    return [
        DatasetSpec("toy", lambda root: _load(root, (160, 120), "toy"), "tiny moving squares"),
        DatasetSpec("toy-hd", lambda root: _load(root, (1920, 1080), "toy-hd"),
                    "one 1920x1080 sequence"),
    ]
