"""The ``vot-supervised`` report: accuracy, robustness and EAO per tracker, as vot-toolkit.

Reads ``<results>/<dataset>/<tracker>/vot-supervised/<seq>/<seq>_NNN.txt`` (the toolkit's own
layout and text format), scores it with :mod:`stt_bench.vot_analysis` (checked against
vot-toolkit 0.9.0), and writes a table, a per-sequence table, the EAO curve plot and an
index.html. Differences to the best tracker (by EAO) in per-sequence accuracy and failures
come with a paired bootstrap interval over sequences, as the OPE tables.
"""

from __future__ import annotations

import html
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stt_bench import vot_analysis as va
from stt_bench.datasets.base import Dataset
from stt_bench.evaluation import bootstrap_difference
from stt_bench.experiments import VotSupervised
from stt_bench.results import ResultStore, atomic_write_text, fps_summary

__all__ = ["VotEvaluation", "VotTracker", "evaluate_vot", "format_vot_sequence_table",
           "format_vot_table", "vot_sequence_rows", "write_vot_report"]


@dataclass
class VotTracker:
    """One tracker's supervised runs, scored."""

    name: str
    sequences: list[str]
    per_sequence: list[va.ARResult]
    overall: va.ARResult
    eao: float
    eao_curve: np.ndarray
    fps: float
    failed: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)


@dataclass
class VotEvaluation:
    dataset: str
    n_sequences: int
    experiment: VotSupervised
    trackers: dict[str, VotTracker]
    #: tracker -> (Δaccuracy mean, low, high, Δfailures mean, low, high) vs the best by EAO
    significance: dict[str, tuple[float, ...] | None] = field(default_factory=dict)

    def ranking(self) -> list[str]:
        return sorted(self.trackers, key=lambda n: (-_finite(self.trackers[n].eao), n))


def _finite(v: float) -> float:
    return v if math.isfinite(v) else -math.inf


def _bounds(seq: Any) -> tuple[int, int]:
    if seq.image_size is not None:
        return seq.image_size
    h, w = seq.frame(0).shape[:2]
    return w, h


def evaluate_vot(dataset: Dataset, results_dir: Path, experiment: VotSupervised,
                 trackers: list[str] | None = None) -> VotEvaluation:
    """Score every tracker whose supervised runs are under ``results_dir``."""
    store = ResultStore(Path(results_dir))
    names = trackers if trackers is not None else store.trackers(dataset.name)
    out: dict[str, VotTracker] = {}
    for name in names:
        if not (store.tracker_dir(dataset.name, name) / experiment.folder).is_dir():
            continue
        seqs, per_seq, trajs, gts, bounds, speeds = [], [], [], [], [], []
        failed, missing = [], []
        for seq in dataset:
            runs = []
            for index in range(1, experiment.repetitions + 1):
                path = store.run_path(dataset.name, name, seq.name, experiment.folder, index)
                if store.run_path(dataset.name, name, seq.name, experiment.folder, index,
                                  ".error").is_file():
                    failed.append(seq.name)
                    break
                if not path.is_file():
                    break
                runs.append(va.read_vot_trajectory(path))
                times = store.run_path(dataset.name, name, seq.name, experiment.folder, index,
                                       "_time.value")
                if times.is_file():
                    speeds.append(fps_summary(va.read_vot_times(times))["fps"])
            if len(runs) < experiment.repetitions:
                if seq.name not in failed:
                    missing.append(seq.name)
                continue
            gt = np.asarray(seq.ground_truth, dtype=np.float64)
            bd = _bounds(seq)
            seqs.append(seq.name)
            per_seq.append(va.sequence_ar(runs, gt, burnin=experiment.burnin, bounds=bd))
            trajs += runs
            gts += [gt] * len(runs)
            bounds += [bd] * len(runs)
        if not seqs:
            continue
        curve = va.eao_curve(trajs, gts, bounds)
        finite = [s for s in speeds if math.isfinite(s)]
        out[name] = VotTracker(
            name, seqs, per_seq, va.average_ar(per_seq),
            va.eao_score(curve, experiment.eao_low, experiment.eao_high), curve,
            float(np.mean(finite)) if finite else math.nan, failed, missing)
    result = VotEvaluation(dataset.name, len(dataset), experiment, out)
    ranked = result.ranking()
    if ranked:
        ref = out[ranked[0]]
        pos = {s: i for i, s in enumerate(ref.sequences)}
        for name, t in out.items():
            common = [(i, pos[s]) for i, s in enumerate(t.sequences) if s in pos]
            if name == ref.name or not common:
                result.significance[name] = None
                continue
            diffs = np.array([[t.per_sequence[i].accuracy - ref.per_sequence[j].accuracy
                               for i, j in common],
                              [t.per_sequence[i].failures - ref.per_sequence[j].failures
                               for i, j in common]])
            mean, low, high = bootstrap_difference(diffs)
            result.significance[name] = (mean[0], low[0], high[0], mean[1], low[1], high[1])
    return result


