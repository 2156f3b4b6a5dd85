"""A strip of sample frames with each tracker's box beside the ground truth (paper Fig. 5).

The only part of the reports that reads images (through :meth:`Sequence.frame`). Sequences
without images (annotation-only datasets) are skipped; when none has images, nothing is drawn.
A report redraws the strip (and re-encodes a video) only when the boxes, the frames shown or
their files (path, modification time, size) changed (:class:`~.plots.FigureCache`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np

from stt_bench.datasets.base import Dataset, DatasetError, Sequence
from stt_bench.evaluation import EvaluationResult
from stt_bench.reports.plots import (
    PLOT_STYLE,
    FigureCache,
    figure_digest,
    new_figure,
    replace_into,
    tracker_styles,
)

if TYPE_CHECKING:  # imported when drawing (see plots.py)
    from matplotlib.figure import Figure

__all__ = ["pick_sequences", "qualitative_strip", "write_qualitative", "write_sequence_video"]

MAX_TRACKERS = 10  # more boxes than this on one frame cannot be told apart


def pick_sequences(result: EvaluationResult, dataset: Dataset, count: int = 3) -> list[str]:
    """Sequences with images where the trackers disagree most (largest spread of AUC)."""
    spread: dict[str, float] = {}
    for seq in dataset:
        if not seq.has_images:
            continue
        aucs = []
        for t in result.trackers.values():
            if seq.name in t.sequences:
                aucs.append(float(t.success[t.sequences.index(seq.name)].mean()))
        if aucs:
            spread[seq.name] = (max(aucs) - min(aucs)) if len(aucs) > 1 else aucs[0]
    return sorted(spread, key=lambda s: (-spread[s], s))[:count]


def _frames(n: int, count: int) -> list[int]:
    """Evenly spaced frame indices after frame 1 (frame 1 is the GT for every tracker)."""
    if n <= 1:
        return [0]
    picks = np.unique(np.linspace(1, n - 1, num=min(count, n - 1)).round().astype(int))
    return [int(i) for i in picks]


def _chosen_frames(seq_len: int, start_frame: int, frames: list[int] | None, count: int
                   ) -> list[int]:
    """0-based indices: the chosen frame numbers (as the images are numbered) inside the
    sequence, else ``count`` evenly spaced ones."""
    if not frames:
        return _frames(seq_len, count)
    return [f - start_frame for f in frames if 0 <= f - start_frame < seq_len]


def _frame_id(seq: Sequence, index: int) -> list[Any]:
    """What decides the pixels of frame ``index``: its file (or video and frame number),
    the file's modification time and size (None, None when it cannot be read)."""
    frame = seq.frames[index]
    try:
        st = os.stat(os.fspath(frame))
    except (OSError, TypeError):
        return [repr(frame), None, None]
    return [repr(frame), st.st_mtime_ns, st.st_size]


def _box(boxes: np.ndarray | None, i: int) -> list[float] | None:
    if boxes is None or i >= len(boxes) or not np.isfinite(boxes[i]).all():
        return None
    return [float(v) for v in boxes[i]]


def _strip_data(result: EvaluationResult, dataset: Dataset,
                boxes: Mapping[str, Mapping[str, np.ndarray]], sequences: list[str] | None,
                frames_per_sequence: int, frames: list[int] | None) -> dict[str, Any] | None:
    """Everything the strip draws: per row its sequence and per cell the frame (file, mtime,
    size), the ground truth and each shown tracker's box; the trackers' colours."""
    seqs = sequences if sequences is not None else pick_sequences(result, dataset)
    if not seqs:
        return None
    missing = [s for s in seqs if dataset.resolve(s) is None]
    if missing:
        raise DatasetError(f"qualitative: no sequence {', '.join(missing)} in {dataset.name!r}")
    seqs = [dataset.resolve(s) or s for s in seqs]
    if frames:
        frames_per_sequence = max(len(frames), 1)
    ranked = [n for n in result.ranking() if n in boxes][:MAX_TRACKERS]
    styles = tracker_styles(result.ranking())
    rows = []
    for name in seqs:
        seq = dataset[name]
        size = seq.image_size
        picks = _chosen_frames(len(seq), seq.start_frame, frames, frames_per_sequence)
        rows.append({
            "name": name, "start_frame": seq.start_frame,
            # row heights follow each sequence's aspect ratio, so frames fill their cells
            "aspect": min(max(size[1] / size[0], 0.3), 1.0) if size else 0.75,
            "cells": [{"index": i, "frame": _frame_id(seq, i),
                       "gt": [float(v) for v in seq.ground_truth[i]],
                       "boxes": [_box(boxes[t].get(name), i) for t in ranked]}
                      for i in picks]})
    return {"cols": frames_per_sequence, "rows": rows,
            "trackers": [{"name": t, "color": styles[t]["color"]} for t in ranked]}


