"""DSST (Danelljan et al., BMVC 2014) written in numpy/OpenCV for stt-bench."""

from __future__ import annotations

__version__ = "0.1.0"
