"""Thread counts of a job's process, and where a job ran."""

from __future__ import annotations

import os
from typing import Any

__all__ = ["configure_threads", "restore_threads", "where_am_i"]


def configure_threads(threads: int) -> tuple[int, int | None]:
    """Set torch and OpenCV thread counts for this process; returns the previous (OpenCV,
    torch) counts so that a caller can put them back (see :func:`restore_threads`)."""
    threads = max(1, int(threads))
    import cv2

    before_cv = int(cv2.getNumThreads())
    cv2.setNumThreads(threads)
    try:
        import torch
    except ImportError:  # torch is a dependency, but a tracker-only install may lack it
        return before_cv, None
    before_torch = int(torch.get_num_threads())
    torch.set_num_threads(threads)
    return before_cv, before_torch


def restore_threads(previous: tuple[int, int | None]) -> None:
    """Put back the thread counts :func:`configure_threads` returned."""
    import cv2

    cv2.setNumThreads(previous[0])
    if previous[1] is not None:
        import torch

        torch.set_num_threads(previous[1])


def where_am_i(threads: int | None = None) -> dict[str, Any]:
    """This process's host, pid, thread count and the host's 1-minute load average."""
    import socket

    try:
        load = os.getloadavg()[0]
    except OSError:  # not on every platform
        load = float("nan")
    if threads is None:
        try:
            import torch

            threads = torch.get_num_threads()
        except ImportError:
            threads = 1
    return {"host": socket.gethostname(), "pid": os.getpid(), "threads": int(threads),
            "load1": round(float(load), 2)}
