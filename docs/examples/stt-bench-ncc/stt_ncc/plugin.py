"""The plugin module named by the entry point: one hook, one tracker."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

import stt_bench
from stt_bench import Tracker, TrackerSpec


@dataclass(frozen=True)
class NCCParams:
    """Declared once: defaults, types, `--set ncc.search=3` and the manifest all use this."""

    search: float = 2.0  # search window side, in target sizes
    learning_rate: float = 0.1  # template update rate; 0 keeps the first template


class NCCTracker(Tracker):
    """Normalised cross-correlation template matching in a window around the last box."""

    name = "ncc"
    Params = NCCParams

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        self.gray = lambda im: cv2.cvtColor(im, cv2.COLOR_RGB2GRAY).astype(np.float32)
        self.box = np.asarray(box, dtype=np.float64)
        self.template = self._patch(self.gray(image), self.box)

    def _patch(self, gray: np.ndarray, box: np.ndarray) -> np.ndarray:
        x, y, w, h = box
        size = (max(2, round(w)), max(2, round(h)))
        return cv2.getRectSubPix(gray, size, (x + w / 2.0, y + h / 2.0))

    def update(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        gray = self.gray(image)
        x, y, w, h = self.box
        th, tw = self.template.shape
        sw, sh = round(w * self.params.search) + tw, round(h * self.params.search) + th
        cx, cy = x + w / 2.0, y + h / 2.0
        window = cv2.getRectSubPix(gray, (sw, sh), (cx, cy))
        response = cv2.matchTemplate(window, self.template, cv2.TM_CCOEFF_NORMED)
        _, score, _, (px, py) = cv2.minMaxLoc(response)
        # Offset of the best match from the window centre, in image pixels.
        cx += px + tw / 2.0 - sw / 2.0
        cy += py + th / 2.0 - sh / 2.0
        self.box = np.array([cx - w / 2.0, cy - h / 2.0, w, h])
        rate = self.params.learning_rate
        if rate > 0:
            self.template = (1 - rate) * self.template + rate * self._patch(gray, self.box)
        return self.box, float(score)


@stt_bench.hookimpl
def stt_bench_trackers() -> list[TrackerSpec]:
    return [TrackerSpec.from_class(NCCTracker, description="NCC template tracker (example "
                                   "third-party plugin)", version="1.0.0")]