def _rows(result: VotEvaluation) -> list[list[str]]:
    rows = []
    for name in result.ranking():
        t = result.trackers[name]
        sig = result.significance.get(name)
        d_acc = d_fail = "best"
        if sig is not None:
            d_acc = f"{100 * sig[0]:+.1f} [{100 * sig[1]:+.1f}, {100 * sig[2]:+.1f}]"
            d_fail = f"{sig[3]:+.2f} [{sig[4]:+.2f}, {sig[5]:+.2f}]"
        rows.append([name, f"{t.eao:.3f}", f"{100 * t.overall.accuracy:.1f}",
                     f"{t.overall.failures:.2f}", f"{t.overall.robustness:.3f}",
                     f"{t.fps:.1f}" if math.isfinite(t.fps) else "-",
                     f"{len(t.sequences)}/{result.n_sequences}", d_acc, d_fail])
    return rows


HEADERS = ["Tracker", "EAO", "Accuracy (%)", "Failures / seq.", "Robustness (AR)", "FPS",
           "Sequences", "ΔAccuracy vs best [95% CI]", "ΔFailures vs best [95% CI]"]


def caption(result: VotEvaluation) -> str:
    e = result.experiment
    return (f"VOT supervised on {result.dataset} ({result.n_sequences} sequences): failure at "
            f"overlap 0, re-initialised {e.skip} frames later, accuracy without {e.burnin} "
            f"frames after each (re)initialisation, EAO over lengths {e.eao_low}-{e.eao_high}, "
            "overlaps as vot-toolkit (pixels, bounded by the image)")