def _render_strip(data: dict[str, Any], dataset: Dataset) -> Figure:
    from matplotlib.patches import Rectangle

    rows, cols = len(data["rows"]), data["cols"]
    aspects = [row["aspect"] for row in data["rows"]]
    legend_h = 0.5
    height = sum(3.3 * a for a in aspects) + 0.25 * rows + legend_h
    with matplotlib.rc_context(PLOT_STYLE):
        fig, axes = new_figure(rows, cols, figsize=(3.3 * cols, height), squeeze=False,
                               gridspec_kw={"height_ratios": aspects})
        for r, row in enumerate(data["rows"]):
            seq = dataset[row["name"]]
            for c in range(cols):
                ax = axes[r, c]
                ax.set_xticks([])
                ax.set_yticks([])
                if c >= len(row["cells"]):
                    ax.axis("off")
                    continue
                cell = row["cells"][c]
                i = cell["index"]
                try:
                    image = seq.frame(i)
                except DatasetError as exc:
                    ax.text(0.5, 0.5, str(exc)[:60], ha="center", va="center", fontsize=6,
                            transform=ax.transAxes)
                    continue
                ax.imshow(image)
                lw = max(1.0, image.shape[1] / 500)
                gt = cell["gt"]
                if np.isfinite(gt).all():
                    ax.add_patch(Rectangle((gt[0], gt[1]), gt[2], gt[3], fill=False,
                                           edgecolor="white", linewidth=lw + 1.5))
                    ax.add_patch(Rectangle((gt[0], gt[1]), gt[2], gt[3], fill=False,
                                           edgecolor="black", linewidth=lw * 0.8,
                                           linestyle="--"))
                for t, b in zip(data["trackers"], cell["boxes"], strict=True):
                    if b is None:
                        continue
                    x, y, w, h = b
                    ax.add_patch(Rectangle((x, y), w, h, fill=False, edgecolor=t["color"],
                                           linewidth=lw))
                ax.text(0.02, 0.97, f"#{row['start_frame'] + i}", color="yellow",
                        fontsize=8, fontweight="bold", ha="left", va="top",
                        transform=ax.transAxes)
                if c == 0:
                    ax.set_ylabel(row["name"], fontsize=9)
        handles = [Rectangle((0, 0), 1, 1, fill=False, edgecolor="black", linestyle="--",
                             linewidth=1.5)]
        labels = ["Ground truth"]
        for t in data["trackers"]:
            handles.append(Rectangle((0, 0), 1, 1, fill=False, edgecolor=t["color"],
                                     linewidth=2))
            labels.append(t["name"])
        ncol = min(len(labels), 6)
        top = 1 - (0.15 + 0.25 * math.ceil(len(labels) / ncol)) / height
        fig.tight_layout(rect=(0, 0, 1, top))
        # the legend sits just above the first row of frames, wherever tight_layout put it
        first_row = max(ax.get_position().y1 for ax in axes[0])
        fig.legend(handles, labels, loc="lower center", ncol=ncol, frameon=False,
                   fontsize=8, bbox_to_anchor=(0.5, first_row + 0.005))
    return fig


def qualitative_strip(result: EvaluationResult, dataset: Dataset,
                      boxes: Mapping[str, Mapping[str, np.ndarray]],
                      sequences: list[str] | None = None, frames_per_sequence: int = 4,
                      frames: list[int] | None = None) -> Figure | None:
    """One row per sequence, ``frames_per_sequence`` frames each (or the frame numbers in
    ``frames``), boxes in tracker colours, a legend on top."""
    data = _strip_data(result, dataset, boxes, sequences, frames_per_sequence, frames)
    return None if data is None else _render_strip(data, dataset)


