"""stt-bench plugin: registers the OpenCV trackers that the installed OpenCV build offers."""

from __future__ import annotations

import dataclasses

import cv2

import stt_bench
from stt_bench.contract import TrackerSpec
from stt_opencv import __version__
from stt_opencv.wrappers import BACKEND, TRACKER_CLASSES, ModelFileTracker


@stt_bench.hookimpl
def stt_bench_trackers() -> list[TrackerSpec]:
    specs = []
    for name, cls in TRACKER_CLASSES.items():
        doc = (cls.__doc__ or "").strip().splitlines()[0]
        api = "cv2" if BACKEND[name] == "main" else "cv2.legacy"
        spec = TrackerSpec.from_class(
            cls, name=name, description=f"{doc} [{api}, OpenCV {cv2.__version__}]",
            version=f"{__version__}+opencv{cv2.__version__}")
        if issubclass(cls, ModelFileTracker):
            spec = dataclasses.replace(spec, check=cls.check)
        specs.append(spec)
    return specs
