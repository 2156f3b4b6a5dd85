"""OpenCV-contrib trackers (KCF, CSRT, MOSSE, MIL, MedianFlow, TLD, Boosting) for stt-bench."""

from __future__ import annotations

__version__ = "0.1.0"