def write_qualitative(result: EvaluationResult, dataset: Dataset,
                      boxes: Mapping[str, Mapping[str, np.ndarray]], out: Path,
                      sequences: list[str] | None = None, frames: list[int] | None = None,
                      video: bool = False, cache: FigureCache | None = None) -> list[Path]:
    """qualitative.png / .pdf in ``out`` (nothing when no sequence has images); with
    ``video``, also ``qualitative_<seq>.mp4`` per sequence with every tracker's box.
    Each is kept as it is when what it shows (boxes, frames and their files) is unchanged
    since the last report into ``out``."""
    own = cache is None
    cache = FigureCache(Path(out)) if cache is None else cache
    data = _strip_data(result, dataset, boxes, sequences, 4, frames)
    if data is None:
        return []
    written = cache.draw("qualitative", data, lambda d: _render_strip(d, dataset))
    if video:
        for row in data["rows"]:
            path = write_sequence_video(result, dataset, boxes, row["name"], Path(out),
                                        cache=cache)
            if path is not None:
                written.append(path)
    if own:
        cache.save()
    return written


def write_sequence_video(result: EvaluationResult, dataset: Dataset,
                         boxes: Mapping[str, Mapping[str, np.ndarray]], sequence: str,
                         out: Path, fps: float = 15.0, cache: FigureCache | None = None
                         ) -> Path | None:
    """``qualitative_<seq>.mp4``: every frame with the ground truth (white, dashed look:
    thin) and each tracker's box in its plot colour, a legend in the corner. Kept as it is
    when the boxes, the frames' files and the colours are unchanged since the last report."""
    seq = dataset[dataset.resolve(sequence) or sequence]
    if not seq.has_images:
        return None
    ranked = [n for n in result.ranking() if n in boxes][:MAX_TRACKERS]
    styles = tracker_styles(result.ranking())
    colours = {t: tuple(int(255 * c) for c in styles[t]["color"][:3][::-1]) for t in ranked}
    stem = f"qualitative_{seq.name}"
    own = cache is None
    cache = FigureCache(Path(out)) if cache is None else cache
    track = {t: boxes[t].get(seq.name) for t in ranked}
    digest = figure_digest({
        "video": stem, "fps": float(fps), "gt": seq.ground_truth,
        "start_frame": seq.start_frame, "frames": [_frame_id(seq, i) for i in range(len(seq))],
        "trackers": [{"name": t, "colour": colours[t], "boxes": track[t]} for t in ranked]})
    path = cache.paths(stem, ("mp4",))[0]
    if not cache.fresh(stem, digest, ("mp4",)):
        path.parent.mkdir(parents=True, exist_ok=True)
        replace_into(path, lambda tmp: _encode_video(seq, track, colours, tmp, fps))
        cache.record(stem, digest)
        if own:
            cache.save()
    return path


def _encode_video(seq: Sequence, track: Mapping[str, np.ndarray | None],
                  colours: Mapping[str, tuple[int, ...]], path: Path, fps: float) -> None:
    import cv2

    writer = None
    try:
        for i in range(len(seq)):
            frame = cv2.cvtColor(seq.frame(i), cv2.COLOR_RGB2BGR)
            if writer is None:
                h, w = frame.shape[:2]
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
            lw = max(2, frame.shape[1] // 480)
            gt = seq.ground_truth[i]
            if np.isfinite(gt).all():
                x, y, bw, bh = (int(round(v)) for v in gt)
                cv2.rectangle(frame, (x, y), (x + bw, y + bh), (255, 255, 255), max(1, lw // 2))
            for t, b in track.items():
                if b is None or i >= len(b) or not np.isfinite(b[i]).all():
                    continue
                x, y, bw, bh = (int(round(v)) for v in b[i])
                cv2.rectangle(frame, (x, y), (x + bw, y + bh), colours[t], lw)
            scale = frame.shape[1] / 1600
            for k, t in enumerate(["ground truth", *track]):
                colour = (255, 255, 255) if k == 0 else colours[t]
                org = (int(20 * scale) + 10, int((40 + 36 * k) * scale) + 10)
                cv2.putText(frame, t, org, cv2.FONT_HERSHEY_SIMPLEX, max(0.5, scale),
                            colour, max(1, lw // 2), cv2.LINE_AA)
            cv2.putText(frame, f"#{seq.start_frame + i}", (frame.shape[1] - int(160 * scale) - 10,
                        int(40 * scale) + 10), cv2.FONT_HERSHEY_SIMPLEX, max(0.5, scale),
                        (0, 255, 255), max(1, lw // 2), cv2.LINE_AA)
            writer.write(frame)
    finally:
        if writer is not None:
            writer.release()