def format_vot_table(result: VotEvaluation, fmt: str = "md") -> str:
    """The table in ``md``, ``csv`` or ``json`` (``latex`` gives the markdown table too)."""
    if fmt == "json":
        doc = {"dataset": result.dataset, "experiment": "vot-supervised",
               "options": result.experiment.options(),
               "trackers": {n: {"eao": t.eao, "accuracy": t.overall.accuracy,
                                "failures": t.overall.failures,
                                "robustness": t.overall.robustness,
                                "fps": t.fps if math.isfinite(t.fps) else None,
                                "sequences": {s: {"accuracy": r.accuracy, "failures": r.failures}
                                              for s, r in zip(t.sequences, t.per_sequence,
                                                              strict=True)},
                                "failed": t.failed, "missing": t.missing}
                            for n, t in result.trackers.items()}}
        return json.dumps(doc, indent=2) + "\n"
    rows = _rows(result)
    if fmt == "csv":
        import csv

        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(HEADERS)
        w.writerows(rows)
        return buf.getvalue()
    lines = [f"**{caption(result)}**", "", "| " + " | ".join(HEADERS) + " |",
             "|---|" + "---:|" * (len(HEADERS) - 1)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    best = result.ranking()[0] if result.trackers else None
    if best is not None and len(result.trackers) > 1:
        lines += ["", f"Δ columns: tracker − {best} (best EAO), mean over the sequences both "
                      "have, with the 95% paired-bootstrap interval over sequences; accuracy "
                      "in percentage points, failures per sequence."]
    for t in result.trackers.values():
        if t.failed or t.missing:
            lines.append(f"{t.name}: scored over {len(t.sequences)} of {result.n_sequences} "
                         f"sequences ({len(t.failed)} failed, {len(t.missing)} missing)")
    return "\n".join(lines) + "\n"


def vot_sequence_rows(result: VotEvaluation) -> tuple[list[str], list[tuple[str, list[
        tuple[str, bool]]]]]:
    """(trackers in EAO order, rows): per sequence, each tracker's accuracy (%) and failures
    as (text, best); the highest accuracy and the fewest failures of a row are best."""
    from stt_bench.reports.tables import merge_orders

    names = result.ranking()
    per = {n: dict(zip(result.trackers[n].sequences, result.trackers[n].per_sequence,
                       strict=True)) for n in names}
    rows = []
    for seq in merge_orders([result.trackers[n].sequences for n in names]):
        got = [per[n].get(seq) for n in names]
        acc = [r.accuracy for r in got if r is not None and math.isfinite(r.accuracy)]
        fail = [r.failures for r in got if r is not None and math.isfinite(r.failures)]
        cells: list[tuple[str, bool]] = []
        for r in got:
            if r is None:
                cells += [("–", False), ("–", False)]
                continue
            cells += [(f"{100 * r.accuracy:.1f}", bool(acc) and r.accuracy == max(acc)),
                      (f"{r.failures:.2f}", bool(fail) and r.failures == min(fail))]
        rows.append((seq, cells))
    return names, rows


SEQUENCE_HEADERS = ["Accuracy (%)", "Failures"]


def format_vot_sequence_table(result: VotEvaluation) -> str:
    """Markdown, rows = sequences, each tracker's accuracy and failures; each row's best (the
    highest accuracy, the fewest failures) in bold."""
    names, rows = vot_sequence_rows(result)
    headers = ["Sequence"] + [f"{n} {h}" for n in names for h in SEQUENCE_HEADERS]
    lines = [f"**Per-sequence scores: {caption(result)}**", "",
             "| " + " | ".join(headers) + " |", "|---|" + "---:|" * (len(headers) - 1)]
    lines += ["| " + " | ".join([seq] + [f"**{t}**" if best else t for t, best in cells]) + " |"
              for seq, cells in rows]
    lines += ["", "Failures: mean over the repetitions; the best of each row in bold; – = no "
                  "score (missing or failed)."]
    return "\n".join(lines) + "\n"


def _vot_sequence_html(result: VotEvaluation) -> str:
    e = html.escape
    names, rows = vot_sequence_rows(result)
    if not rows:
        return ""
    k = len(SEQUENCE_HEADERS)
    groups = "".join(f'<th colspan="{k}">{e(n)}</th>' for n in names)
    heads = "".join(f"<th>{e(h)}</th>" for h in SEQUENCE_HEADERS) * len(names)
    body = "".join(f"<tr><td>{e(seq)}</td>" + "".join(
        f"<td><strong>{e(t)}</strong></td>" if best else f"<td>{e(t)}</td>"
        for t, best in cells) + "</tr>" for seq, cells in rows)
    return (f"<details><summary>Per-sequence scores ({len(rows)} sequences; the best of each "
            f'row in bold)</summary><table><thead><tr><th rowspan="2">Sequence</th>{groups}'
            f"</tr><tr>{heads}</tr></thead><tbody>{body}</tbody></table></details>")


def write_vot_report(result: VotEvaluation, out: Path, links: str = "") -> list[Path]:
    """table.md/.csv/.json, table_sequences.md, the EAO curve (PNG, PDF; redrawn only when
    its data changed) and index.html in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for ext in ("md", "csv", "json"):
        path = out / f"table.{ext}"
        atomic_write_text(path, format_vot_table(result, ext))
        written.append(path)
    path = out / "table_sequences.md"  # table.json has them already
    atomic_write_text(path, format_vot_sequence_table(result))
    written.append(path)
    from stt_bench.reports.plots import eao_plot

    figures = eao_plot(result, out)
    written += figures
    e = html.escape
    rows = "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>"
                   for r in _rows(result))
    head = "".join(f"<th>{e(h)}</th>" for h in HEADERS)
    imgs = "".join(f'<figure><img src="{e(p.name)}" alt="EAO curve"></figure>'
                   for p in figures if p.suffix == ".png")
    page = (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>stt-bench '
            f"report: {e(result.dataset)} (VOT supervised)</title></head><body>"
            f"<h1>stt-bench report: {e(result.dataset)} (VOT supervised)</h1>{links}"
            f"<p>{e(caption(result))}.</p><table><thead><tr>{head}</tr></thead><tbody>{rows}"
            f"</tbody></table>{_vot_sequence_html(result)}<p>Tables: <a href='table.md'>md</a>"
            " · <a href='table.csv'>csv</a> · <a href='table.json'>json</a> · <a "
            f"href='table_sequences.md'>per sequence</a></p>{imgs}</body></html>\n")
    index = out / "index.html"
    atomic_write_text(index, page)
    return [*written, index]
