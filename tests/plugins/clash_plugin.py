"""A plugin that contributes a tracker whose name the toy plugin already uses."""

import numpy as np

import stt_bench
from stt_bench import Tracker, TrackerSpec


class AnotherStatic(Tracker):
    name = "toy-static"

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        self.box = box

    def update(self, image: np.ndarray) -> np.ndarray:
        return self.box


@stt_bench.hookimpl
def stt_bench_trackers() -> list[TrackerSpec]:
    return [TrackerSpec.from_class(AnotherStatic)]
