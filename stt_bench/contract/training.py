"""What every offline trainer needs from the core: its log plotted, its command recorded, its
evaluation seeds parsed (also by benchmarks/paired_seeds.py).

Used by the MDNet and SiamFC trainers (``stt-bench train``); a third-party trainer can use it
too. Plots are drawn on a matplotlib Figure (no pyplot, no backend switch).
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

__all__ = ["command_line", "parse_seeds", "plot_log", "write_rows"]


def plot_log(csv_path: Path, png: Path, x: str, ys: list[str], title: str,
             smooth_over: int = 50) -> None:
    """Columns ``ys`` of a training CSV against ``x``, as a PNG. A log longer than
    ``smooth_over`` rows (one row per step) is drawn as a running mean over about
    1/``smooth_over`` of the run; a short one (periodic evaluations) point by point."""
    import pandas as pd
    from matplotlib.figure import Figure

    df = pd.read_csv(csv_path)
    if df.empty:
        return
    fig = Figure(figsize=(6, 3.5))
    ax = fig.subplots()
    long = len(df) > smooth_over
    for y in ys:
        series = df[y].rolling(max(1, len(df) // smooth_over), min_periods=1).mean() \
            if long else df[y]
        ax.plot(df[x], series, label=y, marker="" if long else "o")
    ax.set_xlabel(x)
    ax.set_title(title)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=100)


def write_rows(path: Path, rows: list[dict[str, object]]) -> None:
    """``rows`` (dicts with the same keys) as a CSV file with a header, rewritten whole."""
    import csv

    with Path(path).open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def command_line(fallback: str) -> str:
    """The command line that started this process when it is the CLI, else ``fallback``
    (a call from Python, e.g. ``stt_mdnet.train.train(dataset='stt-synth-full')``)."""
    if Path(sys.argv[0]).name in ("stt-bench", "__main__.py"):
        return shlex.join(["stt-bench", *sys.argv[1:]])
    return fallback


def parse_seeds(text: str) -> list[int]:
    """``"0"``, ``"100,101"`` or ``"100-102"`` -> a list of seeds; ValueError saying what was
    expected otherwise."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.strip().partition("-")
        try:
            seeds += list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
        except ValueError:
            raise ValueError(f"expected seeds like 0, 100-102 or 1,5, got {text!r}") from None
    if not seeds:
        raise ValueError(f"expected seeds like 0, 100-102 or 1,5, got {text!r}")
    return seeds
