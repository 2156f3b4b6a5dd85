"""Cut a dataset's sequences into short OTB-format segments, to choose settings on.

The test sets are short (stt-synth's test split 82-100 frames, otb-sample and vot-sample
106-199), the train split of stt-synth-full long (310-676). A tracker that is weak in its
first frames loses far more on the short ones, so a choosing set of whole long sequences
hides what the test sets will show (docs/mdnet.md, "The train split in 100-frame
segments"). This writes, for every sequence and every start frame, a folder
``NAME-fSTART/`` with ``img/0001.jpg ...`` (symbolic links to the dataset's frames) and
``groundtruth_rect.txt`` (the ground truth of those frames), which ``stt-bench run
--dataset otb --root OUT`` reads like any OTB folder:

    .venv/bin/python benchmarks/make_segments.py --dataset stt-synth-full --split train \\
        --length 100 --starts 0,200 --out runs/segments

A start whose segment would run past the sequence's end, or whose first box is not a
visible target, is skipped and named on stderr.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from stt_bench import load_dataset
from stt_bench.boxes import valid_box
from stt_bench.results.store import atomic_write_text, format_boxes


def write_segments(dataset: str, split: str, length: int, starts: list[int],
                   out: Path) -> list[str]:
    """Write the segment folders under ``out`` (``dataset`` is NAME or NAME:ROOT); return
    their names."""
    name, _, root = dataset.partition(":")
    written = []
    for seq in load_dataset(name, root or None, split=split):
        if not seq.has_images:
            raise SystemExit(f"{dataset}/{seq.name}: no image files to link to")
        gt = np.asarray(seq.ground_truth, dtype=float)
        for start in starts:
            rows = gt[start:start + length]
            why = "too short" if len(rows) < length else \
                None if valid_box(rows[0]) else "no visible first box"
            if why:
                print(f"skipped {seq.name} from frame {start}: {why}", file=sys.stderr)
                continue
            folder = out / f"{seq.name}-f{start:04d}"
            img = folder / "img"
            img.mkdir(parents=True, exist_ok=True)
            for i in range(length):
                link = img / f"{i + 1:04d}{Path(seq.frames[start + i]).suffix}"
                if link.is_symlink() or link.exists():
                    link.unlink()
                os.symlink(os.path.abspath(seq.frames[start + i]), link)
            atomic_write_text(folder / "groundtruth_rect.txt", format_boxes(rows))
            written.append(folder.name)
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dataset", default="stt-synth-full", help="NAME or NAME:ROOT")
    ap.add_argument("--split", default="train", help="train, test or all")
    ap.add_argument("--length", type=int, default=100, help="frames per segment")
    ap.add_argument("--starts", default="0,200",
                    help="comma-separated start frames (0-based) in every sequence")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    try:
        starts = [int(s) for s in args.starts.split(",")]
    except ValueError:
        ap.error(f"--starts {args.starts!r}: expected comma-separated frame numbers, e.g. 0,200")
    if args.length < 2 or any(s < 0 for s in starts):
        ap.error("--length must be at least 2 and --starts non-negative")
    names = write_segments(args.dataset, args.split, args.length, starts, args.out)
    print(f"{len(names)} segments of {args.length} frames in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
