"""The submission archives of the benchmarks whose test ground truth is withheld.

- GOT-10k (``got10k-test``): a zip holding ``<seq>/<seq>_001.txt`` (one ``x,y,w,h`` line per
  frame, frame 1 the given box) and, where the run's times were stored,
  ``<seq>/<seq>_time.txt`` (seconds per frame): the layout got10k-toolkit zips for
  http://got-10k.aitestunion.com.
- TrackingNet (``trackingnet``): a zip holding ``<seq>.txt`` per test sequence at its top,
  ``x,y,w,h`` per frame, as its evaluation server reads it.

Every sequence must have a whole run (the servers refuse a partial submission); the archive
is written to a temporary file beside ``out`` and renamed, so a failed pack leaves nothing.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from stt_bench.datasets.base import Dataset
from stt_bench.errors import UsageError
from stt_bench.results.discovery import find_results

__all__ = ["pack_submission", "submission_layout"]


def submission_layout(dataset: Dataset) -> str:
    """"got10k" or "trackingnet": the server layout of ``dataset``'s sequences."""
    layouts = {str(s.meta.get("layout", "")) for s in dataset}
    for layout in ("got10k", "trackingnet"):
        if layouts == {layout}:
            return layout
    raise UsageError(f"dataset {dataset.name!r} has no submission layout; `stt-bench pack` "
                     "writes GOT-10k's (got10k-test) and TrackingNet's (trackingnet) archives")


def _rows(boxes: np.ndarray) -> str:
    return "".join(",".join(f"{v:.4f}" for v in row) + "\n" for row in boxes)


def pack_submission(dataset: Dataset, results_dir: Path, tracker: str, out: Path) -> Path:
    """Write ``tracker``'s results on ``dataset`` as the server's archive at ``out``."""
    layout = submission_layout(dataset)
    try:
        found = find_results(dataset, Path(results_dir), [tracker], load=True)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    tr = found.get(tracker)
    if tr is None:
        raise UsageError(f"no results of tracker {tracker!r} for dataset {dataset.name!r} "
                         f"under {results_dir}")
    missing = [s.name for s in dataset if s.name not in tr.boxes]
    short = [s.name for s in dataset if s.name in tr.boxes and len(tr.boxes[s.name]) != len(s)]
    if missing or short:
        what = missing or short
        kind = "no result" if missing else "a result of the wrong length"
        raise UsageError(f"{tracker}: {len(what)} of {len(dataset)} sequences have {kind} "
                         f"({', '.join(what[:5])}{' ...' if len(what) > 5 else ''}); the "
                         "server takes whole submissions only")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for seq in dataset:
                boxes = np.asarray(tr.boxes[seq.name], dtype=np.float64).reshape(-1, 4)
                if layout == "trackingnet":
                    zf.writestr(f"{seq.name}.txt", _rows(boxes))
                    continue
                zf.writestr(f"{seq.name}/{seq.name}_001.txt", _rows(boxes))
                times = tr.times.get(seq.name)
                if times is not None and times.is_file():
                    zf.write(times, f"{seq.name}/{seq.name}_time.txt")
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return out
