"""Regenerate docs/images/stt-synth-samples.png: sample frames of stt-synth with their boxes.

    python benchmarks/synth_picture.py [OUT.png]

Each tile is one sequence at the frame where most of its challenges are active, with the
ground-truth box (green), the sequence name and the challenges active in that frame.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np
from PIL import Image
from stt_synth.cache import ensure_preset, load_generated

TILE = (360, 203)


def tile(seq, i: int) -> np.ndarray:  # noqa: ANN001 - a Sequence
    img = cv2.imread(str(seq.frames[i]))
    x, y, w, h = seq.ground_truth[i]
    cv2.rectangle(img, (int(x - 1), int(y - 1)), (int(x - 2 + w), int(y - 2 + h)),
                  (60, 255, 60), 5)
    img = cv2.resize(img, TILE, interpolation=cv2.INTER_AREA)
    active = [c for c, v in seq.frame_attributes.items() if v[i]]
    cv2.rectangle(img, (0, 0), (TILE[0], 40), (0, 0, 0), -1)
    for k, text in enumerate((f"{seq.name}  frame {i + 1}", " ".join(active) or "-")):
        cv2.putText(img, text, (6, 16 + 18 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.48,
                    (255, 255, 255), 1, cv2.LINE_AA)
    return img


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/images/stt-synth-samples.png")
    ds = load_generated(ensure_preset("stt-synth"))
    tiles = []
    for seq in ds:
        counts = sum(v.astype(int) for v in seq.frame_attributes.values())
        tiles.append(tile(seq, int(np.argmax(counts))))
    rows = [np.hstack(tiles[k:k + 4]) for k in range(0, len(tiles), 4)]
    grid = cv2.cvtColor(np.vstack(rows), cv2.COLOR_BGR2RGB)
    out.parent.mkdir(parents=True, exist_ok=True)
    # an adaptive 160-colour palette keeps the PNG small enough for the docs
    Image.fromarray(grid).quantize(160, dither=Image.Dither.FLOYDSTEINBERG).save(
        out, optimize=True)
    print(out, out.stat().st_size // 1024, "KiB")


if __name__ == "__main__":
    main()
